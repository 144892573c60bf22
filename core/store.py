"""Session store: the product's memory (SQLite, one file, durable commits, versioned schema).

Everything taken on the stand goes here as it is taken: stands and instruments (model, serial
number, theodolite verification due date), sessions (operator, stand, started/finished, status),
every observation (raw readings, device, circle, repeat, time, step index and attempt: a
rejected reading stays stored, excluded, and its step is taken again), derived results
(matrix, covariance, provenance), frame-graph snapshots (JSON) and an append-only audit log.

Access goes through the :class:`SessionStore` protocol; :class:`SqliteStore` is the embedded
default (a shared facility database can implement the same protocol later).

Durability: WAL journal, ``synchronous=FULL``; every write method commits before it returns,
so a caller may acknowledge an observation to the operator as soon as
:meth:`SessionStore.add_observation` has returned.

Safety of foreign files: :func:`open_store` inspects an existing file *read-only* first (SQLite
header, ``application_id``, page count against file size, ``PRAGMA quick_check``) and raises a
:class:`StoreError` with a one-line explanation; such a file is never written to, and nothing
is created next to a file that is not ours (``immutable=1``, or a temporary copy when it has a
pending write-ahead log).

Interrupted sessions: a session is stored as ``running`` with the identity of the process that
runs it (host, boot id, pid, process start time); it reads as ``interrupted``
(:attr:`Session.effective_status`, with the reason in :attr:`Session.status_note`) once that
process is gone, see :func:`runner_alive`.
"""
from __future__ import annotations

import getpass
import json
import math
import os
import shutil
import socket
import sqlite3
import struct
import tempfile
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from staralign.core import ledger
from staralign.core.text import check_text, display
from staralign.core.transition import Transition

#: ``PRAGMA application_id`` of a StarAlign store: ASCII "StAl"
APPLICATION_ID = 0x5374416C
SQLITE_MAGIC = b"SQLite format 3\x00"

STATUSES = ("running", "interrupted", "complete")


class StoreError(Exception):
    """A store problem the user can act on; ``str(exc)`` is a complete one-line message."""


class ForeignDatabaseError(StoreError):
    """The file is not a StarAlign store (not SQLite, or SQLite of another application)."""


class CorruptDatabaseError(StoreError):
    """The file looks like a StarAlign store but is damaged (truncated, failed quick_check)."""


class SchemaTooNewError(StoreError):
    """The store was written by a newer StarAlign (schema version above ours)."""


class SessionNotFoundError(StoreError):
    pass


class StoreFullError(StoreError):
    """The disk (or the store's size limit) is full: the change was not stored."""


class StoreReadOnlyError(StoreError):
    """The store cannot be written (read-only file, folder or file system); it can still be
    listed, exported, reported and verified."""


class StoreBusyError(StoreError):
    """Another process holds the store's write lock for too long."""


class StoreIOError(StoreError):
    """The operating system failed to read or write the store (input/output error)."""


class TamperedStoreError(StoreError):
    """The store's hash chain or schema shows it was altered outside StarAlign; ``problems``
    lists every broken link (see :mod:`staralign.core.ledger`)."""

    def __init__(self, message: str, problems: Sequence = ()):
        super().__init__(message)
        self.problems = list(problems)


#: primary SQLite result codes (https://sqlite.org/rescode.html) used to tell faults apart
_SQLITE_PERM, _SQLITE_BUSY, _SQLITE_LOCKED, _SQLITE_NOMEM = 3, 5, 6, 7
_SQLITE_READONLY, _SQLITE_IOERR, _SQLITE_CORRUPT, _SQLITE_FULL = 8, 10, 11, 13
_SQLITE_CANTOPEN, _SQLITE_NOTADB, _SQLITE_AUTH, _SQLITE_ERROR = 14, 26, 23, 1


def _no_space(path, margin: int = 64 * 1024) -> bool:
    """Is the file system of ``path`` (about) full?"""
    try:
        v = os.statvfs(Path(path).parent if not Path(path).is_dir() else path)
    except OSError:
        return False
    free = v.f_bfree if os.geteuid() == 0 else v.f_bavail  # root may use the reserved blocks
    return free * v.f_frsize < margin


def storage_error(exc: BaseException, path, doing: str = "") -> StoreError:
    """The :class:`StoreError` (one line, naming the file and the cause) for an
    ``sqlite3.Error`` or ``OSError`` met while using the store at ``path``: disk full,
    read-only, damaged, locked, input/output error are told apart."""
    import errno as _errno

    if isinstance(exc, StoreError):
        return exc
    what = f" while {doing}" if doing else ""
    if isinstance(exc, OSError):
        if exc.errno in (_errno.ENOSPC, _errno.EDQUOT):
            return StoreFullError(f"{path}: the disk is full{what}; nothing of the failed "
                                  "change was stored")
        if exc.errno in (_errno.EROFS, _errno.EACCES, _errno.EPERM):
            return StoreReadOnlyError(f"{path}: cannot write{what}: "
                                      f"{exc.strerror or exc}")
        return StoreIOError(f"{path}: {exc.strerror or exc}{what}")
    code = getattr(exc, "sqlite_errorcode", None)
    name = getattr(exc, "sqlite_errorname", None) or type(exc).__name__
    primary = code & 0xFF if isinstance(code, int) else None
    msg = " ".join(str(exc).split())
    if primary == _SQLITE_FULL:
        return StoreFullError(f"{path}: the disk is full ({name}){what}; nothing of the "
                              "failed change was stored, everything stored before is kept")
    if primary == _SQLITE_READONLY or primary in (_SQLITE_PERM, _SQLITE_AUTH):
        return StoreReadOnlyError(f"{path} is read-only ({name}){what}: it can be listed, "
                                  "exported, reported and verified, not written")
    if primary in (_SQLITE_CORRUPT, _SQLITE_NOTADB):
        return CorruptDatabaseError(f"{path} is damaged ({msg}){what}")
    if primary in (_SQLITE_BUSY, _SQLITE_LOCKED):
        return StoreBusyError(f"{path} is locked by another process ({name}){what}; "
                              "try again when it has finished")
    if primary == _SQLITE_IOERR:
        if _no_space(path):   # SQLite reports some writes on a full disk as I/O errors
            return StoreFullError(f"{path}: the disk is full ({name}){what}; nothing of the "
                                  "failed change was stored, everything stored before is kept")
        return StoreIOError(f"{path}: input/output error ({name}){what}: {msg}")
    if primary == _SQLITE_CANTOPEN:
        return StoreIOError(f"{path} cannot be opened ({name}){what}: {msg}")
    if primary == _SQLITE_NOMEM:
        return StoreError(f"{path}: out of memory ({name}){what}")
    return StoreError(f"{path}: {msg}{what}")


def utc_now() -> str:
    """ISO 8601 UTC time with microseconds and a ``Z`` suffix."""
    return datetime.now(timezone.utc).isoformat(timespec="microseconds").replace("+00:00", "Z")


def default_db_path() -> Path:
    """``<user data dir>/staralign.sqlite`` (platformdirs ``user_data_dir("staralign")``)."""
    import platformdirs

    return Path(platformdirs.user_data_dir("staralign")) / "staralign.sqlite"


#: the environment variable naming the user's store (a file or a ``postgresql://`` URL)
STORE_ENV = "STARALIGN_DB"


def user_settings_path() -> Path:
    """``<user config dir>/settings.json`` (platformdirs ``user_config_dir("staralign")``):
    ``{"store": "postgresql://..."}`` names the user's store."""
    import platformdirs

    return Path(platformdirs.user_config_dir("staralign")) / "settings.json"


def _store_text(value, where: str) -> str:
    if not isinstance(value, str) or not value.strip():
        raise StoreError(f"{where}: the store must be a file name or a postgresql:// URL, "
                         f"got {value!r}")
    try:
        return check_text(value.strip(), f"{where}: the store", max_len=4096)
    except ValueError as exc:
        raise StoreError(str(exc)) from None


def user_store_setting() -> tuple[str, str] | None:
    """The user's store setting and where it comes from: ``$STARALIGN_DB``, else ``"store"``
    in :func:`user_settings_path`; ``None`` when neither is set. A settings file that is not a
    JSON object, or a store that is not one line of text, is a :class:`StoreError`."""
    env = os.environ.get(STORE_ENV)
    if env is not None and env.strip():
        return _store_text(env, f"${STORE_ENV}"), f"${STORE_ENV}"
    path = user_settings_path()
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise StoreError(f"{path}: cannot read the user settings ({exc})") from None
    try:
        doc = json.loads(text)
    except ValueError as exc:
        raise StoreError(f"{path}: not JSON ({exc})") from None
    if not isinstance(doc, dict):
        raise StoreError(f"{path}: the user settings must be a JSON object")
    if "store" not in doc:
        return None
    value = _store_text(doc["store"], str(path))
    from staralign.core.store_pg import is_pg_url
    if not is_pg_url(value):
        value = str(Path(value).expanduser())
    return value, str(path)


def set_user_store(target: str | None) -> Path:
    """Write the user's store setting (``"store"`` in :func:`user_settings_path`, other keys
    kept; atomically): a URL as it is, a file name made absolute; ``None`` removes it.
    Returns the settings file."""
    from staralign.core.files import write_text_atomic
    from staralign.core.store_pg import is_pg_url

    path = user_settings_path()
    doc: dict = {}
    if path.exists():
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise StoreError(f"{path}: cannot read the user settings ({exc}); fix or remove "
                             "the file") from None
        if not isinstance(doc, dict):
            raise StoreError(f"{path}: the user settings must be a JSON object")
    if target is None:
        doc.pop("store", None)
    else:
        value = _store_text(str(target), "the store")
        doc["store"] = value if is_pg_url(value) else str(Path(value).expanduser().resolve())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, json.dumps(doc, indent=1, sort_keys=True) + "\n")
    except OSError as exc:
        raise StoreError(f"{path}: cannot write the user settings ({exc.strerror or exc})"
                         ) from None
    return path


def stand_store(profile) -> str | None:
    """The ``"store"`` of a stand profile (:class:`staralign.core.stand.StandProfile`): a
    URL as it is, a relative file name taken from the profile's folder; ``None`` without."""
    value = getattr(profile, "store", "") if profile is not None else ""
    if not value:
        return None
    from staralign.core.store_pg import is_pg_url
    if is_pg_url(value):
        return value
    p = Path(value).expanduser()
    if not p.is_absolute() and getattr(profile, "source", None):
        p = Path(profile.source).parent / p
    return str(p)


def choose_store(db=None, profile=None) -> tuple[str | Path, str]:
    """The store a command or the GUI uses and why: ``db`` (``--db``) when given, else the
    stand profile's ``"store"``, else the user's setting (:func:`user_store_setting`), else
    :func:`default_db_path`. Returns ``(target, source)``, ``source`` one of ``"--db"``,
    ``"stand profile <file>"``, ``"$STARALIGN_DB"``, the settings file, ``"default"``."""
    if db is not None and str(db).strip():
        return db, "--db"
    stand = stand_store(profile)
    if stand:
        return stand, f"stand profile {getattr(profile, 'source', None) or profile.name}"
    user = user_store_setting()
    if user:
        return user
    return default_db_path(), "default"


def software_version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"staralign {version('staralign')}"
    except PackageNotFoundError:  # running from a source tree that was never installed
        return "unknown"


# --------------------------------------------------------------------------- records

@dataclass(frozen=True)
class Instrument:
    id: int
    kind: str
    model: str
    serial: str
    verification_due: str | None
    notes: str
    role: str | None = None  # role in a given session ("T1", "st1"), when listed per session


@dataclass(frozen=True)
class Session:
    id: int
    uuid: str
    operator: str
    stand: str
    operation: str
    started: str
    finished: str | None
    status: str  # stored status; see effective_status
    effective_status: str  # "running" turned into "interrupted" when its process is gone
    params: dict
    setup: dict
    planned_steps: int | None
    n_observations: int
    n_excluded: int
    n_results: int
    software_version: str
    host: str
    pid: int | None
    #: the process that runs (or last ran) the session: host, boot_id, pid, start (clock ticks
    #: after boot, from /proc/<pid>/stat); see :func:`runner_alive`
    runner: dict = field(default_factory=dict)
    #: why ``effective_status`` differs from ``status`` (empty when it does not)
    status_note: str = ""


@dataclass(frozen=True)
class StoredObservation:
    id: int
    session_id: int
    step: int
    type: str
    device: str
    circle: str | None
    repeat: int
    taken: str
    data: dict  # the observation as in the observation file (type, theodolite, hz_deg, ...)
    excluded: bool
    #: 0 for the first time the step was taken, 1, 2, ... for each retake after a rejection
    attempt: int = 0


@dataclass(frozen=True)
class StoredResult:
    id: int
    session_id: int
    operation: str
    src: str
    dst: str
    matrix: list  # 3x3 nested lists, M[dst <- src]
    covariance: list  # 3x3, rad^2
    covariance_axes: str  # "src" or "dst": axes of the small-rotation error
    provenance: dict  # observation ids, software version, solver, chi2...
    created: str

    def transition(self) -> Transition:
        """This result as a :class:`~staralign.core.transition.Transition`, its covariance in
        the axes it was stored in; ``provenance`` is the stored one plus ``operation`` and
        ``result_id``."""
        axes = self.dst if self.covariance_axes == "dst" else self.src
        return Transition(self.src, self.dst, self.matrix, self.covariance, axes,
                          {**self.provenance, "operation": self.operation, "result_id": self.id})


@dataclass(frozen=True)
class StoredSolution:
    id: int
    session_id: int
    created: str
    solver: str
    chi2: float | None
    dof: int | None
    summary: dict  # azimuths, vertical checks, warnings, software version...
    residuals: list  # per observation part: step, observation id, type, arcsec, normalised


@dataclass(frozen=True)
class AuditEntry:
    id: int
    at: str
    who: str
    what: str
    why: str
    session_id: int | None
    ref: dict = field(default_factory=dict)


# --------------------------------------------------------------------------- protocol

@runtime_checkable
class SessionStore(Protocol):
    """What the core and the GUI need from a store. Every write is durable when it returns."""

    def upsert_stand(self, name: str, description: str = "") -> int: ...

    def upsert_instrument(self, kind: str, model: str, serial: str, *,
                          verification_due: str | None = None, notes: str = "") -> int: ...

    def instruments(self, session_id: int | None = None) -> list[Instrument]: ...

    def create_session(self, *, operator: str, stand: str, operation: str, setup: dict,
                       params: dict | None = None, planned_steps: int | None = None,
                       instruments: Sequence[tuple[str, int]] = ()) -> int: ...

    def get_session(self, session_id: int | str) -> Session: ...

    def list_sessions(self) -> list[Session]: ...

    def set_status(self, session_id: int, status: str, *, who: str | None = None,
                   why: str = "") -> None: ...

    def claim_session(self, session_id: int, *, who: str | None = None) -> None: ...

    def add_observation(self, session_id: int, step: int, obs: dict, *, device: str,
                        taken: str | None = None) -> int: ...

    def observations(self, session_id: int, *,
                     include_excluded: bool = True) -> list[StoredObservation]: ...

    def exclude_observation(self, observation_id: int, *, who: str, why: str) -> None: ...

    def reject_observation(self, session_id: int, step: int, reason: str,
                           by: str | None = None) -> int: ...

    def restore_observation(self, session_id: int, step: int, reason: str,
                            by: str | None = None) -> int: ...

    def add_result(self, session_id: int, *, operation: str, src: str, dst: str, matrix,
                   covariance, covariance_axes: str = "src",
                   provenance: dict | None = None) -> int: ...

    def results(self, session_id: int, solution_id: int | None = None
                ) -> list[StoredResult]: ...

    def add_solution(self, session_id: int, *, solver: str, chi2: float | None,
                     dof: int | None, residuals: list, summary: dict,
                     results: Sequence[dict], frame_graph: dict | None = None
                     ) -> tuple[int, list[int]]: ...

    def solutions(self, session_id: int) -> list[StoredSolution]: ...

    def add_frame_snapshot(self, session_id: int | None, graph: dict, label: str = "") -> int: ...

    def frame_snapshots(self, session_id: int | None = None) -> list[tuple[int, str, str, dict]]:
        ...

    def audit(self, what: str, *, why: str = "", who: str | None = None,
              session_id: int | None = None, ref: dict | None = None) -> int: ...

    def audit_log(self, session_id: int | None = None) -> list[AuditEntry]: ...

    def verify(self) -> ledger.Verification:
        """Check the tamper evidence now (hash chain, heads, exclusions, schema)."""
        ...

    def require_intact(self, doing: str) -> None:
        """Raise :class:`TamperedStoreError` naming the first broken link unless intact."""
        ...

    def close(self) -> None: ...


# --------------------------------------------------------------------------- schema

_M1 = """
CREATE TABLE stands (
    id INTEGER PRIMARY KEY,
    name TEXT NOT NULL UNIQUE,
    description TEXT NOT NULL DEFAULT '',
    created TEXT NOT NULL
);
CREATE TABLE instruments (
    id INTEGER PRIMARY KEY,
    kind TEXT NOT NULL,
    model TEXT NOT NULL,
    serial TEXT NOT NULL,
    notes TEXT NOT NULL DEFAULT '',
    created TEXT NOT NULL,
    UNIQUE (kind, model, serial)
);
CREATE TABLE sessions (
    id INTEGER PRIMARY KEY,
    uuid TEXT NOT NULL UNIQUE,
    operator TEXT NOT NULL,
    stand_id INTEGER NOT NULL REFERENCES stands(id),
    operation TEXT NOT NULL,
    started TEXT NOT NULL,
    finished TEXT,
    status TEXT NOT NULL CHECK (status IN ('running', 'interrupted', 'complete')),
    params TEXT NOT NULL DEFAULT '{}',
    setup TEXT NOT NULL DEFAULT '{}',
    planned_steps INTEGER,
    software_version TEXT NOT NULL DEFAULT ''
);
CREATE TABLE session_instruments (
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    instrument_id INTEGER NOT NULL REFERENCES instruments(id),
    role TEXT NOT NULL,
    PRIMARY KEY (session_id, role)
);
CREATE TABLE observations (
    id INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    step INTEGER NOT NULL,
    type TEXT NOT NULL,
    device TEXT NOT NULL,
    circle TEXT,
    repeat INTEGER NOT NULL DEFAULT 0,
    taken TEXT NOT NULL,
    data TEXT NOT NULL,
    excluded INTEGER NOT NULL DEFAULT 0,
    UNIQUE (session_id, step)
);
CREATE TABLE results (
    id INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    operation TEXT NOT NULL,
    src TEXT NOT NULL,
    dst TEXT NOT NULL,
    matrix TEXT NOT NULL,
    covariance TEXT NOT NULL,
    covariance_axes TEXT NOT NULL DEFAULT 'src',
    provenance TEXT NOT NULL DEFAULT '{}',
    created TEXT NOT NULL
);
"""

# version 2: theodolite verification due dates, who runs a session (host/pid), frame-graph
# snapshots and the append-only audit log
_M2 = """
ALTER TABLE instruments ADD COLUMN verification_due TEXT;
ALTER TABLE sessions ADD COLUMN host TEXT NOT NULL DEFAULT '';
ALTER TABLE sessions ADD COLUMN pid INTEGER;
CREATE TABLE frame_snapshots (
    id INTEGER PRIMARY KEY,
    session_id INTEGER REFERENCES sessions(id),
    created TEXT NOT NULL,
    label TEXT NOT NULL DEFAULT '',
    graph TEXT NOT NULL
);
CREATE TABLE audit_log (
    id INTEGER PRIMARY KEY,
    at TEXT NOT NULL,
    who TEXT NOT NULL,
    what TEXT NOT NULL,
    why TEXT NOT NULL DEFAULT '',
    session_id INTEGER,
    ref TEXT NOT NULL DEFAULT '{}'
);
CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log
BEGIN SELECT RAISE(ABORT, 'audit log is append-only'); END;
CREATE TRIGGER audit_log_no_delete BEFORE DELETE ON audit_log
BEGIN SELECT RAISE(ABORT, 'audit log is append-only'); END;
CREATE INDEX observations_session ON observations(session_id, step);
CREATE INDEX results_session ON results(session_id);
"""

# version 3: solutions (one adjustment of a session: chi-square, residuals, summary), results
# linked to the solution they come from
_M3 = """
CREATE TABLE solutions (
    id INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    created TEXT NOT NULL,
    solver TEXT NOT NULL,
    chi2 REAL,
    dof INTEGER,
    summary TEXT NOT NULL DEFAULT '{}',
    residuals TEXT NOT NULL DEFAULT '[]'
);
ALTER TABLE results ADD COLUMN solution_id INTEGER REFERENCES solutions(id);
CREATE INDEX solutions_session ON solutions(session_id);
"""

# version 4: who runs a session, robustly: host, boot id, pid and the start time of that
# process (a reused pid or a reboot is not mistaken for the running scan)
_M4 = """
ALTER TABLE sessions ADD COLUMN runner TEXT NOT NULL DEFAULT '{}';
"""

# version 5: a rejected reading stays stored (excluded) and its step is taken again: each row is
# one attempt at a step (``attempt`` 0, 1, ...); at most one attempt of a step is not excluded
# (partial unique index), so a step still cannot be stored twice. SQLite cannot drop the old
# UNIQUE (session_id, step) constraint in place: the table is rebuilt, rows and ids kept.
_M5 = """
CREATE TABLE observations_v5 (
    id INTEGER PRIMARY KEY,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    step INTEGER NOT NULL,
    attempt INTEGER NOT NULL DEFAULT 0,
    type TEXT NOT NULL,
    device TEXT NOT NULL,
    circle TEXT,
    repeat INTEGER NOT NULL DEFAULT 0,
    taken TEXT NOT NULL,
    data TEXT NOT NULL,
    excluded INTEGER NOT NULL DEFAULT 0,
    UNIQUE (session_id, step, attempt)
);
INSERT INTO observations_v5 (id, session_id, step, attempt, type, device, circle, repeat, taken,
                             data, excluded)
    SELECT id, session_id, step, 0, type, device, circle, repeat, taken, data, excluded
    FROM observations;
DROP TABLE observations;
ALTER TABLE observations_v5 RENAME TO observations;
CREATE INDEX observations_session ON observations(session_id, step);
CREATE UNIQUE INDEX observations_live_step ON observations(session_id, step) WHERE NOT excluded;
"""

# version 6: tamper evidence. Each row of the tables in ledger.CHAINED carries chain_prev and
# chain_hash (SHA-256 over the canonical JSON of its permanent columns and the previous row's
# hash); chain_heads records each table's row count and last hash. Rows stored before are
# chained by the migration (their excluded flags recorded in a 'store.chain' audit entry).
# Triggers make the chained columns permanent once sealed and refuse deleting rows.
def _m6_triggers(tables=ledger.CHAINED_6) -> str:
    out = []
    for t in tables:
        cols = ledger.CHAINED[t]
        if t == "audit_log":
            continue  # audit_log_no_delete exists since version 2
        out.append(f"CREATE TRIGGER {t}_no_delete BEFORE DELETE ON {t}\n"
                   f"BEGIN SELECT RAISE(ABORT, '{t}: stored rows are permanent'); END;")
        of = ", ".join([*cols, "chain_prev", "chain_hash"])
        out.append(f"CREATE TRIGGER {t}_sealed BEFORE UPDATE OF {of} ON {t}\n"
                   "WHEN OLD.chain_hash IS NOT NULL\n"
                   f"BEGIN SELECT RAISE(ABORT, '{t}: a stored row cannot be changed'); END;")
    if "audit_log" in tables:
        out.append("CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log\n"
                   "WHEN OLD.chain_hash IS NOT NULL\n"
                   "BEGIN SELECT RAISE(ABORT, 'audit log is append-only'); END;")
    return "\n".join(out)


def _migrate_6(conn: sqlite3.Connection) -> None:
    for t in ledger.CHAINED_6:
        conn.execute(f"ALTER TABLE {t} ADD COLUMN chain_prev TEXT")
        conn.execute(f"ALTER TABLE {t} ADD COLUMN chain_hash TEXT")
    conn.execute("CREATE TABLE chain_heads (tbl TEXT PRIMARY KEY, n INTEGER NOT NULL, "
                 "head TEXT NOT NULL)")
    conn.execute("DROP TRIGGER audit_log_no_update")
    if any(conn.execute(f"SELECT 1 FROM {t} LIMIT 1").fetchone() for t in ledger.CHAINED_6):
        excluded = [r[0] for r in conn.execute(
            "SELECT id FROM observations WHERE excluded ORDER BY id")]
        upto = conn.execute("SELECT COALESCE(MAX(id), 0) FROM observations").fetchone()[0]
        conn.execute("INSERT INTO audit_log (at, who, what, why, session_id, ref) "
                     "VALUES (?, ?, 'store.chain', ?, NULL, ?)",
                     (utc_now(), _user(), "hash chain computed for the rows stored before "
                      "schema 6", _json({"from_schema": 5, "observations_upto": upto,
                                         "excluded": excluded})))
    for t in ledger.CHAINED_6:
        for (rid,) in conn.execute(f"SELECT id FROM {t} ORDER BY id").fetchall():
            _seal(conn, t, rid)
    for stmt in _split_sql(_m6_triggers()):
        conn.execute(stmt)


# version 7: calibration certificates (core/certificate.py). A certificate record (its unique
# number, the session, who issued it, the customer / programme / spacecraft, procedure and
# requirement set in ``metadata``) and, on approval, the signed canonical document with its
# SHA-256, the Ed25519 signature and the signer's public key (never a private key). Both tables
# are chained like the others (ledger.CHAINED), permanent once stored. The roles (check,
# approval) and the environmental conditions are audit entries.
_M7_TABLES = """
CREATE TABLE certificates (
    id INTEGER PRIMARY KEY,
    number TEXT NOT NULL UNIQUE,
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    created TEXT NOT NULL,
    who TEXT NOT NULL,
    metadata TEXT NOT NULL DEFAULT '{}',
    chain_prev TEXT,
    chain_hash TEXT
);
CREATE TABLE signatures (
    id INTEGER PRIMARY KEY,
    certificate_id INTEGER NOT NULL REFERENCES certificates(id),
    session_id INTEGER NOT NULL REFERENCES sessions(id),
    created TEXT NOT NULL,
    signer TEXT NOT NULL,
    document TEXT NOT NULL,
    sha256 TEXT NOT NULL,
    signature TEXT NOT NULL,
    public_key TEXT NOT NULL,
    chain_prev TEXT,
    chain_hash TEXT
);
CREATE INDEX certificates_session ON certificates(session_id);
CREATE INDEX signatures_certificate ON signatures(certificate_id);
"""


def _migrate_7(conn: sqlite3.Connection) -> None:
    for stmt in _split_sql(_M7_TABLES + _m6_triggers(("certificates", "signatures"))):
        conn.execute(stmt)


def _session_extra(conn, session_id: int) -> dict:
    """Derived content hashed with a session: the instruments it was recorded with."""
    rows = conn.execute("SELECT role, instrument_id FROM session_instruments "
                        "WHERE session_id = ? ORDER BY role", (session_id,)).fetchall()
    return {"instruments": [[r[0], r[1]] for r in rows]}


def _seal(conn, table: str, rid: int) -> str:
    """Chain row ``rid`` of ``table`` (just inserted, in the caller's transaction) to the
    table's head; returns its hash."""
    head = conn.execute("SELECT n, head FROM chain_heads WHERE tbl = ?", (table,)).fetchone()
    n, prev = head if head else (0, ledger.GENESIS)
    cols = list(ledger.CHAINED[table])
    row = conn.execute(f"SELECT {', '.join(cols)} FROM {table} WHERE id = ?",
                       (rid,)).fetchone()
    extra = _session_extra(conn, rid) if table == "sessions" else None
    content = ledger.canonical_row(table, dict(zip(cols, row, strict=True)), extra)
    h = ledger.link_hash(table, prev, content)
    conn.execute(f"UPDATE {table} SET chain_prev = ?, chain_hash = ? WHERE id = ?",
                 (prev, h, rid))
    conn.execute("INSERT INTO chain_heads (tbl, n, head) VALUES (?, ?, ?) ON CONFLICT(tbl) "
                 "DO UPDATE SET n = excluded.n, head = excluded.head", (table, n + 1, h))
    return h


#: longest reason accepted for rejecting or restoring a reading (characters)
MAX_REASON_CHARS = 500

#: migrations in order; migration i takes the schema from version i to version i + 1 (an SQL
#: script, or a function run inside the migration's transaction)
MIGRATIONS: list = [_M1, _M2, _M3, _M4, _M5, _migrate_6, _migrate_7]
SCHEMA_VERSION = len(MIGRATIONS)


def _apply_migrations(conn: sqlite3.Connection, upto: int | None = None) -> int:
    """Apply pending migrations (each in its own transaction). Returns the final version."""
    target = SCHEMA_VERSION if upto is None else upto
    version = conn.execute("PRAGMA user_version").fetchone()[0]
    while version < target:
        script = MIGRATIONS[version]
        conn.execute("BEGIN IMMEDIATE")
        try:
            # re-read inside the write lock: another process may have migrated meanwhile
            current = conn.execute("PRAGMA user_version").fetchone()[0]
            if current != version:
                conn.execute("ROLLBACK")
                version = current
                continue
            if callable(script):
                script(conn)
            else:
                for stmt in _split_sql(script):
                    conn.execute(stmt)
            conn.execute(f"PRAGMA application_id = {APPLICATION_ID}")
            conn.execute(f"PRAGMA user_version = {version + 1}")
            conn.execute("COMMIT")
        except BaseException:
            if conn.in_transaction:
                conn.execute("ROLLBACK")
            raise
        version += 1
    return version


def _split_sql(script: str) -> list[str]:
    """Split a migration script into statements (triggers keep their inner ``;``)."""
    out: list[str] = []
    buf = ""
    for line in script.splitlines(keepends=True):
        buf += line
        if sqlite3.complete_statement(buf):
            if buf.strip():
                out.append(buf.strip())
            buf = ""
    if buf.strip():
        out.append(buf.strip())
    return out


# --------------------------------------------------------------------------- file checks

def inspect_file(path: str | os.PathLike) -> str:
    """Check an existing file without writing to it.

    Returns ``"new"`` (missing or empty file, or an empty SQLite database: safe to initialise)
    or ``"store"`` (a StarAlign store that passed ``quick_check``). Raises
    :class:`ForeignDatabaseError` or :class:`CorruptDatabaseError` otherwise.
    """
    p = Path(path)
    if not p.exists():
        return "new"
    if p.is_dir():
        raise ForeignDatabaseError(f"{p} is a directory, not a StarAlign database file")
    size = p.stat().st_size
    if size == 0:
        return "new"
    with open(p, "rb") as fh:
        head = fh.read(100)
    if not head.startswith(SQLITE_MAGIC[:15]):
        raise ForeignDatabaseError(
            f"{p} is not a StarAlign database (not an SQLite file); it was left untouched. "
            "Choose another file with --db.")
    if len(head) < 100 or head[15:16] != b"\x00":
        raise CorruptDatabaseError(f"{p} is damaged: SQLite header truncated ({size} bytes)")
    page_size = struct.unpack(">H", head[16:18])[0]
    page_size = 65536 if page_size == 1 else page_size
    if page_size < 512 or page_size & (page_size - 1):
        raise CorruptDatabaseError(f"{p} is damaged: invalid SQLite page size {page_size}")
    change_counter, n_pages = struct.unpack(">II", head[24:32])
    valid_for = struct.unpack(">I", head[92:96])[0]
    app_id = struct.unpack(">I", head[68:72])[0]
    if app_id not in (0, APPLICATION_ID):
        raise ForeignDatabaseError(
            f"{p} is an SQLite database of another application (application_id "
            f"0x{app_id:08x}), not a StarAlign store; it was left untouched.")
    wal = Path(str(p) + "-wal")
    if not (wal.exists() and wal.stat().st_size > 0):
        # the main file's header is current only when no write-ahead log is pending
        if size % page_size:
            raise CorruptDatabaseError(
                f"{p} is damaged: size {size} is not a multiple of its page size {page_size} "
                "(truncated or partly overwritten); it was left untouched.")
        if valid_for == change_counter and n_pages and size < n_pages * page_size:
            raise CorruptDatabaseError(
                f"{p} is damaged: truncated to {size} bytes, its header says "
                f"{n_pages * page_size}; it was left untouched.")
    with _readonly_view(p, ours=app_id == APPLICATION_ID, size=size) as conn:
        try:
            conn.execute("PRAGMA busy_timeout = 10000")
            app_id = conn.execute("PRAGMA application_id").fetchone()[0]
            user_version = conn.execute("PRAGMA user_version").fetchone()[0]
            tables = [r[0] for r in conn.execute(
                "SELECT name FROM sqlite_master WHERE type = 'table'")]
            if app_id not in (0, APPLICATION_ID) or (app_id == 0 and (tables or user_version)):
                what = (f"application_id 0x{app_id:08x}" if app_id else
                        "tables: " + ", ".join(sorted(tables)[:5]))
                raise ForeignDatabaseError(
                    f"{p} is an SQLite database of another application ({what}), not a "
                    "StarAlign store; it was left untouched.")
            rows = conn.execute("PRAGMA quick_check").fetchall()
        except sqlite3.DatabaseError as exc:
            code = getattr(exc, "sqlite_errorcode", None)
            if isinstance(code, int) and code & 0xFF not in (_SQLITE_CORRUPT, _SQLITE_NOTADB,
                                                             _SQLITE_ERROR):
                raise storage_error(exc, p, "checking it") from None  # full, busy, I/O...
            raise CorruptDatabaseError(
                f"{p} is damaged ({exc}); it was left untouched.") from None
        if rows != [("ok",)]:
            first = "; ".join(str(r[0]) for r in rows[:3])
            raise CorruptDatabaseError(
                f"{p} is damaged (quick_check: {first}); it was left untouched.")
    return "new" if app_id == 0 else "store"


#: an SQLite file without our application_id in its header and with a pending write-ahead log
#: is copied (with its log) to a temporary directory to be read; above this size it is refused
_MAX_FOREIGN_COPY = 64 * 1024 * 1024


@contextmanager
def _readonly_view(p: Path, *, ours: bool, size: int):
    """A read-only connection that shows the committed content of ``p`` without writing to
    ``p`` or creating anything next to it (for a file that is not known to be ours).

    - header says StarAlign (``ours``): ``mode=ro`` on the file itself; SQLite may create the
      ``-shm`` index of *our* write-ahead log, never writes the database;
    - otherwise, no pending ``-wal``: ``immutable=1`` (no locks, no journal, no side files);
    - otherwise (e.g. a store whose first commit is still only in its log, or a foreign WAL
      database): the file and its log are copied to a temporary directory and read there.
    """
    wal = Path(str(p) + "-wal")
    tmp = None
    try:
        if ours and read_only_reason(p) and _pending_wal(p):
            # our store on read-only media with a log pending: read both without writing
            conn = _connect_read_only(p)
            try:
                yield conn
            finally:
                conn.close()
            return
        if ours and not read_only_reason(p):
            uri = Path(os.path.abspath(p)).as_uri() + "?mode=ro"
        elif not (wal.exists() and wal.stat().st_size > 0):
            uri = Path(os.path.abspath(p)).as_uri() + "?mode=ro&immutable=1"
        else:
            if size + wal.stat().st_size > _MAX_FOREIGN_COPY:
                raise ForeignDatabaseError(
                    f"{p} is an SQLite database without the StarAlign application id (and a "
                    "pending write-ahead log), not a StarAlign store; it was left untouched.")
            tmp = tempfile.TemporaryDirectory(prefix="staralign-inspect-")
            copy = Path(tmp.name) / "db.sqlite"
            shutil.copyfile(p, copy)
            shutil.copyfile(wal, Path(str(copy) + "-wal"))
            uri = copy.as_uri()
        try:
            conn = sqlite3.connect(uri, uri=True, timeout=10.0)
        except sqlite3.Error as exc:
            raise storage_error(exc, p, "opening it") from None
        try:
            yield conn
        finally:
            conn.close()
    finally:
        if tmp is not None:
            tmp.cleanup()


def store_exists(target: str | os.PathLike) -> bool:
    """Whether ``target`` names an existing store: a SQLite file that exists, or any
    ``postgresql://`` URL (a server is asked only when the store is opened)."""
    from staralign.core.store_pg import is_pg_url
    return is_pg_url(target) or os.path.exists(target)


def open_store(path: str | os.PathLike | None = None, *, create: bool = True,
               read_only: bool | None = None) -> SqliteStore:
    """Open (and migrate) the store at ``path`` (default :func:`default_db_path`) and verify
    its hash chain (:attr:`SqliteStore.integrity`; reading is allowed from an altered store,
    :meth:`SqliteStore.require_intact` refuses).

    ``read_only``: ``True`` never writes the file (an older schema is migrated in memory);
    ``None`` (default) opens read-only when the file cannot be written
    (:func:`read_only_reason`), so an archive on read-only media can be listed, exported and
    reported; ``False`` insists on writing.

    Raises :class:`StoreError` subclasses with a one-line message for foreign, damaged or
    too-new files, a full disk, a read-only store that must be written or created, and when
    ``create`` is false and the file does not exist.
    """
    if path is not None and str(path).startswith(("postgresql:", "postgres:")):
        # a facility's shared store (issue 18): core/store_pg.py, same interface
        from staralign.core.store_pg import open_pg_store

        return open_pg_store(path, create=create, read_only=read_only)
    p = Path(path) if path is not None else default_db_path()
    try:
        kind = inspect_file(p)
    except (OSError, sqlite3.Error) as exc:
        raise storage_error(exc, p, "checking it") from None
    if kind == "new" and not create:
        raise StoreError(f"no StarAlign database at {p}")
    if kind == "new":
        try:
            p.parent.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise storage_error(exc, p, "creating its folder") from None
    why = read_only_reason(p)
    err = StoreFullError if why == "the disk is full" else StoreReadOnlyError
    if kind == "new" and why:
        raise err(f"cannot create a store at {p}: {why}")
    if read_only is False and why:
        raise err(f"{p} cannot be written: {why}")
    if read_only:
        why = why or "opened read-only"
    store = SqliteStore(p, read_only=why if read_only is not False else "")
    _ = store.integrity
    return store


# --------------------------------------------------------------------------- sqlite store

def _json(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, allow_nan=False, separators=(",", ":"))


def _pid_alive(pid: int | None) -> bool:
    if not pid or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    except OverflowError:
        return False
    state = _proc_stat(pid)
    return state is None or state[0] not in ("Z", "X")  # a zombie is not running


def _proc_stat(pid: int) -> tuple[str, str] | None:
    """``(state, starttime)`` of a process from ``/proc/<pid>/stat`` (None if unavailable)."""
    try:
        with open(f"/proc/{int(pid)}/stat", encoding="ascii", errors="replace") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        return fields[0], fields[19]  # fields 3 and 22 of proc(5)
    except (OSError, IndexError, ValueError):
        return None


def _boot_id() -> str:
    try:
        with open("/proc/sys/kernel/random/boot_id", encoding="ascii") as fh:
            return fh.read().strip()
    except OSError:
        return ""


def process_identity(pid: int | None = None) -> dict:
    """What identifies a running process beyond its pid: host, boot id, pid, start time."""
    pid = os.getpid() if pid is None else int(pid)
    st = _proc_stat(pid)
    return {"host": socket.gethostname(), "boot_id": _boot_id(), "pid": pid,
            "start": st[1] if st else ""}


def runner_alive(runner: dict, host: str = "", pid: int | None = None) -> tuple[bool, str]:
    """Is the process recorded as running a session still running? ``(alive, why)``.

    With a full identity (schema 4): alive only if it is this machine since the same boot
    (same boot id), the pid exists and is not a zombie, and its start time is the recorded
    one, so neither a reboot nor a reused pid looks like the scan still running. A process on
    *another* host cannot be running the session in this file: a WAL database is only ever
    shared between processes of one host (SQLite's WAL needs shared memory; it does not work
    over a network file system), so the file was copied or moved here. Sessions recorded
    before schema 4 (host and pid only) fall back to the pid check on this host.
    """
    me = process_identity()
    r_host = runner.get("host", host) if runner else host
    r_pid = runner.get("pid", pid) if runner else pid
    if runner and runner.get("boot_id") and me["boot_id"]:
        if runner["boot_id"] != me["boot_id"]:
            if r_host != me["host"]:
                return False, (f"recorded by process {r_pid} on host {r_host}; a WAL database "
                               "is not shared between hosts, so it is not running here")
            return False, f"process {r_pid} ran before this machine was restarted"
        if not _pid_alive(r_pid):
            return False, f"process {r_pid} has ended"
        st = _proc_stat(r_pid)
        if runner.get("start") and st is not None and st[1] != runner["start"]:
            return False, f"process {r_pid} has ended (its pid now belongs to another process)"
        return True, ""
    if r_host and r_host != me["host"]:
        return True, f"recorded by process {r_pid} on host {r_host}: cannot be checked here"
    if not _pid_alive(r_pid):
        return False, f"process {r_pid} has ended"
    return True, ""


def _matrix3(m, name: str) -> list:
    rows = [[float(x) for x in row] for row in m]
    if len(rows) != 3 or any(len(r) != 3 for r in rows):
        raise ValueError(f"{name} must be 3x3")
    if not all(math.isfinite(x) for r in rows for x in r):
        raise ValueError(f"{name} has non-finite entries")
    return rows


# --------------------------------------------------------------------------- verification

_EXPECTED_SCHEMA: dict | None = None


def _schema_of(conn) -> dict:
    """``{(type, name): (table, description)}`` of every table, index and trigger; a table is
    described by its columns (``PRAGMA table_info``), the others by their SQL."""
    out = {}
    for typ, name, tbl, sql in conn.execute(
            "SELECT type, name, tbl_name, sql FROM sqlite_master "
            "WHERE name NOT LIKE 'sqlite_%' ORDER BY type, name").fetchall():
        if typ == "table":
            desc = tuple(tuple(r[1:]) for r in conn.execute(f'PRAGMA table_info("{name}")'))
        else:
            desc = " ".join((sql or "").split())
        out[(typ, name)] = (tbl, desc)
    return out


def expected_schema() -> dict:
    """The schema a store of :data:`SCHEMA_VERSION` has (built once, in memory)."""
    global _EXPECTED_SCHEMA
    if _EXPECTED_SCHEMA is None:
        mem = sqlite3.connect(":memory:", isolation_level=None)
        try:
            _apply_migrations(mem)
            _EXPECTED_SCHEMA = _schema_of(mem)
        finally:
            mem.close()
    return _EXPECTED_SCHEMA


def _schema_problems(conn) -> list[ledger.Problem]:
    want, have = expected_schema(), _schema_of(conn)
    out = []
    for (typ, name), (tbl, desc) in want.items():
        if (typ, name) not in have:
            what = (f"trigger {name} is missing (dropped): {tbl} rows are no longer protected"
                    if typ == "trigger" else f"{typ} {name} is missing (dropped)")
            out.append(ledger.Problem("schema", None, what))
        elif have[(typ, name)] != (tbl, desc):
            out.append(ledger.Problem("schema", None, f"{typ} {name} differs from the one "
                                      "StarAlign creates (altered)"))
    for typ, name in have:
        if (typ, name) not in want:
            out.append(ledger.Problem("schema", None, f"{typ} {name} is not part of a "
                                      "StarAlign store (added outside StarAlign)"))
    return out


def _verify(conn, path) -> ledger.Verification:
    v = ledger.Verification()
    if conn.execute("PRAGMA user_version").fetchone()[0] < 6:
        v.chained = False
        return v

    def short(exc) -> str:
        return " ".join(str(exc).split())
    try:
        heads = {r[0]: (r[1], r[2]) for r in conn.execute("SELECT tbl, n, head FROM chain_heads")}
    except sqlite3.Error as exc:
        v.problems.append(ledger.Problem("chain_heads", None, f"cannot be read ({short(exc)})"))
        heads = {}
    for t, cols in ledger.CHAINED.items():
        names = [*cols, "chain_prev", "chain_hash"]
        extra_of = None
        try:
            if t == "sessions":
                inst: dict[int, list] = {}
                for sid, role, iid in conn.execute(
                        "SELECT session_id, role, instrument_id FROM session_instruments "
                        "ORDER BY session_id, role"):
                    inst.setdefault(sid, []).append([role, iid])

                def extra_of(r, inst=inst):
                    return {"instruments": inst.get(r["id"], [])}
            cur = conn.execute(f"SELECT {', '.join(names)} FROM {t} ORDER BY id")
            rows = (dict(zip(names, r, strict=True)) for r in cur)
            session_of = ((lambda r: r["id"]) if t == "sessions" else
                          (lambda r: r.get("session_id")) if "session_id" in cols else None)
            problems, n, last = ledger.check_table(t, rows, heads.get(t), extra_of, session_of)
        except sqlite3.Error as exc:
            v.problems.append(ledger.Problem(t, None, f"cannot be read ({short(exc)})"))
            continue
        v.problems += problems
        v.rows[t] = n
        v.heads[t] = last
    try:
        obs = conn.execute("SELECT id, session_id, excluded FROM observations ORDER BY id")
        audit = []
        for what, ref in conn.execute("SELECT what, ref FROM audit_log ORDER BY id"):
            try:
                audit.append((what, json.loads(ref)))
            except (TypeError, ValueError):
                audit.append((what, {}))
        v.problems += ledger.check_exclusions(obs, audit)
    except sqlite3.Error as exc:
        v.problems.append(ledger.Problem("observations", None, f"cannot be read ({short(exc)})"))
    v.problems += _schema_problems(conn)
    return v


# --------------------------------------------------------------------------- read-only access

def read_only_reason(path: str | os.PathLike) -> str:
    """Why the store at ``path`` cannot be written (``""`` when it can): its file system is
    mounted read-only, the disk is full (SQLite could not even create the shared-memory
    index it needs to read), the file or its folder is not writable. (For root only a
    read-only mount counts: permissions do not stop root.)"""
    p = Path(path)
    folder = p.parent if str(p.parent) else Path(".")
    try:
        if os.statvfs(folder).f_flag & os.ST_RDONLY:
            return "its file system is mounted read-only"
    except OSError:
        pass
    if _no_space(folder):
        return "the disk is full"
    if p.exists() and not os.access(p, os.W_OK):
        return "the file is not writable"
    if not os.access(folder, os.W_OK | os.X_OK):
        return "its folder is not writable"
    for side in ("-wal", "-shm"):
        q = Path(str(p) + side)
        if q.exists() and not os.access(q, os.W_OK):
            return f"its {side[1:]} file is not writable"
    return ""


def _pending_wal(p: Path) -> bool:
    wal = Path(str(p) + "-wal")
    try:
        return wal.exists() and wal.stat().st_size > 0
    except OSError:
        return False


def _connect_read_only(p: Path) -> sqlite3.Connection:
    """A connection that reads ``p`` and never writes it nor creates anything next to it
    when it cannot: ``mode=ro`` when SQLite can open it so (it may need the ``-shm`` index of
    the write-ahead log), else ``immutable=1`` (nothing pending in a ``-wal``), else a copy
    of the file and its log in memory."""
    base = Path(os.path.abspath(p)).as_uri()
    try:
        conn = sqlite3.connect(base + "?mode=ro", uri=True, timeout=10.0, isolation_level=None)
        try:
            conn.execute("PRAGMA busy_timeout = 10000")
            conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
            return conn
        except sqlite3.Error:
            conn.close()
    except sqlite3.Error:
        pass
    if not _pending_wal(p):
        conn = sqlite3.connect(base + "?mode=ro&immutable=1", uri=True, isolation_level=None)
        conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
        return conn
    with tempfile.TemporaryDirectory(prefix="staralign-ro-") as d:
        copy = Path(d) / "db.sqlite"
        shutil.copyfile(p, copy)
        shutil.copyfile(str(p) + "-wal", str(copy) + "-wal")
        src = sqlite3.connect(str(copy), isolation_level=None)
        mem = sqlite3.connect(":memory:", isolation_level=None)
        try:
            src.backup(mem)
        finally:
            src.close()
    return mem


def _guarded(store, doing: str, fn):
    try:
        return fn()
    except StoreError:
        raise
    except (sqlite3.Error, OSError) as exc:
        raise storage_error(exc, store.path, doing) from None


class SqliteStore:
    """The embedded :class:`SessionStore` (use :func:`open_store`, which checks the file).

    ``read_only`` (a reason, e.g. ``"its file system is mounted read-only"``): the file is
    read without ever being written (see :func:`_connect_read_only`); every write method
    raises :class:`StoreReadOnlyError`. A read-only store of an older schema is migrated in
    a copy in memory, so it reads like a current one.

    Every ``sqlite3`` or ``OSError`` fault of a public method comes out as a
    :class:`StoreError` subclass naming the file and the cause (:func:`storage_error`).
    """

    def __init__(self, path: str | os.PathLike, *, read_only: str = ""):
        self.path = Path(path)
        self.read_only = read_only
        #: the schema version of the file as found (before any migration)
        self.stored_schema_version = 0
        self._conn = None
        try:
            if read_only:
                self._conn = _connect_read_only(self.path)
                version = self._conn.execute("PRAGMA user_version").fetchone()[0]
                self._check_version(version)
                self.stored_schema_version = version
                if version < SCHEMA_VERSION:
                    mem = sqlite3.connect(":memory:", isolation_level=None)
                    self._conn.backup(mem)
                    self._conn.close()
                    self._conn = mem
                    _apply_migrations(self._conn)
                self._conn.execute("PRAGMA query_only = ON")
            else:
                self._conn = sqlite3.connect(str(self.path), timeout=30.0,
                                             isolation_level=None)
                self._conn.execute("PRAGMA busy_timeout = 30000")
                mode = self._conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
                if mode.lower() != "wal":
                    raise StoreError(f"{self.path}: cannot use WAL journal (got {mode})")
                self._conn.execute("PRAGMA synchronous = FULL")
                self._conn.execute("PRAGMA foreign_keys = ON")
                version = self._conn.execute("PRAGMA user_version").fetchone()[0]
                self._check_version(version)
                self.stored_schema_version = version
                _apply_migrations(self._conn)
        except (sqlite3.Error, OSError, StoreError) as exc:
            if self._conn is not None:
                try:
                    self._conn.close()
                except sqlite3.Error:
                    pass
            raise storage_error(exc, self.path, "opening it") from None
        self._host = socket.gethostname()
        self._integrity: ledger.Verification | None = None

    def _check_version(self, version: int) -> None:
        if version > SCHEMA_VERSION:
            raise SchemaTooNewError(
                f"{self.path} has schema version {version}, this StarAlign knows up to "
                f"{SCHEMA_VERSION}; use a newer StarAlign")

    # -- helpers
    @property
    def schema_version(self) -> int:
        return self._conn.execute("PRAGMA user_version").fetchone()[0]

    def _tx(self, fn: Callable[[sqlite3.Connection], Any]) -> Any:
        """Run ``fn`` in one write transaction; committed (durably) when this returns."""
        if self.read_only == "the disk is full":
            raise StoreFullError(f"{self.path}: the disk is full; nothing can be stored until "
                                 "there is room (everything stored before is kept)")
        if self.read_only:
            raise StoreReadOnlyError(
                f"{self.path} is read-only ({self.read_only}): it can be listed, exported, "
                "reported and verified, not written")
        c = self._conn
        c.execute("BEGIN IMMEDIATE")
        try:
            out = fn(c)
            c.execute("COMMIT")
        except BaseException:
            if c.in_transaction:
                try:
                    c.execute("ROLLBACK")
                except sqlite3.Error:  # e.g. SQLite rolled back itself on a full disk
                    pass
            raise
        return out

    @staticmethod
    def _insert(c, table: str, values: dict, *, seal: bool = True) -> int:
        """INSERT one row and (for a chained table) chain it; returns its id."""
        cols = list(values)
        c.execute(f"INSERT INTO {table} ({', '.join(cols)}) VALUES "
                  f"({', '.join('?' * len(cols))})", [values[k] for k in cols])
        rid = c.execute("SELECT last_insert_rowid()").fetchone()[0]
        if seal and table in ledger.CHAINED:
            _seal(c, table, rid)
        return rid

    @classmethod
    def _audit_row(cls, c, what, why, who, session_id, ref):
        return cls._insert(c, "audit_log", {"at": utc_now(), "who": who or _user(),
                                            "what": what, "why": why,
                                            "session_id": session_id,
                                            "ref": _json(ref or {})})

    # -- tamper evidence
    def verify(self) -> ledger.Verification:
        """Check the whole store now: the schema (tables, indexes, triggers) against the
        expected one, every chained table's hash chain and head, and every observation's
        excluded flag against the audit log. Never raises for what it finds. All of it is
        read in one read transaction (one snapshot), so a scan writing meanwhile from
        another process is never mistaken for an alteration."""
        def run():
            c = self._conn
            own = not c.in_transaction
            if own:
                c.execute("BEGIN")
            try:
                return _verify(c, self.path)
            finally:
                if own and c.in_transaction:
                    c.execute("ROLLBACK")
        return _guarded(self, "verifying it", run)

    @property
    def integrity(self) -> ledger.Verification:
        """The verification made when the store was opened (made now if it was not)."""
        if self._integrity is None:
            self._integrity = self.verify()
        return self._integrity

    def require_intact(self, doing: str) -> None:
        """Raise :class:`TamperedStoreError` (naming the first broken link) unless the store
        verifies now; ``doing`` says what is refused (``"export session 3"``)."""
        v = self.verify()
        self._integrity = v
        if not v.ok:
            raise TamperedStoreError(
                f"{self.path} was altered outside StarAlign, refusing to {doing}: "
                f"{v.summary()}; `staralign verify {self.path}` lists every problem",
                v.problems)

    # -- stands and instruments
    def upsert_stand(self, name: str, description: str = "") -> int:
        def fn(c):
            row = c.execute("SELECT id FROM stands WHERE name = ?", (name,)).fetchone()
            if row:
                return row[0]
            return self._insert(c, "stands", {"name": name, "description": description,
                                              "created": utc_now()})
        return self._tx(fn)

    def upsert_instrument(self, kind: str, model: str, serial: str, *,
                          verification_due: str | None = None, notes: str = "") -> int:
        def fn(c):
            row = c.execute("SELECT id, verification_due FROM instruments "
                            "WHERE kind = ? AND model = ? AND serial = ?",
                            (kind, model, serial)).fetchone()
            if row:
                if verification_due is not None and row[1] != verification_due:
                    c.execute("UPDATE instruments SET verification_due = ? WHERE id = ?",
                              (verification_due, row[0]))
                    self._audit_row(c, "instrument.verification_due",
                                    f"{row[1]} -> {verification_due}", None, None,
                                    {"instrument": row[0]})
                return row[0]
            return self._insert(c, "instruments", {
                "kind": kind, "model": model, "serial": serial, "notes": notes,
                "created": utc_now(), "verification_due": verification_due})
        return self._tx(fn)

    def instruments(self, session_id: int | None = None) -> list[Instrument]:
        if session_id is None:
            rows = self._conn.execute(
                "SELECT id, kind, model, serial, verification_due, notes, NULL "
                "FROM instruments ORDER BY id").fetchall()
        else:
            rows = self._conn.execute(
                "SELECT i.id, i.kind, i.model, i.serial, i.verification_due, i.notes, si.role "
                "FROM session_instruments si JOIN instruments i ON i.id = si.instrument_id "
                "WHERE si.session_id = ? ORDER BY si.role", (session_id,)).fetchall()
        return [Instrument(*r) for r in rows]

    # -- sessions
    def create_session(self, *, operator: str, stand: str, operation: str, setup: dict,
                       params: dict | None = None, planned_steps: int | None = None,
                       instruments: Sequence[tuple[str, int]] = ()) -> int:
        import uuid as _uuid

        stand_id = self.upsert_stand(stand)

        def fn(c):
            sid = self._insert(c, "sessions", {
                "uuid": str(_uuid.uuid4()), "operator": operator, "stand_id": stand_id,
                "operation": operation, "started": utc_now(), "status": "running",
                "params": _json(params or {}), "setup": _json(setup),
                "planned_steps": planned_steps, "software_version": software_version(),
                "host": self._host, "pid": os.getpid(), "runner": _json(process_identity())},
                seal=False)
            for role, inst_id in instruments:
                c.execute("INSERT INTO session_instruments (session_id, instrument_id, role) "
                          "VALUES (?, ?, ?)", (sid, inst_id, role))
            _seal(c, "sessions", sid)
            self._audit_row(c, "session.create", "", operator, sid,
                            {"operation": operation, "stand": stand})
            return sid
        return self._tx(fn)

    _SESSION_SQL = (
        "SELECT s.id, s.uuid, s.operator, st.name, s.operation, s.started, s.finished, "
        "s.status, s.params, s.setup, s.planned_steps, s.software_version, s.host, s.pid, "
        "s.runner, "
        "(SELECT COUNT(*) FROM observations o WHERE o.session_id = s.id), "
        "(SELECT COUNT(*) FROM observations o WHERE o.session_id = s.id AND o.excluded), "
        "(SELECT COUNT(*) FROM results r WHERE r.session_id = s.id) "
        "FROM sessions s JOIN stands st ON st.id = s.stand_id ")

    def _session(self, r) -> Session:
        (sid, uuid, operator, stand, operation, started, finished, status, params, setup,
         planned, version, host, pid, runner, n_obs, n_exc, n_res) = r
        eff, note = status, ""
        runner = json.loads(runner or "{}")
        if status == "running":
            alive, note = runner_alive(runner, host, pid)
            if not alive:
                eff = "interrupted"
        return Session(sid, uuid, operator, stand, operation, started, finished, status, eff,
                       json.loads(params), json.loads(setup), planned, n_obs, n_exc, n_res,
                       version, host, pid, runner, note)

    def get_session(self, session_id: int | str) -> Session:
        """The session of id ``session_id``, or, when no session has that id (or it is not a
        number), the one session whose uuid begins with it (a uuid's prefix may be all
        digits: 2% of 8-character ones are)."""
        key = str(session_id).strip()
        r = None
        if key.isdigit():
            r = self._conn.execute(self._SESSION_SQL + "WHERE s.id = ?", (int(key),)).fetchone()
        if r is None and key and "%" not in key and "_" not in key:
            rows = self._conn.execute(self._SESSION_SQL + "WHERE s.uuid LIKE ?",
                                      (key + "%",)).fetchall()
            if len(rows) > 1:
                raise SessionNotFoundError(f"session {key!r} is ambiguous ({len(rows)} match)")
            r = rows[0] if rows else None
        if r is None:
            raise SessionNotFoundError(f"no session {key!r} in {self.path}")
        return self._session(r)

    def list_sessions(self) -> list[Session]:
        rows = self._conn.execute(self._SESSION_SQL + "ORDER BY s.id").fetchall()
        return [self._session(r) for r in rows]

    # -- reading live (another process or stand writing the same store)
    def changes(self) -> tuple[int, int]:
        """``(newest audit entry id, newest observation id)``: changes whenever anything is
        stored (every write method but :meth:`add_observation` writes an audit entry)."""
        r = self._conn.execute("SELECT (SELECT COALESCE(MAX(id), 0) FROM audit_log), "
                               "(SELECT COALESCE(MAX(id), 0) FROM observations)").fetchone()
        return int(r[0]), int(r[1])

    def live_sessions(self) -> set[int]:
        """Sessions stored as running whose runner is alive now (:func:`runner_alive`)."""
        rows = self._conn.execute("SELECT id, host, pid, runner FROM sessions "
                                  "WHERE status = 'running'").fetchall()
        return {r[0] for r in rows if runner_alive(json.loads(r[3] or "{}"), r[1], r[2])[0]}

    def wait_for_change(self, timeout: float = 5.0) -> bool:
        """Block up to ``timeout`` seconds until another connection commits to the store
        (``PRAGMA data_version``, checked every 50 ms: for a reader's worker thread, never a
        GUI thread). True when one did."""
        import time

        end = time.monotonic() + max(0.0, timeout)
        seen = self._conn.execute("PRAGMA data_version").fetchone()[0]
        while True:
            if self._conn.execute("PRAGMA data_version").fetchone()[0] != seen:
                return True
            left = end - time.monotonic()
            if left <= 0:
                return False
            time.sleep(min(0.05, left))

    def set_status(self, session_id: int, status: str, *, who: str | None = None,
                   why: str = "") -> None:
        if status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {status!r}")

        def fn(c):
            old = c.execute("SELECT status FROM sessions WHERE id = ?", (session_id,)).fetchone()
            if old is None:
                raise SessionNotFoundError(f"no session {session_id}")
            finished = utc_now() if status == "complete" else None
            c.execute("UPDATE sessions SET status = ?, finished = ? WHERE id = ?",
                      (status, finished, session_id))
            self._audit_row(c, f"session.{status}", why, who, session_id,
                            {"from": old[0]})
        self._tx(fn)

    def claim_session(self, session_id: int, *, who: str | None = None) -> None:
        """Mark a session as running in this process (before resuming it)."""
        def fn(c):
            row = c.execute("SELECT status, host, pid, runner FROM sessions WHERE id = ?",
                            (session_id,)).fetchone()
            if row is None:
                raise SessionNotFoundError(f"no session {session_id}")
            status, host, pid, runner = row
            runner = json.loads(runner or "{}")
            if status == "complete":
                raise StoreError(f"session {session_id} is complete; nothing to resume")
            me = process_identity()
            mine = (pid == os.getpid() and host == self._host
                    and (not runner or runner.get("start") == me["start"]))
            if status == "running" and not mine and runner_alive(runner, host, pid)[0]:
                r_pid, r_host = runner.get("pid", pid), runner.get("host", host)
                raise StoreError(f"session {session_id} is being run by process {r_pid} on "
                                 f"{r_host or 'an unknown host'}")
            c.execute("UPDATE sessions SET status = 'running', finished = NULL, host = ?, "
                      "pid = ?, runner = ? WHERE id = ?",
                      (self._host, os.getpid(), _json(me), session_id))
            self._audit_row(c, "session.resume", "", who, session_id,
                            {"from": status, "previous_pid": pid,
                             "previous_runner": runner})
        self._tx(fn)

    # -- observations
    def add_observation(self, session_id: int, step: int, obs: dict, *, device: str,
                        taken: str | None = None) -> int:
        """Store one observation (its own transaction). Durable when this returns.

        A step has at most one observation that is not excluded: storing a step twice raises
        :class:`StoreError`. A step whose observation was rejected
        (:meth:`reject_observation`) is stored again as its next ``attempt``.
        """
        if "type" not in obs:
            raise ValueError("observation needs a 'type'")
        data = _json(obs)
        taken = taken or utc_now()

        def fn(c):
            attempt = c.execute("SELECT COALESCE(MAX(attempt) + 1, 0) FROM observations "
                                "WHERE session_id = ? AND step = ?",
                                (session_id, int(step))).fetchone()[0]
            return self._insert(c, "observations", {
                "session_id": session_id, "step": int(step), "attempt": attempt,
                "type": obs["type"], "device": device, "circle": obs.get("circle"),
                "repeat": int(obs.get("repeat", 0)), "taken": taken, "data": data})
        try:
            return self._tx(fn)
        except sqlite3.IntegrityError as exc:
            raise StoreError(f"session {session_id}: step {int(step) + 1} cannot be stored "
                             f"({exc}); a step is stored once unless its reading was "
                             "rejected") from None

    def observations(self, session_id: int, *,
                     include_excluded: bool = True) -> list[StoredObservation]:
        """The session's observations by step (the attempts of a step in the order taken)."""
        sql = ("SELECT id, session_id, step, type, device, circle, repeat, taken, data, "
               "excluded, attempt FROM observations WHERE session_id = ?")
        if not include_excluded:
            sql += " AND NOT excluded"
        rows = self._conn.execute(sql + " ORDER BY step, attempt", (session_id,)).fetchall()
        return [StoredObservation(r[0], r[1], r[2], r[3], r[4], r[5], r[6], r[7],
                                  json.loads(r[8]), bool(r[9]), r[10]) for r in rows]

    def reject_observation(self, session_id: int, step: int, reason: str,
                           by: str | None = None) -> int:
        """Reject the stored reading of ``step`` (the 0-based index; messages and the audit
        log's sentences count steps from 1, as people do): the row stays in the store, excluded
        from solving, and the step is planned again (the runner takes it as its next attempt; a
        complete session becomes interrupted, to be resumed).
        ``reason`` is required (see :func:`check_reason`); who, when and why go into the
        audit log (``observation.exclude``, ``ref.rejected``). Returns the observation id."""
        why = check_reason(reason, "rejecting a reading")

        def fn(c):
            row = c.execute("SELECT id, attempt FROM observations WHERE session_id = ? AND "
                            "step = ? AND NOT excluded", (session_id, int(step))).fetchone()
            if row is None:
                raise StoreError(f"session {session_id}: step {int(step) + 1} has no stored "
                                 "reading to reject")
            c.execute("UPDATE observations SET excluded = 1 WHERE id = ?", (row[0],))
            self._audit_row(c, "observation.exclude", why, by, session_id,
                            {"observation": row[0], "step": int(step), "attempt": row[1],
                             "rejected": True})
            status = c.execute("SELECT status FROM sessions WHERE id = ?",
                               (session_id,)).fetchone()[0]
            if status == "complete":   # a step is missing again: the session can be resumed
                c.execute("UPDATE sessions SET status = 'interrupted', finished = NULL "
                          "WHERE id = ?", (session_id,))
                self._audit_row(c, "session.interrupted",
                                f"the reading of step {int(step) + 1} was rejected", by,
                                session_id, {"from": status})
            return row[0]
        return self._tx(fn)

    def restore_observation(self, session_id: int, step: int, reason: str,
                            by: str | None = None) -> int:
        """Undo :meth:`reject_observation`: the latest rejected attempt of ``step`` is used
        again (audit log ``observation.include``). Refused while the step has a reading in
        use (a retake): reject that one first. Returns the observation id."""
        why = check_reason(reason, "restoring a reading")

        def fn(c):
            live = c.execute("SELECT id FROM observations WHERE session_id = ? AND step = ? "
                             "AND NOT excluded", (session_id, int(step))).fetchone()
            if live is not None:
                raise StoreError(f"session {session_id}: step {int(step) + 1} was taken again "
                                 f"(observation {live[0]}); reject that reading first")
            row = c.execute("SELECT id, attempt FROM observations WHERE session_id = ? AND "
                            "step = ? ORDER BY attempt DESC", (session_id, int(step))
                            ).fetchone()
            if row is None:
                raise StoreError(f"session {session_id}: step {int(step) + 1} has no stored "
                                 "reading")
            c.execute("UPDATE observations SET excluded = 0 WHERE id = ?", (row[0],))
            self._audit_row(c, "observation.include", why, by, session_id,
                            {"observation": row[0], "step": int(step), "attempt": row[1],
                             "restored": True})
            return row[0]
        return self._tx(fn)

    def exclude_observation(self, observation_id: int, *, who: str, why: str,
                            exclude: bool = True) -> None:
        """Exclude (or re-include) an observation from solving; recorded in the audit log.
        Unlike :meth:`reject_observation`, the step is not taken again."""
        if not why.strip():
            raise ValueError("excluding an observation needs a reason")

        def fn(c):
            row = c.execute("SELECT session_id, step FROM observations WHERE id = ?",
                            (observation_id,)).fetchone()
            if row is None:
                raise StoreError(f"no observation {observation_id}")
            c.execute("UPDATE observations SET excluded = ? WHERE id = ?",
                      (1 if exclude else 0, observation_id))
            self._audit_row(c, "observation.exclude" if exclude else "observation.include",
                            why, who, row[0], {"observation": observation_id, "step": row[1]})
        try:
            self._tx(fn)
        except sqlite3.IntegrityError:
            raise StoreError(f"observation {observation_id} cannot be used again: its step "
                             "was taken again; exclude that reading first") from None

    # -- results
    def add_result(self, session_id: int, *, operation: str, src: str, dst: str, matrix,
                   covariance, covariance_axes: str = "src",
                   provenance: dict | None = None) -> int:
        return self._tx(lambda c: self._result_row(c, session_id, None, operation, src, dst,
                                                   matrix, covariance, covariance_axes,
                                                   provenance))

    @classmethod
    def _result_row(cls, c, session_id, solution_id, operation, src, dst, matrix, covariance,
                    covariance_axes, provenance) -> int:
        if covariance_axes not in ("src", "dst"):
            raise ValueError("covariance_axes must be 'src' or 'dst'")
        m = _matrix3(matrix, "matrix")
        cov = _matrix3(covariance, "covariance")
        prov = {"software_version": software_version(), **(provenance or {})}
        return cls._insert(c, "results", {
            "session_id": session_id, "operation": operation, "src": src, "dst": dst,
            "matrix": _json(m), "covariance": _json(cov), "covariance_axes": covariance_axes,
            "provenance": _json(prov), "created": utc_now(), "solution_id": solution_id})

    def add_solution(self, session_id: int, *, solver: str, chi2: float | None,
                     dof: int | None, residuals: list, summary: dict,
                     results: Sequence[dict], frame_graph: dict | None = None
                     ) -> tuple[int, list[int]]:
        """Store one adjustment and its transitions atomically (all or nothing).

        Each item of ``results`` has ``operation, src, dst, matrix, covariance`` and optional
        ``covariance_axes`` and ``provenance``. ``frame_graph`` (optional): a frame-graph
        snapshot stored in the same transaction, labelled ``solution <id>``. Returns
        ``(solution_id, result_ids)``.
        """
        def fn(c):
            sol = self._insert(c, "solutions", {
                "session_id": session_id, "created": utc_now(), "solver": solver,
                "chi2": chi2, "dof": dof,
                "summary": _json({"software_version": software_version(), **summary}),
                "residuals": _json(residuals)})
            ids = [self._result_row(c, session_id, sol, r["operation"], r["src"], r["dst"],
                                    r["matrix"], r["covariance"],
                                    r.get("covariance_axes", "src"),
                                    {"solution": sol, **r.get("provenance", {})})
                   for r in results]
            if frame_graph is not None:
                self._insert(c, "frame_snapshots", {
                    "session_id": session_id, "created": utc_now(),
                    "label": f"solution {sol}", "graph": _json(frame_graph)})
            self._audit_row(c, "session.solve", "", None, session_id,
                            {"solution": sol, "results": ids})
            return sol, ids
        return self._tx(fn)

    def solutions(self, session_id: int) -> list[StoredSolution]:
        rows = self._conn.execute(
            "SELECT id, session_id, created, solver, chi2, dof, summary, residuals "
            "FROM solutions WHERE session_id = ? ORDER BY id", (session_id,)).fetchall()
        return [StoredSolution(r[0], r[1], r[2], r[3], r[4], r[5], json.loads(r[6]),
                               json.loads(r[7])) for r in rows]

    def results(self, session_id: int, solution_id: int | None = None) -> list[StoredResult]:
        """Results of a session: all of them, or those of one solution."""
        sql = ("SELECT id, session_id, operation, src, dst, matrix, covariance, covariance_axes, "
               "provenance, created FROM results WHERE session_id = ?")
        args: tuple = (session_id,)
        if solution_id is not None:
            sql += " AND solution_id = ?"
            args += (solution_id,)
        rows = self._conn.execute(sql + " ORDER BY id", args).fetchall()
        return [StoredResult(r[0], r[1], r[2], r[3], r[4], json.loads(r[5]), json.loads(r[6]),
                             r[7], json.loads(r[8]), r[9]) for r in rows]

    # -- frame graph snapshots
    def add_frame_snapshot(self, session_id: int | None, graph: dict, label: str = "") -> int:
        return self._tx(lambda c: self._insert(c, "frame_snapshots", {
            "session_id": session_id, "created": utc_now(), "label": label,
            "graph": _json(graph)}))

    def frame_snapshots(self, session_id: int | None = None) -> list[tuple[int, str, str, dict]]:
        """``(id, created, label, graph)`` in order of creation."""
        if session_id is None:
            rows = self._conn.execute(
                "SELECT id, created, label, graph FROM frame_snapshots ORDER BY id").fetchall()
        else:
            rows = self._conn.execute(
                "SELECT id, created, label, graph FROM frame_snapshots WHERE session_id = ? "
                "ORDER BY id", (session_id,)).fetchall()
        return [(r[0], r[1], r[2], json.loads(r[3])) for r in rows]

    # -- audit log
    def audit(self, what: str, *, why: str = "", who: str | None = None,
              session_id: int | None = None, ref: dict | None = None) -> int:
        return self._tx(lambda c: self._audit_row(c, what, why, who, session_id, ref))

    def audit_log(self, session_id: int | None = None) -> list[AuditEntry]:
        sql = "SELECT id, at, who, what, why, session_id, ref FROM audit_log"
        args: tuple = ()
        if session_id is not None:
            sql += " WHERE session_id = ?"
            args = (session_id,)
        rows = self._conn.execute(sql + " ORDER BY id", args).fetchall()
        return [AuditEntry(r[0], r[1], r[2], r[3], r[4], r[5], json.loads(r[6])) for r in rows]

    # -- calibration certificates (schema 7; core/certificate.py builds their content)
    def add_certificate(self, session_id: int, *, who: str, metadata: dict,
                        prefix: str = "SA") -> tuple[int, str]:
        """A new certificate record of the session with a unique number
        ``PREFIX-YEAR-NNNNN-UUID8`` (a running count in this store and the first 8 characters
        of the session's uuid, so two stores never give one number twice); the audit log
        records who issued it. Returns ``(id, number)``."""
        def fn(c):
            uuid = c.execute("SELECT uuid FROM sessions WHERE id = ?",
                             (session_id,)).fetchone()
            if uuid is None:
                raise SessionNotFoundError(f"no session {session_id}")
            n = c.execute("SELECT COUNT(*) FROM certificates").fetchone()[0] + 1
            number = f"{prefix}-{utc_now()[:4]}-{n:05d}-{uuid[0][:8]}"
            cid = self._insert(c, "certificates", {
                "number": number, "session_id": session_id, "created": utc_now(),
                "who": who, "metadata": _json(metadata)})
            self._audit_row(c, "certificate.issue", "", who, session_id,
                            {"certificate": cid, "number": number})
            return cid, number
        return self._tx(fn)

    def certificates(self, session_id: int | None = None) -> list[dict]:
        """Certificate records (``id, number, session_id, created, who, metadata``)."""
        sql = "SELECT id, number, session_id, created, who, metadata FROM certificates"
        args: tuple = ()
        if session_id is not None:
            sql += " WHERE session_id = ?"
            args = (session_id,)
        rows = self._conn.execute(sql + " ORDER BY id", args).fetchall()
        return [{"id": r[0], "number": r[1], "session_id": r[2], "created": r[3],
                 "who": r[4], "metadata": json.loads(r[5])} for r in rows]

    def add_signature(self, certificate_id: int, *, signer: str, document: str, sha256: str,
                      signature: str, public_key: str, why: str = "") -> int:
        """Store an approval: the signed canonical ``document`` (JSON text), its SHA-256, the
        Ed25519 ``signature`` (base64) and the signer's ``public_key`` (PEM), with a
        ``certificate.approve`` audit entry by ``signer``, in one transaction."""
        def fn(c):
            row = c.execute("SELECT session_id, number FROM certificates WHERE id = ?",
                            (certificate_id,)).fetchone()
            if row is None:
                raise StoreError(f"no certificate {certificate_id}")
            sig = self._insert(c, "signatures", {
                "certificate_id": certificate_id, "session_id": row[0], "created": utc_now(),
                "signer": signer, "document": document, "sha256": sha256,
                "signature": signature, "public_key": public_key})
            self._audit_row(c, "certificate.approve", why, signer, row[0],
                            {"certificate": certificate_id, "number": row[1],
                             "signature": sig, "sha256": sha256})
            return sig
        return self._tx(fn)

    def signatures(self, certificate_id: int) -> list[dict]:
        rows = self._conn.execute(
            "SELECT id, certificate_id, session_id, created, signer, document, sha256, "
            "signature, public_key FROM signatures WHERE certificate_id = ? ORDER BY id",
            (certificate_id,)).fetchall()
        keys = ("id", "certificate_id", "session_id", "created", "signer", "document",
                "sha256", "signature", "public_key")
        return [dict(zip(keys, r, strict=True)) for r in rows]

    def close(self) -> None:
        try:
            self._conn.close()
        except sqlite3.Error:
            pass

    def __enter__(self) -> SqliteStore:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


#: what a public method does, for fault messages ("... while storing an observation")
_DOING = {
    "upsert_stand": "storing a stand", "upsert_instrument": "storing an instrument",
    "instruments": "reading it", "create_session": "creating a session",
    "get_session": "reading it", "list_sessions": "reading it",
    "set_status": "storing a session's status", "claim_session": "claiming a session",
    "add_observation": "storing an observation", "observations": "reading it",
    "reject_observation": "rejecting a reading", "restore_observation": "restoring a reading",
    "exclude_observation": "excluding an observation", "add_result": "storing a result",
    "add_solution": "storing a solution", "solutions": "reading it", "results": "reading it",
    "add_frame_snapshot": "storing a frame snapshot", "frame_snapshots": "reading it",
    "audit": "writing the audit log", "audit_log": "reading it",
    "changes": "reading it", "live_sessions": "reading it", "wait_for_change": "reading it",
    "require_intact": "verifying it",
    "add_certificate": "storing a certificate", "certificates": "reading it",
    "add_signature": "storing a signature", "signatures": "reading it",
}


def _guard(name: str):
    import functools

    f = getattr(SqliteStore, name)

    @functools.wraps(f)
    def wrapper(self, *args, **kwargs):
        try:
            return f(self, *args, **kwargs)
        except StoreError:
            raise
        except (sqlite3.Error, OSError) as exc:
            err = storage_error(exc, self.path, _DOING[name])
            if name == "add_observation" and isinstance(err, (StoreFullError, StoreIOError)):
                sid = args[0] if args else kwargs.get("session_id")
                err = type(err)(f"{err}; session {sid} can be resumed once the fault is "
                                f"cleared (`staralign resume {sid}`)")
            raise err from None
    setattr(SqliteStore, name, wrapper)


for _name in _DOING:
    _guard(_name)
del _name


def check_reason(reason, what: str = "rejecting a reading") -> str:
    """The operator's reason, stripped: required, at most :data:`MAX_REASON_CHARS` characters,
    one line without control characters (``ValueError`` saying what is wrong)."""
    if not isinstance(reason, str) or not reason.strip():
        raise ValueError(f"{what} needs a reason")
    text = reason.strip()
    if len(text) > MAX_REASON_CHARS:
        raise ValueError(f"the reason is {len(text)} characters long; at most "
                         f"{MAX_REASON_CHARS} are kept")
    if any(ord(ch) < 32 or ord(ch) == 127 for ch in text):
        raise ValueError("the reason must be one line of text (no control characters)")
    return check_text(text, "the reason", max_len=MAX_REASON_CHARS)  # bidi, C1, invisible


def _user() -> str:
    """The login name for the audit log, escaped where it is not plain text."""
    try:
        return display(getpass.getuser())
    except Exception:
        return "unknown"
