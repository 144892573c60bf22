"""``staralign simulate stage1|stage2|stage3``: simulated sessions on the virtual stand.

Each stage lives in its own module ``staralign.app.commands.simulate_<stage>`` exposing
``register(subparsers)``; stages not built yet are simply absent from the help.
"""
from __future__ import annotations

import importlib

STAGES = ["stage1", "stage2", "stage3", "devices", "stand"]


def register(sub) -> None:
    p = sub.add_parser("simulate", help="write a simulated session (observation file or CSV)")
    stages = p.add_subparsers(dest="stage", metavar="STAGE")
    for name in STAGES:
        try:
            mod = importlib.import_module(f"staralign.app.commands.simulate_{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"staralign.app.commands.simulate_{name}":
                continue
            raise
        mod.register(stages)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1] if args.stage is None else 0)
