"""What every bench prints about the conditions it ran in: the BLAS/OpenMP thread settings, the
machine's load average, and at the end its own wall and CPU time.

    import benchenv                       # beside the bench scripts (tests/bench/)
    run = benchenv.start("bench_x")       # before numpy loads: limits BLAS threads as the
    ...                                   # entry points do (core/blas.py), prints the header
    run.finish()                          # threads as the loaded libraries report them, times

Not a bench itself (``run_all.py`` runs only ``bench_*.py``).
"""
from __future__ import annotations

import os
import platform
import resource
import time

from staralign.core import blas


def load() -> str:
    """The 1, 5 and 15 minute load averages."""
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


def cpu_seconds() -> float:
    """User + system time of this process and of its children that have ended."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


def loaded_pools() -> str:
    """The thread pools of the BLAS/OpenMP libraries loaded in this process (threadpoolctl)."""
    from threadpoolctl import threadpool_info

    pools = sorted(f"{p.get('internal_api')} {p.get('version') or ''}".rstrip()
                   + f": {p['num_threads']} thread{'s' if p['num_threads'] != 1 else ''}"
                   for p in threadpool_info())
    return "; ".join(pools) or "no BLAS/OpenMP library loaded"


class Run:
    def __init__(self, name: str):
        self.name = name
        self.load0 = os.getloadavg()[0]
        self.wall0 = time.perf_counter()
        self.cpu0 = cpu_seconds()

    def finish(self) -> None:
        wall = time.perf_counter() - self.wall0
        cpu = cpu_seconds() - self.cpu0
        print(f"\n{self.name}: thread pools loaded: {loaded_pools()}")
        print(f"{self.name}: wall {wall:.1f} s, CPU {cpu:.1f} s (this process and its ended "
              f"children), load average {self.load0:.2f} -> {os.getloadavg()[0]:.2f}",
              flush=True)


def start(name: str, limit: bool = True) -> Run:
    """Print the bench's conditions and start its clocks. ``limit``: one BLAS thread unless
    the environment says otherwise, as ``staralign`` and the Qt shell set it (call this before
    numpy is imported for the limit to hold without threadpoolctl)."""
    if limit:
        blas.limit_threads()
    print(f"{name}: python {platform.python_version()}, {os.cpu_count()} cores, load average "
          f"{load()}; {blas.describe()}", flush=True)
    return Run(name)
