"""Bench: the session store on SQLite and on PostgreSQL (issue 18).

    .venv/bin/python tests/bench/bench_store.py [--full] [--writers 1,8,32] [--sessions N]
                                               [--pg postgresql://...] [--json]
    .venv/bin/python tests/bench/bench_store.py --round-trips [N]

0. **Round trips** (``--round-trips``, PostgreSQL only): one process stores N observations
   through ``PgStore.add_observation`` (libpq pipeline) and N through the statement-at-a-time
   path it replaced (``SqliteStore.add_observation``, which the PostgreSQL store inherits:
   eight round trips), alternating in blocks of 20; reported for each: the network waits per
   write (counted in libpq's protocol trace: each time the client, having sent, waits for the
   server) and the p50 / p99 latency of one call.

1. **Concurrent writers**: N processes (a stand each, forked from the bench with the store's
   modules imported: 2 x 41 interpreter start-ups no longer dominate the run) open the store,
   create a session and, released together, store observations one by one through
   ``add_observation`` (each its own durable transaction: what a scan does). Reported:
   observations per second over all writers (committed observations / wall time from the
   release to the last commit) and the p50 / p99 latency of one ``add_observation`` call (the
   operator's acknowledgement waits for it). 200 / 50 / 25 observations per writer for 1 / 8 /
   32 writers by default (1,400 per backend; the commits' flushes make this part as slow as
   the shared disk: 7.6-40 s at load ~3.5 with twice as many), ``--full`` twice as many.
2. **Campaign read**: a store holding 300 complete sessions (1,000 with ``--full``: making,
   copying to PostgreSQL and reading them took 40 s of a 55 s run at load ~3.5; the read time
   grows linearly with the sessions), each a real simulated op 2a session cloned through the
   store's API (own uuid, own chain links), is read the way a campaign reads it
   (``core.campaign._read_store``: open the store, which verifies the whole chain, and build
   each session's observation document); and ``list_sessions`` alone.

PostgreSQL: a throwaway cluster started for the bench (``tests/pg_server.py``, the server's
defaults: ``fsync`` and ``synchronous_commit`` on), or ``--pg URL`` (an empty database).
SQLite: a file on the repository's file system (WAL, ``synchronous=FULL``). The machine's load
average is printed with the figures (a shared machine makes them noisy).
"""
from __future__ import annotations

import argparse
import contextlib
import io
import json
import multiprocessing as mp
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))  # tests/ (pg_server, store_helpers)

import benchenv  # noqa: E402

RUN = benchenv.start("bench_store")  # one BLAS thread, as the entry points (before numpy)

OBS = {"type": "theodolite", "theodolite": "T1", "hz_deg": 211.955418, "v_deg": 90.906177,
       "circle": "L", "repeat": 0, "target": "star"}


def writer(conn, target: str, n: int, k: int) -> None:
    """One stand (a forked process): open the store, create a session, wait for the release,
    store ``n`` observations one by one, send the times back."""
    from staralign.core import store as st

    s = st.open_store(target)
    sid = s.create_session(operator=f"bench {k}", stand=f"stand {k}", operation="bench",
                           setup={"bench": k})
    conn.send("ready")
    conn.recv()
    lat = []
    t0 = time.time()
    for step in range(n):
        a = time.perf_counter()
        s.add_observation(sid, step, {**OBS, "hz_deg": OBS["hz_deg"] + step * 1e-4},
                          device="T1")
        lat.append(time.perf_counter() - a)
    t1 = time.time()
    s.close()
    conn.send({"t0": t0, "t1": t1, "lat": lat})


def run_writers(target: str, writers: int, per_writer: int) -> dict:
    """``writers`` processes forked from this one (the store's modules already imported: no
    interpreter start-up per stand), released together."""
    ctx = mp.get_context("fork")
    pipes, procs = [], []
    for k in range(writers):
        mine, theirs = ctx.Pipe()
        p = ctx.Process(target=writer, args=(theirs, target, per_writer, k))
        p.start()
        theirs.close()
        pipes.append(mine)
        procs.append(p)
    try:
        for c in pipes:
            if c.recv() != "ready":
                raise RuntimeError("writer failed to start")
        for c in pipes:  # release them together
            c.send("go")
        outs = [c.recv() for c in pipes]
    except EOFError:
        raise RuntimeError("a writer died (its traceback is above)") from None
    finally:
        for p in procs:
            p.join(60)
    lat = sorted(x for o in outs for x in o["lat"])
    wall = max(o["t1"] for o in outs) - min(o["t0"] for o in outs)
    n = len(lat)
    return {"writers": writers, "observations": n, "wall_s": wall, "obs_per_s": n / wall,
            "p50_ms": 1e3 * lat[n // 2], "p99_ms": 1e3 * lat[min(n - 1, int(0.99 * n))],
            "max_ms": 1e3 * lat[-1]}


def round_trips(target: str, n: int) -> list[dict]:
    from staralign.core import store as st
    from store_helpers import traced_waits

    s = st.open_store(target)
    sid = s.create_session(operator="bench", stand="bench", operation="bench", setup={})
    paths = {"pipelined": s.add_observation,
             "statement at a time": lambda *a, **k: st.SqliteStore.add_observation(s, *a, **k)}
    lat: dict[str, list[float]] = {k: [] for k in paths}
    waits = {k: traced_waits(s, lambda f=f, j=j: f(sid, 10 ** 6 + j, OBS, device="T1"))
             for j, (k, f) in enumerate(paths.items())}
    step = 1
    while min(len(v) for v in lat.values()) < n:
        for k, f in paths.items():
            for _ in range(20):
                a = time.perf_counter()
                f(sid, step, OBS, device="T1")
                lat[k].append(time.perf_counter() - a)
                step += 1
    assert s.verify().ok
    s.close()
    out = []
    for k, v in lat.items():
        v = sorted(v)
        out.append({"path": k, "waits_per_write": waits[k], "writes": len(v),
                    "p50_ms": 1e3 * v[len(v) // 2],
                    "p99_ms": 1e3 * v[min(len(v) - 1, int(0.99 * len(v)))]})
    return out


def make_campaign(sqlite_path: str, sessions: int) -> None:
    """``sessions`` complete op 2a sessions: one simulated scan, cloned through the API."""
    from staralign.app import cli
    from staralign.core import store as st

    ref = sqlite_path + ".ref"
    with contextlib.redirect_stdout(io.StringIO()):  # the scan's progress lines
        assert cli.main(["scan", "--simulated", "--db", ref, "--points", "5", "--seed", "3"]) == 0
    r = st.open_store(ref)
    (sess,) = r.list_sessions()
    obs = r.observations(sess.id)
    (sol,) = r.solutions(sess.id)
    res = r.results(sess.id)
    inst = [(i.role, i) for i in r.instruments(sess.id)]
    r.close()
    s = st.open_store(sqlite_path)
    s._conn.execute("PRAGMA synchronous = OFF")  # populating only; the reads are measured
    ids = [(role, s.upsert_instrument(i.kind, i.model, i.serial,
                                      verification_due=i.verification_due)) for role, i in inst]
    for _ in range(sessions):
        sid = s.create_session(operator=sess.operator, stand=sess.stand,
                               operation=sess.operation, setup=sess.setup, params=sess.params,
                               planned_steps=sess.planned_steps, instruments=ids)
        for o in obs:
            s.add_observation(sid, o.step, o.data, device=o.device, taken=o.taken)
        s.add_solution(sid, solver=sol.solver, chi2=sol.chi2, dof=sol.dof,
                       residuals=sol.residuals, summary=sol.summary,
                       results=[{"operation": x.operation, "src": x.src, "dst": x.dst,
                                 "matrix": x.matrix, "covariance": x.covariance,
                                 "covariance_axes": x.covariance_axes} for x in res])
        s.set_status(sid, "complete")
    s.close()


def read_campaign(target: str, sessions: int) -> dict:
    from staralign.core import campaign
    from staralign.core import store as st

    t = time.perf_counter()
    raws = campaign._read_store(target, list(range(1, sessions + 1)))
    t_read = time.perf_counter() - t
    assert len(raws) == sessions and all(r.doc["observations"] for r in raws)
    with st.open_store(target, create=False) as s:
        t = time.perf_counter()
        n = len(s.list_sessions())
        t_list = time.perf_counter() - t
        t = time.perf_counter()
        v = s.verify()
        t_verify = time.perf_counter() - t
    assert n == sessions and v.ok
    return {"sessions": sessions, "campaign_read_s": t_read, "list_sessions_s": t_list,
            "verify_s": t_verify, "rows": sum(v.rows.values())}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--writers", default="1,8,32")
    ap.add_argument("--per-writer", default=None,
                    help="observations per writer for each writer count (default "
                    "1:200,8:50,32:25; --full 1:400,8:100,32:50)")
    ap.add_argument("--sessions", type=int, default=None,
                    help="sessions of the campaign store (default 300, --full 1000)")
    ap.add_argument("--full", action="store_true",
                    help="twice the observations per writer, a campaign of 1000 sessions")
    ap.add_argument("--pg", default=None, help="an empty PostgreSQL database (default: a "
                    "throwaway cluster)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--round-trips", type=int, nargs="?", const=400, default=None,
                    metavar="N", help="only the round-trip comparison, N writes per path")
    a = ap.parse_args()
    if a.round_trips:
        return main_round_trips(a)
    if a.sessions is None:
        a.sessions = 1000 if a.full else 300
    if a.per_writer is None:
        a.per_writer = "1:400,8:100,32:50" if a.full else "1:200,8:50,32:25"
    per = dict(tuple(int(x) for x in kv.split(":")) for kv in a.per_writer.split(","))
    counts = [int(x) for x in a.writers.split(",")]
    from staralign.core import store as st  # imported before the writers are forked

    server = None
    if a.pg is None:
        import pg_server

        t = time.perf_counter()
        server, why = pg_server.start_or_reason()
        if server is None:
            print(f"no PostgreSQL server: {why}; SQLite only", file=sys.stderr)
        else:
            print(f"PostgreSQL cluster started in {time.perf_counter() - t:.1f} s", flush=True)
    out = {"load_before": os.getloadavg(), "cpus": os.cpu_count(), "writers": [],
           "campaign": []}
    tmp = tempfile.mkdtemp(prefix="bench-store-", dir=os.path.dirname(os.path.dirname(HERE)))
    try:
        def pg_db():
            return a.pg if a.pg else (server.new_database("bench") if server else None)
        t = time.perf_counter()
        for n in counts:
            for name in ("sqlite", "postgresql"):
                target = os.path.join(tmp, f"w{n}.db") if name == "sqlite" else pg_db()
                if target is None:
                    continue
                r = run_writers(target, n, per.get(n, 50))
                r.update(backend=name, load=os.getloadavg()[0])
                out["writers"].append(r)
                print(f"{name:10s} writers={n:2d}: {r['obs_per_s']:8.1f} obs/s  p50 "
                      f"{r['p50_ms']:6.2f} ms  p99 {r['p99_ms']:7.2f} ms  ({r['observations']} "
                      f"obs, load {r['load']:.1f})", flush=True)
        print(f"writers: {time.perf_counter() - t:.1f} s", flush=True)
        lite = os.path.join(tmp, "campaign.db")
        t = time.perf_counter()
        make_campaign(lite, a.sessions)
        print(f"campaign store of {a.sessions} sessions made in {time.perf_counter() - t:.0f} s",
              flush=True)
        targets = [("sqlite", lite)]
        pg = pg_db()
        if pg:
            from staralign.core import store_copy

            t = time.perf_counter()
            with st.open_store(lite) as s, st.open_store(pg) as d:
                store_copy.copy_store(s, d)
            print(f"copied to PostgreSQL in {time.perf_counter() - t:.1f} s", flush=True)
            targets.append(("postgresql", pg))
        for name, target in targets:
            r = read_campaign(target, a.sessions)
            r.update(backend=name, load=os.getloadavg()[0])
            out["campaign"].append(r)
            print(f"{name:10s} campaign of {r['sessions']} sessions ({r['rows']} rows): read "
                  f"{r['campaign_read_s']:.2f} s (open + verify + documents), list_sessions "
                  f"{r['list_sessions_s']:.3f} s, verify {r['verify_s']:.2f} s  "
                  f"(load {r['load']:.1f})", flush=True)
    finally:
        import shutil

        shutil.rmtree(tmp, ignore_errors=True)
        if server is not None:
            server.stop()
    out["load_after"] = os.getloadavg()
    if a.json:
        print(json.dumps(out, indent=2))
    RUN.finish()
    return 0


def main_round_trips(a) -> int:
    import pg_server

    server = None
    target = a.pg
    if target is None:
        server, why = pg_server.start_or_reason()
        if server is None:
            print(f"no PostgreSQL server: {why}", file=sys.stderr)
            return 1
        target = server.new_database("rt")
    try:
        load = os.getloadavg()[0]
        rows = round_trips(target, a.round_trips)
        for r in rows:
            print(f"postgresql add_observation, {r['path']:20s}: {r['waits_per_write']} round "
                  f"trips per write, p50 {r['p50_ms']:.2f} ms, p99 {r['p99_ms']:.2f} ms "
                  f"({r['writes']} writes, load {load:.1f} -> {os.getloadavg()[0]:.1f})")
        if a.json:
            print(json.dumps(rows, indent=2))
    finally:
        if server is not None:
            server.stop()
    RUN.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
