"""The serving loop shared by ``staralign simulate devices`` and ``staralign simulate stand``:
serve until Ctrl-C, ``stop`` or ``--seconds``, printing every port that gets a new name (a pty
re-plugged after a simulated disconnect)."""
from __future__ import annotations

import json
import sys
import threading
import time
from collections.abc import Callable

#: how often the ports are looked at (s)
POLL_S = 0.2


def serve_until(ports: Callable[[], dict[str, str]], *, seconds: float, json_out: bool,
                stop: threading.Event | None = None, label: Callable[[str], str] = str,
                on_change: Callable[[dict[str, str]], None] | None = None) -> None:
    """Serve until ``stop`` is set or ``seconds`` have passed (0: until interrupted).

    Every :data:`POLL_S` ``ports()`` (name -> url) is compared with the ports shown; each
    renamed one is printed (``json_out``: one line ``{"changed": {name: {"url": url}}}``,
    else ``<label(name)> port is now URL``), then ``on_change(ports)`` is called once.
    ``KeyboardInterrupt`` is the caller's to catch."""
    if not json_out:
        until = "Ctrl-C" if not seconds else f"{seconds:g} s or Ctrl-C"
        print(f"serving until {until}", file=sys.stderr, flush=True)
    stop = stop or threading.Event()
    shown = ports()
    t0 = time.monotonic()
    while not stop.is_set() and (not seconds or time.monotonic() - t0 < seconds):
        stop.wait(min(POLL_S, seconds or POLL_S))
        now = ports()
        for name, url in now.items():
            if url != shown.get(name):
                if json_out:
                    print(json.dumps({"changed": {name: {"url": url}}}), flush=True)
                else:
                    print(f"{label(name)} port is now {url} (re-plugged after a disconnect)",
                          flush=True)
        if now != shown and on_change is not None:
            on_change(now)
        shown = now
