"""The whole virtual stand of one seed on real serial ports (``staralign simulate stand``).

Every theodolite of the simulator's Stage I stand (T1, T2, T3) is served as a motorised GeoCOM
instrument (positioning, change of face, fine pointing) and the star tracker as an STL/1
instrument, each on its own pseudo-terminal (or loopback TCP port), all coupled through one
truth: the :class:`~staralign.sim.simulator.VirtualStand` drawn from the seed as the in-process
virtual stand draws it (``make_truth`` on the first child of ``SeedSequence(seed)``, the
mounting frame drawn after the frames of ``stage1_layout``).

What stands on the stand is a *set-up* (:func:`~staralign.sim.simulator.stage1_setup_layout`):
``op1`` the bracket (its cube, the plane-parallel mirror on the mounting plane with its wedge,
the pattern-ruler mirror on the class pins; no instrument, no tracker), ``op2a`` the instrument
on its own fixture (its cube, the star tracker), ``op2b`` the instrument in the bracket (both
cubes, the tracker). The truth is the same for every set-up of one seed, so sessions of ops 1,
2a and 2b combine into ops 3/4. Theodolites named ``manual`` are read by eye: no port, but their
telescopes stay on the stand (:meth:`CoupledStand.aim`: where the operator turns them).

* Each theodolite has its own telescope (true line of sight in its frame, face). A reading is
  ``VirtualStand.theodolite_reading(tid, los, face, rng)`` with the layout's sigma, from one
  seeded noise stream.
* ``AUT_FineAdjust`` on theodolite X snaps its line of sight onto the target nearest to its
  current pointing within the search window (GeoCOM ``dSrchHz`` / ``dSrchV``, on the circles):
  the autocollimation direction of a cube or mount face of the set-up (minus the face normal,
  in X's frame) whose frame lies in front of the telescope, or the direction to another
  theodolite (mutual sighting). Nothing there: 8710 ``AUT_NO_TARGET`` and the telescope stays
  where it was.
* The star tracker reports the star projected along the projection theodolite's current line
  of sight (``VirtualStand.tracker_report``), nothing when it falls outside the field of view
  (``fov_deg``, as in process; centroids only for stars that fall on the detector).

One lock guards the shared truth, so the servers' threads may ask at once.

:func:`stand_profile` writes the matching stand profile (``staralign.core.stand`` format): the
devices' plugins and ports, the frames with their calibrated face normals (what a calibration
certificate would give, not the truth's attitudes; every frame of the stand, whether it stands
there in the set-up or not), ``roles`` (projection, cube, bracket_cube, mount), ``setup``, the
hand-read theodolites as ``manual-theodolite`` with no port and, per theodolite,
the nominal face-I setting of every target of the set-up, computed from the truth and then
perturbed by 0.05 to 0.2 degrees, so that fine pointing is really needed.
:func:`truth_document` is the truth (``{"transitions": [{"from", "to", "matrix"}, ...]}``,
``M[to <- from]``) for tests; no estimator reads it.
"""
from __future__ import annotations

import json
import math
import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from staralign.core.devices import CameraParams
from staralign.core.files import write_text_atomic
from staralign.core.readings import line_of_sight, reading_from_los, wrap180
from staralign.core.rotations import ARCSEC
from staralign.sim.simulator import (
    STAGE1_SETUPS,
    Autocollimation,
    Scan,
    Sighting,
    StandLayout,
    StandTruth,
    VirtualStand,
    stage1_ops_layout,
    stage1_setup_layout,
    stage1_setup_stand,
    stage1_stand,
)
from staralign.sim.stage2 import (
    STAGE2_SETUPS,
    stage2_setup_stand,
    stand_spacecraft,
    survey_settings,
)

#: every set-up the virtual stand serves: the Stage I arrangements and the spacecraft
SETUPS = STAGE1_SETUPS + STAGE2_SETUPS

#: a face is a fine-pointing target only if its frame lies within this angle of the telescope
VISIBLE_CONE_DEG = 20.0
#: the nominal settings are the true ones moved by this much (degrees), in a random direction
NOMINAL_OFFSET_DEG = (0.05, 0.2)
#: compensator tilts reported by every served theodolite (radians): cross, length
INCLINE_RAD = (2.0 * ARCSEC, -1.5 * ARCSEC)
BORESIGHT = "boresight"


@dataclass
class _Telescope:
    los: np.ndarray  #: true line of sight, theodolite frame
    face: str = "I"
    locked_on: str | None = None  #: the target of the last successful fine adjustment


class CoupledStand:
    """One truth for every served instrument; thread-safe (one lock)."""

    def __init__(self, layout: StandLayout, truth: StandTruth, seed: int = 0,
                 camera: CameraParams | None = None):
        self.layout = layout
        self.truth = truth
        self.seed = seed
        self.stand = VirtualStand(layout, truth)
        self.camera = camera or CameraParams()
        self.lock = threading.RLock()
        # the readings' noise: independent for each set-up of one seed (sessions of op 1, 2a
        # and 2b of one stand are combined by ops 3/4, which must see independent errors)
        setup = str(layout.meta.get("setup", ""))
        key = [seed, 2] if setup in ("", "op2b") else [seed, 2, SETUPS.index(setup) + 1]
        self._rng = np.random.default_rng(key)
        self._telescopes = {t.id: _Telescope(line_of_sight(0.0, 90.0, "I"))
                            for t in layout.theodolites}
        #: the projection theodolite (none around the spacecraft in Stage II)
        self.projection = next((t.id for t in layout.theodolites if t.role == "projection"),
                               None)
        #: the star tracker, when the set-up has the instrument
        self.instrument = layout.instruments[0].id if layout.instruments else None
        #: the frames standing on the stand in this set-up (the truth may know more)
        self.present = tuple(f.id for f in layout.frames if f.id in truth.faces)

    # ---- geometry (noise-free, theodolite frame)
    def targets(self, tid: str) -> dict[str, np.ndarray]:
        """Every fine-pointing target of ``tid``: ``"FRAME:FACE"`` (autocollimation, frames
        of the set-up, in front of it) and other theodolite ids (mutual sighting) -> true line
        of sight."""
        st = self.stand
        cone = float(self.layout.meta.get("visible_cone_deg", VISIBLE_CONE_DEG))
        out: dict[str, np.ndarray] = {}
        for frame in self.present:
            towards = st.towards(tid, frame) if frame in self.layout.positions_m else None
            for face in self.truth.faces[frame]:
                s = st.autocollimation_los(tid, frame, face)
                if towards is not None and _angle_deg(s, towards) > cone:
                    continue  # the mirror is not in front of the telescope
                out[f"{frame}:{face}"] = s
        for other in self._telescopes:
            if other != tid:
                out[other] = st.towards(tid, other)
        return out

    def target_los(self, tid: str, target: str) -> np.ndarray:
        """True line of sight of ``tid`` on a nominal key (``"FRAME:FACE"``, a theodolite id,
        ``"INSTRUMENT:boresight"``), whether or not fine pointing could find it."""
        name, _, face = target.partition(":")
        if face == BORESIGHT:
            return self.stand.boresight_los(tid, name)
        if face:
            return self.stand.autocollimation_los(tid, name, face)
        return self.stand.towards(tid, name)

    # ---- the telescopes
    def line_of_sight(self, tid: str) -> tuple[np.ndarray, str]:
        with self.lock:
            t = self._telescopes[tid]
            return t.los.copy(), t.face

    def locked_on(self, tid: str) -> str | None:
        with self.lock:
            return self._telescopes[tid].locked_on

    def reading(self, tid: str) -> tuple[float, float, str]:
        with self.lock:
            t = self._telescopes[tid]
            hz, v = self.stand.theodolite_reading(tid, t.los, t.face, self._rng)
            return hz % 360.0, v, t.face

    def point(self, tid: str, hz_deg: float, v_deg: float) -> None:
        with self.lock:
            t = self._telescopes[tid]
            t.los = line_of_sight(hz_deg, v_deg, t.face)
            t.locked_on = None

    def aim(self, tid: str, los) -> None:
        """Put the telescope of ``tid`` on the true line of sight ``los`` (its frame): the
        operator's hands on a hand-read or hand-pointed theodolite."""
        with self.lock:
            t = self._telescopes[tid]
            t.los = np.asarray(los, float) / float(np.linalg.norm(los))
            t.locked_on = None

    def change_face(self, tid: str) -> None:
        with self.lock:
            t = self._telescopes[tid]
            t.face = "II" if t.face == "I" else "I"

    def fine_adjust(self, tid: str, search_hz: float, search_v: float) -> str | None:
        """Lock ``tid`` onto the target nearest to its pointing within ``|dHz| <= search_hz``
        and ``|dV| <= search_v`` (radians, on its circles); the target's name, or ``None``
        (the telescope stays)."""
        wh, wv = math.degrees(search_hz), math.degrees(search_v)
        with self.lock:
            t = self._telescopes[tid]
            hz0, v0 = reading_from_los(t.los, t.face)
            best, best_angle = None, math.inf
            targets = self.targets(tid)
            for name, s in targets.items():
                hz, v = reading_from_los(s, t.face)
                if abs(wrap180(hz - hz0)) > wh or abs(v - v0) > wv:
                    continue
                a = _angle_deg(s, t.los)
                if a < best_angle:
                    best, best_angle = name, a
            if best is None:
                return None
            t.los = targets[best]
            t.locked_on = best
            return best

    def star_vectors(self) -> list[np.ndarray]:
        """What the star tracker sees: the star projected by the projection theodolite."""
        if self.instrument is None:
            return []
        with self.lock:
            s_stand = self.stand.from_theodolite(self.projection,
                                                 self._telescopes[self.projection].los)
            u = self.stand.tracker_report(self.instrument, s_stand, self._rng)
            return [] if u is None else [u]

    # ---- the views the GeoCOM / STL/1 simulators drive
    def theodolite_view(self, tid: str, serial: str) -> TheodoliteView:
        return TheodoliteView(self, tid, serial)

    def tracker_view(self) -> TrackerView:
        return TrackerView(self)


def _angle_deg(a, b) -> float:
    c = float(np.dot(a, b)) / (float(np.linalg.norm(a)) * float(np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


@dataclass
class TheodoliteView:
    """One theodolite of a :class:`CoupledStand`, as :class:`~staralign.plugins.sim_devices.
    servers.GeoComSim` drives it (the ``StandTruth`` shape of ``plugins/sim_devices``)."""

    shared: CoupledStand
    tid: str
    serial: str
    compensator_on: bool = True

    @property
    def face(self) -> str:
        return self.shared.line_of_sight(self.tid)[1]

    def theodolite_reading(self) -> tuple[float, float, str]:
        return self.shared.reading(self.tid)

    def point(self, hz_deg: float, v_deg: float) -> None:
        self.shared.point(self.tid, hz_deg, v_deg)

    def change_face(self) -> None:
        self.shared.change_face(self.tid)

    def fine_adjust(self, search_hz: float, search_v: float) -> bool:
        return self.shared.fine_adjust(self.tid, search_hz, search_v) is not None

    def incline_rad(self) -> tuple[float, float]:
        return INCLINE_RAD if self.compensator_on else (0.0, 0.0)


@dataclass
class TrackerView:
    """The star tracker of a :class:`CoupledStand`, as ``StarTrackerSim`` drives it."""

    shared: CoupledStand
    attitude_wxyz: Any = None  # one artificial star: no attitude

    @property
    def camera(self) -> CameraParams:
        return self.shared.camera

    def star_vectors(self) -> list[np.ndarray]:
        return self.shared.star_vectors()


# --------------------------------------------------------------------------- the servers

@dataclass
class StandServers:
    """The served stand: one server per device (``servers[id].url`` is its port)."""

    shared: CoupledStand
    servers: dict[str, Any] = field(default_factory=dict)
    serials: dict[str, str] = field(default_factory=dict)
    transport: str = "pty"
    base: dict | None = None  #: the profile the served stand is based on
    setup: str = "op2a"  #: the set-up served (:data:`~staralign.sim.simulator.STAGE1_SETUPS`)
    manual: tuple[str, ...] = ()  #: theodolites read by eye (not served on a port)

    def ports(self) -> dict[str, str]:
        return {k: s.url for k, s in self.servers.items()}

    def stop(self) -> None:
        for s in self.servers.values():
            s.stop()

    def __enter__(self) -> StandServers:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def _camera_params(cam: dict) -> CameraParams:
    """The :class:`CameraParams` of an observation-file ``camera`` dict."""
    from staralign.core.camera import from_dict

    m = from_dict(cam)
    size = m.image_size_px or (2048, 2048)
    return CameraParams(m.focal_length_mm, m.pixel_pitch_um, int(size[0]), int(size[1]),
                        float(m.principal_point_px[0]), float(m.principal_point_px[1]),
                        m.k1, m.k2, m.k3, m.radius)


def _apply_base(layout: StandLayout, base: dict | None) -> CameraParams:
    """Give the layout the sigmas of the base profile's devices (same ids); its camera."""
    camera = CameraParams()
    if not base:
        return camera
    sig = {d.get("id"): d.get("sigma_arcsec") for key in ("theodolites", "instruments")
           for d in base.get(key, []) if isinstance(d, dict)}
    for spec in [*layout.theodolites, *layout.instruments]:
        if isinstance(sig.get(spec.id), (int, float)):
            spec.sigma_arcsec = float(sig[spec.id])
    iid = layout.instruments[0].id if layout.instruments else None
    for d in base.get("instruments", []):
        if isinstance(d, dict) and iid is not None and d.get("id") == iid and d.get("camera"):
            camera = _camera_params(d["camera"])
    return camera


def serve_stand(seed: int = 0, transport: str = "pty", base: dict | None = None,
                layout: StandLayout | None = None, *, setup: str = "op2a",
                manual=()) -> StandServers:
    """Start the GeoCOM theodolites and the STL/1 star tracker of the virtual stand of ``seed``
    on pseudo-terminals (``transport="pty"``, POSIX) or loopback TCP (``"socket"``).

    ``setup``: the arrangement on the stand (``"op1"``, ``"op2a"``, ``"op2b"``,
    :func:`~staralign.sim.simulator.stage1_setup_layout`); the truth is the same for every
    set-up of one seed. ``manual``: ids of theodolites read by eye: they stay on the stand
    (their telescopes are pointed with :meth:`CoupledStand.aim`) but get no port.
    ``base``: a stand profile dict whose devices' sigmas and camera the served stand takes
    (default: the shipped virtual stand profile, if there is one); :func:`stand_profile` then
    builds on it. ``layout``: a layout of its own instead of the set-up's (its own truth).
    """
    from staralign.plugins.sim_devices.servers import (
        GeoComSim,
        LineServer,
        PtyServer,
        StarTrackerSim,
    )

    if transport not in ("pty", "socket"):
        raise ValueError(f"transport must be 'pty' or 'socket', got {transport!r}")
    if setup not in SETUPS:
        raise ValueError(f"unknown set-up {setup!r} (one of {', '.join(SETUPS)})")
    base = base if base is not None else _base_profile()
    own = layout is not None
    stage2 = not own and setup in STAGE2_SETUPS
    if stage2:
        layout, truth2, _ = stage2_setup_stand(seed, setup)
    layout = layout if own or stage2 else stage1_setup_layout(setup)
    manual = tuple(dict.fromkeys(manual))
    ids = [t.id for t in layout.theodolites]
    unknown = [t for t in manual if t not in ids]
    if unknown:
        raise ValueError(f"no theodolite {', '.join(unknown)} on the virtual stand (its "
                         f"theodolites: {', '.join(ids)})")
    camera = _apply_base(layout, base)
    if stage2:
        truth = truth2
    else:
        layout, truth = stage1_stand(seed, layout) if own else stage1_setup_stand(seed, setup,
                                                                                   layout)
    shared = CoupledStand(layout, truth, seed, camera)
    out = StandServers(shared, transport=transport, base=base, setup=setup, manual=manual)

    def start(handler, name: str):
        if transport == "pty":
            return PtyServer(handler, name=name).start()
        return LineServer(handler, name=name).start()

    try:
        for k, t in enumerate(layout.theodolites):
            serial = str(300001 + k)
            out.serials[t.id] = serial
            if t.id in manual:
                continue
            out.servers[t.id] = start(GeoComSim(shared.theodolite_view(t.id, serial),
                                                name=f"TS30 SIM {t.id}"), f"sim-{t.id}")
        iid = shared.instrument
        if iid is not None:
            out.serials[iid] = "ST-0001"
            out.servers[iid] = start(StarTrackerSim(shared.tracker_view(), serial="ST-0001"),
                                     f"sim-{iid}")
    except BaseException:
        out.stop()
        raise
    return out


# --------------------------------------------------------------------------- the files

def needed_targets(layout: StandLayout) -> dict[str, list[str]]:
    """Per theodolite, the nominal keys the layout's tasks point at, in task order."""
    out: dict[str, list[str]] = {t.id: [] for t in layout.theodolites}

    def add(tid: str, key: str) -> None:
        if key not in out[tid]:
            out[tid].append(key)

    for task in layout.tasks:
        if isinstance(task, Sighting):
            add(task.a, task.b)
            add(task.b, task.a)
        elif isinstance(task, Autocollimation):
            add(task.theodolite, f"{task.frame}:{task.face}")
        elif isinstance(task, Scan):
            add(task.theodolite, f"{task.instrument}:{BORESIGHT}")
    return out


def nominal_settings(shared: CoupledStand, rng: np.random.Generator,
                     offset_deg: tuple[float, float] = NOMINAL_OFFSET_DEG
                     ) -> dict[str, dict[str, dict[str, float]]]:
    """Per theodolite and target, the true face-I setting moved by ``offset_deg`` (uniform in
    the range) in a random direction: ``{tid: {key: {"hz_deg", "v_deg"}}}``."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for tid, keys in needed_targets(shared.layout).items():
        row = {}
        for key in keys:
            hz, v = reading_from_los(shared.target_los(tid, key), "I")
            r = rng.uniform(*offset_deg)
            phi = rng.uniform(0.0, 2.0 * math.pi)
            row[key] = {"hz_deg": round((hz + r * math.cos(phi)) % 360.0, 6),
                        "v_deg": round(v + r * math.sin(phi), 6)}
        out[tid] = row
    return out


def _base_profile() -> dict | None:
    """The shipped virtual stand profile as a dict, if there is one."""
    from staralign.core import stand as stand_format

    path = stand_format.virtual_stand_path()
    if not path.is_file():
        return None
    return stand_format.to_dict(stand_format.load(path))


def stand_profile(served: StandServers, nominal_seed: int | None = None) -> dict:
    """The stand profile (a dict in ``staralign.core.stand`` form) of ``served``.

    Built on the profile the stand was served from (``served.base``: its ids, sigmas, camera
    and operations are kept), changing only plugins, ports, nominal settings and the frames'
    calibrated faces. The nominal settings' perturbation is drawn from ``nominal_seed``
    (default: the stand's seed).
    """
    shared = served.shared
    layout, truth = shared.layout, shared.truth
    base = served.base
    seed = shared.seed if nominal_seed is None else nominal_seed
    nominal = nominal_settings(shared, np.random.default_rng([seed, 3]))
    ports = served.ports()
    doc: dict[str, Any] = json.loads(json.dumps(base)) if base else {
        "format": "staralign.stand", "version": 1}
    doc.pop("virtual", None)  # served on ports, it is driven as a real stand
    doc["name"] = f"virtual stand on {served.transport} (seed {shared.seed})"
    doc.setdefault("site", "staralign simulate stand")
    doc["setup"] = served.setup
    theos = {t["id"]: t for t in doc.get("theodolites", []) if isinstance(t, dict)}
    doc["theodolites"] = []
    for spec in layout.theodolites:
        t = theos.get(spec.id, {"id": spec.id, "sigma_arcsec": spec.sigma_arcsec})
        if spec.id in served.manual:  # read by eye: no port
            t.update(plugin="manual-theodolite", settings={"instrument": "TS30 SIM"})
        else:
            t.update(plugin="leica-geocom", settings={"port": ports[spec.id]})
        t.update(nominal=nominal[spec.id], serial=served.serials[spec.id], model="TS30 SIM")
        t["reference"] = spec.id == layout.reference_id
        doc["theodolites"].append(t)
    instr = {i["id"]: i for i in doc.get("instruments", []) if isinstance(i, dict)}
    doc["instruments"] = []
    for spec in layout.instruments:
        i = instr.get(spec.id, {"id": spec.id, "kind": spec.kind, "frame": spec.frame,
                                "sigma_arcsec": spec.sigma_arcsec, "fov_deg": spec.fov_deg,
                                "camera": shared.camera.as_dict()})
        cam = shared.camera
        settings = {"port": ports[spec.id], "focal_mm": cam.focal_mm, "pitch_um": cam.pitch_um,
                    "width_px": cam.width_px, "height_px": cam.height_px}
        cx, cy = cam.principal_point
        settings.update(cx_px=cx, cy_px=cy, k1=cam.k1, k2=cam.k2, k3=cam.k3, radius=cam.radius)
        i.update(plugin="serial-star-tracker", settings=settings,
                 serial=served.serials[spec.id], model="SIM-ST")
        doc["instruments"].append(i)
    # every frame of the stand, whether it stands there in this set-up or not, with its
    # calibration (a property of the cube or mirror, the same in every set-up)
    frames = {f["id"]: f for f in doc.get("frames", []) if isinstance(f, dict)}
    kinds = {spec.id: spec.kind for spec in [*stage1_ops_layout()["all"].frames,
                                             *layout.frames]}
    doc["frames"] = []
    stage2 = served.setup in STAGE2_SETUPS
    # around the spacecraft: its own frames only (the Stage I stand's frames are not there)
    for fid in dict.fromkeys([*truth.attitude] if stage2 else [*frames, *truth.attitude]):
        f = frames.get(fid, {"id": fid, "kind": kinds.get(fid, "other")})
        faces = truth.faces.get(fid)
        if faces:
            f["faces"] = {k: [float(x) for x in n] for k, n in faces.items()}
        doc["frames"].append(f)
    roles = dict(doc.get("roles") or {})
    if stage2:
        roles = {}
        sc = stand_spacecraft(shared.seed)
        # the spacecraft cube's calibration to the body axes (a certificate of the spacecraft)
        doc["body"] = {"frame": "body", "realised_by": "sc.cube",
                       "M_body_from_realising": sc.transition("sc.cube", "body").tolist(),
                       "sigma_arcsec": 0.0}
        if served.setup == "stage2-v2":  # the seat simulator on each instrument's seat
            doc["seats"] = {i: {"simulator": s} for i, s in sc.seats.items()}
        ops = dict(doc.get("operations") or {})
        ops[served.setup] = survey_settings(layout)
        doc["operations"] = ops
    else:
        roles["projection"] = shared.projection
        for role, fid in (("cube", "st1.cube"), ("bracket_cube", "bracket.cube"),
                          ("mount", "st1.mount")):
            if any(f["id"] == fid for f in doc["frames"]):
                roles.setdefault(role, fid)
    doc["roles"] = roles
    return doc


def truth_document(shared: CoupledStand) -> dict:
    """The truth of the served stand: ``M[to <- from]`` from the reference theodolite to every
    other theodolite and frame, and between every two frames; plus the seed and the truth's own
    description (``StandTruth.to_dict``). For tests only."""
    truth, layout = shared.truth, shared.layout
    ref = layout.reference_id
    others = [t.id for t in layout.theodolites if t.id != ref]
    frames = list(truth.attitude)  # every frame of the stand, not only the set-up's
    pairs = [(ref, x) for x in others + frames]
    pairs += [(a, b) for k, a in enumerate(frames) for b in frames[k + 1:]]
    doc = {"transitions": [{"from": a, "to": b, "matrix": truth.transition(a, b).tolist()}
                           for a, b in pairs],
           "seed": shared.seed, "setup": setup_of(shared)}
    doc.update(truth.to_dict())
    if setup_of(shared) in STAGE2_SETUPS:
        doc["spacecraft"] = stand_spacecraft(shared.seed).to_dict()
    return doc


def setup_of(shared: CoupledStand) -> str:
    """The set-up name of a served stand's layout (``""`` for a layout of its own)."""
    return str(shared.layout.meta.get("setup", ""))


def write_json_atomic(path, doc: Any) -> None:
    """Write ``doc`` as JSON to ``path`` atomically."""
    write_text_atomic(path, json.dumps(doc, indent=1, ensure_ascii=False, allow_nan=False) + "\n")
