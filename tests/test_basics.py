import math
import subprocess
import sys

import numpy as np
import pytest
from staralign.core import readings
from staralign.core import rotations as rot


def test_cli_version_and_help():
    out = subprocess.run([sys.executable, "-m", "staralign", "--version"],
                         capture_output=True, text=True, check=True).stdout
    assert out.startswith("staralign ")
    out = subprocess.run([sys.executable, "-m", "staralign", "--help"],
                         capture_output=True, text=True, check=True).stdout
    assert "usage: staralign" in out


def test_core_imports_no_qt():
    code = "\n".join([
        "import sys, pkgutil, importlib, staralign.core as c",
        "for m in pkgutil.iter_modules(c.__path__):",
        "    importlib.import_module('staralign.core.' + m.name)",
        "qt = ('PySide6', 'pyqtgraph', 'pyvistaqt', 'shiboken6')",
        "bad = [m for m in sys.modules if m.split('.')[0] in qt]",
        "assert not bad, bad",
    ])
    subprocess.run([sys.executable, "-c", code], check=True)


@pytest.mark.parametrize("text,deg", [
    ("12°34'56.7\"", 12 + 34 / 60 + 56.7 / 3600),
    ("12 34 56.7", 12 + 34 / 60 + 56.7 / 3600),
    ("-0°00'05\"", -5 / 3600),
    ("359d59m59.9s", 359 + 59 / 60 + 59.9 / 3600),
    ("12.5", 12.5),
])
def test_parse_dms(text, deg):
    assert rot.parse_dms(text) == pytest.approx(deg, abs=1e-12)


@pytest.mark.parametrize("bad", ["12°61'00\"", "abc", "12°34'60\"", ""])
def test_parse_dms_rejects(bad):
    with pytest.raises(ValueError):
        rot.parse_dms(bad)


def test_format_dms_rounds_and_carries():
    assert rot.format_dms(12 + 34 / 60 + 56.7 / 3600) == "12°34'56.7\""
    assert rot.format_dms(59.99999999) == "60°00'00.0\""
    assert rot.format_dms(-5 / 3600) == "-0°00'05.0\""
    for d in np.linspace(-400, 400, 37):
        assert rot.parse_dms(rot.format_dms(d, 3)) == pytest.approx(d, abs=1e-6)


def test_orthonormal_check():
    r = rot.rotvec_to_matrix([0.1, -0.2, 0.3])
    r2, note = rot.orthonormal_check(r + 3e-7)
    assert note and "re-orthonormalised" in note
    assert np.allclose(r2 @ r2.T, np.eye(3), atol=1e-14)
    with pytest.raises(rot.RotationMatrixError, match="not orthonormal"):
        rot.orthonormal_check(r + 1e-4, "edge a->b")
    with pytest.raises(rot.RotationMatrixError, match="left-handed"):
        rot.orthonormal_check(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(rot.RotationMatrixError, match="NaN"):
        rot.orthonormal_check(np.full((3, 3), np.nan))


def test_line_of_sight_conventions():
    # Hz=0, V=90: along +x; Hz=90 (clockwise from above): toward -y; V=0: up
    assert np.allclose(readings.line_of_sight(0, 90), [1, 0, 0])
    assert np.allclose(readings.line_of_sight(90, 90), [0, -1, 0], atol=1e-15)
    assert np.allclose(readings.line_of_sight(0, 0), [0, 0, 1])
    # face II of the same pointing gives the same line of sight
    s1 = readings.line_of_sight(33.3, 80.0, "I")
    s2 = readings.line_of_sight(213.3, 280.0, "II")
    assert np.allclose(s1, s2)
    hz, v = readings.reading_from_los(s1, "II")
    assert hz == pytest.approx(213.3) and v == pytest.approx(280.0)


def test_direction_roll():
    dr = rot.direction_roll(np.array([3.0, 4.0, 10.0]) * rot.ARCSEC)
    assert dr.direction / rot.ARCSEC == pytest.approx(math.sqrt(12.5))
    assert dr.roll / rot.ARCSEC == pytest.approx(10.0)
