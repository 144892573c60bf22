"""``leica-geocom``: :class:`~staralign.core.devices.MotorisedTheodolite` over GeoCOM.

RPCs used: COM_NullProc (0) on connect, TMC_GetAngle1 (2003: Hz, V, angle accuracy, time, cross
and length inclination, inclination accuracy, time, face), TMC_GetInclineSwitch (2007),
TMC_GetFace (2026), CSV_GetInstrumentName (5004), CSV_GetInstrumentNo (5003), CSV_GetSWVersion
(5034), AUT_MakePositioning (9027), AUT_ChangeFace (9028), AUT_FineAdjust (9037: dSrchHz,
dSrchV, bDummy). Angles travel in radians; Hz increases clockwise, V is the zenith angle; face 0
is circle I.
"""
from __future__ import annotations

import math
import time

from staralign.core.devices import (
    ChangeFace,
    DeviceProtocolError,
    DeviceWarning,
    FineAdjust,
    GetIdentity,
    Identity,
    InstrumentError,
    PositionTo,
    ReadAngles,
    TheodoliteReading,
    Transport,
    TransportSettings,
)

from .geocom import ANGLE_WARNINGS, RPC_NAMES, GeoComClient, GeoComReply, code_message, code_name

INCLINATION = {"measure": 0, "auto": 1, "model": 2}
_TWO_PI = 2.0 * math.pi


def _check_rc(reply: GeoComReply, request: str, warn_ok: frozenset[int] = frozenset()
              ) -> tuple[DeviceWarning, ...]:
    if reply.rc == 0:
        return ()
    if reply.rc in warn_ok:
        return (DeviceWarning(reply.rc, code_name(reply.rc), code_message(reply.rc)),)
    raise InstrumentError(reply.rc, code_name(reply.rc), code_message(reply.rc), request)


class LeicaGeoCOMTheodolite:
    """A Leica instrument speaking GeoCOM (:class:`~staralign.core.devices.AutoPointingTheodolite`:
    motorised, with fine pointing). ``transport`` may be injected (tests, bridges)."""

    device_type = "theodolite"

    def __init__(self, port: str = "", baud: int = 19200, timeout_s: float = 3.0,
                 inclination: str = "auto", *, transport: Transport | None = None):
        if inclination not in INCLINATION:
            raise ValueError(f"inclination must be one of {list(INCLINATION)}")
        self.settings = TransportSettings(port=port or "<injected>", baud=baud,
                                          timeout_s=timeout_s)
        self.inclination = inclination
        self._transport = transport
        self._owns_transport = transport is None
        self._client: GeoComClient | None = (None if transport is None
                                             else self._new_client(transport))

    def _new_client(self, transport: Transport) -> GeoComClient:
        # garbage ends an exchange within the configured timeout, whatever the command's own
        return GeoComClient(transport, garbage_grace_s=self.settings.timeout_s)

    # ---- lifecycle
    def connect(self, timeout: float | None = None) -> None:
        t = self.settings.timeout_s if timeout is None else timeout
        if self._client is None:
            from staralign.plugins.transport import SerialTransport

            self._transport = SerialTransport(self.settings,
                                              line_gap_s=self.settings.timeout_s).open()
            self._client = self._new_client(self._transport)
        reply = self._client.request(0, (), t)  # COM_NullProc: is anybody there?
        _check_rc(reply, "COM_NullProc")

    def close(self) -> None:
        if self._owns_transport and self._transport is not None:
            self._transport.close()
            self._transport = None
            self._client = None

    def __enter__(self) -> LeicaGeoCOMTheodolite:
        self.connect()
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def client(self) -> GeoComClient:
        if self._client is None:
            raise RuntimeError("not connected: call connect() first")
        return self._client

    def _rpc(self, rpc: int, params=(), timeout: float | None = None) -> GeoComReply:
        return self.client.request(rpc, params,
                                   self.settings.timeout_s if timeout is None else timeout)

    # ---- theodolite protocol
    def identity(self, cmd: GetIdentity | None = None) -> Identity:
        cmd = cmd if cmd is not None else GetIdentity(self.settings.timeout_s)
        r = self._rpc(5004, (), cmd.timeout_s)
        _check_rc(r, "CSV_GetInstrumentName")
        name = r.string(0)
        r = self._rpc(5003, (), cmd.timeout_s)
        _check_rc(r, "CSV_GetInstrumentNo")
        serial = str(r.int(0))
        fw = ""
        r = self._rpc(5034, (), cmd.timeout_s)
        if r.rc == 0 and len(r.values) >= 3:
            fw = ".".join(v.strip() for v in r.values[:3])
        return Identity("Leica Geosystems", name, serial, fw)

    def compensator_on(self, timeout: float | None = None) -> bool:
        r = self._rpc(2007, (), timeout)
        _check_rc(r, "TMC_GetInclineSwitch")
        return r.int(0) == 1

    def read_angles(self, cmd: ReadAngles | None = None) -> TheodoliteReading:
        if cmd is None:
            cmd = ReadAngles(self.inclination, self.settings.timeout_s)  # type: ignore[arg-type]
        mode = INCLINATION[cmd.inclination]
        comp = self.compensator_on(cmd.timeout_s)
        r = self._rpc(2003, (mode,), cmd.timeout_s)
        warnings = _check_rc(r, f"{RPC_NAMES[2003]}({mode})", ANGLE_WARNINGS)
        hz, v = r.float(0), r.float(1)
        cross, length = r.float(4), r.float(5)
        face = r.int(8)
        if face not in (0, 1):
            raise DeviceProtocolError(f"TMC_GetAngle1: face {face} is neither 0 nor 1: {r.raw!r}")
        if not (-1e-9 <= hz <= _TWO_PI + 1e-9 and -1e-9 <= v <= _TWO_PI + 1e-9):
            raise DeviceProtocolError(f"TMC_GetAngle1: angle out of range: {r.raw!r}")
        return TheodoliteReading(
            hz=hz % _TWO_PI, v=v, circle="I" if face == 0 else "II", compensator_on=comp,
            cross_incline=cross if comp else None, length_incline=length if comp else None,
            warnings=warnings, timestamp=time.time(), source="leica-geocom")

    def face(self, timeout: float | None = None) -> str:
        r = self._rpc(2026, (), timeout)
        _check_rc(r, "TMC_GetFace")
        return "I" if r.int(0) == 0 else "II"

    # ---- motorised
    def position(self, cmd: PositionTo) -> None:
        posmode = 1 if cmd.precise else 0
        r = self._rpc(9027, (float(cmd.hz), float(cmd.v), posmode, 0, 0), cmd.timeout_s)
        _check_rc(r, "AUT_MakePositioning")

    def change_face(self, cmd: ChangeFace | None = None) -> None:
        cmd = cmd if cmd is not None else ChangeFace()
        r = self._rpc(9028, (0, 0, 0), cmd.timeout_s)
        _check_rc(r, "AUT_ChangeFace")

    def fine_adjust(self, cmd: FineAdjust | None = None) -> None:
        """Lock the telescope onto the target near its current pointing (AUT_FineAdjust).

        The search ranges ``cmd.search_hz`` / ``cmd.search_v`` (radians) are GeoCOM's
        ``dSrchHz`` / ``dSrchV``: the instrument searches at most that far from the current
        pointing on each axis. Nothing found: :class:`InstrumentError` 8710
        ``GRC_AUT_NO_TARGET`` (the instrument turns back to where it started).
        """
        cmd = cmd if cmd is not None else FineAdjust()
        r = self._rpc(9037, (float(cmd.search_hz), float(cmd.search_v), False), cmd.timeout_s)
        _check_rc(r, "AUT_FineAdjust")
