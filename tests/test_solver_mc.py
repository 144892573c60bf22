"""Monte Carlo: the solver's covariance is honest (NEES ~ 3) and reaches the Cramer-Rao bound.

The bound is computed here independently of the solver: the raw measurement model (theodolite
circle readings Hz, V and the tracker's gnomonic coordinates) is written again from the
observation-format conventions, differentiated numerically at the true parameters, and the
Fisher information J^T Sigma^-1 J inverted and marginalised onto each transition.
"""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from staralign.core import solver
from staralign.sim import simulator as sim

SIG_T = 3.0  # arcsec, theodolite
SIG_S = 5.0  # arcsec, star tracker
AS = math.pi / 180 / 3600
N_MC = 200
PAIRS = [("st1.internal", "st1.cube"), ("st1.internal", "bracket.cube"),
         ("st1.cube", "bracket.cube")]


def err(M_hat, M_true):
    return Rotation.from_matrix(M_hat.T @ M_true).as_rotvec()


class RawModel:
    """h(p): every raw reading of a face-I session plan as a function of the parameters."""

    def __init__(self, session, truth):
        self.obs = session.observations
        self.s = session
        self.theos = ["T2", "T3"]
        self.frames = ["st1.internal", "st1.cube", "bracket.cube"]
        self.M0 = {f: truth.attitude[f] for f in self.frames}  # M[F <- stand]
        self.faces = {f.id: f.face_normals() for f in session.frames}
        self.points = sorted({o.point for o in self.obs if o.type == "star"})
        self.lines = sorted({tuple(sorted((o.theodolite, o.target)))
                             for o in self.obs if o.type == "sighting"})
        p = [truth.azimuth[t] for t in self.theos] + [0.0] * (3 * len(self.frames))
        for k in self.points:
            d = np.array(session.truth["star_directions_stand"][f"st1:{k}"])
            p += [math.atan2(d[1], d[0]), math.asin(d[2])]
        for a, b in self.lines:
            d = truth.position[b] - truth.position[a]
            d /= np.linalg.norm(d)
            p += [math.atan2(d[1], d[0]), math.asin(d[2])]
        self.p0 = np.array(p)

    def unpack(self, p):
        az = {"T1": 0.0, **{t: p[i] for i, t in enumerate(self.theos)}}
        o = len(self.theos)
        M = {f: Rotation.from_rotvec(p[o + 3 * i:o + 3 * i + 3]).as_matrix() @ self.M0[f]
             for i, f in enumerate(self.frames)}
        o += 3 * len(self.frames)

        def dirn(a, e):
            return np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        stars = {k: dirn(p[o + 2 * i], p[o + 2 * i + 1]) for i, k in enumerate(self.points)}
        o += 2 * len(self.points)
        lines = {ab: dirn(p[o + 2 * i], p[o + 2 * i + 1]) for i, ab in enumerate(self.lines)}
        return az, M, stars, lines

    @staticmethod
    def hzv(s_stand, az):
        c, sn = math.cos(az), math.sin(az)
        x = c * s_stand[0] + sn * s_stand[1]
        y = -sn * s_stand[0] + c * s_stand[1]
        return [math.atan2(-y, x), math.acos(max(-1.0, min(1.0, s_stand[2])))]

    def h(self, p):
        az, M, stars, lines = self.unpack(p)
        out = []
        for o in self.obs:
            if o.type == "autocollimation":
                n = np.array(self.faces[o.frame][o.face])
                out += self.hzv(-(M[o.frame].T @ n), az[o.theodolite])
            elif o.type == "sighting":
                ab = tuple(sorted((o.theodolite, o.target)))
                d = lines[ab] if ab[0] == o.theodolite else -lines[ab]
                out += self.hzv(d, az[o.theodolite])
            else:
                d = stars[o.point]
                out += self.hzv(d, az[o.theodolite])
                u = -(M["st1.internal"] @ d)
                out += [u[0] / u[2], u[1] / u[2]]
        return np.array(out)

    def noise_cov(self):
        hp = self.h(self.p0)
        var = []
        i = 0
        blocks = []
        for o in self.obs:
            v = hp[i + 1]
            blocks.append(np.diag([(SIG_T * AS / math.sin(v)) ** 2, (SIG_T * AS) ** 2]))
            i += 2
            if o.type == "star":
                g = hp[i:i + 2]
                u = np.array([g[0], g[1], 1.0])
                u /= np.linalg.norm(u)
                a = np.cross(u, [1.0, 0, 0])
                a /= np.linalg.norm(a)
                b = np.cross(u, a)
                G = np.zeros((2, 2))
                eps = 1e-7
                for j, e in enumerate((a, b)):
                    w = u + eps * e
                    G[:, j] = (np.array([w[0] / w[2], w[1] / w[2]]) - g) / eps
                blocks.append((SIG_S * AS) ** 2 * G @ G.T)
                i += 2
        n = sum(b.shape[0] for b in blocks)
        C = np.zeros((n, n))
        k = 0
        for b in blocks:
            C[k:k + 2, k:k + 2] = b
            k += 2
        del var
        return C

    def jacobian(self, fun, eps=1e-6):
        f0 = fun(self.p0)
        J = np.zeros((len(f0), len(self.p0)))
        for j in range(len(self.p0)):
            dp = np.zeros_like(self.p0)
            dp[j] = eps
            d = fun(self.p0 + dp) - fun(self.p0 - dp)
            J[:, j] = (d + math.pi) % (2 * math.pi) - math.pi  # Hz wraps at 360
        return J / (2 * eps)

    def crb(self, pairs):
        Jh = self.jacobian(self.h)
        F = Jh.T @ np.linalg.solve(self.noise_cov(), Jh)
        P = np.linalg.inv(F)
        out = {}
        _, M_true, _, _ = self.unpack(self.p0)
        for a, b in pairs:
            T_true = M_true[b] @ M_true[a].T

            def g(p, a=a, b=b, T_true=T_true):
                _, M, _, _ = self.unpack(p)
                return err(T_true, M[b] @ M[a].T)
            Jg = self.jacobian(g)
            out[(a, b)] = Jg @ P @ Jg.T
        return out


@pytest.fixture(scope="module")
def base():
    s = sim.simulate_stage1(points=26, seed=77, star_sigma_arcsec=SIG_S)
    return s, sim.StandTruth.from_dict(s.truth)


def test_solver_covariance_equals_independent_crb(base):
    s, truth = base
    crb = RawModel(s, truth).crb(PAIRS)
    sol = solver.solve(s)
    for a, b in PAIRS:
        C = sol.transition(a, b).cov
        rel = np.linalg.norm(C - crb[(a, b)]) / np.linalg.norm(crb[(a, b)])
        assert rel < 0.01, (a, b, rel)


def test_monte_carlo_nees_and_efficiency(base):
    s, truth = base
    crb = RawModel(s, truth).crb(PAIRS)
    errs = {p: [] for p in PAIRS}
    nees = {p: [] for p in PAIRS}
    chi2 = []
    for n in range(N_MC):
        ss = sim.simulate_stage1(points=26, seed=77, star_sigma_arcsec=SIG_S, truth=truth,
                                 noise_seed=10_000 + n)
        sol = solver.solve(ss)
        chi2.append(sol.chi2 / sol.dof)
        for a, b in PAIRS:
            t = sol.transition(a, b)
            e = err(t.matrix, truth.transition(a, b))
            errs[(a, b)].append(e)
            nees[(a, b)].append(e @ np.linalg.solve(t.cov, e))
    assert 0.9 < np.mean(chi2) < 1.1
    for p in PAIRS:
        m = np.mean(nees[p])
        assert 2.5 < m < 3.5, (p, m)
        E = np.array(errs[p])
        # unbiased: mean error within 3.5 standard errors on every axis
        se = np.sqrt(np.diag(crb[p]) / N_MC)
        assert np.all(np.abs(E.mean(axis=0)) < 3.5 * se), (p, E.mean(axis=0) / se)
        # efficient: the empirical covariance is the Cramer-Rao bound (whitened eigenvalues ~1)
        L = np.linalg.cholesky(crb[p])
        W = np.linalg.solve(L, np.linalg.solve(L, np.cov(E.T)).T)
        ev = np.linalg.eigvalsh(0.5 * (W + W.T))
        assert ev.min() > 0.7 and ev.max() < 1.35, (p, ev)


def test_monte_carlo_over_random_stands():
    """Different truth every session (misalignments, azimuths, cube normals), 14 points."""
    vals = []
    for n in range(N_MC):
        ss = sim.simulate_stage1(points=14, seed=5000 + n, star_sigma_arcsec=SIG_S)
        truth = sim.StandTruth.from_dict(ss.truth)
        t = solver.solve(ss).transition("st1.internal", "st1.cube")
        e = err(t.matrix, truth.transition("st1.internal", "st1.cube"))
        vals.append(e @ np.linalg.solve(t.cov, e))
    assert 2.5 < np.mean(vals) < 3.5
    # chi-square(3) tail: about 1 % beyond 11.34
    assert np.mean(np.array(vals) > 11.34) < 0.035
