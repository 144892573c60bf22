"""Issue 17: the fast paths of the frame graph give the results of the reference computations.

* per-edge residuals by block selected inversion (sparse components) == the dense inverse of
  the normal equations, and == the old chunked sparse solves (fill too large);
* per-edge residuals of a component without loops (no solve) == the general fusion path;
* the sparse fusion (fill-reducing ordering) == the dense Cholesky fusion.
"""
import numpy as np
import pytest
from graph_helpers import session_groups_graph as groups_graph
from scipy.spatial.transform import Rotation
from staralign.core import frames as F
from staralign.core import selinv
from staralign.core.rotations import ARCSEC


def random_graph(n, extra, rng, exact_every=0, local=False):
    """A chain of ``n`` frames plus ``extra`` loop-closing edges (random or local), anisotropic
    correlated covariances; every ``exact_every``-th chain edge exact (rigid clusters)."""
    truth = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    pairs = [(i, i + 1) for i in range(n - 1)]
    for _ in range(extra):
        if local:
            a = int(rng.integers(0, n - 4))
            pairs.append((a, a + int(rng.integers(2, 4))))
        else:
            a, b = (int(x) for x in rng.choice(n, 2, replace=False))
            pairs.append((a, b))
    g = F.FrameGraph()
    for k, (a, b) in enumerate(pairs):
        m = truth[b].T @ truth[a]
        if exact_every and k < n - 1 and k % exact_every == exact_every - 1:
            g.add_transition(f"f{a}", f"f{b}", m)
            continue
        sig = rng.uniform(2.0, 30.0, 3) * ARCSEC
        q = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        cov = q @ np.diag(sig**2) @ q.T
        noise = Rotation.from_rotvec(rng.multivariate_normal(np.zeros(3), cov)).as_matrix()
        g.add_transition(f"f{a}", f"f{b}", m @ noise, cov=0.5 * (cov + cov.T))
    return g


def assert_same_residuals(a, b, tol=1e-7):
    assert [x.edge for x in a] == [y.edge for y in b]
    for x, y in zip(a, b, strict=True):
        assert x.dof == y.dof
        assert abs(x.chi2 - y.chi2) <= tol * max(1.0, y.chi2)
        np.testing.assert_allclose(x.redundancy, y.redundancy, atol=tol)
        np.testing.assert_allclose(x.residual_arcsec, y.residual_arcsec, atol=1e-9)
        np.testing.assert_allclose(x.normalized, y.normalized, atol=tol, rtol=tol)


def residuals_with(monkeypatch, g, **attrs):
    with monkeypatch.context() as mp:
        for k, v in attrs.items():
            mp.setattr(F, k, v)
        g._changed()
        out = g.edge_residuals()
    g._changed()
    return out


@pytest.mark.parametrize("seed, local, exact_every", [(1, False, 0), (2, True, 0),
                                                      (3, True, 7), (4, False, 5)])
def test_selected_inverse_residuals_match_the_dense_inverse(monkeypatch, seed, local,
                                                            exact_every):
    rng = np.random.default_rng(seed)
    g = random_graph(120, 30, rng, exact_every=exact_every, local=local)
    calls = []
    real = F._block_selected_inverse
    monkeypatch.setattr(F, "_block_selected_inverse",
                        lambda *a: calls.append(1) or real(*a))
    # more clusters than DENSE_MAX_CLUSTERS: the sparse path, the selected inverse
    sparse = residuals_with(monkeypatch, g, DENSE_MAX_CLUSTERS=20)
    assert calls, "the selected inversion was not used"
    dense = residuals_with(monkeypatch, g, DENSE_MAX_CLUSTERS=10**6)
    # the chunked solves (the fill budget exhausted at once)
    solves = residuals_with(monkeypatch, g, DENSE_MAX_CLUSTERS=20, SELINV_MAX_WORK=0)
    assert_same_residuals(sparse, dense)
    assert_same_residuals(solves, dense)
    assert any(r.dof == 3 for r in sparse) and any(r.chi2 > 0 for r in sparse)
    for r in sparse:  # the p-values computed at once are the per-edge chi-square tail
        ref = F._chi2_sf(r.chi2, r.dof)
        assert (np.isnan(r.p_value) and np.isnan(ref)) or abs(r.p_value - ref) <= 1e-12


@pytest.mark.parametrize("n, density, tail", [(40, 0.03, 48), (150, 0.006, 4),
                                               (120, 0.02, 0), (60, 0.0, 4)])
def test_block_selected_inverse_is_the_inverse_on_the_pattern(monkeypatch, n, density, tail):
    """Every block the selected inversion gives (the factor's whole pattern, which holds the
    pattern of H) is that block of the dense inverse; with a small dense tail, many rounds of
    independent columns run (fill between rounds, columns without entries below)."""
    monkeypatch.setattr(F, "SELINV_MAX_WORK", 10**6)  # a random pattern: much fill
    monkeypatch.setattr(selinv, "TAIL", tail)
    rng = np.random.default_rng(n)
    a = rng.normal(size=(3 * n, 3 * n)) * (rng.random((3 * n, 3 * n)) < density)
    h = a @ a.T + 3 * n * np.eye(3 * n)
    from scipy.sparse import csc_matrix
    fac = F._block_selected_inverse(csc_matrix(h), n)
    assert (len(fac.rounds) > 3) == (tail < 48 and density > 0)  # block diagonal: 1 round
    inv = np.linalg.inv(h)
    bl = inv.reshape(n, 3, n, 3).transpose(0, 2, 1, 3)
    hi, lo = fac.order[fac.prow], fac.order[fac.pcol]  # every stored pair, old indices
    both = np.concatenate([hi, lo, np.arange(n)]), np.concatenate([lo, hi, np.arange(n)])
    tol = 1e-12 * np.abs(inv).max()
    np.testing.assert_allclose(fac.blocks(*both), bl[both], rtol=0, atol=tol)
    nz = np.nonzero(np.abs(h).reshape(n, 3, n, 3).sum(axis=(1, 3)))
    np.testing.assert_allclose(fac.blocks(*nz), bl[nz], rtol=0, atol=tol)
    if fac.npairs < n * (n - 1) // 2:  # not every pair is on the pattern (no dense tail)
        with pytest.raises(ValueError, match="outside the factor's pattern"):
            fac.blocks(*np.tril_indices(n, -1))
    if tail < n and density:  # no budget for the block updates: no selected inverse
        monkeypatch.setattr(F, "SELINV_MAX_WORK", 0)
        assert F._block_selected_inverse(csc_matrix(h), n) is None


def test_tree_residuals_need_no_solve_and_match_the_fusion(monkeypatch):
    rng = np.random.default_rng(6)
    g = F.FrameGraph()
    for i in range(1, 300):
        g.add_transition(f"f{int(rng.integers(0, i))}", f"f{i}",
                         Rotation.random(random_state=i).as_matrix(),
                         sigma_arcsec=tuple(rng.uniform(2, 30, 3)))
    g.add_transition("f0", "x", np.eye(3))  # an exact edge: no residual
    fast = g.edge_residuals()
    assert not g._fused_cache, "a tree's residuals ran the fusion"
    monkeypatch.setattr(F.FrameGraph, "_is_tree", lambda self, k: False)
    g._changed()
    ref = g.edge_residuals()
    assert len(fast) == 299
    assert_same_residuals(fast, ref, tol=1e-8)


@pytest.mark.parametrize("seed, local, exact_every", [(7, False, 0), (8, True, 6)])
def test_sparse_fusion_with_fill_reducing_order_matches_dense(monkeypatch, seed, local,
                                                              exact_every):
    g = random_graph(120, 40, np.random.default_rng(seed), exact_every=exact_every, local=local)
    pairs = [("f0", "f60"), ("f5", "f119"), ("f30", "f31")]

    def lookups():
        g._changed()
        return [g.transition(a, b) for a, b in pairs], g.fusion_stats("f0")

    with monkeypatch.context() as mp:
        mp.setattr(F, "DENSE_MAX_CLUSTERS", 20)
        sparse, st_s = lookups()
        assert isinstance(g._fused(0)._lu, F._SymmetricLU)
    with monkeypatch.context() as mp:
        mp.setattr(F, "DENSE_MAX_CLUSTERS", 10**6)
        dense, st_d = lookups()
        assert g._fused(0)._lu is None
    for s, d in zip(sparse, dense, strict=True):
        ang = np.linalg.norm(F._log(s.matrix.T @ d.matrix)) / ARCSEC
        assert ang < 1e-6
        cs, cd = s.cov_in(s.src), d.cov_in(d.src)
        assert np.abs(cs - cd).max() <= 1e-7 * np.abs(cd).max()
    assert abs(st_s.chi2 - st_d.chi2) <= 1e-8 * st_d.chi2 and st_s.dof == st_d.dof


def test_symmetric_lu_solves_like_a_dense_solve():
    from scipy.sparse import csc_matrix
    rng = np.random.default_rng(9)
    n = 30
    a = rng.normal(size=(3 * n, 3 * n)) * (rng.random((3 * n, 3 * n)) < 0.05)
    h = a @ a.T + np.eye(3 * n)
    hc = csc_matrix(h)
    rows, cols, _ = selinv.block_pattern(hc, n)
    order = F._fill_order(n, rows[rows != cols], cols[rows != cols])
    perm = (3 * order[:, None] + np.arange(3)).ravel()
    lu = F._SymmetricLU(hc, perm)
    hp = csc_matrix(h[np.ix_(perm, perm)])  # given already permuted: the same solves
    np.testing.assert_array_equal(F._SymmetricLU(hp, perm, permuted=True).solve(np.eye(3 * n)),
                                  lu.solve(np.eye(3 * n)))
    b = rng.normal(size=(3 * n, 4))
    np.testing.assert_allclose(lu.solve(b), np.linalg.solve(h, b), rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(lu.solve(b[:, 0]), np.linalg.solve(h, b[:, 0]), rtol=1e-9,
                               atol=1e-12)


def chain_lu(n, rng):
    """``(H, _SymmetricLU)`` of a chain of ``n`` 3x3 blocks with random SPD couplings."""
    from scipy.sparse import csc_matrix
    h = np.zeros((3 * n, 3 * n))
    for i in range(n - 1):
        a = rng.normal(size=(3, 6))
        w = a.T @ a + 0.1 * np.eye(6)
        idx = np.r_[3 * i:3 * i + 6]
        h[np.ix_(idx, idx)] += w
    h += np.eye(3 * n)
    perm = (3 * F._fill_order(n, np.arange(n - 1), np.arange(1, n))[:, None]
            + np.arange(3)).ravel()
    return h, F._SymmetricLU(csc_matrix(h), perm)


def test_symmetric_lu_quad_form_over_the_reach_is_the_dense_one(monkeypatch):
    """``u^T H^-1 u`` of a look-up (two blocks of u non-zero) by forward substitution over the
    elimination-tree ancestors only equals the dense inverse's; a reach above REACH_MAX (and
    the deep tree of a long chain) solves in full, with the same result."""
    rng = np.random.default_rng(13)
    n = 400
    h, lu = chain_lu(n, rng)
    inv = np.linalg.inv(h)
    solves = []
    real = lu.solve
    monkeypatch.setattr(lu, "solve", lambda b: solves.append(1) or real(b))

    def check(i, j):
        u = np.zeros((3 * n, 3))
        u[3 * i:3 * i + 3] += np.eye(3)
        u[3 * j:3 * j + 3] -= Rotation.random(random_state=i).as_matrix()
        ref = u.T @ inv @ u
        np.testing.assert_allclose(lu.quad(u), ref, rtol=1e-10, atol=1e-14 * np.abs(ref).max())

    pairs = [(0, 399), (17, 18), (200, 3), (5, 5)] + [tuple(rng.integers(0, n, 2))
                                                     for _ in range(20)]
    for i, j in pairs:
        check(i, j)
    # the first look-up solves; of the others, those near the root (the chain's middle, in
    # minimum-degree order) take the reach, those deep at the ends a full solve
    assert 1 < len(solves) < len(pairs) - 4
    assert 0 < max(lu._etree()[1]) <= F.REACH_MAX
    monkeypatch.setattr(F, "REACH_MAX", 6)
    del solves[:]
    for i, j in pairs:
        check(i, j)
    assert len(solves) == len(pairs)
    assert np.all(lu.quad(np.zeros((3 * n, 2))) == 0.0)


def test_exp_batch_is_scipys_rotation_from_rotvec():
    rng = np.random.default_rng(10)
    for scale in (0.0, 1e-9, 1e-5, 3e-3, 0.2, 2.0, 3.1):
        v = rng.normal(size=(200, 3)) * scale
        np.testing.assert_allclose(F._exp_batch(v), Rotation.from_rotvec(v).as_matrix(),
                                   atol=5e-15, rtol=0)
    v = np.vstack([rng.normal(size=(3, 3)) * 1e-6, rng.normal(size=(3, 3))])  # mixed sizes
    np.testing.assert_allclose(F._exp_batch(v), Rotation.from_rotvec(v).as_matrix(), atol=5e-15)


def session_groups_graph(n_sessions, per, rng):
    """:func:`graph_helpers.session_groups_graph` with loops every 5th session, and two edges
    outside any group: f1 -> lone -> f7, consistent with the truth."""
    g, truth, _ = groups_graph(F, n_sessions, per, rng, back=5)
    g.add_transition("f1", "lone", np.eye(3), sigma_arcsec=3.0)
    g.add_transition("lone", "f7", truth[7].T @ truth[1], sigma_arcsec=3.0)
    return g


def test_sparse_correlated_fusion_matches_the_dense_one(monkeypatch):
    g = session_groups_graph(30, 5, np.random.default_rng(12))
    pairs = [("f0", "f75"), ("f3", "f149"), ("f12", "lone")]

    def run():
        g._changed()
        return ([g.transition(a, b) for a, b in pairs], g.fusion_stats("f0"),
                g.edge_residuals())

    with monkeypatch.context() as mp:
        mp.setattr(F, "DENSE_MAX_CLUSTERS", 20)
        sparse, st_s, res_s = run()
        sol = g._fused(0)
        assert sol.correlated and isinstance(sol._lu, F._SymmetricLU) and sol._h is None
    with monkeypatch.context() as mp:
        mp.setattr(F, "DENSE_MAX_CLUSTERS", 10**6)
        dense, st_d, res_d = run()
        assert g._fused(0).correlated and g._fused(0)._lu is None
    for s, d in zip(sparse, dense, strict=True):
        assert np.linalg.norm(F._log(s.matrix.T @ d.matrix)) / ARCSEC < 1e-6
        cs, cd = s.cov_in(s.src), d.cov_in(d.src)
        assert np.abs(cs - cd).max() <= 1e-7 * np.abs(cd).max()
    assert abs(st_s.chi2 - st_d.chi2) <= 1e-8 * st_d.chi2 and st_s.dof == st_d.dof > 0
    assert_same_residuals(res_s, res_d)
    assert any(r.dof == 3 for r in res_s)
    # an edge leaving its group: the kept inverse of the group's covariance is dropped
    gid = g._edge_group[0]
    g._group_weights([gid])
    assert gid in g._group_w
    g.remove_edge(0)
    assert gid not in g._group_w


def test_closed_form_3x3_inverses_match_lapack():
    """The batched closed forms used by the residuals (``L^-1`` of a Cholesky factor) and the
    selected inversion (symmetric inverse by cofactors) equal numpy's LAPACK results."""
    rng = np.random.default_rng(14)
    q = Rotation.random(500, random_state=15).as_matrix()
    sig = (rng.uniform(0.5, 300.0, size=(500, 3)) * ARCSEC) ** 2  # anisotropic, to 6e5:1
    c = q @ (sig[:, :, None] * np.eye(3)) @ q.transpose(0, 2, 1)
    c = 0.5 * (c + c.transpose(0, 2, 1))
    ref = np.linalg.inv(np.linalg.cholesky(c))
    np.testing.assert_allclose(F._inv_chol3(c), ref, rtol=1e-9, atol=1e-12 * np.abs(ref).max())
    inv = np.linalg.inv(c)
    np.testing.assert_allclose(selinv._inv3_sym(c), inv, rtol=1e-8,
                               atol=1e-11 * np.abs(inv).max())
