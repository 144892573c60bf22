"""The Qt shell on a stand profile: the virtual stand served on ptys and driven through the
GeoCOM and STL/1 drivers (sim/stand_server.py, started in process), vendor plugins named in
the profile, a failing plugin, operator prompts, resume, the stand chooser and the last
profile remembered. Screenshots go to tests/artifacts/.
"""
from __future__ import annotations

import argparse
import ast
import json
import math
import pathlib
import threading

import numpy as np
import pytest
from PySide6.QtWidgets import QPushButton
from staralign.core import procedures as pr
from staralign.core.rotations import ARCSEC, format_dms, matrix_to_rotvec

MAIN = "M[st1.cube <- st1.internal]"
APP_GUI = pathlib.Path(__file__).resolve().parents[2] / "app" / "gui"


@pytest.fixture
def pty_stand(pty_stands, tmp_path):
    """The virtual stand of seed 5 on ptys; ``(served, profile dict, write(doc) -> path)``."""
    s = pty_stands(5)

    def write(d=None, name="stand.json"):
        return str(s.write(tmp_path / name, d))

    return s.served, s.profile, write


@pytest.fixture
def acme_registry(acme_optics):
    """The default plugins plus the ACME Optics vendor distribution (tests/fixtures)."""
    from staralign.core import pluginapi as pa
    reg = pa.PluginRegistry()
    reg.discover(acme_optics)
    return reg


def _args(tmp_path, **kw):
    return argparse.Namespace(seed=kw.get("seed", 1), db=str(tmp_path / "s.sqlite"),
                              settings=str(tmp_path / "settings.ini"), lang=None,
                              delay=kw.get("delay", 0.0), demo=kw.get("demo", False),
                              stand=kw.get("stand"))


def _show(qtbot, w):
    qtbot.addWidget(w)
    w.show()
    qtbot.waitExposed(w)
    qtbot.waitUntil(lambda: w.ready, timeout=30000)
    return w


def _window(qtbot, tmp_path, profile, registry=None):
    from staralign.app.gui.app import make_settings
    from staralign.app.gui.backend import Backend
    from staralign.app.gui.main_window import MainWindow
    b = Backend(profile_path=profile, db=str(tmp_path / "s.sqlite"), registry=registry)
    return _show(qtbot, MainWindow(b, make_settings(str(tmp_path / "settings.ini")),
                                   delay_s=0.0))


def _connect_all(qtbot, w, timeout=10000):
    w.connect_all()
    qtbot.waitUntil(lambda: all(w.devices.state_text(i) == "connected" for i in w.devices.ids),
                    timeout=timeout)


def _resolve(db, sid):
    """An independent re-solve of the stored observations (export + core.solver.solve)."""
    from staralign.core import export, obsfile, solver
    from staralign.core.store import open_store
    st = open_store(db, create=False)
    try:
        sess, obs = st.get_session(sid), st.observations(sid)
        doc = export.observation_document(st, sid)
    finally:
        st.close()
    sol = solver.solve(obsfile.from_dict(doc))
    return sess, obs, sol


def _assert_results_match(w, sol):
    ref = sol.transition("st1.internal", "st1.cube")
    rv = matrix_to_rotvec(ref.matrix)
    for col, a in zip((1, 2, 3), rv, strict=True):
        assert w.results.cell(MAIN, col) == format_dms(math.degrees(a), 2, signed=True)
    sig = np.sqrt(np.diag(ref.cov)) / ARCSEC
    d = math.sqrt((sig[0] ** 2 + sig[1] ** 2) / 2)
    assert w.results.cell(MAIN, 4) == f"{d:.2f}\""
    assert w.results.cell(MAIN, 5) == f"{sig[2]:.2f}\""
    assert f"chi2 = {sol.chi2:.2f} with {sol.dof} dof" in w.results.title.text()


def test_whole_op2a_on_the_pty_stand(qtbot, tmp_path, pty_stand, artifacts_dir):
    """`staralign gui --stand s.json` on the served stand: the devices are the profile's,
    through the GeoCOM and STL/1 plugins with the identities the instruments report; the
    whole op 2a session is stored complete and the results panel shows what an independent
    re-solve of the stored observations gives."""
    from staralign.app.gui.app import build_window
    served, doc, write = pty_stand
    path = write()
    w = _show(qtbot, build_window(_args(tmp_path, stand=path)))
    assert w.backend.profile_path == path and not w.backend.demo
    assert w.devices.ids == ["T1", "T2", "T3", "st1"]
    assert "Leica GeoCOM" in w.devices.plugin_text("T1")
    assert "STL/1" in w.devices.plugin_text("st1")
    # no fault injection on a real stand: no Simulation menu, no "fault" action anywhere
    assert w.simulation_menu is None
    menus = [a.text().replace("&", "") for a in w.menuBar().actions()]
    assert "Simulation" not in menus and "Help" in menus
    assert not [b.text() for b in w.devices.findChildren(QPushButton)
                if "fault" in b.text().lower()]
    assert doc["name"] in w.windowTitle()
    _connect_all(qtbot, w)
    qtbot.waitUntil(lambda: w.devices.identity_text("T2") != "", timeout=3000)
    assert served.serials["T2"] in w.devices.identity_text("T2")
    assert "TS30 SIM" in w.devices.identity_text("T2")
    assert "ST-0001" in w.devices.identity_text("st1")
    w.grab_png(artifacts_dir / "gui_stand_devices.png")
    # the 3D view is the profile's stand: theodolites where the profile puts them
    for t in doc["theodolites"]:
        assert np.allclose(w.view3d.stand["theodolites"][t["id"]]["position"], t["position_m"])
    with qtbot.waitSignal(w.scan_finished, timeout=60000) as fin:
        w.start_scan(14)
    assert fin.args == ["complete"]
    sess, obs, sol = _resolve(w.session.db_path, w.session.session_id)
    assert sess.effective_status == "complete"
    n = pr.Op2a(pr.StandConfig(scan_points=14)).total  # the default op 2a plan: 30 steps
    assert [o.step for o in obs] == list(range(n)) == [s.index for s in w.session.steps]
    assert sess.stand == doc["name"]
    from staralign.core.store import open_store
    st = open_store(w.session.db_path, create=False)
    eq = {i.serial for i in st.instruments(sess.id)}
    st.close()
    assert served.serials["T1"] in eq and "ST-0001" in eq
    qtbot.waitUntil(lambda: MAIN in [t.key for t in w.results.trans], timeout=3000)
    _assert_results_match(w, sol)
    # the estimate is the served stand's (truth read here, by the test only), within 4 sigma
    from staralign.sim.stand_server import truth_document
    true = next(np.asarray(t["matrix"]) for t in truth_document(served.shared)["transitions"]
                if t["from"] == "st1.internal" and t["to"] == "st1.cube")
    ref = sol.transition("st1.internal", "st1.cube")
    err = matrix_to_rotvec(ref.matrix.T @ true) / ARCSEC
    assert np.all(np.abs(err) < 4 * np.sqrt(np.diag(ref.cov)) / ARCSEC + 0.5), err
    # the 3D view draws the estimate: the cube's attitude is the solution's
    att = w.last.attitudes["st1.cube"]
    assert np.allclose(att, sol.transition("T1", "st1.cube").matrix, atol=1e-9)
    assert w.plots.planned.data.size == 14          # planned nodes through the estimate
    w.grab_png(artifacts_dir / "gui_stand_scan_complete.png")
    w.close()


def test_operator_prompt_retake_abort_and_resume(qtbot, tmp_path, pty_stand, artifacts_dir):
    """A target without a nominal setting is pointed by the operator: the prompt shows in
    the wizard while the worker waits; Retake asks again (nothing stored); the operator
    points the telescope (here: the test turns the served instrument) and confirms; the
    scan is aborted later and resumed from the session panel to a complete session."""
    from staralign.core.readings import reading_from_los
    served, doc, write = pty_stand
    d = json.loads(json.dumps(doc))
    del next(t for t in d["theodolites"] if t["id"] == "T1")["nominal"]["T2"]
    w = _window(qtbot, tmp_path, write(d))
    _connect_all(qtbot, w)
    w.start_scan(5)
    p = w.wizard.prompt
    qtbot.waitUntil(p.isVisible, timeout=10000)
    assert p.prompt.step == 0 and p.prompt.action == "point" and p.prompt.device == "T1"
    assert "T2" in p.text.text() and not p.form_box.isVisible()
    assert w.session.done == set()
    t0 = w.refresh.remainingTime()
    qtbot.wait(250)
    assert w.refresh.isActive() and t0 >= 0                      # the GUI thread runs on
    w.grab_png(artifacts_dir / "gui_stand_prompt.png")
    p.retake_btn.click()
    qtbot.waitUntil(lambda: p.isVisible() and p.prompt is not None, timeout=10000)
    assert p.prompt.step == 0 and w.session.done == set()        # asked again, nothing stored
    hz, v = reading_from_los(served.shared.target_los("T1", "T2"), "I")
    served.shared.point("T1", hz, v)                             # the operator points T1
    p.confirm_btn.click()
    # the same sighting on circle II (the default plan): T1, motorised, was turned over by the
    # stand; the operator points it again
    qtbot.waitUntil(lambda: p.isVisible() and p.prompt is not None and p.prompt.step == 1,
                    timeout=10000)
    assert p.prompt.action == "point" and p.prompt.circle == "II"
    assert served.shared.line_of_sight("T1")[1] == "II"
    hz2, v2 = reading_from_los(served.shared.target_los("T1", "T2"), "II")
    served.shared.point("T1", hz2, v2)
    p.confirm_btn.click()
    qtbot.waitUntil(lambda: len(w.session.done) >= 3, timeout=10000)
    with qtbot.waitSignal(w.scan_finished, timeout=10000) as fin:
        w.wizard.abort_btn.click()
    assert fin.args == ["interrupted"]
    sid = w.session.session_id
    from staralign.core.store import open_store
    st = open_store(w.session.db_path, create=False)
    obs = st.observations(sid)
    assert st.get_session(sid).effective_status != "complete"
    st.close()
    o0 = next(o.data for o in obs if o.step == 0)
    assert abs(((o0["hz_deg"] - hz + 180) % 360) - 180) * 3600 < 20    # where it was pointed
    qtbot.waitUntil(lambda: w.session_panel.resume_btn.isEnabled(), timeout=5000)
    assert w.session_panel.resumable.currentData() == sid
    with qtbot.waitSignal(w.scan_finished, timeout=30000) as fin:
        w.session_panel.resume_btn.click()
    assert fin.args == ["complete"]
    sess, obs, sol = _resolve(w.session.db_path, sid)
    n = pr.Op2a(pr.StandConfig(scan_points=5)).total  # the default plan of 5 points: 21
    assert sess.effective_status == "complete" and [o.step for o in obs] == list(range(n))
    _assert_results_match(w, sol)
    w.close()


def test_read_prompt_form_and_gui_operator(qtbot):
    """A theodolite read by eye: the worker's ``read`` waits for the typed reading; DMS and
    decimal degrees are accepted, bad input is refused in the form naming the field, and so is
    a V of the other face than the one chosen (as the CLI refuses it)."""
    from staralign.app.gui.panels import PromptPanel
    from staralign.app.gui.worker import GuiOperator
    from staralign.core.rotations import parse_dms
    from staralign.core.session import Prompt
    panel = PromptPanel()
    qtbot.addWidget(panel)
    op = GuiOperator()
    op.asked.connect(panel.ask)
    panel.answered.connect(op.answer)
    prompt = Prompt(step=3, action="read", device="T2", circle="II", target={
        "type": "sighting", "theodolite": "T1"}, instruction="Sight T1 from T2")
    got = []
    th = threading.Thread(target=lambda: got.append(op.read(prompt)))
    th.start()
    qtbot.waitUntil(panel.isVisible, timeout=3000)
    assert panel.form_box.isVisible() and panel.circle.currentText() == "II"
    panel.hz.setText("123 45 06.7")
    panel.v.setText("ninety")
    panel.confirm_btn.click()
    assert panel.isVisible() and panel.error.text().startswith("V:") and th.is_alive()
    panel.v.setText("91.25")
    panel.confirm_btn.click()
    assert panel.isVisible() and "circle-I reading, but circle II" in panel.error.text()
    panel.v.setText("268.75")
    panel.confirm_btn.click()
    th.join(3)
    assert got == [{"hz_deg": parse_dms("123 45 06.7"), "v_deg": 268.75, "circle": "II"}]
    assert not panel.isVisible()


def test_vendor_plugin_named_in_the_profile(qtbot, tmp_path, pty_stand, acme_registry,
                                            artifacts_dir):
    """T2 on ACME's plugin: listed with ACME's display name, connected with ACME's identity,
    and used by the scan (complete session)."""
    served, doc, write = pty_stand
    d = json.loads(json.dumps(doc))
    next(t for t in d["theodolites"] if t["id"] == "T2")["plugin"] = "acme-at9"
    w = _window(qtbot, tmp_path, write(d), registry=acme_registry)
    assert "ACME AT-9 motorised theodolite [acme-at9 2.1.0" in w.devices.plugin_text("T2")
    _connect_all(qtbot, w)
    qtbot.waitUntil(lambda: "ACME Optics AT-9" in w.devices.identity_text("T2"), timeout=3000)
    assert served.serials["T2"] in w.devices.identity_text("T2")
    w.grab_png(artifacts_dir / "gui_stand_vendor_plugin.png")
    with qtbot.waitSignal(w.scan_finished, timeout=60000) as fin:
        w.start_scan(5)
    assert fin.args == ["complete"]
    from staralign.core.store import open_store
    st = open_store(w.session.db_path, create=False)
    models = {i.model for i in st.instruments(w.session.session_id)}
    st.close()
    assert any("AT-9" in m for m in models), models
    w.close()


def test_failing_plugin_shows_traceback_window_goes_on(qtbot, tmp_path, pty_stand,
                                                       acme_registry, artifacts_dir):
    served, doc, write = pty_stand
    d = json.loads(json.dumps(doc))
    next(t for t in d["theodolites"] if t["id"] == "T3")["plugin"] = "acme-broken"
    w = _window(qtbot, tmp_path, write(d), registry=acme_registry)
    w.connect_all()
    qtbot.waitUntil(lambda: "licence dongle" in w.devices.warning_text("T3"), timeout=10000)
    assert "create failed" in w.devices.warning_text("T3")
    tip = w.devices.warning_details("T3")
    assert "Traceback" in tip and "broken_theodolite" in tip
    log = w.log.toPlainText()
    assert "Traceback" in log and "ACME licence dongle not found" in log
    qtbot.waitUntil(lambda: all(w.devices.state_text(i) == "disconnected"
                                for i in w.devices.ids), timeout=3000)
    for d in ("T1", "T2", "st1"):                 # fine themselves: the stand did not open
        qtbot.waitUntil(lambda d=d: w.devices.warning_text(d) == "not opened: T3 failed",
                        timeout=3000)
    w.grab_png(artifacts_dir / "gui_stand_plugin_failure.png")
    # the window goes on: the wizard, the views and the explorer still answer (the engine and
    # the explorer load in the background: wait for them as a user would)
    qtbot.waitUntil(lambda: w.wizard.start_btn.isEnabled() and w.explorer is not None,
                    timeout=10000)
    w.view3d.set_exaggeration(1000)
    w.tabs.setCurrentWidget(w.explorer)
    qtbot.wait(100)
    assert w.isVisible() and w.view3d.exaggeration == pytest.approx(1000, rel=1e-6)
    w.close()


def test_gui_alone_opens_the_last_profile(qtbot, tmp_path, pty_stand):
    from staralign.app.gui.app import LAST_STAND_KEY, build_window, make_settings
    from staralign.app.gui.main_window import MainWindow
    _, _, write = pty_stand
    path = write()
    s = make_settings(str(tmp_path / "settings.ini"))
    s.setValue(LAST_STAND_KEY, path)
    s.sync()
    w = build_window(_args(tmp_path))
    qtbot.addWidget(w)
    w.panels_now()                          # its backend and panels, made after its paint
    assert isinstance(w, MainWindow) and w.backend.profile_path == path and not w.backend.demo
    w.close()
    # --stand is remembered for the next `staralign gui`
    other = write(name="other.json")
    w = build_window(_args(tmp_path, stand=other))
    qtbot.addWidget(w)
    w.close()
    assert make_settings(str(tmp_path / "settings.ini")).value(LAST_STAND_KEY) == \
        str(pathlib.Path(other).resolve())


def test_gui_alone_without_a_profile_asks(qtbot, tmp_path, artifacts_dir):
    from staralign.app.gui.app import build_window
    from staralign.app.gui.main_window import MainWindow
    from staralign.app.gui.panels import StandChooser
    from staralign.core import stand
    ch = build_window(_args(tmp_path))
    qtbot.addWidget(ch)
    assert isinstance(ch, StandChooser)
    ch.show()
    qtbot.waitExposed(ch)
    ch.grab().save(str(artifacts_dir / "gui_stand_chooser.png"))
    # New from template writes core.stand's template
    out = tmp_path / "my-stand.json"
    ch.new_profile(str(out))
    assert out.read_text(encoding="utf-8") == stand.template_text()
    assert str(out) in ch.message.text()
    # a damaged profile is refused with its problems, the chooser stays
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "staralign.stand", "version": 1, "name": "x", '
                   '"theodolites": [{"id": "T1"}]}', encoding="utf-8")
    ch.open_profile(str(bad))
    assert "theodolites[0]" in ch.message.text() and ch.window is None
    # the virtual stand
    ch.demo_btn.click()
    w = ch.window
    w.panels_now()
    assert isinstance(w, MainWindow) and w.backend.demo
    qtbot.addWidget(w)
    w.close()


def test_gui_reaches_simulation_only_through_the_demo_stand():
    """AST scan of app/gui: ``staralign.sim`` is imported only where the virtual stand is
    built (Backend._demo_*) and by the planner's prediction (a plan's sigmas; no truth)."""
    allowed = {("Backend", "_demo_session"), ("Backend", "_demo_params"),
               ("Backend", "_demo_plan"), ("Backend", "_demo_profile"),
               ("Backend", "prediction")}
    allowed_modules = {"staralign.sim.virtual", "staralign.sim.planner"}
    found = []
    for path in sorted(APP_GUI.glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))

        def walk(node, where, name=path.name):
            for child in ast.iter_child_nodes(node):
                w = where
                if isinstance(child, (ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
                    w = (*where, child.name)
                mods = []
                if isinstance(child, ast.Import):
                    mods = [a.name for a in child.names]
                elif isinstance(child, ast.ImportFrom) and child.module:
                    mods = [child.module] + [f"{child.module}.{a.name}" for a in child.names]
                elif isinstance(child, ast.Constant) and isinstance(child.value, str) \
                        and child.value.startswith("staralign.sim"):
                    mods = [child.value]          # importlib.import_module("staralign.sim...")
                for m in mods:
                    if m == "staralign.sim" or m.startswith("staralign.sim."):
                        found.append((name, w, m))
                walk(child, w, name)
        walk(tree, ())
    bad = [(f, w, m) for f, w, m in found
           if not (f == "backend.py" and tuple(w[-2:]) in allowed)]
    assert not bad, bad
    mods = {m for _, _, m in found if m.count(".") == 2}
    assert mods <= allowed_modules, mods
    assert any(w[-1] == "_demo_session" for _, w, _ in found)   # the scan really looks


def test_gui_on_the_shipped_virtual_profile_is_the_demo(qtbot, tmp_path):
    from staralign.app.gui.app import build_window
    from staralign.app.gui.main_window import MainWindow
    from staralign.core import stand

    w = build_window(_args(tmp_path, stand=str(stand.virtual_stand_path())))
    qtbot.addWidget(w)
    w.panels_now()
    assert isinstance(w, MainWindow) and w.backend.demo and w.backend.profile_path is None
    w.close()
