"""Small statistics helpers shared by the engine (imported lazily: ``scipy.stats`` alone costs
close to a second at start-up, ``scipy.special`` a fraction of it; ``statistics`` imports
``fractions`` and ``decimal``, about 5 % of ``staralign solve``: issue 17)."""
from __future__ import annotations

import math

#: :func:`chi2_sf` sums the closed form itself for whole dof up to this and x / 2 below
#: _SERIES_MAX_HALF_X (every term positive: relative error ~ dof * 1e-16), else asks scipy
_SERIES_MAX_DOF = 200
_SERIES_MAX_HALF_X = 700.0  # exp(-x / 2) stays a normal double


def chi2_sf(x: float, dof: int | float) -> float:
    """Survival function (p-value) of the chi-square distribution: P(X > x) for ``dof``."""
    if not dof > 0:
        return float("nan")
    if math.isinf(x):
        return 0.0
    if x <= 0.0:
        return 1.0
    k = int(dof)
    half = 0.5 * x
    if k == dof and k <= _SERIES_MAX_DOF and half < _SERIES_MAX_HALF_X:
        # Q(k + 2) = Q(k) + (x/2)^(k/2) exp(-x/2) / Gamma(k/2 + 1), Q(1) = erfc(sqrt(x/2)),
        # Q(2) = exp(-x/2)
        if k % 2 == 0:
            term = math.exp(-half)
            total = term
            for i in range(1, k // 2):
                term *= half / i
                total += term
        else:
            total = math.erfc(math.sqrt(half))
            term = math.sqrt(half) * math.exp(-half) * 2.0 / math.sqrt(math.pi)
            for j in range(k // 2):
                if j:
                    term *= half / (j + 0.5)
                total += term
        return min(total, 1.0)
    from scipy.special import chdtrc

    return float(chdtrc(dof, x))


def normal_cdf(x: float) -> float:
    """P(Z <= x) of the standard normal distribution (``statistics.NormalDist().cdf``)."""
    return 0.5 * (1.0 + math.erf(x / _SQRT2))


def normal_quantile(p: float) -> float:
    """The ``x`` with P(Z <= x) = ``p`` for the standard normal distribution
    (``statistics.NormalDist().inv_cdf`` to 1e-15 relative from p = 1e-300 to 1 - 1e-16;
    tests/test_stats_normal.py):
    Newton's method on the lower tail ``erfc(-x / sqrt 2) / 2``, from the Abramowitz-Stegun
    26.2.23 approximation (error < 4.5e-4)."""
    if not 0.0 < p < 1.0:
        raise ValueError(f"p must be in (0, 1), got {p!r}")
    q = p if p <= 0.5 else 1.0 - p  # exact for p >= 0.5
    t = math.sqrt(-2.0 * math.log(q))
    x = -(t - (2.515517 + t * (0.802853 + t * 0.010328))
          / (1.0 + t * (1.432788 + t * (0.189269 + t * 0.001308))))
    for _ in range(20):
        density = math.exp(-0.5 * x * x) / _SQRT2PI
        if density == 0.0:
            break
        step = (0.5 * math.erfc(-x / _SQRT2) - q) / density
        x -= step
        if abs(step) <= 1e-16 * max(1.0, abs(x)):
            break
    return x if p <= 0.5 else -x


_SQRT2 = math.sqrt(2.0)
_SQRT2PI = math.sqrt(2.0 * math.pi)
