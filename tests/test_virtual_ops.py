"""Every Stage I operation on the in-process virtual stand: ``staralign scan --simulated --op
stage1-op1|stage1-op2a|stage1-op2b`` (each planned by its operation plugin on the matching set-up
of one truth per seed), ``resume`` after a Ctrl-C, and ops 3/4 from the stored sessions
(``--op stage1-op34 --from IDS``).

Results are compared with the truth rebuilt here from the seed
(:func:`staralign.sim.simulator.stage1_setup_stand`) against their stored covariances.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from staralign.core import store as st
from staralign.core.pluginapi import default_registry
from staralign.sim import simulator as sim
from staralign.sim import virtual as vs

SEED = 5
SETUPS = {"stage1-op1": "op1", "stage1-op2a": "op2a", "stage1-op2b": "op2b"}


def lines(out: str) -> list[dict]:
    return [json.loads(x) for x in out.splitlines() if x.strip()]


def truth_matrix(seed: int, src: str, dst: str) -> np.ndarray:
    """``M[dst <- src]`` of the virtual stand of ``seed``."""
    _, truth = sim.stage1_setup_stand(seed, "op2b")
    return truth.transition(src, dst)


def sigmas_off(r, seed: int) -> tuple[np.ndarray, float]:
    """The error of a stored result against the truth, per axis in sigmas (src axes), and its
    Mahalanobis distance in the stored covariance."""
    assert r.covariance_axes == "src"
    e = Rotation.from_matrix(np.array(r.matrix).T @ truth_matrix(seed, r.src, r.dst)).as_rotvec()
    cov = np.array(r.covariance)
    return np.abs(e) / np.sqrt(np.diag(cov)), math.sqrt(float(e @ np.linalg.solve(cov, e)))


def planned_total(op_id: str) -> int:
    """How many steps the registry's plugin plans with the shipped profile's settings."""
    reg = default_registry()
    settings = vs.virtual_profile().operation_settings(op_id, reg.get(op_id).manifest)
    return reg.create(op_id, settings).total


def session_of(db, sid: int):
    s = st.open_store(db)
    try:
        return (s.get_session(sid), s.observations(sid),
                [r for r in s.results(sid)])
    finally:
        s.close()


@pytest.mark.parametrize("op_id", ["stage1-op1", "stage1-op2b"])
def test_op1_and_op2b_complete_and_agree_with_the_truth(run_cli, tmp_path, op_id):
    db = tmp_path / "v.db"
    r = run_cli("scan", "--simulated", "--op", op_id, "--seed", SEED, "--db", db,
                "--json-lines")
    assert r.code == 0, r.err
    out = lines(r.out)
    head, acks, summary = out[0], [x for x in out if "step" in x], out[-1]["summary"]
    total = planned_total(op_id)
    assert head["planned"] == total and head["operation"] == op_id
    assert sorted(a["step"] for a in acks) == list(range(total))
    assert summary["status"] == "complete" and summary["stored"] == total
    sess, obs, results = session_of(db, head["session"])
    assert sess.operation == op_id and sess.params["kind"] == vs.SIM_PLUGIN_PARAMS_KIND
    assert sess.params["setup"] == SETUPS[op_id] and sess.params["settings"]
    assert [o.data for o in obs] == [a["observation"] for a in acks]
    # the set-up's frames, the instrument only where it stands
    frames = {f["id"] for f in sess.setup["frames"]}
    assert ("st1.mount" in frames) == (op_id == "stage1-op1")
    assert bool(sess.setup["instruments"]) == (op_id == "stage1-op2b")
    want = ({("st1.mount", "bracket.cube")} if op_id == "stage1-op1" else
            {("st1.internal", "st1.cube"), ("st1.internal", "bracket.cube"),
             ("st1.cube", "bracket.cube")})
    assert {frozenset((x.src, x.dst)) for x in results} == {frozenset(p) for p in want}
    for x in results:
        axes, dist = sigmas_off(x, SEED)
        assert np.all(axes < 4.0) and dist < 4.0, (x.src, x.dst, axes, dist)


def test_each_set_up_has_noise_of_its_own():
    """The same step of op 2a and op 2b (a mutual sighting) is read with different noise."""
    a = vs.VirtualStandSession.build(vs.simulated_params(seed=SEED, points=14, delay=0),
                                     serial=False)
    b = vs.VirtualStandSession.build(
        vs.simulated_params(seed=SEED, points=14, delay=0, op="stage1-op2b"), serial=False)
    for s in (a, b):
        s.connect()
    try:
        sa, sb = next(iter(a.procedure.steps([]))), next(iter(b.procedure.steps([])))
        assert sa.spec == sb.spec and sa.index == sb.index == 0
        oa, ob = a.measure(sa), b.measure(sb)
        assert oa["hz_deg"] != ob["hz_deg"]
        assert abs(oa["hz_deg"] - ob["hz_deg"]) * 3600 < 30  # both near the true direction
    finally:
        a.close()
        b.close()


def test_op2a_through_its_plugin_takes_the_default_sessions_observations(run_cli, tmp_path):
    """``scan --simulated`` (op 2a, planned by procedures.Op2a as before) and the plan of the
    registry's stage1-op2a plugin with the settings stored with the session take exactly the
    same observations; ``--op stage1-op2a`` is the default."""
    db = tmp_path / "v.db"
    assert run_cli("scan", "--simulated", "--seed", 3, "--db", db).code == 0
    r = run_cli("scan", "--simulated", "--op", "stage1-op2a", "--seed", 3, "--db", db)
    assert r.code == 0, r.err
    sess, obs, _ = session_of(db, 1)
    _, obs2, _ = session_of(db, 2)
    assert [o.data for o in obs] == [o.data for o in obs2]
    assert sess.operation == "stage1-op2a" and sess.params["procedure"] == "procedures.Op2a"
    plugin = default_registry().create("stage1-op2a", sess.params["settings"])
    again = vs.VirtualStandSession.build(sess.params)  # as the scan ran it: T3 via GeoCOM
    again.connect()
    try:
        steps = list(plugin.steps([]))
        assert len(steps) == len(obs) == sess.planned_steps
        for step, o in zip(steps, obs, strict=True):
            assert step.index == o.step
            assert json.dumps({**again.measure(step), "type": o.type}, sort_keys=True) == \
                json.dumps(o.data, sort_keys=True)
    finally:
        again.close()


@pytest.mark.parametrize(("op_id", "stop_at"), [("stage1-op1", 3), ("stage1-op2b", 13)])
def test_resume_after_ctrl_c_completes_with_no_step_twice(run_cli, tmp_path, monkeypatch,
                                                          op_id, stop_at):
    ref = tmp_path / "ref.db"
    assert run_cli("scan", "--simulated", "--op", op_id, "--seed", SEED, "--db", ref).code == 0
    db = tmp_path / "cut.db"
    measure = vs.VirtualStandSession.measure
    calls = []

    def ctrl_c(self, step):
        calls.append(step.index)
        if len(calls) == stop_at:
            raise KeyboardInterrupt
        return measure(self, step)

    monkeypatch.setattr(vs.VirtualStandSession, "measure", ctrl_c)
    r = run_cli("scan", "--simulated", "--op", op_id, "--seed", SEED, "--db", db,
                "--json-lines")
    assert r.code == 130
    first = [x["step"] for x in lines(r.out) if "step" in x]
    assert first == list(range(stop_at - 1))
    sess, obs, _ = session_of(db, 1)
    assert sess.effective_status == "interrupted" and len(obs) == stop_at - 1
    monkeypatch.setattr(vs.VirtualStandSession, "measure", measure)
    r = run_cli("resume", "1", "--db", db, "--json-lines")
    assert r.code == 0, r.err
    out = lines(r.out)
    assert out[0]["resume"] is True and out[0]["stored"] == stop_at - 1
    second = [x["step"] for x in out if "step" in x]
    total = planned_total(op_id)
    assert sorted(first + second) == list(range(total))  # every step once
    assert out[-1]["summary"]["status"] == "complete"
    sess, obs, results = session_of(db, 1)
    _, ref_obs, ref_results = session_of(ref, 1)
    assert sess.effective_status == "complete"
    assert [(o.step, o.data) for o in obs] == [(o.step, o.data) for o in ref_obs]
    assert len(results) == len(ref_results) and results
    for a, b in zip(results, ref_results, strict=True):
        assert (a.src, a.dst) == (b.src, b.dst)
        assert np.allclose(a.matrix, b.matrix, rtol=0, atol=1e-12)
    assert run_cli("resume", "1", "--db", db).code != 0  # complete: nothing to resume


def test_ops34_from_the_simulated_sessions_of_one_seed(run_cli, tmp_path):
    db = tmp_path / "v.db"
    for op_id in ("stage1-op1", "stage1-op2a", "stage1-op2b"):
        assert run_cli("scan", "--simulated", "--op", op_id, "--seed", SEED, "--db", db).code == 0
    r = run_cli("scan", "--simulated", "--op", "stage1-op34", "--from", "3,1,2", "--db", db,
                "--json-lines")
    assert r.code == 0, r.err
    out = lines(r.out)
    assert out[0]["session"] == 4 and out[0]["sources"] == [1, 2, 3]
    summary = out[-1]["summary"]
    assert summary["status"] == "complete" and summary["results"] == 2
    two = summary["two_path"]
    sess, _, results = session_of(db, 4)
    assert sess.operation == "stage1-op34" and sess.params["sources"] == [1, 2, 3]
    assert {x.operation for x in results} == {"stage1.op3", "stage1.op4"}
    ests = {}
    for x in results:
        assert (x.src, x.dst) == ("st1.internal", "st1.mount")
        axes, dist = sigmas_off(x, SEED)
        assert np.all(axes < 4.0) and dist < 4.0, (x.operation, axes, dist)
        ests[x.operation] = x
    # the op 3 / op 4 difference, recomputed from the two stored results
    m3, m4 = (np.array(ests[k].matrix) for k in ("stage1.op3", "stage1.op4"))
    angle = np.degrees(np.linalg.norm(Rotation.from_matrix(m3.T @ m4).as_rotvec())) * 3600
    assert angle == pytest.approx(two["angle_arcsec"], rel=1e-6)
    assert two["consistent"] is True

    # a session of another seed's stand is refused, and nothing is stored
    assert run_cli("scan", "--simulated", "--op", "stage1-op1", "--seed", SEED + 1,
                   "--db", db).code == 0
    r = run_cli("scan", "--simulated", "--op", "stage1-op34", "--from", "5,2,3", "--db", db)
    assert r.code == 2
    assert f"seed {SEED}: sessions 2, 3" in r.err and f"seed {SEED + 1}: sessions 5" in r.err
    s = st.open_store(db)
    try:
        assert len(s.list_sessions()) == 5
    finally:
        s.close()


def test_what_the_virtual_stand_does_not_run_is_refused(run_cli, tmp_path):
    db = tmp_path / "v.db"
    r = run_cli("scan", "--simulated", "--op", "stage2", "--db", db)
    assert r.code == 2 and "stage1-op1, stage1-op2a, stage1-op2b" in r.err
    r = run_cli("scan", "--simulated", "--op", "stage1-op1", "--points", 10, "--db", db)
    assert r.code == 2 and "no scan points" in r.err
    r = run_cli("scan", "--simulated", "--op", "stage1-op2b", "--from", "1", "--db", db)
    assert r.code == 2
