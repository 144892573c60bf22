"""Bench of the session solver (plain script, not collected by pytest).

1. Star-pair part: the internal-frame attitude from N projected stars with noise on BOTH sides
   (theodolite 3", tracker 5"), solver vs scipy ``Rotation.align_vectors``: RMS error against
   truth per axis, NEES of the solver's covariance, time per estimate.
2. Full 26-point Stage I session: solve time.
3. Incremental: time to add one scan point (and to read the updated transition).

12 s at load ~0.5 on 2 cores (8.7 s of CPU): no ``--full``.
"""
from __future__ import annotations

import math
import time

import benchenv

RUN = benchenv.start("bench_solver")  # one BLAS thread, as the entry points (before numpy)

import numpy as np  # noqa: E402
from scipy.spatial.transform import Rotation  # noqa: E402
from staralign.core import obsfile, solver  # noqa: E402
from staralign.core.readings import reading_from_los  # noqa: E402
from staralign.core.rotations import ARCSEC  # noqa: E402
from staralign.sim import simulator as sim  # noqa: E402

RNG = np.random.default_rng(2026)
SIG_T, SIG_S = 3.0, 5.0


def perturb(v, sig):
    a = np.array([1.0, 0, 0]) if abs(v[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(v, a)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(v, e1)
    d = RNG.normal(0, sig * ARCSEC, 2)
    w = v + d[0] * e1 + d[1] * e2
    return w / np.linalg.norm(w)


def star_pair_session(R_int_theo, n):
    """Only the projection theodolite (the reference) and the tracker: n stars of a cross."""
    u_true = [np.array([math.tan(math.radians(x)), math.tan(math.radians(y)), 1.0])
              for x, y in sim.cross_offsets(n)]
    u_true = [u / np.linalg.norm(u) for u in u_true]
    obs, S, U = [], [], []
    for k, u in enumerate(u_true):
        s = -(R_int_theo.T @ u)  # beam direction in the theodolite frame
        sm = perturb(s, SIG_T)
        um = perturb(u, SIG_S)
        hz, v = reading_from_los(sm)
        obs.append(obsfile.Observation("star", "T3", hz, v, "I", instrument="st1", point=k,
                                       vector=tuple(um)))
        S.append(sm)
        U.append(um)
    sess = obsfile.Session([obsfile.Theodolite("T3", SIG_T)],
                           [obsfile.Frame("st1.internal", "internal")],
                           [obsfile.Instrument("st1", "star_tracker", "st1.internal", SIG_S)],
                           obs, reference="T3")
    return sess, np.array(S), np.array(U)


def bench_star_pairs(n=26, trials=400):
    e_sol, e_sp, nees, t_sol, t_sp = [], [], [], [], []
    for _ in range(trials):
        R = Rotation.random(random_state=RNG.integers(1 << 31)).as_matrix()  # M[int <- theo]
        sess, S, U = star_pair_session(R, n)
        t0 = time.perf_counter()
        tr = solver.solve(sess).transition("T3", "st1.internal")  # M[int <- T3]
        t1 = time.perf_counter()
        rot, _ = Rotation.align_vectors(U, -S)  # u ~ R (-s)
        t2 = time.perf_counter()
        t_sol.append(t1 - t0)
        t_sp.append(t2 - t1)
        e1 = Rotation.from_matrix(tr.matrix.T @ R).as_rotvec()  # in T3 axes
        e2 = Rotation.from_matrix(rot.as_matrix().T @ R).as_rotvec()
        # express both in internal axes (boresight z) for the direction/roll split
        e_sol.append(R @ e1)
        e_sp.append(R @ e2)
        nees.append(e1 @ np.linalg.solve(tr.cov, e1))
    e_sol, e_sp = np.array(e_sol) / ARCSEC, np.array(e_sp) / ARCSEC
    rms = lambda e: np.sqrt(np.mean(e ** 2, axis=0))  # noqa: E731
    print(f"star-pair part: {n} stars, theodolite {SIG_T}\" + tracker {SIG_S}\" per axis, "
          f"{trials} trials")
    print("  RMS error about internal x, y, z  solver : "
          + ", ".join(f"{x:.3f}\"" for x in rms(e_sol)))
    print("  RMS error about internal x, y, z  scipy  : "
          + ", ".join(f"{x:.3f}\"" for x in rms(e_sp)))
    pred = math.sqrt(SIG_T ** 2 + SIG_S ** 2) / math.sqrt(n)
    print(f"  paper's rule sqrt(st^2+ss^2)/sqrt(n) for x, y: {pred:.3f}\"")
    print(f"  solver mean NEES (3 dof): {np.mean(nees):.3f}")
    print(f"  median time per estimate: solver {np.median(t_sol) * 1e3:.3f} ms "
          f"(full session machinery), scipy align_vectors {np.median(t_sp) * 1e3:.3f} ms")


def bench_full(points=26, runs=100, face_two=False):
    kw = ({"face_two": True, "collimation_arcsec": {"T1": 20.0, "T2": -15.0, "T3": 10.0},
           "index_arcsec": 12.0} if face_two else {})
    s = sim.simulate_stage1(points=points, seed=1, **kw)
    solver.solve(s)
    ts = []
    for _ in range(runs):
        t0 = time.perf_counter()
        solver.solve(s)
        ts.append(time.perf_counter() - t0)
    what = ", faces I and II, collimation and index estimated" if face_two else ""
    print(f"full {points}-point Stage I session ({len(s.observations)} observations{what}): "
          f"solve median {np.median(ts) * 1e3:.2f} ms, min {np.min(ts) * 1e3:.2f} ms "
          f"(target <= 20 ms)")


def bench_incremental(start=6, points=26, reps=20):
    full = sim.simulate_stage1(points=points, seed=2)
    stars = {}
    for o in full.observations:
        if o.type == "star":
            stars.setdefault(o.point, []).append(o)
    base = obsfile.Session(full.theodolites, full.frames, full.instruments,
                           [o for o in full.observations
                            if o.type != "star" or o.point < start], full.reference)
    t_add, t_both = [], []
    for _ in range(reps):
        inc = solver.IncrementalSolver(base)
        for p in range(start, points):
            t0 = time.perf_counter()
            inc.add_point(stars[p])
            t1 = time.perf_counter()
            tr = inc.transition("st1.internal", "st1.cube")
            t2 = time.perf_counter()
            t_add.append(t1 - t0)
            t_both.append(t2 - t0)
    ref = solver.solve(full).transition("st1.internal", "st1.cube")
    d = Rotation.from_matrix(tr.matrix.T @ ref.matrix).as_rotvec() / ARCSEC
    print(f"incremental: add one scan point median {np.median(t_add) * 1e3:.3f} ms "
          f"(p95 {np.percentile(t_add, 95) * 1e3:.3f} ms); with the updated transition and "
          f"covariance {np.median(t_both) * 1e3:.3f} ms (target <= 1 ms)")
    print(f"  after {points - start} added points vs a full solve: max difference "
          f"{np.abs(d).max():.4f}\" (sigma {ref.sigma_arcsec().min():.2f}\" .. "
          f"{ref.sigma_arcsec().max():.2f}\")")


if __name__ == "__main__":
    bench_star_pairs()
    bench_full()
    bench_full(face_two=True)
    bench_incremental()
    RUN.finish()
