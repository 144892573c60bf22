"""Stage II on the virtual stand served on ptys: `scan --stand FILE --op stage2-v1|stage2-v2`
(mutual sightings and autocollimations around the spacecraft, motorised, no prompt) and
`scan --op stage2 --from IDS` (Stage I op 2a + Stage II variant 1 of one seed:
M[body <- st1.internal] by the cube path), in process.

Every stored result is compared with the spacecraft truth of the served stand (its truth
document's ``spacecraft``) against its stored covariance.
"""
from __future__ import annotations

import json
import math
import os
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from staralign.core import stage2_procedures as sp
from staralign.core import store as st
from staralign.core.pluginapi import PluginRegistry
from staralign.sim import stand_server
from staralign.sim.stage2 import SpacecraftTruth

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty") or sys.platform == "win32",
                                reason="pseudo-terminals need POSIX")

SEED = 5
#: 3 sightings read from both ends + 7 autocollimations, face I, one reading each
STEPS = 13


class Served:
    def __init__(self, setup, seed, path):
        self.srv = stand_server.serve_stand(seed, "pty", setup=setup)
        self.profile = stand_server.stand_profile(self.srv)
        self.truth = stand_server.truth_document(self.srv.shared)
        self.path = path
        path.write_text(json.dumps(self.profile), encoding="utf-8")

    def spacecraft(self) -> SpacecraftTruth:
        return SpacecraftTruth.from_dict(self.truth["spacecraft"])

    def stop(self):
        self.srv.stop()


@pytest.fixture
def serve(tmp_path):
    served = []

    def make(setup, seed=SEED):
        served.append(Served(setup, seed, tmp_path / f"{setup}-{seed}.json"))
        return served[-1]

    try:
        yield make
    finally:
        for s in served:
            s.stop()


def error_of(matrix, truth) -> np.ndarray:
    """Log(truth^T M): the error in src axes."""
    return Rotation.from_matrix(np.asarray(truth).T @ np.asarray(matrix)).as_rotvec()


def mahalanobis(e, cov) -> float:
    return math.sqrt(float(e @ np.linalg.solve(np.asarray(cov, float), e)))


def scan(run_cli, stand, db, op, *more):
    return run_cli("scan", "--stand", str(stand.path), "--op", op, "--db", str(db),
                   "--timeout", "2", *more)


def test_plans_come_from_the_profile_and_bad_plans_are_named(serve):
    reg = PluginRegistry()
    reg.discover()
    for setup in ("stage2-v1", "stage2-v2"):
        s = serve(setup)
        settings = s.profile["operations"][setup]
        op = reg.create(setup, settings)
        looks = sp.parse_looks(settings["looks"])
        pairs = sp.parse_sightings(settings["sightings"])
        plan = op.plan()
        assert op.total == 2 * len(pairs) + len(looks) == STEPS
        assert [(x.theodolite, x.frame, x.face) for x in plan
                if x.kind == "autocollimation"] == looks
        assert {(x.theodolite, x.target) for x in plan if x.kind == "sighting"} == \
            {p for a, b in pairs for p in ((a, b), (b, a))}
        # every pointing of the plan has a nominal setting in the written profile
        nominal = {t["id"]: t["nominal"] for t in s.profile["theodolites"]}
        for x in plan:
            key = x.target if x.kind == "sighting" else f"{x.frame}:{x.face}"
            assert key in nominal[x.theodolite]
        s.stop()
    one_face = sp.SurveyConfig(reference="A", sightings=[("A", "B")],
                               looks=[("A", "sc.cube", "-X"), ("B", "sc.cube", "-Y"),
                                      ("A", "st1.cube", "-X"), ("C", "st1.cube", "+Y")])
    probs = one_face.problems()
    assert any("theodolite C" in p and "not linked" in p for p in probs)
    with pytest.raises(sp.SurveyError, match="theodolite C"):
        sp.SurveyV1(one_face)
    lonely = sp.SurveyConfig(reference="A", sightings=[("A", "B")],
                             looks=[("A", "sc.cube", "-X"), ("B", "sc.cube", "-Y"),
                                    ("A", "st1.cube", "-X")])
    with pytest.raises(sp.SurveyError, match=r"st1\.cube: 1 face"):
        sp.SurveyV1(lonely)
    with pytest.raises(sp.SurveyError, match="THEODOLITE:FRAME:FACE"):
        sp.parse_looks("T1:sc.cube")


@pytest.mark.parametrize("setup,cubes", [("stage2-v1", ("st1.cube", "st2.cube")),
                                         ("stage2-v2", ("sim1.cube", "sim2.cube"))])
def test_variant_runs_with_no_prompt_and_agrees_with_the_truth(serve, run_cli, tmp_path,
                                                               setup, cubes):
    s = serve(setup)
    db = tmp_path / "s.sqlite"
    r = scan(run_cli, s, db, setup)
    assert r.code == 0, r.err
    assert f"complete, {STEPS}/{STEPS} observations stored" in r.out
    sc = s.spacecraft()
    store = st.open_store(db, create=False)
    try:
        sess = store.get_session(1)
        assert sess.operation == setup and sess.n_observations == STEPS
        results = store.results(1)
        pairs = {(x.src, x.dst) for x in results}
        for c in cubes:  # every cube linked to the spacecraft cube (one direction or the other)
            assert (c, "sc.cube") in pairs or ("sc.cube", c) in pairs
        for x in results:
            assert x.operation == "stage2"
            e = error_of(x.matrix, sc.transition(x.src, x.dst))
            assert mahalanobis(e, x.covariance) < 4.0 * math.sqrt(3.0), (x.src, x.dst)
        # the operation's own processing of the same stored readings agrees with the truth
        reg = PluginRegistry()
        reg.discover()
        op = reg.create(setup, s.profile["operations"][setup])
        from staralign.core import export
        res = op.run({"observations": export.observation_document(store, 1)})
    finally:
        store.close()
    for c in cubes:
        t = res.transitions()[f"sc.cube<-{c}"]
        e = error_of(t.matrix, sc.transition(c, "sc.cube"))
        assert mahalanobis(e, t.cov_src) < 4.0 * math.sqrt(3.0), c
        assert np.all(np.sqrt(np.diag(t.cov_src)) < 10 * 4.85e-6)  # a few arcsec, not zero
        assert np.all(np.sqrt(np.diag(t.cov_src)) > 0.5 * 4.85e-6)


def test_stage2_from_stage1_and_variant1_sessions(serve, run_cli, tmp_path):
    db = tmp_path / "s.sqlite"
    s1 = serve("op2a")
    assert scan(run_cli, s1, db, "stage1-op2a").code == 0
    s1.stop()
    s2 = serve("stage2-v1")
    r = scan(run_cli, s2, db, "stage2-v1")
    assert r.code == 0, r.err
    sc = s2.spacecraft()
    # the op 2a stand and the spacecraft share st1: the same M[st1.cube <- st1.internal]
    t1 = {(t["from"], t["to"]): np.array(t["matrix"]) for t in s1.truth["transitions"]}
    m_ci = t1.get(("st1.internal", "st1.cube"))
    if m_ci is None:
        m_ci = t1[("st1.cube", "st1.internal")].T
    assert np.allclose(m_ci, sc.transition("st1.internal", "st1.cube"), atol=1e-12)

    r = run_cli("scan", "--stand", str(s2.path), "--op", "stage2", "--from", "1,2",
                "--db", str(db))
    assert r.code == 0, r.err
    assert "M[body <- st1.internal] #cube" in r.out
    store = st.open_store(db, create=False)
    try:
        sess = store.get_session(3)
        assert sess.params["sources"] == [1, 2]
        res = {(x.src, x.dst, (x.provenance or {}).get("path")): x for x in store.results(3)}
        op2a = next(x for x in store.results(1) if x.src == "st1.internal")
        v1 = next(x for x in store.results(2) if {x.src, x.dst} == {"st1.cube", "sc.cube"})
    finally:
        store.close()
    chain = res[("st1.internal", "body", "cube")]
    truth = sc.transition("st1.internal", "body")
    e = error_of(chain.matrix, truth)
    assert mahalanobis(e, chain.covariance) < 4.0 * math.sqrt(3.0)
    # independent recomputation: M[body <- sc.cube] M[sc.cube <- st1.cube] M[st1.cube <- int]
    m_v1 = np.array(v1.matrix) if v1.dst == "sc.cube" else np.array(v1.matrix).T
    expect = sc.transition("sc.cube", "body") @ m_v1 @ np.array(op2a.matrix)
    assert np.allclose(np.array(chain.matrix), expect, atol=1e-9)
    # covariance: the two sessions are independent, so the chain's is the sum of theirs
    c_ci = np.array(op2a.covariance)
    c_v1 = np.array(v1.covariance)  # src axes of the stored transition
    if v1.dst != "sc.cube":  # stored as B = M[st1.cube <- sc.cube]: e(B^T) = -B e(B)
        c_v1 = np.array(v1.matrix) @ c_v1 @ np.array(v1.matrix).T
    a = np.array(op2a.matrix)
    assert np.allclose(np.array(chain.covariance), c_ci + a.T @ c_v1 @ a, rtol=1e-6,
                       atol=1e-16)


def test_errors_are_named(serve, run_cli, tmp_path):
    db = tmp_path / "s.sqlite"
    s1 = serve("op2a")
    assert scan(run_cli, s1, db, "stage1-op2a").code == 0
    # Stage II on the Stage I stand: the plan's theodolites and cubes are not there
    r = scan(run_cli, s1, db, "stage2-v1")
    assert r.code != 0
    assert "stage2-v1" in r.err and "T1@S1" in r.err, r.err
    s1.stop()
    s2 = serve("stage2-v1")
    # no Stage II session given: the combination says why, nothing stored
    r = run_cli("scan", "--stand", str(s2.path), "--op", "stage2", "--from", "1",
                "--db", str(db))
    assert r.code != 0 and "no Stage II link" in r.err, r.err
    # a session that does not exist
    r = run_cli("scan", "--stand", str(s2.path), "--op", "stage2", "--from", "1,9",
                "--db", str(db))
    assert r.code != 0 and "9" in r.err
    store = st.open_store(db, create=False)
    try:
        assert [x.id for x in store.list_sessions()] == [1]
    finally:
        store.close()
