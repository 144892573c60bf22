"""The stand set-up dialog (devices from the plugin registry, settings forms from the manifests,
test connection, face calibrations, validation, save and reopen), the operation picker and the
wizard's setting, tolerance and live reading. Screenshots go to tests/artifacts/.
"""
from __future__ import annotations

import argparse
import dataclasses
import importlib.metadata as md
import json
import pathlib

import numpy as np
import pytest
from staralign.core import stand
from staralign.core.rotations import format_dms, parse_dms


@pytest.fixture
def pty_stand(pty_stands, tmp_path):
    s = pty_stands(5)

    def write(d=None, name="stand.json"):
        return str(s.write(tmp_path / name, d))

    return s.served, s.profile, write


@pytest.fixture
def acme_registry(acme_optics):
    from staralign.core import pluginapi as pa
    reg = pa.PluginRegistry()
    reg.discover(acme_optics)
    return reg


def _settings(tmp_path):
    from staralign.app.gui.app import make_settings
    return make_settings(str(tmp_path / "settings.ini"))


def _dialog(qtbot, tmp_path, registry, **kw):
    from staralign.app.gui.stand_dialog import StandDialog
    dlg = StandDialog(_settings(tmp_path), registry, **kw)
    qtbot.addWidget(dlg)
    dlg.show()
    qtbot.waitExposed(dlg)
    return dlg


def _empty():
    return {"name": "", "theodolites": [], "instruments": [], "frames": [], "roles": {}}


def _port(doc, dev):
    return next(e for e in doc["theodolites"] + doc["instruments"]
                if e["id"] == dev)["settings"]["port"]


def _device(tab, dev_id, plugin, sigma, settings=(), **fields):
    """Add an entry on ``tab`` and type it in as an operator would."""
    tab.add()
    ed = tab.editor
    ed.id.setText(dev_id)
    ed.id.textEdited.emit(dev_id)
    i = ed.plugin.findData(plugin)
    assert i >= 0, plugin
    ed.plugin.setCurrentIndex(i)
    for k, v in settings:
        ed.form.set_text(k, v)
    ed.sigma.setText(sigma)
    for k, v in fields.items():
        getattr(ed, k).setText(v)
    return ed


def _connected(qtbot, ed):
    ed.test_btn.click()
    qtbot.waitUntil(lambda: ed.test_btn.isEnabled() and "..." not in ed.test_result.text(),
                    timeout=15000)
    return ed.test_result.text()


def test_build_a_profile_from_scratch(qtbot, tmp_path, pty_stand, artifacts_dir):
    """Two GeoCOM theodolites on the served ports, a hand-read one, the STL/1 tracker and two
    cubes typed in from nothing; Test connection shows the identities the instruments serve;
    the saved file is what was entered (core.stand.load against the document built here),
    is the last stand profile, and opens."""
    from staralign.app.gui.app import LAST_STAND_KEY
    from staralign.core.pluginapi import default_registry
    served, doc, _ = pty_stand
    reg = default_registry()
    dlg = _dialog(qtbot, tmp_path, reg, document=_empty())
    assert dlg.theodolites.list.count() == 0 and dlg.reference.count() == 0
    dlg.name.setText("hall 2 stand")
    dlg.site.setText("integration hall")
    dlg.operators.setText("A. Ivanova, B. Petrov")
    # the plugin list is the registry's theodolite contributions
    ed = dlg.theo_editor
    dlg.theodolites.add()
    listed = {ed.plugin.itemData(i) for i in range(ed.plugin.count())}
    assert listed == {r.id for r in reg.of_kind("device", "theodolite")}
    dlg.theodolites.remove()
    t1 = _device(dlg.theodolites, "T1", "leica-geocom", "2.5",
                 [("port", _port(doc, "T1")), ("baud", "19200")], serial="300001",
                 due="2027-06-30")
    # the settings form is the manifest's: port (editable, pyserial's ports), baud, timeout_s,
    # inclination (its choices)
    man = reg.get("leica-geocom").manifest
    assert list(t1.form.fields) == [s.name for s in man.settings]
    incl = t1.form.fields["inclination"]
    assert [incl.itemData(i) for i in range(1, incl.count())] == list(
        man.setting("inclination").choices)
    assert t1.form.fields["port"].isEditable()
    text = _connected(qtbot, t1)
    assert text.startswith("Connected:") and served.serials["T1"] in text, text
    _device(dlg.theodolites, "T2", "leica-geocom", "3", [("port", _port(doc, "T2"))])
    _device(dlg.theodolites, "T3", "manual-theodolite", "4", model="Wild T2")
    tr = _device(dlg.trackers, "st1", "serial-star-tracker", "2",
                 [("port", _port(doc, "st1")), ("focal_mm", "50")])
    tr.fov.setText("20")
    text = _connected(qtbot, tr)
    assert "ST-0001" in text, text
    # cubes: one from a CSV calibration, one from a JSON file
    dlg.tabs.setCurrentWidget(dlg.cubes)
    csv_faces = {"+X": [1, 2e-5, 0], "-Z": [0, 0, -1]}
    (tmp_path / "cal.csv").write_text("face,x,y,z\n" + "".join(
        f"{k},{v[0]},{v[1]},{v[2]}\n" for k, v in csv_faces.items()), encoding="utf-8")
    dlg.cubes.add()
    dlg.frame_editor.id.setText("st1.cube")
    dlg.frame_editor.id.textEdited.emit("st1.cube")
    assert dlg.frame_editor.import_faces(str(tmp_path / "cal.csv"))
    json_faces = {"+Y": [0, 1, 0], "-X": [-1, 0, 3e-5]}
    (tmp_path / "cal.json").write_text(json.dumps({"faces": json_faces}), encoding="utf-8")
    dlg.cubes.add()
    dlg.frame_editor.id.setText("bracket.cube")
    dlg.frame_editor.id.textEdited.emit("bracket.cube")
    assert dlg.cubes.list.item(1).text() == "bracket.cube"
    assert dlg.frame_editor.import_faces(str(tmp_path / "cal.json"))
    dlg.reference.setCurrentText("T1")
    dlg.projection.setCurrentIndex(dlg.projection.findData("T2"))
    dlg.grab().save(str(artifacts_dir / "gui_setup_dialog_cubes.png"))
    dlg.tabs.setCurrentWidget(dlg.theodolites)
    dlg.theodolites.list.setCurrentRow(0)
    qtbot.wait(50)
    dlg.grab().save(str(artifacts_dir / "gui_setup_dialog.png"))
    out = tmp_path / "hall2.json"
    assert dlg.save(str(out)), dlg.problems.text()
    expected = stand.from_dict({
        "format": "staralign.stand", "version": 1, "name": "hall 2 stand",
        "site": "integration hall", "operators": ["A. Ivanova", "B. Petrov"],
        "theodolites": [
            {"id": "T1", "plugin": "leica-geocom", "sigma_arcsec": 2.5, "reference": True,
             "settings": {"port": _port(doc, "T1"), "baud": 19200}, "serial": "300001",
             "verification_due": "2027-06-30"},
            {"id": "T2", "plugin": "leica-geocom", "sigma_arcsec": 3.0,
             "settings": {"port": _port(doc, "T2")}},
            {"id": "T3", "plugin": "manual-theodolite", "sigma_arcsec": 4.0, "settings": {},
             "model": "Wild T2"}],
        "instruments": [{"id": "st1", "kind": "star_tracker", "frame": "st1.internal",
                         "plugin": "serial-star-tracker", "sigma_arcsec": 2.0, "fov_deg": 20.0,
                         "settings": {"port": _port(doc, "st1"), "focal_mm": 50.0}}],
        "frames": [{"id": "st1.cube", "kind": "cube", "faces": csv_faces},
                   {"id": "bracket.cube", "kind": "cube", "faces": json_faces}],
        "roles": {"projection": "T2"}})
    got = stand.load(out)
    assert got == expected
    assert got.frame("st1.cube").faces["+X"] == pytest.approx(
        tuple(np.array(csv_faces["+X"]) / np.linalg.norm(csv_faces["+X"])))
    assert _settings(tmp_path).value(LAST_STAND_KEY) == str(out.resolve())
    # opened again, the dialog shows what was saved
    again = _dialog(qtbot, tmp_path, reg, path=str(out))
    assert again.theodolites.list.count() == 3 and again.reference.currentText() == "T1"
    assert again.projection.currentData() == "T2"
    assert again.theo_editor.form.fields["port"].currentText() == _port(doc, "T1")
    assert again.check()[0] == expected


def test_invalid_entries_show_every_problem(qtbot, tmp_path):
    from staralign.core.pluginapi import default_registry
    dlg = _dialog(qtbot, tmp_path, default_registry(), document=_empty())
    out = tmp_path / "bad.json"
    assert not dlg.save(str(out))
    assert "name" in dlg.problems.text() and "at least one theodolite" in dlg.problems.text()
    dlg.name.setText("x")
    ed = _device(dlg.theodolites, "T1", "leica-geocom", "-3", [("baud", "fast")])
    _device(dlg.theodolites, "T1", "manual-theodolite", "3", due="someday")
    dlg.cubes.add()
    dlg.frame_editor.id.setText("c1")
    dlg.frame_editor.faces.item(0, 0).setText("one")
    assert not dlg.save(str(out)) and not out.exists()
    text = dlg.problems.text()
    for want in ("settings.port: required", "settings.baud", "sigma_arcsec: must be positive",
                 "duplicate id 'T1'", "verification_due", "+X"):
        assert want in text, (want, text.split("\n"))
    # the settings errors are also next to their fields
    dlg.theodolites.list.setCurrentRow(0)
    ed.form.values()
    assert ed.form.errors["baud"].isVisible() and "integer" in ed.form.errors["baud"].text()
    assert ed.form.errors["port"].text() == "required"
    assert not ed.form.errors["timeout_s"].isVisible()
    dlg.grab().save(str(artifacts_dir_path() / "gui_setup_problems.png"))
    # a bad calibration file is refused naming file and line
    (tmp_path / "bad.csv").write_text("face,x,y,z\n+Q,1,0,0\n+X,1,0\n", encoding="utf-8")
    assert not dlg.frame_editor.import_faces(str(tmp_path / "bad.csv"))
    msg = dlg.frame_editor.message.text()
    assert "bad.csv:3" in msg and "'+Q'" in msg


def artifacts_dir_path() -> pathlib.Path:
    p = pathlib.Path(__file__).resolve().parents[1] / "artifacts"
    p.mkdir(exist_ok=True)
    return p


def test_failing_vendor_plugin_shows_its_traceback(qtbot, tmp_path, acme_registry):
    dlg = _dialog(qtbot, tmp_path, acme_registry, document=_empty())
    dlg.theodolites.add()
    ed = dlg.theo_editor
    ids = [ed.plugin.itemData(i) for i in range(ed.plugin.count())]
    assert "acme-at9" in ids and "acme-broken" in ids
    ed.plugin.setCurrentIndex(ed.plugin.findData("acme-broken"))
    text = _connected(qtbot, ed)
    assert "licence dongle" in text and "create failed" in text
    assert "Traceback" in ed.details and "broken_theodolite" in ed.details
    assert ed.test_result.toolTip() == ed.details
    # listed failed now: disabled, the traceback in its tooltip
    i = ed.plugin.findData("acme-broken")
    assert not ed.plugin.model().item(i).isEnabled()
    assert "broken_theodolite" in ed.plugin.itemData(i, 3)  # Qt.ToolTipRole
    dlg.grab().save(str(artifacts_dir_path() / "gui_setup_vendor_failure.png"))


def test_new_from_template_saves_and_opens(qtbot, tmp_path, pty_stand):
    """The chooser's New from template... opens the dialog on the template; the saved
    profile is the last one and its main window opens."""
    from staralign.app.gui.app import LAST_STAND_KEY, build_window
    from staralign.app.gui.main_window import MainWindow
    _, doc, _ = pty_stand
    args = argparse.Namespace(seed=1, db=str(tmp_path / "s.sqlite"),
                              settings=str(tmp_path / "settings.ini"), lang=None, delay=0.0,
                              demo=False, stand=None)
    ch = build_window(args)
    qtbot.addWidget(ch)
    ch.template_btn.click()
    dlg = ch.setup_dialog
    assert dlg.isVisible() and dlg.name.text() == stand.loads(stand.template_text()).name
    assert [t["id"] for t in dlg.doc["theodolites"]] == ["T1", "T2", "T3"]
    out = tmp_path / "mine.json"
    assert dlg.save(str(out)), dlg.problems.text()
    w = ch.window
    w.panels_now()                          # its backend and panels, made after its paint
    assert isinstance(w, MainWindow) and w.backend.profile_path == str(out)
    qtbot.addWidget(w)
    assert _settings(tmp_path).value(LAST_STAND_KEY) == str(out.resolve())
    assert stand.load(out) == stand.loads(stand.template_text())
    w.close()


# --------------------------------------------------------------------------- op picker, wizard


def _window(qtbot, tmp_path, profile, registry=None):
    from staralign.app.gui.backend import Backend
    from staralign.app.gui.main_window import MainWindow
    b = Backend(profile_path=profile, db=str(tmp_path / "s.sqlite"), registry=registry)
    w = MainWindow(b, _settings(tmp_path), delay_s=0.0)
    qtbot.addWidget(w)
    w.show()
    qtbot.waitExposed(w)
    qtbot.waitUntil(lambda: w.scan_ready, timeout=30000)
    return w


@pytest.fixture
def failing_op(tmp_path, monkeypatch):
    """A vendor distribution with one operation whose module cannot be imported."""
    from staralign.core import pluginapi as pa
    pkg = tmp_path / "badops"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("", encoding="utf-8")
    (pkg / "ops.py").write_text("raise ImportError('badops needs libfoo')\n", encoding="utf-8")
    (pkg / "plugin.json").write_text(json.dumps({"name": "badops", "contributions": [{
        "id": "badops-mean", "kind": "operation", "display_name": "Bad ops mean",
        "version": "0.1", "api_version": "1.0", "factory": "badops.ops:make",
        "description": "never loads"}]}), encoding="utf-8")
    monkeypatch.syspath_prepend(str(tmp_path))
    reg = pa.PluginRegistry()
    reg.discover(list(pa._entry_points()) + [md.EntryPoint("badops", "badops",
                                                           pa.ENTRY_POINT_GROUP)])
    return reg


def _operate(qtbot, w, served, done, timeout=60000):
    """The operator at the served stand: every 'point' prompt is answered by turning the
    telescope onto its target (the served stand's true line of sight) and confirming."""
    p = w.wizard.prompt
    while not done:
        qtbot.waitUntil(lambda: bool(done) or (p.isVisible() and p.prompt is not None),
                        timeout=timeout)
        if done:
            break
        t, dev = p.prompt.target, p.prompt.device
        key = (f"{t['frame']}:{t['face']}" if t["type"] == "autocollimation"
               else t.get("theodolite"))
        assert p.prompt.action == "point" and key, p.prompt
        served.shared.aim(dev, served.shared.target_los(dev, key))
        p.confirm_btn.click()


def test_operation_picker_lists_the_registry_and_runs_op2b(qtbot, tmp_path, pty_stand,
                                                           failing_op, artifacts_dir):
    from staralign.app.commands import scan
    from staralign.core.store import open_store
    served, doc, write = pty_stand
    reg = failing_op
    w = _window(qtbot, tmp_path, write(), registry=reg)
    combo = w.wizard.operation
    ops = reg.of_kind("operation")
    assert [combo.itemData(i) for i in range(combo.count())] == [r.id for r in ops]
    for i, r in enumerate(ops):
        tip = combo.itemData(i, 3)
        enabled = combo.model().item(i).isEnabled()
        if r.id == "badops-mean":
            assert not enabled and "libfoo" in tip and "Traceback" in tip
        else:
            assert enabled and tip == r.manifest.description
        if "no_readings" in r.manifest.capabilities:
            assert "combines stored sessions" in combo.itemText(i)
    assert combo.currentData() == "stage1-op2a"
    combo.setCurrentIndex(combo.findData("stage1-op34"))
    assert not w.wizard.start_btn.isEnabled() and "combines stored" in w.wizard.op_note.text()
    combo.setCurrentIndex(combo.findData("stage1-op2b"))
    assert w.wizard.start_btn.isEnabled() and w.backend.operation == "stage1-op2b"
    assert "op 2b" in w.wizard.title()
    w.grab_png(artifacts_dir / "gui_setup_op_picker.png")
    # op 2b's plan, as `staralign scan --stand --op stage1-op2b --points 5` plans it
    op, _ = scan.stand_operation(reg, "stage1-op2b", stand.from_dict(doc), points=5)
    want = [(ps.index, ps.spec, ps.setting) for ps in op.steps([])]
    w.connect_all()
    qtbot.waitUntil(lambda: all(w.backend.is_connected(d) for d in w.devices.ids),
                    timeout=15000)
    done = []
    w.scan_finished.connect(done.append)
    w.start_scan(5)
    assert [(ps.index, ps.spec, ps.setting) for ps in w.session.planned] == want
    _operate(qtbot, w, served, done)
    assert done == ["complete"], w.log.toPlainText()[-3000:]
    st = open_store(w.session.db_path, create=False)
    sess = st.get_session(w.session.session_id)
    steps = [o.step for o in st.observations(sess.id)]
    st.close()
    assert sess.operation == "stage1-op2b" and steps == [i for i, _, _ in want]
    assert sess.params["op"] == "stage1-op2b"
    w.close()


def test_wizard_shows_setting_tolerance_and_live_reading(qtbot, tmp_path, pty_stand,
                                                         acme_optics, artifacts_dir):
    """T3 on a motorised plugin that cannot position itself: the star steps ask the operator
    to dial the setting; the wizard shows it in DMS with its tolerance, and T3's circles
    read back live (polled) move to the setting when the instrument is turned there."""
    from staralign.core import pluginapi as pa
    from staralign.core.readings import reading_from_los
    served, doc, write = pty_stand
    reg = pa.PluginRegistry()
    reg.discover(acme_optics)
    rec = reg.get("acme-at9")
    rec.manifest = dataclasses.replace(rec.manifest, capabilities=tuple(
        c for c in rec.manifest.capabilities if c != "position"))
    d = json.loads(json.dumps(doc))
    next(t for t in d["theodolites"] if t["id"] == "T3")["plugin"] = "acme-at9"
    w = _window(qtbot, tmp_path, write(d), registry=reg)
    w.connect_all()
    qtbot.waitUntil(lambda: all(w.backend.is_connected(x) for x in w.devices.ids),
                    timeout=15000)
    w.start_scan(5)
    p = w.wizard.prompt
    star = None

    def turn_to(circle):  # the operator transits T3's telescope when the prompt's circle asks
        if served.shared.line_of_sight("T3")[1] != circle:
            served.shared.change_face("T3")

    asked = []
    for _ in range(12):                 # T3's sightings of T1 and T2 on both circles, by hand
        qtbot.waitUntil(lambda: p.isVisible() and p.prompt is not None, timeout=20000)
        if p.prompt.target["type"] == "star":
            star = p.prompt
            break
        assert p.prompt.target["type"] == "sighting"
        tgt, circle = p.prompt.target["theodolite"], p.prompt.circle
        asked.append((tgt, circle))
        turn_to(circle)
        hz, v = reading_from_los(served.shared.target_los("T3", tgt), circle)
        served.shared.point("T3", hz, v)
        p.confirm_btn.click()
        qtbot.waitUntil(lambda: p.prompt is None or not p.isVisible(), timeout=5000)
    assert asked == [("T1", "I"), ("T1", "II"), ("T2", "I"), ("T2", "II")]
    assert star is not None and star.setting is not None
    planned = w.session.planned[star.step]
    assert star.setting == planned.setting and star.tolerance_deg == planned.tolerance_deg
    wz = w.wizard
    qtbot.waitUntil(lambda: wz.step_label.text().startswith(f"Step {star.step + 1} "),
                    timeout=3000)
    hz, v = planned.setting
    assert f"Hz {format_dms(hz, 1)}" in wz.setting.text()
    assert f"V {format_dms(v, 1)}" in wz.setting.text()
    assert f"\u00b1 {format_dms(planned.tolerance_deg, 1)}" in wz.setting.text()
    assert wz.device.text() == "T3" and "circle I" in wz.setting.text()
    assert planned.payload.node.label() in wz.instruction.text()     # core.scanplan's node
    assert w.live_poll.isActive() and w.live_poll.interval() >= 500     # <= 2 Hz

    def live():
        t = wz.live.text()
        if not t.startswith("Hz "):
            return None
        a, b = t[3:].split("  V ")
        return parse_dms(a.strip()), parse_dms(b.split(" (")[0].strip())

    turn_to("I")                                       # the scan is on face I
    served.shared.point("T3", hz, v)                   # the operator dials the setting
    qtbot.waitUntil(lambda: live() is not None and abs(live()[0] - hz) < 0.01
                    and abs(live()[1] - v) < 0.01, timeout=5000)
    w.grab_png(artifacts_dir / "gui_setup_wizard_setting.png")
    with qtbot.waitSignal(w.operator.answered, timeout=10000):
        p.confirm_btn.click()
    assert not w.live_poll.isActive() or w.operator.pending is not None
    w.abort_scan()
    qtbot.waitUntil(lambda: not w.worker.running, timeout=20000)
    w.close()
