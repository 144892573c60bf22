"""Issue 17 (start-up of the Qt shell): background jobs without superqt (its import blocked
the GUI thread 0.4-0.6 s right after the window showed); the window built and painted before
the engine loads, nothing heavy imported on the GUI thread after its first paint (pyqtgraph on
the prefetch thread once the Qt types it touches exist), superqt never imported. Screenshots
at the first paint and once loaded: tests/artifacts/gui_startup_*.png."""
from __future__ import annotations

import json
import pathlib
import shutil
import subprocess
import sys
import threading

import pytest
from startup_helpers import IMPORT_HOOK


def test_run_in_background_runs_off_the_gui_thread_and_answers_on_it(qtbot):
    from staralign.app.gui.main_window import run_in_background

    seen = {}

    def job():
        seen["job_thread"] = threading.current_thread()
        return 41 + 1

    def done(value):
        seen["value"] = value
        seen["done_thread"] = threading.current_thread()

    def boom():
        raise ValueError("no such port")

    def failed(exc):
        seen["error"] = exc
        seen["error_thread"] = threading.current_thread()

    keep = [run_in_background(job, done), run_in_background(boom, None, failed)]
    qtbot.waitUntil(lambda: "value" in seen and "error" in seen, timeout=10000)
    main = threading.main_thread()
    assert seen["value"] == 42 and seen["job_thread"] is not main
    assert seen["done_thread"] is main and seen["error_thread"] is main
    assert isinstance(seen["error"], ValueError) and str(seen["error"]) == "no such port"
    assert len(keep) == 2


def test_a_read_answered_after_a_newer_one_is_dropped(qtbot):
    """Two reads of the stored sessions on two threads: the older one finishing last (a list
    from before the scan ended) does not replace the newer answer (MainWindow._read_latest)."""
    from staralign.app.gui.main_window import MainWindow

    class Host:
        _read_latest = MainWindow._read_latest

        def __init__(self):
            self._bg, self._reads, self._reads_shown = [], {}, {}

    h, shown, release = Host(), [], threading.Event()

    def old_read():
        release.wait(10)
        return "before the scan ended"

    h._read_latest("stored", old_read, shown.append, None)
    h._read_latest("stored", lambda: "after the scan", shown.append, None)
    qtbot.waitUntil(lambda: shown == ["after the scan"], timeout=10000)
    release.set()
    qtbot.waitUntil(lambda: not any(j.thread.is_alive() for j in h._bg), timeout=10000)
    qtbot.wait(100)                      # the old answer's queued delivery has run
    assert shown == ["after the scan"]
    h._read_latest("stored", lambda: "next", shown.append, None)   # a newer read still shows
    qtbot.waitUntil(lambda: shown == ["after the scan", "next"], timeout=10000)


def test_a_read_answered_after_its_window_closed_is_dropped(qtbot):
    """The window (and the panel the answer was for) deleted before the read answers: the
    answer is dropped, no 'Internal C++ object already deleted' in the event loop."""
    import shiboken6
    from PySide6.QtCore import QObject
    from staralign.app.gui.main_window import MainWindow

    class Window(QObject):
        _read_latest = MainWindow._read_latest

        def __init__(self):
            super().__init__()
            self._bg, self._reads, self._reads_shown = [], {}, {}

    w, shown, release = Window(), [], threading.Event()
    w._read_latest("resumable", lambda: release.wait(10) and "sessions", shown.append, None)
    jobs = list(w._bg)
    shiboken6.delete(w)
    release.set()
    qtbot.waitUntil(lambda: not any(j.thread.is_alive() for j in jobs), timeout=10000)
    qtbot.wait(100)                      # the queued delivery has run
    assert shown == []


#: run in a fresh interpreter: ``staralign gui --demo`` with an import hook recording, per
#: thread, the modules first imported after the window's first paint; at the first paint and
#: once everything is loaded it saves a screenshot and notes what is imported, then quits
STARTUP_CHILD = r"""
import builtins, importlib, json, sys, threading
from staralign.app import cli
from staralign.app.gui import app as gui_app
out = sys.argv[1]
seen = {"painted": False, "late": [], "early_gui": [], "pyqtgraph": None}
local = threading.local()
HEAVY = ("numpy", "scipy", "pyqtgraph", "pyvista", "vtkmodules", "matplotlib", "superqt",
         "staralign.core.rotations", "staralign.core.readings", "staralign.core.session",
         "staralign.core.stand", "staralign.core.pluginapi", "staralign.core.store",
         "staralign.core.frames", "staralign.app.gui.backend", "staralign.app.gui.panels",
         "staralign.app.gui.results", "staralign.app.gui.view3d")

def recorded(name, do):
    if name in sys.modules:
        return do()
    if name == "pyqtgraph":
        from PySide6 import QtCore, QtGui, QtWidgets
        seen["pyqtgraph"] = {"thread": threading.current_thread().name, "lazy_qt_types": sum(
            n not in m.__dict__ for m in (QtCore, QtGui, QtWidgets) for n in dir(m))}
    if not seen["painted"] and threading.current_thread() is threading.main_thread():
        seen["early_gui"].append(name)
    depth = getattr(local, "depth", 0)
    local.depth = depth + 1
    try:
        return do()
    finally:
        local.depth = depth
        if depth == 0 and seen["painted"]:
            seen["late"].append([threading.current_thread().name, name])

""" + IMPORT_HOOK + r"""

def heavy():
    return sorted(m for m in sys.modules if m.startswith(HEAVY))

real_build = gui_app.build_window
def build_window(*a, **k):
    w = real_build(*a, **k)
    seen["built"] = heavy()
    ended = []
    def finish():
        if ended:
            return
        ended.append(True)
        w.grab().save(out + "/gui_startup_loaded.png")   # with the 3D view's first picture
        print("STARTUP " + json.dumps(seen), flush=True)
        w.close()
        from PySide6.QtWidgets import QApplication
        QApplication.instance().quit()
    def loaded(_t):
        from PySide6.QtCore import QTimer
        seen["loaded"] = heavy()
        if w.view3d.n_pictures:
            QTimer.singleShot(0, finish)
        else:
            w.view3d.rendered.connect(lambda _s: QTimer.singleShot(0, finish))
            QTimer.singleShot(20000, finish)
    w.loaded.connect(loaded)
    return w
gui_app.build_window = build_window

real_after = gui_app.after_first_paint
def after_first_paint(widget, fn):
    def painted():
        seen["painted"] = True
        seen["painted_scan_ready"] = widget.scan_ready
        seen["painted_panels_ready"] = widget.panels_ready
        seen["painted_menus_enabled"] = widget.menuBar().isEnabled()
        seen["painted_gui_heavy"] = sorted(m for m in seen["early_gui"] if m.startswith(HEAVY))
        widget.grab().save(out + "/gui_startup_first_paint.png")
        fn()
    return real_after(widget, painted)
gui_app.after_first_paint = after_first_paint
sys.exit(cli.main(["gui", "--demo", "--settings", out + "/s.ini", "--db", out + "/d.sqlite"]))
"""


@pytest.fixture(scope="module")
def startup(tmp_path_factory):
    """What ``staralign gui --demo`` imported when, and on which thread (one fresh run)."""
    artifacts = pathlib.Path(__file__).resolve().parents[1] / "artifacts"
    artifacts.mkdir(exist_ok=True)
    tmp = tmp_path_factory.mktemp("startup")
    proc = subprocess.run([sys.executable, "-c", STARTUP_CHILD, str(tmp)], capture_output=True,
                          text=True, timeout=120)
    line = next((ln for ln in proc.stdout.splitlines() if ln.startswith("STARTUP ")), None)
    assert line is not None, proc.stdout + proc.stderr
    for name in ("first_paint", "loaded"):
        shutil.copy(tmp / f"gui_startup_{name}.png", artifacts / f"gui_startup_{name}.png")
    return json.loads(line[len("STARTUP "):])


def test_the_window_is_built_and_painted_before_the_engine_loads(startup):
    """Nothing heavy is imported on the GUI thread to build the window's frame and paint it
    (no numpy, no core module, no panel needing them, no scipy, pyqtgraph or VTK; the
    prefetch thread may have begun with numpy): its first paint comes before its panels and
    the engine are in place, its menus off until the panels are."""
    assert startup["built"] == [], startup["built"]
    assert startup["painted_gui_heavy"] == [], startup["painted_gui_heavy"]
    assert "PySide6.QtWidgets" in startup["early_gui"]
    assert startup["painted_panels_ready"] is False
    assert startup["painted_scan_ready"] is False
    assert startup["painted_menus_enabled"] is False
    assert "numpy" in startup["loaded"] and "staralign.app.gui.panels" in startup["loaded"]


def test_pyqtgraph_is_imported_off_the_gui_thread_once_its_qt_types_exist(startup):
    """pyqtgraph's import (``pyqtgraph.Qt`` touches every type of QtCore, QtGui and
    QtWidgets) runs on the prefetch thread, after the GUI thread created every one of those
    types that PySide6 creates lazily: the import creates none (concurrent creation
    crashed)."""
    assert startup["pyqtgraph"] == {"thread": "staralign-prefetch", "lazy_qt_types": 0}
    assert "pyqtgraph" in startup["loaded"] and "superqt" not in startup["loaded"]


def test_nothing_heavy_is_imported_on_the_gui_thread_after_the_first_paint(startup):
    late = [m for t, m in startup["late"] if t == "MainThread"]
    heavy = [m for m in late if m.split(".")[0] in ("pyqtgraph", "scipy", "pyvista",
                                                    "vtkmodules", "matplotlib", "superqt")]
    assert heavy == [], late
    # what the GUI thread does import later: our own light modules, and the PySide6 modules
    # whose types it creates for pyqtgraph (MainWindow._load_qt)
    assert all(m.startswith(("staralign.", "PySide6.")) or m in sys.stdlib_module_names
               for m in late), late


def test_the_plots_built_part_by_part_are_the_plots_built_at_once(qtbot):
    """The staged loading builds the plots one plot per turn of the event loop
    (``ScanPlots(staged=True).build_next``): the result is the widget built at once."""
    from staralign.app.gui.plots import ScanPlots
    whole, staged = ScanPlots(), ScanPlots(staged=True)
    qtbot.addWidget(whole)
    qtbot.addWidget(staged)
    assert not hasattr(staged, "fov")              # nothing built yet
    parts = 1
    while staged.build_next():
        parts += 1
    assert parts == 7                 # each plot's axes, then its curves; the tabs and layout
    for p in (whole, staged):
        assert [len(lg.items) for lg in (p.fov_legend, p.sigma_legend, p.chi_legend)] == [3, 4, 2]
        assert [p.tabs.tabText(i) for i in range(p.tabs.count())] == ["sigma", "chi-square"]
        assert p.layout().count() == 3 and p.hist == []
    assert ([lb.text for _, lb in staged.sigma_legend.items]
            == [lb.text for _, lb in whole.sigma_legend.items])


def test_a_window_staged_after_its_first_paint_has_the_panels_of_one_built_at_once(
        qtbot, tmp_path):
    """``staralign gui`` builds the window's frame, paints it, then builds its panels off the
    first paint (:class:`BackendArgs`: the backend made on the prefetch thread); the
    result is the window built with its backend at once: the same widgets in the same docks
    and tabs, the menus on, the same stand. A staged window closed before its panels are in
    keeps its saved panel settings."""
    from PySide6.QtWidgets import QDockWidget
    from staralign.app.gui.app import make_settings
    from staralign.app.gui.backend import Backend
    from staralign.app.gui.main_window import BackendArgs, MainWindow

    def shape(w):
        docks = {d.objectName(): type(d.widget()).__name__
                 for d in w.findChildren(QDockWidget)}
        seq = w._seq_dock.widget().widget()
        tabs = [w.tabs.tabText(i) for i in range(w.tabs.count())]
        op = [type(w._op.widget(i)).__name__ for i in range(w._op.count())]
        return docks, type(seq).__name__, tabs, op, sorted(w.devices.ids)

    db = str(tmp_path / "d.sqlite")
    ini = str(tmp_path / "s.ini")
    at_once = MainWindow(Backend(demo=True, db=db), make_settings(ini), delay_s=0.0)
    qtbot.addWidget(at_once)
    assert at_once.panels_ready and at_once.menuBar().isEnabled()
    staged = MainWindow(BackendArgs(demo=True, db=db), make_settings(ini), delay_s=0.0)
    qtbot.addWidget(staged)
    assert not staged.panels_ready and staged.backend is None
    assert not staged.menuBar().isEnabled()
    assert not hasattr(staged, "wizard")
    for w in (at_once, staged):
        w.show()
    qtbot.waitUntil(lambda: staged.ready and at_once.ready, timeout=30000)
    assert staged.panels_ready and staged.menuBar().isEnabled()
    assert staged.backend is staged._prefetch.backend and staged.backend.demo
    assert shape(staged) == shape(at_once)
    assert shape(staged)[0]["dock-devices"] == "DevicesPanel"
    assert staged.wizard.start_btn.isEnabled()
    for w in (at_once, staged):
        w.close()

    settings = make_settings(ini)
    settings.setValue("scan/points", 21)
    early = MainWindow(BackendArgs(demo=True, db=db), settings, delay_s=0.0)
    qtbot.addWidget(early)
    early.close()                                  # never shown: no panels, no prefetch
    assert not early.panels_ready and int(make_settings(ini).value("scan/points")) == 21



def test_panels_that_cannot_be_built_say_why_in_the_window(qtbot, tmp_path, monkeypatch):
    """The backend of a staged window failing on the prefetch thread: the placeholders and
    the status bar say why, the log has the traceback, the menus stay off, nothing more is
    loaded."""
    from staralign.app.gui.app import make_settings
    from staralign.app.gui.main_window import BackendArgs, MainWindow

    def broken(self):
        raise OSError("the store's disk is gone")
    monkeypatch.setattr(BackendArgs, "make", broken)
    w = MainWindow(BackendArgs(demo=True, db=str(tmp_path / "d.sqlite")),
                   make_settings(str(tmp_path / "s.ini")), delay_s=0.0)
    qtbot.addWidget(w)
    w.show()
    why = "The panels could not be built: OSError: the store's disk is gone"
    qtbot.waitUntil(lambda: w.status_label.text() == why, timeout=20000)
    assert w._results_dock.widget().text() == why and w._devices_dock.widget().text() == why
    assert "Traceback" in w.log.toPlainText() and "the store's disk is gone" in \
        w.log.toPlainText()
    assert not w.panels_ready and not w.scan_ready and w._stages == []
    assert not w.menuBar().isEnabled()
    w.close()
