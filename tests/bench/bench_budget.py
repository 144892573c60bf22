"""Bench: the budget's roll rule vs Monte Carlo, and the flight estimator's sigma vs truth.

1. Vector-observation Monte Carlo (NOT the virtual stand) of the internal-frame fit for a
   crosshair, points on the FOV edge and points spread over the FOV, against the exact
   information-matrix sigmas and the paper's rule sigma_z ~ sigma_xy * 2/phi.
2. Stage III: NEES of M[st2 <- st1] and M[gyro1 <- st1] over many simulated flights, for
   several lengths of data (in correlation times), with and without the small-sample factor
   sqrt(nu/(nu-2)), and the ratio honest/naive sigma.

Run time (issue 17: 576 s): nearly all of it was part 2's 100 simulated flights per duration
(each flight simulated, written as CSV, parsed and analysed twice: ~5 s per seed for the five
durations). 20 seeds by default (the mean NEES of an honest covariance then lies within
2.0..4.2, printed with the table) and durations up to 3600 s (120 correlation times; the
7200 s flights were half of the remaining time: 155-220 s per run), ``--full`` for the old 100
seeds and the 7200 s duration; part 1 (vectorised already) keeps its 3000 runs (~3-9 s).
The default run: 24.9 s (22.1 s of CPU) at load ~1, 62.9 s (31.4 s) at load ~6 (2 cores).
"""
import argparse
import math
import sys
import time

import benchenv

RUN = benchenv.start("bench_budget")  # one BLAS thread, as the entry points (before numpy)

import numpy as np  # noqa: E402
from scipy.stats import chi2  # noqa: E402
from staralign.core import budget as B  # noqa: E402
from staralign.core import flight as F  # noqa: E402
from staralign.sim import budget_mc  # noqa: E402
from staralign.sim import flight as simflight  # noqa: E402


def roll_rule_mc(runs=3000):
    sp = math.sqrt(10.0)
    print(f"internal frame, {sp:.2f}\"/point, {runs} Monte Carlo runs (vector LSQ)")
    print(f"{'layout':8s} {'N':>3s} {'FOV':>5s} {'xy MC':>8s} {'xy exact':>8s} {'z MC':>8s} "
          f"{'z exact':>8s} {'z rule':>8s}")
    for layout, n, fov in (("cross", 14, 20), ("cross", 26, 20), ("edge", 14, 20),
                           ("disk", 14, 20), ("edge", 14, 10)):
        c = B.roll_check(layout, n, fov, sp)
        if layout == "cross":
            dirs = B.cross_directions(n, 1.0)
        elif layout == "edge":
            dirs = B.edge_directions(n, fov)
        else:
            dirs = B.disk_directions(n, fov)
        mc = budget_mc.monte_carlo_internal_frame(
            budget_mc.simulate_vector_lsq(dirs, sp * B.ARCSEC), runs, seed=n + fov)
        print(f"{layout:8s} {n:3d} {fov:5.1f} {mc['sigma_xy']:8.3f} {c.exact_xy:8.3f} "
              f"{mc['sigma_z']:8.3f} {c.exact_z:8.3f} {c.rule_z:8.3f}")


DURATIONS = (300.0, 600.0, 1800.0, 3600.0)
FULL_DURATIONS = DURATIONS + (7200.0,)


def flight_nees(seeds=20, durations=DURATIONS):
    lo, hi = chi2.ppf([0.025, 0.975], 3 * seeds) / seeds
    print(f"\nStage III over {seeds} seeds (2 Hz, Gauss-Markov tau 30 s, 10\", 20 deg); "
          f"an honest covariance puts the mean NEES within {lo:.2f}..{hi:.2f} "
          "(chi-square(3 seeds) / seeds, 95 %)")
    print(f"{'duration':>8s} {'T/tau':>6s} {'pair NEES':>9s} {'no factor':>9s} {'nu':>5s} "
          f"{'z rms x y z':>20s} {'gyro NEES':>9s} {'honest/naive':>12s}")
    for dur in durations:
        pn, pn0, nu, gn, z, ratio = [], [], [], [], [], []
        for s in range(seeds):
            data = F.parse_flight_csv(simflight.simulate_stage3(
                simflight.Stage3Config(seed=1000 + s, duration=dur)))
            res = simflight.score(F.analyse(data), data.truth)
            p, g = res["pairs"][0], res["gyros"][0]
            pn.append(p["nees"])
            pn0.append(simflight.score(F.analyse(data, small_sample=False),
                                       data.truth)["pairs"][0]["nees"])
            nu.append(np.mean(p["dof"]))
            gn.append(g["nees"])
            z.append(np.array(p["truth_error_arcsec"]) / np.array(p["sigma_arcsec"]))
            ratio.append(np.mean(np.array(p["sigma_arcsec"]) / np.array(p["naive_sigma_arcsec"])))
        zr = np.sqrt(np.mean(np.array(z) ** 2, axis=0))
        print(f"{dur:8.0f} {dur / 30:6.0f} {np.mean(pn):9.2f} {np.mean(pn0):9.2f} "
              f"{np.mean(nu):5.1f} {zr[0]:6.2f} {zr[1]:6.2f} {zr[2]:6.2f} {np.mean(gn):9.2f} "
              f"{np.mean(ratio):12.1f}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3000, help="roll-rule Monte Carlo runs")
    ap.add_argument("--seeds", type=int, default=20,
                    help="simulated flights per duration (issue 17: 100 took ~9 of the old "
                    "run's 9.6 minutes; 20 keep the 95 %% band of the mean NEES within 2.0..4.2)")
    ap.add_argument("--full", action="store_true",
                    help="the old 100 seeds and the 7200 s flights")
    args = ap.parse_args(argv)
    t0 = time.time()
    roll_rule_mc(args.runs)
    t1 = time.time()
    seeds = 100 if args.full else args.seeds
    flight_nees(seeds, FULL_DURATIONS if args.full else DURATIONS)
    t2 = time.time()
    print(f"\nroll rule {t1 - t0:.1f} s; Stage III {t2 - t1:.1f} s ({(t2 - t1) / seeds:.2f} s "
          f"per seed, all durations)")
    RUN.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
