"""STL/1, the StarAlign star-tracker line protocol: framing, checksum, encoding, parsing.

Every message is one ASCII line ``$<body>*<HH>\\r\\n``. ``<body>`` is comma-separated fields;
``<HH>`` is the XOR of all body bytes (between ``$`` and ``*``) as two upper-case hex digits.
The first field is the message type, the second the host's sequence number ``0..65535``, which
the instrument echoes; the host drops any reply whose sequence number is not the one it waits
for (a late answer to a request that timed out) and any line that fails the checksum.

Host -> instrument: ``ID,<seq>``  ``CEN,<seq>``  ``VEC,<seq>``  ``ATT,<seq>``
Instrument -> host:

* ``ID,<seq>,<vendor>,<model>,<serial>,<firmware>``
* ``CEN,<seq>,<time_ms>,<n>,<x1>,<y1>,<i1>,...`` centroids in pixels (x along columns, y along
  rows, origin at the centre of the first pixel) and integrated intensity
* ``VEC,<seq>,<time_ms>,<n>,<x1>,<y1>,<z1>,...`` unit vectors in the internal frame
* ``ATT,<seq>,<time_ms>,<valid>,<qw>,<qx>,<qy>,<qz>`` quaternion of ``M[internal <- inertial]``,
  scalar first; ``valid`` 0 or 1
* ``ERR,<seq>,<code>,<text>``: 1 unknown command, 2 bad checksum, 3 not ready, 4 busy,
  5 no attitude solution
"""
from __future__ import annotations

from dataclasses import dataclass

from staralign.core.devices import DeviceProtocolError

ERROR_NAMES = {1: "UNKNOWN_COMMAND", 2: "BAD_CHECKSUM", 3: "NOT_READY", 4: "BUSY",
               5: "NO_ATTITUDE"}
COMMANDS = ("ID", "CEN", "VEC", "ATT")


def checksum(body: str) -> str:
    x = 0
    for b in body.encode("ascii"):
        x ^= b
    return f"{x:02X}"


def frame(body: str) -> bytes:
    if any(c in body for c in "$*\r\n"):
        raise ValueError(f"STL/1 body must not contain $ * CR LF: {body!r}")
    return f"${body}*{checksum(body)}\r\n".encode("ascii")


def unframe(line: bytes) -> str:
    """Body of a framed line; :class:`DeviceProtocolError` on bad framing or checksum."""
    text = line.decode("ascii", errors="replace").strip()
    if not text.startswith("$") or len(text) < 4 or text[-3] != "*":
        raise DeviceProtocolError(f"not an STL/1 line: {text[:60]!r}")
    body, cs = text[1:-3], text[-2:]
    if checksum(body) != cs.upper():
        raise DeviceProtocolError(f"checksum mismatch ({cs} != {checksum(body)}): {text[:60]!r}")
    return body


def fmt(x: float) -> str:
    return f"{x:.9g}"


@dataclass(frozen=True)
class Message:
    type: str
    seq: int
    fields: tuple[str, ...]

    @classmethod
    def parse(cls, body: str) -> Message:
        parts = body.split(",")
        if len(parts) < 2 or not parts[1].isdigit():
            raise DeviceProtocolError(f"STL/1 message lacks a sequence number: {body[:60]!r}")
        return cls(parts[0], int(parts[1]), tuple(parts[2:]))

    def floats(self, start: int = 0) -> list[float]:
        try:
            return [float(f) for f in self.fields[start:]]
        except ValueError:
            raise DeviceProtocolError(f"non-numeric field in {self.type}: {self.fields}"
                                      ) from None

    def encode(self) -> bytes:
        return frame(",".join((self.type, str(self.seq)) + self.fields))
