"""Theodolite readings to lines of sight (``shared/docs/observation-format.md``).

Theodolite frame: z up along the vertical axis, x toward the zero of the horizontal circle,
y completing a right-handed frame. ``hz`` increases clockwise seen from above, ``v`` is the
zenith angle. Face I line of sight: ``s = (sin V cos Hz, -sin V sin Hz, cos V)``.
Face II converts to face I by ``Hz_I = Hz_II - 180``, ``V_I = 360 - V_II``.
"""
from __future__ import annotations

import math

import numpy as np


def to_face_one(hz_deg: float, v_deg: float, circle: str = "I") -> tuple[float, float]:
    """Return the face-I equivalent (hz, v) in degrees of a reading taken on ``circle``."""
    if circle == "I":
        return hz_deg % 360.0, v_deg
    if circle == "II":
        return (hz_deg - 180.0) % 360.0, 360.0 - v_deg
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
    if circle == "I":
        return hz, v
    if circle == "II":
        return (hz + 180.0) % 360.0, 360.0 - v
    raise ValueError(f"circle must be 'I' or 'II', got {circle!r}")
