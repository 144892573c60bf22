"""Truth of the simulated stand: one projection theodolite and one star tracker.

Frames: ``T`` the projection theodolite (z up, x to the zero of its horizontal circle), ``int``
the star tracker's internal frame. The theodolite projects a collimated star along its line of
sight ``s``; the star tracker sees it along ``M[int <- T] @ (-s)``
(``docs/conventions.md`` section 7, "Star projection").
"""
from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
from staralign.core.devices import CameraParams
from staralign.core.readings import line_of_sight, reading_from_los
from staralign.core.rotations import ARCSEC, rotvec_to_matrix


class StandTruth(Protocol):
    """What the simulated instruments need from the virtual stand."""

    def theodolite_reading(self) -> tuple[float, float, str]:
        """(hz_deg, v_deg, circle) as the projection theodolite's circles show them now."""

    def point(self, hz_deg: float, v_deg: float) -> None:
        """Turn the telescope to a circle reading on the current face."""

    def change_face(self) -> None: ...

    def star_vectors(self) -> list[np.ndarray]:
        """Unit vectors (internal frame) of the stars the star tracker sees now."""


def _boresight_facing_theodolite() -> np.ndarray:
    """``M[int <- T]`` for a star tracker looking back at the theodolite along T's +x.

    Rows are the internal axes in T: x_int = +y_T, y_int = -z_T, z_int = -x_T, so the star
    projected at Hz = 0, V = 90 deg lands on the boresight.
    """
    return np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])


@dataclass
class SimStand:
    """Coupled truth for ``sim-theodolite`` and ``sim-star-tracker``; thread-safe."""

    m_int_from_t: np.ndarray = field(default_factory=_boresight_facing_theodolite)
    theodolite_sigma_arcsec: float = 0.0
    star_sigma_arcsec: float = 0.0
    camera: CameraParams = field(default_factory=CameraParams)
    compensator_on: bool = True
    seed: int = 0
    serial: str = "123456"
    # the telescope's true pointing (face-I equivalent circle reading, degrees) and face
    hz_deg: float = 0.0
    v_deg: float = 90.0
    face: str = "I"

    def __post_init__(self):
        self._lock = threading.RLock()
        self._rng = np.random.default_rng(self.seed)
        self.m_int_from_t = np.asarray(self.m_int_from_t, dtype=float)

    @classmethod
    def misaligned(cls, rotvec_arcsec=(30.0, -20.0, 45.0), **kw) -> SimStand:
        """A stand whose star tracker is rotated by a small rotation vector from nominal."""
        m = rotvec_to_matrix(np.asarray(rotvec_arcsec) * ARCSEC) @ _boresight_facing_theodolite()
        return cls(m_int_from_t=m, **kw)

    def true_los(self) -> np.ndarray:
        with self._lock:
            return line_of_sight(self.hz_deg, self.v_deg, "I")

    def theodolite_reading(self) -> tuple[float, float, str]:
        with self._lock:
            s = self.true_los()
            if self.theodolite_sigma_arcsec > 0:
                s = s + self._rng.normal(0.0, self.theodolite_sigma_arcsec * ARCSEC, 3)
            hz, v = reading_from_los(s, self.face)
            return hz, v, self.face

    def point(self, hz_deg: float, v_deg: float) -> None:
        with self._lock:
            los = line_of_sight(hz_deg, v_deg, self.face)
            self.hz_deg, self.v_deg = reading_from_los(los, "I")

    def change_face(self) -> None:
        with self._lock:
            self.face = "II" if self.face == "I" else "I"

    def star_vectors(self) -> list[np.ndarray]:
        with self._lock:
            u = self.m_int_from_t @ (-self.true_los())
            if self.star_sigma_arcsec > 0:
                u = u + self._rng.normal(0.0, self.star_sigma_arcsec * ARCSEC, 3)
            u = u / np.linalg.norm(u)
            if self.camera.vector_to_pixel(u) is None:
                return []
            return [u]

    def incline_rad(self) -> tuple[float, float]:
        return (2.0 * ARCSEC, -1.5 * ARCSEC) if self.compensator_on else (0.0, 0.0)


def expected_star_vector(m_int_from_t: np.ndarray, hz_deg: float, v_deg: float,
                         circle: str = "I") -> np.ndarray:
    """Independent check: the star the tracker should see for a theodolite reading."""
    s = line_of_sight(hz_deg, v_deg, circle)
    u = np.asarray(m_int_from_t) @ (-s)
    return u / math.sqrt(float(u @ u))
