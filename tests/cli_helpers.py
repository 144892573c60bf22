"""Running ``staralign`` in the test process (not a test module; the ``run_cli`` fixture of
``conftest.py`` is built on it)."""
from __future__ import annotations

import contextlib
import io
import logging
import os
import sys
from typing import NamedTuple


class CliResult(NamedTuple):
    """What one in-process ``staralign`` run gave: exit code, stdout, stderr. Also readable with
    the :class:`subprocess.CompletedProcess` names (``returncode``, ``stdout``, ``stderr``)."""

    code: int
    out: str
    err: str

    @property
    def returncode(self) -> int:
        return self.code

    @property
    def stdout(self) -> str:
        return self.out

    @property
    def stderr(self) -> str:
        return self.err


@contextlib.contextmanager
def cli_state(cwd=None, env=None, stdin: str = ""):
    """Isolate one in-process CLI run from the test process and from the next run: its own
    working directory, environment (``env`` entries added; whatever the command sets, e.g.
    ``QT_QPA_PLATFORM``, undone), stdin, root logging handlers and level, and a fresh default
    plugin registry (so a plugin failure recorded by one run is not seen by the next)."""
    from staralign.core import pluginapi as pa

    old_cwd, old_env, old_stdin = os.getcwd(), dict(os.environ), sys.stdin
    root = logging.getLogger()
    old_handlers, old_level = list(root.handlers), root.level
    old_registry = pa._default
    pa._default = None
    try:
        if cwd is not None:
            os.chdir(cwd)
        if env:
            os.environ.update({k: str(v) for k, v in env.items()})
        sys.stdin = io.StringIO(stdin)
        yield
    finally:
        sys.stdin = old_stdin
        os.chdir(old_cwd)
        os.environ.clear()
        os.environ.update(old_env)
        root.handlers[:] = old_handlers
        root.setLevel(old_level)
        pa._default = old_registry


def call_cli(args, *, cwd=None, env=None, stdin: str = "") -> int:
    """``staralign.app.cli.main(args)`` under :func:`cli_state`; the exit code (argparse's
    ``SystemExit`` included). Output goes wherever ``sys.stdout``/``sys.stderr`` point."""
    from staralign.app.cli import main

    with cli_state(cwd=cwd, env=env, stdin=stdin):
        try:
            return main([str(a) for a in args])
        except SystemExit as exc:  # argparse: usage errors (2), --help/--version (0)
            if exc.code is None or isinstance(exc.code, int):
                return exc.code or 0
            print(exc.code, file=sys.stderr)
            return 1


def capture_cli(*args, cwd=None, env=None, stdin: str = "") -> CliResult:
    """:func:`call_cli` with stdout and stderr collected here: for fixtures wider than a test
    (``capsys`` is per test)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = call_cli(args, cwd=cwd, env=env, stdin=stdin)
    return CliResult(code, out.getvalue(), err.getvalue())
