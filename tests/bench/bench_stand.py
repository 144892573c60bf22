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

    .venv/bin/python tests/bench/bench_stand.py [N] [FIRST_SEED]     (default 20 seeds from 0)
"""
from __future__ import annotations

import contextlib
import io
import json
import os
import sys
import tempfile
import time

import numpy as np
from scipy.spatial.transform import Rotation
from scipy.stats import chi2
from staralign.app import cli
from staralign.core import store as st
from staralign.sim import stand_server

#: the Stage I sessions in order (session ids 1, 2, 3), then ops 3/4 from them (session 4)
SETUPS = ("op1", "op2a", "op2b")
OPS = [f"stage1-{s}" for s in SETUPS] + ["stage1-op34"]
PTY, VIRTUAL = "pty stand, real drivers", "in-process virtual stand"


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


def band(n: int) -> tuple[float, float]:
    """95 % band of the mean of ``n`` chi-square(3) values: chi-square(3 n) / n quantiles."""
    return chi2.ppf(0.025, 3 * n) / n, chi2.ppf(0.975, 3 * n) / n


def main(n: int = 20, first: int = 0) -> list[dict]:
    nees: dict[str, dict[tuple, list[float]]] = {PTY: {}, VIRTUAL: {}}
    times: dict[str, dict[str, list[float]]] = {PTY: {}, VIRTUAL: {}}
    with tempfile.TemporaryDirectory() as work:
        for seed in range(first, first + n):
            for path, fn in ((PTY, pty_seed), (VIRTUAL, virtual_seed)):
                values, dts = fn(seed, work)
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
    print(f"NEES over {n} seeds from {first} (3 dof; 95 % band of a {n}-seed mean: "
          f"{lo:.2f}..{hi:.2f}):")
    for r in rows:
        print(f"  {r['path']:<26} {r['operation']:<12} {r['result']:<46} mean "
              f"{r['mean_nees']:.2f} {'ok' if r['consistent'] else 'OUTSIDE'}, median "
              f"{r['median_nees']:.2f}, max {r['max_nees']:.1f}; "
              f"{r['seconds_per_session']:.2f} s per session")
    print(json.dumps(rows))
    return rows


if __name__ == "__main__":
    args = [int(x) for x in sys.argv[1:3]]
    main(*args)
