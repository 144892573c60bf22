"""The virtual stand: determinism, truth block, sign conventions, noise levels, scan layout."""
import math

import numpy as np
import pytest
from staralign.core import obsfile
from staralign.core.rotations import ARCSEC, DEG
from staralign.sim import simulator as sim


def los(hz, v, circle="I"):
    """Independent restatement of the observation-format line of sight."""
    if circle == "II":
        hz, v = hz - 180.0, 360.0 - v
    h, z = math.radians(hz), math.radians(v)
    return np.array([math.sin(z) * math.cos(h), -math.sin(z) * math.sin(h), math.cos(z)])


def rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


@pytest.fixture(scope="module")
def stand():
    layout = sim.stage1_layout(14)
    truth = sim.make_truth(layout, np.random.default_rng(5))
    return sim.VirtualStand(layout, truth)


def test_deterministic_and_seed_dependent():
    a = obsfile.dumps(sim.simulate_stage1(points=14, seed=11))
    b = obsfile.dumps(sim.simulate_stage1(points=14, seed=11))
    c = obsfile.dumps(sim.simulate_stage1(points=14, seed=12))
    assert a == b and a != c


def test_truth_block_and_calibrated_faces():
    s = sim.simulate_stage1(points=14, seed=2, nonperp_arcsec=3.0)
    t = sim.StandTruth.from_dict(s.truth)
    assert t.reference == "T1" and t.azimuth["T1"] == 0.0
    for f, m in t.attitude.items():
        assert np.allclose(m @ m.T, np.eye(3), atol=1e-12) and np.linalg.det(m) > 0, f
    # misalignment of the instrument cube to the internal frame: arcminutes, not zero
    ang = np.degrees(np.arccos((np.trace(t.transition("st1.internal", "st1.cube")) - 1) / 2))
    assert 0.2 / 60 < ang < 1.0
    cube = s.frame("st1.cube")
    assert set(cube.faces) == set(obsfile.IDEAL_CUBE_FACES)
    devs = []
    for name, n in cube.faces.items():
        assert abs(np.linalg.norm(n) - 1) < 1e-12
        assert np.allclose(n, t.faces["st1.cube"][name])
        devs.append(np.degrees(np.arccos(np.dot(n, obsfile.IDEAL_CUBE_FACES[name]))) * 3600)
    assert 0.3 < np.mean(devs) < 15  # a few arcsec off ideal: the cube is not perpendicular
    # the file round-trips with its truth
    assert obsfile.loads(obsfile.dumps(s)) == s


def test_autocollimation_sign_convention(stand):
    t = stand.truth
    for tid, frame, face in [("T1", "st1.cube", "-X"), ("T2", "bracket.cube", "+Y")]:
        hz, v = stand.read_autocollimation(tid, frame, face)  # noise free
        s_stand = rz(t.azimuth[tid]) @ los(hz, v)
        n_stand = t.attitude[frame].T @ t.faces[frame][face]
        assert np.allclose(s_stand, -n_stand, atol=1e-12)  # looking at the face: n = -s
        # face II reading of the same pointing
        hz2, v2 = stand.read_autocollimation(tid, frame, face, circle="II")
        assert (hz2 - hz) % 360 == pytest.approx(180.0) and v2 == pytest.approx(360 - v)
        assert np.allclose(los(hz2, v2, "II"), los(hz, v), atol=1e-12)


def test_mutual_sighting_geometry(stand):
    t = stand.truth
    for a, b in [("T1", "T2"), ("T2", "T3"), ("T3", "T1")]:
        ha, va = stand.read_sighting(a, b)
        hb, vb = stand.read_sighting(b, a)
        assert va + vb == pytest.approx(180.0, abs=1e-9)
        sa = rz(t.azimuth[a]) @ los(ha, va)
        sb = rz(t.azimuth[b]) @ los(hb, vb)
        assert np.allclose(sa, -sb, atol=1e-12)
        d = t.position[b] - t.position[a]
        assert np.allclose(sa, d / np.linalg.norm(d), atol=1e-12)


def test_star_projection_convention(stand):
    t = stand.truth
    hz0, v0 = stand.boresight_reading("T3", "st1")
    s = stand.projected_direction("T3", hz0, v0)
    u = stand.tracker_report("st1", s)
    assert np.allclose(u, [0, 0, 1], atol=1e-12)  # boresight star seen at +Z
    s = stand.projected_direction("T3", hz0 + 2.0, v0 - 1.0)
    u = stand.tracker_report("st1", s)
    assert np.allclose(u, -(t.attitude["st1.internal"] @ s), atol=1e-12)
    assert math.degrees(math.acos(u[2])) == pytest.approx(math.hypot(2, 1), rel=0.01)
    # outside the 20 deg field of view the tracker reports nothing
    assert stand.tracker_report("st1", stand.projected_direction("T3", hz0 + 15, v0)) is None


def test_noise_levels(stand):
    rng = np.random.default_rng(0)
    t = stand.truth
    hz, v = stand.read_autocollimation("T2", "st1.cube", "-Z")
    s0 = los(hz, v)
    ang = [math.acos(min(1, los(*stand.read_autocollimation("T2", "st1.cube", "-Z", rng=rng))
                         @ s0)) for _ in range(2000)]
    # isotropic 2-D noise of 3" per axis: RMS angle = 3" * sqrt(2)
    assert np.sqrt(np.mean(np.square(ang))) / ARCSEC == pytest.approx(3 * math.sqrt(2), rel=0.05)
    s = stand.projected_direction("T3", *stand.boresight_reading("T3", "st1"))
    u0 = stand.tracker_report("st1", s)
    du = np.array([stand.tracker_report("st1", s, rng) - u0 for _ in range(2000)])
    sig = stand.layout.instruments[0].sigma_arcsec
    assert du[:, 0].std() / ARCSEC == pytest.approx(sig, rel=0.06)
    assert du[:, 1].std() / ARCSEC == pytest.approx(sig, rel=0.06)
    assert t is stand.truth


@pytest.mark.parametrize("n", [14, 19, 26])
def test_scan_cross_1deg(n):
    s = sim.simulate_stage1(points=n, seed=1, star_sigma_arcsec=1e-6, theodolite_sigma_arcsec=1e-6)
    stars = [o for o in s.observations if o.type == "star"]
    assert len(stars) == n and [o.point for o in stars] == list(range(n))
    U = np.array([o.vector for o in stars])
    ang = np.degrees(np.arccos(np.clip(U @ U.T, -1, 1)))
    assert (ang + 100 * np.eye(n)).min() > 0.99  # n distinct nodes
    # a centre node on the boresight, every node a whole number of 1-deg steps from it
    c = int(np.argmax(U[:, 2]))
    assert U[c, 2] == pytest.approx(1.0, abs=1e-12)
    assert np.allclose(ang[c], np.round(ang[c]), atol=1e-6)
    # each node's nearest neighbour is exactly one step away
    assert np.allclose((ang + 100 * np.eye(n)).min(axis=1), 1.0, atol=1e-6)
    # the nodes lie on two perpendicular lines through the centre (a cross)
    az = np.degrees(np.arctan2(U[:, 1], U[:, 0]))[np.arange(n) != c]
    folded = np.mod(az - az[0] + 45.0, 90.0) - 45.0
    assert np.abs(folded).max() < 0.5
    assert len({round(a) % 360 for a in np.mod(az - az[0], 360.0)} & {0, 90, 180, 270}) == 4


def test_explicit_offsets_layout():
    offs = [(-1.0, 0.0), (0.0, 0.0), (1.0, 0.0), (0.0, 1.0)]
    layout = sim.stage1_layout(offsets_deg=offs, star_sigma_arcsec=1e-6,
                               theodolite_sigma_arcsec=1e-6)
    truth = sim.make_truth(layout, np.random.default_rng(1))
    s = sim.simulate(layout, truth, np.random.default_rng(2))
    stars = [o for o in s.observations if o.type == "star"]
    hz0, v0 = sim.VirtualStand(layout, truth).boresight_reading("T3", "st1")
    for o, (dh, dv) in zip(stars, offs, strict=True):
        assert ((o.hz_deg - hz0 + 180) % 360 - 180) == pytest.approx(dh, abs=1e-5)
        assert o.v_deg - v0 == pytest.approx(dv, abs=1e-5)


def test_fallback_cross_offsets():
    offs = sim.cross_offsets(14)
    assert len(offs) == 14 and offs.count((0.0, 0.0)) == 2
    assert max(max(abs(x), abs(y)) for x, y in offs) == 3.0


def test_face_two_and_repeats_counts():
    s = sim.simulate_stage1(points=14, seed=4, face_two=True, repeats=3)
    obs = s.observations
    assert sum(o.type == "star" for o in obs) == 14 * 2 * 3
    assert sum(o.type == "sighting" for o in obs) == 6 * 2 * 3
    assert sum(o.type == "autocollimation" for o in obs) == 4 * 2 * 3
    assert {o.circle for o in obs} == {"I", "II"} and {o.repeat for o in obs} == {0, 1, 2}
    # face-II readings really are on the other face
    assert all(o.v_deg > 180 for o in obs if o.circle == "II")
    # repeats of one scan node share the true direction: tracker vectors agree to noise
    p0 = np.array([o.vector for o in obs if o.type == "star" and o.point == 0])
    assert np.degrees(np.arccos(np.clip(p0 @ p0[0], -1, 1))).max() * 3600 < 30


def test_azimuths_follow_layout():
    layout = sim.stage1_layout(14)
    truth = sim.make_truth(layout, np.random.default_rng(9))
    for spec in layout.theodolites[1:]:
        assert abs(truth.azimuth[spec.id] / DEG - spec.azimuth_deg) <= spec.azimuth_jitter_deg


# --------------------------------------------------------------------------- instrument errors

C_ERR = {"T1": 20.0, "T2": -35.0, "T3": 12.0}
I_ERR = {"T1": -15.0, "T2": 8.0, "T3": 25.0}


def test_collimation_and_index_errors_follow_their_definition():
    """Noise-free: each reading is the true direction's (Hz, V) shifted by the stated formulas,
    so the two-face checks (an independent restatement here) give c and i exactly."""
    from staralign.core import readings as rd
    s = sim.simulate_stage1(points=6, seed=2, face_two=True, collimation_arcsec=C_ERR,
                            index_arcsec=I_ERR, star_sigma_arcsec=1e-9,
                            theodolite_sigma_arcsec=1e-9)
    ref = sim.simulate_stage1(points=6, seed=2, face_two=True, star_sigma_arcsec=1e-9,
                              theodolite_sigma_arcsec=1e-9)
    assert s.truth["theodolites"]["T2"]["collimation_arcsec"] == -35.0
    for o, r in zip(s.observations, ref.observations, strict=True):
        t = o.theodolite
        sgn = 1.0 if o.circle == "I" else -1.0
        v_true = r.v_deg if o.circle == "I" else 360.0 - r.v_deg
        dh = ((o.hz_deg - r.hz_deg + 180.0) % 360.0 - 180.0) * 3600.0
        assert dh == pytest.approx(sgn * C_ERR[t] / math.sin(math.radians(v_true)), abs=1e-6)
        assert (o.v_deg - r.v_deg) * 3600.0 == pytest.approx(I_ERR[t], abs=1e-6)
    checks = rd.two_face_checks(s.observations)
    assert set(checks) == {"T1", "T2", "T3"} and checks["T3"].n == 6 + 2  # stars, sightings
    for t, c in checks.items():
        assert c.collimation_arcsec == pytest.approx(C_ERR[t], abs=1e-5)
        assert c.index_arcsec == pytest.approx(I_ERR[t], abs=1e-5)


def test_two_face_checks_recover_errors_within_their_spread():
    from staralign.core import readings as rd
    s = sim.simulate_stage1(points=20, seed=4, face_two=True, repeats=2,
                            collimation_arcsec=C_ERR, index_arcsec=I_ERR)
    for t, c in rd.two_face_checks(s.observations).items():
        assert abs(c.collimation_arcsec - C_ERR[t]) < 4 * c.collimation_sem_arcsec + 0.5, t
        assert abs(c.index_arcsec - I_ERR[t]) < 4 * c.index_sem_arcsec + 0.5, t
    # face I only: nothing to pair
    one = sim.simulate_stage1(points=6, seed=4, collimation_arcsec=C_ERR)
    assert rd.two_face_checks(one.observations) == {}


def test_compensator_tilt_written_and_checked_on_load():
    a = sim.simulate_stage1(points=6, seed=9)
    b = sim.simulate_stage1(points=6, seed=9, tilt_arcsec=30.0)
    for x, y in zip(a.observations, b.observations, strict=True):
        assert (x.hz_deg, x.v_deg) == (y.hz_deg, y.v_deg)  # same readings, tilt added
        t = y.extra["tilt_arcsec"]
        assert len(t) == 2 and max(abs(v) for v in t) < 33.0
    doc = obsfile.loads(obsfile.dumps(b)).to_dict()
    doc["observations"][4]["tilt_arcsec"] = [3.0, -250.0]
    with pytest.raises(obsfile.ObservationFileError, match=r"observations\[4\].tilt_arcsec: "
                       "compensator out of range"):
        obsfile.from_dict(doc)


def test_ops_sessions_share_one_truth():
    ops = sim.simulate_stage1_ops(6, seed=3, star_sigma_arcsec=1e-9,
                                  theodolite_sigma_arcsec=1e-9)
    assert set(ops) == {"1", "2a", "2b"}
    for op, s in ops.items():
        assert s.meta["op"] == op
        assert {f.id for f in s.frames} == set(sim.OPS_FRAMES[op])
    assert not ops["1"].instruments and not any(o.type == "star"
                                                for o in ops["1"].observations)
    # each op is its own set-up: the theodolites' azimuths differ, the frames do not
    az = [ops[k].truth["theodolites"]["T2"]["azimuth_deg"] for k in ("1", "2a", "2b")]
    assert len(set(az)) == 3
    m = [np.array(ops[k].truth["frames"]["bracket.cube"]["M_frame_from_stand"])
         for k in ("1", "2b")]
    assert np.array_equal(m[0], m[1])
    # the plane mirror carries its wedge: its calibrated normal is ~23" off mount +Z
    n = np.array(ops["1"].frame("st1.mount").faces["+Z"])
    assert math.degrees(math.acos(n[2])) * 3600 == pytest.approx(math.hypot(20, 12), rel=1e-6)
