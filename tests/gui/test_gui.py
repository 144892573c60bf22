"""The Qt shell driven end to end on the simulated stand (pytest-qt under pytest-xvfb's Xvfb).

Screenshots go to tests/artifacts/ (the ``artifacts_dir`` fixture).
"""
from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time

import numpy as np
import pytest
from plan_helpers import planned_steps
from PySide6.QtCore import QCoreApplication, QElapsedTimer, Qt, QTimer
from PySide6.QtWidgets import QDockWidget
from staralign.core.rotations import ARCSEC, format_dms, matrix_to_rotvec

MAIN = "M[st1.cube <- st1.internal]"


def _args(tmp_path, **kw):
    ns = argparse.Namespace(seed=kw.get("seed", 7), db=str(tmp_path / "s.sqlite"),
                            settings=str(tmp_path / "settings.ini"), lang=None,
                            delay=kw.get("delay", 0.02), demo=kw.get("demo", True),
                            stand=kw.get("stand"))
    return ns


@pytest.fixture
def window(qtbot, tmp_path):
    from staralign.app.gui.app import build_window
    wins = []

    def make(**kw):
        w = build_window(_args(tmp_path, **kw))
        qtbot.addWidget(w)
        w.show()
        qtbot.waitExposed(w)
        qtbot.waitUntil(lambda: w.ready, timeout=20000)
        assert w.view3d.plotter is not None and w.plots is not None and w.explorer is not None
        qtbot.wait(50)
        w.raise_()
        w.activateWindow()           # keyboard shortcuts need the active window
        from PySide6.QtTest import QTest
        QTest.qWaitForWindowActive(w, 3000)
        print("active:", w.isActiveWindow())
        wins.append(w)
        return w
    yield make
    for w in wins:
        w.close()


def _connect_all(qtbot, w):
    w.connect_all()
    qtbot.waitUntil(lambda: all(w.backend.is_connected(d.id) for d in w.backend.devices()),
                    timeout=5000)
    qtbot.waitUntil(lambda: all(w.devices.state_text(i) == "connected" for i in w.devices.ids),
                    timeout=5000)


def _points_done(w) -> int:
    s = w.session
    return sum(1 for st in s.star_steps if st.index in s.done)


class LatencyProbe:
    """A 10 ms QTimer; records how late each tick arrives (event-loop latency)."""

    def __init__(self):
        self.t = QElapsedTimer()
        self.t.start()
        self.last = 0
        self.late: list[float] = []
        self.timer = QTimer()
        self.timer.setInterval(10)
        self.timer.timeout.connect(self._tick)
        self.timer.start()

    def _tick(self):
        now = self.t.elapsed()
        if self.last:
            self.late.append(max(0, now - self.last - 10))
        self.last = now

    def stop(self):
        self.timer.stop()
        return np.asarray(self.late, float)


def _independent_solution(db_path, session_id):
    """Re-solve the stored observations (F's export, a fresh ``core.solver.solve``)."""
    from staralign.core import export, obsfile, solver
    from staralign.core.store import open_store
    store = open_store(db_path, create=False)
    try:
        obs = store.observations(session_id)
        doc = export.observation_document(store, session_id)
    finally:
        store.close()
    sol = solver.solve(obsfile.from_dict(doc))
    return obs, sol.transition("st1.internal", "st1.cube"), sol.chi2, sol.dof


def _camera(view):
    c = view.plotter.camera
    return tuple(c.position) + tuple(c.focal_point) + tuple(c.up)


def _assert_stand_in_view(view, margin_px=4):
    """Every point the camera frames (before a scan the whole stand: theodolites with base
    and label, cubes, tracker, its axes and boresight; during it the reading's objects)
    projects inside the 3D viewport, and they spread over a good part of it (projected by
    the VTK renderer itself, after a render, not by the view's own helper)."""
    view.render_now()
    pts = view.focus_points()
    ren = view.plotter.renderer
    xy = []
    for p in pts.values():
        ren.SetWorldPoint(*map(float, p), 1.0)
        ren.WorldToDisplay()
        xy.append(ren.GetDisplayPoint()[:2])
    xy = np.asarray(xy)
    vw, vh = ren.GetSize()
    assert abs(vw - view.viewport_size()[0]) <= 2 and abs(vh - view.viewport_size()[1]) <= 2
    assert np.allclose(view.project(np.array(list(pts.values()))), xy, atol=1.0)
    inside = ((xy[:, 0] >= margin_px) & (xy[:, 0] <= vw - margin_px)
              & (xy[:, 1] >= margin_px) & (xy[:, 1] <= vh - margin_px))
    assert inside.all(), {k: tuple(p) for k, p, ok in zip(pts, xy, inside, strict=True)
                          if not ok}
    span = (xy.max(axis=0) - xy.min(axis=0)) / (vw, vh)
    assert span.max() > 0.6, span          # framed, not a speck in the middle


def _assert_docks_sized(w):
    assert w.width() <= 1600 and w.minimumSizeHint().width() <= w.width()
    assert w.results.visible_rows() >= 5
    lw, rw = w._log_dock.width(), w._results_dock.width()
    assert lw >= 250 and lw >= 0.25 * (lw + rw), (lw, rw)


def test_default_layout_fresh_settings(qtbot, window):
    """On a fresh settings file at 1600x1000: the Results dock shows >= 5 table rows, the
    Log dock is >= 250 px wide (about a third of the bottom), the wizard keeps its height,
    and the 3D camera frames the whole stand."""
    w = window(delay=0.0)
    assert (w.width(), w.height()) == (1600, 1000)
    qtbot.waitUntil(lambda: w.results.visible_rows() >= 5, timeout=3000)
    _assert_docks_sized(w)
    assert w._results_dock.height() < 0.45 * w.height()
    assert w.wizard.height() >= w.wizard.minimumSizeHint().height()
    _assert_stand_in_view(w.view3d)


@pytest.mark.slow
def test_full_scan_pause_resume_fault(qtbot, window, artifacts_dir):
    w = window(delay=0.03)
    qtbot.waitUntil(lambda: w.view3d.plotter is not None, timeout=10000)
    _connect_all(qtbot, w)
    probe = LatencyProbe()
    w.start_scan(14)
    assert w.wizard.mode == "running"

    def hold(_res) -> None:   # on the worker thread: it stops at its next checkpoint, so a
        if _points_done(w) >= 3:   # GUI thread starved by the load still clicks Pause mid-scan
            w.worker.control.pause()
    w.worker.job.result.connect(hold, Qt.DirectConnection)
    qtbot.waitUntil(lambda: _points_done(w) >= 3, timeout=15000)
    w.worker.job.result.disconnect(hold)
    assert w.width() == 1600        # "Not determined yet: ..." once widened it to 1812 px
    _assert_stand_in_view(w.view3d)

    # pause: nothing is taken while paused
    w.wizard.pause_btn.click()
    assert w.wizard.mode == "paused"
    qtbot.wait(150)                      # let the worker reach its checkpoint
    n_paused = len(w.session.done)
    qtbot.wait(400)
    assert len(w.session.done) == n_paused, "a step was taken while paused"
    assert w.wizard.resume_btn.isEnabled()
    w.wizard.resume_btn.click()
    qtbot.waitUntil(lambda: len(w.session.done) > n_paused, timeout=5000)

    # a device fault: the scan pauses with a clear message and keeps its place
    with qtbot.waitSignal(w.worker.fault, timeout=10000) as blocker:
        w.inject_fault("st1")
    fault_step, msg = blocker.args
    assert "st1" in msg and "fault" in msg
    assert "disconnected" in msg             # the simulated STL/1 server hung up on the driver
    assert w.wizard.mode == "fault"
    assert "Device fault at step" in w.wizard.message.text()
    assert "Resume" in w.wizard.message.text()
    assert w.devices.warning_text("st1") == msg
    assert w.devices.state_text("st1") == "FAULT (not responding)"     # not "connected"
    assert not w.wizard.take_btn.isEnabled() and not w.wizard.pause_btn.isEnabled()
    assert w.wizard.resume_btn.isEnabled() and w.wizard.abort_btn.isEnabled()
    assert fault_step not in w.session.done
    done_at_fault = set(w.session.done)
    qtbot.wait(300)
    assert set(w.session.done) == done_at_fault
    w.grab().save(str(artifacts_dir / "gui_fault_paused.png"))
    _assert_docks_sized(w)                  # the long fault message squeezes nothing

    with qtbot.waitSignal(w.scan_finished, timeout=30000) as fin:
        w.wizard.resume_btn.click()
    assert fin.args == ["complete"]
    late = probe.stop()
    qtbot.waitUntil(lambda: w.devices.state_text("st1") == "connected", timeout=2000)
    assert w.wizard.progress.value() == 14 == w.wizard.progress.maximum()

    # the store holds every step exactly once, in order; the faulted step was taken on resume
    obs, ref, chi2, dof = _independent_solution(w.session.db_path, w.session.session_id)
    assert [o.step for o in obs] == list(range(len(w.session.steps)))
    assert fault_step in {o.step for o in obs}

    # the results panel shows the solver's values
    qtbot.waitUntil(lambda: MAIN in [t.key for t in w.results.trans], timeout=3000)
    rv = matrix_to_rotvec(ref.matrix)
    for col, a in zip((1, 2, 3), rv, strict=True):
        assert w.results.cell(MAIN, col) == format_dms(math.degrees(a), 2, signed=True)
    sig = np.sqrt(np.diag(ref.cov)) / ARCSEC
    d = math.sqrt((sig[0] ** 2 + sig[1] ** 2) / 2)
    assert w.results.cell(MAIN, 4) == f"{d:.2f}\""
    assert w.results.cell(MAIN, 5) == f"{sig[2]:.2f}\""
    assert f"chi2 = {chi2:.2f} with {dof} dof" in w.results.title.text()
    detail = w.results.detail.toPlainText()
    assert f"direction / roll: {d:.3f}\" / {sig[2]:.3f}\"" in detail   # detail is current
    w.results.unit_btn.click()
    assert w.results.cell(MAIN, 1) == f"{rv[0] / ARCSEC:+.2f}\""
    # theodolite-frame rows: after the goal and the instrument rows, grey, and (rotations of
    # tens of degrees) in DMS even in arcsec mode
    keys = [t.key for t in w.results.trans]
    assert keys[0] == MAIN
    theo = [w.results.is_secondary(t) for t in w.results.trans]
    assert any(theo) and theo == sorted(theo)
    for r, t in enumerate(w.results.trans):
        big = np.max(np.abs(t.angles_rad)) > math.radians(1)
        for col, a in zip((1, 2, 3), t.angles_rad, strict=True):
            want = (format_dms(math.degrees(a), 2, signed=True) if big
                    else f"{a / ARCSEC:+.2f}\"")
            assert w.results.cell(t.key, col) == want
        grey = w.results.table.item(r, 0).foreground().color().name()
        assert (grey == "#808080") == theo[r]
    assert any(np.max(np.abs(t.angles_rad)) > math.radians(1) for t in w.results.trans)
    # the camera follows the readings: what the last one looked at is in view
    _assert_stand_in_view(w.view3d)
    # and the estimate is where the simulator's truth says, within 4 sigma per axis
    true = w.session.plan_sim.truth.transition("st1.internal", "st1.cube")
    err = matrix_to_rotvec(ref.matrix.T @ true) / ARCSEC
    assert np.all(np.abs(err) < 4 * sig + 0.5), (err, sig)

    # the views got the data: 14 star points in the FOV plot, sigma history, 3D rendered
    assert len(w.plots.taken.data) == 14
    assert len(w.plots.hist) == 13           # from the 2nd point on
    assert w.plots.hist[-1][2] < w.plots.hist[0][2]   # roll sigma shrinks with points
    assert w.view3d.n_renders >= 2
    assert w.view3d.n_renders < 10 * (len(w.session.steps) + 30)  # timer-driven, not per call
    assert late.size > 20
    print(f"event-loop latency during the scan: median {np.median(late):.1f} ms, "
          f"max {late.max():.1f} ms over {late.size} ticks")
    assert np.median(late) < 50
    assert w.session_panel.get("status") == "complete"
    # the planner's prediction next to the achieved sigma
    from staralign.sim import planner
    check = any(o.data.get("circle") == "II" for o in obs   # fixed pointings on circle II
                if o.type in ("sighting", "autocollimation"))
    pred = planner.predict(planner.ScanPlan(points=14, theodolite_sigma_arcsec=3.0,
                                            star_sigma_arcsec=3.0, fov_deg=20.0,
                                            check_circles=check))
    txt = w.results.prediction_label.text()
    assert f"direction {pred.direction_arcsec:.2f}\" roll {pred.roll_arcsec:.2f}\"" in txt
    assert f"achieved {d:.2f}\" / {sig[2]:.2f}\"" in txt
    assert w.grab_png(artifacts_dir / "gui_scan_complete.png")
    _assert_docks_sized(w)


def test_manual_take_next_and_abort(qtbot, window, artifacts_dir):
    w = window(delay=0.0)
    _connect_all(qtbot, w)
    assert w.wizard.instruction.text() == "All devices are connected: start the scan."
    qtbot.keyClick(w, Qt.Key_F5)             # take the first reading
    qtbot.waitUntil(lambda: w.session is not None and len(w.session.done) == 1, timeout=5000)
    qtbot.waitUntil(lambda: "Reading stored" in w.wizard.message.text(), timeout=3000)
    assert w.wizard.mode == "review" and w.wizard.next_btn.isEnabled()
    assert not w.wizard.take_btn.isEnabled()
    qtbot.wait(200)
    assert len(w.session.done) == 1          # waits for the operator
    qtbot.keyClick(w, Qt.Key_F6)             # next
    assert w.wizard.mode == "stepping"
    # the default plan reads T1's sighting of T2 on circle II next (fixed pointings on both
    # circles: 3 sightings from both ends and 2 faces, 16 steps before the first star)
    assert "Mutual sighting: point theodolite T1 at the telescope of T2" in \
        w.wizard.instruction.text()
    n = len(w.session.steps)
    n_fixed = sum(s.kind != "star" for s in w.session.steps)
    assert n_fixed == (6 + 2) * 2 and n == n_fixed + 14
    assert w.wizard.step_label.text() == f"Step 2 of {n}"
    qtbot.keyClick(w, Qt.Key_F5)
    qtbot.waitUntil(lambda: len(w.session.done) == 2, timeout=5000)
    for _ in range(n_fixed - 2):              # the other sightings and the autocollimations
        qtbot.waitUntil(lambda: w.wizard.mode == "review", timeout=3000)
        qtbot.waitUntil(lambda: w.wizard.next_btn.isEnabled(), timeout=3000)
        qtbot.keyClick(w, Qt.Key_F6)
        qtbot.keyClick(w, Qt.Key_F5)
    qtbot.waitUntil(lambda: len(w.session.done) == n_fixed, timeout=5000)
    qtbot.waitUntil(lambda: w.wizard.next_btn.isEnabled(), timeout=3000)
    qtbot.keyClick(w, Qt.Key_F6)
    star = w.session.steps[w.session.first_pending()]
    assert star.kind == "star" and star.node_label.startswith("node 1: ")  # from 1
    assert star.node_label in w.wizard.instruction.text()     # core.scanplan's label
    assert "star tracker st1" in w.wizard.target.text()
    w.grab().save(str(artifacts_dir / "gui_manual_step.png"))
    with qtbot.waitSignal(w.scan_finished, timeout=5000) as fin:
        w.wizard.abort_btn.click()
    assert fin.args == ["interrupted"]
    from staralign.core.store import open_store
    st = open_store(w.session.db_path, create=False)
    sess = st.get_session(w.session.session_id)
    assert sess.status == "interrupted" and sess.n_observations == n_fixed
    st.close()


@pytest.mark.slow
def test_explorer_and_budget(qtbot, window, artifacts_dir):
    w = window(delay=0.0)
    _connect_all(qtbot, w)
    with qtbot.waitSignal(w.scan_finished, timeout=20000):
        w.start_scan(10)
    w.tabs.setCurrentWidget(w.explorer)
    ex = w.explorer
    gv = ex.gv
    assert gv is not None and gv.engine == "core.frames"
    assert set(gv.nodes) == {"T1", "T2", "T3", "st1.cube", "st1.internal"}
    assert len(ex.picture.edge_items) == 4    # the solution's spanning tree (root: internal)
    # click an edge: matrix, covariance, provenance
    item = next(i for i in ex.picture.edge_items if i.edge.dst == "T1")
    ex.picture.edge_clicked.emit(item.edge)
    txt = ex.detail.toPlainText()
    assert "M[T1 <- st1.internal]" in txt and "covariance" in txt
    assert "this scan's solution" in txt          # where it comes from, in an operator's words
    assert "core" not in txt and "staralign." not in txt
    # pick two frames: the path and the estimate agree with the results panel
    ex.frame_a.setCurrentText("st1.internal")
    ex.frame_b.setCurrentText("st1.cube")
    ex.query_btn.click()
    txt = ex.detail.toPlainText()
    assert "Path: st1.internal -> st1.cube" in txt
    main = next(t for t in w.results.trans if t.key == MAIN)
    fused = gv.fused("st1.internal", "st1.cube")
    assert np.allclose(fused.matrix, main.matrix, atol=1e-12)
    assert np.allclose(fused.transition.sigma_arcsec(), main.transition.sigma_arcsec(),
                       rtol=1e-6)
    w.grab().save(str(artifacts_dir / "gui_explorer_graph.png"))
    # the budget what-if is core.budget's: totals update live
    from staralign.core import budget as bu
    ex.tabs.setCurrentWidget(ex.budget)
    b = ex.budget

    def cell(rid, variant, col):
        r = next(k for k, row in enumerate(b.rows) if row["id"] == rid
                 and row["variant"] == variant)
        return b.table.item(r, col).text()
    before = float(cell("cube_from_int", "low", 3).rstrip('"'))
    b.inputs["points"].setValue(26)
    after = float(cell("cube_from_int", "low", 3).rstrip('"'))
    ev = bu.evaluate(bu.apply_overrides(bu.paper_budget(), ["points=26"]), "low", "model")
    assert after < before and after == pytest.approx(ev["cube_from_int"].xy, abs=0.006)
    assert cell("internal_frame", "low", 4) == f"{ev['internal_frame'].z:.2f}\""
    # every column fits at 1600 px: no horizontal scrolling, numbers not cut
    qtbot.waitUntil(lambda: b.table.isVisible(), timeout=2000)
    hh = b.table.horizontalHeader()
    assert sum(hh.sectionSize(c) for c in range(b.table.columnCount())) \
        <= b.table.viewport().width()
    assert not b.table.horizontalScrollBar().isVisible()
    for c in (0, 2, 3, 4, 5, 6):
        assert hh.sectionSize(c) >= b.table.sizeHintForColumn(c)
    w.grab().save(str(artifacts_dir / "gui_explorer_budget.png"))
    ex.tabs.setCurrentWidget(ex.frames3d)
    qtbot.waitUntil(lambda: ex.frames3d.plotter is not None and not ex.frames3d.dirty,
                    timeout=10000)
    assert set(ex.frames3d.frames) == set(gv.nodes)
    w.grab().save(str(artifacts_dir / "gui_explorer_3d.png"))


def test_settings_remembered(qtbot, window, tmp_path):
    w = window()
    w.wizard.points.setValue(22)
    w.view3d.set_exaggeration(1000)
    w.close()
    w2 = window()
    assert w2.wizard.points.value() == 22
    assert w2.view3d.exaggeration == pytest.approx(1000, rel=1e-6)


def test_russian_translation(qtbot, qapp):
    from staralign.app.gui.app import I18N_DIR, install_translator
    from staralign.app.gui.panels import WizardPanel
    assert (I18N_DIR / "staralign_ru.ts").is_file() and (I18N_DIR / "staralign_ru.qm").is_file()
    tr = install_translator(qapp, "ru")
    assert tr is not None
    try:
        p = WizardPanel()
        qtbot.addWidget(p)
        assert p.start_btn.text() == "Начать скан"
        assert p.pause_btn.text() == "Пауза"
        assert QCoreApplication.translate("WizardPanel", "Abort") == "Прервать"
    finally:
        qapp.removeTranslator(tr)
    assert WizardPanel().start_btn.text() == "Start scan"


@pytest.mark.slow
def test_gui_command_screenshot_and_startup(tmp_path, artifacts_dir):
    """`staralign gui --demo --screenshot` runs a scan, saves a PNG and quits."""
    shot = artifacts_dir / "gui_command_screenshot.png"
    if shot.exists():
        shot.unlink()
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-m", "staralign.app", "gui", "--demo", "--screenshot", str(shot),
         "--delay", "0.01", "--points", "14", "--startup-report",
         "--settings", str(tmp_path / "s.ini"), "--db", str(tmp_path / "d.sqlite")],
        capture_output=True, text=True, timeout=90, env={**os.environ})
    assert out.returncode == 0, out.stdout + out.stderr
    assert shot.is_file() and shot.stat().st_size > 50_000
    line = next(ln for ln in out.stdout.splitlines() if ln.startswith("startup:"))
    startup = float(line.split("after")[1].split()[0])
    print(f"startup {startup:.2f} s; whole command {time.perf_counter() - t0:.1f} s")
    assert startup < 4.0      # target 2 s; slack for the loaded test machine (bench measures)


def test_demo_without_display_runs_cli_scan(tmp_path):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    out = subprocess.run([sys.executable, "-m", "staralign.app", "demo", "--db",
                          str(tmp_path / "d.sqlite"), "--points", "10"],
                         capture_output=True, text=True, timeout=60, env=env)
    assert out.returncode == 0, out.stderr
    assert "no display" in out.stderr
    n = planned_steps(points=10)  # the default op 2a plan of 10 points: 26 steps
    assert f"complete, {n}/{n} observations stored" in out.stdout
    assert MAIN in out.stdout


def test_export_and_report_buttons(qtbot, window, tmp_path):
    w = window(delay=0.0)
    _connect_all(qtbot, w)
    with qtbot.waitSignal(w.scan_finished, timeout=20000):
        w.start_scan(6)
    from staralign.core import obsfile
    out = w.export_dialog(str(tmp_path / "session.json"))
    sess = obsfile.load(out)
    assert len(sess.observations) == planned_steps(points=6)
    pdf = w.report_dialog(str(tmp_path / "report.pdf"))
    assert pdf is not None and (tmp_path / "report.pdf").read_bytes()[:4] == b"%PDF"


def test_plugin_failure_logged_shell_goes_on(qtbot, window):
    """A plugin that fails discovery is logged with its traceback; the shell keeps working."""
    from importlib.metadata import EntryPoint

    from staralign.core.pluginapi import PluginRegistry
    w = window(delay=0.0)
    reg = PluginRegistry()
    reg.discover([EntryPoint("broken-plugin", "staralign_no_such_pkg_xyz",
                             "staralign.plugins")])
    w.backend._registry = reg
    w._log_plugins()
    text = w.log.toPlainText()
    assert "broken-plugin" in text and "Traceback" in text
    assert [f.plugin for f in w.plugin_failures] == ["broken-plugin"]
    assert len(w.backend.devices()) == 4          # the stand devices are still listed


def test_connect_disconnect_are_real(qtbot, window):
    """Connect/disconnect go through the drivers on a worker thread: a device disconnected
    before the scan makes its first reading fail (fault pause, state shown), connecting it
    again and Resume finishes the scan; a failing connect is reported."""
    from staralign.core.devices import DeviceTimeout
    w = window(delay=0.0)
    _connect_all(qtbot, w)
    sim = w.backend.device_session()
    assert sim.theodolites["T2"]._open                  # the virtual theodolite is open
    w.devices.table.selectRow(w.devices.ids.index("T2"))
    w.devices.disconnect_btn.click()
    qtbot.waitUntil(lambda: w.devices.state_text("T2") == "disconnected", timeout=3000)
    assert not sim.theodolites["T2"]._open               # really closed, not just recorded
    assert sim is w.backend.device_session()
    w.backend.connect_all_now = lambda: None            # the scan must not reconnect it
    w.start_scan(5)
    with qtbot.waitSignal(w.worker.fault, timeout=5000) as blocker:
        pass
    step, msg = blocker.args
    assert "T2" in msg and "not connected" in msg
    assert w.session.steps[step].device == "T2"
    assert w.wizard.mode == "fault" and not w.wizard.take_btn.isEnabled()
    qtbot.waitUntil(lambda: "T2: not connected" in w.devices.warning_text("T2"),
                    timeout=2000)
    w.devices.connect_btn.click()                       # T2 still selected
    qtbot.waitUntil(lambda: w.devices.state_text("T2") == "connected", timeout=3000)
    with qtbot.waitSignal(w.scan_finished, timeout=15000) as fin:
        w.wizard.resume_btn.click()
    assert fin.args == ["complete"]
    assert len(w.session.done) == len(w.session.steps)

    def refuse(timeout):
        raise DeviceTimeout(f"T1: no answer within {timeout:g} s")
    w.set_device("T1", False)
    qtbot.waitUntil(lambda: w.devices.state_text("T1") == "disconnected", timeout=3000)
    sim = w.backend.device_session(w.session.params)   # the devices of the 5-point scan
    sim.theodolites["T1"].connect = refuse           # the instrument stops answering
    w.set_device("T1", True)
    qtbot.waitUntil(lambda: "no answer" in w.devices.warning_text("T1"), timeout=3000)
    assert w.devices.state_text("T1") == "disconnected"
    assert "T1: connection failed: DeviceTimeout: T1: no answer" in w.log.toPlainText()


def test_russian_main_window(qtbot, qapp, tmp_path):
    """The shipped .qm translates the main window (title, tabs, docks, wizard, results)."""
    from staralign.app.gui.app import build_window, install_translator
    tr = install_translator(qapp, "ru")
    assert tr is not None
    try:
        w = build_window(_args(tmp_path))
        qtbot.addWidget(w)
        assert w.windowTitle() == "StarAlign - имитатор стенда"
        tabs = [w.tabs.tabText(i) for i in range(w.tabs.count())]
        assert tabs == ["Оператор", "Обзор систем координат"]
        docks = {d.windowTitle() for d in w.findChildren(QDockWidget)}
        assert docks == {"Приборы", "Сеанс", "Последовательность этапа I", "Результаты",
                         "Журнал"}
        assert w._results_dock.widget().text() == "Загрузка расчётного ядра и видов..."
        w.panels_now()                         # as after the first paint
        assert w.wizard.start_btn.text() == "Начать скан"
        assert w.wizard.instruction.text() == "Загрузка расчётного ядра и видов..."
        assert w.results.export_btn.text() == "Экспорт..."
        assert all(any("\u0400" <= ch <= "\u04ff" for ch in t) for t in tabs + sorted(docks))
        w.close()
    finally:
        qapp.removeTranslator(tr)


def test_scan_starts_before_the_views_load(qtbot, tmp_path, monkeypatch):
    """Start scan is enabled once the engine and the plugins are in; the plots and the 3D
    view load later and show the scan already under way (the prefetch is held after the
    engine until the scan has stored points)."""
    import threading

    from staralign.app.gui import main_window as mw
    from staralign.app.gui.app import build_window
    gate = threading.Event()
    orig_run = mw._Prefetch.run

    def held_run(self):
        if self.backend is None:                   # the panels' group first
            self.groups, panels = self.groups[1:], self.groups[:1]
            self.backend = self.args.make()
            self.done[panels[0][0]].set()
            self.notify()
        self.backend.prepare()
        self.done["engine"].set()
        gate.wait(30)
        self.groups = self.groups[1:]
        orig_run(self)
    monkeypatch.setattr(mw._Prefetch, "run", held_run)
    w = build_window(_args(tmp_path, delay=0.0))
    qtbot.addWidget(w)
    w.show()
    qtbot.waitUntil(lambda: w.scan_ready, timeout=20000)
    assert not w.ready and w.plots is None and w.view3d.plotter is None
    assert w.wizard.start_btn.isEnabled() and w.wizard.take_btn.isEnabled()
    assert w.devices.ids                                   # the Devices panel is filled
    try:
        w.wizard.points.setValue(8)
        w.wizard.start_btn.click()
        qtbot.waitUntil(lambda: _points_done(w) >= 3, timeout=15000)
    finally:
        gate.set()
    qtbot.waitUntil(lambda: w.ready, timeout=20000)
    assert w.plots is not None and w.view3d.plotter is not None
    qtbot.waitUntil(lambda: not w.worker.running, timeout=20000)
    assert len(w.session.done) == len(w.session.steps)
    # the history recorded before the plots existed was replayed into them
    assert [h[0] for h in w.plots.hist] == list(range(1, 9))[-len(w.plots.hist):]
    assert len(w.plots.hist) >= 6 and w.plots.hist[-1][0] == 8
    # the 3D view renders on the next refresh tick after it is built (on a busy machine
    # that can come after the scan's end)
    qtbot.waitUntil(lambda: w.view3d.n_pictures >= 1, timeout=20000)
    w.close()
