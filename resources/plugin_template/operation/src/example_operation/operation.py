"""Example operation: the mean of repeated estimates of one transition matrix.

Replace the computation by your procedure; keep the contract
(:class:`staralign.core.pluginapi.Operation`):

* the factory (the manifest's ``factory``) is called with the validated settings as keyword
  arguments and returns an object with ``run(inputs: Mapping) -> OperationResult``;
* ``run`` may take long: the host calls it from a worker thread, never the GUI thread; it must
  not import Qt and must not keep state between calls that another thread could see half-made;
* results: ``matrices["dst<-src"]`` is ``M[dst <- src]`` as 3x3 nested lists, and every matrix
  has ``covariances["dst<-src"]``, the 3x3 covariance (rad^2) of its small-rotation error in
  *src* axes (``M_true = M @ exp([d]x)``);
* bad inputs raise ``ValueError`` with a sentence saying what is wrong.
"""
from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from staralign.core.pluginapi import OperationResult
from staralign.core.rotations import ARCSEC, matrix_to_rotvec, orthonormal_check


class ExampleOperation:
    def __init__(self, key: str = "dst<-src", min_estimates: int = 2):
        if "<-" not in key:
            raise ValueError(f"key must look like 'dst<-src', got {key!r}")
        self.key = key
        self.min_estimates = min_estimates

    def run(self, inputs: Mapping[str, Any]) -> OperationResult:
        raw = inputs.get("estimates")
        if raw is None:
            raise ValueError("inputs need 'estimates': a list of 3x3 matrices M[dst <- src]")
        ms = [orthonormal_check(m, f"estimate {i}")[0] for i, m in enumerate(raw)]
        n = len(ms)
        if n < self.min_estimates:
            raise ValueError(f"need at least {self.min_estimates} estimates, got {n}")
        # chordal L2 mean: the rotation nearest to the arithmetic mean of the matrices
        u, _, vt = np.linalg.svd(np.mean(ms, axis=0))
        mean = u @ np.diag([1.0, 1.0, np.linalg.det(u @ vt)]) @ vt
        # residuals in src axes: M_i = mean @ exp([d_i]x)
        d = np.array([matrix_to_rotvec(mean.T @ m) for m in ms])
        scatter = d.T @ d / (n - 1)  # covariance of one estimate
        cov = scatter / n  # covariance of the mean
        return OperationResult(
            matrices={self.key: mean.tolist()},
            covariances={self.key: cov.tolist()},
            report={"n": n,
                    "rms_arcsec": (np.sqrt(np.mean(d**2, axis=0)) / ARCSEC).tolist(),
                    "sigma_mean_arcsec": (np.sqrt(np.diag(cov)) / ARCSEC).tolist()})
