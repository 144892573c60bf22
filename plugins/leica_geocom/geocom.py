"""A thin GeoCOM ASCII RPC client over a :class:`staralign.core.devices.Transport`.

Request ``%R1Q,<rpc>,<tr>:<p1>,<p2>...\\r\\n``; reply ``%R1P,<com_rc>,<tr>:<rc>,<v1>,...\\r\\n``.
``tr`` is GeoCOM's transaction id (0..7FFF), echoed by the instrument. The client numbers every
request and **only accepts the reply carrying the same id**: a late reply to an earlier request
(one that timed out) is discarded, never taken as the answer to the current one; garbage lines
are skipped too. After a timeout or garbage the input buffer is flushed before the next request.

**Garbage is bounded by the link timeout.** Once a garbled line has arrived the instrument has
answered, if unreadably: the client then waits at most ``garbage_grace_s`` more (the driver
sets it to its configured ``timeout_s``) for a valid reply, not the rest of a long command
timeout (a motorised ``AUT_MakePositioning`` may be given 30 s), and raises
:class:`DeviceProtocolError`. Bytes without a line end when the time runs out (wrong baud
rate, a line cut mid-reply) are reported as garbled too, not as "no reply".

Return-code names and meanings follow the Leica GeoCOM reference manuals (TPS1100/TPS1200,
cross-checked against geocompy's ``tps1200p/grc.py``): the TMC codes 1283
``TMC_NO_FULL_CORRECTION``, 1284 ``TMC_ACCURACY_GUARANTEE``, 1285 ``TMC_ANGLE_OK``, 1288
``TMC_ANGLE_NOT_FULL_CORR`` and 1289 ``TMC_ANGLE_NO_ACC_GUARANTY`` come with valid angles;
1290 ``TMC_ANGLE_ERROR`` does not. The AUT codes 8704..8716 (8710 ``AUT_NO_TARGET``: a fine
adjustment found nothing in its search window) are errors.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

from staralign.core.devices import DeviceProtocolError, InstrumentError, Transport

from ..transport import STALE, Garbled, ReplyReader

MAX_TR = 0x7FFF

RPC_NAMES = {
    0: "COM_NullProc",
    2003: "TMC_GetAngle1",
    2107: "TMC_GetAngle5",
    2007: "TMC_GetInclineSwitch",
    2026: "TMC_GetFace",
    5003: "CSV_GetInstrumentNo",
    5004: "CSV_GetInstrumentName",
    5034: "CSV_GetSWVersion",
    9027: "AUT_MakePositioning",
    9028: "AUT_ChangeFace",
    9037: "AUT_FineAdjust",
}

#: return codes: code -> (name, meaning)
RETURN_CODES: dict[int, tuple[str, str]] = {
    0: ("GRC_OK", "function successfully completed"),
    1: ("GRC_UNDEFINED", "unknown error, result unspecified"),
    2: ("GRC_IVPARAM", "invalid parameter"),
    3: ("GRC_IVRESULT", "invalid result"),
    4: ("GRC_FATAL", "fatal error"),
    5: ("GRC_NOT_IMPL", "not implemented"),
    6: ("GRC_TIME_OUT", "function execution timed out"),
    8: ("GRC_ABORT", "function execution aborted"),
    12: ("GRC_SHUT_DOWN", "subsystem is down"),
    13: ("GRC_SYSBUSY", "system busy"),
    14: ("GRC_HWFAILURE", "hardware failure"),
    16: ("GRC_LOW_POWER", "insufficient power supply"),
    18: ("GRC_BATT_EMPTY", "battery empty"),
    21: ("GRC_OUT_OF_TEMP", "out of temperature range"),
    22: ("GRC_INSTRUMENT_TILT", "instrument tilted out of range"),
    26: ("GRC_NOTOK", "function not successfully completed"),
    257: ("GRC_ANG_ERROR", "angles and inclinations not valid"),
    258: ("GRC_ANG_INCL_ERROR", "inclinations not valid"),
    259: ("GRC_ANG_BAD_ACC", "value accuracy not reached"),
    260: ("GRC_ANG_BAD_ANGLE_ACC", "angle accuracy not reached"),
    261: ("GRC_ANG_BAD_INCLIN_ACC", "inclination accuracy not reached"),
    267: ("GRC_ANG_OUT_OF_RANGE", "value out of range"),
    269: ("GRC_ANG_HZ_MOVED", "Hz moved during inclination measurement"),
    273: ("GRC_ANG_TIME_OUT", "reading timeout"),
    1283: ("GRC_TMC_NO_FULL_CORRECTION", "measurement without full correction"),
    1284: ("GRC_TMC_ACCURACY_GUARANTEE", "accuracy can not be guaranteed"),
    1285: ("GRC_TMC_ANGLE_OK", "only the angle measurement is valid (no distance)"),
    1288: ("GRC_TMC_ANGLE_NOT_FULL_CORR",
           "only the angle measurement is valid, without full correction"),
    1289: ("GRC_TMC_ANGLE_NO_ACC_GUARANTY",
           "only the angle measurement is valid, accuracy can not be guaranteed"),
    1290: ("GRC_TMC_ANGLE_ERROR", "no angle measurement (check the inclination mode)"),
    1291: ("GRC_TMC_DIST_PPM", "wrong PPM or MM setting on the EDM"),
    1292: ("GRC_TMC_DIST_ERROR", "distance measurement not done"),
    1293: ("GRC_TMC_BUSY", "system busy, no measurement done"),
    1294: ("GRC_TMC_SIGNAL_ERROR", "no signal on the EDM"),
    3077: ("GRC_COM_TIMEDOUT", "request timed out"),
    3078: ("GRC_COM_WRONG_FORMAT", "packet format error"),
    3080: ("GRC_COM_CANT_DECODE_REQ", "instrument cannot decode the request"),
    3081: ("GRC_COM_PROC_UNAVAIL", "unknown RPC"),
    3083: ("GRC_COM_SYSTEM_ERR", "unspecified system error"),
    3085: ("GRC_COM_FAILED", "unspecified error"),
    3093: ("GRC_COM_TR_ID_MISMATCH", "transaction id mismatch"),
    3108: ("GRC_COM_SRVR_IS_SLEEPING", "instrument is asleep"),
    3109: ("GRC_COM_SRVR_IS_OFF", "instrument has shut down"),
    8704: ("GRC_AUT_TIMEOUT", "position not reached"),
    8705: ("GRC_AUT_DETENT_ERROR", "positioning not possible due to mounted EDM"),
    8706: ("GRC_AUT_ANGLE_ERROR", "angle measurement error"),
    8707: ("GRC_AUT_MOTOR_ERROR", "motorisation error (no motor?)"),
    8708: ("GRC_AUT_INCACC", "position not exactly reached"),
    8709: ("GRC_AUT_DEV_ERROR", "deviation measurement error"),
    8710: ("GRC_AUT_NO_TARGET", "no target found in the search window"),
    8711: ("GRC_AUT_MULTIPLE_TARGETS", "multiple targets found"),
    8712: ("GRC_AUT_BAD_ENVIRONMENT", "bad environment conditions"),
    8713: ("GRC_AUT_DETECTOR_ERROR", "error in target acquisition"),
    8714: ("GRC_AUT_NOT_ENABLED", "target acquisition not enabled"),
    8716: ("GRC_AUT_ACCURACY", "target position not exactly reached"),
}

#: TMC codes whose reply still carries valid angles
ANGLE_WARNINGS = frozenset({1283, 1284, 1285, 1288, 1289})

_REPLY = re.compile(r"^%R1P,(\d+),(\d+)(?:,\d+)?:(\d+)(?:,(.*))?$")


def code_name(code: int) -> str:
    return RETURN_CODES.get(code, (f"GRC_{code}", ""))[0]


def code_message(code: int) -> str:
    return RETURN_CODES.get(code, ("", "unknown return code"))[1]


@dataclass(frozen=True)
class GeoComReply:
    rpc: int
    tr: int
    com_rc: int
    rc: int
    values: tuple[str, ...]
    raw: str

    def float(self, i: int) -> float:
        return _num(self, i, float)

    def int(self, i: int) -> int:
        return _num(self, i, int)

    def string(self, i: int) -> str:
        v = self._get(i)
        if len(v) >= 2 and v[0] == v[-1] == '"':
            return v[1:-1]
        raise DeviceProtocolError(f"{RPC_NAMES.get(self.rpc, self.rpc)}: value {i} is not a "
                                  f"string: {self.raw!r}")

    def _get(self, i: int) -> str:
        if i >= len(self.values):
            raise DeviceProtocolError(f"{RPC_NAMES.get(self.rpc, self.rpc)}: reply has "
                                      f"{len(self.values)} values, expected more: {self.raw!r}")
        return self.values[i].strip()


def _num(reply: GeoComReply, i: int, kind):
    v = reply._get(i)
    try:
        out = kind(v)
    except ValueError:
        raise DeviceProtocolError(f"{RPC_NAMES.get(reply.rpc, reply.rpc)}: value {i} = {v!r} "
                                  f"is not a number: {reply.raw!r}") from None
    if kind is float and out != out:
        raise DeviceProtocolError(f"NaN in reply {reply.raw!r}")
    return out


def _split_values(text: str | None) -> tuple[str, ...]:
    if not text:
        return ()
    out, cur, quoted = [], [], False
    for ch in text:
        if ch == '"':
            quoted = not quoted
        if ch == "," and not quoted:
            out.append("".join(cur))
            cur = []
        else:
            cur.append(ch)
    out.append("".join(cur))
    return tuple(out)


def format_param(p) -> str:
    if isinstance(p, bool):
        return "1" if p else "0"
    if isinstance(p, int):
        return str(p)
    if isinstance(p, float):
        return repr(p)
    if isinstance(p, str):
        return f'"{p}"'
    raise TypeError(f"unsupported GeoCOM parameter {p!r}")


class GeoComClient:
    """Numbered GeoCOM RPCs over a transport. Thread-safe (one request at a time)."""

    def __init__(self, transport: Transport, first_tr: int = 1,
                 garbage_grace_s: float | None = None):
        self.transport = transport
        #: after a garbled line, wait at most this long for a valid reply (None: the whole
        #: request timeout)
        self.garbage_grace_s = garbage_grace_s
        self._tr = first_tr
        self._reader = ReplyReader()

    @property
    def stale_replies(self) -> int:
        """Late replies to earlier requests, dropped (diagnostics and tests)."""
        return self._reader.stale_replies

    @property
    def garbage_lines(self) -> int:
        """Lines that were not GeoCOM replies (diagnostics and tests)."""
        return self._reader.garbage_lines

    def _next_tr(self) -> int:
        tr = self._tr
        self._tr = 1 if self._tr >= MAX_TR else self._tr + 1
        return tr

    def request(self, rpc: int, params=(), timeout: float = 3.0) -> GeoComReply:
        """Send one RPC and return its reply; COM-level errors raise :class:`InstrumentError`.

        The RPC return code (``reply.rc``) is *not* interpreted here: the caller decides which
        codes are warnings.
        """
        name = RPC_NAMES.get(rpc, str(rpc))
        with self._reader.lock:
            tr = self._next_tr()
            req = f"%R1Q,{rpc},{tr}:{','.join(format_param(p) for p in params)}"

            def match(raw: bytes):
                text = raw.decode("ascii", errors="replace").strip()
                m = _REPLY.match(text)
                if not m:
                    return Garbled(repr(text[:60]))
                com_rc, rtr, rc, vals = int(m[1]), int(m[2]), int(m[3]), m[4]
                if rtr != tr:
                    return STALE  # a late reply to an earlier request: drop it
                if com_rc != 0:
                    raise InstrumentError(com_rc, code_name(com_rc), code_message(com_rc), req)
                return GeoComReply(rpc, tr, com_rc, rc, _split_values(vals), text)

            return self._reader.exchange(self.transport, (req + "\r\n").encode("ascii"), match,
                                         name=name, timeout=timeout,
                                         grace_s=self.garbage_grace_s)
