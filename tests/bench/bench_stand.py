"""Bench: the statistics of every Stage I result, op 1, op 2a, op 2b and ops 3/4, on the
virtual stand served on ptys through the real GeoCOM and STL/1 drivers (each set-up of one seed
served in this process by ``sim/stand_server``, ``staralign scan --stand FILE --op OP``, then
``--op stage1-op34 --from 1,2,3``), beside the in-process virtual stand
(``staralign scan --simulated --op OP``), over N seeds (plain script, not collected by pytest).

For each seed, path and stored result: the normalised estimation error squared
NEES = e^T C^-1 e (e: rotation error in src axes against the truth, C: the stored covariance);
and the chi-square of the op 3 / op 4 difference that ops 3/4 store (no truth needed).
With a right covariance the NEES is chi-square with 3 degrees of freedom, so the mean of N seeds
is chi-square(3 N) / N: for N = 20 within 2.02..4.17 95 % of the time (the band printed is
computed for the N run). Times are per session (one ``scan`` command, serving excluded).

Stage II rows: for each seed, the op 2a and the stage2-v1 set-ups served on ptys one after the
other, a motorised session of each, then ``scan --op stage2 --from 1,2``; the NEES of
M[body <- st1.internal] by the cube path against the spacecraft truth of the served stand.

    .venv/bin/python tests/bench/bench_stand.py [--full | --seeds N] [--first S] [--stage 1|2|both]
        [--jobs J]
    (default 12 seeds from 0, both stages, 2 processes; --full 20 seeds)

Most of a seed's time is waiting (the drivers' round trips to the served instruments, the
in-process stand's ``socket://`` ports closing): 12 seeds took 57 s one after the other at
load ~2 with 29 s of CPU, so the seeds are shared among ``--jobs`` processes (default 2; each
seed in its own store and temporary folder; per-session times are then measured with the
other process running beside).
"""
from __future__ import annotations

import argparse
import concurrent.futures
import contextlib
import io
import json
import multiprocessing as mp
import os
import sys
import tempfile
import time

import benchenv

RUN = benchenv.start("bench_stand")  # one BLAS thread, as the entry points (before numpy)

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from scipy.stats import chi2  # noqa: E402
from staralign.app import cli  # noqa: E402
from staralign.core import store as st  # noqa: E402
from staralign.sim import stand_server  # noqa: E402
from staralign.sim.stage2 import SpacecraftTruth  # noqa: E402

#: the Stage I sessions in order (session ids 1, 2, 3), then ops 3/4 from them (session 4)
SETUPS = ("op1", "op2a", "op2b")
OPS = [f"stage1-{s}" for s in SETUPS] + ["stage1-op34"]
PTY, VIRTUAL = "pty stand, real drivers", "in-process virtual stand"
#: Stage II: op 2a (session 1) and variant 1 around the spacecraft (session 2), then the chain
STAGE2_SESSIONS = (("op2a", "stage1-op2a"), ("stage2-v1", "stage2-v1"))


def _main(argv: list[str]) -> None:
    out = io.StringIO()
    old_stdin = sys.stdin
    sys.stdin = io.StringIO("")  # nothing to answer: every step is motorised here
    try:
        with contextlib.redirect_stdout(out):
            code = cli.main(argv)
    finally:
        sys.stdin = old_stdin
    if code != 0:
        raise RuntimeError(f"staralign {' '.join(argv)} exited {code}: {out.getvalue()[-500:]}")


def _timed(argv: list[str]) -> float:
    t0 = time.perf_counter()
    _main(argv)
    return time.perf_counter() - t0


def _nees_of_sessions(db: str, truth) -> dict[tuple[str, str], float]:
    """``{(operation, 'M[dst <- src]'): NEES}`` of every result of sessions 1..4 of ``db``;
    ``truth(src, dst)`` is the true ``M[dst <- src]``."""
    out = {}
    s = st.open_store(db, create=False)
    try:
        for sid, op in enumerate(OPS, start=1):
            for r in s.results(sid):
                assert r.covariance_axes == "src", (sid, r.src, r.dst)
                e = Rotation.from_matrix(np.asarray(r.matrix).T @ truth(r.src, r.dst)).as_rotvec()
                out[(op, r.operation, f"M[{r.dst} <- {r.src}]")] = float(
                    e @ np.linalg.solve(np.asarray(r.covariance), e))
        (sol,) = s.solutions(len(OPS))  # the op 3 / op 4 difference, chi-square(3) too
        out[("stage1-op34", "op3 - op4", "difference chi2")] = float(
            sol.summary["two_path"]["chi2"])
    finally:
        s.close()
    return out


def pty_seed(seed: int, work: str) -> tuple[dict, dict]:
    """The three set-ups of ``seed`` served on ptys one after another, a motorised session of
    each through the real drivers, then ops 3/4 from the stored sessions."""
    db = os.path.join(work, f"pty{seed}.db")
    times, doc = {}, None
    for setup in SETUPS:
        served = stand_server.serve_stand(seed, "pty", setup=setup)
        try:
            profile = os.path.join(work, f"stand{seed}-{setup}.json")
            stand_server.write_json_atomic(profile, stand_server.stand_profile(served))
            doc = stand_server.truth_document(served.shared)
            times[f"stage1-{setup}"] = _timed(["scan", "--stand", profile, "--op",
                                               f"stage1-{setup}", "--db", db, "--json-lines"])
        finally:
            served.stop()
    # ops 3/4 take no readings: the profile of the last set-up names the same stand
    times["stage1-op34"] = _timed(["scan", "--stand", profile, "--op", "stage1-op34",
                                   "--from", "1,2,3", "--db", db])
    matrices = {(t["from"], t["to"]): np.asarray(t["matrix"]) for t in doc["transitions"]}

    def truth(src, dst):
        return matrices[(src, dst)] if (src, dst) in matrices else matrices[(dst, src)].T

    return _nees_of_sessions(db, truth), times


def virtual_seed(seed: int, work: str) -> tuple[dict, dict]:
    """The same four sessions on the in-process virtual stand of ``seed``."""
    db = os.path.join(work, f"virtual{seed}.db")
    times = {op: _timed(["scan", "--simulated", "--op", op, "--seed", str(seed), "--db", db])
             for op in OPS[:3]}
    times["stage1-op34"] = _timed(["scan", "--simulated", "--op", "stage1-op34", "--from",
                                   "1,2,3", "--db", db])
    frames = {}
    s = st.open_store(db, create=False)
    try:
        for sid in (1, 2, 3):  # the truth the simulated sessions store in their setup
            frames.update(s.get_session(sid).setup["truth"]["frames"])
    finally:
        s.close()

    def truth(src, dst):
        return (np.asarray(frames[dst]["M_frame_from_stand"])
                @ np.asarray(frames[src]["M_frame_from_stand"]).T)

    return _nees_of_sessions(db, truth), times


def _nees(matrix, covariance, truth) -> float:
    e = Rotation.from_matrix(np.asarray(matrix).T @ truth).as_rotvec()  # src axes
    return float(e @ np.linalg.solve(np.asarray(covariance), e))


def stage2_seed(seed: int, work: str) -> tuple[dict, dict]:
    """The op 2a and stage2-v1 set-ups of ``seed`` served on ptys one after the other, a
    motorised session of each through the real drivers, then ``--op stage2 --from 1,2``:
    the NEES of M[body <- st1.internal] by the cube path against the spacecraft truth."""
    db = os.path.join(work, f"stage2-{seed}.db")
    times, truth_doc = {}, None
    for setup, op in STAGE2_SESSIONS:
        served = stand_server.serve_stand(seed, "pty", setup=setup)
        try:
            profile = os.path.join(work, f"stand{seed}-{setup}.json")
            stand_server.write_json_atomic(profile, stand_server.stand_profile(served))
            truth_doc = stand_server.truth_document(served.shared)
            times[f"{op} (stage2 run)"] = _timed(["scan", "--stand", profile, "--op", op,
                                                  "--db", db, "--json-lines"])
        finally:
            served.stop()
    times["stage2"] = _timed(["scan", "--stand", profile, "--op", "stage2", "--from", "1,2",
                              "--db", db])
    sc = SpacecraftTruth.from_dict(truth_doc["spacecraft"])
    s = st.open_store(db, create=False)
    try:
        (chain,) = [r for r in s.results(3) if (r.src, r.dst) == ("st1.internal", "body")
                    and (r.provenance or {}).get("path") == "cube"]
    finally:
        s.close()
    assert chain.covariance_axes == "src"
    key = ("stage2", "stage2", "M[body <- st1.internal] #cube")
    return {key: _nees(chain.matrix, chain.covariance,
                       sc.transition("st1.internal", "body"))}, times


def band(n: int) -> tuple[float, float]:
    """95 % band of the mean of ``n`` chi-square(3) values: chi-square(3 n) / n quantiles."""
    return chi2.ppf(0.025, 3 * n) / n, chi2.ppf(0.975, 3 * n) / n


def runs_of(stages: str) -> list:
    """(path, per-seed function) of the stages asked for."""
    runs = []
    if stages in ("1", "both"):
        runs += [(PTY, pty_seed), (VIRTUAL, virtual_seed)]
    if stages in ("2", "both"):
        runs += [(PTY, stage2_seed)]
    return runs


def one_seed(seed: int, stages: str) -> list[tuple[str, dict, dict]]:
    """Every run of ``seed`` in a temporary folder of its own: (path, NEES, times) each."""
    with tempfile.TemporaryDirectory() as work:
        return [(path, *fn(seed, work)) for path, fn in runs_of(stages)]


def main(n: int = 20, first: int = 0, stages: str = "both", jobs: int = 1) -> list[dict]:
    nees: dict[str, dict[tuple, list[float]]] = {PTY: {}, VIRTUAL: {}}
    times: dict[str, dict[str, list[float]]] = {PTY: {}, VIRTUAL: {}}
    t_start = time.perf_counter()
    seeds = range(first, first + n)
    if jobs > 1:
        with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=mp.get_context("fork")) as ex:
            per_seed = list(ex.map(one_seed, seeds, [stages] * n))
    else:
        per_seed = [one_seed(seed, stages) for seed in seeds]
    for runs in per_seed:  # in seed order
        for path, values, dts in runs:
            for key, v in values.items():
                nees[path].setdefault(key, []).append(v)
            for op, dt in dts.items():
                times[path].setdefault(op, []).append(dt)
    lo, hi = band(n)
    rows = []
    for path in (PTY, VIRTUAL):
        for (op, label, key), values in nees[path].items():
            a = np.asarray(values)
            rows.append({"path": path, "operation": op, "result": f"{label} {key}",
                         "seeds": len(a), "mean_nees": float(a.mean()),
                         "median_nees": float(np.median(a)), "max_nees": float(a.max()),
                         "expected": [lo, hi], "consistent": bool(lo <= a.mean() <= hi),
                         "seconds_per_session": float(np.mean(times[path][op]))})
            if op == "stage2":  # the variant 1 survey the chain is made from
                rows[-1]["seconds_per_v1_session"] = float(
                    np.mean(times[path]["stage2-v1 (stage2 run)"]))
    print(f"NEES over {n} seeds from {first} (3 dof; 95 % band of a {n}-seed mean: "
          f"{lo:.2f}..{hi:.2f}); {time.perf_counter() - t_start:.0f} s in all, {jobs} "
          f"process{'es' if jobs > 1 else ''}:")
    for r in rows:
        print(f"  {r['path']:<26} {r['operation']:<12} {r['result']:<46} mean "
              f"{r['mean_nees']:.2f} {'ok' if r['consistent'] else 'OUTSIDE'}, median "
              f"{r['median_nees']:.2f}, max {r['max_nees']:.1f}; "
              f"{r['seconds_per_session']:.2f} s per session"
              + (f" (variant 1 survey: {r['seconds_per_v1_session']:.2f} s)"
                 if "seconds_per_v1_session" in r else ""))
    print(json.dumps(rows))
    return rows


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=None,
                    help="number of seeds (default 12: 20 took 151 s at load ~5; --full 20)")
    ap.add_argument("--full", action="store_true", help="20 seeds")
    ap.add_argument("--first", type=int, default=0, help="first seed (default 0)")
    ap.add_argument("--stage", choices=("1", "2", "both"), default="both",
                    help="Stage I rows, the Stage II row, or both (default)")
    ap.add_argument("--jobs", type=int, default=min(2, os.cpu_count() or 1),
                    help="processes sharing the seeds (default 2)")
    a = ap.parse_args(sys.argv[1:])
    if a.seeds is None:
        a.seeds = 20 if a.full else 12
    main(a.seeds, a.first, a.stage, a.jobs)
    RUN.finish()
