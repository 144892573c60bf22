"""Testing kit for plugin authors (no hardware needed).

* :func:`expected_protocol` (after PyMeasure): drive a driver against a scripted transcript of
  ``(bytes the driver must write, bytes the instrument answers)`` pairs. A write that differs
  from the script fails at once with both byte strings; unused pairs fail at the end.
* :class:`ScriptedTransport`: the fake transport behind it. A reply of ``None`` means the
  instrument stays silent (the next read times out immediately, no waiting); a reply that is an
  exception instance is raised by the next read (e.g. ``DeviceDisconnected``). A reply without
  a line end times out like a cut line: the ``DeviceTimeout`` carries the bytes as
  ``exc.partial``, as :class:`~staralign.plugins.transport.SerialTransport` does.
* :func:`check_plugin` / :func:`assert_plugin_conforms`: the conformance kit. It reads a
  plugin's manifest (one per distribution) the way discovery does, validates every
  contribution, imports their factories, and (given a transcript or a live device) checks a
  device contribution against the protocols of :mod:`staralign.core.devices`, or (given
  inputs) runs an operation contribution and checks its result (:func:`check_operation`).
* :func:`pip_install`: the install test's ``pip install --target`` with a bounded run time and
  a clear :class:`PackageIndexUnavailable` when the build backend cannot be fetched.
"""
from __future__ import annotations

import contextlib
import math
import os
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from staralign.core import devices as dv
from staralign.core import pluginapi as pa

Pair = tuple[bytes, "bytes | None | BaseException"]


class ScriptedTransport:
    def __init__(self, pairs: Sequence[Pair]):
        self.pairs = list(pairs)
        self.index = 0
        self._buf = bytearray()
        self._pending_exc: BaseException | None = None
        self.resets = 0
        self.writes: list[bytes] = []
        self._open = True

    def write(self, data: bytes, timeout: float) -> None:
        assert timeout > 0, "every write needs a positive timeout"
        self.writes.append(bytes(data))
        if self.index >= len(self.pairs):
            raise AssertionError(f"unexpected write #{self.index + 1} {data!r}: the transcript "
                                 f"has only {len(self.pairs)} exchanges")
        expected, reply = self.pairs[self.index]
        if data != expected:
            raise AssertionError(f"write #{self.index + 1}: expected {expected!r}, "
                                 f"got {data!r}")
        self.index += 1
        if isinstance(reply, BaseException):
            self._pending_exc = reply
        elif reply is not None:
            self._buf += reply

    def read_line(self, timeout: float, terminator: bytes = b"\n") -> bytes:
        assert timeout > 0 or math.isclose(timeout, 0, abs_tol=1e-3), "reads need a timeout"
        i = self._buf.find(terminator)
        if i >= 0:
            line = bytes(self._buf[: i + len(terminator)])
            del self._buf[: i + len(terminator)]
            return line
        if self._pending_exc is not None:
            exc, self._pending_exc = self._pending_exc, None
            raise exc
        exc = dv.DeviceTimeout(f"scripted instrument is silent (timeout {timeout:g} s)")
        exc.partial = bytes(self._buf)  # type: ignore[attr-defined]  # as SerialTransport
        raise exc

    def reset_input(self) -> None:
        self.resets += 1
        self._buf.clear()

    def close(self) -> None:
        self._open = False

    @property
    def is_open(self) -> bool:
        return self._open

    def assert_done(self) -> None:
        if self.index != len(self.pairs):
            left = [p[0] for p in self.pairs[self.index:]]
            raise AssertionError(f"{len(left)} scripted exchanges never happened: {left!r}")


@contextlib.contextmanager
def expected_protocol(factory: Callable[..., Any], pairs: Sequence[Pair], connect: bool = False,
                      **kwargs) -> Iterator[Any]:
    """Yield ``factory(transport=<scripted>, **kwargs)``; assert the whole script was used.

    With ``connect=True`` the device's ``connect`` is called first (its exchanges must then be
    at the start of ``pairs``).
    """
    t = ScriptedTransport(pairs)
    dev = factory(transport=t, **kwargs)
    if connect:
        dev.connect(1.0)
    yield dev
    t.assert_done()


# --------------------------------------------------------------------------- conformance

def check_manifest(package: str, contribution: str | None = None
                   ) -> tuple[pa.PluginManifest, list[str]]:
    """Read and validate ``package``'s plugin manifest as discovery does; return it and the
    problems of every contribution (or of ``contribution`` only). A manifest that cannot be
    read or parsed raises (``ValueError``, ``OSError``...), with every problem it has."""
    problems: list[str] = []
    plugin = pa.read_plugin_manifest(package)
    mans = list(plugin.contributions)
    if contribution is not None:
        mans = [m for m in mans if m.id == contribution]
        if not mans:
            have = ", ".join(m.id for m in plugin.contributions)
            problems.append(f"plugin {plugin.name} has no contribution {contribution!r} "
                            f"(it has: {have})")
    for man in mans:
        try:
            pa.check_api_version(man.api_version)
        except ValueError as exc:
            problems.append(f"{man.id}: {exc}")
        if man.kind == "device" and man.setting("port") is None and "no_port" not in \
                man.capabilities:
            problems.append(f"{man.id}: device manifest has no 'port' setting (add one, or the "
                            f"capability 'no_port' for devices that need none)")
    return plugin, problems


def check_device(dev: Any, device_type: str) -> list[str]:
    """Check that ``dev`` implements the protocol for ``device_type`` and returns typed results
    (``dev`` must be connected or scripted)."""
    problems: list[str] = []
    proto = {"theodolite": dv.Theodolite, "star_tracker": dv.StarTracker}[device_type]
    missing = [n for n in ("connect", "close", "identity") + (
        ("read_angles",) if device_type == "theodolite" else
        ("camera", "read_stars", "read_attitude")) if not callable(getattr(dev, n, None))]
    if missing or not isinstance(dev, proto):
        problems.append(f"{type(dev).__name__} lacks {missing} of {proto.__name__}")
        return problems
    if device_type == "theodolite":
        r = dev.read_angles(dv.ReadAngles())
        if not isinstance(r, dv.TheodoliteReading):
            problems.append(f"read_angles returned {type(r).__name__}, not TheodoliteReading")
        elif not (0 <= r.hz < 2 * math.pi and 0 <= r.v < 2 * math.pi):
            problems.append(f"reading out of range: hz={r.hz}, v={r.v} (radians expected)")
    else:
        f = dev.read_stars(dv.ReadStars())
        if not isinstance(f, dv.StarFrame):
            problems.append(f"read_stars returned {type(f).__name__}, not StarFrame")
        else:
            for s in f.stars:
                n = math.sqrt(sum(c * c for c in s.vector))
                if abs(n - 1) > 1e-9:
                    problems.append(f"star vector not unit length: |v| = {n}")
        if not isinstance(dev.camera(), dv.CameraParams):
            problems.append("camera() must return CameraParams")
    return problems


def check_operation(op: Any, inputs: Any) -> list[str]:
    """Run ``op`` on ``inputs`` and check its result against the operation contract: an
    :class:`~staralign.core.pluginapi.OperationResult` whose matrices are proper 3x3 rotations
    keyed ``"dst<-src"``, each with a finite, symmetric, positive semi-definite 3x3 covariance.
    """
    import numpy as np

    if not callable(getattr(op, "run", None)):
        return [f"{type(op).__name__} has no run(inputs)"]
    res = op.run(inputs)
    if not isinstance(res, pa.OperationResult):
        return [f"run returned {type(res).__name__}, not OperationResult"]
    problems: list[str] = []
    if not res.matrices:
        problems.append("the result has no matrices")
    for key, m in res.matrices.items():
        dst, sep, src = str(key).partition("<-")
        if not (sep and dst.strip() and src.strip()):
            problems.append(f"matrix key {key!r} is not 'dst<-src'")
        a = np.asarray(m, dtype=float)
        if a.shape != (3, 3) or not np.all(np.isfinite(a)):
            problems.append(f"{key}: not a finite 3x3 matrix")
            continue
        if np.abs(a @ a.T - np.eye(3)).max() > 1e-9 or np.linalg.det(a) < 0:
            problems.append(f"{key}: not a proper rotation (orthonormal, det +1)")
        if key not in res.covariances:
            problems.append(f"{key}: no covariance (every matrix carries one)")
            continue
        c = np.asarray(res.covariances[key], dtype=float)
        if c.shape != (3, 3) or not np.all(np.isfinite(c)):
            problems.append(f"{key}: covariance is not a finite 3x3 matrix")
        elif np.abs(c - c.T).max() > 1e-12 * max(1.0, np.abs(c).max()) or \
                np.linalg.eigvalsh((c + c.T) / 2).min() < -1e-12 * max(1e-30, np.abs(c).max()):
            problems.append(f"{key}: covariance is not symmetric positive semi-definite")
    extra = set(res.covariances) - set(res.matrices)
    if extra:
        problems.append(f"covariances without a matrix: {sorted(extra)}")
    return problems


def _target(plugin: pa.PluginManifest, contribution: str | None, kind: str
            ) -> pa.Manifest | None:
    """The contribution a device or operation check applies to: the one named, or the only
    one of that kind."""
    if contribution is not None:
        return next((m for m in plugin.contributions if m.id == contribution), None)
    of_kind = [m for m in plugin.contributions if m.kind == kind]
    return of_kind[0] if len(of_kind) == 1 else None


def check_plugin(package: str, contribution: str | None = None,
                 device: Any | None = None, operation_inputs: Any | None = None) -> list[str]:
    """The conformance kit for the plugin whose manifest is in ``package``.

    Checks the manifest, imports the factory of every contribution (or of ``contribution``
    only) through a registry as the host does, and (if given) checks ``device`` against the
    protocol of the device contribution, or runs the operation contribution on
    ``operation_inputs`` (:func:`check_operation`), created with its default settings as the
    host creates it. With several contributions of that kind, name the one meant.
    """
    import importlib.metadata as md

    try:
        plugin, problems = check_manifest(package, contribution)
    except Exception as exc:
        return [f"manifest of {package}: {type(exc).__name__}: {exc}"]
    reg = pa.PluginRegistry()
    reg.discover([md.EntryPoint(plugin.name, package, pa.ENTRY_POINT_GROUP)])
    for rec in reg.records():
        if contribution is not None and rec.id != contribution:
            continue
        try:
            reg.load(rec.id)
        except pa.PluginLoadError as exc:
            problems.append(str(exc))
    for given, kind in ((device, "device"), (operation_inputs, "operation")):
        if given is None:
            continue
        man = _target(plugin, contribution, kind)
        if man is None or man.kind != kind:
            problems.append(f"plugin {plugin.name}: name the {kind} contribution to check "
                            f"(contribution={contribution!r} is not one, or there are several)")
            continue
        if reg.get(man.id).status == "failed":
            continue
        if kind == "device":
            problems += check_device(device, man.device_type or "")
            continue
        try:
            op = reg.create(man.id)
        except (pa.PluginLoadError, pa.SettingsError) as exc:
            problems.append(f"creating the operation with default settings failed: {exc}")
            continue
        problems += check_operation(op, operation_inputs)
    return problems


def assert_plugin_conforms(package: str, contribution: str | None = None,
                           device: Any | None = None, operation_inputs: Any | None = None
                           ) -> None:
    problems = check_plugin(package, contribution, device, operation_inputs)
    assert not problems, "plugin does not conform:\n  " + "\n  ".join(problems)


# --------------------------------------------------------------------------- install test

class PackageIndexUnavailable(RuntimeError):
    """pip could not reach the package index (offline, proxy, DNS) or did not finish in time."""


_NETWORK_SIGNS = ("NewConnectionError", "Failed to establish a new connection",
                  "Temporary failure in name resolution", "Name or service not known",
                  "Network is unreachable", "Connection refused", "ConnectTimeout",
                  "ReadTimeoutError", "ProxyError", "No matching distribution found",
                  "Could not find a version that satisfies the requirement")


def _local_build_backend(python: str) -> bool:
    """Whether ``python`` can build a setuptools wheel without the index (setuptools >= 70.1
    builds wheels itself; older ones need the ``wheel`` package)."""
    code = ("import importlib.util as u, setuptools as s; v = tuple(int(x) for x in "
            "s.__version__.split('.')[:2]); raise SystemExit(0 if v >= (70, 1) or "
            "(v >= (61, 0) and u.find_spec('wheel')) else 1)")
    try:
        return subprocess.run([python, "-c", code], capture_output=True,
                              timeout=60).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        return False


def pip_install(sources: Sequence[str | os.PathLike], target: str | os.PathLike, *,
                timeout_s: float = 180.0, python: str = sys.executable,
                env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """``pip install --no-deps --target TARGET SOURCES...`` (a plugin package's install test).

    Without network when the interpreter has a setuptools that builds wheels
    (``--no-build-isolation``); otherwise pip fetches the build backend from the package
    index, with short network timeouts and at most ``timeout_s`` in all. An unreachable index
    or a run that does not finish raises :class:`PackageIndexUnavailable` with pip's reason
    (tests turn it into a skip); any other pip failure raises ``RuntimeError`` with pip's
    output.
    """
    cmd = [python, "-m", "pip", "install", "-q", "--no-deps", "--no-input",
           "--disable-pip-version-check", "--timeout", "10", "--retries", "1",
           "--target", os.fspath(target)]
    if _local_build_backend(python):
        cmd.append("--no-build-isolation")
    cmd += [os.fspath(s) for s in sources]
    run_env = dict(os.environ if env is None else env)
    run_env.setdefault("PIP_RETRIES", "1")  # also for the build-isolation child pip
    run_env["PIP_DEFAULT_TIMEOUT"] = "10"
    try:
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s,
                           env=run_env)
    except subprocess.TimeoutExpired:
        raise PackageIndexUnavailable(
            f"pip install did not finish within {timeout_s:g} s (is the package index slow "
            f"or unreachable? build isolation fetches setuptools from it)") from None
    if r.returncode != 0:
        text = r.stderr + r.stdout
        sign = next((s for s in _NETWORK_SIGNS if s in text), None)
        if sign is not None:
            lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
            why = next((ln for ln in lines if ln.startswith("ERROR:")),
                       next((ln for ln in lines if sign in ln), sign))
            raise PackageIndexUnavailable(
                "pip could not fetch the build backend (setuptools) from the package index: "
                + why[:300])
        raise RuntimeError(f"pip install failed (exit {r.returncode}):\n{text[-4000:]}")
    return r
