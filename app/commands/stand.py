"""``staralign stand new [FILE]``: write a commented starting stand profile;
``staralign stand check FILE [--connect] [--json] [--verbose]``: validate one.

``check`` reports, all at once: every format problem of the file (exit 2); every plugin the
file names that is not installed, failed to load, or is of the wrong kind, with its one-line
reason (``--verbose``: the traceback too); every device's settings checked against its
plugin's manifest; every operation's settings. With ``--connect`` each device is opened once
through :class:`staralign.core.realstand.RealStandSession` and its identity printed. Exit 0
only when all is well, 1 when a plugin, setting or device is wrong.

The stand format: ``docs/stand-format.md``.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

from staralign.app.commands import _argtypes
from staralign.core.files import write_text_atomic


def register(sub) -> None:
    p = sub.add_parser("stand", help="stand profiles: `stand new` writes a commented starting "
                                     "profile, `stand check FILE` validates one")
    p.set_defaults(func=lambda args: (p.print_help(), 0)[1])
    acts = p.add_subparsers(dest="action", metavar="ACTION")
    n = acts.add_parser("new", help="write a commented starting stand profile",
                        description="Write a commented starting stand profile to FILE "
                                    "('-': standard output). Edit it, then run "
                                    "`staralign stand check FILE`.")
    n.add_argument("file", nargs="?", default="stand.json",
                   help="where to write it (default: stand.json; '-': stdout)")
    n.add_argument("--force", action="store_true", help="overwrite FILE if it exists")
    n.set_defaults(func=run_new)
    c = acts.add_parser("check", help="validate a stand profile (and optionally open its "
                                      "devices)",
                        description="Validate a stand profile: its format, the plugins it "
                                    "names, each device's and operation's settings; with "
                                    "--connect open every device once and print its identity.")
    c.add_argument("file", help="stand profile (JSON)")
    c.add_argument("--connect", action="store_true",
                   help="open every device once and print its identity")
    c.add_argument("--json", action="store_true", help="machine-readable report on stdout")
    c.add_argument("--verbose", action="store_true",
                   help="print the traceback of every plugin failure")
    c.add_argument("--timeout", type=_argtypes.positive_float, default=5.0,
                   help="seconds allowed to each device to answer (with --connect)")
    c.set_defaults(func=run_check)


def _error(msg: str) -> int:
    print(f"staralign: error: {msg}", file=sys.stderr)
    return 2


def print_format_problems(exc, path) -> None:
    """A ``StandFormatError``'s problems on stderr: a count line naming the file, then one
    line each."""
    n = len(exc.problems)
    print(f"staralign: error: {exc.source or path}: {n} problem{'s' if n != 1 else ''}:",
          file=sys.stderr)
    for p in exc.problems:
        print(f"  {p}", file=sys.stderr)


def run_new(args) -> int:
    from staralign.core.stand import template_text

    text = template_text()
    if args.file == "-":
        sys.stdout.write(text)
        return 0
    path = Path(args.file)
    if path.exists() and not args.force:
        return _error(f"{path} exists; give --force to overwrite it")
    try:
        write_text_atomic(path, text)
    except OSError as exc:
        return _error(f"cannot write {path}: {exc.strerror or exc}")
    print(f"wrote {path}; edit it, then: staralign stand check {path}")
    return 0


def _device_problems(profile, reg, verbose_errors: list) -> tuple[list[dict], list[str]]:
    """Per device: plugin found, loadable, of the right kind, settings valid."""
    from staralign.core.pluginapi import PluginLoadError, SettingsError
    from staralign.core.stand import TheodoliteEntry

    devices, problems = [], []
    for e in profile.devices():
        theo = isinstance(e, TheodoliteEntry)
        row = {"id": e.id, "kind": "theodolite" if theo else e.kind, "plugin": e.plugin,
               "status": "ok", "reason": None}
        try:
            rec = reg.get(e.plugin)
            reg.load(e.plugin)
            man = rec.manifest
            want = "theodolite" if theo else e.kind
            if man.kind != "device":
                raise ValueError(f"plugin {e.plugin!r} is an {man.kind} plugin, not a device")
            if (theo or e.kind in ("theodolite", "star_tracker")) and man.device_type != want:
                raise ValueError(f"plugin {e.plugin!r} drives a {man.device_type}, not a "
                                 f"{want}")
            man.validate_settings(dict(e.settings))
        except KeyError:
            row.update(status="missing", reason=f"plugin {e.plugin!r} is not installed")
        except PluginLoadError as exc:
            row.update(status="failed", reason=exc.error.one_line())
            verbose_errors.append(exc.error)
        except (SettingsError, ValueError) as exc:
            row.update(status="invalid", reason=str(exc))
        if row["reason"]:
            what = "theodolite" if theo else "instrument"
            problems.append(f"{what} {e.id}: {row['reason']}")
        devices.append(row)
    return devices, problems


def _operation_problems(profile, reg) -> tuple[list[dict], list[str]]:
    from staralign.core.pluginapi import SettingsError
    from staralign.core.stand import StandFormatError

    ops, problems = [], []
    for op in profile.operations:
        row = {"id": op, "status": "ok", "reason": None, "settings": None}
        try:
            rec = reg.get(op)
            man = rec.manifest
            if man is None or rec.status == "failed":
                raise ValueError(rec.error.one_line() if rec.error else f"plugin {op!r} has "
                                 "no manifest")
            if man.kind != "operation":
                raise ValueError(f"plugin {op!r} is a {man.kind} plugin, not an operation")
            row["settings"] = man.validate_settings(profile.operation_settings(op, man))
        except KeyError:
            row.update(status="missing", reason=f"operation plugin {op!r} is not installed")
        except StandFormatError as exc:
            row.update(status="invalid", reason="; ".join(exc.problems))
        except (SettingsError, ValueError) as exc:
            row.update(status="invalid", reason=str(exc))
        if row["reason"]:
            problems.append(f"operations.{op}: {row['reason']}")
        ops.append(row)
    return ops, problems


def _record_notes(profile) -> list[str]:
    """What the equipment record still lacks (the report and the certificate print it): serial
    numbers, calibration certificates, verification dates, and verifications already due."""
    import datetime as dt

    today = dt.date.today().isoformat()
    out = []
    for t in profile.theodolites:
        missing = [k for k in ("serial", "certificate", "verification_due") if not getattr(t, k)]
        if missing:
            out.append(f"theodolite {t.id}: {', '.join(missing)}")
        elif t.verification_due < today:
            out.append(f"theodolite {t.id}: verification was due on {t.verification_due}")
    for i in profile.instruments:
        if not i.serial:
            out.append(f"instrument {i.id}: serial")
    for f in profile.frames:
        if f.kind == "cube" and not f.serial:
            out.append(f"cube {f.id}: serial")
    return out


def run_check(args) -> int:
    from staralign.core import stand
    from staralign.core.pluginapi import PluginRegistry

    report: dict = {"file": args.file, "ok": False, "problems": [], "devices": [],
                    "operations": []}
    try:
        profile = stand.load(args.file)
    except stand.StandFormatError as exc:
        report["problems"] = list(exc.problems)
        if args.json:
            print(json.dumps(report, indent=1))
        else:
            print_format_problems(exc, args.file)
        return 2
    reg = PluginRegistry()
    reg.discover()
    errors: list = []
    devices, problems = _device_problems(profile, reg, errors)
    ops, op_problems = _operation_problems(profile, reg)
    problems += op_problems
    if args.connect and not problems:
        from staralign.core.realstand import RealStandSession, StandDeviceError

        session = RealStandSession(profile, registry=reg, timeout_s=args.timeout)
        try:
            session.connect()
        except StandDeviceError as exc:
            failed = {d: (stage, msg) for d, _, stage, msg in exc.failures}
            for row in devices:
                if row["id"] in failed:
                    stage, msg = failed[row["id"]]
                    row.update(status="failed", reason=f"{stage} failed: {msg}")
                    problems.append(f"device {row['id']} (plugin {row['plugin']}): "
                                    f"{stage} failed: {msg}")
            errors += [e for r in reg.records() for e in r.errors if e.stage == "connect"]
        else:
            try:
                for row in devices:
                    ident = session.identity(row["id"])
                    row["identity"] = ident.as_dict() if ident is not None else None
                    row["status"] = "connected"
            finally:
                session.close()
    elif args.connect:
        problems.append("not connecting: fix the problems above first")
    notes = _record_notes(profile)
    report.update(ok=not problems, problems=problems, devices=devices, operations=ops,
                  name=profile.name, notes=notes)
    if args.json:
        if args.verbose:
            report["errors"] = [e.as_dict() for e in errors]
        print(json.dumps(report, indent=1))
    else:
        print(f"stand {profile.name!r} ({args.file}): {len(profile.theodolites)} theodolites, "
              f"{len(profile.instruments)} instruments, {len(profile.frames)} frames")
        for row in devices:
            line = f"  {row['id']:<10} {row['kind']:<12} {row['plugin']:<22} {row['status']}"
            if row["reason"]:
                line += f": {row['reason']}"
            ident = row.get("identity")
            if ident:
                line += (f"  {ident.get('vendor', '')} {ident.get('model', '')} "
                         f"serial {ident.get('serial', '')}").rstrip()
            print(line)
        for row in ops:
            line = f"  operation {row['id']:<14} {row['status']}"
            if row["reason"]:
                line += f": {row['reason']}"
            print(line)
        for n in notes:
            print(f"  to fill in: {n}")
        for p in problems:
            print(f"staralign: problem: {p}", file=sys.stderr)
        if args.verbose:
            from staralign.app.commands.plugins import print_failures

            print_failures(errors)
        print("ok" if not problems else f"{len(problems)} problem"
              f"{'s' if len(problems) != 1 else ''}")
    return 0 if not problems else 1
