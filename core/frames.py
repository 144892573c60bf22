"""The frame graph: every coordinate frame of a spacecraft and every measured transition.

Frames are nodes named by strings (``"st1.internal"``, ``"st1.cube"``, ``"body"``, ``"T1"``...);
measured transitions are edges. Conventions (``docs/conventions.md`` sections 2-4 and
:mod:`staralign.core.rotations`):

* an edge holds ``M = M[dst <- src]``: ``v_dst = M @ v_src``; chains compose right to left;
* its uncertainty is the covariance (rad^2) of the small rotation error ``d`` expressed in the
  axes of ``src`` (``M_true = M @ exp([d_src]x)``) or of ``dst`` (``M_true = exp([d_dst]x) @ M``);
  ``d_dst = M d_src``, so ``C_dst = M C_src M^T``. Internally every edge keeps ``C_src``.
  An edge without uncertainty is *exact*.

Lookups return :class:`staralign.core.transition.Transition` (covariance in the axes of the
first frame; ``provenance`` gives ``method``, ``path`` and ``notes``). Two ways to get one:

* ``transition(a, b, path=[a, ..., b])``: composition along that path with first-order exact
  covariance propagation (each step's covariance rotated into the axes of ``a``);
* ``transition(a, b)``: the maximum-likelihood estimate over the whole connected component.
  Each frame ``f`` of the component gets an attitude ``A_f = M[W <- f]`` (``W`` = the frame of an
  anchor); an edge predicts ``M[dst <- src] = A_dst^T A_src`` and its residual is
  ``r = Log(M_meas^T A_dst^T A_src)`` in src axes (the same residual as GTSAM's
  ``BetweenFactorRot3(dst, src, M_meas)``). Gauss-Newton with right perturbations
  ``A_f <- A_f exp([delta_f]x)`` and exact Jacobians (``Jr^-1`` of the residual), started from a
  spanning-tree composition; the normal equations are assembled block-wise (dense numpy for up
  to ``DENSE_MAX_CLUSTERS`` attitudes, ``scipy.sparse`` + SuperLU beyond, in a minimum-degree
  order of the 3x3 blocks and without pivoting: :class:`_SymmetricLU`), the anchor's attitude
  held fixed (the relative covariances do not depend on that gauge). The covariance of a
  relative rotation ``M[b <- a]`` comes from the joint marginal of both attitudes:
  ``d_a = delta_a - M^T delta_b``, ``C_a = U H^-1 U^T``. Solutions are cached per component
  until the graph changes.
  Exact edges are hard constraints: frames linked by exact edges are merged into one rigid
  cluster that carries a single attitude. A component without loops is solved by plain
  composition along its unique paths (identical to Gauss-Newton there, and much faster).

Correlated groups (``add_group``: transitions one adjustment estimated together, with their
joint covariance) enter the fusion with their full weight matrix (dense normal equations) and
the path lookups and ``check_loops()`` (a loop through two links of one group) with their
cross-covariances.

``check_loops()`` gives one entry per independent loop (fundamental cycles of a BFS spanning
tree) with its misclosure and chi-square test; ``edge_residuals()`` gives the per-edge
normalised residuals after fusion, in which a biased edge stands out. A component without loops
needs no solve for them (every residual and its covariance is zero); a sparse one takes the
blocks of ``H^-1`` each edge needs from a block selected inversion (Takahashi recurrences on a
block ``L D L^T`` eliminated in rounds of independent columns, one numpy pass per round:
:mod:`staralign.core.selinv`), linear in the size for chains and local loops. A sparse
look-up's covariance needs only a forward substitution over the elimination-tree ancestors of
its two frames (:meth:`_SymmetricLU.quad`).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .rotations import ARCSEC, ORTHO_ACCEPT_TOL, RotationMatrixError, orthonormal_check
from .transition import Transition

__all__ = [
    "FrameGraph",
    "Edge",
    "LoopCheck",
    "EdgeResidual",
    "FusionStats",
    "FrameGraphError",
    "UnknownFrameError",
    "DisconnectedFramesError",
    "InvalidEdgeError",
    "InvalidMatrixError",
    "SNAPSHOT_FORMAT",
]

SNAPSHOT_FORMAT = "staralign.framegraph"

#: an exact loop (all of its edges exact) closing within this angle (rad) is considered closed
EXACT_LOOP_TOL = 1e-9
#: Gauss-Newton stops when the remaining error predicted from the last two updates (linear
#: convergence, rate = ratio of successive update sizes) or the last update is below this (rad)
GN_TOL = 1e-11
GN_MAX_ITER = 50
#: sparse fusion: after an update below this (rad) the next iteration reuses the factor
CHORD_TOL = 1e-9
#: components with at most this many clusters use dense normal equations, larger ones sparse
DENSE_MAX_CLUSTERS = 200
#: a sparse look-up's covariance by forward substitution over at most this many rows (the
#: elimination-tree ancestors of its two frames), a full solve beyond
REACH_MAX = 1500
#: dense normal equations of at most this many unknowns are inverted at the first look-up
#: (cheaper than one solve per look-up at these sizes)
SMALL_INVERSE = 30

_I3 = np.eye(3)
_Z3 = np.zeros((3, 3))


# --------------------------------------------------------------------------- errors

class FrameGraphError(ValueError):
    """Base class of the frame graph's errors."""


class UnknownFrameError(FrameGraphError, KeyError):
    """A frame name that the graph does not hold."""

    def __init__(self, frame, message: str | None = None):
        self.frame = frame
        super().__init__(message or f"unknown frame {frame!r}")

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class DisconnectedFramesError(FrameGraphError):
    """No chain of transitions links the two frames."""


class InvalidEdgeError(FrameGraphError):
    """A transition that cannot be added (bad axes, NaN, negative sigma, bad covariance...)."""


class InvalidMatrixError(InvalidEdgeError, RotationMatrixError):
    """The matrix of a transition is not a proper rotation."""


# --------------------------------------------------------------------------- small helpers

# scipy.linalg and scipy.spatial are imported at their first use: the operation plugins import
# this module when the GUI starts, and the window needs neither (0.7 s of imports)
def _potrf(h: np.ndarray, **kw):
    from scipy.linalg.lapack import dpotrf
    return dpotrf(h, **kw)


def _potrs(cho: np.ndarray, b: np.ndarray, **kw):
    from scipy.linalg.lapack import dpotrs
    return dpotrs(cho, b, **kw)


def _rotation():
    from scipy.spatial.transform import Rotation
    return Rotation


def _rot_cov(m: np.ndarray, c: np.ndarray) -> np.ndarray:
    return m @ c @ m.T


def _log(m: np.ndarray) -> np.ndarray:
    return _rotation().from_matrix(m).as_rotvec()


_SKEW_DST = np.array([1, 2, 3, 5, 6, 7])  # flat positions of [r]x entries
_SKEW_SRC = np.array([2, 1, 2, 0, 1, 0])
_VEE_P = np.array([7, 2, 3])
_VEE_M = np.array([5, 6, 1])
_SKEW_SGN = np.array([-1.0, 1.0, 1.0, -1.0, -1.0, 1.0])
_SMALL = 1e-2  # below this angle (rad) the series below are exact to double precision


_SKEW_GEN = np.zeros((3, 9))  # r @ _SKEW_GEN = [r]x flattened (each entry one +-r_k)
_SKEW_GEN[_SKEW_SRC, _SKEW_DST] = _SKEW_SGN


def _skew_batch(r: np.ndarray) -> np.ndarray:
    return (r @ _SKEW_GEN).reshape(-1, 3, 3)


def _log_batch(m: np.ndarray) -> np.ndarray:
    """Batched rotation vector of rotation matrices, (E, 3, 3) -> (E, 3)."""
    mf = m.reshape(-1, 9)
    v = 0.5 * (mf[:, _VEE_P] - mf[:, _VEE_M])
    s2 = np.einsum("ei,ei->e", v, v)
    tr = np.einsum("eii->e", m)
    if s2.max(initial=0.0) < _SMALL**2 and tr.min(initial=3.0) > 1.0:
        # theta = asin(s) for theta < pi/2: asin(s)/s = 1 + s^2/6 + 3 s^4/40 + ...
        return v * (1.0 + s2 / 6.0 + 0.075 * s2 * s2)[:, None]
    s = np.sqrt(s2)
    c = 0.5 * (tr - 1.0)
    th = np.arctan2(s, c)
    fac = np.where(s > 1e-12, th / np.where(s > 1e-12, s, 1.0), 1.0)
    out = v * fac[:, None]
    far = c < -0.5  # near pi the antisymmetric part loses the axis: use scipy there
    if far.any():
        out[far] = _rotation().from_matrix(m[far]).as_rotvec()
    return out


def _exp_batch(v: np.ndarray) -> np.ndarray:
    """Batched ``exp([v]x)`` (Rodrigues), (E, 3) -> (E, 3, 3); below 1e-2 rad the series to
    theta^6 (exact to double precision there). As scipy's ``Rotation.from_rotvec`` to round-off,
    without its per-call overhead (~40 us, most of a small fusion's Gauss-Newton update)."""
    th2 = np.einsum("ei,ei->e", v, v)
    if th2.max(initial=0.0) < _SMALL**2:
        a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        th = np.sqrt(th2)
        small = th < 1e-4
        ths = np.where(small, 1.0, th)
        a = np.where(small, 1.0 - th2 / 6.0, np.sin(ths) / ths)
        b = np.where(small, 0.5 - th2 / 24.0, (1.0 - np.cos(ths)) / ths**2)
    k = _skew_batch(v)
    return _I3 + a[:, None, None] * k + b[:, None, None] * (k @ k)  # [v]x^2 = K K


def _jr_inv(r: np.ndarray) -> np.ndarray:
    """Batched inverse right Jacobian of SO(3): ``Log(exp(r) exp(x)) = r + Jr^-1(r) x + O(x^2)``.

    (E, 3) -> (E, 3, 3). Used so that the Gauss-Newton Jacobians are exact (as GTSAM's are).
    """
    th2 = np.einsum("ei,ei->e", r, r)
    if th2.max(initial=0.0) < _SMALL**2:
        coef = 1.0 / 12.0 + th2 / 720.0
    else:
        th = np.sqrt(th2)
        small = th < 1e-4
        ths = np.where(small, 1.0, th)
        coef = np.where(small, 1.0 / 12.0 + th2 / 720.0,
                        1.0 / ths**2 - (1.0 + np.cos(ths)) / (2.0 * ths * np.sin(ths)))
    k = _skew_batch(r)
    return _I3 + 0.5 * k + coef[:, None, None] * (k @ k)  # [r]x^2 = K K


def _inv_chol3(c: np.ndarray) -> np.ndarray:
    """``L^-1`` of the Cholesky factors ``L L^T = c`` of positive-definite 3x3 matrices (k, 3, 3),
    in closed form (``np.linalg`` costs about a microsecond per 3x3 matrix and call)."""
    l00 = np.sqrt(c[:, 0, 0])
    l10, l20 = c[:, 1, 0] / l00, c[:, 2, 0] / l00
    l11 = np.sqrt(c[:, 1, 1] - l10 * l10)
    l21 = (c[:, 2, 1] - l20 * l10) / l11
    l22 = np.sqrt(c[:, 2, 2] - l20 * l20 - l21 * l21)
    out = np.zeros_like(c)
    m00, m11, m22 = 1.0 / l00, 1.0 / l11, 1.0 / l22
    m10 = -l10 * m00 * m11
    out[:, 0, 0], out[:, 1, 1], out[:, 2, 2], out[:, 1, 0] = m00, m11, m22, m10
    out[:, 2, 1] = -l21 * m11 * m22
    out[:, 2, 0] = -(l20 * m00 + l21 * m10) * m22
    return out


def _chi2_sf(x: float, dof: int) -> float:
    if dof <= 0:
        return float("nan")
    if not math.isfinite(x):
        return 0.0
    from .stats import chi2_sf

    return chi2_sf(x, dof)


def _compose_loops(mats: np.ndarray, covs: np.ndarray, lens: np.ndarray):
    """Products and covariances of many walks at once: walk ``w`` has ``lens[w]`` steps, stored
    one after the other in ``mats`` (``M[next <- this]``) and ``covs`` (its error in this
    frame's axes). Returns ``(M[end <- start], cov in start axes)`` per walk, composed as
    :meth:`FrameGraph._compose_steps` does, one step of every still-walking loop per pass."""
    nw = len(lens)
    start = np.concatenate([[0], np.cumsum(lens)[:-1]])
    order = np.argsort(-lens, kind="stable")  # longest first: the walks still going are a prefix
    m_tot = np.broadcast_to(_I3, (nw, 3, 3)).copy()
    c_tot = np.zeros((nw, 3, 3))
    neg = -lens[order]  # ascending
    st = start[order]
    for t in range(int(-neg[0]) if nw else 0):
        na = int(np.searchsorted(neg, -t, side="left"))  # the walks with more than t steps
        idx = st[:na] + t
        mt = m_tot[:na]
        c_tot[:na] += mt.transpose(0, 2, 1) @ covs[idx] @ mt
        m_tot[:na] = mats[idx] @ mt
    inv = np.empty(nw, dtype=np.intp)
    inv[order] = np.arange(nw)
    return m_tot[inv], c_tot[inv]


def _jsonable(x):
    """Plain JSON-safe copy of a provenance value (numpy arrays and scalars become lists/floats)."""
    if x is None or isinstance(x, (bool, int, float, str)):
        return x
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    return str(x)


def _psd_pinv_quadform(r: np.ndarray, c: np.ndarray, scale: np.ndarray, rtol: float = 1e-8):
    """``r^T C^+ r`` and rank of ``C`` with eigenvalues measured relative to ``scale`` (3x3 PD).

    Returns ``(value, rank, redundancy)`` where redundancy are the eigenvalues of
    ``L^-1 C L^-T`` (``scale = L L^T``), i.e. the redundancy numbers in [0, 1] when ``C`` is the
    covariance of a residual and ``scale`` that of the measurement.
    """
    lo = np.linalg.cholesky(scale)
    li = np.linalg.inv(lo)
    cw = li @ c @ li.T
    cw = 0.5 * (cw + cw.T)
    w, q = np.linalg.eigh(cw)
    rw = q.T @ (li @ r)
    keep = w > rtol
    val = float(np.sum(rw[keep] ** 2 / w[keep]))
    return val, int(np.count_nonzero(keep)), np.clip(w, 0.0, None)


def _fast_rotation(mat) -> np.ndarray | None:
    """A copy of ``mat`` if it is a finite float64 3x3 ndarray, orthonormal to 1e-12 and
    right-handed (a computed rotation: kept bit-exact); ``None`` otherwise (full checks)."""
    if type(mat) is not np.ndarray or mat.shape != (3, 3) or mat.dtype != np.float64:
        return None
    (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = mat.tolist()
    # NaN or inf make every comparison below false, so they fall through to the full check
    if (abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0) <= 1e-12
            and abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0) <= 1e-12
            and abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0) <= 1e-12
            and abs(a0 * b0 + a1 * b1 + a2 * b2) <= 1e-12
            and abs(a0 * c0 + a1 * c1 + a2 * c2) <= 1e-12
            and abs(b0 * c0 + b1 * c1 + b2 * c2) <= 1e-12
            and a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0)
            + a2 * (b0 * c1 - b1 * c0) > 0.0):
        return mat.copy()
    return None


def _fast_sigma(sig) -> np.ndarray | None:
    """Diagonal covariance (rad^2) for a positive finite scalar or 3 positive finite numbers
    (arcsec) given as a float, int, tuple or list; ``None`` otherwise (full checks)."""
    t = type(sig)
    if t is float or t is int:
        sx = sy = sz = sig
    elif (t is tuple or t is list) and len(sig) == 3:
        sx, sy, sz = sig
        if not (isinstance(sx, (float, int)) and isinstance(sy, (float, int))
                and isinstance(sz, (float, int))):
            return None
    else:
        return None
    # NaN fails every comparison; bool is an int subclass but True/False are no sigmas
    if not (0.0 < sx < math.inf and 0.0 < sy < math.inf and 0.0 < sz < math.inf) \
            or type(sx) is bool or type(sy) is bool or type(sz) is bool:
        return None
    c = np.zeros((3, 3))
    c[0, 0] = (sx * ARCSEC) ** 2
    c[1, 1] = (sy * ARCSEC) ** 2
    c[2, 2] = (sz * ARCSEC) ** 2
    return c


def _fast_cov(cov) -> np.ndarray | None:
    """A symmetric copy of ``cov`` if it is a float64 3x3 ndarray, symmetric to 1e-9, positive
    definite (Sylvester) and conditioned better than ~1e12; ``None`` otherwise (full checks)."""
    if type(cov) is not np.ndarray or cov.shape != (3, 3) or cov.dtype != np.float64:
        return None
    (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = cov.tolist()
    symmetric = c01 == c10 and c02 == c20 and c12 == c21
    if not symmetric:
        # symmetric to round-off (as ``Q D Q^T`` computed in floats is): the full check's
        # tolerance, relative to the largest entry, which is on the diagonal when PD
        tol = 1e-9 * max(c00, c11, c22)
        if not (abs(c01 - c10) <= tol and abs(c02 - c20) <= tol and abs(c12 - c21) <= tol):
            return None
        c01, c02, c12 = 0.5 * (c01 + c10), 0.5 * (c02 + c20), 0.5 * (c12 + c21)
    m2 = c00 * c11 - c01 * c01
    det = c00 * (c11 * c22 - c12 * c12) - c01 * (c01 * c22 - c12 * c02) \
        + c02 * (c01 * c12 - c11 * c02)
    tr = c00 + c11 + c22
    tr_adj = (c11 * c22 - c12 * c12) + (c00 * c22 - c02 * c02) + m2
    # NaN or inf make one of these false (inf - inf, inf < inf), so they fall through
    if c00 > 0.0 and m2 > 0.0 and det > 0.0 and tr * tr_adj < 1e12 * det and tr < math.inf:
        if symmetric:
            return cov.copy()
        return np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]])
    return None


# --------------------------------------------------------------------------- selected inversion

#: the block selected inversion gives up (the caller falls back to solves) when the block
#: updates of the elimination, sum over columns of (blocks below the diagonal)^2, exceed this
#: many per column on average: a graph far from chain-, tree- or band-like (dense fill)
SELINV_MAX_WORK = 256


def _fill_order(n: int, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """A fill-reducing elimination order (new -> old) of the ``n`` block columns whose
    off-diagonal pattern is ``(rows, cols)``: SuperLU's minimum degree on ``A + A^T``."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.linalg import splu

    deg = np.bincount(rows, minlength=n).astype(float) + 1.0
    a = coo_matrix((np.concatenate([-np.ones(len(rows)) / (2.0 * n), deg]),
                    (np.concatenate([rows, np.arange(n)]), np.concatenate([cols, np.arange(n)]))),
                   shape=(n, n)).tocsc()
    lu = splu(a, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
              options={"SymmetricMode": True})
    return np.argsort(lu.perm_c)


class _SymmetricLU:
    """Sparse factor of a symmetric positive-definite ``H``: SuperLU on ``H`` permuted
    symmetrically into a fill-reducing order, without pivoting (``H`` is SPD: diagonal pivots
    are stable), i.e. ``L D L^T`` as ``L U``. Issue 17 measured SuperLU's default (COLAMD on
    the columns only, partial pivoting) 3.5x slower at 1,000 frames and 8.6x at 3,000."""

    def __init__(self, h_csc, perm: np.ndarray, permuted: bool = False):
        """``permuted``: ``h_csc`` is already ``H[perm][:, perm]``."""
        from scipy.sparse.linalg import splu

        self.perm = perm
        self.iperm = np.argsort(perm)
        hp = h_csc if permuted else h_csc[perm][:, perm].tocsc()
        self._tree = None
        self._quads = 0
        self.lu = splu(hp, permc_spec="NATURAL", diag_pivot_thresh=0.0,
                       options={"SymmetricMode": True})

    def solve(self, b: np.ndarray) -> np.ndarray:
        return self.lu.solve(np.ascontiguousarray(b[self.perm]))[self.iperm]

    def quad(self, u: np.ndarray) -> np.ndarray:
        """``u^T H^-1 u`` for ``u`` (n, k) with few non-zero rows (a look-up's covariance).
        ``H = L D L^T`` (``U = D L^T``: symmetric, no pivoting), so it is ``y^T D^-1 y`` with
        ``y = L^-1 u``: a forward substitution only, and only over the rows ``y`` can reach,
        the elimination-tree ancestors of ``u``'s rows (a sparse unit-triangular solve on
        them). A full solve when those are more than :data:`REACH_MAX` (a deep tree) or hold
        more than a quarter of ``L`` (a dense one), and for the first look-up (the tree costs
        about one solve to set up)."""
        from scipy.sparse import csc_array
        from scipy.sparse.linalg import spsolve_triangular

        self._quads += 1
        rows = np.flatnonzero(np.any(u != 0.0, axis=1))
        et = self._etree() if self._quads > 1 else None
        if et is None or not len(rows):
            return u.T @ self.solve(u)
        parent, depth, lfac, dg = et
        start = self.iperm[rows]  # their places in the permuted system
        if int(depth[start].min()) > REACH_MAX:
            return u.T @ self.solve(u)
        mark = bytearray(len(parent))
        left = REACH_MAX
        for i in start.tolist():
            while i >= 0 and not mark[i]:
                mark[i] = 1
                i = parent[i]
                left -= 1
            if left < 0:
                return u.T @ self.solve(u)
        reach = np.flatnonzero(np.frombuffer(mark, dtype=np.uint8))
        m = len(reach)
        ptr = lfac.indptr
        cnt = ptr[reach + 1] - ptr[reach]  # the columns of L in the reach: rows in it too
        if 4 * int(cnt.sum()) > lfac.nnz:
            return u.T @ self.solve(u)
        owner = np.repeat(np.arange(len(reach)), cnt)
        ent = ptr[reach][owner] + np.arange(len(owner)) - (np.cumsum(cnt) - cnt)[owner]
        ld = csc_array((lfac.data[ent], np.searchsorted(reach, lfac.indices[ent]),
                        np.concatenate([[0], np.cumsum(cnt)])), shape=(m, m))
        y = spsolve_triangular(ld, u[self.perm[reach]], lower=True, unit_diagonal=True)
        return y.T @ (y / dg[reach, None])

    def _etree(self):
        """``(parent (list), depth, L, diag(U))`` of the factor, computed once; ``None`` if
        SuperLU permuted rows or columns after all (then ``U`` is no ``D L^T``)."""
        if self._tree is None:
            lu = self.lu
            n = lu.shape[0]
            if np.any(lu.perm_r != np.arange(n)) or np.any(lu.perm_c != np.arange(n)):
                self._tree = False
                return None
            lfac = lu.L
            cnt = np.diff(lfac.indptr)
            col = np.repeat(np.arange(n), cnt)
            below = np.where(lfac.indices > col, lfac.indices, n)
            parent = np.minimum.reduceat(below, lfac.indptr[:-1]) if n else below
            parent = np.where(parent == n, -1, parent)
            # depth by pointer jumping: log2(height) passes
            depth = (parent >= 0).astype(np.intp)
            anc = parent.copy()
            up = np.flatnonzero(anc >= 0)
            while len(up):
                nxt = anc[up]
                depth[up] += depth[nxt]
                anc[up] = anc[nxt]
                up = up[anc[up] >= 0]
            self._tree = (parent.tolist(), depth, lfac, lu.U.diagonal())
        return self._tree or None


def _block_selected_inverse(h_csc, n: int):
    """The blocks of ``H^-1`` on the pattern of a block ``L D L^T`` factor of ``H`` (``3n``
    square, symmetric positive definite, 3x3 blocks), which holds every block where ``H`` is
    non-zero: a :class:`~staralign.core.selinv.BlockFactor` after its selected inversion
    (``.blocks(i, j)``), factored in rounds of independent columns (one numpy pass per round:
    linear in the size for chains, trees and bounded fill). ``None`` when the elimination's
    work exceeds :data:`SELINV_MAX_WORK` block updates per column (the caller then solves)."""
    from .selinv import BlockFactor, block_pattern

    rows, cols, blocks = block_pattern(h_csc, n)
    fac = BlockFactor(n, rows, cols, max_work=SELINV_MAX_WORK * n)
    if not fac.ok:
        return None
    fac.factor(rows, cols, blocks)
    fac.selected_inverse()
    return fac


# --------------------------------------------------------------------------- public records

@dataclass(eq=False)
class Edge:
    """One measured transition ``matrix = M[dst <- src]``.

    ``cov_src`` is the 3x3 covariance (rad^2) of its small rotation error in ``src`` axes, or
    ``None`` for an exact edge. ``note`` says whether the matrix was re-orthonormalised.
    """

    id: int
    src: str
    dst: str
    matrix: np.ndarray
    cov_src: np.ndarray | None = None
    provenance: Any = None
    note: str | None = None

    @property
    def exact(self) -> bool:
        return self.cov_src is None

    @property
    def name(self) -> str:
        return f"edge #{self.id} {self.src!r} -> {self.dst!r}"

    def other(self, frame: str) -> str:
        if frame == self.src:
            return self.dst
        if frame == self.dst:
            return self.src
        raise FrameGraphError(f"frame {frame!r} is not an end of {self.name}")

    def cov_in(self, frame: str) -> np.ndarray:
        """Covariance (rad^2) of the edge's error in the axes of ``frame`` (either end)."""
        c = _Z3 if self.cov_src is None else self.cov_src
        if frame == self.src:
            return c.copy()
        if frame == self.dst:
            return _rot_cov(self.matrix, c)
        raise FrameGraphError(f"frame {frame!r} is not an end of {self.name}")

    def sigma_arcsec(self, frame: str) -> np.ndarray:
        return np.sqrt(np.clip(np.diag(self.cov_in(frame)), 0.0, None)) / ARCSEC

    def step(self, frm: str) -> tuple[np.ndarray, np.ndarray | None]:
        """``(M[other <- frm], cov in frm axes or None)`` when walking this edge from ``frm``."""
        if frm == self.src:
            return self.matrix, self.cov_src
        if self.cov_src is None:
            return self.matrix.T, None
        return self.matrix.T, _rot_cov(self.matrix, self.cov_src)

    def as_transition(self) -> Transition:
        """The edge as a :class:`~staralign.core.transition.Transition` (``cov=None`` if exact)."""
        return _lookup(self.src, self.dst, self.matrix, self.cov_src, [self.src, self.dst],
                       [self.note] if self.note else [], "edge")


def _lookup(a: str, b: str, m: np.ndarray, c_a: np.ndarray | None, path: list[str] | None,
            notes: list[str], method: str) -> Transition:
    """A graph lookup ``M[b <- a]``, covariance in ``a`` axes. ``provenance``: ``method``
    (``"path"``, ``"tree"``, ``"fused"`` or ``"edge"``), ``path`` (the frames along the path
    used, ``None`` when fused over loops) and ``notes``."""
    return Transition.computed(a, b, m, c_a, a, {"method": method, "path": path, "notes": notes})


@dataclass
class LoopCheck:
    """Closure test of one independent loop.

    ``frames`` starts and ends at the same frame; ``edges`` are the edge ids walked in order;
    ``misclosure_arcsec`` is the rotation vector of the loop product, in the axes of
    ``frames[0]``; ``cov`` its predicted covariance (rad^2, same axes). ``chi2`` follows
    chi-square with ``dof`` degrees of freedom when the loop's edges are unbiased. A loop of
    exact edges has ``dof = 0`` and ``chi2`` 0 (closes) or inf (does not close).
    """

    frames: list[str]
    edges: list[int]
    misclosure_arcsec: np.ndarray
    cov: np.ndarray
    chi2: float
    dof: int
    p_value: float
    closes: bool

    def __getitem__(self, key):
        return getattr(self, key)


@dataclass
class EdgeResidual:
    """Residual of one edge after fusion of its component.

    ``residual_arcsec`` is ``Log(M_meas^T M_fused)`` in src axes; ``normalized`` each axis divided
    by the standard deviation of the residual (``nan`` where the edge has no redundancy);
    ``chi2 = r^T C_r^+ r`` (the w-test of a bias in this edge) with ``dof`` the rank of the
    residual covariance; ``norm = sqrt(chi2)``; ``redundancy`` the edge's redundancy numbers
    (0: not checked by any loop, 1: fully checked).
    """

    edge: int
    src: str
    dst: str
    residual_arcsec: np.ndarray
    normalized: np.ndarray
    chi2: float
    dof: int
    p_value: float
    norm: float
    redundancy: np.ndarray

    def __getitem__(self, key):
        return getattr(self, key)


@dataclass
class FusionStats:
    """Summary of the maximum-likelihood fusion of one connected component."""

    frames: list[str]
    n_edges: int
    n_exact_edges: int
    chi2: float
    dof: int
    p_value: float
    iterations: int
    converged: bool
    notes: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------- solutions

class _TreeSolution:
    """A component without loops: attitudes ``A_f = M[root <- f]`` and prefix covariances."""

    def __init__(self, graph: FrameGraph, root: str):
        parent: dict[str, str | None] = {root: None}
        depth = {root: 0}
        att = {root: _I3}
        pre = {root: _Z3}
        queue = deque([root])
        edges = graph._edges
        adj = graph._adj
        notes: dict[str, str] = {}  # frame -> note of the edge to its parent
        while queue:
            u = queue.popleft()
            au, su, du = att[u], pre[u], depth[u] + 1
            for v, eids in adj[u].items():
                if v in parent:
                    continue
                e = edges[eids[0]]
                if e.note:
                    notes[v] = e.note
                parent[v] = u
                depth[v] = du
                if e.src == u:  # M = M[v <- u]  ->  A_v = A_u M^T; cov in u axes
                    av = au @ e.matrix.T
                    c = e.cov_src
                    sv = su if c is None else su + au @ c @ au.T
                else:  # M = M[u <- v]  ->  A_v = A_u M; cov in v axes
                    av = au @ e.matrix
                    c = e.cov_src
                    sv = su if c is None else su + av @ c @ av.T
                att[v] = av
                pre[v] = sv
                queue.append(v)
        self.parent = parent
        self.depth = depth
        self.att = att
        self.pre = pre
        self.notes = notes

    def transition(self, a: str, b: str) -> Transition:
        parent, depth = self.parent, self.depth
        x, y = a, b
        up: list[str] = []
        down: list[str] = []
        dx, dy = depth[x], depth[y]
        while dx > dy:
            up.append(x)
            x = parent[x]
            dx -= 1
        while dy > dx:
            down.append(y)
            y = parent[y]
            dy -= 1
        while x != y:
            up.append(x)
            down.append(y)
            x = parent[x]
            y = parent[y]
        notes = self.notes
        # the edges used are those from each path frame but the meeting point x to its parent
        used = [notes[f] for f in up if f in notes] + [notes[f] for f in down if f in notes] \
            if notes else []
        up.append(x)
        up.extend(reversed(down))
        pre = self.pre
        aa = self.att[a]
        c_root = pre[a] + pre[b] - 2.0 * pre[x]
        c_a = aa.T @ c_root @ aa
        m = self.att[b].T @ aa
        return _lookup(a, b, m, c_a, up, used, "tree")


class _FusedSolution:
    """Maximum-likelihood attitudes of one component (Gauss-Newton on SO(3))."""

    def __init__(self, graph: FrameGraph, frames: list[str], edge_ids: list[int]):
        all_edges = graph._edges
        edges = [all_edges[i] for i in edge_ids]
        self.frames = frames
        self.notes: list[str] = [e.note for e in edges if e.note]
        unc = [e for e in edges if e.cov_src is not None]
        self.unc_edges = unc
        self.n_edges = len(edges)
        self.n_exact = len(edges) - len(unc)
        self.exact_misclosures: list[tuple[int, float]] = []
        # --- rigid clusters of frames joined by exact edges: offsets O_f = M[cluster root <- f]
        if self.n_exact == 0:
            cl_of = {f: k for k, f in enumerate(frames)}
            off = None
            nc = len(frames)
        else:
            cl_of, off, nc = self._clusters(graph, frames, edges)
        self.cl_of = cl_of
        self.off = off
        self.n_clusters = nc
        # --- initial cluster attitudes X_c = M[W <- root_c] by BFS over the uncertain edges
        cs_l = [cl_of[e.src] for e in unc]
        cd_l = [cl_of[e.dst] for e in unc]
        x = self._initial(nc, cs_l, cd_l, off, unc)
        self.iterations = 0
        self.converged = True
        self.dense = nc <= DENSE_MAX_CLUSTERS
        self.correlated = False
        self._lu = None
        self._h = None
        self._cho = None
        self._n_solves = 0
        self._sigma = None
        self._hs = None
        self._selinv = None
        nv = 3 * (nc - 1)
        self.nv = nv
        self.chi2 = 0.0
        if unc:
            ne = len(unc)
            cs = np.array(cs_l, dtype=np.intp)
            cd = np.array(cd_l, dtype=np.intp)
            mt = np.array([e.matrix for e in unc]).transpose(0, 2, 1)
            cov_e = np.array([e.cov_src for e in unc])
            self._edge_arrays = (cs, cd, mt, cov_e)
            # correlated groups (FrameGraph.add_group): the weight matrix (3 ne)^2, block
            # diagonal by group; dense normal equations up to DENSE_MAX_CLUSTERS clusters,
            # sparse ones (a sparse weight matrix) beyond: a campaign of many sessions
            gw = graph._weight_matrix(unc, sparse=not self.dense)
            if gw is not None:
                self.correlated = True
            else:  # independent edges: their own weights
                wgt = np.linalg.inv(cov_e)
            if off is not None:
                os_ = np.array([off[e.src] for e in unc])
                od = np.array([off[e.dst] for e in unc])
                self._edge_offsets = (os_, od)
                ost = os_.transpose(0, 2, 1)
                odt = od.transpose(0, 2, 1)
            # Jacobian of each residual wrt the 6 values (delta_cs, delta_cd): scatter indices of
            # its 6x6 block of J^T W J into the full (3 nc)^2 matrix; cluster 0 (the anchor)
            # is dropped afterwards by slicing (dense), or by the scatter (sparse: in the
            # fill-reducing order at once, see _sparse_layout).
            n3 = 3 * nc
            idx6 = np.concatenate([3 * cs[:, None] + np.arange(3), 3 * cd[:, None] + np.arange(3)],
                                  axis=1)
            flat = (idx6[:, :, None] * n3 + idx6[:, None, :]).ravel()
            gflat = idx6.ravel()
            jac = np.empty((ne, 3, 6))
            h = None
            perm = None
            prev = math.inf
            for it in range(GN_MAX_ITER):
                if off is None:
                    a_s, a_d = x[cs], x[cd]
                else:
                    a_s, a_d = np.matmul(x[cs], os_), np.matmul(x[cd], od)
                p = np.matmul(a_d.transpose(0, 2, 1), a_s)  # predicted M[dst <- src]
                r = _log_batch(np.matmul(mt, p))
                if gw is None:
                    wr = np.matmul(wgt, r[:, :, None])
                else:
                    wr = (gw @ r.reshape(-1)).reshape(ne, 3, 1)
                if nv == 0:
                    break
                # r(delta) = Log(M^T P exp(delta_s - P^T delta_d)) ~ r + Jr^-1(r) (...)
                jri = _jr_inv(r)
                if off is None:
                    jac[:, :, :3] = jri
                    jac[:, :, 3:] = -np.matmul(jri, p.transpose(0, 2, 1))
                else:
                    jac[:, :, :3] = np.matmul(jri, ost)
                    jac[:, :, 3:] = -np.matmul(jri, np.matmul(p.transpose(0, 2, 1), odt))
                jt = jac.transpose(0, 2, 1)
                grad = np.bincount(gflat, weights=np.matmul(jt, wr).ravel(), minlength=n3)[3:]
                if gw is not None and self.dense:
                    jf = np.zeros((3 * ne, n3))
                    rows3 = 3 * np.arange(ne)[:, None, None] + np.arange(3)[None, :, None]
                    np.add.at(jf, (np.broadcast_to(rows3, jac.shape),
                                   np.broadcast_to(idx6[:, None, :], jac.shape)), jac)
                    h = (jf.T @ gw @ jf)[3:, 3:]
                elif gw is None:
                    blocks = np.matmul(jt, np.matmul(wgt, jac))
                if gw is not None and self.dense:
                    cho, info = _potrf(h, lower=True, clean=False)
                    if info != 0:
                        raise FrameGraphError("singular normal equations in the fusion of "
                                              f"the component of {frames[0]!r}")
                    step = -_potrs(cho, grad, lower=True)[0]
                elif self.dense:
                    h = np.bincount(flat, weights=blocks.ravel(),
                                    minlength=n3 * n3).reshape(n3, n3)[3:, 3:]
                    # H is symmetric positive definite when the component is connected by
                    # uncertain edges: Cholesky (LAPACK potrf/potrs) solves it, and the factor
                    # of the last iteration serves the covariance look-ups
                    cho, info = _potrf(h, lower=True, clean=False)
                    if info != 0:
                        raise FrameGraphError("singular normal equations in the fusion of "
                                              f"the component of {frames[0]!r}")
                    step = -_potrs(cho, grad, lower=True)[0]
                else:
                    from scipy.sparse import coo_matrix

                    # once the last update was below CHORD_TOL, H moved by about as little
                    # (relative): the factor of the previous iteration solves this one
                    # (and serves the covariances) - saves a factorisation, the costly part
                    if self._lu is None or prev >= CHORD_TOL:
                        if perm is None:  # the pattern is the same in every iteration
                            perm, keep, rr, cc = self._sparse_layout(graph, unc, cs, cd, idx6,
                                                                     flat, gw is not None)
                        if gw is None:
                            hs = coo_matrix((blocks.ravel()[keep], (rr, cc)),
                                            shape=(nv, nv)).tocsc()
                        else:  # J^T W J with J (3 ne x 3 nc) and W sparse
                            jf = coo_matrix((jac.ravel()[keep], (rr, cc)),
                                            shape=(3 * ne, nv)).tocsr()
                            # (W J)^T J: the product converts the small J to CSC, not W J
                            hs = ((gw @ jf).T @ jf).tocsc()
                        self._hs = hs  # in the fill-reducing order
                        self._lu = _SymmetricLU(hs, perm, permuted=True)
                    step = -self._lu.solve(grad)
                self.iterations = it + 1
                x[1:] = np.matmul(x[1:], _exp_batch(step.reshape(nc - 1, 3)))
                size = float(np.abs(step).max())
                if size < GN_TOL or (it and size * size / prev < GN_TOL):
                    break
                prev = size
            else:
                self.converged = False
                self.notes.append(f"Gauss-Newton did not converge in {GN_MAX_ITER} iterations "
                                  f"(component of {frames[0]!r})")
            # chi-square at the last linearisation point (the final update is tiny)
            self.chi2 = float(np.einsum("ei,eij->", r, wr))
            self._h = h
            if h is not None and nv:
                self._cho = cho
        self.x = x
        if off is None:
            self.att = dict(zip(frames, x, strict=True))
        else:
            self.att = {f: x[cl_of[f]] @ off[f] for f in frames}
        self.dof = 3 * len(unc) - 3 * (nc - 1)

    def _sparse_layout(self, graph, unc, cs, cd, idx6, flat, correlated: bool):
        """Where the sparse normal equations go: ``(perm, keep, rows, cols)``. ``perm`` (new ->
        old, the ``nv`` unknowns) puts the clusters but the anchor in the minimum-degree order
        of the block pattern of ``H`` (:func:`_fill_order`), known from the structure alone:
        clusters ``c1, c2`` are coupled when one group (or one edge outside any group) has
        links ending at both. ``keep`` selects the entries that do not involve the anchor
        from the raveled ``(ne, 6, 6)`` blocks of ``J^T W J`` (independent edges; ``rows,
        cols``: their places in ``H[perm][:, perm]``) or from the raveled ``(ne, 3, 6)``
        Jacobian (correlated; ``rows, cols``: in ``J[:, perm]``). Also sets ``_bpos`` (old
        block index -> new) for the selected inversion."""
        from scipy.sparse import coo_matrix

        nc, ne = self.n_clusters, len(unc)
        if correlated:
            gid = graph._edge_group
            at: dict[int, int] = {}
            owner = np.array([at.setdefault(gid.get(e.id, -1 - k), len(at))
                              for k, e in enumerate(unc)], dtype=np.intp)
        else:
            owner = np.arange(ne)
        inc = coo_matrix((np.ones(2 * ne), (np.concatenate([owner, owner]),
                                            np.concatenate([cs, cd]))),
                         shape=(int(owner.max()) + 1, nc)).tocsr()
        pat = (inc.T @ inc)[1:, 1:].tocoo()
        off = pat.row != pat.col
        bord = _fill_order(nc - 1, pat.row[off], pat.col[off])
        bpos = np.empty(nc - 1, dtype=np.intp)
        bpos[bord] = np.arange(nc - 1)
        self._bpos = bpos
        newpos = np.concatenate([[-1, -1, -1], (3 * bpos[:, None] + np.arange(3)).ravel()])
        perm = (3 * bord[:, None] + np.arange(3)).ravel()
        if correlated:
            cols = newpos[np.broadcast_to(idx6[:, None, :], (ne, 3, 6))].ravel()
            rows = np.broadcast_to(3 * np.arange(ne)[:, None, None]
                                   + np.arange(3)[None, :, None], (ne, 3, 6)).ravel()
            keep = cols >= 0
            return perm, keep, rows[keep], cols[keep]
        rr, cc = np.divmod(flat, 3 * nc)
        rr, cc = newpos[rr], newpos[cc]
        keep = (rr >= 0) & (cc >= 0)
        return perm, keep, rr[keep], cc[keep]

    def _clusters(self, graph, frames, edges):
        cl_of: dict[str, int] = {}
        off: dict[str, np.ndarray] = {}
        nc = 0
        adj = graph._adj
        for f in frames:
            if f in cl_of:
                continue
            cl_of[f] = nc
            off[f] = _I3
            queue = deque([f])
            while queue:
                u = queue.popleft()
                for v, eids in adj[u].items():
                    if v in cl_of:
                        continue
                    for eid in eids:
                        e = graph._edges[eid]
                        if e.cov_src is None:
                            m_vu = e.matrix if e.src == u else e.matrix.T  # M[v <- u]
                            cl_of[v] = nc
                            off[v] = off[u] @ m_vu.T
                            queue.append(v)
                            break
            nc += 1
        for e in edges:  # exact edges that the cluster offsets do not reproduce
            if e.cov_src is None:
                pred = off[e.dst].T @ off[e.src]
                ang = float(np.linalg.norm(_log(e.matrix.T @ pred)))
                if ang > EXACT_LOOP_TOL:
                    self.exact_misclosures.append((e.id, ang))
                    self.notes.append(f"exact loop through edge #{e.id} does not close by "
                                      f"{ang / ARCSEC:.4g} arcsec; exact edges kept as a "
                                      "spanning tree")
        return cl_of, off, nc

    @staticmethod
    def _initial(nc, cs_l, cd_l, off, unc) -> np.ndarray:
        """Spanning-tree composition: ``X_c`` for every cluster (cluster 0 = identity). The
        tree is a breadth-first one from cluster 0 (``scipy.sparse.csgraph``, the first of
        parallel edges); the attitudes are composed down it by pointer jumping (each pass
        doubles the depth composed: log2(depth) batched products, not one per cluster)."""
        if nc == 1:
            return _I3[None].copy()
        from scipy.sparse import csr_matrix
        from scipy.sparse.csgraph import breadth_first_order

        cs = np.asarray(cs_l, dtype=np.intp)
        cd = np.asarray(cd_l, dtype=np.intp)
        key = np.minimum(cs, cd) * nc + np.maximum(cs, cd)
        key, first = np.unique(key, return_index=True)  # one edge per linked pair
        lo, hi = np.divmod(key, nc)
        g = csr_matrix((np.ones(len(key)), (lo, hi)), shape=(nc, nc))
        _, pred = breadth_first_order(g, 0, directed=False, return_predecessors=True)
        v = np.flatnonzero(pred >= 0)
        p = pred[v]
        k = first[np.searchsorted(key, np.minimum(p, v) * nc + np.maximum(p, v))]
        m = np.array([unc[i].matrix for i in k.tolist()]).reshape(-1, 3, 3)
        fwd = cs[k] == p  # walked from its src: X_v = X_p M^T (with the offsets around)
        rel = np.where(fwd[:, None, None], m.transpose(0, 2, 1), m)
        if off is not None:
            o_s = np.array([off[unc[i].src] for i in k.tolist()]).reshape(-1, 3, 3)
            o_d = np.array([off[unc[i].dst] for i in k.tolist()]).reshape(-1, 3, 3)
            o_p = np.where(fwd[:, None, None], o_s, o_d)
            o_v = np.where(fwd[:, None, None], o_d, o_s)
            rel = o_p @ rel @ o_v.transpose(0, 2, 1)
        x = np.broadcast_to(_I3, (nc, 3, 3)).copy()
        x[v] = rel  # X_v = X_anc[v] @ x[v], anc = pred at first
        anc = np.full(nc, -1)
        anc[v] = p
        todo = v[p != 0]
        while len(todo):
            a = anc[todo]
            x[todo] = np.matmul(x[a], x[todo])
            anc[todo] = anc[a]
            todo = todo[anc[todo] > 0]
        return x

    # -- covariance access --------------------------------------------------------------
    def _sigma_times(self, u: np.ndarray) -> np.ndarray:
        """``Sigma @ u`` for ``u`` of shape (nv, k) (Sigma = H^-1, anchor gauge)."""
        if self._sigma is not None:
            return self._sigma @ u
        if self._h is None:
            return self._lu.solve(u)
        self._n_solves += 1
        if self._n_solves > 8:  # many look-ups: keep the dense inverse
            return self._dense_sigma() @ u
        return _potrs(self._cho, u, lower=True)[0]

    def _dense_sigma(self) -> np.ndarray:
        sig = _potrs(self._cho, np.eye(self.nv), lower=True)[0]
        self._sigma = 0.5 * (sig + sig.T)
        return self._sigma

    def _block_u(self, frames_and_mats) -> np.ndarray:
        """Dense (nv, 3) matrix ``u^T`` from ``[(frame, 3x3 block of d/d delta_frame)]``."""
        u = np.zeros((self.nv, 3))
        for f, blk in frames_and_mats:
            c = self.cl_of[f]
            if c == 0:
                continue
            # d(delta_f) = O_f^T d(delta_c)
            o = _I3 if self.off is None else self.off[f]
            u[3 * (c - 1):3 * c] += (blk @ o.T).T
        return u

    def relative_cov(self, a: str, b: str, p: np.ndarray) -> np.ndarray:
        """Covariance (``a`` axes) of the error of ``M[b <- a] = p``: ``delta_a - p^T delta_b``."""
        ca, cb = self.cl_of[a], self.cl_of[b]
        if ca == cb or self.nv == 0:
            return _Z3.copy()
        sig = self._sigma
        if sig is None and self._h is not None and self.nv <= SMALL_INVERSE:
            sig = self._dense_sigma()
        if sig is not None and self.off is None:
            # u_a = I, u_b = -p^T: the same sum as below without products by the identity
            ia, ib = 3 * (ca - 1), 3 * (cb - 1)
            c = sig[ia:ia + 3, ia:ia + 3] if ca else np.zeros((3, 3))
            if cb:
                c = c + p.T @ sig[ib:ib + 3, ib:ib + 3] @ p
            if ca and cb:
                x = sig[ia:ia + 3, ib:ib + 3] @ p
                c = c - x - x.T
            return 0.5 * (c + c.T)
        if self.off is None:
            ua, ub = _I3, -p.T
        else:
            ua = self.off[a].T
            ub = -p.T @ self.off[b].T
        if sig is not None:
            c = np.zeros((3, 3))
            ia, ib = 3 * (ca - 1), 3 * (cb - 1)
            if ca:
                c += ua @ sig[ia:ia + 3, ia:ia + 3] @ ua.T
            if cb:
                c += ub @ sig[ib:ib + 3, ib:ib + 3] @ ub.T
            if ca and cb:
                x = ua @ sig[ia:ia + 3, ib:ib + 3] @ ub.T
                c += x + x.T
        else:
            u = self._block_u([(a, _I3), (b, -p.T)])
            c = self._lu.quad(u) if self._h is None else u.T @ self._sigma_times(u)
        return 0.5 * (c + c.T)

    def transition(self, a: str, b: str) -> Transition:
        aa = self.att[a]
        p = self.att[b].T @ aa
        return _lookup(a, b, p, self.relative_cov(a, b, p), None, list(self.notes), "fused")

    def _selected_inverse(self):
        """Blocks of ``Sigma = H^-1`` on the factor's pattern (sparse path), cached; ``None``
        when the fill is too large (see :func:`_block_selected_inverse`)."""
        if self._selinv is None:
            z = _block_selected_inverse(self._hs, self.n_clusters - 1)
            self._selinv = False if z is None else z
        return self._selinv or None

    def edge_fit(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r, C_fit, C)`` of every uncertain edge (``unc_edges`` order): the residual
        ``Log(M^T A_dst^T A_src)`` (src axes, rad), the covariance ``J Sigma J^T`` of the fused
        prediction of the edge and the edge's own covariance (src axes), batched."""
        cs, cd, mt, cov_e = self._edge_arrays
        x = self.x
        if self.off is None:
            a_s, a_d = x[cs], x[cd]
        else:
            os_, od = self._edge_offsets
            a_s, a_d = np.matmul(x[cs], os_), np.matmul(x[cd], od)
        p = np.matmul(a_d.transpose(0, 2, 1), a_s)  # fused M[dst <- src]
        r = _log_batch(np.matmul(mt, p))
        jri = _jr_inv(r)
        c = None
        if self._sigma is None and self._h is None and self._lu is not None:
            c = self._relative_covs_selinv(cs, cd, p)
            if c is None:  # the fill is too large for the selected inversion
                c = self._relative_covs_solves(p)
        else:
            c = np.array([self.relative_cov(e.src, e.dst, pk)
                          for e, pk in zip(self.unc_edges, p, strict=True)]).reshape(-1, 3, 3)
        return r, jri @ c @ jri.transpose(0, 2, 1), cov_e

    def _relative_covs_selinv(self, cs, cd, p) -> np.ndarray | None:
        """:meth:`relative_cov` of every uncertain edge from the selected inverse: each needs
        only the blocks of ``Sigma`` of its two clusters, which lie on the pattern of ``H``."""
        z = self._selected_inverse()
        if z is None:
            return None
        ne = len(cs)
        pt = p.transpose(0, 2, 1)
        if self.off is None:
            ua = np.broadcast_to(_I3, (ne, 3, 3))
            ub = -pt
        else:
            os_, od = self._edge_offsets
            ua = os_.transpose(0, 2, 1)
            ub = -np.matmul(pt, od.transpose(0, 2, 1))
        # Z of the clusters but the anchor (cluster 0, no unknowns: its blocks are zero)
        # (H is in the fill-reducing order: block of cluster c at _bpos[c - 1])
        zaa, zbb, zab = (np.zeros((ne, 3, 3)) for _ in range(3))
        ia, ib = cs > 0, cd > 0
        bs = self._bpos[np.maximum(cs, 1) - 1]
        bd = self._bpos[np.maximum(cd, 1) - 1]
        zaa[ia] = z.blocks(bs[ia], bs[ia])
        zbb[ib] = z.blocks(bd[ib], bd[ib])
        both = ia & ib & (cs != cd)
        zab[both] = z.blocks(bs[both], bd[both])
        uat, ubt = ua.transpose(0, 2, 1), ub.transpose(0, 2, 1)
        x = ua @ zab @ ubt
        c = ua @ zaa @ uat + ub @ zbb @ ubt + x + x.transpose(0, 2, 1)
        c[cs == cd] = 0.0
        return 0.5 * (c + c.transpose(0, 2, 1))

    def _relative_covs_solves(self, p) -> np.ndarray:
        """:meth:`relative_cov` of every uncertain edge by sparse solves, one multi-column
        solve per chunk of edges instead of one per edge."""
        edges = self.unc_edges
        out = np.zeros((len(edges), 3, 3))
        chunk = 128
        for i0 in range(0, len(edges), chunk):
            sub = range(i0, min(i0 + chunk, len(edges)))
            u = np.zeros((self.nv, 3 * len(sub)))
            for j, i in enumerate(sub):
                e = edges[i]
                if self.cl_of[e.src] != self.cl_of[e.dst]:
                    u[:, 3 * j:3 * j + 3] = self._block_u([(e.src, _I3), (e.dst, -p[i].T)])
            su = self._lu.solve(u)
            for j, i in enumerate(sub):
                blk = u[:, 3 * j:3 * j + 3].T @ su[:, 3 * j:3 * j + 3]
                out[i] = 0.5 * (blk + blk.T)
        return out


# --------------------------------------------------------------------------- the graph

class FrameGraph:
    """Coordinate frames (nodes) and measured transitions (edges) with their uncertainty."""

    def __init__(self):
        self._frames: dict[str, dict] = {}
        self._edges: dict[int, Edge] = {}
        self._adj: dict[str, dict[str, list[int]]] = {}
        self._next_id = 0
        self.notes: list[str] = []
        self._comp: dict[str, int] | None = None
        self._comp_frames: list[list[str]] = []
        self._comp_tree: dict[int, bool] = {}
        self._comp_edges: list[list[int]] | None = None
        self._tree_cache: dict[int, _TreeSolution] = {}
        self._fused_cache: dict[int, _FusedSolution] = {}
        # correlated groups (add_group): group id -> [edge ids], joint covariance, provenance
        self._groups: dict[int, list[int]] = {}
        self._group_cov: dict[int, np.ndarray] = {}
        self._group_prov: dict[int, Any] = {}
        self._edge_group: dict[int, int] = {}
        self._group_w: dict[int, np.ndarray] = {}  # inverse joint covariances, by group id
        self._next_gid = 0

    # -- structure ----------------------------------------------------------------------
    def _changed(self) -> None:
        self._comp = None
        self._comp_edges = None
        self._comp_tree.clear()
        self._tree_cache.clear()
        self._fused_cache.clear()

    def add_frame(self, name: str, **meta) -> str:
        """Create a frame (if new) and merge ``meta`` (free JSON-safe data) into its record."""
        if not isinstance(name, str) or not name.strip():
            raise FrameGraphError(f"frame names must be non-empty strings, got {name!r}")
        if name not in self._frames:
            self._frames[name] = {}
            self._adj[name] = {}
            self._changed()
        self._frames[name].update(meta)
        return name

    def frame_meta(self, name: str) -> dict:
        self._need(name)
        return self._frames[name]

    @property
    def frames(self) -> list[str]:
        return list(self._frames)

    def __contains__(self, name) -> bool:
        return name in self._frames

    def __len__(self) -> int:
        return len(self._frames)

    def edges(self, frame: str | None = None) -> list[Edge]:
        """All edges, or those touching ``frame``, in the order added."""
        if frame is None:
            return list(self._edges.values())
        self._need(frame)
        ids = sorted(i for ids in self._adj[frame].values() for i in ids)
        return [self._edges[i] for i in ids]

    def edge(self, edge_id: int) -> Edge:
        try:
            return self._edges[edge_id]
        except KeyError:
            raise FrameGraphError(f"no edge #{edge_id}") from None

    def edges_between(self, a: str, b: str) -> list[Edge]:
        self._need(a)
        self._need(b)
        return [self._edges[i] for i in self._adj[a].get(b, [])]

    def neighbors(self, frame: str) -> list[str]:
        self._need(frame)
        return list(self._adj[frame])

    def _need(self, frame) -> None:
        if not isinstance(frame, str):
            raise UnknownFrameError(frame, f"frame names are strings, got {frame!r}")
        if frame not in self._frames:
            raise UnknownFrameError(frame)

    def add_transition(self, src: str, dst: str, M, sigma_arcsec=None, cov=None, axes=None,
                       provenance=None) -> Edge:
        """Add a measured transition ``M = M[dst <- src]`` and return its :class:`Edge`.

        ``sigma_arcsec`` (scalar or per-axis 3-sequence, arcsec) or ``cov`` (3x3, rad^2) is the
        uncertainty of the small rotation error, expressed in the axes of ``axes`` (``src`` or
        ``dst``; default ``src``). Neither (or all zero) means exact. ``provenance`` is kept on
        the edge. A matrix orthonormal only to 1e-6 is re-orthonormalised and a note kept on the
        edge and in :attr:`notes`; anything worse raises :class:`InvalidMatrixError`.
        """
        for f in (src, dst):
            if not isinstance(f, str) or not f.strip():
                raise FrameGraphError(f"frame names must be non-empty strings, got {f!r}")
        if src == dst:
            raise InvalidEdgeError(f"{self._edge_name(src, dst)}: a transition needs two "
                                   "different frames")
        if axes is None:
            axes = src
        elif axes != src and axes != dst:
            raise InvalidEdgeError(f"{self._edge_name(src, dst)}: axes frame {axes!r} must be "
                                   f"one of its end frames ({src!r} or {dst!r})")
        note = None
        # fast paths (a float ndarray already orthonormal to round-off, a positive-definite
        # ndarray cov) skip building the edge's name and the SVD; anything else, or anything
        # doubtful, goes through the full checks with their messages
        m = _fast_rotation(M)
        if m is None:
            m = self._check_matrix(M, self._edge_name(src, dst))
            if isinstance(m, tuple):
                m, note = m
        if cov is not None and sigma_arcsec is None:
            c = _fast_cov(cov)
            if c is None:
                c = self._check_uncertainty(None, cov, self._edge_name(src, dst))
        elif sigma_arcsec is None:
            c = None
        else:
            c = _fast_sigma(sigma_arcsec) if cov is None else None
            if c is None:
                c = self._check_uncertainty(sigma_arcsec, cov, self._edge_name(src, dst))
        if c is not None and axes == dst:
            c = m.T @ c @ m  # C_src = M^T C_dst M
            c = 0.5 * (c + c.T)
        frames, adj = self._frames, self._adj
        if src not in frames:
            frames[src] = {}
            adj[src] = {}
        if dst not in frames:
            frames[dst] = {}
            adj[dst] = {}
        eid = self._next_id
        e = Edge(eid, src, dst, m, c, provenance, note)
        self._next_id = eid + 1
        self._edges[eid] = e
        a_s = adj[src]
        if dst in a_s:
            a_s[dst].append(eid)
            adj[dst][src].append(eid)
        else:
            a_s[dst] = [eid]
            adj[dst][src] = [eid]
        if note:
            self.notes.append(note)
        self._changed()
        return e

    def _edge_name(self, src: str, dst: str) -> str:
        """How errors name the edge about to be added."""
        return f"edge #{self._next_id} {src!r} -> {dst!r}"

    @staticmethod
    def _check_matrix(mat, name: str):
        if hasattr(mat, "as_matrix") and not isinstance(mat, np.ndarray):
            mat = mat.as_matrix()
        try:
            a = np.array(mat, dtype=float)
        except (TypeError, ValueError) as exc:
            raise InvalidMatrixError(f"{name}: matrix is not numeric ({exc})") from None
        if a.shape == (3, 3):
            # fast path: finite, orthonormal to round-off and right-handed
            (a0, a1, a2), (b0, b1, b2), (c0, c1, c2) = a.tolist()
            if math.isfinite(a0 + a1 + a2 + b0 + b1 + b2 + c0 + c1 + c2):
                err = max(abs(a0 * a0 + a1 * a1 + a2 * a2 - 1.0),
                          abs(b0 * b0 + b1 * b1 + b2 * b2 - 1.0),
                          abs(c0 * c0 + c1 * c1 + c2 * c2 - 1.0),
                          abs(a0 * b0 + a1 * b1 + a2 * b2), abs(a0 * c0 + a1 * c1 + a2 * c2),
                          abs(b0 * c0 + b1 * c1 + b2 * c2))
                det = a0 * (b1 * c2 - b2 * c1) - a1 * (b0 * c2 - b2 * c0) + a2 * (b0 * c1 - b1 * c0)
                if err <= 1e-12 and det > 0:
                    return a
        try:
            r, note = orthonormal_check(a, name=name, tol=ORTHO_ACCEPT_TOL)
        except RotationMatrixError as exc:
            raise InvalidMatrixError(str(exc)) from None
        return (r, note) if note else r

    @staticmethod
    def _check_uncertainty(sigma_arcsec, cov, name: str) -> np.ndarray | None:
        if sigma_arcsec is not None and cov is not None:
            raise InvalidEdgeError(f"{name}: give sigma_arcsec or cov, not both")
        if sigma_arcsec is not None:
            try:
                s = np.asarray(sigma_arcsec, dtype=float).tolist()
            except (TypeError, ValueError):
                raise InvalidEdgeError(f"{name}: sigma_arcsec is not numeric: "
                                       f"{sigma_arcsec!r}") from None
            if isinstance(s, float):
                s = [s, s, s]
            if not isinstance(s, list) or len(s) != 3 or isinstance(s[0], list):
                raise InvalidEdgeError(f"{name}: sigma_arcsec must be a scalar or 3 values, "
                                       f"got {sigma_arcsec!r}")
            if not all(math.isfinite(v) for v in s):
                raise InvalidEdgeError(f"{name}: sigma_arcsec contains NaN or infinity: {s}")
            if min(s) < 0:
                raise InvalidEdgeError(f"{name}: negative sigma_arcsec {s}")
            if max(s) == 0.0:
                return None
            if min(s) == 0.0:
                raise InvalidEdgeError(f"{name}: sigma_arcsec {s} is zero on some axes only; "
                                       "give all three positive, or none for an exact edge")
            c = np.zeros((3, 3))
            c[0, 0], c[1, 1], c[2, 2] = ((v * ARCSEC) ** 2 for v in s)
            return c
        if cov is not None:
            try:
                c = np.array(cov, dtype=float)
            except (TypeError, ValueError):
                raise InvalidEdgeError(f"{name}: cov is not numeric") from None
            if c.shape != (3, 3):
                raise InvalidEdgeError(f"{name}: cov must be 3x3, got shape {c.shape}")
            (c00, c01, c02), (c10, c11, c12), (c20, c21, c22) = c.tolist()
            vals = (c00, c01, c02, c10, c11, c12, c20, c21, c22)
            if not math.isfinite(sum(vals)):
                raise InvalidEdgeError(f"{name}: cov contains NaN or infinity")
            scale = max(map(abs, vals))
            if scale == 0.0:
                return None
            tol = 1e-9 * scale
            if abs(c01 - c10) > tol or abs(c02 - c20) > tol or abs(c12 - c21) > tol:
                raise InvalidEdgeError(f"{name}: cov is not symmetric")
            c01, c02, c12 = 0.5 * (c01 + c10), 0.5 * (c02 + c20), 0.5 * (c12 + c21)
            c = np.array([[c00, c01, c02], [c01, c11, c12], [c02, c12, c22]])
            # positive definite (Sylvester) and condition number below ~1e12 (trace bound)
            m2 = c00 * c11 - c01 * c01
            det = c00 * (c11 * c22 - c12 * c12) - c01 * (c01 * c22 - c12 * c02) \
                + c02 * (c01 * c12 - c11 * c02)
            tr = c00 + c11 + c22
            tr_adj = (c11 * c22 - c12 * c12) + (c00 * c22 - c02 * c02) + m2
            if c00 > 0 and m2 > 0 and det > 0 and tr * tr_adj < 1e12 * det:
                return c
            w = np.linalg.eigvalsh(c)
            if w[0] < -1e-12 * scale:
                raise InvalidEdgeError(f"{name}: cov is not positive semi-definite "
                                       f"(eigenvalues {w.tolist()})")
            raise InvalidEdgeError(f"{name}: cov is singular or nearly so (eigenvalues "
                                   f"{w.tolist()}); give a positive-definite cov, or none for "
                                   "an exact edge")
        return None

    # -- correlated groups ------------------------------------------------------------------
    def add_group(self, links, cov, provenance=None) -> list[Edge]:
        """Add transitions estimated together (one adjustment, e.g. one session) with the
        **joint** covariance of their errors and return their edges.

        ``links``: :class:`~staralign.core.transition.Transition` values or ``(src, dst, M)``
        tuples; ``cov``: ``3k x 3k`` (rad^2), block ``j`` in the axes of ``links[j]``'s src
        frame. Each edge keeps its diagonal block as its own ``cov_src``; the fusion
        (``transition(a, b)``, :meth:`fusion_stats`, :meth:`edge_residuals`) and path lookups
        (``transition(a, b, path=...)``, :meth:`path_jacobian`) use the cross-covariances too.
        Different groups, and edges added one by one, are independent. A single link is added
        as a plain edge. ``provenance`` goes on every edge and on the group
        (:meth:`group_of`).
        """
        items = []
        for k, lk in enumerate(links):
            if isinstance(lk, Transition):
                items.append((lk.src, lk.dst, lk.matrix))
            else:
                try:
                    src, dst, m = lk
                except (TypeError, ValueError):
                    raise InvalidEdgeError(f"group link {k}: expected a Transition or "
                                           f"(src, dst, matrix), got {lk!r}") from None
                items.append((src, dst, m))
        n = 3 * len(items)
        try:
            c = np.array(cov, dtype=float)
        except (TypeError, ValueError):
            raise InvalidEdgeError("group covariance is not numeric") from None
        if c.shape != (n, n):
            raise InvalidEdgeError(f"group of {len(items)} links: covariance must be {n}x{n}, "
                                   f"got shape {c.shape}")
        if not np.all(np.isfinite(c)):
            raise InvalidEdgeError("group covariance contains NaN or infinity")
        scale = float(np.max(np.abs(c))) if n else 0.0
        if np.max(np.abs(c - c.T), initial=0.0) > 1e-9 * scale:
            raise InvalidEdgeError("group covariance is not symmetric")
        c = 0.5 * (c + c.T)
        if len(items) > 1:
            try:
                np.linalg.cholesky(c)
            except np.linalg.LinAlgError:
                raise InvalidEdgeError("group covariance is not positive definite (a group "
                                       "of several links needs every link uncertain)") from None
        edges = [self.add_transition(src, dst, m, cov=c[3 * k:3 * k + 3, 3 * k:3 * k + 3],
                                     provenance=provenance)
                 for k, (src, dst, m) in enumerate(items)]
        if len(edges) > 1:
            self._register_group([e.id for e in edges], c, provenance)
        return edges

    def _register_group(self, ids: list[int], cov: np.ndarray, provenance=None) -> int:
        gid = self._next_gid
        self._next_gid += 1
        self._groups[gid] = list(ids)
        c = np.array(cov, dtype=float)
        c.setflags(write=False)
        self._group_cov[gid] = c
        self._group_prov[gid] = provenance
        for i in ids:
            self._edge_group[i] = gid
        self._changed()
        return gid

    def group_of(self, edge_id: int) -> tuple[list[int], np.ndarray] | None:
        """``(edge ids, joint covariance)`` of the correlated group holding ``edge_id``, or
        ``None`` for an independent edge."""
        self.edge(edge_id)
        gid = self._edge_group.get(edge_id)
        if gid is None:
            return None
        return list(self._groups[gid]), np.array(self._group_cov[gid])

    def joint_cov(self, edge_ids) -> np.ndarray:
        """Joint covariance (``3n x 3n``, rad^2, block j in edge j's src axes) of the errors of
        ``edge_ids``: the edges' own covariances and, inside a group, the cross-covariances."""
        ids = list(edge_ids)
        out = np.zeros((3 * len(ids), 3 * len(ids)))
        where = {}
        for j, i in enumerate(ids):
            e = self.edge(i)
            if e.cov_src is not None:
                out[3 * j:3 * j + 3, 3 * j:3 * j + 3] = e.cov_src
            where.setdefault(i, []).append(j)
        for j, i in enumerate(ids):
            gid = self._edge_group.get(i)
            if gid is None:
                continue
            members = self._groups[gid]
            a = members.index(i)
            gc = self._group_cov[gid]
            for b, f in enumerate(members):
                for jj in where.get(f, []):
                    out[3 * j:3 * j + 3, 3 * jj:3 * jj + 3] = gc[3 * a:3 * a + 3, 3 * b:3 * b + 3]
        return out

    def _weight_matrix(self, unc: list[Edge], sparse: bool = False):
        """Inverse joint covariance (``3 ne`` square) of ``unc`` when two or more of them share
        a group, else ``None`` (independent edges: per-edge weights). Block diagonal by
        group; with ``sparse`` a ``scipy.sparse`` CSR matrix, else a dense array."""
        if not self._edge_group:
            return None
        seen: dict[int, list[int]] = {}
        for k, e in enumerate(unc):
            gid = self._edge_group.get(e.id)
            if gid is not None:
                seen.setdefault(gid, []).append(k)
        if not any(len(v) > 1 for v in seen.values()):
            return None
        ne = len(unc)
        if sparse:
            return self._sparse_weight_matrix(unc, seen)
        w = np.zeros((3 * ne, 3 * ne))
        grouped = set()
        for ks in seen.values():
            sub = self.joint_cov([unc[k].id for k in ks])
            wi = np.linalg.inv(sub)
            wi = 0.5 * (wi + wi.T)
            idx = np.concatenate([3 * k + np.arange(3) for k in ks])
            w[np.ix_(idx, idx)] = wi
            grouped.update(ks)
        for k, e in enumerate(unc):
            if k not in grouped:
                w[3 * k:3 * k + 3, 3 * k:3 * k + 3] = np.linalg.inv(e.cov_src)
        return w

    def _sparse_weight_matrix(self, unc: list[Edge], seen: dict[int, list[int]]):
        """:meth:`_weight_matrix` as a sparse matrix: one dense block per group, a 3x3 block
        per edge outside any group (the same inverses, symmetrised alike)."""
        from scipy.sparse import coo_matrix

        rows, cols, vals = [], [], []
        grouped = set()
        whole = [gid for gid, ks in seen.items()
                 if [unc[k].id for k in ks] == self._groups[gid]]
        self._group_weights(whole)
        by_size: dict[int, tuple[list, list]] = {}  # the groups' blocks, by size at once
        for gid, ks in seen.items():
            wi = self._group_w.get(gid)
            if wi is None or len(ks) != len(self._groups[gid]):  # part of a group
                at = {eid: j for j, eid in enumerate(self._groups[gid])}
                p3 = (3 * np.array([at[unc[k].id] for k in ks])[:, None]
                      + np.arange(3)).ravel()
                wi = np.linalg.inv(self._group_cov[gid][np.ix_(p3, p3)])
                wi = 0.5 * (wi + wi.T)
            kl, wl = by_size.setdefault(len(ks), ([], []))
            kl.append(ks)
            wl.append(wi)
            grouped.update(ks)
        for size, (kl, wl) in by_size.items():
            idx = (3 * np.array(kl)[:, :, None] + np.arange(3)).reshape(len(kl), 3 * size)
            shape = (len(kl), 3 * size, 3 * size)
            rows.append(np.broadcast_to(idx[:, :, None], shape).ravel())
            cols.append(np.broadcast_to(idx[:, None, :], shape).ravel())
            vals.append(np.array(wl).ravel())
        alone = [k for k in range(len(unc)) if k not in grouped]
        if alone:
            wa = np.linalg.inv(np.array([unc[k].cov_src for k in alone]))
            base = 3 * np.array(alone)[:, None, None]
            rows.append(np.broadcast_to(base + np.arange(3)[None, :, None], wa.shape).ravel())
            cols.append(np.broadcast_to(base + np.arange(3)[None, None, :], wa.shape).ravel())
            vals.append(wa.ravel())
        n = 3 * len(unc)
        return coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(n, n)).tocsr()

    def _group_weights(self, gids) -> None:
        """Inverses (symmetrised) of the joint covariances of groups ``gids`` into
        ``_group_w``, kept (a group does not change; :meth:`remove_edge` drops its entry);
        those missing are inverted at once per group size."""
        by_size: dict[int, list[int]] = {}
        for gid in gids:
            if gid not in self._group_w:
                by_size.setdefault(len(self._groups[gid]), []).append(gid)
        for todo in by_size.values():
            w = np.linalg.inv(np.array([self._group_cov[gid] for gid in todo]))
            w = 0.5 * (w + w.transpose(0, 2, 1))
            self._group_w.update(zip(todo, w, strict=True))

    def _correlated_component(self, k: int) -> bool:
        if not self._edge_group:
            return False
        count: dict[int, int] = {}
        for i in self._component_edges(k):
            gid = self._edge_group.get(i)
            if gid is not None:
                count[gid] = count.get(gid, 0) + 1
                if count[gid] > 1:
                    return True
        return False

    def path_jacobian(self, path: list[str]) -> tuple[np.ndarray, list[tuple[int, np.ndarray]]]:
        """``(M[path[-1] <- path[0]], [(edge id, J)])``: the product along ``path`` (parallel
        edges between two consecutive frames fused by their information, as
        ``transition(a, b, path=...)`` does) and, for every edge used, the 3x3 Jacobian of the
        product's error (``path[0]`` axes) with respect to that edge's error (its src axes).
        With :meth:`joint_cov` this gives the covariance of several path products together."""
        for f in path:
            self._need(f)
        m_tot = _I3
        jac: dict[int, np.ndarray] = {}
        for u, v in zip(path[:-1], path[1:], strict=True):
            ids = self._adj[u].get(v)
            if not ids:
                raise FrameGraphError(f"path step {u!r} -> {v!r}: no edge between these frames")
            es = [self._edges[i] for i in ids]
            m, _, _ = self._step(u, v)
            steps = [(e, e.step(u)) for e in es]
            exact = [e for e in es if e.cov_src is None]
            if not exact:
                covs = [c for _, (_, c) in steps]
                if len(es) == 1:
                    wts = [_I3]
                else:
                    ws = [np.linalg.inv(c) for c in covs]
                    wsum_inv = np.linalg.inv(sum(ws))
                    wts = [wsum_inv @ w for w in ws]
                for (e, _), wt in zip(steps, wts, strict=True):
                    # the step's error (u axes) in the edge's error (src axes): +I forward,
                    # -M backward
                    k_e = _I3 if e.src == u else -e.matrix
                    blk = m_tot.T @ wt @ k_e
                    jac[e.id] = jac[e.id] + blk if e.id in jac else blk
            m_tot = m @ m_tot
        return m_tot, list(jac.items())

    def fused_sensitivity(self, pairs, step: float = 1e-6
                          ) -> dict[tuple[str, str], dict[int, np.ndarray]]:
        """How the fused ``M[b <- a]`` of every ``(a, b)`` in ``pairs`` moves with each uncertain
        edge's measurement: ``{(a, b): {edge id: K}}`` with ``K`` (3x3) the Jacobian of the
        fused estimate's rotation (``a`` axes) with respect to a small rotation of the edge's
        matrix in its src axes (``M_e exp([e]x)``), by central differences of the fusion.
        ``K Sigma K^T`` summed over the edges and groups is the fused covariance; with it the
        covariance of a difference of two fused estimates that share edges can be formed.
        Costs six fusions per uncertain edge."""
        pairs = [tuple(p) for p in pairs]
        base = {p: self.transition(p[0], p[1], solver="gauss-newton").matrix for p in pairs}
        out: dict[tuple[str, str], dict[int, np.ndarray]] = {p: {} for p in pairs}
        for e in list(self._edges.values()):
            if e.cov_src is None:
                continue
            if not any(self.connected(e.src, p[0]) for p in pairs):
                continue
            m0 = e.matrix
            cols = {p: np.zeros((3, 3)) for p in pairs}
            try:
                for k in range(3):
                    for sgn in (1.0, -1.0):
                        v = np.zeros(3)
                        v[k] = sgn * step
                        e.matrix = m0 @ _rotation().from_rotvec(v).as_matrix()
                        self._changed()
                        for p in pairs:
                            m = self.transition(p[0], p[1], solver="gauss-newton").matrix
                            cols[p][:, k] += sgn * _log(base[p].T @ m) / (2.0 * step)
            finally:
                e.matrix = m0
                self._changed()
            for p in pairs:
                out[p][e.id] = cols[p]
        return out

    def remove_edge(self, edge_id: int) -> Edge:
        """Remove an edge (frames stay) and return it. An edge of a correlated group leaves
        it (its rows and columns of the joint covariance go)."""
        e = self.edge(edge_id)
        gid = self._edge_group.pop(edge_id, None)
        if gid is not None:
            self._group_w.pop(gid, None)
            members = self._groups[gid]
            j = members.index(edge_id)
            keep = [k for k in range(len(members)) if k != j]
            idx = np.concatenate([3 * k + np.arange(3) for k in keep]) if keep else []
            members.pop(j)
            if len(members) > 1:
                c = np.array(self._group_cov[gid][np.ix_(idx, idx)])
                c.setflags(write=False)
                self._group_cov[gid] = c
            else:
                for i in members:
                    self._edge_group.pop(i, None)
                del self._groups[gid], self._group_cov[gid], self._group_prov[gid]
        del self._edges[edge_id]
        for a, b in ((e.src, e.dst), (e.dst, e.src)):
            ids = self._adj[a][b]
            ids.remove(edge_id)
            if not ids:
                del self._adj[a][b]
        self._changed()
        return e

    def remove_frame(self, name: str) -> None:
        """Remove a frame and every edge touching it."""
        self._need(name)
        for e in self.edges(name):
            self.remove_edge(e.id)
        del self._frames[name]
        del self._adj[name]
        self._changed()

    # -- components -----------------------------------------------------------------------
    def _components(self) -> dict[str, int]:
        if self._comp is None:
            comp: dict[str, int] = {}
            groups: list[list[str]] = []
            adj = self._adj
            for f in self._frames:
                if f in comp:
                    continue
                k = len(groups)
                comp[f] = k
                group = [f]
                queue = deque([f])
                while queue:
                    u = queue.popleft()
                    for v in adj[u]:
                        if v not in comp:
                            comp[v] = k
                            group.append(v)
                            queue.append(v)
                groups.append(group)
            self._comp = comp
            self._comp_frames = groups
        return self._comp

    def components(self) -> list[list[str]]:
        """Connected components, each a list of frame names (first: the BFS root)."""
        self._components()
        return [list(g) for g in self._comp_frames]

    def component(self, frame: str) -> list[str]:
        self._need(frame)
        return list(self._comp_frames[self._components()[frame]])

    def connected(self, a: str, b: str) -> bool:
        self._need(a)
        self._need(b)
        comp = self._components()
        return comp[a] == comp[b]

    def _component_edges(self, k: int) -> list[int]:
        """Sorted edge ids of component ``k`` (all components listed in one pass, cached)."""
        if self._comp_edges is None:
            comp = self._components()
            lists: list[list[int]] = [[] for _ in self._comp_frames]
            for e in self._edges.values():
                lists[comp[e.src]].append(e.id)
            for ids in lists:
                ids.sort()
            self._comp_edges = lists
        return self._comp_edges[k]

    def _is_tree(self, k: int) -> bool:
        flag = self._comp_tree.get(k)
        if flag is None:
            flag = len(self._component_edges(k)) == len(self._comp_frames[k]) - 1
            self._comp_tree[k] = flag
        return flag

    def _pair_component(self, a: str, b: str) -> int:
        self._need(a)
        self._need(b)
        comp = self._components()
        if comp[a] != comp[b]:
            raise DisconnectedFramesError(f"frames {a!r} and {b!r} are not connected by any "
                                          "chain of transitions")
        return comp[a]

    def _tree(self, k: int) -> _TreeSolution:
        sol = self._tree_cache.get(k)
        if sol is None:
            sol = self._tree_cache[k] = _TreeSolution(self, self._comp_frames[k][0])
        return sol

    def _fused(self, k: int) -> _FusedSolution:
        sol = self._fused_cache.get(k)
        if sol is None:
            from .fusion_small import fused_solution  # small components: a lean dense path

            sol = fused_solution(self, k)
            self._fused_cache[k] = sol
        return sol

    # -- transitions ----------------------------------------------------------------------
    def transition(self, a: str, b: str, path: list[str] | None = None,
                   solver: str = "auto") -> Transition:
        """``M[b <- a]`` with the covariance of its error.

        Without ``path``: the maximum-likelihood estimate from all edges of the component
        (``solver="auto"`` composes along the unique path when the component has no loops,
        ``"gauss-newton"`` always runs the general solver). With ``path`` (frame names from
        ``a`` to ``b``): composition along exactly that path; several parallel edges between
        two consecutive frames are fused into one step first.
        """
        if path is not None:
            return self._path_transition(a, b, list(path))
        comp = self._comp if self._comp is not None else self._components()
        try:
            ka, kb = comp.get(a), comp.get(b)
        except TypeError:  # unhashable: not a frame name
            ka = kb = None
        if ka is None or kb is None or ka != kb:
            self._pair_component(a, b)  # raises the right error
        k = ka
        if a == b:
            return _lookup(a, b, _I3, None, [a], [], "tree")
        if solver == "auto":
            if self._is_tree(k) and not self._correlated_component(k):
                return self._tree(k).transition(a, b)
        elif solver != "gauss-newton":
            raise ValueError(f"solver must be 'auto' or 'gauss-newton', got {solver!r}")
        return self._fused(k).transition(a, b)

    def shortest_path(self, a: str, b: str) -> list[str]:
        """Fewest-edges path from ``a`` to ``b`` (BFS), as frame names."""
        self._pair_component(a, b)
        prev = {a: None}
        queue = deque([a])
        while queue:
            u = queue.popleft()
            if u == b:
                break
            for v in self._adj[u]:
                if v not in prev:
                    prev[v] = u
                    queue.append(v)
        out = [b]
        while prev[out[-1]] is not None:
            out.append(prev[out[-1]])
        return out[::-1]

    def _step(self, u: str, v: str) -> tuple[np.ndarray, np.ndarray, list[str]]:
        """``(M[v <- u], cov in u axes, notes)`` over the edge(s) between u and v."""
        ids = self._adj[u].get(v)
        if not ids:
            raise FrameGraphError(f"path step {u!r} -> {v!r}: no edge between these frames")
        es = [self._edges[i] for i in ids]
        notes = [e.note for e in es if e.note]
        if len(es) == 1:
            m, c = es[0].step(u)
            return m, (_Z3 if c is None else c), notes
        exact = [e for e in es if e.cov_src is None]
        if exact:
            m = exact[0].step(u)[0]
            for e in exact[1:]:
                ang = float(np.linalg.norm(_log(m.T @ e.step(u)[0])))
                if ang > EXACT_LOOP_TOL:
                    notes.append(f"exact parallel edges {u!r} -> {v!r} disagree by "
                                 f"{ang / ARCSEC:.4g} arcsec; using edge #{exact[0].id}")
            return m, _Z3, notes
        # information-weighted mean of the parallel edges (errors in u axes, right perturbation)
        steps = [e.step(u) for e in es]
        ws = [np.linalg.inv(c) for _, c in steps]
        w_sum = sum(ws)
        m = steps[0][0]
        for _ in range(3):
            rhs = sum(w @ _log(m.T @ mi) for w, (mi, _) in zip(ws, steps, strict=True))
            d = np.linalg.solve(w_sum, rhs)
            m = m @ _rotation().from_rotvec(d).as_matrix()
            if np.max(np.abs(d)) < GN_TOL:
                break
        notes.append(f"path step {u!r} -> {v!r}: fused {len(es)} parallel edges")
        c = np.linalg.inv(w_sum)
        return m, 0.5 * (c + c.T), notes

    def _path_transition(self, a: str, b: str, path: list[str]) -> Transition:
        for f in path:
            self._need(f)
        self._need(a)
        self._need(b)
        if not path or path[0] != a or path[-1] != b:
            raise FrameGraphError(f"path must run from {a!r} to {b!r}, got {path!r}")
        if self._edge_group:
            used = [i for u, v in zip(path[:-1], path[1:], strict=True)
                    for i in self._adj[u].get(v, [])]
            if any(i in self._edge_group for i in used):
                return self._path_transition_correlated(a, b, path)
        m_tot = _I3
        c_tot = _Z3
        notes: list[str] = []
        for u, v in zip(path[:-1], path[1:], strict=True):
            m, c, n = self._step(u, v)
            notes.extend(n)
            if c is not _Z3:
                c_tot = c_tot + m_tot.T @ c @ m_tot
            m_tot = m @ m_tot
        return _lookup(a, b, m_tot, c_tot, path, notes, "path")

    def _path_transition_correlated(self, a: str, b: str, path: list[str]) -> Transition:
        """Path lookup when edges of a correlated group are on it: the covariance from the
        Jacobians and the joint covariance of the edges used."""
        notes: list[str] = []
        for u, v in zip(path[:-1], path[1:], strict=True):
            notes.extend(self._step(u, v)[2])
        m, jac = self.path_jacobian(path)
        if jac:
            j = np.hstack([blk for _, blk in jac])
            c = j @ self.joint_cov([i for i, _ in jac]) @ j.T
            c = 0.5 * (c + c.T)
        else:
            c = _Z3
        notes.append("correlations inside groups carried")
        return _lookup(a, b, m, c, path, notes, "path")

    def _compose_steps(self, start: str, steps: list[tuple[Edge, str]]):
        """Compose ``[(edge, from_frame)]`` from ``start``: (M[end <- start], cov in start axes)."""
        m_tot = _I3
        c_tot = np.zeros((3, 3))
        for e, frm in steps:
            m, c = e.step(frm)
            if c is not None:
                c_tot = c_tot + m_tot.T @ c @ m_tot
            m_tot = m @ m_tot
        return m_tot, c_tot

    # -- loops and residuals ----------------------------------------------------------------
    def check_loops(self, alpha: float = 0.01) -> list[LoopCheck]:
        """One entry per independent loop (fundamental cycles of a BFS spanning tree).

        ``closes`` is ``p_value >= alpha`` (for exact loops: misclosure within 1e-9 rad).
        The loops are walked in Python; their products, covariances and tests are computed
        for all loops at once (:func:`_compose_loops`).
        """
        loops: list[tuple[list[str], list[int]]] = []
        step_ids: list[int] = []  # the edges walked, all loops one after the other
        step_fwd: list[bool] = []  # walked from its src
        lens: list[int] = []
        self._components()
        edges_all = self._edges
        for k, frames in enumerate(self._comp_frames):
            if self._is_tree(k):
                continue
            root = frames[0]
            parent: dict[str, tuple[str, Edge] | None] = {root: None}
            depth = {root: 0}
            tree_ids = set()
            queue = deque([root])
            while queue:
                u = queue.popleft()
                for v, ids in self._adj[u].items():
                    if v not in parent:
                        e = edges_all[ids[0]]
                        parent[v] = (u, e)
                        depth[v] = depth[u] + 1
                        tree_ids.add(e.id)
                        queue.append(v)
            for eid in self._component_edges(k):
                if eid in tree_ids:
                    continue
                e = edges_all[eid]
                u, v = e.src, e.dst
                # walk: u --e--> v, then the tree path v -> ... -> u
                up, down = [], []  # (edge, from) steps from v up / from u up (reversed later)
                x, y = v, u
                while depth[x] > depth[y]:
                    pu, pe = parent[x]
                    up.append((pe, x))
                    x = pu
                while depth[y] > depth[x]:
                    pu, pe = parent[y]
                    down.append((pe, pu))
                    y = pu
                while x != y:
                    px, ex = parent[x]
                    up.append((ex, x))
                    x = px
                    py, ey = parent[y]
                    down.append((ey, py))
                    y = py
                steps = [(e, u)] + up + down[::-1]
                fr = [u]
                ids = []
                for se, sf in steps:
                    fwd = sf == se.src
                    fr.append(se.dst if fwd else se.src)
                    ids.append(se.id)
                    step_fwd.append(fwd)
                loops.append((fr, ids))
                step_ids.extend(ids)
                lens.append(len(steps))
        if not loops:
            return []
        # the steps' matrices M[next <- this] and covariances in this frame's axes, at once
        used = sorted(set(step_ids))
        row = {eid: j for j, eid in enumerate(used)}
        m_e = np.array([edges_all[i].matrix for i in used])
        c_e = np.array([_Z3 if edges_all[i].cov_src is None else edges_all[i].cov_src
                        for i in used])
        sel = np.array([row[i] for i in step_ids])
        fwd = np.array(step_fwd)
        mats = m_e[sel]
        covs = c_e[sel]
        back = ~fwd
        mb = mats[back]
        covs[back] = mb @ covs[back] @ mb.transpose(0, 2, 1)
        mats[back] = mb.transpose(0, 2, 1)
        m_loop, c_loop = _compose_loops(mats, covs, np.array(lens))
        if self._edge_group:  # links of one group: their cross-covariances too
            self._grouped_loop_covs(loops, step_fwd, lens, c_loop)
        mis = _log_batch(m_loop)
        exact = ~np.any(c_loop.reshape(-1, 9), axis=1)
        sym = 0.5 * (c_loop + c_loop.transpose(0, 2, 1))
        chi2 = np.zeros(len(loops))
        if not exact.all():
            unc = ~exact
            chi2[unc] = np.einsum("ei,ei->e", mis[unc],
                                  np.linalg.solve(sym[unc], mis[unc][:, :, None])[:, :, 0])
        from scipy.special import chdtrc

        pv = chdtrc(3, chi2)
        mis_as = mis / ARCSEC
        out: list[LoopCheck] = []
        for j, (fr, ids) in enumerate(loops):
            if exact[j]:
                ang = float(np.linalg.norm(mis[j]))
                ok = ang <= EXACT_LOOP_TOL
                out.append(LoopCheck(fr, ids, mis_as[j], c_loop[j], 0.0 if ok else math.inf,
                                     0, 1.0 if ok else 0.0, ok))
            else:
                p = float(pv[j])
                out.append(LoopCheck(fr, ids, mis_as[j], sym[j], float(chi2[j]), 3, p,
                                     p >= alpha))
        return out

    def _grouped_loop_covs(self, loops, step_fwd, lens, c_loop) -> None:
        """``c_loop[j]`` of every loop that walks two links of one correlated group replaced
        by ``J C J^T``, ``C`` the joint covariance of its links (:meth:`joint_cov`): the
        misclosure (start axes) is ``sum_k J_k d_k`` with ``J_k = P_k^T`` (forward) or
        ``-P_k^T M_k`` (backward), ``P_k`` the product of the steps before ``k``."""
        start = 0
        for j, ((_, ids), n) in enumerate(zip(loops, lens, strict=True)):
            fwd = step_fwd[start:start + n]
            start += n
            gids = [g for g in map(self._edge_group.get, ids) if g is not None]
            if len(gids) == len(set(gids)):
                continue
            m_tot = _I3
            jac = np.zeros((3, 3 * n))
            for k, (i, f) in enumerate(zip(ids, fwd, strict=True)):
                m = self._edges[i].matrix
                jac[:, 3 * k:3 * k + 3] = m_tot.T if f else -m_tot.T @ m
                m_tot = (m if f else m.T) @ m_tot
            c = jac @ self.joint_cov(ids) @ jac.T
            c_loop[j] = 0.5 * (c + c.T)

    def edge_residuals(self, frame: str | None = None) -> list[EdgeResidual]:
        """Normalised residual of every uncertain edge after fusion (of ``frame``'s component,
        or of all components), in edge order."""
        self._components()
        if frame is not None:
            self._need(frame)
            ks = [self._comp[frame]]
        else:
            ks = range(len(self._comp_frames))
        out = []
        for k in ks:
            if self._is_tree(k) and not self._correlated_component(k):
                # no loop: the fused attitudes reproduce every edge, the residuals and their
                # covariances are zero (no edge is checked) - no solve needed
                for eid in self._component_edges(k):
                    e = self._edges[eid]
                    if e.cov_src is not None:
                        out.append(EdgeResidual(e.id, e.src, e.dst, np.zeros(3),
                                                np.full(3, np.nan), 0.0, 0, math.nan, 0.0,
                                                np.zeros(3)))
                continue
            sol = self._fused(k)
            unc = sol.unc_edges
            if not unc:
                continue
            r, fitted, cov = sol.edge_fit()
            c_r = cov - fitted
            c_r = 0.5 * (c_r + c_r.transpose(0, 2, 1))
            li = _inv_chol3(cov)
            cw = li @ c_r @ li.transpose(0, 2, 1)
            cw = 0.5 * (cw + cw.transpose(0, 2, 1))
            w, q = np.linalg.eigh(cw)
            rw = np.einsum("eji,ej->ei", q, np.einsum("eij,ej->ei", li, r))
            keep = w > 1e-8
            with np.errstate(invalid="ignore", divide="ignore"):
                vals = np.where(keep, rw**2 / np.where(keep, w, 1.0), 0.0).sum(axis=1)
                d = np.einsum("eii->ei", c_r)
                nrm = np.where(d > 1e-8 * np.einsum("eii->ei", cov), r / np.sqrt(np.abs(d)),
                               np.nan)
            dofs = keep.sum(axis=1)
            red = np.clip(w, 0.0, None)
            r_as = r / ARCSEC
            # p-values in one call (what _chi2_sf gives edge by edge: nan without redundancy)
            from scipy.special import chdtrc

            with np.errstate(invalid="ignore"):
                pv = np.where(dofs > 0, chdtrc(np.maximum(dofs, 1), vals), np.nan)
            out.extend(EdgeResidual(e.id, e.src, e.dst, ra, nr, v, d, pvl, sq, rd)
                       for e, ra, nr, v, d, pvl, sq, rd in zip(
                           unc, r_as, nrm, vals.tolist(), dofs.tolist(), pv.tolist(),
                           np.sqrt(vals).tolist(), red, strict=True))
        out.sort(key=lambda x: x.edge)
        return out

    def fusion_stats(self, frame: str) -> FusionStats:
        """Chi-square and convergence of the fusion of ``frame``'s component."""
        self._need(frame)
        k = self._components()[frame]
        sol = self._fused(k)
        return FusionStats(list(sol.frames), sol.n_edges, sol.n_exact, sol.chi2, sol.dof,
                           _chi2_sf(sol.chi2, sol.dof), sol.iterations, sol.converged,
                           list(sol.notes))

    # -- snapshot -------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """Plain JSON-safe snapshot of frames, edges (matrix, covariance in src axes) and notes."""
        return {
            "format": SNAPSHOT_FORMAT,
            "version": 1,
            "frames": [{"name": f, "meta": _jsonable(meta)} for f, meta in self._frames.items()],
            "edges": [{
                "id": e.id, "src": e.src, "dst": e.dst,
                "matrix": e.matrix.tolist(),
                "cov_src": None if e.cov_src is None else e.cov_src.tolist(),
                "provenance": _jsonable(e.provenance),
                "note": e.note,
            } for e in self._edges.values()],
            "groups": [{"edges": list(ids), "cov_rad2": self._group_cov[gid].tolist()}
                       for gid, ids in self._groups.items()],
            "notes": list(self.notes),
        }

    @classmethod
    def from_dict(cls, data: dict) -> FrameGraph:
        """Rebuild a graph from :meth:`to_dict` output (matrices and covariances re-validated)."""
        if not isinstance(data, dict) or data.get("format") != SNAPSHOT_FORMAT:
            raise FrameGraphError(f"not a {SNAPSHOT_FORMAT} snapshot")
        if data.get("version") != 1:
            raise FrameGraphError(f"unsupported {SNAPSHOT_FORMAT} version {data.get('version')!r}")
        g = cls()
        for fr in data.get("frames", []):
            g.add_frame(fr["name"], **(fr.get("meta") or {}))
        for ed in data.get("edges", []):
            g._next_id = int(ed["id"])
            e = g.add_transition(ed["src"], ed["dst"], ed["matrix"], cov=ed.get("cov_src"),
                                 provenance=ed.get("provenance"))
            if ed.get("note") and not e.note:
                e.note = ed["note"]
        g._next_id = max([e.id for e in g._edges.values()], default=-1) + 1
        for gr in data.get("groups") or []:
            ids = [int(i) for i in gr["edges"]]
            c = np.array(gr["cov_rad2"], dtype=float)
            if c.shape != (3 * len(ids), 3 * len(ids)) or any(i not in g._edges for i in ids):
                raise FrameGraphError("snapshot group does not match its edges")
            g._register_group(ids, c)
        g.notes = list(data.get("notes", []))
        return g
