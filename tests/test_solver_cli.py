"""CLI: ``staralign simulate stage1`` and ``staralign solve``."""
import json
import subprocess
import sys

import numpy as np
from staralign.core import obsfile
from staralign.core import simulator as sim


def run(*args, **kw):
    return subprocess.run([sys.executable, "-m", "staralign", *args], capture_output=True,
                          text=True, **kw)


def test_simulate_then_solve_json(tmp_path):
    f = tmp_path / "s.json"
    p = run("simulate", "stage1", "--points", "14", "--seed", "4", "--star-sigma", "5",
            "--face-two", "--repeats", "2", "--out", str(f))
    assert p.returncode == 0, p.stderr
    s = obsfile.load(f)
    assert sum(o.type == "star" for o in s.observations) == 14 * 2 * 2
    assert s.instruments[0].sigma_arcsec == 5.0 and "truth" in s.extra
    # stdout when no --out, deterministic in the seed
    a = run("simulate", "stage1", "--points", "14", "--seed", "4", "--star-sigma", "5",
            "--face-two", "--repeats", "2")
    assert a.stdout == f.read_text()

    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "staralign.observations", "version": 1,
                               "theodolites": [{"id": "T1"}], "observations": [
                                   {"type": "sighting", "theodolite": "T1", "target": "T5",
                                    "hz_deg": 1, "v_deg": 90}]}))
    p = run("solve", str(bad), str(f), "--json")
    assert p.returncode == 2
    assert "observations[0].target: unknown theodolite 'T5'" in p.stderr and str(bad) in p.stderr
    lines = p.stdout.strip().splitlines()
    assert len(lines) == 1
    d = json.loads(lines[0])
    assert d["file"] == str(f) and d["dof"] > 0 and d["chi2"] > 0
    truth = sim.StandTruth.from_dict(s.truth)
    assert len(d["transitions"]) == 3
    for t in d["transitions"]:
        M = np.array(t["matrix"])
        C = np.array(t["cov_rad2"])
        assert t["cov_axes"] == t["from"]
        assert np.allclose(np.sqrt(np.diag(C)) / (np.pi / 648000), t["sigma_arcsec"])
        Mt = truth.transition(t["from"], t["to"])
        assert np.abs(M - Mt).max() < 5 * np.sqrt(np.max(np.diag(C))) + 1e-9
    assert len(d["residuals"]) == len(s.observations) + 14 * 2 * 2


def test_solve_text_report_and_degenerate(tmp_path):
    f = tmp_path / "s.json"
    assert run("simulate", "stage1", "--points", "14", "--out", str(f)).returncode == 0
    s = obsfile.load(f)
    s.observations = [o for o in s.observations if o.type != "star"]
    g = tmp_path / "nostars.json"
    obsfile.dump(s, g)
    p = run("solve", str(f), str(g))
    assert p.returncode == 2
    assert "M[st1.cube <- st1.internal]" in p.stdout and "direction/roll (boresight Z)" in p.stdout
    assert "°" in p.stdout and "chi2 =" in p.stdout
    assert "instrument 'st1' has no star observations" in p.stderr and str(g) in p.stderr
    assert "Traceback" not in p.stderr


def test_cli_imports_no_qt():
    # my two command modules: no Qt and no scipy until they run
    code = ("import sys, argparse; import staralign.app.commands.solve as a, "
            "staralign.app.commands.simulate_stage1 as b; "
            "p = argparse.ArgumentParser(); sub = p.add_subparsers(); a.register(sub); "
            "b.register(sub); "
            "bad = [m for m in sys.modules if m.split('.')[0] in ('PySide6', 'pyqtgraph', "
            "'pyvistaqt', 'scipy')]; assert not bad, bad")
    subprocess.run([sys.executable, "-c", code], check=True)
    p = run("solve", "--help")
    assert p.returncode == 0 and "--json" in p.stdout
    p = run("simulate", "stage1", "--help")
    assert p.returncode == 0 and "--face-two" in p.stdout and "--star-sigma" in p.stdout
