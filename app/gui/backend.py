"""The GUI's only door to the engine: a thin, Qt-free adapter over core, plugins and store.

Widgets import nothing from ``staralign.core`` directly; they talk to :class:`Backend` and the
plain data classes below. There are no private copies of engine logic here: the scan is
``staralign.sim.virtual.VirtualStandSession`` + ``staralign.core.runner.ScanRunner`` +
``staralign.core.session_solve.solve_and_store``, exactly
as ``staralign scan --simulated``), the live estimate ``staralign.core.solver`` (full
``solve`` until the session is determined, then ``IncrementalSolver.add_point`` per scan
point), the graph ``staralign.core.frames``, the budget ``staralign.core.budget``, the planner
``staralign.sim.planner``, devices ``staralign.core.pluginapi`` + ``plugins/sim_devices``.
:meth:`Backend.wiring` reports this (``staralign gui --wiring``).

Threading: :meth:`ScanSession.open`, :meth:`ScanSession.run` and everything they call (device
I/O, store, solver) run only on the scan worker thread (:mod:`staralign.app.gui.worker`).
"""
from __future__ import annotations

import importlib
import importlib.util
import math
import threading
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

#: one arcsecond in radians (same value as ``staralign.core.rotations.ARCSEC``; this module
#: must import without scipy so that the window shows before the engine is loaded)
ARCSEC = math.pi / 180.0 / 3600.0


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
    main: bool = False         # the session's goal, M[cube <- internal] (highlighted)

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
        from staralign.core.rotations import matrix_to_rotvec
        return matrix_to_rotvec(self.matrix)

    def direction_roll_arcsec(self) -> tuple[float, float]:
        from staralign.core.rotations import direction_roll
        dr = direction_roll(self.sigma_arcsec(self.src) * ARCSEC)
        return dr.direction / ARCSEC, dr.roll / ARCSEC


@dataclass
class StarPoint:
    point: int
    node: tuple[float, float]
    measured: np.ndarray          # unit vector, internal frame (tracker report)
    predicted: np.ndarray | None  # -M[int <- T_proj] s_T: the theodolite reading through the
    #                               current solution (None before the session is determined)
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
    attitudes: dict = field(default_factory=dict)   # frame -> M[frame <- stand] (solution)
    solver: str = ""                                # "solve" | "incremental" | "" (not yet)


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
    engine: str                 # "core.frames"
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


# --------------------------------------------------------------------------- graph adapter


class _FrameGraphImpl:
    """Adapter over ``staralign.core.frames.FrameGraph``."""

    def __init__(self, trans: list[TransitionView]):
        from staralign.core.frames import FrameGraph
        self.g = FrameGraph()
        for t in trans:
            self.g.add_transition(t.src, t.dst, t.matrix, cov=t.cov, axes=t.cov_axes,
                                  provenance=t.provenance)

    def path(self, a, b):
        try:
            return list(self.g.shortest_path(a, b))
        except Exception:
            return None

    def along(self, a, b):
        p = self.path(a, b)
        if p is None:
            return None
        t = self.g.transition(a, b, path=p)
        return TransitionView(a, b, np.asarray(t.matrix), np.asarray(t.cov(a)), a,
                              "path " + " -> ".join(p) + " (core.frames)")

    def fused(self, a, b):
        try:
            t = self.g.transition(a, b)
        except Exception:
            return None
        p = getattr(t, "path", None)
        how = (f"{t.method}: " + " -> ".join(p)) if p else "fused over all loops"
        return TransitionView(a, b, np.asarray(t.matrix), np.asarray(t.cov(a)), a,
                              how + " (core.frames)")

    def loops(self):
        return [{"frames": list(lp.frames), "misclosure_arcsec": np.asarray(lp.misclosure_arcsec),
                 "chi2": lp.chi2, "dof": lp.dof, "p_value": lp.p_value}
                for lp in self.g.check_loops()]


# --------------------------------------------------------------------------- the session


def _gui_step(ps, nodes: list[tuple[float, float]]) -> Step:
    """A ``core.runner.PlannedStep`` (payload: ``core.procedures.Step``) as the GUI shows it."""
    sp, pl = ps.spec, ps.payload
    repeats = int(getattr(pl, "repeats", 1) or 1)
    if ps.type == "sighting":
        return Step(ps.index, "sighting", sp["theodolite"], sp["target"],
                    circle=sp.get("circle", "I"), repeats=repeats)
    if ps.type == "autocollimation":
        return Step(ps.index, "autocollimation", sp["theodolite"], f"{sp['frame']} {sp['face']}",
                    frame=sp["frame"], face=sp["face"], circle=sp.get("circle", "I"),
                    repeats=repeats)
    k = int(sp["point"])
    return Step(ps.index, "star", sp["theodolite"], sp["instrument"],
                circle=sp.get("circle", "I"), repeats=repeats, point=k,
                node=tuple(float(x) for x in nodes[k]) if k < len(nodes) else (0.0, 0.0))


class ScanSession:
    """One Stage I op 2a session run exactly as ``staralign scan --simulated`` runs it.

    The plan (B's ``procedures.Op2a`` through ``core.runner``) is built at once from a
    device-less ``VirtualStandSession`` (pure computation); :meth:`open` (worker thread) builds
    the same session with its simulated GeoCOM / STL-1 devices on loopback, creates the store
    record and connects the devices; :meth:`run` drives ``core.runner.ScanRunner``.
    """

    def __init__(self, backend: Backend, n_points: int, step_deg: float = 1.0,
                 delay_s: float = 0.0):
        from staralign.sim import simulator
        from staralign.sim import virtual as vs
        self.backend = backend
        self.n_points = int(n_points)
        self.delay_s = float(delay_s)
        self.params = vs.simulated_params(seed=backend.seed, points=self.n_points,
                                          delay=self.delay_s)
        self.plan_sim = vs.VirtualStandSession.build(self.params, serial=False)
        lay = self.plan_sim.layout
        self.scan_task = next(t for t in lay.tasks if isinstance(t, simulator.Scan))
        nodes = (list(self.scan_task.offsets_deg) if self.scan_task.offsets_deg
                 else simulator.cross_offsets(self.scan_task.n_nodes, self.scan_task.step_deg))
        self.planned = list(self.plan_sim.procedure.steps([]))
        self.steps = [_gui_step(ps, nodes) for ps in self.planned]
        self.projection = self.scan_task.theodolite
        self.instrument = self.scan_task.instrument
        ins = next(i for i in lay.instruments if i.id == self.instrument)
        self.internal = ins.frame
        self.cube = next(f.id for f in lay.frames if f.kind == "cube"
                         and f.parent == self.internal)
        self.reference = lay.reference_id
        self.sim = None
        self.observations: list[dict] = []
        self.started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
        self.done: set[int] = set()
        self.last: StepResult | None = None
        self.final = None          # core.solver.Solution of the stored observations
        self.prediction = None     # sim.planner.Prediction of this plan (after the scan)
        self.results: list = []    # store result ids written by core.session_solve.solve_and_store
        self.store = None
        self.session_id: int | None = None
        self.db_path: str | None = None
        self._inc = None
        self._setup_session = None
        self._parsed: list = []        # obsfile.Observation, one parsed per stored reading
        self._stars: list[tuple] = []  # per star observation: see _star_geometry
        self._nodes = {s.point: s.node for s in self.steps if s.kind == "star"}
        self._t_step = time.perf_counter()
        self._lock = threading.Lock()

    @property
    def star_steps(self) -> list[Step]:
        return [s for s in self.steps if s.kind == "star"]

    def planned_fov(self) -> list[tuple[float, float]]:
        """Field-of-view angles (deg) where each planned node falls, from the simulator's truth
        (``VirtualStand.projected_direction`` of each node's setting)."""
        st, truth = self.plan_sim.stand, self.plan_sim.truth
        m = truth.attitude[self.internal]
        out = []
        for ps in self.planned:
            if ps.type != "star":
                continue
            hz, v = getattr(ps.payload, "setting", ps.payload)
            u = -(m @ st.projected_direction(self.projection, hz, v, ps.spec.get("circle", "I")))
            out.append((math.degrees(math.atan2(u[0], u[2])),
                        math.degrees(math.atan2(u[1], u[2]))))
        return out

    def first_pending(self) -> int:
        for s in self.steps:
            if s.index not in self.done:
                return s.index
        return len(self.steps)

    # -- worker thread
    def open(self) -> None:
        """Take the backend's device session for this plan (its simulated GeoCOM / STL-1
        devices on loopback; built now if the operator connected nothing yet or planned
        another scan), open the store, create the session record and connect every device
        not connected yet, as ``staralign scan --simulated`` does (worker thread)."""
        from staralign.core.store import open_store
        from staralign.sim import virtual as vs
        self.sim = self.backend.device_session(self.params)
        self.db_path = self.backend.db_path()
        self.store = open_store(self.db_path)
        inst = [(e.id, self.store.upsert_instrument(e.kind, e.model, e.serial,
                                                    verification_due=e.verification_due or None))
                for e in self.sim.equipment()]
        self.session_id = self.store.create_session(
            operator="demo operator", stand=self.sim.layout.meta["stand"],
            operation=vs.SIM_OPERATION, setup=self.sim.setup, params=self.params,
            planned_steps=self.sim.procedure.total, instruments=inst)
        self.backend.connect_all_now()

    def run(self, control, on_result) -> Any:
        """Run (or resume) with ``core.runner.ScanRunner`` until done or paused for good; device
        errors propagate (the worker pauses, and on resume calls this again: the runner
        continues from the first step not stored)."""
        from staralign.core.runner import ScanRunner
        from staralign.core.session_solve import solve_and_store
        if self.store is None:
            self.open()
        else:
            self.store.claim_session(self.session_id)
            self.backend.reconnect_failed()
            self.backend.connect_all_now()

        def on_obs(ev):
            on_result(self.accept(ev.step, ev.observation))

        def finished(store, sid):
            ids = solve_and_store(store, sid)
            self._final_from_store(store, sid)
            return ids

        runner = ScanRunner(self.store, self.session_id, self.sim.procedure,
                            self.backend._measure(self.sim), control=control,
                            on_observation=on_obs, delay=self.delay_s, on_finished=finished)
        self._t_step = time.perf_counter()
        out = runner.run()
        self.results = list(out.results)
        return out

    def _final_from_store(self, store, sid) -> None:
        """The final view: ``core.solver.solve`` of the stored observations (as exported)."""
        from staralign.core import export, obsfile, solver
        doc = export.observation_document(store, sid)
        t0 = time.perf_counter()
        sol = solver.solve(obsfile.from_dict(doc))
        self.final = sol
        try:
            self.prediction = self.backend.prediction(self.n_points)
        except Exception:  # the planner refusing a plan must not lose the stored results
            self.prediction = None
        if self.last is not None:
            trans, att = self._views(sol)
            self.last = StepResult(self.last.step, self.last.observation, trans,
                                   self._star_points(sol), sol.chi2, sol.dof, [],
                                   self.last.reading_text, self.last.duration_s,
                                   time.perf_counter() - t0, att, "solve (final, stored)")

    def close(self) -> None:
        """Close the store; the devices stay with the backend (still connected, as on a real
        stand between two scans)."""
        if self.store is not None:
            self.store.close()
            self.store = None
        self.sim = None

    def _document(self) -> dict:
        doc = dict(self.plan_sim.setup)
        doc["observations"] = [dict(o) for o in self.observations]
        return doc

    def _parse(self, obs: dict):
        """Validate and parse ONE observation (``core.obsfile``, with the session's setup):
        constant cost per point, the earlier observations are never parsed again."""
        from staralign.core import obsfile
        sess = obsfile.from_dict({**self.plan_sim.setup, "observations": [dict(obs)]})
        if self._setup_session is None:
            self._setup_session = sess
        return sess.observations[0]

    def parsed_session(self):
        """``obsfile.Session`` of the observations so far, from the parsed observations."""
        import dataclasses
        return dataclasses.replace(self._setup_session, observations=list(self._parsed))

    def accept(self, i: int, obs: dict) -> StepResult:
        """A stored observation: update the estimate (worker thread) and describe it.

        Until the session is determined, every observation triggers ``solver.solve``; from
        then on each scan point goes through ``IncrementalSolver.add_point`` with only the
        new observation parsed (no re-parse of the session document)."""
        from staralign.core import solver
        st = self.steps[i]
        self.observations.append(dict(obs))
        t1 = time.perf_counter()
        missing: list[str] = []
        how = ""
        o = self._parse(obs)
        self._parsed.append(o)
        if o.type == "star":
            self._stars.append(self._star_geometry(obs))
        if self._inc is not None and st.kind == "star":
            self._inc.add_point([o])
            how = "incremental"
        else:
            try:
                self._inc = solver.IncrementalSolver(self.parsed_session())
                how = "solve"
            except solver.SolverError as exc:
                self._inc = None
                missing = list(exc.problems)
        solve_s = time.perf_counter() - t1
        trans, att = self._views(self._inc) if self._inc is not None else ([], {})
        chi2 = self._inc.chi2 if self._inc is not None else float("nan")
        dof = self._inc.dof if self._inc is not None else 0
        stars = self._star_points(self._inc)
        with self._lock:
            self.done.add(i)
        now = time.perf_counter()
        res = StepResult(st, obs, trans, stars, chi2, dof, missing, _reading_text(obs),
                         now - self._t_step, solve_s, att, how)
        self._t_step = now
        self.last = res
        return res

    def _views(self, est) -> tuple[list[TransitionView], dict]:
        """Transitions of ``est`` (Solution or IncrementalSolver): the goal
        ``M[cube <- internal]`` and a spanning tree rooted at the internal frame (what
        ``Solution.to_frame_graph`` adds); attitudes ``M[F <- stand]`` for the 3D view."""
        names = [self.cube] + [t.id for t in self.plan_sim.layout.theodolites]
        trans = []
        for f in names:
            try:
                t = est.transition(self.internal, f)
            except Exception:
                continue
            trans.append(TransitionView(t.frm, t.to, np.asarray(t.matrix), np.asarray(t.cov),
                                        t.cov_axes, "staralign.core.solver",
                                        main=(f == self.cube)))
        att = {}
        for f in (self.internal, self.cube):
            try:
                att[f] = np.asarray(est.transition(self.reference, f).matrix)
            except Exception:
                pass
        return trans, att

    def _star_geometry(self, o: dict) -> tuple:
        """Per star observation, computed once: point, node, measured vector, line of sight
        of the projection theodolite (its own frame)."""
        from staralign.core.readings import line_of_sight
        nodes = self._nodes
        return (o["point"], nodes.get(o["point"], (0.0, 0.0)), np.asarray(o["vector"], float),
                np.asarray(line_of_sight(o["hz_deg"], o["v_deg"], o.get("circle", "I"))))

    def _star_points(self, est) -> list[StarPoint]:
        """Every star point with its prediction through the CURRENT estimate (the estimate
        moves with each point, so the predictions are recomputed: two 3x3 products each)."""
        m_int_t = m_stand_t = None
        if est is not None:
            try:
                m_int_t = np.asarray(est.transition(self.projection, self.internal).matrix)
                m_stand_t = np.asarray(est.transition(self.projection, self.reference).matrix)
            except Exception:
                m_int_t = None
        if m_stand_t is None:
            m_stand_t = self.plan_sim.truth.theodolite_matrix(self.projection)
        if not self._stars:
            return []
        s_t = np.array([g[3] for g in self._stars])
        beams = s_t @ m_stand_t.T
        preds = None if m_int_t is None else -(s_t @ m_int_t.T)
        return [StarPoint(k, node, meas, None if preds is None else preds[j], beams[j])
                for j, (k, node, meas, _) in enumerate(self._stars)]

    def document(self) -> dict:
        """The session as an observation file (F's ``core.export`` of the store when the
        session is stored, else setup + observations so far)."""
        if self.db_path is not None and self.session_id is not None:
            from staralign.core import export
            from staralign.core.store import open_store
            st = open_store(self.db_path, create=False)
            try:
                return export.observation_document(st, self.session_id)
            finally:
                st.close()
        return self._document()


def _reading_text(o: dict) -> str:
    from staralign.core.rotations import format_dms
    txt = f"Hz {format_dms(o['hz_deg'])}  V {format_dms(o['v_deg'])}"
    if "vector" in o:
        v = o["vector"]
        txt += f"  star ({v[0]:+.6f}, {v[1]:+.6f}, {v[2]:+.6f})"
    return txt


# --------------------------------------------------------------------------- the backend


CORE_PARTS = {
    "simulator": "staralign.sim.simulator",
    "solver": "staralign.core.solver",
    "scanplan": "staralign.core.scanplan",
    "procedures": "staralign.core.procedures",
    "frames": "staralign.core.frames",
    "budget": "staralign.core.budget",
    "planner": "staralign.sim.planner",
    "devices": "staralign.core.devices",
    "plugins": "staralign.core.pluginapi",
    "store": "staralign.core.store",
    "scan runner": "staralign.core.runner",
    "export": "staralign.core.export",
    "report": "staralign.app.report",
}

WIRING = {
    "simulator": "C's virtual stand: layout, truth, readings "
                 "(through sim.virtual.VirtualStandSession)",
    "solver": "solve() until determined, then IncrementalSolver.add_point per scan point "
              "(worker thread); final = solve() of the stored observations",
    "scanplan": "cross nodes via sim.simulator / core.procedures (planned FOV from the truth)",
    "procedures": "B's Op2a plan, step by step (simulated_params procedure 'procedures.Op2a')",
    "frames": "FrameGraph of the solution's spanning tree: paths, fusion, loop checks",
    "budget": "paper_budget + apply_overrides + budget_rows (what-if table)",
    "planner": "predict(ScanPlan(points=...)) next to the achieved sigma",
    "devices": "DeviceError family from the real drivers pauses the scan",
    "plugins": "PluginRegistry.discover(): devices panel, failures logged with traceback",
    "store": "SQLite session store, one durable transaction per observation",
    "scan runner": "F's ScanRunner + solve_and_store, as `staralign scan --simulated`",
    "export": "observation_document(store, session) for export and for re-solving",
    "report": "write_report(store, session, path)",
}

#: which plugin serves / drives each simulated stand device (plugin ids of the registry)
_DEVICE_PLUGINS = {"geocom": ("sim-theodolite", "leica-geocom"),
                   "stl1": ("sim-star-tracker", "serial-star-tracker")}


class Backend:
    """Simulated-stand backend (``demo=True``); see :meth:`wiring`.

    Construction is cheap (nothing of the engine is imported); :meth:`prepare` (any thread)
    builds the simulated stand and discovers the plugins, and everything that needs them calls
    it. Devices: :meth:`connect` / :meth:`disconnect` (background threads) act on the device
    session of the planned scan (:meth:`device_session`): the real GeoCOM / STL-1 drivers
    talking to the simulated instruments on loopback, and the virtual theodolites.
    """

    def __init__(self, seed: int = 1, device_delay_s: float = 0.0, demo: bool = True,
                 db: str | None = None, default_points: int = 14):
        self.seed = seed
        self.demo = demo
        self.device_delay_s = device_delay_s
        self._db = db
        self.planned_points = int(default_points)
        self._stand_obj = None
        self._proj_id: str | None = None
        self._instrument_id: str | None = None
        self._sim = None                    # device session (VirtualStandSession, serial=True)
        self._connected: set[str] = set()
        self._failed: dict[str, str] = {}   # device -> why (fault seen by the scan)
        self._conn_errors: dict[str, str] = {}   # device -> why its last connect failed
        self._armed: dict[str, str] = {}
        self._registry = None
        self._lock = threading.RLock()
        self._dev_lock = threading.Lock()    # one connect/disconnect/build at a time

    # -- lazy engine
    def prepare(self) -> Backend:
        """Build the simulated stand and discover the plugins (thread-safe, once)."""
        _ = self._stand
        self.registry()
        return self

    @property
    def _stand(self):
        with self._lock:
            if self._stand_obj is None:
                from staralign.sim import virtual as vs
                st = vs.VirtualStandSession.build(
                    vs.simulated_params(seed=self.seed, points=self.planned_points, delay=0.0),
                    serial=False)
                lay = st.layout
                self._proj_id = next(t.id for t in lay.theodolites if t.role == "projection")
                self._instrument_id = lay.instruments[0].id
                self._stand_obj = st
            return self._stand_obj

    @property
    def _proj(self) -> str:
        _ = self._stand
        return self._proj_id

    @property
    def _instrument(self) -> str:
        _ = self._stand
        return self._instrument_id

    def _device_ids(self) -> list[str]:
        return [t.id for t in self._stand.layout.theodolites] + [self._instrument]

    # -- what is wired to what
    def wiring(self) -> dict[str, str]:
        out = {}
        for part, mod in CORE_PARTS.items():
            ok = _spec_ok(mod) and importlib.util.find_spec(mod) is not None
            out[part] = f"core ({mod}): {WIRING[part]}" if ok else f"MISSING ({mod})"
        out["fallbacks"] = "none (app/gui/fallback.py deleted)"
        return out

    # -- plugins and devices
    def registry(self):
        """``PluginRegistry`` after ``discover()`` (entry points read once, lazily)."""
        with self._lock:
            if self._registry is None:
                from staralign.core.pluginapi import PluginRegistry
                reg = PluginRegistry()
                reg.discover()
                self._registry = reg
            return self._registry

    def plugin_failures(self) -> list:
        """``PluginError`` records (``one_line()``, ``traceback``) of plugins that failed."""
        return list(self.registry().failures())

    def plugins(self) -> list[dict]:
        return [r.as_dict() for r in self.registry().records()]

    def devices(self) -> list[DeviceInfo]:
        recs = {r.id: r for r in self.registry().records()}

        def name(pid):
            r = recs.get(pid)
            if r is None:
                return f"{pid} (plugin not found)"
            disp = r.manifest.display_name if r.manifest else pid
            return f"{disp} [{pid} {r.version}, {r.status}]"

        out = []
        for t in self._stand.layout.theodolites:
            if t.id == self._proj:
                srv, drv = _DEVICE_PLUGINS["geocom"]
                disp = (f"{t.id}: simulated GeoCOM theodolite {name(srv)} on loopback, driven "
                        f"by {name(drv)}")
            else:
                disp = (f"{t.id}: virtual theodolite (sim.virtual.StandTheodolite on "
                        "sim.simulator)")
            out.append(DeviceInfo(t.id, "theodolite", disp, t.role, self.is_connected(t.id),
                                  warning=self._failed.get(t.id, "")))
        srv, drv = _DEVICE_PLUGINS["stl1"]
        out.append(DeviceInfo(self._instrument, "star_tracker",
                              f"{self._instrument}: simulated STL/1 star tracker {name(srv)} "
                              f"on loopback, driven by {name(drv)}", "instrument",
                              self.is_connected(self._instrument),
                              warning=self._failed.get(self._instrument, "")))
        return out

    def _adapter(self, sim, dev_id: str):
        return sim.device(dev_id)

    def device_session(self, params: dict | None = None):
        """The simulated stand's live devices (``sim.virtual.VirtualStandSession`` with serial
        devices), for ``params`` (``simulated_params`` of the scan; default: the planned
        scan). Built on first use; rebuilt when a scan with another seed or number of points
        is planned, reconnecting the devices that were connected. Blocking: not on the GUI
        thread."""
        from staralign.sim import virtual as vs
        with self._dev_lock:
            if params is None:
                params = vs.simulated_params(seed=self.seed, points=self.planned_points,
                                             delay=0.0)
            key = (int(params["seed"]), int(params["points"]), params.get("procedure"))
            with self._lock:
                sim = self._sim
            if sim is not None and self._sim_key == key:
                return sim
            was = set(self._connected)
            if sim is not None:
                with self._lock:
                    self._sim = None
                    self._connected.clear()
                sim.close()
            sim = vs.VirtualStandSession.build(params, serial=True)
            with self._lock:
                self._sim, self._sim_key = sim, key
                self.planned_points = int(params["points"])
            for d in was:
                self._adapter(sim, d).connect(5.0)
                with self._lock:
                    self._connected.add(d)
            return sim

    _sim_key: tuple | None = None

    def connect(self, dev_id: str) -> None:
        """Connect one device through its driver (background thread; raises the driver's
        error, e.g. ``DeviceError``, when it does not answer)."""
        if dev_id not in self._device_ids():
            raise ValueError(f"unknown device {dev_id!r}")
        sim = self.device_session()
        with self._dev_lock:
            a = self._adapter(sim, dev_id)
            if dev_id in self._failed or dev_id in self._connected:
                try:
                    a.close()
                except Exception:
                    pass
            with self._lock:
                self._connected.discard(dev_id)
            try:
                a.connect(5.0)
            except Exception as exc:
                with self._lock:
                    self._conn_errors[dev_id] = f"{type(exc).__name__}: {exc}"
                raise
            with self._lock:
                self._connected.add(dev_id)
                self._failed.pop(dev_id, None)
                self._conn_errors.pop(dev_id, None)

    def disconnect(self, dev_id: str) -> None:
        """Close the device's connection (background thread). During a scan its next reading
        then fails and the scan pauses until it is connected again."""
        with self._dev_lock:
            with self._lock:
                sim = self._sim
                self._connected.discard(dev_id)
            if sim is not None:
                self._adapter(sim, dev_id).close()

    def is_connected(self, dev_id: str) -> bool:
        return dev_id in self._connected and dev_id not in self._failed

    def device_state(self, dev_id: str) -> tuple[str, str]:
        """``("connected" | "disconnected" | "fault", warning)`` as last known."""
        with self._lock:
            if dev_id in self._failed:
                return "fault", self._failed[dev_id]
            if dev_id in self._connected:
                return "connected", ""
            return "disconnected", self._conn_errors.get(dev_id, "")

    def connect_all_now(self) -> None:
        """Connect every device not connected yet (worker thread), as the CLI does at the
        start of a scan; arm the faults requested before the devices existed."""
        for d in self._device_ids():
            if d not in self._connected:
                self.connect(d)
        with self._lock:
            armed = dict(self._armed)
            self._armed.clear()
        for dev, msg in armed.items():
            self.inject_fault(dev, msg)

    def reconnect_failed(self) -> None:
        """On resume after a fault: reconnect the devices that failed (worker thread)."""
        with self._lock:
            failed = list(self._failed)
        for d in failed:
            self.connect(d)

    def close(self) -> None:
        """Close the devices and stop the simulated instruments (window closed)."""
        with self._dev_lock:
            with self._lock:
                sim, self._sim = self._sim, None
                self._connected.clear()
            if sim is not None:
                sim.close()

    def inject_fault(self, dev_id: str, message: str = "simulated cable pulled",
                     count: int = 1) -> None:
        """Arm a fault on the real device path: for the GeoCOM / STL-1 devices the simulated
        server hangs up (``Faults.disconnect()`` of plugins/sim_devices); for the virtual
        theodolites the adapter's next ``read_angles`` raises ``DeviceDisconnected``."""
        with self._lock:
            sim = self._sim
            self._armed[dev_id] = message
            if sim is None or dev_id not in self._connected:
                return                  # armed: applied when the device is connected
        faults = sim.faults(dev_id)
        if faults is not None:
            for _ in range(count):
                faults.disconnect()
        else:
            from staralign.core.devices import DeviceDisconnected
            a = self._adapter(sim, dev_id)
            orig = type(a).read_angles
            left = [count]

            def read_angles(cmd=None, _a=a):
                if left[0] > 0:
                    left[0] -= 1
                    if left[0] == 0:
                        del _a.read_angles
                    raise DeviceDisconnected(f"{dev_id}: no reply")
                return orig(_a, cmd)
            a.read_angles = read_angles

    def _measure(self, sim):
        """``sim.measure`` that refuses to read a disconnected device, names the device that
        failed and marks it for reconnection (the scan pauses on the ``DeviceError``)."""
        from staralign.core.devices import DeviceDisconnected, DeviceError

        def measure(step):
            devs = step.device.split("+")
            off = [d for d in devs if d not in self._connected]
            if off:
                msg = (f"{', '.join(off)}: not connected (connect it in the Devices panel, or "
                       "press Resume to reconnect)")
                with self._lock:
                    for d in off:
                        self._failed[d] = msg
                raise DeviceDisconnected(msg)
            try:
                return sim.measure(step)
            except DeviceError as exc:
                with self._lock:
                    hit = [d for d in devs if d in self._armed] or devs
                    why = "; ".join(self._armed.pop(d) for d in hit if d in self._armed)
                    msg = f"{', '.join(hit)}: {why + ': ' if why else ''}{exc}"
                    for d in hit:
                        self._failed[d] = msg
                raise DeviceError(msg) from exc
        return measure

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
        """Write the session as an observation file (``core.export``), validated by
        ``core.obsfile``."""
        from staralign.core import obsfile
        obsfile.dump(obsfile.from_dict(session.document(), source="GUI session"), path)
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

    # -- stand picture (simulator layout and truth)
    def layout(self) -> dict:
        lay, truth = self._stand.layout, self._stand.truth
        pos = {k: np.asarray(v, float) for k, v in lay.positions_m.items()}
        internal = lay.instruments[0].frame
        cube = next(f.id for f in lay.frames if f.kind == "cube" and f.parent == internal)
        bracket = next((f.id for f in lay.frames if f.kind == "cube" and f.parent == "stand"),
                       None)
        nominal = next(np.asarray(f.nominal, float) for f in lay.frames if f.id == internal)
        cube_pos = pos.get(cube, np.zeros(3))
        return {
            "theodolites": {t.id: {"position": np.asarray(truth.position[t.id], float),
                                   "role": t.role,
                                   "m_stand_from_t": truth.theodolite_matrix(t.id)}
                            for t in lay.theodolites},
            # the layout places the cube; the instrument body is drawn just behind it
            "tracker": cube_pos + np.array([0.0, 0.12, 0.0]), "cube": cube_pos,
            "bracket": pos.get(bracket, cube_pos - (0, 0, 0.15)),
            "nominal_int_from_stand": nominal,
            "bracket_from_stand": (truth.attitude[bracket] if bracket else np.eye(3)),
            "truth_from_stand": {f: np.asarray(m) for f, m in truth.attitude.items()},
            "projection": self._proj, "internal": internal, "cube_frame": cube,
            "fov_deg": lay.instruments[0].fov_deg,
        }

    # -- explorer
    def graph(self, trans: list[TransitionView]) -> GraphView:
        impl = _FrameGraphImpl(trans)
        nodes = sorted({t.src for t in trans} | {t.dst for t in trans})
        edges = [GraphEdge(t.src, t.dst, float(np.max(t.sigma_arcsec())), t) for t in trans]
        return GraphView(nodes, edges, "core.frames", impl)

    # -- budget (core.budget) and planner (sim.planner)
    def budget_defaults(self) -> dict:
        """Editable what-if inputs, at the paper's values (``paper_budget().params``)."""
        from staralign.core import budget as bu
        b = bu.paper_budget()
        th = bu.evaluate(b, b.variants[0], "model").get("theodolite")
        return {"points": int(b.param("points", "low")),
                "repeats": int(b.param("repeats", "low")),
                "fov_deg@low": b.param("fov_deg", "low"),
                "fov_deg@high": b.param("fov_deg", "high"),
                "resolution_arcsec@low": b.param("resolution_arcsec", "low"),
                "resolution_arcsec@high": b.param("resolution_arcsec", "high"),
                "theodolite": float(th.xy) if th is not None else 3.0}

    def budget(self, params: dict) -> list[dict]:
        """``core.budget.budget_rows`` of the paper budget with ``params`` as what-ifs."""
        from staralign.core import budget as bu
        base = bu.paper_budget()
        d = self.budget_defaults()
        settings = [f"{k}={v:g}" for k, v in params.items() if k in d and float(v) != d[k]]
        b = bu.apply_overrides(base, settings)
        out = []
        for r in bu.budget_rows(b, base):
            if r.model is None:
                continue
            out.append({"table": r.table, "id": r.id, "variant": r.variant or "",
                        "item": r.item, "xy": r.model.xy, "z": r.model.z,
                        "base_xy": r.baseline.xy if r.baseline else None,
                        "base_z": r.baseline.z if r.baseline else None,
                        "printed": r.printed.text() if r.printed else "",
                        "settings": settings})
        return out

    def prediction(self, n_points: int, sigma_theod: float = 3.0,
                   sigma_star: float | None = None):
        """``sim.planner.predict`` of the planned scan (runs the solver: worker thread)."""
        from staralign.sim import planner
        if sigma_star is None:
            sigma_star = float(self._stand.layout.instruments[0].sigma_arcsec)
        fov = float(self._stand.layout.instruments[0].fov_deg)
        return planner.predict(planner.ScanPlan(points=int(n_points),
                                                theodolite_sigma_arcsec=sigma_theod,
                                                star_sigma_arcsec=sigma_star, fov_deg=fov),
                               instrument=self._instrument)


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


