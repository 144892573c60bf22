"""What a refresh of the window does during and after a live scan (issue 17: the GUI's event
loop late by p95 <= 16 ms with the 3D view live). Structure, not wall times: the refresh tick
only does the labels and hands the rest on as slices, one per turn of the event loop; each
slice updates one view; a cell or plot item is set only when what it shows changed; the end
of a scan is shown in slices of bounded size, ``scan_finished`` after the last one; the GUI
thread never waits for a 3D render, and the last picture shows the final state; between two
solutions the results table sets only the cells that differ.

Screenshots: tests/artifacts/gui_refresh_*.png (during the scan and at its end).
"""
from __future__ import annotations

import argparse
import threading

import numpy as np
import pytest
from PySide6.QtWidgets import QApplication, QHeaderView

POINTS = 8


class _Counts:
    """Per slice of the main window (``MainWindow._next_slice``): which views it updated and
    how many cells / plot items it set."""

    def __init__(self):
        self.current: dict | None = None
        self.slices: list[dict] = []
        self.outside: list[str] = []        # view updates made outside any slice
        self.results: list = []             # the worker's StepResults, as they came

    def hit(self, what: str, n: int = 1) -> None:
        if self.current is None:
            self.outside.append(what)
        else:
            self.current[what] = self.current.get(what, 0) + n


@pytest.fixture
def counted(monkeypatch):
    from staralign.app.gui import main_window as mw
    counts = _Counts()
    orig = mw.MainWindow._next_slice
    orig_result = mw.MainWindow._on_result

    def on_result(self, res):
        counts.results.append(res)
        orig_result(self, res)
    monkeypatch.setattr(mw.MainWindow, "_on_result", on_result)

    def next_slice(self):
        counts.current = {}
        try:
            orig(self)
        finally:
            counts.slices.append(counts.current)
            counts.current = None
    monkeypatch.setattr(mw.MainWindow, "_next_slice", next_slice)
    return counts


def _window(qtbot, tmp_path):
    from staralign.app.gui.app import build_window
    w = build_window(argparse.Namespace(seed=3, db=str(tmp_path / "s.sqlite"),
                                        settings=str(tmp_path / "settings.ini"), lang=None,
                                        delay=0.02, demo=True, stand=None))
    qtbot.addWidget(w)
    w.resize(1600, 1000)
    w.show()
    qtbot.waitExposed(w)
    qtbot.waitUntil(lambda: w.ready, timeout=30000)
    w.connect_all()
    qtbot.waitUntil(lambda: all(w.backend.is_connected(d) for d in w.devices.ids),
                    timeout=10000)
    return w


def _count_views(w, counts: _Counts) -> list:
    """Count, per slice, the views updated (``set_results``, ``plots.refresh``), the cells
    set in the results tables (``dataChanged``) and the plot items set (``setData``)."""
    p, r = w.plots, w.results
    for name, obj in (("set_results", r), ("plots.refresh", p)):
        meth = name.split(".")[-1]
        orig = getattr(obj, meth)

        def wrap(*a, _orig=orig, _name=name, **k):
            counts.hit(_name)
            return _orig(*a, **k)
        setattr(obj, meth, wrap)
    items = [p.planned, p.taken, p.arrows, p.c_dir, p.c_roll, p.c_chi, p.c_dof, p.p_dir,
             p.p_roll, p.r_dir, p.r_roll]
    for it in items:
        orig = it.setData

        def set_data(*a, _orig=orig, **k):
            counts.hit("setData")
            return _orig(*a, **k)
        it.setData = set_data
    for name, t in (("cells", r.table), ("reading cells", r.readings_table),
                    ("uncontrolled cells", r.uncontrolled_table)):
        t.model().dataChanged.connect(lambda *_a, _n=name: counts.hit(_n))
        orig = t.setItem

        def set_item(*a, _orig=orig, _n=name):
            counts.hit(_n + " created")
            return _orig(*a)
        t.setItem = set_item
    return items


def test_refresh_in_slices_touching_only_what_changed(qtbot, tmp_path, counted,
                                                      artifacts_dir):
    from staralign.app.gui.results import COLUMNS, READING_CHUNK, READING_COLUMNS
    w = _window(qtbot, tmp_path)
    _count_views(w, counted)
    v = w.view3d
    waits, submitted = [], []
    orig_render_now = v.render_now
    v.render_now = lambda *a, **k: waits.append(1) or orig_render_now(*a, **k)
    orig_submit = v._thread.submit

    def submit(snap):
        submitted.append(snap)
        orig_submit(snap)
    v._thread.submit = submit
    renders = []
    orig_apply = v.apply
    v.apply = lambda snap: renders.append(threading.current_thread()) or orig_apply(snap)
    at_finish = {}

    def finished(status):
        at_finish.update(status=status, pending=list(w._slices),
                         readings=w.results.readings_table.rowCount(),
                         rows=w.results.table.rowCount())
    w.scan_finished.connect(finished)
    shot = []

    def grab_mid():             # half the points shown (a refresh has drawn them)
        if w.plots._n_taken >= POINTS // 2 and not w._slices and not shot:
            shot.append(w.grab_png(str(artifacts_dir / "gui_refresh_during.png")))
            waits.clear()                    # (the screenshot waits for its picture)
        return bool(shot) or bool(at_finish)
    w.start_scan(POINTS)
    assert set(counted.outside) == {"setData"}     # the plots cleared for the new scan
    counted.outside.clear()
    qtbot.waitUntil(grab_mid, timeout=60000)
    qtbot.waitUntil(lambda: bool(at_finish), timeout=60000)
    assert at_finish["status"] == "complete"

    # the views were updated by slices only, one view a slice, none from the tick itself
    assert counted.outside == []
    ran = [s for s in counted.slices if s]
    assert sum("set_results" in s for s in ran) >= 2
    assert sum("plots.refresh" in s for s in ran) >= 2
    assert all(("set_results" in s) + ("plots.refresh" in s) <= 1 for s in ran)
    # bounded work a slice: a results row is COLUMNS cells, the readings READING_CHUNK rows
    n_rows = at_finish["rows"]
    assert n_rows >= 2
    for s in ran:
        assert s.get("cells", 0) <= 4 * n_rows * COLUMNS, s   # text, tip, colours, font
        assert s.get("reading cells", 0) <= 4 * READING_CHUNK * READING_COLUMNS, s
        assert s.get("reading cells created", 0) <= READING_CHUNK * READING_COLUMNS, s
    # the end of the scan: the verdict's readings in several slices, all in place (and
    # nothing left to run) when scan_finished is emitted
    verdict = w.session.verdict
    assert verdict is not None and at_finish["readings"] == len(verdict.readings)
    assert at_finish["pending"] == []
    filled = [s for s in ran if s.get("reading cells created")]
    assert len(filled) == -(-len(verdict.readings) // READING_CHUNK) >= 2
    # its columns measured after the last part (held meanwhile), each fitting its contents
    rt = w.results.readings_table
    h = rt.horizontalHeader()
    QApplication.processEvents()
    for c in range(h.count() - 1):
        assert h.sectionResizeMode(c) == QHeaderView.ResizeToContents
        assert h.sectionSize(c) >= rt.sizeHintForColumn(c)
    # the GUI thread never waited for a 3D picture; every render ran on the render thread
    assert waits == []
    main = threading.main_thread()
    assert renders and all(t is not main for t in renders)

    # nothing new: a refresh tick queues nothing; a forced redraw of the same data sets no
    # cell, creates no item and calls no setData
    n = len(counted.slices)
    w._refresh()
    qtbot.wait(50)
    assert len(counted.slices) == n
    before = {k: sum(s.get(k, 0) for s in counted.slices) for k in (
        "cells", "cells created", "setData", "reading cells")}
    w._dirty = True
    w._refresh()
    qtbot.waitUntil(lambda: not w._slices, timeout=5000)
    after = {k: sum(s.get(k, 0) for s in counted.slices) for k in before}
    assert sum("set_results" in s for s in counted.slices[n:]) == 1
    assert sum("plots.refresh" in s for s in counted.slices[n:]) == 1
    assert after == before, (before, after)

    # the 3D view's last picture is of the final state (rendered on its own, not stale):
    # the final solution's attitudes and stars, the camera on the last reading taken
    qtbot.waitUntil(lambda: not v.dirty and v._shown_seq == v._seq, timeout=20000)
    last = submitted[-1].payload
    assert v._shown_seq == submitted[-1].seq
    assert len(last.stars) == len(w.last.stars) == POINTS
    assert last.step is w.session.steps[-1] and w.last.step is last.step
    assert str(last.step.point + 1) in v.caption.text()
    assert set(last.attitudes) == set(w.last.attitudes)
    for k, m in w.last.attitudes.items():
        assert np.array_equal(last.attitudes[k], m), k
    QApplication.processEvents()
    w.grab().save(str(artifacts_dir / "gui_refresh_end.png"))
    w.close()
    _only_changed_cells(qtbot, counted.results)


def _only_changed_cells(qtbot, got: list) -> None:
    """Between two solutions of the scan (``got``: its StepResults) only the cells whose
    text or tooltip differ are set (the set of changed cells computed independently from two
    fresh panels); the same solution twice sets nothing; the columns fit their contents
    afterwards although they are measured once per update."""
    from staralign.app.gui.results import ResultsPanel
    full = [g for g in got if len(g.transitions) == len(got[-1].transitions)]
    assert len(full) >= 3
    a, b = full[-3], full[-1]

    def panel():
        p = ResultsPanel()
        qtbot.addWidget(p)
        p.resize(1100, 300)
        p.show()
        return p

    def cells(p):
        t = p.table
        return {(r, c): (t.item(r, c).text(), t.item(r, c).toolTip())
                for r in range(t.rowCount()) for c in range(t.columnCount())}
    pa, pb = panel(), panel()
    pa.set_results(a.transitions, a.chi2, a.dof)
    pb.set_results(b.transitions, b.chi2, b.dof)
    want = {k for k, x in cells(pa).items() if cells(pb)[k] != x}
    assert want                                  # the estimate moved between them
    touched, created = set(), []
    pa.table.model().dataChanged.connect(
        lambda tl, br, *_: touched.update((r, c) for r in range(tl.row(), br.row() + 1)
                                          for c in range(tl.column(), br.column() + 1)))
    orig = pa.table.setItem
    pa.table.setItem = lambda *x: created.append(x) or orig(*x)
    pa.set_results(a.transitions, a.chi2, a.dof)
    assert touched == set() and created == []
    pa.set_results(b.transitions, b.chi2, b.dof)
    assert touched == want and created == []
    assert cells(pa) == cells(pb)
    # the columns were measured once, after the update: each fits its contents
    QApplication.processEvents()
    h = pa.table.horizontalHeader()
    for c in range(h.count() - 1):               # the last one stretches
        assert h.sectionResizeMode(c) == QHeaderView.ResizeToContents
        assert h.sectionSize(c) >= pa.table.sizeHintForColumn(c)
