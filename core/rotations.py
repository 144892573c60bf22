"""Units, angle formatting and small rotation helpers used across StarAlign.

Conventions (``shared/docs/seed-brief.md`` section 2): ``M[j <- i]`` maps coordinates in frame i
to frame j, its rows are frame j's axes written in frame i. Radians inside; arcseconds and
degrees-minutes-seconds only at the edges.

A *small rotation error* ``delta`` of a transition ``M = M[dst <- src]`` is a rotation vector.
Expressed in the axes of ``src`` it perturbs the estimate as ``M_true = M_hat @ exp([delta_src]x)``;
expressed in the axes of ``dst`` as ``M_true = exp([delta_dst]x) @ M_hat``, so
``delta_dst = M_hat @ delta_src`` and covariances rotate as ``C_dst = M_hat C_src M_hat.T``.
"""
from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

ARCSEC = math.pi / (180.0 * 3600.0)  #: one arcsecond in radians
ARCMIN = 60.0 * ARCSEC
DEG = math.pi / 180.0

#: a typed matrix orthonormal to this tolerance is accepted (and re-orthonormalised)
ORTHO_ACCEPT_TOL = 1e-6


class RotationMatrixError(ValueError):
    """A 3x3 matrix is not a proper rotation (not orthonormal, left-handed, NaN...)."""


def arcsec_to_rad(x):
    return np.asarray(x, dtype=float) * ARCSEC if np.ndim(x) else float(x) * ARCSEC


def rad_to_arcsec(x):
    return np.asarray(x, dtype=float) / ARCSEC if np.ndim(x) else float(x) / ARCSEC


# --------------------------------------------------------------------------- DMS

_DMS_RE = re.compile(
    r"""^\s*(?P<sign>[-+\u2212])?\s*
    (?P<deg>\d+(?:\.\d*)?)\s*(?:°|d|deg|\s)\s*
    (?:(?P<min>\d+(?:\.\d*)?)\s*(?:'|′|m|min|\s)\s*)?
    (?:(?P<sec>\d+(?:\.\d*)?)\s*(?:"|″|''|s|sec)?\s*)?$""",
    re.VERBOSE,
)


def parse_dms(text: str) -> float:
    """Parse an angle in degrees-minutes-seconds and return **degrees**.

    Accepts ``12°34'56.7"``, ``12 34 56.7``, ``-0°00'05"``, ``12d34m56.7s`` and a plain decimal
    number of degrees (``12.5``). Minutes and seconds must be below 60. Raises ``ValueError``
    with the offending text otherwise.
    """
    if not isinstance(text, str):
        raise ValueError(f"DMS angle must be text, got {type(text).__name__}")
    t = text.strip()
    try:
        return float(t)
    except ValueError:
        pass
    m = _DMS_RE.match(t)
    if not m:
        raise ValueError(f"cannot read {text!r} as an angle in degrees-minutes-seconds "
                         f"(expected e.g. 12°34'56.7\")")
    d = float(m.group("deg"))
    mi = float(m.group("min") or 0.0)
    s = float(m.group("sec") or 0.0)
    if mi >= 60 or s >= 60:
        raise ValueError(f"minutes and seconds must be below 60 in {text!r}")
    if m.group("min") is None and m.group("sec") is not None and not re.search(r"[\"″s]", t):
        # "12 56.7" is ambiguous; treat the second number as minutes (done by the regex)
        pass
    val = d + mi / 60.0 + s / 3600.0
    return -val if m.group("sign") in ("-", "\u2212") else val


def format_dms(deg: float, decimals: int = 1, signed: bool = False) -> str:
    """Format **degrees** as ``12°34'56.7"`` (rounding carried into minutes and degrees)."""
    if not math.isfinite(deg):
        return str(deg)
    sign = "-" if deg < 0 else ("+" if signed else "")
    scale = 10 ** decimals
    total = round(abs(deg) * 3600.0 * scale)  # in units of 10^-decimals arcsec
    d, rem = divmod(total, 3600 * scale)
    m, s = divmod(rem, 60 * scale)
    s_txt = f"{s / scale:0{3 + decimals if decimals else 2}.{decimals}f}"
    return f"{sign}{int(d)}°{int(m):02d}'{s_txt}\""


def format_arcsec(rad: float, decimals: int = 2) -> str:
    return f"{rad / ARCSEC:.{decimals}f}\""


# --------------------------------------------------------------------------- rotations

def skew(v) -> np.ndarray:
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rotvec_to_matrix(rv) -> np.ndarray:
    """``exp([rv]x)``: the active rotation by angle |rv| about rv."""
    return Rotation.from_rotvec(np.asarray(rv, dtype=float)).as_matrix()


def matrix_to_rotvec(m) -> np.ndarray:
    return Rotation.from_matrix(np.asarray(m, dtype=float)).as_rotvec()


def axis_rotation(axis: str, angle: float) -> np.ndarray:
    """Active rotation matrix by ``angle`` (rad) about ``x``, ``y`` or ``z``."""
    return Rotation.from_euler(axis.lower(), angle).as_matrix()


def orthonormal_check(m, name: str = "matrix", tol: float = ORTHO_ACCEPT_TOL):
    """Validate a typed or computed rotation matrix.

    Returns ``(R, note)`` where ``R`` is the nearest proper rotation (SVD) and ``note`` is
    ``None`` or a sentence saying it was re-orthonormalised. Raises :class:`RotationMatrixError`
    naming ``name`` for wrong shape, non-finite entries, a left-handed matrix, or a deviation
    from orthonormality above ``tol``.
    """
    a = np.asarray(m, dtype=float)
    if a.shape != (3, 3):
        raise RotationMatrixError(f"{name}: expected a 3x3 matrix, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise RotationMatrixError(f"{name}: matrix contains NaN or infinite entries")
    det = np.linalg.det(a)
    if det <= 0:
        raise RotationMatrixError(f"{name}: matrix is left-handed or singular (det = {det:.6g});"
                                  " a transition matrix must be a proper rotation")
    err = float(np.max(np.abs(a @ a.T - np.eye(3))))
    if err > tol:
        raise RotationMatrixError(f"{name}: matrix is not orthonormal (max |M M^T - I| = "
                                  f"{err:.3g} > {tol:g})")
    u, _, vt = np.linalg.svd(a)
    r = u @ vt
    note = None
    if err > 1e-12:
        note = (f"{name}: re-orthonormalised (max |M M^T - I| was {err:.3g}, "
                f"correction {np.max(np.abs(r - a)):.3g})")
    return r, note


@dataclass(frozen=True)
class DirectionRoll:
    """Sigma split the way the paper reports it: ``direction / roll`` about a boresight axis.

    ``direction`` is the RMS of the two rotation sigmas about the axes across the boresight
    (the paper's sigma_XY), ``roll`` the sigma of rotation about the boresight.
    """

    direction: float
    roll: float

    def as_arcsec_text(self, decimals: int = 1) -> str:
        return f"{self.direction / ARCSEC:.{decimals}f}\"/{self.roll / ARCSEC:.{decimals}f}\""


def direction_roll(sigma_xyz, boresight: int = 2) -> DirectionRoll:
    """Split per-axis sigmas (rad) into direction / roll about axis ``boresight`` (0, 1, 2)."""
    s = np.asarray(sigma_xyz, dtype=float)
    others = [i for i in range(3) if i != boresight]
    return DirectionRoll(float(np.sqrt(np.mean(s[others] ** 2))), float(s[boresight]))


def small_angles(m) -> np.ndarray:
    """Rotation vector of ``m`` (rad): for arcsecond misalignments, the angles about x, y, z."""
    return matrix_to_rotvec(m)
