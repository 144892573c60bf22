"""Monte Carlo on the virtual stand vs the paper's budget rules (>= 500 runs per row).

Run: .venv/bin/python tests/bench/bench_montecarlo.py [--runs N]
Prints the internal-frame table (N = 14, 26; 1-degree cross and a cross stretched to 90 % of
the field-of-view half-angle; FOV 20 and 10 deg) and the chain table M[body <- int] by cube and
by mount with the 7"/28" mounting-frame realisation error, each run a new spacecraft.
"""
from __future__ import annotations

import argparse
import time

from staralign.core import montecarlo as MC


def main(argv=None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    a = ap.parse_args(argv)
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
    st = MC.chain_study(a.runs, a.seed, interface_arcsec=(7.0, 28.0))
    t3 = time.perf_counter()
    print(f"\nChains M[body <- int], interface 7\"/28\", {a.runs} runs ({t3 - t2:.1f} s)")
    print(MC.chain_table(st))
    st0 = MC.chain_study(a.runs, a.seed, interface_arcsec=(0.0, 0.0))
    print(f"\nChains without the interface error, {a.runs} runs")
    print(MC.chain_table(st0))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
