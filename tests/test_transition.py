"""Tests of staralign.core.transition against independent computations.

References: explicit matrices (the worked example of docs/conventions.md), Monte Carlo
sampling of the error model ``M_true = M @ exp([d_src]x)`` for the covariance transforms and
the chain, and quaternion algebra (not rotation vectors) for the error helper.
"""
from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from staralign.core.rotations import RotationMatrixError
from staralign.core.transition import (
    Transition,
    TransitionError,
    rotation_error,
    rotation_error_arcsec,
)

AS = math.pi / 180.0 / 3600.0  # independent of the package's constant

M_CUBE_INT = np.array([[0, 1, 0], [-1, 0, 0], [0, 0, 1]], float)
M_BODY_CUBE = np.array([[1, 0, 0], [0, 0, 1], [0, -1, 0]], float)


def rot(rv):
    return Rotation.from_rotvec(np.asarray(rv, float)).as_matrix()


def random_cov(rng, scale=5 * AS):
    a = rng.normal(size=(3, 3)) * scale
    return a @ a.T + np.eye(3) * scale**2 * 0.1


def sample_errors(t: Transition, n, rng, frame):
    """Monte Carlo: draw d_src ~ N(0, C_src) by the definition, build M_true, then measure the
    error in ``frame``'s axes by the definition of that frame (matrix products, no helper)."""
    d = rng.multivariate_normal(np.zeros(3), t.cov_in(t.src), size=n)
    m_true = t.matrix @ Rotation.from_rotvec(d).as_matrix()  # (n, 3, 3)
    if frame == t.dst:
        return Rotation.from_matrix(m_true @ t.matrix.T).as_rotvec()
    return Rotation.from_matrix(t.matrix.T @ m_true).as_rotvec()


def test_worked_example_covariance_in_body_axes():
    m = M_BODY_CUBE @ M_CUBE_INT
    t = Transition("int", "body", m, np.diag([1.0, 1.0, 4.0]) * AS**2)
    assert t.axes == "int"
    # docs/conventions.md: diag(1, 1, 4) arcsec^2 in int axes is diag(1, 4, 1) in body axes
    assert np.allclose(t.cov_in("body") / AS**2, np.diag([1.0, 4.0, 1.0]))
    assert np.allclose(t.sigma_arcsec("body"), [1.0, 2.0, 1.0])
    assert np.allclose(t.sigma_arcsec(), [1.0, 1.0, 2.0])
    d, r = t.direction_roll_arcsec()
    assert d == pytest.approx(1.0) and r == pytest.approx(2.0)


def test_cov_transform_matches_monte_carlo():
    rng = np.random.default_rng(3)
    m = rot([0.3, -1.1, 2.0])
    c = random_cov(rng)
    t = Transition("a", "b", m, c)
    samples = sample_errors(t, 20000, rng, "b")
    mc = np.cov(samples.T)
    # 20000 samples: relative error of a covariance entry ~ 1-2 %
    assert np.allclose(t.cov_in("b"), mc, rtol=0.0, atol=0.05 * np.max(np.abs(mc)))
    assert not np.allclose(t.cov_in("a"), mc, atol=0.05 * np.max(np.abs(mc)))


def test_in_axes_round_trip_and_same_uncertainty():
    rng = np.random.default_rng(4)
    c = random_cov(rng)
    t = Transition("a", "b", rot([0.5, 0.2, -0.7]), c)
    u = t.in_axes("b")
    assert u.axes == "b" and u.src == "a" and u.dst == "b"
    assert np.allclose(u.cov, t.matrix @ c @ t.matrix.T)
    assert np.allclose(u.cov_in("a"), c, atol=1e-25)
    assert np.allclose(u.sigma_arcsec("a"), t.sigma_arcsec("a"))
    assert t.in_axes("a") is t
    with pytest.raises(TransitionError, match="not an end"):
        t.cov_in("c")
    with pytest.raises(TransitionError, match="not one of its ends"):
        Transition("a", "b", np.eye(3), c, axes="c")


def test_inverse_matrix_and_error_distribution():
    rng = np.random.default_rng(5)
    c = random_cov(rng)
    t = Transition("a", "b", rot([1.0, 0.1, 0.4]), c)
    inv = t.inverse()
    assert (inv.src, inv.dst) == ("b", "a")
    assert np.allclose(inv.matrix @ t.matrix, np.eye(3))
    # Monte Carlo: error of the inverse in its src (b) axes, from samples of t's true matrix
    d = rng.multivariate_normal(np.zeros(3), c, size=20000)
    m_true_inv = np.transpose(t.matrix @ Rotation.from_rotvec(d).as_matrix(), (0, 2, 1))
    e = Rotation.from_matrix(inv.matrix.T @ m_true_inv).as_rotvec()
    mc = np.cov(e.T)
    assert np.allclose(inv.cov_in("b"), mc, atol=0.05 * np.max(np.abs(mc)))


def test_chain_matches_explicit_product_and_monte_carlo():
    rng = np.random.default_rng(6)
    c1, c2 = random_cov(rng), random_cov(rng, 8 * AS)
    t1 = Transition("i", "j", rot([0.2, 0.9, -0.3]), c1)
    t2 = Transition("j", "k", rot([-1.2, 0.4, 0.8]), c2, axes="j")
    t = t1.then(t2)
    assert (t.src, t.dst, t.axes) == ("i", "k", "i")
    assert np.allclose(t.matrix, t2.matrix @ t1.matrix)
    assert (t2 @ t1).matrix.tolist() == t.matrix.tolist()
    # Monte Carlo with independent link errors (each in its own src axes)
    n = 20000
    d1 = rng.multivariate_normal(np.zeros(3), c1, size=n)
    d2 = rng.multivariate_normal(np.zeros(3), c2, size=n)
    true1 = t1.matrix @ Rotation.from_rotvec(d1).as_matrix()
    true2 = t2.matrix @ Rotation.from_rotvec(d2).as_matrix()
    e = Rotation.from_matrix(t.matrix.T @ true2 @ true1).as_rotvec()
    mc = np.cov(e.T)
    assert np.allclose(t.cov_in("i"), mc, atol=0.05 * np.max(np.abs(mc)))
    # the second link's covariance given in dst (k) axes gives the same chain
    t2k = t2.in_axes("k")
    assert np.allclose(t1.then(t2k).cov, t.cov, atol=1e-25)
    with pytest.raises(TransitionError, match="cannot chain"):
        t2.then(t1.inverse().inverse())


def test_exact_chain_stays_exact():
    t = Transition("int", "cube", M_CUBE_INT).then(Transition("cube", "body", M_BODY_CUBE))
    assert t.exact and t.cov is None
    assert np.allclose(t.matrix, [[0, 1, 0], [0, 0, 1], [1, 0, 0]])
    assert np.array_equal(t.cov_in("body"), np.zeros((3, 3)))


def test_rotation_error_against_quaternion_algebra():
    rng = np.random.default_rng(7)
    m = rot(rng.normal(size=3))
    d_src = np.array([3.0, -2.0, 5.0]) * AS
    truth = m @ rot(d_src)
    assert np.allclose(rotation_error(m, truth), d_src, atol=1e-12)
    assert np.allclose(rotation_error_arcsec(m, truth), [3.0, -2.0, 5.0], atol=1e-6)
    # dst axes by quaternions: q_err = q_truth * conj(q_m); small angle = 2 * vector part
    q = (Rotation.from_matrix(truth) * Rotation.from_matrix(m).inv()).as_quat()
    q = q if q[3] >= 0 else -q
    assert np.allclose(rotation_error(m, truth, "dst"), 2 * q[:3], atol=1e-12)
    assert np.allclose(rotation_error(m, truth, "dst"), m @ d_src, atol=1e-12)
    t = Transition("a", "b", m, np.eye(3) * AS**2)
    assert np.allclose(t.error_to(truth), d_src, atol=1e-12)
    assert np.allclose(t.error_to(Transition("a", "b", truth), axes="b"), m @ d_src, atol=1e-12)
    assert t.nees(truth) == pytest.approx(float(d_src @ d_src) / AS**2)
    with pytest.raises(TransitionError, match="cannot compare"):
        t.error_to(Transition("b", "a", truth))


def test_nees_in_dst_axes_is_invariant():
    rng = np.random.default_rng(8)
    c = random_cov(rng)
    t = Transition("a", "b", rot([0.1, 0.2, 0.3]), c)
    truth = t.matrix @ rot([2 * AS, -1 * AS, 4 * AS])
    assert t.in_axes("b").nees(truth) == pytest.approx(t.nees(truth), rel=1e-9)


def test_validation_and_immutability():
    with pytest.raises(RotationMatrixError, match="proper rotation"):
        Transition("a", "b", np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(RotationMatrixError, match="proper rotation"):
        Transition("a", "b", np.eye(3) * 1.01)
    with pytest.raises(RotationMatrixError, match="3x3"):
        Transition("a", "b", np.eye(2))
    with pytest.raises(TransitionError, match="covariance must be 3x3"):
        Transition("a", "b", np.eye(3), np.eye(2))
    with pytest.raises(TransitionError, match="frame id"):
        Transition("", "b", np.eye(3))
    m = rot([0.1, 0.0, 0.0])
    t = Transition("a", "b", m, np.eye(3), provenance={"op": "1"})
    m[0, 0] = 5.0  # the transition holds its own copy
    assert t.matrix[0, 0] != 5.0
    with pytest.raises(ValueError):
        t.matrix[0, 0] = 1.0
    with pytest.raises(AttributeError):
        t.src = "c"
    with pytest.raises(TypeError):
        t.provenance["op"] = "2"


def test_non_finite_entries_refused_wherever_they_are():
    for i in range(3):
        for j in range(3):
            for bad in (math.nan, math.inf):
                m = np.eye(3)
                m[i, j] = bad
                with pytest.raises(RotationMatrixError, match="NaN or infinite"):
                    Transition("a", "b", m)
                c = np.eye(3) * AS**2
                c[i, j] = bad
                with pytest.raises(TransitionError, match="NaN or infinite"):
                    Transition("a", "b", np.eye(3), c)


def test_computed_equals_the_checked_constructor():
    rng = np.random.default_rng(7)
    m = rot(rng.normal(size=3))
    c = random_cov(rng)
    c[0, 1] += 1e-3 * c[0, 0]  # slightly asymmetric, as a propagated covariance can be
    for axes in ("a", "b"):
        t = Transition("a", "b", m, c, axes, {"method": "tree"})
        u = Transition.computed("a", "b", m, c, axes, {"method": "tree"})
        assert np.array_equal(t.matrix, u.matrix) and np.array_equal(t.cov, u.cov)
        assert np.array_equal(u.cov, u.cov.T) and np.allclose(u.cov, 0.5 * (c + c.T))
        assert (u.src, u.dst, u.axes, dict(u.provenance)) == ("a", "b", axes, {"method": "tree"})
        assert not u.matrix.flags.writeable and not u.cov.flags.writeable
    assert Transition.computed("a", "b", m, None, "a", {}).exact
    m_in = m.copy()
    u = Transition.computed("a", "b", m_in, None, "a", {})
    m_in[0, 0] = 5.0
    assert u.matrix[0, 0] != 5.0


def test_json_round_trip_and_other_record_shapes():
    rng = np.random.default_rng(9)
    t = Transition("st1.internal", "st1.cube", rot([0.01, 0.02, 0.03]), random_cov(rng))
    d = json.loads(json.dumps(t.to_dict()))
    assert d["from"] == "st1.internal" and d["to"] == "st1.cube"
    assert d["cov_axes"] == "st1.internal"
    assert np.allclose(d["sigma_arcsec"], np.sqrt(np.diag(t.cov)) / AS)
    u = Transition.from_dict(d)
    assert np.array_equal(u.matrix, t.matrix) and np.array_equal(u.cov, t.cov)
    # an exported result: src/dst, covariance in "dst" axes by name
    e = {"src": "a", "dst": "b", "matrix": t.matrix.tolist(),
         "covariance_rad2": t.cov.tolist(), "covariance_axes": "dst"}
    v = Transition.from_dict(e)
    assert v.axes == "b" and np.allclose(v.cov_in("a"), t.matrix.T @ t.cov @ t.matrix)
    # a truth record has no covariance
    w = Transition.from_dict({"from": "a", "to": "b", "matrix": np.eye(3).tolist()})
    assert w.exact and "cov_rad2" not in w.to_dict()
    with pytest.raises(TransitionError, match="'to' or 'dst'"):
        Transition.from_dict({"from": "a", "matrix": np.eye(3).tolist()})
    with pytest.raises(TransitionError, match=r"M\[b <- a\]"):
        Transition.from_dict({"from": "a", "to": "b", "matrix": [["x"] * 3] * 3})


def test_rotvec_and_rotation_error_are_scipys_without_importing_it():
    """The GUI shows every transition's angles on its own thread: they come from
    core.rotations (numpy), not scipy.spatial, whose first import held that thread 0.5 s."""
    rng = np.random.default_rng(5)
    for rv in [*rng.normal(size=(20, 3)), *(1e-7 * rng.normal(size=(5, 3))), [0.0, 0.0, 3.1]]:
        m = Rotation.from_rotvec(rv).as_matrix()
        t = Transition("a", "b", m, np.eye(3) * AS**2)
        np.testing.assert_allclose(t.rotvec, Rotation.from_matrix(m).as_rotvec(),
                                   rtol=0, atol=1e-14)
        e = Rotation.from_rotvec(1e-5 * rng.normal(size=3)).as_matrix()
        for axes, diff in (("src", m.T @ (m @ e)), ("dst", (m @ e) @ m.T)):
            np.testing.assert_allclose(rotation_error(m, m @ e, axes),
                                       Rotation.from_matrix(diff).as_rotvec(), rtol=0,
                                       atol=1e-15)
    code = ("import sys; import numpy as np; from staralign.core.transition import Transition, "
            "rotation_error\nt = Transition('a', 'b', np.eye(3), None)\n"
            "t.rotvec; rotation_error(np.eye(3), np.eye(3)); print('scipy' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.split()
    assert out == ["False"]
