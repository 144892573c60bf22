"""staralign command line. Imports no Qt; every sub-command imports its heavy parts lazily.

Each sub-command lives in ``staralign.app.commands.<module>`` and exposes
``register(subparsers)`` which adds its parser and sets ``func`` (a callable taking the parsed
args and returning an exit code).
"""
from __future__ import annotations

import argparse
import functools
import importlib
import os
import sys

from staralign.core.blas import limit_threads

# one BLAS/OpenMP thread unless the user chose otherwise (STARALIGN_BLAS_THREADS, or the
# libraries' own variables): set before any command imports numpy (core/blas.py says why)
limit_threads()

#: sub-command modules in help order; each is staralign.app.commands.<name>
COMMAND_MODULES = [
    "demo", "simulate", "solve", "plan", "budget", "chain", "campaign", "montecarlo", "flight",
    "plugins",
    "device", "stand", "scan", "sessions", "readings", "export", "report", "verify", "certify",
    "store_cmd", "gui",
]


#: the top-level help: every command (in help order) with the module that registers it and its
#: one-line help, so that ``staralign --help`` imports no command module (issue 17: 0.5 s for
#: the 21 modules). tests/test_startup.py checks it against the registered parsers.
COMMAND_HELP = [
    ("demo", "demo", "the simulated stand in the GUI (CLI scan without a display)"),
    ("simulate", "simulate", "write a simulated session (observation file or CSV)"),
    ("solve", "solve", "solve observation files: every transition with covariance, residuals"),
    ("plan", "plan", "accuracy planner: predicted sigma of a planned scan"),
    ("budget", "budget", "error budget: the paper's Tables 3-6 recomputed, flagged, what-ifs"),
    ("chain", "chain", "M[body <- int] per instrument via cube and via mount, and their check"),
    ("campaign", "campaign",
     "all sessions of a spacecraft in one frame graph: fused, compared, checked"),
    ("montecarlo", "montecarlo", "Monte Carlo on the virtual stand vs the budget rules"),
    ("flight", "flight", "flight calibration: M[int2 <- int1] and gyro links from a CSV"),
    ("plugins", "plugins", "list the discovered devices and operations of every plugin with "
     "their status; `plugins new` starts a plugin package"),
    ("device", "device", "talk to one instrument through its plugin"),
    ("stand", "stand", "stand profiles: `stand new` writes a commented starting profile, "
     "`stand check FILE` validates one"),
    ("scan", "scan", "run a crash-safe session of one operation on a stand (--stand FILE --op "
     "OP) or on the virtual stand (--simulated)"),
    ("sessions", "sessions", "list stored sessions with status and counts"),
    ("resume", "sessions", "continue an interrupted scan session"),
    ("reject", "readings", "reject a stored reading: excluded from solving, its step taken "
     "again on resume"),
    ("restore", "readings", "use a rejected reading again"),
    ("export", "export", "export a session: observation file, results, onboard matrices"),
    ("report", "report", "write the report (PDF) of a session, of observation files, of a "
     "flight CSV or of a campaign query"),
    ("verify", "verify", "check a store's hash chain and schema (tamper evidence), or a "
     "calibration certificate"),
    ("certify", "certify", "calibration certificates: keygen, environment, issue, check, "
     "approve (signed), pdf"),
    ("store", "store_cmd", "copy a store between SQLite and PostgreSQL; roles"),
    ("gui", "gui", "open the Qt shell (operator workflow and frame explorer)"),
]


class _Version(argparse.Action):
    """``--version``: the installed distribution's version, looked up only when asked
    (``importlib.metadata`` would add ~30 ms to every start)."""

    def __init__(self, option_strings, dest=argparse.SUPPRESS, default=argparse.SUPPRESS,
                 help="show program's version number and exit"):
        super().__init__(option_strings, dest, nargs=0, default=default, help=help)

    def __call__(self, parser, namespace, values, option_string=None):
        from importlib.metadata import version

        parser._print_message(f"staralign {version('staralign')}\n", sys.stdout)
        parser.exit()


def _command_word(argv: list[str]) -> str | None:
    """The sub-command named in ``argv`` (its first word not starting with ``-``), if any."""
    for a in argv:
        if a == "--":
            return None
        if not a.startswith("-"):
            return a
    return None


def _modules_for(command: str) -> list[str]:
    """The command modules that may register ``command``: the module of that name, else those
    whose source adds a parser of that name (read as text, not imported)."""
    if command in COMMAND_MODULES:
        return [command]
    for name, module, _text in COMMAND_HELP:
        if name == command:
            return [module]
    import re
    from pathlib import Path

    here = Path(__file__).resolve().parent / "commands"
    pat = re.compile(r"""add_parser\(\s*["']""" + re.escape(command) + r"""["']""")
    out = []
    for name in COMMAND_MODULES:
        try:
            if pat.search((here / f"{name}.py").read_text(encoding="utf-8")):
                out.append(name)
        except OSError:
            return []
    return out


def _fast_gettext() -> None:
    """argparse translates every message through ``gettext``, which looks for catalogues on
    disk on every call (~1 ms each, 150 calls for the whole parser): remember the answers."""
    if not hasattr(argparse._, "cache_info"):
        argparse._ = functools.lru_cache(maxsize=None)(argparse._)


def _columns() -> int:
    """The terminal's width as ``shutil.get_terminal_size`` gives it (``COLUMNS``, else the
    terminal of stdout, else 80)."""
    try:
        columns = int(os.environ["COLUMNS"])
    except (KeyError, ValueError):
        columns = 0
    if columns <= 0:
        try:
            columns = os.get_terminal_size(sys.__stdout__.fileno()).columns
        except (AttributeError, ValueError, OSError):
            columns = 0
    return columns or 80


class _HelpFormatter(argparse.HelpFormatter):
    """argparse's formatter, given the width: argparse builds one for every argument added and
    imports ``shutil`` (with ``bz2``, ``lzma``, ``fnmatch``) in each to ask the width."""

    def __init__(self, prog, indent_increment=2, max_help_position=24, width=None):
        super().__init__(prog, indent_increment, max_help_position,
                         _columns() - 2 if width is None else width)


class _Parser(argparse.ArgumentParser):
    """A parser whose default formatter is :class:`_HelpFormatter` (sub-commands' parsers too:
    :meth:`add_subparsers` makes them of the parser's own class)."""

    def __init__(self, *args, formatter_class=_HelpFormatter, **kwargs):
        super().__init__(*args, formatter_class=formatter_class, **kwargs)


def _top_parser() -> tuple[argparse.ArgumentParser, argparse._SubParsersAction]:
    p = _Parser(
        prog="staralign",
        description="StarAlign: intercalibration of spacecraft attitude-instrument frames.",
    )
    p.add_argument("--version", action=_Version)
    return p, p.add_subparsers(dest="command", metavar="COMMAND")


def help_parser() -> argparse.ArgumentParser:
    """The top-level parser with every command listed (:data:`COMMAND_HELP`) but none of their
    modules imported: what ``staralign``, ``staralign --help`` and ``--version`` need."""
    p, sub = _top_parser()
    for name, _module, text in COMMAND_HELP:
        sub.add_parser(name, help=text)
    return p


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The parser of every command; with ``argv`` naming a command, only that command's
    module is imported and registered (start-up: each command imports only what it needs);
    with ``argv`` naming none, the light :func:`help_parser`."""
    _fast_gettext()
    names = COMMAND_MODULES
    word = _command_word(argv) if argv is not None else None
    if argv is not None and word is None:
        return help_parser()
    if word is not None:
        names = _modules_for(word) or COMMAND_MODULES
    p, sub = _top_parser()
    for name in names:
        importlib.import_module(f"staralign.app.commands.{name}").register(sub)
    if names is not COMMAND_MODULES and word not in sub.choices:
        return build_parser()  # not found where expected: the whole parser (and its error)
    return p


def main(argv: list[str] | None = None) -> int:
    if argv is None:
        argv = sys.argv[1:]
    parser = build_parser(argv)
    args = parser.parse_args(argv)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help()
        return 0
    try:
        return int(func(args) or 0)
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130
    except Exception as exc:
        # a virtual-stand profile where a real one is needed, a storage fault (disk full,
        # read-only...) in any command: only raised by modules already loaded, so looked up
        # there (importing the store here cost every command scipy: issue 17)
        if not isinstance(exc, _reported_errors()):
            raise
        if isinstance(exc, BrokenPipeError):
            return _reader_gone()
        print(f"staralign: error: {exc}", file=sys.stderr)
        return 2


def _reported_errors() -> tuple[type, ...]:
    out: list[type] = [BrokenPipeError]
    for mod, name in (("staralign.core.stand", "VirtualStandProfile"),
                      ("staralign.core.store", "StoreError")):
        cls = getattr(sys.modules.get(mod), name, None)
        if cls is not None:
            out.append(cls)
    return tuple(out)


def _reader_gone() -> int:
    """e.g. ``staralign solve --json f | head``: the reader went away."""
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, sys.stdout.fileno())
    return 0


if __name__ == "__main__":
    sys.exit(main())
