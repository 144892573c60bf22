"""Solve a stored session and store its solution: :func:`solve_and_store` (Qt-free).

The scan runner's ``on_finished`` hook: the session's (non-excluded) observations are solved
by :func:`staralign.core.solver.solve` and the solution, every transition with its covariance
and provenance, and the frame-graph snapshot are stored in one transaction.
"""
from __future__ import annotations

from staralign.core.store import SessionStore

#: the solver named in every stored solution made here
SOLVER_NAME = "staralign.core.solver.solve"


def operation_label(kinds: dict[str, str], instruments: dict[str, str], src: str,
                    dst: str) -> str:
    """Table 2 operation a transition belongs to (``kinds``: frame id -> kind; ``instruments``:
    internal frame id -> instrument id)."""
    ks, kd = kinds.get(src), kinds.get(dst)
    if ks == "internal" and kd == "cube":
        inst = instruments.get(src, "")
        return "stage1.op2a" if dst.startswith(inst + ".") else "stage1.op2b"
    if ks == "cube" and kd == "cube":
        return "stage1.op2b"
    if "mount" in (ks, kd):
        return "stage1.op1" if "internal" not in (ks, kd) else "stage1.op3"
    return "transition"


def solve_and_store(store: SessionStore, session_id: int, *, reuse: bool = True) -> list[int]:
    """Solve the session's (non-excluded) observations and store the solution (chi-square,
    residuals per stored step), every transition with its covariance and provenance, and the
    frame-graph snapshot, in one transaction. Returns the new result ids.

    ``reuse`` (default): when the latest stored solution was made by this solver from exactly
    the observations (ids) in use now, nothing is added and its result ids are returned, so a
    scan killed between storing its solution and being marked complete, then resumed, does not
    get a second, identical solution. ``reuse=False`` always adds a new solution.
    """
    from staralign.core import export, obsfile, solver
    from staralign.core.frames import FrameGraph

    doc = export.observation_document(store, session_id)
    steps = [o["step"] for o in doc["observations"]]
    ids = {o.step: o.id for o in store.observations(session_id)}
    used = [ids[k] for k in steps]
    if reuse:
        sols = store.solutions(session_id)
        if (sols and sols[-1].solver == SOLVER_NAME
                and sols[-1].summary.get("observations") == used):
            return [r.id for r in store.results(session_id, sols[-1].id)]
    session = obsfile.from_dict(doc)
    sol = solver.solve(session)
    kinds = {f.id: f.kind for f in session.frames}
    insts = {i.frame: i.id for i in session.instruments}
    residuals = []
    for r in sol.residuals:
        step = steps[r.observation]
        residuals.append({"step": step, "observation_id": ids[step], "part": r.part,
                          "type": r.type, "arcsec": list(r.arcsec),
                          "normalised": list(r.normalised), "outlier": r.outlier})
    summary = {"dof": sol.dof, "iterations": sol.iterations, "p_value": sol.p_value,
               "azimuth_deg": sol.azimuth_deg, "azimuth_sigma_arcsec": sol.azimuth_sigma_arcsec,
               "vertical_checks": [dict(vc.__dict__) for vc in sol.vertical_checks],
               "warnings": list(sol.warnings), "n_outliers": len(sol.outliers),
               "observations": used}
    results = []
    for t in sol.transitions:
        op = operation_label(kinds, insts, t.src, t.dst)
        results.append({"operation": op, "src": t.src, "dst": t.dst, "matrix": t.matrix,
                        "covariance": t.cov_src, "covariance_axes": "src",
                        "provenance": {"observations": used, "operation": op,
                                       "solver": SOLVER_NAME,
                                       "chi2": sol.chi2, "dof": sol.dof}})
    # the solution id is not known before the insert: the graph's provenance names the
    # session and the observations; the snapshot's label names the solution
    g = FrameGraph()
    sol.to_frame_graph(g, provenance={"session": session_id, "observations": len(used)})
    graph = g.to_dict()
    _, rids = store.add_solution(session_id, solver=SOLVER_NAME, chi2=sol.chi2, dof=sol.dof,
                                 residuals=residuals, summary=summary, results=results,
                                 frame_graph=graph)
    return rids

