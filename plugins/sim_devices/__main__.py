"""``python -m staralign.plugins.sim_devices [--theodolite-port N] [--star-tracker-port N]
[--pty]``.

Starts the coupled simulated projection theodolite (GeoCOM) and star tracker (STL/1) on
loopback, or with ``--pty`` on pseudo-terminals (POSIX), and prints the ports to connect to,
e.g. ``staralign device read leica-geocom --port socket://127.0.0.1:PORT`` or
``--port /dev/pts/5``.
"""
from __future__ import annotations

import argparse
import sys
import time


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m staralign.plugins.sim_devices")
    p.add_argument("--theodolite-port", type=int, default=0)
    p.add_argument("--star-tracker-port", type=int, default=0)
    p.add_argument("--pty", action="store_true",
                   help="serve on pseudo-terminal serial ports (/dev/pts/N) instead of TCP")
    p.add_argument("--misaligned", action="store_true",
                   help="rotate the star tracker by (30, -20, 45) arcsec from nominal")
    p.add_argument("--seconds", type=float, default=0.0, help="stop after this long (0: never)")
    a = p.parse_args(argv)
    from staralign.sim.stand import SimStand

    from .servers import start_sim_devices

    stand = SimStand.misaligned() if a.misaligned else SimStand()
    sims = start_sim_devices(stand, a.theodolite_port, a.star_tracker_port,
                             transport="pty" if a.pty else "socket")
    print(f"theodolite   (GeoCOM, leica-geocom):       {sims.theodolite.url}", flush=True)
    print(f"star tracker (STL/1, serial-star-tracker): {sims.star_tracker.url}", flush=True)
    try:
        t0 = time.monotonic()
        while not a.seconds or time.monotonic() - t0 < a.seconds:
            time.sleep(0.2)
    except KeyboardInterrupt:
        pass
    finally:
        sims.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
