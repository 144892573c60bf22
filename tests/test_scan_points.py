"""One range of scan points (core.scanplan.SCAN_POINTS) read by every command that takes
``--points``: each refuses the same values with the same message, and takes both ends."""
from __future__ import annotations

import json

import pytest
from staralign.app.cli import main
from staralign.core import scanplan

#: every command line that takes --points (the value appended last)
COMMANDS = [
    ["scan", "--simulated", "--db", "{tmp}/s.sqlite", "--points"],
    ["scan", "--stand", "{tmp}/no-such-stand.json", "--op", "stage1-op2a", "--db",
     "{tmp}/s.sqlite", "--points"],
    ["simulate", "stage1", "--out", "{tmp}/s1.json", "--points"],
    ["simulate", "stage2", "--variant", "1", "--stage1", "--out", "{tmp}/s2.json", "--points"],
    ["plan", "--points"],
    ["gui", "--demo", "--points"],
    ["demo", "--cli", "--points"],
]


def _run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse usage error
        rc = exc.code
    out, err = capsys.readouterr()
    return rc, out, err


def test_the_range_is_the_cross_the_code_builds():
    lo, hi = scanplan.SCAN_POINTS[0], scanplan.SCAN_POINTS[-1]
    # the smallest count is the centre and one node per arm; one fewer is no cross
    assert len(scanplan.crosshair_plan(lo, allow_any=True)) == lo
    assert set(scanplan.arm_lengths(lo).values()) == {1}
    with pytest.raises(ValueError):
        scanplan.crosshair_plan(lo - 1, allow_any=True)
    # the largest, 1 deg apart, stays inside the 20 deg field of view of the virtual stand
    plan = scanplan.crosshair_plan(hi, 1.0, allow_any=True)
    assert max(max(abs(h), abs(v)) for h, v in (n.offset_deg for n in plan)) < 20.0 / 2
    # the paper's 14..26 lies inside it
    assert set(scanplan.PAPER_POINTS) <= set(scanplan.SCAN_POINTS)
    assert (scanplan.PAPER_POINTS[0], scanplan.PAPER_POINTS[-1]) == (14, 26)


@pytest.mark.parametrize("bad", [scanplan.SCAN_POINTS[0] - 1, scanplan.SCAN_POINTS[-1] + 1, 0,
                                 -3, 1000])
def test_every_command_refuses_the_same_values_with_the_same_message(bad, capsys, tmp_path):
    lo, hi = scanplan.SCAN_POINTS[0], scanplan.SCAN_POINTS[-1]
    expected = (f"argument --points: scan points must be between {lo} and {hi} (the paper "
                f"uses 14 to 26), got {bad}")
    for cmd in COMMANDS:
        argv = [a.replace("{tmp}", str(tmp_path)) for a in cmd] + [str(bad)]
        rc, out, err = _run(argv, capsys)
        assert rc == 2, argv
        assert err.strip().splitlines()[-1].endswith(expected), (argv, err)
        assert "Traceback" not in err
    assert list(tmp_path.iterdir()) == []  # nothing written by any of them


def test_a_word_is_refused_as_such(capsys):
    rc, _, err = _run(["plan", "--points", "many"], capsys)
    assert rc == 2
    assert err.strip().endswith("argument --points: expected a whole number, got 'many'")


@pytest.mark.parametrize("n", [scanplan.SCAN_POINTS[0], scanplan.SCAN_POINTS[-1]])
def test_both_ends_are_taken(n, capsys, tmp_path):
    rc, out, _ = _run(["plan", "--points", str(n), "--json"], capsys)
    assert rc == 0
    assert json.loads(out)["plan"]["points"] == n
    f = tmp_path / "s1.json"
    rc, _, _ = _run(["simulate", "stage1", "--points", str(n), "--out", str(f)], capsys)
    assert rc == 0
    doc = json.loads(f.read_text())
    assert len({o["point"] for o in doc["observations"] if o["type"] == "star"}) == n
    db = tmp_path / "s.sqlite"
    assert _run(["scan", "--simulated", "--db", str(db), "--points", str(n)], capsys)[0] == 0


def test_operation_plugins_declare_the_same_range():
    """Every built-in operation with a ``points`` setting bounds it by SCAN_POINTS, so a stand
    profile's operation settings are refused where ``--points`` is."""
    from staralign.core.pluginapi import default_registry

    reg = default_registry()
    with_points = [r for r in reg.of_kind("operation")
                   if r.manifest is not None and r.manifest.setting("points") is not None]
    assert {r.id for r in with_points} >= {"stage1-op2a", "stage1-op2b", "stage1-op34"}
    for r in with_points:
        spec = r.manifest.setting("points")
        assert (spec.minimum, spec.maximum) == (scanplan.SCAN_POINTS[0],
                                                scanplan.SCAN_POINTS[-1]), r.id
