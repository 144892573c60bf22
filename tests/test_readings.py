"""Tests of core.readings: two-face means, index/collimation signs, repeats, compensator,
mutual sightings. The physical instrument model below is independent of the code under test."""
import math

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation
from staralign.core import readings as rd

AS = 1.0 / 3600.0  # one arcsec in degrees


def _rz_cw(hz_deg):
    """Alidade turned clockwise (seen from above) by hz: active rotation about z by -hz."""
    return Rotation.from_euler("z", -hz_deg, degrees=True).as_matrix()


def physical_los(hz_read, v_read, c_arcsec=0.0, i_arcsec=0.0):
    """Line of sight of a real theodolite with collimation c and index error i.

    The telescope's mechanical zenith angle is V_read - i; its ideal pointing in the alidade
    frame is (sin V, 0, cos V), the trunnion axis is alidade +y, and the collimation error
    rotates the line of sight by c toward the trunnion axis; the trunnion turns with the
    alidade, so in the stand the error changes side between the faces.
    """
    vm = math.radians(v_read - i_arcsec * AS)
    d0 = np.array([math.sin(vm), 0.0, math.cos(vm)])
    t = np.array([0.0, 1.0, 0.0])
    c = math.radians(c_arcsec * AS)
    d = math.cos(c) * d0 + math.sin(c) * t
    return _rz_cw(hz_read) @ d


def readings_for_target(target, face, c_arcsec, i_arcsec):
    hz0, v0 = rd.reading_from_los(target, face)

    def f(x):
        return physical_los(x[0], x[1], c_arcsec, i_arcsec) - target

    sol = least_squares(f, [hz0, v0], xtol=1e-15, ftol=1e-15, gtol=1e-15)
    return sol.x[0] % 360.0, sol.x[1]


@pytest.mark.parametrize("hz_t,v_t", [(12.3, 90.0), (359.99, 60.0), (200.0, 115.0)])
def test_two_face_recovers_target_and_errors(hz_t, v_t):
    c, i = 25.0, -14.0
    target = rd.line_of_sight(hz_t, v_t)
    hz1, v1 = readings_for_target(target, "I", c, i)
    hz2, v2 = readings_for_target(target, "II", c, i)
    # sign convention: positive c makes face I read too large by c / sin V
    assert rd.wrap180(hz1 - hz_t) / AS == pytest.approx(c / math.sin(math.radians(v_t)),
                                                        abs=1e-3)
    assert (v1 - v_t) / AS == pytest.approx(i, abs=1e-3)
    res = rd.two_face(hz1, v1, hz2, v2)
    assert rd.wrap180(res.hz_deg - hz_t) / AS == pytest.approx(0.0, abs=1e-4)
    assert (res.v_deg - v_t) / AS == pytest.approx(0.0, abs=1e-3)
    assert res.collimation_arcsec == pytest.approx(c, abs=1e-3)
    assert res.index_arcsec == pytest.approx(i, abs=1e-3)
    assert rd.index_error(v1, v2) == pytest.approx(i, abs=1e-3)
    assert rd.collimation_error(hz1, hz2, res.v_deg) == pytest.approx(c, abs=1e-3)
    # the cosec V dependence: the raw half difference is c / sin V
    assert res.c_hz_arcsec == pytest.approx(c / math.sin(math.radians(v_t)), abs=1e-3)
    assert np.allclose(res.line_of_sight(), target, atol=1e-9)


def test_two_face_refuses_swapped_faces():
    with pytest.raises(ValueError, match="swapped"):
        rd.two_face(10.0, 270.0, 190.0, 90.0)


def test_face_two_convention_matches_format():
    s1 = rd.line_of_sight(30.0, 80.0, "I")
    s2 = rd.line_of_sight(210.0, 280.0, "II")
    assert np.allclose(s1, s2)


def test_repeat_stats_across_zero():
    rng = np.random.default_rng(1)
    hz = (360.0 + rng.normal(0, 2 * AS, 8)) % 360.0
    v = 90.0 + rng.normal(0, 2 * AS, 8)
    st = rd.repeat_stats(np.column_stack([hz, v]).tolist(), floor_arcsec=2.0)
    dev = rd.wrap180(hz) / AS  # independent: unwrap near zero
    assert rd.wrap180(st.hz_deg) / AS == pytest.approx(dev.mean(), abs=1e-6)
    assert st.hz_rms_arcsec == pytest.approx(np.std(dev, ddof=1), rel=1e-6)
    assert st.v_rms_arcsec == pytest.approx(np.std(v / AS, ddof=1), rel=1e-6)
    assert st.hz_3sigma_arcsec == pytest.approx(3 * st.hz_rms_arcsec)
    assert st.rejected == ()
    assert st.hz_rms_arcsec < 10  # not ~ 360 deg, i.e. the wrap was handled


def test_repeat_stats_rejects_outlier_and_reports_it():
    rng = np.random.default_rng(2)
    hz = 45.0 + rng.normal(0, 1 * AS, 6)
    v = 91.0 + rng.normal(0, 1 * AS, 6)
    v[4] += 25 * AS
    st = rd.repeat_stats(np.column_stack([hz, v]).tolist())
    assert st.rejected == (4,)
    assert st.n == 5
    assert st.v_deg == pytest.approx(np.delete(v, 4).mean(), abs=1e-12)
    # without rejection the outlier pulls the mean
    raw = rd.repeat_stats(np.column_stack([hz, v]).tolist(), reject=False)
    assert raw.rejected == () and abs(raw.v_deg - st.v_deg) / AS > 3


def test_repeat_stats_no_false_rejections_on_clean_data():
    rng = np.random.default_rng(3)
    false = 0
    for _ in range(200):
        hz = 10.0 + rng.normal(0, 2 * AS, 5)
        v = 90.0 + rng.normal(0, 2 * AS, 5)
        false += len(rd.repeat_stats(np.column_stack([hz, v]).tolist(), floor_arcsec=2.0).rejected)
    assert false / 1000 < 0.02  # measured 0.5 % with this seed


def test_repeat_stats_face_two_converted():
    st = rd.repeat_stats([(190.0, 270.0, "II"), (10.0, 90.0)])
    assert st.hz_deg == pytest.approx(10.0) and st.v_deg == pytest.approx(90.0)


def test_compensator_limit():
    rd.check_compensator((100.0, -200.0))
    with pytest.raises(rd.CompensatorRangeError, match="transverse 250"):
        rd.check_compensator((10.0, -250.0))
    with pytest.raises(rd.CompensatorRangeError, match="not reported"):
        rd.check_compensator(None)
    ok = {"type": "autocollimation", "theodolite": "T1", "hz_deg": 1.0, "v_deg": 90.0,
          "tilt_arcsec": [3.0, 4.0]}
    assert rd.accept_reading(ok) is ok
    with pytest.raises(rd.CompensatorRangeError, match="T1"):
        rd.accept_reading(dict(ok, tilt_arcsec=[300.0, 0.0]))
    with pytest.raises(rd.CompensatorRangeError, match="compensator off"):
        rd.accept_reading(dict(ok, compensator="off"))
    with pytest.raises(ValueError, match="hz_deg"):
        rd.accept_reading(dict(ok, hz_deg=400.0))
    with pytest.raises(rd.CompensatorRangeError):
        rd.accept_reading({"hz_deg": 1.0, "v_deg": 90.0}, require_tilt=True)


@pytest.mark.parametrize("yaw_deg", [0.0, 37.5, 181.0, 300.25])
def test_mutual_sighting_recovers_relative_azimuth(yaw_deg):
    # truth: stand = A's frame; B's frame axes rotated about z (active, ccw) by yaw
    m_a_b = Rotation.from_euler("z", yaw_deg, degrees=True).as_matrix()  # v_A = M v_B
    pa, pb = np.array([0.0, 0.0, 0.0]), np.array([1.2, -0.7, 0.05])
    s_a = (pb - pa) / np.linalg.norm(pb - pa)              # in A
    s_b = m_a_b.T @ ((pa - pb) / np.linalg.norm(pa - pb))  # in B
    ha, va = rd.reading_from_los(s_a)
    hb, vb = rd.reading_from_los(s_b, "II")
    ms = rd.mutual_sighting(ha, va, hb, vb, "I", "II")
    assert np.allclose(ms.matrix, m_a_b, atol=1e-12)
    assert np.allclose(rd.line_of_sight(ha, va), -ms.matrix @ rd.line_of_sight(hb, vb, "II"))
    assert ms.vertical_check_arcsec == pytest.approx(0.0, abs=1e-6)
    # a direction read on B reads Hz_B + omega on A
    d_b = rd.line_of_sight(77.0, 85.0)
    h_on_a, _ = rd.reading_from_los(ms.matrix @ d_b)
    assert rd.wrap180(h_on_a - 77.0 - ms.omega_deg) == pytest.approx(0.0, abs=1e-9)


def test_mutual_sighting_vertical_check_sees_index_errors():
    ms = rd.mutual_sighting(10.0, 89.99 + 4 * AS, 190.0, 90.01 + 3 * AS)
    assert ms.vertical_check_arcsec == pytest.approx(7.0, abs=1e-6)
    both = rd.mean_mutual_sightings([ms, rd.mutual_sighting(10.0 + 2 * AS, 90.0, 190.0, 90.0)])
    assert math.degrees(both.omega_rad) == pytest.approx(360.0 - 180.0 + 10.0 - 190.0 + AS,
                                                         abs=1e-9)


def test_accept_reading_understands_device_keys():
    ok = {"type": "star", "theodolite": "T3", "hz_deg": 1.0, "v_deg": 90.0}
    assert rd.reported_tilt(ok) is None
    d = dict(ok, length_incline_arcsec=5.0, cross_incline_arcsec=-20.0, compensator=True)
    assert rd.reported_tilt(d) == (5.0, -20.0) and rd.accept_reading(d) is d
    with pytest.raises(rd.CompensatorRangeError, match="transverse 300"):
        rd.accept_reading(dict(d, cross_incline_arcsec=300.0))
    with pytest.raises(rd.CompensatorRangeError, match="compensator off"):
        rd.accept_reading(dict(ok, compensator=False))
    assert rd.accept_reading(dict(ok, compensator=None))  # unknown (manual entry) passes


def test_two_face_checks_pair_pointings():
    # T1 on a cube face: c = 10", i = -6" by construction; T2 only face I
    c, i, v = 10.0 / 3600, -6.0 / 3600, 80.0
    dh = c / math.sin(math.radians(v))
    obs = [{"type": "autocollimation", "theodolite": "T1", "frame": "k", "face": "+X",
            "hz_deg": 30.0 + dh, "v_deg": v + i, "circle": "I"},
           {"type": "autocollimation", "theodolite": "T1", "frame": "k", "face": "+X",
            "hz_deg": 210.0 - dh, "v_deg": 360.0 - v + i, "circle": "II"},
           {"type": "autocollimation", "theodolite": "T1", "frame": "k", "face": "+Y",
            "hz_deg": 120.0, "v_deg": 90.0, "circle": "I"},
           {"type": "sighting", "theodolite": "T2", "target": "T1", "hz_deg": 5.0,
            "v_deg": 90.0, "circle": "I"}]
    out = rd.two_face_checks(obs)
    assert list(out) == ["T1"] and out["T1"].n == 1
    assert out["T1"].collimation_arcsec == pytest.approx(10.0, abs=1e-6)
    assert out["T1"].index_arcsec == pytest.approx(-6.0, abs=1e-6)
    assert math.isnan(out["T1"].index_sem_arcsec)
    r = out["T1"].pointings[("autocollimation", "k", "+X")]
    assert r.hz_deg == pytest.approx(30.0) and r.v_deg == pytest.approx(80.0)
