"""Loopback servers for the simulated instruments, with fault injection.

Each server listens on ``127.0.0.1`` (an ephemeral port by default); connect with pyserial as
``socket://127.0.0.1:PORT`` (the :attr:`LineServer.url`). Every client connection gets its own
thread; requests on one connection are answered in order, so a *delayed* reply really arrives
late, after the client has given up on it, exactly as on a slow serial line.

Faults are one-shot and consumed in order, one per request line (:class:`Faults`): ``drop``
(no reply; the command still takes effect), ``delay(s)``, ``garbage(text)`` (instead of the
reply), ``noise(text)`` (before the reply), ``code(n)`` (the instrument answers with error or
warning code ``n``) and ``disconnect`` (the server closes the connection). ``Faults.delay_s``
slows every reply.
"""
from __future__ import annotations

import math
import re
import socket
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from staralign.core.devices import DeviceProtocolError

from ..serial_star_tracker.protocol import Message, fmt, unframe
from .stand import SimStand


@dataclass(frozen=True)
class Fault:
    kind: str  # drop | delay | garbage | noise | code | disconnect
    value: Any = None


class Faults:
    def __init__(self, delay_s: float = 0.0):
        self.delay_s = delay_s
        self._q: deque[Fault] = deque()
        self._lock = threading.Lock()

    def push(self, *faults: Fault) -> Faults:
        with self._lock:
            self._q.extend(faults)
        return self

    def pop(self) -> Fault | None:
        with self._lock:
            return self._q.popleft() if self._q else None

    def pending(self) -> int:
        with self._lock:
            return len(self._q)

    # shorthands
    def drop(self, n: int = 1) -> Faults:
        return self.push(*[Fault("drop")] * n)

    def delay(self, seconds: float) -> Faults:
        return self.push(Fault("delay", seconds))

    def garbage(self, text: bytes = b"\x00#?%R1P,garbage\xff\r\n") -> Faults:
        return self.push(Fault("garbage", text))

    def noise(self, text: bytes = b"~~noise~~\r\n") -> Faults:
        return self.push(Fault("noise", text))

    def code(self, code: int) -> Faults:
        return self.push(Fault("code", code))

    def disconnect(self) -> Faults:
        return self.push(Fault("disconnect"))

    def none(self) -> Faults:
        return self.push(Fault("none"))


Handler = Callable[[bytes, "Fault | None"], "bytes | None"]


class LineServer:
    """A TCP line server: ``handler(line, fault) -> reply bytes or None``."""

    def __init__(self, handler: Handler, faults: Faults | None = None, host: str = "127.0.0.1",
                 port: int = 0, name: str = "sim"):
        self.handler = handler
        self.faults = faults or Faults()
        self.name = name
        self._sock = socket.create_server((host, port))
        self._sock.settimeout(0.2)
        self.host, self.port = self._sock.getsockname()[:2]
        self._stop = threading.Event()
        self._conns: list[socket.socket] = []
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._accept_loop, name=f"{name}-accept",
                                        daemon=True)
        self.requests = 0

    @property
    def url(self) -> str:
        return f"socket://{self.host}:{self.port}"

    def start(self) -> LineServer:
        self._thread.start()
        return self

    def stop(self) -> None:
        self._stop.set()
        self._sock.close()
        with self._lock:
            for c in self._conns:
                try:
                    c.shutdown(socket.SHUT_RDWR)
                except OSError:
                    pass
                c.close()
        self._thread.join(2.0)

    def __enter__(self) -> LineServer:
        return self.start()

    def __exit__(self, *exc) -> None:
        self.stop()

    def _accept_loop(self) -> None:
        while not self._stop.is_set():
            try:
                conn, _ = self._sock.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with self._lock:
                self._conns.append(conn)
            threading.Thread(target=self._serve, args=(conn,), name=f"{self.name}-conn",
                             daemon=True).start()

    def _serve(self, conn: socket.socket) -> None:
        buf = b""
        conn.settimeout(0.2)
        try:
            while not self._stop.is_set():
                try:
                    chunk = conn.recv(4096)
                except TimeoutError:
                    continue
                except OSError:
                    return
                if not chunk:
                    return
                buf += chunk
                while b"\n" in buf:
                    line, buf = buf.split(b"\n", 1)
                    if not line.strip():
                        continue
                    self.requests += 1
                    if not self._answer(conn, line.strip(), self.faults.pop()):
                        return
        finally:
            with self._lock:
                if conn in self._conns:
                    self._conns.remove(conn)
            conn.close()

    def _answer(self, conn: socket.socket, line: bytes, fault: Fault | None) -> bool:
        if fault is not None and fault.kind == "disconnect":
            conn.shutdown(socket.SHUT_RDWR)
            return False
        reply = self.handler(line, fault)
        if self.faults.delay_s:
            time.sleep(self.faults.delay_s)
        if fault is not None:
            if fault.kind == "drop":
                return True
            if fault.kind == "delay":
                time.sleep(float(fault.value))
            elif fault.kind == "garbage":
                reply = fault.value
            elif fault.kind == "noise":
                reply = fault.value + (reply or b"")
        if reply:
            try:
                conn.sendall(reply)
            except OSError:
                return False
        return True


# --------------------------------------------------------------------------- GeoCOM

_REQ = re.compile(r"^%R1Q,(\d+)(?:,(\d+))?(?:,\d+)?:(.*)$")


class GeoComSim:
    """GeoCOM instrument behaviour on a :class:`SimStand` (the TMC/AUT/CSV subset we use)."""

    def __init__(self, stand: SimStand, name: str = "TS30 SIM"):
        self.stand = stand
        self.name = name

    def __call__(self, line: bytes, fault: Fault | None) -> bytes | None:
        text = line.decode("ascii", errors="replace").strip()
        m = _REQ.match(text)
        if not m:
            return b"%R1P,3078,0:0\r\n"  # COM_WRONG_FORMAT
        rpc, tr = int(m[1]), int(m[2] or 0)
        params = [p for p in m[3].split(",") if p]
        forced = int(fault.value) if fault is not None and fault.kind == "code" else None
        rc, values = self.execute(rpc, params)
        if rc is None:
            return f"%R1P,3081,{tr}:0\r\n".encode()  # COM_PROC_UNAVAIL
        if forced is not None:
            rc = forced
            if forced not in (1283, 1284, 1285, 1288, 1289):
                values = []
        body = ",".join([str(rc)] + values)
        return f"%R1P,0,{tr}:{body}\r\n".encode("ascii")

    def execute(self, rpc: int, params: list[str]) -> tuple[int | None, list[str]]:
        st = self.stand
        if rpc == 0:
            return 0, []
        if rpc in (2003, 2107):
            hz, v, face = st.theodolite_reading()
            h, z = math.radians(hz), math.radians(v)
            if rpc == 2107:
                return 0, [repr(h), repr(z)]
            ci, li = st.incline_rad()
            acc = 1.5e-6
            t = str(int(time.monotonic() * 1000) % 2**31)
            return 0, [repr(h), repr(z), repr(acc), t, repr(ci), repr(li), repr(acc), t,
                       "0" if face == "I" else "1"]
        if rpc == 2007:
            return 0, ["1" if st.compensator_on else "0"]
        if rpc == 2026:
            return 0, ["0" if st.face == "I" else "1"]
        if rpc == 5003:
            return 0, [st.serial]
        if rpc == 5004:
            return 0, [f'"{self.name}"']
        if rpc == 5034:
            return 0, ["1", "0", "0"]
        if rpc == 9027:
            try:
                hz, v = float(params[0]), float(params[1])
            except (IndexError, ValueError):
                return 2, []  # GRC_IVPARAM
            st.point(math.degrees(hz), math.degrees(v))
            return 0, []
        if rpc == 9028:
            st.change_face()
            return 0, []
        return None, []


# --------------------------------------------------------------------------- STL/1

class StarTrackerSim:
    """STL/1 instrument behaviour on a :class:`SimStand`."""

    def __init__(self, stand: SimStand, serial: str = "ST-0001"):
        self.stand = stand
        self.serial = serial
        self._t0 = time.monotonic()

    def __call__(self, line: bytes, fault: Fault | None) -> bytes | None:
        try:
            msg = Message.parse(unframe(line))
        except DeviceProtocolError:
            return Message("ERR", 0, ("2", "bad checksum or framing")).encode()
        if fault is not None and fault.kind == "code":
            return Message("ERR", msg.seq, (str(fault.value), "injected")).encode()
        t = str(int((time.monotonic() - self._t0) * 1000))
        st = self.stand
        if msg.type == "ID":
            return Message("ID", msg.seq, ("StarAlign", "SIM-ST", self.serial, "1.0")).encode()
        if msg.type in ("CEN", "VEC"):
            vecs = st.star_vectors()
            fields = [t, str(len(vecs))]
            for u in vecs:
                if msg.type == "VEC":
                    fields += [fmt(c) for c in u]
                else:
                    px = st.camera.vector_to_pixel(u)
                    assert px is not None
                    fields += [f"{px[0]:.6f}", f"{px[1]:.6f}", "1000"]
            return Message(msg.type, msg.seq, tuple(fields)).encode()
        if msg.type == "ATT":
            q = getattr(st, "attitude_wxyz", None)
            if q is None:
                return Message("ATT", msg.seq, (t, "0", "0", "0", "0", "0")).encode()
            return Message("ATT", msg.seq, (t, "1") + tuple(fmt(c) for c in q)).encode()
        return Message("ERR", msg.seq, ("1", f"unknown command {msg.type}")).encode()


# --------------------------------------------------------------------------- both

@dataclass
class SimDevices:
    stand: SimStand
    theodolite: LineServer
    star_tracker: LineServer

    def stop(self) -> None:
        self.theodolite.stop()
        self.star_tracker.stop()

    def __enter__(self) -> SimDevices:
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


def start_sim_devices(stand: SimStand | None = None, theodolite_port: int = 0,
                      star_tracker_port: int = 0, host: str = "127.0.0.1") -> SimDevices:
    """Start the coupled simulated projection theodolite and star tracker."""
    stand = stand or SimStand()
    th = LineServer(GeoComSim(stand), host=host, port=theodolite_port,
                    name="sim-theodolite").start()
    st = LineServer(StarTrackerSim(stand), host=host, port=star_tracker_port,
                    name="sim-star-tracker").start()
    return SimDevices(stand, th, st)
