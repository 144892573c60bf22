"""Lean dense fusion of small frame-graph components (issue 17: the 4-frame loop ahead of GTSAM).

The same maximum-likelihood estimate and covariance as the general solver
(:class:`staralign.core.frames._FusedSolution`: Gauss-Newton on SO(3) with right perturbations,
exact ``Jr^-1`` Jacobians, the residual ``r = Log(M_meas^T A_dst^T A_src)`` in src axes,
started from a spanning-tree composition, the first frame's attitude held fixed; exact edges
as rigid clusters), for a component of at most :data:`SMALL_MAX_FRAMES` frames whose edges are
independent (no two links of one correlated group) and not all exact: other components take
the general path. At these sizes every numpy call costs about as much as its arithmetic, so
the work is arranged in few calls:

* the normal equations need only ``H_ss = Jr^-T W Jr`` per edge: the other blocks are
  ``H_sd = -H_ss P^T`` and ``H_dd = P H_ss P^T`` (``P`` the predicted ``M[dst <- src]``),
  the gradient ``g_d = -P g_s``; all of them go into ``[H | g]`` in one ``bincount`` whose
  scatter indices come from one integer product per component;
* the log, ``Jr^-1`` and the update ``exp`` use their power series below 0.01 rad (exact to
  double precision there), with the general batched functions of :mod:`core.frames` beyond;
* Gauss-Newton stops on the same rule as the general path (the last update, or the error
  predicted from the last two, below ``GN_TOL``): from the same spanning tree it takes the
  same steps (estimate and covariance equal to round-off); from another one (the general path
  picks its tree its own way) both stop one tiny step from the optimum, the estimates equal
  to ~1e-12 rad and the covariances, from the factor at that last linearisation point, to
  ~1e-9 relative;
* a look-up's covariance ``u^T H^-1 u`` is ``y^T y`` with ``y = L^-1 u`` (one triangular
  solve with the Cholesky factor, no inverse); ``Sigma = H^-1`` is formed only for the edge
  residuals, the chi-square and the attitude map only when asked.

Up to :data:`TINY_MAX_FRAMES` frames and :data:`TINY_MAX_EDGES` edges (the 4-frame loop, the
commonest case) even those few numpy calls cost more than the arithmetic in Python floats:
:class:`TinyFusion` runs the same Gauss-Newton on flat 9-tuples, only the factor and solve of
the normal equations in LAPACK (``posv``, as above).
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.linalg.lapack import dposv as _posv
from scipy.linalg.lapack import dpotrs as _potrs
from scipy.linalg.lapack import dtrtrs as _trtrs

from . import frames as F

__all__ = ["SMALL_MAX_FRAMES", "TINY_MAX_EDGES", "TINY_MAX_FRAMES", "SmallFusion", "TinyFusion",
           "fused_solution"]

#: components of at most this many frames (and of at most ``frames.DENSE_MAX_CLUSTERS``)
#: take this path when all their edges are uncertain and independent
SMALL_MAX_FRAMES = 100

_I3 = np.eye(3)
_HALF_I3 = 0.5 * _I3
#: ``E.reshape(-1, 9) @ _VEE_TR`` = ``[vee((E - E^T) / 2), trace(E)]`` per matrix
_VEE_TR = np.zeros((9, 4))
_VEE_TR[[7, 2, 3], [0, 1, 2]] = 0.5
_VEE_TR[[5, 6, 1], [0, 1, 2]] = -0.5
_VEE_TR[[0, 4, 8], 3] = 1.0
#: below this angle (rad) the series are exact to double precision; a rotation matrix whose
#: trace exceeds _TR_SMALL has an angle below it (tr = 1 + 2 cos(theta))
_SMALL = 1e-2
_TR_SMALL = 1.0 + 2.0 * math.cos(_SMALL)
#: an update below this (rad) is ``I - K`` to round-off (theta^2 / 2 < 1e-16)
_TINY = 1e-8
_SQRT3 = math.sqrt(3.0)
#: the series in ``s2 = |v|^2`` (``|v| = sin(theta)``, below _SMALL): ``(s2 ** _POW2) @ _LOG_JR``
#: is ``[asin(s) / s, (1/theta^2 - (1 + cos)/(2 theta sin))]``, the factor of ``Log`` and the
#: coefficient of ``[r]x^2`` in ``Jr^-1`` (which wants theta^2 = s2 (1 + s2/3 + ...): the
#: difference, s2^2 / 2160, is below round-off next to 1/12 times theta^2 < 1e-4)
_POW2 = np.array([0.0, 1.0, 2.0])
_LOG_JR = np.array([[1.0, 1.0 / 12.0], [1.0 / 6.0, 1.0 / 720.0], [0.075, 0.0]])
#: ``(theta^2 ** _POW2) @ _HALF_ANGLE`` = ``[cos(theta/2), -sin(theta/2)/theta]`` (series)
_HALF_ANGLE = np.array([[1.0, -0.5], [-1.0 / 8.0, 1.0 / 48.0], [1.0 / 384.0, -1.0 / 3840.0]])
#: the rotation matrix (flat) of a unit quaternion ``q = (w, x, y, z)`` is
#: ``outer(q, q).ravel() @ _QUAT_R``
_QUAT_R = np.zeros((16, 9))
for _ij, _terms in enumerate((
        ((0, 0, 1), (1, 1, 1), (2, 2, -1), (3, 3, -1)),
        ((1, 2, 2), (0, 3, -2)), ((1, 3, 2), (0, 2, 2)),
        ((1, 2, 2), (0, 3, 2)),
        ((0, 0, 1), (1, 1, -1), (2, 2, 1), (3, 3, -1)),
        ((2, 3, 2), (0, 1, -2)), ((1, 3, 2), (0, 2, -2)), ((2, 3, 2), (0, 1, 2)),
        ((0, 0, 1), (1, 1, -1), (2, 2, -1), (3, 3, 1)))):
    for _a, _b, _c in _terms:
        _QUAT_R[4 * _a + _b, _ij] += _c
#: and ``I - K + K^2 / 2`` to round-off below this (theta^3 / 6 < 2e-16)
_TINY2 = 1e-5


def fused_solution(graph, k: int):
    """The fused solution of component ``k`` of ``graph``: :class:`TinyFusion` or
    :class:`SmallFusion` when they apply, else the general
    :class:`~staralign.core.frames._FusedSolution`."""
    frames = graph._comp_frames[k]
    ids = graph._component_edges(k)
    if (1 < len(frames) <= min(SMALL_MAX_FRAMES, F.DENSE_MAX_CLUSTERS) and ids
            and not graph._correlated_component(k)):
        all_edges = graph._edges
        edges = [all_edges[i] for i in ids]
        n_unc = sum(e.cov_src is not None for e in edges)
        if n_unc == len(edges):
            if len(frames) <= TINY_MAX_FRAMES and len(edges) <= TINY_MAX_EDGES:
                sol = TinyFusion.solve(frames, edges)
                if sol is not None:
                    return sol
            return SmallFusion(frames, edges)
        if n_unc:
            return SmallFusion(frames, edges, graph)
    return F._FusedSolution(graph, frames, ids)


@lru_cache(maxsize=64)
def _scatter_coef(nv: int) -> np.ndarray:
    """(6, 33) integers: ``[s, d, 1, l s, l d, l] @ coef`` with ``s = 3 (c_src - 1)``,
    ``d = 3 (c_dst - 1)``, ``l = (c_src < c_dst)`` gives the flat positions in
    ``[H (nv x nv, row-major) | g (nv)]`` of one edge's ``(3, 11)`` block of weights
    ``[H_ss | H_sd | g_s | H_dd | g_d]`` (``[H_dd | g_d] = -P [H_sd | g_s]``, one product).
    Only the upper triangle of ``H`` is filled right (what the Cholesky factor reads):
    ``H_sd`` goes to rows ``s``, columns ``d`` when ``c_src < c_dst``, else transposed to rows
    ``d``, columns ``s``. Cluster 0, the anchor, has no unknowns: the caller sends its entries
    elsewhere."""
    i = np.arange(3)[:, None]
    j = np.arange(3)[None, :]
    coef = np.zeros((6, 3, 11), dtype=np.int64)
    coef[0, :, 0:3], coef[2, :, 0:3] = nv + 1, i * nv + j  # H_ss: s (nv + 1) + i nv + j
    coef[0, :, 3:6], coef[1, :, 3:6], coef[2, :, 3:6] = 1, nv, j * nv + i  # H_sd^T at (d, s)
    coef[3, :, 3:6], coef[4, :, 3:6], coef[5, :, 3:6] = nv - 1, 1 - nv, (i - j) * (nv - 1)
    coef[0, :, 6], coef[2, :, 6] = 1, nv * nv + i[:, 0]  # g_s
    coef[1, :, 7:10], coef[2, :, 7:10] = nv + 1, i * nv + j  # H_dd
    coef[1, :, 10], coef[2, :, 10] = 1, nv * nv + i[:, 0]  # g_d
    coef = coef.reshape(6, 33)
    coef.setflags(write=False)
    return coef


#: the weights of an edge's (3, 11) block that involve its src / dst cluster
_SRC_COLS = np.flatnonzero(np.broadcast_to(np.isin(np.arange(11), [0, 1, 2, 3, 4, 5, 6]),
                                           (3, 11)))
_DST_COLS = np.flatnonzero(np.broadcast_to(np.isin(np.arange(11), [3, 4, 5, 7, 8, 9, 10]),
                                           (3, 11)))


class SmallFusion:
    """Maximum-likelihood attitudes of one small component with independent edges (the
    interface of :class:`~staralign.core.frames._FusedSolution` that the graph uses).

    Without ``graph`` every edge is uncertain and every frame has its own attitude. With it,
    frames joined by exact edges form rigid clusters (``_FusedSolution._clusters``: offsets
    ``O_f = M[cluster root <- f]``, the same clusters and notes); an uncertain edge is then the
    measurement ``O_dst M O_src^T`` of its clusters' roots with covariance ``O_src C O_src^T``
    (``Log(M^T O_d^T X_d^T X_s O_s) = O_s^T Log((O_d M O_s^T)^T X_d^T X_s)``), and the
    problem is the uncertain-only one on the clusters."""

    dense = True
    correlated = False

    def __init__(self, frames: list[str], edges: list, graph=None):
        self.frames = frames
        self.n_edges = len(edges)
        self.exact_misclosures: list[tuple[int, float]] = []
        self.notes: list[str] = [e.note for e in edges if e.note]
        if graph is None:
            unc = edges
            nc = len(frames)
            cl_of = {f: i for i, f in enumerate(frames)}
            off = None
        else:
            cl_of, off, nc = F._FusedSolution._clusters(self, graph, frames, edges)
            unc = [e for e in edges if e.cov_src is not None]
        self.unc_edges = unc
        self.n_exact = len(edges) - len(unc)
        self.n_clusters = nc
        self.cl_of = cl_of
        self.off = off
        ne = len(unc)
        cs = [cl_of[e.src] for e in unc]
        cd = [cl_of[e.dst] for e in unc]
        m = np.array([e.matrix for e in unc])
        c = np.array([e.cov_src for e in unc])
        if off is not None:
            os_ = np.array([off[e.src] for e in unc])
            m = np.array([off[e.dst] for e in unc]) @ m @ os_.transpose(0, 2, 1)
            c = os_ @ c @ os_.transpose(0, 2, 1)
        x = _initial(nc, cs, cd, m)
        mt = m.transpose(0, 2, 1)
        w = np.linalg.inv(c)
        self.nv = nv = 3 * nc - 3
        self.dof = 3 * ne - nv
        csd = np.array(cs + cd)
        # scatter positions of every edge's weights into [H | g | a bin for the anchor's]
        idx = np.array([(3 * a - 3, 3 * b - 3, 1, 3 * a - 3, 3 * b - 3, 1) if a < b
                        else (3 * a - 3, 3 * b - 3, 1, 0, 0, 0)
                        for a, b in zip(cs, cd, strict=True)]) @ _scatter_coef(nv)
        nflat = nv * nv + nv + 1
        for k in range(ne):
            if cs[k] == cd[k]:  # within a rigid cluster: no Jacobian, nothing to add
                idx[k] = nflat - 1
            elif not cs[k]:
                idx[k, _SRC_COLS] = nflat - 1
            elif not cd[k]:
                idx[k, _DST_COLS] = nflat - 1
        idx = idx.ravel()
        wts = np.empty((ne, 3, 11))
        hss, hsd, gs = wts[:, :, 0:3], wts[:, :, 3:6], wts[:, :, 6:7]
        self.iterations = 0
        self.converged = True
        prev = math.inf
        cho = None
        if not nv:  # one rigid cluster: nothing to solve, the residuals as they are
            r = F._log_batch(mt)
        else:
            for it in range(F.GN_MAX_ITER):
                xx = x[csd]
                p = xx[ne:].transpose(0, 2, 1) @ xx[:ne]  # predicted M[dst <- src]
                e = mt @ p
                lv = e.reshape(ne, 9) @ _VEE_TR
                v = lv[:, :3]
                tr_min = float(np.minimum.reduce(lv[:, 3]))
                npt = -p.transpose(0, 2, 1)
                if tr_min > _TR_SMALL:
                    s2 = np.add.reduce(v * v, axis=1)
                    fc = (s2[:, None] ** _POW2) @ _LOG_JR
                    r = v * fc[:, :1]
                    kr = (r @ F._SKEW_GEN).reshape(ne, 3, 3)
                    jri = _I3 + kr @ (_HALF_I3 + fc[:, 1, None, None] * kr)
                else:
                    r = F._log_batch(e)
                    jri = F._jr_inv(r)
                q = jri.transpose(0, 2, 1) @ w
                np.matmul(q, jri, out=hss)
                np.matmul(q, r[:, :, None], out=gs)
                np.matmul(hss, npt, out=hsd)
                np.matmul(npt.transpose(0, 2, 1), wts[:, :, 3:7], out=wts[:, :, 7:11])  # H_dd, g_d
                out = np.bincount(idx, weights=wts.ravel(), minlength=nflat)
                # the upper triangle of H, C-ordered, is the lower one of its Fortran-ordered
                # transpose: factored in place, the step solved in the same LAPACK call (posv)
                cho, step, info = _posv(out[:nv * nv].reshape(nv, nv).T,
                                        out[nv * nv:nv * nv + nv, None], lower=True,
                                        overwrite_a=True, overwrite_b=True)
                if info != 0:
                    raise F.FrameGraphError("singular normal equations in the fusion of the "
                                            f"component of {frames[0]!r}")
                step = step[:, 0]
                self.iterations = it + 1
                size = float(np.maximum.reduce(np.abs(step)))
                bound = size * _SQRT3  # of every frame's update angle
                d = step.reshape(nc - 1, 3)
                if bound < _TINY:  # x exp(-[d]x) = x (I - K) to round-off
                    x[1:] -= x[1:] @ (d @ F._SKEW_GEN).reshape(nc - 1, 3, 3)
                elif bound < _TINY2:  # to second order
                    k = (d @ F._SKEW_GEN).reshape(nc - 1, 3, 3)
                    x[1:] = x[1:] @ (_I3 - k @ (_I3 - 0.5 * k))
                elif bound < _SMALL:  # from the quaternion (cos(th/2), -sin(th/2) d/th), series
                    cs = (np.add.reduce(d * d, axis=1)[:, None] ** _POW2) @ _HALF_ANGLE
                    q = np.concatenate((cs[:, :1], d * cs[:, 1:]), axis=1)
                    x[1:] = x[1:] @ ((q[:, :, None] * q[:, None, :]).reshape(nc - 1, 16)
                                     @ _QUAT_R).reshape(nc - 1, 3, 3)
                else:
                    x[1:] = x[1:] @ F._exp_batch(-d)
                if (size < F.GN_TOL or (it and size * size / prev < F.GN_TOL)):
                    break
                prev = size
            else:
                self.converged = False
                self.notes.append(f"Gauss-Newton did not converge in {F.GN_MAX_ITER} iterations "
                                  f"(component of {frames[0]!r})")
        self.x = x
        self._r = r
        self._w = w
        self._cho = cho
        self._sigma = None
        self._att = None
        self._chi2 = None

    # -- results ------------------------------------------------------------------------
    @property
    def chi2(self) -> float:
        """Chi-square at the last linearisation point (the final update is tiny)."""
        if self._chi2 is None:
            r = self._r
            self._chi2 = float(np.einsum("ei,eij,ej->", r, self._w, r))
        return self._chi2

    @property
    def att(self) -> dict[str, np.ndarray]:
        """Frame -> attitude ``A_f = M[W <- f]`` (W = the first frame)."""
        if self._att is None:
            if self.off is None:
                self._att = dict(zip(self.frames, self.x, strict=True))
            else:
                x, cl_of, off = self.x, self.cl_of, self.off
                self._att = {f: x[cl_of[f]] @ off[f] for f in self.frames}
        return self._att

    def _sigma_full(self) -> np.ndarray:
        """``Sigma = H^-1`` (``nv`` square, the anchor's unknowns left out)."""
        if self._sigma is None:
            self._sigma = _potrs(self._cho, _eye(self.nv), lower=True)[0]
        return self._sigma

    def relative_cov(self, a: str, b: str, p: np.ndarray) -> np.ndarray:
        """Covariance (``a`` axes) of the error of ``M[b <- a] = p``: ``delta_a - p^T delta_b``
        (not symmetrised: :meth:`Transition.computed` and the callers do it). In a cluster
        ``delta_f = O_f^T delta_c``: ``O_a^T`` times that of the clusters' roots."""
        ca, cb = self.cl_of[a], self.cl_of[b]
        if self.off is None:
            return self._cluster_cov(ca, cb, p)
        if ca == cb:
            return np.zeros((3, 3))
        oa = self.off[a]
        return oa.T @ self._cluster_cov(ca, cb, self.off[b] @ p @ oa.T) @ oa

    def _cluster_cov(self, ca: int, cb: int, p: np.ndarray) -> np.ndarray:
        """:meth:`relative_cov` of two clusters' roots, ``p = X_cb^T X_ca``."""
        ia, ib = 3 * ca - 3, 3 * cb - 3  # cluster 0, the anchor, has no unknowns
        if self._sigma is not None:
            sig = self._sigma
            if not ca:
                return p.T @ sig[ib:ib + 3, ib:ib + 3] @ p
            if not cb:
                return sig[ia:ia + 3, ia:ia + 3].copy()
            x = sig[ia:ia + 3, ib:ib + 3] @ p
            return sig[ia:ia + 3, ia:ia + 3] + p.T @ sig[ib:ib + 3, ib:ib + 3] @ p - x - x.T
        u = np.zeros((self.nv, 3))
        if ca:
            u[ia:ia + 3] = _I3
        if cb:
            u[ib:ib + 3] -= p
        y = _trtrs(self._cho, u, lower=True)[0]  # u^T H^-1 u = y^T y, y = L^-1 u
        return y.T @ y

    def transition(self, a: str, b: str):
        if self.off is None:
            x = self.x
            aa = x[self.cl_of[a]]
            p = x[self.cl_of[b]].T @ aa
        else:
            att = self.att
            p = att[b].T @ att[a]
        return F._lookup(a, b, p, self.relative_cov(a, b, p), None, list(self.notes), "fused")

    def edge_fit(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(r, C_fit, C)`` of every edge (``unc_edges`` order): the residual
        ``Log(M^T A_dst^T A_src)`` (src axes, rad), the covariance ``J Sigma J^T`` of the fused
        prediction of the edge and the edge's own covariance (src axes), batched."""
        edges = self.unc_edges
        ne = len(edges)
        cl_of = self.cl_of
        cla = np.array([cl_of[e.src] for e in edges])
        clb = np.array([cl_of[e.dst] for e in edges])
        p = self.x[clb].transpose(0, 2, 1) @ self.x[cla]  # of the clusters' roots
        mt = np.array([e.matrix for e in edges]).transpose(0, 2, 1)
        if self.off is None:
            r = F._log_batch(mt @ p)
        else:
            os_ = np.array([self.off[e.src] for e in edges])
            od = np.array([self.off[e.dst] for e in edges])
            r = F._log_batch(mt @ od.transpose(0, 2, 1) @ p @ os_)
        jri = F._jr_inv(r)
        sig = np.zeros((self.nv + 3, self.nv + 3))  # with the anchor's zero rows and columns
        if self.nv:
            sig[3:, 3:] = self._sigma_full()
        ca = (3 * cla[:, None] + np.arange(3))[:, :, None]
        cb = (3 * clb[:, None] + np.arange(3))[:, :, None]
        ta, tb = ca.transpose(0, 2, 1), cb.transpose(0, 2, 1)
        sab = sig[ca, tb] @ p
        c = sig[ca, ta] + p.transpose(0, 2, 1) @ sig[cb, tb] @ p - sab - sab.transpose(0, 2, 1)
        c = 0.5 * (c + c.transpose(0, 2, 1))
        if self.off is not None:
            c = os_.transpose(0, 2, 1) @ c @ os_
            c[cla == clb] = 0.0
        cov = np.array([e.cov_src for e in edges]).reshape(ne, 3, 3)
        return r, jri @ c @ jri.transpose(0, 2, 1), cov


# --------------------------------------------------------------------------- Python floats

#: components of at most this many frames and edges (every edge uncertain, no two in one
#: correlated group) take :class:`TinyFusion`: there the per-edge arithmetic in Python floats
#: costs less than the fixed cost of :class:`SmallFusion`'s numpy calls on stacks of 3x3 arrays
#: (measured: 3.7x faster at 2 frames, 1.8x at a 4-frame loop with 6 edges, 1.1x at 8 frames
#: and 12 edges, 0.95x at 10 frames and 10 edges)
TINY_MAX_FRAMES = 8
TINY_MAX_EDGES = 12


def _tiny_mul(a: tuple, b: tuple) -> tuple:
    """``a @ b`` of two 3x3 matrices, flat row-major 9-tuples."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a1 * b3 + a2 * b6, a0 * b1 + a1 * b4 + a2 * b7, a0 * b2 + a1 * b5 + a2 * b8,
            a3 * b0 + a4 * b3 + a5 * b6, a3 * b1 + a4 * b4 + a5 * b7, a3 * b2 + a4 * b5 + a5 * b8,
            a6 * b0 + a7 * b3 + a8 * b6, a6 * b1 + a7 * b4 + a8 * b7, a6 * b2 + a7 * b5 + a8 * b8)


def _tiny_mul_t(a: tuple, b: tuple) -> tuple:
    """``a @ b^T`` (flat 9-tuples)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a1 * b1 + a2 * b2, a0 * b3 + a1 * b4 + a2 * b5, a0 * b6 + a1 * b7 + a2 * b8,
            a3 * b0 + a4 * b1 + a5 * b2, a3 * b3 + a4 * b4 + a5 * b5, a3 * b6 + a4 * b7 + a5 * b8,
            a6 * b0 + a7 * b1 + a8 * b2, a6 * b3 + a7 * b4 + a8 * b5, a6 * b6 + a7 * b7 + a8 * b8)


def _tiny_tmul(a: tuple, b: tuple) -> tuple:
    """``a^T @ b`` (flat 9-tuples)."""
    a0, a1, a2, a3, a4, a5, a6, a7, a8 = a
    b0, b1, b2, b3, b4, b5, b6, b7, b8 = b
    return (a0 * b0 + a3 * b3 + a6 * b6, a0 * b1 + a3 * b4 + a6 * b7, a0 * b2 + a3 * b5 + a6 * b8,
            a1 * b0 + a4 * b3 + a7 * b6, a1 * b1 + a4 * b4 + a7 * b7, a1 * b2 + a4 * b5 + a7 * b8,
            a2 * b0 + a5 * b3 + a8 * b6, a2 * b1 + a5 * b4 + a8 * b7, a2 * b2 + a5 * b5 + a8 * b8)


def _tiny_inv_sym(c: list) -> tuple:
    """Upper triangle ``(w00, w01, w02, w11, w12, w22)`` of the inverse of a symmetric
    positive-definite 3x3 matrix (nested lists), by its adjugate."""
    (c00, c01, c02), (_, c11, c12), (_, _, c22) = c
    a00 = c11 * c22 - c12 * c12
    a01 = c02 * c12 - c01 * c22
    a02 = c01 * c12 - c02 * c11
    f = 1.0 / (c00 * a00 + c01 * a01 + c02 * a02)
    return (a00 * f, a01 * f, a02 * f, (c00 * c22 - c02 * c02) * f, (c01 * c02 - c00 * c12) * f,
            (c00 * c11 - c01 * c01) * f)


def _tiny_exp_neg(u0: float, u1: float, u2: float) -> tuple:
    """``exp(-[u]x)`` (Rodrigues; below :data:`_SMALL` rad its series to theta^4, exact to
    double precision there), a flat 9-tuple."""
    u0, u1, u2 = -u0, -u1, -u2
    th2 = u0 * u0 + u1 * u1 + u2 * u2
    if th2 < _SMALL * _SMALL:
        a = 1.0 - th2 / 6.0 + th2 * th2 / 120.0
        b = 0.5 - th2 / 24.0 + th2 * th2 / 720.0
    else:
        th = math.sqrt(th2)
        a = math.sin(th) / th
        b = (1.0 - math.cos(th)) / th2
    bt = b * th2
    y01, y02, y12 = b * u0 * u1, b * u0 * u2, b * u1 * u2
    z0, z1, z2 = a * u0, a * u1, a * u2
    return (1.0 + b * u0 * u0 - bt, y01 - z2, y02 + z1,
            y01 + z2, 1.0 + b * u1 * u1 - bt, y12 - z0,
            y02 - z1, y12 + z0, 1.0 + b * u2 * u2 - bt)


_TINY_I3 = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


class TinyFusion(SmallFusion):
    """:class:`SmallFusion` (every edge uncertain and independent) with its Gauss-Newton in
    Python floats: the same spanning tree, residuals, series, normal equations (the upper
    triangle, factored and solved by LAPACK's ``posv`` as there), update and stopping rule,
    so the same estimate and covariance to round-off. Build it with :meth:`solve`, which
    gives ``None`` when a residual leaves the series' range (misclosures beyond
    :data:`_SMALL` rad: :class:`SmallFusion` then, with the general log and ``Jr^-1``). The
    numpy arrays the results need (``x``, the residuals, the weights) are made at first use.
    """

    @classmethod
    def solve(cls, frames: list[str], edges: list) -> TinyFusion | None:
        """The fusion of the component of ``frames`` (frame 0 the anchor) whose ``edges`` are
        all uncertain and independent, or ``None`` (a residual beyond the series' range)."""
        nc = len(frames)
        ne = len(edges)
        cl_of = {f: i for i, f in enumerate(frames)}
        cs = [cl_of[e.src] for e in edges]
        cd = [cl_of[e.dst] for e in edges]
        ms = [tuple(e.matrix.ravel().tolist()) for e in edges]
        ws = [_tiny_inv_sym(e.cov_src.tolist()) for e in edges]
        # spanning-tree composition from frame 0, the BFS of _initial_seq
        att: list = [None] * nc
        att[0] = _TINY_I3
        adj: list[list[int]] = [[] for _ in range(nc)]
        for k in range(ne):
            adj[cs[k]].append(k)
            adj[cd[k]].append(k)
        queue = [0]
        for c in queue:  # the list grows while iterating: a BFS
            for k in adj[c]:
                s, d = cs[k], cd[k]
                if att[d] is None:
                    att[d] = _tiny_mul_t(att[s], ms[k])  # A_d = A_s M^T
                    queue.append(d)
                elif att[s] is None:
                    att[s] = _tiny_mul(att[d], ms[k])
                    queue.append(s)
        nv = 3 * nc - 3
        nflat = nv * nv
        blocks = [(3 * cs[k] - 3, 3 * cd[k] - 3) for k in range(ne)]
        notes = [e.note for e in edges if e.note]
        converged = True
        prev = math.inf
        for it in range(F.GN_MAX_ITER):
            # [H | g]: H's lower triangle as the upper one of the C-ordered flat list (its
            # transpose, Fortran-ordered, is what posv reads)
            h = [0.0] * nflat
            g = [0.0] * nv
            rs = []
            for k in range(ne):
                s0, s1, s2, s3, s4, s5, s6, s7, s8 = att[cs[k]]
                d0, d1, d2, d3, d4, d5, d6, d7, d8 = att[cd[k]]
                # P = A_d^T A_s, the predicted M[dst <- src]
                p0 = d0 * s0 + d3 * s3 + d6 * s6
                p1 = d0 * s1 + d3 * s4 + d6 * s7
                p2 = d0 * s2 + d3 * s5 + d6 * s8
                p3 = d1 * s0 + d4 * s3 + d7 * s6
                p4 = d1 * s1 + d4 * s4 + d7 * s7
                p5 = d1 * s2 + d4 * s5 + d7 * s8
                p6 = d2 * s0 + d5 * s3 + d8 * s6
                p7 = d2 * s1 + d5 * s4 + d8 * s7
                p8 = d2 * s2 + d5 * s5 + d8 * s8
                m0, m1, m2, m3, m4, m5, m6, m7, m8 = ms[k]
                # E = M^T P: its antisymmetric part and trace
                tr = (m0 * p0 + m3 * p3 + m6 * p6) + (m1 * p1 + m4 * p4 + m7 * p7) \
                    + (m2 * p2 + m5 * p5 + m8 * p8)
                if not tr > _TR_SMALL:  # (NaN too)
                    return None
                e01 = m0 * p1 + m3 * p4 + m6 * p7
                e02 = m0 * p2 + m3 * p5 + m6 * p8
                e10 = m1 * p0 + m4 * p3 + m7 * p6
                e12 = m1 * p2 + m4 * p5 + m7 * p8
                e20 = m2 * p0 + m5 * p3 + m8 * p6
                e21 = m2 * p1 + m5 * p4 + m8 * p7
                v0, v1, v2 = 0.5 * (e21 - e12), 0.5 * (e02 - e20), 0.5 * (e10 - e01)
                q2 = v0 * v0 + v1 * v1 + v2 * v2  # sin(theta)^2: the series of _LOG_JR
                f0 = 1.0 + q2 / 6.0 + 0.075 * q2 * q2
                f1 = 1.0 / 12.0 + q2 / 720.0
                r0, r1, r2 = v0 * f0, v1 * f0, v2 * f0
                rs.append((r0, r1, r2))
                # Jr^-1 = I + K/2 + f1 K^2, K = [r]x, K^2 = r r^T - |r|^2 I
                a0, a1, a2 = f1 * r0, f1 * r1, f1 * r2
                rr = a0 * r0 + a1 * r1 + a2 * r2
                h0, h1, h2 = 0.5 * r0, 0.5 * r1, 0.5 * r2
                j00, j11, j22 = 1.0 + a0 * r0 - rr, 1.0 + a1 * r1 - rr, 1.0 + a2 * r2 - rr
                x01, x02, x12 = a0 * r1, a0 * r2, a1 * r2
                j01, j10, j02, j20, j12, j21 = x01 - h2, x01 + h2, x02 + h1, x02 - h1, \
                    x12 - h0, x12 + h0
                w00, w01, w02, w11, w12, w22 = ws[k]
                # Q = Jr^-T W; H_ss = Q Jr^-1 (symmetric), g_s = Q r
                q00 = j00 * w00 + j10 * w01 + j20 * w02
                q01 = j00 * w01 + j10 * w11 + j20 * w12
                q02 = j00 * w02 + j10 * w12 + j20 * w22
                q10 = j01 * w00 + j11 * w01 + j21 * w02
                q11 = j01 * w01 + j11 * w11 + j21 * w12
                q12 = j01 * w02 + j11 * w12 + j21 * w22
                q20 = j02 * w00 + j12 * w01 + j22 * w02
                q21 = j02 * w01 + j12 * w11 + j22 * w12
                q22 = j02 * w02 + j12 * w12 + j22 * w22
                b00 = q00 * j00 + q01 * j10 + q02 * j20
                b01 = q00 * j01 + q01 * j11 + q02 * j21
                b02 = q00 * j02 + q01 * j12 + q02 * j22
                b11 = q10 * j01 + q11 * j11 + q12 * j21
                b12 = q10 * j02 + q11 * j12 + q12 * j22
                b22 = q20 * j02 + q21 * j12 + q22 * j22
                g0 = q00 * r0 + q01 * r1 + q02 * r2
                g1 = q10 * r0 + q11 * r1 + q12 * r2
                g2 = q20 * r0 + q21 * r1 + q22 * r2
                os_, od = blocks[k]
                if os_ >= 0:  # cluster 0, the anchor, has no unknowns
                    i = os_ * nv + os_
                    h[i] += b00
                    h[i + 1] += b01
                    h[i + 2] += b02
                    i += nv + 1
                    h[i] += b11
                    h[i + 1] += b12
                    h[i + nv + 1] += b22
                    g[os_] += g0
                    g[os_ + 1] += g1
                    g[os_ + 2] += g2
                if od < 0:
                    continue
                # C = H_ss P^T (H_sd = -C), H_dd = P C, g_d = -P g_s
                c00 = b00 * p0 + b01 * p1 + b02 * p2
                c01 = b00 * p3 + b01 * p4 + b02 * p5
                c02 = b00 * p6 + b01 * p7 + b02 * p8
                c10 = b01 * p0 + b11 * p1 + b12 * p2
                c11 = b01 * p3 + b11 * p4 + b12 * p5
                c12 = b01 * p6 + b11 * p7 + b12 * p8
                c20 = b02 * p0 + b12 * p1 + b22 * p2
                c21 = b02 * p3 + b12 * p4 + b22 * p5
                c22 = b02 * p6 + b12 * p7 + b22 * p8
                i = od * nv + od
                h[i] += p0 * c00 + p1 * c10 + p2 * c20
                h[i + 1] += p3 * c00 + p4 * c10 + p5 * c20
                h[i + 2] += p6 * c00 + p7 * c10 + p8 * c20
                i += nv + 1
                h[i] += p3 * c01 + p4 * c11 + p5 * c21
                h[i + 1] += p6 * c01 + p7 * c11 + p8 * c21
                h[i + nv + 1] += p6 * c02 + p7 * c12 + p8 * c22
                g[od] -= p0 * g0 + p1 * g1 + p2 * g2
                g[od + 1] -= p3 * g0 + p4 * g1 + p5 * g2
                g[od + 2] -= p6 * g0 + p7 * g1 + p8 * g2
                if os_ < 0:
                    continue
                if os_ < od:  # (s + i, d + j) in the upper triangle of H: -C_ij there
                    i = os_ * nv + od
                    h[i] -= c00
                    h[i + 1] -= c01
                    h[i + 2] -= c02
                    i += nv
                    h[i] -= c10
                    h[i + 1] -= c11
                    h[i + 2] -= c12
                    i += nv
                    h[i] -= c20
                    h[i + 1] -= c21
                    h[i + 2] -= c22
                else:  # (d + j, s + i): -C_ji there
                    i = od * nv + os_
                    h[i] -= c00
                    h[i + 1] -= c10
                    h[i + 2] -= c20
                    i += nv
                    h[i] -= c01
                    h[i + 1] -= c11
                    h[i + 2] -= c21
                    i += nv
                    h[i] -= c02
                    h[i + 1] -= c12
                    h[i + 2] -= c22
            cho, step, info = _posv(np.array(h).reshape(nv, nv).T, np.array(g)[:, None],
                                    lower=True, overwrite_a=True, overwrite_b=True)
            if info != 0:
                raise F.FrameGraphError("singular normal equations in the fusion of the "
                                        f"component of {frames[0]!r}")
            y = step[:, 0].tolist()
            size = max(map(abs, y))
            for c in range(1, nc):
                o = 3 * c - 3
                att[c] = _tiny_mul(att[c], _tiny_exp_neg(y[o], y[o + 1], y[o + 2]))
            if size < F.GN_TOL or (it and size * size / prev < F.GN_TOL):
                break
            prev = size
        else:
            converged = False
            notes.append(f"Gauss-Newton did not converge in {F.GN_MAX_ITER} iterations "
                         f"(component of {frames[0]!r})")
        self = object.__new__(cls)
        self.frames = frames
        self.n_edges = ne
        self.n_clusters = nc
        self.exact_misclosures = []
        self.notes = notes
        self.unc_edges = edges
        self.n_exact = 0
        self.cl_of = cl_of
        self.off = None
        self.nv = nv
        self.dof = 3 * ne - nv
        self.iterations = it + 1
        self.converged = converged
        self._att_l = att
        self._r_l = rs
        self._w_l = ws
        self._cho = cho
        self._x = self._r_a = self._w_a = None
        self._sigma = self._att = self._chi2 = None
        return self

    @property
    def x(self) -> np.ndarray:
        """The attitudes ``A_f`` as ``(n, 3, 3)`` (frame order)."""
        if self._x is None:
            self._x = np.array(self._att_l).reshape(-1, 3, 3)
        return self._x

    @property
    def _r(self) -> np.ndarray:
        if self._r_a is None:
            self._r_a = np.array(self._r_l)
        return self._r_a

    @property
    def _w(self) -> np.ndarray:
        if self._w_a is None:
            self._w_a = np.array([(w00, w01, w02, w01, w11, w12, w02, w12, w22)
                                  for w00, w01, w02, w11, w12, w22 in self._w_l]
                                 ).reshape(-1, 3, 3)
        return self._w_a

    def transition(self, a: str, b: str):
        ca, cb = self.cl_of[a], self.cl_of[b]
        p = np.array(_tiny_tmul(self._att_l[cb], self._att_l[ca])).reshape(3, 3)
        return F._lookup(a, b, p, self._cluster_cov(ca, cb, p), None, list(self.notes), "fused")


@lru_cache(maxsize=16)
def _eye(n: int) -> np.ndarray:
    eye = np.eye(n)
    eye.setflags(write=False)
    return eye


#: up to this many frames the initial composition is one product per frame (fewer numpy calls
#: than one batch per level of the tree)
_SEQ_MAX = 12


def _initial_seq(nc: int, cs: list[int], cd: list[int], m: np.ndarray) -> np.ndarray:
    att: list[np.ndarray | None] = [None] * nc
    att[0] = _I3
    adj: list[list[int]] = [[] for _ in range(nc)]
    for k in range(len(cs)):
        adj[cs[k]].append(k)
        adj[cd[k]].append(k)
    queue = [0]
    for c in queue:  # the list grows while iterating: a BFS
        for k in adj[c]:
            s, d = cs[k], cd[k]
            if att[d] is None:
                att[d] = att[s] @ m[k].T  # A_d = A_s M^T
                queue.append(d)
            elif att[s] is None:
                att[s] = att[d] @ m[k]
                queue.append(s)
    return np.array(att)


def _initial(nc: int, cs: list[int], cd: list[int], m: np.ndarray) -> np.ndarray:
    """Spanning-tree composition from frame 0 (BFS): ``A_f = M[0 <- f]`` per frame; one
    batched product per level of the tree beyond :data:`_SEQ_MAX` frames."""
    if nc <= _SEQ_MAX:
        return _initial_seq(nc, cs, cd, m)
    adj: list[list[int]] = [[] for _ in range(nc)]
    for k in range(len(cs)):
        adj[cs[k]].append(k)
        adj[cd[k]].append(k)
    ne = len(cs)
    seen = [False] * nc
    seen[0] = True
    level = [0]
    att = np.empty((nc, 3, 3))
    att[0] = _I3
    mm = None
    while True:
        nodes: list[int] = []
        parents: list[int] = []
        steps: list[int] = []  # edge k walked forward (A_d = A_s M^T) or ne + k backward
        for c in level:
            for k in adj[c]:
                s, d = cs[k], cd[k]
                if not seen[d]:
                    seen[d] = True
                    nodes.append(d)
                    parents.append(c)
                    steps.append(k)
                elif not seen[s]:
                    seen[s] = True
                    nodes.append(s)
                    parents.append(c)
                    steps.append(ne + k)
        if not nodes:
            return att
        if mm is None:
            mm = np.concatenate((m.transpose(0, 2, 1), m))
        att[nodes] = att[parents] @ mm[steps]
        level = nodes
