"""pyqtgraph views of the scan: the cross in the field of view with residual arrows, sigma versus
points taken, and the chi-square. Updated from the GUI's refresh timer, never per signal."""
from __future__ import annotations

import math

import numpy as np
import pyqtgraph as pg
from PySide6.QtWidgets import QLabel, QVBoxLayout, QWidget

#: residual arrows in the field-of-view plot: 1 arcsec is drawn as this many degrees
ARROW_DEG_PER_ARCSEC = 0.1

pg.setConfigOptions(antialias=True, background="w", foreground="k")


def fov_coords(v) -> tuple[float, float]:
    """Field-of-view angles (deg) of a unit vector in the internal frame (z = boresight)."""
    return math.degrees(math.atan2(v[0], v[2])), math.degrees(math.atan2(v[1], v[2]))


class ScanPlots(QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        self.fov = pg.PlotWidget(title=self.tr("Cross in the field of view (arrows: 1\" = %1)")
                                 .replace("%1", f"{ARROW_DEG_PER_ARCSEC:g}°"))
        self.fov.setAspectLocked(True)
        self.fov.setLabel("bottom", self.tr("x, deg"))
        self.fov.setLabel("left", self.tr("y, deg"))
        self.fov.showGrid(x=True, y=True, alpha=0.3)
        self.planned = pg.ScatterPlotItem(size=9, pen=pg.mkPen("#999"), brush=None,
                                          symbol="o")
        self.taken = pg.ScatterPlotItem(size=7, pen=None, brush=pg.mkBrush("#1f77b4"))
        self.arrows = pg.PlotDataItem(pen=pg.mkPen("#d62728", width=2), connect="pairs")
        for it in (self.planned, self.taken, self.arrows):
            self.fov.addItem(it)
        title = self.tr("sigma of M[cube <- internal] vs points").replace("<", "&lt;")
        self.sigma = pg.PlotWidget(title=title)
        self.sigma.setLabel("bottom", self.tr("points taken"))
        self.sigma.setLabel("left", self.tr("sigma, arcsec"))
        self.sigma.addLegend(offset=(-5, 5))
        self.sigma.showGrid(x=True, y=True, alpha=0.3)
        self.c_dir = self.sigma.plot([], [], pen=pg.mkPen("#1f77b4", width=2), symbol="o",
                                     symbolSize=5, name=self.tr("direction"))
        self.c_roll = self.sigma.plot([], [], pen=pg.mkPen("#ff7f0e", width=2), symbol="t",
                                      symbolSize=5, name=self.tr("roll"))
        self.chi = pg.PlotWidget(title=self.tr("chi-square"))
        self.chi.setLabel("bottom", self.tr("points taken"))
        self.chi.addLegend(offset=(-5, 5))
        self.chi.showGrid(x=True, y=True, alpha=0.3)
        self.c_chi = self.chi.plot([], [], pen=pg.mkPen("#2ca02c", width=2), symbol="o",
                                   symbolSize=5, name="chi2")
        self.c_dof = self.chi.plot([], [], pen=pg.mkPen("#7f7f7f", width=1, dash=[4, 3]),
                                   name=self.tr("dof (expected)"))
        self.status = QLabel("")
        for w in (self.fov, self.sigma, self.chi):
            lay.addWidget(w, 1)
        lay.addWidget(self.status)
        self.reset([])

    def reset(self, nodes) -> None:
        """New scan: the planned nodes, as field-of-view angles (deg) of the nominal layout."""
        if nodes:
            a = np.asarray(nodes, float)
            self.planned.setData(a[:, 0], a[:, 1])
        else:
            self.planned.setData([], [])
        self._planned_drawn = None
        self.taken.setData([], [])
        self._n_taken = 0
        self._hist_drawn = None
        self.arrows.setData([], [])
        self.hist: list[tuple[int, float, float, float, int]] = []
        self.c_dir.setData([], [])
        self.c_roll.setData([], [])
        self.c_chi.setData([], [])
        self.c_dof.setData([], [])

    def set_planned(self, nodes) -> None:
        """The planned nodes where the current solution puts them (deg); only when moved."""
        a = np.asarray(nodes, float).reshape(-1, 2)
        last = getattr(self, "_planned_drawn", None)
        if last is not None and last.shape == a.shape and np.allclose(last, a, atol=1e-6):
            return
        self._planned_drawn = a
        self.planned.setData(a[:, 0], a[:, 1])

    def add_history(self, n: int, sig_dir: float, sig_roll: float, chi2: float, dof: int):
        if self.hist and self.hist[-1][0] == n:
            self.hist[-1] = (n, sig_dir, sig_roll, chi2, dof)
        else:
            self.hist.append((n, sig_dir, sig_roll, chi2, dof))

    def refresh(self, stars) -> None:
        """Only the items whose data changed get ``setData``: the taken points when a point
        was added, the residual arrows (they move with the estimate), the curves when the
        history grew."""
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
            if seg:
                b = np.asarray(seg)
                self.arrows.setData(b[:, 0], b[:, 1])
        if self.hist and self.hist[-1] != self._hist_drawn:
            self._hist_drawn = self.hist[-1]
            h = np.asarray(self.hist, float)
            self.c_dir.setData(h[:, 0], h[:, 1])
            self.c_roll.setData(h[:, 0], h[:, 2])
            self.c_chi.setData(h[:, 0], h[:, 3])
            self.c_dof.setData(h[:, 0], h[:, 4])
            n, sd, sr, chi2, dof = self.hist[-1]
            self.status.setText(self.tr("%1 points: sigma %2\"/%3\", chi2 %4 / dof %5")
                                .replace("%1", str(int(n))).replace("%2", f"{sd:.2f}")
                                .replace("%3", f"{sr:.2f}").replace("%4", f"{chi2:.1f}")
                                .replace("%5", str(int(dof))))
