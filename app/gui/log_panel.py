"""The log panel: light (PySide6 only), so the main window has it before its first paint."""
from __future__ import annotations

import time

from PySide6.QtCore import QCoreApplication
from PySide6.QtWidgets import QPlainTextEdit


class LogPanel(QPlainTextEdit):
    """The log, in the order things happened: a line :meth:`defer`-red (a stored step, logged
    in batches by the refresh timer so that a fast scan does not redraw the log per step) is
    written before any later line, whichever way that one comes (:meth:`log` writes what is
    deferred first), with the time it happened."""

    def __init__(self, parent=None):
        super().__init__(parent)
        self.setReadOnly(True)
        self.setMaximumBlockCount(5000)
        self._deferred: list[str] = []

    @staticmethod
    def _line(text: str, level: str) -> str:
        stamp = time.strftime("%H:%M:%S")
        prefix = {"warning": QCoreApplication.translate("LogPanel", "WARNING "),
                  "error": QCoreApplication.translate("LogPanel", "ERROR ")}.get(level, "")
        from .i18n import ui_text  # its catalogue loads after the first paint
        text = ui_text(text)
        return f"{stamp}  {prefix}{text}"

    def defer(self, text: str, level: str = "info") -> None:
        """Queue a line (stamped now) for the next :meth:`flush` or :meth:`log`."""
        self._deferred.append(self._line(text, level))

    def flush(self) -> None:
        """Write the deferred lines, in one block."""
        if self._deferred:
            lines, self._deferred = self._deferred, []
            self.appendPlainText("\n".join(lines))

    def log(self, text: str, level: str = "info") -> None:
        self.flush()
        self.appendPlainText(self._line(text, level))
