"""Tests of the Example operation plugin: the conformance kit and independent checks."""
import numpy as np
import pytest
from example_operation.operation import ExampleOperation
from staralign.core.rotations import ARCSEC, rotvec_to_matrix
from staralign.plugins.testing import assert_plugin_conforms

PACKAGE, PLUGIN_ID = "example_operation", "example-operation"
M_TRUE = rotvec_to_matrix([0.3, -1.2, 0.7])


def estimates(deltas_arcsec):
    return [M_TRUE @ rotvec_to_matrix(np.asarray(d) * ARCSEC) for d in deltas_arcsec]


def test_plugin_conforms():
    inputs = {"estimates": estimates([(5, 0, 0), (-5, 0, 0), (0, 3, -2)])}
    assert_plugin_conforms(PACKAGE, PLUGIN_ID, operation_inputs=inputs)


def test_symmetric_errors_give_the_truth_and_their_scatter():
    d = np.array([(10, -4, 2), (-10, 4, -2), (0, 6, 8), (0, -6, -8)], dtype=float)
    res = ExampleOperation(key="cube<-int").run({"estimates": estimates(d)})
    m = np.array(res.matrices["cube<-int"])
    assert np.abs(m - M_TRUE).max() < 1e-14
    expected = np.cov((d * ARCSEC).T) / len(d)  # independent: numpy's sample covariance
    assert np.allclose(res.covariances["cube<-int"], expected, rtol=1e-6, atol=0)


def test_random_errors_shrink_with_the_number_of_estimates():
    rng = np.random.default_rng(7)
    sigma, n = 5.0, 400
    res = ExampleOperation().run({"estimates": estimates(rng.normal(0, sigma, (n, 3)))})
    m = np.array(res.matrices["dst<-src"])
    err = np.linalg.norm(rotvec_to_matrix(np.zeros(3)) - M_TRUE.T @ m) / ARCSEC
    assert err < 4 * sigma / np.sqrt(n) * np.sqrt(2)
    assert res.report["sigma_mean_arcsec"] == pytest.approx([sigma / np.sqrt(n)] * 3, rel=0.2)


@pytest.mark.parametrize("inputs,text", [
    ({}, "need 'estimates'"),
    ({"estimates": [np.eye(3)]}, "at least 2"),
    ({"estimates": [np.eye(3), np.diag([1, 1, -1])]}, "estimate 1"),
])
def test_bad_inputs_are_refused(inputs, text):
    with pytest.raises(ValueError, match=text):
        ExampleOperation().run(inputs)
