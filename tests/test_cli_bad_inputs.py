"""Regression tests of the QA pass over the command line: bad values give a short message on
stderr and exit code 2, never a traceback, and no half-written file."""
from __future__ import annotations

import json

import pytest
from staralign.app.cli import main


def _run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse usage errors
        rc = exc.code
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    return rc, out, err


@pytest.mark.parametrize("argv", [
    ["simulate", "stage1", "--seed", "-1"],
    ["simulate", "stage2", "--variant", "1", "--seed", "-1"],
    ["simulate", "stage3", "--seed", "-1"],
    ["montecarlo", "--runs", "2", "--seed", "-1"],
    ["budget", "--monte-carlo", "2", "--seed", "-1"],
    ["scan", "--simulated", "--seed", "-1"],
    ["simulate", "devices", "--seed", "-1"],
    ["gui", "--seed", "-1"],
])
def test_negative_seed_is_a_usage_error(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(argv, capsys)
    assert rc == 2
    assert "argument --seed: a seed must be a whole number >= 0, got -1" in err
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, option", [
    (["simulate", "stage1", "--theodolite-sigma", "nan"], "--theodolite-sigma"),
    (["simulate", "stage2", "--variant", "1", "--star-sigma", "nan"], "--star-sigma"),
    (["simulate", "stage3", "--rate", "nan"], "--rate"),
    (["simulate", "stage3", "--slew-deg-s", "-1"], "--slew-deg-s"),
    (["scan", "--simulated", "--delay", "nan"], "--delay"),
    (["resume", "1", "--delay", "inf"], "--delay"),
    (["montecarlo", "--star-sigma", "inf"], "--star-sigma"),
])
def test_non_finite_or_negative_numbers_are_usage_errors(argv, option, capsys, tmp_path,
                                                         monkeypatch):
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(argv, capsys)
    assert rc == 2
    assert f"argument {option}:" in err
    assert list(tmp_path.iterdir()) == []


def test_stage3_absurd_duration_is_refused_before_allocating(capsys, tmp_path):
    out = tmp_path / "f.csv"
    rc, _, err = _run(["simulate", "stage3", "--duration", "1e9", "--out", str(out)], capsys)
    assert rc == 2
    assert "samples; at most 2,000,000" in err
    assert not out.exists()


def test_stage2_too_many_stage1_points_is_a_message(capsys, tmp_path):
    out = tmp_path / "s2.json"
    rc, _, err = _run(["simulate", "stage2", "--variant", "1", "--stage1", "--points", "1000",
                       "--out", str(out)], capsys)
    assert rc == 2
    assert err.strip().endswith("argument --points: scan points must be between 5 and 30 (the "
                                "paper uses 14 to 26), got 1000")
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def stage2_files(tmp_path_factory):
    d = tmp_path_factory.mktemp("chain")
    rc = main(["simulate", "stage2", "--variant", "1", "--stage1", "--points", "5",
               "--out", str(d / "s2.json")])
    assert rc == 0
    return d / "s2.stage1-st1.json", d / "s2.json"


@pytest.mark.parametrize("target", ["/proc/x.json", "DIR"])
def test_chain_save_stage1_unwritable_is_a_message(target, stage2_files, capsys, tmp_path):
    if target == "DIR":
        target = str(tmp_path)
    rc, _, err = _run(["chain", *map(str, stage2_files), "--save-stage1", target], capsys)
    assert rc == 2
    assert err.startswith(f"staralign chain: --save-stage1: cannot write {target}: ")
    assert list(tmp_path.iterdir()) == []  # no .tmp left behind


def test_chain_save_stage1_writes_a_loadable_document(stage2_files, capsys, tmp_path):
    out = tmp_path / "st1.json"
    rc, _, _ = _run(["chain", *map(str, stage2_files), "--save-stage1", str(out)], capsys)
    assert rc == 0
    doc = json.loads(out.read_text())
    assert doc["format"] == "staralign.stage1-results" and doc["groups"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["st1.json"]


@pytest.mark.parametrize("doc, missing", [
    ({"format": "staralign.stage1-results"}, "'groups'"),
    ({"format": "staralign.link-network", "groups": [{"name": "a"}]}, "'links'"),
])
def test_chain_malformed_results_document_names_file_and_key(doc, missing, stage2_files, capsys,
                                                            tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(doc))
    rc, _, err = _run(["chain", str(bad), str(stage2_files[1])], capsys)
    assert rc == 2
    assert f"{bad}: malformed {doc['format']} document: missing key {missing}" in err


def test_chain_missing_file_names_it(stage2_files, capsys, tmp_path):
    rc, _, err = _run(["chain", str(tmp_path / "nope.json"), str(stage2_files[1])], capsys)
    assert rc == 2
    assert "nope.json: cannot read: No such file or directory" in err


@pytest.mark.parametrize("option", ["--stand=s.json", "--demo"])
def test_demo_is_always_the_virtual_stand(option, capsys, tmp_path, monkeypatch):
    """`staralign demo` takes no stand choice: a --stand would otherwise be silently ignored."""
    monkeypatch.chdir(tmp_path)
    rc, _, err = _run(["demo", option], capsys)
    assert rc == 2 and "unrecognized arguments" in err and option.split("=")[0] in err
    assert list(tmp_path.iterdir()) == []
