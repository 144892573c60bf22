"""argparse ``type=`` helpers shared by the sub-commands: a bad value is a usage error
(argparse prints ``usage`` and ``argument --x: ...`` on stderr and exits with 2) instead of a
traceback from deep inside numpy."""
from __future__ import annotations

import argparse
import math


def seed(text: str) -> int:
    """A random seed: an integer >= 0 (numpy's SeedSequence refuses negative ones)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"a seed must be a whole number >= 0, got {v}")
    return v


def finite_float(text: str) -> float:
    """A finite real number (no nan / inf)."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return v


def nonneg_float(text: str) -> float:
    """A finite real number >= 0."""
    v = finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"must not be negative, got {text!r}")
    return v


def positive_float(text: str) -> float:
    """A finite real number > 0."""
    v = finite_float(text)
    if v <= 0:
        raise argparse.ArgumentTypeError(f"must be positive, got {text!r}")
    return v


def scan_points(text: str) -> int:
    """A number of crosshair scan points in :data:`staralign.core.scanplan.SCAN_POINTS`."""
    from staralign.core import scanplan

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    try:
        return scanplan.check_points(v)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
