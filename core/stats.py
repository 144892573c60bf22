"""Small statistics helpers shared by the engine (imported lazily: ``scipy.stats`` alone costs
close to a second at start-up, ``scipy.special`` a fraction of it)."""
from __future__ import annotations

import math


def chi2_sf(x: float, dof: int | float) -> float:
    """Survival function (p-value) of the chi-square distribution: P(X > x) for ``dof``."""
    if not dof > 0:
        return float("nan")
    if math.isinf(x):
        return 0.0
    from scipy.special import chdtrc

    return float(chdtrc(dof, x))
