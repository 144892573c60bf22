"""Monte Carlo on the virtual stand vs the paper's budget rules (500 runs per row with --full).

Run: .venv/bin/python tests/bench/bench_montecarlo.py [--full | --runs N]
70 runs per row by default (issue 17: every bench under 2 minutes, each default about 40 s on
a quiet machine; 100 runs took 42 s at load ~1.5, 500 runs 308 s at load ~6), ``--full`` for
500. With 70 runs an honest mean NEES lies within 2.46..3.58 (95 %, printed for the runs made)
and a Monte Carlo sigma is known to about 8.5 % (1 / sqrt(2 runs)).
Prints the internal-frame table (N = 14, 26; 1-degree cross and a cross stretched to 90 % of
the field-of-view half-angle; FOV 20 and 10 deg), the chain table M[body <- int] by cube and
by mount (and the Table 4 links) with each seat sqrt(2) x 7"/28" off the instrument's mount,
each run a new spacecraft, and the study behind 'staralign budget --monte-carlo N' (the paper's
budget, both variants: model vs measured vs predicted, and the roll rule on a cross and on a
ring at the field-of-view edge).
"""
from __future__ import annotations

import argparse
import math
import time

import benchenv

RUN = benchenv.start("bench_montecarlo")  # one BLAS thread, as the entry points (before numpy)

from scipy.stats import chi2  # noqa: E402
from staralign.sim import montecarlo as MC  # noqa: E402

DEFAULT_RUNS, FULL_RUNS = 70, 500


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=None,
                    help=f"runs per row ({DEFAULT_RUNS}, --full {FULL_RUNS})")
    ap.add_argument("--full", action="store_true", help=f"{FULL_RUNS} runs per row")
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
    if a.runs is None:
        a.runs = FULL_RUNS if a.full else DEFAULT_RUNS
    lo, hi = chi2.ppf([0.025, 0.975], 3 * a.runs) / a.runs
    print(f"{a.runs} runs per row: an honest mean NEES (3 dof) lies within {lo:.2f}..{hi:.2f} "
          f"(95 %); a Monte Carlo sigma is known to about "
          f"{100 / math.sqrt(2 * a.runs):.1f} % (1 sigma)")
    t0 = time.perf_counter()
    cases = MC.internal_frame_study(a.runs, a.seed, star_sigma=1.0, theodolite_sigma=3.0)
    t1 = time.perf_counter()
    print(f"Internal-frame realisation, star 1\", theodolite 3\", {a.runs} runs per row "
          f"({t1 - t0:.1f} s)")
    print(MC.internal_frame_table(cases))
    for star in (10.0,):
        c = MC.internal_frame_case(14, 1.0, 10.0, a.runs, a.seed, star_sigma=star)
        print(f"star {star:g}\" FOV 10 (the paper's 'high' end), N=14, 1-deg cross: "
              f"MC {c.mc_xy:.2f}\"/{c.mc_z:.2f}\", rule {c.rule_xy:.2f}\"/{c.rule_z_fov:.2f}\" "
              f"(MC/rule z {c.z_over_rule_fov:.2f})")
    t2 = time.perf_counter()
    st = MC.chain_study(a.runs, a.seed, interface_arcsec=MC.SEAT_INTERFACE_ARCSEC)
    t3 = time.perf_counter()
    print(f"\nChains M[body <- int], each seat sqrt(2) x 7\"/28\" off the mount, {a.runs} runs "
          f"({t3 - t2:.1f} s)")
    print(MC.chain_table(st))
    st0 = MC.chain_study(a.runs, a.seed, interface_arcsec=(0.0, 0.0))
    print(f"\nChains without the interface error, {a.runs} runs")
    print(MC.chain_table(st0))
    from staralign.core import budget as B

    t4 = time.perf_counter()
    bs = MC.budget_study(B.paper_budget(), a.runs, a.seed)
    print(f"\nstaralign budget --monte-carlo {a.runs} ({time.perf_counter() - t4:.1f} s)")
    print(f"{'row':16s} {'variant':7s} {'model':>15s} {'MC':>15s} {'predicted':>15s} NEES")
    for r in bs.rows:
        print(f"{r.result:16s} {r.variant:7s} {r.model_xy:6.2f}\"/{r.model_z:6.2f}\" "
              f"{r.mc_xy:6.2f}\"/{r.mc_z:6.2f}\" {r.predicted_xy:6.2f}\"/{r.predicted_z:6.2f}\" "
              + ("-" if r.nees is None else f"{r.nees:.2f}"))
    for v in bs.scans:
        for name, c in (("cross", bs.scans[v]), ("ring", bs.rings[v])):
            print(f"roll rule {v:5s} {name:5s} reach {c.reach_deg:5.2f} deg: MC z {c.mc_z:6.2f}\" "
                  f"= {c.z_over_rule_fov:.2f} x rule {c.rule_z_fov:.2f}\"")
    RUN.finish()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
