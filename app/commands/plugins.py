"""``staralign plugins [--json] [--no-load]``: every discovered plugin and its status.

Discovery reads each plugin's static manifest; unless ``--no-load`` the plugin code is then
imported so import failures show up here. Failures go to stderr with their traceback (plain
mode) or into the JSON (``reason`` and ``error.traceback``); nothing is left out.
"""
from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser("plugins", help="list discovered plugins (device and operation) and "
                                        "their status")
    p.add_argument("--json", action="store_true", help="machine-readable output on stdout")
    p.add_argument("--no-load", action="store_true",
                   help="read the manifests only; do not import plugin code")
    p.set_defaults(func=run)


def run(args) -> int:
    from staralign.core.pluginapi import ENTRY_POINT_GROUP, PLUGIN_API_VERSION, PluginRegistry

    reg = PluginRegistry()
    reg.discover()
    if not args.no_load:
        reg.load_all()
    recs = sorted(reg.records(), key=lambda r: (r.kind, r.id))
    if args.json:
        print(json.dumps({"api_version": PLUGIN_API_VERSION, "group": ENTRY_POINT_GROUP,
                          "plugins": [r.as_dict() for r in recs]}, indent=1))
        return 0
    if not recs:
        print(f"no plugins found in entry-point group {ENTRY_POINT_GROUP!r}")
        return 0
    w = max(len(r.id) for r in recs)
    for r in recs:
        sub = (r.manifest.device_type or r.manifest.stage or "") if r.manifest else ""
        kind = f"{r.kind}/{sub}" if sub else r.kind
        line = f"{r.id:<{w}}  {kind:<22} {r.version or '?':<8} {r.status}"
        if r.error:
            line += f" ({r.error.stage}: {r.error.message})"
        elif r.manifest:
            line += f"  {r.manifest.display_name}"
        print(line)
    for r in recs:
        for e in r.errors:
            print(f"\n{e.one_line()}\n{e.traceback.rstrip()}", file=sys.stderr)
    return 0
