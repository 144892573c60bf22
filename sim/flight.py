"""Stage III on the virtual spacecraft: a simulated flight file and the check against its truth.

:func:`simulate_stage3` writes a flight CSV (:mod:`staralign.core.flight` format) of two star
trackers and a gyro on one body with known transitions, the truth in a ``# truth:`` comment;
:func:`score` adds to a :func:`staralign.core.flight.analyse` result each estimate's error
against that truth and its NEES.
"""
from __future__ import annotations

import io
import json
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation
from staralign.core.flight import ARCSEC, DEG, MAGIC
from staralign.core.transition import rotation_error


def tracker_sigmas(resolution_arcsec: float, fov_deg: float) -> np.ndarray:
    """Per-axis 1-sigma (rad) of a star tracker's attitude as in the paper:
    ``sigma_xy = Delta/40``, ``sigma_z = sigma_xy * 2/phi``."""
    sxy = resolution_arcsec / 40.0 * ARCSEC
    return np.array([sxy, sxy, sxy * 2.0 / (fov_deg * DEG)])


def gauss_markov(rng: np.random.Generator, n: int, dt: float, tau: float,
                 sigma: np.ndarray) -> np.ndarray:
    """First-order Gauss-Markov (AR(1) with phi = exp(-dt/tau)), stationary, per-axis sigma."""
    from scipy.signal import lfilter

    phi = math.exp(-dt / tau)
    sigma = np.asarray(sigma, dtype=float)
    x0 = rng.normal(0, 1, len(sigma)) * sigma
    w = rng.normal(0, 1, (n, len(sigma))) * sigma * math.sqrt(1 - phi * phi)
    w[0] = x0
    x, _ = lfilter([1.0], [1.0, -phi], w, axis=0, zi=np.zeros((1, len(sigma))))
    return np.asarray(x)


@dataclass
class Stage3Config:
    duration: float = 1800.0  #: s
    rate: float = 2.0  #: Hz, tracker output rate
    resolution_arcsec: float = 10.0
    fov_deg: float = 20.0
    corr_time: float = 30.0  #: s, Gauss-Markov correlation time of tracker errors
    white_fraction: float = 0.2  #: share of each tracker sigma that is white
    st2_offset: float = 0.1  #: s, st2 time stamps lag st1's
    gap: tuple[float, float] | None = (600.0, 20.0)  #: st2 drop-out: start, length (s)
    slew_deg_s: float = 0.05  #: amplitude of the body-rate variation per axis
    gyro: bool = True
    gyro_noise_arcsec_s: float = 2.0  #: white noise per sample
    gyro_bias_arcsec_s: tuple[float, float, float] = (0.5, -0.3, 0.2)
    seed: int = 0


def simulate_stage3(cfg: Stage3Config) -> str:
    """Write a flight CSV: two star trackers on one body with a known ``M[st2 <- st1]``, errors
    of each tracker per axis from resolution and field of view, first-order Gauss-Markov in
    time (plus a white part), st2 offset in time and with a drop-out, and a gyro with white
    noise and bias. The truth goes in a ``# truth:`` JSON comment."""
    rng = np.random.default_rng(cfg.seed)
    dt = 1.0 / cfg.rate
    n = int(round(cfg.duration * cfg.rate)) + 1
    t1 = np.arange(n) * dt
    t2 = t1 + cfg.st2_offset
    # body attitude in closed form, M[body <- in](t) = exp(-[theta(t)]x) @ M0, theta(t) smooth;
    # its body rate by a central difference of the exact attitude (dM/dt = -[w]x M)
    a = cfg.slew_deg_s * DEG
    periods = np.array([613.0, 787.0, 941.0])
    phases = rng.uniform(0, 2 * np.pi, 3)
    w0 = rng.normal(0, 0.3 * a, 3)
    r0 = Rotation.random(random_state=rng)

    def body(t):
        t = np.asarray(t, dtype=float)[..., None]
        th = w0 * t - a * periods / (2 * np.pi) * np.cos(2 * np.pi * t / periods + phases)
        return Rotation.from_rotvec(-th) * r0

    def w_body(t, h=1e-3):
        return -(body(t + h) * body(t - h).inv()).as_rotvec() / (2 * h)

    st1_from_body = Rotation.random(random_state=rng)  # M[int1 <- body]
    st2_from_body = Rotation.from_euler("y", 90, degrees=True) * Rotation.from_rotvec(
        rng.normal(0, 0.01, 3)) * st1_from_body  # roughly 90 deg apart
    gyro_from_body = Rotation.from_rotvec(rng.normal(0, 0.02, 3))
    sig = tracker_sigmas(cfg.resolution_arcsec, cfg.fov_deg)
    wf = cfg.white_fraction
    gm_sig = sig * math.sqrt(max(0.0, 1 - wf * wf))

    def measured(tt, from_body):
        e = gauss_markov(rng, len(tt), dt, cfg.corr_time, gm_sig) + \
            rng.normal(0, 1, (len(tt), 3)) * sig * wf
        return Rotation.from_rotvec(e) * from_body * body(tt)

    q1 = measured(t1, st1_from_body).as_quat()
    m2 = measured(t2, st2_from_body)
    q2 = m2.as_quat()
    keep2 = t2 <= t1[-1]
    if cfg.gap:
        g0, glen = cfg.gap
        keep2 &= ~((t2 >= g0) & (t2 < g0 + glen))
    bias = np.array(cfg.gyro_bias_arcsec_s) * ARCSEC
    wg = gyro_from_body.apply(w_body(t1)) + bias + \
        rng.normal(0, cfg.gyro_noise_arcsec_s * ARCSEC, (n, 3))
    truth = {
        "M[st2 <- st1]": (st2_from_body * st1_from_body.inv()).as_matrix().tolist(),
        "sigma_arcsec": {"st1": (sig / ARCSEC).tolist(), "st2": (sig / ARCSEC).tolist()},
        "corr_time_s": cfg.corr_time, "white_fraction": wf, "seed": cfg.seed,
        "resolution_arcsec": cfg.resolution_arcsec, "fov_deg": cfg.fov_deg,
    }
    if cfg.gyro:
        truth["M[gyro1 <- st1]"] = (gyro_from_body * st1_from_body.inv()).as_matrix().tolist()
        truth["gyro1.bias_rad_s"] = bias.tolist()
    out = io.StringIO()
    out.write(f"# {MAGIC} v1\n# time_unit: s\n# quat_order: scalar_last\n"
              f"# trackers: st1,st2\n")
    if cfg.gyro:
        out.write("# gyros: gyro1\n# rate_unit: deg/s\n")
    out.write("# frame: M[int <- inertial]\n")
    out.write(f"# simulated by staralign simulate stage3: {cfg.duration:g} s at {cfg.rate:g} Hz, "
              f"resolution {cfg.resolution_arcsec:g}\", FOV {cfg.fov_deg:g} deg, Gauss-Markov "
              f"tau {cfg.corr_time:g} s\n")
    out.write("# truth: " + json.dumps(truth) + "\n")
    cols = ["time"] + [f"st{k}.q{i}" for k in (1, 2) for i in range(4)]
    if cfg.gyro:
        cols += ["gyro1.wx", "gyro1.wy", "gyro1.wz"]
    out.write(",".join(cols) + "\n")
    blank2 = ",,,"
    events = [(t1[k], 1, k) for k in range(n)] + [(t2[k], 2, k) for k in range(n) if keep2[k]]
    events.sort()
    for t, which, k in events:
        if which == 1:
            q = ",".join(f"{x:.12f}" for x in q1[k])
            row = f"{t:.4f},{q},{blank2}"
            if cfg.gyro:
                row += "," + ",".join(f"{x / DEG:.10f}" for x in wg[k])
        else:
            q = ",".join(f"{x:.12f}" for x in q2[k])
            row = f"{t:.4f},{blank2},{q}"
            if cfg.gyro:
                row += ",,,"
        out.write(row + "\n")
    return out.getvalue()


# --------------------------------------------------------------------------- truth

_NAME = re.compile(r"M\[(?P<dst>\S+) <- (?P<src>\S+)\]")


def score(result: dict, truth: Mapping) -> dict:
    """``result`` (an :func:`~staralign.core.flight.analyse` dict) with, for every estimate
    whose transition is in ``truth`` (a simulated file's ``# truth:``), the error
    ``truth_error_arcsec`` (rotation vector d, dst axes, with ``truth = exp([d]x) @ matrix``) and
    ``nees`` (``d^T C^-1 d``, about 3 when the covariance is right); for a gyro also the true
    bias ``truth_bias_arcsec_s``. Returns a new dict; ``result`` is not changed."""
    out = {**result, "pairs": [dict(e) for e in result.get("pairs", ())],
           "gyros": [dict(e) for e in result.get("gyros", ())]}
    for kind in ("pairs", "gyros"):
        for e in out[kind]:
            if "error" in e:
                continue
            m_true = truth.get(e["name"])
            if m_true is not None:
                d = rotation_error(e["matrix"], m_true, "dst")
                e["truth_error_arcsec"] = (d / ARCSEC).tolist()
                e["nees"] = float(d @ np.linalg.solve(np.asarray(e["cov_rad2"], float), d))
            m = _NAME.fullmatch(e["name"])
            tb = truth.get(f"{m['dst']}.bias_rad_s") if kind == "gyros" and m else None
            if tb is not None:
                e["truth_bias_arcsec_s"] = (np.asarray(tb, float) / ARCSEC).tolist()
    return out
