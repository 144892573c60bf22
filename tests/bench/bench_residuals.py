"""Bench: per-edge residuals (``FrameGraph.edge_residuals``) now vs the anchor commit.

    .venv/bin/python tests/bench/bench_residuals.py [--full] [--anchor COMMIT]

The anchor is ``core/frames.py`` as it was at ``--anchor`` (default: before issue 17 item 2),
loaded from git beside the current one, so both run in one process, interleaved (median of
``--rounds`` alternating repeats), on the same graphs: a chain, a random tree, and local loops
(a chain with extra edges from each frame to the 2nd and 3rd next: every edge checked), at 10,
1,000 and 10,000 frames. Each timing is the fusion plus the residuals of a freshly built
graph; the fusion alone is printed too. The anchor at 10,000 frames takes minutes per case:
only with ``--full``, at 1,000 frames once (1-3 s per case). The results are compared
(chi-square, redundancy, residuals).

First the two figures issue 17 sets targets for (local-loop residuals at 10,000 frames, a
1,000-session campaign fused and queried 20 times, each under 1 s) against ``core/frames.py``
at the start of this round (``--round-anchor``), interleaved, wall and CPU time (the CPU time
of this process, which other work on a shared machine disturbs far less).

Then ``check_loops`` on local loops at 1,000 and 10,000 frames against the commit before it
was batched (``--loops-anchor``), and campaign-size graphs (100 and 1,000 sessions of 10
frames, each session one correlated group) fused and queried 20 times, the anchor (dense
normal equations for correlated groups) at 100 sessions only.
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import statistics
import subprocess
import sys
import time

from staralign.core.blas import limit_threads

limit_threads()  # as the entry points: one BLAS thread unless set (before numpy loads)

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from staralign.core import blas  # noqa: E402
from staralign.core import frames as NEW  # noqa: E402
from staralign.core.rotations import ARCSEC  # noqa: E402

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.join(ROOT, "tests"))  # graph_helpers
from graph_helpers import session_groups_graph  # noqa: E402

ANCHOR = "3ddde7f"  # the commit before per-edge residuals became linear
LOOPS_ANCHOR = "c4d9196"  # the commit before check_loops was batched
ROUND_ANCHOR = "0af57f6"  # core/frames.py before the selected inversion in rounds


def load_anchor(commit: str):
    """``core/frames.py`` of ``commit`` as a module beside the current one. From the commit
    that hooked ``core/fusion_small.py`` in (which imports ``frames``), that commit's
    ``fusion_small`` is loaded too and wired to the anchor's ``frames``, not the current one."""
    def show(path):
        return subprocess.run(["git", "-C", ROOT, "show", f"{commit}:{path}"],
                              capture_output=True, text=True, check=True).stdout

    src = show("core/frames.py")
    name = f"staralign.core.frames_{commit}"
    if "from .fusion_small import" in src:
        small = show("core/fusion_small.py").replace(
            "from . import frames as F", f"from . import frames_{commit} as F")
        src = src.replace("from .fusion_small import", f"from .fusion_small_{commit} import")
        load_module(f"staralign.core.fusion_small_{commit}", small, lazy=True)
    return load_module(name, src)


def load_module(name: str, src: str, lazy: bool = False):
    """Module ``name`` from the source text ``src`` (kept in /tmp); ``lazy``: registered now,
    run at its first import (it imports a module not loaded yet)."""
    path = os.path.join("/tmp", name.replace(".", "_") + ".py")
    with open(path, "w") as f:
        f.write(src)
    spec = importlib.util.spec_from_file_location(name, path)
    if lazy:
        spec.loader = importlib.util.LazyLoader(spec.loader)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def topology(kind: str, n: int, rng) -> list[tuple[int, int]]:
    if kind == "chain":
        return [(i, i + 1) for i in range(n - 1)]
    if kind == "tree":
        return [(int(rng.integers(0, i)), i) for i in range(1, n)]
    pairs = [(i, i + 1) for i in range(n - 1)]
    pairs += [(i, i + 2) for i in range(n - 2)] + [(i, i + 3) for i in range(0, n - 3, 2)]
    return pairs


def make_edges(pairs, n, rng):
    truth = Rotation.random(n, random_state=int(rng.integers(2**31))).as_matrix()
    out = []
    noise = rng.normal(size=(len(pairs), 3))
    sig = rng.uniform(2.0, 30.0, size=(len(pairs), 3)) * ARCSEC
    dm = Rotation.from_rotvec(noise * sig).as_matrix()
    for k, (a, b) in enumerate(pairs):
        out.append((f"f{a}", f"f{b}", truth[b].T @ truth[a] @ dm[k], np.diag(sig[k] ** 2)))
    return out


def build(mod, edges):
    g = mod.FrameGraph()
    for a, b, m, c in edges:
        g.add_transition(a, b, m, cov=c)
    return g


def run(mod, edges, cpu=False):
    g = build(mod, edges)
    t0, c0 = time.perf_counter(), time.process_time()
    res = g.edge_residuals()
    t = time.perf_counter() - t0
    return ((t, time.process_time() - c0) if cpu else t), res


def fusion_only(mod, edges):
    g = build(mod, edges)
    t0 = time.perf_counter()
    g.transition(edges[0][0], edges[-1][1])
    return time.perf_counter() - t0


def compare(a, b) -> float:
    """Largest difference between two residual lists (relative chi-square, absolute
    redundancy and residual in arcsec)."""
    d = 0.0
    for x, y in zip(a, b, strict=True):
        assert x.edge == y.edge and x.dof == y.dof, (x, y)
        d = max(d, abs(x.chi2 - y.chi2) / max(1.0, y.chi2),
                float(np.max(np.abs(x.redundancy - y.redundancy))),
                float(np.max(np.abs(x.residual_arcsec - y.residual_arcsec))))
    return d


def fmt(t):
    return "-" if t is None else (f"{t * 1e3:.1f} ms" if t < 1 else f"{t:.2f} s")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--full", action="store_true", help="the anchor at 10,000 frames too")
    ap.add_argument("--anchor", default=ANCHOR)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--round-anchor", default=ROUND_ANCHOR,
                    help="the commit whose core/frames.py the target figures are compared with")
    ap.add_argument("--loops-anchor", default=LOOPS_ANCHOR,
                    help="the commit whose check_loops is the anchor of the loop checks")
    ap.add_argument("--targets-only", action="store_true",
                    help="only the two target figures against --round-anchor")
    args = ap.parse_args(argv)
    old = load_anchor(args.anchor)
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}; {blas.describe()}; "
          f"anchor {args.anchor}; median of {args.rounds} interleaved repeats")
    t_start = time.time()
    bench_targets(args)
    if args.targets_only:
        return 0
    print("\n| graph | frames | edges | now: residuals (fusion alone) | anchor | speed-up "
          "| max difference |")
    print("|---|---|---|---|---|---|---|")
    for kind in ("chain", "tree", "local loops"):
        for n in (10, 1000, 10000):
            rng = np.random.default_rng([n, len(kind)])
            edges = make_edges(topology(kind, n, rng), n, rng)
            with_anchor = n < 10000 or args.full
            rounds = args.rounds if n <= 1000 else 1
            t_new, t_old, t_fus = [], [], []
            for r in range(rounds):
                t, res_new = run(NEW, edges)
                t_new.append(t)
                t_fus.append(fusion_only(NEW, edges))
                if with_anchor and (n < 1000 or r == 0):  # the anchor: 1-3 s at 1,000, once
                    t, res_old = run(old, edges)
                    t_old.append(t)
            tn, tf = statistics.median(t_new), statistics.median(t_fus)
            to = statistics.median(t_old) if t_old else None
            diff = f"{compare(res_new, res_old):.1e}" if with_anchor else "-"
            sp = f"{to / tn:.0f}x" if to else "-"
            print(f"| {kind} | {n} | {len(edges)} | {fmt(tn)} ({fmt(tf)}) | {fmt(to)} | {sp} "
                  f"| {diff} |", flush=True)
    bench_loops(old, args)
    bench_campaign_graph(old, args)
    print(f"\nload average at the end {os.getloadavg()[0]:.2f}; whole run "
          f"{time.time() - t_start:.0f} s")
    return 0


def query_campaign(graph, qs):
    """A fresh fusion of ``graph`` and the queries ``qs`` with their covariances: ``(wall,
    cpu, wall to the first answer, transitions)``."""
    graph._changed()
    t0, c0 = time.perf_counter(), time.process_time()
    out = [graph.transition(*qs[0])]
    t1 = time.perf_counter()
    out += [graph.transition(a, b) for a, b in qs[1:]]
    for t in out:
        t.cov_in(t.src)
    return time.perf_counter() - t0, time.process_time() - c0, t1 - t0, out


def campaign_queries(nf: int) -> list[tuple[str, str]]:
    return [(f"f{q}", f"f{(nf // 2 + 37 * q) % nf}") for q in range(20)]


def bench_targets(args) -> None:
    """The issue's two targets, now vs ``--round-anchor`` interleaved (median of
    ``--rounds``): wall and CPU time, the results compared."""
    base = load_anchor(args.round_anchor)
    print(f"\nissue 17 targets, now vs core/frames.py of {args.round_anchor} interleaved "
          f"(median of {args.rounds}; load {os.getloadavg()[0]:.2f})\n")
    print("| figure | now: wall (CPU) | anchor: wall (CPU) | speed-up (CPU) | max difference "
          "| target |")
    print("|---|---|---|---|---|---|")
    n = 10000
    rng = np.random.default_rng([n, len("local loops")])
    edges = make_edges(topology("local loops", n, rng), n, rng)
    tn, ta = [], []
    for _ in range(args.rounds):
        t, res_n = run(NEW, edges, cpu=True)
        tn.append(t)
        t, res_a = run(base, edges, cpu=True)
        ta.append(t)
    target_line(f"local-loop residuals, {n:,} frames / {len(edges):,} edges (fusion + "
                "edge_residuals)", tn, ta, f"{compare(res_n, res_a):.1e}")
    rng = np.random.default_rng([1000, 5])
    state = rng.bit_generator.state
    g, nf = campaign_graph(NEW, 1000, 10, rng)
    rng.bit_generator.state = state
    ga, _ = campaign_graph(base, 1000, 10, rng)
    qs = campaign_queries(nf)
    tn, ta = [], []
    for _ in range(args.rounds):
        t, c, _t1, out_n = query_campaign(g, qs)
        tn.append((t, c))
        t, c, _t1, out_a = query_campaign(ga, qs)
        ta.append((t, c))
    target_line(f"campaign 1,000 sessions / {nf:,} frames / {len(g.edges()):,} edges, fused + "
                "20 queries with covariance", tn, ta, diff_transitions(out_n, out_a))
    print(f"\nload average after the targets {os.getloadavg()[0]:.2f}", flush=True)


def target_line(name, tn, ta, diff) -> None:
    wn, cn = (statistics.median(x) for x in zip(*tn, strict=True))
    wa, ca = (statistics.median(x) for x in zip(*ta, strict=True))
    met = "met" if wn < 1.0 else "**NOT met**"
    print(f"| {name} | {fmt(wn)} ({fmt(cn)}) | {fmt(wa)} ({fmt(ca)}) | {wa / wn:.1f}x "
          f"({ca / cn:.1f}x) | {diff} | < 1 s: {met} (CPU {'met' if cn < 1.0 else 'NOT met'}) |",
          flush=True)


def diff_transitions(res_n, res_a) -> str:
    """Largest difference of two lists of transitions: rotation (arcsec) / covariance
    (relative to its largest entry)."""
    de = max(float(np.linalg.norm(NEW._log(x.matrix.T @ y.matrix))) / ARCSEC
             for x, y in zip(res_n, res_a, strict=True))
    dc = max(float(np.abs(x.cov - y.cov).max() / np.abs(y.cov).max())
             for x, y in zip(res_n, res_a, strict=True))
    return f"{de:.1e}\" / {dc:.1e}"


def bench_loops(old, args) -> None:
    """check_loops on the local-loop graphs, now vs the check_loops of ``--loops-anchor``."""
    anchor = load_anchor(args.loops_anchor)
    print(f"\ncheck_loops (every fundamental loop composed and tested; anchor "
          f"{args.loops_anchor}; median of {args.rounds} interleaved repeats, one at 10,000)\n")
    print("| graph | frames | loops | now | anchor | speed-up | max difference |")
    print("|---|---|---|---|---|---|---|")
    for n in (1000, 10000):
        rng = np.random.default_rng([n, 11])
        edges = make_edges(topology("local loops", n, rng), n, rng)
        gn, ga = build(NEW, edges), build(anchor, edges)
        tn, ta = [], []
        for _ in range(args.rounds if n <= 1000 else 1):  # the anchor: ~20 s at 10,000
            for g, ts in ((gn, tn), (ga, ta)):
                g._changed()
                t0 = time.perf_counter()
                out = g.check_loops()
                ts.append(time.perf_counter() - t0)
                if g is gn:
                    ln = out
                else:
                    la = out
        d = 0.0
        for x, y in zip(ln, la, strict=True):
            assert x.edges == y.edges and x.frames == y.frames and x.closes == y.closes
            d = max(d, abs(x.chi2 - y.chi2) / max(1.0, y.chi2),
                    float(np.abs(x.misclosure_arcsec - y.misclosure_arcsec).max()))
        a, b = statistics.median(tn), statistics.median(ta)
        print(f"| local loops | {n} | {len(ln)} | {fmt(a)} | {fmt(b)} | {b / a:.0f}x "
              f"| {d:.1e} |", flush=True)


def campaign_graph(mod, n_sessions, per, rng):
    g, _, nf = session_groups_graph(mod, n_sessions, per, rng)
    return g, nf


def bench_campaign_graph(old, args) -> None:
    """Fusion of a campaign-size graph (correlated session groups) and 20 queries with their
    covariances; the anchor (dense normal equations for correlated groups) only where its
    (3 frames)^2 matrices fit: 1,000 frames."""
    print(f"\ncampaign-size graphs: fusion + 20 queries M[b <- a] with covariance (median of "
          f"{args.rounds} repeats, a fresh fusion each; anchor {args.anchor}, once)\n")
    print("| sessions | frames | edges | now: fusion + 20 queries (first query) | anchor "
          "| speed-up | max difference (arcsec / cov relative) |")
    print("|---|---|---|---|---|---|---|")
    for ns in (100, 1000):
        rng = np.random.default_rng([ns, 5])
        state = rng.bit_generator.state
        g, nf = campaign_graph(NEW, ns, 10, rng)
        ga = None
        if ns <= 100:
            rng.bit_generator.state = state
            ga, _ = campaign_graph(old, ns, 10, rng)
        qs = campaign_queries(nf)
        tn, tf, ta = [], [], []
        for r in range(args.rounds):
            t, _c, t1, res_n = query_campaign(g, qs)
            tn.append(t)
            tf.append(t1)
            if ga is not None and r == 0:  # the dense anchor: ~20 s, once
                t, _c, _t1, res_a = query_campaign(ga, qs)
                ta.append(t)
        diff = "-" if ga is None else diff_transitions(res_n, res_a)
        a = statistics.median(tn)
        b = statistics.median(ta) if ta else None
        sp = f"{b / a:.1f}x" if b else "-"
        print(f"| {ns} | {nf} | {len(g.edges())} | {fmt(a)} ({fmt(statistics.median(tf))}) "
              f"| {fmt(b)} | {sp} | {diff} |", flush=True)


if __name__ == "__main__":
    sys.exit(main())
