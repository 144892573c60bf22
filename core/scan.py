"""Scan runner: drives a procedure through devices and stores each observation as it is taken.

Qt-free; usable from the CLI and from a GUI worker thread. The contract that makes a scan
crash-safe:

1. the procedure is *resumable*: given the observations already stored for the session it
   yields the remaining steps, each with its index in the plan;
2. each observation is written in its own durable transaction
   (:meth:`staralign.core.store.SessionStore.add_observation`) and only then acknowledged
   (``on_observation`` callback, e.g. a JSON line on stdout);
3. ``(session, step)`` is unique in the store, so a step can never be stored twice.

Killed at any moment, a session therefore holds a prefix of its plan, every acknowledged
observation is in it, and :meth:`ScanRunner.run` on a fresh process continues with the first
step not yet stored.

Hooks: :class:`ScanControl` (thread-safe pause / resume / abort, checked between steps and
during the inter-step delay), ``progress(done, total, step)`` and ``on_observation(event)``.
"""
from __future__ import annotations

import math
import threading
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
from staralign.core.store import SessionStore, StoredObservation, StoreError


@dataclass(frozen=True)
class PlannedStep:
    """One step of a plan: what to measure (observation-file keys without the readings).

    ``spec`` holds e.g. ``{"type": "autocollimation", "theodolite": "T1", "frame": "st1.cube",
    "face": "+X", "circle": "I", "repeat": 0}``; ``device`` names the device that takes it.
    ``payload`` is the procedure's own step object (opaque to the runner).
    """

    index: int
    type: str
    spec: dict
    device: str
    payload: Any = None


class Procedure(Protocol):
    """A resumable step generator."""

    #: total number of steps of the plan
    total: int

    def steps(self, taken: Sequence[StoredObservation]) -> Iterable[PlannedStep]:
        """The steps still to take, in order, given the observations already stored."""


#: takes one step on the devices and returns the observation (observation-file dict)
Measure = Callable[[PlannedStep], dict]


@dataclass(frozen=True)
class ScanEvent:
    """An acknowledged observation: it is durably stored when this is delivered."""

    session_id: int
    step: int
    type: str
    observation_id: int
    observation: dict
    device: str
    taken: str
    done: int
    total: int

    def as_json(self) -> dict:
        return {"session": self.session_id, "step": self.step, "type": self.type,
                "id": self.observation_id, "device": self.device, "taken": self.taken,
                "done": self.done, "total": self.total, "observation": self.observation}


@dataclass
class ScanOutcome:
    session_id: int
    status: str  # "complete" or "interrupted"
    taken_now: int  # observations stored by this run
    done: int  # observations stored in total
    total: int
    error: str | None = None
    results: list = field(default_factory=list)


class ScanAborted(Exception):
    pass


class ScanControl:
    """Thread-safe pause / resume / abort for a running scan."""

    def __init__(self) -> None:
        self._run = threading.Event()
        self._run.set()
        self._abort = threading.Event()

    def pause(self) -> None:
        self._run.clear()

    def resume(self) -> None:
        self._run.set()

    def abort(self) -> None:
        self._abort.set()
        self._run.set()

    @property
    def paused(self) -> bool:
        return not self._run.is_set()

    @property
    def aborted(self) -> bool:
        return self._abort.is_set()

    def checkpoint(self) -> None:
        """Block while paused; raise :class:`ScanAborted` once aborted."""
        while not self._run.wait(0.1):
            pass
        if self._abort.is_set():
            raise ScanAborted("scan aborted by the operator")

    def sleep(self, seconds: float) -> None:
        """Sleep ``seconds`` unless aborted meanwhile (pauses are honoured afterwards)."""
        if seconds > 0 and self._abort.wait(seconds):
            raise ScanAborted("scan aborted by the operator")
        self.checkpoint()


class ScanRunner:
    """Run (or resume) one session of ``procedure`` on the devices behind ``measure``."""

    def __init__(self, store: SessionStore, session_id: int, procedure: Procedure,
                 measure: Measure, *, control: ScanControl | None = None,
                 on_observation: Callable[[ScanEvent], None] | None = None,
                 progress: Callable[[int, int, PlannedStep | None], None] | None = None,
                 delay: float = 0.0,
                 on_finished: Callable[[SessionStore, int], list] | None = None) -> None:
        self.store = store
        self.session_id = session_id
        self.procedure = procedure
        self.measure = measure
        self.control = control or ScanControl()
        self.on_observation = on_observation
        self.progress = progress
        self.delay = float(delay)
        self.on_finished = on_finished

    def run(self) -> ScanOutcome:
        total = int(self.procedure.total)
        taken = self.store.observations(self.session_id)
        stored_steps = {o.step for o in taken}
        done = len(taken)
        taken_now = 0
        if self.progress:
            self.progress(done, total, None)
        try:
            for step in self.procedure.steps(taken):
                if step.index in stored_steps:
                    raise StoreError(f"procedure asked again for step {step.index}, "
                                     "which is already stored")
                self.control.sleep(self.delay)
                obs = dict(self.measure(step))
                obs.setdefault("type", step.type)
                accept = getattr(self.procedure, "accept", None)
                if accept is not None and step.payload is not None:
                    obs = dict(accept(step.payload, obs))  # the procedure's own checks
                if obs["type"] != step.type:
                    raise StoreError(f"step {step.index}: measured a {obs['type']!r}, "
                                     f"plan says {step.type!r}")
                when = _now()
                oid = self.store.add_observation(self.session_id, step.index, obs,
                                                 device=step.device, taken=when)
                # durable from here on: acknowledge
                stored_steps.add(step.index)
                done += 1
                taken_now += 1
                stored = StoredObservation(oid, self.session_id, step.index, step.type,
                                           step.device, obs.get("circle"),
                                           int(obs.get("repeat", 0)), when, obs, False)
                taken.append(stored)
                if self.on_observation:
                    self.on_observation(ScanEvent(self.session_id, step.index, step.type, oid,
                                                  obs, step.device, when, done, total))
                if self.progress:
                    self.progress(done, total, step)
        except ScanAborted as exc:
            self.store.set_status(self.session_id, "interrupted", why=str(exc))
            return ScanOutcome(self.session_id, "interrupted", taken_now, done, total,
                               error=str(exc))
        except BaseException as exc:
            # device failure, KeyboardInterrupt...: leave a resumable session behind
            try:
                self.store.set_status(self.session_id, "interrupted",
                                      why=f"{type(exc).__name__}: {exc}")
            except Exception:
                pass
            raise
        missing = total - len(stored_steps)
        if missing:
            why = f"procedure ended with {missing} of {total} steps not taken"
            self.store.set_status(self.session_id, "interrupted", why=why)
            return ScanOutcome(self.session_id, "interrupted", taken_now, done, total, why)
        results = self.on_finished(self.store, self.session_id) if self.on_finished else []
        self.store.set_status(self.session_id, "complete")
        return ScanOutcome(self.session_id, "complete", taken_now, done, total,
                           results=list(results or []))


def _now() -> str:
    from staralign.core.store import utc_now

    return utc_now()



# =========================================================================== simulated stand
#
# A complete Stage I op 2a session on the virtual stand (staralign.core.simulator): mutual
# sightings, autocollimations on the instrument and bracket cubes, the crosshair scan. The
# readings go through objects implementing the device Protocols of staralign.core.devices
# (Theodolite, StarTracker) backed directly by the simulator. The noise of step k is drawn from
# ``default_rng([seed, k])``, so a resumed session reproduces exactly the observations an
# uninterrupted run would have taken, and the stand itself is rebuilt from the stored seed.

SIM_OPERATION = "stage1.op2a"
SIM_PARAMS_KIND = "simulated-stage1-op2a"


class StandTheodolite:
    """A theodolite on the virtual stand (``devices.Theodolite``).

    Where it points is set by :meth:`aim` (the operator turning the instrument); ``read_angles``
    then returns the circle readings with the simulator's noise.
    """

    def __init__(self, stand, tid: str, serial: str):
        self.stand = stand
        self.tid = tid
        self.serial = serial
        self._los = None
        self._circle = "I"
        self.rng = None
        self._open = False

    def connect(self, timeout: float) -> None:
        self._open = True

    def close(self) -> None:
        self._open = False

    def identity(self, cmd=None):
        from staralign.core.devices import Identity

        return Identity("StarAlign", "virtual theodolite", self.serial, "sim")

    def aim(self, s_theo, circle: str = "I") -> None:
        """Point the telescope along ``s_theo`` (true line of sight, theodolite frame)."""
        self._los = np.asarray(s_theo, float)
        self._circle = circle

    def read_angles(self, cmd=None):
        from staralign.core.devices import DeviceError, TheodoliteReading

        if not self._open:
            raise DeviceError(f"theodolite {self.tid} is not connected")
        if self._los is None:
            raise DeviceError(f"theodolite {self.tid} is not aimed at anything")
        hz, v = self.stand.theodolite_reading(self.tid, self._los, self._circle, self.rng)
        return TheodoliteReading(math.radians(hz), math.radians(v), self._circle,
                                 compensator_on=True, source=f"virtual {self.tid}")


class StandStarTracker:
    """The star tracker on the virtual stand (``devices.StarTracker``): it sees the beam that
    the projection theodolite currently sends (:meth:`illuminate`)."""

    def __init__(self, stand, iid: str, serial: str):
        self.stand = stand
        self.iid = iid
        self.serial = serial
        self._beam = None
        self.rng = None
        self._seq = 0

    def connect(self, timeout: float) -> None:
        pass

    def close(self) -> None:
        pass

    def identity(self, cmd=None):
        from staralign.core.devices import Identity

        return Identity("StarAlign", "virtual star tracker", self.serial, "sim")

    def camera(self):
        from staralign.core.devices import CameraParams

        return CameraParams()

    def illuminate(self, s_stand) -> None:
        self._beam = None if s_stand is None else np.asarray(s_stand, float)

    def read_stars(self, cmd=None):
        from staralign.core.devices import Star, StarFrame

        self._seq += 1
        if self._beam is None:
            return StarFrame((), self._seq)
        u = self.stand.tracker_report(self.iid, self._beam, self.rng)
        stars = () if u is None else (Star(tuple(float(x) for x in u)),)
        return StarFrame(stars, self._seq)

    def read_attitude(self, cmd=None):
        from staralign.core.devices import Attitude

        return Attitude(None, self._seq)  # one artificial star: no attitude


class CoupledStandTruth:
    """The projection theodolite and the star tracker of the virtual stand, in the shape the
    simulated GeoCOM / STL/1 servers of ``staralign.plugins.sim_devices`` expect (their
    ``StandTruth`` protocol), backed by :class:`staralign.core.simulator.VirtualStand` so
    what the served instruments report is the stand that the rest of the session measures.
    """

    def __init__(self, stand, theodolite: str, instrument: str, serial: str = "300001"):
        import threading as _th

        from staralign.core.devices import CameraParams

        self.stand = stand
        self.tid = theodolite
        self.iid = instrument
        self.serial = serial
        self.compensator_on = True
        self.camera = CameraParams()
        self.hz_deg, self.v_deg, self.face = 0.0, 90.0, "I"
        self.rng = None
        self._lock = _th.RLock()

    def _los(self):
        from staralign.core.readings import line_of_sight

        return line_of_sight(self.hz_deg, self.v_deg, "I")

    def theodolite_reading(self):
        with self._lock:
            hz, v = self.stand.theodolite_reading(self.tid, self._los(), self.face, self.rng)
            return hz, v, self.face

    def point(self, hz_deg: float, v_deg: float) -> None:
        from staralign.core.readings import to_face_one

        with self._lock:
            self.hz_deg, self.v_deg = to_face_one(hz_deg, v_deg, self.face)

    def change_face(self) -> None:
        with self._lock:
            self.face = "II" if self.face == "I" else "I"

    def star_vectors(self):
        with self._lock:
            s_stand = self.stand.from_theodolite(self.tid, self._los())
            u = self.stand.tracker_report(self.iid, s_stand, self.rng)
            return [] if u is None else [u]

    def incline_rad(self):
        return (0.0, 0.0)


class TaskProcedure:
    """The steps of a simulator layout's task list, in order (resumable)."""

    def __init__(self, layout, stand):
        from staralign.core import simulator as sim

        steps: list[PlannedStep] = []
        for task in layout.tasks:
            if isinstance(task, sim.Sighting):
                for a, b in ((task.a, task.b), (task.b, task.a)):
                    spec = {"type": "sighting", "theodolite": a, "target": b, "circle": "I"}
                    steps.append(PlannedStep(len(steps), "sighting", spec, a))
            elif isinstance(task, sim.Autocollimation):
                spec = {"type": "autocollimation", "theodolite": task.theodolite,
                        "frame": task.frame, "face": task.face, "circle": "I"}
                steps.append(PlannedStep(len(steps), "autocollimation", spec, task.theodolite))
            elif isinstance(task, sim.Scan):
                # face-I settings of the nodes around the boresight setting of the projection
                # theodolite (found on the stand by pointing the star onto the boresight)
                hz0, v0 = stand.boresight_reading(task.theodolite, task.instrument)
                for p, (hz, v) in enumerate(task.settings(hz0, v0)):
                    spec = {"type": "star", "theodolite": task.theodolite,
                            "instrument": task.instrument, "point": p, "circle": "I"}
                    steps.append(PlannedStep(len(steps), "star", spec,
                                             f"{task.theodolite}+{task.instrument}",
                                             payload=(float(hz) % 360.0, float(v))))
            else:
                raise TypeError(f"unknown task {task!r}")
        self.plan = steps
        self.total = len(steps)

    def steps(self, taken: Sequence[StoredObservation]) -> Iterable[PlannedStep]:
        done = {o.step for o in taken}
        for o in taken:
            if o.step >= self.total or self.plan[o.step].type != o.type:
                raise StoreError(f"stored step {o.step} ({o.type}) does not match the plan of "
                                 "this session; cannot resume")
        return [s for s in self.plan if s.index not in done]


@dataclass
class SimulatedSession:
    """Everything needed to run (or resume) a simulated Stage I op 2a session."""

    params: dict
    layout: Any
    truth: Any
    stand: Any
    procedure: TaskProcedure
    theodolites: dict
    tracker: StandStarTracker
    setup: dict
    device_note: str
    _servers: Any = None
    _coupled: Any = None
    _serial_theodolite: Any = None
    _serial_tracker: Any = None
    _proj: str | None = None

    @classmethod
    def build(cls, params: dict, *, serial: bool = True) -> SimulatedSession:
        from staralign.core import simulator as sim

        seed = int(params["seed"])
        layout = sim.stage1_layout(int(params["points"]))
        truth = sim.make_truth(layout, np.random.default_rng(np.random.SeedSequence(seed)
                                                              .spawn(2)[0]))
        stand = sim.VirtualStand(layout, truth)
        theos = {t.id: StandTheodolite(stand, t.id, f"VT-{k + 1:04d}")
                 for k, t in enumerate(layout.theodolites)}
        (ins,) = layout.instruments
        tracker = StandStarTracker(stand, ins.id, "VST-0001")
        skeleton = sim._session_skeleton(layout, truth)
        setup = skeleton.to_dict()
        setup.pop("observations", None)
        setup["truth"] = {**truth.to_dict(), "seed": seed}
        note = ("devices: virtual theodolites and star tracker implementing the "
                "staralign.core.devices Protocols, driving staralign.core.simulator directly")
        self = cls(params, layout, truth, stand, _procedure(params, layout, truth, stand),
                   theos, tracker, setup, note)
        if serial:
            self._attach_serial_devices()
        return self

    def _attach_serial_devices(self) -> None:
        """Put the projection theodolite and the star tracker behind the simulated GeoCOM and
        STL/1 servers (loopback TCP, pyserial ``socket://``) driven by the real drivers."""
        try:
            from staralign.plugins.leica_geocom.driver import LeicaGeoCOMTheodolite
            from staralign.plugins.serial_star_tracker.driver import SerialStarTracker
            from staralign.plugins.sim_devices.servers import start_sim_devices
        except ImportError:
            return
        proj = next(t.id for t in self.layout.theodolites if t.role == "projection")
        coupled = CoupledStandTruth(self.stand, proj, self.tracker.iid)
        self._coupled = coupled
        self._servers = start_sim_devices(coupled)  # type: ignore[arg-type]
        self._serial_theodolite = LeicaGeoCOMTheodolite(self._servers.theodolite.url,
                                                        timeout_s=5.0)
        self._serial_tracker = SerialStarTracker(self._servers.star_tracker.url, timeout_s=5.0)
        self._proj = proj
        self.device_note = (
            f"devices: {proj} and {self.tracker.iid} through the simulated GeoCOM and STL/1 "
            "instruments of staralign.plugins.sim_devices (real drivers, loopback serial "
            "transport); the autocollimating theodolites "
            + ", ".join(t for t in self.theodolites if t != proj)
            + " are virtual devices driving staralign.core.simulator directly")

    def connect(self) -> None:
        for t in self.theodolites.values():
            t.connect(1.0)
        self.tracker.connect(1.0)
        if self._servers is not None:
            self._serial_theodolite.connect(5.0)
            self._serial_tracker.connect(5.0)

    def close(self) -> None:
        for t in self.theodolites.values():
            t.close()
        self.tracker.close()
        if self._servers is not None:
            self._serial_theodolite.close()
            self._serial_tracker.close()
            self._servers.stop()
            self._servers = None

    def device(self, dev_id: str):
        """The device object the scan reads for ``dev_id``: the real GeoCOM / STL-1 driver of
        a serial simulated instrument, else the virtual theodolite or star tracker."""
        if self._servers is not None and dev_id == self._proj:
            return self._serial_theodolite
        if dev_id == self.tracker.iid:
            return self._serial_tracker if self._servers is not None else self.tracker
        try:
            return self.theodolites[dev_id]
        except KeyError:
            raise KeyError(f"no simulated device {dev_id!r}") from None

    def faults(self, dev_id: str):
        """Fault injection of the simulated server behind ``dev_id`` (``Faults`` of
        plugins/sim_devices: drop, delay, garbage, disconnect...), or ``None`` for a virtual
        device with no server."""
        if self._servers is None:
            return None
        if dev_id == self._proj:
            return self._servers.theodolite.faults
        if dev_id == self.tracker.iid:
            return self._servers.star_tracker.faults
        return None

    def equipment(self) -> list[tuple[str, str, str, str]]:
        """``(role, kind, model, serial)`` of every simulated device."""
        out = []
        for tid, t in self.theodolites.items():
            if tid == self._proj:
                out.append((tid, "theodolite", "sim-theodolite (GeoCOM)", self._coupled.serial))
            else:
                out.append((tid, "theodolite", t.identity().model, t.serial))
        if self._servers is not None:
            out.append((self.tracker.iid, "star_tracker", "SIM-ST (STL/1)", "ST-0001"))
        else:
            out.append((self.tracker.iid, "star_tracker", self.tracker.identity().model,
                        self.tracker.serial))
        return out

    def measure(self, step: PlannedStep) -> dict:
        """Aim the devices as the step says, read them, return the observation.

        The noise of step ``k`` comes from ``default_rng([seed, 1, k])`` whichever path the
        readings take, so the serial and the direct path give the same observations.
        """
        from staralign.core.devices import DeviceError, PositionTo, ReadAngles, ReadStars

        rng = np.random.default_rng([int(self.params["seed"]), 1, step.index])
        spec = step.spec
        st = self.stand
        tid = spec["theodolite"]
        circle = spec.get("circle", "I")
        s_true = None
        if step.type == "sighting":
            d = st._position(spec["target"]) - st._position(tid)
            s_theo = st.to_theodolite(tid, d / np.linalg.norm(d))
        elif step.type == "autocollimation":
            s_theo = -st.to_theodolite(tid, st.face_normal_stand(spec["frame"], spec["face"]))
        elif step.type == "star":
            setting = getattr(step.payload, "setting", step.payload)  # procedures.Step or tuple
            hz_set, v_set = setting
            s_true = st.projected_direction(tid, hz_set, v_set, circle)
            s_theo = st.to_theodolite(tid, s_true)
        else:
            raise ValueError(f"unknown step type {step.type!r}")
        serial = self._servers is not None and tid == self._proj
        if serial:
            from staralign.core.readings import reading_from_los

            self._coupled.rng = rng
            hz, v = reading_from_los(s_theo, "I")
            self._serial_theodolite.position(PositionTo(math.radians(hz), math.radians(v)))
            r = self._serial_theodolite.read_angles(ReadAngles())
        else:
            theo = self.theodolites[tid]
            theo.rng = rng
            theo.aim(s_theo, circle)
            r = theo.read_angles(ReadAngles())
        obs = dict(spec)
        obs.update(hz_deg=r.hz_deg % 360.0, v_deg=r.v_deg, circle=r.circle)
        # the compensator state travels with the reading, so Procedure.accept can refuse a
        # reading taken with the compensator off or tilted beyond its range
        rd = r.as_dict()
        for key in ("compensator", "length_incline_arcsec", "cross_incline_arcsec"):
            if rd.get(key) is not None:
                obs[key] = rd[key]
        if step.type == "star":
            if serial:
                frame = self._serial_tracker.read_stars(ReadStars(mode="vectors"))
            else:
                self.tracker.rng = rng
                self.tracker.illuminate(s_true)
                frame = self.tracker.read_stars(ReadStars(mode="vectors"))
                self.tracker.illuminate(None)
            if len(frame.stars) != 1:
                raise DeviceError(f"step {step.index}: star tracker saw {len(frame.stars)} "
                                  "stars, expected 1 (outside the field of view?)")
            v = np.asarray(frame.stars[0].vector, float)
            obs["vector"] = [float(x) for x in v / np.linalg.norm(v)]
        return obs


def simulated_params(*, seed: int, points: int, delay: float,
                     procedure: str | None = None) -> dict:
    """Parameters stored with a simulated session; enough to rebuild it exactly on resume.

    ``procedure``: ``"procedures.Op2a"`` (Table 2 op 2a of :mod:`staralign.core.procedures`,
    the default when that module is present) or ``"simulator.tasks"`` (the simulator's own
    Stage I task list: also the bracket cube and all three mutual sightings).
    """
    if procedure is None:
        try:
            from staralign.core import procedures  # noqa: F401
            procedure = "procedures.Op2a"
        except ImportError:
            procedure = "simulator.tasks"
    if procedure not in ("procedures.Op2a", "simulator.tasks"):
        raise ValueError(f"unknown procedure {procedure!r}")
    return {"kind": SIM_PARAMS_KIND, "simulated": True, "seed": int(seed),
            "points": int(points), "delay": float(delay), "procedure": procedure}


def _procedure(params: dict, layout, truth, stand):
    """The session's step generator, as recorded in its parameters."""
    name = params.get("procedure", "simulator.tasks")
    if name == "simulator.tasks":
        return TaskProcedure(layout, stand)
    from staralign.core import procedures as pr

    (inst,) = layout.instruments
    scan = next(t for t in layout.tasks if type(t).__name__ == "Scan")
    faces = {f: {k: [float(x) for x in v] for k, v in fn.items()}
             for f, fn in truth.faces.items()}
    cfg = pr.StandConfig(
        reference=layout.reference_id, projection=scan.theodolite, instrument=inst.id,
        internal=inst.frame, normals=faces,
        sigma_theodolite_arcsec={t.id: t.sigma_arcsec for t in layout.theodolites},
        sigma_star_arcsec=inst.sigma_arcsec, scan_points=int(params["points"]),
        scan_step_deg=float(scan.step_deg),
        boresight=stand.boresight_reading(scan.theodolite, inst.id))
    return pr.Op2a(cfg)


# =========================================================================== results

def operation_label(kinds: dict[str, str], instruments: dict[str, str], src: str,
                    dst: str) -> str:
    """Table 2 operation a transition belongs to (``kinds``: frame id -> kind; ``instruments``:
    internal frame id -> instrument id)."""
    ks, kd = kinds.get(src), kinds.get(dst)
    if ks == "internal" and kd == "cube":
        inst = instruments.get(src, "")
        return "stage1.op2a" if dst.startswith(inst + ".") else "stage1.op2b"
    if ks == "cube" and kd == "cube":
        return "stage1.op2b"
    if "mount" in (ks, kd):
        return "stage1.op1" if "internal" not in (ks, kd) else "stage1.op3"
    return "transition"


def solve_and_store(store: SessionStore, session_id: int, *, reuse: bool = True) -> list[int]:
    """Solve the session's (non-excluded) observations and store the solution (chi-square,
    residuals per stored step), every transition with its covariance and provenance, and the
    frame-graph snapshot, in one transaction. Returns the new result ids.

    ``reuse`` (default): when the latest stored solution was made by this solver from exactly
    the observations (ids) in use now, nothing is added and its result ids are returned, so a
    scan killed between storing its solution and being marked complete, then resumed, does not
    get a second, identical solution. ``reuse=False`` always adds a new solution.
    """
    from staralign.core import export, obsfile, solver

    doc = export.observation_document(store, session_id)
    steps = [o["step"] for o in doc["observations"]]
    ids = {o.step: o.id for o in store.observations(session_id)}
    used = [ids[k] for k in steps]
    if reuse:
        sols = store.solutions(session_id)
        if (sols and sols[-1].solver == SOLVER_NAME
                and sols[-1].summary.get("observations") == used):
            return [r.id for r in store.results(session_id, sols[-1].id)]
    session = obsfile.from_dict(doc)
    sol = solver.solve(session)
    kinds = {f.id: f.kind for f in session.frames}
    insts = {i.frame: i.id for i in session.instruments}
    residuals = []
    for r in sol.residuals:
        step = steps[r.observation]
        residuals.append({"step": step, "observation_id": ids[step], "part": r.part,
                          "type": r.type, "arcsec": list(r.arcsec),
                          "normalised": list(r.normalised), "outlier": r.outlier})
    summary = {"dof": sol.dof, "iterations": sol.iterations, "p_value": sol.p_value,
               "azimuth_deg": sol.azimuth_deg, "azimuth_sigma_arcsec": sol.azimuth_sigma_arcsec,
               "vertical_checks": [dict(vc.__dict__) for vc in sol.vertical_checks],
               "warnings": list(sol.warnings), "n_outliers": len(sol.outliers),
               "observations": used}
    results = []
    for t in sol.transitions:
        op = operation_label(kinds, insts, t.frm, t.to)
        results.append({"operation": op, "src": t.frm, "dst": t.to, "matrix": t.matrix,
                        "covariance": t.cov, "covariance_axes": "src",
                        "provenance": {"observations": used, "operation": op,
                                       "solver": SOLVER_NAME,
                                       "chi2": sol.chi2, "dof": sol.dof}})
    graph = None
    try:
        from staralign.core.frames import FrameGraph
    except ImportError:
        FrameGraph = None  # noqa: N806
    if FrameGraph is not None:
        # the solution id is not known before the insert: the graph's provenance names the
        # session and the observations; the snapshot's label names the solution
        g = FrameGraph()
        sol.to_frame_graph(g, provenance={"session": session_id, "observations": len(used)})
        graph = g.to_dict()
    _, rids = store.add_solution(session_id, solver=SOLVER_NAME, chi2=sol.chi2, dof=sol.dof,
                                 residuals=residuals, summary=summary, results=results,
                                 frame_graph=graph)
    return rids


SOLVER_NAME = "staralign.core.solver.solve"
