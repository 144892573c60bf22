"""pyqtgraph views of the scan: the cross in the field of view with residual arrows, sigma versus
points taken, and the chi-square. Updated from the GUI's refresh timer, never per signal."""
from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6.QtCore import QRectF, Qt
from PySide6.QtGui import QFontMetricsF
from PySide6.QtWidgets import QLabel, QTabWidget, QVBoxLayout, QWidget

#: residual arrows in the field-of-view plot: 1 arcsec is drawn as this many degrees
ARROW_DEG_PER_ARCSEC = 0.1

pg.setConfigOptions(antialias=True, background="w", foreground="k")
#: a planned node or a residual arrow is redrawn when it moved this many pixels or more
#: (every solution moves them a little; a fraction of a pixel is not seen)
REDRAW_PX = 0.25
#: the range of a curve with symbols reaches this many pixels past its end points
SYMBOL_PAD_PX = 4.0


def fov_coords(v) -> tuple[float, float]:
    """Field-of-view angles (deg) of a unit vector in the internal frame (z = boresight)."""
    return math.degrees(math.atan2(v[0], v[2])), math.degrees(math.atan2(v[1], v[2]))


#: margin around the cross in the field-of-view plot, deg
FOV_MARGIN_DEG = 1.0
#: pens of the two sigma curves; the planner's prediction and the paper's rule are drawn in
#: the same colours, dashed and dotted
DIRECTION_COLOUR, ROLL_COLOUR = "#1f77b4", "#ff7f0e"
#: a legend entry's line sample and spacing, px
LEGEND_SAMPLE_PX = 34


def _symbol(colour: str) -> dict:
    """A curve's symbol pen (pyqtgraph's default grey) and brush, as objects made once: its
    scatter's symbol atlas is keyed by the pen and brush objects, and a colour given as text
    made new ones at every ``setData`` (the atlas grew by two symbols an update and was
    drawn again each time)."""
    return {"symbolPen": pg.mkPen((200, 200, 200)), "symbolBrush": pg.mkBrush(colour)}


def _tick_room(axis, widest: str) -> None:
    """A vertical ``axis`` as wide as tick labels like ``widest`` need from the start, and
    wider only when a wider one shows (pyqtgraph fits the axis to the widest label drawn:
    the sigma axis widened twice a scan, "1" -> "10" -> "100", each time laying the whole
    plot out again, 17-21 ms of the GUI thread). ``textWidth`` is the room pyqtgraph keeps
    for the labels, measured as it measures them."""
    font = axis.style.get("tickFont") or axis.font()
    room = QFontMetricsF(font).boundingRect(QRectF(0, 0, 100, 100), Qt.AlignCenter,
                                            widest).width()
    axis.textWidth = math.ceil(room)
    axis.setStyle(autoReduceTextSpace=False)         # (and sets the axis's width)


def _plot(title: str, name: str):
    """A plot under its title, its legend below the axes (never over the data):
    ``(widget, plot, legend)``; its view is named ``plot-<name>``. The title is a
    word-wrapped label, not the plot's own (that one never wraps and would hold the plot
    wider than a narrow panel)."""
    box = QWidget()
    lay = QVBoxLayout(box)
    lay.setContentsMargins(0, 0, 0, 0)
    lay.setSpacing(0)
    head = QLabel(f"<b>{title}</b>")
    head.setWordWrap(True)
    head.setAlignment(Qt.AlignHCenter)
    w = pg.GraphicsLayoutWidget()
    w.setObjectName(f"plot-{name}")
    w.ci.setContentsMargins(2, 2, 2, 2)
    plot = w.addPlot(row=0, col=0)
    plot.showGrid(x=True, y=True, alpha=0.3)
    # the ranges are set by ScanPlots when its data outgrow them (pyqtgraph's auto range
    # measures every item at each repaint after a setData), and no SI prefix: with one, each
    # range change sets the axis label's HTML again (a text layout: ~0.7 ms a label)
    plot.disableAutoRange()
    for name in ("left", "bottom"):
        plot.getAxis(name).enableAutoSIPrefix(False)
    # a "fixed" size: the layout sizes the legend (left to itself, it measures its entries
    # as the layout stretched them and grows the plot past a narrow panel)
    legend = pg.LegendItem(size=(1, 1), colCount=2, verSpacing=-6, labelTextSize="8pt")
    w.addItem(legend, row=1, col=0)
    lay.addWidget(head)
    lay.addWidget(w, 1)
    return box, plot, legend


class ScanPlots(QWidget):
    """The three plots. ``staged=True``: only the empty widget; :meth:`build_next` then builds
    a plot's axes, then its curves and legend, per call (pyqtgraph builds each plot's menus and
    dialogs at once: 0.13-0.17 s of the GUI thread's CPU for the three at load ~5), so that the
    window's staged loading keeps its event loop turning in between."""

    def __init__(self, parent=None, *, staged: bool = False):
        super().__init__(parent)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        self._parts = [self._build_fov, self._build_fov_items, self._build_sigma,
                       self._build_sigma_items, self._build_chi, self._build_chi_items,
                       self._build_rest]
        if not staged:
            while self.build_next():
                pass

    def build_next(self) -> bool:
        """Build the next part; True while parts remain."""
        self._parts.pop(0)()
        return bool(self._parts)

    def _build_fov(self) -> None:
        self.fov_widget, self.fov, self.fov_legend = _plot(
            self.tr("Cross in the field of view (arrows: 1\" = %1)")
            .replace("%1", f"{ARROW_DEG_PER_ARCSEC:g}°"), "fov")
        self.fov.setAspectLocked(True)
        self.fov.setLabel("bottom", self.tr("x, deg"))
        self.fov.setLabel("left", self.tr("y, deg"))
        self.fov.setMouseEnabled(x=False, y=False)

    def _build_fov_items(self) -> None:
        self.planned = pg.ScatterPlotItem(size=9, pen=pg.mkPen("#999"), brush=None,
                                          symbol="o", name=self.tr("planned node"))
        self.taken = pg.ScatterPlotItem(size=7, pen=None, brush=pg.mkBrush("#1f77b4"),
                                        name=self.tr("star measured"))
        self.arrows = pg.PlotDataItem(pen=pg.mkPen("#d62728", width=2), connect="pairs",
                                      name=self.tr("residual"))
        for it in (self.planned, self.taken, self.arrows):
            self.fov.addItem(it)
            self.fov_legend.addItem(it, it.name())

    def _build_sigma(self) -> None:
        title = self.tr("sigma of M[cube <- internal] vs points").replace("<", "&lt;")
        self.sigma_widget, self.sigma, self.sigma_legend = _plot(title, "sigma")
        self.sigma.setLogMode(x=False, y=True)   # the first roll points are decades above
        self.sigma.setLabel("bottom", self.tr("points taken"))
        self.sigma.setLabel("left", self.tr("sigma, arcsec"))
        _tick_room(self.sigma.getAxis("left"), "100")

    def _build_sigma_items(self) -> None:
        self.c_dir = self.sigma.plot([], [], pen=pg.mkPen(DIRECTION_COLOUR, width=2),
                                     symbol="o", symbolSize=5, **_symbol(DIRECTION_COLOUR),
                                     name=self.tr("direction"))
        self.c_roll = self.sigma.plot([], [], pen=pg.mkPen(ROLL_COLOUR, width=2), symbol="t",
                                      symbolSize=5, **_symbol(ROLL_COLOUR),
                                      name=self.tr("roll"))
        dash, dot = [6, 4], [1, 3]
        self.p_dir = self.sigma.plot([], [], pen=pg.mkPen(DIRECTION_COLOUR, width=1.5, dash=dash),
                                     name=self.tr("planner's prediction"))
        self.p_roll = self.sigma.plot([], [], pen=pg.mkPen(ROLL_COLOUR, width=1.5, dash=dash))
        self.r_dir = self.sigma.plot([], [], pen=pg.mkPen(DIRECTION_COLOUR, width=1.5, dash=dot),
                                     name=self.tr("paper's rule (Table 5)"))
        self.r_roll = self.sigma.plot([], [], pen=pg.mkPen(ROLL_COLOUR, width=1.5, dash=dot))
        for it in (self.c_dir, self.c_roll, self.p_dir, self.r_dir):
            self.sigma_legend.addItem(it, it.name())

    def _build_chi(self) -> None:
        self.chi_widget, self.chi, self.chi_legend = _plot(self.tr("chi-square"), "chi")
        self.chi.setLabel("bottom", self.tr("points taken"))
        _tick_room(self.chi.getAxis("left"), "100")

    def _build_chi_items(self) -> None:
        self.c_chi = self.chi.plot([], [], pen=pg.mkPen("#2ca02c", width=2), symbol="o",
                                   symbolSize=5, **_symbol("#2ca02c"), name=self.tr("chi2"))
        self.c_dof = self.chi.plot([], [], pen=pg.mkPen("#7f7f7f", width=1, dash=[4, 3]),
                                   name=self.tr("dof (expected)"))
        for it in (self.c_chi, self.c_dof):
            self.chi_legend.addItem(it, it.name())

    def _build_rest(self) -> None:
        self.status = QLabel("")
        self.status.setWordWrap(True)
        # the cross on top; the sigmas and the chi-square below it, one at a time: each
        # plot keeps a readable size at 1366x768 and the cross a squarer box
        self.tabs = QTabWidget()
        self.tabs.setDocumentMode(True)
        self.tabs.addTab(self.sigma_widget, self.tr("sigma"))
        self.tabs.addTab(self.chi_widget, self.tr("chi-square"))
        self.tabs.currentChanged.connect(self._draw_history)
        lay = self.layout()
        lay.addWidget(self.fov_widget, 1)
        lay.addWidget(self.tabs, 1)
        lay.addWidget(self.status)
        self.prediction = None
        self.reset([])

    def resizeEvent(self, ev):  # noqa: N802 (Qt naming)
        super().resizeEvent(ev)
        self._fit_legends()

    def _fit_legends(self) -> None:
        """As many legend columns as the panel's width takes (one at the narrowest)."""
        room = max(self.width() - 12, 50)
        for legend in (self.fov_legend, self.sigma_legend, self.chi_legend):
            widths = [LEGEND_SAMPLE_PX + label.item.boundingRect().width()
                      for _, label in legend.items]
            n = len(widths)
            while n > 1 and sum(max(widths[c::n]) for c in range(n)) > room:
                n -= 1
            if n != legend.columnCount:
                legend.setColumnCount(n)
                # the view was laid out (this resize) with the old legend's minimum width:
                # take the new one, then lay the scene out again at the view's size
                # (pyqtgraph's resizeEvent reads only the view's size)
                view = legend.scene().views()[0]
                legend.updateGeometry()
                view.ci.layout.activate()
                view.resizeEvent(None)

    def reset(self, nodes) -> None:
        """New scan: the planned nodes, as field-of-view angles (deg) of the nominal layout."""
        a = np.asarray(nodes, float).reshape(-1, 2)
        self.planned.setData(a[:, 0], a[:, 1])
        self._planned_drawn = a
        self._fit_fov(nodes)
        self.taken.setData([], [])
        self._n_taken = 0
        self._hist_drawn = {self.sigma: None, self.chi: None}
        self._status_drawn = None
        self.arrows.setData([], [])
        self._arrows_drawn = np.zeros((0, 2))
        self.hist: list[tuple[int, float, float, float, int]] = []
        self.prediction = None
        for c in (self.c_dir, self.c_roll, self.c_chi, self.c_dof, self.p_dir, self.p_roll,
                  self.r_dir, self.r_roll):
            c.setData([], [])
        self._n_axis = max(len(nodes), 2)          # the points axes span 1 .. the scan's
        self._ranges = {}
        self._ticks = None

    def _fit_fov(self, nodes) -> None:
        """The view spans the cross (the planned nodes and :data:`FOV_MARGIN_DEG` round
        them), not the whole field of view."""
        a = np.asarray(nodes, float).reshape(-1, 2)
        if not len(a):
            self.fov.enableAutoRange()
            return
        lo, hi = a.min(axis=0) - FOV_MARGIN_DEG, a.max(axis=0) + FOV_MARGIN_DEG
        self.fov.disableAutoRange()
        self.fov.setRange(xRange=(lo[0], hi[0]), yRange=(lo[1], hi[1]), padding=0)
        self._fov_box = (lo, hi)

    def _moved(self, last, a) -> bool:
        """``a`` (points, deg) differs from the ``last`` drawn by :data:`REDRAW_PX` pixels of
        the field-of-view plot or more (or in number)."""
        if last is None or last.shape != a.shape:
            return True
        px = np.abs(self.fov.getViewBox().viewPixelSize())
        return bool(len(a)) and bool(np.any(np.abs(a - last).max(axis=0) >= REDRAW_PX * px))

    def set_planned(self, nodes) -> None:
        """The planned nodes where the current solution puts them (deg); only when moved
        (:data:`REDRAW_PX`)."""
        a = np.asarray(nodes, float).reshape(-1, 2)
        if not self._moved(getattr(self, "_planned_drawn", None), a):
            return
        self._planned_drawn = a
        self.planned.setData(a[:, 0], a[:, 1])
        box = getattr(self, "_fov_box", None)
        if box is None or (len(a) and (np.any(a.min(axis=0) < box[0])
                                       or np.any(a.max(axis=0) > box[1]))):
            self._fit_fov(a)

    def _sigma_ticks(self) -> None:
        """The log axis labelled 1, 2, 5, 10, 20, 50... over the values drawn (pyqtgraph's
        own labels crowd when the values span about one decade)."""
        ys = [np.asarray(c.yData, float) for c in (self.c_dir, self.c_roll, self.p_dir,
                                                   self.p_roll, self.r_dir, self.r_roll)
              if c.yData is not None and len(c.yData)]
        ys = np.concatenate(ys) if ys else np.array([])
        ys = ys[np.isfinite(ys) & (ys > 0)]
        if not len(ys):
            return
        lo, hi = math.floor(math.log10(ys.min())), math.ceil(math.log10(ys.max()))
        vals = [m * 10.0 ** e for e in range(lo, hi + 1) for m in (1, 2, 5)]
        step = 1 if hi - lo <= 2 else 3                 # decades only when they are many
        major = [(math.log10(v), f"{v:g}") for v in vals[::step]]
        if major != self._ticks:          # (setTicks redraws the axis, even the same ticks)
            self._ticks = major
            self.sigma.getAxis("left").setTicks([major, []])

    def _fit(self, plot, curves, *, log_y: bool = False, y0: float | None = None) -> None:
        """Set the range of ``plot`` when its data moved out of it: x over the scan's points
        (1 .. :attr:`_n_axis`), y over the ``curves``' values (log10 with ``log_y``; from
        ``y0`` when given, the top then in 1-1.5-2-3-5-7 steps so that a growing curve moves
        it a few times a scan, not at each point); pyqtgraph's padding."""
        ys = [np.asarray(c.yData, float) for c in curves
              if c.yData is not None and len(c.yData)]
        ys = np.concatenate(ys) if ys else np.array([])
        ys = ys[np.isfinite(ys) & ((ys > 0) if log_y else True)]
        if not len(ys):
            return
        if log_y:
            ys = np.log10(ys)
        lo, hi = float(ys.min()), float(ys.max())
        if y0 is not None:
            lo, hi = min(y0, lo), _nice_up(hi)
        if hi <= lo:
            lo, hi = lo - 0.5, hi + 0.5
        vb = plot.getViewBox()            # room for the symbols at the ends, as auto range
        ex = (self._n_axis - 1.0) * SYMBOL_PAD_PX / max(vb.width(), 50.0)
        ey = (hi - lo) * SYMBOL_PAD_PX / max(vb.height(), 50.0)
        want = ((1.0 - ex, self._n_axis + ex), (lo - ey, hi + ey))
        if self._ranges.get(plot) != want:
            self._ranges[plot] = want
            plot.setRange(xRange=want[0], yRange=want[1], padding=None)

    def set_prediction(self, pred) -> None:
        """The planner's prediction (``sim.planner.Prediction``) of this scan: its
        direction and roll sigmas for the planned points (dashed), and the paper's rule
        (Table 5, ``core.budget.internal_frame_sigma``) as the points accumulate (dotted);
        ``None`` clears them. Only redrawn when the prediction changes."""
        if pred is self.prediction:
            return
        self.prediction = pred
        if pred is None:
            for c in (self.p_dir, self.p_roll, self.r_dir, self.r_roll):
                c.setData([], [])
            return
        from staralign.core.budget import internal_frame_sigma
        plan = pred.plan
        n_max = max(int(plan.points), 2)
        n = np.arange(1, n_max + 1, dtype=float)
        rule = [internal_frame_sigma(plan.star_sigma(), plan.theodolite_sigma_arcsec, k,
                                     math.radians(plan.fov_deg)) for k in n]
        self.r_dir.setData(n, [r.xy for r in rule])
        self.r_roll.setData(n, [r.z for r in rule])
        ends = np.array([1.0, n_max])
        self.p_dir.setData(ends, [pred.direction_arcsec] * 2)
        self.p_roll.setData(ends, [pred.roll_arcsec] * 2)
        self._n_axis = max(self._n_axis, n_max)
        self._sigma_ticks()
        self._fit_sigma()

    def _fit_sigma(self) -> None:
        self._fit(self.sigma, (self.c_dir, self.c_roll, self.p_dir, self.p_roll, self.r_dir,
                               self.r_roll), log_y=True)

    def add_history(self, n: int, sig_dir: float, sig_roll: float, chi2: float, dof: int):
        if self.hist and self.hist[-1][0] == n:
            self.hist[-1] = (n, sig_dir, sig_roll, chi2, dof)
        else:
            self.hist.append((n, sig_dir, sig_roll, chi2, dof))

    def refresh(self, stars) -> None:
        """:meth:`refresh_fov` and :meth:`refresh_history` at once."""
        self.refresh_fov(stars)
        self.refresh_history()

    def refresh_history(self) -> None:
        """The curves of the history, when it grew (the plot on show: see
        :meth:`_draw_history`), and the status line."""
        self._draw_history()

    def refresh_fov(self, stars) -> None:
        """The field-of-view plot. Only the items whose data changed get ``setData``: the
        taken points when a point was added, the residual arrows when they moved (with the
        estimate; :data:`REDRAW_PX`); nothing new, no ``setData`` (no repaint). Each plot
        updated repaints the window at once (its scene's queued update), so the main window
        updates the plots a turn of its event loop each."""
        pts = [fov_coords(s.measured) for s in stars]
        if pts:
            a = np.asarray(pts)
            if len(pts) != self._n_taken:
                self.taken.setData(a[:, 0], a[:, 1])
                self._n_taken = len(pts)
            seg = []
            for s, (x, y) in zip(stars, pts, strict=True):
                if s.predicted is None:
                    continue
                px, py = fov_coords(s.predicted)
                dx = (x - px) * 3600.0 * ARROW_DEG_PER_ARCSEC
                dy = (y - py) * 3600.0 * ARROW_DEG_PER_ARCSEC
                seg += [(px, py), (px + dx, py + dy)]
            b = np.asarray(seg, float).reshape(-1, 2)
            if len(b) and self._moved(self._arrows_drawn, b):
                self._arrows_drawn = b
                self.arrows.setData(b[:, 0], b[:, 1])

    def _draw_history(self, *_tab) -> None:
        """The status line and the history's curves of the plot on show (sigma or chi-square:
        the other one is drawn when its tab is chosen); only when the history grew."""
        if not self.hist:
            return
        last = self.hist[-1]
        if last != self._status_drawn:
            self._status_drawn = last
            n, sd, sr, chi2, dof = last
            self.status.setText(self.tr("%1 points: sigma %2\"/%3\", chi2 %4 / dof %5")
                                .replace("%1", str(int(n))).replace("%2", f"{sd:.2f}")
                                .replace("%3", f"{sr:.2f}").replace("%4", f"{chi2:.1f}")
                                .replace("%5", str(int(dof))))
        plot = self.sigma if self.tabs.currentWidget() is self.sigma_widget else self.chi
        if last == self._hist_drawn[plot]:
            return
        self._hist_drawn[plot] = last
        h = np.asarray(self.hist, float)
        self._n_axis = max(self._n_axis, int(h[-1, 0]))
        if plot is self.sigma:
            self.c_dir.setData(h[:, 0], h[:, 1])
            self.c_roll.setData(h[:, 0], h[:, 2])
            self._sigma_ticks()
            self._fit_sigma()
        else:
            self.c_chi.setData(h[:, 0], h[:, 3])
            self.c_dof.setData(h[:, 0], h[:, 4])
            self._fit(self.chi, (self.c_chi, self.c_dof), y0=0.0)

def _nice_up(x: float) -> float:
    """The least of 1, 1.5, 2, 3, 5, 7 times a power of ten that is >= ``x`` (> 0)."""
    if x <= 0:
        return 1.0
    e = 10.0 ** math.floor(math.log10(x))
    return next(m * e for m in (1, 1.5, 2, 3, 5, 7, 10) if m * e >= x * (1 - 1e-12))
