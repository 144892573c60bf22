"""Example theodolite driver: :class:`staralign.core.devices.Theodolite` over a serial line.

The instrument protocol here (call it EXA/1) is a stand-in: replace it by your instrument's.
ASCII lines ending in CR LF, one reply per request:

====================  ======================================================================
host sends            instrument answers
====================  ======================================================================
``ID?``               ``ID,<vendor>,<model>,<serial>,<firmware>``
``ANG?``              ``ANG,<hz_deg>,<v_deg>,<face 1|2>,<compensator 0|1>``
any                   ``ERR,<code>,<text>`` on failure
====================  ======================================================================

What the host expects of every driver (``docs/plugins.md``, "Threading rules"):

* every call that talks to the instrument takes a timeout and never blocks longer;
* failures are the typed errors of :mod:`staralign.core.devices` (``DeviceTimeout``,
  ``DeviceProtocolError``, ``DeviceDisconnected``, ``InstrumentError``); anything else is
  recorded as a bug in the plugin;
* one request/reply exchange at a time (a lock), and after a timeout or garbage the input is
  flushed before the next request so a late reply is never taken for the next one;
* no Qt, no GUI: the host calls the driver from a worker thread;
* the factory accepts ``transport=`` so tests can inject a scripted transport.
"""
from __future__ import annotations

import math
import threading
import time

from staralign.core.devices import (
    DeviceDisconnected,
    DeviceProtocolError,
    DeviceTimeout,
    GetIdentity,
    Identity,
    InstrumentError,
    ReadAngles,
    TheodoliteReading,
    Transport,
    TransportSettings,
)

PLUGIN_ID = "example-theodolite"


class ExampleTheodolite:
    device_type = "theodolite"

    def __init__(self, port: str = "", baud: int = 9600, timeout_s: float = 2.0, *,
                 transport: Transport | None = None):
        self.settings = TransportSettings(port=port or "<injected>", baud=baud,
                                          timeout_s=timeout_s)
        self._transport = transport
        self._owns_transport = transport is None
        self._lock = threading.Lock()
        self._dirty = False

    # ---- lifecycle
    def connect(self, timeout: float | None = None) -> None:
        """Open the port and check that the instrument answers."""
        if self._transport is None:
            from staralign.plugins.transport import SerialTransport

            self._transport = SerialTransport(self.settings).open()
        self.identity(GetIdentity(self._timeout(timeout)))

    def close(self) -> None:
        if self._owns_transport and self._transport is not None:
            self._transport.close()
            self._transport = None

    def _timeout(self, timeout: float | None) -> float:
        return self.settings.timeout_s if timeout is None else timeout

    # ---- one exchange
    def _exchange(self, request: str, reply_type: str, n_fields: int,
                  timeout: float) -> list[str]:
        if self._transport is None:
            raise DeviceDisconnected(f"{self.settings.port}: not connected")
        with self._lock:
            if self._dirty:  # a late reply may still come: drop what is buffered
                self._transport.reset_input()
                self._dirty = False
            self._transport.write(f"{request}\r\n".encode("ascii"), timeout)
            try:
                raw = self._transport.read_line(timeout, b"\n")
            except (DeviceTimeout, DeviceDisconnected):
                self._dirty = True
                raise
        text = raw.decode("ascii", errors="replace").strip()
        fields = text.split(",")
        if fields[0] == "ERR" and len(fields) >= 2 and fields[1].isdigit():
            raise InstrumentError(int(fields[1]), "EXA_ERROR", ",".join(fields[2:]), request)
        if fields[0] != reply_type or len(fields) != n_fields:
            self._dirty = True
            raise DeviceProtocolError(f"{PLUGIN_ID}: unexpected reply to {request}: {text!r}")
        return fields

    # ---- the Theodolite protocol
    def identity(self, cmd: GetIdentity | None = None) -> Identity:
        cmd = cmd or GetIdentity(self.settings.timeout_s)
        f = self._exchange("ID?", "ID", 5, cmd.timeout_s)
        return Identity(vendor=f[1], model=f[2], serial=f[3], firmware=f[4])

    def read_angles(self, cmd: ReadAngles | None = None) -> TheodoliteReading:
        cmd = cmd or ReadAngles(timeout_s=self.settings.timeout_s)
        f = self._exchange("ANG?", "ANG", 5, cmd.timeout_s)
        try:
            hz_deg, v_deg = float(f[1]), float(f[2])
        except ValueError:
            raise DeviceProtocolError(f"{PLUGIN_ID}: angles are not numbers: {f!r}") from None
        if f[3] not in ("1", "2") or f[4] not in ("0", "1"):
            raise DeviceProtocolError(f"{PLUGIN_ID}: bad face or compensator field: {f!r}")
        if not (0.0 <= hz_deg < 360.0 and 0.0 <= v_deg < 360.0):
            raise DeviceProtocolError(f"{PLUGIN_ID}: angle out of range: {f!r}")
        return TheodoliteReading(
            hz=math.radians(hz_deg), v=math.radians(v_deg), circle="I" if f[3] == "1" else "II",
            compensator_on=f[4] == "1", timestamp=time.time(), source=PLUGIN_ID)
