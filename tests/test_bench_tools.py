"""tests/bench/run_all.py's own logic (issue 17: every bench timed, run_all.py under 10 minutes),
on tiny fake bench scripts in a temporary folder, never the real benches."""
from __future__ import annotations

import importlib.util
import json
import pathlib
import subprocess
import sys
import textwrap

import pytest

RUN_ALL = pathlib.Path(__file__).parent / "bench" / "run_all.py"

FAKES = {
    "bench_a_ok.py": "import sys\nprint('A ran', sys.argv[1:])\n",
    "bench_b_fail.py": "import sys\nprint('B ran')\nsys.exit(3)\n",
    "bench_c_crash.py": "print('C ran')\nraise RuntimeError('C broke')\n",
    "bench_d_full.py": """
        import argparse
        ap = argparse.ArgumentParser()
        ap.add_argument("--full", action="store_true")
        print('D full', ap.parse_args().full)
        """,
    "bench_e_nofull.py": """
        import argparse
        ap = argparse.ArgumentParser()
        ap.add_argument("--seeds", type=int, default=3)
        print('E seeds', ap.parse_args().seeds)
        """,
}
#: CPU spent in a grandchild (the bench waits for it), and a bench that only sleeps
TIMING = {
    "bench_cpu.py": """
        import subprocess, sys
        burn = ("import time\\nt = time.process_time()\\n"
                "while time.process_time() - t < 0.4:\\n    pass\\n")
        subprocess.run([sys.executable, "-c", burn], check=True)
        """,
    "bench_sleep.py": "import time\ntime.sleep(0.6)\n",
}
HANG = {"bench_hang.py": "import time\nprint('hanging', flush=True)\ntime.sleep(60)\n",
        "bench_z_after.py": "print('Z ran')\n"}


def make(tmp_path: pathlib.Path, scripts: dict[str, str]) -> pathlib.Path:
    for name, text in scripts.items():
        (tmp_path / name).write_text(textwrap.dedent(text))
    return tmp_path


def run_all(folder: pathlib.Path, *args: str) -> tuple[subprocess.CompletedProcess, list]:
    out = folder / "rows.json"
    out.unlink(missing_ok=True)
    r = subprocess.run([sys.executable, str(RUN_ALL), "--dir", str(folder), "--json",
                        str(out), *args], capture_output=True, text=True, timeout=120)
    return r, (json.loads(out.read_text()) if out.exists() else [])


def test_every_bench_runs_after_a_failure_and_the_failures_are_listed(tmp_path):
    folder = make(tmp_path, FAKES)
    r, rows = run_all(folder)
    assert r.returncode == 1, r.stdout + r.stderr
    assert [x["bench"] for x in rows] == sorted(FAKES)
    status = {x["bench"]: x["status"] for x in rows}
    assert status == {"bench_a_ok.py": "ok", "bench_b_fail.py": "exit 3",
                      "bench_c_crash.py": "exit 1", "bench_d_full.py": "ok",
                      "bench_e_nofull.py": "ok"}
    out = r.stdout
    # each bench's own output, in name order, the benches after the failures included
    marks = [out.index(m) for m in ("A ran", "B ran", "C ran", "D full False", "E seeds 3")]
    assert marks == sorted(marks)
    assert "C broke" in r.stderr
    last = out.strip().splitlines()[-1]
    assert last == "FAILED: bench_b_fail.py (exit 3); bench_c_crash.py (exit 1)"
    assert "target < 10 min: met" in out  # the whole folder, a few seconds in all
    for x in rows:
        assert f"| {x['bench']} | {x['status']} | {x['wall_s']:.1f} s |" in out


def test_full_is_passed_only_to_benches_that_declare_it(tmp_path):
    folder = make(tmp_path, FAKES)
    r, rows = run_all(folder, "--full", "a_ok", "d_full", "e_nofull")
    assert r.returncode == 0, r.stdout + r.stderr
    assert "D full True" in r.stdout and "E seeds 3" in r.stdout
    assert "A ran []" in r.stdout
    assert {x["bench"]: x["args"] for x in rows} == {
        "bench_a_ok.py": [], "bench_d_full.py": ["--full"], "bench_e_nofull.py": []}
    assert "bench_e_nofull.py: load average" in r.stdout
    assert "it has no --full option: its default run" in r.stdout
    assert "--full run: the 10-minute target is for the default run" in r.stdout


def test_a_subset_runs_in_the_order_given_whatever_the_name_form(tmp_path):
    folder = make(tmp_path, FAKES)
    r, rows = run_all(folder, "e_nofull", "bench_a_ok.py", "bench_d_full")
    assert r.returncode == 0, r.stdout + r.stderr
    assert [x["bench"] for x in rows] == ["bench_e_nofull.py", "bench_a_ok.py",
                                          "bench_d_full.py"]
    assert "B ran" not in r.stdout and "C ran" not in r.stdout
    assert "a subset: the 10-minute target is for the whole set" in r.stdout


def test_an_unknown_bench_is_refused_before_anything_runs(tmp_path):
    folder = make(tmp_path, FAKES)
    r, rows = run_all(folder, "a_ok", "nonesuch")
    assert r.returncode == 2 and rows == []
    assert "no such bench: nonesuch" in r.stderr and "A ran" not in r.stdout


def test_cpu_time_counts_the_benchs_children_and_not_its_sleep(tmp_path):
    folder = make(tmp_path, TIMING)
    r, rows = run_all(folder)
    assert r.returncode == 0, r.stdout + r.stderr
    by = {x["bench"]: x for x in rows}
    assert by["bench_cpu.py"]["cpu_s"] >= 0.38  # the grandchild's 0.4 s of CPU
    assert by["bench_cpu.py"]["wall_s"] >= by["bench_cpu.py"]["cpu_s"] * 0.5
    assert by["bench_sleep.py"]["wall_s"] >= 0.6
    assert by["bench_sleep.py"]["cpu_s"] < 0.3
    for x in rows:
        assert 0.0 <= x["load_before"] and 0.0 <= x["load_after"]


def test_a_bench_past_the_timeout_is_killed_and_the_run_goes_on(tmp_path):
    folder = make(tmp_path, HANG)
    r, rows = run_all(folder, "--timeout", "2")
    assert r.returncode == 1, r.stdout + r.stderr
    assert [x["status"] for x in rows] == ["timed out after 2 s", "ok"]
    assert rows[0]["wall_s"] < 30 and "Z ran" in r.stdout
    assert r.stdout.strip().splitlines()[-1] == "FAILED: bench_hang.py (timed out after 2 s)"


@pytest.fixture(scope="module")
def run_all_module():
    spec = importlib.util.spec_from_file_location("run_all", RUN_ALL)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_the_targets_are_judged_per_bench_and_in_total(run_all_module, capsys):
    rows = [{"bench": f"bench_{k}.py", "args": [], "status": "ok", "wall_s": w, "cpu_s": w,
             "load_before": 1.0, "load_after": 1.0} for k, w in enumerate((119.0, 121.0))]
    run_all_module.report(rows, whole_set=True, full=False)
    out = capsys.readouterr().out
    assert "| bench_0.py | ok | 119.0 s | 119.0 s | 1.00 -> 1.00 | met |" in out
    assert "| bench_1.py | ok | 121.0 s | 121.0 s | 1.00 -> 1.00 | NOT met |" in out
    assert "target < 10 min: met" in out
    rows += [dict(rows[1], bench="bench_9.py", wall_s=400.0)]
    run_all_module.report(rows, whole_set=True, full=False)
    assert "wall 640 s (10.7 min)" in (out := capsys.readouterr().out)
    assert "target < 10 min: NOT met" in out
