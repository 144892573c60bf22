"""Helpers shared by the stand tests (not a test module): a procedure step answered by the
in-process virtual stand, and the virtual stand served on ptys."""
from __future__ import annotations

import json
import pathlib


def taker(stand, rng):
    """Answer a procedure step with what the virtual stand's devices would report
    (``rng=None``: noise-free)."""
    def take(step):
        c = step.circle
        if step.kind == "sighting":
            hz, v = stand.read_sighting(step.theodolite, step.target, c, rng)
        elif step.kind == "autocollimation":
            hz, v = stand.read_autocollimation(step.theodolite, step.frame, step.face, c, rng)
        else:
            s = stand.projected_direction(step.theodolite, *step.setting, c)
            hz, v = stand.theodolite_reading(step.theodolite,
                                             stand.to_theodolite(step.theodolite, s), c, rng)
            u = stand.tracker_report(step.instrument, s, rng)
        d = dict(step.spec(), hz_deg=float(hz), v_deg=float(v))
        if step.kind == "star":
            d["vector"] = [float(x) for x in u]
        return d
    return take


class PtyStand:
    """The virtual stand of ``seed`` served on ptys in this process (``sim/stand_server.py``),
    driven through the real GeoCOM and STL/1 drivers: ``served``, its stand ``profile`` (a
    dict) and its ``truth`` document (``M[to <- from]``, theodolites, frames)."""

    def __init__(self, seed: int):
        from staralign.sim import stand_server

        self.served = stand_server.serve_stand(seed, "pty")
        self.profile = stand_server.stand_profile(self.served)
        self.truth = stand_server.truth_document(self.served.shared)

    def write(self, path, doc: dict | None = None) -> pathlib.Path:
        """``doc`` (default: the profile) written as JSON to ``path``."""
        path = pathlib.Path(path)
        path.write_text(json.dumps(self.profile if doc is None else doc, indent=1),
                        encoding="utf-8")
        return path

    def stop(self) -> None:
        self.served.stop()
