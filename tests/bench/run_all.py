"""Run the benches of tests/bench one after another, each in a process of its own, and time them.

    .venv/bin/python tests/bench/run_all.py [--full] [--timeout S] [--json FILE] [BENCH ...]

``BENCH``: ``bench_frames``, ``bench_frames.py`` or ``frames`` (default: every ``bench_*.py``
of the folder, in name order). Each bench's own output streams as it runs; after it one line:
exit status, wall time, CPU time (user + system of the bench's process and of every child it
waited for), the load average before -> after, and whether it stayed under 2 minutes (issue 17:
every bench under 2 minutes by default). At the end a table of them all and the total against
the target, ``run_all.py`` under 10 minutes (a target for the default run of the whole set).
A bench that fails (non-zero exit, killed, past ``--timeout``) does not stop the run: the
failures are listed at the end and the exit status is 1.

``--full`` is passed to every bench that has that option (the long campaigns); a bench without
one runs its default.
"""
from __future__ import annotations

import argparse
import json
import os
import pathlib
import platform
import re
import resource
import signal
import subprocess
import sys
import time

from staralign.core.files import write_text_atomic

HERE = pathlib.Path(__file__).resolve().parent
BENCH_LIMIT_S = 120.0   # every bench under 2 minutes by default
TOTAL_LIMIT_S = 600.0   # run_all.py under 10 minutes
THREAD_VARS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
               "STARALIGN_BLAS_THREADS")


def discover(folder: pathlib.Path) -> list[pathlib.Path]:
    return sorted(folder.glob("bench_*.py"))


def select(available: list[pathlib.Path], names: list[str]) -> list[pathlib.Path]:
    """The benches named, in the order given; ``ValueError`` naming the unknown ones."""
    by_name = {p.stem: p for p in available}
    chosen, unknown = [], []
    for n in names:
        stem = n[:-3] if n.endswith(".py") else n
        stem = pathlib.Path(stem).name
        if stem not in by_name:
            stem = f"bench_{stem}"
        if stem in by_name:
            chosen.append(by_name[stem])
        else:
            unknown.append(n)
    if unknown:
        raise ValueError(f"no such bench: {', '.join(unknown)} (there are: "
                         f"{', '.join(by_name)})")
    return chosen


def has_full(script: pathlib.Path) -> bool:
    """Whether the script declares a ``--full`` option."""
    return re.search(r"""add_argument\(\s*["']--full["']""", script.read_text()) is not None


def children_cpu() -> float:
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def thread_settings(env) -> str:
    return ", ".join(f"{v}={env[v]}" for v in THREAD_VARS if v in env) or "none set"


def run_one(script: pathlib.Path, full: bool, timeout: float | None) -> dict:
    args = [sys.executable, str(script)]
    if full and has_full(script):
        args.append("--full")
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    print(f"\n===== {script.name} {' '.join(args[2:])}".rstrip() + " =====", flush=True)
    print(f"[run_all] {script.name}: load average {os.getloadavg()[0]:.2f}; thread variables "
          f"it starts with: {thread_settings(env)}"
          + ("; it has no --full option: its default run" if full and len(args) == 2 else ""),
          flush=True)
    load0, cpu0, t0 = os.getloadavg()[0], children_cpu(), time.perf_counter()
    proc = subprocess.Popen(args, env=env, start_new_session=True)
    status = None
    try:
        code = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        code = proc.wait()
        status = f"timed out after {timeout:g} s"
    wall = time.perf_counter() - t0
    cpu = children_cpu() - cpu0
    if status is None:
        if code == 0:
            status = "ok"
        elif code < 0:
            status = f"killed by signal {-code}"
        else:
            status = f"exit {code}"
    row = {"bench": script.name, "args": args[2:], "status": status, "wall_s": wall,
           "cpu_s": cpu, "load_before": load0, "load_after": os.getloadavg()[0]}
    print(f"[run_all] {script.name}: {status}, wall {wall:.1f} s, CPU {cpu:.1f} s, load "
          f"{load0:.2f} -> {row['load_after']:.2f}; under 2 min: "
          f"{'met' if wall < BENCH_LIMIT_S else 'NOT met'}", flush=True)
    return row


def report(rows: list[dict], whole_set: bool, full: bool) -> None:
    print("\n===== run_all.py =====")
    print("| bench | status | wall | CPU | load before -> after | < 2 min |")
    print("|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['bench']}{' --full' if r['args'] else ''} | {r['status']} | "
              f"{r['wall_s']:.1f} s | {r['cpu_s']:.1f} s | {r['load_before']:.2f} -> "
              f"{r['load_after']:.2f} | {'met' if r['wall_s'] < BENCH_LIMIT_S else 'NOT met'} |")
    wall = sum(r["wall_s"] for r in rows)
    cpu = sum(r["cpu_s"] for r in rows)
    line = (f"total: {len(rows)} benches, wall {wall:.0f} s ({wall / 60:.1f} min), CPU "
            f"{cpu:.0f} s ({cpu / 60:.1f} min); ")
    if full:
        line += "--full run: the 10-minute target is for the default run"
    elif not whole_set:
        line += "a subset: the 10-minute target is for the whole set"
    else:
        line += f"target < 10 min: {'met' if wall < TOTAL_LIMIT_S else 'NOT met'}"
    print(line)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("benches", nargs="*", metavar="BENCH",
                    help="benches to run, in this order (default: all)")
    ap.add_argument("--full", action="store_true",
                    help="pass --full to every bench that has it (the long runs)")
    ap.add_argument("--timeout", type=float, default=None, metavar="S",
                    help="stop a bench after S seconds (counted as a failure)")
    ap.add_argument("--json", metavar="FILE", help="also write the rows here")
    ap.add_argument("--dir", type=pathlib.Path, default=HERE,
                    help="the folder of the bench_*.py scripts (default: this script's)")
    ap.add_argument("--list", action="store_true", help="list the benches and stop")
    a = ap.parse_args(argv)
    available = discover(a.dir)
    try:
        scripts = select(available, a.benches) if a.benches else available
    except ValueError as exc:
        ap.error(str(exc))
    if a.list:
        for s in scripts:
            print(f"{s.name}{'' if has_full(s) else '  (no --full)'}")
        return 0
    print(f"run_all.py: {len(scripts)} benches, python {platform.python_version()}, "
          f"{os.cpu_count()} cores, load average "
          + " / ".join(f"{x:.2f}" for x in os.getloadavg())
          + f"; thread variables set: {thread_settings(os.environ)}", flush=True)
    rows = [run_one(s, a.full, a.timeout) for s in scripts]
    report(rows, whole_set=not a.benches, full=a.full)
    failed = [r for r in rows if r["status"] != "ok"]
    if a.json:
        write_text_atomic(a.json, json.dumps(rows, indent=1))
    if failed:
        print("FAILED: " + "; ".join(f"{r['bench']} ({r['status']})" for r in failed))
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
