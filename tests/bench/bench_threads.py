"""Bench: BLAS threads limited (core/blas.py) vs the libraries' default, with a competing thread.

    .venv/bin/python tests/bench/bench_threads.py [--full | --rounds R --reps N]

Each measurement runs in a fresh child process (the BLAS thread count is fixed when numpy
loads), alternately with ``OPENBLAS_NUM_THREADS``/``OMP_NUM_THREADS`` unset (OpenBLAS: one
thread per core, the old behaviour) and with the default StarAlign's entry points now set
(``core.blas.limit_threads``: 1). Inside the child a second thread keeps one core busy in native
code that releases the GIL (sha256 of 32 MB blocks, like the GUI's renderer and the solver
worker do), while the main thread times

* the fusion of 100 frames / 150 edges (dense normal equations, LAPACK Cholesky) and
* the per-edge residuals of a 400-frame chain closed into one loop (sparse path).

Prints the medians over the interleaved rounds, the ratio, the thread settings and the load.
3 rounds x 3 repeats by default (issue 17: every bench under 2 minutes; 5 x 5 ran 104 s at
load 6-8, the unlimited children being the slow ones), ``--full`` 5 x 5.
"""
from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time

import benchenv
from staralign.core import blas

HERE = os.path.dirname(os.path.abspath(__file__))


def child(reps: int) -> None:
    import hashlib
    import threading

    import numpy as np
    from staralign.core.frames import FrameGraph

    sys.path.insert(0, HERE)
    from bench_frames import make_loop_graph

    stop = threading.Event()
    block = os.urandom(32 << 20)

    def burn():
        while not stop.is_set():
            hashlib.sha256(block).digest()

    rng = np.random.default_rng(17)
    fus = make_loop_graph(100, 150, rng)
    g_f = FrameGraph()
    for s, d, m, c in fus:
        g_f.add_transition(f"f{s}", f"f{d}", m, cov=c)
    ring = make_loop_graph(400, 400, rng)
    g_r = FrameGraph()
    for s, d, m, c in ring:
        g_r.add_transition(f"f{s}", f"f{d}", m, cov=c)

    def fusion():
        g_f._changed()
        g_f.transition("f0", "f50").cov_in("f0")

    def residuals():
        g_r._changed()
        g_r.edge_residuals()

    fusion()
    residuals()
    th = threading.Thread(target=burn, daemon=True)
    th.start()
    time.sleep(0.05)
    out = {}
    for name, fn in (("fusion100", fusion), ("residuals400", residuals)):
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        out[name] = statistics.median(ts)
    stop.set()
    th.join()
    out["pools"] = benchenv.loaded_pools()  # as measured: after every import above
    print(json.dumps(out))


def run_child(env_threads: str | None, reps: int) -> dict:
    env = {k: v for k, v in os.environ.items() if k not in blas.THREAD_VARS}
    if env_threads is None:
        # "auto": limit_threads (which bench_frames, imported by the child, calls like the
        # entry points) then leaves the libraries their own default, every core
        env[blas.ENV_KNOB] = "auto"
    else:
        env.pop(blas.ENV_KNOB, None)
        env["OPENBLAS_NUM_THREADS"] = env["OMP_NUM_THREADS"] = env_threads
    r = subprocess.run([sys.executable, __file__, "--child", "--reps", str(reps)], env=env,
                       capture_output=True, text=True, check=True, timeout=600)
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--rounds", type=int, default=None,
                    help="interleaved rounds of fresh processes (3, --full 5)")
    ap.add_argument("--reps", type=int, default=None, help="repeats in each (3, --full 5)")
    ap.add_argument("--full", action="store_true", help="5 rounds x 5 repeats")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.rounds is None:
        args.rounds = 5 if args.full else 3
    if args.reps is None:
        args.reps = 5 if args.full else 3
    if args.child:
        child(args.reps)
        return 0
    run = benchenv.start("bench_threads", limit=False)  # each child sets its own variables
    settings = {"library default (unset)": None, "limited (1, StarAlign's default)": "1"}
    res = {k: {"fusion100": [], "residuals400": []} for k in settings}
    pools = {k: set() for k in settings}
    load0 = os.getloadavg()
    t0 = time.time()
    for _ in range(args.rounds):
        for k, v in settings.items():
            out = run_child(v, args.reps)
            pools[k].add(out.pop("pools"))
            for case, t in out.items():
                res[k][case].append(t)
    load1 = os.getloadavg()
    for k in settings:
        print(f"{k}: the child's thread pools while timed: {'; '.join(sorted(pools[k]))}")
    if pools["library default (unset)"] == pools["limited (1, StarAlign's default)"]:
        print("both settings ran with the same thread pools: nothing to compare")
        return 1
    print(f"{os.cpu_count()} cores; load average before {load0[0]:.2f}, after {load1[0]:.2f}; "
          f"{args.rounds} interleaved rounds x {args.reps} repeats, one competing native thread")
    print("\n| case | " + " | ".join(settings) + " | limited vs default |")
    print("|---|---|---|---|")
    for case, label in (("fusion100", "fusion, 100 frames / 150 edges"),
                        ("residuals400", "edge residuals, 400-frame chain closed in a loop")):
        meds = [statistics.median(res[k][case]) for k in settings]
        cells = " | ".join(f"{m * 1e3:.1f} ms" for m in meds)
        ratio = meds[0] / meds[1]
        print(f"| {label} | {cells} | "
              + (f"{ratio:.1f}x faster |" if ratio >= 1 else f"{1 / ratio:.1f}x slower |"))
    print(f"\nwhole run {time.time() - t0:.0f} s")
    run.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
