"""Start the Qt shell: application, translation, settings, backend, main window.

``run(args)`` is what ``staralign gui`` and ``staralign demo`` call.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from staralign.core.blas import limit_threads

T0 = time.perf_counter()
limit_threads()  # before numpy loads (a no-op when the CLI already did it): core/blas.py


def seconds_since_process_start() -> float:
    """Wall time since this process was created (Linux /proc), else since this import."""
    try:
        ticks = os.sysconf("SC_CLK_TCK")
        with open("/proc/self/stat") as f:
            start = int(f.read().rsplit(")", 1)[1].split()[19]) / ticks
        with open("/proc/uptime") as f:
            up = float(f.read().split()[0])
        return max(0.0, up - start)
    except (OSError, ValueError, IndexError):
        return time.perf_counter() - T0

#: shipped translations (Qt Linguist .ts sources and compiled .qm)
I18N_DIR = Path(__file__).resolve().parents[2] / "resources" / "i18n"
ORG, APP = "StarAlign", "StarAlign"


def pick_language(settings, override: str | None = None) -> str:
    """``override`` (--lang), else the ``ui/language`` setting, else the system locale."""
    from PySide6.QtCore import QLocale
    lang = override or str(settings.value("ui/language", "") or "")
    if not lang or lang == "system":
        lang = QLocale.system().name().split("_")[0]
    return lang


def install_translator(app, lang: str):
    """Load ``staralign_<lang>.qm``, with Qt's own ``qtbase_<lang>.qm`` behind it (the
    standard buttons and dialogs: Close, Cancel...) in the same translator, so that removing
    it removes both; English is the source language (nothing to load)."""
    from PySide6.QtCore import QLibraryInfo, QTranslator
    if lang in ("", "en", "C"):
        return None

    class _WithQt(QTranslator):
        def __init__(self, parent):
            super().__init__(parent)
            self.qt = QTranslator(self)
            self.qt.load(f"qtbase_{lang}",
                         QLibraryInfo.path(QLibraryInfo.LibraryPath.TranslationsPath))

        def translate(self, context, source, disambiguation=None, n=-1):
            # None (a null string), not "", when neither knows it: Qt then shows the source
            return (super().translate(context, source, disambiguation, n)
                    or self.qt.translate(context, source, disambiguation, n) or None)

    tr = _WithQt(app)
    if tr.load(str(I18N_DIR / f"staralign_{lang}.qm")):
        app.installTranslator(tr)
        return tr
    return None


def make_settings(path: str | None = None):
    from PySide6.QtCore import QSettings
    if path:
        return QSettings(path, QSettings.IniFormat)
    return QSettings(ORG, APP)


#: the settings key of the last stand profile opened
LAST_STAND_KEY = "stand/last_profile"


def stand_choice(args, settings) -> tuple[str | None, bool]:
    """``(profile path, demo)`` for ``args``: ``--demo``, ``--stand FILE``, else the last
    stand profile opened (``(None, False)`` when there is none: ask)."""
    if getattr(args, "demo", False):
        return None, True
    path = getattr(args, "stand", None)
    if path:
        return str(path), False
    last = str(settings.value(LAST_STAND_KEY, "") or "")
    if last and Path(last).is_file():
        return last, False
    return None, False


def check_profile(path: str) -> str | None:
    """Why ``path`` cannot be opened as a stand profile (every problem), or ``None``."""
    from staralign.core import stand
    try:
        stand.load(path)
    except stand.StandFormatError as exc:
        return str(exc)
    except OSError as exc:
        return f"{path}: {exc.strerror or exc}"
    return None


def build_window(args, app=None, settings=None):
    """The main window for ``args`` (also used by the tests and the bench), or, when no stand
    is given nor remembered, the :class:`StandChooser` (its ``window`` attribute is the main
    window once a stand is chosen). The window's frame is built here and its panels once it
    is shown (:class:`.main_window.BackendArgs`): nothing of numpy, the engine or the stand's
    plugins is imported before its first paint."""
    from .main_window import BackendArgs, MainWindow
    settings = settings or make_settings(getattr(args, "settings", None))
    if getattr(args, "lang", None):
        settings.setValue("ui/language", args.lang)
    path, demo = stand_choice(args, settings)
    if path is None and not demo:
        return make_chooser(args, settings)
    if path is not None:
        settings.setValue(LAST_STAND_KEY, str(Path(path).resolve()))
        if _is_virtual(path):  # the shipped virtual stand's profile: the demo
            path, demo = None, True
    backend = BackendArgs(profile_path=path, demo=demo, seed=getattr(args, "seed", 1),
                          db=getattr(args, "db", None))
    return MainWindow(backend, settings, delay_s=_delay(args, demo))


def _is_virtual(path: str) -> bool:
    from staralign.core import stand
    return bool(stand.load(path).virtual)


def _delay(args, demo: bool) -> float:
    d = getattr(args, "delay", None)
    if d is None:
        return 0.15 if demo else 0.0
    return float(d)


def make_chooser(args, settings):
    """The first-run panel: open a stand profile, write one from the template, or the
    virtual stand; the chosen stand's main window replaces it."""
    import argparse

    from PySide6.QtCore import QCoreApplication
    from PySide6.QtWidgets import QFileDialog
    from staralign.core import stand

    from .panels import StandChooser
    ch = StandChooser()
    ch.window = None
    start = str(settings.value("stand/dir", "") or "")

    def open_window(path: str | None, demo: bool):
        ns = argparse.Namespace(**{**vars(args), "stand": path, "demo": demo})
        w = build_window(ns, settings=settings)
        ch.window = w
        w.show()
        ch.close()

    def open_profile(path: str | None = None):
        if not path:
            path, _ = QFileDialog.getOpenFileName(
                ch, QCoreApplication.translate("StandChooser", "Open stand profile"), start,
                QCoreApplication.translate("StandChooser",
                                           "Stand profiles (*.json);;All files (*)"))
        if not path:
            return
        why = check_profile(path)
        if why is not None:
            ch.message.setText(why)
            return
        settings.setValue("stand/dir", str(Path(path).parent))
        open_window(path, False)

    def new_profile(path: str | None = None):
        if not path:
            path, _ = QFileDialog.getSaveFileName(
                ch, QCoreApplication.translate("StandChooser", "New stand profile"), start,
                QCoreApplication.translate("StandChooser", "Stand profiles (*.json)"))
        if not path:
            return
        from staralign.core.files import write_text_atomic

        try:
            write_text_atomic(path, stand.template_text())
        except OSError as exc:
            ch.message.setText(f"{path}: {exc.strerror or exc}")
            return
        ch.message.setStyleSheet("")
        ch.message.setText(QCoreApplication.translate(
            "StandChooser", "Wrote %1. Fill in your devices and ports (the file says how), "
            "check it with `staralign stand check`, then open it.").replace("%1", str(path)))
        ch.written = str(path)

    def setup_stand(registry=None):
        """The stand set-up dialog on the template; the saved profile opens."""
        from staralign.core.pluginapi import default_registry

        from .stand_dialog import StandDialog
        dlg = StandDialog(settings, registry or default_registry(), parent=ch)
        dlg.saved.connect(lambda p: (dlg.accept(), open_window(p, False)))
        ch.setup_dialog = dlg
        dlg.show()
        return dlg

    ch.open_requested.connect(lambda: open_profile())
    ch.template_requested.connect(lambda: setup_stand())
    ch.setup_stand = setup_stand
    ch.demo_requested.connect(lambda: open_window(None, True))
    ch.open_profile, ch.new_profile = open_profile, new_profile
    return ch


def after_first_paint(widget, fn):
    """Call ``fn()`` once, from the event loop right after ``widget``'s first paint event has
    been handled; returns the event filter (keep a reference)."""
    from PySide6.QtCore import QEvent, QObject, QTimer

    class _FirstPaint(QObject):
        def eventFilter(self, obj, ev):  # noqa: N802
            if ev.type() == QEvent.Type.Paint and not self.done:
                self.done = True
                obj.removeEventFilter(self)
                QTimer.singleShot(0, fn)
            return False

    f = _FirstPaint(widget)
    f.done = False
    widget.installEventFilter(f)
    return f


def run(args) -> int:
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY") \
            and os.environ.get("QT_QPA_PLATFORM", "") not in ("offscreen", "minimal"):
        print("staralign gui: no display (DISPLAY is not set). Run it on a desktop, or under "
              "a virtual X server: xvfb-run -a -s '-screen 0 1600x1000x24' staralign gui "
              "--demo --run-scan --screenshot out.png", file=sys.stderr)
        return 2
    if getattr(args, "stand", None) and not getattr(args, "demo", False):
        why = check_profile(args.stand)
        if why is not None:
            print(f"staralign gui: {why}", file=sys.stderr)
            return 2
    from PySide6.QtCore import QCoreApplication, QTimer
    from PySide6.QtWidgets import QApplication
    QCoreApplication.setOrganizationName(ORG)
    QCoreApplication.setApplicationName(APP)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    settings = make_settings(getattr(args, "settings", None))
    lang = pick_language(settings, getattr(args, "lang", None))
    install_translator(app, lang)
    win = build_window(args, app, settings)
    if not hasattr(win, "backend"):            # no stand yet: the chooser
        if getattr(args, "run_scan", False) or getattr(args, "screenshot", None):
            print("staralign gui: --run-scan/--screenshot need a stand (--stand FILE or "
                  "--demo)", file=sys.stderr)
            return 2
        win.show()
        return int(app.exec())
    report = getattr(args, "startup_report", False)

    def shown():
        t_shown = seconds_since_process_start()
        win.log.log(f"window shown {t_shown:.2f} s after start")
        if report:
            print(f"startup: window shown after {t_shown:.3f} s", flush=True)
    # stamped when the window's first paint is done, not when show() returns (issue 17: the
    # paint landed 0.7-0.9 s after the old stamp)
    win._first_paint = after_first_paint(win, shown)
    win.show()

    def usable(_t):
        t = seconds_since_process_start()
        win.log.log(f"engine and plugins loaded (Start scan enabled) {t:.2f} s after start")
        if report:
            print(f"startup: scan ready (engine, plugins; Start scan enabled) after {t:.3f} s",
                  flush=True)
    win.scan_usable.connect(usable)

    def loaded(_t):
        t = seconds_since_process_start()
        win.log.log(f"engine, plots and 3D view loaded {t:.2f} s after start")
        if report:
            print(f"startup: ready (engine, plots, 3D view) after {t:.3f} s", flush=True)
    win.loaded.connect(loaded)
    shot = getattr(args, "screenshot", None)
    if getattr(args, "run_scan", False) or shot:
        n = getattr(args, "points", None)
        waited = [0.0]

        def go():
            if not all(win.backend.is_connected(d) for d in win.devices.ids):
                waited[0] += 0.05
                if waited[0] > 30.0:
                    print("staralign gui: the devices did not connect within 30 s; see the "
                          "log", file=sys.stderr)
                    app.exit(1)
                    return
                QTimer.singleShot(50, go)
                return
            win.start_scan(n or win.wizard.points.value())

        def connect_and_go():
            win.connect_all()
            QTimer.singleShot(50, go)
        win.when_scan_ready(connect_and_go)
    if shot:
        def finished(status):
            def save():
                if not win.ready:          # a short scan can end before VTK has loaded
                    win.when_ready(lambda: QTimer.singleShot(400, save))
                    return
                win.view3d.render_now()
                ok = win.grab_png(shot)
                print(f"screenshot {'saved to' if ok else 'FAILED:'} {shot} (scan {status})",
                      flush=True)
                win.close()
                app.exit(0 if ok and status == "complete" else 1)
            QTimer.singleShot(400, save)
        win.scan_finished.connect(finished)
    return int(app.exec())
