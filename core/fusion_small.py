"""Lean dense fusion of small frame-graph components (issue 17: the 4-frame loop ahead of GTSAM).

The same maximum-likelihood estimate and covariance as the general solver
(:class:`staralign.core.frames._FusedSolution`: Gauss-Newton on SO(3) with right perturbations,
exact ``Jr^-1`` Jacobians, the residual ``r = Log(M_meas^T A_dst^T A_src)`` in src axes,
started from a spanning-tree composition, the first frame's attitude held fixed), for a
component of at most :data:`SMALL_MAX_FRAMES` frames whose edges are all uncertain and
independent (no exact edge, no two links of one correlated group: those components, and
larger ones, take the general path). At these sizes every numpy call costs about as much as
its arithmetic, so the work is arranged in few calls:

* the normal equations need only ``H_ss = Jr^-T W Jr`` per edge: the other blocks are
  ``H_sd = -H_ss P^T`` and ``H_dd = P H_ss P^T`` (``P`` the predicted ``M[dst <- src]``),
  the gradient ``g_d = -P g_s``; all of them go into ``[H | g]`` in one ``bincount`` whose
  scatter indices come from one integer product per component;
* the log, ``Jr^-1`` and the update ``exp`` use their power series below 0.01 rad (exact to
  double precision there), with the general batched functions of :mod:`core.frames` beyond;
* Gauss-Newton stops on the same rule as the general path (the last update, or the error
  predicted from the last two, below ``GN_TOL``) and takes the same steps: the estimate and
  the covariance (from the factor of the last iteration) equal the general path's to
  round-off;
* ``Sigma = H^-1`` is formed at the first look-up up to :data:`SIGMA_MAX` unknowns (beyond,
  each look-up solves with the Cholesky factor, and the edge residuals form it), the
  chi-square and the attitude map only when asked.
"""
from __future__ import annotations

import math
from functools import lru_cache

import numpy as np
from scipy.linalg.lapack import dpotrf as _potrf
from scipy.linalg.lapack import dpotrs as _potrs

from . import frames as F

__all__ = ["SMALL_MAX_FRAMES", "SIGMA_MAX", "SmallFusion", "fused_solution"]

#: components of at most this many frames (and of at most ``frames.DENSE_MAX_CLUSTERS``)
#: take this path when all their edges are uncertain and independent
SMALL_MAX_FRAMES = 100
#: ``Sigma = H^-1`` is formed at the first look-up up to this many unknowns
SIGMA_MAX = 30

_I3 = np.eye(3)
_HALF_I3 = 0.5 * _I3
#: ``E.reshape(-1, 9) @ _VEE_TR`` = ``[vee((E - E^T) / 2), trace(E)]`` per matrix
_VEE_TR = np.zeros((9, 4))
_VEE_TR[[7, 2, 3], [0, 1, 2]] = 0.5
_VEE_TR[[5, 6, 1], [0, 1, 2]] = -0.5
_VEE_TR[[0, 4, 8], 3] = 1.0
#: ``c.reshape(-1, 9)[:, _ADJ]`` holds the four factors of each adjugate entry
_ADJ = np.array([[3 * ((j + 1) % 3) + (i + 1) % 3 for i in range(3) for j in range(3)],
                 [3 * ((j + 2) % 3) + (i + 2) % 3 for i in range(3) for j in range(3)],
                 [3 * ((j + 1) % 3) + (i + 2) % 3 for i in range(3) for j in range(3)],
                 [3 * ((j + 2) % 3) + (i + 1) % 3 for i in range(3) for j in range(3)]])
#: below this angle (rad) the series are exact to double precision; a rotation matrix whose
#: trace exceeds _TR_SMALL has an angle below it (tr = 1 + 2 cos(theta))
_SMALL = 1e-2
_TR_SMALL = 1.0 + 2.0 * math.cos(_SMALL)
#: an update below this (rad) is ``I - K`` to round-off (theta^2 / 2 < 1e-16)
_TINY = 1e-8
_SQRT3 = math.sqrt(3.0)
#: and ``I - K + K^2 / 2`` to round-off below this (theta^3 / 6 < 2e-16)
_TINY2 = 1e-5


def fused_solution(graph, k: int):
    """The fused solution of component ``k`` of ``graph``: :class:`SmallFusion` when it
    applies, else the general :class:`~staralign.core.frames._FusedSolution`."""
    frames = graph._comp_frames[k]
    ids = graph._component_edges(k)
    if 1 < len(frames) <= min(SMALL_MAX_FRAMES, F.DENSE_MAX_CLUSTERS) and ids:
        all_edges = graph._edges
        edges = [all_edges[i] for i in ids]
        covs = [e.cov_src for e in edges]
        if not any(c is None for c in covs) and not graph._correlated_component(k):
            return SmallFusion(frames, edges, covs)
    return F._FusedSolution(graph, frames, ids)


@lru_cache(maxsize=64)
def _scatter_coef(nv: int) -> np.ndarray:
    """(3, 42) integers: ``[3 (c_src - 1), 3 (c_dst - 1), 1] @ coef`` gives the flat positions
    in ``[H (nv x nv, row-major) | g (nv)]`` of one edge's ``H_ss, H_sd, H_ds, H_dd`` (3x3
    row-major each; ``H_ds`` filled from ``H_sd`` transposed), ``g_s, g_d`` (cluster 0, the
    anchor, has no unknowns: its entries are sent elsewhere by the caller)."""
    i, j = np.divmod(np.arange(9), 3)
    g9, g9t, g3 = i * nv + j, j * nv + i, np.arange(3)
    coef = np.zeros((3, 42), dtype=np.int64)
    blocks = ((nv + 1, 0, g9), (nv, 1, g9), (1, nv, g9t), (0, nv + 1, g9))
    for b, (cs, cd, const) in enumerate(blocks):
        coef[:, 9 * b:9 * b + 9] = np.array([[cs] * 9, [cd] * 9, const])
    coef[:, 36:39] = [[1] * 3, [0] * 3, nv * nv + g3]
    coef[:, 39:42] = [[0] * 3, [1] * 3, nv * nv + g3]
    return coef


#: which of the 42 entries of an edge involve its src / dst cluster (see _scatter_coef)
_USES_SRC = np.r_[np.ones(27, bool), np.zeros(9, bool), np.ones(3, bool), np.zeros(3, bool)]
_USES_DST = np.r_[np.zeros(9, bool), np.ones(27, bool), np.zeros(3, bool), np.ones(3, bool)]


class SmallFusion:
    """Maximum-likelihood attitudes of one small component with independent uncertain edges
    (the interface of :class:`~staralign.core.frames._FusedSolution` that the graph uses)."""

    dense = True
    correlated = False
    n_exact = 0

    def __init__(self, frames: list[str], edges: list, covs: list[np.ndarray]):
        self.frames = frames
        self.unc_edges = edges
        self.n_edges = ne = len(edges)
        self.exact_misclosures: list[tuple[int, float]] = []
        self.notes: list[str] = [e.note for e in edges if e.note]
        nc = len(frames)
        self.n_clusters = nc
        self.cl_of = cl_of = {f: i for i, f in enumerate(frames)}
        cs = [cl_of[e.src] for e in edges]
        cd = [cl_of[e.dst] for e in edges]
        m = np.array([e.matrix for e in edges])
        x = _initial(nc, cs, cd, m)
        mt = m.transpose(0, 2, 1)
        w = _inv3(np.array(covs))
        self.nv = nv = 3 * nc - 3
        self.dof = 3 * ne - nv
        csd = np.array(cs + cd)
        # scatter positions of every edge's blocks into [H | g | a bin for the anchor's]
        idx = np.array([(3 * a - 3, 3 * b - 3, 1) for a, b in zip(cs, cd, strict=True)]
                       ) @ _scatter_coef(nv)
        idx[((csd[:ne] == 0)[:, None] & _USES_SRC) | ((csd[ne:] == 0)[:, None] & _USES_DST)] \
            = nv * nv + nv
        idx = idx.ravel()
        nflat = nv * nv + nv + 1
        self.iterations = 0
        self.converged = True
        prev = math.inf
        for it in range(F.GN_MAX_ITER):
            xx = x[csd]
            p = xx[ne:].transpose(0, 2, 1) @ xx[:ne]  # predicted M[dst <- src]
            e = mt @ p
            lv = e.reshape(ne, 9) @ _VEE_TR
            v = lv[:, :3]
            tr_min = float(lv[:, 3].min())
            npt = -p.transpose(0, 2, 1)
            if tr_min > _TR_SMALL:
                s2 = (v * v).sum(axis=1)
                fac = 1.0 + s2 * (1.0 / 6.0 + 0.075 * s2)  # asin(s) / s
                r = v * fac[:, None]
                kr = (r @ F._SKEW_GEN).reshape(ne, 3, 3)
                c = 1.0 / 12.0 + s2 * (1.0 / 720.0)  # th2 = s2 (1 + s2 / 3 + ...)
                jri = _I3 + kr @ (_HALF_I3 + c[:, None, None] * kr)
            else:
                r = F._log_batch(e)
                jri = F._jr_inv(r)
            q = jri.transpose(0, 2, 1) @ w
            hss = q @ jri
            gs = q @ r[:, :, None]
            hsd = hss @ npt
            hdd = npt.transpose(0, 2, 1) @ hsd
            gd = npt.transpose(0, 2, 1) @ gs
            wts = np.concatenate((hss.reshape(ne, 9), hsd.reshape(ne, 9), hsd.reshape(ne, 9),
                                  hdd.reshape(ne, 9), gs.reshape(ne, 3), gd.reshape(ne, 3)),
                                 axis=1)
            out = np.bincount(idx, weights=wts.ravel(), minlength=nflat)
            # H is symmetric: its C-ordered storage is its Fortran-ordered transpose, factored
            # in place
            cho, info = _potrf(out[:nv * nv].reshape(nv, nv).T, lower=True, clean=False,
                               overwrite_a=True)
            if info != 0:
                raise F.FrameGraphError("singular normal equations in the fusion of the "
                                        f"component of {frames[0]!r}")
            step = _potrs(cho, out[nv * nv:nv * nv + nv], lower=True)[0]
            self.iterations = it + 1
            size = float(np.abs(step).max())
            bound = size * _SQRT3  # of every frame's update angle
            d = step.reshape(nc - 1, 3)
            k = (d @ F._SKEW_GEN).reshape(nc - 1, 3, 3)
            if bound < _TINY:  # x exp(-[d]x) = x (I - K) to round-off
                x[1:] -= x[1:] @ k
            elif bound < _TINY2:  # to second order
                x[1:] = x[1:] @ (_I3 - k @ (_I3 - 0.5 * k))
            elif bound < _SMALL:  # x (I - a K + b K^2), a and b by their series
                t = (d * d).sum(axis=1)[:, None, None]
                a = 1.0 - t * (1.0 / 6.0 - t * (1.0 / 120.0))
                b = 0.5 - t * (1.0 / 24.0 - t * (1.0 / 720.0))
                x[1:] = x[1:] @ (_I3 - k @ (a * _I3 - b * k))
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
            self._att = dict(zip(self.frames, self.x, strict=True))
        return self._att

    def _padded_sigma(self) -> np.ndarray:
        """``Sigma = H^-1`` bordered by the anchor's zero rows and columns (``3 nc`` square)."""
        if self._sigma is None:
            sig = np.zeros((self.nv + 3, self.nv + 3))
            sig[3:, 3:] = _potrs(self._cho, np.eye(self.nv), lower=True)[0]
            self._sigma = sig
        return self._sigma

    def relative_cov(self, a: str, b: str, p: np.ndarray) -> np.ndarray:
        """Covariance (``a`` axes) of the error of ``M[b <- a] = p``: ``delta_a - p^T delta_b``
        (not symmetrised: :meth:`Transition.computed` and the callers do it)."""
        ca, cb = self.cl_of[a], self.cl_of[b]
        ia, ib = 3 * ca, 3 * cb
        if self._sigma is not None or self.nv <= SIGMA_MAX:
            sig = self._padded_sigma()
            x = sig[ia:ia + 3, ib:ib + 3] @ p
            return sig[ia:ia + 3, ia:ia + 3] + p.T @ sig[ib:ib + 3, ib:ib + 3] @ p - x - x.T
        u = np.zeros((self.nv + 3, 3))
        u[ia:ia + 3] = _I3
        u[ib:ib + 3] -= p
        u = u[3:]
        return u.T @ _potrs(self._cho, u, lower=True)[0]

    def transition(self, a: str, b: str):
        x = self.x
        aa = x[self.cl_of[a]]
        p = x[self.cl_of[b]].T @ aa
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
        p = self.x[clb].transpose(0, 2, 1) @ self.x[cla]
        mt = np.array([e.matrix for e in edges]).transpose(0, 2, 1)
        r = F._log_batch(mt @ p)
        jri = F._jr_inv(r)
        sig = self._padded_sigma()
        ca = (3 * cla[:, None] + np.arange(3))[:, :, None]
        cb = (3 * clb[:, None] + np.arange(3))[:, :, None]
        ta, tb = ca.transpose(0, 2, 1), cb.transpose(0, 2, 1)
        sab = sig[ca, tb] @ p
        c = sig[ca, ta] + p.transpose(0, 2, 1) @ sig[cb, tb] @ p - sab - sab.transpose(0, 2, 1)
        c = 0.5 * (c + c.transpose(0, 2, 1))
        cov = np.array([e.cov_src for e in edges]).reshape(ne, 3, 3)
        return r, jri @ c @ jri.transpose(0, 2, 1), cov


def _inv3(c: np.ndarray) -> np.ndarray:
    """Batched inverse of 3x3 matrices by their adjugate, (E, 3, 3) -> (E, 3, 3): a handful of
    numpy calls whatever E (``np.linalg.inv``'s set-up costs more than its work here)."""
    cf = c.reshape(-1, 9)
    g = cf[:, _ADJ]
    adj = g[:, 0] * g[:, 1] - g[:, 2] * g[:, 3]  # adj[3 i + j] = cofactor (j, i)
    det = (cf[:, :3] * adj[:, ::3]).sum(axis=1)
    return (adj / det[:, None]).reshape(-1, 3, 3)


def _initial(nc: int, cs: list[int], cd: list[int], m: np.ndarray) -> np.ndarray:
    """Spanning-tree composition from frame 0: ``A_f = M[0 <- f]`` per frame, one batched
    product per level of a BFS tree."""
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
