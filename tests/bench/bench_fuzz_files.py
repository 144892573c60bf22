"""File fuzz campaign (issue 13 item 3; plain script, not collected by pytest).

Mutates the valid files StarAlign itself writes (tests/file_mutations.py: simulated Stage I
and II sessions and stand profiles) thousands of times and runs every mutated file through
``staralign solve --json`` and ``staralign solve`` (observation files) or ``staralign stand
check`` (stand profiles), each case in a worker process with a time limit and a memory cap,
then prints the table: tried / clean error / traceback / hang / silently wrong (and the solved
ones: correct, flagged, standing flags only; stand profiles accepted). Then a scaling check:
load time of files grown 10x must grow about 10x (linear), not 100x.

    .venv/bin/python tests/bench/bench_fuzz_files.py [--full] [--cases N] [--seed 2026]

600 cases by default (16 s at load ~1.5 on 2 cores; issue 17: every bench under 2 minutes),
``--full`` for the campaign of 5000 (12 minutes at load ~10 on 2 cores).

``--show N`` prints N examples of each non-clean outcome with the mutation that made it.
"""
from __future__ import annotations

import argparse
import collections
import json
import multiprocessing as mp
import os
import pathlib
import random
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import benchenv  # noqa: E402

RUN = benchenv.start("bench_fuzz_files")  # one BLAS thread, as the entry points

import file_mutations as fm  # noqa: E402
from staralign.core.files import write_text_atomic  # noqa: E402


def _worker(conn, seeds, tmp, mem_bytes, timeout):
    import resource

    resource.setrlimit(resource.RLIMIT_AS, (mem_bytes, mem_bytes))
    path = pathlib.Path(tmp) / f"case-{os.getpid()}.json"
    while True:
        job = conn.recv()
        if job is None:
            return
        k, data = job
        t0 = time.monotonic()
        try:
            res = fm.run_case(seeds[k], data, path)
            out, detail = fm.classify(seeds[k], res)
        except MemoryError:
            out, detail = "traceback", "MemoryError (worker memory cap)"
        dt = time.monotonic() - t0
        if dt > timeout:
            out, detail = "hang", f"finished only after {dt:.1f} s ({out})"
        conn.send((out, detail, dt))


class Pool:
    """Workers that each run one case at a time; a case past ``timeout`` is a hang (its worker
    is killed and replaced)."""

    def __init__(self, n, seeds, tmp, timeout, mem_bytes):
        self.ctx = mp.get_context("fork")
        self.args = (seeds, tmp, mem_bytes, timeout)
        self.timeout = timeout
        self.workers = [self._start() for _ in range(n)]

    def _start(self):
        a, b = self.ctx.Pipe()
        p = self.ctx.Process(target=_worker, args=(b, *self.args), daemon=True)
        p.start()
        return {"proc": p, "conn": a, "job": None, "t0": 0.0}

    def run(self, jobs, on_result):
        """``jobs``: an iterator of ``(i, k, data, what)``, drawn only when a worker is free
        (so the large mutated files are not all in memory at once)."""
        jobs = iter(jobs)
        pending = next(jobs, None)
        busy = 0
        while pending is not None or busy:
            for w in self.workers:
                if w["job"] is None and pending is not None:
                    w["job"], pending = pending, next(jobs, None)
                    w["t0"] = time.monotonic()
                    w["conn"].send((w["job"][1], w["job"][2]))
                    busy += 1
            for i, w in enumerate(self.workers):
                if w["job"] is None:
                    continue
                if w["conn"].poll(0.005):
                    try:
                        out, detail, dt = w["conn"].recv()
                    except EOFError:                       # the worker died
                        out, detail = "traceback", f"worker died (exit {w['proc'].exitcode})"
                        dt = time.monotonic() - w["t0"]
                        self.workers[i] = self._start()
                    on_result(w["job"], out, detail, dt)
                    self.workers[i]["job"] = None
                    busy -= 1
                elif time.monotonic() - w["t0"] > self.timeout:
                    w["proc"].kill()
                    w["proc"].join()
                    on_result(w["job"], "hang", f"over {self.timeout:g} s",
                              time.monotonic() - w["t0"])
                    self.workers[i] = self._start()
                    busy -= 1

    def close(self):
        for w in self.workers:
            try:
                w["conn"].send(None)
            except OSError:
                pass
            w["proc"].join(timeout=5)


def scaling(seeds) -> list[tuple[str, int, float, int, float]]:
    """Load (and solve when it loads) files grown from one seed by n and 10 n: (what, size
    small, s small, size big, s big)."""
    from staralign.core import obsfile

    s1 = next(s for s in seeds if s.name == "stage1")
    doc = json.loads(s1.text)

    def grown(what, n):
        d = json.loads(s1.text)
        if what == "duplicate frames":
            d["frames"] += [dict(d["frames"][0]) for _ in range(n)]
        elif what == "distinct frames":
            d["frames"] += [{"id": f"f{k}", "kind": "cube"} for k in range(n)]
        elif what == "bad observations":
            d["observations"] += [{"type": "autocollimation", "theodolite": "T9"}] * n
        elif what == "repeated observations":
            d["observations"] += [d["observations"][k % len(doc["observations"])]
                                  for k in range(n)]
        elif what == "long string":
            d["note"] = "x" * (100 * n)
        return json.dumps(d)

    rows = []
    for what, n in (("duplicate frames", 3000), ("distinct frames", 3000),
                    ("bad observations", 3000), ("repeated observations", 1000),
                    ("long string", 10000)):
        times = []
        for m in (n, 10 * n):
            text = grown(what, m)
            t0 = time.perf_counter()
            try:
                s = obsfile.loads(text)
                from staralign.core import solver

                solver.solve(s)
            except (obsfile.ObservationFileError, ValueError):
                pass
            times.append((len(text), time.perf_counter() - t0))
        rows.append((what, times[0][0], times[0][1], times[1][0], times[1][1]))
    return rows


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", type=int, default=None,
                    help="mutated files to try (default 600, 5000 with --full)")
    ap.add_argument("--full", action="store_true", help="the whole campaign: 5000 cases")
    ap.add_argument("--seed", type=int, default=2026)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--timeout", type=float, default=10.0, help="seconds per case (hang)")
    ap.add_argument("--mem-mb", type=int, default=2048, help="memory cap per worker")
    ap.add_argument("--show", type=int, default=3)
    ap.add_argument("--json", metavar="FILE", help="write every case's outcome here")
    args = ap.parse_args()
    if args.cases is None:
        args.cases = 5000 if args.full else 600

    t_start = time.monotonic()
    tmp = tempfile.mkdtemp(prefix="fuzz-files-")
    seeds = fm.make_seeds(pathlib.Path(tmp) / "seeds")
    rng = random.Random(args.seed)

    def jobs():
        for i in range(args.cases):
            k = rng.randrange(len(seeds))
            data, what = fm.mutate(seeds[k], random.Random(rng.getrandbits(64)))
            yield i, k, data, what
    counts: dict[str, collections.Counter] = {"obs": collections.Counter(),
                                               "stand": collections.Counter()}
    examples: dict[str, list] = collections.defaultdict(list)
    by_mutator: dict[str, collections.Counter] = collections.defaultdict(collections.Counter)
    records = []
    slowest = [0.0, None]

    def on_result(job, out, detail, dt):
        i, k, _data, what = job
        s = seeds[k]
        counts[s.kind][out] += 1
        for w in what:
            by_mutator[w.split(":")[0]][out] += 1
        if out not in ("clean", "correct", "accepted") and len(examples[out]) < args.show:
            examples[out].append((s.name, what, detail))
        if dt > slowest[0] and out != "hang":
            slowest[:] = [dt, (s.name, what)]
        records.append({"case": i, "seed_file": s.name, "mutations": what, "outcome": out,
                        "detail": detail, "seconds": round(dt, 3)})
        if len(records) % 500 == 0:
            c = counts["obs"] + counts["stand"]
            print(f"{len(records)} cases, {time.monotonic() - t_start:.0f} s: "
                  + ", ".join(f"{o} {c[o]}" for o in fm.OUTCOMES if c[o]), file=sys.stderr,
                  flush=True)

    pool = Pool(args.workers, seeds, tmp, args.timeout, args.mem_mb * 1024 * 1024)
    try:
        pool.run(jobs(), on_result)
    finally:
        pool.close()
    elapsed = time.monotonic() - t_start

    obs, st = counts["obs"], counts["stand"]
    tried = sum(obs.values()) + sum(st.values())
    print(f"file fuzz campaign: {tried} mutated files from {len(seeds)} valid ones "
          f"(seed {args.seed}, {args.workers} workers, {args.timeout:g} s per case, "
          f"{elapsed:.0f} s)")
    print()
    print("| files | tried | clean error | traceback | hang | silently wrong | solved: correct "
          "| solved: flagged | solved: standing flags only | accepted (profiles) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, c in (("observation files", obs), ("stand profiles", st)):
        print(f"| {name} | {sum(c.values())} | {c['clean']} | {c['traceback']} | {c['hang']} | "
              f"{c['silent']} | {c['correct']} | {c['flagged']} | {c['standing']} | "
              f"{c['accepted']} |")
    allc = obs + st
    print(f"| all | {tried} | {allc['clean']} | {allc['traceback']} | {allc['hang']} | "
          f"{allc['silent']} | {allc['correct']} | {allc['flagged']} | {allc['standing']} | "
          f"{allc['accepted']} |")
    print()
    print(f"slowest case that finished: {slowest[0]:.2f} s ({slowest[1]})")
    print()
    print("by mutator (a case with several mutations counts under each):")
    for m in sorted(by_mutator):
        c = by_mutator[m]
        print(f"  {m:16s} " + ", ".join(f"{o} {c[o]}" for o in fm.OUTCOMES if c[o]))
    for out in ("traceback", "hang", "silent", "standing", "flagged"):
        for name, what, detail in examples.get(out, []):
            print(f"{out}: {name}: {'; '.join(what)[:160]} | {detail[:240]}")
    print()
    print("scaling (load + solve; time should grow about as the size):")
    for what, n1, t1, n2, t2 in scaling(seeds):
        print(f"  {what:22s} {n1 / 1e6:6.2f} MB {t1:6.3f} s -> {n2 / 1e6:6.2f} MB {t2:6.3f} s "
              f"(size x{n2 / n1:.1f}, time x{t2 / max(t1, 1e-6):.1f})")
    if args.json:
        write_text_atomic(args.json, json.dumps(records, indent=1))
    RUN.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
