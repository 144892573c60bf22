"""``staralign simulate stage1``: a simulated Stage I session on the virtual stand."""
from __future__ import annotations

import sys


def register(sub) -> None:
    p = sub.add_parser(
        "stage1", help="observation file of a Stage I session (cube, bracket cube, star tracker)",
        description="Three theodolites (T1 reference and T2 autocollimating on the instrument "
                    "cube and the bracket cube, T3 projecting the star), mutual sightings, a "
                    "crosshair scan 1 deg apart; noise per the paper's Tables 5 and 6. The "
                    "ground truth is written in the file's 'truth' block.")
    p.add_argument("--points", type=int, default=26, metavar="N",
                   help="scan nodes (14 to 26 as in the paper; default 26)")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    p.add_argument("--out", default="-", metavar="FILE", help="output file (default: stdout)")
    p.add_argument("--star-sigma", type=float, default=3.0, metavar="ARCSEC",
                   help="1-sigma of one star direction per axis (paper: 1 to 10)")
    p.add_argument("--theodolite-sigma", type=float, default=3.0, metavar="ARCSEC",
                   help="1-sigma of one theodolite pointing per axis (paper: 3)")
    p.add_argument("--face-two", action="store_true", help="also read every pointing on face II")
    p.add_argument("--repeats", type=int, default=1, metavar="N",
                   help="readings of each pointing per face")
    p.set_defaults(func=run)


def run(args) -> int:
    prog = "staralign simulate stage1"
    if not 2 <= args.points <= 60:
        print(f"{prog}: --points must be between 2 and 60 (the paper uses 14 to 26)",
              file=sys.stderr)
        return 2
    if args.repeats < 1:
        print(f"{prog}: --repeats must be at least 1", file=sys.stderr)
        return 2
    if args.star_sigma <= 0 or args.theodolite_sigma <= 0:
        print(f"{prog}: sigmas must be positive", file=sys.stderr)
        return 2
    from staralign.core import obsfile
    from staralign.core.simulator import simulate_stage1

    s = simulate_stage1(points=args.points, seed=args.seed, star_sigma_arcsec=args.star_sigma,
                        theodolite_sigma_arcsec=args.theodolite_sigma, face_two=args.face_two,
                        repeats=args.repeats)
    text = obsfile.dumps(s)
    if args.out == "-":
        sys.stdout.write(text)
    else:
        try:
            with open(args.out, "w", encoding="utf-8") as f:
                f.write(text)
        except OSError as exc:
            print(f"{prog}: cannot write {args.out}: {exc.strerror or exc}", file=sys.stderr)
            return 2
        print(f"wrote {args.out}: {len(s.observations)} observations", file=sys.stderr)
    return 0
