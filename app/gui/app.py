"""Start the Qt shell: application, translation, settings, backend, main window.

``run(args)`` is what ``staralign gui`` and ``staralign demo`` call.
"""
from __future__ import annotations

import os
import sys
import time
from pathlib import Path

T0 = time.perf_counter()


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
    """Load ``staralign_<lang>.qm``; English is the source language (nothing to load)."""
    from PySide6.QtCore import QTranslator
    if lang in ("", "en", "C"):
        return None
    tr = QTranslator(app)
    if tr.load(str(I18N_DIR / f"staralign_{lang}.qm")):
        app.installTranslator(tr)
        return tr
    return None


def make_settings(path: str | None = None):
    from PySide6.QtCore import QSettings
    if path:
        return QSettings(path, QSettings.IniFormat)
    return QSettings(ORG, APP)


def build_window(args, app=None):
    """Create the main window for ``args`` (also used by the tests and the bench)."""
    from .backend import Backend
    from .main_window import MainWindow
    settings = make_settings(getattr(args, "settings", None))
    if getattr(args, "lang", None):
        settings.setValue("ui/language", args.lang)
    backend = Backend(seed=getattr(args, "seed", 1), db=getattr(args, "db", None), demo=True)
    win = MainWindow(backend, settings, delay_s=getattr(args, "delay", 0.15))
    return win


def run(args) -> int:
    if not os.environ.get("DISPLAY") and not os.environ.get("WAYLAND_DISPLAY") \
            and os.environ.get("QT_QPA_PLATFORM", "") not in ("offscreen", "minimal"):
        print("staralign gui: no display (DISPLAY is not set). Run it on a desktop, or under "
              "a virtual X server: xvfb-run -a -s '-screen 0 1600x1000x24' staralign gui "
              "--demo --run-scan --screenshot out.png", file=sys.stderr)
        return 2
    n = getattr(args, "points", None)
    if n is not None and not 5 <= n <= 26:
        print(f"staralign gui: --points must be between 5 and 26 (got {n})", file=sys.stderr)
        return 2
    if getattr(args, "delay", 0.0) is not None and getattr(args, "delay", 0.0) < 0:
        print("staralign gui: --delay must not be negative", file=sys.stderr)
        return 2
    from PySide6.QtCore import QCoreApplication, QTimer
    from PySide6.QtWidgets import QApplication
    QCoreApplication.setOrganizationName(ORG)
    QCoreApplication.setApplicationName(APP)
    app = QApplication.instance() or QApplication(sys.argv[:1])
    settings = make_settings(getattr(args, "settings", None))
    lang = pick_language(settings, getattr(args, "lang", None))
    install_translator(app, lang)
    win = build_window(args, app)
    win.show()
    t_shown = seconds_since_process_start()
    win.log.log(f"window shown {t_shown:.2f} s after start")
    report = getattr(args, "startup_report", False)
    if report:
        print(f"startup: window shown after {t_shown:.3f} s", flush=True)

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
