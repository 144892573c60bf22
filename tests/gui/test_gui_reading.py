"""The hand-read reading form (app/gui/reading_form.py): DMS and decimal typed on either face,
face II converted to face I, the repeat statistics against an independent numpy computation,
and Accept / Retake / Reject with a reason / Abort through the GUI operator on a real scan
runner and store (the form in the operator's prompt panel, wired as the main window wires
it). Screenshot: tests/artifacts/gui_reading_form.png.
"""
from __future__ import annotations

import math
import threading
import types

import numpy as np
import pytest
from staralign.core.rotations import format_dms, parse_dms

SIGMA = 2.0
SETUP = {"theodolites": [{"id": "T1", "sigma_arcsec": SIGMA}, {"id": "T2", "sigma_arcsec": 3.0}]}


def _prompt(step=0, circle="I", history=(), sigma=SIGMA, repeat=0):
    from staralign.app.gui.reading_form import ReadingPrompt
    return ReadingPrompt(step=step, action="read", device="T1", circle=circle,
                         target={"type": "sighting", "theodolite": "T2"},
                         instruction="Sight T2 from T1", repeat=repeat, repeats=4,
                         history=tuple(history), sigma_arcsec=sigma)


@pytest.fixture
def form(qtbot):
    from staralign.app.gui.reading_form import ReadingForm
    f = ReadingForm()
    qtbot.addWidget(f)
    f.show()
    got = []
    f.answered.connect(lambda k, v: got.append((k, v)))
    f.got = got
    return f


def test_dms_and_decimal_are_both_accepted(form):
    form.set_prompt(_prompt())
    form.hz.setText("123 45 06.7")
    form.v.setText("88°30'00\"")
    form.accept_btn.click()
    assert form.got == [("ok", {"hz_deg": parse_dms("123 45 06.7"), "v_deg": 88.5,
                                "circle": "I"})]
    form.set_prompt(_prompt(step=1))
    form.hz.setText("123.75186")
    form.v.setText("88,5")
    form.accept_btn.click()
    assert form.got[-1] == ("ok", {"hz_deg": 123.75186, "v_deg": 88.5, "circle": "I"})
    # malformed, out of range, or a V of the other face: refused in the form, naming it
    form.set_prompt(_prompt(step=2))
    for hz, v, msg in (("12x", "88", "Hz:"), ("400", "88", "outside 0°..360°"),
                       ("12", "271.5", "circle-II reading, but circle I")):
        form.hz.setText(hz)
        form.v.setText(v)
        assert msg in form.error.text()              # live, as it is typed
        form.accept_btn.click()
        assert len(form.got) == 2 and msg in form.error.text()


def test_face_two_reading_is_converted_and_shown(form):
    form.set_prompt(_prompt(circle="II"))
    assert form.circle.currentText() == "II"
    form.hz.setText("303 45 06.7")
    form.v.setText("271 30 00")
    hz1 = (parse_dms("303 45 06.7") - 180.0) % 360.0     # Hz_I = Hz_II - 180
    v1 = 360.0 - parse_dms("271 30 00")                  # V_I = 360 - V_II
    assert form.face_one.text().startswith(f"Hz {format_dms(hz1, 1)}  V {format_dms(v1, 1)}")
    assert form.face_one.text().startswith("Hz 123°45'06.7\"  V 88°30'00.0\"")
    assert "face II" in form.face_one.text()
    # the typed row of the statistics is the face-I direction
    (row,) = form.current.rows
    assert (row.hz_deg, row.v_deg) == pytest.approx((hz1, v1), abs=1e-12)
    form.accept_btn.click()      # the raw reading goes to the store, with its circle
    assert form.got == [("ok", {"hz_deg": parse_dms("303 45 06.7"), "v_deg": 271.5,
                                "circle": "II"})]


def _history():
    """Four stored readings of T1 -> T2 on face I (one 12" off in Hz), one on face II, and
    one rejected."""
    from staralign.app.gui.reading_form import StoredReading
    base = parse_dms("123 45 06.0")
    hz = [base, base + 1.5 / 3600, base - 1.0 / 3600, base + 12.0 / 3600]
    v = [88.5, 88.5 + 0.8 / 3600, 88.5 - 1.2 / 3600, 88.5 + 0.5 / 3600]
    out = [StoredReading(10 + k, k, h, vv, "I")
           for k, (h, vv) in enumerate(zip(hz, v, strict=True))]
    out.append(StoredReading(20, 4, (base + 180) % 360, 360 - 88.5, "II"))
    out.append(StoredReading(21, 5, base + 40 / 3600, 88.5, "I", excluded=True))
    return out


def _independent(hz_deg, v_deg, sigma):
    """Circular mean, sample RMS (on-sky Hz, V) and the median/MAD 3-sigma flags, numpy only."""
    hz, v = np.radians(hz_deg), np.asarray(v_deg)
    c = np.degrees(np.angle(np.mean(np.exp(1j * hz)))) % 360
    d_hz = ((np.asarray(hz_deg) - c + 180) % 360 - 180) * 3600 * np.sin(np.radians(np.median(v)))
    d_v = (v - np.median(v)) * 3600
    keep = np.ones(len(hz), bool)
    for d in (d_hz, d_v):
        mad = 1.4826 * np.median(np.abs(d - np.median(d)))
        keep &= np.abs(d - np.median(d)) <= 3 * max(mad, sigma)
    hk, vk = np.asarray(hz_deg)[keep], v[keep]
    mean_hz = np.degrees(np.angle(np.mean(np.exp(1j * np.radians(hk))))) % 360
    mean_v = vk.mean()
    dev = ((hk - mean_hz + 180) % 360 - 180) * 3600
    return (mean_hz, mean_v, dev.std(ddof=1) * math.sin(math.radians(mean_v)),
            (vk * 3600).std(ddof=1), ~keep)


def test_repeat_statistics_equal_an_independent_computation(form, artifacts_dir):
    hist = _history()
    form.set_prompt(_prompt(step=6, history=hist))
    face_one = [h for h in hist if h.circle == "I" and not h.excluded]
    # before anything is typed: the stored repeats on face I only (face II and the rejected
    # reading are not in them; the rejected one is listed, struck out)
    mhz, mv, rhz, rv, out = _independent([h.hz_deg for h in face_one],
                                         [h.v_deg for h in face_one], SIGMA)
    st = form.current.stats
    assert st.n == 3 and out.tolist() == [False, False, False, True]
    assert (st.hz_deg, st.v_deg) == pytest.approx((mhz, mv), abs=1e-10)
    assert (st.hz_sky_rms_arcsec, st.v_rms_arcsec) == pytest.approx((rhz, rv), rel=1e-9)
    rows = form.current.rows
    assert [r.reading.step for r in rows] == [0, 1, 2, 3, 5]
    assert [r.outlying for r in rows] == [False, False, False, True, False]
    assert not rows[-1].used and form.table.item(4, 5).text() == "rejected"
    assert "outlying" in form.table.item(3, 5).text()
    assert f"{rhz:.1f}\" = {rhz / SIGMA:.2f} σ" in form.summary.text()
    assert f"n = 3, mean Hz {format_dms(mhz, 1)}" in form.summary.text()
    # the outlying stored repeat is selected, ready to be rejected
    assert form.selected_reading().observation_id == 13 and form.reject_btn.isEnabled()
    # typing a reading updates them at once, before it is accepted
    form.hz.setText("123 45 07.0")
    form.v.setText("88 30 00.4")
    typed = (parse_dms("123 45 07.0"), parse_dms("88 30 00.4"))
    mhz, mv, rhz, rv, out = _independent([h.hz_deg for h in face_one] + [typed[0]],
                                         [h.v_deg for h in face_one] + [typed[1]], SIGMA)
    st = form.current.stats
    assert st.n == 4 and out.tolist() == [False, False, False, True, False]
    assert (st.hz_deg, st.v_deg) == pytest.approx((mhz, mv), abs=1e-10)
    assert (st.hz_sky_rms_arcsec, st.v_rms_arcsec) == pytest.approx((rhz, rv), rel=1e-9)
    typed_row = form.current.rows[-1]
    assert typed_row.reading is None and form.table.item(5, 5).text() == "typed, not stored"
    want = ((typed[0] - mhz + 180) % 360 - 180) * 3600 * math.sin(math.radians(mv))
    assert typed_row.dhz_sky_arcsec == pytest.approx(want, abs=1e-6)
    assert form.table.item(5, 3).text() == f"{want:+.1f}\""
    form.resize(720, 560)
    form.grab().save(str(artifacts_dir / "gui_reading_form.png"))
    # on face II the statistics are those of the face-II readings
    form.circle.setCurrentText("II")
    assert form.current.stats.n == 1 and len(form.current.rows) == 1


# --------------------------------------------------------------------------- with the runner

class _Sightings:
    """A plan of ``n`` repeated sightings T1 -> T2 on face I (a resumable procedure)."""

    def __init__(self, n):
        from staralign.core.runner import PlannedStep
        self.total = n
        self.plan = [PlannedStep(k, "sighting", {"type": "sighting", "theodolite": "T1",
                                                  "target": "T2", "circle": "I", "repeat": k},
                                 "T1", repeats=n) for k in range(n)]

    def steps(self, taken):
        done = {o.step for o in taken}
        return [s for s in self.plan if s.index not in done]


@pytest.fixture
def stand(qtbot, tmp_path):
    """A store, a session, the prompt panel and the GUI operator wired as in the main window,
    and ``run(n)`` -> (thread, outcome list, measured step list) running a ScanRunner whose
    steps are read by hand through the operator."""
    from staralign.app.gui.panels import PromptPanel
    from staralign.app.gui.worker import GuiOperator
    from staralign.core.runner import ScanControl, ScanRunner
    from staralign.core.session import Prompt, observation
    from staralign.core.store import open_store
    db = tmp_path / "r.sqlite"
    panel = PromptPanel()
    qtbot.addWidget(panel)
    op = GuiOperator()
    op.asked.connect(panel.ask)
    panel.answered.connect(op.answer)
    box = {}

    def run(n):
        out, measured = [], []
        proc = _Sightings(n)
        control = ScanControl()
        op.control = control

        def work():
            st = open_store(db)
            sid = st.create_session(operator="ivanov", stand="bench", operation="test",
                                    setup=SETUP, planned_steps=n)
            box["sid"] = sid
            sess = types.SimpleNamespace(store=st, session_id=sid,
                                         plan=types.SimpleNamespace(setup=SETUP),
                                         backend=types.SimpleNamespace(operator_name="ivanov"),
                                         forget=lambda step: box.setdefault("forgot", step))
            op.bind(sess)

            def measure(ps):
                measured.append(ps.index)
                r = op.read(Prompt(step=ps.index, action="read", device="T1", circle="I",
                                   target=ps.target, instruction="Sight T2 from T1",
                                   repeat=ps.repeat, repeats=ps.repeats))
                return observation(ps.spec, types.SimpleNamespace(
                    hz_deg=r["hz_deg"], v_deg=r["v_deg"], circle=r["circle"],
                    as_dict=lambda: {}))
            try:
                out.append(ScanRunner(st, sid, proc, measure, control=control).run())
            finally:
                op.bind(None)
                st.close()
        th = threading.Thread(target=work)
        th.start()
        return th, out, measured

    def store():
        return open_store(db, create=False)

    box.update(panel=panel, op=op, run=run, store=store)
    yield box
    if op.pending is not None:
        op.answer("abort")


def _type(qtbot, panel, step, hz, v="88 30 00", n_stored=None):
    qtbot.waitUntil(lambda: panel.isVisible() and panel.prompt is not None
                    and panel.prompt.step == step and panel.form_box.isEnabled(), timeout=5000)
    if n_stored is not None:
        assert len(panel.form_box.history) == n_stored
    panel.hz.setText(hz)
    panel.v.setText(v)
    panel.form_box.accept_btn.click()


def test_reject_with_a_reason_keeps_the_row_and_the_step_is_taken_again(qtbot, stand,
                                                                        artifacts_dir):
    panel, run = stand["panel"], stand["run"]
    th, out, measured = run(4)
    _type(qtbot, panel, 0, "123 45 06.0", n_stored=0)
    _type(qtbot, panel, 1, "123 45 07.5", n_stored=1)
    _type(qtbot, panel, 2, "123 45 18.0", n_stored=2)       # 12" off: an outlying repeat
    # step 3: the three stored repeats come with the prompt, the outlying one flagged
    qtbot.waitUntil(lambda: panel.prompt is not None and panel.prompt.step == 3, timeout=5000)
    form = panel.form_box
    assert [r.step for r in form.history] == [0, 1, 2]
    form.hz.setText("123 45 05.5")
    form.v.setText("88 30 00")
    assert [r.outlying for r in form.current.rows] == [False, False, True, False]
    assert form.selected_reading().step == 2
    panel.resize(720, 640)
    panel.grab().save(str(artifacts_dir / "gui_reading_form_prompt.png"))
    form.reject_btn.click()
    dlg = form.reason_dialog
    assert dlg is not None and dlg.isVisible() and not dlg.ok_btn.isEnabled()   # reason needed
    dlg.reason.setText("  theodolite bumped  ")
    dlg.ok_btn.click()
    # the worker rejected it and asks step 3 again, with what was typed kept
    qtbot.waitUntil(lambda: "rejected" in form.notice.text() and form.isEnabled(),
                    timeout=5000)
    assert form.hz.text() == "123 45 05.5" and [r.excluded for r in form.history] == [
        False, False, True]
    assert [r.outlying for r in form.current.rows] == [False, False, False, False]
    form.accept_btn.click()
    # the runner re-plans: step 2 is taken again, then the scan is complete
    _type(qtbot, panel, 2, "123 45 06.5")
    th.join(10)
    assert out and out[0].status == "complete" and measured == [0, 1, 2, 3, 2]
    st = stand["store"]()
    try:
        sid = stand["sid"]
        rows = [(o.step, o.attempt, o.excluded) for o in st.observations(sid)]
        assert rows == [(0, 0, False), (1, 0, False), (2, 0, True), (2, 1, False),
                        (3, 0, False)]
        rejected = next(o for o in st.observations(sid) if o.excluded)
        assert rejected.data["hz_deg"] == pytest.approx(parse_dms("123 45 18.0"))
        (a,) = [a for a in st.audit_log(sid) if a.what == "observation.exclude"]
        assert (a.who, a.why, a.ref["observation"], a.ref["step"]) == (
            "ivanov", "theodolite bumped", rejected.id, 2)
    finally:
        st.close()
    assert stand["forgot"] == 2


def test_reject_refused_by_the_store_is_shown(qtbot, stand):
    """A reason the store refuses (too long) is shown in the form; nothing is excluded."""
    from staralign.core.store import MAX_REASON_CHARS
    panel, run = stand["panel"], stand["run"]
    th, out, _ = run(2)
    _type(qtbot, panel, 0, "10")
    qtbot.waitUntil(lambda: panel.prompt is not None and panel.prompt.step == 1, timeout=5000)
    form = panel.form_box
    form.reject_reading(form.history[0], "x" * (MAX_REASON_CHARS + 5))
    qtbot.waitUntil(lambda: "not rejected" in form.notice.text(), timeout=5000)
    assert "at most" in form.notice.text() and form.isEnabled()
    assert not any(r.excluded for r in form.history)
    form.abort_btn.click()
    th.join(10)
    assert out[0].status == "interrupted"


def test_retake_asks_the_same_step_again_and_stores_nothing_of_it(qtbot, stand):
    panel, run = stand["panel"], stand["run"]
    th, out, measured = run(2)
    qtbot.waitUntil(lambda: panel.prompt is not None and panel.prompt.step == 0, timeout=5000)
    panel.hz.setText("123 45 06")
    panel.v.setText("88 30")
    panel.form_box.retake_btn.click()
    # asked again, the fields empty
    qtbot.waitUntil(lambda: measured == [0, 0] and panel.prompt is not None, timeout=5000)
    assert panel.hz.text() == "" and panel.prompt.step == 0
    _type(qtbot, panel, 0, "200", n_stored=0)
    _type(qtbot, panel, 1, "200 00 01", n_stored=1)
    th.join(10)
    assert out[0].status == "complete" and measured == [0, 0, 1]
    st = stand["store"]()
    try:
        assert [o.data["hz_deg"] for o in st.observations(stand["sid"])] == pytest.approx(
            [200.0, 200 + 1 / 3600])
    finally:
        st.close()


def test_abort_interrupts_the_session(qtbot, stand):
    panel, run = stand["panel"], stand["run"]
    th, out, measured = run(3)
    _type(qtbot, panel, 0, "15")
    qtbot.waitUntil(lambda: panel.prompt is not None and panel.prompt.step == 1, timeout=5000)
    panel.form_box.abort_btn.click()
    th.join(10)
    assert out[0].status == "interrupted" and "aborted by the operator at step 2" in out[0].error
    assert not panel.isVisible() and measured == [0, 1]
    st = stand["store"]()
    try:
        assert [o.step for o in st.observations(stand["sid"])] == [0]
        assert st.get_session(stand["sid"]).status == "interrupted"
    finally:
        st.close()
