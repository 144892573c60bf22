"""Factories of the ``sim-theodolite`` and ``sim-star-tracker`` plugins.

Both return the *real* drivers (``leica-geocom``, ``serial-star-tracker``) connected to the
simulators, so the whole driver stack (framing, transaction ids, timeouts) is exercised.
"""
from __future__ import annotations

import threading

from ..leica_geocom.driver import LeicaGeoCOMTheodolite
from ..serial_star_tracker.driver import SerialStarTracker
from .servers import SimDevices, start_sim_devices

_shared: SimDevices | None = None
_lock = threading.Lock()


def shared_sim() -> SimDevices:
    """The process-wide coupled simulators (started on first use, stopped at exit)."""
    global _shared
    with _lock:
        if _shared is None:
            import atexit

            _shared = start_sim_devices()
            atexit.register(_shared.stop)
        return _shared


def sim_theodolite(port: str | None = None, baud: int = 19200,
                   timeout_s: float = 2.0) -> LeicaGeoCOMTheodolite:
    return LeicaGeoCOMTheodolite(port=port or shared_sim().theodolite.url, baud=baud,
                                 timeout_s=timeout_s)


def sim_star_tracker(port: str | None = None, baud: int = 115200,
                     timeout_s: float = 2.0) -> SerialStarTracker:
    cam = shared_sim().stand.camera if not port else None
    kw = {} if cam is None else {"focal_mm": cam.focal_mm, "pitch_um": cam.pitch_um,
                                 "width_px": cam.width_px, "height_px": cam.height_px}
    return SerialStarTracker(port=port or shared_sim().star_tracker.url, baud=baud,
                             timeout_s=timeout_s, **kw)
