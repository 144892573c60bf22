"""Session store: schema, migrations, durability contract, audit log, foreign/corrupt files.

Every test of the store's behaviour runs on both back ends (the ``target`` parameter: an SQLite
file, and a fresh database on the run's PostgreSQL cluster, skipped saying why where no server
can be started). Tests of what only a file has (its bytes and header, foreign or damaged files,
side files, file permissions, full and read-only media, the pid-based liveness of a file
store, a migration killed mid-file) take ``tmp_path`` and say why they are SQLite only.
"""
from __future__ import annotations

import hashlib
import os
import sqlite3
import subprocess
import sys

import numpy as np
import pytest
from staralign.core import store as st
from store_helpers import Raw, at_schema, is_pg, tamper_any


@pytest.fixture(params=["sqlite", "postgresql"])
def target(request, tmp_path):
    """Where a new store goes: an SQLite file, or a fresh PostgreSQL database's URL."""
    if request.param == "sqlite":
        return tmp_path / "s.db"
    return request.getfixturevalue("pg_url")


def _digest(path) -> tuple[str, int, int]:
    data = open(path, "rb").read()
    s = os.stat(path)
    return hashlib.sha256(data).hexdigest(), s.st_size, s.st_mtime_ns


def _filled(path, n_obs=40, *, keep_open=False):
    """A session with ``n_obs`` observations; its id (and its open store, ``keep_open``: on
    PostgreSQL the session is running only while the store that records it is open)."""
    s = st.open_store(path)
    tid = s.upsert_instrument("theodolite", "T3000", "SN-1", verification_due="2027-03-01")
    sid = s.create_session(operator="ivanov", stand="stand A", operation="stage1.op2a",
                           setup={"format": "staralign.observations", "version": 1},
                           params={"seed": 7}, planned_steps=n_obs, instruments=[("T1", tid)])
    for k in range(n_obs):
        s.add_observation(sid, k, {"type": "sighting", "theodolite": "T1", "target": "T2",
                                   "hz_deg": 10.0 + k, "v_deg": 90.0, "circle": "I",
                                   "pad": "x" * 200}, device="T1")
    if keep_open:
        return sid, s
    s.close()
    return sid


def test_a_session_is_found_by_its_id_or_by_a_prefix_of_its_uuid(target, monkeypatch):
    """A key of digits is a session id when a session has it, else a uuid prefix (one of
    8 hex characters is all digits 2% of the time: such a prefix failed as an id); a key
    matching no id is looked up as a prefix; LIKE wildcards are not prefixes."""
    import uuid as _uuid
    made = iter([_uuid.UUID("41828615-aaaa-4aaa-8aaa-aaaaaaaaaaaa"),
                 _uuid.UUID("1bcdef01-bbbb-4bbb-8bbb-bbbbbbbbbbbb")])
    monkeypatch.setattr(_uuid, "uuid4", lambda: next(made))
    a, b = _filled(target, n_obs=1), _filled(target, n_obs=1)
    s = st.open_store(target)
    try:
        assert s.get_session("41828615").id == a           # all digits, no such id
        assert s.get_session(str(a)).id == a and s.get_session(b).id == b
        assert s.get_session(str(a)).uuid.startswith("4182")
        assert s.get_session("1b").id == b
        key = "1" if a == 1 else str(a)      # an id that is also a prefix of b's uuid
        assert s.get_session(key).id == a
        for bad in ("%", "_", "", "99999999"):
            with pytest.raises(st.SessionNotFoundError):
                s.get_session(bad)
    finally:
        s.close()


def test_new_store_pragmas_and_header(tmp_path):
    """SQLite only: the file's pragmas and header bytes."""
    p = tmp_path / "s.db"
    s = st.open_store(p)
    c = s._conn
    assert c.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert c.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
    assert c.execute("PRAGMA user_version").fetchone()[0] == st.SCHEMA_VERSION == 7
    assert c.execute("PRAGMA application_id").fetchone()[0] == st.APPLICATION_ID
    s.close()
    head = open(p, "rb").read(100)
    assert head[68:72] == st.APPLICATION_ID.to_bytes(4, "big")
    assert st.inspect_file(p) == "store"


def test_sessions_observations_results_roundtrip(target):
    p = target
    sid, writer = _filled(p, n_obs=5, keep_open=True)
    s = st.open_store(p)
    sess = s.get_session(sid)
    assert (sess.operator, sess.stand, sess.operation) == ("ivanov", "stand A", "stage1.op2a")
    assert sess.n_observations == 5 and sess.planned_steps == 5 and sess.params == {"seed": 7}
    assert s.get_session(sess.uuid[:8]).id == sid
    # the writing process (this one) is alive: still running
    assert sess.status == "running" and sess.effective_status == "running"
    obs = s.observations(sid)
    assert [o.step for o in obs] == list(range(5))
    assert obs[3].data["hz_deg"] == 13.0 and obs[3].device == "T1" and obs[3].circle == "I"
    (inst,) = s.instruments(sid)
    assert (inst.role, inst.serial, inst.verification_due) == ("T1", "SN-1", "2027-03-01")
    # the same step twice is refused (no step repeated)
    with pytest.raises(st.StoreError, match="step 3 cannot be stored"):   # index 2
        s.add_observation(sid, 2, {"type": "sighting"}, device="T1")
    m = np.eye(3)
    cov = np.diag([1e-10, 2e-10, 3e-10])
    rid = s.add_result(sid, operation="stage1.op2a", src="st1.internal", dst="st1.cube",
                       matrix=m, covariance=cov, provenance={"observations": [o.id for o in obs]})
    (r,) = s.results(sid)
    assert r.id == rid and np.allclose(r.matrix, m) and np.allclose(r.covariance, cov)
    assert r.provenance["observations"] == [o.id for o in obs]
    assert r.provenance["software_version"].startswith("staralign ")
    t = r.transition()
    assert (t.src, t.dst, t.axes) == ("st1.internal", "st1.cube", "st1.internal")
    assert np.array_equal(t.matrix, m) and np.array_equal(t.cov, cov)
    assert t.provenance["operation"] == "stage1.op2a" and t.provenance["result_id"] == rid
    m90 = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    s.add_result(sid, operation="stage3", src="st1.internal", dst="st2.internal", matrix=m90,
                 covariance=cov, covariance_axes="dst")
    t = s.results(sid)[-1].transition()
    assert t.axes == "st2.internal"
    # in src axes: M^T C M with M a quarter turn about z swaps the x and y variances
    assert np.allclose(np.diag(t.cov_in("st1.internal")), [2e-10, 1e-10, 3e-10])
    with pytest.raises(ValueError):
        s.add_result(sid, operation="x", src="a", dst="b", matrix=[[1, 0], [0, 1]],
                     covariance=cov)
    s.set_status(sid, "complete")
    assert s.get_session(sid).finished is not None
    assert s.get_session(sid).effective_status == "complete"
    with pytest.raises(st.SessionNotFoundError):
        s.get_session(999)
    s.close()
    writer.close()


def test_dead_running_session_reads_as_interrupted(target):
    p = target
    code = (f"from staralign.core import store as st; s = st.open_store({str(p)!r}); "
            "s.create_session(operator='o', stand='s', operation='op', setup={})")
    subprocess.run([sys.executable, "-c", code], check=True)
    s = st.open_store(p)
    if is_pg(p):  # the server drops the ended backend's session lock
        from staralign.core.store_pg import wait_until

        assert wait_until(lambda: s.list_sessions()[0].effective_status == "interrupted")
    (sess,) = s.list_sessions()
    assert sess.status == "running" and sess.effective_status == "interrupted"
    s.claim_session(sess.id)
    sess = s.get_session(sess.id)
    assert sess.effective_status == "running" and sess.pid == os.getpid()
    assert [a.what for a in s.audit_log(sess.id)] == ["session.create", "session.resume"]
    s.close()


def test_audit_log_is_append_only_and_records_exclusions(target):
    p = target
    sid = _filled(p, n_obs=3)
    s = st.open_store(p)
    o = s.observations(sid)[1]
    with pytest.raises(ValueError):
        s.exclude_observation(o.id, who="petrov", why="  ")
    s.exclude_observation(o.id, who="petrov", why="bumped the tripod")
    assert [x.step for x in s.observations(sid, include_excluded=False)] == [0, 2]
    assert s.get_session(sid).n_excluded == 1
    last = s.audit_log(sid)[-1]
    assert (last.who, last.what, last.why) == ("petrov", "observation.exclude",
                                                "bumped the tripod")
    assert last.ref == {"observation": o.id, "step": 1}
    n = len(s.audit_log())
    # direct SQL cannot rewrite history, from this connection or any other
    for sql in ("UPDATE audit_log SET why = 'nothing'", "DELETE FROM audit_log"):
        with pytest.raises((sqlite3.DatabaseError, st.StoreError), match="append-only|permanent"):
            s._conn.execute(sql)
    with Raw(p) as other:
        with pytest.raises(other.refused, match="append-only|permanent"):
            other.execute("DELETE FROM audit_log WHERE id = 1")
    assert len(s.audit_log()) == n
    s.close()


def test_frame_snapshots(target):
    s = st.open_store(target)
    g = {"frames": ["a", "b"], "edges": [{"src": "a", "dst": "b", "matrix": np.eye(3).tolist()}]}
    sid = s.create_session(operator="o", stand="s", operation="op", setup={})
    k = s.add_frame_snapshot(sid, g, label="after op 2a")
    ((kid, created, label, graph),) = s.frame_snapshots(sid)
    assert (kid, label, graph) == (k, "after op 2a", g) and created.endswith("Z")
    s.close()


# --------------------------------------------------------------------------- migrations

def test_migrate_from_version_0_existing_empty_sqlite(tmp_path):
    """SQLite only: an empty SQLite file (a new PostgreSQL database is the empty case there)."""
    p = tmp_path / "empty.db"
    c = sqlite3.connect(p)
    c.execute("PRAGMA page_size = 4096")
    c.execute("VACUUM")
    c.close()
    assert os.path.getsize(p) > 0
    assert st.inspect_file(p) == "new"
    s = st.open_store(p)
    assert s.schema_version == st.SCHEMA_VERSION
    s.close()


def test_migrate_from_version_1_keeps_data(target):
    p = target
    c = at_schema(p, 1)
    c.execute("INSERT INTO stands (name, created) VALUES ('old stand', 't')")
    c.execute("INSERT INTO instruments (kind, model, serial, created) "
              "VALUES ('theodolite', 'T2', '42', 't')")
    c.execute("INSERT INTO sessions (uuid, operator, stand_id, operation, started, status) "
              "VALUES ('u-1', 'sidorov', 1, 'stage1.op2a', 't', 'complete')")
    c.execute("INSERT INTO observations (session_id, step, type, device, taken, data) "
              "VALUES (1, 0, 'sighting', 'T1', 't', '{\"type\": \"sighting\"}')")
    c.close()
    s = st.open_store(p)
    assert s.schema_version == st.SCHEMA_VERSION == 7
    (sess,) = s.list_sessions()
    assert (sess.operator, sess.stand, sess.status, sess.n_observations) == (
        "sidorov", "old stand", "complete", 1)
    assert s.instruments()[0].verification_due is None
    s.audit("migrated", why="test")  # version-2 tables exist
    with pytest.raises((sqlite3.DatabaseError, st.StoreError)):
        s._conn.execute("DELETE FROM audit_log")
    s.close()


def test_schema_too_new_is_refused(target):
    p = target
    st.open_store(p).close()
    with Raw(p) as c:
        c.execute("UPDATE staralign_meta SET value = '99' WHERE key = 'schema_version'"
                  if c.pg else "PRAGMA user_version = 99")
    with pytest.raises(st.SchemaTooNewError, match="99"):
        st.open_store(p)


# --------------------------------------------------------------------------- foreign / corrupt
# SQLite only: files that are not SQLite, or damaged ones (test_store_pg has the foreign
# PostgreSQL database).

def _assert_refused(p, exc_type, match):
    before = _digest(p)
    with pytest.raises(exc_type, match=match) as ei:
        st.open_store(p)
    assert "\n" not in str(ei.value)
    assert _digest(p) == before  # never overwritten, not even touched


def test_random_bytes_refused(tmp_path):
    p = tmp_path / "rand.db"
    p.write_bytes(np.random.default_rng(1).bytes(8192))
    _assert_refused(p, st.ForeignDatabaseError, "not an SQLite file")


def test_text_file_refused(tmp_path):
    p = tmp_path / "notes.txt"
    p.write_text("observations of Tuesday\nT1 12 34 56\n")
    _assert_refused(p, st.ForeignDatabaseError, "not an SQLite file")


def test_foreign_sqlite_refused(tmp_path):
    p = tmp_path / "foreign.db"
    c = sqlite3.connect(p)
    c.execute("CREATE TABLE customers (id INTEGER PRIMARY KEY, name TEXT)")
    c.execute("INSERT INTO customers (name) VALUES ('acme')")
    c.commit()
    c.close()
    _assert_refused(p, st.ForeignDatabaseError, "another application.*customers")
    c = sqlite3.connect(p)
    c.execute("PRAGMA application_id = 1234")
    c.commit()
    c.close()
    _assert_refused(p, st.ForeignDatabaseError, "application_id 0x000004d2")


@pytest.mark.parametrize("cut", ["half_pages", "odd_bytes", "header_only"])
def test_truncated_store_refused(tmp_path, cut):
    p = tmp_path / "s.db"
    _filled(p, n_obs=60)
    size = os.path.getsize(p)
    page = int.from_bytes(open(p, "rb").read(100)[16:18], "big")
    assert size >= 4 * page
    keep = {"half_pages": (size // page // 2) * page, "odd_bytes": size - 1000,
            "header_only": 60}[cut]
    data = open(p, "rb").read()[:keep]
    p.write_bytes(data)
    _assert_refused(p, st.CorruptDatabaseError, "damaged")


def test_overwritten_page_fails_quick_check(tmp_path):
    p = tmp_path / "s.db"
    _filled(p, n_obs=60)
    data = bytearray(open(p, "rb").read())
    page = int.from_bytes(data[16:18], "big")
    rng = np.random.default_rng(3)
    # scribble over the b-tree header of every page but the first
    for k in range(1, len(data) // page):
        data[k * page: k * page + 64] = rng.bytes(64)
    p.write_bytes(bytes(data))
    _assert_refused(p, st.CorruptDatabaseError, "damaged")


def test_directory_and_missing_file(tmp_path):
    """SQLite only: paths (test_store_pg has the missing PostgreSQL database)."""
    with pytest.raises(st.ForeignDatabaseError, match="directory"):
        st.open_store(tmp_path)
    with pytest.raises(st.StoreError, match="no StarAlign database"):
        st.open_store(tmp_path / "none.db", create=False)
    assert not (tmp_path / "none.db").exists()


# --------------------------------------------------------------------------- who runs a session

def test_reused_pid_reboot_and_other_host_are_not_taken_for_the_running_scan(tmp_path):
    """SQLite only: a file store tells a live runner by its recorded process identity; on
    PostgreSQL the runner holds a lock in the server (test_store_pg)."""
    p = tmp_path / "s.db"
    s = st.open_store(p)
    sid = s.create_session(operator="o", stand="s", operation="op", setup={})
    me = st.process_identity()
    sess = s.get_session(sid)
    assert sess.runner == me and me["start"] and sess.effective_status == "running"

    def as_runner(**kw):
        s._conn.execute("UPDATE sessions SET runner = ?, status = 'running' WHERE id = ?",
                        (st._json({**me, **kw}), sid))
        return s.get_session(sid)

    # this very pid, but another start time: the recorded process ended, its pid was reused
    sess = as_runner(start=str(int(me["start"]) + 1))
    assert sess.effective_status == "interrupted" and "another process" in sess.status_note
    s.claim_session(sid)  # so it may be resumed
    assert s.get_session(sid).runner == me
    # same host and pid, but recorded before the last restart of this machine
    sess = as_runner(boot_id="0-old-boot")
    assert sess.effective_status == "interrupted" and "restarted" in sess.status_note
    # another host: a WAL database is never shared live between hosts
    sess = as_runner(host="stand-pc-2", boot_id="other", pid=1)
    assert sess.effective_status == "interrupted" and "stand-pc-2" in sess.status_note
    s.claim_session(sid)
    # a live process with its true identity (pid 1 here) is running: not claimable
    init = st.process_identity(1)
    if init["start"]:
        sess = as_runner(**init)
        assert sess.effective_status == "running"
        with pytest.raises(st.StoreError, match="being run by process 1"):
            s.claim_session(sid)
    s.close()


def test_sessions_of_schema_3_fall_back_to_the_pid(tmp_path):
    """SQLite only: pid-based liveness of a file store (see above)."""
    p = tmp_path / "v3.db"
    c = sqlite3.connect(p, isolation_level=None)
    st._apply_migrations(c, upto=3)
    c.execute("INSERT INTO stands (name, created) VALUES ('A', 't')")
    import socket
    for k, (host, pid) in enumerate([(socket.gethostname(), os.getpid()),
                                     (socket.gethostname(), 2 ** 22 + 7),
                                     ("elsewhere", 1)]):
        c.execute("INSERT INTO sessions (uuid, operator, stand_id, operation, started, status, "
                  "host, pid) VALUES (?, 'o', 1, 'op', 't', 'running', ?, ?)",
                  (f"u{k}", host, pid))
    c.close()
    s = st.open_store(p)
    assert s.schema_version == st.SCHEMA_VERSION
    assert [x.effective_status for x in s.list_sessions()] == ["running", "interrupted",
                                                               "running"]
    s.close()


# --------------------------------------------------------------------------- no side files
# SQLite only: the -wal / -shm files of a file store.

def _listing(d):
    return sorted(os.listdir(d))


@pytest.mark.parametrize("pending_wal", [False, True])
def test_foreign_wal_database_gets_no_side_files(tmp_path, pending_wal):
    d = tmp_path / "d"
    d.mkdir()
    p = d / "foreign.db"
    c = sqlite3.connect(p)
    c.execute("PRAGMA journal_mode = WAL")
    c.execute("PRAGMA wal_autocheckpoint = 0")
    c.execute("CREATE TABLE readings (id INTEGER PRIMARY KEY, v REAL)")
    c.execute("INSERT INTO readings (v) VALUES (1.5)")
    c.commit()
    if pending_wal:  # freeze the file with its log still pending (as after a crash)
        import shutil
        shutil.copyfile(p, d / "copy.db")
        shutil.copyfile(str(p) + "-wal", d / "copy.db-wal")
        c.close()
        for f in ("foreign.db", "foreign.db-wal", "foreign.db-shm"):
            if (d / f).exists():
                (d / f).unlink()
        (d / "copy.db").rename(p)
        (d / "copy.db-wal").rename(str(p) + "-wal")
        assert os.path.getsize(str(p) + "-wal") > 0
    else:
        c.close()  # checkpointed, log removed; header says WAL
        assert open(p, "rb").read(20)[18:20] == b"\x02\x02"
    before = _listing(d)
    digests = {f: _digest(d / f) for f in before}
    for _ in range(2):
        with pytest.raises(st.ForeignDatabaseError, match="another application.*readings"):
            st.open_store(p)
    assert _listing(d) == before  # no -shm, no -wal, no journal created
    assert {f: _digest(d / f) for f in before} == digests


def test_store_whose_first_commit_is_still_in_its_log_is_recognised(tmp_path):
    """A store killed before its first checkpoint: the header has no application id yet, the
    schema is only in the -wal. It must open as ours (not be refused as foreign)."""
    p = tmp_path / "s.db"
    code = (f"import os; from staralign.core import store as st; s = st.open_store({str(p)!r});"
            "s.create_session(operator='o', stand='s', operation='op', setup={}); os._exit(0)")
    subprocess.run([sys.executable, "-c", code], check=True)
    assert open(p, "rb").read(100)[68:72] == b"\0\0\0\0"  # not checkpointed
    assert os.path.getsize(str(p) + "-wal") > 0
    assert st.inspect_file(p) == "store"
    s = st.open_store(p)
    (sess,) = s.list_sessions()
    assert sess.effective_status == "interrupted"
    s.close()


def test_solution_and_its_frame_snapshot_are_one_transaction(target):
    s = st.open_store(target)
    sid = s.create_session(operator="o", stand="s", operation="op", setup={})
    res = [{"operation": "op", "src": "a", "dst": "b", "matrix": np.eye(3),
            "covariance": np.eye(3) * 1e-10}]
    with pytest.raises(ValueError):  # a bad second result: nothing of the solution is stored
        s.add_solution(sid, solver="x", chi2=1.0, dof=1, residuals=[], summary={},
                       results=res + [{**res[0], "matrix": [[1, 0], [0, 1]]}],
                       frame_graph={"edges": []})
    assert s.solutions(sid) == [] and s.results(sid) == [] and s.frame_snapshots(sid) == []
    sol, (rid,) = s.add_solution(sid, solver="x", chi2=1.0, dof=1, residuals=[], summary={},
                                 results=res, frame_graph={"edges": [1]})
    ((_, _, label, graph),) = s.frame_snapshots(sid)
    assert label == f"solution {sol}" and graph == {"edges": [1]}
    s.close()


def test_default_database_is_in_the_user_data_directory(tmp_path, monkeypatch):
    """SQLite only: the default store is a file."""
    import platformdirs

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    expected = tmp_path / "xdg" / "staralign" / "staralign.sqlite"
    if sys.platform.startswith("linux"):
        assert st.default_db_path() == expected
    assert st.default_db_path().parent == __import__("pathlib").Path(
        platformdirs.user_data_dir("staralign"))
    s = st.open_store()  # no path: the default, created with its directory
    assert s.path == st.default_db_path() and s.path.exists()
    s.close()


# --------------------------------------------------------------------------- rejected readings

@pytest.fixture
def virtual_session(target):
    """A complete op 2a session of the in-process virtual stand (seed 3, 6 points):
    ``(store, session id, stand session)``, on either back end."""
    from staralign.core.runner import ScanRunner
    from staralign.sim import virtual as vs
    sess = vs.VirtualStandSession.build(vs.simulated_params(seed=3, points=6, delay=0),
                                        serial=False)
    sess.connect()
    s = st.open_store(target)
    sid = s.create_session(operator="o", stand="virtual", operation=vs.SIM_OPERATION,
                           setup=sess.setup, params=sess.params,
                           planned_steps=sess.procedure.total)
    assert ScanRunner(s, sid, sess.procedure, sess.measure).run().status == "complete"
    yield s, sid, sess
    s.close()
    sess.close()


def _independent_solve(setup: dict, observations: list[dict]):
    from staralign.core import obsfile, solver
    return solver.solve(obsfile.from_dict({**setup, "observations": observations}))


def test_rejected_reading_stays_stored_excluded_from_the_solution(virtual_session):
    from staralign.core import export
    from staralign.core.session_solve import solve_and_store
    s, sid, sess = virtual_session
    all_obs = s.observations(sid)
    star = next(o for o in all_obs if o.type == "star")
    for bad in ("", "   ", "x" * (st.MAX_REASON_CHARS + 1), "two\nlines"):
        with pytest.raises(ValueError):
            s.reject_observation(sid, star.step, bad, by="petrov")
    oid = s.reject_observation(sid, star.step, "star image doubled", by="petrov")
    assert oid == star.id
    with pytest.raises(st.StoreError, match="no stored reading to reject"):
        s.reject_observation(sid, star.step, "again", by="petrov")
    kept = s.observations(sid)
    assert len(kept) == len(all_obs) and next(o for o in kept if o.id == oid).excluded
    assert s.get_session(sid).n_excluded == 1
    last = [a for a in s.audit_log(sid) if a.what == "observation.exclude"][-1]
    assert (last.who, last.why) == ("petrov", "star image doubled") and last.at.endswith("Z")
    assert last.ref == {"observation": oid, "step": star.step, "attempt": 0, "rejected": True}
    # the solution is the one of the remaining observations, solved independently
    rids = solve_and_store(s, sid)
    sol = s.solutions(sid)[-1]
    assert oid not in sol.summary["observations"] and len(sol.summary["observations"]) == \
        len(all_obs) - 1
    ref = _independent_solve(sess.setup, [dict(o.data) for o in all_obs if o.id != oid])
    got = {(r.src, r.dst): np.array(r.matrix) for r in s.results(sid, sol.id)}
    assert len(got) == len(rids) == len(ref.transitions)
    for t in ref.transitions:
        assert np.allclose(got[(t.src, t.dst)], t.matrix, atol=1e-12)
    assert sol.chi2 == pytest.approx(ref.chi2, rel=1e-9)
    # export lists it as excluded with who and why
    doc = export.observation_document(s, sid)
    (ex,) = doc["excluded_observations"]
    assert ex["step"] == star.step and ex["excluded"]["why"] == "star image doubled"
    assert ex["excluded"]["who"] == "petrov"


def test_sessions_and_report_show_rejected_readings_with_their_reason(virtual_session,
                                                                     run_cli):
    import json

    from staralign.app import report
    s, sid, _ = virtual_session
    step = s.observations(sid)[4].step
    s.reject_observation(sid, step, "reticle not sharp", by="petrov")
    r = run_cli("sessions", "--db", str(s.path))
    assert r.returncode == 0, r.stderr
    assert f"excluded: step {step + 1} (" in r.stdout and "by petrov" in r.stdout
    assert r.stdout.rstrip().endswith(": reticle not sharp")
    (js,) = json.loads(run_cli("sessions", "--db", str(s.path), "--json").stdout)
    assert [(e["step"], e["who"], e["why"]) for e in js["excluded_readings"]] == [
        (step, "petrov", "reticle not sharp")]
    assert [(e["step"], e["why"]) for e in report.report_data(s, sid).excluded] == [
        (step, "reticle not sharp")]


def test_resume_takes_a_rejected_step_again(virtual_session):
    from staralign.core.runner import ScanRunner
    s, sid, sess = virtual_session
    total = sess.procedure.total
    step = s.observations(sid)[2].step
    s.reject_observation(sid, step, "theodolite bumped", by="petrov")
    assert s.get_session(sid).status == "interrupted"     # a step is missing again
    assert s.audit_log(sid)[-1].why == f"the reading of step {step + 1} was rejected"
    s.claim_session(sid)
    measured = []

    def measure(ps):
        measured.append(ps.index)
        return sess.measure(ps)
    out = ScanRunner(s, sid, sess.procedure, measure).run()
    assert (out.status, out.taken_now, out.done) == ("complete", 1, total)
    assert measured == [step]
    rows = [o for o in s.observations(sid) if o.step == step]
    assert [(o.attempt, o.excluded) for o in rows] == [(0, True), (1, False)]
    assert len(s.observations(sid, include_excluded=False)) == total
    # a step still cannot be stored twice, and the rejected one cannot come back over its retake
    with pytest.raises(st.StoreError, match="cannot be stored"):
        s.add_observation(sid, step, rows[1].data, device="T1")
    with pytest.raises(st.StoreError, match="was taken again"):
        s.restore_observation(sid, step, "it was fine", by="petrov")
    with pytest.raises(st.StoreError, match="cannot be used again"):
        s.exclude_observation(rows[0].id, who="petrov", why="it was fine", exclude=False)
    # rejecting the retake and restoring brings the latest attempt back, logged
    s.reject_observation(sid, step, "retake worse", by="petrov")
    assert s.restore_observation(sid, step, "retake worse than the first", by="ivanov") == \
        rows[1].id
    assert s.audit_log(sid)[-1].what == "observation.include"


def test_reading_rejected_during_the_run_is_taken_next(target):
    """A reading rejected while the scan runs (the GUI's reading form) is re-planned: the
    runner takes that step right after the current one, then goes on with the plan."""
    from staralign.core.runner import ScanRunner
    from staralign.sim import virtual as vs
    sess = vs.VirtualStandSession.build(vs.simulated_params(seed=4, points=6, delay=0),
                                        serial=False)
    sess.connect()
    s = st.open_store(target)
    try:
        sid = s.create_session(operator="o", stand="virtual", operation=vs.SIM_OPERATION,
                               setup=sess.setup, params=sess.params,
                               planned_steps=sess.procedure.total)
        measured = []

        def measure(ps):
            measured.append(ps.index)
            if ps.index == 5 and measured.count(5) == 1:
                s.reject_observation(sid, 1, "outlying repeat", by="operator")
            return sess.measure(ps)
        out = ScanRunner(s, sid, sess.procedure, measure).run()
        total = sess.procedure.total
        assert out.status == "complete" and out.taken_now == total + 1
        assert measured == [0, 1, 2, 3, 4, 5, 1] + list(range(6, total))
        assert [o.attempt for o in s.observations(sid) if o.step == 1] == [0, 1]
    finally:
        s.close()
        sess.close()


def test_schema_4_store_migrates_its_observations(target):
    """A store of schema 4 (one observation per step) opens as schema 5: rows, ids and
    exclusions kept, every old row is attempt 0, and its readings can be rejected."""
    p = target
    c = at_schema(p, 4)
    c.execute("INSERT INTO stands (name, created) VALUES ('A', 't')")
    c.execute("INSERT INTO sessions (uuid, operator, stand_id, operation, started, status) "
              "VALUES ('u-1', 'o', 1, 'op', 't', 'complete')")
    for k in range(3):
        c.execute("INSERT INTO observations (id, session_id, step, type, device, circle, "
                  "taken, data, excluded) VALUES (?, 1, ?, 'sighting', 'T1', 'I', 't', ?, ?)",
                  (10 + k, k, f'{{"type": "sighting", "hz_deg": {k}}}', int(k == 2)))
    if c.pg:  # ids an older StarAlign drew from the sequence
        c.execute("SELECT setval(pg_get_serial_sequence('observations', 'id'), 12)")
    c.close()
    s = st.open_store(p)
    assert s.schema_version == st.SCHEMA_VERSION == 7
    obs = s.observations(1)
    assert [(o.id, o.step, o.attempt, o.excluded, o.data["hz_deg"]) for o in obs] == [
        (10, 0, 0, False, 0), (11, 1, 0, False, 1), (12, 2, 0, True, 2)]
    assert s.reject_observation(1, 0, "old blunder", by="o") == 10
    assert s.add_observation(1, 0, {"type": "sighting", "hz_deg": 5}, device="T1") > 12
    assert [o.attempt for o in s.observations(1) if o.step == 0] == [0, 1]
    s.close()


# --------------------------------------------------------------------------- tamper evidence

def _chained(path, n_obs=6):
    """A store with a session, observations, an exclusion, a solution with a result."""
    sid = _filled(path, n_obs=n_obs)
    s = st.open_store(path)
    s.exclude_observation(s.observations(sid)[2].id, who="petrov", why="tripod bumped")
    cov = (np.eye(3) * (5 * np.pi / 180 / 3600) ** 2).tolist()  # 5" sigmas
    s.add_solution(sid, solver="test", chi2=3.5, dof=4, residuals=[], summary={},
                   results=[{"operation": "op", "src": "st1.internal", "dst": "st1.cube",
                             "matrix": np.eye(3).tolist(), "covariance": cov}])
    s.close()
    return sid


def _problems(path) -> list[str]:
    s = st.open_store(path)
    try:
        return [str(p) for p in s.verify().problems]
    finally:
        s.close()


def _independent_hash(table, prev, row: dict) -> str:
    """The documented link hash, written out here with hashlib and json alone."""
    import json as _json

    doc = {"table": table, "prev": prev, "row": row}
    text = _json.dumps(doc, sort_keys=True, separators=(",", ":"), ensure_ascii=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def test_each_row_carries_a_hash_chained_to_the_previous_one(target):
    p = target
    sid = _chained(p)
    c = Raw(p)
    rows = c.execute("SELECT id, session_id, step, attempt, type, device, circle, repeat, "
                     "taken, data, chain_prev, chain_hash FROM observations ORDER BY id"
                     ).fetchall()
    prev = "0" * 64
    for r in rows:
        row = dict(zip(["id", "session_id", "step", "attempt", "type", "device", "circle",
                        "repeat", "taken"], r[:9], strict=True))
        row["data"] = __import__("json").loads(r[9])
        assert r[10] == prev and r[11] == _independent_hash("observations", prev, row)
        prev = r[11]
    assert c.execute("SELECT n, head FROM chain_heads WHERE tbl = 'observations'"
                     ).fetchone() == (len(rows), prev)
    c.close()
    s = st.open_store(p)
    v = s.integrity
    assert v.ok and v.rows["observations"] == 6 and v.rows["results"] == 1
    assert v.heads["observations"] == prev and s.get_session(sid).n_excluded == 1
    s.close()


def test_stored_rows_cannot_be_changed_or_deleted_through_sql(target):
    p = target
    _chained(p)
    c = Raw(p)
    for sql, match in [("UPDATE observations SET data = '{}' WHERE id = 1", "cannot be changed"),
                       ("DELETE FROM observations WHERE id = 1", "permanent"),
                       ("UPDATE results SET covariance = '[]'", "cannot be changed"),
                       ("DELETE FROM solutions", "permanent"),
                       ("UPDATE sessions SET operator = 'x'", "cannot be changed"),
                       ("UPDATE instruments SET serial = 'SN-2'", "cannot be changed"),
                       ("UPDATE audit_log SET chain_hash = NULL", "append-only")]:
        with pytest.raises(c.refused, match=match):
            c.execute(sql)
    c.close()
    assert _problems(p) == []


def test_edited_observation_is_named_and_report_export_refused(target, tmp_path):
    from staralign.core import export

    p = target
    sid = _chained(p)
    with st.open_store(p) as s:
        data = {**s.observations(sid)[3].data, "hz_deg": 12.5}
    tamper_any(p, ("UPDATE observations SET data = ? WHERE id = 4", (st._json(data),)))
    assert _problems(p) == ["observation 4 (session 1): its content does not match its hash "
                            "(changed after it was stored)"]
    s = st.open_store(p)  # an altered store still opens and lists, flagged
    assert [x.id for x in s.list_sessions()] == [sid] and s.integrity.sessions() == {sid}
    with pytest.raises(st.TamperedStoreError, match="refusing to export session 1: first "
                       "broken link: observation 4 .session 1.: its content does not match"):
        export.export_session(s, sid, tmp_path / "out.json")
    s.close()
    assert not (tmp_path / "out.json").exists()


def test_doctored_sigma_is_refused_by_report_and_export(target, tmp_path, run_cli):
    """The issue's case: a result's covariance edited to a sigma of 0.02"."""
    p = target
    _chained(p)
    tiny = (np.eye(3) * (0.02 * np.pi / 180 / 3600) ** 2).tolist()
    tamper_any(p, ("UPDATE results SET covariance = ? WHERE id = 1", (st._json(tiny),)))
    for args in (("export", "1", "--out", tmp_path / "x.json"),
                 ("report", "1", "--pdf", tmp_path / "x.pdf")):
        r = run_cli(*args, "--db", p)
        assert r.code == 2, r
        assert "refusing to" in r.err and "result 1 (session 1): its content does not match" \
            in r.err and len(r.err.strip().splitlines()) == 2  # warning at open + refusal
    assert not any(x.name.startswith("x.") for x in tmp_path.iterdir())
    r = run_cli("verify", p)
    assert r.code == 1 and "result 1 (session 1)" in r.out.splitlines()[0]


def test_dropped_trigger_is_detected(target):
    p = target
    if is_pg(p):
        _chained(p)
        with Raw(p) as c:
            c.execute("DROP TRIGGER audit_log_no_update ON audit_log")
        assert _problems(p) == ["schema: trigger audit_log_no_update is missing (dropped): "
                                "audit_log rows are no longer protected"]
        with Raw(p) as c:  # put back as a trigger that protects nothing
            c.execute("CREATE FUNCTION nothing() RETURNS trigger LANGUAGE plpgsql AS "
                      "$$ BEGIN RETURN NEW; END $$")
            c.execute("CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log "
                      "FOR EACH ROW EXECUTE FUNCTION nothing()")
        assert _problems(p) == ["schema: trigger audit_log_no_update differs from the one "
                                "StarAlign creates (altered)"]
        with Raw(p) as c:  # the function behind every refusal made to refuse nothing
            c.execute("DROP TRIGGER audit_log_no_update ON audit_log")
            c.execute("CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log FOR EACH "
                      "ROW EXECUTE FUNCTION staralign_refuse('audit log is append-only')")
            c.execute("CREATE OR REPLACE FUNCTION staralign_refuse() RETURNS trigger LANGUAGE "
                      "plpgsql AS $$ BEGIN RETURN NULL; END $$")
        assert _problems(p) == ["schema: function staralign_refuse differs from the one "
                                "StarAlign creates (altered): the rows it guards are no longer "
                                "protected"]
        return
    _chained(p)
    c = sqlite3.connect(p)
    c.execute("DROP TRIGGER audit_log_no_update")
    c.commit()
    c.close()
    assert _problems(p) == ["schema: trigger audit_log_no_update is missing (dropped): "
                            "audit_log rows are no longer protected"]
    c = sqlite3.connect(p)
    c.execute("CREATE TRIGGER audit_log_no_update BEFORE UPDATE ON audit_log "
              "BEGIN SELECT 1; END")  # put back as a trigger that protects nothing
    c.commit()
    c.close()
    assert _problems(p) == ["schema: trigger audit_log_no_update differs from the one "
                            "StarAlign creates (altered)"]


@pytest.mark.parametrize("which", ["middle", "last", "first"])
def test_deleted_observation_is_detected(target, which):
    p = target
    _chained(p)
    rid = {"middle": 3, "last": 6, "first": 1}[which]
    tamper_any(p, f"DELETE FROM observations WHERE id = {rid}")
    want = {"middle": ["observation 4 (session 1): is not chained to the row before it: a row "
                       "before it was deleted, inserted or moved",
                       "observations: 1 row missing: the chain recorded 6 rows, the table has "
                       "5 (rows deleted)"],
            "last": ["observations: 1 row missing: the chain recorded 6 rows, the table has 5 "
                     "(rows deleted)"],
            "first": ["observation 2 (session 1): is not the first row of the chain: rows "
                      "before it were deleted",
                      "observations: 1 row missing: the chain recorded 6 rows, the table has "
                      "5 (rows deleted)"]}[which]
    assert _problems(p) == want


def test_reordered_observations_are_detected(target):
    """Two readings swapped between steps (their ids exchanged, hashes and all)."""
    p = target
    _chained(p)
    tamper_any(p, "UPDATE observations SET id = -1 WHERE id = 4",
           "UPDATE observations SET id = 4 WHERE id = 5",
           "UPDATE observations SET id = 5 WHERE id = -1")
    probs = _problems(p)
    assert probs[0] == ("observation 4 (session 1): its content does not match its hash "
                        "(changed after it was stored)")
    assert "observation 4 (session 1): is not chained to the row before it: a row before it "\
        "was deleted, inserted or moved" in probs
    assert any(x.startswith("observation 5 (session 1)") for x in probs)


def test_exclusion_flag_changed_without_audit_is_detected(target):
    """``excluded`` may change (reject/restore), so SQL can set it; the audit log says who did
    it and the check catches a flag flipped without a record."""
    p = target
    _chained(p)
    with Raw(p) as c:
        c.execute("UPDATE observations SET excluded = 0 WHERE id = 3")
        c.execute("UPDATE observations SET excluded = 1 WHERE id = 5")
    assert _problems(p) == [
        "observation 3 (session 1): is used again although the audit log says it was excluded",
        "observation 5 (session 1): is excluded from solving without a record in the audit log"]


def test_inserted_row_and_edited_operator_are_detected(target):
    p = target
    _chained(p)
    tamper_any(p, "INSERT INTO observations (session_id, step, attempt, type, device, taken, data) "
              "VALUES (1, 99, 0, 'sighting', 'T1', 't', '{}')",
           "UPDATE sessions SET operator = 'nobody' WHERE id = 1")
    assert _problems(p) == [
        "session 1: its content does not match its hash (changed after it was stored)",
        "observation 7 (session 1): has no hash (inserted outside StarAlign)",
        "observations: 1 row more than the chain recorded (6): rows added outside StarAlign"]


def test_verify_cli(target, tmp_path, run_cli):
    import json

    p = target
    _chained(p)
    r = run_cli("verify", p)
    assert r.code == 0 and r.out.startswith(f"{p}: ok, ") and "observations" in r.out
    r = run_cli("verify", p, "--json")
    doc = json.loads(r.out)
    assert r.code == 0 and doc["ok"] and doc["schema_version"] == 7 and doc["problems"] == []
    tamper_any(p, "UPDATE audit_log SET why = 'nothing' WHERE what = 'observation.exclude'")
    before = None if is_pg(p) else _digest(p)
    r = run_cli("verify", p, "--json")
    doc = json.loads(r.out)
    assert r.code == 1 and not doc["ok"]
    assert doc["first_broken_link"]["table"] == "audit_log" and doc["first_broken_link"][
        "message"].startswith("audit entry 2 (session 1): its content does not match")
    r = run_cli("verify", p)
    assert r.code == 1 and r.out.splitlines()[0] == (
        f"{p}: ALTERED: first broken link: audit entry 2 (session 1): its content does not "
        "match its hash (changed after it was stored)")
    if before:
        assert _digest(p)[:2] == before[:2]  # verify writes nothing
    r = run_cli("verify", tmp_path / "none.db")
    assert r.code == 2 and "no StarAlign database" in r.err


def test_schema_5_store_is_chained_by_the_migration(target, run_cli):
    """Rows stored before schema 6 get their chain when the store is first opened for
    writing; ``verify`` (read-only) calls a schema 5 store not chained and leaves it so (a
    file is migrated in memory for reading; a PostgreSQL database is not, it says how)."""
    p = target
    c = at_schema(p, 5)
    c.execute("INSERT INTO stands (name, created) VALUES ('A', 't')")
    c.execute("INSERT INTO sessions (uuid, operator, stand_id, operation, started, status) "
              "VALUES ('u-1', 'o', 1, 'op', 't', 'complete')")
    for k in range(4):
        c.execute("INSERT INTO observations (session_id, step, type, device, taken, data, "
                  "excluded) VALUES (1, ?, 'sighting', 'T1', 't', ?, ?)",
                  (k, f'{{"type": "sighting", "hz_deg": {k}}}', int(k == 1)))
    c.execute("INSERT INTO audit_log (at, who, what) VALUES ('t', 'o', 'session.create')")
    c.close()
    if is_pg(p):
        with pytest.raises(st.StoreReadOnlyError, match="has schema 5; open it once for "
                           "writing"):
            st.open_store(p, read_only=True)
        with Raw(p) as c:
            assert c.execute("SELECT value FROM staralign_meta WHERE key = 'schema_version'"
                             ).fetchone() == ("5",)
    else:
        before = _digest(p)
        r = run_cli("verify", p)
        assert r.code == 1 and "not chained: schema 5" in r.out and _digest(p) == before
        s = st.open_store(p, read_only=True)  # read-only: migrated in memory, file untouched
        assert s.schema_version == 7 and s.integrity.ok and s.get_session(1).n_excluded == 1
        s.close()
        assert _digest(p) == before
    s = st.open_store(p)
    assert s.stored_schema_version == 5 and s.schema_version == 7 and s.integrity.ok
    (mig,) = [a for a in s.audit_log() if a.what == "store.chain"]
    assert mig.ref == {"from_schema": 5, "observations_upto": 4, "excluded": [2]}
    s.close()
    assert run_cli("verify", p).code == 0
    with Raw(p) as c:
        c.execute("UPDATE observations SET excluded = 0 WHERE id = 2")
    assert _problems(p) == ["observation 2 (session 1): is used again although the audit log "
                            "says it was excluded"]


def test_sessions_listing_cannot_be_forged_by_stored_text(target, run_cli):
    """Operator and stand text that got into a store (through an older StarAlign or another
    program) is shown escaped: it cannot add a row or drive the terminal."""
    p = target
    s = st.open_store(p)
    s.create_session(operator="eve\n   2  complete       40/40    1  2026-01-01", setup={},
                     stand="stand \x1b[2J\x1b[31mA", operation="op\u202egnp.exe")
    s.close()
    r = run_cli("sessions", "--db", p)
    assert r.code == 0
    lines = r.out.splitlines()
    assert len(lines) == 2 and "\x1b" not in r.out and "\u202e" not in r.out
    assert "eve\\n" in lines[1] and "\\u202e" in lines[1]
    r = run_cli("sessions", "--db", p, "--json")
    assert "\x1b" not in r.out and "\n   2  complete" not in r.out


# --------------------------------------------------------------------------- storage faults
# SQLite only: a full or read-only file system and file permissions are a file's faults; a
# PostgreSQL server's are its administrator's (test_store_pg covers a lost connection).

@pytest.fixture
def mounts(tmp_path):
    from store_helpers import Mounts

    m = Mounts(tmp_path)
    yield m
    m.close()


def test_full_store_is_a_one_line_error_and_keeps_what_was_stored(tmp_path):
    """A real SQLITE_FULL (the page limit reached, as a full disk gives it): a
    :class:`StoreFullError` naming the file, nothing of the failed write stored, the store
    intact and usable again once there is room."""
    p = tmp_path / "s.db"
    sid = _filled(p, n_obs=3)
    s = st.open_store(p)
    pages = s._conn.execute("PRAGMA page_count").fetchone()[0]
    s._conn.execute(f"PRAGMA max_page_count = {pages}")
    big = {"type": "sighting", "theodolite": "T1", "pad": "y" * 20000}
    with pytest.raises(st.StoreFullError) as ei:
        s.add_observation(sid, 3, big, device="T1")
    msg = str(ei.value)
    assert msg.startswith(f"{p}: the disk is full (SQLITE_FULL) while storing an observation")
    assert "\n" not in msg
    assert len(s.observations(sid)) == 3 and s.verify().ok
    s._conn.execute("PRAGMA max_page_count = 1073741823")
    assert s.add_observation(sid, 3, big, device="T1") > 0
    assert s.verify().ok
    s.close()


def _scan(run_cli, db, *more):
    return run_cli("scan", "--simulated", "--db", db, "--points", "14", "--seed", "3", *more)


@pytest.mark.parametrize("free_kib", [24, 160])
def test_full_disk_scan_and_resume_fail_with_one_line_and_resume_later(mounts, run_cli,
                                                                         free_kib):
    """A real full disk (a small tmpfs filled up). With almost nothing left the store opens
    read-only (SQLite cannot even make its shared-memory index) and a scan is refused at
    once; with a little room the scan starts and its next write meets SQLITE_FULL. Either way
    one error line naming the file and the cause, every stored reading kept, the chain intact,
    and the session resumes once there is room."""
    from store_helpers import fill

    d = mounts.tmpfs("4m")
    db = d / "s.db"
    assert _scan(run_cli, db).code == 0
    fill(d, leave=free_kib * 1024)
    r = _scan(run_cli, db)
    assert r.code == 2, r
    (line,) = r.err.strip().splitlines()
    assert line.startswith(f"staralign: error: {db}: the disk is full"), line
    s = st.open_store(db)  # a full disk does not stop reading
    sessions = s.list_sessions()
    assert s.integrity.ok
    s.close()
    assert len(sessions) == (1 if free_kib < 64 else 2)
    if len(sessions) == 2:   # the second session got started: resume fails the same way
        assert "(SQLITE_FULL) while storing an observation" in line
        assert line.endswith("session 2 can be resumed once the fault is cleared "
                             "(`staralign resume 2`)")
        # stopped part-way (its status could not be stored either)
        assert sessions[1].n_observations < sessions[1].planned_steps
        r = run_cli("resume", "2", "--db", db)
        assert r.code == 2 and len(r.err.strip().splitlines()) == 1
        assert r.err.startswith(f"staralign: error: {db}: the disk is full")
    for f in d.glob(".filler*"):
        f.unlink()
    if len(sessions) == 2:
        r = run_cli("resume", "2", "--db", db)
    else:
        r = _scan(run_cli, db)
    assert r.code == 0, r
    s = st.open_store(db)
    done = s.list_sessions()
    assert [x.effective_status for x in done] == ["complete", "complete"]
    assert s.integrity.ok
    assert [len(s.observations(x.id)) for x in done] == [x.planned_steps for x in done]
    s.close()


def test_store_on_read_only_media_is_listed_exported_reported_not_written(mounts, run_cli,
                                                                          tmp_path):
    d = mounts.tmpfs("4m")
    db = d / "s.db"
    assert _scan(run_cli, db).code == 0
    assert _scan(run_cli, db).code == 0
    assert run_cli("reject", "2", "3", "--reason", "to resume", "--db", db).code == 0
    # a second store frozen with its last commits still in the write-ahead log
    s = st.open_store(d / "w.db")
    s._conn.execute("PRAGMA wal_autocheckpoint = 0")
    sid = s.create_session(operator="o", stand="A", operation="op", setup={})
    s.add_observation(sid, 0, {"type": "sighting", "hz_deg": 1.0}, device="T1")
    import shutil
    shutil.copyfile(d / "w.db", d / "p.db")
    shutil.copyfile(d / "w.db-wal", d / "p.db-wal")
    s.close()
    mounts.read_only(d)
    listing = sorted(os.listdir(d))
    assert st.read_only_reason(db) == "its file system is mounted read-only"
    assert st.inspect_file(db) == "store" and st.inspect_file(d / "p.db") == "store"
    r = run_cli("sessions", "--db", db)
    assert r.code == 0 and "complete" in r.out.splitlines()[1], r
    p = st.open_store(d / "p.db")
    assert p.read_only and [o.step for o in p.observations(1)] == [0] and p.integrity.ok
    p.close()
    assert run_cli("verify", db).code == 0
    r = run_cli("export", "1", "--db", db, "--out", tmp_path / "e.json")
    assert r.code == 0, r
    r = run_cli("report", "1", "--db", db, "--pdf", tmp_path / "r.pdf",
                env={"QT_QPA_PLATFORM": "offscreen"})
    assert r.code == 0 and (tmp_path / "r.pdf").read_bytes().startswith(b"%PDF"), r
    r = run_cli("resume", "1", "--db", db)
    assert r.code == 2 and "already complete" in r.err
    for args in (("scan", "--simulated", "--db", db, "--points", "14"),
                 ("resume", "2", "--db", db),
                 ("reject", "1", "3", "--reason", "test", "--db", db)):
        r = run_cli(*args)
        assert r.code == 2, r
        (line,) = r.err.strip().splitlines()
        assert line.startswith(f"staralign: error: {db} is read-only (its file system is "
                               "mounted read-only)"), line
    r = run_cli("scan", "--simulated", "--db", d / "new.db", "--points", "14")
    assert r.code == 2 and f"cannot create a store at {d / 'new.db'}" in r.err
    assert sorted(os.listdir(d)) == listing


def test_read_only_file_for_an_ordinary_user(tmp_path):
    """A store file without write permission (root ignores permissions, so the commands run
    as user nobody): listed and verified, writes refused in one line naming the cause."""
    import shutil
    import tempfile

    if os.geteuid() != 0 or shutil.which("setpriv") is None:
        pytest.skip("needs root and setpriv to run a command as another user")
    sid = _chained(tmp_path / "s.db")
    with st.open_store(tmp_path / "s.db") as s:
        s.set_status(sid, "complete")
    d = tempfile.mkdtemp(prefix="staralign-ro-")
    try:
        os.chmod(d, 0o755)
        db = os.path.join(d, "s.db")
        shutil.copyfile(tmp_path / "s.db", db)
        os.chmod(db, 0o444)

        def as_nobody(*args):
            return subprocess.run(["setpriv", "--reuid=65534", "--regid=65534",
                                   "--clear-groups", sys.executable, "-m", "staralign.app",
                                   *args], capture_output=True, text=True, cwd=d, timeout=120)
        r = as_nobody("sessions", "--db", db)
        assert r.returncode == 0 and "ivanov" in r.stdout, r.stderr
        r = as_nobody("verify", db)
        assert r.returncode == 0 and "ok" in r.stdout, r.stderr
        for args in (("reject", str(sid), "1", "--reason", "test", "--db", db),
                     ("scan", "--simulated", "--db", db, "--points", "14")):
            r = as_nobody(*args)
            assert r.returncode == 2 and r.stderr.strip() == (
                f"staralign: error: {db} is read-only (the file is not writable): it can be "
                "listed, exported, reported and verified, not written"), (args, r.stderr)
        assert sorted(os.listdir(d)) == ["s.db"]
    finally:
        shutil.rmtree(d, ignore_errors=True)


def test_verify_while_another_process_writes_sees_no_alteration(target):
    """Verification reads one snapshot: observations committed by a scan in another process
    meanwhile never look like rows added behind the chain's back."""
    p = target
    sid = _filled(p, n_obs=1)
    code = (f"from staralign.core import store as st\n"
            f"s = st.open_store({str(p)!r})\n"
            f"for k in range(1, 150):\n"
            f"    s.add_observation({sid}, k, {{'type': 'sighting', 'hz_deg': k}}, device='T1')\n"
            f"    s.audit('test.tick', session_id={sid})\n")
    writer = subprocess.Popen([sys.executable, "-c", code])
    s = st.open_store(p)
    seen = set()
    try:
        while writer.poll() is None:
            v = s.verify()
            assert v.problems == [], v.problems
            seen.add(v.rows.get("observations"))
    finally:
        writer.wait(timeout=120)
    assert writer.returncode == 0 and len(seen) > 3  # it really ran while rows came in
    assert s.verify().ok and len(s.observations(sid)) == 150
    s.close()


def _editable_cells(path):
    """Every (table, id, column) of a permanent column of a chained row."""
    from staralign.core import ledger

    with Raw(path) as c:
        return [(t, rid, col) for t, cols in ledger.CHAINED.items()
                for (rid,) in c.execute(f"SELECT id FROM {t} ORDER BY id").fetchall()
                for col in cols if col != "id"]


def _nudged(old):
    """``old`` with its last digit changed (the smallest edit), or None without a digit."""
    text = str(old)
    digits = [i for i, ch in enumerate(text) if ch.isdigit()]
    if not digits:
        return None
    i = digits[-1]
    value = text[:i] + str((int(text[i]) + 1) % 10) + text[i + 1:]
    return int(value) if isinstance(old, int) else value


def _edit_and_verify_pg(s, table, rid, col, value):
    """On PostgreSQL: the edit (as the superuser, no trigger firing) and the verification in
    one transaction of the store's own connection, rolled back after: the problems, or None
    when the database refuses such a value (types, NOT NULL, UNIQUE) or it changes nothing."""
    import psycopg

    out = None
    try:
        with s._lock, s._conn.raw.transaction():
            c = s._conn
            c.execute("SET LOCAL session_replication_role = replica")
            (old,) = c.execute(f"SELECT {col} FROM {table} WHERE id = ?", (rid,)).fetchone()
            if value == "nudge":
                value = _nudged(old)
                if value is None:
                    raise psycopg.Rollback()
            c.execute(f"UPDATE {table} SET {col} = ? WHERE id = ?", (value, rid))
            (now,) = c.execute(f"SELECT {col} FROM {table} WHERE id = ?", (rid,)).fetchone()
            if now != old:
                out = s._verify().problems
            raise psycopg.Rollback()
    except (sqlite3.IntegrityError, st.StoreError):
        return None
    return out


def test_any_single_edit_of_a_stored_value_is_detected_and_named(target, tmp_path):
    """Hypothesis picks any permanent cell of any chained row and a new value for it (text,
    number, NULL, a JSON number nudged in its last digit); after the edit (triggers dropped
    and put back; on PostgreSQL, not fired) verification names that very row."""
    import shutil

    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as hs
    from store_helpers import tamper

    base = target if is_pg(target) else tmp_path / "base.db"
    _chained(base)
    cells = _editable_cells(base)
    n = [0]
    pg = st.open_store(base) if is_pg(base) else None

    @settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
    @given(cell=hs.sampled_from(cells),
           value=hs.one_of(hs.none(), hs.integers(-5, 10 ** 6), hs.floats(allow_nan=False),
                           hs.text(max_size=8), hs.just("nudge")))
    def check(cell, value):
        table, rid, col = cell
        if pg is not None:
            probs = _edit_and_verify_pg(pg, table, rid, col, value)
            assert probs is None or any(x.table == table and x.id == rid for x in probs), (
                cell, value, probs)
            return
        n[0] += 1
        p = tmp_path / f"e{n[0]}.db"
        shutil.copyfile(base, p)
        c = sqlite3.connect(p)
        (old,) = c.execute(f"SELECT {col} FROM {table} WHERE id = ?", (rid,)).fetchone()
        c.close()
        if value == "nudge":   # the smallest change: one digit of a number inside the text
            value = _nudged(old)
            if value is None:
                return
        try:
            tamper(p, (f"UPDATE {table} SET {col} = ? WHERE id = ?", (value, rid)))
        except sqlite3.IntegrityError:   # NOT NULL, UNIQUE...: no such edit can be made
            return
        c = sqlite3.connect(p)
        (now,) = c.execute(f"SELECT {col} FROM {table} WHERE id = ?", (rid,)).fetchone()
        c.close()
        if now == old and type(now) is type(old):   # the column's affinity undid the edit
            return
        s = st.open_store(p)
        try:
            probs = s.verify().problems
        finally:
            s.close()
        assert any(x.table == table and x.id == rid for x in probs), (cell, old, value, probs)
    try:
        check()
    finally:
        if pg is not None:
            pg.close()


def test_migration_to_the_chain_killed_at_random_moments_leaves_schema_5_or_6(tmp_path):
    """SQLite only: the file's own atomicity (a PostgreSQL migration is one server transaction,
    rolled back by the server when its client dies).

    SIGKILL while a schema 5 store with 3,000 readings is being chained: each time the file
    is the intact schema 5 store (nothing of the migration) or the whole schema 6 one; the
    next open finishes it and every reading is there."""
    import pathlib
    import random
    import signal
    import time

    p = tmp_path / "v5.db"
    c = sqlite3.connect(p, isolation_level=None)
    st._apply_migrations(c, upto=5)
    c.execute("PRAGMA journal_mode = WAL")
    c.execute("INSERT INTO stands (name, created) VALUES ('A', 't')")
    c.execute("INSERT INTO sessions (uuid, operator, stand_id, operation, started, status) "
              "VALUES ('u-1', 'o', 1, 'op', 't', 'complete')")
    c.execute("BEGIN")
    for k in range(3000):
        c.execute("INSERT INTO observations (session_id, step, type, device, taken, data) "
                  "VALUES (1, ?, 'sighting', 'T1', 't', ?)", (k, f'{{"hz_deg": {k}}}'))
    c.execute("COMMIT")
    c.close()
    import shutil

    probe = tmp_path / "probe.db"  # how long the migration takes on this machine, now
    shutil.copy(p, probe)
    t0 = time.perf_counter()
    st.open_store(probe).close()
    took = time.perf_counter() - t0
    pristine = tmp_path / "pristine.db"
    shutil.copy(p, pristine)
    rng = random.Random(5)
    versions = []
    window = 0.6 * took
    code = (f"from staralign.core import store as st\nprint('go', flush=True)\n"
            f"st.open_store({str(p)!r}).close()\n")
    for _ in range(6):
        if versions[-1:] == [7]:
            # migrated whole before the kill: the schema 5 file again, and a shorter wait
            # (a loaded machine times the probe slower than the child runs)
            for side in ("-wal", "-shm"):
                pathlib.Path(str(p) + side).unlink(missing_ok=True)
            shutil.copy(pristine, p)
            window /= 2
        if versions.count(5) >= 2 and len(versions) >= 4:
            break
        proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                                text=True)
        assert proc.stdout.readline().strip() == "go"  # it is opening the store now
        time.sleep(rng.uniform(0.0, window))  # a kill within the migration
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        proc.stdout.close()
        c = sqlite3.connect(f"file:{p}?mode=ro", uri=True)
        try:
            assert c.execute("PRAGMA integrity_check").fetchone() == ("ok",)
            version = c.execute("PRAGMA user_version").fetchone()[0]
            assert c.execute("SELECT COUNT(*) FROM observations").fetchone()[0] == 3000
            cols = [r[1] for r in c.execute("PRAGMA table_info(observations)")]
            assert ("chain_hash" in cols) == (version >= 6)  # 7: 6 and the certificates
            if version >= 6:
                assert c.execute("SELECT COUNT(*) FROM observations WHERE chain_hash IS NULL"
                                 ).fetchone()[0] == 0
        finally:
            c.close()
        versions.append(version)
    s = st.open_store(p)
    assert s.schema_version == 7 and s.integrity.ok and len(s.observations(1)) == 3000
    s.close()
    assert 5 in versions, versions  # some kills did land while it was being chained


def test_reasons_and_login_names_are_plain_text_in_the_audit_log(target, monkeypatch):
    """A reason with a bidi override or a C1 control is refused; a login name that is not
    plain text reaches the audit log escaped (core.text.display), never raw."""
    for bad in ("moved \u202etable", "noi\x85se", "zero\u200bwidth"):
        with pytest.raises(ValueError):
            st.check_reason(bad)
    monkeypatch.setattr(st.getpass, "getuser", lambda: "op\x1b[31m\u202e")
    s = st.open_store(target)
    sid = s.create_session(operator="op", stand="B", operation="op2a", setup={})
    whos = [e.who if hasattr(e, "who") else e["who"] for e in s.audit_log(sid)]
    s.close()
    assert whos and all("\x1b" not in w and "\u202e" not in w for w in whos), whos


# --------------------------------------------------------------------------- choosing the store

def _profile_with_store(folder, store):
    """A stand profile file (the ``stand new`` template) whose ``"store"`` is ``store``."""
    import json

    from staralign.core import stand

    doc = stand.to_dict(stand.loads(stand.template_text()))
    if store is not None:
        doc["store"] = store
    p = folder / "stand.json"
    p.write_text(json.dumps(doc), encoding="utf-8")
    return p


@pytest.fixture
def user_dirs(tmp_path, monkeypatch):
    """Empty per-user data and config folders (XDG), ``$STARALIGN_DB`` unset."""
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "data"))
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "config"))
    monkeypatch.delenv(st.STORE_ENV, raising=False)
    return tmp_path


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="XDG folders are Linux's")
def test_store_is_chosen_by_db_then_stand_then_user_setting_then_default(user_dirs,
                                                                        monkeypatch):
    import argparse
    import json

    from staralign.app.commands.sessions import choose_db
    from staralign.core import stand

    d = user_dirs
    settings = d / "config" / "staralign" / "settings.json"
    assert st.user_settings_path() == settings
    assert st.choose_store() == (d / "data" / "staralign" / "staralign.sqlite", "default")
    settings.parent.mkdir(parents=True)
    settings.write_text(json.dumps({"store": "~/lab.sqlite"}))
    home = os.path.expanduser("~")
    assert st.choose_store() == (os.path.join(home, "lab.sqlite"), str(settings))
    monkeypatch.setenv(st.STORE_ENV, "postgresql://qa@db.lab/staralign")
    assert st.choose_store() == ("postgresql://qa@db.lab/staralign", "$STARALIGN_DB")
    (d / "st").mkdir()
    prof = stand.load(_profile_with_store(d / "st", "stand-a.sqlite"))
    assert prof.store == "stand-a.sqlite"   # relative: beside the profile
    assert st.choose_store(None, prof) == (str(d / "st" / "stand-a.sqlite"),
                                           f"stand profile {d / 'st' / 'stand.json'}")
    assert st.choose_store("x.db", prof) == ("x.db", "--db")
    url_prof = stand.load(_profile_with_store(d / "st", "postgresql://op@db.lab/sa"))
    assert st.choose_store(None, url_prof)[0] == "postgresql://op@db.lab/sa"
    plain = stand.load(_profile_with_store(d / "st", None))
    assert plain.store == "" and st.choose_store(None, plain)[1] == "$STARALIGN_DB"
    # the commands: --db, else --stand's store, else the user setting (args.db set to it)
    args = argparse.Namespace(db=None, stand=str(d / "st" / "stand.json"))
    choose_db(args)
    assert args.db == "postgresql://qa@db.lab/staralign"
    _profile_with_store(d / "st", "stand-a.sqlite")
    args = argparse.Namespace(db=None, stand=str(d / "st" / "stand.json"))
    choose_db(args)
    assert args.db == str(d / "st" / "stand-a.sqlite")
    args = argparse.Namespace(db="given.db", stand=str(d / "st" / "stand.json"))
    choose_db(args)
    assert args.db == "given.db"
    monkeypatch.delenv(st.STORE_ENV)
    args = argparse.Namespace(db=None)
    choose_db(args)
    assert args.db == os.path.join(home, "lab.sqlite")
    # a bad setting is one line naming where it is
    settings.write_text("[1, 2]")
    with pytest.raises(st.StoreError, match=f"{settings}: the user settings must be a JSON "
                       "object"):
        st.choose_store()
    settings.write_text(json.dumps({"store": 5}))
    with pytest.raises(st.StoreError, match="must be a file name or a postgresql:// URL"):
        st.choose_store()
    monkeypatch.setenv(st.STORE_ENV, "a\nb.db")
    with pytest.raises(st.StoreError, match="STARALIGN_DB"):
        st.choose_store()
    with pytest.raises(stand.StandFormatError, match="store"):
        stand.load(_profile_with_store(d / "st", ["not", "text"]))


def test_commands_and_gui_use_the_chosen_store(user_dirs, monkeypatch, run_cli):
    """``sessions`` with no ``--db`` lists the store of ``$STARALIGN_DB`` (then the settings
    file's); the GUI's backend takes the stand profile's store, else the user's setting."""
    import json

    from staralign.app.gui.backend import Backend

    d = user_dirs
    env_db, file_db = d / "env.sqlite", d / "file.sqlite"
    for db, who in ((env_db, "env-op"), (file_db, "file-op")):
        with st.open_store(db) as s:
            s.create_session(operator=who, stand="A", operation="op", setup={})
    monkeypatch.setenv(st.STORE_ENV, str(env_db))
    r = run_cli("sessions")
    assert r.code == 0 and "env-op" in r.out and "file-op" not in r.out, r
    monkeypatch.delenv(st.STORE_ENV)
    st.user_settings_path().parent.mkdir(parents=True)
    st.user_settings_path().write_text(json.dumps({"store": str(file_db)}))
    r = run_cli("sessions", "--json")
    assert r.code == 0 and [x["operator"] for x in json.loads(r.out)] == ["file-op"], r
    r = run_cli("sessions", "--db", env_db, "--json")
    assert [x["operator"] for x in json.loads(r.out)] == ["env-op"]
    (d / "st").mkdir()
    assert Backend(str(_profile_with_store(d / "st", None))).db_path() == str(file_db)
    assert Backend(str(_profile_with_store(d / "st", "here.sqlite"))).db_path() == str(
        d / "st" / "here.sqlite")
    assert Backend(str(_profile_with_store(d / "st", "here.sqlite")),
                   db=str(env_db)).db_path() == str(env_db)
    (d / "st" / "broken.json").write_text("{")
    assert Backend(str(d / "st" / "broken.json")).db_path() == str(file_db)
    st.user_settings_path().write_text("{broken")
    r = run_cli("sessions")
    assert r.code == 2 and r.err.startswith(f"staralign: error: {st.user_settings_path()}: "
                                            "not JSON"), r


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="XDG folders are Linux's")
def test_store_use_and_which_cli(user_dirs, monkeypatch, run_cli):
    import json

    d = user_dirs
    default = d / "data" / "staralign" / "staralign.sqlite"
    r = run_cli("store", "which")
    assert r.code == 0 and r.out.strip() == f"{default}  (chosen by default)", r
    settings = st.user_settings_path()
    settings.parent.mkdir(parents=True)
    settings.write_text(json.dumps({"theme": "dark"}))
    monkeypatch.chdir(d)
    r = run_cli("store", "use", "lab.sqlite")
    assert r.code == 0, r
    assert json.loads(settings.read_text()) == {"store": str(d / "lab.sqlite"), "theme": "dark"}
    assert run_cli("store", "which").out.strip() == f"{d / 'lab.sqlite'}  (chosen by {settings})"
    r = run_cli("store", "use", "postgresql://qa:secret@db.lab/sa")
    assert r.code == 0 and "secret" not in r.out and "qa:***@db.lab" in r.out, r
    assert st.choose_store() == ("postgresql://qa:secret@db.lab/sa", str(settings))
    r = run_cli("store", "which", "--stand", _profile_with_store(d, "here.sqlite"))
    assert r.out.strip() == f"{d / 'here.sqlite'}  (chosen by stand profile {d / 'stand.json'})"
    monkeypatch.setenv(st.STORE_ENV, str(d / "env.sqlite"))
    assert run_cli("store", "which").out.strip() == f"{d / 'env.sqlite'}  (chosen by " \
        "$STARALIGN_DB)"
    assert run_cli("store", "which", "--db", "x.db").out.strip() == "x.db  (chosen by --db)"
    r = run_cli("store", "use", "--clear")
    assert r.code == 0 and json.loads(settings.read_text()) == {"theme": "dark"}
    assert run_cli("store", "use").code == 2
    r = run_cli("store", "use", "two\nlines.db")
    assert r.code == 2 and len(r.err.strip().splitlines()) == 1, r
