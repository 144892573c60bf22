"""Stage II: joint calibration on the spacecraft, and the chains ``M[body <- internal]``.

Seed brief sections 3 and 5. Two variants, each a session solved with the session solver
(:func:`staralign.core.solver.solve`); on the virtual stand their sessions are simulated by
:mod:`staralign.sim.stage2`:

* **Variant 1, after mounting** (:func:`staralign.sim.stage2.variant1_layout`):
  autocollimation of every installed instrument's cube (``st1.cube``, ``st2.cube``) and of the
  spacecraft cube ``sc.cube``, with two theodolites leap-frogging over two stations. A
  theodolite moved to a new station is a new theodolite of the session (``T1@S1``,
  ``T1@S2``); the stations are linked by mutual sightings (``T1@S1<->T2@S1``, then T1 moves:
  ``T2@S1<->T1@S2``, then T2 moves: ``T1@S2<->T2@S2``). Result: ``M[sc.cube <- cube_i]`` with
  their joint covariance, hence ``M[body <- cube]`` and ``M[cube2 <- cube1]``.
* **Variant 2, before mounting** (:func:`staralign.sim.stage2.variant2_layouts`):
  mounting-seat simulators ``simK`` carrying cubes ``simK.cube`` sit on the instruments' seats.
  Each simulator is calibrated first like op 1 of Table 2 (its cube, a plane-parallel mirror on
  its mounting plane realising mount ``+Z`` and a pattern-ruler mirror on its class pins
  realising mount ``-X``): ``M[simK.cube <- simK.mount]``. On the spacecraft the simulators'
  cubes are linked to ``sc.cube`` as in variant 1: ``M[sc.cube <- simK.cube]``, hence
  ``M[body <- mount]`` and ``M[mount2 <- mount1]``.

The body frame ``body`` is realised by ``sc.cube`` through a calibrated matrix
``M[body <- sc.cube]`` (stored in the session's ``meta["body"]``; exact unless a sigma is given).
The seat simulator's mounting frame *is* the instrument's mounting frame on that seat
(``meta["seats"]``: instrument -> simulator), up to an optional interface error (the paper's
"mounting frame realised", 7"/28", Table 5).

Chains (:func:`chains`): with Stage I results ``M[cube <- int]``, ``M[mount <- int]`` (and their
joint covariance: they share the internal-frame realisation of one session), every instrument's
``M[body <- int]`` through the cube path and through the mount path, side by side, with sigmas
and the chi-square test of their difference. Every measured quantity enters as a
:class:`LinkGroup`: the transitions estimated by one adjustment together with their *joint*
covariance, so correlations inside a session are carried; different groups are independent.
Propagation is first order and analytic: for a path product ``M = A_n ... A_1`` the error in
the path's source axes is ``sum_j P_j^T delta_j`` with ``P_j = A_{j-1} ... A_1`` and
``delta_j`` the link error (``e`` walking a link forward, ``-M_link e`` backward).
"""
from __future__ import annotations

import json
import math
import pathlib
from collections import deque
from dataclasses import dataclass, field, replace

import numpy as np

from . import obsfile
from .rotations import ARCSEC, RotationMatrixError, matrix_to_rotvec, rotvec_to_matrix
from .stats import chi2_sf
from .transition import Transition, TransitionError, rotation_error

BODY = "body"
SC_CUBE = "sc.cube"
PLANE_FACE = "+Z"   #: plane-parallel mirror on the mounting plane: mount +Z
RULER_FACE = "-X"   #: pattern-ruler mirror on the class pins: mount -X
CUBE_FACES = tuple(obsfile.IDEAL_CUBE_FACES)
RESULTS_FORMAT = "staralign.stage1-results"
#: the two paths are called consistent when the chi-square p-value is at least this
ALPHA = 0.01


class Stage2Error(ValueError):
    """Inputs that do not give the chains asked for; the message says what is missing."""


def _lst(m) -> list:
    return [[float(x) for x in r] for r in np.asarray(m)]


def _log(m) -> np.ndarray:
    return matrix_to_rotvec(np.asarray(m, float))


def _exp(v) -> np.ndarray:
    return rotvec_to_matrix(np.asarray(v, float))


# --------------------------------------------------------------------------- links

@dataclass
class Link:
    """One measured transition of a :class:`LinkGroup`: ``transition`` is ``M[dst <- src]``
    with its marginal covariance (src axes, the group's diagonal block, set by the group)."""

    transition: Transition

    @property
    def src(self) -> str:
        return self.transition.src

    @property
    def dst(self) -> str:
        return self.transition.dst

    @property
    def matrix(self) -> np.ndarray:
        return self.transition.matrix


def link(src: str, dst: str, matrix, what: str = "link") -> Link:
    """A :class:`Link` ``M[dst <- src]`` (its covariance comes from its group); a matrix that
    is not a rotation is a :class:`Stage2Error` naming ``what``."""
    try:
        return Link(Transition(src, dst, matrix))
    except (TransitionError, RotationMatrixError) as exc:
        raise Stage2Error(f"{what}: {exc}") from None


@dataclass
class LinkGroup:
    """Transitions estimated together, with their joint covariance ``cov`` (3k x 3k, rad^2,
    block j in the axes of ``links[j].src``). Different groups are independent. Each link's
    :class:`~staralign.core.transition.Transition` carries its block of ``cov``."""

    name: str
    kind: str  #: "stage1", "stage2", "body", "seat", "seatcal"
    links: list[Link]
    cov: np.ndarray
    notes: list[str] = field(default_factory=list)

    def __post_init__(self):
        n = 3 * len(self.links)
        self.cov = np.array(self.cov, dtype=float)
        if self.cov.shape != (n, n):
            raise Stage2Error(f"link group {self.name!r}: covariance must be {n}x{n}, got "
                              f"{'x'.join(map(str, self.cov.shape))}")
        for k, lk in enumerate(self.links):
            lk.transition = replace(lk.transition, cov=self.cov[3 * k:3 * k + 3, 3 * k:3 * k + 3],
                                    axes=lk.src)

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind,
                "links": [{"from": lk.src, "to": lk.dst, "matrix": _lst(lk.matrix)}
                          for lk in self.links],
                "cov_rad2": _lst(self.cov), "notes": list(self.notes)}

    @classmethod
    def from_dict(cls, d: dict) -> LinkGroup:
        name = d["name"]
        links = [link(x["from"], x["to"], x["matrix"], f"link group {name!r} link {k}")
                 for k, x in enumerate(d["links"])]
        return cls(name, d["kind"], links, d["cov_rad2"], list(d.get("notes", [])))


class Network:
    """All link groups of a campaign; paths through them with correlated propagation."""

    def __init__(self, groups=()):
        self.groups: list[LinkGroup] = []
        for g in groups:
            self.add(g)

    def add(self, g: LinkGroup) -> LinkGroup:
        """Add a group; a body or seat statement already present (several sessions repeat
        the same metadata) is not added twice."""
        if g.kind in ("body", "seat", "seatcal"):
            key = [(lk.src, lk.dst) for lk in g.links]
            for h in self.groups:
                if h.kind == g.kind and [(lk.src, lk.dst) for lk in h.links] == key:
                    return h
        self.groups.append(g)
        return g

    def _index(self):
        out, adj, k = [], {}, 0
        for g in self.groups:
            for lk in g.links:
                out.append(lk)
                adj.setdefault(lk.src, []).append((lk.dst, k, True))
                adj.setdefault(lk.dst, []).append((lk.src, k, False))
                k += 1
        return out, adj

    def frames(self) -> list[str]:
        return sorted(self._index()[1])

    def covariance(self) -> np.ndarray:
        """Block-diagonal covariance of every link's error (3 per link, in group order)."""
        n = sum(len(g.links) for g in self.groups)
        c = np.zeros((3 * n, 3 * n))
        k = 0
        for g in self.groups:
            m = 3 * len(g.links)
            c[k:k + m, k:k + m] = g.cov
            k += m
        return c

    def find_path(self, a: str, b: str, exclude=()) -> list[str] | None:
        """Fewest-links path of frame names from ``a`` to ``b`` avoiding ``exclude``."""
        _, adj = self._index()
        if a not in adj:
            return None
        prev = {a: None}
        q = deque([a])
        while q:
            u = q.popleft()
            if u == b:
                break
            for v, _, _ in adj.get(u, []):
                if v not in prev and v not in exclude:
                    prev[v] = u
                    q.append(v)
        if b not in prev:
            return None
        path = [b]
        while prev[path[-1]] is not None:
            path.append(prev[path[-1]])
        return path[::-1]

    def compose(self, path: list[str]) -> tuple[np.ndarray, np.ndarray]:
        """``(M[path[-1] <- path[0]], J)``: the product along ``path`` and the Jacobian of its
        error (``path[0]`` axes) with respect to every link error (see the module docstring).
        Between two consecutive frames the first link found is used."""
        links, adj = self._index()
        J = np.zeros((3, 3 * len(links)))
        P = np.eye(3)  # M[current <- path[0]]
        for u, v in zip(path[:-1], path[1:], strict=True):
            step = next(((k, fwd) for w, k, fwd in adj.get(u, []) if w == v), None)
            if step is None:
                raise Stage2Error(f"no measured link between {u!r} and {v!r}")
            k, fwd = step
            m = links[k].matrix
            J[:, 3 * k:3 * k + 3] += P.T @ (np.eye(3) if fwd else -m)
            P = (m if fwd else m.T) @ P
        return P, J

    def transition(self, path: list[str], covariance: np.ndarray | None = None) -> Transition:
        """``M[path[-1] <- path[0]]`` along ``path``, covariance in ``path[0]`` axes (the
        correlations between links carried); ``covariance``: :meth:`covariance`, if at hand."""
        m, j = self.compose(path)
        c = j @ (self.covariance() if covariance is None else covariance) @ j.T
        return Transition(path[0], path[-1], m, c, path[0], {"path": list(path)})

    def bias(self, src: str, dst: str, rotvec_src) -> None:
        """Corrupt the first link ``src -> dst`` by ``exp(rotvec)`` in its src axes (tests)."""
        for g in self.groups:
            for lk in g.links:
                t = lk.transition
                if (lk.src, lk.dst) == (src, dst):
                    lk.transition = replace(t, matrix=t.matrix @ _exp(rotvec_src))
                    return
                if (lk.src, lk.dst) == (dst, src):  # error in the other end's axes
                    lk.transition = replace(t, matrix=_exp(rotvec_src) @ t.matrix)
                    return
        raise Stage2Error(f"no link {src!r} -> {dst!r}")

    def to_dict(self) -> dict:
        return {"format": "staralign.link-network", "version": 1,
                "groups": [g.to_dict() for g in self.groups]}


# --------------------------------------------------------------------------- from sessions

def _solve(session: obsfile.Session):
    from .solver import solve
    return solve(session)


def _owner(frame: str, prefixes: set[str]) -> str | None:
    """The instrument ``frame`` belongs to (``st1`` for ``st1.cube``), ``None`` for stand
    equipment (``bracket.cube``)."""
    head = frame.split(".", 1)[0]
    return head if "." in frame and head in prefixes else None


def session_group(session: obsfile.Session, solution=None, name: str = "",
                  kind: str = "stage1") -> LinkGroup | None:
    """Every frame the session's adjustment determines, as one group: a star of links from a
    root frame (a frame of the stand's equipment such as ``bracket.cube`` when there is one,
    else the first instrument's internal frame, else the first frame) to every other frame,
    with their joint covariance. ``None`` when fewer than two frames are determined."""
    sol = solution if solution is not None else _solve(session)
    fr = list(sol.frames())
    if len(fr) < 2:
        return None
    prefixes = {i.id for i in session.instruments} | {
        f.id[: -len(".internal")] for f in session.frames if f.id.endswith(".internal")}
    stand = [f for f in fr if _owner(f, prefixes) is None]
    internal = [i.frame for i in session.instruments if i.frame in fr]
    root = (stand or internal or fr)[0]
    pairs = [(f, root) for f in fr if f != root]
    cov = sol.joint_covariance(pairs)
    return LinkGroup(name or session.meta.get("stand", "session"), kind,
                     [Link(sol.transition(a, b)) for a, b in pairs], 0.5 * (cov + cov.T),
                     [f"solver chi2 {sol.chi2:.1f} / {sol.dof} dof"])


def _session_name(session: obsfile.Session, k: int) -> str:
    sid, op = session.meta.get("session_id"), session.meta.get("operation")
    if sid is not None:
        return f"session {sid}" + (f" ({op})" if op else "")
    return f"Stage I session #{k + 1}"


def stage1_groups(session, solution=None, name: str = "") -> list[LinkGroup]:
    """Solve Stage I sessions (one :class:`obsfile.Session` or a list of them: one session
    with every frame, or the separate op 1, op 2a and op 2b sessions of one stand) and return,
    for every instrument ``X`` whose internal frame ``X.internal`` is determined, its
    ``M[X.cube <- int]`` and ``M[X.mount <- int]`` as one group with their joint covariance
    (a session shared by several instruments, such as the op 1 of the bracket, correlates
    them). Frames named ``<instrument>.<something>`` belong to the instrument; other frames
    (``bracket.cube``) are the stand's and only carry the links between sessions:
    ``M[mount <- int]`` is taken by the path that avoids the instrument cube (op 3:
    ``M[bracket.cube <- mount]^T M[bracket.cube <- int]``) and ``M[cube <- int]`` by the
    path that avoids the mount (op 2a, or op 2b's two links), so the cube and mount chains
    share no Stage I link. ``solution``: the solved single session, if at hand."""
    sessions = [session] if isinstance(session, obsfile.Session) else list(session)
    if solution is not None and len(sessions) != 1:
        raise Stage2Error("a solution can only be given with a single Stage I session")
    raw = Network()
    names = []
    for k, s in enumerate(sessions):
        g = session_group(s, solution, name=_session_name(s, k))
        if g is not None:
            raw.add(g)
            names.append(g.name)
    if not raw.groups:
        return []
    internals = sorted(f for f in raw.frames() if f.endswith(".internal"))
    C = raw.covariance()
    links, rows, notes = [], [], []
    for internal in internals:
        inst = internal[: -len(".internal")]
        cube, mount = f"{inst}.cube", f"{inst}.mount"
        for target, other in ((cube, mount), (mount, cube)):
            path = raw.find_path(internal, target, exclude={other})
            if path is None:
                continue
            m, j = raw.compose(path)
            links.append(Link(Transition(internal, target, m)))
            rows.append(j)
            if len(path) > 2:
                notes.append(f"M[{target} <- {internal}] by {' -> '.join(path)}")
    if not links:
        return []
    jac = np.vstack(rows)
    cov = jac @ C @ jac.T
    gname = name or ("stage I " + ", ".join(i[: -len(".internal")] for i in internals)
                     + (f" ({'; '.join(names)})" if len(sessions) > 1 else ""))
    for g in raw.groups:
        notes += [f"{g.name}: {n}" for n in g.notes]
    return [LinkGroup(gname, "stage1", links, 0.5 * (cov + cov.T), notes)]


def stage2_groups(session: obsfile.Session, solution=None, name: str = "",
                  interface_arcsec: tuple[float, float] = (0.0, 0.0)) -> list[LinkGroup]:
    """Solve a Stage II session (no stars) and return its transitions as one group (a star of
    links from every observed frame to ``sc.cube`` or the first frame, joint covariance), plus
    the body link from ``meta["body"]`` and the seat links from ``meta["seats"]``."""
    sol = solution if solution is not None else _solve(session)
    fr = sol.frames()
    root = SC_CUBE if SC_CUBE in fr else fr[0]
    pairs = [(f, root) for f in fr if f != root]
    groups = []
    label = name or session.meta.get("stand", "stage II session")
    if pairs:
        links = [Link(sol.transition(a, b)) for a, b in pairs]
        cov = sol.joint_covariance(pairs)
        groups.append(LinkGroup(label, "stage2", links, 0.5 * (cov + cov.T),
                                [f"solver chi2 {sol.chi2:.1f} / {sol.dof} dof"]))
    groups += meta_groups(session.meta, interface_arcsec)
    return groups


def _sigma3(value, what: str) -> np.ndarray:
    """A 1-sigma given as one number (every axis) or ``[x, y, z]`` arcsec, in rad."""
    v = np.atleast_1d(np.asarray(value, dtype=float))
    if v.shape == (1,):
        v = np.repeat(v, 3)
    if v.shape != (3,) or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise Stage2Error(f"{what}: expected a sigma in arcsec (a number >= 0 or three of "
                          f"them), got {value!r}")
    return v * ARCSEC


def _seat_calibration(inst: str, sim_id: str, d: dict) -> LinkGroup | None:
    """The calibration ``M[sim.cube <- sim.mount]`` of a seat simulator stated in
    ``meta["seats"][inst]`` (``M_cube_from_mount`` with ``sigma_arcsec`` or ``cov_rad2`` in
    mount axes), or ``None`` when none is stated."""
    if d.get("M_cube_from_mount") is None:
        return None
    what = f"seats.{inst}"
    lk = link(f"{sim_id}.mount", f"{sim_id}.cube", d["M_cube_from_mount"],
              f"{what}.M_cube_from_mount")
    if d.get("cov_rad2") is not None:
        try:
            cov = np.array(d["cov_rad2"], dtype=float)
        except (TypeError, ValueError):
            cov = None
        if cov is None or cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
            raise Stage2Error(f"{what}.cov_rad2: expected a 3x3 covariance in rad^2")
    elif d.get("sigma_arcsec") is not None:
        cov = np.diag(_sigma3(d["sigma_arcsec"], f"{what}.sigma_arcsec") ** 2)
    else:
        raise Stage2Error(f"{what}: the calibration M_cube_from_mount of seat simulator "
                          f"{sim_id} needs its sigma_arcsec or cov_rad2")
    src = f" ({d['calibrated_by']})" if d.get("calibrated_by") else ""
    return LinkGroup(f"calibration of seat simulator {sim_id}", "seatcal", [lk], cov,
                     [f"M[{sim_id}.cube <- {sim_id}.mount] stated in the stand profile{src}"])


def seat_simulators(meta: dict) -> dict[str, str]:
    """``meta["seats"]`` as instrument -> seat simulator id (either form of the entries)."""
    out = {}
    for inst, s in (meta.get("seats") or {}).items():
        sim_id = s.get("simulator") if isinstance(s, dict) else s
        if inst is not None and isinstance(sim_id, str) and sim_id:
            out[str(inst)] = sim_id
    return out


def meta_groups(meta: dict, interface_arcsec=(0.0, 0.0)) -> list[LinkGroup]:
    """The body link (``meta["body"]``), the seat links (``meta["seats"]``: instrument ->
    simulator, ``sim.mount`` = ``instrument.mount``) and the seat simulators' stated
    calibrations (``meta["seats"][inst]`` as ``{"simulator": sim, "M_cube_from_mount": M,
    "sigma_arcsec": s}``) of a Stage II session's metadata."""
    out = []
    b = meta.get("body")
    if isinstance(b, dict) and "realised_by" in b:
        m = np.array(b.get("M_body_from_realising", np.eye(3).tolist()), float)
        s = _sigma3(b.get("sigma_arcsec", 0.0), "body.sigma_arcsec")
        out.append(LinkGroup("body link", "body",
                             [link(b["realised_by"], b.get("frame", BODY), m,
                                   "body.M_body_from_realising")],
                             np.diag(s * s), [f"body realised by {b['realised_by']}"]))
    d, r = (float(x) * ARCSEC for x in interface_arcsec)
    seats = meta.get("seats") or {}
    if not isinstance(seats, dict):
        raise Stage2Error(f"seats: expected an object instrument -> seat simulator, got "
                          f"{type(seats).__name__}")
    for inst, s in seat_simulators(meta).items():
        out.append(LinkGroup(f"seat {s} = {inst}", "seat",
                             [link(f"{s}.mount", f"{inst}.mount", np.eye(3))],
                             2.0 * np.diag([d * d, d * d, r * r]),
                             ["simulator mount = instrument mount on the same seat"
                              + (f", interface {interface_arcsec[0]:g}\"/"
                                 f"{interface_arcsec[1]:g}\" x2" if d or r else "")]))
        if isinstance(seats.get(inst), dict):
            cal = _seat_calibration(inst, s, seats[inst])
            if cal is not None:
                out.append(cal)
    return out


def groups_from_file(path, interface_arcsec=(0.0, 0.0)) -> tuple[str, list[LinkGroup]]:
    """Read one input of :func:`chains`: an observation file (a Stage I session when it has
    star observations, a Stage II session otherwise), a ``staralign.stage1-results`` /
    ``staralign.link-network`` document, or a FrameGraph snapshot (each edge its own group:
    correlations between edges unknown, taken as zero). Returns ``(stage, groups)``."""
    p = pathlib.Path(path)
    try:
        doc = json.loads(p.read_text(encoding="utf-8"))
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise Stage2Error(f"{p}: not a JSON document ({exc})") from None
    except OSError as exc:
        raise Stage2Error(f"{p}: cannot read: {exc.strerror or exc}") from None
    fmt = doc.get("format") if isinstance(doc, dict) else None
    if fmt == obsfile.FORMAT:
        s = obsfile.from_dict(doc, str(p))
        if any(o.type == "star" for o in s.observations):
            return "1", stage1_groups(s, name=f"stage I {p.name}")
        return "2", stage2_groups(s, name=p.name, interface_arcsec=interface_arcsec)
    if fmt in (RESULTS_FORMAT, "staralign.link-network"):
        try:
            gs = [LinkGroup.from_dict(g) for g in doc["groups"]]
        except KeyError as exc:
            raise Stage2Error(f"{p}: malformed {fmt} document: missing key {exc}") from None
        except (TypeError, ValueError, AttributeError) as exc:
            raise Stage2Error(f"{p}: malformed {fmt} document: {exc}") from None
        return ("1" if all(g.kind == "stage1" for g in gs) else "2"), gs
    if fmt == "staralign.framegraph":
        from .frames import FrameGraph
        g = FrameGraph.from_dict(doc)
        gs = [LinkGroup(f"{p.name} edge #{e.id}", "stage1" if ".internal" in (e.src + e.dst)
                        else "stage2", [Link(e.as_transition())],
                        np.zeros((3, 3)) if e.cov_src is None else e.cov_src,
                        ["from a FrameGraph: correlations with other edges unknown (zero)"])
              for e in g.edges()]
        return ("1" if any(x.kind == "stage1" for x in gs) else "2"), gs
    raise Stage2Error(f"{p}: not an observation file, stage I results, link network or "
                      f"FrameGraph snapshot (format {fmt!r})")


def stage1_results_doc(groups: list[LinkGroup]) -> dict:
    """A ``staralign.stage1-results`` document (loadable by :func:`groups_from_file`)."""
    return {"format": RESULTS_FORMAT, "version": 1, "groups": [g.to_dict() for g in groups]}


# --------------------------------------------------------------------------- chains

@dataclass
class PathResult:
    """``M[body <- int]`` along ``path``: ``transition`` (covariance in internal axes) and the
    Jacobian ``jac`` of its error with respect to every link error of the network."""

    path: list[str]
    transition: Transition
    jac: np.ndarray = field(repr=False, default=None)

    def to_dict(self) -> dict:
        t = self.transition
        d, r = t.direction_roll_arcsec()
        return {"path": self.path, "matrix": _lst(t.matrix), "cov_rad2": _lst(t.cov_src),
                "sigma_arcsec": t.sigma_arcsec(t.src).tolist(),
                "direction_arcsec": d, "roll_arcsec": r}


@dataclass
class Chain:
    """``M[body <- int]`` of one instrument by the cube path and by the mount path."""

    instrument: str
    internal: str
    cube: PathResult | None
    mount: PathResult | None
    difference_rad: np.ndarray | None = None  #: Log(M_cube^T M_mount), internal axes
    cov_difference: np.ndarray | None = None
    chi2: float | None = None
    dof: int = 3
    p_value: float | None = None

    @property
    def consistent(self) -> bool | None:
        return None if self.p_value is None else self.p_value >= ALPHA

    def to_dict(self) -> dict:
        d = {"instrument": self.instrument, "internal": self.internal,
             "cube_path": self.cube.to_dict() if self.cube else None,
             "mount_path": self.mount.to_dict() if self.mount else None}
        if self.difference_rad is not None:
            sd = np.sqrt(np.clip(np.diag(self.cov_difference), 0, None)) / ARCSEC
            d.update(difference_arcsec=(self.difference_rad / ARCSEC).tolist(),
                     difference_sigma_arcsec=sd.tolist(), chi2=self.chi2, dof=self.dof,
                     p_value=self.p_value, consistent=self.consistent)
        return d


@dataclass
class Between:
    """A transition between two frames along ``path`` (``M[path[-1] <- path[0]]``, covariance
    in ``path[0]`` axes), e.g. ``cube2 <- cube1``."""

    name: str
    path: list[str]
    transition: Transition

    def to_dict(self) -> dict:
        t = self.transition
        return {"name": self.name, "path": self.path, "matrix": _lst(t.matrix),
                "cov_rad2": _lst(t.cov_src), "sigma_arcsec": t.sigma_arcsec(t.src).tolist()}


@dataclass
class ChainReport:
    chains: list[Chain]
    links: list[Between]
    notes: list[str]

    def chain(self, instrument: str) -> Chain:
        return next(c for c in self.chains if c.instrument == instrument)

    def to_dict(self) -> dict:
        return {"chains": [c.to_dict() for c in self.chains],
                "stage2_links": [b.to_dict() for b in self.links], "notes": list(self.notes)}


def _instruments(net: Network) -> list[tuple[str, str, str | None, str | None]]:
    """(instrument, internal, cube, mount) from the Stage I links ``X.internal -> X.cube|mount``."""
    found: dict[str, dict] = {}
    for g in net.groups:
        if g.kind != "stage1":
            continue
        for lk in g.links:
            for a, b in ((lk.src, lk.dst), (lk.dst, lk.src)):
                if a.endswith(".internal"):
                    inst = a[: -len(".internal")]
                    d = found.setdefault(inst, {"internal": a, "cube": None, "mount": None})
                    if b.endswith(".mount"):
                        d["mount"] = b
                    elif b.endswith(".cube"):
                        d["cube"] = b
    return [(i, d["internal"], d["cube"], d["mount"]) for i, d in sorted(found.items())]


def _path_result(net, C, path) -> PathResult:
    m, j = net.compose(path)
    return PathResult(path, Transition(path[0], path[-1], m, j @ C @ j.T, path[0],
                                       {"path": list(path)}), j)


def _missing_mount_link(net: Network, inst: str, mount: str, body: str) -> str:
    """What keeps ``mount`` from ``body`` in ``net``: the seat, the simulator's cube on the
    spacecraft, the simulator's calibration or the body link, named."""
    frames = set(net.frames())
    seats = [g.links[0].src for g in net.groups if g.kind == "seat"
             and g.links[0].dst == mount]
    if not seats:
        return (f"no seat simulator sits on the seat of {inst} (a Stage II variant 2 session "
                f"recorded with the stand profile's seats.{inst})")
    sim_mount = seats[0]
    sim_id = sim_mount[: -len(".mount")] if sim_mount.endswith(".mount") else sim_mount
    sim_cube = f"{sim_id}.cube"
    if sim_cube not in frames:
        return (f"{sim_cube} is not observed on the spacecraft (a Stage II variant 2 session "
                f"that autocollimates {sim_cube} and {SC_CUBE} is missing?)")
    if net.find_path(sim_mount, sim_cube, exclude={mount}) is None:
        return (f"seat simulator {sim_id} is not calibrated: no M[{sim_cube} <- {sim_mount}] "
                f"(a calibration session of {sim_id}, or the stand profile's "
                f"seats.{inst}.M_cube_from_mount with its sigma)")
    if net.find_path(sim_cube, body, exclude={mount, sim_mount}) is None:
        return (f"no link from {sim_cube} to {body} (the variant 2 session's body link, "
                f"profile key body, is missing?)")
    return f"no Stage II link from {mount} to {body}"


def chains(net: Network, body: str = BODY) -> ChainReport:
    """Every instrument's ``M[body <- int]`` by the cube path (Stage I ``M[cube <- int]``, then
    Stage II variant 1) and the mount path (Stage I ``M[mount <- int]``, then Stage II variant
    2), their difference and its chi-square; plus the Stage II transitions ``M[body <- cube]``,
    ``M[body <- mount]``, the seat simulators' calibrations ``M[sim.cube <- sim.mount]``,
    ``M[cube2 <- cube1]``, ``M[mount2 <- mount1]`` and ``M[int2 <- int1]`` by each path."""
    C = net.covariance()
    notes = []
    out = []
    insts = _instruments(net)
    if not insts:
        raise Stage2Error("no Stage I link X.internal -> X.cube / X.mount among the inputs")
    for inst, internal, cube, mount in insts:
        res = {}
        for kind, first, other in (("cube", cube, mount), ("mount", mount, cube)):
            if first is None:
                notes.append(f"{inst}: no Stage I M[{kind} <- int]"
                             + (" (give an op 2a or op 2b session)" if kind == "cube" else
                                " (give the op 1 and op 2b sessions of the stand, or a Stage I"
                                " session that observes the mount)") + f": no {kind} path")
                res[kind] = None
                continue
            tail = net.find_path(first, body, exclude={internal, other})
            if tail is None:
                why = (_missing_mount_link(net, inst, first, body) if kind == "mount" else
                       f"no Stage II link from {first} to {body} (a variant 1 session that "
                       f"autocollimates {first} and {SC_CUBE} is missing?)")
                notes.append(f"{inst}: {why}: no {kind} path")
                res[kind] = None
                continue
            res[kind] = _path_result(net, C, [internal] + tail)
        ch = Chain(inst, internal, res["cube"], res["mount"])
        if ch.cube and ch.mount:
            d = rotation_error(ch.cube.transition, ch.mount.transition)
            jd = ch.mount.jac - ch.cube.jac
            cd = jd @ C @ jd.T
            cd = 0.5 * (cd + cd.T)
            try:
                x2 = float(d @ np.linalg.solve(cd, d))
            except np.linalg.LinAlgError:
                x2 = math.inf if np.any(np.abs(d) > 1e-12) else 0.0
                notes.append(f"{inst}: the covariance of the difference is singular")
            ch.difference_rad, ch.cov_difference, ch.chi2 = d, cd, x2
            ch.p_value = float(chi2_sf(x2, 3))
        out.append(ch)
    links = []
    for ch in out:  # M[body <- cube], M[body <- mount]: the Stage II part of each chain
        for pr in (ch.cube, ch.mount):
            if pr is not None:
                p = pr.path[1:]
                links.append(Between(f"M[{body} <- {p[0]}]", p, net.transition(p, C)))
    for g in net.groups:  # variant 2: each seat simulator's own calibration
        if g.kind != "seat":
            continue
        sim_mount = g.links[0].src
        sim_cube = sim_mount[: -len(".mount")] + ".cube" if sim_mount.endswith(".mount") \
            else None
        inst_mount = g.links[0].dst
        if sim_cube is None or sim_cube not in net.frames():
            continue
        p = net.find_path(sim_mount, sim_cube, exclude={inst_mount})
        if p and not any(b.name.startswith(f"M[{sim_cube} <- {sim_mount}]") for b in links):
            links.append(Between(f"M[{sim_cube} <- {sim_mount}] (seat simulator)", p,
                                 net.transition(p, C)))
    for (_, n1, c1, m1), (_, n2, c2, m2) in zip(insts[:-1], insts[1:], strict=True):
        for a, b in ((c1, c2), (m1, m2)):
            if a and b:
                p = net.find_path(a, b, exclude={n1, n2})
                if p:
                    links.append(Between(f"M[{b} <- {a}]", p, net.transition(p, C)))
        for kind, a, b in (("cube", c1, c2), ("mount", m1, m2)):
            if a and b:
                mid = net.find_path(a, b, exclude={n1, n2})
                if mid:
                    p = [n1] + mid + [n2]
                    links.append(Between(f"M[{n2} <- {n1}] via {kind}", p, net.transition(p, C)))
    return ChainReport(out, links, notes)


def network_from_files(paths, interface_arcsec=(0.0, 0.0)) -> tuple[Network, list[str]]:
    """Load every input file (see :func:`groups_from_file`) into one :class:`Network`."""
    net, notes = Network(), []
    for p in paths:
        stage, gs = groups_from_file(p, interface_arcsec)
        notes.append(f"{p}: stage {stage}, " + ", ".join(
            f"{g.name} ({len(g.links)} link{'s' * (len(g.links) != 1)})" for g in gs))
        for g in gs:
            net.add(g)
    return net, notes


def network_from_sessions(stage1: list[obsfile.Session], stage2: list[obsfile.Session],
                          interface_arcsec=(0.0, 0.0)) -> Network:
    """One :class:`Network` from solved Stage I and Stage II sessions."""
    net = Network()
    for g in stage1_groups(stage1):
        net.add(g)
    for s in stage2:
        for g in stage2_groups(s, interface_arcsec=interface_arcsec):
            net.add(g)
    return net
