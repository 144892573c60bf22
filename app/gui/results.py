"""Results panel: every transition with its angles (DMS or arcsec), sigma direction/roll, the
selected transition's matrix and covariance, loop checks, export and report buttons."""
from __future__ import annotations

import re

import numpy as np
from PySide6.QtCore import Signal
from PySide6.QtGui import QBrush, QColor, QFont
from PySide6.QtWidgets import (
    QAbstractItemView,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QPlainTextEdit,
    QPushButton,
    QSplitter,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)

from .backend import angle_text

COLUMNS = 7   # transition, ax, ay, az, sigma dir, sigma roll, provenance
#: in arcsec mode a transition with a rotation-vector component above this is shown in DMS
#: (a theodolite frame is turned by tens of degrees: 324393.70" says nothing)
ARCSEC_MAX_RAD = np.radians(1.0)
#: rows about the stand's theodolite frames: after the instrument ones, in grey
SECONDARY_COLOR = "#808080"
#: the table shows at least this many rows (the dock's minimum height follows)
MIN_ROWS = 3


def matrix_text(m: np.ndarray, fmt: str = "{:+.9f}") -> str:
    return "\n".join("  ".join(fmt.format(x) for x in row) for row in np.asarray(m))


class ResultsPanel(QWidget):
    export_requested = Signal()
    report_requested = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.mode = "dms"
        self.trans: list = []
        self.loops: list[dict] = []
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        bar = QHBoxLayout()
        self.title = QLabel(self.tr("No results yet"))
        self.title.setWordWrap(True)    # a long "Not determined yet" list must not widen the
        self.title.setMinimumWidth(120)  # dock (it once pushed the window to 1812 px)
        bar.addWidget(self.title, 1)
        self.unit_btn = QPushButton(self.tr("Angles in arcsec"))
        self.unit_btn.setCheckable(True)
        self.unit_btn.toggled.connect(self._toggle_units)
        self.export_btn = QPushButton(self.tr("Export..."))
        self.report_btn = QPushButton(self.tr("Report..."))
        self.export_btn.clicked.connect(self.export_requested)
        self.report_btn.clicked.connect(self.report_requested)
        for b in (self.unit_btn, self.export_btn, self.report_btn):
            bar.addWidget(b)
        lay.addLayout(bar)
        split = QSplitter()
        self.table = QTableWidget(0, COLUMNS)
        self.table.setHorizontalHeaderLabels([
            self.tr("transition"), self.tr("angle x"), self.tr("angle y"), self.tr("angle z"),
            self.tr("sigma dir"), self.tr("sigma roll"), self.tr("from")])
        self.table.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.table.setSelectionBehavior(QAbstractItemView.SelectRows)
        self.table.setSelectionMode(QAbstractItemView.SingleSelection)
        self.table.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeToContents)
        self.table.horizontalHeader().setStretchLastSection(True)
        self.table.verticalHeader().setVisible(False)
        self.row_height = self.fontMetrics().height() + 8
        self.table.verticalHeader().setDefaultSectionSize(self.row_height)
        self.table.setMinimumHeight(self.rows_height(MIN_ROWS))
        self.theodolites: set[str] = set()   # frames drawn as secondary (MainWindow sets)
        self.table.itemSelectionChanged.connect(self._show_detail)
        self.user_selected = False
        self.table.itemClicked.connect(lambda *_: setattr(self, "user_selected", True))
        self.detail = QPlainTextEdit()
        self.detail.setReadOnly(True)
        mono = QFont("DejaVu Sans Mono")
        mono.setStyleHint(QFont.Monospace)
        mono.setPointSize(9)
        self.detail.setFont(mono)
        split.addWidget(self.table)
        split.addWidget(self.detail)
        split.setSizes([700, 300])
        split.setStretchFactor(0, 3)
        lay.addWidget(split, 1)
        self.loop_label = QLabel("")
        self.loop_label.setWordWrap(True)
        lay.addWidget(self.loop_label)
        self.prediction_label = QLabel("")
        self.prediction_label.setWordWrap(True)
        lay.addWidget(self.prediction_label)
        self.prediction = None
        self.final = False      # the report needs the stored final results
        self.export_btn.setEnabled(False)
        self.report_btn.setEnabled(False)

    def rows_height(self, n: int) -> int:
        """Height of the table showing ``n`` rows (header, frame and scroll bar included)."""
        t = self.table
        return (n * self.row_height + t.horizontalHeader().sizeHint().height()
                + t.horizontalScrollBar().sizeHint().height() + 2 * t.frameWidth() + 2)

    def visible_rows(self) -> float:
        """How many rows of the table fit in its viewport now."""
        return self.table.viewport().height() / self.row_height

    def is_secondary(self, t) -> bool:
        """A transition to or from a theodolite frame (stand metrology, not the result)."""
        theo = self.theodolites or None
        for f in (t.src, t.dst):
            if (f in theo) if theo is not None else re.fullmatch(r"T\d+", f):
                return True
        return False

    def row_mode(self, t) -> str:
        """The angle format of ``t``'s row: DMS when arcsec would mean a large rotation."""
        if self.mode == "arcsec" and np.max(np.abs(t.angles_rad)) > ARCSEC_MAX_RAD:
            return "dms"
        return self.mode

    # -- data
    def set_prediction(self, pred, main) -> None:
        """The planner's prediction (``sim.planner.Prediction``) next to the achieved sigma
        of ``main`` (``M[cube <- internal]``)."""
        self.prediction = pred
        d, r = main.transition.direction_roll_arcsec()
        self.achieved = (d, r)
        self.prediction_label.setText(
            self.tr("%1: planned (accuracy planner, %2 points) sigma direction %3\" roll "
                    "%4\" (paper rule %5\" / %6\"); achieved %7\" / %8\"")
            .replace("%1", main.key).replace("%2", str(pred.plan.points))
            .replace("%3", f"{pred.direction_arcsec:.2f}").replace("%4", f"{pred.roll_arcsec:.2f}")
            .replace("%5", f"{pred.rule_direction_arcsec:.2f}")
            .replace("%6", f"{pred.rule_roll_arcsec:.2f}")
            .replace("%7", f"{d:.2f}").replace("%8", f"{r:.2f}"))

    def set_results(self, trans: list, chi2: float | None = None, dof: int | None = None,
                    loops: list[dict] | None = None, missing: list[str] | None = None) -> None:
        sel = self.selected_key()
        order = sorted(trans, key=lambda t: (not t.main, self.is_secondary(t), t.key))
        self.trans = order
        self.loops = loops or []
        if self.table.rowCount() != len(order):
            self.table.setRowCount(len(order))
        for r, t in enumerate(order):
            self._fill_row(r, t)
        if chi2 is not None and dof:
            self._set_text(self.title, self.tr("%1 transitions; chi2 = %2 with %3 dof")
                               .replace("%1", str(len(order))).replace("%2", f"{chi2:.2f}")
                               .replace("%3", str(dof)))
        elif missing:
            self._set_text(self.title, self.tr("Not determined yet: %1")
                           .replace("%1", "; ".join(missing)))
        self._fill_loops()
        keys = [t.key for t in order]
        want = keys.index(sel) if sel in keys and self.user_selected else (0 if order else -1)
        if want >= 0 and self.selected_row() != want:
            self.table.selectRow(want)
        self.export_btn.setEnabled(bool(order))
        self.report_btn.setEnabled(bool(order) and self.final)
        self._show_detail()          # the selection may be unchanged while its data changed

    def set_combination(self, res) -> None:
        """A combination of stored sessions (``backend.CombineResult``): its transitions with
        their covariances, the sessions it came from, and its consistency test (ops 3/4: op 3
        against op 4; Stage II: the chains' tests)."""
        self.final = False                  # no observation file / report of its own
        self.prediction_label.setText("")
        self.set_results(res.transitions)
        srcs = ", ".join(f"{i} ({op})" for i, op in res.sources)
        self._set_text(self.title, self.tr("Session %1: %2 from sessions %3: %4 transitions "
                                           "stored").replace("%1", str(res.session_id))
                       .replace("%2", res.op_id).replace("%3", srcs)
                       .replace("%4", str(len(res.transitions))))
        lines = consistency_lines(res.summary, warnings=False)
        self._set_text(self.loop_label, "\n".join(lines))
        self.loop_label.setToolTip("\n".join(consistency_lines(res.summary)))
        self.export_btn.setEnabled(False)
        self.report_btn.setEnabled(False)

    def _fill_row(self, r: int, t) -> None:
        a = t.angles_rad
        d, rl = t.transition.direction_roll_arcsec()
        mode = self.row_mode(t)
        cells = [t.key, *(angle_text(x, mode) for x in a), f"{d:.2f}\"", f"{rl:.2f}\"",
                 t.provenance]
        grey = self.is_secondary(t)
        tip = (self.tr("a theodolite frame of the stand (turned by tens of degrees); the "
                       "goal is the first row") if grey else "")
        if mode != self.mode:
            tip = (tip + "\n" if tip else "") + self.tr("a rotation above 1 deg: shown in DMS")
        for c, txt in enumerate(cells):
            it = self.table.item(r, c)
            if it is None:
                it = QTableWidgetItem()
                self.table.setItem(r, c, it)
            if it.text() != txt:          # only changed cells (no relayout otherwise)
                it.setText(txt)
            if it.toolTip() != tip:
                it.setToolTip(tip)
            fg = QBrush(QColor(SECONDARY_COLOR)) if grey else QBrush()
            if it.foreground() != fg:
                it.setForeground(fg)
            if c == 0 and it.font().bold() != t.main:   # a reused row was the goal
                f = it.font()
                f.setBold(t.main)
                it.setFont(f)

    def _fill_loops(self) -> None:
        if not self.loops:
            self._set_text(self.loop_label, self.tr("Loop checks: no independent loop among "
                                                    "the measured transitions (nothing to "
                                                    "close)."))
            return
        parts = []
        for lp in self.loops:
            mis = np.asarray(lp["misclosure_arcsec"], float)
            txt = " -> ".join(lp["frames"]) + f": |misclosure| {np.linalg.norm(mis):.2f}\""
            if lp.get("chi2") is not None:
                txt += f", chi2 {lp['chi2']:.2f}/{lp['dof']}"
            if lp.get("p_value") is not None:
                txt += f", p = {lp['p_value']:.3f}"
            parts.append(txt)
        self._set_text(self.loop_label, self.tr("Loop checks: ") + "; ".join(parts))

    @staticmethod
    def _set_text(label, text: str) -> None:
        if label.text() != text:
            label.setText(text)

    def selected_row(self) -> int:
        rows = self.table.selectionModel().selectedRows() if self.table.selectionModel() else []
        return rows[0].row() if rows else -1

    def selected_key(self) -> str | None:
        rows = self.table.selectionModel().selectedRows() if self.table.selectionModel() else []
        if rows and rows[0].row() < len(self.trans):
            return self.trans[rows[0].row()].key
        return None

    def _toggle_units(self, on: bool) -> None:
        self.mode = "arcsec" if on else "dms"
        self.unit_btn.setText(self.tr("Angles in DMS") if on else self.tr("Angles in arcsec"))
        for r, t in enumerate(self.trans):
            self._fill_row(r, t)
        self._show_detail()

    def _show_detail(self) -> None:
        r = self.selected_row()          # by row: ops 3/4 give one transition twice
        t = self.trans[r] if 0 <= r < len(self.trans) else None
        if t is None:
            if self.detail.toPlainText():
                self.detail.setPlainText("")
            return
        sig = t.transition.sigma_arcsec(t.src)
        d, rl = t.transition.direction_roll_arcsec()
        cov = t.transition.cov_in(t.src)
        txt = [f"{t.key}  (v_{t.dst} = M v_{t.src})", matrix_text(t.matrix), "",
               self.tr("rotation vector: ") + ", ".join(angle_text(x, self.row_mode(t))
                                                         for x in t.angles_rad),
               self.tr("sigma in %1 axes: ").replace("%1", t.src)
               + ", ".join(f"{s:.3f}\"" for s in sig),
               self.tr("direction / roll: ") + f"{d:.3f}\" / {rl:.3f}\"", "",
               self.tr("covariance (rad^2, %1 axes):").replace("%1", t.src),
               matrix_text(cov, "{:+.4e}"), "", self.tr("provenance: ") + t.provenance]
        text = "\n".join(txt)
        if self.detail.toPlainText() != text:
            self.detail.setPlainText(text)

    def cell(self, key: str, column: int) -> str:
        """The text shown for transition ``key`` in ``column`` (for tests and docs)."""
        r = [t.key for t in self.trans].index(key)
        return self.table.item(r, column).text()


def consistency_lines(summary: dict, warnings: bool = True) -> list[str]:
    """The consistency tests of a combination's summary, in words: ops 3/4's ``two_path`` (op 3
    against op 4), Stage II's ``chains``, and (``warnings``) the plugin's warnings."""
    from PySide6.QtCore import QCoreApplication as Qc

    def verdict(ok) -> str:
        return (Qc.translate("ResultsPanel", "consistent") if ok
                else Qc.translate("ResultsPanel", "NOT consistent"))

    out = []
    two = summary.get("two_path")
    if two is not None:
        out.append(Qc.translate("ResultsPanel", "op 3 / op 4: M[mount <- int] differs by %1\" "
                                "between the two paths, chi2 %2 (%3 dof), p = %4: %5")
                   .replace("%1", f"{two['angle_arcsec']:.1f}")
                   .replace("%2", f"{two['chi2']:.2f}").replace("%3", str(two["dof"]))
                   .replace("%4", f"{two['p_value']:.3g}")
                   .replace("%5", verdict(two.get("consistent"))))
    chains = summary.get("chains")
    if isinstance(chains, dict):                 # core.stage2.ChainReport.to_dict()
        chains = chains.get("chains")
    for c in chains if isinstance(chains, list) else []:
        if not isinstance(c, dict):
            continue
        name = str(c.get("instrument", ""))
        if c.get("p_value") is not None:
            out.append(Qc.translate("ResultsPanel", "%1: M[body <- int] by the cube and the "
                                    "mount path, chi2 %2 (%3 dof), p = %4: %5")
                       .replace("%1", name).replace("%2", f"{c['chi2']:.2f}")
                       .replace("%3", str(c.get("dof", "")))
                       .replace("%4", f"{c['p_value']:.3g}")
                       .replace("%5", verdict(c.get("consistent"))))
        elif c.get("cube_path"):
            out.append(Qc.translate("ResultsPanel", "%1: M[body <- int] by the cube path only "
                                    "(no second path to test it against)").replace("%1", name))
        else:
            out.append(Qc.translate("ResultsPanel", "%1: M[body <- int] by the mount path only "
                                    "(no second path to test it against)").replace("%1", name))
    for w in summary.get("warnings", []) if warnings else []:
        out.append(Qc.translate("ResultsPanel", "warning: %1").replace("%1", str(w)))
    return out or [Qc.translate("ResultsPanel", "No consistency test in this combination.")]
