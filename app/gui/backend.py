"""The GUI's only door to the engine: a thin, Qt-free adapter over core, plugins and store.

Widgets import nothing from ``staralign.core`` directly; they talk to :class:`Backend` and the
plain data classes below. Each capability binds to the real module when it is importable and
falls back to :mod:`staralign.app.gui.fallback` otherwise; :meth:`Backend.wiring` reports which
(shown in the GUI's About box and printed by ``staralign gui --wiring``).

Threading: :meth:`ScanSession.run_step` does device I/O, stores and solves; it is called only
from the scan worker thread (:mod:`staralign.app.gui.worker`). Everything else is cheap.
"""
from __future__ import annotations

import importlib
import importlib.util
import json
import math
import threading
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from staralign.core.rotations import ARCSEC, direction_roll, matrix_to_rotvec

from . import fallback as fb


def _try_import(name: str):
    try:
        return importlib.import_module(name)
    except ImportError:
        return None


# --------------------------------------------------------------------------- data classes


@dataclass(frozen=True)
class Step:
    """One thing the operator (or a device) does: a reading with what and how."""

    index: int
    kind: str                  # "sighting" | "autocollimation" | "star"
    device: str                # theodolite doing the pointing
    target: str                # theodolite id, cube face, or "star"
    frame: str = ""            # observed frame (autocollimation)
    face: str = ""             # cube face (autocollimation)
    circle: str = "I"
    repeats: int = 1
    point: int | None = None   # scan point number (star)
    node: tuple[float, float] | None = None   # cross node (dx, dy) in degrees


@dataclass
class TransitionView:
    """A transition as shown: ``matrix`` is ``M[dst <- src]``; ``cov`` in ``cov_axes`` axes."""

    src: str
    dst: str
    matrix: np.ndarray
    cov: np.ndarray
    cov_axes: str
    provenance: str = ""
    derived: bool = False

    @property
    def key(self) -> str:
        return f"M[{self.dst} <- {self.src}]"

    def cov_in(self, frame: str) -> np.ndarray:
        if frame == self.cov_axes:
            return self.cov
        r = self.matrix if frame == self.dst else self.matrix.T   # d_frame = r d_axes
        return r @ self.cov @ r.T

    def sigma_arcsec(self, frame: str | None = None) -> np.ndarray:
        c = self.cov_in(frame or self.src)
        return np.sqrt(np.clip(np.diag(c), 0.0, None)) / ARCSEC

    @property
    def angles_rad(self) -> np.ndarray:
        """Rotation vector of the matrix (rad): for small misalignments, angles about x, y, z."""
        return matrix_to_rotvec(self.matrix)

    def direction_roll_arcsec(self) -> tuple[float, float]:
        dr = direction_roll(self.sigma_arcsec(self.src) * ARCSEC)
        return dr.direction / ARCSEC, dr.roll / ARCSEC


@dataclass
class StarPoint:
    point: int
    node: tuple[float, float]
    measured: np.ndarray          # unit vector, internal frame
    predicted: np.ndarray | None  # unit vector, internal frame (from the current solution)
    beam_stand: np.ndarray        # projection theodolite line of sight, stand frame


@dataclass
class StepResult:
    step: Step
    observation: dict
    transitions: list[TransitionView]
    stars: list[StarPoint]
    chi2: float
    dof: int
    missing: list[str]
    reading_text: str
    duration_s: float
    solve_s: float


@dataclass
class DeviceInfo:
    id: str
    kind: str          # "theodolite" | "star_tracker"
    display: str
    role: str = ""
    connected: bool = False
    last_reading: str = ""
    warning: str = ""


@dataclass
class GraphEdge:
    src: str
    dst: str
    sigma_arcsec: float        # max of the three per-axis sigmas
    transition: TransitionView


@dataclass
class GraphView:
    nodes: list[str]
    edges: list[GraphEdge]
    engine: str                 # "core.frames" | "fallback"
    _impl: Any = None

    def path(self, a: str, b: str) -> list[str] | None:
        return self._impl.path(a, b)

    def fused(self, a: str, b: str) -> TransitionView | None:
        return self._impl.fused(a, b)

    def along(self, a: str, b: str) -> TransitionView | None:
        """Composition along :meth:`path` (no fusion)."""
        return self._impl.along(a, b)

    def loops(self) -> list[dict]:
        return self._impl.loops()


# --------------------------------------------------------------------------- graph adapters


class _MiniGraphImpl:
    def __init__(self, trans: list[TransitionView]):
        self.g = fb.MiniGraph([fb.Estimate(t.src, t.dst, t.matrix, t.cov, t.cov_axes,
                                           t.provenance) for t in trans])

    def path(self, a, b):
        return self.g.path(a, b)

    def along(self, a, b):
        return self.fused(a, b)

    def fused(self, a, b):
        e = self.g.compose(a, b)
        if e is None:
            return None
        return TransitionView(e.src, e.dst, e.matrix, e.cov, e.cov_axes,
                              e.provenance + " (single path; fusion needs core.frames)")

    def loops(self):
        out = []
        for lp in self.g.loops():
            mis = self.g.misclosure_arcsec(lp)
            out.append({"frames": lp, "misclosure_arcsec": mis, "chi2": None, "dof": 3,
                        "p_value": None})
        return out


class _FrameGraphImpl:
    """Adapter over ``staralign.core.frames.FrameGraph`` (contract of issue 2)."""

    def __init__(self, mod, trans: list[TransitionView]):
        self.mini = _MiniGraphImpl(trans)
        self.g = mod.FrameGraph()
        for t in trans:
            self.g.add_transition(t.src, t.dst, t.matrix, cov=t.cov, axes=t.cov_axes,
                                  provenance=t.provenance)

    def _path_of(self, a, b):
        try:
            t = self.g.transition(a, b)
        except Exception:
            return None, None
        return t, getattr(t, "path", None)

    def path(self, a, b):
        return self.mini.path(a, b)

    def along(self, a, b):
        p = self.mini.path(a, b)
        if p is None:
            return None
        t = self.g.transition(a, b, path=p)
        return TransitionView(a, b, np.asarray(t.matrix), np.asarray(t.cov(a)), a,
                              "path " + " -> ".join(p) + " (core.frames)")

    def fused(self, a, b):
        t, p = self._path_of(a, b)
        if t is None:
            return None
        how = (f"{t.method}: " + " -> ".join(p)) if p else "fused over all loops"
        return TransitionView(a, b, np.asarray(t.matrix), np.asarray(t.cov(a)), a,
                              how + " (core.frames)")

    def loops(self):
        return [{"frames": list(lp.frames), "misclosure_arcsec": np.asarray(lp.misclosure_arcsec),
                 "chi2": lp.chi2, "dof": lp.dof, "p_value": lp.p_value}
                for lp in self.g.check_loops()]


# --------------------------------------------------------------------------- the session


class _Procedure:
    """Resumable step generator over the session plan (``core.scan.Procedure`` protocol)."""

    def __init__(self, session: ScanSession):
        self.session = session
        self.total = len(session.steps)

    def steps(self, taken):
        from staralign.core.scan import PlannedStep
        done = {o.step for o in taken}
        for st in self.session.steps:
            if st.index not in done:
                yield PlannedStep(st.index, st.kind, _spec(st), st.device, st)


def _spec(st: Step) -> dict:
    if st.kind == "sighting":
        return {"type": "sighting", "theodolite": st.device, "target": st.target,
                "circle": st.circle}
    if st.kind == "autocollimation":
        return {"type": "autocollimation", "theodolite": st.device, "frame": st.frame,
                "face": st.face, "circle": st.circle}
    return {"type": "star", "theodolite": st.device, "instrument": st.target,
            "point": st.point, "circle": st.circle}


class ScanSession:
    """A Stage I op 2a session on the stand: its steps, its stored observations, its solution.

    :meth:`open` and :meth:`run` touch the store and the devices: call them from the worker
    thread only (the SQLite connection belongs to the thread that opened it).
    """

    def __init__(self, backend: Backend, n_points: int, step_deg: float = 1.0,
                 delay_s: float = 0.0):
        self.backend = backend
        self.stand = backend.stand
        self.n_points = n_points
        self.delay_s = delay_s
        self.steps = self._plan(n_points, step_deg)
        self.observations: list[dict] = []
        self.started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        self.solver = fb.StarPairSolver(
            sigma_theod=self.stand.sigma_theod, sigma_star=self.stand.sigma_star,
            face_normals={f: n for f, n in self.stand.faces.values()})
        self.done: set[int] = set()
        self.last: StepResult | None = None
        self.store = None
        self.session_id: int | None = None
        self.db_path: str | None = None
        self._t_step = time.perf_counter()
        self._lock = threading.Lock()

    def _plan(self, n_points: int, step_deg: float) -> list[Step]:
        steps: list[Step] = []
        for a, b in (("T1", "T2"), ("T2", "T1"), ("T1", "T3"), ("T3", "T1")):
            steps.append(Step(len(steps), "sighting", a, b))
        for t, (face, _) in self.stand.faces.items():
            steps.append(Step(len(steps), "autocollimation", t, face, frame="st1.cube",
                              face=face))
        for k, node in enumerate(fb.cross_nodes(n_points, step_deg)):
            steps.append(Step(len(steps), "star", "T3", "st1", point=k, node=node))
        return steps

    @property
    def star_steps(self) -> list[Step]:
        return [s for s in self.steps if s.kind == "star"]

    def planned_fov(self) -> list[tuple[float, float]]:
        """Field-of-view angles (deg) where each scan node should appear, from the nominal
        layout (internal frame nominally mounted; the real mounting shifts them slightly)."""
        out = []
        t3 = self.stand.theodolites["T3"]
        for s in self.star_steps:
            hz, v = self.stand.star_nominal_reading(s.node)
            d = fb.NOMINAL_INT_FROM_STAND @ (-(t3.m_stand_from_t @ fb.line_of_sight(hz, v)))
            out.append((math.degrees(math.atan2(d[0], d[2])),
                        math.degrees(math.atan2(d[1], d[2]))))
        return out

    def first_pending(self) -> int:
        for s in self.steps:
            if s.index not in self.done:
                return s.index
        return len(self.steps)

    # -- worker thread
    def open(self) -> None:
        """Open the store and create the session record (worker thread)."""
        from staralign.core.store import open_store
        self.db_path = self.backend.db_path()
        self.store = open_store(self.db_path)
        doc = self.document()
        doc.pop("observations")
        self.session_id = self.store.create_session(
            operator="demo operator", stand=doc["meta"]["stand"],
            operation="stage1.op2a", setup=doc, params={"points": self.n_points},
            planned_steps=len(self.steps))

    def run(self, control, on_result) -> Any:
        """Run (or resume) the session with ``core.scan.ScanRunner`` until done or paused
        for good; device errors propagate (the caller pauses and calls again)."""
        from staralign.core.scan import ScanRunner
        if self.store is None:
            self.open()
        else:
            self.store.claim_session(self.session_id)

        def on_obs(ev):
            on_result(self.accept(ev.step, ev.observation))

        runner = ScanRunner(self.store, self.session_id, _Procedure(self), self.measure,
                            control=control, on_observation=on_obs, delay=self.delay_s,
                            on_finished=self._store_results)
        self._t_step = time.perf_counter()
        return runner.run()

    def _store_results(self, store, session_id) -> list:
        """Final transitions into the store (results with covariance and provenance)."""
        out = []
        if self.last is None:
            return out
        for t in self.last.transitions:
            out.append(store.add_result(
                session_id, operation="stage1.op2a", src=t.src, dst=t.dst, matrix=t.matrix,
                covariance=t.cov, covariance_axes="src" if t.cov_axes == t.src else "dst",
                provenance={"solver": "app/gui/fallback.py StarPairSolver", "how": t.provenance,
                            "chi2": self.last.chi2, "dof": self.last.dof,
                            "observations": len(self.observations)}))
        return out

    def close(self) -> None:
        if self.store is not None:
            self.store.close()
            self.store = None

    def measure(self, planned) -> dict:
        """Take one step on the (simulated) devices; returns the observation."""
        st: Step = planned.payload
        stand, dev = self.stand, self.backend.sim_devices
        if st.kind == "sighting":
            th = dev[st.device]
            th.aim(stand.sighting_los(st.device, st.target))
            hz, v = _hzv(th.read_angles())
            return {**_spec(st), "hz_deg": hz, "v_deg": v}
        if st.kind == "autocollimation":
            th = dev[st.device]
            th.aim(stand.autocollimation_los(st.device))
            hz, v = _hzv(th.read_angles())
            return {**_spec(st), "hz_deg": hz, "v_deg": v}
        hz0, v0 = stand.star_nominal_reading(st.node)
        th, tr = dev["T3"], dev["st1"]
        los_t = fb.line_of_sight(hz0, v0)
        th.aim(los_t)
        tr.illuminate(stand.theodolites["T3"].m_stand_from_t @ los_t)
        hz, v = _hzv(th.read_angles())
        vec = _vector(tr.read_stars())
        return {**_spec(st), "hz_deg": hz, "v_deg": v, "vector": list(vec)}

    def accept(self, i: int, obs: dict) -> StepResult:
        """A stored observation: update the solution (add-one-point) and describe it."""
        st = self.steps[i]
        self.observations.append(dict(obs))
        t1 = time.perf_counter()
        s_t = fb.line_of_sight(obs["hz_deg"], obs["v_deg"])
        if st.kind == "sighting":
            self.solver.add_sighting(st.device, st.target, s_t)
        elif st.kind == "autocollimation":
            self.solver.add_autocollimation(st.device, st.face, s_t)
        else:
            self.solver.add_star("T3", s_t, np.asarray(obs["vector"]))
        est, _res, chi2, dof = self.solver.solve()
        solve_s = time.perf_counter() - t1
        trans = [TransitionView(e.src, e.dst, e.matrix, e.cov, e.cov_axes, e.provenance,
                                derived=e.dst == "st1.cube" and e.src == "st1.internal")
                 for e in est]
        stars = self._star_points(trans)
        with self._lock:
            self.done.add(i)
        now = time.perf_counter()
        res = StepResult(st, obs, trans, stars, chi2, dof, self.solver.missing(),
                         _reading_text(obs), now - self._t_step, solve_s)
        self._t_step = now
        self.last = res
        return res

    def _star_points(self, trans: list[TransitionView]) -> list[StarPoint]:
        m_stand_int = next((t.matrix for t in trans if t.src == "st1.internal"
                            and t.dst == "T1"), None)
        az3 = next((t.matrix for t in trans if t.src == "T3"), None)
        nodes = {s.point: s.node for s in self.steps if s.kind == "star"}
        out = []
        for o in self.observations:
            if o["type"] != "star":
                continue
            s_t = fb.line_of_sight(o["hz_deg"], o["v_deg"])
            beam = (az3 if az3 is not None else np.eye(3)) @ s_t
            pred = None if m_stand_int is None else m_stand_int.T @ (-beam)
            out.append(StarPoint(o["point"], nodes[o["point"]], np.asarray(o["vector"]), pred,
                                 beam))
        return out

    def document(self) -> dict:
        """The session as an observation file (version 1)."""
        st = self.stand
        return {
            "format": "staralign.observations", "version": 1,
            "meta": {"stand": "StarAlign virtual stand (GUI demo)", "operator": "demo operator",
                     "started": self.started},
            "reference": "T1",
            "theodolites": [{"id": t, "sigma_arcsec": st.sigma_theod / ARCSEC}
                            for t in st.theodolites],
            "frames": [{"id": "st1.internal", "kind": "internal"},
                       {"id": "st1.cube", "kind": "cube",
                        "faces": {f: list(n) for f, n in st.faces.values()}},
                       {"id": "bracket.cube", "kind": "cube"}],
            "instruments": [{"id": "st1", "kind": "star_tracker", "frame": "st1.internal",
                             "sigma_arcsec": st.sigma_star / ARCSEC, "fov_deg": st.fov_deg}],
            "observations": [dict(o) for o in self.observations],
            "truth": {"M[st1.cube <- st1.internal]": st.truth.m_cube_from_int.tolist()},
        }


def _hzv(r) -> tuple[float, float]:
    if isinstance(r, dict):
        return float(r["hz_deg"]), float(r["v_deg"])
    return float(r.hz_deg), float(r.v_deg)


def _vector(frame) -> tuple[float, float, float]:
    if isinstance(frame, dict):
        return tuple(frame["stars"][0]["vector"])
    return tuple(frame.stars[0].vector)


def _reading_text(o: dict) -> str:
    from staralign.core.rotations import format_dms
    txt = f"Hz {format_dms(o['hz_deg'])}  V {format_dms(o['v_deg'])}"
    if "vector" in o:
        v = o["vector"]
        txt += f"  star ({v[0]:+.6f}, {v[1]:+.6f}, {v[2]:+.6f})"
    return txt


# --------------------------------------------------------------------------- the backend


CORE_PARTS = {
    "simulator": "staralign.core.simulator",
    "solver": "staralign.core.solver",
    "scanplan": "staralign.core.scanplan",
    "procedures": "staralign.core.procedures",
    "frames": "staralign.core.frames",
    "budget": "staralign.core.budget",
    "devices": "staralign.core.devices",
    "plugins": "staralign.core.pluginapi",
    "store": "staralign.core.store",
    "scan runner": "staralign.core.scan",
    "report": "staralign.app.report",
}


class Backend:
    """Simulated-stand backend (``demo=True``); the only one so far (see :meth:`wiring`)."""

    def __init__(self, seed: int = 1, device_delay_s: float = 0.0, demo: bool = True,
                 db: str | None = None):
        self.seed = seed
        self.demo = demo
        self.stand = fb.VirtualStand(seed=seed)
        d = device_delay_s
        self.sim_devices: dict[str, Any] = {
            t: fb.SimTheodolite(self.stand, t, delay_s=d) for t in self.stand.theodolites}
        self.sim_devices["st1"] = fb.SimStarTracker(self.stand, "st1", delay_s=d)
        self._frames = _try_import(CORE_PARTS["frames"])
        self._db = db

    # -- what is wired to what
    def wiring(self) -> dict[str, str]:
        out = {}
        used_here = {"frames": self._frames is not None and hasattr(self._frames, "FrameGraph"),
                     "devices": fb._dev is not None,
                     "store": _try_import(CORE_PARTS["store"]) is not None,
                     "scan runner": _try_import(CORE_PARTS["scan runner"]) is not None,
                     "report": _try_import(CORE_PARTS["report"]) is not None}
        for part, mod in CORE_PARTS.items():
            present = importlib.util.find_spec(mod) is not None if _spec_ok(mod) else False
            if used_here.get(part):
                out[part] = f"core ({mod})"
            elif present:
                out[part] = f"fallback (app/gui/fallback.py); {mod} exists but is not bound yet"
            else:
                out[part] = f"fallback (app/gui/fallback.py); {mod} not written yet"
        return out

    # -- devices
    def devices(self) -> list[DeviceInfo]:
        out = []
        for t, th in self.stand.theodolites.items():
            out.append(DeviceInfo(t, "theodolite", f"Simulated theodolite {t}", th.role,
                                  self.sim_devices[t].connected))
        out.append(DeviceInfo("st1", "star_tracker", "Simulated star tracker st1", "instrument",
                              self.sim_devices["st1"].connected))
        return out

    def connect(self, dev_id: str) -> None:
        self.sim_devices[dev_id].connect(1.0)

    def disconnect(self, dev_id: str) -> None:
        self.sim_devices[dev_id].close()

    def is_connected(self, dev_id: str) -> bool:
        return bool(self.sim_devices[dev_id].connected)

    def inject_fault(self, dev_id: str, message: str = "simulated cable pulled",
                     count: int = 1) -> None:
        self.stand.inject_fault(dev_id, message, count)

    # -- sessions and store
    def new_session(self, n_points: int = 14, step_deg: float = 1.0,
                    delay_s: float = 0.0) -> ScanSession:
        return ScanSession(self, n_points, step_deg, delay_s)

    def db_path(self) -> str:
        """The store file: ``db`` given to the constructor, else a fresh demo file."""
        if self._db is None:
            import tempfile
            d = tempfile.mkdtemp(prefix="staralign-gui-")
            self._db = f"{d}/demo.sqlite"
        return str(self._db)

    def export(self, session: ScanSession, path: str) -> str:
        """Write the session as an observation file, validated by ``core.obsfile``."""
        obsfile = _try_import("staralign.core.obsfile")
        doc = session.document()
        if obsfile is not None:
            obsfile.dump(obsfile.from_dict(doc, source="GUI session"), path)
        else:
            with open(path, "w", encoding="utf-8") as f:
                json.dump(doc, f, indent=1)
        return path

    def report(self, session: ScanSession, path: str) -> str | None:
        """PDF calibration report by ``staralign.app.report.write_report`` (GUI thread: it
        uses Qt's PDF writer); None when that module is missing."""
        rep = _try_import(CORE_PARTS["report"])
        fn = getattr(rep, "write_report", None) if rep else None
        if fn is None or session.db_path is None or session.session_id is None:
            return None
        from staralign.core.store import open_store
        st = open_store(session.db_path, create=False)
        try:
            fn(st, session.session_id, path)
        finally:
            st.close()
        return path

    # -- stand picture
    def layout(self) -> dict:
        st = self.stand
        return {
            "theodolites": {t: {"position": th.position, "role": th.role,
                                "m_stand_from_t": th.m_stand_from_t}
                            for t, th in st.theodolites.items()},
            "tracker": st.tracker_pos, "cube": st.cube_pos, "bracket": st.bracket_pos,
            "nominal_int_from_stand": fb.NOMINAL_INT_FROM_STAND,
            "bracket_from_stand": st.truth.m_bracket_from_stand,
            "fov_deg": st.fov_deg,
        }

    # -- explorer
    def graph(self, trans: list[TransitionView]) -> GraphView:
        base = [t for t in trans if not t.derived]
        if self._frames is not None and hasattr(self._frames, "FrameGraph"):
            try:
                impl = _FrameGraphImpl(self._frames, base)
                engine = "core.frames"
            except Exception:  # core API differs from the contract: fall back, say so
                impl, engine = _MiniGraphImpl(base), "fallback (core.frames refused the edges)"
        else:
            impl, engine = _MiniGraphImpl(base), "fallback"
        nodes = sorted({t.src for t in base} | {t.dst for t in base})
        edges = [GraphEdge(t.src, t.dst, float(np.max(t.sigma_arcsec())), t) for t in base]
        return GraphView(nodes, edges, engine, impl)

    # -- budget
    def budget_defaults(self) -> dict:
        return dict(fb.BUDGET_DEFAULTS)

    def budget(self, params: dict) -> list[dict]:
        return fb.budget_rows(params)


def _spec_ok(mod: str) -> bool:
    try:
        return importlib.util.find_spec(mod.rsplit(".", 1)[0]) is not None
    except (ImportError, ValueError):
        return False


def angle_text(rad: float, mode: str) -> str:
    """``mode`` "dms" or "arcsec"."""
    from staralign.core.rotations import format_dms
    if mode == "arcsec":
        return f"{rad / ARCSEC:+.2f}\""
    return format_dms(math.degrees(rad), 2, signed=True)


