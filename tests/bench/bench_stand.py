"""Bench: the statistics of M[st1.cube <- st1.internal] from a whole op 2a session, on the
virtual stand served on ptys through the real GeoCOM and STL/1 drivers
(``staralign scan --stand FILE --op stage1-op2a``) against the in-process virtual stand
(``staralign scan --simulated``), over N seeds (plain script, not collected by pytest).

For each seed and path: the normalised estimation error squared
NEES = e^T C^-1 e of the stored result (e: rotation error in src axes against the truth, C: its
stored covariance). With a right covariance the NEES is chi-square with 3 degrees of freedom:
mean 3, and the mean of N seeds within 3 +- 1.96 sqrt(6 / N) 95 % of the time.

    .venv/bin/python tests/bench/bench_stand.py [N] [FIRST_SEED]
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import sys
import tempfile
import time

import numpy as np
from scipy.spatial.transform import Rotation
from staralign.app import cli
from staralign.core import store as st
from staralign.sim import stand_server

SRC, DST = "st1.internal", "st1.cube"


def _main(argv: list[str]) -> None:
    out = io.StringIO()
    old_stdin = sys.stdin
    sys.stdin = io.StringIO("")  # nothing to answer: every step of op 2a is motorised here
    try:
        with contextlib.redirect_stdout(out):
            code = cli.main(argv)
    finally:
        sys.stdin = old_stdin
    if code != 0:
        raise RuntimeError(f"staralign {' '.join(argv)} exited {code}: {out.getvalue()[-500:]}")


def _nees(db: str, m_true: np.ndarray) -> float:
    s = st.open_store(db, create=False)
    try:
        (r,) = [r for r in s.results(1) if (r.src, r.dst) == (SRC, DST)]
    finally:
        s.close()
    e = Rotation.from_matrix(np.asarray(r.matrix).T @ m_true).as_rotvec()
    return float(e @ np.linalg.solve(np.asarray(r.covariance), e))


def _truth_of_setup(db: str) -> np.ndarray:
    """M[cube <- internal] of the truth a simulated session stores in its setup."""
    s = st.open_store(db, create=False)
    try:
        frames = s.get_session(1).setup["truth"]["frames"]
    finally:
        s.close()
    m_cube = np.asarray(frames[DST]["M_frame_from_stand"])
    m_int = np.asarray(frames[SRC]["M_frame_from_stand"])
    return m_cube @ m_int.T


def pty_session(seed: int, work: str) -> tuple[float, float]:
    served = stand_server.serve_stand(seed, "pty")
    try:
        profile = os.path.join(work, f"stand{seed}.json")
        stand_server.write_json_atomic(profile, stand_server.stand_profile(served))
        truth = stand_server.truth_document(served.shared)
        m_true = next(np.asarray(t["matrix"]) for t in truth["transitions"]
                      if (t["from"], t["to"]) == (SRC, DST))
        db = os.path.join(work, f"pty{seed}.db")
        t0 = time.perf_counter()
        _main(["scan", "--stand", profile, "--op", "stage1-op2a", "--db", db,
               "--json-lines"])
        return _nees(db, m_true), time.perf_counter() - t0
    finally:
        served.stop()


def virtual_session(seed: int, work: str) -> tuple[float, float]:
    db = os.path.join(work, f"virtual{seed}.db")
    t0 = time.perf_counter()
    _main(["scan", "--simulated", "--seed", str(seed), "--points", "14", "--db", db])
    dt = time.perf_counter() - t0
    return _nees(db, _truth_of_setup(db)), dt


def summary(name: str, nees: list[float], times: list[float]) -> dict:
    a = np.asarray(nees)
    n = len(a)
    half = 1.96 * math.sqrt(6.0 / n)
    return {"path": name, "seeds": n, "mean_nees": float(a.mean()),
            "median_nees": float(np.median(a)), "max_nees": float(a.max()),
            "expected": [3.0 - half, 3.0 + half],
            "consistent": bool(abs(a.mean() - 3.0) <= half),
            "seconds_per_session": float(np.mean(times))}


def main(n: int = 30, first: int = 0) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory() as work:
        res = {"pty stand, real drivers": ([], []), "in-process virtual stand": ([], [])}
        for seed in range(first, first + n):
            for name, fn in (("pty stand, real drivers", pty_session),
                             ("in-process virtual stand", virtual_session)):
                v, dt = fn(seed, work)
                res[name][0].append(v)
                res[name][1].append(dt)
        for name, (nees, times) in res.items():
            rows.append(summary(name, nees, times))
    print(f"NEES of M[{DST} <- {SRC}] (op 2a, 14 star nodes), {n} seeds from {first}:")
    for r in rows:
        lo, hi = r["expected"]
        print(f"  {r['path']:<26} mean {r['mean_nees']:.2f} (95 % band for chi2(3) mean: "
              f"{lo:.2f}..{hi:.2f}, {'ok' if r['consistent'] else 'OUTSIDE'}), median "
              f"{r['median_nees']:.2f}, max {r['max_nees']:.1f}; "
              f"{r['seconds_per_session']:.2f} s per session")
    print(json.dumps(rows))
    return rows


if __name__ == "__main__":
    args = [int(x) for x in sys.argv[1:3]]
    main(*args)
