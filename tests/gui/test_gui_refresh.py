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
    """Count, per slice, the views updated (``set_results``, the results' ``show_detail``,
    ``plots.refresh_fov``, ``plots.refresh_history``), the cells set in the results tables
    (``dataChanged``) and the plot items set (``setData``)."""
    p, r = w.plots, w.results
    for name, obj in (("set_results", r), ("show_detail", r), ("plots.refresh_fov", p),
                      ("plots.refresh_history", p)):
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
    views = ("set_results", "show_detail", "plots.refresh_fov", "plots.refresh_history")
    for view in views:
        assert sum(view in s for s in ran) >= 2, view
    assert all(sum(view in s for view in views) <= 1 for s in ran)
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
    assert sum("plots.refresh_fov" in s for s in counted.slices[n:]) == 1
    assert sum("plots.refresh_history" in s for s in counted.slices[n:]) == 1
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


# -- the plots: what a refresh repaints (issue 17's lateness maximum: pyqtgraph's repaints)

def _plots(qtbot):
    """A shown ScanPlots with a 26-point cross planned and the planner's prediction."""
    from types import SimpleNamespace

    from staralign.app.gui.plots import ScanPlots
    p = ScanPlots()
    qtbot.addWidget(p)
    p.resize(330, 620)
    p.show()
    qtbot.waitExposed(p)
    nodes = [(x, 0.0) for x in np.linspace(-6, 6, 13)] + [(0.0, y)
                                                           for y in np.linspace(-6, 6, 13)]
    p.reset(nodes)
    plan = SimpleNamespace(points=len(nodes), star_sigma=lambda: 3.0,
                           theodolite_sigma_arcsec=2.0, fov_deg=20.0)
    p.set_prediction(SimpleNamespace(plan=plan, direction_arcsec=2.6, roll_arcsec=11.0))
    return p, nodes


def _star(x_deg, y_deg, dx_arcsec=0.0):
    """A StarPoint measured at (x, y) deg, predicted ``dx_arcsec`` beside it in x."""
    from staralign.app.gui.backend import StarPoint

    def unit(x, y):
        v = np.array([np.tan(np.radians(x)), np.tan(np.radians(y)), 1.0])
        return v / np.linalg.norm(v)
    return StarPoint(0, (x_deg, y_deg), unit(x_deg, y_deg),
                     unit(x_deg - dx_arcsec / 3600.0, y_deg), None)


class _Paints:
    """Paint events of the plots' views (their viewports), counted by an event filter."""

    def __init__(self, plots):
        from PySide6.QtCore import QEvent, QObject

        class Filter(QObject):
            def eventFilter(s, obj, ev):  # noqa: N802, N805 (Qt API)
                if ev.type() == QEvent.Type.Paint:
                    self.n[obj.parent().objectName()] += 1
                return False
        self.n = {}
        self.filter = Filter()
        for w in (plots.fov_widget, plots.sigma_widget, plots.chi_widget):
            view = w.layout().itemAt(1).widget()
            self.n[view.objectName()] = 0
            view.viewport().installEventFilter(self.filter)

    def reset(self):
        for k in self.n:
            self.n[k] = 0


def _settle(qtbot):
    qtbot.wait(60)
    QApplication.processEvents()


def test_plots_a_refresh_that_changes_nothing_repaints_nothing(qtbot, artifacts_dir):
    """An unchanged refresh sets no data and paints no plot; a new point repaints the cross
    and the sigmas (the tab on show), not the chi-square tab behind them; the symbols of the
    curves are drawn once (their atlas keeps one symbol, not two more at each setData)."""
    p, nodes = _plots(qtbot)
    paints = _Paints(p)
    stars = []
    for k in range(6):
        stars.append(_star(*nodes[k], dx_arcsec=1.0 + 0.1 * k))
        p.add_history(k + 1, 30.0 / (k + 1), 90.0 / (k + 1), 2.0 * k, 2 * k)
        p.refresh(stars)
        _settle(qtbot)
    paints.reset()
    calls = []
    for it in (p.planned, p.taken, p.arrows, p.c_dir, p.c_roll, p.c_chi, p.c_dof):
        orig = it.setData
        it.setData = lambda *a, _o=orig, _it=it, **k: calls.append(_it) or _o(*a, **k)
    p.set_planned(nodes)
    p.refresh(list(stars))
    _settle(qtbot)
    assert calls == [] and paints.n == {"plot-fov": 0, "plot-sigma": 0, "plot-chi": 0}
    stars.append(_star(*nodes[6], dx_arcsec=2.0))
    p.add_history(7, 4.0, 12.0, 12.0, 12)
    p.refresh(stars)
    _settle(qtbot)
    assert paints.n["plot-fov"] >= 1 and paints.n["plot-sigma"] >= 1
    assert paints.n["plot-chi"] == 0
    assert p.c_chi not in calls and p.c_dof not in calls
    for c in (p.c_dir, p.c_roll):
        assert len(c.scatter.fragmentAtlas) == 1
    p.grab().save(str(artifacts_dir / "gui_refresh_plots_sigma.png"))
    # the chi-square tab chosen: its curves drawn then, with the whole history
    p.tabs.setCurrentWidget(p.chi_widget)
    _settle(qtbot)
    assert np.array_equal(p.c_chi.yData, [h[3] for h in p.hist])
    assert np.array_equal(p.c_dof.xData, [h[0] for h in p.hist])
    assert len(p.c_chi.scatter.fragmentAtlas) == 1
    p.grab().save(str(artifacts_dir / "gui_refresh_plots_chi.png"))


def test_plots_ranges_are_set_not_auto(qtbot):
    """No auto range (pyqtgraph measures every item at each repaint after a setData): each
    plot's range is set when its data outgrow it, and then holds all of them; the points
    axes span the scan's points from the start; no SI prefix (it resets the axis label's
    HTML at each range change); the chi-square's top moves in a few steps, not at each
    point."""
    p, nodes = _plots(qtbot)
    p.tabs.setCurrentWidget(p.chi_widget)
    for plot in (p.fov, p.sigma, p.chi):
        assert plot.getViewBox().state["autoRange"] == [False, False]
        assert not any(plot.getAxis(a).autoSIPrefix for a in ("left", "bottom"))
    tops = []
    stars = []
    for k in range(len(nodes)):
        stars.append(_star(*nodes[k], dx_arcsec=1.0))
        n = k + 1
        p.add_history(n, 30.0 / n + 2.0, 90.0 / n + 8.0, 2.4 * n, 2 * n)
        p.refresh(stars)
        (x0, x1), (y0, y1) = p.chi.getViewBox().viewRange()
        assert x0 <= 1 and x1 >= len(nodes)
        h = np.asarray(p.hist)
        assert y0 <= 0 and y1 >= h[:, 3:5].max()
        tops.append(y1)
    assert len(set(tops)) <= 8, tops                   # 0..2.4 to 0..62.4: a few steps
    p.tabs.setCurrentWidget(p.sigma_widget)
    (x0, x1), (y0, y1) = p.sigma.getViewBox().viewRange()
    ys = np.concatenate([np.asarray(c.yData) for c in (p.c_dir, p.c_roll, p.p_dir, p.p_roll,
                                                        p.r_dir, p.r_roll)])
    assert x0 <= 1 and x1 >= len(nodes)
    assert y0 <= np.log10(ys.min()) and y1 >= np.log10(ys.max())      # log axis


def test_plots_points_moved_less_than_a_pixel_are_not_redrawn(qtbot):
    """Every solution moves the planned nodes and the residual arrows a little: a move of a
    tenth of a pixel sets no data, one of a pixel does."""
    p, nodes = _plots(qtbot)
    p.set_planned(nodes)
    _settle(qtbot)
    px = np.abs(p.fov.getViewBox().viewPixelSize())
    calls = []
    orig = p.planned.setData
    p.planned.setData = lambda *a, **k: calls.append(1) or orig(*a, **k)
    p.set_planned([(x + 0.1 * px[0], y) for x, y in nodes])
    assert calls == []
    p.set_planned([(x + 1.0 * px[0], y) for x, y in nodes])
    assert calls == [1]
    assert np.allclose(p.planned.data["x"], [x + px[0] for x, _ in nodes])


def test_plots_sigma_axis_keeps_its_width(qtbot, artifacts_dir):
    """The sigma axis has room for labels up to "100" from the start: sigmas that grow past
    10 and 100 arcsec (labels "1" -> "10" -> "100") do not widen it, so the plot is not laid
    out again (pyqtgraph fits an axis to the widest label it has drawn)."""
    from PySide6.QtCore import QRectF, Qt
    from PySide6.QtGui import QFontMetricsF
    p, nodes = _plots(qtbot)
    axis = p.sigma.getAxis("left")
    _settle(qtbot)
    widths = []
    for k, roll in enumerate((4.0, 15.0, 60.0, 150.0, 400.0)):
        p.add_history(k + 2, 2.0, roll, 2.0 * k, 2 * k)
        p.refresh([])
        _settle(qtbot)
        widths.append(axis.width())
    assert len(set(widths)) == 1, widths
    assert p.sigma.getViewBox().viewRange()[1][1] > 2.0        # the "100" label in view
    font = axis.style.get("tickFont") or axis.font()
    need = QFontMetricsF(font).boundingRect(QRectF(0, 0, 100, 100), Qt.AlignCenter,
                                            "100").width()
    assert axis.textWidth >= need
    p.grab().save(str(artifacts_dir / "gui_refresh_plots_sigma_axis.png"))
