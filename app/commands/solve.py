"""``staralign solve FILE [FILE...] [--json]``: maximum-likelihood adjustment of sessions."""
from __future__ import annotations

import json
import math
import sys


def register(sub) -> None:
    p = sub.add_parser(
        "solve", help="solve observation files: every transition with covariance, residuals",
        description="Adjusts each observation file as one session (theodolite azimuths, frame "
                    "attitudes, star directions) and prints every transition it determines. "
                    "A file that cannot be read or solved is reported on stderr (exit code 2); "
                    "the other files are still processed.")
    p.add_argument("files", nargs="+", metavar="FILE")
    p.add_argument("--json", action="store_true",
                   help="one JSON object per file per line (matrix = M[to <- from], covariance "
                        "in rad^2 in the 'from' frame axes)")
    p.set_defaults(func=run)


def _json_line(path: str, sol) -> str:
    return json.dumps({
        "file": path, "chi2": sol.chi2, "dof": sol.dof,
        "transitions": [t.to_dict() for t in sol.transitions],
        "residuals": [r.to_dict() for r in sol.residuals],
        "azimuth_deg": sol.azimuth_deg,
        "vertical_checks_arcsec": [
            {"a": v.a, "b": v.b, "misclosure": float(v.misclosure_arcsec)}
            for v in sol.vertical_checks],
        "outliers": [r.observation for r in sol.outliers],
        "warnings": sol.warnings,
    }, allow_nan=False)


def _report(path: str, session, sol) -> str:
    from staralign.core.rotations import format_dms, matrix_to_rotvec

    kinds = {f.id: f.kind for f in session.frames}
    out = [f"== {path}",
           f"chi2 = {sol.chi2:.2f} for {sol.dof} degrees of freedom (chi2/dof = "
           f"{sol.chi2 / sol.dof if sol.dof else float('nan'):.2f}, p = {sol.p_value:.3f}); "
           f"{len(session.observations)} observations, {sol.iterations} iterations"]
    az = ", ".join(f"{t} {format_dms(a)} +/- {sol.azimuth_sigma_arcsec[t]:.1f}\""
                   for t, a in sol.azimuth_deg.items())
    out.append(f"theodolite azimuths (stand = {sol.reference}): {az}")
    for v in sol.vertical_checks:
        out.append(f"vertical check {v.a}<->{v.b}: V_A + V_B - 180 = "
                   f"{v.misclosure_arcsec:+.1f}\"")
    for t in sol.transitions:
        out.append("")
        out.append(f"M[{t.to} <- {t.frm}]")
        for row in t.matrix:
            out.append("  " + "  ".join(f"{x:+.9f}" for x in row))
        rv = matrix_to_rotvec(t.matrix)
        ang = math.degrees(float((rv @ rv) ** 0.5))
        out.append(f"  rotation {format_dms(ang)} ; rotation vector in {t.frm} x, y, z: "
                   + ", ".join(format_dms(math.degrees(a), signed=True) for a in rv))
        sig = t.sigma_arcsec
        line = (f"  sigma about {t.frm} x, y, z: " + ", ".join(f"{s:.2f}\"" for s in sig))
        if kinds.get(t.frm) == "internal":
            line += f" ; direction/roll (boresight Z) {t.direction_roll(2).as_arcsec_text(1)}"
        out.append(line)
    bad = sol.outliers
    out.append("")
    if bad:
        out.append("outliers (|w| > 3.5): " + ", ".join(
            f"observations[{r.observation}] {r.part} ({r.type}) "
            f"{r.arcsec[0]:+.1f}\" {r.arcsec[1]:+.1f}\"" for r in bad))
    else:
        out.append("no outliers (|w| <= 3.5)")
    worst = max(sol.residuals, key=lambda r: max(abs(r.normalised[0]), abs(r.normalised[1])))
    out.append(f"largest normalised residual: observations[{worst.observation}] {worst.part} "
               f"w = {max(worst.normalised, key=abs):+.2f}")
    for w in sol.warnings:
        out.append(f"warning: {w}")
    return "\n".join(out)


def run(args) -> int:
    from staralign.core import obsfile, solver

    rc = 0
    for path in args.files:
        try:
            session = obsfile.load(path)
            sol = solver.solve(session)
        except obsfile.ObservationFileError as exc:
            print(f"staralign solve: {exc}", file=sys.stderr)
            rc = 2
            continue
        except solver.SolverError as exc:
            print(f"staralign solve: {path}: cannot solve: {exc}", file=sys.stderr)
            rc = 2
            continue
        if args.json:
            print(_json_line(path, sol), flush=True)
        else:
            print(_report(path, session, sol), flush=True)
            print()
    return rc
