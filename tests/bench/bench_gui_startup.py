"""Bench: the Qt shell's start-up (issue 17 item 4): first paint, "Start scan" usable, and what
the GUI thread imports after the first paint.

    .venv/bin/python tests/bench/bench_gui_startup.py [--runs 3] [--modes source,compiled]
    .venv/bin/python tests/bench/bench_gui_startup.py --stress 20

Fresh processes of ``staralign gui --demo --startup-report`` (under ``xvfb-run`` when there is
no DISPLAY) from two whole source trees, ``--now`` (HEAD) and ``--tree-anchor`` (the tree this
round started from), extracted with ``git archive`` and run as ``python -S`` with the same
site-packages, interleaved (the order alternating run by run); each prints when its window's
first paint was handled and when the engine and the plugins were in place (Start scan
enabled), in seconds after the process was created. Two modes: ``source``, the sources
compiled every run (``PYTHONDONTWRITEBYTECODE=1``, a checkout no one byte-compiled), and
``compiled``, both trees byte-compiled first (``compileall``, as ``.ci/bootstrap`` and pip
leave them). A wrapper installs an import hook first (``__import__`` and
``importlib.import_module``), so that every module first imported on the GUI thread after the
first paint is listed with its import time, and notes the GUI thread's own CPU time
(``time.thread_time``) at the first paint and at Start scan, which the machine's load
disturbs far less than the wall times. Prints the median and range of each, one line per
figure with its target, the load average before and after, and the thread settings.
``--stress N`` instead checks why pyqtgraph may be imported off the GUI thread only once the
GUI thread has created its Qt types: N fresh processes import pyqtgraph on a thread while the
GUI thread keeps creating PySide6 types, painting and importing other PySide6 modules (a 1 ms
timer, a 10 us switch interval to interleave the threads finely), first without, then with
the window's own priming (``main_window._lazy_qt_types``) done before; it counts the crashes.

Default: 3 runs of each tree in each mode (12 fresh processes, each until everything is
loaded): 49 s at load 2.5 on this 2-core machine, 2.0-2.4 min at load 5-6.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))  # tests/
from startup_helpers import IMPORT_HOOK  # noqa: E402

#: run in the child: the import hook, stamps of the GUI thread's CPU time, then the ordinary
#: `staralign gui` command; once everything is loaded it prints what it saw and quits
CHILD = r"""
import builtins, importlib, json, sys, threading, time
from staralign.app import cli
from staralign.app.gui import app as gui_app
seen = {"late": []}
painted = []
local = threading.local()

def recorded(name, do):
    if not painted or name in sys.modules or threading.current_thread() is not \
            threading.main_thread():
        return do()
    depth = getattr(local, "depth", 0)
    local.depth = depth + 1
    t0 = time.perf_counter()
    try:
        return do()
    finally:
        local.depth = depth
        if depth == 0:
            seen["late"].append([name, time.perf_counter() - t0])

""" + IMPORT_HOOK + r"""

real_after = gui_app.after_first_paint
def after_first_paint(widget, fn):
    def wrapped():
        painted.append(True)
        seen["paint_cpu"] = time.thread_time()
        fn()
    return real_after(widget, wrapped)
gui_app.after_first_paint = after_first_paint

real_build = gui_app.build_window
def build_window(*a, **k):
    w = real_build(*a, **k)
    def usable(_t):
        seen["scan_cpu"] = time.thread_time()
    def loaded(_t):
        seen["ready_cpu"] = time.thread_time()
        from PySide6.QtCore import QTimer
        from PySide6.QtWidgets import QApplication
        def done():
            print("BENCH " + json.dumps(seen), flush=True)
            w.close()
            QApplication.instance().quit()
        QTimer.singleShot(0, done)
    w.scan_usable.connect(usable)
    w.loaded.connect(loaded)
    return w
gui_app.build_window = build_window
sys.exit(cli.main(sys.argv[1:]))
"""


#: --stress: pyqtgraph imported on a thread while the GUI thread uses Qt; argv[1] "primed"
#: creates the Qt types first as MainWindow._load_qt does
STRESS_CHILD = r"""
import importlib, sys, threading
import numpy
from PySide6 import QtCore, QtGui, QtWidgets
app = QtWidgets.QApplication([])
sys.setswitchinterval(1e-5)
w = QtWidgets.QLabel("x")
w.resize(400, 300)
w.show()
names = [(m, n) for m in (QtCore, QtGui, QtWidgets) for n in dir(m)]
others = ["QtPrintSupport", "QtNetwork", "QtSql", "QtXml", "QtPdf", "QtConcurrent"]
ticks = [0]
def churn():
    ticks[0] += 1
    w.setText(str(ticks[0]))
    for m, n in names[ticks[0] % 400::400]:
        getattr(m, n)
    if others and ticks[0] % 3 == 0:
        m = importlib.import_module("PySide6." + others.pop())
        for n in dir(m):
            getattr(m, n)
    pix = QtGui.QPixmap(40, 40)
    p = QtGui.QPainter(pix)
    p.drawLine(0, 0, 30, 30)
    p.end()
timer = QtCore.QTimer()
timer.timeout.connect(churn)
timer.start(1)
done = threading.Event()
def start():
    if sys.argv[1] == "primed":
        from staralign.app.gui.main_window import _lazy_qt_types
        for m, n in _lazy_qt_types():
            if n is not None:
                getattr(m, n)
    threading.Thread(target=lambda: (importlib.import_module("pyqtgraph"), done.set()),
                     daemon=True).start()
QtCore.QTimer.singleShot(50, start)
def check():
    if done.is_set():
        app.quit()
    else:
        QtCore.QTimer.singleShot(10, check)
check()
QtCore.QTimer.singleShot(60000, lambda: app.exit(3))
sys.exit(app.exec())
"""


def stress(n: int) -> int:
    """``--stress``: crashes of N processes each, without and with the priming."""
    load0 = os.getloadavg()[0]
    print(f"{os.cpu_count()} cores; load average {load0:.2f} before; {n} fresh processes each")
    for variant in ("unprimed", "primed"):
        codes = [subprocess.run([sys.executable, "-c", STRESS_CHILD, variant],
                                capture_output=True, timeout=120).returncode for _ in range(n)]
        bad = [c for c in codes if c != 0]
        print(f"pyqtgraph imported on a thread, the Qt types {variant}: {len(bad)} of {n} "
              f"processes crashed (exit codes {sorted(set(bad)) or '-'})", flush=True)
    print(f"load average {os.getloadavg()[0]:.2f} after")
    return 0


ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: the tree this round (issue 17's GUI start-up) started from: first paint stamped at the
#: paint, pyqtgraph imported on the GUI thread after it
TREE_ANCHOR = "9619162"
PACKAGES = ("app", "core", "plugins", "resources", "sim")
#: an import on the GUI thread after the first paint longer than this is "heavy" (s)
HEAVY_S = 0.05
TARGETS = (("window", "first paint", 0.5), ("scan", '"Start scan" usable', 1.0),
           ("ready", "everything loaded (plots, 3D view, explorer)", None))


def source_tree(commit: str | None, where: str, compiled: bool = False) -> dict:
    """The environment running ``commit``'s sources (``git archive``; ``None``: this
    checkout's files as they are) as ``staralign``: ``python -S`` with a folder of
    ``staralign/<pkg>`` links and site-packages on the path (also ``bench_gui.py``'s)."""
    src = ROOT
    if commit is not None:
        src = os.path.join(where, "src")
        os.makedirs(src)
        arch = subprocess.run(["git", "-C", ROOT, "archive", commit, *PACKAGES],
                              capture_output=True, check=True).stdout
        subprocess.run(["tar", "-x", "-C", src], input=arch, check=True)
    pkg = os.path.join(where, "path", "staralign")
    os.makedirs(pkg)
    for name in PACKAGES:
        os.symlink(os.path.join(src, name), os.path.join(pkg, name))
    if compiled:
        subprocess.run([sys.executable, "-m", "compileall", "-q", src], check=True,
                       env={k: v for k, v in os.environ.items()
                            if k != "PYTHONDONTWRITEBYTECODE"}, stdout=subprocess.DEVNULL)
    site = next(p for p in sys.path if p.endswith("site-packages"))
    return {**os.environ, "PYTHONPATH": os.path.join(where, "path") + ":" + site}


def one_run(env: dict) -> dict:
    with tempfile.TemporaryDirectory() as d:
        p = subprocess.run(
            [sys.executable, "-S", "-c", CHILD, "gui", "--demo", "--startup-report",
             "--settings", f"{d}/s.ini", "--db", f"{d}/d.sqlite"],
            capture_output=True, text=True, env=env, timeout=120)
    got: dict = {}
    for line in p.stdout.splitlines():
        if line.startswith("startup:"):
            got[line.split()[1]] = float(line.split("after")[1].split()[0])
        elif line.startswith("BENCH "):
            got.update(json.loads(line[len("BENCH "):]))
    if not {"window", "scan", "ready", "late"} <= got.keys():
        raise RuntimeError("staralign gui did not report its start-up: " + p.stdout + p.stderr)
    return got


def cell(values, unit: str = " s") -> str:
    return (f"{statistics.median(values):.3f}{unit} ({min(values):.3f} - {max(values):.3f})"
            if values else "-")


def late_text(r: dict) -> str:
    big = sorted(r["late"], key=lambda x: -x[1])
    return (f"{len(big)} modules, {sum(t for _, t in big):.3f} s: "
            + (", ".join(f"{n} {t:.3f}" for n, t in big[:6]) or "none"))


MODES = {"source": "sources compiled every run (PYTHONDONTWRITEBYTECODE=1)",
         "compiled": "byte-compiled first (compileall, as .ci/bootstrap and pip leave them)"}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--now", default="HEAD")
    ap.add_argument("--tree-anchor", default=TREE_ANCHOR)
    ap.add_argument("--modes", default="source,compiled",
                    help="comma-separated: source (compiled every run, as CI), compiled "
                         "(byte-compiled first, an installed copy)")
    ap.add_argument("--stress", type=int, default=0, metavar="N",
                    help="instead: N processes importing pyqtgraph on a thread, without and "
                         "with the Qt types primed; counts the crashes")
    args = ap.parse_args(argv)
    modes = [m for m in args.modes.split(",") if m]
    if not modes or any(m not in MODES for m in modes):
        ap.error(f"--modes: a comma-separated subset of {', '.join(MODES)}")
    if not os.environ.get("DISPLAY"):
        xr = shutil.which("xvfb-run")
        if not xr:
            print("bench_gui_startup: no DISPLAY and no xvfb-run; skipped")
            return 0
        return subprocess.call([xr, "-a", "-s", "-screen 0 1600x1000x24", sys.executable,
                                os.path.abspath(__file__), *(argv or sys.argv[1:])])
    if args.stress:
        return stress(args.stress)
    os.environ["PYTHONDONTWRITEBYTECODE"] = "1"
    tmp = tempfile.mkdtemp(prefix="staralign-gui-startup-")
    try:
        envs = {(mode, label): source_tree(commit, os.path.join(tmp, mode, label),
                                           mode == "compiled")
                for mode in modes for label, commit in (("now", args.now),
                                                        ("anchor", args.tree_anchor))}
        load0 = os.getloadavg()[0]
        runs: dict[tuple, list] = {k: [] for k in envs}
        for i in range(args.runs):  # interleaved, the order alternating
            for mode in modes:
                for label in (("now", "anchor") if i % 2 == 0 else ("anchor", "now")):
                    runs[mode, label].append(one_run(envs[mode, label]))
        load1 = os.getloadavg()[0]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    env = ", ".join(f"{v}={os.environ[v]}" for v in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")
                    if v in os.environ) or "thread variables unset (the shell sets 1)"
    print(f"{os.cpu_count()} cores; load average {load0:.2f} before, {load1:.2f} after; {env}; "
          f"{args.runs} fresh runs of each tree in each mode, interleaved; now = {args.now}, "
          f"anchor = {args.tree_anchor} (whole source trees, python -S)")
    verdicts = []
    for mode in modes:
        verdicts += report(mode, runs[mode, "now"], runs[mode, "anchor"])
    print(f"\nfor the README (medians, load {load0:.1f} -> {load1:.1f}):")
    for v in verdicts:
        print("  " + v)
    return 0


def report(mode: str, now_runs: list, anchor_runs: list) -> list[str]:
    """The table of one mode; returns its one-line verdicts."""
    print(f"\n{mode}: {MODES[mode]}")
    print("\n| measurement | now: median (min - max) | anchor: median (min - max) | target |")
    print("|---|---|---|---|")
    verdicts = []
    for key, what, target in TARGETS:
        now = [r[key] for r in now_runs]
        anchor = [r[key] for r in anchor_runs]
        tgt = ""
        if target is not None:
            ok = statistics.median(now) < target
            tgt = f"< {target:g} s: {'met' if ok else 'NOT met'}"
            verdicts.append(f"[{mode}] {what}: {statistics.median(now):.3f} s (anchor "
                            f"{statistics.median(anchor):.3f} s), target < {target:g} s: "
                            f"{'met' if ok else 'NOT met'}")
        print(f"| {what} (wall) | {cell(now)} | {cell(anchor)} | {tgt} |")
    for key, what in (("paint_cpu", "GUI thread CPU to the first paint"),
                      ("scan_cpu", 'GUI thread CPU to "Start scan" usable'),
                      ("ready_cpu", "GUI thread CPU to everything loaded")):
        print(f"| {what} | {cell([r[key] for r in now_runs if key in r])} | "
              f"{cell([r[key] for r in anchor_runs if key in r])} | |")
    worst = [max((t for r in rs for _, t in r["late"]), default=0.0)
             for rs in (now_runs, anchor_runs)]
    totals = [[sum(t for _, t in r["late"]) for r in rs] for rs in (now_runs, anchor_runs)]
    ok = worst[0] <= HEAVY_S
    print(f"| imported on the GUI thread after the first paint, total | {cell(totals[0])} | "
          f"{cell(totals[1])} | |")
    print(f"| longest single import on the GUI thread after the first paint | "
          f"{worst[0]:.3f} s | {worst[1]:.3f} s | <= {HEAVY_S:g} s (nothing heavy): "
          f"{'met' if ok else 'NOT met'} |")
    verdicts.append(f"[{mode}] GUI-thread imports after the first paint: longest "
                    f"{worst[0]:.3f} s (anchor {worst[1]:.3f} s), target nothing heavy "
                    f"(<= {HEAVY_S:g} s): {'met' if ok else 'NOT met'}")
    for label, rs in (("now", now_runs), ("anchor", anchor_runs)):
        print(f"\n{label}: imported on the GUI thread after the first paint (slowest first):")
        for r in rs:
            print("  " + late_text(r))
    return verdicts


if __name__ == "__main__":
    sys.exit(main())
