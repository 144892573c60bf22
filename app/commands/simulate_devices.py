"""``staralign simulate devices``: the coupled simulated instruments on loopback ports.

Starts the simulated projection theodolite (Leica GeoCOM) and star tracker (STL/1) of
``staralign.plugins.sim_devices`` (the same code as ``python -m staralign.plugins.sim_devices``:
:class:`~staralign.sim.stand.SimStand` and
:func:`~staralign.plugins.sim_devices.servers.start_sim_devices`), prints the pyserial URLs to
connect to, and serves until Ctrl-C or ``--seconds``. The star tracker sees the star that the
theodolite projects, wherever the theodolite is turned.

``--pty`` (POSIX) serves them on pseudo-terminals instead: the printed ports are real serial
devices (``/dev/pts/N``) that any serial program opens. If a simulated unplug gives a port a new
name, the new name is printed (``--json``: one JSON line ``{"changed": ...}``).
"""
from __future__ import annotations

import json
import sys

from staralign.app.commands import _argtypes, _serving


def register(sub) -> None:
    p = sub.add_parser(
        "devices", help="serve the simulated theodolite (GeoCOM) and star tracker (STL/1) on "
                        "loopback ports",
        description="Start the coupled simulated projection theodolite (GeoCOM, plugin "
                    "leica-geocom) and star tracker (STL/1, plugin serial-star-tracker) on "
                    "127.0.0.1 and print their pyserial URLs (socket://127.0.0.1:PORT), or with "
                    "--pty on pseudo-terminals (/dev/pts/N). Runs until Ctrl-C or --seconds.")
    p.add_argument("--theodolite-port", type=int, default=0, metavar="N",
                   help="TCP port of the theodolite (default: any free port)")
    p.add_argument("--star-tracker-port", type=int, default=0, metavar="N",
                   help="TCP port of the star tracker (default: any free port)")
    p.add_argument("--pty", action="store_true",
                   help="serve on pseudo-terminal serial ports (/dev/pts/N, POSIX) instead of "
                        "loopback TCP; the --*-port options are then unused")
    p.add_argument("--misaligned", action="store_true",
                   help="rotate the star tracker by (30, -20, 45) arcsec from nominal")
    p.add_argument("--theodolite-sigma-arcsec", type=_argtypes.nonneg_float, default=0.0,
                   metavar="S",
                   help="noise of each theodolite reading (default 0: noise-free)")
    p.add_argument("--star-sigma-arcsec", type=_argtypes.nonneg_float, default=0.0, metavar="S",
                   help="noise of each reported star direction (default 0)")
    p.add_argument("--seed", type=_argtypes.seed, default=0, help="seed of the noise")
    p.add_argument("--seconds", type=_argtypes.nonneg_float, default=0.0, metavar="S",
                   help="stop after this many seconds (default 0: run until Ctrl-C)")
    p.add_argument("--json", action="store_true",
                   help="print the URLs as one JSON line on stdout")
    p.set_defaults(func=run)


def _error(msg: str) -> int:
    print(f"staralign simulate devices: {msg}", file=sys.stderr)
    return 2


def run(args) -> int:
    for name in ("theodolite_port", "star_tracker_port"):
        v = getattr(args, name)
        if not 0 <= v <= 65535:
            return _error(f"--{name.replace('_', '-')} must be 0..65535, got {v}")
    for name in ("theodolite_sigma_arcsec", "star_sigma_arcsec", "seconds"):
        v = getattr(args, name)
        if not v >= 0:  # also refuses NaN
            return _error(f"--{name.replace('_', '-')} must be zero or positive, got {v}")
    from staralign.plugins.sim_devices.servers import start_sim_devices
    from staralign.sim.stand import SimStand

    kw = {"theodolite_sigma_arcsec": args.theodolite_sigma_arcsec,
          "star_sigma_arcsec": args.star_sigma_arcsec, "seed": args.seed}
    stand = SimStand.misaligned(**kw) if args.misaligned else SimStand(**kw)
    transport = "pty" if args.pty else "socket"
    if args.pty and (args.theodolite_port or args.star_tracker_port):
        print("note: --pty serves on pseudo-terminals; the --*-port options are unused",
              file=sys.stderr)
    try:
        sims = start_sim_devices(stand, args.theodolite_port, args.star_tracker_port,
                                 transport=transport)
    except OSError as exc:
        return _error(f"cannot start the simulated devices: {exc}")
    th, st = sims.theodolite.url, sims.star_tracker.url
    try:
        if args.json:
            print(json.dumps({"transport": transport,
                              "theodolite": {"url": th, "protocol": "GeoCOM",
                                             "plugin": "leica-geocom"},
                              "star_tracker": {"url": st, "protocol": "STL/1",
                                               "plugin": "serial-star-tracker"}}), flush=True)
        else:
            print(f"theodolite   (GeoCOM, leica-geocom):       {th}", flush=True)
            print(f"star tracker (STL/1, serial-star-tracker): {st}", flush=True)
            print(f"try: staralign device read leica-geocom --port {th}", flush=True)
        _serving.serve_until(lambda: {"theodolite": sims.theodolite.url,
                                      "star_tracker": sims.star_tracker.url},
                             seconds=args.seconds, json_out=args.json,
                             label=lambda name: name.replace("_", " "))
    except KeyboardInterrupt:
        pass
    finally:
        sims.stop()
    return 0
