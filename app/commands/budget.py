"""``staralign budget``: the paper's error budget (Tables 3-6), computed vs printed, what-ifs."""
from __future__ import annotations

import json
import sys


def register(sub) -> None:
    p = sub.add_parser(
        "budget", help="error budget: the paper's Tables 3-6 recomputed, flagged, what-ifs",
        description="Recompute every total of the paper's Tables 3-6 from its own printed "
                    "components (sigma_total = sqrt(sum n sigma^2) and the paper's helper "
                    "rules), print it next to the paper's figure and flag every row where the "
                    "figure is not the computed one rounded up. The 'model' column follows the "
                    "links between tables (Table 6 -> 5 -> 4 -> 3) and applies what-ifs.")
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
                   help="also run N Monte Carlo runs of the internal-frame fit on plain vector "
                        "observations (NOT the virtual stand, which is not wired in yet)")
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
    checks = B.standard_roll_checks()
    mc = None
    if args.monte_carlo:
        import math

        dirs = B.cross_directions(14, 1.0)
        sp = math.sqrt(10.0)
        sig = B.vector_lsq_sigmas(dirs, sp * B.ARCSEC) / B.ARCSEC
        pred = B.Sigma(float(math.sqrt((sig[0] ** 2 + sig[1] ** 2) / 2)), float(sig[2]))
        mc = B.monte_carlo_internal_frame(B.simulate_vector_lsq(dirs, sp * B.ARCSEC),
                                          args.monte_carlo, seed=1, predicted=pred)
        mc.update({"layout": "cross 14 points 1 deg", "sigma_point": sp,
                   "exact_xy": pred.xy, "exact_z": pred.z,
                   "simulator": "vector observations + Rotation.align_vectors "
                                "(not the virtual stand)"})

    if args.json:
        out = [dict(r.as_json(), kind="table") for r in rows]
        out += [dict(c.as_json(), kind="roll_check", table=None) for c in checks]
        if mc:
            out.append(dict(mc, kind="monte_carlo", table=None))
        print(json.dumps(out, indent=1))
        return 0

    if args.list:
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
        print(f"\nMonte Carlo ({mc['n_runs']} runs, {mc['simulator']}), {mc['layout']}, "
              f"{mc['sigma_point']:.2f}\"/point: sigma_xy {mc['sigma_xy']:.3f}\" "
              f"(exact {mc['exact_xy']:.3f}\"), sigma_z {mc['sigma_z']:.3f}\" "
              f"(exact {mc['exact_z']:.3f}\")")
    return 0
