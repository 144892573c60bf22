"""``manual-theodolite``: readings typed by the operator, validated, delivered through a queue.

Feeders (the GUI, the CLI prompt, a test) call :meth:`ManualTheodolite.submit` with the text
the operator typed; it is parsed with :func:`staralign.core.rotations.parse_dms`, checked, and
queued. :meth:`ManualTheodolite.read_angles` returns the next queued reading, or, when a prompt
callback is attached and the queue is empty, asks for one, or waits for the GUI up to the
command's timeout. Feeding and reading may happen in different threads.
"""
from __future__ import annotations

import math
import queue
import time
from collections.abc import Callable

from staralign.core.devices import (
    DeviceError,
    DeviceTimeout,
    GetIdentity,
    Identity,
    ReadAngles,
    TheodoliteReading,
    Transport,
)
from staralign.core.readings import ManualEntryError, parse_reading


class ManualTheodolite:
    device_type = "theodolite"

    def __init__(self, port: str | None = None, timeout_s: float = 300.0,
                 instrument: str = "manual", serial: str = "", compensator: str = "unknown",
                 *, transport: Transport | None = None):
        self.timeout_s = timeout_s
        self._identity = Identity("manual entry", instrument, serial)
        self._compensator = {"on": True, "off": False}.get(compensator)
        self._queue: queue.Queue[TheodoliteReading] = queue.Queue()
        self._prompt: Callable[[str], str] | None = None
        self._on_error: Callable[[str], None] | None = None

    # ---- lifecycle (nothing to open)
    def connect(self, timeout: float | None = None) -> None:
        return None

    def close(self) -> None:
        return None

    def identity(self, cmd: GetIdentity | None = None) -> Identity:
        return self._identity

    # ---- feeding
    def submit(self, hz_text: str, v_text: str, circle: str | None = None) -> TheodoliteReading:
        """Validate and queue one typed reading; raises :class:`ManualEntryError`."""
        hz, v, face = parse_reading(hz_text, v_text, circle)
        r = TheodoliteReading(math.radians(hz), math.radians(v), face,  # type: ignore[arg-type]
                              compensator_on=self._compensator, timestamp=time.time(),
                              source="manual-theodolite")
        self._queue.put(r)
        return r

    def attach_prompt(self, prompt: Callable[[str], str],
                      on_error: Callable[[str], None] | None = None) -> None:
        """Ask for readings with ``prompt(question) -> answer`` when the queue is empty
        (the CLI passes ``input``); invalid answers are reported to ``on_error`` and asked
        again. ``EOFError`` from the prompt ends the read with a :class:`DeviceError`."""
        self._prompt, self._on_error = prompt, on_error

    def pending(self) -> int:
        return self._queue.qsize()

    # ---- reading
    def read_angles(self, cmd: ReadAngles | None = None) -> TheodoliteReading:
        timeout = self.timeout_s if cmd is None else cmd.timeout_s
        try:
            return self._queue.get_nowait()
        except queue.Empty:
            pass
        if self._prompt is not None:
            return self._ask()
        try:
            return self._queue.get(timeout=timeout)
        except queue.Empty:
            raise DeviceTimeout(f"no reading entered within {timeout:g} s") from None

    def _ask(self) -> TheodoliteReading:
        assert self._prompt is not None
        for _ in range(10):
            try:
                hz = self._prompt("Hz (e.g. 123°45'06.7\"): ")
                v = self._prompt("V zenith angle (e.g. 89 59 58.0): ")
                c = self._prompt("circle I/II [Enter: from V]: ")
            except EOFError:
                raise DeviceError("input ended before a reading was entered") from None
            try:
                self.submit(hz, v, c or None)
                return self._queue.get_nowait()
            except ManualEntryError as exc:
                if self._on_error:
                    self._on_error(str(exc))
        raise DeviceError("ten invalid entries in a row; giving up")
