"""The real-stand session: every device of a stand profile created through the plugin registry.

:class:`RealStandSession` implements :class:`staralign.core.session.StandSession`. Built-in and
vendor device plugins are reached the same way, through
:meth:`staralign.core.pluginapi.PluginRegistry.create` with the settings of the stand profile;
a failure to create or connect a device is recorded on the registry (with its traceback, as
``staralign plugins`` reports it) and raised as one :class:`StandDeviceError` naming every
device that failed and its plugin. Nothing is left half-open: when a device fails to connect,
the devices already opened are closed again.

How a step is taken depends on what the theodolite's plugin declares in its manifest
(``capabilities``):

* star step on a motorised projection theodolite (``position``): turned to the node's setting,
  read, then the star tracker's frame is read (exactly one star, else :class:`DeviceError`);
* autocollimation / mutual sighting on an auto-pointing theodolite (``fine_adjust``) with a
  nominal setting for the target in the profile: turned there, fine-pointed, read; if the
  search fails (:class:`DeviceError`) or there is no nominal setting, the operator points it
  (:meth:`Operator.point`) and it is read. A motorised theodolite without ``fine_adjust`` is
  pre-positioned on the nominal setting and the operator fine-points it;
* a theodolite read by eye (``no_port``, e.g. ``manual-theodolite``): the operator points and
  types the reading (:meth:`Operator.read`).

A :class:`~staralign.core.session.Retake` or abort raised by the operator propagates to the
runner. Qt-free; no simulation is imported.
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from .devices import (
    DeviceError,
    FineAdjust,
    GetIdentity,
    Identity,
    PositionTo,
    ReadAngles,
    ReadStars,
    TheodoliteReading,
)
from .readings import from_face_one
from .session import Equipment, Operator, Prompt, observation, star_vector
from .stand import InstrumentEntry, StandProfile, TheodoliteEntry

#: capability names of device manifests that change how a step is taken
CAP_POSITION = "position"
CAP_FINE_ADJUST = "fine_adjust"
CAP_HAND_READ = "no_port"
MANUAL_PLUGIN = "manual-theodolite"


class StandDeviceError(DeviceError):
    """One or more devices of the stand could not be created or connected.

    ``failures`` lists ``(device id, plugin id, stage, message)``; ``device`` and ``plugin``
    are those of the first failure."""

    def __init__(self, failures: list[tuple[str, str, str, str]]):
        self.failures = list(failures)
        self.device, self.plugin = failures[0][0], failures[0][1]
        parts = [f"device {d} (plugin {p}): {stage} failed: {msg}"
                 for d, p, stage, msg in failures]
        super().__init__("; ".join(parts))


class OperatorRequired(DeviceError):
    """A step needs a person at the stand and the session has no :class:`Operator`."""


def _setting(step: Any) -> tuple[float, float] | None:
    """The (Hz, V) face-I setting of a positioned step: ``step.setting`` (PlannedStep), else
    its payload's ``setting`` (``procedures.Step``) or the payload itself (a pair)."""
    s = getattr(step, "setting", None)
    if s is None:
        payload = getattr(step, "payload", None)
        s = getattr(payload, "setting", payload)
    if s is None:
        return None
    try:
        hz, v = s
        return float(hz), float(v)
    except (TypeError, ValueError):
        return None


def _describe(spec: Mapping[str, Any]) -> str:
    t = spec.get("type")
    if t == "autocollimation":
        return f"autocollimate {spec.get('theodolite')} on {spec.get('frame')} face " \
               f"{spec.get('face')}"
    if t == "sighting":
        return f"sight {spec.get('target')} from {spec.get('theodolite')}"
    if t == "star":
        return f"star node {spec.get('point')} of {spec.get('instrument')} with " \
               f"{spec.get('theodolite')}"
    return str(t)


class RealStandSession:
    """A session on the stand described by ``profile`` (a :class:`StandProfile`)."""

    def __init__(self, profile: StandProfile, *, registry: Any = None,
                 operator: Operator | None = None, timeout_s: float = 5.0):
        profile.require_devices()
        if registry is None:
            from .pluginapi import default_registry

            registry = default_registry()
        if not (timeout_s > 0 and math.isfinite(timeout_s)):
            raise ValueError(f"timeout_s must be a positive number of seconds, got {timeout_s}")
        self.profile = profile
        self.registry = registry
        self.operator = operator
        self.timeout_s = float(timeout_s)
        self._devices: dict[str, Any] = {}
        self._connected: list[str] = []
        self._identity: dict[str, Identity] = {}

    # ---- lifecycle
    def __enter__(self) -> RealStandSession:
        self.connect()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.close()

    def _entries(self) -> list[TheodoliteEntry | InstrumentEntry]:
        return self.profile.devices()

    def _create(self) -> None:
        from .pluginapi import PluginLoadError, SettingsError

        failures = []
        for e in self._entries():
            if e.id in self._devices:
                continue
            try:
                self._devices[e.id] = self.registry.create(e.plugin, e.settings)
            except PluginLoadError as exc:  # already recorded by the registry
                failures.append((e.id, e.plugin, exc.error.stage, exc.error.message))
            except SettingsError as exc:
                failures.append((e.id, e.plugin, "settings", str(exc)))
            except KeyError as exc:
                failures.append((e.id, e.plugin, "create",
                                 f"plugin not installed ({exc.args[0] if exc.args else exc})"))
        if failures:
            self.close()
            raise StandDeviceError(failures)

    def connect(self) -> None:
        """Create and open every device, and read each one's identity. On any failure every
        device is closed again and one :class:`StandDeviceError` names all that failed."""
        self._create()
        failures = []
        for e in self._entries():
            if e.id in self._connected:
                continue
            dev = self._devices[e.id]
            try:
                dev.connect(self.timeout_s)
                self._connected.append(e.id)
                ident = getattr(dev, "identity", None)
                if ident is not None:
                    self._identity[e.id] = ident(GetIdentity(timeout_s=self.timeout_s))
            except Exception as exc:
                self.registry.record_failure(e.plugin, "connect", exc)
                failures.append((e.id, e.plugin, "connect", f"{type(exc).__name__}: {exc}"))
        if failures:
            self.close()
            raise StandDeviceError(failures)

    def close(self) -> None:
        """Close every device created (errors while closing are not raised); safe twice."""
        for dev_id, dev in list(self._devices.items()):
            try:
                dev.close()
            except Exception:  # noqa: S110 - closing must reach every device
                pass
            self._devices.pop(dev_id, None)
        self._connected.clear()

    @property
    def connected(self) -> bool:
        return bool(self._devices) and len(self._connected) == len(self._entries())

    # ---- devices
    def device(self, key: str) -> Any:
        """The device object of a stand id or a role name."""
        entry = self.profile.device(key)  # KeyError naming the key
        if entry.id not in self._connected:
            raise DeviceError(f"device {entry.id} is not connected (call connect() first)")
        return self._devices[entry.id]

    def identity(self, key: str) -> Identity | None:
        return self._identity.get(self.profile.device(key).id)

    def capabilities(self, key: str) -> frozenset[str]:
        """The capabilities the device's plugin declares in its manifest."""
        entry = self.profile.device(key)
        man = self.registry.get(entry.plugin).manifest
        return frozenset(man.capabilities) if man is not None else frozenset()

    def _hand_read(self, entry: TheodoliteEntry) -> bool:
        return entry.plugin == MANUAL_PLUGIN or CAP_HAND_READ in self.capabilities(entry.id)

    def _can(self, entry: TheodoliteEntry, cap: str, method: str) -> bool:
        return cap in self.capabilities(entry.id) and callable(
            getattr(self._devices.get(entry.id), method, None))

    # ---- steps
    def _prompt(self, step: Any, action: str, setting: tuple[float, float] | None,
                text: str) -> Prompt:
        spec = step.spec
        target = getattr(step, "target", None)
        if not isinstance(target, Mapping):
            t = spec.get("type")
            if t == "autocollimation":
                target = {"type": t, "frame": spec.get("frame"), "face": spec.get("face")}
            elif t == "sighting":
                target = {"type": t, "theodolite": spec.get("target")}
            else:
                target = {"type": t, "point": spec.get("point")}
                if setting is not None:
                    target["setting"] = {"hz_deg": setting[0], "v_deg": setting[1]}
        instruction = getattr(step, "instruction", None)
        if not isinstance(instruction, str) or not instruction:
            instruction = getattr(getattr(step, "payload", None), "instruction", None)
        if not isinstance(instruction, str) or not instruction:
            instruction = text
        circle = str(getattr(step, "circle", None) or spec.get("circle", "I"))
        repeat = getattr(step, "repeat", None)
        return Prompt(step=int(step.index), action=action,  # type: ignore[arg-type]
                      device=str(spec["theodolite"]), circle=circle, target=dict(target),
                      instruction=instruction,
                      repeat=int(spec.get("repeat", 0) if repeat is None else repeat),
                      repeats=int(getattr(step, "repeats", 1) or 1), setting=setting,
                      tolerance_deg=getattr(step, "tolerance_deg", None))

    def _need_operator(self, step: Any, why: str) -> Operator:
        if self.operator is None:
            raise OperatorRequired(f"step {step.index} ({_describe(step.spec)}): {why}, but no "
                                   "operator is attached to this session")
        return self.operator

    def _read(self, entry: TheodoliteEntry) -> TheodoliteReading:
        dev = self._devices[entry.id]
        try:
            return dev.read_angles(ReadAngles(timeout_s=self.timeout_s))
        except Exception as exc:
            self.registry.record_failure(entry.plugin, "read", exc)
            raise

    def _operator_reading(self, step: Any, prompt: Prompt) -> TheodoliteReading:
        op = self._need_operator(step, f"theodolite {prompt.device} is read by eye")
        r = op.read(prompt)
        if isinstance(r, TheodoliteReading):
            return r
        if isinstance(r, Mapping):  # {"hz_deg", "v_deg", "circle"[, "compensator"]}
            return TheodoliteReading(math.radians(float(r["hz_deg"])),
                                     math.radians(float(r["v_deg"])),
                                     r.get("circle", prompt.circle),
                                     compensator_on=r.get("compensator"),
                                     source="operator")
        raise TypeError(f"the operator's read() returned {type(r).__name__}, expected a "
                        "TheodoliteReading")

    def _position(self, entry: TheodoliteEntry, setting: tuple[float, float],
                  circle: str) -> None:
        hz, v = from_face_one(setting[0], setting[1], circle)
        self._devices[entry.id].position(PositionTo(math.radians(hz), math.radians(v)))

    def _theodolite_reading(self, step: Any) -> TheodoliteReading:
        spec = step.spec
        kind = spec.get("type", getattr(step, "type", None))
        entry = self.profile.theodolite(spec["theodolite"])
        circle = str(getattr(step, "circle", None) or spec.get("circle", "I"))
        if kind == "star":
            setting = _setting(step)
            if setting is None:
                raise ValueError(f"step {step.index}: a star step needs the setting to dial")
            text = (f"Set {entry.id} to Hz {setting[0]:.4f} deg, V {setting[1]:.4f} deg "
                    f"(face I) on circle {circle} for {_describe(spec)}")
            if self._hand_read(entry):
                return self._operator_reading(step, self._prompt(step, "read", setting, text))
            if self._can(entry, CAP_POSITION, "position"):
                self._position(entry, setting, circle)
            else:
                op = self._need_operator(step, f"theodolite {entry.id} must be turned by hand")
                op.point(self._prompt(step, "point", setting, text))
            return self._read(entry)
        if kind == "autocollimation":
            key = f"{spec['frame']}:{spec['face']}"
        elif kind == "sighting":
            key = str(spec["target"])
        else:
            raise ValueError(f"step {step.index}: unknown step type {kind!r}")
        text = f"Point {entry.id}: {_describe(spec)} on circle {circle}"
        nominal = self.profile.nominal(entry.id, key)
        if self._hand_read(entry):
            return self._operator_reading(step, self._prompt(step, "read", None, text))
        if nominal is not None and self._can(entry, CAP_POSITION, "position"):
            self._position(entry, nominal, circle)
            if self._can(entry, CAP_FINE_ADJUST, "fine_adjust"):
                try:
                    self._devices[entry.id].fine_adjust(FineAdjust())
                except DeviceError:
                    pass  # the search failed: the operator points it
                else:
                    return self._read(entry)
        op = self._need_operator(step, f"theodolite {entry.id} must be pointed by hand")
        op.point(self._prompt(step, "point", None, text))
        return self._read(entry)

    def measure(self, step: Any) -> dict:
        """Take one planned step and return the observation: the step's observation-file keys,
        ``hz_deg`` (mod 360), ``v_deg``, ``circle``, the compensator state and inclinations
        when reported, and for a star step the unit ``vector`` the tracker saw."""
        spec = step.spec
        obs = observation(spec, self._theodolite_reading(step))
        if spec.get("type") == "star":
            iid = spec["instrument"]
            entry = self.profile.instrument(iid)
            tracker = self.device(iid)
            try:
                frame = tracker.read_stars(ReadStars(mode="vectors", timeout_s=self.timeout_s))
            except Exception as exc:
                self.registry.record_failure(entry.plugin, "read", exc)
                raise
            obs["vector"] = star_vector(
                frame, f"step {step.index} ({_describe(spec)}): star tracker {iid}")
        return obs

    # ---- record
    def equipment(self) -> list[Equipment]:
        """Every device of the stand: profile data, with model and serial from the device's
        identity when the profile does not give them."""
        out = []
        for e in self._entries():
            ident = self._identity.get(e.id)
            kind = "theodolite" if isinstance(e, TheodoliteEntry) else e.kind
            model = (ident.model if ident is not None and ident.model else "") or e.model
            serial = e.serial or (ident.serial if ident is not None else "")
            out.append(Equipment(e.id, kind, e.plugin, model, serial, e.certificate,
                                 e.verification_due, self.profile.role_of(e.id),
                                 ident.as_dict() if ident is not None else {}))
        return out
