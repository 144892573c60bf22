"""The projection theodolite's boresight on the virtual stand served on ptys (real GeoCOM and
STL/1 drivers): automatic and operator centring, the cross re-based on the centre, and every
announced scan node checked against the setting really executed, through the stand's truth."""
from __future__ import annotations

import io
import math
import os
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from staralign.app import cli
from staralign.app.commands.scan import registry, stand_operation
from staralign.core import scanplan
from staralign.core import stand as stand_format
from staralign.core import store as st
from staralign.core.devices import DeviceError
from staralign.core.readings import line_of_sight, reading_from_los
from staralign.core.realstand import RealStandSession
from staralign.core.runner import ScanControl, ScanRunner

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty") or sys.platform == "win32",
                                reason="pseudo-terminals need POSIX")

ARCSEC_DEG = 1.0 / 3600.0


def fov_truth(srv, hz_deg, v_deg):
    """Where the star of T3 set to (hz, v) (face I) falls in st1's field of view, noise-free,
    through the served stand's truth: (atan2(u_x, u_z), atan2(u_y, u_z)) in degrees."""
    stand = srv.shared.stand
    u = stand.tracker_report("st1", stand.projected_direction("T3", hz_deg, v_deg), None)
    assert u is not None, "the star fell outside the field of view"
    return np.degrees([math.atan2(u[0], u[2]), math.atan2(u[1], u[2])])


def true_offset_arcsec(srv, setting):
    x, y = fov_truth(srv, *setting)
    return math.hypot(x, y) * 3600.0


def spy_positions(session, tid="T3"):
    """Every PositionTo sent to theodolite ``tid``, as face-I (hz, v) in degrees."""
    dev = session.device(tid)
    sent = []
    real = dev.position

    def position(cmd):
        sent.append((math.degrees(cmd.hz) % 360.0, math.degrees(cmd.v)))
        return real(cmd)

    dev.position = position
    return sent


def profile_of(srv, **t3):
    """The served stand's profile (a dict), T3's entry updated with ``t3``."""
    from staralign.sim import stand_server

    doc = stand_server.stand_profile(srv)
    for t in doc["theodolites"]:
        if t["id"] == "T3":
            t.update(t3)
    return doc


@pytest.fixture
def served():
    from staralign.sim import stand_server

    running = []

    def serve(seed):
        running.append(stand_server.serve_stand(seed, "pty"))
        return running[-1]

    yield serve
    for s in running:
        s.stop()


# --------------------------------------------------------------------------- the nodes

@pytest.mark.parametrize("points", [14, 26])
@pytest.mark.parametrize("mode", ["nominal", "centre"])
def test_every_announced_node_is_where_the_executed_setting_puts_the_star(served, points,
                                                                          mode):
    srv = served(3)
    profile = stand_format.from_dict(profile_of(srv, boresight=mode))
    op, _ = stand_operation(registry(), "stage1-op2a", profile, points=points)
    stars = [ps for ps in op.steps([]) if ps.type == "star"]
    assert len(stars) == points
    nodes = [ps.payload.node for ps in stars]
    assert [nd.index for nd in nodes] == [ps.spec["point"] for ps in stars]
    with RealStandSession(profile) as session:
        sent = spy_positions(session)
        for ps in stars:
            obs = session.measure(ps)
            nd = ps.payload.node
            # the instruction every prompt and the wizard show names this node
            assert nd.label() in ps.payload.instruction
            executed = sent[-1]
            x, y = fov_truth(srv, *executed)
            if mode == "centre":
                # nodes are offsets from the centred boresight: at most the tolerance plus the
                # tracker's small roll against the nominal one (0.2 deg at 7 deg: 0.025 deg)
                bound = 0.05
                c = session.centres["st1"]
                want = scanplan.node_setting(c.setting, nd.offset_deg)
                assert executed == pytest.approx(want, abs=1e-9)
                assert obs["boresight"]["how"] == "centred"
            else:
                bound = 0.3  # the nominal boresight is 0.05..0.2 deg off the true one
                assert executed == pytest.approx(ps.setting, abs=1e-9)
                assert "boresight" not in obs
            assert abs(x - nd.fov_deg[0]) < bound and abs(y - nd.fov_deg[1]) < bound, \
                (nd.label(), (x, y))
            # and it is the node of the plan nearest to where the star really is
            nearest = min(nodes, key=lambda n: math.hypot(x - n.fov_deg[0], y - n.fov_deg[1]))
            assert nearest.index == nd.index
            # the tracker measured it there too
            u = obs["vector"]
            assert math.degrees(math.atan2(u[0], u[2])) == pytest.approx(x, abs=0.01)


# --------------------------------------------------------------------------- centring

def test_centring_converges_within_tolerance_in_bounded_moves(served):
    tol, max_moves = 15.0, 6
    record = []
    for seed in range(10):
        srv = served(100 + seed)
        profile = stand_format.from_dict(profile_of(srv, boresight="centre"))
        sigma = profile.instrument("st1").sigma_arcsec
        nominal = profile.nominal("T3", "st1:boresight")
        with RealStandSession(profile) as session:
            sent = spy_positions(session)
            c = session.centre_boresight("st1", tolerance_arcsec=tol, max_moves=max_moves)
        assert c.how == "centred" and c.instrument == "st1" and c.theodolite == "T3"
        assert 1 <= c.moves <= max_moves and len(sent) == c.moves + 1  # + the nominal
        assert sent[0] == pytest.approx(nominal) and sent[-1] == pytest.approx(c.setting)
        assert c.residual_arcsec <= tol
        # the truth agrees: the star at the centre is within the tolerance plus the noise of
        # the last star reading (4 sigma, two axes)
        assert true_offset_arcsec(srv, c.setting) < tol + 4 * math.sqrt(2) * sigma
        # and the nominal was really off (0.05..0.2 deg): centring was needed
        assert true_offset_arcsec(srv, nominal) > 150.0
        record.append((c.moves, round(c.residual_arcsec, 1)))
    print("moves, residual arcsec:", record)


def test_not_converging_is_reported_with_how_far_after_how_many_moves(served):
    srv = served(7)
    profile = stand_format.from_dict(profile_of(srv))
    with RealStandSession(profile) as session:
        with pytest.raises(DeviceError, match=r"did not converge in 5 moves.*\" from the "
                                              r"boresight .* after 5 moves, tolerance 0.001\""):
            session.centre_boresight(tolerance_arcsec=0.001, max_moves=5)
        assert "st1" not in session.centres
        # the star outside the field of view: said so, nothing recorded
        hz, v = profile.nominal("T3", "st1:boresight")
        with pytest.raises(DeviceError, match="sees no star with T3 at Hz"):
            session.centre_boresight(start=(hz + 30.0, v))
        assert "st1" not in session.centres


def test_tracker_rolled_180_deg(served):
    """Rolled by 180 deg about its boresight the tracker moves the star against the plan's
    geometry: centring by the plan's sensitivity stops at once and says so; the probed
    sensitivity does not depend on the roll and converges."""
    srv = served(8)
    att = srv.shared.truth.attitude
    att["st1.internal"] = np.diag([-1.0, -1.0, 1.0]) @ att["st1.internal"]
    profile = stand_format.from_dict(profile_of(srv))
    with RealStandSession(profile, sensitivity="plan") as session:
        with pytest.raises(DeviceError, match="took the star away from the boresight.*after 1 "
                                              "moves"):
            session.centre_boresight()
    with RealStandSession(profile) as session:
        c = session.centre_boresight(tolerance_arcsec=15.0)
    assert c.moves <= 4 and c.residual_arcsec <= 15.0
    j = np.array(c.sensitivity)
    assert j == pytest.approx(-scanplan.fov_sensitivity(c.setting), abs=0.05)


def test_hand_turned_projection_theodolite_is_pointed_by_the_operator(served):
    """A hand-read T3: the operator is asked to read with target {"type": "star", "point":
    "boresight"}; a pointing outside the tolerance is refused with the star's offset, the
    next one is taken as the centre."""
    srv = served(9)
    doc = profile_of(srv, boresight="centre", plugin="manual-theodolite",
                     settings={"instrument": "Wild T2"})
    profile = stand_format.from_dict(doc)
    true_hz, true_v = reading_from_los(srv.shared.target_los("T3", "st1:boresight"))
    prompts = []

    class Operator:
        def point(self, prompt):
            raise AssertionError("a hand-read theodolite is read, not only pointed")

        def read(self, prompt):
            prompts.append(prompt)
            off = 60.0 * ARCSEC_DEG if len(prompts) == 1 else 0.0
            hz, v = true_hz, true_v + off
            srv.shared.point("T3", hz, v)  # the person turns the telescope
            return {"hz_deg": hz, "v_deg": v, "circle": "I"}

    with RealStandSession(profile, operator=Operator()) as session:
        c = session.centre_boresight(tolerance_arcsec=20.0)
    assert c.how == "operator" and c.moves == 2
    assert c.setting == pytest.approx((true_hz, true_v))
    first, second = prompts
    assert first.action == "read" and first.device == "T3" and first.circle == "I"
    assert first.target["type"] == "star" and first.target["point"] == "boresight"
    nominal = profile.nominal("T3", "st1:boresight")
    assert first.target["setting"] == pytest.approx({"hz_deg": nominal[0],
                                                     "v_deg": nominal[1]})
    assert "from the boresight of st1" in second.instruction  # told how far it was


# --------------------------------------------------------------------------- sessions

def sigmas_from_truth(store, sid, srv, src="st1.internal", dst="st1.cube"):
    (r,) = [r for r in store.results(sid) if (r.src, r.dst) == (src, dst)]
    assert r.covariance_axes == "src"
    e = Rotation.from_matrix(np.array(r.matrix).T
                             @ srv.shared.truth.transition(src, dst)).as_rotvec()
    return math.sqrt(float(e @ np.linalg.solve(np.array(r.covariance), e)))


def test_op2a_session_with_centring_completes_close_to_the_truth(served, tmp_path,
                                                                 monkeypatch, capsys):
    import json

    srv = served(5)
    path = tmp_path / "stand.json"
    path.write_text(json.dumps(profile_of(srv, boresight="centre")), encoding="utf-8")
    db = tmp_path / "s.db"
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))
    code = cli.main(["scan", "--stand", str(path), "--op", "stage1-op2a", "--db", str(db),
                     "--timeout", "2"])
    assert code == 0, capsys.readouterr().err
    store = st.open_store(db, create=False)
    try:
        (sess,) = store.list_sessions()
        assert sess.effective_status == "complete"
        stars = [o.data for o in store.observations(sess.id) if o.type == "star"]
        assert len(stars) == 14
        centres = {json.dumps(o["boresight"], sort_keys=True) for o in stars}
        assert len(centres) == 1  # one centre for the whole cross
        c = stars[0]["boresight"]
        assert c["how"] == "centred" and c["residual_arcsec"] <= 20.0
        assert true_offset_arcsec(srv, (c["hz_deg"], c["v_deg"])) < 20.0 + 20.0
        # the readings are the nodes around the centre (theodolite noise: 3")
        plan = scanplan.crosshair_plan(14, boresight=(c["hz_deg"], c["v_deg"]))
        for o in stars:
            s = line_of_sight(o["hz_deg"], o["v_deg"])
            a = math.degrees(math.acos(min(1.0, float(s @ plan.nodes[o["point"]]
                                                      .line_of_sight()))))
            assert a * 3600.0 < 20.0
        assert sigmas_from_truth(store, sess.id, srv) < 4.0
    finally:
        store.close()


def test_resumed_session_uses_the_same_centre(served, tmp_path):
    srv = served(6)
    profile = stand_format.from_dict(profile_of(srv, boresight="centre"))
    reg = registry()
    op, _ = stand_operation(reg, "stage1-op2a", profile)
    store = st.open_store(tmp_path / "s.db")
    try:
        sid = store.create_session(operator="t", stand=profile.name, operation="stage1-op2a",
                                   setup=profile.setup_document(), planned_steps=op.total)
        control = ScanControl()

        def stop_after_three_stars(ev):
            if ev.type == "star" and ev.observation["point"] == 2:
                control.abort()

        with RealStandSession(profile, registry=reg) as first:
            out = ScanRunner(store, sid, op, first.measure, control=control,
                             on_observation=stop_after_three_stars).run()
            centre = first.centres["st1"]
        assert out.status == "interrupted"
        with RealStandSession(profile, registry=reg) as second:
            second.centre_boresight = None  # it must not centre again
            assert second.restore(store.observations(sid))["st1"].setting == centre.setting
            sent = spy_positions(second)
            out = ScanRunner(store, sid, op, second.measure).run()
        assert out.status == "complete"
        stars = {o.step: o.data for o in store.observations(sid) if o.type == "star"}
        assert {o["boresight"]["hz_deg"] for o in stars.values()} == {centre.hz_deg}
        nodes = {ps.index: ps.payload.node for ps in op.steps([]) if ps.type == "star"}
        resumed = [k for k in sorted(stars) if stars[k]["point"] > 2]
        assert len(sent) >= len(resumed)
        for k, setting in zip(resumed, sent[-len(resumed):], strict=True):
            assert setting == pytest.approx(scanplan.node_setting(centre.setting,
                                                                  nodes[k].offset_deg))
    finally:
        store.close()
