"""Results panel: every transition with its angles (DMS or arcsec), sigma direction/roll, the
selected transition's matrix and covariance, loop checks, export and report buttons; after a
scan, the session's verdict (fine / NOT fine, with the reasons), the readings nothing else
checks (uncontrolled) with what they mean and the remedy, and every reading's residual,
redundancy number and minimal detectable bias (``backend.Verdict``, stored with the
solution)."""
from __future__ import annotations

import html
import re
from contextlib import contextmanager

import numpy as np
from PySide6.QtCore import Qt, Signal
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
    QTabWidget,
    QTextBrowser,
    QVBoxLayout,
    QWidget,
)

from .backend import angle_text
from .i18n import ui_text

COLUMNS = 7   # transition, ax, ay, az, sigma dir, sigma roll, provenance
#: in arcsec mode a transition with a rotation-vector component above this is shown in DMS
#: (a theodolite frame is turned by tens of degrees: 324393.70" says nothing)
ARCSEC_MAX_RAD = np.radians(1.0)
#: rows about the stand's theodolite frames: after the instrument ones, in grey
SECONDARY_COLOR = "#808080"
#: the table shows at least this many rows (the dock's minimum height follows)
MIN_ROWS = 3
#: verdict colours: fine, NOT fine, not assessed; rows of uncontrolled readings and outliers
FINE_COLOR = "#1a7f37"
NOT_FINE_COLOR = "#b00020"
UNASSESSED_COLOR = "#707070"
UNCONTROLLED_BG = "#fde2c4"
OUTLIER_BG = "#f8c8c8"
#: the tabs of the panel
TAB_TRANSITIONS, TAB_RELIABILITY, TAB_READINGS = 0, 1, 2
#: columns of the uncontrolled-readings table and of the readings table
#: rows of the readings table filled by one part of :meth:`ResultsPanel.verdict_parts`
READING_CHUNK = 12
UNCONTROLLED_COLUMNS = 8   # step, who, target, circle, reading, r, MDB, effect
READING_COLUMNS = 11       # step, who, target, circle, reading, residual, w, r, MDB, effect,
#                            state


@contextmanager
def held_resize(table: QTableWidget):
    """Cell updates of ``table`` with its header's resize-to-contents held, the columns
    measured once afterwards: a shown table re-measures its columns at every ``setText``
    otherwise (0.16 ms a cell, most of a refresh's time)."""
    modes = hold_resize(table)
    try:
        yield
    finally:
        restore_resize(table, modes)


def hold_resize(table: QTableWidget) -> list | None:
    """Hold ``table``'s resize-to-contents (see :func:`held_resize`); the section modes to
    give back to :func:`restore_resize`, ``None`` when nothing was held."""
    h = table.horizontalHeader()
    modes = [h.sectionResizeMode(c) for c in range(h.count())]
    if QHeaderView.ResizeToContents not in modes:
        return None
    h.setSectionResizeMode(QHeaderView.Interactive)
    return modes


def restore_resize(table: QTableWidget, modes: list | None) -> None:
    if modes is not None:
        h = table.horizontalHeader()
        for c, m in enumerate(modes):
            h.setSectionResizeMode(c, m)


def matrix_text(m: np.ndarray, fmt: str = "{:+.9f}") -> str:
    """One row of ``m`` a line, its numbers two spaces apart."""
    return "\n".join("  ".join(fmt.format(x) for x in row) for row in np.asarray(m))


#: the widest line the detail shows unwrapped: a row of a rotation matrix
WIDEST_DETAIL_LINE = matrix_text(-np.ones((1, 3)))


class ResultsPanel(QWidget):
    export_requested = Signal()
    report_requested = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.mode = "dms"
        self.trans: list = []
        self._shown_rows: list = []   # per row of the table: what its cells show now
        self._readings_held = None    # the readings header's modes while its parts fill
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
        # the session's verdict: one short line, the reasons in its tooltip and the
        # Reliability tab (a long text here would grow the dock)
        self.verdict_label = QLabel("")
        self.verdict_label.setTextFormat(Qt.PlainText)
        self.verdict_label.hide()
        bar.addWidget(self.verdict_label)
        for b in (self.unit_btn, self.export_btn, self.report_btn):
            bar.addWidget(b)
        lay.addLayout(bar)
        split = QSplitter()
        self.table = QTableWidget(0, COLUMNS)
        self.table.setHorizontalHeaderLabels([
            self.tr("transition"), self.tr("angle x"), self.tr("angle y"), self.tr("angle z"),
            self.tr("sigma dir"), self.tr("sigma roll"), self.tr("source")])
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
        self.table.itemSelectionChanged.connect(self.show_detail)
        self.user_selected = False
        self.table.itemClicked.connect(lambda *_: setattr(self, "user_selected", True))
        self.detail = QPlainTextEdit()
        self.detail.setReadOnly(True)
        mono = QFont("DejaVu Sans Mono")
        mono.setStyleHint(QFont.Monospace)
        mono.setFixedPitch(True)
        mono.setPointSize(9)
        self.detail.setFont(mono)
        # a matrix row is one line of three numbers: never wrapped, and the panel wide enough
        self.detail.setLineWrapMode(QPlainTextEdit.NoWrap)
        self.detail.setMinimumWidth(self.detail_width())
        split.addWidget(self.table)
        split.addWidget(self.detail)
        split.setCollapsible(1, False)
        split.setSizes([700, self.detail_width()])
        split.setStretchFactor(0, 3)
        self.tabs = QTabWidget()
        self.tabs.setDocumentMode(True)
        self.tabs.addTab(split, self.tr("Transitions"))
        # -- Reliability: verdict, reasons, what they mean, the remedy | uncontrolled readings
        rel = QSplitter()
        self.reliability_text = QTextBrowser()
        self.reliability_text.setOpenLinks(False)
        self.uncontrolled_table = self._table([
            self.tr("step"), self.tr("theodolite"), self.tr("target"), self.tr("circle"),
            self.tr("reading"), self.tr("r"), self.tr("MDB"), self.tr("if wrong")])
        self.uncontrolled_table.setWordWrap(True)
        self.uncontrolled_table.horizontalHeader().setSectionResizeMode(
            UNCONTROLLED_COLUMNS - 1, QHeaderView.Stretch)
        rel.addWidget(self.reliability_text)
        rel.addWidget(self.uncontrolled_table)
        rel.setSizes([450, 550])
        self.tabs.addTab(rel, self.tr("Reliability"))
        # -- every reading component: residual, w, redundancy, MDB, effect
        self.readings_table = self._table([
            self.tr("step"), self.tr("theodolite"), self.tr("target"), self.tr("circle"),
            self.tr("reading"), self.tr("residual"), self.tr("w"), self.tr("r"),
            self.tr("MDB"), self.tr("MDB moves result"), self.tr("state")])
        tips = {5: self.tr("measured minus adjusted, arcsec (in the reading's own circle)"),
                6: self.tr("normalised residual: beyond 3.5 the reading does not fit the "
                           "others"),
                7: self.tr("redundancy number: how far the other readings check this one "
                           "(1 fully, 0 not at all; below 0.1 uncontrolled)"),
                8: self.tr("minimal detectable bias: the smallest error in this reading the "
                           "tests would catch"),
                9: self.tr("how far an error of one MDB that the tests miss moves a result")}
        for c, tip in tips.items():
            self.readings_table.horizontalHeaderItem(c).setToolTip(tip)
        self.tabs.addTab(self.readings_table, self.tr("Readings"))
        lay.addWidget(self.tabs, 1)
        self.verdict = None
        self._show_verdict()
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

    def detail_width(self) -> int:
        """Width (px) of the detail that shows :data:`WIDEST_DETAIL_LINE` whole, with the
        frame, the document margin and a vertical scroll bar."""
        d = self.detail
        return (d.fontMetrics().horizontalAdvance(WIDEST_DETAIL_LINE + "  ")
                + 2 * int(d.document().documentMargin()) + 2 * d.frameWidth()
                + d.verticalScrollBar().sizeHint().width())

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
                    loops: list[dict] | None = None, missing: list[str] | None = None,
                    detail: bool = True) -> None:
        """The transitions in the table (only the cells that changed), the title and the loop
        checks; ``detail=False``: the selected transition's detail is left to
        :meth:`show_detail` (the main window's next slice: its text's layout is a refresh's
        largest part)."""
        sel = self.selected_key()
        order = sorted(trans, key=lambda t: (not t.main, self.is_secondary(t), t.key))
        self.trans = order
        self.loops = loops or []
        with held_resize(self.table):
            if self.table.rowCount() != len(order):
                self.table.setRowCount(len(order))
                del self._shown_rows[len(order):]
            for r, t in enumerate(order):
                self._fill_row(r, t)
        if chi2 is not None and dof:
            self._set_text(self.title, self.tr("%1 transitions; chi2 = %2 with %3 dof")
                               .replace("%1", str(len(order))).replace("%2", f"{chi2:.2f}")
                               .replace("%3", str(dof)))
        elif missing:
            self._set_text(self.title, self.tr("Not determined yet: %1")
                           .replace("%1", "; ".join(ui_text(m) for m in missing)))
        self._fill_loops()
        keys = [t.key for t in order]
        want = keys.index(sel) if sel in keys and self.user_selected else (0 if order else -1)
        if want >= 0 and self.selected_row() != want:
            was = self.table.blockSignals(not detail)    # (detail=False: shown later)
            self.table.selectRow(want)
            self.table.blockSignals(was)
        self.export_btn.setEnabled(bool(order))
        self.report_btn.setEnabled(bool(order) and self.final)
        if detail:
            self.show_detail()       # the selection may be unchanged while its data changed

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
        inputs = self.source_lines(res)
        self._set_text(self.loop_label, "\n".join(lines + inputs))
        self.loop_label.setToolTip("\n".join(consistency_lines(res.summary)))
        self.set_verdict(None)
        bad = [str(i) for i, v in sorted(getattr(res, "source_verdicts", {}).items())
               if v is not None and v.assessed and not v.fine]
        if bad:       # the combination inherits what its inputs leave unchecked
            self.verdict_label.setText(self.tr("Input sessions NOT fine: %1")
                                       .replace("%1", ", ".join(bad)))
            self.verdict_label.setStyleSheet(f"color: {NOT_FINE_COLOR}; font-weight: bold; "
                                             "padding: 0 6px;")
            self.verdict_label.setToolTip("\n".join(inputs))
            self.verdict_label.show()
        self.export_btn.setEnabled(False)
        self.report_btn.setEnabled(False)

    # -- the verdict on the session and the reliability of its readings
    def _table(self, headers: list[str]) -> QTableWidget:
        t = QTableWidget(0, len(headers))
        t.setHorizontalHeaderLabels(headers)
        t.setEditTriggers(QAbstractItemView.NoEditTriggers)
        t.setSelectionBehavior(QAbstractItemView.SelectRows)
        t.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeToContents)
        t.horizontalHeader().setStretchLastSection(True)
        t.verticalHeader().setVisible(False)
        t.verticalHeader().setDefaultSectionSize(self.fontMetrics().height() + 6)
        return t

    def set_verdict(self, verdict) -> None:
        """The stored verdict of the session shown (``backend.Verdict``; ``None``: no verdict
        yet, e.g. while scanning): the verdict line, the Reliability tab (reasons, uncontrolled
        readings with what they mean and the remedy, face labels the readings cannot check)
        and the Readings tab (every reading's residual, w, r, MDB and its effect)."""
        for part in self.verdict_parts(verdict):
            part()

    def verdict_parts(self, verdict) -> list:
        """:meth:`set_verdict` as parts to run in order, each short (the main window runs
        them one per turn of the event loop): the verdict line, the Reliability text and the
        marks of the transitions first; the uncontrolled readings; the Readings tab
        :data:`READING_CHUNK` rows a part. A part of a verdict replaced meanwhile does
        nothing."""
        def head():
            self.verdict = verdict
            self._show_verdict()
            with held_resize(self.table):
                for r, t in enumerate(self.trans):     # mark the transitions resting on them
                    self._fill_row(r, t)
        if verdict is None:
            return [head]
        readings = self._sorted_readings(verdict)

        def chunk(start):
            last = start + READING_CHUNK >= len(readings)

            def fill():               # the columns measured once, after the last part
                t = self.readings_table
                if self.verdict is verdict:
                    if start == 0:
                        self._readings_held = hold_resize(t) or self._readings_held
                    self._fill_table(t, self._reading_rows(
                        readings[start:start + READING_CHUNK]), start, len(readings))
                if last or self.verdict is not verdict:
                    restore_resize(t, self._readings_held)
                    self._readings_held = None
            return fill

        def uncontrolled():
            if self.verdict is verdict:
                self._fill_uncontrolled()
        return [head, uncontrolled,
                *(chunk(a) for a in range(0, max(len(readings), 1), READING_CHUNK))]

    def _show_verdict(self) -> None:
        """The verdict line and the Reliability text (the tables: :meth:`verdict_parts`)."""
        v = self.verdict
        lab = self.verdict_label
        bar = self.tabs.tabBar()
        if v is None:
            lab.hide()
            lab.setText("")
            lab.setToolTip("")
            self.reliability_text.setHtml(html.escape(self.tr(
                "The verdict on the session appears here when the scan is complete and "
                "solved.")))
            self._fill_table(self.uncontrolled_table, [])
            self.uncontrolled_table.hide()
            self._fill_table(self.readings_table, [])
            bar.setTabTextColor(TAB_RELIABILITY, QColor())
            self.tabs.setTabText(TAB_RELIABILITY, self.tr("Reliability"))
            return
        if not v.assessed:
            color, short = UNASSESSED_COLOR, self.tr("Session not assessed")
            tab, head = self.tr("Reliability"), short
        elif v.fine:
            color, short = FINE_COLOR, self.tr("Session fine")
            tab, head = self.tr("Reliability: fine"), short
        else:
            n = len(v.problems)
            color = NOT_FINE_COLOR
            short = (self.tr("Session NOT fine: 1 reason (see Reliability)") if n == 1 else
                     self.tr("Session NOT fine: %1 reasons (see Reliability)")
                     .replace("%1", str(n)))
            tab, head = self.tr("Reliability: NOT fine"), self.tr("Session NOT fine")
        lab.setText(short)
        lab.setStyleSheet(f"color: {color}; font-weight: bold; padding: 0 6px;")
        reasons = self.reasons()
        lab.setToolTip("\n".join(reasons))
        lab.show()
        self.tabs.setTabText(TAB_RELIABILITY, tab)
        bar.setTabTextColor(TAB_RELIABILITY, QColor(color))
        self.reliability_text.setHtml(self._reliability_html(color, head, reasons))

    def _fill_uncontrolled(self) -> None:
        v = self.verdict
        self.uncontrolled_table.setVisible(bool(v.uncontrolled))
        self._fill_table(self.uncontrolled_table,
                         [(self._uncontrolled_cells(x), UNCONTROLLED_BG, self._tip(x))
                          for x in v.uncontrolled])
        self.uncontrolled_table.resizeRowsToContents()   # the effects wrap, nothing is cut

    def reasons(self) -> list[str]:
        """The verdict's reasons in the operator's words, one per problem the core stored
        (a problem it names that is not known here is shown as stored)."""
        v = self.verdict
        if v is None or not v.assessed:
            return []
        by_obs = {x.get("observation"): x for x in v.readings}
        out = []
        for p in v.problems:
            m = re.match(r"(M\[.+?\]) rests on (\d+) uncontrolled", p)
            if m:
                n = int(m.group(2))
                out.append((self.tr("%1 depends on 1 reading that nothing else checks: a "
                                    "mistake in it would go into the result unseen") if n == 1
                            else self.tr("%1 depends on %2 readings that nothing else checks: "
                                         "a mistake in one of them would go into the result "
                                         "unseen")).replace("%1", m.group(1))
                           .replace("%2", str(n)))
                continue
            m = re.match(r"outlier: observations\[(\d+)\] (\w+) \((\w+)\) w = ([-+0-9.]+)", p)
            if m:
                x = by_obs.get(int(m.group(1)), {})
                out.append(self.tr("%1: this reading does not fit the others (w = %2, the "
                                   "limit is 3.5): check the set-up and take it again")
                           .replace("%1", self._step_who(x, int(m.group(1))))
                           .replace("%2", m.group(4)))
                continue
            if p.startswith("global test failed"):
                pv = v.p_value if v.p_value is not None else float("nan")
                text = (self.tr("the readings agree better than the instruments' stated "
                                "accuracy allows (chi-square %1 for %2 degrees of freedom, "
                                "p = %3): readings copied, or the stated sigmas too "
                                "pessimistic") if pv > 0.5 else
                        self.tr("the readings scatter more than the instruments' stated "
                                "accuracy (chi-square %1 for %2 degrees of freedom, p = %3): "
                                "a blunder, or the stated sigmas too optimistic"))
                out.append(text.replace("%1", f"{v.chi2:.1f}" if v.chi2 is not None else "?")
                           .replace("%2", str(v.dof)).replace("%3", f"{pv:.2g}"))
                continue
            if p.startswith("face angle"):
                out.append(self.tr("cube face angle check failed: %1").replace("%1", p))
                continue
            if p.startswith("Gauss-Newton did not"):
                out.append(self.tr("the adjustment did not converge: %1").replace("%1", p))
                continue
            out.append(p)
        return out

    def _step_who(self, x: dict, observation: int | None = None) -> str:
        """``step 5, T1 autocollimation on st1.cube -X`` (steps counted from 1, as the wizard
        does)."""
        step = x.get("step")
        n = (step if step is not None else (observation or x.get("observation") or 0)) + 1
        return (self.tr("step %1, %2").replace("%1", str(n))
                .replace("%2", self._what(x)) if x else self.tr("step %1").replace("%1", str(n)))

    def _what(self, x: dict) -> str:
        typ = x.get("type")
        if x.get("part") == "tracker":
            return (self.tr("star tracker %1 on scan point %2")
                    .replace("%1", str(x.get("instrument"))).replace("%2", str(x.get("point"))))
        if typ == "autocollimation":
            return (self.tr("%1 autocollimation on %2 face %3")
                    .replace("%1", str(x.get("theodolite"))).replace("%2", str(x.get("frame")))
                    .replace("%3", str(x.get("face"))))
        if typ == "sighting":
            return (self.tr("%1 sighting %2").replace("%1", str(x.get("theodolite")))
                    .replace("%2", str(x.get("target"))))
        return (self.tr("%1 on scan point %2").replace("%1", str(x.get("theodolite")))
                .replace("%2", str(x.get("point"))))

    def _quantity(self, x: dict) -> str:
        q = x.get("quantity")
        if q == "Hz":
            return self.tr("Hz (horizontal circle)")
        if q == "V":
            return self.tr("V (vertical circle)")
        return self.tr("star %1 (across the star vector)").replace("%1", str(q))

    def reading_name(self, x: dict) -> str:
        """One reading component in words: ``step 5, T1 autocollimation on st1.cube face -X,
        circle I, V (vertical circle)``."""
        if x.get("part") == "tracker":
            return (self.tr("%1, %2").replace("%1", self._step_who(x))
                    .replace("%2", self._quantity(x)))
        return (self.tr("%1, circle %2, %3").replace("%1", self._step_who(x))
                .replace("%2", str(x.get("circle"))).replace("%3", self._quantity(x)))

    @staticmethod
    def _arcsec(v) -> str:
        """An angle in arcsec as read: 12.3", or degrees beyond 1 degree."""
        if v is None:
            return ""
        v = float(v)
        return f"{v:.1f}\"" if abs(v) < 3600.0 else f"{v / 3600.0:.1f}\u00b0"

    def _effect_text(self, x: dict) -> str:
        """What an undetected error in reading ``x`` does to the result: for an uncontrolled
        reading, the transitions resting on it (an error goes wholly into them when r = 0);
        else the largest rotation change an error of one MDB gives."""
        eff = x.get("effect_arcsec") or {}
        names = [] if x.get("controlled", True) else list(x.get("rests_on") or [])
        if names:
            parts = []
            for n in names:
                e = eff.get(n)
                parts.append(self.tr("wholly into %1").replace("%1", n) if e is None else
                             self.tr("%1 on %2").replace("%1", self._arcsec(e)).replace("%2", n))
            return "; ".join(parts)
        vals = [(e, n) for n, e in eff.items() if e is not None]
        if not vals:
            return "" if x.get("controlled", True) else self.tr("none rests on it")
        e, n = max(vals)
        if e < 0.05:            # a sighting between two theodolites moves no result
            return self.tr("no result")
        return self.tr("%1 on %2").replace("%1", self._arcsec(e)).replace("%2", n)

    def _mdb_text(self, x: dict) -> str:
        m = x.get("mdb_arcsec")
        return self.tr("not detectable") if m is None else self._arcsec(m)

    def _who(self, x: dict) -> str:
        return (self.tr("tracker %1").replace("%1", str(x.get("instrument")))
                if x.get("part") == "tracker" else str(x.get("theodolite")))

    def _target(self, x: dict) -> str:
        typ = x.get("type")
        if typ == "autocollimation":
            return f"{x.get('frame')} {x.get('face')}"
        if typ == "sighting":
            return str(x.get("target"))
        point = x.get("point")                # counted from 1, as the wizard counts
        return self.tr("%1 point %2").replace("%1", str(x.get("instrument"))).replace(
            "%2", "?" if point is None else str(int(point) + 1))

    def _step_no(self, x: dict) -> str:
        step = x.get("step")
        return str((step if step is not None else x.get("observation", 0)) + 1)

    @staticmethod
    def _circle(x: dict) -> str:
        return "-" if x.get("part") == "tracker" else str(x.get("circle"))

    def _uncontrolled_cells(self, x: dict) -> list[str]:
        return [self._step_no(x), self._who(x), self._target(x), self._circle(x),
                str(x.get("quantity")), f"{float(x.get('redundancy', 0.0)):.2f}",
                self._mdb_text(x), self._effect_text(x)]

    def _tip(self, x: dict) -> str:
        eff = x.get("effect_arcsec") or {}
        lines = [self.reading_name(x),
                 self.tr("redundancy number r = %1, MDB %2").replace(
                     "%1", f"{float(x.get('redundancy', 0.0)):.3f}").replace(
                     "%2", self._mdb_text(x))]
        rests = set(x.get("rests_on") or [])
        for n, e in eff.items():
            if e is None and n not in rests:
                continue
            lines.append(self.tr("an undetected error of one MDB moves %1 by %2")
                         .replace("%1", n).replace("%2", self._arcsec(e)) if e is not None
                         else self.tr("an error goes wholly into %1").replace("%1", n))
        lines.append(self.tr("stored as: %1").replace("%1", ui_text(str(x.get("label", "")))))
        return "\n".join(lines)

    @staticmethod
    def _sorted_readings(v) -> list[dict]:
        """The verdict's readings in the order of the Readings tab."""
        return sorted(v.readings, key=lambda x: (x.get("step") or 0,
                                                 x.get("part") != "theodolite"))

    def _reading_rows(self, readings: list[dict]) -> list[tuple[list[str], str | None, str]]:
        v = self.verdict
        out_steps = {r.get("step") for r in v.residuals if r.get("outlier")}
        rows = []
        for x in readings:
            w = x.get("w")
            res = x.get("residual_arcsec")
            if not x.get("controlled", True):
                state, bg = self.tr("uncontrolled"), UNCONTROLLED_BG
            elif x.get("step") in out_steps and w is not None and abs(w) > 3.5:
                state, bg = self.tr("OUTLIER"), OUTLIER_BG
            else:
                state, bg = "", None
            rows.append(([self._step_no(x), self._who(x), self._target(x), self._circle(x),
                          str(x.get("quantity")),
                          "" if res is None else f"{float(res):+.2f}\"",
                          "" if w is None else f"{float(w):+.2f}",
                          f"{float(x.get('redundancy', 0.0)):.2f}", self._mdb_text(x),
                          self._effect_text(x), state], bg, self._tip(x)))
        return rows

    def _fill_table(self, t: QTableWidget, rows: list, start: int = 0,
                    total: int | None = None) -> None:
        """``rows`` of (cells, background, tooltip) into ``t`` from row ``start`` on, the
        table ``total`` rows long (default: ``start + len(rows)``): only the cells that
        differ are set (items are reused, the columns measured once)."""
        total = start + len(rows) if total is None else total
        with held_resize(t):
            if t.rowCount() != total:
                t.setRowCount(total)
            for r, (cells, bg, tip) in enumerate(rows, start):
                brush = QBrush(QColor(bg)) if bg else QBrush()
                fg = QBrush(QColor("#000000")) if bg else QBrush()
                for c, txt in enumerate(cells):
                    it = t.item(r, c)
                    if it is None:
                        it = QTableWidgetItem()
                        t.setItem(r, c, it)
                    if it.text() != txt:
                        it.setText(txt)
                    if it.toolTip() != tip:
                        it.setToolTip(tip)
                    if it.background() != brush:
                        it.setBackground(brush)
                    if it.foreground() != fg:
                        it.setForeground(fg)

    def _remedies(self) -> list[str]:
        """What to do about the uncontrolled readings, by kind of reading."""
        kinds = {(x.get("type"), x.get("part"), x.get("quantity"))
                 for x in self.verdict.uncontrolled}
        out = []
        if any(k[0] == "autocollimation" for k in kinds):
            out.append(self.tr("Autocollimated faces: read each face on both circles (face "
                               "left and face right), or autocollimate a third face of the "
                               "cube."))
        if any(k[0] == "sighting" for k in kinds):
            out.append(self.tr("Mutual sightings: read each sighting on both circles, and "
                               "sight the other pairs of theodolites too."))
        if any(k[0] == "star" for k in kinds):
            out.append(self.tr("Scan points: take each point twice (repeats), or on both "
                           "faces."))
        return out

    def _reliability_html(self, color: str, short: str, reasons: list[str]) -> str:
        v = self.verdict
        e = html.escape
        h = [f"<p style='color:{color}; font-weight:bold; font-size:large'>{e(short)}</p>"]
        if not v.assessed:
            h.append("<p>" + e(self.tr(
                "This solution was stored without a reliability check (stored before StarAlign "
                "checked it, or the operation's own processing): whether every reading is "
                "checked by the others is not known. Solve the session again to check it."))
                + "</p>")
            return "".join(h)
        if reasons:
            h.append("<p><b>" + e(self.tr("Why:")) + "</b></p><ul>")
            h.extend(f"<li>{e(r)}</li>" for r in reasons)
            h.append("</ul>")
        else:
            h.append("<p>" + e(self.tr("No outlier, the chi-square test passes, every cube "
                                       "face angle agrees and every reading is checked by "
                                       "the others.")) + "</p>")
        unc = v.uncontrolled
        rs = [float(x.get("redundancy", 0.0)) for x in v.readings]
        if unc:
            h.append("<p><b>" + e(self.tr("Uncontrolled readings (%1, in the table):")
                                  .replace("%1", str(len(unc)))) + "</b> " + e(self.tr(
                "nothing else in this session checks them (redundancy number r below %1). A "
                "mistake in one of them (a wrong face or target, a misread circle, a bumped "
                "instrument) passes every test and goes into the result unseen. MDB is the "
                "smallest error the tests would catch; \"not detectable\": none.")
                .replace("%1", f"{v.threshold:g}" if v.threshold is not None else "0.1"))
                + "</p>")
            h.append("<p><b>" + e(self.tr("Remedy:")) + "</b> " + e(" ".join(self._remedies()))
                     + " " + e(self.tr("Then measure the session again.")) + "</p>")
        elif rs:
            worst = max(v.readings, key=lambda x: x.get("mdb_arcsec") or 0.0)
            h.append("<p>" + e(self.tr("Every reading is controlled: smallest redundancy "
                                       "number r = %1 (r of 1: fully checked, 0: not at all); "
                                       "largest MDB %2 (%3).")
                               .replace("%1", f"{min(rs):.2f}")
                               .replace("%2", self._mdb_text(worst))
                               .replace("%3", self.reading_name(worst))) + "</p>")
        for t in v.transitions:
            if t.get("max_effect_arcsec") is not None:
                x = next((r for r in v.readings
                          if r.get("observation") == t.get("max_effect_observation")
                          and r.get("label") == t.get("max_effect_label")), None)
                who = self.reading_name(x) if x else str(t.get("max_effect_label"))
                h.append("<p>" + e(self.tr("%1: an error of one MDB in a checked reading that "
                                           "the tests miss moves it by up to %2 (%3).")
                                   .replace("%1", str(t.get("name")))
                                   .replace("%2", self._arcsec(t["max_effect_arcsec"]))
                                   .replace("%3", who)) + "</p>")
        for note in v.label_swaps:
            h.append("<p><b>" + e(self.tr("Note:")) + "</b> " + e(self.tr(
                "face labels the readings cannot check: %1. Make sure each theodolite "
                "looks at the face the plan names: a swap would not show in any test.")
                .replace("%1", ui_text(note))) + "</p>")
        if v.alpha is not None:
            h.append("<p style='color:#606060'>" + e(self.tr(
                "Tests: w-test size alpha = %1, power %2 (delta0 = %3).")
                .replace("%1", f"{v.alpha:.3g}").replace("%2", f"{v.power:.2f}")
                .replace("%3", f"{v.delta0:.2f}")) + "</p>")
        return "".join(h)

    def verdict_text(self) -> str:
        """The verdict line, the Reliability tab's text and both tables as plain text (tests
        and docs)."""
        parts = [self.verdict_label.text(), self.reliability_text.toPlainText()]
        for t in (self.uncontrolled_table, self.readings_table):
            for r in range(t.rowCount()):
                parts.append(" | ".join(t.item(r, c).text() for c in range(t.columnCount())))
        return "\n".join(parts)

    def source_lines(self, res) -> list[str]:
        """Per source session of a combination, whether it is fine (its stored verdict): a
        blunder in a source that nothing checks is in the combination too."""
        ops = dict(res.sources)
        out = []
        for sid, v in sorted(getattr(res, "source_verdicts", {}).items()):
            what = f"{sid} ({ops.get(sid, '?')})"
            if v is None or not v.assessed:
                out.append(self.tr("input session %1: not assessed").replace("%1", what))
            elif v.fine:
                out.append(self.tr("input session %1: fine").replace("%1", what))
            else:
                out.append(self.tr("input session %1: NOT fine (%2 uncontrolled readings, %3 "
                                   "reasons): this result inherits it")
                           .replace("%1", what).replace("%2", str(len(v.uncontrolled)))
                           .replace("%3", str(len(v.problems))))
        return out

    def _fill_row(self, r: int, t) -> None:
        a = t.angles_rad
        d, rl = t.transition.direction_roll_arcsec()
        mode = self.row_mode(t)
        cells = [t.key, *(angle_text(x, mode) for x in a), f"{d:.2f}\"", f"{rl:.2f}\"",
                 ui_text(t.provenance)]
        grey = self.is_secondary(t)
        tip = (self.tr("a theodolite frame of the stand (turned by tens of degrees); the "
                       "goal is the first row") if grey else "")
        if mode != self.mode:
            tip = (tip + "\n" if tip else "") + self.tr("a rotation above 1 deg: shown in DMS")
        n_unc = self._resting().get(t.key, 0)
        if n_unc:
            tip = (tip + "\n" if tip else "") + self.tr(
                "rests on %1 readings nothing else checks: see Reliability").replace(
                "%1", str(n_unc))
        shown = (cells, tip, grey, t.main, n_unc)
        if r < len(self._shown_rows) and self._shown_rows[r] == shown:
            return                        # the row shows this already: no item touched
        while len(self._shown_rows) <= r:
            self._shown_rows.append(None)
        self._shown_rows[r] = shown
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
            if c == 0:          # a transition resting on uncontrolled readings is marked
                bg = QBrush(QColor(UNCONTROLLED_BG)) if n_unc else QBrush()
                if it.background() != bg:
                    it.setBackground(bg)

    def _resting(self) -> dict[str, int]:
        """Transition name -> how many uncontrolled readings it rests on (stored verdict)."""
        v = self.verdict
        if v is None or not v.assessed:
            return {}
        return {str(t.get("name")): len(t.get("uncontrolled") or [])
                for t in v.transitions if t.get("uncontrolled")}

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
        with held_resize(self.table):
            for r, t in enumerate(self.trans):
                self._fill_row(r, t)
        self.show_detail()

    def show_detail(self) -> None:
        r = self.selected_row()          # by row: ops 3/4 give one transition twice
        t = self.trans[r] if 0 <= r < len(self.trans) else None
        if t is None:
            if self.detail.toPlainText():
                self.detail.setPlainText("")
            return
        sig = t.transition.sigma_arcsec(t.src)
        d, rl = t.transition.direction_roll_arcsec()
        cov = t.transition.cov_in(t.src)
        # short lines: three numbers a line, a label on a line of its own
        txt = [t.key, f"v_{t.dst} = M v_{t.src}", matrix_text(t.matrix), "",
               self.tr("rotation vector: ").strip(),
               "  ".join(angle_text(x, self.row_mode(t)) for x in t.angles_rad),
               self.tr("sigma in %1 axes: ").strip().replace("%1", t.src),
               "  ".join(f"{s:.3f}\"" for s in sig),
               self.tr("direction / roll: ") + f"{d:.3f}\" / {rl:.3f}\"", "",
               self.tr("covariance (rad^2, %1 axes):").replace("%1", t.src),
               matrix_text(cov, "{:+.4e}"), "", self.tr("source: ") + ui_text(t.provenance)]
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
