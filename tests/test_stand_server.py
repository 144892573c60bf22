"""The whole virtual stand on pseudo-terminals, through the real GeoCOM and STL/1 drivers.

Expected values are computed here from the truth document (``M[to <- from]``) and the profile's
calibrated face normals with the reading formulas written out, not through the simulator.
"""
import json
import math
import os
import signal
import subprocess
import sys

import numpy as np
import pytest
from staralign.core import devices as dv
from staralign.core import stand as stand_format
from staralign.core.rotations import ARCSEC
from staralign.plugins.leica_geocom.driver import LeicaGeoCOMTheodolite
from staralign.plugins.serial_star_tracker.driver import SerialStarTracker
from staralign.sim import stand_server

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty") or sys.platform == "win32",
                                reason="pseudo-terminals need POSIX")

SEED = 7
SIGMA = 3.0 * ARCSEC  # the virtual stand's theodolite and star sigma (per axis)


@pytest.fixture(scope="module")
def served():
    s = stand_server.serve_stand(SEED, "pty", setup="op2b")  # both cubes and the tracker
    yield s
    s.stop()


@pytest.fixture(scope="module")
def docs(served):
    return stand_server.stand_profile(served), stand_server.truth_document(served.shared)


def matrix(truth, frm, to):
    """``M[to <- frm]`` from the truth document (either direction is stored once)."""
    for t in truth["transitions"]:
        if (t["from"], t["to"]) == (frm, to):
            return np.array(t["matrix"])
        if (t["from"], t["to"]) == (to, frm):
            return np.array(t["matrix"]).T
    m_to, m_frm = matrix(truth, "T1", to), matrix(truth, "T1", frm)  # through the reference
    return m_to @ m_frm.T


def reading_deg(s):
    """Face-I (hz, v) in degrees of a line of sight (hz clockwise from x, v from zenith)."""
    s = np.asarray(s, float) / np.linalg.norm(s)
    return math.degrees(math.atan2(-s[1], s[0])) % 360.0, math.degrees(math.acos(s[2]))


def los(hz_deg, v_deg):
    h, z = math.radians(hz_deg), math.radians(v_deg)
    return np.array([math.sin(z) * math.cos(h), -math.sin(z) * math.sin(h), math.cos(z)])


def dhz(a, b):
    return (a - b + 180.0) % 360.0 - 180.0


def theodolite(profile, tid):
    t = next(t for t in profile["theodolites"] if t["id"] == tid)
    th = LeicaGeoCOMTheodolite(t["settings"]["port"], timeout_s=5.0)
    th.connect()
    return th, t["nominal"]


def position(th, setting):
    th.position(dv.PositionTo(math.radians(setting["hz_deg"]), math.radians(setting["v_deg"])))


def test_autocollimation_after_fine_adjust_is_the_ideal_reading(docs):
    profile, truth = docs
    th, nominal = theodolite(profile, "T1")
    try:
        position(th, nominal["st1.cube:-X"])
        before = th.read_angles()
        th.fine_adjust(dv.FineAdjust())
        after = th.read_angles()
    finally:
        th.close()
    cube = next(f for f in profile["frames"] if f["id"] == "st1.cube")
    n = np.array(cube["faces"]["-X"])  # calibrated normal, cube axes
    s = -(matrix(truth, "T1", "st1.cube").T @ n)  # autocollimation: along minus the normal
    hz, v = reading_deg(s)
    tol = 5 * math.degrees(SIGMA)
    assert after.circle == "I" and after.compensator_on is True
    assert abs(dhz(after.hz_deg, hz)) < tol and abs(after.v_deg - v) < tol
    # the nominal alone was off by 0.05..0.2 deg: fine pointing did the work
    off = math.hypot(dhz(before.hz_deg, hz), before.v_deg - v)
    assert 0.04 < off < 0.21


def test_fine_adjust_far_from_any_target_fails_with_no_target(served, docs):
    profile, _ = docs
    th, _ = theodolite(profile, "T1")
    try:
        th.position(dv.PositionTo(math.radians(150.0), math.radians(60.0)))
        with pytest.raises(dv.InstrumentError) as ei:
            th.fine_adjust(dv.FineAdjust())
        r = th.read_angles()  # the telescope stayed where it was
    finally:
        th.close()
    assert ei.value.code == 8710 and ei.value.name == "GRC_AUT_NO_TARGET"
    assert abs(dhz(r.hz_deg, 150.0)) < 0.01 and abs(r.v_deg - 60.0) < 0.01
    assert served.shared.locked_on("T1") is None


def test_mutual_sighting_verticals_add_up_to_180(docs):
    profile, truth = docs
    t1, nom1 = theodolite(profile, "T1")
    t2, nom2 = theodolite(profile, "T2")
    try:
        position(t1, nom1["T2"])
        position(t2, nom2["T1"])
        t1.fine_adjust(dv.FineAdjust())
        t2.fine_adjust(dv.FineAdjust())
        r1, r2 = t1.read_angles(), t2.read_angles()
    finally:
        t1.close()
        t2.close()
    tol = 5 * math.degrees(SIGMA) * math.sqrt(2)
    assert abs(r1.v_deg + r2.v_deg - 180.0) < tol
    # and T1 (the reference: its frame is the stand frame) looks where T2 stands
    pos = {t["id"]: np.array(t["position_m"]) for t in profile["theodolites"]}
    hz, v = reading_deg(pos["T2"] - pos["T1"])
    assert abs(dhz(r1.hz_deg, hz)) < tol and abs(r1.v_deg - v) < tol
    # the horizontal directions are opposite in the stand frame
    m21 = matrix(truth, "T2", "T1")  # M[T1 <- T2]
    d2 = m21 @ los(r2.hz_deg, r2.v_deg)
    assert np.degrees(np.arccos(np.clip(-d2 @ los(r1.hz_deg, r1.v_deg), -1, 1))) < tol


def test_star_vector_of_a_positioned_projection_theodolite(docs):
    profile, truth = docs
    t3, nominal = theodolite(profile, "T3")
    ins = next(i for i in profile["instruments"] if i["id"] == "st1")
    st = SerialStarTracker(ins["settings"]["port"], timeout_s=5.0)
    st.connect()
    m = matrix(truth, "T3", "st1.internal")  # M[int <- T3]
    try:
        b = nominal["st1:boresight"]
        for dh, dv_ in ((0.0, 0.0), (2.0, -1.5), (-3.0, 2.5)):
            setting = {"hz_deg": b["hz_deg"] + dh, "v_deg": b["v_deg"] + dv_}
            position(t3, setting)
            for mode in ("vectors", "centroids"):
                frame = st.read_stars(dv.ReadStars(mode))
                assert len(frame.stars) == 1
                u = np.array(frame.stars[0].vector)
                want = -(m @ los(setting["hz_deg"], setting["v_deg"]))
                err = math.degrees(math.acos(min(1.0, float(u @ want) / np.linalg.norm(u))))
                assert err < 5 * math.degrees(SIGMA) * math.sqrt(2), (setting, mode, err * 3600)
        position(t3, {"hz_deg": (b["hz_deg"] + 90.0) % 360.0, "v_deg": 90.0})
        assert st.read_stars(dv.ReadStars("vectors")).stars == ()  # out of the field of view
    finally:
        t3.close()
        st.close()


def test_every_nominal_target_is_found_by_fine_adjust():
    """From every nominal setting of every theodolite, fine pointing locks on that target
    (not a neighbour), for several seeds."""
    for seed in range(12):
        layout, truth = stand_server.stage1_stand(seed)
        shared = stand_server.CoupledStand(layout, truth, seed)
        nominal = stand_server.nominal_settings(shared, np.random.default_rng([seed, 3]))
        for tid, row in nominal.items():
            for key, s in row.items():
                if key.endswith(":boresight"):
                    continue
                shared.point(tid, s["hz_deg"], s["v_deg"])
                assert shared.fine_adjust(tid, 0.0087, 0.0087) == key, (seed, tid, key)


def test_profile_is_a_valid_stand_of_the_served_ports(served, docs):
    profile, truth = docs
    p = stand_format.from_dict(profile)
    ports = served.ports()
    assert p.projection == "T3" and p.reference == "T1"
    assert p.virtual == "" and p.require_devices() is p  # served on ports: a real stand
    for t in p.theodolites:
        assert t.plugin == "leica-geocom" and t.settings["port"] == ports[t.id]
    assert p.instrument("st1").plugin == "serial-star-tracker"
    assert p.instrument("st1").settings["port"] == ports["st1"]
    for tid, keys in {"T1": ["st1.cube:-X", "bracket.cube:-X", "T2", "T3"],
                      "T2": ["st1.cube:-Z", "bracket.cube:+Y", "T1", "T3"],
                      "T3": ["T1", "T2", "st1:boresight"]}.items():
        assert sorted(p.theodolite(tid).nominal) == sorted(keys)
    # the calibration the profile gives is the truth's normals, not the ideal cube
    faces = p.frame("st1.cube").faces["-X"]
    assert not np.allclose(faces, [-1.0, 0.0, 0.0], atol=1e-9)
    assert np.allclose(faces, served.shared.truth.faces["st1.cube"]["-X"], atol=1e-12)
    # the truth document's transitions are rotations of the served truth
    for t in truth["transitions"]:
        r = np.array(t["matrix"])
        assert np.allclose(r @ r.T, np.eye(3), atol=1e-12)
    assert {"T2", "T3", "st1.internal", "st1.cube"} <= {t["to"] for t in truth["transitions"]}


def test_concurrent_clients_share_one_truth(docs):
    """Threads driving two theodolites and the tracker at once never see each other's state."""
    import threading

    profile, truth = docs
    errors = []

    def work(tid):
        try:
            th, nominal = theodolite(profile, tid)
            try:
                for _ in range(5):
                    position(th, nominal[next(k for k in nominal if k.startswith("st1"))])
                    r = th.read_angles()
                    want = nominal[next(k for k in nominal if k.startswith("st1"))]
                    assert abs(dhz(r.hz_deg, want["hz_deg"])) < 0.01
            finally:
                th.close()
        except Exception as exc:  # reported below
            errors.append(exc)

    threads = [threading.Thread(target=work, args=(t,)) for t in ("T1", "T2", "T3")]
    for t in threads:
        t.start()
    for t in threads:
        t.join(30)
    assert errors == []


def test_cli_writes_profile_and_truth_and_stops_on_sigint(tmp_path):
    out, tru = tmp_path / "s.json", tmp_path / "t.json"
    p = subprocess.Popen([sys.executable, "-m", "staralign.app", "simulate", "stand", "--pty",
                          "--stand-out", str(out), "--truth-out", str(tru), "--seed", "3",
                          "--json"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        doc = json.loads(p.stdout.readline())
        profile = stand_format.load(out)
        truth = json.loads(tru.read_text())
        assert doc["transport"] == "pty" and doc["stand"] == str(out)
        assert set(doc["devices"]) == {"T1", "T2", "T3", "st1"}
        for tid in ("T1", "T2", "T3"):
            assert profile.theodolite(tid).settings["port"] == doc["devices"][tid]["url"]
        th = LeicaGeoCOMTheodolite(profile.theodolite("T1").settings["port"], timeout_s=5.0)
        th.connect()
        try:
            hz, v = profile.nominal("T1", "st1.cube:-X")
            th.position(dv.PositionTo(math.radians(hz), math.radians(v)))
            th.fine_adjust(dv.FineAdjust())
            r = th.read_angles()
        finally:
            th.close()
        n = np.array(profile.frame("st1.cube").faces["-X"])
        want = reading_deg(-(matrix(truth, "T1", "st1.cube").T @ n))
        assert abs(dhz(r.hz_deg, want[0])) < 5 * math.degrees(SIGMA)
        assert abs(r.v_deg - want[1]) < 5 * math.degrees(SIGMA)
        assert not list(tmp_path.glob(".*.tmp"))  # written atomically, nothing left behind
    finally:
        p.send_signal(signal.SIGINT)
        rc = p.wait(timeout=20)
    assert rc == 0, p.stderr.read()


def test_real_stand_session_on_the_served_stand_is_consistent():
    """The Stage I tasks of the op 2b set-up taken through RealStandSession (registry, real
    drivers, nominal settings, fine pointing) and solved: NEES of the estimated transitions
    near 3 over seeds, as on the in-process virtual stand."""
    from scipy.spatial.transform import Rotation
    from staralign.core import obsfile, solver
    from staralign.core.realstand import RealStandSession
    from staralign.core.runner import PlannedStep
    from staralign.sim import simulator as sim

    pairs = [("st1.internal", "st1.cube"), ("st1.internal", "bracket.cube")]
    nees = []
    for seed in range(12):
        with stand_server.serve_stand(seed, "pty", setup="op2b") as srv:
            profile = stand_format.from_dict(stand_server.stand_profile(srv))
            steps = []
            for task in srv.shared.layout.tasks:
                if isinstance(task, sim.Sighting):
                    steps += [("sighting", {"theodolite": a, "target": b}, None)
                              for a, b in ((task.a, task.b), (task.b, task.a))]
                elif isinstance(task, sim.Autocollimation):
                    steps.append(("autocollimation", {"theodolite": task.theodolite,
                                                      "frame": task.frame, "face": task.face},
                                  None))
                else:
                    b = profile.nominal(task.theodolite, "st1:boresight")
                    steps += [("star", {"theodolite": task.theodolite, "instrument": "st1",
                                        "point": p}, s)
                              for p, s in enumerate(task.settings(*b))]
            session = RealStandSession(profile)
            session.connect()
            try:
                obs = [session.measure(PlannedStep(k, kind, {"type": kind, "circle": "I", **sp},
                                                   sp["theodolite"], setting=setting))
                       for k, (kind, sp, setting) in enumerate(steps)]
            finally:
                session.close()
            assert all(srv.shared.locked_on(t) is not None for t in ("T1", "T2"))
            doc = profile.setup_document()
            doc["observations"] = obs
            sol = solver.solve(obsfile.from_dict(doc))
            for a, b in pairs:
                t = sol.transition(a, b)
                e = Rotation.from_matrix(t.matrix.T @ srv.shared.truth.transition(a, b)).as_rotvec()
                nees.append(float(e @ np.linalg.solve(t.cov, e)))
    assert 1.8 < np.mean(nees) < 4.4, np.round(nees, 2)
