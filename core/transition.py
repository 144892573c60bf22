"""One value type for a transition ``M[dst <- src]`` with the covariance of its error.

Conventions (``docs/conventions.md`` sections 2-4): ``matrix = M[dst <- src]`` maps coordinates
in ``src`` to ``dst`` (``v_dst = M @ v_src``). The error of an estimate is the small rotation
vector ``d`` with

    M_true = M @ exp([d_src]x) = exp([d_dst]x) @ M,       d_dst = M @ d_src,

and its covariance (rad^2) is expressed in the axes of one end, ``axes`` (the ``src`` frame
unless a producer says otherwise, e.g. Stage III flight estimates are in ``dst`` axes). Moving
it to the other end: ``C_dst = M @ C_src @ M.T``.

:class:`Transition` is immutable: its arrays are read-only copies. :func:`rotation_error` is
the one rotation-error helper (estimate vs truth, in either end's axes).
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

import numpy as np
from staralign.core.rotations import (
    ARCSEC,
    DirectionRoll,
    RotationMatrixError,
    direction_roll,
    matrix_to_rotvec,
)

#: a matrix whose ``M M^T`` differs from the identity by more than this is refused
ORTHO_TOL = 1e-6

_EXACT = np.zeros((3, 3))
_EXACT.setflags(write=False)


class TransitionError(ValueError):
    """A transition is malformed or used with a frame that is not one of its ends."""


def _matrix_of(x) -> np.ndarray:
    return np.asarray(x.matrix if isinstance(x, Transition) else x, dtype=float)


def rotation_error(estimate, truth, axes: str = "src") -> np.ndarray:
    """Small rotation error (rad) of ``estimate`` against ``truth``, both ``M[dst <- src]``.

    ``axes="src"``: ``d`` with ``truth = estimate @ exp([d]x)``, i.e. ``Log(estimate.T @ truth)``;
    ``axes="dst"``: ``d`` with ``truth = exp([d]x) @ estimate``, i.e. ``Log(truth @ estimate.T)``.
    Either argument may be a matrix or a :class:`Transition`.
    """
    m, t = _matrix_of(estimate), _matrix_of(truth)
    if axes == "src":
        diff = m.T @ t
    elif axes == "dst":
        diff = t @ m.T
    else:
        raise TransitionError(f"axes must be 'src' or 'dst', got {axes!r}")
    return matrix_to_rotvec(diff)


def rotation_error_arcsec(estimate, truth, axes: str = "src") -> np.ndarray:
    """:func:`rotation_error` in arcseconds."""
    return rotation_error(estimate, truth, axes) / ARCSEC


@dataclass(frozen=True, eq=False)
class Transition:
    """``matrix = M[dst <- src]`` with ``cov`` (3x3, rad^2) of its error in ``axes`` axes.

    ``cov=None`` means exact. ``axes`` is the frame id the covariance is expressed in, ``src``
    (the default) or ``dst``. ``provenance`` is free information (path, method, notes,
    operation, ...), kept as a read-only mapping.
    """

    src: str
    dst: str
    matrix: np.ndarray
    cov: np.ndarray | None = None
    axes: str | None = None
    provenance: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        name = f"transition M[{self.dst} <- {self.src}]"
        for what in ("src", "dst"):
            v = getattr(self, what)
            if not isinstance(v, str) or not v:
                raise TransitionError(f"{name}: {what} must be a non-empty frame id, got {v!r}")
        m = np.array(self.matrix, dtype=float)
        if m.shape != (3, 3):
            raise RotationMatrixError(f"{name}: expected a 3x3 matrix, got shape {m.shape}")
        # scalar arithmetic: a frame-graph lookup builds one Transition per call, and numpy's
        # per-call overhead on 3x3 arrays would dominate it
        (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = m.tolist()
        dev = (abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0), abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0),
               abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0), abs(a0 * b0 + a1 * b1 + a2 * b2),
               abs(a0 * c0 + a1 * c1 + a2 * c2), abs(b0 * c0 + b1 * c1 + b2 * c2))
        det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
        # written so that a NaN or infinite entry fails too (its row's norm term is not finite;
        # max() would skip a NaN that is not first)
        if not (dev[0] <= ORTHO_TOL and dev[1] <= ORTHO_TOL and dev[2] <= ORTHO_TOL
                and dev[3] <= ORTHO_TOL and dev[4] <= ORTHO_TOL and dev[5] <= ORTHO_TOL
                and det > 0):
            if not np.isfinite(m).all():
                raise RotationMatrixError(f"{name}: matrix contains NaN or infinite entries")
            raise RotationMatrixError(f"{name}: not a proper rotation (max |M M^T - I| = "
                                      f"{max(dev):.3g}, det = {det:.6g})")
        m.setflags(write=False)
        object.__setattr__(self, "matrix", m)
        axes = self.src if self.axes is None else self.axes
        if axes not in (self.src, self.dst):
            raise TransitionError(f"{name}: covariance axes {axes!r} is not one of its ends "
                                  f"({self.src!r}, {self.dst!r})")
        object.__setattr__(self, "axes", axes)
        if self.cov is not None:
            c = np.array(self.cov, dtype=float)
            if c.shape != (3, 3):
                raise TransitionError(f"{name}: covariance must be 3x3, got shape {c.shape}")
            (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = rows = c.tolist()
            if not all(map(math.isfinite, rows[0] + rows[1] + rows[2])):
                raise TransitionError(f"{name}: covariance contains NaN or infinite entries")
            if not (c01 == c10 and c02 == c20 and c12 == c21):
                c01, c02, c12 = 0.5 * (c01 + c10), 0.5 * (c02 + c20), 0.5 * (c12 + c21)
                c = np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]])
            c.setflags(write=False)
            object.__setattr__(self, "cov", c)
        object.__setattr__(self, "provenance", MappingProxyType(dict(self.provenance or {})))

    @classmethod
    def computed(cls, src: str, dst: str, matrix: np.ndarray, cov: np.ndarray | None,
                 axes: str, provenance: Mapping[str, Any]) -> Transition:
        """A transition whose values are valid by construction (a product of checked
        rotations and a covariance propagated from checked ones, e.g. a frame-graph lookup):
        the same object as the checked constructor builds, without the checks. ``axes`` must
        be ``src`` or ``dst``; ``cov`` is symmetrised."""
        t = object.__new__(cls)
        put = object.__setattr__
        m = np.array(matrix, dtype=float)
        m.setflags(write=False)
        if cov is not None:
            (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = np.asarray(cov).tolist()
            c01, c02, c12 = 0.5 * (c01 + c10), 0.5 * (c02 + c20), 0.5 * (c12 + c21)
            cov = np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]])
            cov.setflags(write=False)
        put(t, "src", src)
        put(t, "dst", dst)
        put(t, "matrix", m)
        put(t, "cov", cov)
        put(t, "axes", axes)
        put(t, "provenance", MappingProxyType(dict(provenance)))
        return t

    # ------------------------------------------------------------------ names and axes

    @property
    def key(self) -> str:
        """``M[dst <- src]``, the name output uses."""
        return f"M[{self.dst} <- {self.src}]"

    @property
    def exact(self) -> bool:
        return self.cov is None or not np.any(self.cov)

    def _end(self, frame: str | None) -> str:
        f = self.axes if frame is None else frame
        if f not in (self.src, self.dst):
            raise TransitionError(f"frame {f!r} is not an end of the transition {self.key}")
        return f

    def cov_in(self, frame: str | None = None) -> np.ndarray:
        """Covariance (rad^2, a new array) in the axes of ``frame`` (an end; default ``axes``).

        Zero for an exact transition. ``C_dst = M @ C_src @ M.T``.
        """
        f = self._end(frame)
        c = _EXACT if self.cov is None else self.cov
        if f == self.axes or self.src == self.dst:
            return np.array(c)
        r = self.matrix if f == self.dst else self.matrix.T  # d_f = r @ d_axes
        out = r @ c @ r.T
        return 0.5 * (out + out.T)

    @property
    def cov_src(self) -> np.ndarray:
        return self.cov_in(self.src)

    @property
    def cov_dst(self) -> np.ndarray:
        return self.cov_in(self.dst)

    def in_axes(self, frame: str) -> Transition:
        """The same transition with its covariance re-expressed in ``frame``'s axes."""
        f = self._end(frame)
        if f == self.axes:
            return self
        cov = None if self.cov is None else self.cov_in(f)
        return Transition(self.src, self.dst, self.matrix, cov, f, self.provenance)

    def sigma(self, frame: str | None = None) -> np.ndarray:
        """Per-axis 1-sigma (rad) in the axes of ``frame`` (default ``axes``)."""
        return np.sqrt(np.clip(np.diag(self.cov_in(frame)), 0.0, None))

    def sigma_arcsec(self, frame: str | None = None) -> np.ndarray:
        """Per-axis 1-sigma (arcsec) in the axes of ``frame`` (default ``axes``)."""
        return self.sigma(frame) / ARCSEC

    def direction_roll(self, frame: str | None = None, boresight: int = 2) -> DirectionRoll:
        """The paper's ``direction / roll`` (rad) about axis ``boresight`` of ``frame``
        (default: ``src``, the instrument frame of ``M[cube <- internal]``)."""
        return direction_roll(self.sigma(self.src if frame is None else frame), boresight)

    def direction_roll_arcsec(self, boresight_axis: int = 2,
                              frame: str | None = None) -> tuple[float, float]:
        dr = self.direction_roll(frame, boresight_axis)
        return dr.direction / ARCSEC, dr.roll / ARCSEC

    @property
    def rotvec(self) -> np.ndarray:
        """Rotation vector (rad) of ``matrix``: for small misalignments, angles about x, y, z."""
        return matrix_to_rotvec(self.matrix)

    # ------------------------------------------------------------------ algebra

    def inverse(self) -> Transition:
        """``M[src <- dst]``. The error in a given frame's axes only changes sign, so the
        covariance and its axes frame are unchanged."""
        return Transition(self.dst, self.src, self.matrix.T, self.cov, self.axes,
                          self.provenance)

    def then(self, other: Transition, provenance: Mapping | None = None) -> Transition:
        """``M[k <- i] = other.matrix @ self.matrix`` for ``self = M[j <- i]``,
        ``other = M[k <- j]``, independent errors. First order, in ``i`` axes:
        ``C_i = C1_i + M1.T @ C2_j @ M1``. Exact only if both are."""
        if other.src != self.dst:
            raise TransitionError(f"cannot chain {self.key} then {other.key}: "
                                  f"{self.dst!r} is not {other.src!r}")
        m = other.matrix @ self.matrix
        if self.cov is None and other.cov is None:
            cov = None
        else:
            m1 = self.matrix
            cov = self.cov_in(self.src) + m1.T @ other.cov_in(other.src) @ m1
        return Transition(self.src, other.dst, m, cov, self.src,
                          {} if provenance is None else provenance)

    def __matmul__(self, other: Transition) -> Transition:
        """``M[k <- j] @ M[j <- i]``: the matrix notation of :meth:`then`."""
        if not isinstance(other, Transition):
            return NotImplemented
        return other.then(self)

    # ------------------------------------------------------------------ errors

    def error_to(self, truth, axes: str | None = None) -> np.ndarray:
        """Error (rad) of this estimate against ``truth`` (a matrix or a :class:`Transition`
        with the same ends) in the axes of ``axes`` (an end; default src):
        ``truth = matrix @ exp([d]x)`` in src axes."""
        if isinstance(truth, Transition) and (truth.src, truth.dst) != (self.src, self.dst):
            raise TransitionError(f"cannot compare {self.key} with {truth.key}")
        f = self.src if axes is None else self._end(axes)
        return rotation_error(self.matrix, truth, "src" if f == self.src else "dst")

    def error_arcsec_to(self, truth, axes: str | None = None) -> np.ndarray:
        return self.error_to(truth, axes) / ARCSEC

    def nees(self, truth) -> float:
        """Normalised estimation error squared ``d^T C^-1 d`` (in ``axes`` axes)."""
        if self.exact:
            raise TransitionError(f"{self.key} is exact: no NEES")
        d = self.error_to(truth, self.axes)
        return float(d @ np.linalg.solve(self.cov, d))

    # ------------------------------------------------------------------ JSON

    def to_dict(self) -> dict:
        """``{"from", "to", "matrix"[, "cov_rad2", "cov_axes" (a frame id), "sigma_arcsec"]}``:
        the ``staralign solve --json`` transition record."""
        d = {"from": self.src, "to": self.dst, "matrix": self.matrix.tolist()}
        if self.cov is not None:
            d.update(cov_rad2=self.cov.tolist(), cov_axes=self.axes,
                     sigma_arcsec=self.sigma_arcsec().tolist())
        return d

    @classmethod
    def from_dict(cls, d: Mapping, provenance: Mapping | None = None) -> Transition:
        """Read :meth:`to_dict` output, a truth or link record (``from``/``to``/``matrix``) or an
        exported result (``src``/``dst``, ``covariance_rad2``, ``covariance_axes`` ``"src"`` or
        ``"dst"``). Raises :class:`TransitionError` naming the missing or bad field."""
        if not isinstance(d, Mapping):
            raise TransitionError(f"a transition must be an object, got {type(d).__name__}")

        def pick(*names):
            for n in names:
                if n in d:
                    return d[n]
            raise TransitionError(f"transition record has no {' or '.join(map(repr, names))}")

        src, dst = pick("from", "src"), pick("to", "dst")
        cov = next((d[k] for k in ("cov_rad2", "covariance_rad2", "covariance", "cov")
                    if k in d and d[k] is not None), None)
        axes = next((d[k] for k in ("cov_axes", "covariance_axes", "axes") if k in d), None)
        if axes in ("src", "dst") and axes not in (src, dst):
            axes = src if axes == "src" else dst
        try:
            return cls(src, dst, pick("matrix"), cov, axes, provenance or {})
        except (TransitionError, RotationMatrixError):
            raise
        except (TypeError, ValueError) as e:
            raise TransitionError(f"transition M[{dst} <- {src}]: {e}") from e

    def __repr__(self) -> str:
        if self.cov is None:
            return f"Transition({self.key}, exact)"
        s = ", ".join(f"{x:.3g}" for x in self.sigma_arcsec())
        return f"Transition({self.key}, sigma_arcsec[{self.axes}]=({s}))"
