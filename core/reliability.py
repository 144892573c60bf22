"""Reliability of an adjusted session in the sense of geodetic network adjustment (Baarda).

For every reading component (a theodolite reading's Hz and V, a star vector's x and y across
its direction) of a session solved by :func:`staralign.core.solver.solve`:

* **redundancy number** ``r_i``: the diagonal of the redundancy matrix
  ``R = I - A (A^T P A)^-1 A^T P`` in the solver's linearisation at the solution, the direction
  unknowns of the scan points and sighting lines included (the solver eliminates them by the
  Schur complement; ``r_i`` is computed from the full inverse, blockwise). ``sum r_i`` is the
  number of degrees of freedom. ``r_i`` is the part of an error in reading ``i`` that shows in
  its own residual; ``r_i = 0``: the reading is not checked by any other, its residual is always
  zero and a blunder in it goes entirely into the result.
* **internal reliability**, the minimal detectable bias ``MDB_i = sigma_i delta0 / sqrt(r_i)``
  (in the reading's own units: the Hz circle, the V circle, the star vector across its
  direction), the smallest error the w-test finds with probability ``power``; ``delta0 =
  z(1 - alpha/2) + z(power)`` with ``alpha`` the w-test's two-sided size. The defaults are the
  solver's w-test (``|w| > 3.5``, so alpha = 4.65e-4) and power 0.80: delta0 = 4.34.
* **external reliability**: the change of every transition the session determines when reading
  ``i`` is off by its MDB, as the angle of the rotation change (arcsec). Also the bias-to-noise
  ratio ``delta0 sqrt((1 - r_i) / r_i)`` and the reading's **influence** on each transition,
  ``g^T C_t^-1 g`` with ``g`` the transition's change for a one-sigma error in the reading and
  ``C_t`` the transition's covariance (the readings' influences on one transition sum to 3).

A reading component with ``r_i <`` :data:`UNCONTROLLED_R` (0.1, as JAG3D and similar packages
flag it) is **uncontrolled**; a transition **rests on** it when its influence on the transition
is at least :data:`RESTS_ON_INFLUENCE` (a blunder of about 30 sigma in such a reading moves the
transition by its own sigma, undetected). :func:`assess` never calls a session fine while a
transition rests on an uncontrolled reading, nor with outliers, a failed global test, a failed
face-angle check or an inconsistent cube calibration.

Qt-free; numbers in radians inside, arcseconds in the results.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .rotations import ARCSEC, align_vectors
from .solver import OUTLIER_W, Solution
from .stats import normal_cdf, normal_quantile

#: power of the w-test the minimal detectable biases are computed for
POWER = 0.80
#: two-sided size of the solver's w-test (|w| > OUTLIER_W = 3.5): 4.65e-4
ALPHA = 2.0 * normal_cdf(-OUTLIER_W)
#: a reading component with a redundancy number below this is uncontrolled
UNCONTROLLED_R = 0.1
#: a transition rests on a reading whose influence on it is at least this
RESTS_ON_INFLUENCE = 1e-3
#: global test: a session whose chi-square has p below this (too large) or above 1 - this
#: (too small: copied readings, sigmas too pessimistic) is not fine
GLOBAL_ALPHA = 0.001
#: redundancy numbers below this have no MDB (``None``: infinite)
_R_ZERO = 1e-9


def delta0(alpha: float = ALPHA, power: float = POWER) -> float:
    """Non-centrality of the w-test: ``z(1 - alpha/2) + z(power)``."""
    if not (0.0 < alpha < 1.0 and 0.0 < power < 1.0):
        raise ValueError(f"alpha and power must be in (0, 1), got {alpha!r}, {power!r}")
    return normal_quantile(1.0 - alpha / 2.0) + normal_quantile(power)


def transition_name(src: str, dst: str) -> str:
    return f"M[{dst} <- {src}]"


@dataclass
class ReadingReliability:
    """One component of one reading."""

    observation: int  #: index in the session's (file's) observations
    type: str  #: autocollimation, sighting, star
    part: str  #: theodolite or tracker
    quantity: str  #: Hz, V (theodolite) or x, y (star vector across its direction)
    theodolite: str
    circle: str
    target: str  #: "FRAME FACE", the sighted theodolite, or "INSTRUMENT point N"
    frame: str | None
    face: str | None
    instrument: str | None
    point: int | None
    repeat: int | None
    sigma_arcsec: float  #: a-priori sigma of the reading component (own units)
    redundancy: float
    residual_arcsec: float  #: measured minus adjusted (own units)
    w: float | None  #: normalised residual; None when uncontrolled (no test possible)
    mdb_arcsec: float | None  #: None: not detectable at all (r = 0)
    bnr: float | None  #: bias-to-noise ratio delta0 sqrt((1 - r) / r)
    #: per transition name ``M[to <- from]``: rotation change (arcsec) for an error of the MDB
    effect_arcsec: dict[str, float | None]
    #: per transition: the reading's influence g^T C_t^-1 g (sums to 3 over the readings)
    influence: dict[str, float]
    controlled: bool
    rests_on: list[str]  #: transitions that rest on this reading while it is uncontrolled

    @property
    def label(self) -> str:
        rep = f", repeat {self.repeat}" if self.repeat is not None else ""
        who = self.theodolite if self.part == "theodolite" else f"{self.instrument} tracker"
        return (f"observations[{self.observation}] {who} {self.type} {self.target}, circle "
                f"{self.circle}{rep}: {self.quantity}")

    def to_dict(self) -> dict:
        return {"observation": self.observation, "type": self.type, "part": self.part,
                "quantity": self.quantity, "theodolite": self.theodolite,
                "circle": self.circle, "target": self.target, "frame": self.frame,
                "face": self.face, "instrument": self.instrument, "point": self.point,
                "repeat": self.repeat, "label": self.label,
                "sigma_arcsec": self.sigma_arcsec, "redundancy": self.redundancy,
                "residual_arcsec": self.residual_arcsec, "w": self.w,
                "mdb_arcsec": self.mdb_arcsec, "bnr": self.bnr,
                "effect_arcsec": dict(self.effect_arcsec), "influence": dict(self.influence),
                "controlled": self.controlled, "rests_on": list(self.rests_on)}


@dataclass
class TransitionReliability:
    """External reliability of one transition."""

    name: str
    src: str
    dst: str
    #: largest rotation change an undetected error (of the MDB) in one controlled reading gives
    max_effect_arcsec: float | None
    max_effect_observation: int | None
    max_effect_label: str | None
    #: labels of the uncontrolled readings the transition rests on
    uncontrolled: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"name": self.name, "from": self.src, "to": self.dst,
                "max_effect_arcsec": self.max_effect_arcsec,
                "max_effect_observation": self.max_effect_observation,
                "max_effect_label": self.max_effect_label, "uncontrolled": list(self.uncontrolled)}


@dataclass
class Reliability:
    alpha: float
    power: float
    delta0: float
    threshold: float  #: UNCONTROLLED_R used
    dof: int
    readings: list[ReadingReliability]
    transitions: list[TransitionReliability]
    #: pairs of autocollimated faces whose labels could be swapped without any reading
    #: showing it (the swapped calibrated normals are a rotation of the true ones: always so
    #: for a frame seen on two faces only, and for two parallel faces); a design note, not a
    #: reason to call the session not fine (see :func:`label_swaps`)
    label_swaps: list[str] = field(default_factory=list)

    @property
    def redundancy_sum(self) -> float:
        return float(sum(x.redundancy for x in self.readings))

    @property
    def uncontrolled(self) -> list[ReadingReliability]:
        return [x for x in self.readings if not x.controlled]

    def reading(self, observation: int, quantity: str) -> ReadingReliability:
        for x in self.readings:
            if x.observation == observation and x.quantity == quantity:
                return x
        raise KeyError(f"no reading component observations[{observation}] {quantity}")

    def classes(self, transition: str | None = None) -> list[dict]:
        """Per class of reading (type, part, quantity): how many, the smallest redundancy, the
        largest MDB and the largest effect of an MDB on ``transition`` (default: on any)."""
        groups: dict[tuple, list[ReadingReliability]] = {}
        for x in self.readings:
            groups.setdefault((x.type, x.part, x.quantity), []).append(x)
        out = []
        for (typ, part, qty), xs in groups.items():
            mdb = [x.mdb_arcsec for x in xs]
            eff = []
            for x in xs:
                vals = ([x.effect_arcsec.get(transition)] if transition
                        else list(x.effect_arcsec.values()))
                eff.extend(vals)
            out.append({"type": typ, "part": part, "quantity": qty, "n": len(xs),
                        "min_redundancy": min(x.redundancy for x in xs),
                        "uncontrolled": sum(not x.controlled for x in xs),
                        "max_mdb_arcsec": None if None in mdb else max(mdb),
                        "max_effect_arcsec": None if (not eff or None in eff) else max(eff),
                        "transition": transition})
        return out

    def to_dict(self) -> dict:
        return {"alpha": self.alpha, "power": self.power, "delta0": self.delta0,
                "uncontrolled_below": self.threshold, "rests_on_influence": RESTS_ON_INFLUENCE,
                "dof": self.dof, "redundancy_sum": self.redundancy_sum,
                "readings": [x.to_dict() for x in self.readings],
                "transitions": [t.to_dict() for t in self.transitions],
                "label_swaps": list(self.label_swaps)}


#: a face-label swap whose swapped normals fit the calibrated ones by a rotation to within
#: this (rad, largest misfit) is undetectable
_SWAP_FIT = 1e-3


def label_swaps(session) -> list[str]:
    """Pairs of autocollimated faces of one frame that could have their labels swapped (between
    the theodolites reading them) with no reading showing it: the observed directions then
    match the calibrated normals with the two exchanged up to a rotation (to within
    :data:`_SWAP_FIT`), so the adjustment fits a turned frame exactly. With two faces this is
    always so; a third, non-parallel face makes a swap a gross misfit."""
    frames = {f.id: f for f in session.frames}
    seen: dict[str, dict[str, set]] = {}
    for o in session.observations:
        if o.type == "autocollimation" and o.frame in frames:
            seen.setdefault(o.frame, {}).setdefault(o.face, set()).add(o.theodolite)
    out = []
    for fid, faces in seen.items():
        names = sorted(faces)
        try:
            ns = {f: np.asarray(frames[fid].normal(f), float) for f in names}
        except KeyError:
            continue
        ns = {f: n / np.linalg.norm(n) for f, n in ns.items()}
        A = np.array([ns[f] for f in names])
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                B = A.copy()
                B[[i, j]] = B[[j, i]]
                r = align_vectors(B, A)
                mis = np.linalg.norm(A @ r.T - B, axis=1).max()
                if mis < _SWAP_FIT and np.linalg.norm(A[i] - A[j]) > _SWAP_FIT:
                    who = "/".join(sorted(faces[names[i]])), "/".join(sorted(faces[names[j]]))
                    out.append(f"{fid}: faces {names[i]} ({who[0]}) and {names[j]} ({who[1]}) "
                               f"could be swapped undetected")
    return out


def _target(o) -> str:
    if o.type == "autocollimation":
        return f"{o.frame} {o.face}"
    if o.type == "sighting":
        return str(o.target)
    return f"{o.instrument} point {o.point}"


def analyse(solution: Solution, *, alpha: float = ALPHA, power: float = POWER,
            threshold: float = UNCONTROLLED_R) -> Reliability:
    """Redundancy numbers, minimal detectable biases and their effect on every transition of
    ``solution`` (see the module docstring)."""
    lin = solution._lin
    if not lin:
        raise ValueError("the solution carries no linearisation (not made by solver.solve)")
    d0 = delta0(alpha, power)
    st = solution._state
    session = lin["session"]
    Jg, Jl, lk, Li, Ngl = lin["Jg"], lin["Jl"], lin["lk"], lin["Li"], lin["Ngl"]
    C = st.cov
    K, _, ng = Jg.shape
    # a reading's row with its direction unknown eliminated: J_g - N_gl N_ll^-1 J_l
    Jr = Jg.copy()
    has = lk >= 0
    if has.any():
        X = np.einsum("lga,lab->lgb", Ngl, Li)
        Jr[has] -= np.einsum("kgb,kab->kag", X[lk[has]], Jl[has])
    Jr = Jr.reshape(2 * K, ng)
    G = Jr @ C  # change of the globals per unit (whitened) error, up to sign
    trans = solution.transitions
    names = [transition_name(t.src, t.dst) for t in trans]
    rows_t = []
    for t in trans:
        Sa, Pa = st.node(t.src)
        Sb, Pb = st.node(t.dst)
        rows_t.append(Pa - (Sb.T @ Sa).T @ Pb)
    nt = len(trans)
    if nt:
        Tj = np.stack(rows_t)  # (nt, 3, ng)
        g = np.einsum("tag,kg->kta", Tj, G)  # (2K, nt, 3) rad per unit whitened error
        covs = np.einsum("tag,gh,tbh->tab", Tj, C, Tj)
        infl = np.einsum("kta,tab,ktb->kt", g, np.linalg.pinv(covs, hermitian=True), g)
        gnorm = np.linalg.norm(g, axis=2)
    else:
        infl = gnorm = np.zeros((2 * K, 0))
    q = lin["redundancy"].reshape(-1)
    w = lin["w"].reshape(-1)
    sig = np.repeat(lin["sig"], 2)
    gain = lin["gain"].reshape(-1)
    res = lin["residual_arcsec"].reshape(-1)
    out = []
    for j in range(2 * K):
        part_j, comp = divmod(j, 2)
        k = int(lin["k"][part_j])
        o = session.observations[k]
        part = lin["part"][part_j]
        qty = ("Hz", "V")[comp] if part == "theodolite" else ("x", "y")[comp]
        r = float(min(max(q[j], 0.0), 1.0))
        s_own = float(sig[j] / gain[j] / ARCSEC) if gain[j] > 0 else math.inf
        controlled = r >= threshold
        if r > _R_ZERO:
            mw = d0 / math.sqrt(r)
            mdb = s_own * mw
            bnr = d0 * math.sqrt(max(1.0 - r, 0.0) / r)
            eff = {n: float(gnorm[j, i] * mw / ARCSEC) for i, n in enumerate(names)}
        else:
            mdb = bnr = None
            eff = {n: None for n in names}
        inf_j = {n: float(max(infl[j, i], 0.0)) for i, n in enumerate(names)}
        rests = [n for n in names if inf_j[n] >= RESTS_ON_INFLUENCE] if not controlled else []
        out.append(ReadingReliability(
            k, o.type, part, qty, o.theodolite, o.circle, _target(o), o.frame, o.face,
            o.instrument, o.point, o.repeat, s_own, r,
            float(res[j] / gain[j]) if gain[j] > 0 else float(res[j]),
            float(w[j]) if controlled else None, mdb if mdb is None or math.isfinite(mdb)
            else None, bnr, eff, inf_j, controlled, rests))
    out.sort(key=lambda x: (x.observation, x.part != "theodolite", x.quantity not in ("Hz", "x")))
    tr = []
    for t, n in zip(trans, names, strict=True):
        best = None
        for x in out:
            e = x.effect_arcsec.get(n)
            if x.controlled and e is not None and (best is None or e > best[0]):
                best = (e, x)
        tr.append(TransitionReliability(
            n, t.src, t.dst, None if best is None else best[0],
            None if best is None else best[1].observation,
            None if best is None else best[1].label,
            [x.label for x in out if n in x.rests_on]))
    return Reliability(float(alpha), float(power), d0, float(threshold), int(solution.dof),
                       out, tr, label_swaps(session))


@dataclass
class Assessment:
    """Whether a solved session can be called fine, and every reason it cannot."""

    fine: bool
    problems: list[str]
    reliability: Reliability

    def to_dict(self) -> dict:
        return {"fine": self.fine, "problems": list(self.problems)}

    def report_lines(self) -> list[str]:
        """The reliability part of a text report (as ``staralign solve`` prints it): the
        redundancy numbers, MDBs per class of reading, the worst undetected MDB's effect per
        transition, the uncontrolled readings by name, face labels the readings cannot check,
        and the verdict."""
        rel, verdict = self.reliability, self
        out = []
        rs = [x.redundancy for x in rel.readings]
        out.append(f"reliability: {len(rs)} reading components, redundancy numbers "
                   f"{min(rs):.2f} to {max(rs):.2f} (sum {rel.redundancy_sum:.2f} = "
                   f"{rel.dof} dof); MDB for alpha = {rel.alpha:.2g} (the w-test |w| > "
                   f"{OUTLIER_W:g}: alpha {ALPHA:.2g}), power {rel.power:.2f}, "
                   f"delta0 = {rel.delta0:.2f}")
        for c in rel.classes():
            mdb = "none detectable" if c["max_mdb_arcsec"] is None else (
                f"largest MDB {c['max_mdb_arcsec']:.1f}\"")
            part = " tracker" if c["part"] == "tracker" else ""
            out.append(f"  {c['type']}{part} {c['quantity']}: {c['n']}, smallest r "
                       f"{c['min_redundancy']:.2f}, {mdb}"
                       + (f", {c['uncontrolled']} uncontrolled" if c["uncontrolled"] else ""))
        for t in rel.transitions:
            if t.max_effect_arcsec is not None:
                out.append(f"  {t.name}: an undetected error of one MDB moves it by up to "
                           f"{t.max_effect_arcsec:.1f}\" ({t.max_effect_label})")
        unc = rel.uncontrolled
        if unc:
            out.append(f"uncontrolled readings (redundancy < {rel.threshold:g}; a blunder in them "
                       f"is not detectable and goes into the result):")
            for x in unc:
                rest = f"; {', '.join(x.rests_on)} rest(s) on it" if x.rests_on else ""
                out.append(f"  {x.label} (r = {x.redundancy:.2f}{rest})")
        else:
            out.append(f"no uncontrolled readings (every redundancy number >= {rel.threshold:g})")
        for w in rel.label_swaps:
            out.append(f"note: face labels not checked by the readings: {w}")
        if verdict.fine:
            out.append("session: fine")
        else:
            out.append("session: NOT fine:")
            out.extend(f"  {p}" for p in verdict.problems)
        return out


def assess(session, solution: Solution, reliability: Reliability | None = None,
           face_angles=None) -> Assessment:
    """The verdict on a solved session: fine only with no outlier, the global test passed
    both ways (p between :data:`GLOBAL_ALPHA` and 1 - it), no transition resting on an
    uncontrolled reading, every face-angle check ok, no inconsistent cube calibration
    (:attr:`Solution.geometry_warnings`) and a converged adjustment. ``face_angles``: the
    :func:`staralign.core.solver.face_angle_checks` (computed when omitted)."""
    from .solver import face_angle_checks

    rel = reliability if reliability is not None else analyse(solution)
    problems = []
    for r in solution.outliers:
        problems.append(f"outlier: observations[{r.observation}] {r.part} ({r.type}) "
                        f"w = {max(r.normalised, key=abs):+.2f}")
    if solution.dof > 0:
        p = solution.p_value
        if p < GLOBAL_ALPHA:
            problems.append(f"global test failed: chi2 = {solution.chi2:.1f} for "
                            f"{solution.dof} dof (p = {p:.2g}): readings worse than their "
                            f"sigmas, or a blunder")
        elif p > 1.0 - GLOBAL_ALPHA:
            problems.append(f"global test failed: chi2 = {solution.chi2:.1f} for "
                            f"{solution.dof} dof is too small (p = {p:.4f}): copied readings "
                            f"or sigmas too pessimistic")
    for t in rel.transitions:
        if t.uncontrolled:
            more = f" and {len(t.uncontrolled) - 3} more" if len(t.uncontrolled) > 3 else ""
            problems.append(f"{t.name} rests on {len(t.uncontrolled)} uncontrolled reading"
                            f"{'s' if len(t.uncontrolled) > 1 else ''} (redundancy < "
                            f"{rel.threshold:g}: a blunder there is not detectable): "
                            + "; ".join(t.uncontrolled[:3]) + more)
    if face_angles is None:
        try:
            face_angles = face_angle_checks(session, solution)
        except (ValueError, KeyError):
            face_angles = []
    for f in face_angles:
        if not f.check.ok:
            problems.append(f"face angle {f.frame} {f.check.faces[0]}/{f.check.faces[1]} off "
                            f"by {f.check.difference_arcsec:+.1f}\" (beyond 3 sigma)")
    problems.extend(solution.geometry_warnings)
    problems.extend(w for w in solution.warnings if w.startswith("Gauss-Newton did not"))
    return Assessment(not problems, problems, rel)
