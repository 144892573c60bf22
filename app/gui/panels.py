"""Operator panels: devices, the operation wizard with the scan controls, log, session info."""
from __future__ import annotations

import time

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QKeySequence, QPainter, QShortcut
from PySide6.QtWidgets import (
    QAbstractItemView,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QPlainTextEdit,
    QPushButton,
    QSpinBox,
    QStyle,
    QStyleOptionProgressBar,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)


class ProgressBar(QWidget):
    """A progress bar drawn by the style like ``QProgressBar``, but repainted asynchronously.

    ``QProgressBar.setValue`` repaints synchronously; in a window that holds OpenGL widgets
    (the VTK views) every synchronous repaint recomposes the whole window, which cost ~50 ms
    of the GUI thread per scan point. Here ``setValue`` only schedules a paint (``update``),
    coalesced with everything else Qt paints in the same pass."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self._value, self._max = 0, 100
        self.setMinimumHeight(18)

    def value(self) -> int:
        return self._value

    def maximum(self) -> int:
        return self._max

    def setValue(self, v: int) -> None:  # noqa: N802 (Qt naming)
        if int(v) != self._value:
            self._value = int(v)
            self.update()

    def setMaximum(self, m: int) -> None:  # noqa: N802
        if int(m) != self._max:
            self._max = int(m)
            self.update()

    def paintEvent(self, ev):  # noqa: N802
        opt = QStyleOptionProgressBar()
        opt.initFrom(self)
        opt.minimum, opt.maximum, opt.progress = 0, max(self._max, 1), self._value
        opt.textVisible = False
        p = QPainter(self)
        self.style().drawControl(QStyle.CE_ProgressBar, opt, p, self)
        p.end()


class DevicesPanel(QWidget):
    """One row per device: state, last reading, warning; connect/disconnect; fault injection."""

    connect_requested = Signal(str, bool)       # device id, connect?
    fault_requested = Signal(str)

    def __init__(self, devices=(), parent=None):
        super().__init__(parent)
        self.ids: list[str] = []
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        self.table = QTableWidget(0, 4)
        self.table.setHorizontalHeaderLabels([self.tr("device"), self.tr("state"),
                                              self.tr("last reading"), self.tr("warning")])
        self.table.verticalHeader().setVisible(False)
        self.table.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.table.setSelectionBehavior(QAbstractItemView.SelectRows)
        self.table.horizontalHeader().setSectionResizeMode(QHeaderView.ResizeToContents)
        self.table.horizontalHeader().setStretchLastSection(True)
        lay.addWidget(self.table)
        row = QHBoxLayout()
        self.connect_all = QPushButton(self.tr("Connect all"))
        self.connect_btn = QPushButton(self.tr("Connect"))
        self.disconnect_btn = QPushButton(self.tr("Disconnect"))
        self.fault_btn = QPushButton(self.tr("Inject fault"))
        self.fault_btn.setToolTip(self.tr("Simulated stand only: the selected device fails "
                                          "its next reading"))
        for b in (self.connect_all, self.connect_btn, self.disconnect_btn, self.fault_btn):
            row.addWidget(b)
        lay.addLayout(row)
        self.connect_all.clicked.connect(
            lambda: [self.connect_requested.emit(i, True) for i in self.ids])
        self.connect_btn.clicked.connect(lambda: self._selected(True))
        self.disconnect_btn.clicked.connect(lambda: self._selected(False))
        self.fault_btn.clicked.connect(self._fault)
        self.set_devices(devices)

    def set_devices(self, devices) -> None:
        """Fill the table (``backend.DeviceInfo`` list)."""
        devices = list(devices)
        self.ids = [d.id for d in devices]
        self._shown: dict[str, tuple[str, str]] = {}
        self.table.setRowCount(len(devices))
        for r, d in enumerate(devices):
            it = QTableWidgetItem(d.id)
            it.setToolTip(f"{d.display} ({d.role})")
            self.table.setItem(r, 0, it)
            for c in (1, 2, 3):
                self.table.setItem(r, c, QTableWidgetItem(""))
            self.set_state(d.id, d.connected)
        for b in (self.connect_all, self.connect_btn, self.disconnect_btn, self.fault_btn):
            b.setEnabled(bool(devices))

    def _sel_id(self) -> str | None:
        rows = self.table.selectionModel().selectedRows()
        return self.ids[rows[0].row()] if rows else None

    def _selected(self, on: bool) -> None:
        i = self._sel_id()
        if i:
            self.connect_requested.emit(i, on)

    def _fault(self) -> None:
        i = self._sel_id()
        if i:
            self.fault_requested.emit(i)

    def set_state(self, dev_id: str, connected: bool, text: str | None = None) -> None:
        r = self.ids.index(dev_id)
        it = self.table.item(r, 1)
        it.setText(text or (self.tr("connected") if connected else self.tr("disconnected")))
        it.setForeground(Qt.darkGreen if connected else Qt.darkRed)

    def show_state(self, dev_id: str, state: str, warning: str = "") -> None:
        """``state`` from ``Backend.device_state``: connected | disconnected | fault.
        Only touches the table when something changed."""
        if getattr(self, "_shown", {}).get(dev_id) == (state, warning) or dev_id not in self.ids:
            return
        self._shown[dev_id] = (state, warning)
        text = {"connected": self.tr("connected"), "disconnected": self.tr("disconnected"),
                "fault": self.tr("FAULT (not responding)"),
                "connecting": self.tr("connecting..."),
                "disconnecting": self.tr("disconnecting...")}.get(state, state)
        self.set_state(dev_id, state == "connected", text)
        if state == "fault":
            self.table.item(self.ids.index(dev_id), 1).setForeground(Qt.red)
        self.set_warning(dev_id, warning)

    def set_reading(self, dev_id: str, text: str) -> None:
        if dev_id in self.ids:
            self.table.item(self.ids.index(dev_id), 2).setText(text)

    def set_warning(self, dev_id: str, text: str) -> None:
        it = self.table.item(self.ids.index(dev_id), 3)
        it.setText(text)
        it.setForeground(Qt.red)

    def state_text(self, dev_id: str) -> str:
        return self.table.item(self.ids.index(dev_id), 1).text()


class WizardPanel(QGroupBox):
    """The current instruction in words, its target, face, circle, repeats; take/next keys;
    and the scan controls (start, pause, resume, abort) with progress and time left."""

    take_requested = Signal()
    next_requested = Signal()
    start_requested = Signal(int)     # number of scan points
    pause_requested = Signal()
    resume_requested = Signal()
    abort_requested = Signal()

    def __init__(self, parent=None):
        super().__init__(self.tr("Stage I, operation 2a: M[cube <- internal]"), parent)
        lay = QVBoxLayout(self)
        self.step_label = QLabel("")
        self.instruction = QLabel(self.tr("Connect the devices, then start the scan."))
        self.instruction.setWordWrap(True)
        f = self.instruction.font()
        f.setPointSize(f.pointSize() + 3)
        f.setBold(True)
        self.instruction.setFont(f)
        self.instruction.setMinimumHeight(60)
        form = QFormLayout()
        self.target = QLabel("-")
        self.face_circle = QLabel("-")
        self.repeats = QLabel("-")
        for lab in (self.target, self.face_circle, self.repeats, self.step_label):
            lab.setWordWrap(True)      # a long target must not widen the panel mid-scan
        form.addRow(self.tr("Point at:"), self.target)
        form.addRow(self.tr("Face / circle:"), self.face_circle)
        form.addRow(self.tr("Repeats:"), self.repeats)
        lay.addWidget(self.step_label)
        lay.addWidget(self.instruction)
        lay.addLayout(form)
        manual = QHBoxLayout()
        self.take_btn = QPushButton(self.tr("Take reading (F5)"))
        self.next_btn = QPushButton(self.tr("Next (F6)"))
        manual.addWidget(self.take_btn)
        manual.addWidget(self.next_btn)
        lay.addLayout(manual)
        grid = QGridLayout()
        self.points = QSpinBox()
        self.points.setRange(5, 26)
        self.points.setValue(14)
        self.points.setSuffix(self.tr(" points"))
        self.start_btn = QPushButton(self.tr("Start scan"))
        self.pause_btn = QPushButton(self.tr("Pause"))
        self.resume_btn = QPushButton(self.tr("Resume"))
        self.abort_btn = QPushButton(self.tr("Abort"))
        grid.addWidget(self.points, 0, 0)
        grid.addWidget(self.start_btn, 0, 1)
        grid.addWidget(self.pause_btn, 1, 0)
        grid.addWidget(self.resume_btn, 1, 1)
        grid.addWidget(self.abort_btn, 2, 0, 1, 2)
        lay.addLayout(grid)
        self.progress = ProgressBar()
        self.time_left = QLabel("")
        self.message = QLabel("")
        self.message.setWordWrap(True)
        lay.addWidget(self.progress)
        lay.addWidget(self.time_left)
        lay.addWidget(self.message)
        lay.addStretch(1)
        self.take_btn.clicked.connect(self.take_requested)
        self.next_btn.clicked.connect(self.next_requested)
        self.start_btn.clicked.connect(lambda: self.start_requested.emit(self.points.value()))
        self.pause_btn.clicked.connect(self.pause_requested)
        self.resume_btn.clicked.connect(self.resume_requested)
        self.abort_btn.clicked.connect(self.abort_requested)
        self.shortcuts = [QShortcut(QKeySequence(Qt.Key_F5), self, self.take_btn.click),
                          QShortcut(QKeySequence(Qt.Key_F6), self, self.next_btn.click)]
        for s in self.shortcuts:
            s.setContext(Qt.ApplicationShortcut)
        self.set_mode("idle")

    def describe(self, step, total: int) -> None:
        """Show ``step`` (a backend Step) in words."""
        from staralign.core.rotations import format_dms
        self.step_label.setText(self.tr("Step %1 of %2").replace("%1", str(step.index + 1))
                                .replace("%2", str(total)))
        if step.kind == "sighting":
            text = self.tr("Mutual sighting: point theodolite %1 at the telescope of %2 and "
                           "read both circles.")
            text = text.replace("%1", step.device).replace("%2", step.target)
            target = self.tr("theodolite %1").replace("%1", step.target)
            face = "-"
        elif step.kind == "autocollimation":
            text = self.tr("Autocollimation: with theodolite %1, bring the reflected reticle "
                           "of face %2 of %3 onto the crosshair and read both circles.")
            text = text.replace("%1", step.device).replace("%2", step.face).replace(
                "%3", step.frame)
            target = f"{step.frame} {step.face}"
            face = step.face
        else:
            text = self.tr("Scan point %1: turn the projection theodolite %2 to the node "
                           "(%3, %4) deg of the cross; read its circles and the star tracker.")
            text = (text.replace("%1", str(step.point + 1)).replace("%2", step.device)
                    .replace("%3", f"{step.node[0]:+.0f}").replace("%4", f"{step.node[1]:+.0f}"))
            target = self.tr("star tracker %1, node (%2, %3)").replace("%1", step.target) \
                .replace("%2", format_dms(step.node[0], 0, True)) \
                .replace("%3", format_dms(step.node[1], 0, True))
            face = "-"
        self.instruction.setText(text)
        self.target.setText(target)
        self.face_circle.setText(f"{face} / {step.circle}")
        self.repeats.setText(str(step.repeats))

    def finished_text(self, text: str) -> None:
        self.step_label.setText("")
        self.instruction.setText(text)
        self.target.setText("-")
        self.face_circle.setText("-")
        self.repeats.setText("-")

    def set_progress(self, done: int, total: int, seconds_left: float | None) -> None:
        if self.progress.maximum() != max(total, 1):
            self.progress.setMaximum(max(total, 1))
        if self.progress.value() != done:
            self.progress.setValue(done)
        if seconds_left is None:
            self.time_left.setText(self.tr("%1 of %2 points done").replace("%1", str(done))
                                   .replace("%2", str(total)))
        else:
            self.time_left.setText(self.tr("%1 of %2 points done, about %3 s left")
                                   .replace("%1", str(done)).replace("%2", str(total))
                                   .replace("%3", f"{seconds_left:.0f}"))

    def set_mode(self, mode: str) -> None:
        """loading | idle | running | paused | fault | stepping | taking | review | done

        ``fault``: paused by a device fault; only Resume (which reconnects the failed device)
        and Abort make sense, so "Take reading" is off until the scan runs again."""
        self.mode = mode
        self.start_btn.setEnabled(mode in ("idle", "done"))
        self.points.setEnabled(mode in ("idle", "done"))
        self.pause_btn.setEnabled(mode == "running")
        self.resume_btn.setEnabled(mode in ("paused", "fault"))
        self.abort_btn.setEnabled(mode in ("running", "paused", "fault", "stepping", "taking",
                                           "review"))
        self.take_btn.setEnabled(mode in ("idle", "stepping", "paused"))
        self.next_btn.setEnabled(mode == "review")


class LogPanel(QPlainTextEdit):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.setReadOnly(True)
        self.setMaximumBlockCount(5000)

    def log(self, text: str, level: str = "info") -> None:
        stamp = time.strftime("%H:%M:%S")
        prefix = {"warning": "WARNING ", "error": "ERROR "}.get(level, "")
        self.appendPlainText(f"{stamp}  {prefix}{text}")


class SessionPanel(QWidget):
    def __init__(self, parent=None):
        super().__init__(parent)
        self.form = QFormLayout(self)
        self.fields: dict[str, QLabel] = {}
        for key, label in (("store", self.tr("Store")), ("session", self.tr("Session")),
                           ("operation", self.tr("Operation")), ("status", self.tr("Status")),
                           ("observations", self.tr("Observations")),
                           ("started", self.tr("Started")), ("wiring", self.tr("Engine"))):
            lab = QLabel("-")
            lab.setWordWrap(True)
            lab.setTextInteractionFlags(Qt.TextSelectableByMouse)
            self.fields[key] = lab
            self.form.addRow(label + ":", lab)

    def set(self, **kw) -> None:
        for k, v in kw.items():
            self.fields[k].setText(str(v))

    def get(self, key: str) -> str:
        return self.fields[key].text()
