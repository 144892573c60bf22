"""Stage II: joint calibration on the spacecraft, and the chains ``M[body <- internal]``.

Seed brief sections 3 and 5. Two variants, each built as :class:`~staralign.core.simulator.
StandLayout` data for the virtual stand and solved with the session solver
(:func:`staralign.core.solver.solve`):

* **Variant 1, after mounting** (:func:`variant1_layout`): autocollimation of every installed
  instrument's cube (``st1.cube``, ``st2.cube``) and of the spacecraft cube ``sc.cube``, with
  two theodolites leap-frogging over two stations. A theodolite moved to a new station is a new
  theodolite of the session (``T1@S1``, ``T1@S2``); the stations are linked by mutual sightings
  (``T1@S1<->T2@S1``, then T1 moves: ``T2@S1<->T1@S2``, then T2 moves: ``T1@S2<->T2@S2``).
  Result: ``M[sc.cube <- cube_i]`` with their joint covariance, hence ``M[body <- cube]`` and
  ``M[cube2 <- cube1]``.
* **Variant 2, before mounting** (:func:`variant2_layouts`): mounting-seat simulators ``simK``
  carrying cubes ``simK.cube`` sit on the instruments' seats. Each simulator is calibrated first
  like op 1 of Table 2 (its cube, a plane-parallel mirror on its mounting plane realising mount
  ``+Z`` and a pattern-ruler mirror on its class pins realising mount ``-X``): ``M[simK.cube <-
  simK.mount]``. On the spacecraft the simulators' cubes are linked to ``sc.cube`` as in variant
  1: ``M[sc.cube <- simK.cube]``, hence ``M[body <- mount]`` and ``M[mount2 <- mount1]``.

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
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from . import obsfile
from . import simulator as sim
from .rotations import ARCMIN, ARCSEC, DEG, DirectionRoll, axis_rotation, direction_roll
from .stats import chi2_sf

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


def _small(rng, sigma_rad) -> np.ndarray:
    s = np.broadcast_to(np.asarray(sigma_rad, float), (3,))
    if not np.any(s):
        return np.eye(3)
    return Rotation.from_rotvec(rng.normal(0.0, 1.0, 3) * s).as_matrix()


def _log(m) -> np.ndarray:
    return Rotation.from_matrix(np.asarray(m, float)).as_rotvec()


def _exp(v) -> np.ndarray:
    return Rotation.from_rotvec(np.asarray(v, float)).as_matrix()


# --------------------------------------------------------------------------- spacecraft truth

@dataclass
class SpacecraftTruth:
    """Ground truth of a spacecraft and its instruments, independent of any stand.

    ``attitude[F] = M[F <- body]`` for ``body``, ``sc.cube``, and per instrument ``i`` (simulator
    ``s``): ``i.internal``, ``i.cube``, ``i.mount`` (the instrument's own mounting frame),
    ``i.mount.stage1`` (the Stage I bracket seat that realised it), ``s.mount`` (the spacecraft
    seat, = the simulator's mounting frame) and ``s.cube``. ``faces`` holds the calibrated
    outward normals (frame axes) of cubes and mirrors.
    """

    instruments: tuple[str, ...]
    seats: dict[str, str]  #: instrument -> seat simulator id
    attitude: dict[str, np.ndarray]
    faces: dict[str, dict[str, np.ndarray]]
    seed: int | None = None

    def transition(self, frm: str, to: str) -> np.ndarray:
        """True ``M[to <- frm]``."""
        return self.attitude[to] @ self.attitude[frm].T

    def copy(self) -> SpacecraftTruth:
        return SpacecraftTruth(tuple(self.instruments), dict(self.seats),
                               {k: v.copy() for k, v in self.attitude.items()},
                               {f: {k: n.copy() for k, n in d.items()} for f, d in
                                self.faces.items()}, self.seed)

    def to_dict(self) -> dict:
        return {"convention": "M[frame <- body]", "seed": self.seed,
                "instruments": list(self.instruments), "seats": dict(self.seats),
                "frames": {f: {"M_frame_from_body": _lst(m),
                               "faces": {k: [float(x) for x in n]
                                         for k, n in self.faces.get(f, {}).items()}}
                           for f, m in self.attitude.items()}}

    @classmethod
    def from_dict(cls, d: dict) -> SpacecraftTruth:
        att = {f: np.array(v["M_frame_from_body"], float) for f, v in d["frames"].items()}
        faces = {f: {k: np.array(n, float) for k, n in v.get("faces", {}).items()}
                 for f, v in d["frames"].items() if v.get("faces")}
        return cls(tuple(d["instruments"]), dict(d["seats"]), att, faces, d.get("seed"))


#: nominal M[int <- body] of the instruments: boresights tilted out of the body
_NOMINAL_TILTS = [("x", 20.0, 0.0), ("y", -25.0, 90.0), ("x", -30.0, 180.0), ("y", 35.0, 270.0)]


def make_spacecraft(seed: int = 0, instruments=("st1", "st2"), *, misalign_arcmin: float = 5.0,
                    nonperp_arcsec: float = 3.0, wedge_arcsec: float = 20.0,
                    interface_arcsec: tuple[float, float] = (0.0, 0.0)) -> SpacecraftTruth:
    """Draw a spacecraft: ``sc.cube`` near the body axes, instruments with tilted boresights,
    cubes near their internal axes (``misalign_arcmin`` per axis), mounting frames near the
    internal axes (mount Z along the boresight), seat simulator cubes near the body axes, cube
    faces off perpendicular by ``nonperp_arcsec``, a plane mirror of wedge ``wedge_arcsec``.

    ``interface_arcsec = (direction, roll)`` is the 1-sigma of the mounting-frame realisation
    (flatness, class-hole tolerance; paper Table 5: 7"/28"): the Stage I bracket seat and the
    spacecraft seat each differ from the instrument's own mounting frame by such an error.
    """
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 2]))
    mis = misalign_arcmin * ARCMIN
    inter = np.array([interface_arcsec[0], interface_arcsec[0], interface_arcsec[1]]) * ARCSEC
    att = {BODY: np.eye(3), SC_CUBE: _small(rng, mis) @ axis_rotation("z", 2.0 * DEG)}
    seats = {}
    for k, i in enumerate(instruments):
        ax, tilt, yaw = _NOMINAL_TILTS[k % len(_NOMINAL_TILTS)]
        nominal = (axis_rotation(ax, tilt * DEG) @ axis_rotation("z", yaw * DEG)).T
        a_int = _small(rng, 3 * mis) @ nominal
        att[f"{i}.internal"] = a_int
        att[f"{i}.cube"] = _small(rng, mis) @ a_int
        a_mount = _small(rng, mis) @ a_int
        att[f"{i}.mount"] = a_mount
        # a frame realising the mount with error e (mount axes): M[seat <- body] = exp(e) M
        att[f"{i}.mount.stage1"] = _small(rng, inter) @ a_mount
        s = f"sim{k + 1}"
        seats[i] = s
        att[f"{s}.mount"] = _small(rng, inter) @ a_mount
        att[f"{s}.cube"] = _small(rng, mis) @ axis_rotation("z", (3.0 + k) * DEG).T
    faces: dict[str, dict[str, np.ndarray]] = {}

    def cube_faces():
        out = {}
        for name in CUBE_FACES:
            n = _small(rng, nonperp_arcsec * ARCSEC) @ np.array(obsfile.IDEAL_CUBE_FACES[name])
            out[name] = n / np.linalg.norm(n)
        return out

    def mount_faces():
        w = rng.normal(0.0, wedge_arcsec * ARCSEC, 2)
        plane = _exp([w[0], w[1], 0.0]) @ np.array([0.0, 0.0, 1.0])
        ruler = _small(rng, nonperp_arcsec * ARCSEC) @ np.array([-1.0, 0.0, 0.0])
        return {PLANE_FACE: plane / np.linalg.norm(plane),
                RULER_FACE: ruler / np.linalg.norm(ruler)}

    faces[SC_CUBE] = cube_faces()
    for i in instruments:
        faces[f"{i}.cube"] = cube_faces()
        faces[f"{seats[i]}.cube"] = cube_faces()
        mf = mount_faces()
        faces[f"{i}.mount.stage1"] = mf  # the same plane mirror and ruler are used on the
        faces[f"{seats[i]}.mount"] = {k: v.copy() for k, v in mf.items()}  # bracket and simulator
    return SpacecraftTruth(tuple(instruments), seats, att, faces, int(seed))


# --------------------------------------------------------------------------- layouts

def _pick_face(att_stand: np.ndarray, faces, toward) -> str:
    """The face of a frame (attitude ``M[F <- stand]``) whose outward normal points most
    nearly along ``toward`` (stand): the face a theodolite standing there autocollimates on."""
    d = np.asarray(toward, float)
    d = d / np.linalg.norm(d)
    return max(faces, key=lambda f: float((att_stand.T @ np.asarray(faces[f], float)) @ d))


def _theo(tid: str, pos, look_at, sigma: float) -> sim.TheodoliteSpec:
    d = np.asarray(look_at, float) - np.asarray(pos, float)
    # M[stand <- T] = Rz(az) with the T x axis toward what it looks at (Hz ~ 0 there)
    az = math.degrees(math.atan2(d[1], d[0]))
    return sim.TheodoliteSpec(tid, "autocollimating", az, tuple(float(x) for x in pos), sigma)


def _spacecraft_layout(sc: SpacecraftTruth, cubes: list[tuple[str, tuple]], stations: list,
                       looks: list[tuple[str, str]], sightings: list[tuple[str, str]],
                       placement: np.ndarray, sigma: float, meta: dict) -> sim.StandLayout:
    """A stand around the spacecraft: ``cubes`` (frame id, position m), theodolite
    ``stations`` (id, position m), ``looks`` (theodolite, frame) with the face picked from the
    geometry, ``placement = M[body <- stand]``."""
    pos = {c: np.array(p, float) for c, p in cubes}
    theos = []
    for tid, p in stations:
        targets = [pos[f] for t, f in looks if t == tid]
        theos.append(_theo(tid, p, np.mean(targets, axis=0), sigma))
    theos[0].azimuth_jitter_deg = 0.0
    tpos = {t.id: np.array(t.position_m, float) for t in theos}
    frames = [sim.FrameSpec(BODY, "body", "stand", sim._rows(placement))]
    for c, _ in cubes:
        frames.append(sim.FrameSpec(c, "cube", "stand", sim._rows(sc.attitude[c] @ placement),
                                    faces=CUBE_FACES))
    tasks: list = [sim.Sighting(a, b) for a, b in sightings]
    for t, f in looks:
        face = _pick_face(sc.attitude[f] @ placement, sc.faces[f], tpos[t] - pos[f])
        tasks.append(sim.Autocollimation(t, f, face))
    return sim.StandLayout(theos, frames, [], tasks, reference=theos[0].id,
                           positions_m={c: tuple(p) for c, p in pos.items()}, meta=meta)


#: theodolite stations around the spacecraft (stand frame = T1@S1's frame, metres)
STATIONS = [("T1@S1", (-3.0, -0.8, 1.0)), ("T2@S1", (0.8, -3.0, 1.0)),
            ("T1@S2", (-0.8, 3.2, 1.0)), ("T2@S2", (-3.0, 1.6, 1.0))]
LEAPFROG = [("T1@S1", "T2@S1"), ("T2@S1", "T1@S2"), ("T1@S2", "T2@S2")]


def _spacecraft_plan(frames: list[str]) -> tuple[list, list]:
    """Positions of ``sc.cube`` and two installed cubes, and who looks at what: station S1 sees
    the spacecraft cube and the first cube, station S2 the second cube and the spacecraft cube
    again (so the stations are also tied through ``sc.cube``)."""
    a, b = frames
    cubes = [(SC_CUBE, (0.0, 0.0, 0.3)), (a, (0.5, 0.6, 1.2)), (b, (-0.5, 0.6, 1.1))]
    looks = [("T1@S1", SC_CUBE), ("T1@S1", a), ("T2@S1", SC_CUBE), ("T2@S1", a),
             ("T1@S2", b), ("T1@S2", SC_CUBE), ("T2@S2", b)]
    return cubes, looks


def _body_meta(sc: SpacecraftTruth, sigma_arcsec: float = 0.0) -> dict:
    return {"frame": BODY, "realised_by": SC_CUBE,
            "M_body_from_realising": _lst(sc.transition(SC_CUBE, BODY)),
            "sigma_arcsec": float(sigma_arcsec)}


def variant1_layout(sc: SpacecraftTruth, sigma_arcsec: float = 3.0,
                    placement: np.ndarray | None = None) -> sim.StandLayout:
    """Variant 1 (after mounting): the instruments' cubes and ``sc.cube`` from two stations."""
    if len(sc.instruments) != 2:
        raise Stage2Error("the built-in Stage II stand has two instruments")
    cubes, looks = _spacecraft_plan([f"{i}.cube" for i in sc.instruments])
    meta = {"stand": "virtual stand, Stage II variant 1 (after mounting)",
            "generator": "staralign.core.stage2", "stage": 2, "variant": 1,
            "body": _body_meta(sc)}
    return _spacecraft_layout(sc, cubes, STATIONS, looks, LEAPFROG,
                              np.eye(3) if placement is None else placement, sigma_arcsec, meta)


def variant2_layouts(sc: SpacecraftTruth, sigma_arcsec: float = 3.0,
                     placement: np.ndarray | None = None) -> tuple[sim.StandLayout, list]:
    """Variant 2 (before mounting): the spacecraft stand with the seat simulators' cubes, and
    one calibration stand per simulator (op 1 style: cube + plane mirror + ruler mirror)."""
    if len(sc.instruments) != 2:
        raise Stage2Error("the built-in Stage II stand has two instruments")
    sims = [sc.seats[i] for i in sc.instruments]
    cubes, looks = _spacecraft_plan([f"{s}.cube" for s in sims])
    seats = {i: sc.seats[i] for i in sc.instruments}
    meta = {"stand": "virtual stand, Stage II variant 2 (seat simulators on the spacecraft)",
            "generator": "staralign.core.stage2", "stage": 2, "variant": 2,
            "body": _body_meta(sc), "seats": seats}
    main = _spacecraft_layout(sc, cubes, STATIONS, looks, LEAPFROG,
                              np.eye(3) if placement is None else placement, sigma_arcsec, meta)
    cals = [simulator_calibration_layout(sc, s, sigma_arcsec) for s in sims]
    return main, cals


#: the seat simulator on its calibration stand: mount +Z toward T2, mount -X toward T1
_CAL_MOUNT_IN_STAND = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # M[mount <- stand]


def simulator_calibration_layout(sc: SpacecraftTruth, simulator: str,
                                 sigma_arcsec: float = 3.0) -> sim.StandLayout:
    """Calibration of one seat simulator, like op 1: T1 and T2 autocollimate on its cube and on
    the plane mirror (mount ``+Z``) and ruler mirror (mount ``-X``):
    ``M[sim.cube <- sim.mount]``."""
    cube, mount = f"{simulator}.cube", f"{simulator}.mount"
    placement = _CAL_MOUNT_IN_STAND  # M[mount <- stand]
    m_body_stand = sc.attitude[mount].T @ placement   # M[body <- stand]
    theos = [sim.TheodoliteSpec("T1", "autocollimating", 0.0, (0.0, 0.0, 0.0), sigma_arcsec, 0.0),
             sim.TheodoliteSpec("T2", "autocollimating", 131.7, (1.55, 1.65, 0.04), sigma_arcsec)]
    p_obj = np.array([1.5, 0.1, 0.0])
    frames = [sim.FrameSpec(cube, "cube", "stand", sim._rows(sc.attitude[cube] @ m_body_stand),
                            faces=CUBE_FACES),
              sim.FrameSpec(mount, "mount", "stand", sim._rows(placement),
                            faces=(PLANE_FACE, RULER_FACE))]
    tasks: list = [sim.Sighting("T1", "T2")]
    for t in theos:
        d = np.array(t.position_m) - p_obj
        tasks.append(sim.Autocollimation(t.id, cube, _pick_face(
            sc.attitude[cube] @ m_body_stand, sc.faces[cube], d)))
    tasks += [sim.Autocollimation("T2", mount, PLANE_FACE),
              sim.Autocollimation("T1", mount, RULER_FACE)]
    inst = next((i for i, s in sc.seats.items() if s == simulator), None)
    meta = {"stand": f"virtual stand, calibration of seat simulator {simulator}",
            "generator": "staralign.core.stage2", "stage": 2, "variant": 2,
            "calibration_of": simulator, "seats": {inst: simulator} if inst else {}}
    return sim.StandLayout(theos, frames, [], tasks, reference="T1",
                           positions_m={cube: tuple(p_obj), mount: tuple(p_obj)}, meta=meta)


def _rename(layout: sim.StandLayout, old: str, new: str) -> sim.StandLayout:
    """Stage I layout of the simulator with instrument ``old`` renamed ``new``."""
    def r(x):
        return new + x[len(old):] if isinstance(x, str) and (x == old or
                                                               x.startswith(old + ".")) else x
    for f in layout.frames:
        f.id, f.parent = r(f.id), r(f.parent)
    for i in layout.instruments:
        i.id, i.frame = r(i.id), r(i.frame)
    for t in layout.tasks:
        for k in ("frame", "instrument"):
            if hasattr(t, k):
                setattr(t, k, r(getattr(t, k)))
    layout.positions_m = {r(k): v for k, v in layout.positions_m.items()}
    return layout


def stage1_layout(sc: SpacecraftTruth, instrument: str, points: int = 14, step_deg: float = 1.0,
                  star_sigma_arcsec: float = 3.0, theodolite_sigma_arcsec: float = 3.0,
                  fov_deg: float = 20.0, offsets_deg=None) -> sim.StandLayout:
    """The Stage I stand of :func:`staralign.core.simulator.stage1_layout` for ``instrument``,
    with its mounting frame realised on the bracket seat (op 1: plane mirror ``+Z`` read by the
    projection theodolite T3 while the seat is empty, ruler mirror ``-X`` read by T1)."""
    lay = sim.stage1_layout(points, step_deg, star_sigma_arcsec, theodolite_sigma_arcsec,
                            offsets_deg=offsets_deg)
    lay = _rename(lay, "st1", instrument)
    for i in lay.instruments:
        i.fov_deg = float(fov_deg)
    internal_nominal = np.array(lay.frames[0].nominal, float)
    lay.frames.append(sim.FrameSpec(f"{instrument}.mount", "mount", "stand",
                                    sim._rows(internal_nominal), faces=(PLANE_FACE, RULER_FACE)))
    lay.tasks.insert(-1, sim.Autocollimation("T3", f"{instrument}.mount", PLANE_FACE))
    lay.tasks.insert(-1, sim.Autocollimation("T1", f"{instrument}.mount", RULER_FACE))
    lay.meta = {"stand": f"virtual stand, Stage I of {instrument} (ops 1, 2a, 2b in one "
                         f"session)", "generator": "staralign.core.stage2", "stage": 1}
    return lay


# --------------------------------------------------------------------------- sessions

def _truth_from(layout: sim.StandLayout, sc: SpacecraftTruth, rng, frame_map: dict,
                m_body_stand: np.ndarray | None) -> sim.StandTruth:
    """Theodolite azimuths drawn by the simulator, frame attitudes and faces from ``sc``.

    ``frame_map``: session frame id -> spacecraft frame id. With ``m_body_stand`` every frame is
    placed by it; otherwise (Stage I) the internal frame keeps the simulator's draw and the
    instrument's other frames follow it rigidly.
    """
    truth = sim.make_truth(layout, rng)
    if m_body_stand is None:
        inst = layout.instruments[0]
        m_body_stand = sc.attitude[frame_map.get(inst.frame, inst.frame)].T @ truth.attitude[
            inst.frame]
    for f in layout.frames:
        src = frame_map.get(f.id, f.id)
        if src in sc.attitude:
            truth.attitude[f.id] = sc.attitude[src] @ m_body_stand
            if src in sc.faces:
                truth.faces[f.id] = {k: v.copy() for k, v in sc.faces[src].items()}
    return truth


def _run(layout, truth, rng, seed, sc, repeats, face_two, noise_free=False) -> obsfile.Session:
    s = sim.simulate(layout, truth, None if noise_free else rng, face_two=face_two,
                     repeats=repeats, seed=seed)
    s.extra["truth"]["spacecraft"] = sc.to_dict()
    return s


def _rngs(seed, tag: int, noise_seed=None):
    t, n = np.random.SeedSequence([int(seed), tag]).spawn(2)
    if noise_seed is not None:
        n = np.random.SeedSequence([int(noise_seed), tag, 7])
    return np.random.default_rng(t), np.random.default_rng(n)


def simulate_stage1(sc: SpacecraftTruth, instrument: str, seed: int = 0, *, points: int = 14,
                    step_deg: float = 1.0, star_sigma_arcsec: float = 3.0,
                    theodolite_sigma_arcsec: float = 3.0, fov_deg: float = 20.0,
                    repeats: int = 1, face_two: bool = False, noise_seed=None,
                    offsets_deg=None, noise_free: bool = False) -> obsfile.Session:
    """Stage I session of one instrument of ``sc`` (same cube and mount as on the spacecraft)."""
    lay = stage1_layout(sc, instrument, points, step_deg, star_sigma_arcsec,
                        theodolite_sigma_arcsec, fov_deg, offsets_deg)
    k = sc.instruments.index(instrument)
    rt, rn = _rngs(seed, 10 + k, noise_seed)
    fmap = {f"{instrument}.mount": f"{instrument}.mount.stage1"}
    truth = _truth_from(lay, sc, rt, fmap, None)
    return _run(lay, truth, rn, seed, sc, repeats, face_two, noise_free)


def simulate_variant1(sc: SpacecraftTruth, seed: int = 0, *, sigma_arcsec: float = 3.0,
                      repeats: int = 1, face_two: bool = False, noise_seed=None,
                      noise_free: bool = False) -> obsfile.Session:
    """Stage II variant 1 session (instrument cubes + ``sc.cube``, two stations)."""
    lay = variant1_layout(sc, sigma_arcsec)
    rt, rn = _rngs(seed, 20, noise_seed)
    truth = _truth_from(lay, sc, rt, {}, _small(rt, 0.5 * DEG))
    return _run(lay, truth, rn, seed, sc, repeats, face_two, noise_free)


def simulate_variant2(sc: SpacecraftTruth, seed: int = 0, *, sigma_arcsec: float = 3.0,
                      repeats: int = 1, face_two: bool = False, noise_seed=None,
                      noise_free: bool = False) -> tuple[obsfile.Session, list[obsfile.Session]]:
    """Stage II variant 2: the spacecraft session with the seat simulators' cubes and the
    calibration session of every simulator."""
    main, cals = variant2_layouts(sc, sigma_arcsec)
    rt, rn = _rngs(seed, 30, noise_seed)
    truth = _truth_from(main, sc, rt, {}, _small(rt, 0.5 * DEG))
    s_main = _run(main, truth, rn, seed, sc, repeats, face_two, noise_free)
    out = []
    for k, lay in enumerate(cals):
        rt, rn = _rngs(seed, 40 + k, noise_seed)
        mount = lay.frames[1].id
        truth = _truth_from(lay, sc, rt, {}, sc.attitude[mount].T @ _CAL_MOUNT_IN_STAND)
        out.append(_run(lay, truth, rn, seed, sc, repeats, face_two, noise_free))
    return s_main, out


# --------------------------------------------------------------------------- links

@dataclass
class Link:
    """A measured transition ``matrix = M[dst <- src]``; its error is in ``src`` axes."""

    src: str
    dst: str
    matrix: np.ndarray


@dataclass
class LinkGroup:
    """Transitions estimated together, with their joint covariance ``cov`` (3k x 3k, rad^2,
    block j in the axes of ``links[j].src``). Different groups are independent."""

    name: str
    kind: str  #: "stage1", "stage2", "body", "seat"
    links: list[Link]
    cov: np.ndarray
    notes: list[str] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"name": self.name, "kind": self.kind,
                "links": [{"from": lk.src, "to": lk.dst, "matrix": _lst(lk.matrix)}
                          for lk in self.links],
                "cov_rad2": _lst(self.cov), "notes": list(self.notes)}

    @classmethod
    def from_dict(cls, d: dict) -> LinkGroup:
        links = [Link(x["from"], x["to"], np.array(x["matrix"], float)) for x in d["links"]]
        cov = np.array(d["cov_rad2"], float)
        if cov.shape != (3 * len(links), 3 * len(links)):
            raise Stage2Error(f"link group {d.get('name')!r}: covariance must be "
                              f"{3 * len(links)}x{3 * len(links)}")
        return cls(d["name"], d["kind"], links, cov, list(d.get("notes", [])))


class Network:
    """All link groups of a campaign; paths through them with correlated propagation."""

    def __init__(self, groups=()):
        self.groups: list[LinkGroup] = []
        for g in groups:
            self.add(g)

    def add(self, g: LinkGroup) -> LinkGroup:
        """Add a group; a body or seat statement already present (several sessions repeat
        the same metadata) is not added twice."""
        if g.kind in ("body", "seat"):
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

    def transition(self, path: list[str]):
        """``(matrix, cov)`` along ``path`` (cov in ``path[0]`` axes)."""
        m, j = self.compose(path)
        c = j @ self.covariance() @ j.T
        return m, 0.5 * (c + c.T)

    def bias(self, src: str, dst: str, rotvec_src) -> None:
        """Corrupt the first link ``src -> dst`` by ``exp(rotvec)`` in its src axes (tests)."""
        for g in self.groups:
            for lk in g.links:
                if (lk.src, lk.dst) == (src, dst):
                    lk.matrix = lk.matrix @ _exp(rotvec_src)
                    return
                if (lk.src, lk.dst) == (dst, src):
                    lk.matrix = _exp(rotvec_src) @ lk.matrix  # error in the other end's axes
                    return
        raise Stage2Error(f"no link {src!r} -> {dst!r}")

    def to_dict(self) -> dict:
        return {"format": "staralign.link-network", "version": 1,
                "groups": [g.to_dict() for g in self.groups]}


# --------------------------------------------------------------------------- from sessions

def _solve(session: obsfile.Session):
    from .solver import solve
    return solve(session)


def stage1_groups(session: obsfile.Session, solution=None, name: str = "") -> list[LinkGroup]:
    """Solve a Stage I session and return, per instrument, its ``M[cube <- int]`` and
    ``M[mount <- int]`` with their joint covariance. The cube and the mount are the session's
    frames of kind ``cube`` / ``mount`` named ``<instrument>.<something>`` (``st1.cube``,
    ``st1.mount``); frames of other names (``bracket.cube``) are stand equipment."""
    sol = solution if solution is not None else _solve(session)
    out = []
    for ins in session.instruments:
        want = [f.id for f in session.frames if f.kind in ("cube", "mount")
                and f.id.startswith(ins.id + ".") and f.id in sol.frames()]
        if not want:
            continue
        pairs = [(ins.frame, f) for f in want]
        links = [Link(ins.frame, f, sol.transition(ins.frame, f).matrix) for f in want]
        cov = sol.joint_covariance(pairs)
        out.append(LinkGroup(name or f"stage I {ins.id}", "stage1", links, 0.5 * (cov + cov.T),
                             [f"solver chi2 {sol.chi2:.1f} / {sol.dof} dof"]))
    return out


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
        links = [Link(a, b, sol.transition(a, b).matrix) for a, b in pairs]
        cov = sol.joint_covariance(pairs)
        groups.append(LinkGroup(label, "stage2", links, 0.5 * (cov + cov.T),
                                [f"solver chi2 {sol.chi2:.1f} / {sol.dof} dof"]))
    groups += meta_groups(session.meta, interface_arcsec)
    return groups


def meta_groups(meta: dict, interface_arcsec=(0.0, 0.0)) -> list[LinkGroup]:
    """The body link (``meta["body"]``) and seat links (``meta["seats"]``: instrument ->
    simulator, ``sim.mount`` = ``instrument.mount``) of a Stage II session's metadata."""
    out = []
    b = meta.get("body")
    if isinstance(b, dict) and "realised_by" in b:
        m = np.array(b.get("M_body_from_realising", np.eye(3).tolist()), float)
        s = float(b.get("sigma_arcsec", 0.0)) * ARCSEC
        out.append(LinkGroup("body link", "body",
                             [Link(b["realised_by"], b.get("frame", BODY), m)],
                             np.eye(3) * s * s, [f"body realised by {b['realised_by']}"]))
    d, r = (float(x) * ARCSEC for x in interface_arcsec)
    for inst, s in (meta.get("seats") or {}).items():
        if inst is None:
            continue
        out.append(LinkGroup(f"seat {s} = {inst}", "seat",
                             [Link(f"{s}.mount", f"{inst}.mount", np.eye(3))],
                             2.0 * np.diag([d * d, d * d, r * r]),
                             ["simulator mount = instrument mount on the same seat"
                              + (f", interface {interface_arcsec[0]:g}\"/"
                                 f"{interface_arcsec[1]:g}\" x2" if d or r else "")]))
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
                        else "stage2", [Link(e.src, e.dst, e.matrix)],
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
    path: list[str]
    matrix: np.ndarray  #: M[body <- int]
    cov: np.ndarray  #: internal axes
    jac: np.ndarray = field(repr=False, default=None)

    @property
    def sigma_arcsec(self) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.cov), 0, None)) / ARCSEC

    @property
    def direction_roll(self) -> DirectionRoll:
        return direction_roll(self.sigma_arcsec * ARCSEC)

    def to_dict(self) -> dict:
        dr = self.direction_roll
        return {"path": self.path, "matrix": _lst(self.matrix), "cov_rad2": _lst(self.cov),
                "sigma_arcsec": self.sigma_arcsec.tolist(),
                "direction_arcsec": dr.direction / ARCSEC, "roll_arcsec": dr.roll / ARCSEC}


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
    """A transition between two instruments' frames (``M[to <- frm]``), e.g. ``cube2 <- cube1``."""

    name: str
    path: list[str]
    matrix: np.ndarray
    cov: np.ndarray

    @property
    def sigma_arcsec(self) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.cov), 0, None)) / ARCSEC

    def to_dict(self) -> dict:
        return {"name": self.name, "path": self.path, "matrix": _lst(self.matrix),
                "cov_rad2": _lst(self.cov), "sigma_arcsec": self.sigma_arcsec.tolist()}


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
    c = j @ C @ j.T
    return PathResult(path, m, 0.5 * (c + c.T), j)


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
                notes.append(f"{inst}: no Stage I M[{kind} <- int]: no {kind} path")
                res[kind] = None
                continue
            tail = net.find_path(first, body, exclude={internal, other})
            if tail is None:
                notes.append(f"{inst}: no Stage II link from {first} to {body}: no {kind} path"
                             f" (variant {'1' if kind == 'cube' else '2'} missing?)")
                res[kind] = None
                continue
            res[kind] = _path_result(net, C, [internal] + tail)
        ch = Chain(inst, internal, res["cube"], res["mount"])
        if ch.cube and ch.mount:
            d = _log(ch.cube.matrix.T @ ch.mount.matrix)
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
    for inst, _, cube, mount in insts:
        for f in (cube, mount):
            if f is None:
                continue
            p = net.find_path(f, body, exclude={f"{inst}.internal"})
            if p:
                m, c = net.transition(p)
                links.append(Between(f"M[{body} <- {f}]", p, m, c))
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
            m, c = net.transition(p)
            links.append(Between(f"M[{sim_cube} <- {sim_mount}] (seat simulator)", p, m, c))
    for (_, n1, c1, m1), (_, n2, c2, m2) in zip(insts[:-1], insts[1:], strict=True):
        for a, b in ((c1, c2), (m1, m2)):
            if a and b:
                p = net.find_path(a, b, exclude={n1, n2})
                if p:
                    m, c = net.transition(p)
                    links.append(Between(f"M[{b} <- {a}]", p, m, c))
        for kind, a, b in (("cube", c1, c2), ("mount", m1, m2)):
            if a and b:
                mid = net.find_path(a, b, exclude={n1, n2})
                if mid:
                    m, c = net.transition([n1] + mid + [n2])
                    links.append(Between(f"M[{n2} <- {n1}] via {kind}", [n1] + mid + [n2], m, c))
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
    for s in stage1:
        for g in stage1_groups(s):
            net.add(g)
    for s in stage2:
        for g in stage2_groups(s, interface_arcsec=interface_arcsec):
            net.add(g)
    return net


def truth_chain(sc: SpacecraftTruth, instrument: str) -> np.ndarray:
    """True ``M[body <- int]``."""
    return sc.transition(f"{instrument}.internal", BODY)


def error_arcsec(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    """Rotation vector (arcsec, source axes) of ``truth`` relative to ``estimate``:
    ``truth = estimate @ exp([e]x)``."""
    return _log(estimate.T @ truth) / ARCSEC
