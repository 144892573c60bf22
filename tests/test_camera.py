"""Tests of core.camera: conventions, distortion inverse, round trips, dict I/O."""
import math

import numpy as np
import pytest
from scipy.optimize import brentq
from staralign.core.camera import CameraModel, CameraModelError, from_dict

DICT = {"focal_length_mm": 50.0, "principal_point_px": [511.3, 520.7], "pixel_pitch_um": 5.5,
        "distortion": {"k1": -0.8, "k2": 0.5, "k3": -0.2, "radius": "normalised"},
        "image_size_px": [1024, 1024], "vendor_serial": "BOKZ-007"}


@pytest.fixture
def cam():
    return from_dict(DICT)


def test_principal_point_is_boresight_and_image_is_inverted():
    c = CameraModel(50.0, (512.0, 512.0), 5.5)
    assert np.allclose(c.pixel_to_vector([512.0, 512.0]), [0, 0, 1])
    u = c.pixel_to_vector([612.0, 512.0])           # image to +x of the principal point
    assert u[0] < 0 and abs(u[1]) < 1e-15           # ... the star lies toward -X
    # angle off boresight = atan(rho / f), independent pinhole computation
    assert math.acos(u[2]) == pytest.approx(math.atan(100 * 5.5e-3 / 50.0), rel=1e-12)
    assert np.allclose(c.vector_to_pixel(u), [612.0, 512.0], atol=1e-9)


def test_distortion_against_independent_root(cam):
    rho_d = 2.3  # mm observed
    g = lambda rho: rho * (1 - 0.8 * (rho / 50) ** 2 + 0.5 * (rho / 50) ** 4  # noqa: E731
                           - 0.2 * (rho / 50) ** 6) - rho_d
    ref = brentq(g, 0.0, 10.0, xtol=1e-15)
    assert cam.undistort_radius(rho_d) == pytest.approx(ref, abs=1e-13)
    assert cam.distort_radius(ref) == pytest.approx(rho_d, abs=1e-13)


def test_round_trip_pixels_whole_detector(cam):
    g = np.linspace(0.0, 1023.0, 41)
    xy = np.array([(x, y) for x in g for y in g])
    back = cam.vector_to_pixel(cam.pixel_to_vector(xy))
    assert np.max(np.abs(back - xy)) < 1e-6
    # and the distortion is not negligible (so the inverse is exercised)
    ideal = CameraModel(cam.focal_length_mm, cam.principal_point_px, cam.pixel_pitch_um)
    assert np.max(np.abs(ideal.vector_to_pixel(cam.pixel_to_vector(xy)) - xy)) > 0.5


def test_round_trip_vectors(cam):
    rng = np.random.default_rng(0)
    v = np.column_stack([rng.uniform(-0.08, 0.08, (200, 2)), np.ones(200)])
    v /= np.linalg.norm(v, axis=1)[:, None]
    assert np.max(np.abs(cam.pixel_to_vector(cam.vector_to_pixel(v)) - v)) < 1e-12
    assert cam.vector_to_pixel(v[0]).shape == (2,)


def test_metric_radius_option():
    c_norm = CameraModel(40.0, (0.0, 0.0), 10.0, k1=-0.5, radius="normalised")
    c_mm = CameraModel(40.0, (0.0, 0.0), 10.0, k1=-0.5 / 40.0 ** 2, radius="mm")
    xy = np.array([[300.0, -200.0], [10.0, 5.0]])
    assert np.allclose(c_norm.pixel_to_vector(xy), c_mm.pixel_to_vector(xy), atol=1e-14)


def test_dict_round_trip_and_errors(cam):
    d = cam.to_dict()
    assert d["vendor_serial"] == "BOKZ-007"
    assert from_dict(d) == cam
    assert d["distortion"] == DICT["distortion"]
    bad = dict(DICT, focal_length_mm=-1)
    with pytest.raises(CameraModelError, match="camera.focal_length_mm"):
        from_dict(bad)
    with pytest.raises(CameraModelError, match="principal_point_px"):
        from_dict({k: v for k, v in DICT.items() if k != "principal_point_px"})
    with pytest.raises(CameraModelError, match="unknown key"):
        from_dict(dict(DICT, distortion={"k1": 0.1, "p1": 0.0}))
    with pytest.raises(CameraModelError, match="instruments\\[0\\].camera.pixel_pitch_um"):
        CameraModel.from_dict(dict(DICT, pixel_pitch_um="5.5"), "instruments[0].camera")


def test_refuses_star_behind_lens_and_noninvertible(cam):
    with pytest.raises(ValueError, match="behind"):
        cam.vector_to_pixel([0.0, 0.0, -1.0])
    strong = CameraModel(10.0, (0.0, 0.0), 10.0, k1=-2.0)
    with pytest.raises(CameraModelError, match="not invertible"):
        strong.pixel_to_vector([700.0, 0.0])
