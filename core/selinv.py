"""Block ``L D L^T`` factor and selected inverse of a sparse symmetric positive-definite matrix
of 3x3 blocks, in rounds of independent columns (numpy-batched, no Python loop per column).

The elimination order is built in *rounds*: each round eliminates an independent set of the
block graph (every block column whose (degree, hash) key is below all its neighbours' keys:
locally minimum degree), whose columns therefore do not touch each other; their fill is added
to the graph and the next round starts on what remains. A chain halves in about three rounds,
a band or a campaign of sessions in a few dozen; the last few columns (``TAIL`` or fewer) are
one dense block. Every round is then one batched step of the numeric factorisation
(``L_Si = A_Si D_i^-1``, ``A_rs -= L_ri A_si^T``) and, from the last round back, of the
Takahashi recurrences of the selected inversion (``Z_Si = -Z_SS L_Si``,
``Z_ii = D_i^-1 - L_Si^T Z_Si``), which give the blocks of ``H^-1`` on the pattern of the
factor (which holds the pattern of ``H``). The same factor solves ``H x = b`` and gives
``u^T H^-1 u = |L^-1 u|^2_{D^-1}`` with a forward pass only.
"""
from __future__ import annotations

import numpy as np

__all__ = ["BlockFactor", "block_pattern"]

#: at most this many block columns left: one dense block ends the elimination
TAIL = 48
_HASH = 0x9E3779B1  # Knuth's multiplicative hash: ties of degree broken pseudo-randomly


def block_pattern(h_csc, n: int):
    """``(rows, cols, blocks)`` of the non-zero 3x3 blocks of ``h_csc`` (``3n`` square):
    block ``(rows[k], cols[k])`` is ``blocks[k]``."""
    hb = h_csc.tobsr(blocksize=(3, 3))
    hb.sum_duplicates()
    rows = np.repeat(np.arange(n), np.diff(hb.indptr))  # bsr is row-major
    return rows, hb.indices.astype(np.intp), hb.data


def _inv3_sym(m: np.ndarray) -> np.ndarray:
    """Inverses of symmetric positive-definite 3x3 blocks (k, 3, 3) by their cofactors (the
    upper triangles; several times faster than ``np.linalg.inv`` on stacks of 3x3)."""
    a, b, c = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    d, e, f = m[:, 1, 1], m[:, 1, 2], m[:, 2, 2]
    c00, c01, c02 = d * f - e * e, c * e - b * f, b * e - c * d
    c11, c12, c22 = a * f - c * c, b * c - a * e, a * d - b * b
    r = 1.0 / (a * c00 + b * c01 + c * c02)
    out = np.empty_like(m)
    out[:, 0, 0], out[:, 1, 1], out[:, 2, 2] = c00 * r, c11 * r, c22 * r
    out[:, 0, 1] = out[:, 1, 0] = c01 * r
    out[:, 0, 2] = out[:, 2, 0] = c02 * r
    out[:, 1, 2] = out[:, 2, 1] = c12 * r
    return out


def _segments(counts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(owner, offset)`` of every element of consecutive segments of ``counts`` elements."""
    tot = int(counts.sum())
    owner = np.repeat(np.arange(len(counts)), counts)
    start = np.cumsum(counts) - counts
    return owner, np.arange(tot) - start[owner]


class _Scatter:
    """Precomputed sum of values by target index: ``out[uniq] = sum of vals[order]`` runs."""

    def __init__(self, tgt: np.ndarray):
        self.order = np.argsort(tgt, kind="stable")
        st = tgt[self.order]
        first = np.flatnonzero(np.concatenate([[True], st[1:] != st[:-1]])) if len(st) else \
            np.zeros(0, dtype=np.intp)
        self.starts = first
        self.uniq = st[first]

    def sums(self, vals: np.ndarray) -> np.ndarray:
        return np.add.reduceat(np.take(vals, self.order, axis=0), self.starts, axis=0)


class _Round:
    """One round: block columns ``c0..c1`` (elimination ranks), their factor entries (pairs
    ``p0..p1``) and the block updates among the rows of each column."""

    def __init__(self, c0, c1, p0, p1, pcol, la, lb, tgt, n):
        self.c0, self.c1, self.p0, self.p1 = c0, c1, p0, p1
        self.pcol = pcol  # column (rank - c0) of each pair of the round
        self.la, self.lb, self.tgt = la, lb, tgt  # pair indices (global), target storage index
        self.lbn = lb + n  # storage index of lb
        self.upd = _Scatter(tgt)
        off = la != lb
        self.off = np.flatnonzero(off)
        self.la_off = la[off]
        # Takahashi: Z[la] += Z[tgt] L[lb]; Z[lb] += Z[tgt]^T L[la] (la != lb)
        self.zs = _Scatter(np.concatenate([la, lb[off]]) - p0)
        cnt = np.bincount(pcol, minlength=c1 - c0)
        self.has = np.flatnonzero(cnt)
        self.pstart = (np.cumsum(cnt) - cnt)[self.has]
        self.n = n


class BlockFactor:
    """Symbolic elimination (rounds) of the block pattern of an SPD matrix of ``n`` 3x3 block
    columns. ``rows, cols``: the off-diagonal block pattern (either or both triangles).
    ``ok`` is false when the elimination's block updates (sum over columns of the squared
    number of blocks below the diagonal) would exceed ``max_work``: far from chain-, tree- or
    band-like; nothing else is usable then."""

    def __init__(self, n: int, rows: np.ndarray, cols: np.ndarray, max_work: float = np.inf):
        from scipy.sparse import csr_matrix

        self.n = n
        self.ok = True
        off = rows != cols
        r, c = rows[off], cols[off]
        g = csr_matrix((np.ones(2 * len(r)), (np.concatenate([r, c]), np.concatenate([c, r]))),
                       shape=(n, n))
        g.sum_duplicates()
        g.data[:] = 1.0
        ids = np.arange(n)
        tie = (ids.astype(np.int64) * _HASH) & 0xFFFFFFFF
        order_parts: list[np.ndarray] = []
        col_rows: list[tuple[np.ndarray, np.ndarray]] = []  # per round: (counts, rows old)
        work = 0
        while len(ids) > TAIL:
            m = len(ids)
            indptr, ind = g.indptr, g.indices
            deg = np.diff(indptr)
            key = deg.astype(np.int64) << 32 | tie[ids]
            nb_min = np.full(m, np.iinfo(np.int64).max)
            ne = deg > 0
            if ne.any():
                nb_min[ne] = np.minimum.reduceat(key[ind], indptr[:-1][ne])
            sel = key < nb_min
            isel = np.flatnonzero(sel)
            work += int(np.sum(deg[isel].astype(np.int64) ** 2))
            if work > max_work:
                self.ok = False
                return
            sub = g[isel]
            order_parts.append(ids[isel])
            col_rows.append((deg[isel], ids[sub.indices]))
            keep = np.flatnonzero(~sel)
            fill = (g + sub.T @ sub)[keep][:, keep].tocoo()
            nd = fill.row != fill.col
            g = csr_matrix((np.ones(int(nd.sum())), (fill.row[nd], fill.col[nd])),
                           shape=(len(keep), len(keep)))
            ids = ids[keep]
        order_parts.append(ids)
        order = np.concatenate(order_parts) if order_parts else np.zeros(0, dtype=np.intp)
        rank = np.empty(n, dtype=np.intp)
        rank[order] = np.arange(n)
        self.order, self.rank = order, rank
        # factor entries (pairs): (lo rank = column, hi rank = row), sorted by column then row
        c_all, r_all = [], []
        c0 = 0
        bounds = []
        for counts, rws in col_rows:
            k = len(counts)
            c_all.append(np.repeat(np.arange(c0, c0 + k), counts))
            r_all.append(rank[rws])
            bounds.append((c0, c0 + k))
            c0 += k
        t = n - c0  # the dense tail: every pair of its columns
        self.t0 = c0
        ti, tj = np.tril_indices(t, -1)
        c_all.append(c0 + tj)
        r_all.append(c0 + ti)
        pc = np.concatenate(c_all).astype(np.int64)
        pr = np.concatenate(r_all).astype(np.int64)
        keys = pc * n + pr
        srt = np.argsort(keys, kind="stable")
        self.keys = keys[srt]
        self.prow, self.pcol = pr[srt], pc[srt]
        self.npairs = len(keys)
        colstart = np.searchsorted(self.pcol, np.arange(n + 1))
        self.rounds: list[_Round] = []
        for a, b in bounds:
            p0, p1 = int(colstart[a]), int(colstart[b])
            pa = np.arange(p0, p1)
            st = colstart[self.pcol[pa]]
            owner, offs = _segments(pa - st + 1)  # every lb <= la in la's column
            la = pa[owner]
            lb = st[owner] + offs
            diag = la == lb
            tgt = np.empty(len(la), dtype=np.intp)
            tgt[diag] = self.prow[la[diag]]
            nd = ~diag
            tgt[nd] = n + self._find(self.prow[lb[nd]], self.prow[la[nd]])
            self.rounds.append(_Round(a, b, p0, p1, (self.pcol[pa] - a).astype(np.intp),
                                      la, lb, tgt, n))
        self.tail_pairs = np.arange(int(colstart[c0]), self.npairs)
        self.ti = (self.prow[self.tail_pairs] - c0).astype(np.intp)
        self.tj = (self.pcol[self.tail_pairs] - c0).astype(np.intp)
        self.work = work

    def _find(self, lo, hi) -> np.ndarray:
        """Pair indices of ``(lo, hi)`` (ranks, ``lo < hi``); every one must be present."""
        k = lo.astype(np.int64) * self.n + hi
        i = np.searchsorted(self.keys, k)
        if len(i) and (i.max() >= self.npairs or np.any(self.keys[i] != k)):
            raise ValueError("block outside the factor's pattern")
        return i

    # -- numeric -----------------------------------------------------------------------
    def factor(self, rows: np.ndarray, cols: np.ndarray, blocks: np.ndarray) -> None:
        """Numeric ``L D L^T`` of the matrix whose blocks are ``(rows, cols, blocks)`` (the
        pattern given to the constructor, old indices; both triangles may be given, the lower
        one in elimination order is used)."""
        n = self.n
        v = np.zeros((n + self.npairs, 3, 3))
        ri, rj = self.rank[rows], self.rank[cols]
        d = ri == rj
        v[ri[d]] = blocks[d]
        lo = ri > rj
        v[n + self._find(rj[lo], ri[lo])] = blocks[lo]
        dinv = np.empty((n, 3, 3))
        lfac = np.empty((self.npairs, 3, 3))
        for rd in self.rounds:
            di = _inv3_sym(v[rd.c0:rd.c1])
            dinv[rd.c0:rd.c1] = di
            if rd.p1 == rd.p0:
                continue
            a_sk = v[n + rd.p0:n + rd.p1]
            lk = np.matmul(a_sk, np.take(di, rd.pcol, axis=0))
            lfac[rd.p0:rd.p1] = lk
            prod = np.matmul(np.take(lfac, rd.la, axis=0),
                             np.take(v, rd.lbn, axis=0).transpose(0, 2, 1))
            v[rd.upd.uniq] -= rd.upd.sums(prod)
        t0, t = self.t0, n - self.t0
        dense = np.zeros((t, t, 3, 3))
        dense[np.arange(t), np.arange(t)] = v[t0:n]
        tv = v[n + self.tail_pairs]
        dense[self.ti, self.tj] = tv
        dense[self.tj, self.ti] = tv.transpose(0, 2, 1)
        self._tail = dense.transpose(0, 2, 1, 3).reshape(3 * t, 3 * t)
        self._tail_cho = np.linalg.cholesky(self._tail) if t else self._tail
        self.dinv, self.lfac = dinv, lfac

    def selected_inverse(self) -> np.ndarray:
        """Blocks of ``H^-1`` on the factor's pattern, as :meth:`blocks` reads them."""
        n, t0 = self.n, self.t0
        t = n - t0
        z = np.empty((n + self.npairs, 3, 3))
        if t:
            li = np.linalg.inv(self._tail_cho)
            zt = (li.T @ li).reshape(t, 3, t, 3).transpose(0, 2, 1, 3)
            z[t0:n] = 0.5 * (zt[np.arange(t), np.arange(t)]
                             + zt[np.arange(t), np.arange(t)].transpose(0, 2, 1))
            z[n + self.tail_pairs] = zt[self.ti, self.tj]
        lfac = self.lfac
        for rd in reversed(self.rounds):
            di = self.dinv[rd.c0:rd.c1]
            if rd.p1 == rd.p0:
                z[rd.c0:rd.c1] = di
                continue
            zt_ = np.take(z, rd.tgt, axis=0)
            c1 = np.matmul(zt_, np.take(lfac, rd.lb, axis=0))
            c2 = np.matmul(np.take(zt_, rd.off, axis=0).transpose(0, 2, 1),
                           np.take(lfac, rd.la_off, axis=0))
            zsk = np.empty((rd.p1 - rd.p0, 3, 3))
            zsk[rd.zs.uniq] = -rd.zs.sums(np.concatenate([c1, c2]))
            z[n + rd.p0:n + rd.p1] = zsk
            corr = np.add.reduceat(np.matmul(lfac[rd.p0:rd.p1].transpose(0, 2, 1), zsk),
                                   rd.pstart, axis=0)
            zkk = di.copy()
            zkk[rd.has] -= corr
            z[rd.c0:rd.c1] = 0.5 * (zkk + zkk.transpose(0, 2, 1))
        self._z = z
        return z

    def blocks(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """``Z_ij`` (k, 3, 3) of :meth:`selected_inverse` for old block indices ``i, j`` (each
        pair on the factor's pattern, or ``i == j``)."""
        z = self._z
        ri, rj = self.rank[i], self.rank[j]
        out = np.empty((len(ri), 3, 3))
        d = ri == rj
        out[d] = z[ri[d]]
        a = ri > rj  # stored as Z[hi, lo]
        out[a] = z[self.n + self._find(rj[a], ri[a])]
        b = ri < rj
        out[b] = z[self.n + self._find(ri[b], rj[b])].transpose(0, 2, 1)
        return out
