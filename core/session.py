"""The one contract between the runner and a stand: :class:`StandSession` (Qt-free).

A stand session owns the devices of one stand profile (:mod:`staralign.core.stand`) for the
duration of a session: it connects them, takes one planned step at a time and returns the
observation (an observation-file dict), and describes its equipment for the store and the
report. There are exactly two implementations:

* :class:`staralign.core.realstand.RealStandSession`: every device created through the plugin
  registry from the stand profile (built-in and vendor plugins alike);
* :class:`staralign.sim.virtual.VirtualStandSession`: the virtual stand in process.

The virtual stand on ptys (``staralign simulate stand --pty``) is driven by the real-stand
session, through the real drivers.

What the operator must do is asked through an :class:`Operator`: ``point`` when an instrument
must be pointed (fine-pointing an autocollimation, a mutual sighting, dialling a setting on a
hand-turned theodolite) and ``read`` when a reading must be typed. Either may raise
:class:`Retake` (take the same step again) or :class:`staralign.core.runner.ScanAborted`.
"""
from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

Action = Literal["read", "point"]


class Retake(Exception):
    """The operator asked to take the current step again (nothing of it is stored)."""


@dataclass(frozen=True)
class Prompt:
    """What the operator is asked for one step.

    ``target`` is ``{"type": "autocollimation", "frame": F, "face": "+X"}``,
    ``{"type": "sighting", "theodolite": T}`` or
    ``{"type": "star", "point": K, "setting": {"hz_deg": .., "v_deg": ..}}``.
    ``setting`` is the (Hz, V) to dial in degrees on ``circle`` (positioned steps), with its
    ``tolerance_deg``.
    """

    step: int
    action: Action
    device: str
    circle: str
    target: Mapping[str, Any]
    instruction: str
    repeat: int = 0
    repeats: int = 1
    setting: tuple[float, float] | None = None
    tolerance_deg: float | None = None

    def as_json(self) -> dict:
        d: dict[str, Any] = {"step": self.step, "action": self.action, "device": self.device,
                             "circle": self.circle, "target": dict(self.target),
                             "instruction": self.instruction, "repeat": self.repeat,
                             "repeats": self.repeats}
        if self.setting is not None:
            d["setting"] = {"hz_deg": self.setting[0], "v_deg": self.setting[1]}
        if self.tolerance_deg is not None:
            d["tolerance_deg"] = self.tolerance_deg
        return d


@runtime_checkable
class Operator(Protocol):
    """The person (or script) at the stand."""

    def point(self, prompt: Prompt) -> None:
        """Point the instrument as the prompt says and confirm (returns when done)."""

    def read(self, prompt: Prompt) -> Any:
        """The reading typed for the prompt (a
        :class:`staralign.core.devices.TheodoliteReading`)."""


@dataclass(frozen=True)
class Equipment:
    """One device of a session, as the store and the report record it."""

    id: str  #: the stand profile's id (T1, st1, ...)
    kind: str  #: ``theodolite`` / ``star_tracker`` / ...
    plugin: str
    model: str = ""
    serial: str = ""
    certificate: str = ""
    verification_due: str = ""
    role: str = ""
    identity: Mapping[str, str] = field(default_factory=dict)


@runtime_checkable
class StandSession(Protocol):
    """A stand ready to take the steps of an operation."""

    #: the :class:`staralign.core.stand.StandProfile` this session was made from
    profile: Any

    def connect(self) -> None:
        """Open every device (raises :class:`staralign.core.devices.DeviceError` naming it)."""

    def close(self) -> None:
        """Close every device; safe to call twice."""

    def device(self, key: str) -> Any:
        """The device object for a stand id or a role name (``KeyError`` naming the key)."""

    def measure(self, step: Any) -> dict:
        """Take one planned step (:class:`staralign.core.runner.PlannedStep`) and return the
        observation: the step's observation-file keys plus the readings."""

    def equipment(self) -> list[Equipment]:
        """Every device of the stand, for the store and the report."""


def observation(spec: Mapping[str, Any], reading: Any) -> dict:
    """The observation of a step from one theodolite reading
    (:class:`staralign.core.devices.TheodoliteReading`): the step's observation-file keys,
    ``hz_deg`` (mod 360), ``v_deg``, ``circle``, and the compensator state and inclinations
    when the instrument reports them (so the procedure can refuse a reading taken with the
    compensator off or tilted beyond its range)."""
    obs = dict(spec)
    obs.update(hz_deg=reading.hz_deg % 360.0, v_deg=reading.v_deg, circle=reading.circle)
    rd = reading.as_dict()
    for key in ("compensator", "length_incline_arcsec", "cross_incline_arcsec"):
        if rd.get(key) is not None:
            obs[key] = rd[key]
    return obs


def star_vector(frame: Any, what: str) -> list[float]:
    """The unit vector of the one star in a tracker's
    :class:`staralign.core.devices.StarFrame`; :class:`staralign.core.devices.DeviceError`
    naming ``what`` when it saw none, several, or a degenerate vector."""
    from .devices import DeviceError

    if len(frame.stars) != 1:
        raise DeviceError(f"{what}: saw {len(frame.stars)} stars, expected 1 (outside the "
                          "field of view, or stray light?)")
    v = np.asarray(frame.stars[0].vector, float)
    n = float(np.linalg.norm(v))
    if not (n > 0 and np.isfinite(n)):
        raise DeviceError(f"{what}: degenerate star vector {v.tolist()}")
    return [float(x) for x in v / n]
