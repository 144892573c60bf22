"""``serial-star-tracker``: :class:`~staralign.core.devices.StarTracker` over STL/1."""
from __future__ import annotations

import math

from staralign.core.devices import (
    Attitude,
    CameraParams,
    DeviceProtocolError,
    GetIdentity,
    Identity,
    InstrumentError,
    ReadAttitude,
    ReadStars,
    Star,
    StarFrame,
    Transport,
    TransportSettings,
)

from ..transport import STALE, Garbled, ReplyReader
from .protocol import ERROR_NAMES, Message, frame, unframe


def camera_from_settings(focal_mm: float = 50.0, pitch_um: float = 5.5, width_px: int = 2048,
                         height_px: int = 2048, cx_px: float | None = None,
                         cy_px: float | None = None, k1: float = 0.0, k2: float = 0.0,
                         k3: float = 0.0, radius: str = "normalised") -> CameraParams:
    cam = CameraParams(focal_mm, pitch_um, width_px, height_px, cx_px, cy_px, k1, k2, k3, radius)
    cam.model()  # validates (staralign.core.camera.CameraModelError on nonsense)
    return cam


class SerialStarTracker:
    device_type = "star_tracker"

    def __init__(self, port: str = "", baud: int = 115200, timeout_s: float = 2.0,
                 focal_mm: float = 50.0, pitch_um: float = 5.5, width_px: int = 2048,
                 height_px: int = 2048, cx_px: float | None = None, cy_px: float | None = None,
                 k1: float = 0.0, k2: float = 0.0, k3: float = 0.0, radius: str = "normalised",
                 *, transport: Transport | None = None):
        self.settings = TransportSettings(port=port or "<injected>", baud=baud,
                                          timeout_s=timeout_s)
        self._camera = camera_from_settings(focal_mm, pitch_um, width_px, height_px, cx_px,
                                            cy_px, k1, k2, k3, radius)
        self._transport = transport
        self._owns = transport is None
        self._seq = 1
        self._reader = ReplyReader()

    # ---- lifecycle
    def connect(self, timeout: float | None = None) -> None:
        if self._transport is None:
            from staralign.plugins.transport import SerialTransport

            self._transport = SerialTransport(self.settings,
                                              line_gap_s=self.settings.timeout_s).open()
        self.identity(GetIdentity(self.settings.timeout_s if timeout is None else timeout))

    def close(self) -> None:
        if self._owns and self._transport is not None:
            self._transport.close()
            self._transport = None

    def camera(self) -> CameraParams:
        return self._camera

    # ---- exchange
    @property
    def stale_replies(self) -> int:
        """Late replies to earlier requests, dropped (diagnostics and tests)."""
        return self._reader.stale_replies

    @property
    def bad_lines(self) -> int:
        """Lines that failed the framing or the checksum (diagnostics and tests)."""
        return self._reader.garbage_lines

    def request(self, command: str, timeout: float) -> Message:
        if self._transport is None:
            raise RuntimeError("not connected: call connect() first")
        with self._reader.lock:
            seq = self._seq
            self._seq = 0 if seq >= 65535 else seq + 1

            def match(line: bytes):
                try:
                    msg = Message.parse(unframe(line))
                except DeviceProtocolError as exc:
                    return Garbled(str(exc))
                if msg.seq != seq:
                    return STALE
                if msg.type == "ERR":
                    code = int(msg.fields[0]) if msg.fields and msg.fields[0].isdigit() else -1
                    raise InstrumentError(code, ERROR_NAMES.get(code, f"ERR_{code}"),
                                          ",".join(msg.fields[1:]), command)
                if msg.type != command:
                    raise DeviceProtocolError(f"asked {command}, got {msg.type}")
                return msg

            # garbage ends the exchange within the link timeout, whatever the command's own
            return self._reader.exchange(self._transport, frame(f"{command},{seq}"), match,
                                         name=command, timeout=timeout,
                                         grace_s=self.settings.timeout_s)

    # ---- star tracker protocol
    def identity(self, cmd: GetIdentity | None = None) -> Identity:
        m = self.request("ID", (cmd or GetIdentity(self.settings.timeout_s)).timeout_s)
        if len(m.fields) < 3:
            raise DeviceProtocolError(f"ID reply too short: {m.fields}")
        return Identity(m.fields[0], m.fields[1], m.fields[2],
                        m.fields[3] if len(m.fields) > 3 else "")

    def read_stars(self, cmd: ReadStars | None = None) -> StarFrame:
        cmd = cmd or ReadStars(timeout_s=self.settings.timeout_s)
        kind = "CEN" if cmd.mode == "centroids" else "VEC"
        m = self.request(kind, cmd.timeout_s)
        vals = m.floats()
        if len(vals) < 2:
            raise DeviceProtocolError(f"{kind} reply too short: {m.fields}")
        t_ms, n = int(vals[0]), int(vals[1])
        data = vals[2:]
        if n < 0 or len(data) != 3 * n:
            raise DeviceProtocolError(f"{kind} says {n} stars but carries {len(data)} values")
        stars = []
        for i in range(n):
            a, b, c = data[3 * i: 3 * i + 3]
            if kind == "CEN":
                stars.append(Star(self._camera.pixel_to_vector(a, b), a, b, c))
            else:
                norm = math.sqrt(a * a + b * b + c * c)
                if not (0.999 < norm < 1.001):
                    raise DeviceProtocolError(f"VEC star {i} is not a unit vector (|v|={norm})")
                stars.append(Star((a / norm, b / norm, c / norm)))
        return StarFrame(tuple(stars), m.seq, t_ms)

    def read_attitude(self, cmd: ReadAttitude | None = None) -> Attitude:
        cmd = cmd or ReadAttitude(self.settings.timeout_s)
        m = self.request("ATT", cmd.timeout_s)
        vals = m.floats()
        if len(vals) != 6:
            raise DeviceProtocolError(f"ATT reply needs 6 values, got {len(vals)}")
        if int(vals[1]) != 1:
            return Attitude(None, m.seq, int(vals[0]))
        q = vals[2:]
        n = math.sqrt(sum(c * c for c in q))
        if not (0.999 < n < 1.001):
            raise DeviceProtocolError(f"ATT quaternion not normalised (|q|={n})")
        return Attitude((q[0] / n, q[1] / n, q[2] / n, q[3] / n), m.seq, int(vals[0]))
