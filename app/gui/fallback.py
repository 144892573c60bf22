"""Stand-ins used by :mod:`staralign.app.gui.backend` while a core module is missing.

Nothing here is used when the real core module is importable; ``Backend.wiring`` says which is
which. Everything is Qt-free so it runs on the scan worker thread.

* :class:`VirtualStand`: a small Stage I op 2a stand (three theodolites, one star tracker with
  its mirror cube, a bracket cube) with ground truth, the noise of Tables 5 and 6 of the paper,
  and simulated devices speaking the ``staralign.core.devices`` protocols (typed commands,
  typed readings), with fault injection.
* :class:`StarPairSolver`: sightings -> theodolite azimuths, autocollimations -> cube attitude,
  star points -> internal-frame attitude (``scipy`` ``Rotation.align_vectors``), first-order
  covariances from the Fisher information, and an add-one-point update.
* :func:`budget_rows`: the paper's rule ``sigma_total = sqrt(sum n_i sigma_i^2)`` for the
  internal-frame realisation and ``M[cube <- internal]`` (Tables 4 and 5).
* :class:`MiniGraph`: path composition with first-order covariance propagation.
"""
from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation
from staralign.core.readings import line_of_sight, reading_from_los
from staralign.core.rotations import ARCSEC, DEG, axis_rotation, matrix_to_rotvec, rotvec_to_matrix

try:  # the device contracts (issue 5) are already in core
    from staralign.core import devices as _dev
except ImportError:  # pragma: no cover
    _dev = None


class SimulatedFault(Exception):
    """Raised by a simulated device when a fault was injected (no core.devices available)."""


def _fault(msg: str) -> Exception:
    if _dev is not None:
        return _dev.DeviceDisconnected(msg)
    return SimulatedFault(msg)


def _rz(theta: float) -> np.ndarray:
    """``M[stand <- T]`` for a theodolite frame turned by ``theta`` about the common vertical."""
    return axis_rotation("z", theta)


# --------------------------------------------------------------------------- the stand


@dataclass
class Theodolite:
    id: str
    role: str                 # "autocollimating" | "projection"
    position: np.ndarray      # metres, stand frame
    azimuth: float            # rad, M[stand <- T] = Rz(azimuth)

    @property
    def m_stand_from_t(self) -> np.ndarray:
        return _rz(self.azimuth)


@dataclass
class StandTruth:
    m_int_from_stand: np.ndarray
    m_cube_from_int: np.ndarray
    m_bracket_from_stand: np.ndarray

    @property
    def m_cube_from_stand(self) -> np.ndarray:
        return self.m_cube_from_int @ self.m_int_from_stand


#: nominal internal frame in the stand: boresight z along stand +x, x along stand +y
NOMINAL_INT_FROM_STAND = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])


class VirtualStand:
    """Ground truth, layout and noisy simulated readings of a Stage I op 2a session."""

    def __init__(self, seed: int = 1, sigma_theod_arcsec: float = 3.0,
                 sigma_star_arcsec: float = 2.0, step_deg: float = 1.0):
        self.rng = np.random.default_rng(seed)
        rng = np.random.default_rng(seed + 1000)
        self.sigma_theod = sigma_theod_arcsec * ARCSEC
        self.sigma_star = sigma_star_arcsec * ARCSEC
        self.step_deg = step_deg
        self.fov_deg = 20.0
        # instrument at the origin, cube on its housing, bracket cube below
        self.tracker_pos = np.array([0.0, 0.0, 0.0])
        self.cube_pos = np.array([-0.08, 0.0, 0.10])
        self.bracket_pos = np.array([-0.05, 0.0, -0.14])
        self.theodolites = {
            "T1": Theodolite("T1", "autocollimating", np.array([-0.08, 1.6, 0.12]), 0.0),
            "T2": Theodolite("T2", "autocollimating", np.array([-1.7, 0.0, 0.11]),
                             float(rng.uniform(-1, 1))),
            "T3": Theodolite("T3", "projection", np.array([2.2, 0.0, 0.01]),
                             float(rng.uniform(-1, 1))),
        }
        small = lambda s: rotvec_to_matrix(rng.normal(0.0, s, 3))  # noqa: E731
        self.truth = StandTruth(
            m_int_from_stand=small(0.2 * DEG) @ NOMINAL_INT_FROM_STAND,
            m_cube_from_int=small(120 * ARCSEC),
            m_bracket_from_stand=small(0.1 * DEG),
        )
        #: faces observed by each autocollimating theodolite: outward normals in cube axes
        self.faces = {"T1": ("+X", np.array([1.0, 0.0, 0.0])),
                      "T2": ("-Z", np.array([0.0, 0.0, -1.0]))}
        self.lock = threading.Lock()
        self._faults: dict[str, deque] = {}
        self.pointing: dict[str, tuple[float, float]] = {}  # projection theodolite set-point

    # -- noise helpers
    def _perturb(self, s: np.ndarray, sigma: float) -> np.ndarray:
        e = self.rng.normal(0.0, sigma, 3)
        e -= s * (s @ e)
        out = s + e
        return out / np.linalg.norm(out)

    def inject_fault(self, device_id: str, message: str, count: int = 1) -> None:
        with self.lock:
            self._faults.setdefault(device_id, deque()).extend([message] * count)

    def _check_fault(self, device_id: str) -> None:
        with self.lock:
            q = self._faults.get(device_id)
            if q:
                raise _fault(q.popleft())

    # -- truth-driven lines of sight
    def sighting_los(self, a: str, b: str) -> np.ndarray:
        ta, tb = self.theodolites[a], self.theodolites[b]
        d = tb.position - ta.position
        return ta.m_stand_from_t.T @ (d / np.linalg.norm(d))

    def autocollimation_los(self, t: str) -> np.ndarray:
        th = self.theodolites[t]
        n_cube = self.faces[t][1]
        n_stand = self.truth.m_cube_from_stand.T @ n_cube
        return th.m_stand_from_t.T @ (-n_stand)

    def star_nominal_reading(self, node: tuple[float, float]) -> tuple[float, float]:
        """Projection theodolite (hz, v) in degrees for a cross node (dx, dy) in degrees."""
        t3 = self.theodolites["T3"]
        d = self.tracker_pos - t3.position
        hz0, v0 = reading_from_los(t3.m_stand_from_t.T @ (d / np.linalg.norm(d)))
        return hz0 + node[0], v0 + node[1]

    def star_los_stand(self, hz: float, v: float) -> np.ndarray:
        return self.theodolites["T3"].m_stand_from_t @ line_of_sight(hz, v)

    def star_vector(self, s_stand: np.ndarray) -> np.ndarray:
        """What the tracker reports for a beam along ``s_stand``: ``-s`` in internal axes."""
        return self._perturb(self.truth.m_int_from_stand @ (-s_stand), self.sigma_star)

    def reading(self, s_t: np.ndarray) -> tuple[float, float]:
        return reading_from_los(self._perturb(s_t, self.sigma_theod))


class SimTheodolite:
    """Simulated theodolite that points where the current step tells it (``aim``)."""

    def __init__(self, stand: VirtualStand, tid: str, delay_s: float = 0.0):
        self.stand, self.id, self.delay_s = stand, tid, delay_s
        self.connected = False
        self._los: np.ndarray | None = None

    def connect(self, timeout: float = 1.0) -> None:
        self.connected = True

    def close(self) -> None:
        self.connected = False

    def aim(self, los_t: np.ndarray) -> None:
        self._los = los_t

    def read_angles(self, cmd=None):
        if self.delay_s:
            time.sleep(self.delay_s)
        if not self.connected:
            raise _fault(f"{self.id} is not connected")
        self.stand._check_fault(self.id)
        if self._los is None:
            raise _fault(f"{self.id}: nothing to read (not pointed)")
        hz, v = self.stand.reading(self._los)
        if _dev is not None:
            return _dev.TheodoliteReading(hz=math.radians(hz), v=math.radians(v), circle="I",
                                          compensator_on=True, timestamp=time.time(),
                                          source=f"simulated {self.id}")
        return {"hz_deg": hz, "v_deg": v, "circle": "I"}


class SimStarTracker:
    """Simulated star tracker coupled to the projection theodolite's beam."""

    def __init__(self, stand: VirtualStand, sid: str = "st1", delay_s: float = 0.0):
        self.stand, self.id, self.delay_s = stand, sid, delay_s
        self.connected = False
        self._beam: np.ndarray | None = None
        self._seq = 0

    def connect(self, timeout: float = 1.0) -> None:
        self.connected = True

    def close(self) -> None:
        self.connected = False

    def illuminate(self, s_stand: np.ndarray) -> None:
        self._beam = s_stand

    def read_stars(self, cmd=None):
        if self.delay_s:
            time.sleep(self.delay_s)
        if not self.connected:
            raise _fault(f"{self.id} is not connected")
        self.stand._check_fault(self.id)
        if self._beam is None:
            raise _fault(f"{self.id}: no star in the field of view")
        v = tuple(float(x) for x in self.stand.star_vector(self._beam))
        self._seq += 1
        if _dev is not None:
            return _dev.StarFrame(stars=(_dev.Star(vector=v),), sequence=self._seq)
        return {"stars": [{"vector": list(v)}]}


# --------------------------------------------------------------------------- the solver


def cross_nodes(n: int, step_deg: float = 1.0) -> list[tuple[float, float]]:
    """Nodes of a cross, ``step_deg`` apart: centre, then +x, -x, +y, -y at growing radius."""
    if not 3 <= n <= 60:
        raise ValueError(f"a cross scan needs 3..60 points, got {n}")
    nodes = [(0.0, 0.0)]
    k = 1
    while len(nodes) < n:
        for d in ((k, 0), (-k, 0), (0, k), (0, -k)):
            if len(nodes) < n:
                nodes.append((d[0] * step_deg, d[1] * step_deg))
        k += 1
    return nodes


@dataclass
class Estimate:
    """One transition with covariance of the small rotation error in ``cov_axes`` axes."""

    src: str
    dst: str
    matrix: np.ndarray            # M[dst <- src]
    cov: np.ndarray               # rad^2, in the axes of ``cov_axes``
    cov_axes: str
    provenance: str = ""


#: residual tilt between levelled theodolites (their common vertical), rad
LEVEL_SIGMA = 0.1 * ARCSEC


def _azimuth_from_pair(s_a: np.ndarray, s_b: np.ndarray) -> float:
    """Azimuth of B's frame in A's frame from a mutual sighting (``s_A = -M s_B``)."""
    return math.atan2(-s_a[1], -s_a[0]) - math.atan2(s_b[1], s_b[0])


@dataclass
class StarPairSolver:
    """Incremental Stage I op 2a adjustment (see module docstring). Stand frame = ``reference``."""

    reference: str = "T1"
    sigma_theod: float = 3.0 * ARCSEC
    sigma_star: float = 2.0 * ARCSEC
    instrument: str = "st1"
    internal: str = "st1.internal"
    cube: str = "st1.cube"
    face_normals: dict = field(default_factory=dict)
    _sight: dict = field(default_factory=dict)
    _auto: list = field(default_factory=list)
    _stars: list = field(default_factory=list)
    _az: dict = field(default_factory=dict)
    _az_var: dict = field(default_factory=dict)

    def add_sighting(self, a: str, b: str, s: np.ndarray) -> None:
        self._sight[(a, b)] = s
        for x, y in ((a, b), (b, a)):
            if (x, y) in self._sight and (y, x) in self._sight and x == self.reference:
                sa, sb = self._sight[(x, y)], self._sight[(y, x)]
                self._az[y] = _azimuth_from_pair(sa, sb)
                h2 = lambda v: max(v[0] ** 2 + v[1] ** 2, 1e-12)  # noqa: E731
                self._az_var[y] = self.sigma_theod ** 2 * (1 / h2(sa) + 1 / h2(sb))
        self._az[self.reference] = 0.0
        self._az_var[self.reference] = 0.0

    def add_autocollimation(self, t: str, face: str, s: np.ndarray) -> None:
        self._auto.append((t, face, s))

    def add_star(self, t: str, s: np.ndarray, v: np.ndarray) -> None:
        self._stars.append((t, s, v))

    @property
    def n_points(self) -> int:
        return len(self._stars)

    def missing(self) -> list[str]:
        need = []
        for t, _, _ in self._auto + [(s[0], None, None) for s in self._stars]:
            if t not in self._az and t != self.reference:
                need.append(f"mutual sighting {self.reference} <-> {t}")
        faces = {f for _, f, _ in self._auto}
        if len(faces) < 2:
            need.append("autocollimation on two faces of the cube")
        if len(self._stars) < 2:
            need.append("at least two star points")
        return sorted(set(need))

    def _stand(self, t: str, s: np.ndarray) -> np.ndarray:
        return _rz(self._az[t]) @ s

    def cube_attitude(self) -> tuple[np.ndarray, np.ndarray] | None:
        """``(M[stand <- cube], cov in stand axes)`` or None."""
        rows = [(t, f, s) for t, f, s in self._auto if t in self._az]
        if len({f for _, f, _ in rows}) < 2:
            return None
        n = np.array([-self._stand(t, s) for t, _, s in rows])
        f = np.array([self.face_normals[fc] for _, fc, _ in rows])
        r, _ = Rotation.align_vectors(n, f)
        info = np.zeros((3, 3))
        for (t, _, _), ni in zip(rows, n, strict=True):
            h2 = ni[0] ** 2 + ni[1] ** 2
            var = self.sigma_theod ** 2 + self._az_var.get(t, 0.0) * h2
            info += (np.eye(3) - np.outer(ni, ni)) / var
        return r.as_matrix(), np.linalg.inv(info + 1e-30 * np.eye(3))

    def internal_attitude(self):
        """``(M[stand <- internal], cov in stand axes, dirs_stand, vectors)`` or None."""
        rows = [(t, s, v) for t, s, v in self._stars if t in self._az]
        if len(rows) < 2:
            return None
        d = np.array([-self._stand(t, s) for t, s, _ in rows])
        v = np.array([vv for _, _, vv in rows])
        if np.linalg.matrix_rank(np.cross(d[0], d[1:]), tol=1e-9) < 1:
            return None
        r, _ = Rotation.align_vectors(d, v)
        var = self.sigma_theod ** 2 + self.sigma_star ** 2
        info = sum((np.eye(3) - np.outer(di, di)) for di in d) / var
        cov = np.linalg.inv(info)
        z = np.array([0.0, 0.0, 1.0])
        cov = cov + self._az_var.get(rows[0][0], 0.0) * np.outer(z, z)
        return r.as_matrix(), cov, d, v

    def solve(self):
        """Estimates, per-star residuals (arcsec, 2 in internal x/y), chi2, dof."""
        est: list[Estimate] = []
        for t, az in self._az.items():
            if t != self.reference:
                c = np.diag([LEVEL_SIGMA ** 2, LEVEL_SIGMA ** 2, self._az_var[t]])
                est.append(Estimate(t, self.reference, _rz(az), c, self.reference,
                                    f"mutual sightings {self.reference}<->{t}"))
        cube = self.cube_attitude()
        inner = self.internal_attitude()
        if cube is not None:
            est.append(Estimate(self.cube, self.reference, cube[0], cube[1], self.reference,
                                f"autocollimation on {len(self._auto)} face readings"))
        residuals, chi2, dof = [], 0.0, 0
        if inner is not None:
            ri, ci, d, v = inner
            est.append(Estimate(self.internal, self.reference, ri, ci, self.reference,
                                f"{len(d)} star points"))
            pred = (ri.T @ d.T).T
            var = self.sigma_theod ** 2 + self.sigma_star ** 2
            for p, m in zip(pred, v, strict=True):
                r = (m - p)[:2] / ARCSEC
                residuals.append(r)
                chi2 += float(np.sum((m - p) ** 2)) / var
            dof = 2 * len(d) - 3
        if cube is not None and inner is not None:
            rc, cc = cube
            ri, ci = inner[0], inner[1]
            m = rc.T @ ri                                   # M[cube <- int]
            cov_int = ri.T @ (ci + cc) @ ri                 # error in internal axes
            est.append(Estimate(self.internal, self.cube, m, cov_int, self.internal,
                                f"op 2a: cube faces + {len(inner[2])} star points"))
        return est, residuals, chi2, dof


# --------------------------------------------------------------------------- budget


BUDGET_DEFAULTS = {
    "sigma_star": 2.0, "sigma_theod": 3.0, "n_points": 14, "fov_deg": 20.0,
    "n_transfer": 6, "repeats": 1,
}


def budget_rows(p: dict) -> list[dict]:
    """Totals of Tables 5 and 4 by ``sigma_total = sqrt(sum n_i sigma_i^2)`` (arcsec)."""
    phi = math.radians(p["fov_deg"])
    n = max(1, int(p["n_points"]) * int(p["repeats"]))
    s_xy = math.hypot(p["sigma_star"], p["sigma_theod"]) / math.sqrt(n)
    s_z = s_xy * 2.0 / phi
    transfer = p["sigma_theod"] * math.sqrt(p["n_transfer"] / max(1, int(p["repeats"])))
    return [
        {"item": "internal frame realised", "xy": s_xy, "z": s_z,
         "rule": f"sqrt(star^2+theod^2)/sqrt({n}), z = xy*2/phi"},
        {"item": f"transition by {int(p['n_transfer'])} measurements", "xy": transfer,
         "z": transfer, "rule": f"theod*sqrt({int(p['n_transfer'])})"},
        {"item": "M[cube <- internal]", "xy": math.hypot(s_xy, transfer),
         "z": math.hypot(s_z, transfer), "rule": "sqrt(sum n_i sigma_i^2)"},
    ]


# --------------------------------------------------------------------------- graph


class MiniGraph:
    """Undirected frame graph over :class:`Estimate` edges; composes one path (BFS)."""

    def __init__(self, edges: list[Estimate]):
        self.edges = list(edges)
        self.nodes = sorted({e.src for e in edges} | {e.dst for e in edges})

    def _adj(self):
        adj: dict[str, list[tuple[str, Estimate]]] = {n: [] for n in self.nodes}
        for e in self.edges:
            adj[e.src].append((e.dst, e))
            adj[e.dst].append((e.src, e))
        return adj

    def path(self, a: str, b: str) -> list[str] | None:
        adj, prev, q = self._adj(), {a: None}, deque([a])
        while q:
            x = q.popleft()
            if x == b:
                out = [b]
                while prev[out[-1]] is not None:
                    out.append(prev[out[-1]])
                return out[::-1]
            for y, _ in adj.get(x, []):
                if y not in prev:
                    prev[y] = x
                    q.append(y)
        return None

    def compose(self, a: str, b: str) -> Estimate | None:
        """``M[b <- a]`` along the BFS path, covariance in ``a`` axes (first order)."""
        p = self.path(a, b)
        if p is None:
            return None
        m, cov = np.eye(3), np.zeros((3, 3))
        for x, y in zip(p[:-1], p[1:], strict=True):
            e = next(e for e in self.edges if {e.src, e.dst} == {x, y})
            mi = e.matrix if e.src == x else e.matrix.T          # M[y <- x]
            ci = e.cov
            # error of the edge in x axes
            if e.cov_axes != x:
                r = mi.T                                          # x <- y
                ci = r @ ci @ r.T
            # bring into `a` axes: M[x <- a] = m ; d_a = m.T d_x
            cov = cov + m.T @ ci @ m
            m = mi @ m
        return Estimate(a, b, m, cov, a, "path " + " -> ".join(p))

    def loops(self) -> list[list[str]]:
        """Independent cycles (fundamental cycle basis of a BFS spanning forest)."""
        adj, seen, parent, out = self._adj(), set(), {}, []
        tree = set()
        for root in self.nodes:
            if root in seen:
                continue
            seen.add(root)
            parent[root] = None
            q = deque([root])
            while q:
                x = q.popleft()
                for y, e in adj[x]:
                    if y not in seen:
                        seen.add(y)
                        parent[y] = x
                        tree.add(id(e))
                        q.append(y)
        for e in self.edges:
            if id(e) in tree:
                continue
            pa, pb = [e.src], [e.dst]
            while parent[pa[-1]] is not None:
                pa.append(parent[pa[-1]])
            while parent[pb[-1]] is not None:
                pb.append(parent[pb[-1]])
            common = next(x for x in pa if x in pb)
            out.append(pa[:pa.index(common) + 1] + pb[:pb.index(common)][::-1])
        return out

    def misclosure_arcsec(self, loop: list[str]) -> np.ndarray:
        m = np.eye(3)
        for x, y in zip(loop, loop[1:] + loop[:1], strict=True):
            e = next(e for e in self.edges if {e.src, e.dst} == {x, y})
            m = (e.matrix if e.src == x else e.matrix.T) @ m
        return matrix_to_rotvec(m) / ARCSEC
