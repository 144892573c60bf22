"""Maximum-likelihood adjustment of a whole stand session.

Unknowns (conventions: ``docs/conventions.md``, :mod:`staralign.core.rotations`):

* the azimuth ``a_T`` of every non-reference theodolite: ``M[stand <- T] = Rz(a_T)`` (all
  theodolites share the true vertical; the stand frame is the reference theodolite's frame);
* the attitude ``S_F = M[stand <- F]`` of every observed frame (cubes, mounts, mirrors) and of
  every instrument's internal frame, perturbed on the right, ``S_F <- S_F exp([d_F]x)`` with
  ``d_F`` in the axes of F;
* the true direction (2 dof, stand frame) of every scan point and of every mutual-sighting line;
* for every theodolite that read at least one pointing on both faces, its collimation error
  ``c`` and vertical index error ``i`` (conventions of :mod:`staralign.core.readings`:
  ``Hz_I = Hz + c/sin V``, ``Hz_II = Hz + 180 - c/sin V``, ``V_I = V + i``,
  ``V_II = 360 - V + i``). A face-I-only theodolite has them absorbed in its azimuth and in the
  frames' attitudes (they cannot be separated without face II); see :attr:`Solution.
  instrument_errors`.

Measurement models (each a unit vector with isotropic noise ``sigma`` across it, the same model
the virtual stand uses):

* every theodolite reading, converted to face I: ``m = s_T + f (c h + i v)`` with ``f = +1`` on
  face I and ``-1`` on face II, ``h``, ``v`` the unit directions of increasing Hz and V at the
  line of sight (``c = i = 0`` for theodolites without two-face pointings), and ``s_T`` below;
* autocollimation on face ``n`` (outward normal, F axes, as calibrated):
  ``s_T = Rz(a_T)^T (-S_F n)``;
* sighting A->B of the line ``d`` (from A to B): ``s_A = Rz(a_A)^T d``; B->A:
  ``s_B = -Rz(a_B)^T d``.
  The horizontal components link the azimuths; the vertical ones only fix the elevation of ``d``
  and give the check ``V_A + V_B - 180 deg`` (reported in :attr:`Solution.vertical_checks`);
* star at point ``k`` with true beam direction ``d_k``: projection theodolite
  ``s_T = Rz(a_T)^T d_k``, tracker ``u = -S_I^T d_k``.

Weighted Gauss-Newton on these manifolds; the direction unknowns are eliminated per point by the
Schur complement, so the reduced normal matrix involves only azimuths and attitudes. The
covariance of every transition comes from the inverse reduced normal matrix (a-priori sigmas,
not rescaled by chi-square). :class:`IncrementalSolver` adds one scan point to a solved session
with one reduced Gauss-Newton step.
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from . import obsfile
from .readings import line_of_sight, pointing_key, to_face_one
from .rotations import ARCSEC, align_vectors, rotvec_to_matrix
from .transition import Transition

#: a residual is flagged as an outlier when its normalised value exceeds this (w-test)
OUTLIER_W = 3.5
#: Gauss-Newton stops when the largest update is below this (rad)
GN_TOL = 1e-10
GN_MAX_ITER = 20
#: eigenvalue ratio of the scaled reduced normal matrix below which a direction is undetermined
RANK_TOL = 1e-10
#: star directions closer than this to one line (rad, 2nd singular value) are "on one line"
COLLINEAR_TOL = 1e-4
#: two face normals within this angle (rad) of parallel do not fix the rotation about them
PARALLEL_TOL = 1e-3
#: a cube face's calibrated normal further than this (deg) from its label's ideal direction
#: is reported (:attr:`Solution.geometry_warnings`)
CUBE_LABEL_TOL_DEG = 1.0

_EZ = np.array([0.0, 0.0, 1.0])


class SolverError(ValueError):
    """The session cannot determine what was asked; the message says what is missing."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        msg = self.problems[0] if len(self.problems) == 1 else (
            f"{len(self.problems)} problems:\n  " + "\n  ".join(self.problems))
        super().__init__(msg)


# --------------------------------------------------------------------------- results

@dataclass
class Residual:
    """Residual (measured minus adjusted) of one part of one observation, in arcsec.

    Components: theodolite part ``(dHz*sin V, dV)``; tracker part ``(dx, dy)`` across the
    reported vector, x and y near the internal axes. ``normalised`` divides by the residual's
    own standard deviation (w-test).
    """

    observation: int
    part: str  #: "theodolite" or "tracker"
    type: str
    arcsec: tuple[float, float]
    normalised: tuple[float, float]
    outlier: bool
    #: redundancy numbers of the two components (diagonal of the redundancy matrix; a
    #: component below :data:`staralign.core.reliability.UNCONTROLLED_R` is not controlled by
    #: the other readings, and its ``normalised`` value is set to 0: no w-test is possible)
    redundancy: tuple[float, float] = (1.0, 1.0)

    def to_dict(self) -> dict:
        return {"observation": self.observation, "part": self.part, "type": self.type,
                "arcsec": list(self.arcsec), "normalised": list(self.normalised),
                "outlier": self.outlier, "redundancy": list(self.redundancy)}


@dataclass
class VerticalCheck:
    a: str
    b: str
    n_ab: int
    n_ba: int
    misclosure_arcsec: float  #: mean V_A + mean V_B - 180 deg (face-I zenith angles)


class _State:
    """Global unknowns of a session: azimuths and attitudes, their layout in the reduced system."""

    def __init__(self, reference: str, theos: list[str], frames: list[str],
                 ci: Sequence[str] = ()):
        self.reference = reference
        self.theos = theos  # theodolites with a parameter (non-reference, used)
        self.frames = frames
        self.ci = list(ci)  # theodolites with collimation / index unknowns (two-face pointings)
        self.th_col = {t: i for i, t in enumerate(theos)}
        nt = len(theos)
        self.fr_col = {f: nt + 3 * i for i, f in enumerate(frames)}
        n0 = nt + 3 * len(frames)
        self.ci_col = {t: n0 + 2 * i for i, t in enumerate(self.ci)}  # c at col, i at col + 1
        self.ng = n0 + 2 * len(self.ci)
        self.az = {t: 0.0 for t in theos}
        self.S = {f: np.eye(3) for f in frames}  # M[stand <- F]
        self.c = {t: 0.0 for t in self.ci}  # collimation, rad
        self.i = {t: 0.0 for t in self.ci}  # vertical index, rad
        self.cov = np.zeros((self.ng, self.ng))

    def copy(self) -> _State:
        s = _State(self.reference, list(self.theos), list(self.frames), self.ci)
        s.az = dict(self.az)
        s.S = {k: v.copy() for k, v in self.S.items()}
        s.c, s.i = dict(self.c), dict(self.i)
        s.cov = self.cov.copy()
        return s

    def node(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """``(M[stand <- name], P)`` with ``d_name = P @ dg`` (name's axes)."""
        P = np.zeros((3, self.ng))
        if name in self.S:
            c = self.fr_col[name]
            P[:, c:c + 3] = np.eye(3)
            return self.S[name], P
        if name == self.reference or name == "stand":
            return np.eye(3), P
        if name in self.az:
            P[2, self.th_col[name]] = 1.0
            return _rz(self.az[name]), P
        raise KeyError(f"frame {name!r} is not determined by this session")

    def transition(self, frm: str, to: str) -> Transition:
        Sa, Pa = self.node(frm)
        Sb, Pb = self.node(to)
        M = Sb.T @ Sa
        J = Pa - M.T @ Pb
        C = J @ self.cov @ J.T
        return Transition(frm, to, M, C)  # covariance in frm (src) axes

    def apply(self, dg: np.ndarray):
        for t, c in self.th_col.items():
            self.az[t] += dg[c]
        for f, c in self.fr_col.items():
            self.S[f] = self.S[f] @ rotvec_to_matrix(dg[c:c + 3])
        for t, c in self.ci_col.items():
            self.c[t] += dg[c]
            self.i[t] += dg[c + 1]


@dataclass
class Solution:
    transitions: list[Transition]
    residuals: list[Residual]
    chi2: float
    dof: int
    iterations: int
    azimuth_deg: dict[str, float]  #: theodolite azimuths, M[stand <- T] = Rz(az)
    azimuth_sigma_arcsec: dict[str, float]
    vertical_checks: list[VerticalCheck]
    warnings: list[str] = field(default_factory=list)
    #: per theodolite with two-face pointings, its adjusted collimation and index errors:
    #: ``{"collimation_arcsec", "collimation_sigma_arcsec", "index_arcsec",
    #: "index_sigma_arcsec"}`` (sign conventions of :mod:`staralign.core.readings`)
    instrument_errors: dict[str, dict] = field(default_factory=dict)
    #: exact duplicate observations merged before adjusting: ``{index: index of the first
    #: copy}`` (a reading copied into the file twice is one reading, not two; counting it twice
    #: would shrink every sigma by sqrt(2)); each merge is also named in :attr:`warnings`
    duplicates: dict[int, int] = field(default_factory=dict)
    #: inconsistencies of the frames' calibrated geometry found before adjusting (a cube face
    #: normal far from its label's ideal direction: a sign flip or a swapped label); each is
    #: also in :attr:`warnings`, and :func:`staralign.core.reliability.assess` does not call a
    #: session with any of them fine
    geometry_warnings: list[str] = field(default_factory=list)
    _state: _State | None = field(default=None, repr=False)
    _kinds: dict = field(default_factory=dict, repr=False)
    #: the linearisation at the solution, for :mod:`staralign.core.reliability`
    _lin: dict = field(default_factory=dict, repr=False)

    @property
    def reference(self) -> str:
        return self._state.reference

    @property
    def outliers(self) -> list[Residual]:
        return [r for r in self.residuals if r.outlier]

    @property
    def p_value(self) -> float:
        """Probability of a chi-square at least this large if the sigmas are right."""
        from .stats import chi2_sf

        return chi2_sf(self.chi2, self.dof)

    def frames(self) -> list[str]:
        return list(self._state.frames)

    def reliability(self, **kw):
        """Internal and external reliability of every reading
        (:func:`staralign.core.reliability.analyse`; keyword arguments go there)."""
        from .reliability import analyse

        return analyse(self, **kw)

    def attitude(self, frame: str) -> np.ndarray:
        """``M[stand <- frame]`` (stand = the reference theodolite's frame)."""
        return self._state.node(frame)[0].copy()

    def transition(self, frm: str, to: str) -> Transition:
        """``M[to <- frm]`` between any two determined frames or theodolites, with covariance
        (correlations of the adjustment included)."""
        return self._state.transition(frm, to)

    def joint_covariance(self, pairs: Sequence[tuple[str, str]]) -> np.ndarray:
        """Joint covariance (3k x 3k) of several transitions, each in its ``from`` axes."""
        rows = []
        for a, b in pairs:
            Sa, Pa = self._state.node(a)
            Sb, Pb = self._state.node(b)
            rows.append(Pa - (Sb.T @ Sa).T @ Pb)
        J = np.vstack(rows)
        return J @ self._state.cov @ J.T

    def edges(self) -> list[Transition]:
        """A spanning tree of transitions (no loops, so nothing is counted twice when fused):
        every determined frame linked to the first one (an internal frame when there is one).
        Correlations between these edges are not carried."""
        fr = list(self._state.frames)
        internal = [f for f in fr if self._kinds.get(f) == "internal"]
        root = internal[0] if internal else fr[0]
        return [self._state.transition(root, f) for f in fr if f != root]

    def to_frame_graph(self, graph, provenance: str | dict | None = None):
        """Add :meth:`edges` to a :class:`staralign.core.frames.FrameGraph`."""
        added = []
        for t in self.edges():
            prov = provenance if provenance is not None else {
                "source": "staralign.core.solver", "chi2": self.chi2, "dof": self.dof}
            added.append(graph.add_transition(t.src, t.dst, t.matrix, cov=t.cov, axes=t.axes,
                                              provenance=prov))
        return added

    def to_dict(self) -> dict:
        return {"chi2": self.chi2, "dof": self.dof, "iterations": self.iterations,
                "azimuth_deg": self.azimuth_deg,
                "azimuth_sigma_arcsec": self.azimuth_sigma_arcsec,
                "vertical_checks": [vc.__dict__ for vc in self.vertical_checks],
                "instrument_errors": self.instrument_errors,
                "transitions": [t.to_dict() for t in self.transitions],
                "residuals": [r.to_dict() for r in self.residuals],
                "duplicates": {str(k): v for k, v in self.duplicates.items()},
                "warnings": list(self.warnings)}


# --------------------------------------------------------------------------- helpers

def _rz(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _tangent(v: np.ndarray) -> np.ndarray:
    """3x2 orthonormal basis across unit vector ``v``."""
    a = np.array([1.0, 0, 0]) if abs(v[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = np.cross(v, a)
    e1 /= np.linalg.norm(e1)
    return np.column_stack([e1, np.cross(v, e1)])


def _tangents(V: np.ndarray) -> np.ndarray:
    """Batch of :func:`_tangent` (K,3) -> (K,3,2)."""
    a = np.where((np.abs(V[:, 0]) < 0.9)[:, None], [1.0, 0, 0], [0, 1.0, 0])
    e1 = np.cross(V, a)
    e1 /= np.linalg.norm(e1, axis=1)[:, None]
    return np.stack([e1, np.cross(V, e1)], axis=2)


def _cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.cross`` of two 3-vectors: the same products and differences, bit for bit, without
    numpy's general machinery (axis moves, broadcasting), which costs over ten times as much
    for one pair: 46 pairs were a tenth of a 26-point solve's own time (issue 17: start-up)."""
    a0, a1, a2 = a.tolist()
    b0, b1, b2 = b.tolist()
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def _theo_basis(m: np.ndarray) -> np.ndarray:
    """(direction of increasing Hz, direction of increasing V) at line of sight ``m``."""
    h = np.array([m[1], -m[0], 0.0])  # -ez x m: clockwise seen from above
    nh = np.linalg.norm(h)
    h = h / nh if nh > 1e-9 else np.array([0.0, -1.0, 0.0])
    return np.column_stack([h, _cross3(h, m)])


def _tracker_basis(u: np.ndarray) -> np.ndarray:
    a = np.array([1.0, 0, 0]) if abs(u[0]) < 0.9 else np.array([0, 1.0, 0])
    e1 = a - (a @ u) * u
    e1 /= np.linalg.norm(e1)
    e2 = _cross3(u, e1)
    if a[1] == 1.0:
        e1, e2 = -e2, e1  # keep (x-like, y-like) ordering
    return np.column_stack([e1, e2])


def _face_one_rad(o) -> tuple[float, float]:
    hz, v = to_face_one(o.hz_deg, o.v_deg, o.circle)
    return math.radians(hz), math.radians(v)


def _los_batch(hz: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Face-I lines of sight (same formula as :func:`staralign.core.readings.line_of_sight`)."""
    sv = np.sin(v)
    return np.column_stack([sv * np.cos(hz), -sv * np.sin(hz), np.cos(v)])


def _theo_bases(M: np.ndarray) -> np.ndarray:
    """Batch of :func:`_theo_basis` (K,3) -> (K,3,2)."""
    if len(M) == 0:
        return np.zeros((0, 3, 2))
    h = np.column_stack([M[:, 1], -M[:, 0], np.zeros(len(M))])
    nh = np.linalg.norm(h, axis=1)
    h = np.where((nh > 1e-9)[:, None], h / np.where(nh > 1e-9, nh, 1.0)[:, None], [0, -1.0, 0])
    return np.stack([h, np.cross(h, M)], axis=2)


def _tracker_bases(U: np.ndarray) -> np.ndarray:
    return (np.array([_tracker_basis(u) for u in U]) if len(U) else np.zeros((0, 3, 2)))


def _inv2(A: np.ndarray) -> np.ndarray:
    """Inverses of a batch of 2x2 matrices."""
    det = A[:, 0, 0] * A[:, 1, 1] - A[:, 0, 1] * A[:, 1, 0]
    out = np.empty_like(A)
    out[:, 0, 0], out[:, 1, 1] = A[:, 1, 1] / det, A[:, 0, 0] / det
    out[:, 0, 1], out[:, 1, 0] = -A[:, 0, 1] / det, -A[:, 1, 0] / det
    return out


def _skews(V: np.ndarray) -> np.ndarray:
    K = V.shape[0]
    S = np.zeros((K, 3, 3))
    S[:, 0, 1], S[:, 0, 2] = -V[:, 2], V[:, 1]
    S[:, 1, 0], S[:, 1, 2] = V[:, 2], -V[:, 0]
    S[:, 2, 0], S[:, 2, 1] = -V[:, 1], V[:, 0]
    return S


def _rzT_apply(th: np.ndarray, Q: np.ndarray) -> np.ndarray:
    """Rz(th_k)^T q_k for batches; works on (K,3) or (K,3,c)."""
    c, s = np.cos(th), np.sin(th)
    if Q.ndim == 3:
        c, s = c[:, None], s[:, None]
    out = np.empty_like(Q)
    out[:, 0] = c * Q[:, 0] + s * Q[:, 1]
    out[:, 1] = -s * Q[:, 0] + c * Q[:, 1]
    out[:, 2] = Q[:, 2]
    return out


def _align(a_list, b_list) -> np.ndarray:
    """Rotation R with a ~ R b (least squares), as a matrix."""
    A, B = np.asarray(a_list, float), np.asarray(b_list, float)
    if len(A) == 1:
        return np.eye(3)
    return align_vectors(A, B)


# --------------------------------------------------------------------------- the problem

class _Problem:
    """Observations of a session arranged for vectorised Gauss-Newton."""

    def __init__(self, session: obsfile.Session):
        self.session = session
        self.warnings: list[str] = []
        problems: list[str] = []
        s = session
        ref = s.reference_id
        sigma_t = {t.id: t.sigma_arcsec * ARCSEC for t in s.theodolites}
        instr = {i.id: i for i in s.instruments}
        frames = {f.id: f for f in s.frames}
        if not s.observations:
            raise SolverError(["the session has no observations"])
        self.duplicates = _duplicates(s.observations)
        dup = self.duplicates
        if dup:
            groups: dict[int, list[int]] = {}
            for k, k0 in dup.items():
                groups.setdefault(k0, []).append(k)
            self.warnings.append(
                f"{len(dup)} exact duplicate observation{'s' if len(dup) > 1 else ''} merged "
                f"(the same reading twice is one reading; counted twice it would shrink the "
                f"sigmas): " + "; ".join(
                    f"observations {ks} = observations[{k0}]" for k0, ks in groups.items()))
        self.geometry_warnings = _cube_label_checks(s)
        self.warnings.extend(self.geometry_warnings)

        # -- sightings: keep lines seen from both ends
        sight: dict[tuple[str, str], list[int]] = {}
        for k, o in enumerate(s.observations):
            if o.type == "sighting" and k not in dup:
                sight.setdefault((o.theodolite, o.target), []).append(k)
        pairs = []
        for (a, b) in sight:
            if (b, a) in sight:
                if a < b:
                    pairs.append((a, b))
            else:
                self.warnings.append(
                    f"sighting {a}->{b} has no reverse {b}->{a}: one-way sightings carry no "
                    f"information and were left out (observations {sight[(a, b)]})")
        self.pairs = pairs

        # -- structure checks
        for i in s.instruments:
            if not any(o.type == "star" and o.instrument == i.id for o in s.observations):
                problems.append(
                    f"instrument {i.id!r} has no star observations, so its internal frame "
                    f"{i.frame!r} cannot be determined: project the star at two or more scan "
                    f"points (or remove the instrument from the session)")
        ac_faces: dict[str, dict[str, np.ndarray]] = {}
        for o in s.observations:
            if o.type == "autocollimation":
                n = np.array(frames[o.frame].normal(o.face), float)
                ac_faces.setdefault(o.frame, {})[o.face] = n / np.linalg.norm(n)
        for f, faces in ac_faces.items():
            ns = list(faces.values())
            if not any(np.linalg.norm(np.cross(ns[0], n)) > PARALLEL_TOL for n in ns[1:]):
                if len(faces) == 1:
                    problems.append(
                        f"frame {f!r} is autocollimated on one face only ({next(iter(faces))}): "
                        f"the rotation about that face's normal is undetermined; observe at "
                        f"least two non-parallel faces")
                else:
                    problems.append(
                        f"frame {f!r} is autocollimated only on parallel faces "
                        f"({', '.join(faces)}): the rotation about their common normal is "
                        f"undetermined; observe two non-parallel faces")
        self.vectors = {}
        cams = {}
        for k, o in enumerate(s.observations):
            if o.type == "star" and o.vector is None:
                ins = instr[o.instrument]
                try:
                    if ins.id not in cams:
                        from .camera import from_dict as camera_from_dict  # pixels only

                        cams[ins.id] = camera_from_dict(ins.camera or {},
                                                        where=f"instrument {ins.id!r} camera")
                    self.vectors[k] = cams[ins.id].pixel_to_vector(np.array(o.pixel, float))
                except ValueError as exc:
                    problems.append(f"observations[{k}].pixel: cannot turn the centroid into a "
                                    f"direction ({exc})")
            elif o.type == "star":
                self.vectors[k] = np.array(o.vector, float)
        for i in s.instruments:
            U = [self.vectors[k] for k, o in enumerate(s.observations)
                 if o.type == "star" and o.instrument == i.id and k in self.vectors]
            if len(U) >= 1:
                sv = np.linalg.svd(np.array(U), compute_uv=False)
                if len(sv) < 2 or sv[1] / sv[0] < COLLINEAR_TOL:
                    problems.append(
                        f"instrument {i.id!r}: all {len(U)} star directions lie on one line "
                        f"(spread {sv[1] / sv[0] if len(sv) > 1 else 0.0:.1e} rad), so the "
                        f"rotation of {i.frame!r} about it is undetermined; scan points at "
                        f"different places in the field of view are needed")
        if problems:
            raise SolverError(problems)

        # -- unknowns
        used_t = []
        for o in s.observations:
            if o.type == "sighting" and not any(o.theodolite in p and o.target in p
                                                for p in pairs):
                continue
            if o.theodolite not in used_t:
                used_t.append(o.theodolite)
        theos = [t for t in used_t if t != ref]
        fr = []
        for f in s.frames:
            if f.id in ac_faces or any(i.frame == f.id for i in s.instruments):
                fr.append(f.id)
        if not fr:
            raise SolverError(["the session observes no frame: nothing to determine"])
        # theodolites that read some pointing on both faces get collimation / index unknowns
        faces_of: dict[tuple, set] = {}
        for o in s.observations:
            if o.type == "sighting" and not any(o.theodolite in p and o.target in p
                                                for p in pairs):
                continue
            faces_of.setdefault((o.theodolite, pointing_key(o)), set()).add(o.circle)
        ci = [t for t in [ref] + theos
              if any(k[0] == t and len(v) == 2 for k, v in faces_of.items())]
        self.state = _State(ref, theos, fr, ci)

        # -- observation groups
        th_idx = {t: i for i, t in enumerate([ref] + theos)}
        self.th_names = [ref] + theos
        fidx = {f: i for i, f in enumerate(fr)}
        A, T, U = [], [], []  # rows
        ci_col = self.state.ci_col
        loc_key: dict = {}
        loc_seed: list = []  # (theodolite, m) used to initialise each local

        def local(key, seed_item):
            if key not in loc_key:
                loc_key[key] = len(loc_key)
                loc_seed.append(seed_item)
            return loc_key[key]

        hzv = np.array([_face_one_rad(o) for o in s.observations]).reshape(-1, 2)
        Mlos = _los_batch(hzv[:, 0], hzv[:, 1])
        for k, o in enumerate(s.observations):
            if k in dup:
                continue
            m = Mlos[k]
            sig = sigma_t[o.theodolite]
            if o.type == "autocollimation":
                A.append((k, th_idx[o.theodolite], fidx[o.frame], ac_faces[o.frame][o.face], m,
                          sig, 1.0 if o.circle == "I" else -1.0, ci_col.get(o.theodolite, -1)))
            elif o.type == "sighting":
                a, b = o.theodolite, o.target
                key = (a, b) if (a, b) in pairs else (b, a)
                if key not in pairs:
                    continue
                sign = 1.0 if key == (a, b) else -1.0
                li = local(("sight", key), (o.theodolite, sign * m))
                T.append((k, th_idx[a], li, sign, m, sig, 1.0 if o.circle == "I" else -1.0,
                          ci_col.get(o.theodolite, -1)))
            else:
                key = ("star", o.instrument, o.point if o.point is not None else ("obs", k))
                li = local(key, (o.theodolite, m))
                T.append((k, th_idx[o.theodolite], li, 1.0, m, sig,
                          1.0 if o.circle == "I" else -1.0, ci_col.get(o.theodolite, -1)))
                ins = instr[o.instrument]
                U.append((k, fidx[ins.frame], li, self.vectors[k], ins.sigma_arcsec * ARCSEC))
        self.nl = len(loc_key)
        self.loc_keys = list(loc_key)
        self.loc_seed = loc_seed

        def arr(rows, i, dtype=float):
            return np.array([r[i] for r in rows], dtype=dtype)

        am, tm_ = arr(A, 4).reshape(-1, 3), arr(T, 4).reshape(-1, 3)
        uu = arr(U, 3).reshape(-1, 3)
        uu = uu / np.linalg.norm(uu, axis=1)[:, None] if len(uu) else uu
        self.A = {"k": arr(A, 0, int), "t": arr(A, 1, int), "f": arr(A, 2, int),
                  "n": arr(A, 3).reshape(-1, 3), "m": am, "B": _theo_bases(am),
                  "sig": arr(A, 5), "fs": arr(A, 6), "ci": arr(A, 7, int)}
        self.T = {"k": arr(T, 0, int), "t": arr(T, 1, int), "l": arr(T, 2, int),
                  "sgn": arr(T, 3), "m": tm_, "B": _theo_bases(tm_), "sig": arr(T, 5),
                  "fs": arr(T, 6), "ci": arr(T, 7, int)}
        self.U = {"k": arr(U, 0, int), "f": arr(U, 1, int), "l": arr(U, 2, int),
                  "u": uu, "B": _tracker_bases(uu), "sig": arr(U, 4)}
        self.nA, self.nT, self.nU = len(A), len(T), len(U)
        self.nr = 2 * (self.nA + self.nT + self.nU)
        self.D = np.zeros((self.nl, 3))  # local directions (stand)

    # -- initial values
    def initialise(self):
        s, st = self.session, self.state
        ref = st.reference
        known = {ref: 0.0}
        obs = s.observations
        # azimuths from sighting pairs
        changed = True
        while changed:
            changed = False
            for a, b in self.pairs:
                if (a in known) == (b in known):
                    continue
                ka = next(k for k, o in enumerate(obs) if o.type == "sighting"
                          and o.theodolite == a and o.target == b)
                kb = next(k for k, o in enumerate(obs) if o.type == "sighting"
                          and o.theodolite == b and o.target == a)
                ma = line_of_sight(obs[ka].hz_deg, obs[ka].v_deg, obs[ka].circle)
                mb = line_of_sight(obs[kb].hz_deg, obs[kb].v_deg, obs[kb].circle)
                pa, pb = math.atan2(ma[1], ma[0]), math.atan2(mb[1], mb[0])
                if a in known:
                    known[b] = known[a] + pa + math.pi - pb
                else:
                    known[a] = known[b] + pb + math.pi - pa
                changed = True
        # alternate: frames from known theodolites, theodolites from known frames
        A = self.A
        th_names = self.th_names
        frames_known: dict[int, np.ndarray] = {}
        for _ in range(len(st.frames) + len(st.theos) + 1):
            progress = False
            for fi in range(len(st.frames)):
                if fi in frames_known:
                    continue
                sel = [j for j in range(self.nA) if A["f"][j] == fi
                       and th_names[A["t"][j]] in known]
                if not sel:
                    continue
                q = [-(_rz(known[th_names[A["t"][j]]]) @ A["m"][j]) for j in sel]
                n = [A["n"][j] for j in sel]
                if not _spans(n):
                    continue
                frames_known[fi] = _align(q, n)
                progress = True
            for t in st.theos:
                if t in known:
                    continue
                for j in range(self.nA):
                    if th_names[A["t"][j]] == t and A["f"][j] in frames_known:
                        q = -(frames_known[A["f"][j]] @ A["n"][j])
                        m = A["m"][j]
                        known[t] = math.atan2(q[1], q[0]) - math.atan2(m[1], m[0])
                        progress = True
                        break
            if not progress:
                break
        missing = [t for t in st.theos if t not in known]
        if missing:
            linked = ", ".join(f"{a}<->{b}" for a, b in self.pairs) or "none"
            raise SolverError([
                f"theodolite {t!r} is not linked to the reference {ref!r}: no mutual sighting "
                f"pair ({t}->X and X->{t}) connects it, and no frame it observes is fixed by "
                f"linked theodolites (mutual pairs present: {linked})" for t in missing])
        for t in st.theos:
            st.az[t] = (known[t] + math.pi) % (2 * math.pi) - math.pi
        # local directions
        for li, (t, m) in enumerate(self.loc_seed):
            self.D[li] = _rz(known[t]) @ m
        # internal frames from stars, remaining frames
        U = self.U
        for fi, f in enumerate(st.frames):
            if fi in frames_known:
                st.S[f] = frames_known[fi]
                continue
            sel = np.nonzero(U["f"] == fi)[0]
            if len(sel) == 0:
                raise SolverError([f"frame {f!r} cannot be located: none of its observations "
                                   f"comes from a linked theodolite"])
            st.S[f] = _align(-self.D[U["l"][sel]], U["u"][sel])

    # -- linearisation
    def linearise(self, D=None):
        """Per observation part k (2 residual rows): whitened residual ``r`` (K,2), Jacobian
        blocks on the globals ``Jg`` (K,2,ng) and on its direction unknown ``Jl`` (K,2,2),
        the direction index ``lk`` (K,) (-1: none), and the tangent bases ``E`` of the
        directions."""
        st = self.state
        D = self.D if D is None else D
        az = np.array([0.0] + [st.az[t] for t in st.theos])
        S = np.array([st.S[f] for f in st.frames])
        ng, nl = st.ng, self.nl
        E = _tangents(D) if nl else np.zeros((0, 3, 2))
        K = self.nA + self.nT + self.nU
        Jg = np.zeros((K, 2, ng))
        Jl = np.zeros((K, 2, 2))
        lk = np.full(K, -1)
        r = np.zeros((K, 2))
        th_col = np.array([-1] + [st.th_col[t] for t in st.theos])
        fr_col = np.array([st.fr_col[f] for f in st.frames])
        c3 = np.arange(3)

        ci_val = np.zeros((ng + 2, 2))  # (c, i) at each ci column
        for t_, c_ in st.ci_col.items():
            ci_val[c_] = st.c[t_], st.i[t_]

        def theta_part(rows, t, p, B, sig):
            dp = np.stack([p[:, 1], -p[:, 0], np.zeros(len(p))], axis=1)
            vals = -np.einsum("kji,kj->ki", B, dp) / sig[:, None]
            ok = np.nonzero(th_col[t] >= 0)[0]  # the reference azimuth is fixed
            Jg[rows[ok], :, th_col[t][ok]] = vals[ok]

        def ci_part(rows, g):
            """Collimation / index: the reading is m = s + f (c h + i v), and B = (h, -v)."""
            sel = np.nonzero(g["ci"] >= 0)[0]
            if not len(sel):
                return
            col, f, sg = g["ci"][sel], g["fs"][sel], g["sig"][sel]
            cv = ci_val[col]
            r[rows[sel], 0] -= f * cv[:, 0] / sg
            r[rows[sel], 1] += f * cv[:, 1] / sg
            Jg[rows[sel], 0, col] = -f / sg
            Jg[rows[sel], 1, col + 1] = f / sg

        a = self.A
        o = 0
        if self.nA:
            rows = np.arange(o, o + self.nA)
            th = az[a["t"]]
            Sf = S[a["f"]]
            q = -np.einsum("kij,kj->ki", Sf, a["n"])
            p = _rzT_apply(th, q)
            r[rows] = np.einsum("kji,kj->ki", a["B"], a["m"] - p) / a["sig"][:, None]
            theta_part(rows, a["t"], p, a["B"], a["sig"])
            ci_part(rows, a)
            dpd = _rzT_apply(th, Sf @ _skews(a["n"]))
            vals = -np.einsum("kji,kjc->kic", a["B"], dpd) / a["sig"][:, None, None]
            Jg[rows[:, None, None], np.arange(2)[None, :, None],
               (fr_col[a["f"]][:, None] + c3)[:, None, :]] = vals
            o += self.nA
        t_ = self.T
        if self.nT:
            rows = np.arange(o, o + self.nT)
            th = az[t_["t"]]
            q = t_["sgn"][:, None] * D[t_["l"]]
            p = _rzT_apply(th, q)
            r[rows] = np.einsum("kji,kj->ki", t_["B"], t_["m"] - p) / t_["sig"][:, None]
            theta_part(rows, t_["t"], p, t_["B"], t_["sig"])
            ci_part(rows, t_)
            dpa = _rzT_apply(th, t_["sgn"][:, None, None] * E[t_["l"]])
            Jl[rows] = -np.einsum("kji,kjc->kic", t_["B"], dpa) / t_["sig"][:, None, None]
            lk[rows] = t_["l"]
            o += self.nT
        u = self.U
        if self.nU:
            rows = np.arange(o, o + self.nU)
            Sf = S[u["f"]]
            p = -np.einsum("kji,kj->ki", Sf, D[u["l"]])
            r[rows] = np.einsum("kji,kj->ki", u["B"], u["u"] - p) / u["sig"][:, None]
            vals = -np.einsum("kji,kjc->kic", u["B"], _skews(p)) / u["sig"][:, None, None]
            Jg[rows[:, None, None], np.arange(2)[None, :, None],
               (fr_col[u["f"]][:, None] + c3)[:, None, :]] = vals
            dpa = -np.einsum("kji,kjc->kic", Sf, E[u["l"]])
            Jl[rows] = -np.einsum("kji,kjc->kic", u["B"], dpa) / u["sig"][:, None, None]
            lk[rows] = u["l"]
        return (Jg, Jl, lk), r, E

    def reduced(self, blocks, r):
        """Normal equations with the directions eliminated (Schur complement):
        ``(Nr, br, Li, Ngl, bl)`` with ``Li`` the (nl,2,2) inverse direction blocks and
        ``Ngl`` (nl,ng,2). Built from the blocks without dense products (small matrices are
        slow in threaded BLAS on a busy machine)."""
        Jg, Jl, lk = blocks
        ng, nl = self.state.ng, self.nl
        Ngg = np.einsum("kai,kaj->ij", Jg, Jg)
        bg = -np.einsum("kai,ka->i", Jg, r)
        has = lk >= 0
        L = lk[has]
        Nll = np.zeros((nl, 2, 2))
        np.add.at(Nll, L, np.einsum("kai,kaj->kij", Jl[has], Jl[has]))
        Ngl = np.zeros((nl, ng, 2))
        np.add.at(Ngl, L, np.einsum("kai,kaj->kij", Jg[has], Jl[has]))
        bl = np.zeros((nl, 2))
        np.add.at(bl, L, -np.einsum("kai,ka->ki", Jl[has], r[has]))
        Li = _inv2(Nll)
        X = np.einsum("lga,lab->lgb", Ngl, Li)
        Nr = Ngg - np.einsum("lga,lha->gh", X, Ngl)
        br = bg - np.einsum("lga,la->g", X, bl)
        return 0.5 * (Nr + Nr.T), br, Li, Ngl, bl

    def rank_check(self, Nr):
        st = self.state
        d = np.sqrt(np.clip(np.diag(Nr), 0, None))
        names = ([f"azimuth of theodolite {t!r}" for t in st.theos]
                 + [f"rotation of frame {f!r} about its {ax} axis" for f in st.frames
                    for ax in "XYZ"]
                 + [f"{what} of theodolite {t!r}" for t in st.ci
                    for what in ("collimation error", "index error")])
        zero = [names[i] for i in range(st.ng) if d[i] == 0]
        if zero:
            raise SolverError([f"nothing in the session determines the {z}" for z in zero])
        Ns = Nr / np.outer(d, d)
        w, V = np.linalg.eigh(Ns)
        bad = w < RANK_TOL * w[-1]
        if bad.any():
            msgs = []
            for j in np.nonzero(bad)[0]:
                v = V[:, j] / d
                v = v / np.abs(v).max()
                involved = [names[i] for i in range(st.ng) if abs(v[i]) > 0.05]
                msgs.append("the session does not determine a combination of: "
                            + "; ".join(involved)
                            + " (add observations that link them: a second face, mutual "
                              "sightings, more scan points)")
            raise SolverError(msgs)


def _duplicates(observations) -> dict[int, int]:
    """``{index: index of its first copy}`` for every observation equal to an earlier one in
    every field that enters the adjustment (what was read, on which circle, which repeat, and
    the readings themselves, bit for bit). Linear in the number of observations."""
    first: dict[tuple, int] = {}
    out: dict[int, int] = {}
    for k, o in enumerate(observations):
        key = (o.type, o.theodolite, float(o.hz_deg), float(o.v_deg), o.circle, o.frame,
               o.face, o.target, o.instrument, o.point,
               None if o.vector is None else tuple(float(x) for x in o.vector),
               None if o.pixel is None else tuple(float(x) for x in o.pixel), o.repeat)
        if key in first:
            out[k] = first[key]
        else:
            first[key] = k
    return out


def _cube_label_checks(session: obsfile.Session) -> list[str]:
    """Cube faces autocollimated whose calibrated normal is more than
    :data:`CUBE_LABEL_TOL_DEG` from the ideal direction of its label (``-X``: -x): the
    calibration table has a sign flip or swapped labels. With two faces per cube such an error
    is fitted exactly by a rotated cube (the face angle does not change), so it must be caught
    here."""
    used = {(o.frame, o.face) for o in session.observations if o.type == "autocollimation"}
    out = []
    for f in session.frames:
        if f.kind != "cube":
            continue
        for face, n in f.faces.items():
            ideal = obsfile.IDEAL_CUBE_FACES.get(face)
            if ideal is None or (f.id, face) not in used:
                continue
            n = np.asarray(n, float)
            c = float(n @ np.asarray(ideal, float)) / float(np.linalg.norm(n))
            ang = math.degrees(math.acos(max(-1.0, min(1.0, c))))
            if ang > CUBE_LABEL_TOL_DEG:
                hint = "a sign flip" if ang > 170 else "a swapped or wrong label"
                out.append(
                    f"frame {f.id!r} face {face}: the calibrated normal "
                    f"({', '.join(f'{x:+.4f}' for x in n)}) is {ang:.1f} deg from the "
                    f"ideal {face} direction ({hint} in the calibration?); the adjustment "
                    f"fits it with a rotated cube and the face-angle check cannot see it")
    return out


def _spans(vecs) -> bool:
    v = [np.asarray(x, float) for x in vecs]
    return any(np.linalg.norm(np.cross(v[0], w)) > PARALLEL_TOL for w in v[1:])


# --------------------------------------------------------------------------- solving

def solve(session: obsfile.Session, max_iter: int = GN_MAX_ITER) -> Solution:
    """Adjust the whole session; raises :class:`SolverError` when it is underdetermined."""
    pb = _Problem(session)
    pb.initialise()
    st = pb.state
    it = 0
    step = float("inf")
    for it in range(1, max_iter + 1):  # noqa: B007
        blocks, r, E = pb.linearise()
        Nr, br, Li, Ngl, bl = pb.reduced(blocks, r)
        if it == 1:
            pb.rank_check(Nr)
        dg = np.linalg.solve(Nr, br)
        dl = np.einsum("lab,lb->la", Li, bl - np.einsum("lga,g->la", Ngl, dg))
        st.apply(dg)
        if pb.nl:
            D = pb.D + np.einsum("lij,lj->li", E, dl)
            pb.D = D / np.linalg.norm(D, axis=1)[:, None]
        step = max(np.abs(dg).max(initial=0.0), np.abs(dl).max(initial=0.0))
        if step < GN_TOL:
            break
    else:
        pb.warnings.append(f"Gauss-Newton did not converge in {max_iter} iterations "
                           f"(last step {step / ARCSEC:.3g}\")")
    blocks, r, E = pb.linearise()
    Nr, br, Li, Ngl, bl = pb.reduced(blocks, r)
    C = np.linalg.inv(Nr)
    st.cov = 0.5 * (C + C.T)
    return _make_solution(pb, blocks, r, Li, Ngl, it)


def _make_solution(pb: _Problem, blocks, r, Li, Ngl, it) -> Solution:
    st = pb.state
    s = pb.session
    Jg, Jl, lk = blocks
    chi2 = float(np.sum(r * r))
    dof = pb.nr - (st.ng + 2 * pb.nl)
    # leverage diag(J N^-1 J^T) from the blocks of N^-1: C_gg, C_lg = -Li Ngl^T C_gg,
    # C_ll = Li + Li Ngl^T C_gg Ngl Li
    C = st.cov
    h = np.einsum("kai,ij,kaj->ka", Jg, C, Jg)
    has = lk >= 0
    if has.any():
        L = lk[has]
        G = np.einsum("lab,lgb->lag", Li, Ngl)  # Li Ngl^T  (nl,2,ng)
        Clg = -np.einsum("lag,gh->lah", G, C)
        Cll = Li + np.einsum("lag,lbg->lab", -Clg, G)
        JgH, JlH = Jg[has], Jl[has]
        h[has] += 2 * np.einsum("kab,kbi,kai->ka", JlH, Clg[L], JgH)
        h[has] += np.einsum("kab,kbc,kac->ka", JlH, Cll[L], JlH)
    q = np.clip(1.0 - h, 0.0, None)
    w = np.where(q > 1e-12, r / np.sqrt(np.where(q > 1e-12, q, 1.0)), 0.0)
    sig = np.concatenate([pb.A["sig"], pb.T["sig"], pb.U["sig"]])
    ks = np.concatenate([pb.A["k"], pb.T["k"], pb.U["k"]])
    parts = (["theodolite"] * (pb.nA + pb.nT)) + (["tracker"] * pb.nU)
    # d(residual component)/d(reading): Hz rows are dHz sin V, the others one to one
    mt = np.concatenate([pb.A["m"], pb.T["m"]]).reshape(-1, 3)
    gain = np.ones((len(ks), 2))
    gain[:len(mt), 0] = np.hypot(mt[:, 0], mt[:, 1])
    rs = r * (sig / ARCSEC)[:, None]
    res = []
    for j in range(len(ks)):
        k = int(ks[j])
        res.append(Residual(k, parts[j], s.observations[k].type,
                            (float(rs[j, 0]), float(rs[j, 1])),
                            (float(w[j, 0]), float(w[j, 1])),
                            bool(np.abs(w[j]).max() > OUTLIER_W),
                            (float(q[j, 0]), float(q[j, 1]))))
    lin = {"Jg": Jg, "Jl": Jl, "lk": lk, "Li": Li, "Ngl": Ngl, "k": ks, "part": parts,
           "sig": sig, "gain": gain, "w": w, "redundancy": q, "residual_arcsec": rs,
           "session": s, "D": pb.D.copy()}
    res.sort(key=lambda x: (x.observation, x.part != "theodolite"))
    # transitions the session determines
    kinds = {f.id: f.kind for f in s.frames}
    internal = [f for f in st.frames if kinds[f] == "internal"]
    observed = [f for f in st.frames if kinds[f] != "internal"]
    trans = [st.transition(i, f) for i in internal for f in observed]
    trans += [st.transition(a, b) for n, a in enumerate(observed) for b in observed[n + 1:]]
    trans += [st.transition(a, b) for n, a in enumerate(internal) for b in internal[n + 1:]]
    az = {st.reference: 0.0}
    az_sig = {st.reference: 0.0}
    for t in st.theos:
        az[t] = math.degrees(st.az[t]) % 360.0
        c = st.th_col[t]
        az_sig[t] = math.sqrt(max(st.cov[c, c], 0.0)) / ARCSEC
    vchecks = []
    for a, b in pb.pairs:
        va = [to_face_one(o.hz_deg, o.v_deg, o.circle)[1] for o in s.observations
              if o.type == "sighting" and o.theodolite == a and o.target == b]
        vb = [to_face_one(o.hz_deg, o.v_deg, o.circle)[1] for o in s.observations
              if o.type == "sighting" and o.theodolite == b and o.target == a]
        vchecks.append(VerticalCheck(a, b, len(va), len(vb),
                                     (np.mean(va) + np.mean(vb) - 180.0) * 3600.0))
    ierr = {}
    for t, c in st.ci_col.items():
        ierr[t] = {"collimation_arcsec": float(st.c[t] / ARCSEC),
                   "collimation_sigma_arcsec": math.sqrt(max(st.cov[c, c], 0.0)) / ARCSEC,
                   "index_arcsec": float(st.i[t] / ARCSEC),
                   "index_sigma_arcsec": math.sqrt(max(st.cov[c + 1, c + 1], 0.0)) / ARCSEC}
    one_face = sorted({o.theodolite for o in s.observations} - set(st.ci_col))
    if st.ci_col and one_face:
        pb.warnings.append(
            f"collimation and index errors estimated for {', '.join(st.ci_col)} (two-face "
            f"pointings) but not for {', '.join(one_face)} (face I only: any such errors are "
            f"absorbed in the azimuths and attitudes)")
    return Solution(trans, res, chi2, int(dof), it, az, az_sig, vchecks, list(pb.warnings),
                    instrument_errors=ierr, duplicates=dict(pb.duplicates),
                    geometry_warnings=list(pb.geometry_warnings), _state=st, _kinds=kinds,
                    _lin=lin)


# --------------------------------------------------------------------------- incremental

@dataclass
class PointUpdate:
    step_arcsec: float  #: largest change of any azimuth or attitude
    chi2: float
    dof: int
    direction: np.ndarray  #: adjusted beam direction of the new point (stand)


class IncrementalSolver:
    """A solved session to which scan points are added one at a time.

    Keeps the reduced normal matrix ``Nr`` of the global unknowns at the solution. Adding a
    point linearises its observations at the current estimate, eliminates its direction by the
    Schur complement, adds the result to ``Nr`` and takes one Gauss-Newton step (exact for the
    linearised problem; the earlier points' directions are implicitly re-adjusted through
    ``Nr``). Call :meth:`refine` for a full re-solve. Observations of an already used point
    number are treated as a new beam direction.
    """

    def __init__(self, session: obsfile.Session, solution: Solution | None = None):
        self.session = session
        self.solution = solution if solution is not None else solve(session)
        self.state = self.solution._state.copy()
        self.Nr = np.linalg.inv(self.state.cov)
        self.chi2 = self.solution.chi2
        self.dof = self.solution.dof
        self._theo_sig = {t.id: t.sigma_arcsec * ARCSEC for t in session.theodolites}
        self._instr = {i.id: i for i in session.instruments}
        self.added: list[obsfile.Observation] = []
        self._cams: dict = {}

    def add_point(self, observations: Sequence[obsfile.Observation]) -> PointUpdate:
        """Add the star observations of one new scan point and update the estimate."""
        st = self.state
        obs = list(observations)
        if not obs or any(o.type != "star" or (o.vector is None and o.pixel is None)
                          for o in obs):
            raise SolverError(["add_point takes the star observations of one scan point"])
        rows_g, rows_l, res = [], [], []
        d0 = None
        for o in obs:
            ins = self._instr.get(o.instrument)
            if ins is None or ins.frame not in st.S:
                raise SolverError([f"instrument {o.instrument!r} is not part of the solved "
                                   f"session"])
            t = o.theodolite
            if t != st.reference and t not in st.az:
                raise SolverError([f"theodolite {t!r} is not part of the solved session"])
            Rz = _rz(st.az.get(t, 0.0))
            m = line_of_sight(o.hz_deg, o.v_deg, o.circle)
            if d0 is None:
                d0 = Rz @ m
                E = _tangent(d0)
            # theodolite part
            sig = self._theo_sig[t]
            B = _theo_basis(m)
            p = Rz.T @ d0
            rt = B.T @ (m - p) / sig
            g = np.zeros((2, st.ng))
            if t in st.th_col:
                g[:, st.th_col[t]] = -B.T @ np.array([p[1], -p[0], 0.0]) / sig
            if t in st.ci_col:
                f, cc = (1.0 if o.circle == "I" else -1.0), st.ci_col[t]
                rt = rt + f * np.array([-st.c[t], st.i[t]]) / sig
                g[0, cc], g[1, cc + 1] = -f / sig, f / sig
            res.append(rt)
            rows_g.append(g)
            rows_l.append(-B.T @ (Rz.T @ E) / sig)
            # tracker part
            S = st.S[ins.frame]
            sig = ins.sigma_arcsec * ARCSEC
            u = self._vector(o, ins)
            B = _tracker_basis(u)
            p = -S.T @ d0
            res.append(B.T @ (u - p) / sig)
            g = np.zeros((2, st.ng))
            c = st.fr_col[ins.frame]
            g[:, c:c + 3] = -B.T @ np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]],
                                              [-p[1], p[0], 0]]) / sig
            rows_g.append(g)
            rows_l.append(-B.T @ (-S.T @ E) / sig)
        Jg, Jl, r = np.vstack(rows_g), np.vstack(rows_l), np.concatenate(res)
        Nll = Jl.T @ Jl
        Li = np.linalg.inv(Nll)
        Nlg = Jl.T @ Jg
        bl, bg = -Jl.T @ r, -Jg.T @ r
        X = Nlg.T @ Li
        self.Nr += Jg.T @ Jg - X @ Nlg
        br = bg - X @ bl
        dg = np.linalg.solve(self.Nr, br)
        dl = Li @ (bl - Nlg @ dg)
        st.apply(dg)
        d = d0 + E @ dl
        d /= np.linalg.norm(d)
        self.chi2 += float(r @ r - bl @ Li @ bl - br @ dg)
        self.dof += len(r) - 2
        st.cov = np.linalg.inv(self.Nr)
        self.added.extend(obs)
        return PointUpdate(float(np.abs(dg).max() / ARCSEC), self.chi2, self.dof, d)

    def _vector(self, o: obsfile.Observation, ins: obsfile.Instrument) -> np.ndarray:
        if o.vector is not None:
            u = np.array(o.vector, float)
        else:
            if ins.id not in self._cams:
                from .camera import from_dict as camera_from_dict  # pixels only

                try:
                    self._cams[ins.id] = camera_from_dict(ins.camera or {},
                                                          where=f"instrument {ins.id!r} camera")
                except ValueError as exc:
                    raise SolverError([f"cannot turn pixels of {ins.id!r} into directions "
                                       f"({exc})"]) from None
            u = self._cams[ins.id].pixel_to_vector(np.array(o.pixel, float))
        return u / np.linalg.norm(u)

    def transition(self, frm: str, to: str) -> Transition:
        return self.state.transition(frm, to)

    def refine(self) -> Solution:
        """Full re-solve of the session with every added point; resets the incremental state."""
        s = self.session
        full = obsfile.Session(s.theodolites, s.frames, s.instruments,
                               list(s.observations) + self.added, s.reference, s.meta,
                               s.format, s.version, s.extra)
        self.session = full
        self.added = []
        self.solution = solve(full)
        self.state = self.solution._state.copy()
        self.Nr = np.linalg.inv(self.state.cov)
        self.chi2, self.dof = self.solution.chi2, self.solution.dof
        return self.solution


# --------------------------------------------------------------------------- face angles

@dataclass
class FaceAngle:
    """Measured angle between two autocollimated faces of one frame against its calibrated
    value (a perpendicularity check of the cube and of the readings)."""

    frame: str
    check: object  #: :class:`staralign.core.cubes.FaceAngleCheck`
    theodolites: tuple[str, str]

    def to_dict(self) -> dict:
        c = self.check
        return {"frame": self.frame, "faces": list(c.faces), "theodolites": list(self.theodolites),
                "measured_deg": c.measured_deg, "calibrated_deg": c.calibrated_deg,
                "difference_arcsec": c.difference_arcsec, "sigma_arcsec": c.sigma_arcsec,
                "z": c.z, "ok": c.ok}


def _sighting_azimuths(session: obsfile.Session, st: _State, corrected, skip=()) -> dict:
    """``{theodolite: (azimuth, variance)}`` from the mutual sightings alone (breadth-first from
    the reference), independent of the autocollimation readings."""
    sig_t = {t.id: t.sigma_arcsec * ARCSEC for t in session.theodolites}
    dirs: dict[tuple[str, str], list] = {}
    for k, o in enumerate(session.observations):
        if o.type == "sighting" and k not in skip:
            dirs.setdefault((o.theodolite, o.target), []).append(corrected(o))
    links: dict[str, list] = {}
    for (a, b), ma in dirs.items():
        mb = dirs.get((b, a))
        if mb is None or a > b:
            continue
        sa, sb = np.mean(ma, axis=0), np.mean(mb, axis=0)
        # Rz(az_a) sa = -Rz(az_b) sb  =>  az_b = az_a + atan2(sa) + pi - atan2(sb)
        om = math.atan2(sa[1], sa[0]) + math.pi - math.atan2(sb[1], sb[0])
        va = sig_t[a] ** 2 / len(ma) / max(sa[0] ** 2 + sa[1] ** 2, 1e-12)
        vb = sig_t[b] ** 2 / len(mb) / max(sb[0] ** 2 + sb[1] ** 2, 1e-12)
        links.setdefault(a, []).append((b, om, va + vb))
        links.setdefault(b, []).append((a, -om, va + vb))
    out = {st.reference: (0.0, 0.0)}
    todo = [st.reference]
    while todo:
        a = todo.pop(0)
        for b, om, v in links.get(a, []):
            if b not in out:
                out[b] = (out[a][0] + om, out[a][1] + v)
                todo.append(b)
    return out


def face_angle_checks(session: obsfile.Session, solution: Solution) -> list[FaceAngle]:
    """For every frame autocollimated on two or more faces, the angle between each pair of
    observed normals against the angle between their calibrated normals.

    The observed normals are the raw readings (corrected for the adjusted collimation / index
    errors when the theodolite has them, repeats averaged), carried into the stand frame with
    azimuths from the **mutual sightings alone** (so the check is independent of the fit of the
    faces). The sigma combines the pointing sigmas of the readings and, for faces seen by
    different theodolites, the sighting-derived azimuths' variances. Faces seen by a theodolite
    not linked by sightings are skipped.
    """
    from .cubes import face_angle_check

    st = solution._state
    frames = {f.id: f for f in session.frames}
    sig_t = {t.id: t.sigma_arcsec * ARCSEC for t in session.theodolites}

    def corrected(o):
        m = line_of_sight(o.hz_deg, o.v_deg, o.circle)
        t = o.theodolite
        if t in st.ci_col:
            B = _theo_basis(m)
            f = 1.0 if o.circle == "I" else -1.0
            m = m - f * (st.c[t] * B[:, 0] - st.i[t] * B[:, 1])
            m /= np.linalg.norm(m)
        return m

    az = _sighting_azimuths(session, st, corrected, solution.duplicates)
    by: dict[str, dict[str, list]] = {}
    for k, o in enumerate(session.observations):
        if o.type == "autocollimation" and o.theodolite in az and k not in solution.duplicates:
            by.setdefault(o.frame, {}).setdefault(o.face, []).append(
                (o.theodolite, corrected(o)))

    def normal(face_rows, shift=None):
        n = np.zeros(3)
        for t, m in face_rows:
            n += -(_rz(az[t][0] + (shift.get(t, 0.0) if shift else 0.0)) @ m)
        return n / np.linalg.norm(n)

    def angle(a, b):
        return math.atan2(float(np.linalg.norm(np.cross(a, b))), float(a @ b))

    out = []
    for fid, faces in by.items():
        names = sorted(faces)
        for x in range(len(names)):
            for y in range(x + 1, len(names)):
                fa, fb = names[x], names[y]
                ra, rb = faces[fa], faces[fb]
                sa = math.sqrt(sum(sig_t[t] ** 2 for t, _ in ra)) / len(ra)
                sb = math.sqrt(sum(sig_t[t] ** 2 for t, _ in rb)) / len(rb)
                na, nb = normal(ra), normal(rb)
                var_az = 0.0
                for t in {t for t, _ in ra + rb}:
                    if az[t][1] > 0:
                        eps = 1e-6
                        g = (angle(normal(ra, {t: eps}), normal(rb, {t: eps}))
                             - angle(normal(ra, {t: -eps}), normal(rb, {t: -eps}))) / (2 * eps)
                        var_az += g * g * az[t][1]
                chk = face_angle_check(na, nb, frames[fid].normal(fa), frames[fid].normal(fb),
                                       faces=(fa, fb), sigma1_rad=sa,
                                       sigma2_rad=math.sqrt(sb ** 2 + var_az))
                out.append(FaceAngle(fid, chk, (ra[0][0], rb[0][0])))
    return out
