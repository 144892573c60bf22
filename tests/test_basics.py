import math
import subprocess
import sys

import numpy as np
import pytest
from staralign.core import readings
from staralign.core import rotations as rot


def test_cli_version_and_help(run_cli):
    # a real process: the `python -m staralign.app` entry itself
    out = subprocess.run([sys.executable, "-m", "staralign.app", "--version"],
                         capture_output=True, text=True, check=True).stdout
    assert out.startswith("staralign ")
    r = run_cli("--help")
    assert r.code == 0 and "usage: staralign" in r.out


DMS_12_34_567 = 12 + 34 / 60 + 56.7 / 3600


@pytest.mark.parametrize("text,deg", [
    ("12°34'56.7\"", DMS_12_34_567),
    ("12 34 56.7", DMS_12_34_567),
    ("  12°34'56.7\"\t", DMS_12_34_567),
    ("12 ° 34 ' 56.7 \"", DMS_12_34_567),
    ("12°34′56.7″", DMS_12_34_567),            # Unicode primes
    ("12º34’56.7”", DMS_12_34_567),            # ordinal sign, typographic quotes
    ("12˚34´56.7ʺ", DMS_12_34_567),            # ring, acute accent, modifier double prime
    ("12°34'56.7''", DMS_12_34_567),           # two apostrophes for seconds
    ("12°34'56,7\"", DMS_12_34_567),           # decimal comma
    ("12d34m56.7s", DMS_12_34_567),
    ("12 DEG 34 MIN 56.7 SEC", DMS_12_34_567),
    ("+12°34'56.7\"", DMS_12_34_567),
    ("-0°00'05\"", -5 / 3600),                 # the sign belongs to the whole angle
    ("−0°00'05\"", -5 / 3600),                 # U+2212 minus sign
    ("- 0 0 5", -5 / 3600),
    ("-12°30'", -12.5),
    ("12 34", 12 + 34 / 60),                   # unmarked numbers: degrees, minutes, seconds
    ("12°56.7\"", 12 + 56.7 / 3600),           # marked seconds, no minutes
    ("12°34.5'", 12 + 34.5 / 60),
    ("5\"", 5 / 3600),
    ("90'", 1.5),                              # a leading unit may exceed 59
    ("0°0'.5\"", 0.5 / 3600),
    ("359d59m59.9s", 359 + 59 / 60 + 59.9 / 3600),
    ("12.5", 12.5),
    ("12,5", 12.5),
    ("-1e-3", -1e-3),
])
def test_parse_dms(text, deg):
    assert rot.parse_dms(text) == pytest.approx(deg, abs=1e-12)


@pytest.mark.parametrize("bad,why", [
    ("12°61'00\"", "below 60"), ("12°34'60\"", "below 60"), ("0 0 60", "below 60"),
    ("abc", "unexpected character"), ("", "no number"), ("   ", "no number"),
    ("nan", "finite"), ("inf", "finite"), ("-Infinity", "finite"),
    ("12.5°30'", "only the last number"), ("12 34.5 10", "only the last number"),
    ("12\"34'", "minutes after seconds"), ("12°34°", "degrees after degrees"),
    ("12°-3'", "sign"), ("--5", "sign"), ("1°2'3\"N", "unexpected character 'N'"),
    ("12°34'56\"7", "more than three"), ("12 34 56 7", "more than three"),
    ("12.5.3", "separated"), ("12,34,56", "separated"), ("°5", "without a number"),
])
def test_parse_dms_rejects(bad, why):
    with pytest.raises(ValueError, match=why) as ei:
        rot.parse_dms(bad)
    assert repr(bad) in str(ei.value) or bad.strip().lower() in str(ei.value).lower()


def test_parse_dms_rejects_non_text():
    with pytest.raises(ValueError, match="text"):
        rot.parse_dms(12.5)


def test_format_dms_rounds_and_carries():
    assert rot.format_dms(DMS_12_34_567) == "12°34'56.7\""
    assert rot.format_dms(59.99999999) == "60°00'00.0\""
    assert rot.format_dms(59.99999999, 0) == "60°00'00\""
    assert rot.format_dms(59.99999999, 3) == "60°00'00.000\""
    assert rot.format_dms(59.96 / 3600) == "0°01'00.0\""          # 59.96" carries into 1'
    assert rot.format_dms(-5 / 3600) == "-0°00'05.0\""
    assert rot.format_dms(-5 / 3600, 0, signed=True) == "-0°00'05\""
    assert rot.format_dms(12.5, 2, signed=True) == "+12°30'00.00\""
    # the sign follows the rounded value: no "-0°00'00.0\"" for tiny negative angles
    assert rot.format_dms(-1e-9) == "0°00'00.0\""
    assert rot.format_dms(-0.0, signed=True) == "+0°00'00.0\""
    assert rot.format_dms(-0.04 / 3600) == "0°00'00.0\""
    assert rot.format_dms(-0.06 / 3600) == "-0°00'00.1\""
    assert rot.format_dms(float("nan")) == "nan" and rot.format_dms(-math.inf) == "-inf"
    assert rot.format_dms(1.0, np.int64(0)) == "1°00'00\""
    for bad in (-1, 1.5, "2"):
        with pytest.raises(ValueError, match="decimals"):
            rot.format_dms(1.0, bad)


def test_format_parse_round_trip():
    rng = np.random.default_rng(0)
    values = np.concatenate([rng.uniform(-400, 400, 400), rng.uniform(-1e-3, 1e-3, 200),
                             [0.0, -0.0, 59.99999999, -59.99999999, 1e-12, -1e-12]])
    for k in (0, 1, 3):
        half = 0.5 * 10.0**-k / 3600.0
        for d in values:
            for signed in (False, True):
                text = rot.format_dms(d, k, signed)
                # independent check of the printed fields
                sign, body = (text[0], text[1:]) if text[0] in "+-" else ("", text)
                dd, rest = body.split("°")
                mm, ss = rest.rstrip('"').split("'")
                assert int(mm) < 60 and float(ss) < 60
                value = int(dd) + int(mm) / 60 + float(ss) / 3600
                assert abs((-value if sign == "-" else value) - d) <= half + 1e-12
                assert rot.parse_dms(text) == pytest.approx(d, abs=half + 1e-12)


def test_unit_conversions_and_rotation_vectors():
    assert rot.arcsec_to_rad(3600.0) == pytest.approx(math.radians(1.0), rel=1e-15)
    assert rot.rad_to_arcsec(math.radians(1.0)) == pytest.approx(3600.0, rel=1e-15)
    assert np.allclose(rot.arcsec_to_rad([1.0, 2.0]) / rot.ARCSEC, [1.0, 2.0])
    assert rot.ARCMIN == pytest.approx(60 * rot.ARCSEC)
    assert rot.DEG == pytest.approx(3600 * rot.ARCSEC)
    rv = np.array([0.3, -0.2, 0.5])
    th = np.linalg.norm(rv)
    k = rot.skew(rv / th)
    rodrigues = np.eye(3) + math.sin(th) * k + (1 - math.cos(th)) * k @ k
    assert np.allclose(rot.rotvec_to_matrix(rv), rodrigues, atol=1e-15)
    assert np.allclose(rot.matrix_to_rotvec(rodrigues), rv, atol=1e-15)
    assert np.allclose(rot.skew([1, 2, 3]) @ [4, 5, 6], np.cross([1, 2, 3], [4, 5, 6]))
    c, s = math.cos(0.3), math.sin(0.3)
    assert np.allclose(rot.axis_rotation("z", 0.3), [[c, -s, 0], [s, c, 0], [0, 0, 1]])
    assert np.allclose(rot.small_angles(rot.rotvec_to_matrix([1e-5, -2e-5, 3e-5])),
                       [1e-5, -2e-5, 3e-5], atol=1e-18)


def test_orthonormal_check():
    r = rot.rotvec_to_matrix([0.1, -0.2, 0.3])
    r2, note = rot.orthonormal_check(r + 3e-7)
    assert note and "re-orthonormalised" in note
    assert np.allclose(r2 @ r2.T, np.eye(3), atol=1e-14)
    # the nearest rotation (independent: polar decomposition by scipy)
    from scipy.linalg import polar
    assert np.allclose(r2, polar(r + 3e-7)[0], atol=1e-14)
    r3, note3 = rot.orthonormal_check(r)
    assert note3 is None and np.allclose(r3, r, atol=1e-15)
    with pytest.raises(rot.RotationMatrixError, match="edge a->b.*not orthonormal"):
        rot.orthonormal_check(r + 1e-4, "edge a->b")
    with pytest.raises(rot.RotationMatrixError, match="left-handed"):
        rot.orthonormal_check(np.diag([1.0, 1.0, -1.0]))
    with pytest.raises(rot.RotationMatrixError, match="NaN"):
        rot.orthonormal_check(np.full((3, 3), np.nan))
    with pytest.raises(rot.RotationMatrixError, match="shape"):
        rot.orthonormal_check(np.eye(2))


def test_typed_matrices_within_1e6_are_accepted():
    """"Orthonormal to 1e-6" = every entry within 1e-6 of a rotation's: 6 typed decimals pass."""
    from scipy.spatial.transform import Rotation
    mats = Rotation.random(3000, random_state=5).as_matrix()
    worst = 0.0
    for m in np.round(mats, 6):
        r, note = rot.orthonormal_check(m)
        assert note is not None and np.abs(r - m).max() <= 1e-6
        worst = max(worst, np.abs(m @ m.T - np.eye(3)).max())
    assert worst > 1e-6  # so a tolerance on |M M^T - I| would have refused some of them
    # a uniform scale 1 + 9e-7: |M M^T - I| = 1.8e-6 but each entry is 9e-7 off: accepted
    r, note = rot.orthonormal_check(np.eye(3) * (1 + 9e-7))
    assert note and np.allclose(r, np.eye(3), atol=1e-15)
    # scaled by 1 + 3e-6: some entry (the largest is >= 1/sqrt(3)) moves by more than 1e-6
    for m in (np.eye(3) * (1 + 1.2e-6), mats[0] * (1 + 3e-6)):
        with pytest.raises(rot.RotationMatrixError, match="more than the 1e-06 accepted"):
            rot.orthonormal_check(m)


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


def test_chi2_sf_matches_scipy_stats():
    from scipy.stats import chi2
    from staralign.core.stats import chi2_sf

    for x, k in [(0.1, 1), (3.0, 3), (10.0, 3), (50.0, 28), (1e3, 5)]:
        assert chi2_sf(x, k) == pytest.approx(chi2.sf(x, k), rel=1e-12, abs=1e-300)
    assert chi2_sf(float("inf"), 3) == 0.0
    assert math.isnan(chi2_sf(1.0, 0))


def test_engine_import_leaves_scipy_stats_alone():
    code = ("import sys, staralign.core.procedures, staralign.core.stage2, "
            "staralign.core.solver, staralign.core.frames\n"
            "assert 'scipy.stats' not in sys.modules, 'scipy.stats imported at start-up'")
    subprocess.run([sys.executable, "-c", code], check=True)
