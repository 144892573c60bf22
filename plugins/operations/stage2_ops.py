"""The Stage II operation plugin (``stage2``) over :mod:`staralign.core.stage2`.

Stage II links the installed instruments to each other and to the body (the paper's
Stage II): variant 1 (after mounting) autocollimates the instruments' cubes and the spacecraft cube,
variant 2 (before mounting) measures seat simulators' cubes; both are ordinary stand sessions
solved by the session solver. This plugin takes those sessions (and the Stage I sessions or
results of the instruments) and returns every instrument's ``M[body <- int]`` by the cube path
and by the mount path with the chi-square test of their difference, and the Stage II
transitions ``M[body <- cube]``, ``M[body <- mount]``, ``M[cube2 <- cube1]``,
``M[mount2 <- mount1]``, ``M[int2 <- int1]`` (:func:`staralign.core.stage2.chains`).

It takes no stand readings of its own (``plan()`` is empty). Without
:mod:`staralign.core.stage2` the plugin fails to load with the reason "Stage II procedure not
available" and its traceback (listed as failed by ``staralign plugins``), never silently.
``run(inputs)`` keys:

* ``stage1``: Stage I sessions (:class:`obsfile.Session`, observation documents or paths);
* ``stage2``: Stage II sessions (same forms: variant 1, variant 2 and the simulators'
  calibration sessions);
* ``files``: paths of any input :func:`staralign.core.stage2.groups_from_file` reads
  (observation files, ``staralign.stage1-results``, link networks, FrameGraph snapshots);
* ``network``: a ready :class:`staralign.core.stage2.Network`;
* ``graph``: a FrameGraph to add the *measured* links to.

The measured links go into ``report["graph"]`` (kind ``measured``, one edge per link with its
own covariance block: correlations inside a link group are kept by the chains computed here,
not by the graph); the chains and transitions, which are products of those links, go into
``report["derived_graph"]`` (kind ``derived``) and into ``matrices`` as
``"body<-st1.internal#cube"`` / ``#mount`` and ``"st2.cube<-st1.cube"`` etc.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from staralign.core import obsfile
from staralign.core import stage2 as s2
from staralign.core.frames import FrameGraph
from staralign.core.pluginapi import OperationResult

from .base import (
    NoReadings,
    OperationError,
    init_settings,
    load_manifest,
    matrix_key,
)

PLUGIN_ID = "stage2"


def _session(x: Any, where: str) -> obsfile.Session:
    if isinstance(x, obsfile.Session):
        return x
    if isinstance(x, Mapping):
        return obsfile.from_dict(dict(x), where)
    if isinstance(x, (str, os.PathLike)):
        return obsfile.load(x)
    raise OperationError(f"stage2: {where} must be a Session, an observation document or a "
                         f"path, got {type(x).__name__}")


class JointCalibration(NoReadings):
    stage = "II"
    no_readings = ("Stage II takes no readings of its own: its sessions are stand sessions "
                   "(variant 1 / 2); call run({'stage1': [...], 'stage2': [...]})")

    def __init__(self, settings: Mapping[str, Any]):
        self.manifest = load_manifest(PLUGIN_ID)
        self.settings = init_settings(self.manifest, settings)

    def network(self, inputs: Mapping[str, Any]) -> tuple[s2.Network, list[str]]:
        iface = (float(self.settings.get("interface_direction_arcsec", 0.0)),
                 float(self.settings.get("interface_roll_arcsec", 0.0)))
        notes: list[str] = []
        net = inputs.get("network")
        if net is not None and not isinstance(net, s2.Network):
            raise OperationError("stage2: 'network' must be a staralign.core.stage2.Network")
        net = net if net is not None else s2.Network()
        if inputs.get("files"):
            fnet, fnotes = s2.network_from_files(list(inputs["files"]), iface)
            for g in fnet.groups:
                net.add(g)
            notes += fnotes
        st1 = [_session(x, f"stage1[{k}]") for k, x in enumerate(inputs.get("stage1") or [])]
        st2 = [_session(x, f"stage2[{k}]") for k, x in enumerate(inputs.get("stage2") or [])]
        if st1 or st2:
            snet = s2.network_from_sessions(st1, st2, iface)
            for g in snet.groups:
                net.add(g)
            notes.append(f"{len(st1)} Stage I and {len(st2)} Stage II session(s) solved")
        if not net.groups:
            raise OperationError("stage2: no inputs (give stage1 / stage2 sessions, files or "
                                 "a network)")
        return net, notes

    def run(self, inputs: Mapping[str, Any]) -> OperationResult:
        inputs = dict(inputs)
        unknown = set(inputs) - {"stage1", "stage2", "files", "network", "graph"}
        if unknown:
            raise OperationError(f"stage2: unknown inputs {sorted(unknown)}")
        try:
            net, notes = self.network(inputs)
            rep = s2.chains(net, body=self.settings.get("body", s2.BODY))
        except (s2.Stage2Error, obsfile.ObservationFileError) as exc:
            raise OperationError(f"stage2: {exc}") from exc
        prov0 = {"plugin": self.manifest.id, "plugin_version": self.manifest.version,
                 "stage": "II"}
        graph = inputs.get("graph")
        graph = FrameGraph() if graph is None else graph
        edges = []
        for g in net.groups:
            for lk in g.links:
                t = lk.transition
                e = graph.add_transition(t.src, t.dst, t.matrix, cov=t.cov, axes=t.axes,
                                         provenance={**prov0, "kind": "measured",
                                                     "group": g.name, "group_kind": g.kind,
                                                     "transition": f"{lk.dst}<-{lk.src}"})
                edges.append(e.id)
        derived = FrameGraph()
        matrices: dict[str, Any] = {}
        covs: dict[str, Any] = {}
        warnings: list[str] = []
        for ch in rep.chains:
            for tag, pr in (("cube", ch.cube), ("mount", ch.mount)):
                if pr is None:
                    continue
                t = pr.transition
                key = matrix_key(t.dst, t.src, tag)
                matrices[key] = t.matrix.tolist()
                covs[key] = t.cov_src.tolist()
                derived.add_transition(t.src, t.dst, t.matrix, cov=t.cov, axes=t.axes,
                                       provenance={**prov0, "kind": "derived", "path": pr.path,
                                                   "transition": key})
            if ch.consistent is False:
                warnings.append(f"{ch.instrument}: M[body <- int] by the cube and the mount "
                                f"path disagree (chi2 {ch.chi2:.1f}, 3 dof, p = "
                                f"{ch.p_value:.2g})")
        for b in rep.links:
            tag = b.name.split(" via ", 1)[1] if " via " in b.name else None
            t = b.transition
            key = matrix_key(t.dst, t.src, tag)
            matrices[key] = t.matrix.tolist()
            covs[key] = t.cov_src.tolist()
            derived.add_transition(t.src, t.dst, t.matrix, cov=t.cov, axes=t.axes,
                                   provenance={**prov0, "kind": "derived", "path": b.path,
                                               "transition": b.name})
        report = {"operation": self.manifest.id, "stage": "II", "chains": rep.to_dict(),
                  "notes": notes + list(rep.notes), "graph": graph, "edges": edges,
                  "derived_graph": derived, "network": net, "chain_report": rep}
        return OperationResult(matrices, covs, report, tuple(warnings) + tuple(rep.notes))


def stage2(**settings) -> JointCalibration:
    return JointCalibration(settings)
