"""User files (Qt-free): every problem found in one, and writing them atomically."""
from __future__ import annotations

import os
from collections.abc import Mapping

# tempfile, shutil and pathlib are imported where files are written: reading a user's file
# (``staralign solve``) needs none of them (issue 17: start-up)


def write_text_atomic(path: str | os.PathLike, text: str, *, newline: str = "\n") -> None:
    """Write ``text`` (UTF-8; each line end written as ``newline``, ``""`` leaves them as
    they are) atomically, as :func:`write_private_atomic`."""
    if newline not in ("", "\n"):
        text = text.replace("\n", newline)
    write_private_atomic(path, text.encode("utf-8"))


def write_private_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder (``mkstemp``:
    an unpredictable name, mode 0600 from the first byte), flushed to disk, then renamed over
    ``path``: a crash leaves either the old file or the whole new one, never half a file, and
    no temporary file behind."""
    import tempfile
    from pathlib import Path

    p = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=str(p.parent))
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def _fsync_dir(folder: str | os.PathLike) -> None:
    try:
        fd = os.open(folder, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_files_atomic(files: Mapping[str | os.PathLike, bytes | str]) -> None:
    """Write a set of files in one folder all or nothing.

    Each file is first written whole (and flushed to disk) into a fresh private folder with an
    unpredictable name (``tempfile.mkdtemp``, mode 0700) inside the target folder, each with
    ``O_CREAT | O_EXCL | O_NOFOLLOW``, so nothing planted in the folder (a symlink at a
    guessed temporary name) is followed or overwritten. Only when every file is complete are
    they renamed into place; a target that is a symlink is replaced as a name, never written
    through. If writing or renaming fails (a full disk, a read-only folder, a target that is a
    folder), the files renamed so far are taken back and the files they replaced restored, so
    the folder holds the old set or the new one, and the :class:`OSError` is raised. (Only a
    crash during the renames themselves, a few microseconds, could leave a mix.) ``str``
    content is written as UTF-8 without newline translation."""
    import shutil
    import tempfile
    from pathlib import Path

    items = [(Path(p), data.encode("utf-8") if isinstance(data, str) else bytes(data))
             for p, data in files.items()]
    if not items:
        return
    folder = items[0][0].parent
    if any(p.parent != folder for p, _ in items):
        raise ValueError("write_files_atomic: the files must be in one folder")
    if len({p.name for p, _ in items}) != len(items):
        raise ValueError("write_files_atomic: a file is named twice")
    try:
        tmp = Path(tempfile.mkdtemp(prefix=".staralign-", suffix=".tmp", dir=str(folder)))
    except OSError as exc:
        raise _named(exc, items[0][0]) from None
    flags = os.O_WRONLY | os.O_CREAT | os.O_EXCL | getattr(os, "O_NOFOLLOW", 0)
    try:
        for k, (p, data) in enumerate(items):
            try:
                fd = os.open(tmp / f"{k}.new", flags, 0o666)
                try:
                    view = memoryview(data)
                    while view:
                        view = view[os.write(fd, view):]
                    os.fsync(fd)
                finally:
                    os.close(fd)
            except OSError as exc:
                raise _named(exc, p) from None
        _fsync_dir(tmp)
        placed: list[Path] = []
        kept: list[tuple[Path, Path]] = []
        try:
            for k, (p, _) in enumerate(items):
                if p.is_dir() and not p.is_symlink():
                    raise IsADirectoryError(21, "Is a directory", str(p))
                if os.path.lexists(p):
                    old = tmp / f"{k}.old"
                    os.rename(p, old)
                    kept.append((p, old))
                os.rename(tmp / f"{k}.new", p)
                placed.append(p)
        except BaseException as exc:
            for p in placed:
                try:
                    os.unlink(p)
                except OSError:
                    pass
            for p, old in kept:
                try:
                    os.rename(old, p)
                except OSError:
                    pass
            if isinstance(exc, OSError):
                raise _named(exc, items[len(placed)][0]) from None
            raise
        _fsync_dir(folder)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _named(exc: OSError, path: str | os.PathLike) -> OSError:
    """The same error, naming the file the caller asked for (not a temporary name)."""
    if exc.errno is None:
        return exc
    return type(exc)(exc.errno, exc.strerror, str(path))


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> None:
    """Write one file whole or not at all (see :func:`write_files_atomic`)."""
    write_files_atomic({path: data})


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
