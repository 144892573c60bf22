"""GUI bench: event-loop lateness during a live 26-point scan with the 3D view, and what blocks
the GUI thread (every event it dispatches, timed); start-up as a side figure.

Run: ``.venv/bin/python tests/bench/bench_gui.py`` (needs an X server; without DISPLAY it
re-runs itself under ``xvfb-run`` when that is installed). About 30 s on a quiet machine.

1. A 26-point simulated scan (``staralign gui --demo``, 0.1 s between readings, the 3D view
   rendering on its own thread), ``--repeats`` times (default 3), each in a fresh window:
   - a 10 ms QTimer probe's lateness (the event loop's latency; target p95 <= 16 ms,
     max < 50 ms);
   - every event the GUI thread dispatches (``QApplication.notify``, outermost call): its
     wall time and the GUI thread's own CPU time (``time.thread_time``, which the machine's
     load disturbs far less than the wall time); the longest handlers are printed by name,
     named by the receiver, the event and the project function a stack sampler found running
     in it (``MainWindow._refresh``, ``StandView._on_image``...);
   - the per-point figures: solve (worker thread), stored -> GUI slot, the slot, the
     refresh, the 3D renders (render thread, at most 5 a second).
2. Start-up (``--startup N`` fresh ``staralign gui --demo --startup-report`` processes,
   default 0; ``bench_gui_startup.py`` is the start-up bench).

For the latest probes the gap is split into the GUI thread's time on a CPU, waiting for one
(its run queue, ``/proc/thread-self/schedstat``: the machine's load) and blocked (the GIL held
elsewhere, or idle), with the handlers that ran in it.

``--baseline REV`` interleaves each scan with one using the 3D view of git revision REV (A/B
under the same load); ``--without-3d`` adds a scan with no 3D view at all (what the rest of the
GUI costs); ``--plain`` a scan with the probe only (the instrument's own cost: its ``notify``
is Python and needs the GIL for every event); ``--screenshots PREFIX`` grabs the first scan's
window at a third, two thirds and the end. The machine's load average and the thread
settings are printed with the figures.
"""
from __future__ import annotations

import argparse
import collections
import json
import os
import shutil
import subprocess
import sys
import tempfile
import threading
import time

from staralign.core.blas import describe as blas_threads
from staralign.core.blas import limit_threads

limit_threads()  # before numpy loads, as the Qt shell does (core/blas.py)

import numpy as np  # noqa: E402
from bench_gui_startup import source_tree  # noqa: E402

#: targets of issue 17 for the probe's lateness during the scan, ms
TARGET_P95_MS, TARGET_MAX_MS = 16.0, 50.0
#: the probe's period, ms
PROBE_MS = 10
#: a handler is "long" (its stacks are sampled and it is listed) from this wall time, s
LONG_S = 0.008
#: the stack sampler's period, s
SAMPLE_S = 0.002
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: the tree this round (issue 17's GUI lateness) started from: one refresh of every view per
#: tick, the results header measured at each cell, render_now at the end of a scan
TREE_ANCHOR = "9619162"


def _reexec_under_xvfb() -> int:
    xr = shutil.which("xvfb-run")
    if not xr:
        print("bench_gui: no DISPLAY and no xvfb-run; skipped")
        return 0
    return subprocess.call([xr, "-a", "-s", "-screen 0 1600x1000x24", sys.executable,
                            os.path.abspath(__file__), *sys.argv[1:]])


class LoopMonitor:
    """Times every outermost event dispatch of the GUI thread while :attr:`on` (installed by
    :func:`_timed_application`), and samples the GUI thread's Python stack while a dispatch
    has lasted :data:`LONG_S` (to name what it ran)."""

    def __init__(self):
        self.gui = threading.get_ident()
        self.on = False
        self.depth = 0
        self.t_outer = 0.0
        self.current: list | None = None     # stacks sampled in the running dispatch
        self.paints: dict[str, float] = {}   # widget -> s of its Paint events in it
        #: (start, wall s, GUI-thread CPU s, waiting for a CPU s, receiver:event, stacks,
        #: paints)
        self.slices: list[tuple[float, float, float, float, str, list, dict]] = []
        try:
            self._sched = os.open("/proc/thread-self/schedstat", os.O_RDONLY)
        except OSError:
            self._sched = None
        self._stop = threading.Event()
        self._sampler = threading.Thread(target=self._sample, name="bench-sampler",
                                         daemon=True)
        self._sampler.start()

    def enter(self) -> None:
        self.depth = 1
        self.current = []
        self.paints = {}
        self.t_outer = time.perf_counter()

    def runq_wait(self) -> float:
        """The GUI thread's total time waiting on a run queue, s (Linux schedstat)."""
        if self._sched is None:
            return 0.0
        return int(os.pread(self._sched, 64, 0).split()[1]) / 1e9

    def _sample(self) -> None:
        while not self._stop.wait(SAMPLE_S):
            if not (self.on and self.depth) or time.perf_counter() - self.t_outer < LONG_S:
                continue
            cur = self.current
            f = sys._current_frames().get(self.gui)
            if f is None or cur is None:
                continue
            stack = []
            while f is not None:
                stack.append((f.f_code.co_filename, f.f_code.co_qualname))
                f = f.f_back
            cur.append(stack)

    def close(self) -> None:
        self._stop.set()


def _handler_name(event_name: str, stacks: list) -> str:
    """``receiver:event`` and, when sampled, the outermost project function and the
    innermost one the samples found (``MainWindow._refresh > ResultsPanel._fill_row``)."""
    if not stacks:
        return event_name
    outer, inner = collections.Counter(), collections.Counter()
    for st in stacks:
        own = [q for fn, q in st if "/staralign/" in fn.replace(os.sep, "/")
               or "/app/gui/" in fn.replace(os.sep, "/")]
        if own:
            outer[own[-1]] += 1
            inner[own[0]] += 1
    if not outer:         # library code only: its innermost function (not this bench's)
        here = os.path.abspath(__file__)
        lib = collections.Counter(next((q for fn, q in st if os.path.abspath(fn) != here),
                                       None) for st in stacks)
        lib.pop(None, None)
        return f"{event_name} ({lib.most_common(1)[0][0]})" if lib else event_name
    o, i = outer.most_common(1)[0][0], inner.most_common(1)[0][0]
    return f"{event_name} {o}" + (f" > {i}" if i != o else "")


def _painted(widget) -> str:
    """A painted widget's name: its class and object name; a viewport (a scroll area's or a
    graphics view's plain QWidget) by its view's."""
    parent = widget.parent() if type(widget).__name__ == "QWidget" else None
    if parent is not None and hasattr(parent, "viewport") and parent.viewport() is widget:
        return _painted(parent) + ".viewport"
    name = type(widget).__name__
    return f"{name}[{widget.objectName()}]" if widget.objectName() else name


def _timed_application(monitor_box: list):
    """A QApplication whose ``notify`` times the GUI thread's outermost dispatches into
    ``monitor_box[0]`` (a :class:`LoopMonitor`), and the Paint events dispatched inside
    them, by widget."""
    from PySide6.QtCore import QEvent
    from PySide6.QtWidgets import QApplication
    paint = QEvent.Type.Paint

    class TimedApplication(QApplication):
        def notify(self, receiver, event):  # (Qt API)
            m = monitor_box[0]
            if m is None or not m.on or m.depth or threading.get_ident() != m.gui:
                if m is not None and m.depth:
                    m.depth += 1
                    t = time.perf_counter() if event.type() == paint else None
                    try:
                        return super().notify(receiver, event)
                    finally:
                        m.depth -= 1
                        if t is not None:
                            k = _painted(receiver)
                            m.paints[k] = m.paints.get(k, 0.0) + time.perf_counter() - t
                return super().notify(receiver, event)
            name = f"{type(receiver).__name__}"
            obj = receiver.objectName() if hasattr(receiver, "objectName") else ""
            if obj:
                name += f"[{obj}]"
            name += f":{event.type().name}"
            q0 = m.runq_wait()
            m.enter()
            c0 = time.thread_time()
            try:
                return super().notify(receiver, event)
            finally:
                wall = time.perf_counter() - m.t_outer
                cpu = time.thread_time() - c0
                stacks, m.current = m.current, None
                m.depth = 0
                m.slices.append((m.t_outer, wall, cpu, m.runq_wait() - q0, name, stacks,
                                 m.paints))

    return TimedApplication


_MONITOR: list = [None]


def _app():
    from PySide6.QtWidgets import QApplication
    app = QApplication.instance()
    if app is None:
        app = _timed_application(_MONITOR)([])
        _MONITOR[0] = LoopMonitor()
    return app


def bench_startup(runs: int = 3) -> list[tuple[float, float, float]]:
    """(window shown, Start scan enabled, everything loaded) seconds after process creation,
    per fresh run."""
    out = []
    for _ in range(runs):
        with tempfile.TemporaryDirectory() as d:
            p = subprocess.Popen(
                [sys.executable, "-m", "staralign.app", "gui", "--demo", "--startup-report",
                 "--settings", f"{d}/s.ini", "--db", f"{d}/d.sqlite"],
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
            try:
                got = {}
                while len(got) < 3:
                    line = p.stdout.readline()
                    if not line:
                        raise RuntimeError("staralign gui ended early: " + p.stderr.read())
                    if line.startswith("startup:"):
                        key = line.split()[1]          # window | scan | ready
                        got[key] = float(line.split("after")[1].split()[0])
                out.append((got["window"], got["scan"], got["ready"]))
            finally:
                p.terminate()
                p.wait(10)
    return out


def _baseline_view(rev: str):
    """The StandView class of ``app/gui/view3d.py`` at git revision ``rev`` (a set_step that
    does nothing added when it has none)."""
    import importlib.util
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    src = subprocess.run(["git", "-C", root, "show", f"{rev}:app/gui/view3d.py"],
                         capture_output=True, text=True, check=True).stdout
    d = tempfile.mkdtemp(prefix="bench-gui-view3d-")
    path = os.path.join(d, "view3d_baseline.py")
    with open(path, "w") as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location("staralign.app.gui.view3d_baseline", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    if not hasattr(mod.StandView, "set_step"):
        mod.StandView.set_step = lambda self, step: None
    return mod.StandView


_VIEW: list = []


def _stand_view():
    """The working tree's ``view3d.StandView`` (as imported first: the bench swaps it)."""
    if not _VIEW:
        from staralign.app.gui.view3d import StandView
        _VIEW.append(StandView)
    return _VIEW[0]


def _no_view():
    """A StandView that never loads its scene (the GUI without a 3D view)."""
    class NoView(_stand_view()):
        def ensure_ready(self) -> bool:
            return False
    return NoView


def child_scan(env: dict) -> dict:
    """One scan by this script in a fresh process (``--child``) under ``env``: its figures
    (lateness, probe times, handlers) as the parent reports them."""
    p = subprocess.run([sys.executable, "-S", os.path.abspath(__file__), "--child"],
                       capture_output=True, text=True, env=env, timeout=300)
    line = next((x for x in p.stdout.splitlines() if x.startswith("BENCH ")), None)
    if line is None:
        raise RuntimeError("the child scan reported nothing: " + p.stdout[-2000:]
                           + p.stderr[-2000:])
    d = json.loads(line[len("BENCH "):])
    for k in ("late_ms", "probe_at", "solve_ms", "signal_ms", "slot_ms", "render_ms",
              "paint_ms", "refresh_ms"):
        d[k] = np.asarray(d.get(k, []), float)
    d["sched"] = np.asarray(d["sched"], float).reshape(-1, 2)
    d["slices"] = [tuple(x) for x in d["slices"]]
    d["screenshots"] = []
    return d


def _child_main() -> int:
    r = bench_scan()
    out = {k: (v.tolist() if isinstance(v, np.ndarray) else v) for k, v in r.items()}
    out["slices"] = [list(x) for x in r["slices"]]
    print("BENCH " + json.dumps(out))
    sys.stdout.flush()
    os._exit(0)             # (no teardown of the Qt objects: the figures are out)


def _stamp_results() -> None:
    """Stamp each StepResult with the time its observation was stored (worker thread)."""
    from staralign.app.gui import backend as be
    orig_accept = be.ScanSession.accept
    if getattr(orig_accept, "stamps", False):
        return

    def accept(self, i, obs):
        t = time.perf_counter()
        r = orig_accept(self, i, obs)
        r.t_stored = t
        return r
    accept.stamps = True
    be.ScanSession.accept = accept


def bench_scan(points: int = 26, delay: float = 0.1, view_cls=None,
               screenshots: str | None = None, monitor: bool = True) -> dict:
    """One scan in a fresh window; the figures of the module's docstring. ``screenshots``:
    a path prefix: the window is grabbed at a third, two thirds and the end of the scan.
    ``monitor=False``: the probe only (the handlers not timed: every event dispatch then
    runs without the Python ``notify``, which needs the GIL)."""
    from PySide6.QtCore import QElapsedTimer, QTimer

    app = _app()
    _stamp_results()
    mon: LoopMonitor | None = _MONITOR[0] if monitor else None
    from staralign.app.gui import view3d
    from staralign.app.gui.app import build_window
    # the window builds its view from view3d.StandView once its panels load (staged start-up)
    view3d.StandView = view_cls or _stand_view()
    d = tempfile.mkdtemp(prefix="bench-gui-")
    w = build_window(argparse.Namespace(seed=3, db=f"{d}/d.sqlite", settings=f"{d}/s.ini",
                                        lang=None, delay=delay, demo=True))
    for name in ("refresh", "live_poll", "_loader"):
        t = getattr(w, name, None)
        if t is not None and not t.objectName():
            t.setObjectName(name)
    stats: dict[str, list[float]] = {"signal_ms": [], "slot_ms": [], "refresh_ms": [],
                                     "render_ms": [], "paint_ms": [], "solve_ms": [],
                                     "late_ms": []}
    orig_slot = w._on_result

    def slot(res):
        stats["signal_ms"].append((time.perf_counter() - res.t_stored) * 1e3)
        t = time.perf_counter()
        orig_slot(res)
        stats["slot_ms"].append((time.perf_counter() - t) * 1e3)
        stats["solve_ms"].append(res.solve_s * 1e3)

    el = QElapsedTimer()
    last = [0]

    probe_at: list[float] = []
    sched: list[tuple[int, int]] = []         # the GUI thread's (on CPU, waiting for a CPU) ns

    def probe():
        now = el.nsecsElapsed()
        if last[0]:
            stats["late_ms"].append(max(0.0, (now - last[0]) / 1e6 - PROBE_MS))
            probe_at.append(time.perf_counter())
            sched.append(_schedstat())
        last[0] = now
    pt = QTimer()
    pt.setObjectName("bench-probe")
    pt.setTimerType(pt.timerType().PreciseTimer)
    pt.setInterval(PROBE_MS)
    pt.timeout.connect(probe)
    done = {}
    shots = []

    def grab(tag):
        if screenshots:
            path = f"{screenshots}-{tag}.png"
            w.grab_png(path)
            shots.append(path)

    def on_result(res):
        n = len(w.session.done)
        if screenshots and n in (len(w.session.steps) // 3, 2 * len(w.session.steps) // 3):
            QTimer.singleShot(450, lambda n=n: grab(f"step{n:02d}"))

    def start():
        if not w.ready or not all(w.backend.is_connected(x) for x in w.devices.ids):
            QTimer.singleShot(50, start)
            return
        w.view3d.rendered.connect(lambda s: stats["render_ms"].append(s * 1e3))
        w.view3d.render_now()              # the render thread has its window now
        rw = w.view3d.plotter.render_window if w.view3d.plotter else None
        t_r = [0.0]
        if rw is not None:
            rw.AddObserver("StartEvent", lambda *a: t_r.__setitem__(0, time.perf_counter()))
            rw.AddObserver("EndEvent", lambda *a: stats["paint_ms"].append(
                (time.perf_counter() - t_r[0]) * 1e3))
        w.start_scan(points)
        w.worker.result.disconnect(w._on_result)
        w.worker.result.connect(slot)
        w.worker.result.connect(on_result)
        if mon is not None:
            mon.slices.clear()
            mon.on = True
        done["cpu0"] = time.thread_time()
        done["threads0"] = _threads_cpu()
        el.start()
        pt.start()
        done["t0"] = time.perf_counter()

    def finished(status):
        pt.stop()
        if mon is not None:
            mon.on = False
        done["status"] = status
        done["t"] = time.perf_counter() - done["t0"]
        done["cpu"] = time.thread_time() - done["cpu0"]
        done["threads"] = _threads_cpu()
        QTimer.singleShot(300, lambda: (grab("end"), app.quit()))

    w.scan_finished.connect(finished)
    w.show()
    w.connect_all()          # deferred by the window until it has loaded
    QTimer.singleShot(300, start)
    app.exec()
    w.close()
    res = {k: np.asarray(v, float) for k, v in stats.items()}
    res["status"] = done.get("status")
    res["scan_s"] = done.get("t")
    res["gui_cpu_s"] = done.get("cpu")
    t0, t1 = done.get("threads0", {}), done.get("threads", {})
    res["threads_cpu_s"] = sorted(((n, c - t0.get(n, 0.0)) for n, c in t1.items()),
                                  key=lambda x: -x[1])
    res["steps"] = len(w.session.steps)
    res["renders"] = int(res["render_ms"].size)
    res["slices"] = [] if mon is None else [
        (t, wall, cpu, _handler_name(n, st), q, paints)
        for t, wall, cpu, q, n, st, paints in mon.slices
        if not n.startswith("QTimer[bench-probe]")]
    res["screenshots"] = shots
    res["probe_at"] = np.asarray(probe_at)
    res["sched"] = np.asarray(sched, float).reshape(-1, 2) / 1e6
    w.deleteLater()
    return res


def _threads_cpu() -> dict[str, float]:
    """CPU seconds of every thread of this process so far, by name (Python threads by their
    ``threading`` name, the others by their OS name: ``llvmpipe-0``, ``QXcbEventQueue``...;
    Linux ``/proc``; empty elsewhere)."""
    names = {t.native_id: t.name for t in threading.enumerate()}
    names[threading.main_thread().native_id] = "GUI (main)"
    tick = os.sysconf("SC_CLK_TCK") if hasattr(os, "sysconf") else 100
    out: dict[str, float] = {}
    try:
        tids = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tids:
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                st = f.read()
        except OSError:
            continue
        comm = st[st.index("(") + 1:st.rindex(")")]
        fields = st[st.rindex(")") + 2:].split()
        name = names.get(int(tid), comm)
        out[name] = out.get(name, 0.0) + (int(fields[11]) + int(fields[12])) / tick
    return out


def _schedstat() -> tuple[int, int]:
    """This thread's time on a CPU and waiting on a run queue, ns (Linux; zeros elsewhere)."""
    try:
        with open("/proc/thread-self/schedstat") as f:
            run, wait, _ = f.read().split()
        return int(run), int(wait)
    except (OSError, ValueError):
        return 0, 0


def _thread_settings() -> str:
    from staralign.app.gui.view3d import RASTER_THREADS, RENDER_NICENESS
    return (f"{blas_threads()}; Mesa llvmpipe LP_NUM_THREADS="
            f"{os.environ.get('LP_NUM_THREADS', f'{RASTER_THREADS} (view3d default)')}, "
            f"3D render thread niceness {RENDER_NICENESS}; {os.cpu_count()} cores")


def _load() -> str:
    return " ".join(f"{x:.2f}" for x in os.getloadavg())


def _speed() -> str:
    """CPU time of a fixed pure-Python loop (1M additions): on a shared virtual machine the
    load slows the CPU time itself too (compare it between runs before comparing CPU times)."""
    t = time.thread_time()
    x = 0
    for i in range(1_000_000):
        x += i
    return f"1M-addition loop {1e3 * (time.thread_time() - t):.0f} ms CPU"


def main() -> int:
    if not os.environ.get("DISPLAY"):
        return _reexec_under_xvfb()
    ap = argparse.ArgumentParser()
    ap.add_argument("--startup", type=int, default=0, metavar="N",
                    help="also time N fresh start-ups (bench_gui_startup.py is the start-up "
                         "bench)")
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--baseline", metavar="REV")
    ap.add_argument("--without-3d", action="store_true")
    ap.add_argument("--screenshots", metavar="PREFIX",
                    help="grab the window during the first scan (PREFIX-stepNN.png, "
                         "PREFIX-end.png)")
    ap.add_argument("--top", type=int, default=8, help="longest handlers listed per scan")
    ap.add_argument("--anchor", nargs="?", const=TREE_ANCHOR, metavar="REV",
                    help="each scan in a fresh process, interleaved with the same scan of the "
                         f"whole source tree of REV (default {TREE_ANCHOR}, the commit this "
                         "round started from): A/B under the same load")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--plain", action="store_true",
                    help="also a scan per repeat with the probe only (no handler timing: "
                         "what the instrument itself costs)")
    opts = ap.parse_args()
    if opts.child:
        return _child_main()
    if opts.anchor:
        return _main_anchor(opts)
    base = _baseline_view(opts.baseline) if opts.baseline else None
    print(f"load average before: {_load()}; {_speed()}")
    print(f"threads: {_thread_settings()}")
    t_bench = time.perf_counter()
    if opts.startup:
        _report_startup(bench_startup(opts.startup))
    _app()
    runs: dict[str, list[dict]] = collections.defaultdict(list)
    for i in range(opts.repeats):
        cases = []
        if base is not None:
            cases.append((f"3D view of {opts.baseline}", base))
        cases.append(("working tree", None))
        if opts.plain:
            cases.append(("working tree, probe only", "plain"))
        if opts.without_3d:
            cases.append(("no 3D view", _no_view()))
        for label, cls in cases:
            print(f"-- scan {i + 1}/{opts.repeats}: {label} (load {_load()})")
            plain = cls == "plain"
            r = bench_scan(view_cls=None if plain else cls, monitor=not plain,
                           screenshots=opts.screenshots if i == 0 and cls is None else None)
            _report_scan(r, opts.top)
            runs[label].append(r)
    if _MONITOR[0] is not None:
        _MONITOR[0].close()
    print()
    for label, rs in runs.items():
        _summary(label, rs)
    print(f"load average after: {_load()}; {_speed()}; bench "
          f"{time.perf_counter() - t_bench:.1f} s")
    return 0


def _main_anchor(opts) -> int:
    """``--anchor``: the working tree and the anchor tree, one fresh process a scan,
    alternating (the anchor first in odd repeats)."""
    print(f"load average before: {_load()}; {_speed()}")
    print(f"threads: {_thread_settings()}")
    t_bench = time.perf_counter()
    runs: dict[str, list[dict]] = collections.defaultdict(list)
    with tempfile.TemporaryDirectory(prefix="bench-gui-anchor-") as tmp:
        trees = {"working tree": source_tree(None, os.path.join(tmp, "now")),
                 f"anchor {opts.anchor}": source_tree(opts.anchor, os.path.join(tmp, "anchor"))}
        names = list(trees)
        for i in range(opts.repeats):
            for label in (names if i % 2 == 0 else names[::-1]):
                print(f"-- scan {i + 1}/{opts.repeats}: {label} (load {_load()})")
                r = child_scan(trees[label])
                _report_scan(r, opts.top)
                runs[label].append(r)
    print()
    for label, rs in runs.items():
        _summary(label, rs)
    a, b = (runs[n] for n in names)
    pa = [float(np.percentile(r["late_ms"], 95)) for r in a]
    pb = [float(np.percentile(r["late_ms"], 95)) for r in b]
    ma, mb = [float(r["late_ms"].max()) for r in a], [float(r["late_ms"].max()) for r in b]
    print(f"working tree vs anchor (medians of the interleaved scans): lateness p95 "
          f"{np.median(pa):.1f} vs {np.median(pb):.1f} ms, max {np.median(ma):.1f} vs "
          f"{np.median(mb):.1f} ms; GUI-thread CPU per scan "
          f"{np.median([r['gui_cpu_s'] for r in a]):.2f} vs "
          f"{np.median([r['gui_cpu_s'] for r in b]):.2f} s")
    print(f"load average after: {_load()}; {_speed()}; bench "
          f"{time.perf_counter() - t_bench:.1f} s")
    return 0


def _report_startup(st) -> None:
    shown = [a for a, _, _ in st]
    usable = [b for _, b, _ in st]
    ready = [c for _, _, c in st]
    print(f"startup to window shown (fresh process, {len(st)} runs): "
          + ", ".join(f"{x:.2f}" for x in shown) + f" s; median {np.median(shown):.2f} s")
    print("startup to Start scan enabled (engine + plugins): "
          + ", ".join(f"{x:.2f}" for x in usable) + f" s; median {np.median(usable):.2f} s")
    print("startup to fully loaded (engine, plugins, plots, 3D view, explorer): "
          + ", ".join(f"{x:.2f}" for x in ready) + f" s; median {np.median(ready):.2f} s")


def _handlers(slices) -> list[tuple[str, int, float, float, float, float]]:
    """Per handler name: (name, count, max wall ms, max GUI-thread CPU ms, total wall ms,
    run-queue wait ms of the longest), longest CPU first."""
    agg: dict[str, list] = {}
    for _, wall, cpu, name, q, _paints in slices:
        a = agg.setdefault(name, [0, 0.0, 0.0, 0.0, 0.0])
        a[0] += 1
        if wall * 1e3 > a[1]:
            a[1], a[4] = wall * 1e3, q * 1e3
        a[2] = max(a[2], cpu * 1e3)
        a[3] += wall * 1e3
    return sorted(((n, *a) for n, a in agg.items()), key=lambda x: -x[3])


def _report_scan(r, top: int = 8) -> None:
    print(f"scan: {r['steps']} steps (26 points), {r['status']}, {r['scan_s']:.2f} s with "
          f"0.1 s between readings; GUI thread CPU {r['gui_cpu_s']:.2f} s")
    print(f"  {'quantity':36s} {'n':>4s} {'median':>8s} {'p95':>8s} {'max':>8s}  (ms)")
    for k, label in (("solve_ms", "add-one-point solve (worker)"),
                     ("signal_ms", "stored -> GUI slot (queued signal)"),
                     ("slot_ms", "GUI slot per point"),
                     ("render_ms", "3D render, render thread"),
                     ("paint_ms", "3D VTK draw, render thread"),
                     ("late_ms", f"event-loop lateness ({PROBE_MS} ms probe)")):
        a = r[k]
        if a.size:
            print(f"  {label:36s} {a.size:4d} {np.median(a):8.2f} {np.percentile(a, 95):8.2f} "
                  f"{a.max():8.2f}")
    walls = np.array([s[1] for s in r["slices"]]) * 1e3
    cpus = np.array([s[2] for s in r["slices"]]) * 1e3
    if walls.size:
        print(f"  GUI-thread handlers: {walls.size} dispatches, {np.sum(walls):.0f} ms wall "
              f"({np.sum(cpus):.0f} ms CPU); longest {walls.max():.1f} ms wall / "
              f"{cpus.max():.1f} ms CPU; {int(np.sum(walls > TARGET_P95_MS))} over "
              f"{TARGET_P95_MS:g} ms wall, {int(np.sum(cpus > TARGET_P95_MS))} over "
              f"{TARGET_P95_MS:g} ms CPU")
        print(f"  longest GUI-thread handlers by CPU ({'max CPU':>8s} {'max wall':>8s} "
              f"{'its runq':>8s} {'n':>5s} {'total':>8s} ms; runq: waiting for a CPU):")
        for name, n, mw, mc, tot, q in _handlers(r["slices"])[:top]:
            print(f"    {mc:8.1f} {mw:8.1f} {q:8.1f} {n:5d} {tot:8.1f}  {name}")
    painted = _paints(r["slices"])
    if painted:
        print("  Paint events by widget (ms wall, whole scan): "
              + ", ".join(f"{k} {v:.0f}" for k, v in painted[:6]))
    _report_late(r)
    busy = [(n, c) for n, c in r.get("threads_cpu_s", []) if c >= 0.05]
    if busy:
        print("  threads' CPU during the scan: "
              + ", ".join(f"{n} {c:.2f} s" for n, c in busy))
    print(f"  3D renders: {r['renders']} in {r['scan_s']:.2f} s "
          f"({r['renders'] / r['scan_s']:.1f} per second; bound 5)")
    for p in r["screenshots"]:
        print(f"  screenshot: {p}")


def _report_late(r, worst: int = 3) -> None:
    """For the latest probes, the gap since the probe before: what the GUI thread
    dispatched (handlers' wall time), its time on a CPU, waiting for one (run queue: the
    machine's load) and the rest (blocked: the GIL held by another thread, or idle)."""
    late, at, sch = r["late_ms"], r["probe_at"], r["sched"]
    if not late.size or len(at) != len(late):
        return
    for i in np.argsort(late)[::-1][:worst]:
        if i == 0:
            continue
        t1 = at[i]
        gap = late[i] + PROBE_MS
        t0 = t1 - gap / 1e3
        inside = [(s[1], s[3]) for s in r["slices"] if s[0] < t1 and s[0] + s[1] > t0]
        busy = sum(w for w, _ in inside) * 1e3
        top = max(inside, default=(0.0, "-"))
        run, wait = sch[i] - sch[i - 1]
        print(f"  late probe {late[i]:.1f} ms: gap {gap:.1f} ms = on CPU {run:.1f} + waiting "
              f"for a CPU {wait:.1f} + blocked/idle {gap - run - wait:.1f}; {len(inside)} "
              f"dispatches, {busy:.1f} ms in handlers (longest {top[0] * 1e3:.1f} ms "
              f"{top[1]})")
        painted = _paints(s for s in r["slices"] if s[0] < t1 and s[0] + s[1] > t0)
        if painted:
            print("    painted in it: " + ", ".join(f"{k} {v:.1f}" for k, v in painted[:4])
                  + " ms")


def _paints(slices) -> list[tuple[str, float]]:
    """Wall ms of the Paint events dispatched in ``slices``, by widget, longest first."""
    tot: dict[str, float] = {}
    for s in slices:
        for k, v in (s[5] if len(s) > 5 else {}).items():
            tot[k] = tot.get(k, 0.0) + v * 1e3
    return sorted(tot.items(), key=lambda x: -x[1])


def _summary(label: str, rs: list[dict]) -> None:
    p95 = [float(np.percentile(r["late_ms"], 95)) for r in rs if r["late_ms"].size]
    mx = [float(r["late_ms"].max()) for r in rs if r["late_ms"].size]
    hw = [max((s[1] for s in r["slices"]), default=0.0) * 1e3 for r in rs]
    share = []
    for r in rs:      # of the probes late beyond the p95 target: the gap spent waiting for a CPU
        late, sch = r["late_ms"], r["sched"]
        idx = [i for i in np.flatnonzero(late > TARGET_P95_MS) if i > 0]
        gaps = sum(late[i] + PROBE_MS for i in idx)
        share.append(sum(sch[i, 1] - sch[i - 1, 1] for i in idx) / gaps if gaps else 0.0)
    hc = [max((s[2] for s in r["slices"]), default=0.0) * 1e3 for r in rs]
    ok95 = "met" if p95 and max(p95) <= TARGET_P95_MS else "NOT met"
    okmx = "met" if mx and max(mx) < TARGET_MAX_MS else "NOT met"
    print(f"[{label}] event-loop lateness p95 ({len(p95)} scans): "
          + " / ".join(f"{x:.1f}" for x in p95)
          + f" ms (target <= {TARGET_P95_MS:g} ms: {ok95})")
    print(f"[{label}] event-loop lateness max: " + " / ".join(f"{x:.1f}" for x in mx)
          + f" ms (target < {TARGET_MAX_MS:g} ms: {okmx})")
    if any(r["slices"] for r in rs):
        print(f"[{label}] longest GUI-thread handler: " + " / ".join(f"{x:.1f}" for x in hw)
              + " ms wall, " + " / ".join(f"{x:.1f}" for x in hc) + " ms GUI-thread CPU")
    print(f"[{label}] probes late by > {TARGET_P95_MS:g} ms: "
          + " / ".join(str(int(np.sum(r["late_ms"] > TARGET_P95_MS))) for r in rs)
          + "; share of their gaps the GUI thread spent waiting for a CPU (machine load): "
          + " / ".join(f"{x:.0%}" for x in share))


if __name__ == "__main__":
    sys.exit(main())
