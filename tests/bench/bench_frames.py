"""Benchmark of staralign.core.frames against pytransform3d and GTSAM (plain script).

    .venv/bin/python tests/bench/bench_frames.py [--quick | --full] [--fusion-only]

By default about a minute: build/lookup at 10 and 100 frames, fusion up to 1,000 frames.
``--full`` adds build/lookup at 1,000 frames (pytransform3d alone then takes minutes: its
build of a 1,000-frame tree ran 190-230 s) and the 3,000-frame fusion.

1. Building chains and random trees of 10/100 (/1000) frames, and looking up random pairs, against
   pytransform3d's TransformManager (check=False and check=True; 4x4 homogeneous transforms with
   zero translation). Our lookups also return the propagated covariance; pytransform3d's do not.
2. Loop fusion (maximum-likelihood estimate + marginal covariance of one relative rotation) on a
   4-frame loop and 20 / 100 / 1000 (/ 3000 with --full or --fusion-only) frames with 1.5 edges
   per frame (random extra edges) against GTSAM (Rot3, BetweenFactorRot3, Gauss-Newton,
   Marginals.jointMarginalCovariance): same estimate to 0.001", same covariance to 1e-6
   relative, and time: wall time and process CPU time of the same interleaved batches (best
   of 40 up to 100 frames, of 3 from 1,000), machine load before and after each case. The
   last table is the README's "Sparse fusion vs GTSAM".

Prints a markdown table with the measured ratios and whether each target is met.
"""
from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
import time
from collections import deque

from staralign.core.blas import limit_threads

limit_threads()  # as the entry points: one BLAS thread unless set (before numpy loads)

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from staralign.core import blas  # noqa: E402
from staralign.core.frames import FrameGraph  # noqa: E402
from staralign.core.rotations import ARCSEC  # noqa: E402

try:
    from pytransform3d.transform_manager import TransformManager
except ImportError:  # pragma: no cover - the bench extra is not installed
    TransformManager = None
try:
    import gtsam
except ImportError:  # pragma: no cover
    gtsam = None


def timed(fn, min_time=0.3, max_rep=200, min_rep=3, keep=False):
    """Median wall time (s) of ``fn()`` over repeats (one run if a run takes > min_time).

    With ``keep`` returns ``(time, last result)``.
    """
    times = []
    t_start = time.perf_counter()
    while True:
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
        total = time.perf_counter() - t_start
        if times[-1] > min_time or len(times) >= max_rep or (total > min_time
                                                              and len(times) >= min_rep):
            break
    med = statistics.median(times)
    return (med, out) if keep else med


def timed_interleaved(fns, rounds=40, batch_time=0.005, cpu=False):
    """Best per-call wall time (s) of each of ``fns`` over alternating batches.

    Each round runs every function in turn, in a batch of calls sized to take ~``batch_time``,
    so that all of them see the same machine; the fastest batch of each is kept (as
    ``timeit`` advises: slower batches measure the load of other processes on this shared
    machine, not the code). With ``cpu`` returns ``(wall, cpu)`` lists, ``cpu`` the best
    per-call process CPU time of the same batches (which time spent waiting for a core on a
    loaded machine does not inflate).
    """
    reps = []
    for fn in fns:
        fn()  # warm-up (imports, caches of the library itself)
        t0 = time.perf_counter()
        fn()
        one = max(time.perf_counter() - t0, 1e-7)
        reps.append(max(1, int(batch_time / one)))
    times = [[] for _ in fns]
    cpus = [[] for _ in fns]
    for _ in range(rounds):
        for k, fn in enumerate(fns):
            c0 = time.process_time()
            t0 = time.perf_counter()
            for _ in range(reps[k]):
                fn()
            times[k].append((time.perf_counter() - t0) / reps[k])
            cpus[k].append((time.process_time() - c0) / reps[k])
    wall = [min(t) for t in times]
    return (wall, [min(c) for c in cpus]) if cpu else wall


def fmt_t(s: float) -> str:
    if s < 1e-3:
        return f"{s * 1e6:.1f} us"
    if s < 1.0:
        return f"{s * 1e3:.2f} ms"
    return f"{s:.2f} s"


# --------------------------------------------------------------------------- test graphs

def make_topology(kind: str, n: int, rng) -> list[tuple[int, int]]:
    if kind == "chain":
        return [(i, i + 1) for i in range(n - 1)]
    return [(int(rng.integers(0, i)), i) for i in range(1, n)]  # random recursive tree


def make_edges(pairs, rng):
    """[(src, dst, M, sigma_arcsec 3-tuple)] with random rotations and anisotropic sigmas."""
    mats = Rotation.random(len(pairs), random_state=int(rng.integers(2**31))).as_matrix()
    sig = rng.uniform(2.0, 30.0, size=(len(pairs), 3))
    return [(f"f{a}", f"f{b}", mats[k], tuple(sig[k])) for k, (a, b) in enumerate(pairs)]


def homog(m):
    t = np.eye(4)
    t[:3, :3] = m
    return t


def build_ours(edges):
    g = FrameGraph()
    for a, b, m, s in edges:
        g.add_transition(a, b, m, sigma_arcsec=s)
    return g


def build_p3d(edges4, check):
    tm = TransformManager(strict_check=check, check=check)
    # pytransform3d: add_transform(A, B, A2B) maps A coordinates to B, i.e. A2B = M[B <- A]
    for a, b, t in edges4:
        tm.add_transform(a, b, t)
    return tm


def bench_build_lookup(rows, sizes, n_lookup, rng):
    for kind in ("chain", "tree"):
        for n in sizes:
            pairs = make_topology(kind, n, rng)
            edges = make_edges(pairs, rng)
            edges4 = [(a, b, homog(m)) for a, b, m, _ in edges]
            t_ours, g = timed(lambda edges=edges: build_ours(edges), keep=True)
            t_p3f, tmf = timed(lambda e4=edges4: build_p3d(e4, False), min_time=0.5, keep=True)
            t_p3t, tmt = timed(lambda e4=edges4: build_p3d(e4, True), min_time=0.5, keep=True)
            rows.append((f"build {kind} {n}", t_ours, t_p3f, t_p3t,
                         100.0 if n == 1000 else None))
            q = rng.integers(0, n, size=(n_lookup, 2))
            qn = [(f"f{a}", f"f{b}") for a, b in q if a != b]
            # correctness on a few pairs: same matrix as pytransform3d (M[b <- a] = T_a2b)
            for a, b in qn[:20]:
                t = g.transition(a, b)
                assert np.allclose(t.matrix, tmf.get_transform(a, b)[:3, :3], atol=1e-9)
                assert t.cov_in(a).shape == (3, 3)

            def look_ours(g=g, qn=qn):
                g._changed()  # drop caches: the one-off tree preparation is included
                for a, b in qn:
                    g.transition(a, b).cov_in(a)

            def look_p3d(tm, qn=qn):
                tm._cached_shortest_paths.clear()
                for a, b in qn:
                    tm.get_transform(a, b)

            k = len(qn)
            rows.append((f"lookup {kind} {n} (per pair)", timed(look_ours) / k,
                         timed(lambda tm=tmf: look_p3d(tm)) / k,
                         timed(lambda tm=tmt: look_p3d(tm)) / k, 1.0))


# --------------------------------------------------------------------------- fusion

def make_loop_graph(n_frames, n_edges, rng):
    truth = Rotation.random(n_frames, random_state=int(rng.integers(2**31))).as_matrix()
    pairs = [(i, i + 1) for i in range(n_frames - 1)] + [(n_frames - 1, 0)]
    seen = {frozenset(p) for p in pairs}
    while len(pairs) < n_edges:
        a, b = (int(x) for x in rng.choice(n_frames, 2, replace=False))
        if frozenset((a, b)) not in seen:
            seen.add(frozenset((a, b)))
            pairs.append((a, b))
    edges = []
    for a, b in pairs:
        sig = rng.uniform(2.0, 30.0, 3) * ARCSEC
        q = Rotation.random(random_state=int(rng.integers(2**31))).as_matrix()
        cov = q @ np.diag(sig**2) @ q.T  # anisotropic, correlated
        noise = Rotation.from_rotvec(rng.multivariate_normal(np.zeros(3), cov)).as_matrix()
        m = truth[b].T @ truth[a] @ noise  # M[b <- a] with the error in a (src) axes
        edges.append((a, b, m, cov))
    return edges


def gtsam_initial(n_frames, edges):
    """Spanning-tree initial attitudes X_f = M[W <- f] (W = frame 0)."""
    adj = {i: [] for i in range(n_frames)}
    for a, b, m, _ in edges:
        adj[a].append((b, m.T))  # X_b = X_a M^T
        adj[b].append((a, m))    # X_a = X_b M
    x = {0: np.eye(3)}
    queue = deque([0])
    while queue:
        u = queue.popleft()
        for v, r in adj[u]:
            if v not in x:
                x[v] = x[u] @ r
                queue.append(v)
    return x


def run_gtsam(edges, init, a, b):
    graph = gtsam.NonlinearFactorGraph()
    for s, d, m, cov in edges:
        # Our edge M = M[d <- s] with error in s axes: M_true = M exp([e_s]x). With node values
        # X_f = M[W <- f], GTSAM's BetweenFactorRot3(d, s, M) predicts X_d^T X_s = M[d <- s] and
        # its error Log(M^T X_d^T X_s) lives in the tangent space at the right, i.e. s axes: the
        # same residual as ours. smart=False: GTSAM's "smart" Covariance would drop off-diagonal
        # terms below 1e-9 (all of ours, in rad^2) and treat the model as diagonal.
        graph.add(gtsam.BetweenFactorRot3(d, s, gtsam.Rot3(m),
                                          gtsam.noiseModel.Gaussian.Covariance(cov, False)))
    graph.add(gtsam.PriorFactorRot3(0, gtsam.Rot3(), gtsam.noiseModel.Isotropic.Sigma(3, 1e-9)))
    vals = gtsam.Values()
    for k, x in init.items():
        vals.insert(k, gtsam.Rot3(x))
    params = gtsam.GaussNewtonParams()
    params.setRelativeErrorTol(1e-14)
    params.setAbsoluteErrorTol(1e-14)
    opt = gtsam.GaussNewtonOptimizer(graph, vals, params)
    res = opt.optimize()
    joint = gtsam.Marginals(graph, res).jointMarginalCovariance(gtsam.KeyVector([a, b]))
    return res, joint.fullMatrix(), opt.iterations()


def ours_fused(edges, a, b):
    g = FrameGraph()
    for s, d, m, cov in edges:
        g.add_transition(f"f{s}", f"f{d}", m, cov=cov)
    return g, g.transition(f"f{a}", f"f{b}")


FUSION_CASES = (("4-frame loop", 4, 4), ("20 frames / 30 edges", 20, 30),
                ("100 frames / 150 edges", 100, 150), ("1000 frames / 1500 edges", 1000, 1500),
                ("3000 frames / 4500 edges", 3000, 4500))


def bench_fusion(rows, checks, rng, max_frames=3000, summary=None):
    for label, nf, ne in FUSION_CASES:
        if nf > max_frames:
            continue
        edges = make_loop_graph(nf, ne, rng)
        a, b = 0, nf // 2
        g, t = ours_fused(edges, a, b)
        solver = type(g._fused(g._components()["f0"])).__name__
        init = gtsam_initial(nf, edges)
        res, joint, iters = run_gtsam(edges, init, a, b)
        # relative rotation M[b <- a] = X_b^T X_a; error in a axes d_a = delta_a - P^T delta_b
        xa, xb = res.atRot3(a).matrix(), res.atRot3(b).matrix()
        p = xb.T @ xa
        u = np.hstack([np.eye(3), -p.T])
        c_gt = u @ joint @ u.T
        d_est = np.linalg.norm(Rotation.from_matrix(p.T @ t.matrix).as_rotvec()) / ARCSEC
        d_cov = np.abs(t.cov_in(f"f{a}") - c_gt).max() / np.abs(c_gt).max()
        checks.append((label, d_est, d_cov, g.fusion_stats("f0").iterations, iters))

        def fuse_only(g=g, a=a, b=b):
            g._changed()  # drop every cached solution: the fusion runs again in full
            g.transition(f"f{a}", f"f{b}").cov_in(f"f{a}")

        big = nf >= 1000  # 0.1-10 s per call: 3 interleaved rounds, one call per batch
        load0 = os.getloadavg()[0]
        (t_ours, t_ours_b, t_gt), (c_ours, c_ours_b, c_gt) = timed_interleaved([
            fuse_only,
            lambda e=edges, a=a, b=b: ours_fused(e, a, b),
            lambda e=edges, i=init, a=a, b=b: run_gtsam(e, i, a, b)],
            rounds=3 if big else 40, batch_time=0.0 if big else 0.005, cpu=True)
        rows.append((f"fusion {label}", t_ours, t_gt, None, 1.0))
        rows.append((f"fusion {label}, incl. graph build", t_ours_b, t_gt, None,
                     1.0 if nf <= 20 else None))
        if summary is not None:
            summary.append((label, solver, (t_ours, t_ours_b, t_gt), (c_ours, c_ours_b, c_gt),
                            d_est, d_cov, load0, os.getloadavg()[0], 3 if big else 40))
        print(f"fusion {label}: staralign {fmt_t(t_ours)} ({fmt_t(t_ours_b)} incl. graph "
              f"build), GTSAM {fmt_t(t_gt)}: {t_gt / t_ours:.2f}x ({t_gt / t_ours_b:.2f}x) "
              f"wall, {c_gt / c_ours:.2f}x ({c_gt / c_ours_b:.2f}x) CPU; {solver}; load "
              f"{load0:.2f} -> {os.getloadavg()[0]:.2f}", flush=True)


def print_fusion_summary(summary) -> None:
    """The README's "Sparse fusion vs GTSAM" table: one line per case, both ratios (wall time
    and process CPU time of the same interleaved batches), agreement, target."""
    print("\n| case | staralign: fusion (incl. graph build) | GTSAM | ratio wall (incl. build) "
          "| ratio CPU (incl. build) | same estimate / covariance | ahead of GTSAM |")
    print("|---|---|---|---|---|---|---|")
    for label, _, (tw, twb, tg), (cw, cwb, cg), d_est, d_cov, *_ in summary:
        same = "" if d_est < 1e-3 and d_cov < 1e-6 else " NOT within 0.001 arcsec / 1e-6"
        met = tg / tw >= 1.0 and cg / cw >= 1.0
        met_b = tg / twb >= 1.0 and cg / cwb >= 1.0
        verdict = ("met" if met else "**NOT met**") + (
            ", incl. build too" if met and met_b else ", not incl. build" if met else "")
        print(f"| {label} | {fmt_t(tw)} ({fmt_t(twb)}) | {fmt_t(tg)} | {tg / tw:.2f}x "
              f"({tg / twb:.2f}x) | {cg / cw:.2f}x ({cg / cwb:.2f}x) | {d_est:.1e}\" / "
              f"{d_cov:.1e}{same} | {verdict} |")
    print("(best of", ", ".join(f"{s[0].split(' ')[0]}: {s[8]}" for s in summary),
          "interleaved batches; load",
          ", ".join(f"{s[6]:.1f} -> {s[7]:.1f}" for s in summary),
          "; solver:", ", ".join(f"{s[0].split(' ')[0]} {s[1]}" for s in summary) + ")")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help="build/lookup at 10 and 100 frames, fusion up to 100 frames")
    ap.add_argument("--full", action="store_true",
                    help="build/lookup at 1,000 frames too, fusion up to 3,000 frames")
    ap.add_argument("--fusion-only", action="store_true",
                    help="only the fusion comparison with GTSAM (skips pytransform3d)")
    ap.add_argument("--max-fusion-frames", type=int, default=None,
                    help="largest fusion case (default: 3000 with --full or --fusion-only, "
                         "100 with --quick, else 1000)")
    ap.add_argument("--seed", type=int, default=20261214)
    args = ap.parse_args(argv)
    if TransformManager is None or gtsam is None:
        print("pytransform3d and gtsam are needed (pip install -e .[bench])")
        return 1
    rng = np.random.default_rng(args.seed)
    sizes = (10, 100, 1000) if args.full else (10, 100)
    rows: list = []
    checks: list = []
    print(f"python {platform.python_version()}, numpy {np.__version__}, "
          f"{platform.machine()}, {platform.processor() or platform.system()}", flush=True)
    if not args.fusion_only:
        bench_build_lookup(rows, sizes, 300, rng)
    # its own generator: the same fusion graphs with and without --fusion-only
    mx = args.max_fusion_frames or (3000 if args.full or args.fusion_only
                                    else 100 if args.quick else 1000)
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; {blas.describe()}",
          flush=True)
    summary: list = []
    bench_fusion(rows, checks, np.random.default_rng([args.seed, 1]), mx, summary)
    print(f"load average at the end {os.getloadavg()[0]:.2f}")
    print_fusion_summary(summary)

    print("\n| case | staralign | pytransform3d check=False / GTSAM | pytransform3d check=True "
          "| speed-up vs first | speed-up vs check=True | target |")
    print("|---|---|---|---|---|---|---|")
    all_met = True
    for name, ours, other, other2, target in rows:
        r1 = other / ours
        r2 = "" if other2 is None else f"{other2 / ours:.1f}x"
        if target is None:
            tgt = ""
        else:
            met = r1 >= target and (other2 is None or other2 / ours >= target)
            all_met &= met
            tgt = f">= {target:g}x: {'met' if met else 'NOT met'}"
        print(f"| {name} | {fmt_t(ours)} | {fmt_t(other)} | "
              f"{'' if other2 is None else fmt_t(other2)} | {r1:.1f}x | {r2} | {tgt} |")
    print("\n| fusion check vs GTSAM | estimate diff (arcsec) | cov max rel diff "
          "| GN iterations ours / GTSAM | within 0.001\" and 1e-6 |")
    print("|---|---|---|---|---|")
    ok = True
    for label, d_est, d_cov, it_o, it_g in checks:
        good = d_est < 1e-3 and d_cov < 1e-6
        ok &= good
        print(f"| {label} | {d_est:.2e} | {d_cov:.2e} | {it_o} / {it_g} | "
              f"{'yes' if good else 'NO'} |")
    print("\nLookups: staralign returns matrix + covariance (cache of the component rebuilt in "
          "each timed batch); pytransform3d the 4x4 matrix only.\nFusion: staralign = "
          "Gauss-Newton + marginal covariance of one pair on a built graph (and incl. building "
          "it); GTSAM = factor graph + Gauss-Newton + Marginals, initial values given "
          "(their computation not timed). Fusion timings: best of 40 interleaved batches of ~5 ms.")
    print(f"\nall targets met: {all_met}; fusion agrees with GTSAM: {ok}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
