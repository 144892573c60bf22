"""The Stage III operation plugin (``stage3``): flight calibration over
:mod:`staralign.core.flight`.

It takes no stand readings (``plan()`` is empty): its observations are a flight record of
simultaneous star-tracker attitudes ``M[int <- inertial]`` (and optionally gyro rates), the
``staralign-flight v1`` CSV. ``run(inputs)`` keys (one of the first three):

* ``csv``: path of the flight CSV; ``text``: its text; ``data``: a parsed
  :class:`staralign.core.flight.FlightData`;
* ``graph``: a FrameGraph to add the transitions to (default: a new one).

Every tracker is estimated against the reference tracker, ``M[int_k <- int_ref]``
(:func:`staralign.core.flight.estimate_relative`: SO(3) mean, covariance from the residuals
with their effective sample size), and every gyro against the reference tracker
(:func:`~staralign.core.flight.link_gyro`). Frames are named ``<instrument><frame_suffix>``
(``st1.internal`` by default). Covariances in the result are in src axes (the flight module
gives them in dst axes; ``C_src = M^T C_dst M``).
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from staralign.core import flight as fl
from staralign.core.frames import FrameGraph
from staralign.core.pluginapi import OperationResult
from staralign.core.rotations import ARCSEC

from .base import NoReadings, OperationError, init_settings, load_manifest, matrix_key

PLUGIN_ID = "stage3"


class FlightCalibration(NoReadings):
    stage = "III"
    no_readings = ("flight calibration takes no stand readings: call run({'csv': path}) "
                   "(or 'text' / 'data') with the flight record")

    def __init__(self, settings: Mapping[str, Any]):
        self.manifest = load_manifest(PLUGIN_ID)
        self.settings = init_settings(self.manifest, settings)

    def _data(self, inputs: Mapping[str, Any]) -> fl.FlightData:
        given = [k for k in ("csv", "text", "data") if inputs.get(k) is not None]
        if len(given) != 1:
            raise OperationError("stage3: give exactly one of 'csv' (path), 'text' or 'data' "
                                 f"(got {given or 'none'})")
        opts = {k: self.settings[k] for k in ("quat_order", "time_unit") if k in self.settings}
        try:
            if given[0] == "csv":
                return fl.read_flight_csv(inputs["csv"], **opts)
            if given[0] == "text":
                return fl.parse_flight_csv(str(inputs["text"]), **opts)
        except fl.FlightFormatError as exc:
            raise OperationError(f"stage3: {exc}") from exc
        d = inputs["data"]
        if not isinstance(d, fl.FlightData):
            raise OperationError(f"stage3: 'data' must be FlightData, got {type(d).__name__}")
        return d

    def run(self, inputs: Mapping[str, Any]) -> OperationResult:
        inputs = dict(inputs)
        unknown = set(inputs) - {"csv", "text", "data", "graph"}
        if unknown:
            raise OperationError(f"stage3: unknown inputs {sorted(unknown)}")
        data = self._data(inputs)
        suffix = self.settings.get("frame_suffix", ".internal")
        max_gap = self.settings.get("max_gap_s")
        try:
            al = fl.align(data, self.settings.get("reference"), max_gap)
        except fl.FlightDataError as exc:
            raise OperationError(f"stage3: {exc}") from exc
        ref = al.reference
        estimates: list[tuple[str, fl.Estimate]] = []
        warnings: list[str] = []
        for name in data.trackers:
            if name != ref:
                estimates.append(("tracker", fl.estimate_relative(al, ref, name)))
        if self.settings.get("gyros", True):
            for g in data.gyros:
                try:
                    estimates.append(("gyro", fl.link_gyro(data, g, ref, max_gap)))
                except fl.FlightDataError as exc:
                    warnings.append(f"gyro {g}: not linked: {exc}")
        graph = inputs.get("graph")
        graph = FrameGraph() if graph is None else graph
        truth = data.truth or {}
        matrices: dict[str, Any] = {}
        covs: dict[str, Any] = {}
        rows, edges = [], []
        for what, e in estimates:
            src, dst = e.src + suffix, e.dst + suffix
            key = matrix_key(dst, src)
            c_src = e.transition.cov_src
            matrices[key] = e.matrix.tolist()
            covs[key] = c_src.tolist()
            prov = {"plugin": self.manifest.id, "plugin_version": self.manifest.version,
                    "stage": "III", "kind": "measured", "transition": f"{e.dst}<-{e.src}",
                    "method": "estimate_relative" if what == "tracker" else "link_gyro",
                    "source": data.source, "n": int(e.n),
                    "n_eff": [float(x) for x in e.n_eff], "reference": ref}
            edge = graph.add_transition(src, dst, e.matrix, cov=e.cov, axes=dst,
                                        provenance=prov)
            edges.append(edge.id)
            row = {"key": key, "kind": what, "src": src, "dst": dst, "n": int(e.n),
                   "n_eff": [float(x) for x in e.n_eff], "tau": [float(x) for x in e.tau],
                   "sigma_dst_arcsec": [float(x) for x in e.sigma / ARCSEC],
                   "naive_sigma_arcsec": [float(x) for x in e.naive_sigma / ARCSEC],
                   "residual_sigma_arcsec": [float(x) for x in e.residual_sigma / ARCSEC]}
            if what == "gyro":
                row["bias_arcsec_s"] = [float(x) for x in e.extras["bias"] / ARCSEC]
            t = truth.get(f"M[{e.dst} <- {e.src}]")
            if t is not None:
                err = e.error_vs(np.asarray(t))
                row["truth_error_arcsec"] = [float(x) for x in err / ARCSEC]
                row["nees"] = e.nees(np.asarray(t))
            rows.append(row)
        report = {"operation": self.manifest.id, "stage": "III", "reference": ref,
                  "source": data.source, "n_common": int(len(al.t)),
                  "outside_common_span": int(al.outside),
                  "rejected_for_gaps": dict(al.rejected), "segments": len(al.segments),
                  "transitions": rows, "graph": graph, "edges": edges}
        if any(al.rejected.values()):
            warnings.append("samples rejected for gaps: " + ", ".join(
                f"{k} {v}" for k, v in al.rejected.items() if v))
        return OperationResult(matrices, covs, report, tuple(warnings))


def stage3(**settings) -> FlightCalibration:
    return FlightCalibration(settings)
