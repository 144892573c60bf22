"""Sessions cross between the Qt shell and the command line: a session started in the GUI on
a stand profile and interrupted is continued by ``staralign resume``, and one started by
``staralign scan --stand`` and interrupted is continued from the GUI's session panel (on a
stand served again on new ports). Both store a session of kind "stand" of the same shape; in
both directions no step is repeated and none skipped, and the result is an independent
re-solve of the stored observations. The stand is the virtual stand served on ptys, in
process, driven through the GeoCOM and STL/1 drivers.
"""
from __future__ import annotations

import contextlib
import io
import json

import numpy as np
import pytest
from cli_helpers import call_cli, capture_cli  # tests/ is on sys.path

SEED = 5


@pytest.fixture
def serve(pty_stands, tmp_path):
    """``serve(name)`` -> (served, profile path): the virtual stand of SEED on ptys, its
    profile written to ``tmp_path / name``."""
    def serve(name):
        s = pty_stands(SEED)
        return s.served, str(s.write(tmp_path / name))

    return serve


def _window(qtbot, db, profile, settings, delay_s=0.0):
    from staralign.app.gui.app import make_settings
    from staralign.app.gui.backend import Backend
    from staralign.app.gui.main_window import MainWindow
    w = MainWindow(Backend(profile_path=profile, db=str(db)), make_settings(str(settings)),
                   delay_s=delay_s)
    qtbot.addWidget(w)
    w.show()
    qtbot.waitExposed(w)
    qtbot.waitUntil(lambda: w.ready, timeout=30000)
    return w


def _stored(db, sid):
    from staralign.core.store import open_store
    st = open_store(str(db), create=False)
    try:
        return st.get_session(sid), [(o.step, o.data) for o in st.observations(sid)], \
            st.results(sid)
    finally:
        st.close()


def _resolved(db, sid):
    """M[st1.cube <- st1.internal] of an independent solve of the stored observations."""
    from staralign.core import export, obsfile, solver
    from staralign.core.store import open_store
    st = open_store(str(db), create=False)
    try:
        doc = export.observation_document(st, sid)
    finally:
        st.close()
    return solver.solve(obsfile.from_dict(doc)).transition("st1.internal", "st1.cube")


def _assert_stored_result_is_the_resolve(db, sid):
    (r,) = [r for r in _stored(db, sid)[2] if (r.src, r.dst) == ("st1.internal", "st1.cube")]
    ref = _resolved(db, sid)
    assert np.allclose(np.array(r.matrix), ref.matrix, atol=1e-12)


def test_gui_session_interrupted_then_resumed_by_the_command_line(qtbot, tmp_path, serve):
    served, profile = serve("stand.json")
    db = tmp_path / "s.sqlite"
    w = _window(qtbot, db, profile, tmp_path / "settings.ini", delay_s=0.1)
    w.connect_all()
    qtbot.waitUntil(lambda: all(w.devices.state_text(i) == "connected" for i in w.devices.ids),
                    timeout=10000)
    w.start_scan(5)
    qtbot.waitUntil(lambda: len(w.session.done) >= 3, timeout=20000)
    with qtbot.waitSignal(w.scan_finished, timeout=10000) as fin:
        w.wizard.abort_btn.click()
    assert fin.args == ["interrupted"]
    sid, total = w.session.session_id, len(w.session.steps)
    w.close()                                      # the GUI lets go of the devices
    sess, before, _ = _stored(db, sid)
    assert sess.params["kind"] == "stand" and sess.params["op"] == "stage1-op2a"
    assert sess.effective_status != "complete" and 3 <= len(before) < total

    r = capture_cli("resume", sid, "--db", db, "--json-lines")
    assert r.code == 0, r.err
    lines = [json.loads(x) for x in r.out.splitlines()]
    assert lines[0]["resume"] is True and lines[0]["stored"] == len(before)
    acks = [d["step"] for d in lines if "observation" in d]
    assert acks == list(range(len(before), total))
    sess, after, _ = _stored(db, sid)
    assert sess.effective_status == "complete"
    assert [s for s, _ in after] == list(range(total))        # none twice, none skipped
    assert after[:len(before)] == before                       # the GUI's readings kept
    _assert_stored_result_is_the_resolve(db, sid)


class _StopAfter:
    """``--json-lines`` stdout that stops the served stand once step ``n`` is acknowledged."""

    def __init__(self, served, n):
        self.served, self.n, self.buf, self.steps = served, n, "", []

    def write(self, text):
        self.buf += text
        while "\n" in self.buf:
            line, self.buf = self.buf.split("\n", 1)
            doc = json.loads(line)
            if "observation" in doc:
                self.steps.append(doc["step"])
                if doc["step"] == self.n:
                    self.served.stop()           # the stand goes away (cables pulled)
        return len(text)

    def flush(self):
        pass

    def isatty(self):
        return False


def test_cli_session_interrupted_then_resumed_from_the_gui(qtbot, tmp_path, serve):
    first, profile = serve("first.json")
    db = tmp_path / "s.sqlite"
    out = _StopAfter(first, 4)
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        code = call_cli(["scan", "--stand", profile, "--op", "stage1-op2a", "--db", db,
                         "--points", "5", "--timeout", "1", "--json-lines"])
    assert code == 2 and out.steps == list(range(5))
    sess, before, _ = _stored(db, 1)
    assert sess.effective_status == "interrupted" and [s for s, _ in before] == list(range(5))

    _, again = serve("again.json")       # the same stand, on new ports
    w = _window(qtbot, db, again, tmp_path / "settings.ini")
    qtbot.waitUntil(lambda: w.session_panel.resume_btn.isEnabled(), timeout=5000)
    assert w.session_panel.resumable.currentData() == 1
    with qtbot.waitSignal(w.scan_finished, timeout=30000) as fin:
        w.session_panel.resume_btn.click()
    assert fin.args == ["complete"]
    total = len(w.session.steps)
    w.close()
    sess, after, _ = _stored(db, 1)
    assert sess.effective_status == "complete" and total == sess.planned_steps
    assert [s for s, _ in after] == list(range(total))
    assert after[:5] == before
    _assert_stored_result_is_the_resolve(db, 1)
