"""Monte Carlo runs of an error budget's internal-frame figure (the hook of
:mod:`staralign.core.budget`): :func:`monte_carlo_internal_frame` repeats a simulation with
known truth and reports the empirical sigmas; :func:`simulate_vector_lsq` is a stand-in
simulation without theodolites. The virtual stand's own runs are
:func:`staralign.sim.montecarlo.internal_frame_case` and
:func:`staralign.sim.montecarlo.budget_study`.
"""
from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from staralign.core.budget import ARCSEC, BudgetError, Sigma


def simulate_vector_lsq(directions, sigma_point: float):
    """A ``simulate_fn`` for :func:`monte_carlo_internal_frame` that is *not* the virtual stand:
    perturb each unit direction by ``sigma_point`` (rad, per axis across it), fit the rotation
    with ``scipy.spatial.transform.Rotation.align_vectors`` and return its error rotation vector
    (rad, internal axes). Validates the information-matrix analysis only."""
    from scipy.spatial.transform import Rotation

    dirs = np.asarray(directions, dtype=float)

    def run(rng: np.random.Generator) -> np.ndarray:
        noise = rng.normal(0.0, sigma_point, dirs.shape)
        noise -= np.sum(noise * dirs, axis=1, keepdims=True) * dirs  # across the vector
        obs = dirs + noise
        obs /= np.linalg.norm(obs, axis=1, keepdims=True)
        rot, _ = Rotation.align_vectors(obs, dirs)
        return rot.as_rotvec()

    return run


def monte_carlo_internal_frame(simulate_fn: Callable[[np.random.Generator], np.ndarray],
                               n_runs: int, seed: int = 0,
                               predicted: Sigma | None = None) -> dict:
    """Run ``simulate_fn(rng) -> error rotation vector (rad, 3)`` ``n_runs`` times and return the
    empirical per-axis sigmas in arcsec (and the ratio to ``predicted`` when given).

    The hook for the virtual stand: a stand simulator wraps "simulate a scan session with known
    truth, solve it, return ``rotvec(M_hat.T @ M_true)`` of ``M[cube <- internal]`` in internal
    axes" into ``simulate_fn``; :func:`simulate_vector_lsq` is a stand-in without theodolites.
    """
    if n_runs < 2:
        raise BudgetError("Monte Carlo needs at least 2 runs")
    rng = np.random.default_rng(seed)
    errs = np.array([np.asarray(simulate_fn(rng), dtype=float).reshape(3)
                     for _ in range(n_runs)])
    sig = np.sqrt(np.mean(errs ** 2, axis=0)) / ARCSEC
    out = {"n_runs": n_runs, "sigma_x": float(sig[0]), "sigma_y": float(sig[1]),
           "sigma_z": float(sig[2]), "sigma_xy": float(math.sqrt((sig[0] ** 2 + sig[1] ** 2) / 2))}
    if predicted is not None:
        out["ratio_xy"] = out["sigma_xy"] / predicted.xy if predicted.xy else math.nan
        out["ratio_z"] = out["sigma_z"] / predicted.z if predicted.z else math.nan
    return out
