"""Stand observation files, version 1 (``docs/observation-format.md``).

A typed in-memory model of one measurement session, read from and written to UTF-8 JSON.
Nothing is half-loaded: :func:`loads` either returns a fully validated :class:`Session` or raises
one :class:`ObservationFileError` listing every problem found, each naming the entry and field
(``observations[12].face: frame 'st1.cube' has no face '+W'``).

Keys the format does not define (``truth`` written by the simulator, vendor extras, unknown
keys inside entries) are kept verbatim in the ``extra`` dictionaries and written back by
:func:`dumps`, so ``loads(dumps(s)) == s``. Vectors are stored as tuples of floats exactly as
read (not renormalised); consumers normalise.

Only :mod:`json` is used to parse; no pickle, no eval. Hostile files are refused in time linear
in their size, each problem named by entry and field: files over :data:`MAX_BYTES`, text that
is not UTF-8, nesting deeper than :data:`MAX_DEPTH`, integers of more than
:data:`MAX_INT_DIGITS` digits, ``NaN`` / ``Infinity`` anywhere, a key given twice in one
object, sigmas outside :data:`SIGMA_RANGE_ARCSEC`, and ids, face names and names
(``meta.stand``, ``meta.operator``) that :func:`staralign.core.text.check_text` refuses
(control characters, bidi overrides, over-long text).
"""
from __future__ import annotations

import json
import math
import os
import re
from dataclasses import dataclass, field
from typing import Any

from .files import FileProblems
from .text import TextError, check_text, display

FORMAT = "staralign.observations"
VERSION = 1

#: 1-sigma of one theodolite pointing, per axis of the line of sight (paper Table 6)
DEFAULT_THEODOLITE_SIGMA = 3.0
UNIT_TOL = 1e-6  #: a vector is "unit" if | |v| - 1 | <= this
#: default working range of a theodolite's compensator, arcsec (a theodolite entry may give its
#: own ``compensator_range_arcsec``); same value as ``readings.COMPENSATOR_RANGE_ARCSEC``
COMPENSATOR_LIMIT_ARCSEC = 240.0

#: an observation file larger than this is refused before it is parsed
MAX_BYTES = 16 * 1024 * 1024
#: JSON nesting deeper than this (anywhere in the file, extras included) is refused; the
#: format itself needs 4 levels (observations[k].vector[i]), a camera model 5
MAX_DEPTH = 32
#: an integer literal of more digits than this is refused (a float ends near 309 digits)
MAX_INT_DIGITS = 300
#: the accepted range of every sigma_arcsec (theodolite pointing, instrument direction): below
#: a milliarcsecond no stand instrument measures, above 1e5" (28 deg) a reading carries no
#: information; outside it the adjustment's normal matrix loses all precision
SIGMA_RANGE_ARCSEC = (1e-3, 1e5)
#: the longest id, face name or name accepted (characters)
MAX_ID_LEN = 200
#: at most this many problems are listed (then how many more there are)
MAX_PROBLEMS = 100
#: the most entries of each list a file may have: well beyond any stand (a Stage I session has
#: 3 theodolites, 3 or 4 frames, 1 instrument and a few hundred observations; Stage II 4
#: stations and 4 frames), and small enough that the adjustment of a file at the limits stays
#: within seconds (measured: 30 observed frames about 5 s with reliability, 50 frames 13 s,
#: 200 frames over 14 minutes; 10,000 observations 2 s)
MAX_ENTRIES = {"theodolites": 32, "frames": 32, "instruments": 16, "observations": 10_000}
#: a zenith angle closer than this (deg) to 0, 180 or 360 is refused: Hz is undefined at the
#: zenith and nadir (the models divide by sin V there)
ZENITH_BAND_DEG = 1.0
#: ``point`` and ``repeat`` are integers in [0, MAX_INDEX]
MAX_INDEX = 2 ** 31 - 1

#: ``meta`` keys holding names (checked as one line of plain text when they are strings)
META_NAMES = ("stand", "operator", "site")

FRAME_KINDS = ("internal", "cube", "mount", "body", "mirror", "other")
OBS_TYPES = ("autocollimation", "sighting", "star")
IDEAL_CUBE_FACES: dict[str, tuple[float, float, float]] = {
    "+X": (1.0, 0.0, 0.0), "-X": (-1.0, 0.0, 0.0),
    "+Y": (0.0, 1.0, 0.0), "-Y": (0.0, -1.0, 0.0),
    "+Z": (0.0, 0.0, 1.0), "-Z": (0.0, 0.0, -1.0),
}

Vec3 = tuple[float, float, float]


class CappedProblems(FileProblems):
    """:class:`~staralign.core.files.FileProblems` whose message lists at most
    :data:`MAX_PROBLEMS` of them (``problems`` keeps them all), so a hostile file of a million
    bad entries gives a readable message."""

    def __init__(self, problems: list[str], source: str | None = None):
        super().__init__(problems, source)
        n = len(self.problems)
        if n > MAX_PROBLEMS:
            head = f"{source}: " if source else ""
            self.args = (f"{head}{n} problems (the first {MAX_PROBLEMS} listed):\n  "
                         + "\n  ".join(self.problems[:MAX_PROBLEMS]),)


class ObservationFileError(CappedProblems):
    """An observation file cannot be used; ``problems`` lists every reason found."""


# --------------------------------------------------------------------------- model

@dataclass
class Theodolite:
    id: str
    sigma_arcsec: float = DEFAULT_THEODOLITE_SIGMA
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Frame:
    """A frame of the session. ``faces`` holds the calibrated outward unit normals *as given in
    the file* (frame axes); for a ``cube`` missing faces default to the ideal ones, see
    :meth:`face_normals`."""

    id: str
    kind: str
    faces: dict[str, Vec3] = field(default_factory=dict)
    extra: dict[str, Any] = field(default_factory=dict)

    def face_normals(self) -> dict[str, Vec3]:
        """Every face this frame has: given faces, plus ideal ones for a cube."""
        out: dict[str, Vec3] = {}
        if self.kind == "cube":
            out.update(IDEAL_CUBE_FACES)
        out.update(self.faces)
        return out

    def normal(self, face: str) -> Vec3:
        faces = self.face_normals()
        if face not in faces:
            raise KeyError(f"frame {self.id!r} has no face {face!r}")
        return faces[face]


@dataclass
class Instrument:
    id: str
    kind: str
    frame: str
    sigma_arcsec: float = 1.0
    fov_deg: float | None = None
    resolution_arcsec: float | None = None
    camera: dict[str, Any] | None = None
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Observation:
    """One reading. ``type`` is ``autocollimation`` (``frame``, ``face``), ``sighting``
    (``target``) or ``star`` (``instrument``, ``point``, ``vector`` and/or ``pixel``)."""

    type: str
    theodolite: str
    hz_deg: float
    v_deg: float
    circle: str = "I"
    frame: str | None = None
    face: str | None = None
    target: str | None = None
    instrument: str | None = None
    point: int | None = None
    vector: Vec3 | None = None
    pixel: tuple[float, float] | None = None
    repeat: int | None = None
    extra: dict[str, Any] = field(default_factory=dict)


@dataclass
class Session:
    theodolites: list[Theodolite]
    frames: list[Frame]
    instruments: list[Instrument]
    observations: list[Observation]
    reference: str | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    format: str = FORMAT
    version: int = VERSION
    extra: dict[str, Any] = field(default_factory=dict)  #: unknown top-level keys (``truth``)

    # -- lookups
    @property
    def reference_id(self) -> str:
        return self.reference if self.reference is not None else self.theodolites[0].id

    def theodolite(self, tid: str) -> Theodolite:
        for t in self.theodolites:
            if t.id == tid:
                return t
        raise KeyError(f"unknown theodolite {tid!r}")

    def frame(self, fid: str) -> Frame:
        for f in self.frames:
            if f.id == fid:
                return f
        raise KeyError(f"unknown frame {fid!r}")

    def instrument(self, iid: str) -> Instrument:
        for i in self.instruments:
            if i.id == iid:
                return i
        raise KeyError(f"unknown instrument {iid!r}")

    @property
    def truth(self) -> dict[str, Any] | None:
        return self.extra.get("truth")

    def to_dict(self) -> dict[str, Any]:
        return _session_to_dict(self)

    @classmethod
    def from_dict(cls, doc: Any, source: str | None = None) -> Session:
        return from_dict(doc, source)


# --------------------------------------------------------------------------- parsing

_MISSING = object()


class _Collector:
    def __init__(self):
        self.problems: list[str] = []

    def add(self, where: str, msg: str):
        self.problems.append(f"{where}: {msg}")

    def text(self, where: str, v: Any, *, max_len: int = MAX_ID_LEN) -> bool:
        """``v`` (a string) is acceptable text (:func:`staralign.core.text.check_text`); else
        the problem is added under ``where`` and False returned."""
        try:
            check_text(v, where, max_len=max_len)
        except TextError as exc:
            self.problems.append(str(exc))
            return False
        return True


def _show(v: Any, n: int = 40) -> str:
    """``v`` as it would stand in the file, shortened to ``n`` characters for a message."""
    try:
        return json.dumps(v)[:n]
    except (TypeError, ValueError):
        return repr(v)[:n]


def _as_float(v: Any) -> float | None:
    """``v`` as a float, None when it is an integer too large for one."""
    try:
        return float(v)
    except OverflowError:
        return None


def _num(c: _Collector, where: str, v: Any, *, positive=False, required=True,
         within: tuple[float, float] | None = None) -> float | None:
    if v is _MISSING or v is None:
        if required:
            c.add(where, "missing")
        return None
    if isinstance(v, _HugeInt):
        c.add(where, f"out of range ({v!r})")
        return None
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        c.add(where, f"must be a number, got {_show(v)}")
        return None
    x = _as_float(v)
    if x is None:
        c.add(where, f"out of range (an integer of {len(str(abs(v)))} digits)")
        return None
    if not math.isfinite(x):
        c.add(where, "must be finite")
        return None
    if positive and x <= 0:
        c.add(where, f"must be positive, got {x:g}")
        return None
    if within is not None and not within[0] <= x <= within[1]:
        c.add(where, f"{x:g} out of range [{within[0]:g}, {within[1]:g}]")
        return None
    return x


def _sigma(c: _Collector, where: str, v: Any) -> float | None:
    """A sigma in arcsec, positive and within :data:`SIGMA_RANGE_ARCSEC`."""
    x = _num(c, where, v, positive=True)
    if x is not None and not SIGMA_RANGE_ARCSEC[0] <= x <= SIGMA_RANGE_ARCSEC[1]:
        c.add(where, f"{x:g}\" out of range: a sigma must be within "
              f"[{SIGMA_RANGE_ARCSEC[0]:g}\", {SIGMA_RANGE_ARCSEC[1]:g}\"]")
        return None
    return x


def _index(c: _Collector, where: str, v: Any) -> bool:
    """``v`` (not None) is an integer in [0, :data:`MAX_INDEX`]; else the problem is added."""
    if isinstance(v, bool) or not isinstance(v, int):
        c.add(where, f"must be an integer, got {_show(v)}")
        return False
    if not 0 <= v <= MAX_INDEX:
        c.add(where, f"out of range [0, {MAX_INDEX}]")
        return False
    return True


def _str(c: _Collector, where: str, v: Any, required=True) -> str | None:
    if v is _MISSING or v is None:
        if required:
            c.add(where, "missing")
        return None
    if not isinstance(v, str) or not v:
        c.add(where, f"must be a non-empty string, got {_show(v)}")
        return None
    if not c.text(where, v):
        return None
    return v


def _vec(c: _Collector, where: str, v: Any, n: int, unit: bool) -> tuple | None:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        c.add(where, f"must be a list of {n} numbers, got {_show(v, 60)}")
        return None
    out = []
    for k, x in enumerate(v):
        fx = (None if isinstance(x, bool) or not isinstance(x, (int, float))
              else _as_float(x))
        if fx is None or not math.isfinite(fx):
            c.add(where, f"component {k} is not a finite number ({_show(x, 20)})")
            return None
        out.append(fx)
    if unit:
        norm = math.hypot(*out)
        if abs(norm - 1.0) > UNIT_TOL:
            c.add(where, f"must be a unit vector, its norm is {norm:.9g}")
            return None
    return tuple(out)


def _obj(c: _Collector, where: str, v: Any) -> dict | None:
    if not isinstance(v, dict):
        c.add(where, f"must be an object, got {type(v).__name__}")
        return None
    return v


def _list(c: _Collector, where: str, v: Any, required=True) -> list:
    if v is _MISSING:
        if required:
            c.add(where, "missing")
        return []
    if not isinstance(v, list):
        c.add(where, f"must be a list, got {type(v).__name__}")
        return []
    return v


def _extra(d: dict, known: tuple[str, ...]) -> dict:
    return {k: v for k, v in d.items() if k not in known}


_TOP_KEYS = ("format", "version", "meta", "reference", "theodolites", "frames", "instruments",
             "observations")
_THEO_KEYS = ("id", "sigma_arcsec")
_FRAME_KEYS = ("id", "kind", "faces")
_INSTR_KEYS = ("id", "kind", "frame", "sigma_arcsec", "fov_deg", "resolution_arcsec", "camera")
_OBS_KEYS = ("type", "theodolite", "hz_deg", "v_deg", "circle", "frame", "face", "target",
             "instrument", "point", "vector", "pixel", "repeat")


def _compensator(c: _Collector, where: str, o: dict, limit: float | None) -> None:
    """The compensator's limit, checked before a reading is accepted (see
    :func:`staralign.core.readings.accept_reading`): a reading taken with the compensator off,
    or with a reported tilt beyond the theodolite's ``compensator_range_arcsec`` (default
    :data:`COMPENSATOR_LIMIT_ARCSEC`), is refused. ``limit`` None: the theodolite's range is
    itself invalid (reported there), so the tilt is not compared with anything."""
    from .readings import TILT_KEYS, compensator_off, reported_tilt

    if compensator_off(o):
        c.add(f"{where}.compensator", "the reading was taken with the compensator off; "
              "take it again with the compensator on")
        return
    for k in TILT_KEYS:
        if k in o and o[k] is not None:
            v = o[k]
            vals = v if isinstance(v, list) else [v]
            if (k != "tilt_arcsec" and isinstance(v, list)) or not 1 <= len(vals) <= 2 or any(
                    isinstance(x, bool) or not isinstance(x, (int, float))
                    or not math.isfinite(x) for x in vals):
                c.add(f"{where}.{k}", f"must be a finite number of arcsec"
                      f"{' or two' if k == 'tilt_arcsec' else ''}, got {json.dumps(v)[:40]}")
                return
    tilt = reported_tilt(o)
    if tilt is None:
        return
    worst = max(abs(float(x)) for x in (tilt if isinstance(tilt, (list, tuple)) else [tilt]))
    if limit is not None and worst > limit:
        key = "tilt_arcsec" if "tilt_arcsec" in o else next(
            k for k in TILT_KEYS[1:] if o.get(k) is not None and abs(float(o[k])) == worst)
        c.add(f"{where}.{key}", f"compensator out of range ({worst:.0f}\" > {limit:.0f}\"); "
              "the theodolite was not level: re-level it and take the reading again")


def from_dict(doc: Any, source: str | None = None) -> Session:
    """Validate a parsed JSON document and build a :class:`Session` (or raise)."""
    c = _Collector()
    if not isinstance(doc, dict):
        raise ObservationFileError([f"document must be a JSON object, got {type(doc).__name__}"],
                                   source)
    fmt = doc.get("format", _MISSING)
    if fmt != FORMAT:
        c.add("format", f"expected {FORMAT!r}, got {fmt if fmt is not _MISSING else 'nothing'!r}")
    ver = doc.get("version", _MISSING)
    if ver != VERSION or isinstance(ver, bool):
        c.add("version", f"unsupported version {ver if ver is not _MISSING else 'missing'!r}; "
              f"this program reads version {VERSION}")
    if c.problems:  # wrong kind of file: say so and stop
        raise ObservationFileError(c.problems, source)
    too_many = _too_many(doc)
    if too_many:
        raise ObservationFileError(too_many, source)

    meta = doc.get("meta", {})
    if not isinstance(meta, dict):
        c.add("meta", "must be an object")
        meta = {}
    for key in META_NAMES:  # names shown with the session: one line of plain text
        if isinstance(meta.get(key), str):
            c.text(f"meta.{key}", meta[key])

    # theodolites; an entry with a valid id keeps that id known even when another of its
    # fields is wrong, so observations naming it do not also report "unknown theodolite"
    theos: list[Theodolite] = []
    theo_ids: set[str] = set()
    theo_limit: dict[str, float | None] = {}
    for i, t in enumerate(_list(c, "theodolites", doc.get("theodolites", _MISSING))):
        w = f"theodolites[{i}]"
        if _obj(c, w, t) is None:
            continue
        tid = _str(c, f"{w}.id", t.get("id", _MISSING))
        sig = _sigma(c, f"{w}.sigma_arcsec", t.get("sigma_arcsec", DEFAULT_THEODOLITE_SIGMA))
        lim = t.get("compensator_range_arcsec")
        if lim is not None:
            lim = _num(c, f"{w}.compensator_range_arcsec", lim, positive=True)
        if tid is None:
            continue
        if tid in theo_ids:
            c.add(f"{w}.id", f"duplicate theodolite id {tid!r}")
            continue
        theo_ids.add(tid)
        if t.get("compensator_range_arcsec") is not None:
            theo_limit[tid] = lim
        if sig is not None:
            theos.append(Theodolite(tid, sig, _extra(t, _THEO_KEYS)))
    if not theo_ids and not any("theodolites" in p for p in c.problems):
        c.add("theodolites", "at least one theodolite is needed")

    reference = doc.get("reference", None)
    if reference is not None:
        if not isinstance(reference, str):
            c.add("reference", "must be a theodolite id")
            reference = None
        elif reference not in theo_ids:
            c.add("reference", f"unknown theodolite {reference!r}")

    # frames
    frames: list[Frame] = []
    frame_ids: set[str] = set()  # every valid id, as for theodolites
    bad_faces: dict[str, set[str]] = {}  # faces whose normal is reported invalid
    for i, f in enumerate(_list(c, "frames", doc.get("frames", []))):
        w = f"frames[{i}]"
        if _obj(c, w, f) is None:
            continue
        fid = _str(c, f"{w}.id", f.get("id", _MISSING))
        kind = _str(c, f"{w}.kind", f.get("kind", _MISSING))
        if kind is not None and kind not in FRAME_KINDS:
            c.add(f"{w}.kind", f"unknown kind {kind!r} (one of {', '.join(FRAME_KINDS)})")
            kind = None
        faces: dict[str, Vec3] = {}
        raw_faces = f.get("faces", {})
        if _obj(c, f"{w}.faces", raw_faces) is not None:
            for name, nv in raw_faces.items():
                if not c.text(f"{w}.faces", name):
                    if fid is not None:
                        bad_faces.setdefault(fid, set()).add(name)
                    continue
                v = _vec(c, f"{w}.faces[{name!r}]", nv, 3, unit=True)
                if v is not None:
                    faces[name] = v
                elif fid is not None:
                    bad_faces.setdefault(fid, set()).add(name)
        if fid is None:
            continue
        if fid in frame_ids:
            c.add(f"{w}.id", f"duplicate frame id {fid!r}")
            continue
        frame_ids.add(fid)
        if kind is not None:
            frames.append(Frame(fid, kind, faces, _extra(f, _FRAME_KEYS)))
    frame_by_id = {f.id: f for f in frames}

    # instruments
    instruments: list[Instrument] = []
    instr_ids: set[str] = set()  # every valid id, as for theodolites
    bad_camera: set[str] = set()  # instruments whose camera model is reported invalid
    for i, d in enumerate(_list(c, "instruments", doc.get("instruments", []))):
        w = f"instruments[{i}]"
        if _obj(c, w, d) is None:
            continue
        iid = _str(c, f"{w}.id", d.get("id", _MISSING))
        kind = _str(c, f"{w}.kind", d.get("kind", _MISSING))
        fr = _str(c, f"{w}.frame", d.get("frame", _MISSING))
        if fr is not None and fr not in frame_ids:
            c.add(f"{w}.frame", f"unknown frame {fr!r}")
        sig = _sigma(c, f"{w}.sigma_arcsec", d.get("sigma_arcsec", 1.0))
        fov = _num(c, f"{w}.fov_deg", d.get("fov_deg"), positive=True, required=False)
        if fov is not None and fov >= 180:
            c.add(f"{w}.fov_deg", f"must be below 180, got {fov:g}")
            fov = None
        res = _num(c, f"{w}.resolution_arcsec", d.get("resolution_arcsec"), positive=True,
                   required=False)
        cam = d.get("camera")
        if cam is not None and not isinstance(cam, dict):
            c.add(f"{w}.camera", "must be an object (camera model)")
            cam = None
        elif cam is not None:
            from .camera import from_dict as camera_from_dict  # numpy: only when needed

            try:
                camera_from_dict(cam, where=f"{w}.camera")
            except ValueError as exc:
                c.problems.append(display(str(exc)))   # it may quote the file's text
                cam = None
                bad_camera.add(iid)
        if iid is None:
            continue
        if iid in instr_ids:
            c.add(f"{w}.id", f"duplicate instrument id {iid!r}")
            continue
        instr_ids.add(iid)
        if None in (kind, fr, sig):
            continue
        instruments.append(Instrument(iid, kind, fr, sig, fov, res, cam, _extra(d, _INSTR_KEYS)))
    instr_by_id = {x.id: x for x in instruments}

    # observations
    observations: list[Observation] = []
    for i, o in enumerate(_list(c, "observations", doc.get("observations", _MISSING))):
        w = f"observations[{i}]"
        if _obj(c, w, o) is None:
            continue
        n0 = len(c.problems)
        typ = _str(c, f"{w}.type", o.get("type", _MISSING))
        if typ is not None and typ not in OBS_TYPES:
            c.add(f"{w}.type", f"unknown type {typ!r} (one of {', '.join(OBS_TYPES)})")
        tid = _str(c, f"{w}.theodolite", o.get("theodolite", _MISSING))
        if tid is not None and tid not in theo_ids:
            c.add(f"{w}.theodolite", f"unknown theodolite {tid!r}")
        hz = _num(c, f"{w}.hz_deg", o.get("hz_deg", _MISSING))
        if hz is not None and not 0.0 <= hz < 360.0:
            c.add(f"{w}.hz_deg", f"{hz:g} out of range [0, 360)")
        v = _num(c, f"{w}.v_deg", o.get("v_deg", _MISSING))
        if v is not None and not 0.0 <= v < 360.0:
            c.add(f"{w}.v_deg", f"{v:g} out of range [0, 360)")
            v = None
        elif v is not None and min(v, abs(v - 180.0), 360.0 - v) < ZENITH_BAND_DEG:
            c.add(f"{w}.v_deg", f"{v:g} is within {ZENITH_BAND_DEG:g} deg of the zenith or "
                  "nadir, where Hz has no meaning; no stand sights that steeply")
            v = None
        circle = o.get("circle", "I")
        if circle not in ("I", "II"):
            c.add(f"{w}.circle", f"must be 'I' or 'II', got {_show(circle, 20)}")
        elif v is not None and (v > 180.0) != (circle == "II"):
            c.add(f"{w}.circle", f"{circle!r} does not match v_deg {v:g} (a zenith angle is "
                  "read below 180 on face I and above 180 on face II)")
        _compensator(c, w, o, theo_limit.get(tid, COMPENSATOR_LIMIT_ARCSEC))
        repeat = o.get("repeat")
        if repeat is not None:
            _index(c, f"{w}.repeat", repeat)
        kw: dict[str, Any] = {}
        if typ == "autocollimation":
            fr = _str(c, f"{w}.frame", o.get("frame", _MISSING))
            face = _str(c, f"{w}.face", o.get("face", _MISSING))
            if fr is not None:
                if fr not in frame_ids:
                    c.add(f"{w}.frame", f"unknown frame {fr!r}")
                elif (face is not None and fr in frame_by_id
                      and face not in frame_by_id[fr].face_normals()
                      and face not in bad_faces.get(fr, ())):
                    c.add(f"{w}.face", f"frame {fr!r} has no face {face!r}"
                          + ("" if frame_by_id[fr].kind == "cube" else
                             " (give its calibrated normal in frames[].faces)"))
            kw.update(frame=fr, face=face)
        elif typ == "sighting":
            tg = _str(c, f"{w}.target", o.get("target", _MISSING))
            if tg is not None:
                if tg not in theo_ids:
                    c.add(f"{w}.target", f"unknown theodolite {tg!r}")
                elif tg == tid:
                    c.add(f"{w}.target", "a theodolite cannot sight itself")
            kw.update(target=tg)
        elif typ == "star":
            iid = _str(c, f"{w}.instrument", o.get("instrument", _MISSING))
            if iid is not None and iid not in instr_ids:
                c.add(f"{w}.instrument", f"unknown instrument {iid!r}")
            point = o.get("point")
            if point is not None:
                _index(c, f"{w}.point", point)
            vec = o.get("vector")
            pix = o.get("pixel")
            vv = pp = None
            if vec is not None:
                vv = _vec(c, f"{w}.vector", vec, 3, unit=True)
            if pix is not None:
                pp = _vec(c, f"{w}.pixel", pix, 2, unit=False)
            if vec is None and pix is None:
                c.add(w, "a star observation needs 'vector' or 'pixel'")
            elif (vec is None and iid in instr_by_id and iid not in bad_camera
                  and instr_by_id[iid].camera is None):
                c.add(f"{w}.pixel", f"instrument {iid!r} has no camera model to turn pixels "
                      "into a direction")
            kw.update(instrument=iid, point=point, vector=vv, pixel=pp)
        if len(c.problems) > n0:
            continue
        observations.append(Observation(typ, tid, hz, v, circle, repeat=repeat,
                                        extra=_extra(o, _OBS_KEYS), **kw))

    if c.problems:
        raise ObservationFileError(c.problems, source)
    return Session(theos, frames, instruments, observations, reference=reference, meta=meta,
                   format=fmt, version=ver, extra=_extra(doc, _TOP_KEYS))


class _HugeInt:
    """An integer literal of more than :data:`MAX_INT_DIGITS` digits, as parsed (never converted:
    converting is quadratic in the digits and refused by Python beyond 4300 of them)."""

    __slots__ = ("digits",)

    def __init__(self, literal: str):
        self.digits = len(literal.lstrip("-"))

    def __repr__(self) -> str:
        return f"an integer of {self.digits} digits"


class _Constant:
    """``NaN``, ``Infinity`` or ``-Infinity`` as parsed (not JSON numbers)."""

    __slots__ = ("name",)

    def __init__(self, name: str):
        self.name = name

    def __repr__(self) -> str:
        return self.name


class _DupKeys(dict):
    """A JSON object in which a key was given more than once (``dup``: those keys)."""

    dup: list[str]


def _int(literal: str) -> int | _HugeInt:
    return int(literal) if len(literal) <= MAX_INT_DIGITS else _HugeInt(literal)


def _pairs(pairs: list[tuple[str, Any]]) -> dict:
    d = dict(pairs)
    if len(d) != len(pairs):
        seen: set[str] = set()
        d = _DupKeys(d)
        d.dup = [k for k, _ in pairs if k in seen or seen.add(k)]
    return d


def _child(path: str, key: Any) -> str:
    if isinstance(key, int):
        return f"{path}[{key}]"
    if key.isidentifier():
        return f"{path}.{key}" if path else key
    return f"{path}[{_show(key, 60)}]"


_PLAIN = frozenset([str, int, bool, type(None)])
_NUMBERS = frozenset([int, float, bool])


def _scalar_problem(v: Any) -> str | None:
    if isinstance(v, _HugeInt):
        return f"out of range ({v!r})"
    if isinstance(v, _Constant):
        return f"{v.name} is not a JSON number"
    if isinstance(v, float) and not math.isfinite(v):
        return "number out of range (overflows to infinity)"
    return None


def _path(link) -> str:
    """The path of a node from its ``(parent link, key)`` chain (made only for a problem)."""
    keys = []
    while link is not None:
        link, key = link
        keys.append(key)
    path = ""
    for key in reversed(keys):
        path = _child(path, key)
    return path or "document"


def json_problems(doc: Any, *, max_depth: int = MAX_DEPTH) -> list[str]:
    """What :func:`parse_json` marks in a parsed document, each named by its path: nesting
    deeper than ``max_depth``, integers too long to convert, ``NaN``/``Infinity`` and floats
    that overflowed, keys given twice in one object. Iterative and linear in the size; a list
    or object of plain values is checked at C speed, paths are made only for problems."""
    out: list[str] = []
    stack: list[tuple[Any, Any, int]] = [(doc, None, 0)]
    while stack and len(out) < MAX_PROBLEMS:
        node, link, depth = stack.pop()
        if isinstance(node, (dict, list)):
            if depth >= max_depth:
                out.append(f"{_path(link)}: nested deeper than {max_depth} levels")
                continue
            if isinstance(node, _DupKeys):
                out.append(f"{_path(link)}: key {node.dup[0]!r:.60} appears twice in one "
                           "object")
            values = node.values() if isinstance(node, dict) else node
            types = set(map(type, values))
            if types <= _PLAIN or (types <= _NUMBERS and all(map(math.isfinite, values))):
                continue
            items = node.items() if isinstance(node, dict) else enumerate(node)
            kids = []
            for k, v in items:
                t = type(v)
                if t in _PLAIN:
                    continue
                if t is dict or t is list or t is _DupKeys:
                    kids.append((v, (link, k), depth + 1))
                else:
                    msg = _scalar_problem(v)
                    if msg is not None:
                        out.append(f"{_path((link, k))}: {msg}")
            stack.extend(reversed(kids))
        else:
            msg = _scalar_problem(node)
            if msg is not None:
                out.append(f"{_path(link)}: {msg}")
    return out[:MAX_PROBLEMS]


#: a run of digits long enough to be an integer past MAX_INT_DIGITS (or a float's mantissa)
_LONG_DIGITS = re.compile(rf"(?<![0-9])[0-9]{{{MAX_INT_DIGITS + 1},}}")


def parse_json(text: str, *, max_depth: int = MAX_DEPTH,
               max_entries: dict[str, int] | None = None) -> tuple[Any, list[str]]:
    """``(document, problems)`` of JSON ``text`` parsed with :mod:`json` only, in time linear
    in its length: ``problems`` (see :func:`json_problems`) name by path what cannot be used;
    top-level lists longer than ``max_entries`` are reported first, and then alone (nothing
    walks them). Text that is not JSON at all raises ``ValueError`` with a one-line message."""
    try:
        # the integer hook costs a Python call per integer: only when a long run of digits
        # is there at all (a C-speed scan)
        doc = json.loads(text, parse_int=_int if _LONG_DIGITS.search(text) else None,
                         parse_constant=_Constant, object_pairs_hook=_pairs)
    except json.JSONDecodeError as exc:
        raise ValueError(f"not valid JSON: {exc}") from None
    except RecursionError:
        raise ValueError(f"not valid JSON here: nested deeper than the parser can follow (at "
                         f"most {max_depth} levels are accepted)") from None
    except ValueError as exc:  # e.g. a float literal Python refuses
        raise ValueError(f"not valid JSON: {str(exc).splitlines()[0][:200]}") from None
    too_many = _too_many(doc, max_entries) if max_entries else []
    if too_many:
        return doc, too_many
    return doc, json_problems(doc, max_depth=max_depth)


def loads(text: str, source: str | None = None) -> Session:
    if len(text) > MAX_BYTES:
        raise ObservationFileError([f"larger than {MAX_BYTES // (1024 * 1024)} MiB: not an "
                                    "observation file"], source)
    try:
        doc, problems = parse_json(text, max_entries=MAX_ENTRIES)
    except ValueError as exc:
        raise ObservationFileError([str(exc)], source) from None
    if problems:
        raise ObservationFileError(problems, source)
    return from_dict(doc, source)


def _too_many(doc: Any, limits: dict[str, int] | None = None) -> list[str]:
    """Lists longer than ``limits`` (default :data:`MAX_ENTRIES`), checked before anything else
    looks at them."""
    if not isinstance(doc, dict):
        return []
    return [f"{key}: {len(doc[key])} entries; at most {n} are accepted" for key, n in
            (limits or MAX_ENTRIES).items()
            if isinstance(doc.get(key), list) and len(doc[key]) > n]


def load(path) -> Session:
    p = os.fspath(path)  # not pathlib: nothing else `staralign solve` runs needs it (issue 17)
    try:
        size = os.stat(p).st_size
        if size > MAX_BYTES:
            raise ObservationFileError([f"{size} bytes, larger than "
                                        f"{MAX_BYTES // (1024 * 1024)} MiB: not an observation "
                                        "file"], str(p))
        with open(p, "rb") as fh:
            text = fh.read().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ObservationFileError([f"not UTF-8 text: {exc}"], str(p)) from None
    except OSError as exc:
        raise ObservationFileError([f"cannot read: {exc.strerror or exc}"], str(p)) from None
    return loads(text, source=str(p))


# --------------------------------------------------------------------------- writing

def _session_to_dict(s: Session) -> dict[str, Any]:
    doc: dict[str, Any] = {"format": s.format, "version": s.version}
    if s.meta:
        doc["meta"] = s.meta
    if s.reference is not None:
        doc["reference"] = s.reference
    doc["theodolites"] = [{"id": t.id, "sigma_arcsec": t.sigma_arcsec, **t.extra}
                          for t in s.theodolites]
    frames = []
    for f in s.frames:
        d: dict[str, Any] = {"id": f.id, "kind": f.kind}
        if f.faces:
            d["faces"] = {k: list(v) for k, v in f.faces.items()}
        d.update(f.extra)
        frames.append(d)
    doc["frames"] = frames
    instruments = []
    for x in s.instruments:
        d = {"id": x.id, "kind": x.kind, "frame": x.frame, "sigma_arcsec": x.sigma_arcsec}
        for k in ("fov_deg", "resolution_arcsec", "camera"):
            if getattr(x, k) is not None:
                d[k] = getattr(x, k)
        d.update(x.extra)
        instruments.append(d)
    doc["instruments"] = instruments
    obs = []
    for o in s.observations:
        d = {"type": o.type, "theodolite": o.theodolite}
        for k in ("frame", "face", "target", "instrument", "point"):
            if getattr(o, k) is not None:
                d[k] = getattr(o, k)
        d.update(hz_deg=o.hz_deg, v_deg=o.v_deg, circle=o.circle)
        if o.vector is not None:
            d["vector"] = list(o.vector)
        if o.pixel is not None:
            d["pixel"] = list(o.pixel)
        if o.repeat is not None:
            d["repeat"] = o.repeat
        d.update(o.extra)
        obs.append(d)
    doc["observations"] = obs
    doc.update(s.extra)
    return doc


def dumps(session: Session, indent: int | None = 1) -> str:
    """JSON text of ``session`` (floats written with full precision, round-trip exact)."""
    return json.dumps(_session_to_dict(session), indent=indent, ensure_ascii=False,
                      allow_nan=False) + "\n"


def dump(session: Session, path) -> None:
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(dumps(session))
