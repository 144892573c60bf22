"""``staralign budget``: the paper's error budget (Tables 3-6), computed vs printed, what-ifs."""
from __future__ import annotations

import json
import sys

from staralign.app.commands import _argtypes


def register(sub) -> None:
    p = sub.add_parser(
        "budget", help="error budget: the paper's Tables 3-6 recomputed, flagged, what-ifs",
        description="Recompute every total of the paper's Tables 3-6 from its own printed "
                    "components (sigma_total = sqrt(sum n sigma^2) and the paper's helper "
                    "rules), print it next to the paper's figure and flag every row where the "
                    "figure is not the computed one rounded up. The 'model' column follows the "
                    "links between tables (Table 6 -> 5 -> 4 -> 3) and applies what-ifs. "
                    "--monte-carlo N runs the virtual stand with the budget's parameters "
                    "(what-ifs included) and prints the measured errors next to the model. "
                    "Related: 'staralign plan' predicts M[cube <- internal] of a planned scan "
                    "(points, step, repeats, theodolite, star tracker) from its real geometry "
                    "before measuring; 'staralign montecarlo' runs the wider virtual-stand "
                    "study.",
        epilog="examples: staralign budget --set points=26 --set theodolite=2;  "
               "staralign budget --json --monte-carlo 100;  "
               "staralign plan --points 26 --repeats 2 --theodolite 2")
    p.add_argument("--json", action="store_true",
                   help="print a JSON list of rows (arcsec) instead of the tables")
    p.add_argument("--set", dest="settings", action="append", default=[], metavar="PATH=VALUE",
                   help="what-if, repeatable: PARAM=X (points=26, repeats=2, fov_deg=20, "
                        "resolution_arcsec@high=50, exact_roll=1), RESULT=S (theodolite=2), "
                        "RESULT.COMPONENT=S (theodolite.circle=1, mount_frame.holes=10/40), "
                        "RESULT.COMPONENT.n=X; S is 'v' or 'direction/roll' in arcsec")
    p.add_argument("--file", metavar="BUDGET.json",
                   help="another budget document (default: the paper's tables)")
    p.add_argument("--list", action="store_true",
                   help="list parameters, results and components that --set can change")
    p.add_argument("--monte-carlo", type=int, default=0, metavar="N",
                   help="also run N Monte Carlo runs per variant on the virtual stand (the "
                        "budget's scan and field of view, one star direction and one theodolite "
                        "pointing as in the model; Stage I, Stage II variants 1 and 2, solved by "
                        "the session solver) and show the measured errors of the internal-frame "
                        "realisation, the Table 4 links and the Table 3 cube and mount chains "
                        "next to the model, and where the roll rule sigma_z ~ sigma_xy*2/phi "
                        "holds (about 0.1 s per run and variant)")
    p.add_argument("--seed", type=_argtypes.seed, default=0, help="Monte Carlo seed (default 0)")
    p.set_defaults(func=run)


def _fmt(s, width=13) -> str:
    if s is None:
        return "-".rjust(width)
    return s.text(2).rjust(width)


def _flag_text(row) -> str:
    if not row.flag:
        return ""
    if row.diff is None:
        return "FLAG (one side missing)"
    return (f"FLAG printed-computed {row.diff[0]:+.2f}\"/{row.diff[1]:+.2f}\""
            f" (rounded up: {row.expected.text(1)})")


def run(args) -> int:
    from staralign.core import budget as B

    try:
        base = B.load_budget(args.file) if args.file else B.paper_budget()
        b = B.apply_overrides(base, args.settings)
        rows = B.budget_rows(b, baseline=base)
    except B.BudgetError as exc:
        print(f"staralign budget: {exc}", file=sys.stderr)
        return 2
    if args.list and not args.json:
        print("parameters:")
        for name, vals in b.params.items():
            v = ", ".join(f"{k}={x:g}" for k, x in vals.items())
            print(f"  {name:20s} {v:28s} {b.param_docs.get(name, '')}")
        print("results and components:")
        for rid, r in b.results.items():
            print(f"  {rid:18s} (table {r.table}) {r.item}")
            for c in r.components:
                print(f"    {rid}.{c.id:16s} n={c.n:g}  {c.name}")
        return 0

    checks = B.standard_roll_checks()
    mc = None
    if args.monte_carlo:
        if args.monte_carlo < 2:
            print("staralign budget: --monte-carlo needs at least 2 runs", file=sys.stderr)
            return 2
        from staralign.sim import montecarlo as MC

        print(f"staralign budget: virtual-stand Monte Carlo, {args.monte_carlo} runs x "
              f"{len(b.variants)} variant(s)...", file=sys.stderr)
        try:
            mc = MC.budget_study(b, args.monte_carlo, seed=args.seed)
        except B.BudgetError as exc:
            print(f"staralign budget: {exc}", file=sys.stderr)
            return 2

    if args.json:
        print(json.dumps([_json_row(B, b, r, mc) for r in rows], indent=1))
        return 0

    print(b.title or "error budget")
    if b.source:
        print(b.source)
    for v, note in b.variant_notes.items():
        print(f"  variant {v}: {note}")
    if b.applied:
        print("what-ifs applied to the model: " + ", ".join(b.applied))
    print("computed = total from the table's own printed components; printed = the paper; "
          "model = linked tree" + (" with what-ifs; baseline = without" if b.applied else ""))
    table = None
    last_id = None
    for r in rows:
        if r.table != table:
            table = r.table
            head = f"{'computed':>13} {'printed':>13} {'model':>13}"
            if b.applied:
                head += f" {'baseline':>13}"
            print(f"\nTable {table}{'':26s}{head}")
        if r.id != last_id:
            print(f"  {r.item}" + (f"  ({r.note})" if r.note else ""))
            last_id = r.id
        name = f"{r.id}" + (f" [{r.variant}]" if r.variant else "")
        line = f"    {name:28s} {_fmt(r.computed)} {_fmt(r.printed)} {_fmt(r.model)}"
        if b.applied:
            line += f" {_fmt(r.baseline)}"
        print(line + ("  " + _flag_text(r) if r.flag else ""))
        variant = r.variant or b.variants[0]
        printed_vals = B.component_values(b, r.id, variant, "printed")
        model_vals = B.component_values(b, r.id, variant, "model")
        for (c, n, _s), (_, nm, sm) in zip(printed_vals, model_vals, strict=True):
            printed = c.text if c.sigma[variant] is None and c.text else \
                (c.sigma[variant].text(1) if c.sigma[variant] else "-")
            link = f" <- {c.ref}" if c.ref else ""
            print(f"      . {c.name[:44]:44s} {printed:>10s} n={n:<4g} model "
                  f"{'-' if sm is None else sm.text(2)} n={nm:g}{link}")
    nflag = sum(r.flag for r in rows)
    print(f"\n{nflag} of {sum(r.printed is not None for r in rows)} printed figures flagged "
          "(not the computed value rounded up at the printed precision).")

    print("\nRoll rule check: exact least-squares sigmas of vector observations "
          "(information matrix sum(I - r r^T)/sigma^2) vs sigma_z ~ sigma_xy * 2/phi")
    print(f"  {'layout':8s} {'N':>3s} {'FOV':>5s} {'sigma/pt':>8s} {'xy exact':>9s} "
          f"{'z exact':>9s} {'z rule':>9s} {'exact/rule':>10s}")
    for c in checks:
        print(f"  {c.layout:8s} {c.n_points:3d} {c.fov_deg:5.1f} {c.sigma_point:8.2f} "
              f"{c.exact_xy:9.3f} {c.exact_z:9.3f} {c.rule_z:9.3f} {c.ratio:10.2f}")
    print("  The rule holds for points on the edge of the field of view; a crosshair 1 deg apart "
          "(+-3 deg for 14 points)\n  gives a roll sigma several times larger, and stars spread "
          "over the field about sqrt(2) larger.")
    if mc:
        _print_mc(mc)
    print("\nPlan a scan before measuring: staralign plan --points 26 --step 1 --repeats 2 "
          "--theodolite 2 --resolution 10 --fov 20\n  (predicted M[cube <- int] from the "
          "scan's real geometry, next to this budget's rule).")
    return 0


def _roll_checks_for(B, b, variant: str) -> list[dict]:
    """The roll-rule check for the model's own scan (points, step, FOV, one point's sigma)."""
    import math

    ev = B.evaluate(b, variant, "model")
    star, theo = ev.get("star_direction"), ev.get("theodolite")
    if star is None or theo is None or not {"points", "fov_deg", "step_deg"} <= set(b.params):
        return []
    sp = math.hypot(star.xy, theo.xy)
    n = int(round(b.param("points", variant)))
    fov, step = b.param("fov_deg", variant), b.param("step_deg", variant)
    if n < 2 or fov <= 0 or step <= 0 or sp <= 0:
        return []
    return [B.roll_check(layout, n, fov, sp, step).as_json() for layout in ("cross", "edge",
                                                                              "disk")]


def _json_row(B, b, r, mc) -> dict:
    """A row of the issue's schema {table, item, variant, sigma_xy, sigma_z, printed_xy,
    printed_z, flag} (+ id, diff, rounded-up, model, baseline; + Monte Carlo fields)."""
    d = r.as_json()
    variant = r.variant or b.variants[0]
    if r.id == "internal_frame":
        d["roll_check"] = _roll_checks_for(B, b, variant)
    if mc is not None:
        m = mc.row(r.id, variant)
        d.update(mc_xy=None, mc_z=None, mc_predicted_xy=None, mc_predicted_z=None,
                 mc_nees=None, mc_runs=mc.n_runs, mc_variant=variant, mc_quantity=None)
        if m is not None:
            d.update(mc_xy=round(m.mc_xy, 6), mc_z=round(m.mc_z, 6),
                     mc_predicted_xy=round(m.predicted_xy, 6),
                     mc_predicted_z=round(m.predicted_z, 6),
                     mc_nees=None if m.nees is None else round(m.nees, 4),
                     mc_quantity=m.quantity)
        if r.id == "internal_frame" and variant in mc.scans:
            sc, ring = mc.scans[variant], mc.rings[variant]
            d["mc_roll_rule"] = {
                "scan": {"layout": "cross", "points_used": sc.used, "step_deg": sc.step_deg,
                         "reach_deg": sc.reach_deg, "mc_z": sc.mc_z, "rule_z": sc.rule_z_fov,
                         "mc_over_rule_z": sc.z_over_rule_fov},
                "edge": {"layout": "ring", "points_used": ring.used,
                         "radius_deg": ring.reach_deg, "mc_xy": ring.mc_xy, "mc_z": ring.mc_z,
                         "rule_z": ring.rule_z_fov, "mc_over_rule_z": ring.z_over_rule_fov}}
    return d


def _print_mc(mc) -> None:
    import math

    def pair(x, y):
        return "-" if x is None else f"{x:.2f}\"/{y:.2f}\""

    scatter = 100.0 / math.sqrt(2.0 * mc.n_runs)
    print(f"\nMonte Carlo on the virtual stand, {mc.n_runs} runs per variant (seed {mc.seed}): "
          "the real geometry of the Stage I stand with\nthe budget's scan and of the Stage II "
          "stand (variant 1: cubes, variant 2: seat simulators), solved by the session solver,"
          "\nerrors against the simulated truth; arcsec, per axis X/Y (direction) / about the "
          f"boresight Z. Monte Carlo scatter of a sigma ~{scatter:.0f} %.")
    for v, p in mc.params.items():
        print(f"  variant {v}: star {p['star_sigma']:.2f}\", theodolite {p['theodolite_sigma']:.2f}"
              f"\", {p['points']} points {p['step_deg']:g} deg apart x{p['repeats']}, FOV "
              f"{p['fov_deg']:g} deg, each seat {pair(*p['seat_interface'])} off the "
              "instrument's mount (sqrt2 x mounting frame realised)")
    print(f"  {'row':16s} {'variant':7s} {'model':>15s} {'MC measured':>15s} "
          f"{'solver/propag.':>15s} {'NEES':>5s} {'MC/model':>11s}")
    for r in mc.rows:
        ratio = "-" if not r.model_xy else f"{r.mc_xy / r.model_xy:.2f}/{r.mc_z / r.model_z:.2f}"
        nees = "-" if r.nees is None else f"{r.nees:.2f}"
        print(f"  {r.result:16s} {r.variant:7s} {pair(r.model_xy, r.model_z):>15s} "
              f"{pair(r.mc_xy, r.mc_z):>15s} {pair(r.predicted_xy, r.predicted_z):>15s} "
              f"{nees:>5s} {ratio:>11s}")
    for k, (rid, q) in enumerate(dict((r.result, r.quantity) for r in mc.rows).items()):
        print(f"  {'measured:' if k == 0 else '':10s} {rid:16s} {q}")
    print("  solver/propag. = the sigma the solver's covariance predicts (mean over runs); "
          "NEES = mean e^T C^-1 e (3 if right).")
    t12 = [r for r in mc.rows if r.result == "body_from_cube" and r.model_xy]
    if t12 and max(r.mc_xy / r.model_xy for r in t12) < 0.8:
        r = t12[0]
        print(f"  M[body <- cube]: the budget takes 12 pointings as sqrt(12) x sigma "
              f"({r.model_xy:.2f}\"); the stand's least-squares\n  adjustment of the same "
              f"pointings gives {r.mc_xy:.2f}\"/{r.mc_z:.2f}\": pointings that determine the "
              "same angles average, they do not add.")
    print("\nThe roll rule sigma_z ~ sigma_xy * 2/phi on the virtual stand (phi = field of view):")
    tol = max(0.25, 2.5 * scatter / 100.0)
    for v in mc.scans:
        for label, c in (("the budget's cross", mc.scans[v]), ("a ring on the FOV edge",
                                                               mc.rings[v])):
            k = c.z_over_rule_fov
            verdict = "holds" if abs(k - 1.0) <= tol else "does NOT hold"
            print(f"  {v:5s} {label:22s} {c.used:3d} points, reach {c.reach_deg:5.2f} of "
                  f"{c.fov_deg / 2:g} deg: MC z {c.mc_z:7.2f}\" = {k:5.2f} x rule "
                  f"({c.rule_z_fov:.2f}\") -> {verdict} (within {100 * tol:.0f} %)")
    print("  The rule assumes every star at the edge of the field of view; a crosshair spreads "
          "its points from the\n  boresight outwards, so its roll sigma is larger by about "
          "(FOV/2) / RMS off-axis angle of the points.")
