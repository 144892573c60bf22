"""The wizard's instruction before a scan follows the devices: it names the ones not
connected yet, and says to start the scan once every device is connected (in English and in
the shipped Russian translation)."""
from __future__ import annotations

import argparse


def _demo_window(qtbot, tmp_path, lang=None):
    from staralign.app.gui.app import build_window
    w = build_window(argparse.Namespace(seed=3, db=str(tmp_path / "s.sqlite"),
                                        settings=str(tmp_path / "settings.ini"), lang=lang,
                                        delay=0.0, demo=True, stand=None))
    qtbot.addWidget(w)
    w.show()
    qtbot.waitExposed(w)
    qtbot.waitUntil(lambda: w.scan_ready, timeout=30000)
    return w


def _set(qtbot, w, dev, on):
    w.set_device(dev, on)
    qtbot.waitUntil(lambda: w.backend.is_connected(dev) == on and dev not in w._busy,
                    timeout=5000)


def test_instruction_names_the_devices_left_then_says_start(qtbot, tmp_path):
    w = _demo_window(qtbot, tmp_path)
    ids = list(w.devices.ids)
    assert len(ids) >= 2 and w.wizard.mode == "idle"
    text = w.wizard.instruction.text()
    assert text.startswith("Connect the devices") and all(d in text for d in ids)
    _set(qtbot, w, ids[0], True)
    text = w.wizard.instruction.text()
    assert ", ".join(ids[1:]) in text and ids[0] + "," not in text
    for d in ids[1:]:
        _set(qtbot, w, d, True)
    assert w.wizard.instruction.text() == "All devices are connected: start the scan."
    _set(qtbot, w, ids[-1], False)                    # one drops out again: it is named
    text = w.wizard.instruction.text()
    assert text.startswith("Connect the devices") and f": {ids[-1]})" in text
    w.close()


def test_instruction_is_translated(qtbot, qapp, tmp_path):
    from staralign.app.gui.app import install_translator
    tr = install_translator(qapp, "ru")
    assert tr is not None
    try:
        w = _demo_window(qtbot, tmp_path)
        ids = list(w.devices.ids)
        assert w.wizard.instruction.text() == \
            "Подключите приборы (ещё не подключены: %1), затем начните скан.".replace(
                "%1", ", ".join(ids))
        for d in ids:
            _set(qtbot, w, d, True)
        assert w.wizard.instruction.text() == "Все приборы подключены: начните скан."
        w.close()
    finally:
        qapp.removeTranslator(tr)
