"""``staralign montecarlo``: the virtual stand against the analytic error budget."""
from __future__ import annotations

import json
import sys

from staralign.app.commands import _argtypes


def register(sub) -> None:
    p = sub.add_parser(
        "montecarlo", help="Monte Carlo on the virtual stand vs the budget rules",
        description="Run the virtual stand and the session solver many times and compare the "
                    "measured errors with the paper's rules: the internal-frame realisation "
                    "(M[T3 <- int] and M[cube <- int], N = 14 and 26 points, 1-degree cross and "
                    "a cross stretched to the field edge, FOV 20 and 10 deg; the roll rule "
                    "sigma_z ~ sigma_xy*2/phi with phi = FOV, = the scan's reach, = twice its "
                    "RMS off-axis angle) and the chains M[body <- int] by cube and by mount "
                    "(a new spacecraft per run) against Table 3 and the propagated covariance. "
                    "'staralign budget --monte-carlo N' runs the same virtual stand with the "
                    "budget's own parameters (and what-ifs) next to every simulated row.")
    p.add_argument("--runs", type=int, default=100, metavar="N")
    p.add_argument("--seed", type=_argtypes.seed, default=0)
    p.add_argument("--study", choices=("internal", "chains", "all"), default="all")
    p.add_argument("--star-sigma", type=_argtypes.finite_float, default=1.0, metavar="ARCSEC")
    p.add_argument("--theodolite-sigma", type=_argtypes.finite_float, default=3.0,
                   metavar="ARCSEC")
    p.add_argument("--interface", default="9.9/39.6", metavar="D/R",
                   help="chain study: error of one seat (Stage I bracket, spacecraft seat) "
                        "against the instrument's own mount, direction/roll arcsec; default "
                        "9.9/39.6 = sqrt(2) x the paper's 7\"/28\" (two surfaces per seat)")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=run)


def run(args) -> int:
    from staralign.app.commands.simulate_stage2 import parse_pair
    from staralign.sim import montecarlo as MC

    if args.runs < 2 or args.star_sigma <= 0 or args.theodolite_sigma <= 0:
        print("staralign montecarlo: --runs must be at least 2 and sigmas positive",
              file=sys.stderr)
        return 2
    try:
        interface = parse_pair(args.interface)
    except ValueError as exc:
        print(f"staralign montecarlo: --interface: {exc}", file=sys.stderr)
        return 2
    out = {}
    if args.study in ("internal", "all"):
        out["internal_frame"] = MC.internal_frame_study(args.runs, args.seed, args.star_sigma,
                                                        args.theodolite_sigma)
    if args.study in ("chains", "all"):
        out["chains"] = MC.chain_study(args.runs, args.seed, star_sigma=args.star_sigma,
                                       theodolite_sigma=args.theodolite_sigma,
                                       interface_arcsec=interface)
    if args.json:
        doc = {}
        if "internal_frame" in out:
            doc["internal_frame"] = [c.as_json() for c in out["internal_frame"]]
        if "chains" in out:
            doc["chains"] = out["chains"].as_json()
        print(json.dumps(doc, indent=1))
        return 0
    if "internal_frame" in out:
        print(f"Internal-frame realisation, {args.runs} runs per row, star {args.star_sigma:g}\","
              f" theodolite {args.theodolite_sigma:g}\" (arcsec; MC = measured error of "
              f"M[T3 <- int];\n rule = Table 5 (**) with phi = FOV; 'z reach'/'z rms': the rule "
              f"with phi = 2 x reach / 2 x RMS off-axis angle of the points)")
        print(MC.internal_frame_table(out["internal_frame"]))
    if "chains" in out:
        st = out["chains"]
        print(f"\nChains M[body <- int], {st.n_runs} runs (new spacecraft each), interface "
              f"{st.interface_arcsec[0]:g}\"/{st.interface_arcsec[1]:g}\" (direction/roll, "
              f"internal axes)")
        print(MC.chain_table(st))
    return 0
