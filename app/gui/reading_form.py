"""The hand-read reading form: a theodolite read by eye, typed in DMS or decimal degrees on
either face, with the repeat statistics of the pointing live (like the stand tools operators
use), and Accept / Retake / Reject (with a reason) / Abort.

The statistics are :func:`staralign.core.readings.repeat_stats` (the code behind
``staralign solve``'s repeats: circular mean, RMS, 3 sigma, outlying repeats by median/MAD
with the theodolite's sigma as the floor) of every reading of the same theodolite, target and
circle in the session, plus the reading being typed (before it is accepted). The readings
stored so far come with the prompt (:class:`ReadingPrompt`, made on the scan worker thread by
:class:`staralign.app.gui.worker.GuiOperator`): the GUI thread never reads the store.

Rejecting a stored reading answers ``("reject", {"step", "observation_id", "reason"})``: the
operator object rejects it in the store on the worker thread (the row stays, excluded, the
reason in the audit log) and the runner takes that step again.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QColor
from PySide6.QtWidgets import (
    QAbstractItemView,
    QComboBox,
    QDialog,
    QDialogButtonBox,
    QFormLayout,
    QGroupBox,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QLineEdit,
    QPushButton,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)
from staralign.core.readings import parse_reading, repeat_stats, to_face_one, wrap180
from staralign.core.rotations import format_dms
from staralign.core.session import Prompt

#: the factor of the instrument's sigma at which a repeat is flagged as outlying
OUTLIER_K = 3.0
#: an RMS of the repeats above this many sigmas of the instrument is shown in red
SPREAD_WARN_SIGMAS = 2.0


@dataclass(frozen=True)
class StoredReading:
    """A reading stored in the session: its observation id, step, attempt, the raw circles
    and whether it was rejected (excluded)."""

    observation_id: int
    step: int
    hz_deg: float
    v_deg: float
    circle: str
    excluded: bool = False
    attempt: int = 0


@dataclass(frozen=True)
class ReadingPrompt(Prompt):
    """A ``read`` prompt with what the form needs to show the repeats: the readings of the
    same theodolite and target stored so far (any circle, rejected ones too), the
    theodolite's sigma (arcsec, from the stand profile) and a message for the operator (the
    result of a rejection)."""

    history: tuple[StoredReading, ...] = ()
    sigma_arcsec: float | None = None
    notice: str = ""


def same_pointing(obs: dict, prompt) -> bool:
    """Is the stored observation ``obs`` a reading of the prompt's theodolite and target?"""
    t = prompt.target
    kind = t.get("type")
    if obs.get("theodolite") != prompt.device or obs.get("type") != kind:
        return False
    if kind == "autocollimation":
        return (obs.get("frame"), obs.get("face")) == (t.get("frame"), t.get("face"))
    if kind == "sighting":
        return obs.get("target") == t.get("theodolite")
    if kind == "star":
        return obs.get("point") == t.get("point")
    return False


def history_of(observations, prompt) -> tuple[StoredReading, ...]:
    """The stored readings (``core.store.StoredObservation``) of the prompt's pointing."""
    return tuple(StoredReading(o.id, o.step, float(o.data["hz_deg"]), float(o.data["v_deg"]),
                               str(o.data.get("circle", "I")), bool(o.excluded),
                               int(getattr(o, "attempt", 0)))
                 for o in observations
                 if "hz_deg" in o.data and "v_deg" in o.data and same_pointing(o.data, prompt))


@dataclass(frozen=True)
class Row:
    """One reading of the statistics: stored (``reading`` set) or the one being typed."""

    hz_deg: float          # face I
    v_deg: float           # face I
    reading: StoredReading | None
    used: bool             # in the statistics (not rejected)
    dhz_sky_arcsec: float = math.nan
    dv_arcsec: float = math.nan
    outlying: bool = False


@dataclass(frozen=True)
class PointingStats:
    """The repeats of one pointing on one circle: the rows (stored and typed) and
    :func:`~staralign.core.readings.repeat_stats` of the used ones (None below 1)."""

    rows: tuple[Row, ...]
    stats: object | None
    sigma_arcsec: float | None


def pointing_stats(history, circle: str, typed: tuple[float, float] | None,
                   sigma_arcsec: float | None) -> PointingStats:
    """Statistics of the readings of ``history`` on ``circle`` plus the ``typed`` reading
    (raw, on ``circle``), face-I sense; deviations from the mean of the kept readings (Hz on
    the sky, scaled by sin V); outlying repeats at :data:`OUTLIER_K` with the instrument's
    sigma as floor."""
    stored = [h for h in history if h.circle == circle]
    rows = [(to_face_one(h.hz_deg, h.v_deg, circle), h, not h.excluded) for h in stored]
    if typed is not None:
        rows.append((to_face_one(typed[0], typed[1], circle), None, True))
    used = [k for k, r in enumerate(rows) if r[2]]
    if not used:
        return PointingStats(tuple(Row(hv[0], hv[1], h, u) for hv, h, u in rows), None,
                             sigma_arcsec)
    floor = sigma_arcsec if sigma_arcsec else 2.0
    st = repeat_stats([rows[k][0] for k in used], k=OUTLIER_K, floor_arcsec=floor)
    out_idx = {used[j] for j in st.rejected}
    sinv = math.sin(math.radians(st.v_deg))
    out = []
    for k, (hv, h, u) in enumerate(rows):
        dhz = float(wrap180(hv[0] - st.hz_deg)) * 3600.0 * sinv
        dv = (hv[1] - st.v_deg) * 3600.0
        out.append(Row(hv[0], hv[1], h, u, dhz, dv, k in out_idx))
    return PointingStats(tuple(out), st, sigma_arcsec)


class ReasonDialog(QDialog):
    """Why a reading is rejected: one line, required, at most ``MAX_REASON_CHARS``."""

    def __init__(self, what: str, parent=None):
        super().__init__(parent)
        self.setWindowTitle(self.tr("Reject reading"))
        lay = QVBoxLayout(self)
        lab = QLabel(what)
        lab.setWordWrap(True)
        lay.addWidget(lab)
        from staralign.core.store import MAX_REASON_CHARS  # not before the first paint (sqlite)
        self.reason = QLineEdit()
        self.reason.setMaxLength(MAX_REASON_CHARS)
        self.reason.setPlaceholderText(self.tr("e.g. theodolite bumped, reticle not sharp"))
        lay.addWidget(QLabel(self.tr("Reason (kept in the audit log):")))
        lay.addWidget(self.reason)
        self.buttons = QDialogButtonBox(QDialogButtonBox.Ok | QDialogButtonBox.Cancel)
        self.ok_btn = self.buttons.button(QDialogButtonBox.Ok)
        self.ok_btn.setText(self.tr("Reject"))
        self.buttons.button(QDialogButtonBox.Cancel).setText(self.tr("Cancel"))
        self.buttons.accepted.connect(self.accept)
        self.buttons.rejected.connect(self.reject)
        lay.addWidget(self.buttons)
        self.reason.textChanged.connect(self._check)
        self._check()

    def _check(self, *_):
        self.ok_btn.setEnabled(bool(self.reason.text().strip()))

    def text(self) -> str:
        return self.reason.text().strip()


class ReadingForm(QWidget):
    """Hz and V typed in DMS or decimal degrees, the face, the face-I equivalent of a face-II
    reading, the repeat statistics, and the operator's four answers."""

    answered = Signal(str, object)   # "ok" | "retake" | "reject" | "abort", value

    COLUMNS = 6

    def __init__(self, parent=None):
        super().__init__(parent)
        self.prompt = None
        self.history: tuple[StoredReading, ...] = ()
        self.sigma_arcsec: float | None = None
        self.current: PointingStats | None = None
        self.reason_dialog: ReasonDialog | None = None
        self._chosen: int | None = None   # observation id the operator selected
        self._auto = False                # selecting by program (not the operator's choice)
        lay = QVBoxLayout(self)
        lay.setContentsMargins(0, 0, 0, 0)
        form = QFormLayout()
        self.hz = QLineEdit()
        self.v = QLineEdit()
        for e in (self.hz, self.v):
            e.setPlaceholderText(self.tr("e.g. 123 45 06.7 or 123.75186"))
        self.circle = QComboBox()
        self.circle.addItems(["I", "II"])
        self.circle.setToolTip(self.tr("The face the theodolite was read on (circle left = I)"))
        form.addRow(self.tr("Hz:"), self.hz)
        form.addRow(self.tr("V:"), self.v)
        form.addRow(self.tr("Face:"), self.circle)
        self.face_one = QLabel("-")
        self.face_one.setTextInteractionFlags(Qt.TextSelectableByMouse)
        form.addRow(self.tr("Face I:"), self.face_one)
        lay.addLayout(form)
        self.error = QLabel("")
        self.error.setWordWrap(True)
        self.error.setStyleSheet("color: #b00;")
        lay.addWidget(self.error)
        self.stats_box = QGroupBox(self.tr("Repeats of this pointing"))
        sl = QVBoxLayout(self.stats_box)
        self.summary = QLabel("")
        self.summary.setWordWrap(True)
        self.summary.setTextFormat(Qt.RichText)
        sl.addWidget(self.summary)
        self.table = QTableWidget(0, self.COLUMNS)
        self.table.setHorizontalHeaderLabels([
            self.tr("step"), self.tr("Hz (face I)"), self.tr("V (face I)"),
            self.tr("dHz on sky"), self.tr("dV"), self.tr("note")])
        self.table.verticalHeader().setVisible(False)
        self.table.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.table.setSelectionBehavior(QAbstractItemView.SelectRows)
        self.table.setSelectionMode(QAbstractItemView.SingleSelection)
        hh = self.table.horizontalHeader()
        hh.setSectionResizeMode(QHeaderView.ResizeToContents)
        hh.setStretchLastSection(True)
        self.table.setMinimumHeight(110)
        sl.addWidget(self.table)
        lay.addWidget(self.stats_box)
        self.notice = QLabel("")
        self.notice.setWordWrap(True)
        lay.addWidget(self.notice)
        row = QHBoxLayout()
        self.accept_btn = QPushButton(self.tr("Accept"))
        self.retake_btn = QPushButton(self.tr("Retake"))
        self.reject_btn = QPushButton(self.tr("Reject reading..."))
        self.reject_btn.setToolTip(self.tr("Reject the selected stored reading: it stays in "
                                           "the store, excluded, with your reason, and its "
                                           "step is taken again"))
        self.abort_btn = QPushButton(self.tr("Abort"))
        for b in (self.accept_btn, self.retake_btn, self.reject_btn, self.abort_btn):
            row.addWidget(b)
        lay.addLayout(row)
        self.accept_btn.clicked.connect(self.accept)
        self.hz.returnPressed.connect(self.accept)
        self.v.returnPressed.connect(self.accept)
        self.retake_btn.clicked.connect(lambda: self._answer("retake", None))
        self.abort_btn.clicked.connect(lambda: self._answer("abort", None))
        self.reject_btn.clicked.connect(self.ask_reject)
        self.hz.textChanged.connect(self.refresh)
        self.v.textChanged.connect(self.refresh)
        self.circle.currentTextChanged.connect(self.refresh)
        self.table.itemSelectionChanged.connect(self._selection_changed)

    # -- prompt
    def set_prompt(self, prompt) -> None:
        """Show a ``read`` prompt (a :class:`ReadingPrompt` carries the stored readings); the
        same step asked again (after a rejection) keeps what was typed."""
        again = self.prompt is not None and self.prompt.step == prompt.step
        self.prompt = prompt
        self.history = tuple(getattr(prompt, "history", ()))
        self.sigma_arcsec = getattr(prompt, "sigma_arcsec", None)
        self.notice.setText(getattr(prompt, "notice", ""))
        if not again:
            self._chosen = None
            for e in (self.hz, self.v):
                e.blockSignals(True)
                e.clear()
                e.blockSignals(False)
            self.circle.blockSignals(True)
            self.circle.setCurrentText(prompt.circle if prompt.circle in ("I", "II") else "I")
            self.circle.blockSignals(False)
        self.error.setText("")
        self.setEnabled(True)
        self.refresh()

    def clear(self) -> None:
        self.prompt = None

    # -- the typed reading
    def reading(self) -> dict:
        """The typed reading on the chosen face, checked as the CLI checks it
        (``core.readings.parse_reading``; a V of the other face is refused naming it)."""
        hz, v, face = parse_reading(self.hz.text(), self.v.text(), self.circle.currentText())
        return {"hz_deg": hz, "v_deg": v, "circle": face}

    def _typed(self):
        """``(hz, v)`` when the fields hold a valid reading on the chosen face, else the
        message (empty while nothing is typed)."""
        if not self.hz.text().strip() or not self.v.text().strip():
            return None, ""
        try:
            r = self.reading()
        except ValueError as exc:
            return None, str(exc)
        return (r["hz_deg"], r["v_deg"]), ""

    def refresh(self, *_) -> None:
        """Recompute the face-I equivalent and the statistics (called as the operator types)."""
        circle = self.circle.currentText()
        typed, message = self._typed()
        self.error.setText(message)
        if typed is None:
            self.face_one.setText("-")
        else:
            h1, v1 = to_face_one(typed[0], typed[1], circle)
            text = f"Hz {format_dms(h1, 1)}  V {format_dms(v1, 1)}"
            if circle == "II":
                text += self.tr("  (converted from face II)")
            self.face_one.setText(text)
        self.current = pointing_stats(self.history, circle, typed, self.sigma_arcsec)
        self._show_stats(self.current)

    def _show_stats(self, ps: PointingStats) -> None:
        self.table.setRowCount(len(ps.rows))
        select = None
        for r, row in enumerate(ps.rows):
            if row.reading is None:
                step, note = "-", self.tr("typed, not stored")
            else:
                step = str(row.reading.step + 1)
                if row.reading.attempt:
                    step += self.tr(" (try %1)").replace("%1", str(row.reading.attempt + 1))
                note = self.tr("rejected") if row.reading.excluded else ""
            if row.outlying:
                note = (note + "; " if note else "") + self.tr("outlying (3 sigma)")
            cells = [step, format_dms(row.hz_deg, 1), format_dms(row.v_deg, 1),
                     "" if not row.used else f"{row.dhz_sky_arcsec:+.1f}\"",
                     "" if not row.used else f"{row.dv_arcsec:+.1f}\"", note]
            for c, text in enumerate(cells):
                it = QTableWidgetItem(text)
                if row.outlying:
                    it.setForeground(QColor("#b00"))
                elif not row.used:
                    it.setForeground(QColor("#888"))
                    f = it.font()
                    f.setStrikeOut(True)
                    it.setFont(f)
                elif row.reading is None:
                    f = it.font()
                    f.setItalic(True)
                    it.setFont(f)
                self.table.setItem(r, c, it)
            if row.reading is not None and row.used:   # offer the outlying one, else the last
                if select is None or row.outlying or not ps.rows[select].outlying:
                    select = r
        self.summary.setText(self._summary_text(ps))
        chosen = [r for r, row in enumerate(ps.rows) if row.used and row.reading is not None
                  and row.reading.observation_id == self._chosen]
        self._auto = True
        self.table.clearSelection()
        if chosen or select is not None:
            self.table.selectRow(chosen[0] if chosen else select)
        self._auto = False
        self._selection_changed()

    def _summary_text(self, ps: PointingStats) -> str:
        st = ps.stats
        sig = ps.sigma_arcsec
        sig_text = (self.tr("instrument sigma %1\"").replace("%1", f"{sig:.1f}")
                    if sig else self.tr("instrument sigma unknown"))
        if st is None:
            return self.tr("No reading of this pointing on face %1 yet; %2") \
                .replace("%1", self.circle.currentText()).replace("%2", sig_text)
        lines = [self.tr("n = %1, mean Hz %2, V %3 (face I)").replace("%1", str(st.n))
                 .replace("%2", format_dms(st.hz_deg, 1)).replace("%3", format_dms(st.v_deg, 1))]
        if st.n > 1:
            def spread(rms):
                text = f"{rms:.1f}\""
                if sig:
                    text += f" = {rms / sig:.2f} \u03c3"
                    if rms > SPREAD_WARN_SIGMAS * sig:
                        text = f"<span style='color:#b00'>{text}</span>"
                return text
            lines.append(self.tr("RMS Hz on sky %1, V %2; 3 sigma %3 / %4; %5")
                         .replace("%1", spread(st.hz_sky_rms_arcsec))
                         .replace("%2", spread(st.v_rms_arcsec))
                         .replace("%3", f"{3 * st.hz_sky_rms_arcsec:.1f}\"")
                         .replace("%4", f"{st.v_3sigma_arcsec:.1f}\"").replace("%5", sig_text))
        else:
            lines.append(sig_text)
        n_out = sum(r.outlying for r in ps.rows)
        if n_out:
            lines.append("<span style='color:#b00'>" + self.tr(
                "%1 outlying repeat(s) beyond 3 sigma: retake, or reject the stored one")
                .replace("%1", str(n_out)) + "</span>")
        return "<br>".join(lines)

    # -- answers
    def selected_reading(self) -> StoredReading | None:
        """The stored reading selected in the table (one that is in use), if any."""
        if self.current is None:
            return None
        rows = self.table.selectionModel().selectedRows()
        if not rows or rows[0].row() >= len(self.current.rows):
            return None
        row = self.current.rows[rows[0].row()]
        return row.reading if row.reading is not None and row.used else None

    def _selection_changed(self) -> None:
        sel = self.selected_reading()
        if not self._auto:         # the operator's choice is kept while typing
            self._chosen = None if sel is None else sel.observation_id
        self.reject_btn.setEnabled(sel is not None)

    def accept(self) -> None:
        if self.prompt is None:
            return
        try:
            value = self.reading()
        except ValueError as exc:
            self.error.setText(str(exc))
            return
        self._answer("ok", value)

    def ask_reject(self) -> None:
        """Ask the reason for rejecting the selected stored reading (a small dialog)."""
        sel = self.selected_reading()
        if sel is None or self.prompt is None:
            return
        what = self.tr("Reject the reading of step %1 (Hz %2, V %3, face %4)? It stays in the "
                       "store, excluded from the solution, and the step is taken again.") \
            .replace("%1", str(sel.step + 1)).replace("%2", format_dms(sel.hz_deg, 1)) \
            .replace("%3", format_dms(sel.v_deg, 1)).replace("%4", sel.circle)
        dlg = ReasonDialog(what, self)
        self.reason_dialog = dlg
        dlg.accepted.connect(lambda: self.reject_reading(sel, dlg.text()))
        dlg.finished.connect(lambda *_: setattr(self, "reason_dialog", None))
        dlg.open()

    def reject_reading(self, reading: StoredReading, reason: str) -> None:
        """Answer ``reject`` for ``reading`` with ``reason`` (the form waits for the prompt
        to come again with the readings as they are now)."""
        if self.prompt is None or not reason.strip():
            return
        self.setEnabled(False)
        self.notice.setText(self.tr("rejecting the reading of step %1...")
                            .replace("%1", str(reading.step + 1)))
        self.answered.emit("reject", {"step": reading.step,
                                      "observation_id": reading.observation_id,
                                      "reason": reason.strip()})

    def _answer(self, kind: str, value) -> None:
        if self.prompt is None:
            return
        self.prompt = None
        self.answered.emit(kind, value)

