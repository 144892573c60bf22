"""The set-ups of Stage I ops 1, 2a and 2b on the virtual stand served on ptys
(``staralign simulate stand --setup``), scanned through the real GeoCOM and STL/1 drivers, and
hand-read theodolites (``--manual``) answered by a scripted operator over ``--json-lines``.

Expected results come from the truth document (``M[to <- from]``) and, for fine pointing, from
angles between the true lines of sight; every result is compared with the truth against the
stored covariance.
"""
from __future__ import annotations

import json
import math
import os
import sys

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from stand_helpers import PtyStand, ScriptedOperator, run_json_lines
from staralign.core import stand as stand_format
from staralign.core import store as st
from staralign.sim import stand_server

pytestmark = pytest.mark.skipif(not hasattr(os, "openpty") or sys.platform == "win32",
                                reason="pseudo-terminals need POSIX")

SEED = 4
WINDOW = 0.0087  # the GeoCOM driver's default fine-pointing search window (rad, each circle)
#: what every set-up has in front of each theodolite (the tasks of ops 1, 2a, 2b)
TARGETS = {
    "op1": {"T1": {"bracket.cube:-X", "st1.mount:+Z", "T2", "T3"},
            "T2": {"bracket.cube:+Y", "st1.mount:+Y", "T1", "T3"},
            "T3": {"T1", "T2"}},
    "op2a": {"T1": {"st1.cube:-X", "T2", "T3"},
             "T2": {"st1.cube:-Z", "T1", "T3"},
             "T3": {"T1", "T2", "st1:boresight"}},
    "op2b": {"T1": {"st1.cube:-X", "bracket.cube:-X", "T2", "T3"},
             "T2": {"st1.cube:-Z", "bracket.cube:+Y", "T1", "T3"},
             "T3": {"T1", "T2", "st1:boresight"}},
}
FRAMES = {"op1": {"bracket.cube", "st1.mount"}, "op2a": {"st1.cube"},
          "op2b": {"st1.cube", "bracket.cube"}}


def coupled(seed, setup):
    layout, truth = stand_server.stage1_setup_stand(seed, setup)
    return stand_server.CoupledStand(layout, truth, seed)


def angle_deg(a, b):
    c = float(np.dot(a, b) / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(max(-1.0, min(1.0, c))))


def truth_matrix(truth, frm, to):
    for t in truth["transitions"]:
        if (t["from"], t["to"]) == (frm, to):
            return np.array(t["matrix"])
        if (t["from"], t["to"]) == (to, frm):
            return np.array(t["matrix"]).T
    raise KeyError((frm, to))


def sigmas_from_truth(store, sid, truth, src, dst):
    """Mahalanobis distance from the truth of the stored M[dst <- src] (stored either way)."""
    for r in store.results(sid):
        if {r.src, r.dst} == {src, dst}:
            assert r.covariance_axes == "src"
            e = Rotation.from_matrix(np.array(r.matrix).T
                                     @ truth_matrix(truth, r.src, r.dst)).as_rotvec()
            return math.sqrt(float(e @ np.linalg.solve(np.array(r.covariance), e)))
    raise AssertionError(f"no result M[{dst} <- {src}] in session {sid}")


# --------------------------------------------------------------------------- set-ups

def test_each_setup_serves_its_targets_only():
    """From every nominal setting, fine pointing locks on that target; the frames of another
    set-up are not there: pointing where they would be finds nothing, or the mirror that does
    stand there (the op 1 plane mirror and the op 2a cube face are minutes apart)."""
    near = 0
    for seed in range(6):
        stands = {s: coupled(seed, s) for s in stand_server.STAGE1_SETUPS}
        for setup, shared in stands.items():
            nominal = stand_server.nominal_settings(shared, np.random.default_rng([seed, 3]))
            assert {t: set(row) for t, row in nominal.items()} == TARGETS[setup]
            for tid, row in nominal.items():
                assert {k.partition(":")[0] for k in shared.targets(tid) if ":" in k} <= \
                    FRAMES[setup]
                for key, s in row.items():
                    if key.endswith(":boresight"):
                        continue
                    shared.point(tid, s["hz_deg"], s["v_deg"])
                    assert shared.fine_adjust(tid, WINDOW, WINDOW) == key, (seed, setup, key)
            for other, o in stands.items():  # where the other set-ups' mirrors would be
                for tid, keys in TARGETS[other].items():
                    for key in keys - TARGETS[setup][tid]:
                        if key.endswith(":boresight"):
                            continue
                        shared.aim(tid, o.target_los(tid, key))
                        got = shared.fine_adjust(tid, WINDOW, WINDOW)
                        assert got is None or got in TARGETS[setup][tid], (setup, key, got)
        # the op 1 plane mirror lies near the op 2a cube face (both face T1, minutes apart):
        # from one, T1 finds the other when that is the one standing there
        plane = stands["op1"].target_los("T1", "st1.mount:+Z")
        cube = stands["op2a"].target_los("T1", "st1.cube:-X")
        assert angle_deg(plane, cube) < 1.5
        for setup, los, key in (("op1", cube, "st1.mount:+Z"), ("op2a", plane, "st1.cube:-X")):
            stands[setup].aim("T1", los)
            got = stands[setup].fine_adjust("T1", WINDOW, WINDOW)
            if angle_deg(plane, cube) < 0.45:  # within the search window on both circles
                near += 1
                assert got == key, (seed, setup)
            else:
                assert got in (key, None), (seed, setup)
    assert near >= 4  # the close case happened


def test_one_truth_for_every_setup_and_profiles_of_one_stand():
    docs = {s: stand_server.truth_document(coupled(SEED, s)) for s in stand_server.STAGE1_SETUPS}
    ref = {(t["from"], t["to"]): t["matrix"] for t in docs["op2a"]["transitions"]}
    assert ("bracket.cube", "st1.mount") in ref and ("st1.internal", "st1.cube") in ref
    for setup, doc in docs.items():
        assert doc["setup"] == setup
        assert {(t["from"], t["to"]): t["matrix"] for t in doc["transitions"]} == ref
        assert doc["frames"] == docs["op2a"]["frames"]
        assert doc["theodolites"] == docs["op2a"]["theodolites"]
    # the op 2b set-up is the stand served before set-ups existed: same frames, same truth
    layout, truth = stand_server.stage1_stand(SEED)
    for f in ("st1.internal", "st1.cube", "bracket.cube"):
        assert np.array_equal(truth.attitude[f], coupled(SEED, "op2b").truth.attitude[f])
    # the mounting plane mirror's wedge: its normal is not the mount's ideal +Z
    n = np.array(docs["op1"]["frames"]["st1.mount"]["faces"]["+Z"])
    assert 5.0 < angle_deg(n, [0.0, 0.0, 1.0]) * 3600.0 < 60.0


def test_cli_setup_and_manual(run_cli, tmp_path):
    out, tru = tmp_path / "s.json", tmp_path / "t.json"
    r = run_cli("simulate", "stand", "--pty", "--setup", "op1", "--manual", "T2", "--seed", "2",
                "--stand-out", out, "--truth-out", tru, "--seconds", "0.1", "--json")
    assert r.code == 0, r.err
    head = json.loads(r.out.splitlines()[0])
    assert head["setup"] == "op1" and head["manual"] == ["T2"]
    assert set(head["devices"]) == {"T1", "T3"}  # no tracker without the instrument
    p = stand_format.load(out)
    assert p.theodolite("T2").plugin == "manual-theodolite"
    assert "port" not in p.theodolite("T2").settings
    assert p.theodolite("T1").settings["port"] == head["devices"]["T1"]["url"]
    assert p.instruments == () and p.extra["setup"] == "op1"
    assert set(p.theodolite("T1").nominal) == TARGETS["op1"]["T1"]
    truth = json.loads(tru.read_text())
    assert truth["setup"] == "op1" and truth["seed"] == 2
    # every frame's calibration is the truth's, whether it stands there or not
    for f in p.frames:
        if f.faces:
            assert np.allclose([f.faces[k] for k in f.faces],
                               [truth["frames"][f.id]["faces"][k] for k in f.faces])
    for args, msg in ((["--setup", "op9"], "unknown set-up 'op9'"),
                      (["--manual", "T9"], "no theodolite T9"),
                      (["--manual", "T1,"], "theodolite ids")):
        r = run_cli("simulate", "stand", *args, "--seconds", "0")
        assert r.code == 2 and msg in r.err, r.err


# --------------------------------------------------------------------------- scans

def scan(stand: PtyStand, tmp_path, op, operator=None):
    path = stand.write(tmp_path / f"{op}.json")
    db = tmp_path / f"{op}.db"
    code, err, console = run_json_lines(["scan", "--stand", path, "--op", op, "--db", db,
                                         "--timeout", "2", "--json-lines"], operator)
    assert code == 0, err
    assert console.summary["status"] == "complete"
    return db, console


def test_op1_scan_on_the_op1_setup(tmp_path):
    stand = PtyStand(SEED, "op1")
    try:
        db, console = scan(stand, tmp_path, "stage1-op1")
        assert console.prompts == []  # motorised, fine pointing: nobody asked
        kinds = {(a["observation"].get("frame"), a["observation"].get("face"))
                 for a in console.acks}
        assert {("st1.mount", "+Z"), ("st1.mount", "+Y"), ("bracket.cube", "-X"),
                ("bracket.cube", "+Y")} <= kinds
        assert stand.served.shared.locked_on("T2") == "st1.mount:+Y"
        s = st.open_store(db, create=False)
        try:
            assert sigmas_from_truth(s, 1, stand.truth, "st1.mount", "bracket.cube") < 4.0
        finally:
            s.close()
    finally:
        stand.stop()


def test_op2b_scan_on_the_op2b_setup(tmp_path):
    stand = PtyStand(SEED, "op2b")
    try:
        db, console = scan(stand, tmp_path, "stage1-op2b")
        assert console.prompts == []
        assert sum(a["observation"]["type"] == "star" for a in console.acks) == 14
        s = st.open_store(db, create=False)
        try:
            for src in ("st1.internal", "st1.cube"):
                assert sigmas_from_truth(s, 1, stand.truth, src, "bracket.cube") < 4.0, src
        finally:
            s.close()
    finally:
        stand.stop()


@pytest.mark.parametrize("manual", [("T2",), ("T2", "T3")])
def test_hand_read_theodolites_answered_by_a_scripted_operator(tmp_path, manual):
    """Op 2a with T2 (and T3, the projection theodolite) read by eye: every one of their
    steps is a read prompt, answered from the truth with the theodolite's noise; a hand-read
    T3 turned by the scripted operator sends the star into the tracker served on its pty."""
    stand = PtyStand(SEED, "op2a", manual=manual)
    try:
        operator = ScriptedOperator(stand, SEED)
        db, console = scan(stand, tmp_path, "stage1-op2a", operator)
        prompts = console.prompts
        assert prompts and {p["device"] for p in prompts} == set(manual)
        assert all(p["action"] == "read" for p in prompts)
        by_device = {}
        for a in console.acks:
            by_device.setdefault(a["observation"]["theodolite"], []).append(a["step"])
        assert sorted(p["step"] for p in prompts) == sorted(
            k for t in manual for k in by_device[t])
        if "T3" in manual:
            stars = [p for p in prompts if p["target"]["type"] == "star"]
            assert len(stars) == 14 and all("setting" in p for p in stars)
        s = st.open_store(db, create=False)
        try:
            roles = {i.role: i for i in s.instruments(1)}
            assert roles["T2"].model == "TS30 SIM"
            assert sigmas_from_truth(s, 1, stand.truth, "st1.internal", "st1.cube") < 4.0
        finally:
            s.close()
    finally:
        stand.stop()


def test_scripted_operator_from_a_truth_document_reads_what_the_served_stand_shows():
    """The truth document of another process gives the scripted operator the same lines of
    sight as the stand served here."""
    shared = coupled(SEED, "op1")
    served = ScriptedOperator(shared, SEED)
    from_doc = ScriptedOperator(json.loads(json.dumps(stand_server.truth_document(shared))),
                                SEED)
    prompts = [{"step": 0, "action": "read", "device": "T2", "circle": "I",
                "target": {"type": "autocollimation", "frame": "st1.mount", "face": "+Y"}},
               {"step": 1, "action": "read", "device": "T1", "circle": "II",
                "target": {"type": "sighting", "theodolite": "T2"}}]
    for p in prompts:
        assert angle_deg(served.line_of_sight(p), from_doc.line_of_sight(p)) < 1e-9
        a, b = served.answer(p), from_doc.answer(p)
        assert a["circle"] == b["circle"] == p["circle"]
        assert abs(a["v_deg"] - b["v_deg"]) < 30 / 3600 and (p["circle"] == "II") == \
            (a["v_deg"] > 180)
    # served: the operator's hands turned the telescope onto the mirror
    assert angle_deg(shared.line_of_sight("T2")[0],
                     shared.target_los("T2", "st1.mount:+Y")) < 1e-9


def test_each_set_up_of_one_seed_has_its_own_reading_noise():
    """Ops 3/4 combine the op 1, 2a and 2b sessions of one stand: their reading errors must be
    independent, not the same draws at the same step positions."""
    readings = {}
    for setup in ("op1", "op2a", "op2b"):
        c = coupled(5, setup)
        c.point("T1", 10.0, 90.0)
        readings[setup] = [c.reading("T1")[:2] for _ in range(3)]
    assert len({tuple(r) for r in readings.values()}) == 3
    again = coupled(5, "op1")
    again.point("T1", 10.0, 90.0)
    assert [again.reading("T1")[:2] for _ in range(3)] == readings["op1"]  # reproducible
