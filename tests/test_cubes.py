"""Tests of core.cubes: attitude from faces, covariance against Monte Carlo, mirror wedge and
ruler sign conventions, perpendicularity check."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from staralign.core import cubes
from staralign.core.readings import line_of_sight, reading_from_los
from staralign.core.rotations import ARCSEC


def _noisy(n, sigma, rng):
    """Unit vector n perturbed by an isotropic transverse error of sigma per axis."""
    e = rng.normal(0.0, sigma, 3)
    e -= (e @ n) * n
    v = n + e
    return v / np.linalg.norm(v)


def _calibrated_cube(rng, dev_arcsec=20.0):
    """A non-perpendicular cube: each ideal normal tipped by up to dev_arcsec."""
    out = {}
    for f, n in cubes.IDEAL_FACES.items():
        rv = rng.normal(0.0, dev_arcsec * ARCSEC, 3)
        out[f] = Rotation.from_rotvec(rv).apply(np.array(n))
    return out


def test_autocollimation_normal_is_minus_line_of_sight():
    n = cubes.autocollimation_normal(30.0, 80.0)
    assert np.allclose(n, -line_of_sight(30.0, 80.0))
    m = Rotation.from_euler("z", 15.0, degrees=True).as_matrix()
    assert np.allclose(cubes.autocollimation_normal(210.0, 280.0, "II", m),
                       -m @ line_of_sight(30.0, 80.0))


def test_exact_recovery_with_calibrated_non_perpendicular_normals():
    rng = np.random.default_rng(4)
    cal = _calibrated_cube(rng)
    truth = Rotation.random(random_state=5).as_matrix()  # M[stand <- cube]
    obs = {f: truth @ cal[f] for f in ("+X", "+Y", "-Z")}
    att = cubes.frame_attitude(obs, cal, frame="cube")
    assert np.allclose(att.matrix, truth, atol=1e-12)
    assert max(att.residuals_arcsec.values()) < 1e-6
    # the same readings solved with ideal normals are off by the cube's non-perpendicularity
    ideal = cubes.frame_attitude(obs, None, frame="cube")
    err = np.linalg.norm(Rotation.from_matrix(ideal.matrix @ truth.T).as_rotvec()) / ARCSEC
    assert err > 5.0
    # theodolite readings round trip into the same normals
    hz, v = reading_from_los(-obs["+X"])
    assert np.allclose(cubes.autocollimation_normal(hz, v), obs["+X"], atol=1e-12)


def test_covariance_matches_monte_carlo():
    rng = np.random.default_rng(6)
    cal = _calibrated_cube(rng)
    truth = Rotation.random(random_state=7).as_matrix()
    sig = {"+X": 3.0 * ARCSEC, "+Y": 3.0 * ARCSEC, "-Z": 6.0 * ARCSEC}
    errs, nees = [], []
    for _ in range(600):
        obs = {f: _noisy(truth @ cal[f], s, rng) for f, s in sig.items()}
        att = cubes.frame_attitude(obs, cal, sig)
        d = Rotation.from_matrix(truth @ att.matrix.T).as_rotvec()  # stand axes
        errs.append(d)
        nees.append(d @ np.linalg.solve(att.cov_stand, d))
    errs = np.array(errs)
    assert np.mean(nees) == pytest.approx(3.0, abs=0.35)
    emp = np.cov(errs.T)
    pred = att.cov_stand
    assert np.allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(pred)), rtol=0.12)
    # chi2 of the fit: 2*3 - 3 = 3 dof
    assert att.dof == 3


def test_two_perpendicular_faces_covariance_closed_form():
    m = np.eye(3)
    att = cubes.frame_attitude({"+X": [1, 0, 0], "+Y": [0, 1, 0]}, sigma_rad=2 * ARCSEC)
    assert np.allclose(att.matrix, m)
    assert np.allclose(att.cov_stand, np.diag([1.0, 1.0, 0.5]) * (2 * ARCSEC) ** 2)


def test_degenerate_face_sets_refused():
    with pytest.raises(cubes.GeometryError, match="at least two"):
        cubes.frame_attitude({"+X": [1, 0, 0]})
    with pytest.raises(cubes.GeometryError, match="parallel"):
        cubes.frame_attitude({"+X": [1, 0, 0], "-X": [-1, 0, 0]})
    with pytest.raises(ValueError, match="no calibrated normal"):
        cubes.frame_attitude({"+X": [1, 0, 0], "top": [0, 1, 0]})


def test_wedge_sign_convention():
    w = 1e-4
    assert np.allclose(cubes.plane_mirror_normal((w, 0.0)), [0.0, -w, 1.0], atol=1e-8)
    assert np.allclose(cubes.plane_mirror_normal((0.0, w)), [w, 0.0, 1.0], atol=1e-8)
    assert np.allclose(cubes.ruler_mirror_normal("+Y", yaw_rad=w), [-w, 1.0, 0.0], atol=1e-8)
    assert np.allclose(cubes.ruler_mirror_normal("+X", tilt_rad=w), [1.0, 0.0, w], atol=1e-8)
    with pytest.raises(ValueError):
        cubes.ruler_mirror_normal("+Z")


def test_mount_attitude_uses_wedge_and_ruler():
    rng = np.random.default_rng(8)
    truth = Rotation.random(random_state=9).as_matrix()  # M[stand <- mount]
    wedge = (12 * ARCSEC, -30 * ARCSEC)
    yaw, tilt = 40 * ARCSEC, 15 * ARCSEC
    p = truth @ cubes.plane_mirror_normal(wedge)
    r = truth @ cubes.ruler_mirror_normal("+Y", yaw, tilt)
    att = cubes.mount_attitude(p, r, wedge_rad=wedge, ruler_yaw_rad=yaw, ruler_tilt_rad=tilt)
    assert np.allclose(att.matrix, truth, atol=1e-10)
    # ignoring the wedge tips mount Z by the wedge angle
    no_wedge = cubes.mount_attitude(p, r, ruler_yaw_rad=yaw, ruler_tilt_rad=tilt)
    z_err = math.acos(min(1.0, (no_wedge.matrix[:, 2] @ truth[:, 2])))
    assert z_err / ARCSEC == pytest.approx(math.hypot(*wedge) / ARCSEC, rel=1e-3)
    # the mounting plane is primary: a ruler tipped out of the plane does not move mount Z
    r_bad = truth @ cubes.ruler_mirror_normal("+Y", yaw, tilt + 200 * ARCSEC)
    att2 = cubes.mount_attitude(p, r_bad, wedge_rad=wedge, ruler_yaw_rad=yaw,
                                ruler_tilt_rad=tilt)
    assert np.allclose(att2.matrix[:, 2], truth[:, 2], atol=1e-12)
    assert att2.residuals_arcsec["ruler mirror"] == pytest.approx(200.0, rel=1e-3)
    # covariance against Monte Carlo
    errs = []
    for _ in range(300):
        a = cubes.mount_attitude(_noisy(p, 3 * ARCSEC, rng), _noisy(r, 3 * ARCSEC, rng),
                                 wedge_rad=wedge, ruler_yaw_rad=yaw, ruler_tilt_rad=tilt)
        errs.append(Rotation.from_matrix(truth @ a.matrix.T).as_rotvec())
    errs = np.array(errs)
    nees = np.einsum("ij,jk,ik->i", errs, np.linalg.pinv(att.cov_stand), errs)
    assert np.mean(nees) == pytest.approx(3.0, abs=0.45)
    # in mount axes: about X, Y from the plane (3"), about Z from the ruler (3")
    assert np.allclose(att.sigma_frame_arcsec, [3.0, 3.0, 3.0], rtol=1e-3)


def test_plane_normal_two_positions_removes_wedge():
    truth = Rotation.random(random_state=10).as_matrix()
    wedge = (25 * ARCSEC, 10 * ARCSEC)
    n0 = truth @ cubes.plane_mirror_normal(wedge)
    turned = Rotation.from_rotvec([0, 0, math.pi]).as_matrix()  # mirror turned about mount Z
    n180 = truth @ turned @ cubes.plane_mirror_normal(wedge)
    mean, w = cubes.plane_normal_two_positions(n0, n180)
    assert np.allclose(mean, truth[:, 2], atol=1e-12)
    assert w / ARCSEC == pytest.approx(math.hypot(*wedge) / ARCSEC, rel=1e-6)


def test_face_angle_check():
    rng = np.random.default_rng(11)
    cal = {"+X": Rotation.from_rotvec([0, 0, 20 * ARCSEC]).apply([1.0, 0, 0]),
           "+Y": np.array([0.0, 1.0, 0.0])}
    truth = Rotation.random(random_state=12).as_matrix()
    obs = {f: truth @ n for f, n in cal.items()}
    # against the ideal 90 deg: the cube's 20" non-perpendicularity shows (z = 4.7)
    chk = cubes.face_angle_check(obs["+X"], obs["+Y"], faces=("+X", "+Y"))
    assert chk.difference_arcsec == pytest.approx(-20.0, abs=1e-6)
    assert not chk.ok
    # against the calibrated angle it vanishes
    chk2 = cubes.face_angle_check(obs["+X"], obs["+Y"], cal["+X"], cal["+Y"])
    assert chk2.difference_arcsec == pytest.approx(0.0, abs=1e-6) and chk2.ok
    # sigma of the angle: sqrt(s1^2 + s2^2)
    diffs = [cubes.face_angle_check(_noisy(obs["+X"], 3 * ARCSEC, rng),
                                    _noisy(obs["+Y"], 3 * ARCSEC, rng),
                                    cal["+X"], cal["+Y"]).difference_arcsec
             for _ in range(2000)]
    assert np.std(diffs) == pytest.approx(chk2.sigma_arcsec, rel=0.08)
    assert chk2.sigma_arcsec == pytest.approx(math.hypot(3, 3))


def test_relative_attitude_covariance():
    rng = np.random.default_rng(13)
    ta, tb = Rotation.random(2, random_state=14).as_matrix()
    faces = ("+X", "+Y", "+Z")
    a0 = cubes.frame_attitude({f: ta @ np.array(cubes.IDEAL_FACES[f]) for f in faces})
    b0 = cubes.frame_attitude({f: tb @ np.array(cubes.IDEAL_FACES[f]) for f in faces[:2]})
    m, cov = cubes.relative_attitude(a0, b0)
    assert np.allclose(m, ta.T @ tb)
    errs = []
    for _ in range(400):
        a = cubes.frame_attitude({f: _noisy(ta @ np.array(cubes.IDEAL_FACES[f]), 3 * ARCSEC,
                                            rng) for f in faces})
        b = cubes.frame_attitude({f: _noisy(tb @ np.array(cubes.IDEAL_FACES[f]), 3 * ARCSEC,
                                            rng) for f in faces[:2]})
        mh, _ = cubes.relative_attitude(a, b)
        errs.append(Rotation.from_matrix(m @ mh.T).as_rotvec())  # dst (A) axes
    emp = np.cov(np.array(errs).T)
    assert np.allclose(np.sqrt(np.diag(emp)), np.sqrt(np.diag(cov)), rtol=0.15)
