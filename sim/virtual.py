"""The virtual stand in process: a complete Stage I op 2a session on the simulator.

Mutual sightings, autocollimations on the instrument and bracket cubes, the crosshair scan.
The readings go through objects implementing the device Protocols of
:mod:`staralign.core.devices` (Theodolite, StarTracker) backed directly by the simulator
(:mod:`staralign.sim.simulator`); the projection theodolite and the star tracker can instead
sit behind the simulated GeoCOM and STL/1 servers, read by the real drivers. The noise of
step k is drawn from ``default_rng([seed, 1, k])``, so a resumed session reproduces exactly
the observations an uninterrupted run would have taken, and the stand itself is rebuilt from
the stored seed.
"""
from __future__ import annotations

import functools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from staralign.core.runner import PlannedStep
from staralign.core.session import Equipment, observation, star_vector
from staralign.core.store import StoredObservation, StoreError

SIM_OPERATION = "stage1.op2a"
SIM_PARAMS_KIND = "simulated-stage1-op2a"
#: verification due date of the virtual devices whose profile entry names none
VIRTUAL_VERIFICATION_DUE = "2027-06-30"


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
    ``StandTruth`` protocol), backed by :class:`staralign.sim.simulator.VirtualStand` so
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
        from staralign.sim import simulator as sim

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
                    setting = (float(hz) % 360.0, float(v))
                    steps.append(PlannedStep(len(steps), "star", spec,
                                             f"{task.theodolite}+{task.instrument}",
                                             payload=setting, setting=setting))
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


@functools.lru_cache(maxsize=1)
def virtual_profile():
    """The shipped profile of the virtual stand (:func:`staralign.core.stand.load_virtual`),
    loaded once."""
    from staralign.core import stand

    return stand.load_virtual()


def _check_profile(profile, layout) -> None:
    """Refuse a profile that does not describe the simulator's stand (ids and projection)."""
    problems = []
    want = sorted(t.id for t in layout.theodolites)
    got = sorted(t.id for t in profile.theodolites)
    if got != want:
        problems.append(f"theodolites {got}, the virtual stand has {want}")
    want = sorted(i.id for i in layout.instruments)
    got = sorted(i.id for i in profile.instruments)
    if got != want:
        problems.append(f"instruments {got}, the virtual stand has {want}")
    proj = layout.projection_id
    if profile.projection != proj:
        problems.append(f"projection theodolite {profile.projection!r}, the virtual stand's is "
                        f"{proj!r}")
    if problems:
        raise ValueError(f"stand profile {profile.name!r} is not the virtual stand: "
                         + "; ".join(problems))


@dataclass
class VirtualStandSession:
    """The virtual stand in process (a :class:`staralign.core.session.StandSession`):
    everything needed to run (or resume) a simulated Stage I op 2a session.

    ``profile`` is the shipped virtual stand profile (ids, roles, plugins, serials of the
    devices); the stand itself (layout, truth) is the simulator's, rebuilt from the seed of
    ``params`` (:func:`simulated_params`).
    """

    params: dict
    layout: Any
    truth: Any
    stand: Any
    procedure: TaskProcedure
    theodolites: dict
    tracker: StandStarTracker
    setup: dict
    device_note: str
    profile: Any = None
    _servers: Any = None
    _coupled: Any = None
    _serial_theodolite: Any = None
    _serial_tracker: Any = None
    _proj: str | None = None

    @classmethod
    def build(cls, params: dict, *, serial: bool = True,
              profile: Any = None) -> VirtualStandSession:
        """The session of ``params``; ``serial``: the projection theodolite and the star
        tracker behind the simulated GeoCOM and STL/1 servers, read by the real drivers.
        ``profile`` (default: :func:`virtual_profile`) must describe the virtual stand."""
        from staralign.sim import simulator as sim

        profile = virtual_profile() if profile is None else profile
        seed = int(params["seed"])
        layout = sim.stage1_layout(int(params["points"]))
        _check_profile(profile, layout)
        layout, truth = sim.stage1_stand(seed, layout)
        stand = sim.VirtualStand(layout, truth)
        theos = {t.id: StandTheodolite(stand, t.id, profile.theodolite(t.id).serial)
                 for t in layout.theodolites}
        (ins,) = layout.instruments
        tracker = StandStarTracker(stand, ins.id, profile.instrument(ins.id).serial)
        skeleton = sim._session_skeleton(layout, truth)
        setup = skeleton.to_dict()
        setup.pop("observations", None)
        setup["truth"] = {**truth.to_dict(), "seed": seed}
        note = ("devices: virtual theodolites and star tracker implementing the "
                "staralign.core.devices Protocols, driving staralign.sim.simulator directly")
        self = cls(params, layout, truth, stand, _procedure(params, layout, truth, stand),
                   theos, tracker, setup, note, profile)
        if serial:
            self._attach_serial_devices()
        return self

    def _attach_serial_devices(self) -> None:
        """Put the projection theodolite and the star tracker behind the simulated GeoCOM and
        STL/1 servers (loopback TCP, pyserial ``socket://``) driven by the real drivers."""
        from staralign.plugins.leica_geocom.driver import LeicaGeoCOMTheodolite
        from staralign.plugins.serial_star_tracker.driver import SerialStarTracker
        from staralign.plugins.sim_devices.servers import start_sim_devices

        proj = self.layout.projection_id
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
            + " are virtual devices driving staralign.sim.simulator directly")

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

    def device(self, key: str):
        """The device object the scan reads for a stand id or a role name (``projection``,
        ``reference``, ...): the real GeoCOM / STL-1 driver of a serial simulated instrument,
        else the virtual theodolite or star tracker."""
        dev_id = self.profile.device(key).id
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

    def equipment(self) -> list[Equipment]:
        """Every device of the virtual stand, for the store and the report (the served
        instruments under the model and serial they report)."""
        def entry(dev_id: str, kind: str, model: str, serial: str, identity=None) -> Equipment:
            e = self.profile.device(dev_id)
            return Equipment(dev_id, kind, e.plugin, model, serial, e.certificate,
                             e.verification_due or VIRTUAL_VERIFICATION_DUE,
                             self.profile.role_of(dev_id),
                             {} if identity is None else identity.as_dict())

        out = []
        for tid, t in self.theodolites.items():
            if tid == self._proj:
                out.append(entry(tid, "theodolite", "sim-theodolite (GeoCOM)",
                                 self._coupled.serial))
            else:
                ident = t.identity()
                out.append(entry(tid, "theodolite", ident.model, t.serial, ident))
        if self._servers is not None:
            out.append(entry(self.tracker.iid, "star_tracker", "SIM-ST (STL/1)", "ST-0001"))
        else:
            ident = self.tracker.identity()
            out.append(entry(self.tracker.iid, "star_tracker", ident.model, self.tracker.serial,
                             ident))
        return out

    def measure(self, step: PlannedStep) -> dict:
        """Aim the devices as the step says, read them, return the observation.

        The noise of step ``k`` comes from ``default_rng([seed, 1, k])`` whichever path the
        readings take, so the serial and the direct path give the same observations.
        """
        from staralign.core.devices import PositionTo, ReadAngles, ReadStars

        rng = np.random.default_rng([int(self.params["seed"]), 1, step.index])
        spec = step.spec
        st = self.stand
        tid = spec["theodolite"]
        circle = spec.get("circle", "I")
        s_true = None
        if step.type == "sighting":
            s_theo = st.towards(tid, spec["target"])
        elif step.type == "autocollimation":
            s_theo = st.autocollimation_los(tid, spec["frame"], spec["face"])
        elif step.type == "star":
            if step.setting is None:
                raise ValueError(f"step {step.index}: a star step without a setting to dial")
            hz_set, v_set = step.setting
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
        obs = observation(spec, r)
        if step.type == "star":
            if serial:
                frame = self._serial_tracker.read_stars(ReadStars(mode="vectors"))
            else:
                self.tracker.rng = rng
                self.tracker.illuminate(s_true)
                frame = self.tracker.read_stars(ReadStars(mode="vectors"))
                self.tracker.illuminate(None)
            obs["vector"] = star_vector(frame, f"step {step.index}: star tracker")
        return obs


def simulated_params(*, seed: int, points: int, delay: float,
                     procedure: str | None = None) -> dict:
    """Parameters stored with a simulated session; enough to rebuild it exactly on resume.

    ``procedure``: ``"procedures.Op2a"`` (Table 2 op 2a of :mod:`staralign.core.procedures`,
    the default) or ``"simulator.tasks"`` (the simulator's own
    Stage I task list: also the bracket cube and all three mutual sightings).
    """
    if procedure is None:
        procedure = "procedures.Op2a"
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
