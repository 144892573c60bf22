"""The two-tracker campaign over many seeds: NEES of the fused transitions against the truth.

Run: .venv/bin/python tests/bench/bench_campaign.py [--full | --seeds N] [--first S] [--no-flight]

30 seeds and 10 before/after pairs by default (30 s at load ~6 on 2 cores; an honest mean
NEES of the 90 fused values lies within 2.52..3.53, printed), ``--full`` 100 seeds and 30 pairs.

Each seed is a new spacecraft: `staralign simulate campaign` writes its files (Stage I ops 1,
2a, 2b of st1 and st2, Stage II variants 1 and 2 with both seat simulators' calibrations, a
30-minute Stage III CSV) and `core.campaign.load` combines them. Printed per quantity
(M[body <- st1.internal], M[body <- st2.internal], M[st2.internal <- st1.internal]): the NEES
of the fused estimate (mean, median, 95th percentile, max; expect mean 3 and about 5 % above
7.81), the NEES of every path's own estimate, the p-values of the path-agreement tests (about
uniform when the covariances are right: share below 0.05 and 0.01), the fusion's chi-square
p-value, the Stage III comparison's, the share of seeds whose fused estimate is inside its
99 % ellipsoid, and the times (simulate, load = solve every session and fuse, the standard
queries). Mixing is not benchmarked (tests/test_campaign.py refuses it).
"""
from __future__ import annotations

import argparse
import pathlib
import statistics
import sys
import tempfile
import time

import benchenv

RUN = benchenv.start("bench_campaign")  # one BLAS thread, as the entry points (before numpy)

import numpy as np  # noqa: E402
from scipy.stats import chi2 as chi2_dist  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, default=None, help="spacecraft (30, --full 100)")
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--no-flight", action="store_true")
    ap.add_argument("--compare", type=int, default=None, metavar="N",
                    help="before/after pairs for the shift test (0: none; 10, --full 30)")
    ap.add_argument("--full", action="store_true", help="100 seeds and 30 before/after pairs")
    a = ap.parse_args(argv)
    if a.seeds is None:
        a.seeds = 100 if a.full else 30
    if a.compare is None:
        a.compare = 30 if a.full else 10
    from staralign.core import campaign as C
    from staralign.sim import campaign as SC

    names = ["M[body <- st1.internal]", "M[body <- st2.internal]",
             "M[st2.internal <- st1.internal]"]
    fused = {n: [] for n in names}
    paths = {n: [] for n in names}
    agree = {n: [] for n in names}
    flight_nees, flight_p, fusion_p = [], [], []
    t_sim, t_load, t_query = [], [], []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(a.first, a.first + a.seeds):
            d = pathlib.Path(tmp, str(seed))
            d.mkdir()
            t0 = time.perf_counter()
            files = SC.simulate_campaign(seed, flight=not a.no_flight)
            for n, text in files.items():
                (d / n).write_text(text)
            t1 = time.perf_counter()
            c = C.load(sorted(str(p) for p in d.iterdir()))
            t2 = time.perf_counter()
            qs = c.standard_queries()
            t3 = time.perf_counter()
            t_sim.append(t1 - t0)
            t_load.append(t2 - t1)
            t_query.append(t3 - t2)
            sc = SC.truth(files["stage2-v1.json"])
            for q in qs:
                truth = sc.transition(q.src, q.dst)
                fused[q.key].append(q.fused.nees(truth))
                paths[q.key] += [p.transition.nees(truth) for p in q.paths]
                agree[q.key].append(q.agreement.p_value)
                if q.flight is not None:
                    flight_nees.append(q.flight.flight.nees(truth))
                    flight_p.append(q.flight.agreement.p_value)
            fusion_p.append(c.fusion()[0]["p_value"])
            print(f"seed {seed}: " + "  ".join(
                f"{q.key} NEES {q.fused.nees(sc.transition(q.src, q.dst)):.2f}" for q in qs),
                flush=True)

    def stats(x):
        x = np.asarray(x)
        return (f"mean {x.mean():5.2f}  median {np.median(x):5.2f}  p95 "
                f"{np.percentile(x, 95):5.2f}  max {x.max():6.2f}  share > 7.81 "
                f"{np.mean(x > 7.815):.2f}  n {len(x)}")

    def interval(per_seed):
        """95 % interval of the mean NEES: bootstrap over the seeds (``per_seed``: one row of
        values per seed, resampled whole, so the quantities of one spacecraft stay together),
        and the band an honest mean of that many independent chi-square(3) values falls in."""
        x = np.asarray(per_seed, float).reshape(len(per_seed), -1)
        rng = np.random.default_rng(0)
        means = x[rng.integers(0, len(x), (10000, len(x)))].mean(axis=(1, 2))
        lo, hi = np.percentile(means, [2.5, 97.5])
        k = x.size
        blo, bhi = chi2_dist.ppf([0.025, 0.975], 3 * k) / k
        return (f"mean {x.mean():.2f}, 95 % bootstrap interval over seeds {lo:.2f}..{hi:.2f}; "
                f"an honest mean of {k} independent values: {blo:.2f}..{bhi:.2f}")

    print(f"\n{a.seeds} seeds from {a.first} (one spacecraft each)")
    for n in names:
        print(f"{n:34s} fused NEES {stats(fused[n])}")
        print(f"{'':34s} {interval(fused[n])}")
        print(f"{'':34s} paths NEES {stats(paths[n])}")
        p = np.asarray(agree[n])
        print(f"{'':34s} path agreement p < 0.05: {np.mean(p < 0.05):.2f}, < 0.01: "
              f"{np.mean(p < 0.01):.2f}")
    allf = np.concatenate([fused[n] for n in names])
    print(f"{'all fused':34s} NEES {stats(allf)}")
    print(f"{'':34s} {interval(np.column_stack([fused[n] for n in names]))}")
    fp = np.asarray(fusion_p)
    print(f"fusion chi2 p < 0.05: {np.mean(fp < 0.05):.2f}, < 0.01: {np.mean(fp < 0.01):.2f}")
    if flight_nees:
        print(f"Stage III M[st2 <- st1] NEES {stats(flight_nees)}; vs ground p < 0.01: "
              f"{np.mean(np.asarray(flight_p) < 0.01):.2f}")
    print(f"time per seed: simulate median {statistics.median(t_sim):.2f} s, load (solve 11 "
          f"sessions + fuse) {statistics.median(t_load):.2f} s, 3 queries with every path "
          f"{statistics.median(t_query) * 1e3:.0f} ms")
    if a.compare:
        compare_study(a.first, a.compare)
    RUN.finish()
    return 0


def compare_study(first: int, n: int) -> None:
    """Before / after without any shift: the same Stage I files, Stage II measured again with
    new noise. The shift's chi-square (3 dof) should be chi-square distributed: its mean near 3
    with the shared Stage I's errors cancelled (the covariance compare gives), well below 3 with
    the plain sum of both covariances."""
    from staralign.core import campaign as C
    from staralign.sim import campaign as SC

    keep = [f"st{k}-op{op}.json" for k in (1, 2) for op in ("1", "2a", "2b")] + [
        "stage2-v1.json", "stage2-v2.json", "stage2-v2.sim1.json", "stage2-v2.sim2.json"]
    names = ["M[body <- st1.internal]", "M[body <- st2.internal]",
             "M[st2.internal <- st1.internal]"]
    chi, chi_sum, t_cmp = {k: [] for k in names}, {k: [] for k in names}, []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in range(first, first + n):
            cs = []
            for tag, ns in (("b", None), ("a", 1000 + seed)):
                d = pathlib.Path(tmp, f"{seed}{tag}")
                d.mkdir()
                files = SC.simulate_campaign(seed, flight=False, stage2_noise_seed=ns)
                for k in keep:
                    (d / k).write_text(files[k])
                cs.append(C.load(sorted(str(p) for p in d.iterdir())))
            t0 = time.perf_counter()
            shifts, _ = C.compare(*cs)
            t_cmp.append(time.perf_counter() - t0)
            for s in shifts:
                k = f"M[{s.dst} <- {s.src}]"
                if k in chi:
                    chi[k].append(s.agreement.chi2)
                    chi_sum[k].append(float(s.shift @ np.linalg.solve(s.cov_sum, s.shift)))
    print(f"\nbefore / after with no shift, {n} spacecraft (Stage I shared, Stage II "
          "measured again): chi-square of the shift, 3 dof")
    for k in names:
        print(f"{k:34s} with shared errors cancelled: mean {np.mean(chi[k]):5.2f}  max "
              f"{np.max(chi[k]):6.2f};  with the plain sum: mean {np.mean(chi_sum[k]):5.2f}")
    print(f"compare time median {statistics.median(t_cmp):.2f} s")


if __name__ == "__main__":
    sys.exit(main())
