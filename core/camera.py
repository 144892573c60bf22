"""Star tracker camera model: detector centroids (pixels) <-> unit star vectors (internal frame).

Internal frame (``docs/conventions.md`` section 1): X, Y in the detector plane, Z through
the rear nodal point of the lens, right-handed. Pixel axes ``x`` (column) and ``y`` (row) are
parallel to X and Y; the detector is read so that X x Y points toward the lens. The principal
point ``(cx, cy)`` (pixels) is the foot of the perpendicular from the rear nodal point to the
detector, at distance ``f`` (the focal length).

Ideal (pinhole) model: a star in direction ``u`` (unit vector toward the star, ``u_z > 0``) is
imaged through the nodal point onto the detector at metric coordinates
``X = -f u_x / u_z``, ``Y = -f u_y / u_z`` (the image is inverted), so conversely the vector
toward the star from an image point is ``u ~ (-X, -Y, f)``.

Radial distortion (forward model, ideal -> observed): with ``rho`` the ideal radius in the
detector plane and ``r = rho / f`` (``radius = "normalised"``, the default; dimensionless) or
``r = rho`` in mm (``radius = "mm"``),
``rho_observed = rho * (1 + k1 r^2 + k2 r^4 + k3 r^6)``, the direction from the principal
point unchanged. The inverse (centroid -> vector) solves this for ``rho`` by Newton iteration.

Observation file instrument entry, key ``camera``::

    {"focal_length_mm": 50.0, "principal_point_px": [512.0, 512.0], "pixel_pitch_um": 5.5,
     "distortion": {"k1": 0.0, "k2": 0.0, "k3": 0.0, "radius": "normalised"},
     "image_size_px": [1024, 1024]}

``distortion`` and ``image_size_px`` are optional (no distortion; size unknown). Unknown keys
are kept by :meth:`CameraModel.to_dict` so nothing is lost on a round trip.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy is imported where the geometry needs it: loading a stand
    import numpy as np  # profile (its camera entries checked) does not

_KNOWN = ("focal_length_mm", "principal_point_px", "pixel_pitch_um", "distortion",
          "image_size_px")


class CameraModelError(ValueError):
    """A camera model entry is invalid (the message names the field)."""


def _num(d: dict, key: str, where: str, positive: bool = False) -> float:
    if key not in d:
        raise CameraModelError(f"{where}.{key}: missing")
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CameraModelError(f"{where}.{key}: must be a finite number, got {v!r}")
    if positive and v <= 0:
        raise CameraModelError(f"{where}.{key}: must be positive, got {v!r}")
    return float(v)


def _pair(v, key: str, where: str) -> tuple[float, float]:
    if (not isinstance(v, (list, tuple)) or len(v) != 2
            or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
                   for x in v)):
        raise CameraModelError(f"{where}.{key}: must be two finite numbers, got {v!r}")
    return float(v[0]), float(v[1])


@dataclass(frozen=True)
class CameraModel:
    """Interior orientation of a star tracker (see module docstring for every convention)."""

    focal_length_mm: float
    principal_point_px: tuple[float, float]
    pixel_pitch_um: float
    k1: float = 0.0
    k2: float = 0.0
    k3: float = 0.0
    radius: str = "normalised"
    image_size_px: tuple[int, int] | None = None
    extra: dict = field(default_factory=dict, compare=False)

    def __post_init__(self):
        if not (self.focal_length_mm > 0 and math.isfinite(self.focal_length_mm)):
            raise CameraModelError(f"camera.focal_length_mm must be positive, got "
                                   f"{self.focal_length_mm!r}")
        if not (self.pixel_pitch_um > 0 and math.isfinite(self.pixel_pitch_um)):
            raise CameraModelError(f"camera.pixel_pitch_um must be positive, got "
                                   f"{self.pixel_pitch_um!r}")
        if self.radius not in ("normalised", "mm"):
            raise CameraModelError(f"camera.distortion.radius must be 'normalised' or 'mm', "
                                   f"got {self.radius!r}")

    # ------------------------------------------------------------------ dict I/O
    @classmethod
    def from_dict(cls, d: dict, where: str = "camera") -> CameraModel:
        if not isinstance(d, dict):
            raise CameraModelError(f"{where}: must be an object, got {type(d).__name__}")
        f = _num(d, "focal_length_mm", where, positive=True)
        pitch = _num(d, "pixel_pitch_um", where, positive=True)
        if "principal_point_px" not in d:
            raise CameraModelError(f"{where}.principal_point_px: missing")
        pp = _pair(d["principal_point_px"], "principal_point_px", where)
        dist = d.get("distortion", {}) or {}
        if not isinstance(dist, dict):
            raise CameraModelError(f"{where}.distortion: must be an object with k1, k2, k3")
        ks = []
        for k in ("k1", "k2", "k3"):
            ks.append(_num(dist, k, f"{where}.distortion") if k in dist else 0.0)
        unknown = set(dist) - {"k1", "k2", "k3", "radius"}
        if unknown:
            raise CameraModelError(f"{where}.distortion: unknown key(s) {sorted(unknown)}; "
                                   "only radial k1, k2, k3 are modelled")
        size = d.get("image_size_px")
        if size is not None:
            w, h = _pair(size, "image_size_px", where)
            if w <= 0 or h <= 0 or w != int(w) or h != int(h):
                raise CameraModelError(f"{where}.image_size_px: must be two positive integers")
            size = (int(w), int(h))
        extra = {k: v for k, v in d.items() if k not in _KNOWN}
        return cls(f, pp, pitch, *ks, radius=str(dist.get("radius", "normalised")),
                   image_size_px=size, extra=extra)

    def to_dict(self) -> dict:
        d = dict(self.extra)
        d.update({"focal_length_mm": self.focal_length_mm,
                  "principal_point_px": list(self.principal_point_px),
                  "pixel_pitch_um": self.pixel_pitch_um,
                  "distortion": {"k1": self.k1, "k2": self.k2, "k3": self.k3,
                                 "radius": self.radius}})
        if self.image_size_px is not None:
            d["image_size_px"] = list(self.image_size_px)
        return d

    # ------------------------------------------------------------------ geometry
    @property
    def pitch_mm(self) -> float:
        return self.pixel_pitch_um * 1e-3

    def _scale(self) -> float:
        return self.focal_length_mm if self.radius == "normalised" else 1.0

    def distort_radius(self, rho):
        """Observed radius (mm) for an ideal radius ``rho`` (mm)."""
        import numpy as np
        r2 = (np.asarray(rho, dtype=float) / self._scale()) ** 2
        return rho * (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3)))

    def undistort_radius(self, rho_d, tol: float = 1e-14, max_iter: int = 50):
        """Ideal radius (mm) for an observed radius ``rho_d`` (mm): Newton iteration."""
        import numpy as np
        rho_d = np.asarray(rho_d, dtype=float)
        s = self._scale()
        rho = rho_d.copy()
        for _ in range(max_iter):
            r2 = (rho / s) ** 2
            g = rho * (1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))) - rho_d
            dg = 1.0 + r2 * (3 * self.k1 + r2 * (5 * self.k2 + r2 * 7 * self.k3))
            if np.any(dg <= 0):
                raise CameraModelError("distortion polynomial is not invertible at radius "
                                       f"{float(np.max(rho_d)):.4g} mm (d rho_obs / d rho <= 0)")
            step = g / dg
            rho = rho - step
            if np.all(np.abs(step) <= tol * np.maximum(1.0, np.abs(rho))):
                return rho
        raise CameraModelError("distortion inverse did not converge")

    def pixel_to_vector(self, xy) -> np.ndarray:
        """Unit vector(s) toward the star, internal frame, for centroid(s) ``(x, y)`` in px.

        ``xy`` has shape (2,) or (N, 2); the result (3,) or (N, 3).
        """
        import numpy as np
        a = np.asarray(xy, dtype=float)
        one = a.ndim == 1
        a = np.atleast_2d(a)
        if a.shape[1] != 2 or not np.all(np.isfinite(a)):
            raise ValueError(f"pixel coordinates must be finite (x, y) pairs, got shape "
                             f"{np.shape(xy)}")
        xd = (a - np.asarray(self.principal_point_px)) * self.pitch_mm
        rho_d = np.hypot(xd[:, 0], xd[:, 1])
        rho = self.undistort_radius(rho_d)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(rho_d > 0, rho / np.where(rho_d > 0, rho_d, 1.0), 1.0)
        xi = xd * scale[:, None]
        u = np.column_stack([-xi[:, 0], -xi[:, 1], np.full(len(xi), self.focal_length_mm)])
        u /= np.linalg.norm(u, axis=1)[:, None]
        return u[0] if one else u

    def vector_to_pixel(self, u) -> np.ndarray:
        """Centroid(s) in px where a star in direction(s) ``u`` (internal frame) is imaged."""
        import numpy as np
        a = np.asarray(u, dtype=float)
        one = a.ndim == 1
        a = np.atleast_2d(a)
        if a.shape[1] != 3 or not np.all(np.isfinite(a)):
            raise ValueError("star vectors must be finite 3-vectors")
        if np.any(a[:, 2] <= 0):
            raise ValueError("a star vector with u_z <= 0 is behind the lens and has no image")
        f = self.focal_length_mm
        xi = np.column_stack([-f * a[:, 0] / a[:, 2], -f * a[:, 1] / a[:, 2]])
        rho = np.hypot(xi[:, 0], xi[:, 1])
        rho_d = self.distort_radius(rho)
        with np.errstate(invalid="ignore", divide="ignore"):
            scale = np.where(rho > 0, rho_d / np.where(rho > 0, rho, 1.0), 1.0)
        px = xi * scale[:, None] / self.pitch_mm + np.asarray(self.principal_point_px)
        return px[0] if one else px


def from_dict(d: dict, where: str = "camera") -> CameraModel:
    """Module-level alias of :meth:`CameraModel.from_dict`."""
    return CameraModel.from_dict(d, where)
