"""User files (Qt-free): every problem found in one, and writing them atomically."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path


def write_text_atomic(path: str | os.PathLike, text: str, *, newline: str = "\n") -> None:
    """Write ``text`` to ``path`` through a temporary file in the same folder, flushed to disk,
    then renamed over ``path``: a crash leaves either the old file or the whole new one, never
    half a file, and no temporary file behind."""
    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=str(p.parent))
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline=newline) as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


class FileProblems(ValueError):
    """A user's file cannot be used; ``problems`` lists every reason found (entry and field
    named), ``source`` the file. The message says them all."""

    def __init__(self, problems: list[str], source: str | None = None):
        self.problems = list(problems)
        self.source = source
        head = f"{source}: " if source else ""
        if len(self.problems) == 1:
            msg = f"{head}{self.problems[0]}"
        else:
            msg = f"{head}{len(self.problems)} problems:\n  " + "\n  ".join(self.problems)
        super().__init__(msg)
