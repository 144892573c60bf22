"""Monte Carlo on the virtual stand, side by side with the analytic error budget.

Two studies, both on the *real* geometry of the stand (theodolites, sightings, cube faces, the
crosshair scan of :mod:`staralign.core.scanplan` laid out by :mod:`staralign.sim.simulator`),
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
  Runs go through the budget's Monte Carlo hook
  :func:`staralign.sim.budget_mc.monte_carlo_internal_frame`.
* :func:`chain_study`: the whole campaign (Stage I of two instruments, Stage II variants 1 and
  2 with the seat-simulator calibrations, simulated by :mod:`staralign.sim.stage2`, chained by
  :mod:`staralign.core.stage2`), each run a freshly drawn spacecraft and fresh noise: the
  errors of ``M[body <- int]`` by the cube and the mount path against Table 3 of the budget
  model and against the propagated covariance (NEES), and the rate at which the consistency
  test of the two paths rejects unbiased data.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from staralign.core import budget as B
from staralign.core import stage2 as S2
from staralign.core.rotations import ARCSEC, DEG
from staralign.core.scanplan import arm_lengths
from staralign.core.transition import rotation_error

from . import budget_mc
from . import simulator as sim
from . import stage2 as S2sim

SQRT2 = math.sqrt(2.0)
#: one seat against the instrument's own mount: the paper's 7"/28" for each of two surfaces
SEAT_INTERFACE_ARCSEC = (7.0 * SQRT2, 28.0 * SQRT2)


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
    layout: str = "cross"  #: "cross" (crosshair ``step_deg`` apart) or "ring" (on a circle)
    repeats: int = 1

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


def ring_offsets(points: int, radius_deg: float) -> list[tuple[float, float]]:
    """Scan settings (dHz, dV), deg, of ``points`` nodes evenly on a circle of ``radius_deg``
    around the boresight: every star at the same off-axis angle, as the roll rule assumes."""
    a = 2.0 * math.pi * np.arange(points) / points
    return [(float(radius_deg * math.cos(x)), float(radius_deg * math.sin(x))) for x in a]


def internal_frame_case(points: int = 14, step_deg: float = 1.0, fov_deg: float = 20.0,
                        n_runs: int = 200, seed: int = 0, star_sigma: float = 1.0,
                        theodolite_sigma: float = 3.0, repeats: int = 1,
                        ring_deg: float | None = None) -> InternalFrameCase:
    """Monte Carlo of Stage I on the virtual stand for one scan: one stand (truth from
    ``seed``), ``n_runs`` noise draws, each solved; errors of ``M[T3 <- int]`` and
    ``M[cube <- int]`` in internal axes. The scan is the crosshair of ``points`` nodes
    ``step_deg`` apart, or with ``ring_deg`` ``points`` nodes on a circle of that radius
    (:func:`ring_offsets`); every pointing read ``repeats`` times."""
    from staralign.core.solver import solve

    offsets = None if ring_deg is None else ring_offsets(points, ring_deg)
    lay = sim.stage1_layout(points, step_deg, star_sigma, theodolite_sigma, offsets_deg=offsets)
    for ins in lay.instruments:
        ins.fov_deg = float(fov_deg)
    truth = sim.make_truth(lay, np.random.default_rng(np.random.SeedSequence([seed, 1])))
    t_int = truth.transition("st1.internal", "T3")
    t_cube = truth.transition("st1.internal", "st1.cube")
    pred, pred_cube, cube_err = [], [], []
    geometry = {}

    def run(rng):
        s = sim.simulate(lay, truth, rng, repeats=repeats)
        if not geometry:
            first = {}
            for o in s.observations:  # one per node (repeats read the same node)
                if o.type == "star":
                    first.setdefault(id(o) if o.point is None else o.point, o.vector)
            u = np.array(list(first.values()), dtype=float)
            ang = np.arccos(np.clip(u[:, 2] / np.linalg.norm(u, axis=1), -1, 1))
            geometry.update(used=len(u), reach=float(ang.max()),
                            rms=float(np.sqrt(np.mean(ang ** 2))))
        sol = solve(s)
        tr = sol.transition("st1.internal", "T3")
        tc = sol.transition("st1.internal", "st1.cube")
        pred.append(np.sqrt(np.diag(tr.cov)))
        pred_cube.append(np.sqrt(np.diag(tc.cov)))
        cube_err.append(rotation_error(tc.matrix, t_cube))
        return rotation_error(tr.matrix, t_int)

    mc = budget_mc.monte_carlo_internal_frame(run, n_runs, seed=seed)
    ce = np.sqrt(np.mean(np.array(cube_err) ** 2, axis=0)) / ARCSEC
    ps = np.mean(pred, axis=0) / ARCSEC
    pc = np.mean(pred_cube, axis=0) / ARCSEC
    n = geometry["used"]
    rule = B.internal_frame_sigma(star_sigma, theodolite_sigma, n * repeats, fov_deg * DEG)
    reach, rms = geometry["reach"], geometry["rms"]
    b = B.apply_overrides(B.paper_budget(), [
        f"points@low={n}", f"repeats={repeats}", f"fov_deg@low={fov_deg}",
        f"resolution_arcsec@low={star_sigma * 10.0}", f"theodolite={theodolite_sigma}"])
    cube_rule = B.evaluate(b, "low")["cube_from_int"]
    return InternalFrameCase(
        points, n, float(step_deg), float(fov_deg), float(star_sigma), float(theodolite_sigma),
        n_runs, reach / DEG, rms / DEG, mc["sigma_xy"], mc["sigma_z"], _xy(ps), float(ps[2]),
        rule.xy, rule.z, rule.xy / reach, rule.xy / rms, _xy(ce), float(ce[2]), _xy(pc),
        float(pc[2]), cube_rule.xy, cube_rule.z, "cross" if ring_deg is None else "ring",
        int(repeats))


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
class LinkStats:
    """One link of the campaign (a Table 4 row) measured against truth."""

    instrument: str
    name: str  #: "M[cube <- int]", "M[mount <- int]", "M[body <- cube]", "M[body <- mount]"
    mc_xy: float  #: measured error, source axes, arcsec
    mc_z: float
    predicted_xy: float  #: solver / propagated covariance (with the interface errors it has)
    predicted_z: float
    nees: float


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
    links: list[LinkStats] = field(default_factory=list)
    step_deg: float = 1.0
    repeats: int = 1

    def as_json(self) -> dict:
        return asdict(self)


def _link_cov(net: S2.Network, path: list[str], seat_scale: float) -> np.ndarray:
    """Propagated covariance along ``path`` with the seat groups' covariance (the interface
    error of *both* seats, Stage I bracket and spacecraft) scaled by ``seat_scale``."""
    _, j = net.compose(path)
    c = net.covariance()
    k = 0
    for g in net.groups:
        m = 3 * len(g.links)
        if g.kind == "seat":
            c[k:k + m, k:k + m] *= seat_scale
        k += m
    out = j @ c @ j.T
    return 0.5 * (out + out.T)


def _stage1_link(net: S2.Network, src: str, dst: str):
    """``(matrix, cov)`` of the Stage I link ``src -> dst`` (its joint-covariance block)."""
    for g in net.groups:
        if g.kind != "stage1":
            continue
        for k, lk in enumerate(g.links):
            if (lk.src, lk.dst) == (src, dst):
                return lk.matrix, g.cov[3 * k:3 * k + 3, 3 * k:3 * k + 3]
    raise S2.Stage2Error(f"no Stage I link {src} -> {dst}")


def chain_study(n_runs: int = 50, seed: int = 0, *, star_sigma: float = 1.0,
                theodolite_sigma: float = 3.0, fov_deg: float = 20.0, points: int = 14,
                step_deg: float = 1.0,
                interface_arcsec: tuple[float, float] = SEAT_INTERFACE_ARCSEC,
                repeats: int = 1) -> ChainStudy:
    """Monte Carlo of the whole campaign: per run a new spacecraft (seed ``seed + run``),
    Stage I of both instruments, Stage II variants 1 and 2; errors of ``M[body <- int]`` by
    both paths against truth, the propagated covariance and the budget's Table 3; and of the
    links ``M[cube <- int]``, ``M[mount <- int]`` (Stage I), ``M[body <- cube]``,
    ``M[body <- mount]`` (Stage II) against truth and their predicted covariance.

    ``interface_arcsec`` is the error of one seat (Stage I bracket, spacecraft seat) relative
    to the instrument's mounting frame: both mounting surfaces, i.e. sqrt(2) x the paper's
    "mounting frame realised" (Table 5), which Table 4 counts twice per seat; the budget
    column uses ``mount_frame = interface / sqrt(2)``."""
    errs: dict = {}
    preds: dict = {}
    nees: dict = {}
    lerrs: dict = {}
    chi2s = []
    inter = np.array([interface_arcsec[0], interface_arcsec[0], interface_arcsec[1]]) * ARCSEC
    for r in range(n_runs):
        sd = seed * 100003 + r
        sc = S2sim.make_spacecraft(sd, interface_arcsec=interface_arcsec)
        kw = {"points": points, "step_deg": step_deg, "star_sigma_arcsec": star_sigma,
              "theodolite_sigma_arcsec": theodolite_sigma, "fov_deg": fov_deg,
              "repeats": repeats}
        s1 = [S2sim.simulate_stage1(sc, i, sd, **kw) for i in sc.instruments]
        v1 = S2sim.simulate_variant1(sc, sd, sigma_arcsec=theodolite_sigma)
        v2, cals = S2sim.simulate_variant2(sc, sd, sigma_arcsec=theodolite_sigma)
        net = S2.network_from_sessions(s1, [v1, v2, *cals], interface_arcsec=interface_arcsec)
        rep = S2.chains(net)
        for inst in sc.instruments:
            internal, cube, mount = f"{inst}.internal", f"{inst}.cube", f"{inst}.mount"
            m, c = _stage1_link(net, internal, cube)
            rows = [("M[cube <- int]", m, c, sc.transition(internal, cube))]
            m, c = _stage1_link(net, internal, mount)
            # the bracket seat is off the instrument's mount by one interface draw (mount axes)
            c = c + m.T @ np.diag(inter ** 2) @ m
            rows.append(("M[mount <- int]", m, c, sc.transition(internal, mount)))
            for name, frm in (("M[body <- cube]", cube), ("M[body <- mount]", mount)):
                path = net.find_path(frm, S2.BODY, exclude={internal})
                if path is None:
                    continue
                m, _ = net.compose(path)
                # one seat (the spacecraft's) lies between the instrument mount and the body
                rows.append((name, m, _link_cov(net, path, 0.5), sc.transition(frm, S2.BODY)))
            for name, m, c, t in rows:
                e = rotation_error(m, t)
                lerrs.setdefault((inst, name), []).append(
                    (e, np.sqrt(np.diag(c)), float(e @ np.linalg.solve(c, e))))
        for ch in rep.chains:
            t = S2sim.truth_chain(sc, ch.instrument)
            for kind, p in (("cube", ch.cube), ("mount", ch.mount)):
                tr = p.transition  # M[body <- int], covariance in internal axes
                e = rotation_error(tr.matrix, t)
                key = (ch.instrument, kind)
                errs.setdefault(key, []).append(e)
                preds.setdefault(key, []).append(np.sqrt(np.diag(tr.cov_src)))
                nees.setdefault(key, []).append(float(e @ np.linalg.solve(tr.cov_src, e)))
            chi2s.append(ch.chi2)
    b = B.apply_overrides(B.paper_budget(), [
        f"points@low={points}", f"repeats={repeats}", f"step_deg={step_deg}",
        f"fov_deg@low={fov_deg}", f"resolution_arcsec@low={star_sigma * 10.0}",
        f"theodolite={theodolite_sigma}",
        f"mount_frame={interface_arcsec[0] / SQRT2}/{interface_arcsec[1] / SQRT2}"])
    ev = B.evaluate(b, "low")
    stats = []
    for (inst, kind), e in sorted(errs.items()):
        s = np.sqrt(np.mean(np.array(e) ** 2, axis=0)) / ARCSEC
        p = np.mean(preds[(inst, kind)], axis=0) / ARCSEC
        bud = ev["via_cube" if kind == "cube" else "via_mount"]
        stats.append(ChainPathStats(inst, kind, _xy(s), float(s[2]), _xy(p), float(p[2]),
                                    float(np.mean(nees[(inst, kind)])), bud.xy, bud.z))
    links = []
    for (inst, name), vals in sorted(lerrs.items()):
        s = np.sqrt(np.mean(np.array([v[0] for v in vals]) ** 2, axis=0)) / ARCSEC
        p = np.mean([v[1] for v in vals], axis=0) / ARCSEC
        links.append(LinkStats(inst, name, _xy(s), float(s[2]), _xy(p), float(p[2]),
                               float(np.mean([v[2] for v in vals]))))
    x = np.array(chi2s)
    from scipy.stats import chi2 as _chi2
    return ChainStudy(n_runs, star_sigma, theodolite_sigma, fov_deg, points,
                      tuple(interface_arcsec), stats, float(np.mean(_chi2.sf(x, 3) < 0.01)),
                      float(np.mean(x)), links, float(step_deg), int(repeats))


# --------------------------------------------------------------------------- budget

#: budget rows the virtual stand simulates, and what is measured for each
BUDGET_QUANTITIES = {
    "internal_frame": "M[T3 <- int]: the internal frame against the projection theodolite",
    "cube_from_int": "Stage I M[cube <- int]",
    "mount_from_int": "Stage I M[mount <- int] against the instrument's own mount",
    "body_from_cube": "Stage II variant 1 M[body <- cube]",
    "body_from_mount": "Stage II variant 2 M[body <- mount] (seat simulator)",
    "via_cube": "M[body <- int] via the cube (Stage I + variant 1)",
    "via_mount": "M[body <- int] via the mount (Stage I + variant 2)",
}


@dataclass
class BudgetMC:
    """Monte Carlo of one budget row (one variant) next to the budget model's total."""

    result: str
    variant: str
    quantity: str
    n_runs: int
    mc_xy: float  #: measured RMS error per axis X/Y (arcsec)
    mc_z: float  #: about the boresight
    predicted_xy: float  #: the solver's / propagated covariance, mean sigma over runs
    predicted_z: float
    nees: float | None  #: mean NEES (3 when the covariance is right); None for M[T3 <- int]
    model_xy: float | None  #: the budget model's total (what-ifs applied)
    model_z: float | None

    def as_json(self) -> dict:
        return asdict(self)


@dataclass
class BudgetStudy:
    n_runs: int
    seed: int
    params: dict  #: variant -> simulated parameters
    rows: list[BudgetMC]
    scans: dict  #: variant -> InternalFrameCase of the budget's scan
    rings: dict  #: variant -> InternalFrameCase of the same number of points on the FOV edge
    chains: dict  #: variant -> ChainStudy

    def row(self, result: str, variant: str) -> BudgetMC | None:
        return next((r for r in self.rows if r.result == result and r.variant == variant), None)


def budget_parameters(budget: B.Budget, variant: str) -> dict:
    """What the virtual stand needs from a budget (model values, what-ifs applied): scan points,
    step, repeats, field of view, one star direction, one theodolite pointing, the mounting
    frame realisation. Raises :class:`~staralign.core.budget.BudgetError` naming what is
    missing."""
    missing = [p for p in ("points", "repeats", "step_deg", "fov_deg") if p not in budget.params]
    missing += [r for r in ("star_direction", "theodolite", "mount_frame")
                if r not in budget.results]
    if missing:
        raise B.BudgetError("the virtual-stand Monte Carlo needs the parameters/results "
                            f"{', '.join(missing)} of the paper's budget")
    ev = B.evaluate(budget, variant, "model")
    for r in ("star_direction", "theodolite", "mount_frame"):
        if ev[r] is None:
            raise B.BudgetError(f"the Monte Carlo needs a value for {r!r}")
    points = int(round(budget.param("points", variant)))
    repeats = int(round(budget.param("repeats", variant)))
    if points < 5 or repeats < 1:
        raise B.BudgetError(f"the Monte Carlo needs points >= 5 and repeats >= 1 (got {points}, "
                            f"{repeats})")
    star, theo = ev["star_direction"].xy, ev["theodolite"].xy
    if not (star > 0 and theo > 0):
        raise B.BudgetError("the Monte Carlo needs positive star and theodolite sigmas")
    step, fov = budget.param("step_deg", variant), budget.param("fov_deg", variant)
    if not (0 < step < 45 and 0 < fov < 90):
        raise B.BudgetError(f"the Monte Carlo needs 0 < step_deg < 45 and 0 < fov_deg < 90 "
                            f"(got {step:g}, {fov:g})")
    if step >= fov / 2:
        raise B.BudgetError(f"the Monte Carlo: with step_deg={step:g} no scan node but the "
                            f"centre falls inside the {fov:g} deg field of view")
    mf = ev["mount_frame"]
    return {"points": points, "repeats": repeats, "step_deg": budget.param("step_deg", variant),
            "fov_deg": budget.param("fov_deg", variant), "star_sigma": star,
            "theodolite_sigma": theo, "mount_frame": (mf.xy, mf.z),
            "seat_interface": (mf.xy * SQRT2, mf.z * SQRT2)}


def budget_study(budget: B.Budget, n_runs: int, seed: int = 0,
                 variants: list[str] | None = None, edge_fill: float = 0.9) -> BudgetStudy:
    """Monte Carlo on the virtual stand for the budget's own parameters (per variant, what-ifs
    applied), side by side with the budget model: the internal-frame realisation (the
    budget's crosshair scan, and the same number of points on a ring at ``edge_fill`` of the
    field-of-view half-angle, the geometry the roll rule assumes) and the campaign of
    :func:`chain_study` (Table 4 links and Table 3 chains)."""
    if n_runs < 2:
        raise B.BudgetError("the Monte Carlo needs at least 2 runs")
    from staralign.core.solver import SolverError

    variants = list(variants or budget.variants)
    params = {v: budget_parameters(budget, v) for v in variants}
    try:
        return _budget_study(budget, n_runs, seed, params, edge_fill)
    except (SolverError, ValueError) as exc:
        if isinstance(exc, B.BudgetError):
            raise
        raise B.BudgetError(f"the virtual stand cannot run this scan: {exc}") from None


def _budget_study(budget, n_runs, seed, params, edge_fill) -> BudgetStudy:
    rows, scans, rings, chains = [], {}, {}, {}
    for v, p in params.items():
        params[v] = p
        model = B.evaluate(budget, v, "model")
        kw = {"star_sigma": p["star_sigma"], "theodolite_sigma": p["theodolite_sigma"],
              "repeats": p["repeats"]}
        scans[v] = sc = internal_frame_case(p["points"], p["step_deg"], p["fov_deg"], n_runs,
                                            seed, **kw)
        rings[v] = internal_frame_case(p["points"], p["step_deg"], p["fov_deg"], n_runs, seed,
                                       ring_deg=edge_fill * p["fov_deg"] / 2.0, **kw)
        chains[v] = st = chain_study(n_runs, seed, star_sigma=p["star_sigma"],
                                     theodolite_sigma=p["theodolite_sigma"],
                                     fov_deg=p["fov_deg"], points=p["points"],
                                     step_deg=p["step_deg"], interface_arcsec=p["seat_interface"],
                                     repeats=p["repeats"])

        def add(rid, xy, z, pxy, pz, nees, _v=v, _m=model):
            m = _m.get(rid)
            rows.append(BudgetMC(rid, _v, BUDGET_QUANTITIES[rid], n_runs, xy, z, pxy, pz, nees,
                                 None if m is None else m.xy, None if m is None else m.z))

        add("internal_frame", sc.mc_xy, sc.mc_z, sc.solver_xy, sc.solver_z, None)
        by_link = {}
        for ls in st.links:
            by_link.setdefault(ls.name, []).append(ls)
        for rid, name in (("cube_from_int", "M[cube <- int]"), ("mount_from_int",
                          "M[mount <- int]"), ("body_from_cube", "M[body <- cube]"),
                          ("body_from_mount", "M[body <- mount]")):
            ls = by_link.get(name)
            if ls:  # both instruments pooled (same design, independent draws)
                add(rid, _rms([x.mc_xy for x in ls]), _rms([x.mc_z for x in ls]),
                    _rms([x.predicted_xy for x in ls]), _rms([x.predicted_z for x in ls]),
                    float(np.mean([x.nees for x in ls])))
        for rid, kind in (("via_cube", "cube"), ("via_mount", "mount")):
            ps = [x for x in st.paths if x.path == kind]
            if ps:
                add(rid, _rms([x.mc_xy for x in ps]), _rms([x.mc_z for x in ps]),
                    _rms([x.predicted_xy for x in ps]), _rms([x.predicted_z for x in ps]),
                    float(np.mean([x.nees for x in ps])))
    return BudgetStudy(n_runs, seed, params, rows, scans, rings, chains)


def _rms(xs) -> float:
    return float(math.sqrt(np.mean(np.square(xs))))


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
    lines = [f"{'instr':6s} {'path':16s} {'MC':>15s} {'propagated':>15s} {'NEES':>5s} "
             f"{'budget T3':>15s}"]
    for p in st.paths:
        lines.append(f"{p.instrument:6s} {p.path:16s} {p.mc_xy:6.2f}\"/{p.mc_z:6.2f}\" "
                     f"{p.predicted_xy:6.2f}\"/{p.predicted_z:6.2f}\" {p.nees:5.2f} "
                     f"{p.budget_xy:6.2f}\"/{p.budget_z:6.2f}\"")
    for lk in st.links:
        lines.append(f"{lk.instrument:6s} {lk.name:16s} {lk.mc_xy:6.2f}\"/{lk.mc_z:6.2f}\" "
                     f"{lk.predicted_xy:6.2f}\"/{lk.predicted_z:6.2f}\" {lk.nees:5.2f}")
    lines.append(f"cube vs mount difference on unbiased data: mean chi2 "
                 f"{st.difference_chi2_mean:.2f} (3 expected), rejected at 1 %: "
                 f"{100 * st.difference_rejection_rate:.1f} % of runs")
    return "\n".join(lines)
