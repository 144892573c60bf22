"""What every GUI test shares: each one is marked ``gui``, and skipped without pytest-qt or
without an X server (pytest-xvfb starts Xvfb when installed).

The X server is checked when the tests are collected, not when this file is imported: run as
``pytest tests/gui`` this file is read before pytest-xvfb has set ``DISPLAY``.
"""
from __future__ import annotations

import importlib.util
import os
import pathlib

import pytest

HERE = pathlib.Path(__file__).parent


def _why_not() -> str | None:
    if importlib.util.find_spec("pytestqt") is None:
        return "needs pytest-qt (the 'test' extra)"
    if not os.environ.get("DISPLAY"):
        return "needs an X server (pytest-xvfb starts Xvfb when installed)"
    return None


@pytest.hookimpl(tryfirst=True)  # before -m selects on the marker
def pytest_collection_modifyitems(config, items):
    why = _why_not()
    for item in items:
        if HERE in item.path.parents:
            item.add_marker(pytest.mark.gui)
            if why:
                item.add_marker(pytest.mark.skip(reason=why))
