"""The lean dense fusion of small components (core/fusion_small.py) against the general solver
(core.frames._FusedSolution, the same Gauss-Newton) and against an independent maximum-
likelihood computation (scipy's least_squares on whitened scipy Rotation residuals, covariance
from its finite-difference Jacobian at the optimum)."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from staralign.core import frames as F
from staralign.core import fusion_small as S
from staralign.core.rotations import ARCSEC


def rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def ang(m1, m2):
    """Angle (rad) between two rotation matrices."""
    return float(np.linalg.norm(Rotation.from_matrix(m1.T @ m2).as_rotvec()))


def random_graph(rng, n, extra, noise_arcsec=30.0, parallel=0, dst_every=3, big=0.0,
                 exact=0):
    """A connected graph of ``n`` frames: a spanning chain, ``extra`` random chords and
    ``parallel`` repeated edges; anisotropic correlated covariances (some given in dst axes);
    measurements of true attitudes with errors drawn from them (``big`` rad more on a few);
    every ``exact``-th edge (if any) exact, its matrix the truth."""
    truth = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    pairs = [(i, i + 1) for i in range(n - 1)]
    pairs += [tuple(int(v) for v in rng.choice(n, 2, replace=False)) for _ in range(extra)]
    pairs += [pairs[int(rng.integers(len(pairs)))][::-1] for _ in range(parallel)]
    g = F.FrameGraph()
    for k, (a, b) in enumerate(pairs):
        q = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        c = q @ np.diag((rng.uniform(0.1, 1.0, 3) * noise_arcsec * ARCSEC) ** 2) @ q.T
        err = rng.multivariate_normal(np.zeros(3), c)
        if big and k % 3 == 0:
            err = err + rng.normal(size=3) * big
        m = truth[b].T @ truth[a] @ Rotation.from_rotvec(err).as_matrix()
        if exact and k % exact == 0:
            g.add_transition(f"f{a}", f"f{b}", truth[b].T @ truth[a])
        elif k % dst_every == 0:
            g.add_transition(f"f{a}", f"f{b}", m, cov=m @ c @ m.T, axes=f"f{b}")
        else:
            g.add_transition(f"f{a}", f"f{b}", m, cov=c)
    return g


def fused0(g):
    """The cached solution of the component of ``f0`` (components listed first, as the graph's
    public methods do)."""
    return g._fused(g._components()["f0"])


def both(g):
    """(small, general) solutions of component 0, each computed afresh."""
    g._changed()
    small = fused0(g)
    frames, ids = g._comp_frames[0], g._component_edges(0)
    assert isinstance(small, S.SmallFusion)
    return small, F._FusedSolution(g, frames, ids)


def assert_same(small, general, pairs, est_tol=1e-10, cov_tol=1e-7):
    """Same results: both stop one tiny step from the optimum, from spanning trees that may
    differ (the covariance comes from the factor at that last linearisation point)."""
    for a, b in pairs:
        ts, tg = small.transition(a, b), general.transition(a, b)
        assert ts.src == tg.src and ts.dst == tg.dst and ts.axes == tg.axes == a
        assert dict(ts.provenance) == dict(tg.provenance)
        assert ang(ts.matrix, tg.matrix) < est_tol
        cg = tg.cov_in(a)
        if np.any(cg):
            assert rel(ts.cov_in(a), cg) < cov_tol
        else:  # both ends in one rigid cluster
            assert not np.any(ts.cov_in(a))
    assert abs(small.iterations - general.iterations) <= 1
    assert small.converged and general.converged
    assert (small.dof, small.n_exact, small.n_edges, small.notes) \
        == (general.dof, general.n_exact, general.n_edges, general.notes)
    assert small.exact_misclosures == general.exact_misclosures
    assert small.chi2 == pytest.approx(general.chi2, rel=1e-6, abs=1e-9)
    rs, fs, cs = small.edge_fit()
    rg, fg, cg = general.edge_fit()
    np.testing.assert_allclose(rs, rg, rtol=0, atol=est_tol)
    np.testing.assert_allclose(fs, fg, rtol=0, atol=cov_tol * np.abs(fg).max())
    np.testing.assert_array_equal(cs, cg)
    for f in small.frames:
        assert ang(small.att[f], general.att[f]) < est_tol


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 14), extra=st.integers(0, 12),
       parallel=st.integers(0, 3), noise=st.sampled_from([0.5, 5.0, 30.0, 300.0]),
       exact=st.sampled_from([0, 0, 2, 3, 5]))
def test_small_path_equals_the_general_one_on_random_graphs(seed, n, extra, parallel, noise,
                                                            exact):
    rng = np.random.default_rng(seed)
    g = random_graph(rng, n, extra, noise, parallel, exact=exact)
    if all(e.cov_src is None for e in g.edges()):
        return  # nothing uncertain to fuse: the general path's business
    small, general = both(g)
    pairs = [("f0", f"f{n - 1}"), (f"f{n // 2}", "f0"), (f"f{n - 1}", f"f{n // 2}")]
    assert_same(small, general, [(a, b) for a, b in pairs if a != b])


@pytest.mark.parametrize("big", [0.05, 0.5])
def test_large_residuals_take_the_general_log_and_exp(big):
    """Misclosures beyond 0.01 rad: the series are not used (log, Jr^-1, exp of scipy-exact
    formulas), still the general solver's result, over more iterations."""
    g = random_graph(np.random.default_rng(3), 8, 6, big=big)
    small, general = both(g)
    assert small.iterations >= 3
    assert_same(small, general, [("f0", "f5"), ("f3", "f7")], est_tol=1e-11, cov_tol=1e-8)


def test_medium_component_batches_the_initial_composition():
    g = random_graph(np.random.default_rng(4), 60, 30)
    small, general = both(g)
    assert 60 > S._SEQ_MAX
    assert_same(small, general, [("f0", "f59"), ("f17", "f42")], est_tol=1e-11)


def test_agrees_with_an_independent_least_squares():
    """ML over the attitudes with scipy's least_squares (whitened residuals Log(M^T A_d^T A_s)
    in scipy Rotation, attitudes as rotation vectors, frame 0 fixed); covariance of
    M[b <- a] from the finite-difference Jacobian at the optimum (right perturbations)."""
    rng = np.random.default_rng(7)
    n = 6
    g = random_graph(rng, n, 5)
    edges = g.edges()
    idx = {f"f{k}": k for k in range(n)}
    wl = [np.linalg.cholesky(np.linalg.inv(e.cov_src)).T for e in edges]  # L^T, W = L L^T

    def attitudes(z, base):
        return [base[0]] + [base[k] @ Rotation.from_rotvec(z[3 * k - 3:3 * k]).as_matrix()
                            for k in range(1, n)]

    def resid(z, base):
        a = attitudes(z, base)
        return np.concatenate([
            w @ Rotation.from_matrix(e.matrix.T @ a[idx[e.dst]].T @ a[idx[e.src]]).as_rotvec()
            for e, w in zip(edges, wl, strict=True)])

    base = [np.eye(3)] + [np.array(g.transition("f0", f"f{k}", path=[f"f{j}" for j in
                                                                     range(k + 1)]).matrix.T)
                          for k in range(1, n)]
    sol = least_squares(resid, np.zeros(3 * n - 3), args=(base,), xtol=1e-15, ftol=1e-15,
                        gtol=1e-15, method="lm")
    att = attitudes(sol.x, base)
    jac = least_squares(resid, np.zeros(3 * n - 3), args=(att,), max_nfev=1,
                        method="lm").jac  # the Jacobian at the optimum, re-linearised there
    cov = np.linalg.inv(jac.T @ jac)
    g._changed()
    assert isinstance(fused0(g), S.SmallFusion)
    for a, b in (("f0", "f3"), ("f2", "f5"), ("f4", "f1")):
        t = g.transition(a, b)
        p = att[idx[b]].T @ att[idx[a]]
        assert ang(t.matrix, p) < 1e-10
        u = np.zeros((3, 3 * n - 3))  # d_a = delta_a - p^T delta_b
        if idx[a]:
            u[:, 3 * idx[a] - 3:3 * idx[a]] = np.eye(3)
        if idx[b]:
            u[:, 3 * idx[b] - 3:3 * idx[b]] = -p.T
        assert rel(t.cov_in(a), u @ cov @ u.T) < 1e-5  # finite differences


def test_fusion_stats_and_edge_residuals_through_the_graph():
    g = random_graph(np.random.default_rng(11), 7, 5)
    g._changed()
    st_small, res_small = g.fusion_stats("f0"), g.edge_residuals()
    assert isinstance(fused0(g), S.SmallFusion)
    ref = F._FusedSolution(g, g._comp_frames[0], g._component_edges(0))
    assert st_small.chi2 == pytest.approx(ref.chi2, rel=1e-10)
    assert (st_small.dof, st_small.iterations, st_small.n_edges, st_small.n_exact_edges) \
        == (ref.dof, ref.iterations, ref.n_edges, 0)
    g._changed()
    g._fused_cache[0] = ref  # the general path's residuals
    res_ref = g.edge_residuals()
    for a, b in zip(res_small, res_ref, strict=True):
        assert a.edge == b.edge and a.dof == b.dof
        np.testing.assert_allclose(a.residual_arcsec, b.residual_arcsec, atol=1e-9)
        assert a.chi2 == pytest.approx(b.chi2, rel=1e-8, abs=1e-12)
        np.testing.assert_allclose(a.redundancy, b.redundancy, atol=1e-9)


def test_exact_edges_rigid_clusters_and_an_exact_loop_that_does_not_close():
    """Exact edges make rigid clusters (one attitude each); an uncertain edge inside a cluster
    adds nothing but its residual; an exact loop that does not close keeps a spanning tree of
    exact edges and says so: all as the general solver."""
    rng = np.random.default_rng(19)
    g = random_graph(rng, 9, 6, exact=4)
    ex = next(e for e in g.edges() if e.cov_src is None)
    g.add_transition(ex.src, ex.dst, ex.matrix @ Rotation.from_rotvec([2e-5, -1e-5, 0]
                                                                      ).as_matrix(),
                     sigma_arcsec=5.0)  # inside the cluster
    g.add_transition(ex.dst, ex.src, (ex.matrix @ Rotation.from_rotvec([3e-6, 0, 0]
                                                                      ).as_matrix()).T)
    # ^ exact, parallel to ex: a loop of exact edges that does not close
    small, general = both(g)
    assert small.n_exact == general.n_exact >= 3 and small.n_clusters == general.n_clusters
    assert small.exact_misclosures and any("does not close" in n for n in small.notes)
    inside = (ex.src, ex.dst)
    assert small.cl_of[inside[0]] == small.cl_of[inside[1]]
    assert_same(small, general, [("f0", "f8"), ("f3", "f6"), inside, ("f5", "f1")])
    r, fit, _ = small.edge_fit()
    k = small.unc_edges.index(g.edges()[-2])  # the edge inside the cluster: nothing fitted
    assert not np.any(fit[k]) and np.linalg.norm(r[k]) > 1e-5


def test_correlated_groups_large_components_and_all_exact_take_the_general_path(
        monkeypatch):
    rng = np.random.default_rng(13)
    h = random_graph(rng, 5, 3)
    m = h.transition("f0", "f2").matrix
    h.add_group([("f0", "y", np.eye(3)), ("y", "f2", m)],
                np.eye(6) * (3 * ARCSEC) ** 2 + 0.5 * (3 * ARCSEC) ** 2)
    assert type(fused0(h)) is F._FusedSolution
    big = random_graph(rng, S.SMALL_MAX_FRAMES + 1, 5)
    assert type(fused0(big)) is F._FusedSolution
    rigid = random_graph(rng, 4, 2, exact=1)
    assert type(fused0(rigid)) is F._FusedSolution
    small = random_graph(rng, 6, 3, exact=3)
    monkeypatch.setattr(F, "DENSE_MAX_CLUSTERS", 4)  # the sparse path forced
    assert type(fused0(small)) is F._FusedSolution
    monkeypatch.undo()
    small._changed()
    assert type(fused0(small)) is S.SmallFusion


def test_quaternion_exp_is_scipys():
    rng = np.random.default_rng(17)
    for scale in (1e-6, 1e-4, 3e-3):
        d = rng.normal(size=(20, 3)) * scale
        d = d[np.linalg.norm(d, axis=1) < S._SMALL]
        cs = ((d * d).sum(axis=1)[:, None] ** S._POW2) @ S._HALF_ANGLE
        q = np.concatenate((cs[:, :1], d * cs[:, 1:]), axis=1)
        r = ((q[:, :, None] * q[:, None, :]).reshape(-1, 16) @ S._QUAT_R).reshape(-1, 3, 3)
        np.testing.assert_allclose(r, Rotation.from_rotvec(-d).as_matrix(), rtol=0, atol=4e-16)


def tiny_and_numpy(g):
    """(TinyFusion, SmallFusion) of component 0 of ``g``, each computed afresh."""
    g._changed()
    k = g._components()["f0"]
    frames = g._comp_frames[k]
    edges = [g._edges[i] for i in g._component_edges(k)]
    return S.TinyFusion.solve(frames, edges), S.SmallFusion(frames, edges)


def assert_tiny_is_small(tiny, small, pairs):
    """The same Gauss-Newton (tree, steps, stopping rule): equal to round-off."""
    assert type(tiny) is S.TinyFusion
    assert (tiny.iterations, tiny.converged, tiny.dof, tiny.n_edges, tiny.n_exact,
            tiny.n_clusters, tiny.nv, tiny.notes, tiny.exact_misclosures, tiny.cl_of) \
        == (small.iterations, small.converged, small.dof, small.n_edges, small.n_exact,
            small.n_clusters, small.nv, small.notes, small.exact_misclosures, small.cl_of)
    np.testing.assert_allclose(tiny.x, small.x, rtol=0, atol=1e-14)
    for a, b in pairs:
        tt, ts = tiny.transition(a, b), small.transition(a, b)
        assert (tt.src, tt.dst, tt.axes) == (ts.src, ts.dst, ts.axes) == (a, b, a)
        assert dict(tt.provenance) == dict(ts.provenance)
        np.testing.assert_allclose(tt.matrix, ts.matrix, rtol=0, atol=1e-14)
        assert rel(tt.cov_in(a), ts.cov_in(a)) < 1e-10
        np.testing.assert_array_equal(tt.cov, tt.cov.T)
    # residuals to round-off in rad (relative ~1e-9 at 0.01 arcsec of noise)
    assert tiny.chi2 == pytest.approx(small.chi2, rel=1e-6, abs=1e-12)
    (rt, ft, ct), (rs, fs, cs) = tiny.edge_fit(), small.edge_fit()
    np.testing.assert_allclose(rt, rs, rtol=0, atol=1e-14)
    np.testing.assert_allclose(ft, fs, rtol=0, atol=1e-9 * np.abs(fs).max())
    np.testing.assert_array_equal(ct, cs)
    for f in small.frames:
        assert ang(tiny.att[f], small.att[f]) < 1e-14


def linearisation_residuals(small):
    """Largest residual angle (rad) at each of the numpy path's linearisation points: its
    residuals after 1, 2, ... iterations (the spanning-tree start, then after each update)."""
    keep = F.GN_MAX_ITER
    out = []
    try:
        for k in range(1, small.iterations + 1):
            F.GN_MAX_ITER = k
            r = S.SmallFusion(small.frames, small.unc_edges)._r
            out.append(float(np.linalg.norm(r, axis=1).max()))
    finally:
        F.GN_MAX_ITER = keep
    return out


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, S.TINY_MAX_FRAMES),
       extra=st.integers(0, 4), parallel=st.integers(0, 2),
       noise=st.sampled_from([0.01, 0.5, 5.0, 30.0, 300.0, 3000.0]),
       dst_every=st.sampled_from([1, 2, 3, 100]))
def test_tiny_path_equals_the_numpy_small_path_on_random_graphs(seed, n, extra, parallel,
                                                                 noise, dst_every):
    """Python floats against the numpy arrays of SmallFusion, and the graph's choice of path:
    TinyFusion whenever a component with loops is within its limits and its misclosures within
    the series' range, else SmallFusion."""
    g = random_graph(np.random.default_rng(seed), n, extra, noise, parallel, dst_every)
    tiny, small = tiny_and_numpy(g)
    ne = len(g.edges())
    fused = fused0(g)  # a tree (no loop) is composed, not fused, unless solver="gauss-newton"
    if tiny is None:  # a residual beyond the series (0.01 rad) at a linearisation point
        assert noise >= 300.0 and type(fused) is S.SmallFusion
        assert max(linearisation_residuals(small)) > S._SMALL
        return
    assert type(fused) is (S.TinyFusion if ne <= S.TINY_MAX_EDGES else S.SmallFusion)
    if g._is_tree(0):
        t = g.transition("f0", f"f{n - 1}")
        assert t.provenance["method"] == "tree"
        np.testing.assert_allclose(t.matrix, tiny.transition("f0", f"f{n - 1}").matrix,
                                   rtol=0, atol=1e-14)
    pairs = [("f0", f"f{n - 1}"), (f"f{n // 2}", "f0"), (f"f{n - 1}", f"f{n // 2}")]
    pairs = [(a, b) for a, b in pairs if a != b]
    assert_tiny_is_small(tiny, small, pairs)
    assert_same(tiny, F._FusedSolution(g, small.frames, g._component_edges(0)), pairs)


def test_tiny_path_gives_way_to_large_misclosures_and_large_components():
    """A misclosure beyond 0.01 rad (the log and Jr^-1 series' range): no TinyFusion, the
    numpy path with the general formulas; past 8 frames or 12 edges: the numpy path."""
    g = random_graph(np.random.default_rng(3), 5, 3, big=0.05)
    tiny, small = tiny_and_numpy(g)
    assert tiny is None and type(fused0(g)) is S.SmallFusion and small.iterations >= 3
    wide = random_graph(np.random.default_rng(5), S.TINY_MAX_FRAMES + 1, 2)
    assert type(fused0(wide)) is S.SmallFusion
    tiny, small = tiny_and_numpy(wide)  # the arithmetic itself still holds there
    assert_tiny_is_small(tiny, small, [("f0", "f8"), ("f3", "f6")])
    dense = random_graph(np.random.default_rng(6), 6, S.TINY_MAX_EDGES - 5 + 1)
    assert len(dense.edges()) == S.TINY_MAX_EDGES + 1
    assert type(fused0(dense)) is S.SmallFusion
    fits = random_graph(np.random.default_rng(6), 6, S.TINY_MAX_EDGES - 5)
    assert type(fused0(fits)) is S.TinyFusion


def test_tiny_path_near_the_series_edge_and_non_convergence_as_the_numpy_path(monkeypatch):
    """A 0.0095 rad misclosure between two parallel edges, the spanning tree through the
    imprecise one: a first update of ~0.0095 rad (the series' edge); an iteration cap reached:
    the same flag and note as the numpy path."""
    a = Rotation.random(random_state=1).as_matrix()
    g = F.FrameGraph()
    g.add_transition("f0", "f1", a @ Rotation.from_rotvec([0.0095, 0, 0]).as_matrix(),
                     sigma_arcsec=(1e3, 2e3, 1e3))
    g.add_transition("f0", "f1", a, sigma_arcsec=(1.0, 2.0, 3.0))
    g.add_transition("f1", "f2", Rotation.random(random_state=2).as_matrix(), sigma_arcsec=3.0)
    tiny, small = tiny_and_numpy(g)
    assert ang(tiny.x[1], a.T) < 1e-5  # moved by ~0.0095 rad from its start
    assert_tiny_is_small(tiny, small, [("f0", "f1"), ("f2", "f0")])
    monkeypatch.setattr(F, "GN_MAX_ITER", 1)
    h = random_graph(np.random.default_rng(8), 4, 2, noise_arcsec=300.0)
    tiny, small = tiny_and_numpy(h)
    assert not small.converged and small.notes
    assert_tiny_is_small(tiny, small, [("f0", "f3")])


def test_tiny_helpers_against_numpy_and_scipy():
    """The 3x3 arithmetic of TinyFusion on flat tuples: products, the inverse of a covariance,
    exp of both regimes (series below 0.01 rad, Rodrigues beyond, up to pi)."""
    rng = np.random.default_rng(23)
    for _ in range(50):
        a, b = rng.normal(size=(2, 3, 3))
        ta, tb = tuple(a.ravel()), tuple(b.ravel())
        np.testing.assert_allclose(S._tiny_mul(ta, tb), (a @ b).ravel(), atol=1e-14)
        np.testing.assert_allclose(S._tiny_mul_t(ta, tb), (a @ b.T).ravel(), atol=1e-14)
        np.testing.assert_allclose(S._tiny_tmul(ta, tb), (a.T @ b).ravel(), atol=1e-14)
        q = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        c = q @ np.diag(10.0 ** rng.uniform(-12, -8, 3)) @ q.T  # 0.2-200 arcsec
        c = 0.5 * (c + c.T)
        w = np.linalg.inv(c)
        got = S._tiny_inv_sym(c.tolist())
        np.testing.assert_allclose(got, w[[0, 0, 0, 1, 1, 2], [0, 1, 2, 1, 2, 2]],
                                   rtol=0, atol=1e-11 * np.abs(w).max())
    for angle in (0.0, 1e-9, 1e-5, 3e-3, 0.0099, 0.0101, 0.3, 2.0, np.pi - 1e-6):
        u = rng.normal(size=3)
        u *= angle / np.linalg.norm(u)
        np.testing.assert_allclose(S._tiny_exp_neg(*u), Rotation.from_rotvec(-u).as_matrix()
                                   .ravel(), rtol=0, atol=4e-16)


def test_tiny_path_through_the_graph_equals_the_general_solver():
    """A 4-frame loop with a chord through FrameGraph.transition (TinyFusion) against the
    general solver's dense Gauss-Newton (its own spanning tree and code)."""
    g = random_graph(np.random.default_rng(21), 4, 1)
    g._changed()
    assert type(fused0(g)) is S.TinyFusion
    general = F._FusedSolution(g, g._comp_frames[0], g._component_edges(0))
    for a, b in (("f0", "f2"), ("f3", "f1"), ("f1", "f0")):
        t, tg = g.transition(a, b), general.transition(a, b)
        assert ang(t.matrix, tg.matrix) < 1e-10
        assert rel(t.cov_in(a), tg.cov_in(a)) < 1e-7
