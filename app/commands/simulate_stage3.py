"""``staralign simulate stage3``: a simulated flight CSV of two star trackers and a gyro."""
from __future__ import annotations

import sys

from staralign.app.commands import _argtypes

#: most samples per tracker `simulate stage3` writes (memory stays well under 1 GB)
_MAX_SAMPLES = 2_000_000


def register(sub) -> None:
    p = sub.add_parser(
        "stage3", help="flight CSV: two star trackers (+ gyro) with correlated errors and truth",
        description="Two star trackers on one body with a known M[st2 <- st1], attitude errors "
                    "per axis sigma_xy = Delta/40, sigma_z = sigma_xy*2/phi (the paper's rule), "
                    "first-order Gauss-Markov in time plus a white part, st2 time stamps offset "
                    "and with a drop-out, a gyro with noise and bias; the truth in a "
                    "'# truth:' comment.")
    p.add_argument("--out", default="-", metavar="FILE", help="output CSV (default: stdout)")
    p.add_argument("--seed", type=_argtypes.seed, default=0)
    p.add_argument("--duration", type=_argtypes.finite_float, default=1800.0, metavar="S")
    p.add_argument("--rate", type=_argtypes.finite_float, default=2.0, metavar="HZ")
    p.add_argument("--resolution-arcsec", type=_argtypes.finite_float, default=10.0, metavar="D")
    p.add_argument("--fov-deg", type=_argtypes.finite_float, default=20.0, metavar="F")
    p.add_argument("--corr-time", type=_argtypes.finite_float, default=30.0, metavar="S",
                   help="Gauss-Markov correlation time of the tracker errors")
    p.add_argument("--slew-deg-s", type=_argtypes.nonneg_float, default=0.05,
                   help="amplitude of the body-rate variation per axis")
    p.add_argument("--no-gyro", action="store_true")
    p.add_argument("--no-gap", action="store_true", help="no st2 drop-out")
    p.set_defaults(func=run)


def run(args) -> int:
    from staralign.sim import flight as F

    for name in ("duration", "rate", "resolution_arcsec", "fov_deg", "corr_time"):
        if getattr(args, name) <= 0:
            print(f"staralign simulate stage3: --{name.replace('_', '-')} must be positive",
                  file=sys.stderr)
            return 2
    if args.duration * args.rate > _MAX_SAMPLES:
        print(f"staralign simulate stage3: --duration x --rate = {args.duration * args.rate:.3g} "
              f"samples; at most {_MAX_SAMPLES:,} (a day at 10 Hz is 864,000)", file=sys.stderr)
        return 2
    cfg = F.Stage3Config(duration=args.duration, rate=args.rate,
                         resolution_arcsec=args.resolution_arcsec, fov_deg=args.fov_deg,
                         corr_time=args.corr_time, slew_deg_s=args.slew_deg_s,
                         gyro=not args.no_gyro, seed=args.seed,
                         gap=None if args.no_gap else (min(600.0, args.duration / 3), 20.0))
    text = F.simulate_stage3(cfg)
    if args.out == "-":
        sys.stdout.write(text)
    else:
        try:
            with open(args.out, "w", encoding="utf-8", newline="") as f:
                f.write(text)
        except OSError as exc:
            print(f"staralign simulate stage3: cannot write {args.out}: {exc}", file=sys.stderr)
            return 2
        print(f"wrote {args.out}: {args.duration:g} s at {args.rate:g} Hz", file=sys.stderr)
    return 0
