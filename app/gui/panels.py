"""Operator panels: devices, the operation wizard with the scan controls and the operator's
prompt, session info with resume, and the stand chooser shown when no stand is known (the log
is :mod:`.log_panel`)."""
from __future__ import annotations

from PySide6.QtCore import Qt, Signal
from PySide6.QtGui import QKeySequence, QPainter, QShortcut
from PySide6.QtWidgets import (
    QAbstractItemView,
    QComboBox,
    QFormLayout,
    QGridLayout,
    QGroupBox,
    QHBoxLayout,
    QHeaderView,
    QLabel,
    QPushButton,
    QSpinBox,
    QStyle,
    QStyleOptionProgressBar,
    QTableWidget,
    QTableWidgetItem,
    QVBoxLayout,
    QWidget,
)
from staralign.core import defaults
from staralign.core.scanplan import SCAN_POINTS

from .i18n import description, ui_text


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


#: columns of the devices table
COL_ID, COL_STATE, COL_WARNING, COL_IDENTITY, COL_PLUGIN, COL_READING = range(6)
#: starting width (px) of the columns holding long texts (full text in the tooltips)
LONG_COLUMN_PX = 170


class DevicesPanel(QWidget):
    """One row per device of the stand profile: its plugin, state, identity, last reading,
    warning (a failure's traceback in the tooltip); connect/disconnect; fault injection (the
    virtual stand only)."""

    connect_requested = Signal(str, bool)       # device id, connect?
    fault_requested = Signal(str)

    def __init__(self, devices=(), parent=None):
        super().__init__(parent)
        self.ids: list[str] = []
        lay = QVBoxLayout(self)
        lay.setContentsMargins(2, 2, 2, 2)
        self.table = QTableWidget(0, 6)
        heads = {COL_ID: self.tr("device"), COL_STATE: self.tr("state"),
                 COL_WARNING: self.tr("warning"), COL_IDENTITY: self.tr("identity"),
                 COL_PLUGIN: self.tr("plugin"), COL_READING: self.tr("last reading")}
        self.table.setHorizontalHeaderLabels([heads[c] for c in range(6)])
        self.table.verticalHeader().setVisible(False)
        self.table.setEditTriggers(QAbstractItemView.NoEditTriggers)
        self.table.setSelectionBehavior(QAbstractItemView.SelectRows)
        hh = self.table.horizontalHeader()
        hh.setSectionResizeMode(QHeaderView.Interactive)
        for c in (COL_ID, COL_STATE):
            hh.setSectionResizeMode(c, QHeaderView.ResizeToContents)
        for c in (COL_WARNING, COL_IDENTITY, COL_PLUGIN):
            hh.resizeSection(c, LONG_COLUMN_PX)
        # the stretched last column keeps this width when there is no room to stretch into:
        # its header whole (the Russian "last reading" was cut at Qt's default 100 px)
        hh.resizeSection(COL_READING, hh.sectionSizeHint(COL_READING))
        hh.setStretchLastSection(True)
        self.table.setTextElideMode(Qt.ElideRight)
        lay.addWidget(self.table)
        row = QHBoxLayout()
        self.connect_all = QPushButton(self.tr("Connect all"))
        self.connect_btn = QPushButton(self.tr("Connect"))
        self.disconnect_btn = QPushButton(self.tr("Disconnect"))
        for b in (self.connect_all, self.connect_btn, self.disconnect_btn):
            row.addWidget(b)
        lay.addLayout(row)
        self.connect_all.clicked.connect(
            lambda: [self.connect_requested.emit(i, True) for i in self.ids])
        self.connect_btn.clicked.connect(lambda: self._selected(True))
        self.disconnect_btn.clicked.connect(lambda: self._selected(False))
        self.faults_enabled = False
        self.set_devices(devices)

    def set_fault_injection(self, on: bool) -> None:
        """Fault injection is not an operator action: it lives in the main window's
        Simulation menu (the virtual stand only); this only records whether it exists."""
        self.faults_enabled = bool(on)

    def set_devices(self, devices) -> None:
        """Fill the table (``backend.DeviceInfo`` list)."""
        devices = list(devices)
        self.ids = [d.id for d in devices]
        self._shown: dict[str, tuple[str, str]] = {}
        self.table.setRowCount(len(devices))
        for r, d in enumerate(devices):
            it = QTableWidgetItem(d.id + (f" ({ui_text(d.role)})" if d.role else ""))
            it.setToolTip(ui_text(d.display))
            self.table.setItem(r, COL_ID, it)
            for c in range(1, 6):
                self.table.setItem(r, c, QTableWidgetItem(""))
            plugin = self.table.item(r, COL_PLUGIN)
            plugin.setText(ui_text(d.plugin_name or d.plugin))
            plugin.setToolTip(ui_text(d.display))
            self.table.item(r, COL_STATE).setToolTip(ui_text(d.display))
            self.set_state(d.id, d.connected)
            if d.warning:
                self.set_warning(d.id, d.warning)
        for b in (self.connect_all, self.connect_btn, self.disconnect_btn):
            b.setEnabled(bool(devices))

    def _sel_id(self) -> str | None:
        rows = self.table.selectionModel().selectedRows()
        return self.ids[rows[0].row()] if rows else None

    def _selected(self, on: bool) -> None:
        i = self._sel_id()
        if i:
            self.connect_requested.emit(i, on)

    def selected_id(self) -> str | None:
        """The device selected in the table (``None``: none)."""
        return self._sel_id()

    def set_state(self, dev_id: str, connected: bool, text: str | None = None) -> None:
        r = self.ids.index(dev_id)
        it = self.table.item(r, COL_STATE)
        it.setText(text or (self.tr("connected") if connected else self.tr("disconnected")))
        it.setForeground(Qt.darkGreen if connected else Qt.darkRed)

    def show_state(self, dev_id: str, state: str, warning: str = "", details: str = "") -> None:
        """``state`` from ``Backend.device_state``: connected | disconnected | fault;
        ``details`` (a plugin's traceback) goes to the warning's tooltip. Only touches the
        table when something changed."""
        key = (state, warning, details)
        if getattr(self, "_shown", {}).get(dev_id) == key or dev_id not in self.ids:
            return
        self._shown[dev_id] = key
        text = {"connected": self.tr("connected"), "disconnected": self.tr("disconnected"),
                "fault": self.tr("FAULT (not responding)"),
                "connecting": self.tr("connecting..."),
                "disconnecting": self.tr("disconnecting...")}.get(state, state)
        self.set_state(dev_id, state == "connected", text)
        if state == "fault":
            self.table.item(self.ids.index(dev_id), COL_STATE).setForeground(Qt.red)
        self.set_warning(dev_id, warning, details)

    def set_reading(self, dev_id: str, text: str) -> None:
        if dev_id in self.ids:
            self.table.item(self.ids.index(dev_id), COL_READING).setText(text)

    def set_identity(self, dev_id: str, text: str) -> None:
        text = ui_text(text)
        if dev_id in self.ids:
            it = self.table.item(self.ids.index(dev_id), COL_IDENTITY)
            if it.text() != text:
                it.setText(text)
                it.setToolTip(text)

    def set_warning(self, dev_id: str, text: str, details: str = "") -> None:
        """The warning's first line in the cell, all of it (a traceback) in the tooltip."""
        it = self.table.item(self.ids.index(dev_id), COL_WARNING)
        text = ui_text(text)
        it.setText(text.splitlines()[0] if text else "")
        it.setToolTip(details or text)
        it.setForeground(Qt.red)

    def state_text(self, dev_id: str) -> str:
        return self.table.item(self.ids.index(dev_id), COL_STATE).text()

    def warning_text(self, dev_id: str) -> str:
        return self.table.item(self.ids.index(dev_id), COL_WARNING).text()

    def warning_details(self, dev_id: str) -> str:
        return self.table.item(self.ids.index(dev_id), COL_WARNING).toolTip()

    def identity_text(self, dev_id: str) -> str:
        return self.table.item(self.ids.index(dev_id), COL_IDENTITY).text()

    def plugin_text(self, dev_id: str) -> str:
        return self.table.item(self.ids.index(dev_id), COL_PLUGIN).text()


class WizardPanel(QGroupBox):
    """The current instruction in words, its target, face, circle, repeats; take/next keys;
    and the scan controls (start, pause, resume, abort) with progress and time left."""

    take_requested = Signal()
    next_requested = Signal()
    start_requested = Signal(int)     # number of scan points
    pause_requested = Signal()
    resume_requested = Signal()
    abort_requested = Signal()
    operation_chosen = Signal(str)    # registry id of the operation the next session runs

    def __init__(self, parent=None):
        super().__init__(parent)
        lay = QVBoxLayout(self)
        # the operation's name on a word-wrapped line of its own: a group box's title never
        # wraps, and a long one held the panel wider than its column at 1366x768
        self.heading = QLabel("")
        self.heading.setWordWrap(True)
        f = self.heading.font()
        f.setBold(True)
        self.heading.setFont(f)
        lay.addWidget(self.heading)
        self.setTitle(self.tr("Stage I, operation 2a: M[cube <- internal]"))
        pick = QHBoxLayout()
        pick.addWidget(QLabel(self.tr("Operation:")))
        self.operation = QComboBox()
        self.operation.setSizeAdjustPolicy(QComboBox.AdjustToMinimumContentsLengthWithIcon)
        self.operation.setMinimumContentsLength(20)
        self.operation.setToolTip(self.tr("The operation the next session runs (every "
                                          "operation plugin of the registry)"))
        pick.addWidget(self.operation, 1)
        lay.addLayout(pick)
        self.op_note = QLabel("")
        self.op_note.setWordWrap(True)
        lay.addWidget(self.op_note)
        from .sequence import CombinePanel
        self.combine = CombinePanel()      # an operation that takes no readings
        self.combine.hide()
        lay.addWidget(self.combine)
        self.scan_part = QWidget()         # the steps of an operation that takes readings
        outer, lay = lay, QVBoxLayout(self.scan_part)
        lay.setContentsMargins(0, 0, 0, 0)
        outer.addWidget(self.scan_part)
        self._ops: dict[str, object] = {}
        self.operation.currentIndexChanged.connect(self._op_changed)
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
        self.device = QLabel("-")
        self.setting = QLabel("-")
        self.live = QLabel("-")
        f2 = self.setting.font()
        f2.setBold(True)
        self.setting.setFont(f2)
        for lab in (self.target, self.face_circle, self.repeats, self.step_label, self.device,
                    self.setting, self.live):
            lab.setWordWrap(True)      # a long target must not widen the panel mid-scan
        form.addRow(self.tr("Device:"), self.device)
        form.addRow(self.tr("Point at:"), self.target)
        form.addRow(self.tr("Face / circle:"), self.face_circle)
        form.addRow(self.tr("Repeats:"), self.repeats)
        form.addRow(self.tr("Set (DMS):"), self.setting)
        form.addRow(self.tr("Live reading:"), self.live)
        lay.addWidget(self.step_label)
        lay.addWidget(self.instruction)
        lay.addLayout(form)
        self.prompt = PromptPanel()
        lay.addWidget(self.prompt)
        manual = QHBoxLayout()
        self.take_btn = QPushButton(self.tr("Take reading (F5)"))
        self.next_btn = QPushButton(self.tr("Next (F6)"))
        manual.addWidget(self.take_btn)
        manual.addWidget(self.next_btn)
        lay.addLayout(manual)
        grid = QGridLayout()
        self.points = QSpinBox()
        self.points.setRange(SCAN_POINTS[0], SCAN_POINTS[-1])
        self.points.setValue(defaults.SCAN_POINTS)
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
        outer.addWidget(self.message)
        outer.addStretch(1)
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

    def setTitle(self, text: str) -> None:  # noqa: N802 (Qt naming)
        """The operation's name, in :attr:`heading` (see ``__init__``)."""
        self.heading.setText(text)

    def title(self) -> str:
        return self.heading.text()

    def set_operations(self, ops, current: str) -> None:
        """The picker's entries (``backend.OperationInfo``): a failed plugin is listed
        disabled with its traceback in the tooltip; one that takes no readings says that it
        combines stored sessions."""
        from PySide6.QtGui import QStandardItemModel
        self._ops = {o.id: o for o in ops}
        self.operation.blockSignals(True)
        self.operation.clear()
        model = self.operation.model()
        for i, o in enumerate(ops):
            text = f"{ui_text(o.display_name)} [{o.id}]"
            if o.failed:
                text += self.tr(" (failed)")
            elif not o.takes_readings:
                text += self.tr(" (combines stored sessions)")
            self.operation.addItem(text, o.id)
            tip = description(o.id, o.description)
            if o.failed:
                tip = ui_text(o.failed) + ("\n\n" + o.traceback if o.traceback else "")
            self.operation.setItemData(i, tip, Qt.ToolTipRole)
            if o.failed and isinstance(model, QStandardItemModel):
                model.item(i).setEnabled(False)
        k = self.operation.findData(current)
        self.operation.setCurrentIndex(max(k, 0))
        self.operation.blockSignals(False)
        self._op_changed()

    def operation_id(self) -> str | None:
        return self.operation.currentData()

    def _op_changed(self, *_):
        op = self._ops.get(self.operation_id())
        if op is None:
            return
        self.setTitle(ui_text(op.display_name))
        combines = not op.takes_readings and not op.failed
        if op.takes_readings:
            self.op_note.setText("")
        else:
            self.op_note.setText(self.tr("%1 takes no readings: it combines stored sessions "
                                         "of this stand. Check them below and press Combine.")
                                 .replace("%1", op.id))
        self.combine.setVisible(combines)
        self.scan_part.setVisible(not combines)
        self.set_mode(self.mode if hasattr(self, "mode") else "idle")
        self.operation_chosen.emit(op.id)

    def set_live(self, text: str) -> None:
        if self.live.text() != text:
            self.live.setText(text)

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
            text = self.tr("Scan %1: turn the projection theodolite %2 to the setting "
                           "below; read its circles and the star tracker.")
            text = (text.replace("%1", step.node_label or f"node {step.point + 1}")
                    .replace("%2", step.device))
            target = self.tr("star tracker %1, field of view (%2, %3)").replace(
                "%1", step.target).replace("%2", format_dms(step.node[0], 2, True)) \
                .replace("%3", format_dms(step.node[1], 2, True))
            face = "-"
        self.instruction.setText(text)
        self.target.setText(target)
        self.device.setText(step.device)
        self.face_circle.setText(f"{face} / {step.circle}")
        self.repeats.setText(str(step.repeats))
        self.setting.setText(setting_text(step.setting, step.tolerance_deg, step.circle))

    def finished_text(self, text: str) -> None:
        self.step_label.setText("")
        self.instruction.setText(text)
        self.target.setText("-")
        self.face_circle.setText("-")
        self.repeats.setText("-")
        self.setting.setText("-")
        self.live.setText("-")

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
        op = self._ops.get(self.operation_id())
        reads = op is None or (op.takes_readings and not op.failed)
        self.start_btn.setEnabled(mode in ("idle", "done") and reads)
        self.points.setEnabled(mode in ("idle", "done"))
        self.operation.setEnabled(mode in ("idle", "done"))
        self.pause_btn.setEnabled(mode == "running")
        self.resume_btn.setEnabled(mode in ("paused", "fault"))
        self.abort_btn.setEnabled(mode in ("running", "paused", "fault", "stepping", "taking",
                                           "review"))
        self.take_btn.setEnabled(mode in ("idle", "stepping", "paused") and reads)
        self.next_btn.setEnabled(mode == "review")


def setting_text(setting, tolerance_deg, circle: str = "I") -> str:
    """``Hz 123°45'06.7"  V 90°00'00.0" ± 0°00'36.0" (circle I)`` of a step's setting, or
    ``-`` when the step has none."""
    from PySide6.QtCore import QCoreApplication
    from staralign.core.rotations import format_dms
    if setting is None:
        return "-"
    text = f"Hz {format_dms(setting[0], 1)}  V {format_dms(setting[1], 1)}"
    if tolerance_deg is not None:
        text += f"  \u00b1 {format_dms(tolerance_deg, 1)}"
    return text + QCoreApplication.translate("WizardPanel", " (circle %1)").replace("%1", circle)


class SessionPanel(QWidget):
    """The session in the store, and the stand's sessions that can be resumed."""

    resume_requested = Signal(int)     # stored session id
    refresh_requested = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.form = QFormLayout(self)
        self.fields: dict[str, QLabel] = {}
        for key, label in (("stand", self.tr("Stand")), ("store", self.tr("Store")),
                           ("session", self.tr("Session")),
                           ("operation", self.tr("Operation")), ("status", self.tr("Status")),
                           ("observations", self.tr("Observations")),
                           ("started", self.tr("Started"))):
            lab = QLabel("-")
            lab.setWordWrap(True)
            lab.setTextInteractionFlags(Qt.TextSelectableByMouse)
            self.fields[key] = lab
            self.form.addRow(label + ":", lab)
        row = QHBoxLayout()
        self.resumable = QComboBox()
        self.resumable.setSizeAdjustPolicy(QComboBox.AdjustToMinimumContentsLengthWithIcon)
        self.resumable.setMinimumContentsLength(12)
        self.resume_btn = QPushButton(self.tr("Resume session"))
        self.refresh_btn = QPushButton(self.tr("Refresh"))
        row.addWidget(self.resumable, 1)
        row.addWidget(self.resume_btn)
        row.addWidget(self.refresh_btn)
        self.form.addRow(self.tr("Interrupted:"), row)
        self.resume_btn.clicked.connect(self._resume)
        self.refresh_btn.clicked.connect(self.refresh_requested)
        self.set_resumable([])

    def set(self, **kw) -> None:
        for k, v in kw.items():
            self.fields[k].setText(ui_text(str(v)))

    def get(self, key: str) -> str:
        return self.fields[key].text()

    def set_resumable(self, sessions) -> None:
        """``(id, description)`` of the stored sessions that can be resumed."""
        self.resumable.clear()
        for sid, text in sessions:
            self.resumable.addItem(ui_text(text), int(sid))
        if not sessions:
            self.resumable.addItem(self.tr("none"), None)
        self.resume_btn.setEnabled(bool(sessions))

    def _resume(self) -> None:
        sid = self.resumable.currentData()
        if sid is not None:
            self.resume_requested.emit(int(sid))


class PromptPanel(QGroupBox):
    """What the operator must do now for a step the stand cannot do alone (a
    ``core.session.Prompt``): point (Confirm / Retake / Abort), or read the circles and type
    the reading in the hand-read reading form (:class:`~staralign.app.gui.reading_form.
    ReadingForm`: Hz, V in DMS or decimal degrees on either face, the repeat statistics,
    Accept / Retake / Reject with a reason / Abort)."""

    answered = Signal(str, object)      # "ok" | "retake" | "reject" | "abort", value or None

    def __init__(self, parent=None):
        super().__init__(self.tr("Operator action"), parent)
        self.setObjectName("prompt")
        self.setStyleSheet("QGroupBox#prompt { border: 2px solid #e69500; border-radius: 4px;"
                           " margin-top: 1.2em; padding: 4px; }"
                           " QGroupBox#prompt::title { subcontrol-origin: margin; left: 6px; }")
        self.prompt = None
        lay = QVBoxLayout(self)
        self.text = QLabel("")
        self.text.setWordWrap(True)
        f = self.text.font()
        f.setBold(True)
        self.text.setFont(f)
        self.setting = QLabel("")
        self.setting.setWordWrap(True)
        lay.addWidget(self.text)
        lay.addWidget(self.setting)
        from .reading_form import ReadingForm
        self.form_box = ReadingForm()
        self.hz, self.v, self.circle = self.form_box.hz, self.form_box.v, self.form_box.circle
        self.error = self.form_box.error
        lay.addWidget(self.form_box)
        self.form_box.answered.connect(self._form_answer)
        self.buttons = QWidget()
        row = QHBoxLayout(self.buttons)
        row.setContentsMargins(0, 0, 0, 0)
        self.confirm_btn = QPushButton(self.tr("Confirm"))
        self.retake_btn = QPushButton(self.tr("Retake"))
        self.abort_btn = QPushButton(self.tr("Abort"))
        for b in (self.confirm_btn, self.retake_btn, self.abort_btn):
            row.addWidget(b)
        lay.addWidget(self.buttons)
        self.confirm_btn.clicked.connect(self._confirm)
        self.retake_btn.clicked.connect(lambda: self._answer("retake", None))
        self.abort_btn.clicked.connect(lambda: self._answer("abort", None))
        self.hide()

    def ask(self, prompt) -> None:
        """Show ``prompt`` (a ``core.session.Prompt``) and wait for the operator's answer."""
        from staralign.core.rotations import format_dms
        self.prompt = prompt
        what = (self.tr("Point %1 and read it: type the reading.") if prompt.action == "read"
                else self.tr("Point %1, then press Confirm."))
        self.text.setText(what.replace("%1", prompt.device) + "\n" + ui_text(prompt.instruction))
        lines = [self.tr("step %1, circle %2, reading %3 of %4")
                 .replace("%1", str(prompt.step + 1)).replace("%2", prompt.circle)
                 .replace("%3", str(prompt.repeat + 1)).replace("%4", str(prompt.repeats))]
        if prompt.setting is not None:
            hz, v = prompt.setting
            text = self.tr("Set Hz %1, V %2 on circle %3").replace("%1", format_dms(hz, 1)) \
                .replace("%2", format_dms(v, 1)).replace("%3", prompt.circle)
            if prompt.tolerance_deg is not None:
                text += self.tr(", within %1").replace(
                    "%1", format_dms(prompt.tolerance_deg, 1))
            lines.append(text)
        self.setting.setText("\n".join(lines))
        reads = prompt.action == "read"
        self.form_box.setVisible(reads)
        self.buttons.setVisible(not reads)
        if reads:
            self.form_box.set_prompt(prompt)
        else:
            self.form_box.clear()
        self.show()
        (self.hz if reads else self.confirm_btn).setFocus()

    def reading(self) -> dict:
        """The typed reading on the chosen face, checked as the CLI checks it
        (``core.readings.parse_reading``; ``ValueError`` naming the field)."""
        return self.form_box.reading()

    def _confirm(self) -> None:
        if self.prompt is None:
            return
        if self.prompt.action == "read":
            self.form_box.accept()
        else:
            self._answer("ok", None)

    def _form_answer(self, kind: str, value) -> None:
        if kind == "reject":            # the same prompt comes again once it is done
            if self.prompt is not None:
                self.answered.emit(kind, value)
            return
        self._answer(kind, value)

    def _answer(self, kind: str, value) -> None:
        if self.prompt is None:
            return
        self.prompt = None
        self.hide()
        self.answered.emit(kind, value)


class StandChooser(QWidget):
    """First run (no stand profile remembered): open a profile, write one from the
    template, or use the virtual stand."""

    open_requested = Signal()
    template_requested = Signal()
    demo_requested = Signal()

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setWindowTitle(self.tr("StarAlign - choose a stand"))
        lay = QVBoxLayout(self)
        lay.setContentsMargins(30, 24, 30, 24)
        title = QLabel(self.tr("Which stand?"))
        f = title.font()
        f.setPointSize(f.pointSize() + 6)
        f.setBold(True)
        title.setFont(f)
        lay.addWidget(title)
        intro = QLabel(self.tr("StarAlign works on the stand described by a stand profile "
                               "(its theodolites, instruments, cubes and the plugins that "
                               "drive them). Open yours, start one from the template, or try "
                               "the virtual stand."))
        intro.setWordWrap(True)
        lay.addWidget(intro)
        self.open_btn = QPushButton(self.tr("Open stand profile..."))
        self.template_btn = QPushButton(self.tr("New from template..."))
        self.demo_btn = QPushButton(self.tr("Virtual stand (demo)"))
        for b, sig in ((self.open_btn, self.open_requested),
                       (self.template_btn, self.template_requested),
                       (self.demo_btn, self.demo_requested)):
            b.setMinimumHeight(40)
            b.clicked.connect(sig)
            lay.addWidget(b)
        self.message = QLabel("")
        self.message.setWordWrap(True)
        self.message.setTextInteractionFlags(Qt.TextSelectableByMouse)
        self.message.setStyleSheet("color: #b00;")
        lay.addWidget(self.message)
        lay.addStretch(1)
        self.resize(520, 360)
