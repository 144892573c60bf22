"""The main window: operator workflow (devices, wizard, scan, live views, results, log) and the
engineer's frame explorer. Computes nothing: the backend and the scan worker do.

Startup (``staralign gui``: :class:`BackendArgs`): only the window's frame is built before its
first paint (tabs, docks with placeholders, menus, status bar and the log: PySide6 alone, no
numpy, nothing of the stand, the plugins or the store) and shown at once; a background thread
(:class:`_Prefetch`) imports numpy, the core modules and the backend's module, makes the
backend, then imports the engine (core.runner, scipy) and the plugins, pyqtgraph (once the GUI
thread has created the Qt types it touches), pyvista/VTK and the budget, while the GUI thread
puts the panels and then the heavy views in place stage by stage as those imports finish
(:meth:`MainWindow._load_step`), a few milliseconds a turn of the event loop. Nothing heavy is
imported on the GUI thread after the first paint. The engine and the plugins load first:
as soon as they are in place the scan can start (:attr:`scan_ready`, the ``scan_usable``
signal; Start scan, Take reading and the Devices panel are enabled), while pyqtgraph and
pyvista/VTK go on loading and their views appear when ready (a scan already running is shown in
them from its current state). :attr:`ready` tells when all is there.

Data flow during a scan: the worker emits one ``StepResult`` per stored observation; the slot
only records it and marks views dirty. A 5 Hz refresh timer (REFRESH_MS) updates the labels
and the log and hands the 3D view's render thread what changed; the plots (``setData`` on the
items that changed) and the results table (the cells whose text changed) follow as slices of
their own, one per turn of the event loop (:meth:`MainWindow._later`), so that no single
handler holds the loop long (issue 17: lateness p95 within a display frame). The end of a scan
is shown the same way, ``scan_finished`` emitted once the last slice is in place.
"""
from __future__ import annotations

import importlib
import threading
import time
from typing import TYPE_CHECKING

from PySide6.QtCore import QByteArray, QObject, QSettings, Qt, QTimer, QUrl, Signal
from PySide6.QtGui import QAction, QDesktopServices, QKeySequence
from PySide6.QtWidgets import (
    QDockWidget,
    QFileDialog,
    QFrame,
    QLabel,
    QMainWindow,
    QMessageBox,
    QScrollArea,
    QSizePolicy,
    QSplitter,
    QTabWidget,
    QWidget,
)

from .log_panel import LogPanel

if TYPE_CHECKING:  # imported by the panels stage, after the first paint
    from .backend import Backend
    from .worker import ScanWorker


class _Background(QObject):
    """One :func:`run_in_background` job: a Python thread runs ``fn``; its result or exception
    crosses to the GUI thread by a queued signal to this object (created on the GUI thread)."""

    finished = Signal(bool, object)  # ok, result or exception
    returned = Signal(object)
    errored = Signal(object)
    live: set = set()  # jobs not yet delivered (kept alive until their callback ran)

    def __init__(self, fn):
        super().__init__()
        self.fn = fn
        self.finished.connect(self._deliver, Qt.ConnectionType.QueuedConnection)
        self.thread = threading.Thread(target=self._run, name="staralign-background",
                                       daemon=True)

    def _run(self) -> None:
        try:
            out = self.fn()
        except Exception as exc:  # reported through errored (on the GUI thread)
            self.finished.emit(False, exc)
        else:
            self.finished.emit(True, out)

    def _deliver(self, ok: bool, value) -> None:
        _Background.live.discard(self)
        (self.returned if ok else self.errored).emit(value)


def run_in_background(fn, on_done=None, on_error=None):
    """Run ``fn()`` on a worker thread; ``on_done(result)`` / ``on_error(exception)`` are
    called on the GUI thread. A plain thread and a queued Qt signal (issue 17: superqt's
    worker cost a 0.4-0.6 s import on the GUI thread right after the window showed)."""
    w = _Background(fn)
    if on_done:
        w.returned.connect(on_done)
    if on_error:
        w.errored.connect(on_error)
    _Background.live.add(w)
    w.thread.start()
    return w


#: how often the theodolite the operator turns is read back while a step waits (<= 2 Hz)
LIVE_POLL_MS = 500
#: one refresh of labels, log, plots, results and 3D view every REFRESH_MS (5 Hz): all
#: views are repainted together, the 3D view (a native child window, so its GL composition
#: stays inside it) at most once per refresh
REFRESH_MS = 200
#: default dock sizes (a fresh settings file): the Results dock shows this many table rows,
#: the Log dock takes this share of the bottom area's width (and never less than
#: LOG_MIN_WIDTH px)
RESULTS_ROWS = 6
LOG_SHARE = 1 / 3
LOG_MIN_WIDTH = 260


#: the PySide6 modules pyqtgraph binds when it is imported: ``pyqtgraph.Qt`` copies every
#: attribute of the first three (``_copy_attrs``), and so creates every type PySide6 creates
#: lazily, and imports the other three
PYQTGRAPH_QT = ("QtCore", "QtGui", "QtWidgets", "QtSvg", "QtOpenGLWidgets", "QtTest")
#: GUI-thread time one turn of the event loop spends creating those types (s)
QT_SLICE_S = 0.004
#: the panels' modules (of this package), imported on the GUI thread one a turn of its event
#: loop after the first paint (each imports Qt); what they import without Qt is in by then
PANEL_MODULES = ("i18n", "sequence", "view3d", "results", "reading_form", "panels", "worker")


def _lazy_qt_types():
    """``(module, name)`` of every type of :data:`PYQTGRAPH_QT` PySide6 has not created yet
    (``(module, None)`` once a module is imported)."""
    for mod in PYQTGRAPH_QT:
        try:
            m = importlib.import_module(f"PySide6.{mod}")
        except ImportError:            # pyqtgraph does without it too
            continue
        yield m, None
        for name in dir(m):
            if name not in m.__dict__:
                yield m, name


class _Prefetch(threading.Thread):
    """Imports the heavy modules (and prepares the backend) off the GUI thread, in the order
    the window needs them; ``done[name]`` is set when a group is finished (or failed:
    ``errors[name]``). Widgets are still created on the GUI thread.

    PySide6 creates its types lazily, at first use, and that is not thread-safe: importing
    pyqtgraph here while the GUI thread used Qt crashed the process (SIGSEGV in
    ``pyqtgraph.Qt._copy_attrs``, which touches every type of QtCore, QtGui and QtWidgets).
    So pyqtgraph (0.5-1.5 s on the GUI thread after the first paint, issue 17) is imported
    here only once the GUI thread has created those types itself, a few milliseconds per turn
    of its event loop (:meth:`MainWindow._load_qt`, ``qt_ready``): its import then creates
    none. Meanwhile the staged loading imports nothing on the GUI thread (its later stages, the
    3D view and the explorer, come after this group)."""

    #: "panels" (a window made from :class:`BackendArgs` only): numpy, the core modules the
    #: panels import and the backend's module, no Qt in any; then the backend is made.
    #: "plots": the modules using Qt (pyqtgraph's and the explorer's), imported while the
    #: GUI thread only waits for them
    PANELS = ("panels", ("numpy", "staralign.core.defaults", "staralign.core.rotations",
                         "staralign.core.readings", "staralign.core.scanplan",
                         "staralign.core.session", "staralign.app.gui.backend"))
    GROUPS = (("engine", None),
              ("plots", ("staralign.app.gui.plots", "staralign.app.gui.explorer")),
              ("view3d", ("pyvista", "pyvista.plotting", "vtkmodules.vtkRenderingOpenGL2")),
              # scipy's parts the frame graph's fusion and flight/Stage II use, which import
              # them at first use (not with the operation plugins: "Start scan" sooner)
              ("explorer", ("staralign.core.budget", "staralign.core.frames",
                            "staralign.core.solver", "scipy.linalg.lapack",
                            "scipy.spatial.transform")))

    def __init__(self, backend: Backend | BackendArgs, notify=None):
        super().__init__(name="staralign-prefetch", daemon=True)
        staged = isinstance(backend, BackendArgs)
        self.args = backend if staged else None
        self.backend = None if staged else backend   # made by the "panels" group
        self.groups = ((self.PANELS,) if staged else ()) + self.GROUPS
        self.notify = notify                # called (on this thread) after each group
        self.done = {g: threading.Event() for g, _ in self.groups}
        self.errors: dict[str, BaseException] = {}
        self.qt_ready = threading.Event()   # the GUI thread created pyqtgraph's Qt types
        self.cancelled = False

    def cancel(self) -> None:
        """The window closed: import nothing more."""
        self.cancelled = True
        self.qt_ready.set()

    def run(self) -> None:
        for group, mods in self.groups:
            if group == "plots":
                self.qt_ready.wait()
            if self.cancelled:
                return
            try:
                if mods is None:
                    self.backend.prepare()
                else:
                    for m in mods:
                        importlib.import_module(m)
                if group == "panels" and self.backend is None:
                    self.backend = self.args.make()
            except BaseException as exc:  # reported by the stage that needs it
                self.errors[group] = exc
            self.done[group].set()
            if self.notify is not None and not self.cancelled:
                try:
                    self.notify()
                except RuntimeError:       # the window was deleted meanwhile
                    return


class BackendArgs:
    """What a :class:`.backend.Backend` is made from, for a window whose backend is made by
    the prefetch thread after the window's first paint (:func:`.app.build_window`): the
    backend's module imports numpy, which the first paint does not wait for."""

    def __init__(self, profile_path: str | None = None, demo: bool = False, seed: int = 1,
                 db: str | None = None):
        self.profile_path = None if profile_path is None else str(profile_path)
        self.demo = bool(demo)
        self.seed = int(seed)
        self.db = db

    def make(self) -> Backend:
        from .backend import Backend
        return Backend(profile_path=self.profile_path, demo=self.demo, seed=self.seed,
                       db=self.db)


def ui_text(text: str) -> str:
    """:func:`.i18n.ui_text`, imported at first use (after the first paint)."""
    from .i18n import ui_text as translated
    return translated(text)


#: initial widths of the operator tab: wizard, 3D view, plots
OPERATOR_SIZES = [440, 560, 400]
#: the left docks' width while their panels are placeholders (about the panels' own)
LEFT_DOCK_WIDTH = 440


class MainWindow(QMainWindow):
    scan_finished = Signal(str)            # status
    devices_changed = Signal()
    loaded = Signal(float)                 # everything in place (seconds after construction)
    scan_usable = Signal(float)            # engine + plugins in place: the scan can start
    _group_done = Signal()                 # from the prefetch thread: a stage may be ready
    combined = Signal(object)              # a combination: CombineResult, or CombineError
    stored_refreshed = Signal()            # the stand's stored sessions read again

    def __init__(self, backend: Backend | BackendArgs, settings: QSettings | None = None,
                 delay_s: float = 0.15, parent=None):
        """``backend``: a :class:`.backend.Backend`, and the panels are built here; or
        :class:`BackendArgs`, and only the window's frame is (tabs, docks, menus, the log):
        the prefetch thread makes the backend once the window is shown, and the panels are
        put in place as the first loading stage (:attr:`panels_ready`; :meth:`panels_now`
        builds them at once)."""
        super().__init__(parent)
        self.t_created = time.perf_counter()
        staged = isinstance(backend, BackendArgs)
        self.backend: Backend | None = None if staged else backend
        self._backend_args = backend if staged else None
        self._demo = backend.demo
        self.settings = settings or QSettings()
        self.delay_s = delay_s
        self.session = None
        self.pending_environment: dict | None = None   # entered before the next scan starts
        self.worker: ScanWorker | None = None
        self.last = None
        self.panels_ready = False          # the operator's panels and the docks' contents
        self.ready = False                 # everything loaded (plots, 3D view, explorer)
        self.scan_ready = False            # the engine and the plugins: the scan can start
        self._when_scan_ready: list = []
        self._history: list[tuple] = []    # add_history() arguments of the current scan
        self.plugin_failures: list = []
        self._when_ready: list = []
        self._bg: list = []
        self._reads: dict = {}        # _read_latest: reads asked for / answers shown, per kind
        self._reads_shown: dict = {}
        self._busy: set[str] = set()          # devices with a connect/disconnect under way
        self._resuming = False                # a stored session's plan being rebuilt
        self._logged_tb: dict[str, str] = {}  # device -> the plugin traceback logged
        self._dirty = False
        self._readings: dict[str, str] = {}
        self._last_loops: list = []
        self._step_times: list[float] = []
        self.results_history: list = []
        self.stored: list = []                # backend.StoredSession of this stand
        self.combination = None               # the last backend.CombineResult
        self._combining = False
        self.setWindowTitle(self.tr("StarAlign - simulated stand") if backend.demo
                            else self.tr("StarAlign - %1").replace(
                                "%1", str(backend.profile_path)))
        self._last_reading: dict[str, str] = {}   # device -> its last stored reading
        self._polling = False                     # a live-reading poll under way
        self.live_poll = QTimer(self)             # while a step waits for the operator
        self.live_poll.setInterval(LIVE_POLL_MS)
        self.live_poll.timeout.connect(self._poll_live)
        self.successor = None                     # the window of a stand set up anew
        # -- the frame: central tabs and docks, their panels placeholders until built
        self._placeholders: list[QLabel] = []
        self.tabs = QTabWidget()
        self._op = op = QSplitter(Qt.Horizontal)
        self.plots = None
        self._plots_placeholder = QLabel(self.tr("Loading the plots..."))
        self._plots_placeholder.setAlignment(Qt.AlignCenter)
        op.addWidget(self._loading_label())       # the wizard
        op.addWidget(QWidget())                   # the 3D view
        op.addWidget(self._plots_placeholder)
        op.setStretchFactor(1, 3)
        op.setSizes(OPERATOR_SIZES)
        self.tabs.addTab(op, self.tr("Operator"))
        self.explorer = None
        self._explorer_placeholder = QLabel(self.tr("Loading the frame explorer..."))
        self._explorer_placeholder.setAlignment(Qt.AlignCenter)
        self.tabs.addTab(self._explorer_placeholder, self.tr("Frame explorer"))
        self.setCentralWidget(self.tabs)
        self.log = LogPanel()
        left = LEFT_DOCK_WIDTH                     # the panels' width, before they are in
        self._devices_dock = self._dock(self._loading_label(left), self.tr("Devices"),
                                        Qt.LeftDockWidgetArea, "devices")
        self._session_dock = self._dock(self._loading_label(left), self.tr("Session"),
                                        Qt.LeftDockWidgetArea, "session")
        self._seq_dock = self._dock(self._loading_label(left), self.tr("Stage I sequence"),
                                    Qt.LeftDockWidgetArea, "sequence")
        self._results_dock = self._dock(self._loading_label(), self.tr("Results"),
                                        Qt.BottomDockWidgetArea, "results")
        self._log_dock = self._dock(self.log, self.tr("Log"), Qt.BottomDockWidgetArea, "log")
        self.log.setMinimumWidth(LOG_MIN_WIDTH)    # never a one-word-per-line column
        self._state_restored = False               # a saved dock state wins over the default
        self._docks_sized = False
        self.status_label = QLabel("")
        # a long fault message must not set the window's minimum width (that squeezed the
        # docks to their minimum); it is also in the wizard and the log
        self.status_label.setSizePolicy(QSizePolicy.Ignored, QSizePolicy.Preferred)
        self.statusBar().addWidget(self.status_label, 1)
        self._menus()
        self.menuBar().setEnabled(False)           # until the panels it drives are in place
        self.refresh = QTimer(self)
        self.refresh.setInterval(REFRESH_MS)
        self.refresh.timeout.connect(self._refresh)
        self._slices: list = []                 # the refresh's slices still to run (_later)
        self._slicer = QTimer(self)
        self._slicer.setObjectName("refresh-slices")
        self._slicer.setSingleShot(True)
        self._slicer.setInterval(0)
        self._slicer.timeout.connect(self._next_slice)
        self._restore()
        self._prefetch: _Prefetch | None = None
        self._stages = ["engine", "qt", "plots", "view3d", "explorer"]
        self._panel_parts_todo: list | None = None   # _load_panels: the parts still to do
        self._qt_todo = None                # _load_qt: the Qt types still to create
        self._plots_building = None         # _load_plots: the plots built part by part
        self._loader = QTimer(self)
        self._loader.setInterval(20)
        self._loader.timeout.connect(self._load_step)
        if staged:
            self._stages.insert(0, "panels")
        else:
            self.panels_now()

    def _loading_label(self, width: int = 0) -> QLabel:
        """A placeholder of a panel not yet built (kept in ``_placeholders``)."""
        lab = QLabel(self.tr("Loading the engine and the views..."))
        lab.setAlignment(Qt.AlignCenter)
        lab.setWordWrap(True)
        lab.setMinimumWidth(width)
        self._placeholders.append(lab)
        return lab

    # -- the panels (built in parts: one a turn of the event loop when staged)
    def panels_now(self) -> None:
        """Build the panels now, if they are not yet (a staged window: the backend is made
        here, on this thread, unless the prefetch thread made it)."""
        if self.panels_ready:
            return
        if self.backend is None:
            pf = self._prefetch
            if pf is not None:                 # it is making the backend: wait for it
                pf.done["panels"].wait()
                if "panels" in pf.errors:
                    raise pf.errors["panels"]
            self.backend = pf.backend if pf is not None else self._backend_args.make()
        if self._panel_parts_todo is None:
            self._panel_parts_todo = self._panel_parts()
        while self._panel_parts_todo:
            self._panel_parts_todo.pop(0)()
        if "panels" in self._stages:
            self._stages.remove("panels")

    def _panel_parts(self) -> list:
        """The panels' modules (numpy, the core and the backend are imported by then: the
        prefetch thread's first group), one a part, then the widgets in three parts."""
        def importer(name):
            return lambda: importlib.import_module(f"{__package__}.{name}")
        return ([importer(m) for m in PANEL_MODULES]
                + [self._build_operator_tab, self._build_dock_panels, self._panels_in_place])

    def _build_operator_tab(self) -> None:
        from .panels import WizardPanel
        from .view3d import StandView
        from .worker import GuiOperator
        # the operator at the stand: prompts of the scan worker, answered in the wizard
        self.operator = GuiOperator(self)
        self.operator.poll_lock = self.backend.poll_lock
        self.backend.set_operator(self.operator)
        self.wizard = WizardPanel()
        self.view3d = StandView(None)
        self.view3d.use_external_clock()       # repainted from _refresh, with the rest
        wizard_area = QScrollArea()            # a long prompt scrolls instead of being cut
        wizard_area.setWidget(self.wizard)
        wizard_area.setWidgetResizable(True)
        wizard_area.setFrameShape(QFrame.NoFrame)
        wizard_area.setMinimumWidth(self.wizard.minimumSizeHint().width()
                                    + wizard_area.verticalScrollBar().sizeHint().width())
        sizes = self._op.sizes()
        for i, w in enumerate((wizard_area, self.view3d)):
            self._op.widget(i).setParent(None)   # the placeholder goes (Python owns it now)
            self._op.insertWidget(i, w)          # insertWidget: the splitter owns it
        self._op.setSizes(sizes)

    def _build_dock_panels(self) -> None:
        from .backend import STAGE1_SEQUENCE, SequenceItem
        from .panels import DevicesPanel, SessionPanel
        from .results import ResultsPanel
        from .sequence import SequencePanel
        self.devices = DevicesPanel()
        self.session_panel = SessionPanel()
        self.results = ResultsPanel()
        self.sequence = SequencePanel()        # as the store will have it, until it is read
        self.sequence.set_items([SequenceItem(op, "not started") for op in STAGE1_SEQUENCE])
        self.sequence.show_next()
        seq_area = QScrollArea()               # a short dock scrolls, nothing overlaps
        seq_area.setWidget(self.sequence)
        seq_area.setWidgetResizable(True)
        seq_area.setFrameShape(QFrame.NoFrame)
        for dock, w in ((self._devices_dock, self.devices),
                        (self._session_dock, self.session_panel),
                        (self._seq_dock, seq_area), (self._results_dock, self.results)):
            dock.widget().setParent(None)      # the placeholder goes (Python owns it now)
            dock.setWidget(w)

    def _panels_in_place(self) -> None:
        w = self.wizard
        w.start_requested.connect(self.start_scan)
        w.pause_requested.connect(self.pause_scan)
        w.resume_requested.connect(self.resume_scan)
        w.abort_requested.connect(self.abort_scan)
        w.take_requested.connect(self.take_reading)
        w.next_requested.connect(self.next_step)
        w.operation_chosen.connect(self.backend.set_operation)
        w.operation_chosen.connect(self._operation_chosen)
        w.combine.combine_requested.connect(self.combine_sessions)
        w.combine.refresh_requested.connect(self.refresh_stored)
        self.sequence.next_requested.connect(self.sequence_next)
        self.sequence.start_requested.connect(self._sequence_start)
        self.sequence.refresh_requested.connect(self.refresh_stored)
        self.devices.connect_requested.connect(self.set_device)
        self.devices.set_fault_injection(self.backend.demo)
        self.operator.asked.connect(self._on_prompt)
        self.operator.answered.connect(self._on_prompt_done)
        self.wizard.prompt.answered.connect(self.operator.answer)
        self.session_panel.resume_requested.connect(self.resume_session)
        self.session_panel.refresh_requested.connect(self.refresh_resumable)
        self.results.export_requested.connect(self.export_dialog)
        self.results.report_requested.connect(self.report_dialog)
        s = self.settings
        self.wizard.points.setValue(int(s.value("scan/points", 14)))
        self.view3d.set_exaggeration(float(s.value("view/exaggeration", 300.0)))
        self.wizard.set_mode("loading")
        self.wizard.instruction.setText(self.tr("Loading the engine and the views..."))
        self.menuBar().setEnabled(True)
        self.refresh.start()
        self._placeholders.clear()
        self.panels_ready = True
        self._size_docks_once()

    # -- staged loading (GUI thread; the imports run in _Prefetch)
    def start_loading(self) -> None:
        """Start the background imports and the staged construction (called on first show;
        safe to call again)."""
        if self._prefetch is None:
            # a finished group wakes the loader at once (queued to this thread) instead of
            # at its next tick
            self._group_done.connect(self._load_step, Qt.ConnectionType.QueuedConnection)
            self._prefetch = _Prefetch(self.backend or self._backend_args,
                                       self._group_done.emit)
            self._prefetch.start()
            self._loader.start()

    def when_ready(self, fn) -> None:
        """Call ``fn()`` once everything is loaded (now, if it is)."""
        if self.ready:
            fn()
        else:
            self._when_ready.append(fn)

    def when_scan_ready(self, fn) -> None:
        """Call ``fn()`` once the engine and the plugins are loaded (now, if they are)."""
        if self.scan_ready:
            fn()
        else:
            self._when_scan_ready.append(fn)

    def _engine_in_place(self) -> None:
        self.scan_ready = True
        t = time.perf_counter() - self.t_created
        if self.wizard.mode == "loading":
            self.wizard.set_mode("idle")
            self._idle_instruction()
        if self.backend.demo:
            self.log.log(self.tr("StarAlign ready on the simulated stand: connect the devices "
                                 "(Devices panel) and press Start scan."))
        else:
            self.log.log(self.tr("StarAlign ready on stand %1: connect the devices (Devices "
                                 "panel) and press Start scan.")
                         .replace("%1", self.backend.stand_name))
        self.scan_usable.emit(t)
        fns, self._when_scan_ready = self._when_scan_ready, []
        for fn in fns:
            fn()

    def _load_step(self) -> None:
        """Put in place the next stage whose imports are done, one stage (or one part of a
        stage whose ``_load_*`` returns False until done) per timer tick, so that the window
        repaints and answers input in between."""
        pf = self._prefetch
        if not self._stages:
            return
        stage = self._stages[0]
        if stage != "qt" and not pf.done[stage].is_set():
            return
        err = pf.errors.get(stage)
        try:
            if getattr(self, f"_load_{stage}")(err) is False:
                self._loader.setInterval(0)    # a part done, more to come: at the next turn
                return
        except Exception as exc:  # a panel that cannot be built: say so, keep the rest
            import traceback
            self.log.log(f"{stage}: {type(exc).__name__}: {exc}\n{traceback.format_exc()}",
                         "error")
            if stage == "panels":             # nothing else can load without them
                self._panels_failed(exc)
                return
        self._loader.setInterval(20)
        self._stages.pop(0)
        if stage == "engine":
            self._engine_in_place()
        if not self._stages:
            self._loader.stop()
            self.ready = True
            t = time.perf_counter() - self.t_created
            self.loaded.emit(t)
            for fn in self._when_ready:
                fn()
            self._when_ready.clear()

    def _load_panels(self, err) -> bool:
        """One part of the panels a turn (:meth:`_panel_parts`); True once all are in."""
        if err is not None:
            raise err
        if self._panel_parts_todo is None:
            self.backend = self._prefetch.backend
            self._panel_parts_todo = self._panel_parts()
        self._panel_parts_todo.pop(0)()
        return not self._panel_parts_todo

    def _panels_failed(self, exc: Exception) -> None:
        self._stages.clear()
        self._loader.stop()
        why = self.tr("The panels could not be built: %1").replace(
            "%1", f"{type(exc).__name__}: {exc}")
        for lab in self._placeholders:
            lab.setText(why)
        self.status_label.setText(why)

    def _load_engine(self, err) -> None:
        if err is not None:
            raise err
        self.devices.set_devices(self.backend.devices())
        layout = self.backend.layout()
        self.view3d.set_layout(layout)
        self.results.theodolites = set(layout["theodolites"])
        name = self.backend.stand_name
        where = "" if self.backend.demo else f" ({self.backend.profile_path})"
        self.session_panel.set(stand=name + where)
        if not self.backend.demo:
            self.setWindowTitle(self.tr("StarAlign - %1").replace("%1", name))
        self._log_plugins()
        if self.simulation_menu is not None:  # not before the first paint: it reads the stand
            self._fill_simulation_menu()
        self.wizard.set_operations(self.backend.operations(), self.backend.operation)
        self.refresh_resumable()
        self.refresh_stored()

    def _load_qt(self, _err=None) -> bool:
        """Create a few milliseconds' worth of the Qt types pyqtgraph's import would create
        (:class:`_Prefetch`); False while some remain (the loader calls again at its next
        turn), True when all are there and the prefetch thread may import pyqtgraph."""
        if self._qt_todo is None:
            self._qt_todo = _lazy_qt_types()
        end = time.perf_counter() + QT_SLICE_S
        for mod, name in self._qt_todo:
            if name is not None:
                getattr(mod, name)
            if time.perf_counter() > end:
                return False
        self._prefetch.qt_ready.set()
        return True

    def _load_plots(self, err) -> None:
        if err is not None:
            self._plots_placeholder.setText(self.tr("Plots unavailable: %1")
                                            .replace("%1", str(err)))
            raise err
        from .plots import ScanPlots
        if self._plots_building is None:
            self._plots_building = ScanPlots(staged=True)
        if self._plots_building.build_next():
            return False                      # one plot per turn of the event loop
        self.plots = self._plots_building
        self._op.replaceWidget(2, self.plots)
        self._plots_placeholder.deleteLater()
        self._op.setSizes(OPERATOR_SIZES)
        if self.session is not None:          # a scan started before the plots loaded
            self.plots.reset(self.session.planned_fov())
            for h in self._history:
                self.plots.add_history(*h)
            self._dirty = True

    def _load_view3d(self, err) -> None:
        self.view3d.ensure_ready()     # shows why when VTK cannot load

    def _load_explorer(self, err) -> None:
        if err is not None:
            self._explorer_placeholder.setText(self.tr("Frame explorer unavailable: %1")
                                               .replace("%1", str(err)))
            raise err
        from .explorer import ExplorerPanel
        self.explorer = ExplorerPanel(self.backend)
        i = self.tabs.indexOf(self._explorer_placeholder)
        cur = self.tabs.currentIndex()
        self.tabs.removeTab(i)
        self.tabs.insertTab(i, self.explorer, self.tr("Frame explorer"))
        self.tabs.setCurrentIndex(cur)
        self._explorer_placeholder.deleteLater()
        self.tabs.currentChanged.connect(lambda _i: self._campaign_room())
        self.explorer.tabs.currentChanged.connect(lambda _i: self._campaign_room())
        if self.last is not None:
            self.explorer.set_transitions(self.last.transitions)

    def _log_plugins(self) -> None:
        """Plugin discovery (``PluginRegistry.discover``): failures go to the log with their
        traceback; the shell goes on without them."""
        try:
            recs = self.backend.plugins()
            fails = self.backend.plugin_failures()
        except Exception as exc:  # the registry itself broke: say so, keep going
            import traceback
            self.log.log(f"plugin discovery failed: {exc}\n{traceback.format_exc()}", "error")
            return
        self.log.log(self.tr("plugins: %1").replace("%1", ", ".join(
            f"{r['id']} ({ui_text(r['status'])})" for r in recs)))
        for f in fails:
            self.log.log(ui_text(f.one_line()) + ("\n" + f.traceback if f.traceback else ""),
                         "error")
        self.plugin_failures = fails

    # -- construction helpers
    def _dock(self, w, title, area, name) -> QDockWidget:
        d = QDockWidget(title, self)
        d.setObjectName(f"dock-{name}")
        d.setWidget(w)
        self.addDockWidget(area, d)
        return d

    def _menus(self) -> None:
        self._file_menu()
        m = self.menuBar().addMenu(self.tr("&Session"))
        for text, key, slot in ((self.tr("Start scan"), "Ctrl+R",
                                 lambda: self.start_scan(self.wizard.points.value())),
                                (self.tr("Pause"), "Ctrl+P", self.pause_scan),
                                (self.tr("Resume"), "Ctrl+Shift+P", self.resume_scan),
                                (self.tr("Abort"), "Ctrl+.", self.abort_scan),
                                (self.tr("Export observation file..."), "Ctrl+E",
                                 self.export_dialog)):
            a = QAction(text, self)
            a.setShortcut(QKeySequence(key))
            a.triggered.connect(slot)
            m.addAction(a)
        m.addSeparator()
        self.setup_action = QAction(self.tr("Stand set-up..."), self)
        self.setup_action.triggered.connect(lambda: self.stand_setup())
        m.addAction(self.setup_action)
        self.environment_action = QAction(self.tr("Environmental conditions..."), self)
        self.environment_action.triggered.connect(lambda: self.environment_dialog())
        m.addAction(self.environment_action)
        m.addSeparator()
        q = QAction(self.tr("Quit"), self)
        q.setShortcut(QKeySequence.Quit)
        q.triggered.connect(self.close)
        m.addAction(q)
        self.simulation_menu = None
        if self._demo:      # fault injection: the virtual stand only, not an operator action
            self.simulation_menu = self.menuBar().addMenu(self.tr("Si&mulation"))
            self.simulation_menu.setToolTipsVisible(True)
            self.simulation_menu.aboutToShow.connect(self._fill_simulation_menu)
        h = self.menuBar().addMenu(self.tr("&Help"))
        self.help_menu = h
        a = QAction(self.tr("The method"), self)
        a.triggered.connect(self._method)
        h.addAction(a)
        a = QAction(self.tr("User guide"), self)
        a.triggered.connect(self._user_guide)
        h.addAction(a)
        a = QAction(self.tr("About this stand"), self)
        a.triggered.connect(self._about)
        h.addAction(a)
        a = QAction(self.tr("About StarAlign"), self)
        a.triggered.connect(self._about_staralign)
        h.addAction(a)

    # -- the campaign (the explorer's Campaign tab: files, stored sessions, drops)
    def _file_menu(self) -> None:
        f = self.menuBar().addMenu(self.tr("&File"))
        self.open_files_action = QAction(self.tr("Open observation files..."), self)
        self.open_files_action.setShortcut(QKeySequence.Open)
        self.open_files_action.triggered.connect(lambda: self.open_observation_files())
        f.addAction(self.open_files_action)
        self.open_sessions_action = QAction(self.tr("Open stored sessions..."), self)
        self.open_sessions_action.triggered.connect(lambda: self.open_stored_sessions())
        f.addAction(self.open_sessions_action)
        self.open_requirements_action = QAction(self.tr("Check a requirement set..."), self)
        self.open_requirements_action.triggered.connect(lambda: self.open_requirements())
        f.addAction(self.open_requirements_action)
        self.setAcceptDrops(True)

    def _campaign_room(self, on: bool | None = None) -> None:
        """While the explorer's Campaign tab is on screen the operator's docks make room
        for it (hidden), and come back as they were when it is left."""
        if on is None:
            on = (self.explorer is not None and self.tabs.currentWidget() is self.explorer
                  and self.explorer.tabs.currentWidget() is self.explorer.campaign)
        hidden = getattr(self, "_room_hidden", [])
        if on and not hidden:
            self._room_hidden = [d for d in self.findChildren(QDockWidget)
                                 if d.isVisible() and not d.isFloating()]
            for d in self._room_hidden:
                d.hide()
        elif not on and hidden:
            for d in hidden:
                d.show()
            self._room_hidden = []

    def _campaign(self, fn) -> None:
        """``fn(campaign panel)`` once the explorer is in place, with its Campaign tab shown."""
        def go():
            if self.explorer is None:
                return
            self.tabs.setCurrentWidget(self.explorer)
            fn(self.explorer.show_campaign())
        self.when_ready(go)

    def open_observation_files(self, paths: list | None = None) -> None:
        """File > Open observation files: ``paths`` (a file dialog when ``None``) into the
        campaign."""
        if paths is None:
            paths, _ = QFileDialog.getOpenFileNames(
                self, self.tr("Open observation files"), "",
                self.tr("Observation files, flight CSVs, manifests (*.json *.csv);;"
                        "All files (*)"))
            if not paths:
                return
        self._campaign(lambda c: c.open_files(list(paths)))

    def open_stored_sessions(self, db: str | None = None, ids: list | None = None) -> None:
        """File > Open stored sessions: the session browser (on ``db``), or sessions ``ids``
        of ``db`` straight into the campaign."""
        if ids:
            self._campaign(lambda c: c.add_sessions(db or self.backend.db_path(), list(ids)))
        else:
            self._campaign(lambda c: c.browse_sessions(db))

    def open_requirements(self, path: str | None = None) -> None:
        self._campaign(lambda c: c.load_requirements(path))

    def dragEnterEvent(self, ev):  # noqa: N802
        if any(u.isLocalFile() for u in ev.mimeData().urls()):
            ev.acceptProposedAction()

    def dropEvent(self, ev):  # noqa: N802
        paths = [u.toLocalFile() for u in ev.mimeData().urls() if u.isLocalFile()]
        if paths:
            ev.acceptProposedAction()
            self.open_observation_files(paths)

    def stand_setup(self):
        """The stand set-up dialog on this stand's profile (the demo: a new profile from the
        template); once saved, the saved profile is the last one and opens in a new window
        (this one closes unless a scan is running)."""
        from .stand_dialog import StandDialog
        dlg = StandDialog(self.settings, self.backend.registry(), parent=self,
                          path=self.backend.profile_path)
        dlg.saved.connect(self.reopen_stand)
        dlg.show()
        self.setup_dialog = dlg
        return dlg

    def reopen_stand(self, path: str) -> None:
        if self.worker is not None and self.worker.running:
            self.log.log(self.tr("stand profile saved: %1; it opens after this scan (or "
                                 "next start)").replace("%1", path))
            return
        from .backend import Backend
        w = MainWindow(Backend(profile_path=path, db=self.backend._db,
                               registry=self.backend._registry), self.settings, self.delay_s)
        self.successor = w
        w.show()
        self.close()

    def _fill_simulation_menu(self) -> None:
        """One "Fail the next reading of ..." per device of the virtual stand."""
        m = self.simulation_menu
        m.clear()
        try:
            devices = self.backend.devices()
        except Exception:     # the stand not loaded yet: the menu fills when next opened
            devices = []
        for d in devices:
            a = QAction(self.tr("Fail the next reading of %1").replace("%1", d.id), self)
            a.setToolTip(self.tr("Simulated stand only: %1 stops answering at its next "
                                 "reading, as if its cable were pulled").replace("%1", d.id))
            a.triggered.connect(lambda _=False, i=d.id: self.inject_fault(i))
            m.addAction(a)

    @staticmethod
    def user_guide_path():
        """The user guide: docs/README.md of the source tree (or the docs folder)."""
        import pathlib
        root = pathlib.Path(__file__).resolve().parents[2] / "docs"
        readme = root / "README.md"
        return readme if readme.exists() else root

    def _user_guide(self) -> None:
        path = self.user_guide_path()
        if not path.exists() or not QDesktopServices.openUrl(QUrl.fromLocalFile(str(path))):
            QMessageBox.information(self, self.tr("User guide"),
                                    self.tr("The user guide is in %1").replace("%1", str(path)))

    def method_text(self) -> str:
        """Help > The method: the stages and operations in brief, with the conventions."""
        parts = [
            self.tr("<b>Frames.</b> Every instrument has an internal measuring frame (for a "
                    "star tracker, that of its optics and detector), a mounting frame (its "
                    "seat) and the frame of its mirror cube. M[j &lt;- i] takes a vector from "
                    "frame i to frame j: v_j = M v_i. Angles are read in degrees, minutes and "
                    "seconds, their sigmas in seconds of arc; steps and points are counted "
                    "from 1."),
            self.tr("<b>Theodolites.</b> A theodolite autocollimates on a face of a mirror "
                    "cube (its line of sight along the face normal) or sights another "
                    "theodolite; each reading is taken on both circles, I and II, so that "
                    "collimation and index errors cancel. One theodolite is the reference of "
                    "the stand; the projection theodolite projects an artificial star."),
            self.tr("<b>Stage I, at the instrument's maker.</b> Op 1: the seats of the "
                    "bracket to the bracket cube. Op 2a: the instrument cube to the internal "
                    "frame by the crosshair scan, the projection theodolite putting the star "
                    "at 14 to 26 points of a cross over the field of view. Op 2b: the bracket "
                    "cube, the instrument cube and the internal frame together. Ops 3 and 4: "
                    "the mounting frame to the internal frame by two paths, and their "
                    "agreement."),
            self.tr("<b>Stage II, on the spacecraft.</b> Joint measurements link every "
                    "instrument's cube to the spacecraft cube and so to the body frame."),
            self.tr("<b>Stage III, in flight.</b> Simultaneous attitudes of two star trackers "
                    "refine the transition between their internal frames."),
            self.tr("<b>Adjustment.</b> The readings of a session are adjusted together by "
                    "least squares: every transition comes with its covariance and a "
                    "chi-square test, every reading with its redundancy and the smallest "
                    "error that would be detected; a session is fine only when every reading "
                    "is controlled. The error budget says how good each link is."),
        ]
        return "".join(f"<p>{p}</p>" for p in parts)

    def _method(self) -> None:
        box = self.method_box = QMessageBox(QMessageBox.Information, self.tr("The method"), "",
                                            parent=self)
        box.setTextFormat(Qt.RichText)
        box.setText(self.method_text())
        box.open()

    def about_text(self) -> str:
        from importlib import metadata
        try:
            ver = metadata.version("staralign")
        except metadata.PackageNotFoundError:
            ver = "?"
        return (self.tr("StarAlign %1\nAlignment of a star tracker's internal frame to its "
                        "reference cube by theodolite autocollimation and star sightings.")
                .replace("%1", ver))

    def _about_staralign(self) -> None:
        QMessageBox.about(self, self.tr("About StarAlign"), self.about_text())

    def _about(self) -> None:
        if not self.scan_ready:
            return
        lines = [ui_text(self.backend.stand_name)]
        if self.backend.profile_path:
            lines.append(self.backend.profile_path)
        lines += [ui_text(d.display) for d in self.backend.devices()]
        QMessageBox.information(self, self.tr("About this stand"), "\n".join(lines))

    def showEvent(self, ev):  # noqa: N802
        super().showEvent(ev)
        # the engine, pyqtgraph and VTK load after the window is on screen (the prefetch
        # thread's imports overlap the first paint: starting them after it cost "Start scan
        # usable" 1.6 s at load ~6 for 0.75 s earlier paint, tests/bench/bench_gui_startup.py)
        QTimer.singleShot(0, self.start_loading)
        self._size_docks_once()

    def _size_docks_once(self) -> None:
        """The default dock sizes, once the window is shown with its panels (unless a saved
        dock state was restored)."""
        if self._docks_sized or not self.panels_ready or not self.isVisible():
            return
        self._docks_sized = True
        if not self._state_restored:
            QTimer.singleShot(0, self.default_dock_sizes)

    def default_dock_sizes(self) -> None:
        """Results: tall enough for RESULTS_ROWS rows (the rest stays with the wizard and the
        views); Log: LOG_SHARE of the bottom width. Applied once on a fresh settings file."""
        rd, ld = self._results_dock, self._log_dock
        extra = rd.height() - self.results.table.height()      # title bar, buttons, labels
        want = self.results.rows_height(RESULTS_ROWS) + max(extra, 0)
        want = min(want, int(0.45 * self.height()))
        self.resizeDocks([rd], [want], Qt.Vertical)
        total = rd.width() + ld.width()
        log_w = max(LOG_MIN_WIDTH, int(LOG_SHARE * total))
        self.resizeDocks([rd, ld], [total - log_w, log_w], Qt.Horizontal)
        # left: the whole sequence and its Next in view, the session's fields, the devices
        # get the rest (their table has room to spare for a few devices)
        sd, dd, ssd = self._seq_dock, self._devices_dock, self._session_dock
        total = sd.height() + dd.height() + ssd.height()
        seq = min(self.sequence.sizeHint().height() + sd.height() - sd.widget().height() + 8,
                  int(0.4 * total))
        ses = min(ssd.sizeHint().height() + 24, int(0.35 * total))
        self.resizeDocks([dd, ssd, sd], [max(total - seq - ses, 150), ses, seq], Qt.Vertical)

    # -- settings
    def _restore(self) -> None:
        s = self.settings
        g = s.value("window/geometry")
        if isinstance(g, QByteArray) and not g.isEmpty():
            self.restoreGeometry(g)
        else:
            self.resize(1600, 1000)
        st = s.value("window/state")
        if isinstance(st, QByteArray) and not st.isEmpty():
            self._state_restored = bool(self.restoreState(st))

    def save_settings(self) -> None:
        self._campaign_room(False)       # the docks as the operator left them
        s = self.settings
        s.setValue("window/geometry", self.saveGeometry())
        s.setValue("window/state", self.saveState())
        if self.panels_ready:
            s.setValue("scan/points", self.wizard.points.value())
            s.setValue("view/exaggeration", self.view3d.exaggeration)
        s.sync()

    def closeEvent(self, ev):  # noqa: N802
        self.save_settings()
        if self.worker is not None:
            self.worker.shutdown()
        self.refresh.stop()
        self._slicer.stop()
        self._loader.stop()
        if self._prefetch is not None:
            self._prefetch.cancel()
        if self.panels_ready:
            self.view3d.close_view()
        if self.explorer is not None:
            self.explorer.close_view()
        if self._prefetch is not None and self._prefetch.done["engine"].is_set():
            try:
                self.backend.close()      # devices closed, simulated instruments stopped
            except Exception as exc:
                self.log.log(f"closing the devices: {exc}", "error")
        super().closeEvent(ev)

    # -- devices (I/O off the GUI thread)
    def set_device(self, dev_id: str, on: bool) -> None:
        """Connect or disconnect one device through its driver on a worker thread; the
        Devices panel shows "connecting..." meanwhile, then the state the backend reports,
        or the error (state, warning column and log)."""
        if not self.scan_ready or dev_id in self._busy:
            return
        self._busy.add(dev_id)
        self.devices.show_state(dev_id, "connecting" if on else "disconnecting")
        fn = (lambda: self.backend.connect(dev_id)) if on else \
            (lambda: self.backend.disconnect(dev_id))

        def done(_=None):
            self._busy.discard(dev_id)
            st, warn = self.backend.device_state(dev_id)
            self.devices.show_state(dev_id, st, warn)
            self._poll_devices()
            self.log.log((self.tr("%1 connected") if on else self.tr("%1 disconnected"))
                         .replace("%1", dev_id))
            self.devices_changed.emit()

        def err(exc):
            self._busy.discard(dev_id)
            msg = self.backend.device_state(dev_id)[1] or f"{type(exc).__name__}: {exc}"
            self.devices.show_state(dev_id, "disconnected", msg,
                                    self.backend.device_traceback(dev_id))
            self.log.log(self.tr("%1: connection failed: %2").replace("%1", dev_id)
                         .replace("%2", msg), "error")
            for d in self.devices.ids:        # a plugin's failure: its traceback, once
                tb = self.backend.device_traceback(d)
                if tb and self._logged_tb.get(d) != tb:
                    self._logged_tb[d] = tb
                    self.log.log(f"{d}: {tb}", "error")
            self._poll_devices()
            self.devices_changed.emit()
        self._bg = self._bg[-31:] + [run_in_background(fn, done, err)]

    def connect_all(self) -> None:
        if not self.scan_ready:
            self.when_scan_ready(self.connect_all)
            return
        for d in self.devices.ids:
            self.set_device(d, True)

    def inject_fault(self, dev_id: str) -> None:
        if not self.backend.can_inject_faults:
            return
        self.backend.inject_fault(dev_id, self.tr("simulated fault: no reply from %1 (cable "
                                                  "pulled)").replace("%1", dev_id))
        self.log.log(self.tr("fault armed on %1: its next reading fails").replace("%1", dev_id),
                     "warning")

    # -- scan control (all non-blocking)
    def _new_worker(self, n_points: int, resume: int | None = None, session=None) -> None:
        if self.worker is not None:
            self.worker.shutdown()
        if session is None:
            session = self.backend.new_session(n_points, delay_s=self.delay_s, resume=resume)
        self.session = session
        session.environment, self.pending_environment = self.pending_environment, None
        from .worker import ScanWorker
        self.worker = ScanWorker(self.session, self)
        self.operator.control = self.worker.control
        self.worker.result.connect(self._on_result)
        self.worker.fault.connect(self._on_fault)
        self.worker.paused.connect(self._on_step_paused)
        self.worker.resumed.connect(self._on_resumed)
        self.worker.finished.connect(self._on_finished)
        self.worker.opened.connect(self._on_opened)
        if self.plots is not None:
            self.plots.reset(self.session.planned_fov())
        self.results_history = []
        self._history = []
        self.results.final = False
        self.results.set_verdict(None)
        self._step_times = []
        self.last = None
        self.view3d.set_state({}, [])
        self.view3d.set_step(self.session.steps[0])
        self.session_panel.set(operation=self.wizard.title(),
                               status=self.tr("starting"), observations=0,
                               started=self.session.started,
                               session=resume if resume is not None else "-")
        self.wizard.describe(self.session.steps[0], len(self.session.steps))
        self._progress()

    def start_scan(self, n_points: int | None = None) -> None:
        if not self.scan_ready:
            self.when_scan_ready(lambda: self.start_scan(n_points))
            return
        if self.worker is not None and self.worker.running:
            return
        n = int(n_points or self.wizard.points.value())
        try:
            self._new_worker(n)
        except Exception as exc:     # the planner refusing the scan: say why, no traceback
            self.log.log(self.tr("cannot start the scan: %1").replace("%1", str(exc)), "error")
            self.wizard.message.setText(str(exc))
            return
        off = [d for d in self.devices.ids if not self.backend.is_connected(d)]
        if off:
            self.log.log(self.tr("not connected yet: %1; the scan connects them first")
                         .replace("%1", ", ".join(off)))
        self.log.log(self.tr("scan started: %1 points").replace("%1", str(n)))
        if not self.session.environment:
            self.log.log(self.tr("no environmental conditions entered: Session > Environmental "
                                 "conditions... stores them with this session"), "warning")
        self.wizard.set_mode("running")
        self.worker.start(step_mode=False)

    def resume_session(self, session_id: int) -> None:
        """Continue a stored session from its first step not taken (the session panel). Its
        plan is rebuilt from the store on a background thread, then the scan starts."""
        if (not self.scan_ready or self._resuming
                or (self.worker is not None and self.worker.running)):
            return
        sid = int(session_id)
        self._resuming = True

        def start(session) -> None:
            self._resuming = False
            if self.worker is not None and self.worker.running:
                return
            self._new_worker(0, resume=sid, session=session)
            self.log.log(self.tr("resuming session %1").replace("%1", str(sid)))
            self.wizard.set_mode("running")
            self.worker.start(step_mode=False)

        def failed(exc) -> None:      # not a session of this stand, a damaged store...
            self._resuming = False
            self.log.log(self.tr("cannot resume session %1: %2").replace("%1", str(sid))
                         .replace("%2", str(exc)), "error")
            self.wizard.message.setText(str(exc))

        self._bg = self._bg[-31:] + [run_in_background(
            lambda: self.backend.new_session(0, delay_s=self.delay_s, resume=sid), start,
            failed)]

    def refresh_resumable(self) -> None:
        """Look up the stand's interrupted sessions in the store (background thread)."""
        def failed(exc):
            self.log.log(self.tr("cannot list the stored sessions: %1").replace("%1", str(exc)),
                         "error")
        self._read_latest("resumable", self.backend.resumable_sessions,
                          self.session_panel.set_resumable, failed)

    def _read_latest(self, kind: str, fn, on_done, on_error) -> None:
        """``fn()`` on a background thread (:func:`run_in_background`) for a read of which only
        the newest answer counts: two reads of the store on two threads can finish in either
        order, and an answer arriving after a newer one (a list of sessions from before the
        scan ended) is dropped instead of replacing it."""
        import shiboken6
        seq = self._reads[kind] = self._reads.get(kind, 0) + 1

        def done(value) -> None:      # (not for a window closed meanwhile)
            if shiboken6.isValid(self) and seq > self._reads_shown.get(kind, 0):
                self._reads_shown[kind] = seq
                on_done(value)
        self._bg = self._bg[-31:] + [run_in_background(fn, done, on_error)]

    # -- stored sessions: combining them, and the Stage I sequence
    def _busy_now(self) -> bool:
        return self._combining or (self.worker is not None and self.worker.running)

    def refresh_stored(self) -> None:
        """Read this stand's stored sessions (background thread); the sequence shows the state
        of each of its operations, the combine list the complete sessions with the ones the
        chosen combination takes checked."""
        def done(sessions):
            import shiboken6
            if not shiboken6.isValid(self.sequence):   # the window closed meanwhile
                return
            self.stored = list(sessions)
            self.sequence.set_items(self.backend.sequence_status(self.stored))
            self.sequence.set_busy(self._busy_now())
            if not self._busy_now():
                self.sequence.show_next()
            op = self.wizard.combine.op_id
            if op and not self.wizard.combine.isHidden():
                self.wizard.combine.set_sessions(self.stored,
                                                 self.backend.default_sources(op, self.stored))
            self.stored_refreshed.emit()

        def failed(exc):
            self.log.log(self.tr("cannot list the stored sessions: %1").replace("%1", str(exc)),
                         "error")
        self._read_latest("stored", self.backend.stored_sessions, done, failed)

    def _operation_chosen(self, op_id: str) -> None:
        """A combining operation chosen: the combine view says what it takes and lists the
        stored sessions."""
        op = next((o for o in self.backend.operations() if o.id == op_id), None)
        if op is None or op.takes_readings or op.failed:
            return
        inputs = self.backend.combination_inputs(op_id)
        need = (self.tr("%1 combines complete sessions of: %2.").replace("%1", op_id)
                .replace("%2", ", ".join(inputs)) if inputs else
                self.tr("StarAlign does not know which stored sessions %1 combines.")
                .replace("%1", op_id))
        self.wizard.combine.set_operation(op_id, need)
        if self.scan_ready:
            self.refresh_stored()

    def combine_sessions(self, op_id: str, ids) -> None:
        """Run combining operation ``op_id`` on the stored sessions ``ids`` on a worker thread,
        as ``staralign scan --op OP --from IDS``; the transitions and the consistency test go
        to the Results panel, the CLI's error lines to the combine view and the log."""
        if not self.scan_ready or self._busy_now():
            return
        from .backend import CombineError
        ids = [int(i) for i in ids]
        self._combining = True
        cp = self.wizard.combine
        cp.set_checked(ids)
        cp.set_busy(True)
        self.sequence.set_busy(True)
        self.log.log(self.tr("combining sessions %1 with %2").replace(
            "%1", ", ".join(map(str, ids))).replace("%2", op_id))

        def done(res):
            self._combining = False
            cp.set_busy(False)
            self.sequence.set_busy(self._busy_now())
            self.combination = res
            self.results.set_combination(res)
            if self.explorer is not None:
                self.explorer.set_transitions(res.transitions)
            text = (self.tr("Session %1 stored: %2 from sessions %3.")
                    .replace("%1", str(res.session_id)).replace("%2", op_id)
                    .replace("%3", ", ".join(str(i) for i, _ in res.sources)))
            from .results import consistency_lines
            tests = consistency_lines(res.summary)
            cp.show_done("\n".join([text, *tests]))
            self.session_panel.set(session=res.session_id, operation=op_id,
                                   status=self.tr("complete"), observations=0,
                                   started="-")
            self.log.log(text)
            for line in tests:
                self.log.log(line)
            self.refresh_stored()
            self.combined.emit(res)

        def failed(exc):
            self._combining = False
            cp.set_busy(False)
            self.sequence.set_busy(self._busy_now())
            lines = (exc.lines if isinstance(exc, CombineError)
                     else [f"{type(exc).__name__}: {exc}"])
            cp.show_error(lines)
            for line in lines:
                self.log.log(line, "error")
            self.refresh_stored()
            self.combined.emit(exc)

        self._bg = self._bg[-31:] + [run_in_background(
            lambda: self.backend.combine(op_id, ids), done, failed)]

    def _pick(self, op_id: str) -> None:
        """Choose ``op_id`` in the operation picker (as the operator would)."""
        combo = self.wizard.operation
        i = combo.findData(op_id)
        if i >= 0 and i != combo.currentIndex():
            combo.setCurrentIndex(i)
        self.backend.set_operation(op_id)

    def sequence_next(self) -> None:
        """The next step of the Stage I sequence: resume its interrupted session; or the set-up
        of the next operation not complete and then its session (the virtual stand changes
        its set-up itself); or, at the end, ops 3/4 from the stored sessions."""
        if not self.scan_ready or self._busy_now() or self._resuming:
            return
        from .sequence import setup_instruction
        it = self.sequence.next_item()
        if it is None:
            return
        if it.state == "interrupted":
            self._pick(it.op_id)
            self.sequence.say(self.tr("Resuming session %1 (%2).")
                              .replace("%1", str(it.session)).replace("%2", it.op_id))
            self.resume_session(it.session)
            return
        self._pick(it.op_id)
        if not self.backend.takes_readings(it.op_id):
            ids = self.backend.default_sources(it.op_id, self.stored)
            self.sequence.say(setup_instruction(it.op_id))
            self.combine_sessions(it.op_id, ids)
            return
        self.sequence.ask_setup(it.op_id, done_by_stand=self.backend.demo)
        self.log.log(self.tr("Stage I sequence: %1").replace("%1", setup_instruction(it.op_id)))
        if self.backend.demo:
            self._sequence_start(it.op_id)

    def _sequence_start(self, op_id: str) -> None:
        """The set-up for ``op_id`` is done: start its session."""
        self._pick(op_id)
        self.start_scan(self.wizard.points.value())
        self.sequence.set_busy(self._busy_now())

    def _on_prompt(self, prompt) -> None:
        """The scan needs the operator (worker waiting): show what to do in the wizard; a
        motorised theodolite's circles are read back live meanwhile."""
        self.wizard.prompt.ask(prompt)
        self.wizard.set_live(self._last_reading.get(prompt.device, "-"))
        if self.backend.device_polls(prompt.device):
            self.live_poll.start()
        self.log.log(self.tr("operator: %1").replace("%1", ui_text(prompt.instruction)), "warning")

    def _poll_live(self) -> None:
        """One background reading of the theodolite the operator is turning (at most one
        under way; LIVE_POLL_MS apart)."""
        p = self.operator.pending
        if p is None:
            self.live_poll.stop()
            return
        if self._polling:
            return
        self._polling = True
        dev = p.device

        def done(r):
            self._polling = False
            if r is not None and self.operator.pending is not None:
                from .panels import setting_text
                self.wizard.set_live(setting_text(r[:2], None, r[2]))

        def failed(exc):
            self._polling = False
            self.wizard.set_live(self.tr("no reading: %1").replace("%1", str(exc)))

        self._bg = self._bg[-31:] + [run_in_background(
            lambda: self.backend.poll_reading(dev, lambda: self.operator.pending is not None),
            done, failed)]

    def _on_prompt_done(self) -> None:
        self.live_poll.stop()
        if self.operator.pending is None and self.wizard.prompt.prompt is not None:
            self.wizard.prompt.prompt = None     # answered elsewhere (scan aborted)
            self.wizard.prompt.hide()

    def take_reading(self) -> None:
        """Manual mode: take the current step only, then wait for Next."""
        if not self.scan_ready:
            return
        if self.worker is None or not self.worker.running:
            self._new_worker(self.wizard.points.value())
            self.wizard.set_mode("taking")
            self.worker.start(step_mode=True)
            return
        if self.wizard.mode in ("stepping", "paused"):
            self.worker.set_step_mode(True)
            self.wizard.set_mode("taking")
            self.worker.resume()

    def next_step(self) -> None:
        if self.session is None:
            return
        i = self.session.first_pending()
        if i < len(self.session.steps):
            self.wizard.describe(self.session.steps[i], len(self.session.steps))
            self.view3d.set_step(self.session.steps[i])
            self.wizard.set_mode("stepping")

    def pause_scan(self) -> None:
        if self.worker is not None and self.worker.running and self.wizard.mode == "running":
            self.worker.pause()
            self.wizard.set_mode("paused")
            self.wizard.message.setText(self.tr("Paused. Press Resume to continue."))
            self.log.log(self.tr("scan paused"))

    def resume_scan(self) -> None:
        """Resume after a pause or a device fault (the worker reconnects the failed device
        first; if it still fails, the scan pauses again with the new message)."""
        if self.worker is not None and self.worker.running and self.worker.is_paused:
            self.worker.set_step_mode(False)
            if self.wizard.mode == "fault":
                self.wizard.message.setText(self.tr("Reconnecting and resuming..."))
                self.wizard.message.setStyleSheet("")
            else:
                self.wizard.message.setText("")
            self.wizard.set_mode("running")
            self.worker.resume()

    def abort_scan(self) -> None:
        if self.worker is not None and self.worker.running:
            self.worker.abort()
            self.log.log(self.tr("abort requested"), "warning")

    # -- worker signals
    def _on_opened(self, db: str, sid: int) -> None:
        self.session_panel.set(store=db, session=sid, status=self.tr("running"))

    def _on_result(self, res) -> None:
        """Cheap: record and mark dirty. Labels, log, plots and tables are updated by the
        10 Hz refresh timer, the 3D view by its own timer."""
        self.last = res
        self._step_times.append(res.duration_s)
        st, o = res.step, res.observation
        from .panels import setting_text
        self._last_reading[st.device] = setting_text((o["hz_deg"], o["v_deg"]), None,
                                                     o.get("circle", "I"))
        self._readings[st.device] = self._last_reading[st.device]     # DMS, as read
        if "vector" in o:
            v = o["vector"]
            self._readings[o.get("instrument", "st1")] = \
                f"({v[0]:+.5f}, {v[1]:+.5f}, {v[2]:+.5f})"
        self.log.defer(self.tr("step %1 stored (%2): %3")
                       .replace("%1", str(st.index + 1)).replace("%2", ui_text(st.kind))
                       .replace("%3", ui_text(res.reading_text)))
        main = next((t for t in res.transitions if t.main), None)
        if main is not None and st.kind == "star":
            d, r = main.transition.direction_roll_arcsec()
            self._history.append((len(res.stars), d, r, res.chi2, res.dof))
            if self.plots is not None:
                self.plots.add_history(*self._history[-1])
        self.view3d.set_state(res.attitudes, res.stars)
        self._dirty = True

    def _on_resumed(self) -> None:
        self.status_label.setText("")
        self.wizard.message.setStyleSheet("")
        if self.wizard.mode == "fault":
            self.wizard.set_mode("running")
            self.wizard.message.setText("")
        self.log.log(self.tr("scan resumed"))

    def _on_step_paused(self, next_index: int) -> None:
        if self.wizard.mode == "taking":
            self.wizard.set_mode("review")
            res = self.last
            self.wizard.message.setText(self.tr("Reading stored: %1. Press Next (F6).")
                                        .replace("%1", res.reading_text if res else ""))

    def _on_fault(self, i: int, msg: str) -> None:
        """The scan paused on a device fault: the failed device shows FAULT with the
        message (``Backend.device_state``), the wizard says what to do; only Resume and
        Abort are enabled."""
        self._poll_devices()
        text = self.tr("Device fault at step %1: %2. The scan is paused; fix the device "
                       "(reconnect it if needed) and press Resume: it continues from step %1.")
        text = text.replace("%1", str(i + 1)).replace("%2", ui_text(msg))
        self._flush_log()
        if self.session is not None and i < len(self.session.steps):
            self.wizard.describe(self.session.steps[i], len(self.session.steps))  # the failed one
            self.view3d.set_step(self.session.steps[i])
        self.wizard.set_mode("fault")
        self.wizard.message.setText(text)
        self.wizard.message.setStyleSheet("color: #b00; font-weight: bold;")
        self.status_label.setText(text)
        self.status_label.setToolTip(text)
        self.log.log(text, "warning")

    def _on_finished(self, status: str, msg: str) -> None:
        if self.session is not None and self.session.last is not None:
            self.last = self.session.last     # after completion: solve() of the stored session
            self.view3d.set_state(self.last.attitudes, self.last.stars)    # drawn by it too
        if self.last is not None:
            self.view3d.set_step(self.last.step)     # framed: the last reading taken
        self.wizard.message.setStyleSheet("")
        self.status_label.setText("")
        verdict = getattr(self.session, "verdict", None) if status == "complete" else None
        verdict_parts = self.results.verdict_parts(verdict)
        verdict_parts[0]()            # the verdict line and its reasons now; tables in slices
        if status == "complete":
            self.wizard.set_mode("done")
            self.wizard.finished_text(
                self.tr("Scan complete. Results are in the Results panel; export or report "
                        "them.") if verdict is None or not verdict.assessed else
                self.tr("Scan complete: the session is fine. Results are in the Results "
                        "panel; export or report them.") if verdict.fine else
                self.tr("Scan complete, but the session is NOT fine: see Reliability in the "
                        "Results panel for why and what to do."))
            if verdict is not None and verdict.assessed and not verdict.fine:
                self.log.log(self.tr("session NOT fine: %1").replace(
                    "%1", "; ".join(self.results.reasons())), "warning")
            self.wizard.message.setText("")
            self.log.log(self.tr("scan complete"))
        elif status == "error":
            self.wizard.set_mode("done")
            self.wizard.message.setText(ui_text(msg.splitlines()[0]))
            self.log.log(msg, "error")
        else:
            self.wizard.set_mode("done")
            self.wizard.message.setText(self.tr("Scan interrupted: %1. The session is kept "
                                                "in the store.").replace("%1", ui_text(msg)))
            self.log.log(self.tr("scan interrupted: %1").replace("%1", msg), "warning")
        self.session_panel.set(status=status)
        self.wizard.prompt.hide()
        self.results.final = self.session is not None and self.session.session_id is not None
        # the final results in slices, then the signal (the 3D view renders the last state
        # on its thread at the next refresh tick: nothing here waits for it)
        self._later([self.refresh_resumable, self.refresh_stored, *verdict_parts[1:],
                     *self._refresh_parts(force=True), self.fit_screen,
                     lambda: self.scan_finished.emit(status)])

    # -- periodic refresh (GUI thread, cheap)
    def _progress(self) -> None:
        if self.session is None:
            return
        total = len(self.session.star_steps)
        done = sum(1 for s in self.session.star_steps if s.index in self.session.done)
        remaining = len(self.session.steps) - len(self.session.done)
        left = None
        if self._step_times:
            recent = self._step_times[-5:]
            left = remaining * sum(recent) / len(recent)
        self.wizard.set_progress(done, total, left)

    def _flush_log(self) -> None:
        self.log.flush()

    def _poll_devices(self) -> None:
        """The Devices panel shows what the backend knows (a fault seen by the scan, a
        reconnection on resume); only changed cells are touched."""
        if not self.scan_ready:
            return
        for d in self.devices.ids:
            if d not in self._busy:
                st, warn = self.backend.device_state(d)
                self.devices.show_state(d, st, warn, self.backend.device_traceback(d))
            self.devices.set_identity(d, self.backend.identity(d))
        self._idle_instruction()

    def _idle_instruction(self) -> None:
        """Before a scan, the wizard says what is left to do: the devices not connected
        yet, or, when all are, to start the scan."""
        if self.wizard.mode != "idle":
            return
        off = [d for d in self.devices.ids if not self.backend.is_connected(d)]
        if off:
            text = (self.tr("Connect the devices (not connected yet: %1), then start the "
                            "scan.").replace("%1", ", ".join(off)))
        else:
            text = self.tr("All devices are connected: start the scan.")
        if self.wizard.instruction.text() != text:
            self.wizard.instruction.setText(text)

    def _later(self, parts: list) -> None:
        """Run ``parts`` one per turn of the event loop (events, paints and timers in
        between), after the ones queued before; a part already queued is not queued again."""
        for p in parts:
            if p not in self._slices:
                self._slices.append(p)
        if self._slices and not self._slicer.isActive():
            self._slicer.start()

    def _next_slice(self) -> None:
        if self._slices:
            self._slices.pop(0)()
        if self._slices:
            self._slicer.start()

    def _refresh(self, force: bool = False) -> None:
        """The refresh tick: devices, 3D view, labels and log now; the plots and the results
        as slices of their own (:meth:`_later`); ``force``: all of it now, the loop checks,
        the prediction and the explorer too (the end of a scan, a screenshot)."""
        for part in self._refresh_parts(force):
            part()

    def _refresh_parts(self, force: bool) -> list:
        """Do the cheap part of a refresh; return the rest as parts (``force``: all of it
        is returned, for the caller to run), or queue them (a tick)."""
        self._poll_devices()
        self.view3d.tick()
        if not (self._dirty or force):
            return []
        self._dirty = False
        self._flush_log()
        for dev, text in self._readings.items():
            self.devices.set_reading(dev, text)
        self._readings.clear()
        res = self.last
        self._progress()
        if res is None:
            return []
        if self.session is not None and self.wizard.mode == "running":
            i = self.session.first_pending()
            if i < len(self.session.steps):
                st = self.session.steps[i]
                self.wizard.describe(st, len(self.session.steps))
                self.view3d.set_step(st)           # the camera frames the reading taken
                if self.operator.pending is None:
                    self.wizard.set_live(self._last_reading.get(st.device, "-"))
        self.session_panel.set(observations=len(self.session.done))
        if force:
            return [self._refresh_plots, self._refresh_history,
                    lambda: self._refresh_results(force=True), self._refresh_detail,
                    self._refresh_explorer]
        self._later([self._refresh_plots, self._refresh_history, self._refresh_results,
                     self._refresh_detail])
        return []

    def _refresh_plots(self) -> None:
        """The field-of-view plot (the history's in a slice of its own: each plot updated
        repaints the window at its scene's queued update, one plot a turn then)."""
        res = self.last
        if self.plots is None or res is None:
            return
        if res.planned_fov:
            self.plots.set_planned(res.planned_fov)
        self.plots.refresh_fov(res.stars)

    def _refresh_history(self) -> None:
        if self.plots is None or self.last is None:
            return
        self.plots.set_prediction(getattr(self.session, "prediction", None))
        self.plots.refresh_history()

    def _refresh_results(self, force: bool = False) -> None:
        """The results table (``force``: with the loop checks computed again and the
        planner's prediction)."""
        res = self.last
        if res is None:
            return
        self.results.set_results(res.transitions, res.chi2, res.dof, missing=res.missing,
                                 loops=self._loops(res, force), detail=False)
        pred = getattr(self.session, "prediction", None)
        main = next((t for t in res.transitions if t.main), None)
        if force and pred is not None and main is not None:
            self.results.set_prediction(pred, main)

    def _refresh_detail(self) -> None:
        """The selected transition's detail (a slice of its own: laying its text out is
        the largest part of the results' update)."""
        if self.last is not None:
            self.results.show_detail()

    def _refresh_explorer(self) -> None:
        if self.explorer is not None and self.last is not None:
            self.explorer.set_transitions(self.last.transitions)

    def _loops(self, res, force: bool):
        if not force:
            return self._last_loops
        try:
            self._last_loops = self.backend.graph(res.transitions).loops()
        except Exception as exc:
            self.log.log(f"loop check failed: {exc}", "error")
            self._last_loops = []
        return self._last_loops

    # -- export / report
    def export_dialog(self, path: str | None = None) -> str | None:
        if self.session is None:
            return None
        if not path:
            start = str(self.settings.value("export/dir", ""))
            path, _ = QFileDialog.getSaveFileName(self, self.tr("Export observation file"),
                                                  start, "JSON (*.json)")
        if not path:
            return None
        try:
            self.backend.export(self.session, path)
        except Exception as exc:
            self.log.log(f"export failed: {exc}", "error")
            return None
        self.settings.setValue("export/dir", str(path).rsplit("/", 1)[0])
        self.log.log(self.tr("exported %1").replace("%1", str(path)))
        return path

    def environment_dialog(self, dialog=None) -> dict | None:
        """Enter the session's environmental conditions (app/gui/environment_dialog.py: checked,
        stored as `staralign certify environment` stores them). Before a scan is started they
        are kept and stored with the next session as its record is created, before its first
        step; once the session is stored, each entry updates its stored ones (a new chained
        audit entry). While a scan is creating its record, the operator is asked to wait."""
        from PySide6.QtWidgets import QDialog

        from .environment_dialog import EnvironmentDialog, enter_environment
        s = self.session
        if s is not None and s.db_path is not None and s.session_id is not None:
            env = enter_environment(self, s.db_path, s.session_id, self.backend.operator_name,
                                    dialog)
            if env:
                self.log.log(self.tr("environmental conditions stored"))
            return env
        if self.worker is not None and self.worker.running:
            self.log.log(self.tr("environmental conditions: start the session first"), "warning")
            return None
        dlg = dialog or EnvironmentDialog(self, self.pending_environment)
        if dlg.exec() != QDialog.DialogCode.Accepted or dlg.result_values is None:
            return None
        self.pending_environment = dict(dlg.result_values)
        self.log.log(self.tr("environmental conditions kept: stored with the session as it "
                             "starts"))
        return self.pending_environment

    def report_dialog(self, path: str | None = None) -> str | None:
        if self.session is None:
            return None
        if not path:
            path, _ = QFileDialog.getSaveFileName(self, self.tr("Calibration report"), "",
                                                  "PDF (*.pdf)")
        if not path:
            return None
        try:
            out = self.backend.report(self.session, path)
        except Exception as exc:
            self.log.log(f"report failed: {exc}", "error")
            return None
        if out is None:
            self.log.log(self.tr("report: the session is not stored yet"), "warning")
        else:
            self.log.log(self.tr("report written: %1").replace("%1", out))
        return out

    def fit_screen(self) -> None:
        """Keep the window inside the screen (a long label must not widen it past it)."""
        from PySide6.QtGui import QGuiApplication  # (not QWidget.screen(): see pyvistaqt)
        ps = QGuiApplication.primaryScreen()
        scr = ps.availableGeometry() if ps is not None else None
        if scr is not None and (self.width() > scr.width() or self.height() > scr.height()):
            self.resize(min(self.width(), scr.width()), min(self.height(), scr.height()))

    def grab_png(self, path: str) -> bool:
        self.fit_screen()
        self.view3d.render_now()
        return self.grab().save(str(path), "PNG")

