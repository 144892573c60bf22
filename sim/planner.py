"""Accuracy planner: the predicted sigma of ``M[cube <- internal]`` for a planned Stage I scan,
before anything is measured.

The prediction is the Cramer-Rao bound of the planned session: the virtual stand lays out the
planned geometry (theodolites, cubes, the crosshair of ``points`` nodes ``step_deg`` apart,
``repeats`` per pointing, optional face II) with noise-free readings, the declared sigmas are
set to the planned ones, and the session solver's covariance from the normal matrix is the
prediction (for a linearised least-squares problem the covariance does not depend on the noise
realisation). Next to it the paper's analytic rule (Table 5, footnote **) is printed, so the
planner also shows how far the rule ``sigma_Z ~ sigma_XY * 2/phi`` is from the real geometry.
"""
from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np
from staralign.core import budget, scanplan, solver
from staralign.core.rotations import ARCSEC, DEG, direction_roll

from . import simulator

_NOISE_FREE = 1e-9  # arcsec: the readings the plan is laid on are exact


PROCEDURES = ("op2a", "full")


def _op2a_tasks(layout, reference: str = "T1"):
    """The simulator's Stage I tasks cut down to what op 2a observes."""
    keep = []
    for t in layout.tasks:
        if isinstance(t, simulator.Sighting) and reference not in (t.a, t.b):
            continue
        if isinstance(t, simulator.Autocollimation) and not t.frame.endswith(".cube"):
            continue
        if isinstance(t, simulator.Autocollimation) and t.frame == "bracket.cube":
            continue
        keep.append(t)
    frames = [f for f in layout.frames if f.id != "bracket.cube"]
    return replace(layout, tasks=keep, frames=frames)


@dataclass(frozen=True)
class ScanPlan:
    points: int = 14
    step_deg: float = 1.0
    repeats: int = 1
    face_two: bool = False
    theodolite_sigma_arcsec: float = 3.0  #: one pointing and reading (Table 6: 3")
    star_sigma_arcsec: float | None = None  #: one star direction; default resolution / 10
    resolution_arcsec: float = 10.0  #: the star tracker's angular resolution element
    fov_deg: float = 20.0  #: the star tracker's field of view (for the analytic rule)
    #: which observations: ``"op2a"`` - Table 2 op 2a as ``staralign scan`` and the GUI run it
    #: (mutual sightings of the reference with each other theodolite, the instrument cube's two
    #: faces, the scan); ``"full"`` - the simulator's whole Stage I list (also the bracket cube
    #: and all three mutual sightings)
    procedure: str = "op2a"

    def star_sigma(self) -> float:
        if self.star_sigma_arcsec is not None:
            return self.star_sigma_arcsec
        return self.resolution_arcsec / 10.0  # Table 6: 1/10 of the resolution element

    def validate(self) -> None:
        scanplan.check_points(self.points)
        if self.repeats < 1:
            raise ValueError(f"repeats must be at least 1, got {self.repeats}")
        for name in ("step_deg", "theodolite_sigma_arcsec", "resolution_arcsec", "fov_deg"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)}")
        if self.procedure not in PROCEDURES:
            raise ValueError(f"procedure must be one of {', '.join(PROCEDURES)}, "
                             f"got {self.procedure!r}")
        if self.star_sigma_arcsec is not None and not self.star_sigma_arcsec > 0:
            raise ValueError(f"star_sigma_arcsec must be positive, got {self.star_sigma_arcsec}")
        half_extent = self.step_deg * math.ceil((self.points - 1) / 4)
        if half_extent > self.fov_deg / 2:
            raise ValueError(f"the cross spans +-{half_extent:g} deg, outside the "
                             f"{self.fov_deg:g} deg field of view: fewer points or a smaller step")


@dataclass(frozen=True)
class Prediction:
    plan: ScanPlan
    sigma_arcsec: tuple[float, float, float]  #: about internal X, Y, Z (CRB of the session)
    direction_arcsec: float
    roll_arcsec: float
    rule_direction_arcsec: float  #: the paper's sqrt(s_star^2 + s_theod^2)/sqrt(n)
    rule_roll_arcsec: float  #: ... times 2/phi
    paper_total_direction_arcsec: float  #: Table 4 row M[cube <- int]: rule + 6 pointings
    paper_total_roll_arcsec: float
    cov_rad2: list  #: 3x3, in internal-frame axes

    def to_dict(self) -> dict:
        d = asdict(self)
        d["plan"] = asdict(self.plan)
        return d

    def text(self) -> str:
        p = self.plan
        return (f"planned scan ({p.procedure}): {p.points} points {p.step_deg:g} deg apart, "
                f"{p.repeats} repeat(s){', faces I+II' if p.face_two else ''}; theodolite "
                f"{p.theodolite_sigma_arcsec:g}\", star {p.star_sigma():g}\", "
                f"FOV {p.fov_deg:g} deg\n"
                f"predicted M[cube <- internal]: sigma x/y/z = "
                + "/".join(f"{s:.2f}\"" for s in self.sigma_arcsec)
                + f"  (direction/roll {self.direction_arcsec:.2f}\"/{self.roll_arcsec:.2f}\")\n"
                f"paper's rule (Table 5 **):      direction/roll "
                f"{self.rule_direction_arcsec:.2f}\"/{self.rule_roll_arcsec:.2f}\"  "
                f"(internal-frame realisation only)\n"
                f"paper's Table 4 chain:          direction/roll "
                f"{self.paper_total_direction_arcsec:.2f}\"/{self.paper_total_roll_arcsec:.2f}\"  "
                f"(rule + transition by six pointings, errors added, not adjusted)")


def predict(plan: ScanPlan, instrument: str = "st1") -> Prediction:
    """Predicted covariance of ``M[<instrument>.cube <- <instrument>.internal]`` for ``plan``."""
    plan.validate()
    layout = simulator.stage1_layout(points=plan.points, step_deg=plan.step_deg,
                                     star_sigma_arcsec=_NOISE_FREE,
                                     theodolite_sigma_arcsec=_NOISE_FREE)
    rng = np.random.default_rng(0)
    truth = simulator.make_truth(layout, rng)
    if plan.procedure == "op2a":
        layout = _op2a_tasks(layout, layout.reference_id)
    session = simulator.simulate(layout, truth, rng, face_two=plan.face_two,
                                 repeats=plan.repeats)
    for t in session.theodolites:
        t.sigma_arcsec = plan.theodolite_sigma_arcsec
    for ins in session.instruments:
        ins.sigma_arcsec = plan.star_sigma()
    sol = solver.solve(session)
    tr = sol.transition(f"{instrument}.internal", f"{instrument}.cube")
    cov = tr.cov_in(f"{instrument}.internal")
    sig = tr.sigma_arcsec(f"{instrument}.internal")
    dr = direction_roll(sig * ARCSEC)
    n_meas = plan.points * plan.repeats * (2 if plan.face_two else 1)
    rule = budget.internal_frame_sigma(plan.star_sigma(), plan.theodolite_sigma_arcsec,
                                       n_meas, plan.fov_deg * DEG)
    six = plan.theodolite_sigma_arcsec * math.sqrt(6.0)  # Table 5: transition by 6 pointings
    return Prediction(plan, tuple(float(x) for x in sig), dr.direction / ARCSEC,
                      dr.roll / ARCSEC, float(rule.xy), float(rule.z),
                      math.hypot(rule.xy, six), math.hypot(rule.z, six), cov.tolist())
