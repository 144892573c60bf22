"""Theodolite readings to lines of sight (``docs/conventions.md`` section 6).

Theodolite frame: z up along the vertical axis, x toward the zero of the horizontal circle,
y completing a right-handed frame. ``hz`` increases clockwise seen from above, ``v`` is the
zenith angle. Face I line of sight: ``s = (sin V cos Hz, -sin V sin Hz, cos V)``.
Face II converts to face I by ``Hz_I = Hz_II - 180``, ``V_I = 360 - V_II``.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .rotations import parse_dms


def to_face_one(hz_deg: float, v_deg: float, circle: str = "I") -> tuple[float, float]:
    """Return the face-I equivalent (hz, v) in degrees of a reading taken on ``circle``."""
    if circle == "I":
        return hz_deg % 360.0, v_deg
    if circle == "II":
        return (hz_deg - 180.0) % 360.0, 360.0 - v_deg
    raise ValueError(f"circle must be 'I' or 'II', got {circle!r}")


def from_face_one(hz_deg: float, v_deg: float, circle: str = "I") -> tuple[float, float]:
    """Inverse of :func:`to_face_one`: the reading (hz, v) in degrees on ``circle`` of a face-I
    direction (hz, v)."""
    if circle == "I":
        return hz_deg % 360.0, v_deg
    if circle == "II":
        return (hz_deg + 180.0) % 360.0, 360.0 - v_deg
    raise ValueError(f"circle must be 'I' or 'II', got {circle!r}")


def line_of_sight(hz_deg: float, v_deg: float, circle: str = "I") -> np.ndarray:
    """Unit line of sight in the theodolite frame for a reading (degrees)."""
    hz, v = to_face_one(hz_deg, v_deg, circle)
    h, z = math.radians(hz), math.radians(v)
    return np.array([math.sin(z) * math.cos(h), -math.sin(z) * math.sin(h), math.cos(z)])


def reading_from_los(s, circle: str = "I") -> tuple[float, float]:
    """Inverse of :func:`line_of_sight`: (hz_deg, v_deg) on ``circle`` for a direction ``s``."""
    s = np.asarray(s, dtype=float)
    s = s / np.linalg.norm(s)
    v = math.degrees(math.acos(max(-1.0, min(1.0, s[2]))))
    hz = math.degrees(math.atan2(-s[1], s[0])) % 360.0
    return from_face_one(hz, v, circle)


# =========================================================================== two-face pairs
#
# Sign conventions (all angles in degrees at this edge, errors returned in arcsec and rad):
#
# * Vertical index error ``i``: the amount by which the vertical circle reads too large on
#   *both* faces, i.e. ``V_I = V + i`` and ``V_II = 360 - V + i``. Hence
#   ``i = (V_I + V_II - 360) / 2`` and the corrected zenith angle is ``V = V_I - i``.
# * Collimation (line-of-sight) error ``c``: the angle by which the line of sight deviates from
#   the perpendicular to the trunnion axis, positive when on face I it makes the horizontal
#   circle read too large. Its effect on the horizontal circle is ``c / sin V`` (cosec V), with
#   opposite sign on the two faces: ``Hz_I = Hz + c/sin V``, ``Hz_II = Hz + 180 - c/sin V``.
#   Hence the raw half difference ``c_hz = (Hz_I - (Hz_II - 180)) / 2`` (wrapped to +-180) and
#   ``c = c_hz * sin V``. A trunnion-axis tilt adds ``t * cot V`` to ``c_hz`` and cannot be told
#   apart from ``c`` with one pointing (at V = 90 deg, cot V = 0 and the tilt drops out).
#   The two-face mean ``Hz = Hz_I - c_hz`` is free of both.


def wrap180(deg):
    """Wrap an angle (or array) in degrees to [-180, 180)."""
    if np.ndim(deg):
        return (np.asarray(deg, dtype=float) + 180.0) % 360.0 - 180.0
    return (float(deg) + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class TwoFaceResult:
    """Result of one pointing observed on both faces (degrees / arcsec)."""

    hz_deg: float            #: two-face mean horizontal reading, face-I sense, in [0, 360)
    v_deg: float             #: two-face mean zenith angle, face-I sense, index-free
    index_arcsec: float      #: vertical index error i = (V_I + V_II - 360)/2
    collimation_arcsec: float  #: collimation error c = c_hz * sin V
    c_hz_arcsec: float       #: raw horizontal half difference (Hz_I - (Hz_II - 180))/2

    def line_of_sight(self) -> np.ndarray:
        return line_of_sight(self.hz_deg, self.v_deg, "I")


def two_face(hz_i: float, v_i: float, hz_ii: float, v_ii: float) -> TwoFaceResult:
    """Mean of one pointing read on face I (``hz_i, v_i``) and face II (``hz_ii, v_ii``).

    Returns the mean direction (face-I sense) and the index and collimation errors with the
    sign conventions stated at the top of this section.
    """
    for name, val in (("hz_i", hz_i), ("v_i", v_i), ("hz_ii", hz_ii), ("v_ii", v_ii)):
        if not math.isfinite(val):
            raise ValueError(f"two_face: {name} is not a finite number ({val!r})")
    if not (0.0 < v_i < 180.0 and 180.0 < v_ii < 360.0):
        raise ValueError(f"two_face: face I needs 0 < V_I < 180 and face II 180 < V_II < 360 "
                         f"(got V_I = {v_i}, V_II = {v_ii}); were the faces swapped?")
    index = (v_i + v_ii - 360.0) / 2.0
    v = v_i - index
    c_hz = wrap180(hz_i - (hz_ii - 180.0)) / 2.0
    hz = (hz_i - c_hz) % 360.0
    c = c_hz * math.sin(math.radians(v))
    return TwoFaceResult(hz, v, index * 3600.0, c * 3600.0, c_hz * 3600.0)


def index_error(v_i: float, v_ii: float) -> float:
    """Vertical index error in **arcsec**: ``(V_I + V_II - 360) / 2``."""
    return (v_i + v_ii - 360.0) / 2.0 * 3600.0


def collimation_error(hz_i: float, hz_ii: float, v_deg: float = 90.0) -> float:
    """Collimation error in **arcsec**: ``sin V * (Hz_I - (Hz_II - 180)) / 2`` (wrapped)."""
    return wrap180(hz_i - (hz_ii - 180.0)) / 2.0 * math.sin(math.radians(v_deg)) * 3600.0


# =========================================================================== repeated readings

@dataclass(frozen=True)
class RepeatStats:
    """Statistics of repeated readings of one pointing (all in face-I sense).

    ``hz_deg`` is the circular mean (safe across 0/360); RMS values are sample standard
    deviations (n - 1) of the kept readings about their mean, in arcsec; ``*_3sigma_arcsec``
    are 3 x RMS; ``sem_*`` the standard error of the mean. ``hz_sky_rms_arcsec`` is the Hz
    spread scaled by sin V, i.e. the angle actually subtended on the sky. ``rejected`` lists the
    indices (into the input) of readings rejected as outliers, ``kept`` the others.
    """

    hz_deg: float
    v_deg: float
    n: int
    hz_rms_arcsec: float
    v_rms_arcsec: float
    hz_sky_rms_arcsec: float
    hz_3sigma_arcsec: float
    v_3sigma_arcsec: float
    sem_hz_arcsec: float
    sem_v_arcsec: float
    kept: tuple[int, ...]
    rejected: tuple[int, ...]
    rule: str

    def line_of_sight(self) -> np.ndarray:
        return line_of_sight(self.hz_deg, self.v_deg, "I")


def circular_mean_deg(angles_deg, weights=None) -> float:
    """Circular mean of angles in degrees, in [0, 360). Raises if the mean is undefined."""
    a = np.radians(np.asarray(angles_deg, dtype=float))
    w = np.ones_like(a) if weights is None else np.asarray(weights, dtype=float)
    c, s = float(np.sum(w * np.cos(a))), float(np.sum(w * np.sin(a)))
    if math.hypot(c, s) < 1e-12 * max(1.0, float(np.sum(np.abs(w)))):
        raise ValueError("circular mean undefined: the angles are spread evenly round the circle")
    return math.degrees(math.atan2(s, c)) % 360.0


def _sample_rms(dev) -> float:
    dev = np.asarray(dev, dtype=float)
    return float(np.sqrt(np.sum((dev - dev.mean()) ** 2) / (dev.size - 1))) if dev.size > 1 \
        else 0.0


def repeat_stats(readings, *, k: float = 3.0, floor_arcsec: float = 2.0,
                 reject: bool = True) -> RepeatStats:
    """Mean, RMS and 3-sigma of repeated readings of one pointing, with outlier rejection.

    ``readings``: iterable of ``(hz_deg, v_deg)`` or ``(hz_deg, v_deg, circle)``; face-II
    readings are converted to face I first (they then carry the index and collimation errors:
    mix faces only through :func:`two_face`).

    Rejection rule (median/MAD, one pass, chosen because iterative 3-sigma cannot reject
    anything with fewer than ~11 repeats: with the outlier included, no point can be more than
    (n-1)/sqrt(n) sigma from the mean): for each of Hz (as the on-sky angle, scaled by sin V)
    and V separately, the deviation of each reading from the median is compared with
    ``k * max(1.4826 * MAD, floor_arcsec)``; a reading exceeding it in either coordinate is
    rejected. The floor stops the rule from rejecting good readings when the repeats agree to
    far better than the instrument's noise (e.g. identical digital readings); set it to the
    theodolite's 1-sigma reading error (default 2", the paper's Table 6). At least 3
    readings are needed to reject anything; at least half are always kept.
    """
    rows = []
    for j, r in enumerate(readings):
        if len(r) == 2:
            hz, v = r
            circle = "I"
        else:
            hz, v, circle = r[:3]
        if not (math.isfinite(hz) and math.isfinite(v)):
            raise ValueError(f"repeat_stats: reading {j} is not finite: {r!r}")
        rows.append(to_face_one(hz, v, circle))
    if not rows:
        raise ValueError("repeat_stats: no readings given")
    hz = np.array([r[0] for r in rows])
    v = np.array([r[1] for r in rows])
    n = hz.size
    hz0 = circular_mean_deg(hz)
    sinv = max(math.sin(math.radians(float(np.median(v)))), 1e-9)
    dhz = wrap180(hz - hz0) * 3600.0 * sinv   # on-sky arcsec about a provisional centre
    dv = (v - float(np.median(v))) * 3600.0
    keep = np.ones(n, dtype=bool)
    if reject and n >= 3:
        for d in (dhz, dv):
            med = float(np.median(d))
            mad = 1.4826 * float(np.median(np.abs(d - med)))
            keep &= np.abs(d - med) <= k * max(mad, floor_arcsec)
        if keep.sum() < (n + 1) // 2:   # never throw away the majority: keep the closest half
            score = np.maximum(np.abs(dhz - np.median(dhz)), np.abs(dv - np.median(dv)))
            keep = np.zeros(n, dtype=bool)
            keep[np.argsort(score, kind="stable")[: (n + 1) // 2]] = True
    kh, kv = hz[keep], v[keep]
    hz_mean = circular_mean_deg(kh)
    v_mean = float(np.mean(kv))
    dev_hz = wrap180(kh - hz_mean) * 3600.0
    rms_hz = _sample_rms(dev_hz)
    rms_v = _sample_rms(kv * 3600.0)
    m = int(keep.sum())
    sky = rms_hz * math.sin(math.radians(v_mean))
    return RepeatStats(
        hz_deg=hz_mean, v_deg=v_mean, n=m, hz_rms_arcsec=rms_hz, v_rms_arcsec=rms_v,
        hz_sky_rms_arcsec=sky, hz_3sigma_arcsec=3 * rms_hz, v_3sigma_arcsec=3 * rms_v,
        sem_hz_arcsec=rms_hz / math.sqrt(m), sem_v_arcsec=rms_v / math.sqrt(m),
        kept=tuple(int(i) for i in np.flatnonzero(keep)),
        rejected=tuple(int(i) for i in np.flatnonzero(~keep)),
        rule=(f"median/MAD: |dev - median| > {k:g} * max(1.4826*MAD, {floor_arcsec:g}\") "
              "in on-sky Hz or in V" if reject else "none"),
    )


# =========================================================================== compensator

#: typical working range of a theodolite's dual-axis compensator, arcsec (+-4')
COMPENSATOR_RANGE_ARCSEC = 240.0


class CompensatorRangeError(ValueError):
    """A reading was taken with the instrument tilted beyond its compensator's working range."""


def check_compensator(tilt_arcsec, *, limit_arcsec: float = COMPENSATOR_RANGE_ARCSEC,
                      where: str = "reading") -> None:
    """Refuse a reading whose compensator/tilt state is out of range.

    ``tilt_arcsec`` is the compensator's reported tilt: a number (single axis) or a pair
    ``(longitudinal, transverse)``. ``None`` means "not reported" and raises too: a reading
    whose compensator state is unknown cannot be accepted on a stand that relies on a common
    vertical. Raises :class:`CompensatorRangeError` with a sentence for the operator.
    """
    if tilt_arcsec is None:
        raise CompensatorRangeError(f"{where}: compensator state not reported; switch the "
                                    "compensator on and read again")
    t = np.atleast_1d(np.asarray(tilt_arcsec, dtype=float))
    if t.size not in (1, 2) or not np.all(np.isfinite(t)):
        raise CompensatorRangeError(f"{where}: compensator tilt must be one or two finite "
                                    f"numbers in arcsec, got {tilt_arcsec!r}")
    worst = float(np.max(np.abs(t)))
    if worst > limit_arcsec:
        names = ("longitudinal", "transverse")
        axis = names[int(np.argmax(np.abs(t)))] if t.size == 2 else "tilt"
        raise CompensatorRangeError(
            f"{where}: compensator out of range ({axis} {worst:.0f}\" > "
            f"{limit_arcsec:.0f}\" = {limit_arcsec / 60:.0f}'); re-level the theodolite and "
            "take the reading again")


#: observation keys that carry the compensator's tilt, arcsec: the format's ``tilt_arcsec``
#: (number or ``[longitudinal, transverse]``) and the device layer's ``length_incline_arcsec``
#: / ``cross_incline_arcsec`` (:meth:`staralign.core.devices.TheodoliteReading.as_dict`)
TILT_KEYS = ("tilt_arcsec", "length_incline_arcsec", "cross_incline_arcsec")


def reported_tilt(obs: dict):
    """The compensator tilt an observation entry reports (arcsec), or ``None``.

    ``tilt_arcsec`` wins; otherwise ``(length_incline_arcsec, cross_incline_arcsec)`` as the
    device layer writes them (a missing one of the two counts as 0).
    """
    if obs.get("tilt_arcsec") is not None:
        return obs["tilt_arcsec"]
    li, ci = obs.get("length_incline_arcsec"), obs.get("cross_incline_arcsec")
    if li is None and ci is None:
        return None
    return (0.0 if li is None else li, 0.0 if ci is None else ci)


def compensator_off(obs: dict) -> bool:
    """True when the entry says the compensator was off (``"off"``, ``false``, ``0``)."""
    c = obs.get("compensator", "on")
    if c is None:  # not known (manual entry)
        return False
    return c is False or str(c).strip().lower() in ("off", "false", "0")


def accept_reading(obs: dict, *, limit_arcsec: float = COMPENSATOR_RANGE_ARCSEC,
                   require_tilt: bool = False) -> dict:
    """Validate one observation entry before it is accepted into a session.

    Checks ``hz_deg``/``v_deg`` are finite and in range (0 <= Hz < 360, 0 <= V <= 360),
    ``circle`` is ``I`` or ``II``, and the compensator state: ``"compensator": "off"`` (or
    ``false``, as the device layer writes it) is refused, and a reported tilt (any of
    :data:`TILT_KEYS`, see :func:`reported_tilt`) must be within ``limit_arcsec``. With
    ``require_tilt`` a missing tilt is refused too (for devices that report it). Returns the
    entry unchanged; raises ``ValueError`` (:class:`CompensatorRangeError` for the compensator)
    otherwise.
    """
    where = f"{obs.get('type', 'reading')} by {obs.get('theodolite', '?')}"
    for key in ("hz_deg", "v_deg"):
        val = obs.get(key)
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(val):
            raise ValueError(f"{where}: {key} missing or not a finite number ({val!r})")
    if not 0.0 <= obs["hz_deg"] < 360.0:
        raise ValueError(f"{where}: hz_deg {obs['hz_deg']} outside [0, 360)")
    if not 0.0 <= obs["v_deg"] <= 360.0:
        raise ValueError(f"{where}: v_deg {obs['v_deg']} outside [0, 360]")
    circle = obs.get("circle", "I")
    if circle not in ("I", "II"):
        raise ValueError(f"{where}: circle must be 'I' or 'II', got {circle!r}")
    if compensator_off(obs):
        raise CompensatorRangeError(f"{where}: taken with the compensator off; switch it on "
                                    "and read again")
    tilt = reported_tilt(obs)
    if tilt is not None or require_tilt:
        check_compensator(tilt, limit_arcsec=limit_arcsec, where=where)
    return obs


# =========================================================================== two-face checks

@dataclass(frozen=True)
class TwoFaceCheck:
    """Index and collimation errors of one theodolite from the pointings it read on both
    faces (:func:`two_face_checks`). ``pointings`` maps a pointing key to its
    :class:`TwoFaceResult` (face-I and face-II readings of the pointing averaged first)."""

    theodolite: str
    pointings: dict
    index_arcsec: float         #: mean over pointings
    collimation_arcsec: float   #: mean over pointings
    index_sem_arcsec: float     #: standard error of the mean (NaN for one pointing)
    collimation_sem_arcsec: float

    @property
    def n(self) -> int:
        return len(self.pointings)


def _get(o, k, default=None):
    return o.get(k, default) if isinstance(o, dict) else getattr(o, k, default)


def pointing_key(o) -> tuple:
    """What a theodolite was pointed at: ``(type, frame/face, target or instrument:point)``."""
    t = _get(o, "type")
    if t == "autocollimation":
        return (t, _get(o, "frame"), _get(o, "face"))
    if t == "sighting":
        return (t, _get(o, "target"))
    return (t, _get(o, "instrument"), _get(o, "point"))


def two_face_checks(observations) -> dict[str, TwoFaceCheck]:
    """Per theodolite, the index and collimation errors from every pointing read on both faces.

    ``observations``: observation-file entries (dicts) or :class:`staralign.core.obsfile.
    Observation` objects. Readings of one pointing (same theodolite and :func:`pointing_key`)
    are split by circle; each face's readings are averaged (circular mean of Hz), then
    :func:`two_face` gives the pointing's ``i`` and ``c``. Theodolites with no two-face pointing
    are absent from the result.
    """
    groups: dict[tuple, dict[str, list]] = {}
    for o in observations:
        c = _get(o, "circle", "I")
        key = (_get(o, "theodolite"), pointing_key(o))
        groups.setdefault(key, {"I": [], "II": []})[c].append(
            (float(_get(o, "hz_deg")), float(_get(o, "v_deg"))))
    per: dict[str, dict] = {}
    for (tid, pk), faces in groups.items():
        if not faces["I"] or not faces["II"]:
            continue
        h1 = circular_mean_deg([h for h, _ in faces["I"]])
        v1 = float(np.mean([v for _, v in faces["I"]]))
        h2 = circular_mean_deg([h for h, _ in faces["II"]])
        v2 = float(np.mean([v for _, v in faces["II"]]))
        try:
            per.setdefault(tid, {})[pk] = two_face(h1, v1, h2, v2)
        except ValueError as exc:
            raise ValueError(f"theodolite {tid}, pointing {pk}: {exc}") from None
    out = {}
    for tid, pts in per.items():
        i = np.array([r.index_arcsec for r in pts.values()])
        c = np.array([r.collimation_arcsec for r in pts.values()])
        n = len(pts)
        sem_i = _sample_rms(i) / math.sqrt(n) if n > 1 else float("nan")
        sem_c = _sample_rms(c) / math.sqrt(n) if n > 1 else float("nan")
        out[tid] = TwoFaceCheck(tid, pts, float(i.mean()), float(c.mean()), sem_i, sem_c)
    return out


# =========================================================================== mutual sightings

@dataclass(frozen=True)
class MutualSighting:
    """Link of theodolite B's frame to A's from the pair A->B, B->A.

    ``omega_rad``: azimuth of B's horizontal-circle zero read on A's circle (clockwise from
    above), so a direction reading ``Hz_B`` on B reads ``Hz_B + omega`` on A.
    ``matrix`` = ``M[A <- B]`` = rotation about the common vertical by ``-omega``
    (counter-clockwise positive), so that ``s_A = -M[A <- B] @ s_B``.
    ``vertical_check_arcsec`` = ``V_A + V_B - 180 deg`` (face-I senses), zero for a perfect pair.
    """

    omega_rad: float
    matrix: np.ndarray
    vertical_check_arcsec: float

    @property
    def omega_deg(self) -> float:
        return math.degrees(self.omega_rad)


def mutual_sighting(hz_a: float, v_a: float, hz_b: float, v_b: float,
                    circle_a: str = "I", circle_b: str = "I") -> MutualSighting:
    """Azimuth offset of B relative to A from A's reading on B and B's reading on A."""
    ha, va = to_face_one(hz_a, v_a, circle_a)
    hb, vb = to_face_one(hz_b, v_b, circle_b)
    omega = math.radians((ha - hb - 180.0) % 360.0)
    c, s = math.cos(omega), math.sin(omega)
    m = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # Rz(-omega)
    return MutualSighting(omega, m, (va + vb - 180.0) * 3600.0)


def mean_mutual_sightings(pairs) -> MutualSighting:
    """Combine several :class:`MutualSighting` of the same pair (circular mean of omega)."""
    pairs = list(pairs)
    if not pairs:
        raise ValueError("mean_mutual_sightings: no pairs given")
    om = math.radians(circular_mean_deg([math.degrees(p.omega_rad) for p in pairs]))
    c, s = math.cos(om), math.sin(om)
    m = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return MutualSighting(om, m, float(np.mean([p.vertical_check_arcsec for p in pairs])))


# --------------------------------------------------------------------------- typed readings

class ManualEntryError(ValueError):
    """The typed reading is malformed or out of range (the message says what to fix)."""


def parse_reading(hz_text: str, v_text: str, circle: str | None = None
                  ) -> tuple[float, float, str]:
    """Validate typed Hz/V (DMS or decimal degrees) and return ``(hz_deg, v_deg, circle)``.

    Hz must be in [0, 360); V (zenith angle) in (0, 180) on circle I or (180, 360) on circle II.
    Without ``circle`` the face is taken from V.
    """
    try:
        hz = parse_dms(hz_text)
    except ValueError as exc:
        raise ManualEntryError(f"Hz: {exc}") from None
    try:
        v = parse_dms(v_text)
    except ValueError as exc:
        raise ManualEntryError(f"V: {exc}") from None
    if not (math.isfinite(hz) and math.isfinite(v)):
        raise ManualEntryError("angles must be finite")
    if not 0.0 <= hz < 360.0:
        raise ManualEntryError(f"Hz = {hz_text.strip()} is outside 0°..360°")
    if not 0.0 < v < 360.0 or v == 180.0:
        raise ManualEntryError(f"V = {v_text.strip()} must be a zenith angle strictly between "
                               f"0° and 360°, not 180°")
    face = "I" if v < 180.0 else "II"
    if circle not in (None, ""):
        c = str(circle).strip().upper()
        if c in ("1", "L", "LEFT"):
            c = "I"
        if c in ("2", "R", "RIGHT"):
            c = "II"
        if c not in ("I", "II"):
            raise ManualEntryError(f"circle must be I or II, got {circle!r}")
        if c != face:
            raise ManualEntryError(f"V = {v_text.strip()} is a circle-{face} reading, but circle "
                                   f"{c} was given")
    return hz, v, face
