"""Monte Carlo on the virtual stand, side by side with the analytic error budget.

Two studies, both on the *real* geometry of the stand (theodolites, sightings, cube faces, the
crosshair scan of :mod:`staralign.core.scanplan` laid out by :mod:`staralign.core.simulator`),
solved by the session solver (:func:`staralign.core.solver.solve`), compared with the truth:

* :func:`internal_frame_study`: the internal-frame realisation of Stage I, i.e. the error of
  ``M[T3 <- internal]`` (internal frame against the projection theodolite that realises it),
  and the error of ``M[cube <- internal]``, for N points, scan step and field of view. Side by
  side: the paper's rule (Table 5 (**), :func:`staralign.core.budget.internal_frame_sigma`:
  ``sigma_XY = sqrt(s_star^2 + s_theod^2)/sqrt(N)``, ``sigma_Z = sigma_XY * 2/phi`` with
  ``phi`` = the field of view), the same rule with ``phi`` = the angular extent the scan really
  covers and with ``phi`` = twice the RMS off-axis angle of the points, and the solver's own
  predicted sigmas. The rule assumes every star at the edge of the field; a 1-degree cross of
  14 points reaches only 4 deg off axis, so with ``phi`` = FOV it is optimistic for the roll.
  Runs go through the budget module's hook :func:`staralign.core.budget.monte_carlo_internal_frame`.
* :func:`chain_study`: the whole campaign (Stage I of two instruments, Stage II variants 1 and
  2 with the seat-simulator calibrations, :mod:`staralign.core.stage2`), each run a freshly
  drawn spacecraft and fresh noise: the errors of ``M[body <- int]`` by the cube and the mount
  path against Table 3 of the budget model and against the propagated covariance (NEES), and
  the rate at which the consistency test of the two paths rejects unbiased data.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from . import budget as B
from . import simulator as sim
from . import stage2 as S2
from .rotations import ARCSEC, DEG
from .scanplan import arm_lengths


def _err(est: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, source axes): ``truth = est @ exp([e]x)``."""
    return Rotation.from_matrix(est.T @ truth).as_rotvec()


def _xy(s) -> float:
    return float(math.sqrt((s[0] ** 2 + s[1] ** 2) / 2.0))


def edge_step(points: int, fov_deg: float, fill: float = 0.9) -> float:
    """Scan step (deg) that puts the longest arm's last node at ``fill`` of the FOV half-angle."""
    return fill * fov_deg / 2.0 / max(arm_lengths(points).values())


# --------------------------------------------------------------------------- internal frame

@dataclass
class InternalFrameCase:
    points: int  #: nodes planned
    used: int  #: nodes inside the field of view (the tracker reports nothing outside)
    step_deg: float
    fov_deg: float
    star_sigma: float  #: arcsec
    theodolite_sigma: float
    n_runs: int
    reach_deg: float  #: largest off-axis angle of a used point
    rms_off_axis_deg: float
    mc_xy: float  #: measured, M[T3 <- int], arcsec
    mc_z: float
    solver_xy: float  #: the solver's predicted sigma (mean over runs)
    solver_z: float
    rule_xy: float  #: Table 5 (**) with N = used points
    rule_z_fov: float  #: phi = field of view (the paper)
    rule_z_reach: float  #: phi = 2 * reach
    rule_z_rms: float  #: phi = 2 * RMS off-axis angle
    cube_mc_xy: float  #: measured error of M[cube <- int]
    cube_mc_z: float
    cube_solver_xy: float
    cube_solver_z: float
    cube_rule_xy: float  #: budget model, Table 4 M[cube <- int] with these parameters
    cube_rule_z: float

    @property
    def z_over_rule_fov(self) -> float:
        """measured roll sigma / the paper's rule: > 1 means the rule is optimistic."""
        return self.mc_z / self.rule_z_fov

    def as_json(self) -> dict:
        d = asdict(self)
        d["z_over_rule_fov"] = self.z_over_rule_fov
        d["z_over_rule_reach"] = self.mc_z / self.rule_z_reach
        d["z_over_rule_rms"] = self.mc_z / self.rule_z_rms
        return d


def internal_frame_case(points: int = 14, step_deg: float = 1.0, fov_deg: float = 20.0,
                        n_runs: int = 200, seed: int = 0, star_sigma: float = 1.0,
                        theodolite_sigma: float = 3.0) -> InternalFrameCase:
    """Monte Carlo of Stage I on the virtual stand for one scan: one stand (truth from
    ``seed``), ``n_runs`` noise draws, each solved; errors of ``M[T3 <- int]`` and
    ``M[cube <- int]`` in internal axes."""
    from .solver import solve

    lay = sim.stage1_layout(points, step_deg, star_sigma, theodolite_sigma)
    for ins in lay.instruments:
        ins.fov_deg = float(fov_deg)
    truth = sim.make_truth(lay, np.random.default_rng(np.random.SeedSequence([seed, 1])))
    t_int = truth.transition("st1.internal", "T3")
    t_cube = truth.transition("st1.internal", "st1.cube")
    pred, pred_cube, cube_err = [], [], []
    geometry = {}

    def run(rng):
        s = sim.simulate(lay, truth, rng)
        if not geometry:
            u = np.array([o.vector for o in s.observations if o.type == "star"])
            ang = np.arccos(np.clip(u[:, 2] / np.linalg.norm(u, axis=1), -1, 1))
            geometry.update(used=len(u), reach=float(ang.max()),
                            rms=float(np.sqrt(np.mean(ang ** 2))))
        sol = solve(s)
        tr = sol.transition("st1.internal", "T3")
        tc = sol.transition("st1.internal", "st1.cube")
        pred.append(np.sqrt(np.diag(tr.cov)))
        pred_cube.append(np.sqrt(np.diag(tc.cov)))
        cube_err.append(_err(tc.matrix, t_cube))
        return _err(tr.matrix, t_int)

    mc = B.monte_carlo_internal_frame(run, n_runs, seed=seed)
    ce = np.sqrt(np.mean(np.array(cube_err) ** 2, axis=0)) / ARCSEC
    ps = np.mean(pred, axis=0) / ARCSEC
    pc = np.mean(pred_cube, axis=0) / ARCSEC
    n = geometry["used"]
    rule = B.internal_frame_sigma(star_sigma, theodolite_sigma, n, fov_deg * DEG)
    reach, rms = geometry["reach"], geometry["rms"]
    b = B.apply_overrides(B.paper_budget(), [
        f"points@low={n}", f"fov_deg@low={fov_deg}",
        f"resolution_arcsec@low={star_sigma * 10.0}", f"theodolite={theodolite_sigma}"])
    cube_rule = B.evaluate(b, "low")["cube_from_int"]
    return InternalFrameCase(
        points, n, float(step_deg), float(fov_deg), float(star_sigma), float(theodolite_sigma),
        n_runs, reach / DEG, rms / DEG, mc["sigma_xy"], mc["sigma_z"], _xy(ps), float(ps[2]),
        rule.xy, rule.z, rule.xy / reach, rule.xy / rms, _xy(ce), float(ce[2]), _xy(pc),
        float(pc[2]), cube_rule.xy, cube_rule.z)


def internal_frame_study(n_runs: int = 200, seed: int = 0, star_sigma: float = 1.0,
                         theodolite_sigma: float = 3.0, points=(14, 26), fovs=(20.0, 10.0)
                         ) -> list[InternalFrameCase]:
    """For every N and FOV: the paper's 1-degree cross and a cross stretched to 90 % of the
    field-of-view half-angle (:func:`edge_step`)."""
    out = []
    for fov in fovs:
        for n in points:
            for step in (1.0, edge_step(n, fov)):
                out.append(internal_frame_case(n, round(step, 4), fov, n_runs, seed, star_sigma,
                                               theodolite_sigma))
    return out


# --------------------------------------------------------------------------- chains

@dataclass
class ChainPathStats:
    instrument: str
    path: str  #: "cube" or "mount"
    mc_xy: float  #: measured error of M[body <- int], internal axes, arcsec
    mc_z: float
    predicted_xy: float  #: propagated covariance (mean sigma over runs)
    predicted_z: float
    nees: float  #: mean of e^T C^-1 e (3 when the covariance is right)
    budget_xy: float  #: Table 3 of the budget model with these parameters
    budget_z: float


@dataclass
class ChainStudy:
    n_runs: int
    star_sigma: float
    theodolite_sigma: float
    fov_deg: float
    points: int
    interface_arcsec: tuple[float, float]
    paths: list[ChainPathStats]
    difference_rejection_rate: float  #: fraction of runs with p < 0.01 (unbiased data)
    difference_chi2_mean: float  #: 3 expected

    def as_json(self) -> dict:
        return asdict(self)


def chain_study(n_runs: int = 50, seed: int = 0, *, star_sigma: float = 1.0,
                theodolite_sigma: float = 3.0, fov_deg: float = 20.0, points: int = 14,
                step_deg: float = 1.0, interface_arcsec: tuple[float, float] = (7.0, 28.0)
                ) -> ChainStudy:
    """Monte Carlo of the whole campaign: per run a new spacecraft (seed ``seed + run``),
    Stage I of both instruments, Stage II variants 1 and 2; errors of ``M[body <- int]`` by
    both paths against truth, the propagated covariance and the budget's Table 3."""
    errs: dict = {}
    preds: dict = {}
    nees: dict = {}
    chi2s = []
    for r in range(n_runs):
        sd = seed * 100003 + r
        sc = S2.make_spacecraft(sd, interface_arcsec=interface_arcsec)
        kw = {"points": points, "step_deg": step_deg, "star_sigma_arcsec": star_sigma,
              "theodolite_sigma_arcsec": theodolite_sigma, "fov_deg": fov_deg}
        s1 = [S2.simulate_stage1(sc, i, sd, **kw) for i in sc.instruments]
        v1 = S2.simulate_variant1(sc, sd, sigma_arcsec=theodolite_sigma)
        v2, cals = S2.simulate_variant2(sc, sd, sigma_arcsec=theodolite_sigma)
        net = S2.network_from_sessions(s1, [v1, v2, *cals], interface_arcsec=interface_arcsec)
        rep = S2.chains(net)
        for ch in rep.chains:
            t = S2.truth_chain(sc, ch.instrument)
            for kind, p in (("cube", ch.cube), ("mount", ch.mount)):
                e = _err(p.matrix, t)
                key = (ch.instrument, kind)
                errs.setdefault(key, []).append(e)
                preds.setdefault(key, []).append(np.sqrt(np.diag(p.cov)))
                nees.setdefault(key, []).append(float(e @ np.linalg.solve(p.cov, e)))
            chi2s.append(ch.chi2)
    b = B.apply_overrides(B.paper_budget(), [
        f"points@low={points}", f"fov_deg@low={fov_deg}",
        f"resolution_arcsec@low={star_sigma * 10.0}", f"theodolite={theodolite_sigma}",
        f"mount_frame={interface_arcsec[0]}/{interface_arcsec[1]}"])
    ev = B.evaluate(b, "low")
    stats = []
    for (inst, kind), e in sorted(errs.items()):
        s = np.sqrt(np.mean(np.array(e) ** 2, axis=0)) / ARCSEC
        p = np.mean(preds[(inst, kind)], axis=0) / ARCSEC
        bud = ev["via_cube" if kind == "cube" else "via_mount"]
        stats.append(ChainPathStats(inst, kind, _xy(s), float(s[2]), _xy(p), float(p[2]),
                                    float(np.mean(nees[(inst, kind)])), bud.xy, bud.z))
    x = np.array(chi2s)
    from scipy.stats import chi2 as _chi2
    return ChainStudy(n_runs, star_sigma, theodolite_sigma, fov_deg, points,
                      tuple(interface_arcsec), stats, float(np.mean(_chi2.sf(x, 3) < 0.01)),
                      float(np.mean(x)))


# --------------------------------------------------------------------------- text

def internal_frame_table(cases: list[InternalFrameCase]) -> str:
    head = (f"{'N':>3s} {'used':>4s} {'step':>6s} {'FOV':>5s} {'reach':>6s} | "
            f"{'MC xy':>6s} {'rule xy':>7s} {'solv xy':>7s} | {'MC z':>6s} {'solv z':>6s} "
            f"{'rule z':>6s} {'MC/rule':>7s} {'z reach':>7s} {'z rms':>6s} | "
            f"{'cube MC':>13s} {'cube budget':>13s}")
    lines = [head]
    for c in cases:
        lines.append(
            f"{c.points:3d} {c.used:4d} {c.step_deg:6.3f} {c.fov_deg:5.1f} {c.reach_deg:6.2f} | "
            f"{c.mc_xy:6.2f} {c.rule_xy:7.2f} {c.solver_xy:7.2f} | {c.mc_z:6.2f} "
            f"{c.solver_z:6.2f} {c.rule_z_fov:6.2f} {c.z_over_rule_fov:7.2f} "
            f"{c.rule_z_reach:7.2f} {c.rule_z_rms:6.2f} | "
            f"{c.cube_mc_xy:5.2f}/{c.cube_mc_z:6.2f} {c.cube_rule_xy:5.2f}/{c.cube_rule_z:6.2f}")
    return "\n".join(lines)


def chain_table(st: ChainStudy) -> str:
    lines = [f"{'instr':6s} {'path':6s} {'MC':>15s} {'propagated':>15s} {'NEES':>5s} "
             f"{'budget T3':>15s}"]
    for p in st.paths:
        lines.append(f"{p.instrument:6s} {p.path:6s} {p.mc_xy:6.2f}\"/{p.mc_z:6.2f}\" "
                     f"{p.predicted_xy:6.2f}\"/{p.predicted_z:6.2f}\" {p.nees:5.2f} "
                     f"{p.budget_xy:6.2f}\"/{p.budget_z:6.2f}\"")
    lines.append(f"cube vs mount difference on unbiased data: mean chi2 "
                 f"{st.difference_chi2_mean:.2f} (3 expected), rejected at 1 %: "
                 f"{100 * st.difference_rejection_rate:.1f} % of runs")
    return "\n".join(lines)
