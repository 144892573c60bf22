"""The normal distribution of core/stats.py (the w-test's size and delta0 without importing
``statistics``, whose import of ``fractions`` and ``decimal`` was about 5 % of
``staralign solve``): the same values as ``statistics.NormalDist``."""
import math
import random
from statistics import NormalDist

import pytest
from staralign.core import reliability, stats


def _close(a, b, rel=1e-15):
    return abs(a - b) <= rel * max(1.0, abs(b))


def test_quantile_is_normaldist_inv_cdf_over_the_whole_range():
    rng = random.Random(17)
    ps = ([10.0 ** -e for e in range(1, 301)] + [1.0 - 10.0 ** -e for e in range(1, 17)]
          + [rng.random() for _ in range(5000)]
          + [10.0 ** rng.uniform(-300.0, -1.0) for _ in range(2000)] + [0.5, 0.8, 0.999])
    ref = NormalDist()
    bad = [(p, stats.normal_quantile(p), ref.inv_cdf(p)) for p in ps
           if not _close(stats.normal_quantile(p), ref.inv_cdf(p), 2e-15)]
    assert bad == []
    assert stats.normal_quantile(0.5) == pytest.approx(0.0, abs=1e-17)
    assert stats.normal_quantile(0.25) == -stats.normal_quantile(0.75)  # 1 - 0.75 is exact


@pytest.mark.parametrize("p", [0.0, 1.0, -0.1, 1.5, math.nan])
def test_quantile_outside_zero_one_is_refused(p):
    with pytest.raises(ValueError):
        stats.normal_quantile(p)


def test_cdf_is_normaldist_cdf_bit_for_bit():
    ref = NormalDist()
    rng = random.Random(3)
    for x in [rng.uniform(-40.0, 40.0) for _ in range(2000)] + [0.0, -3.5, 3.5, 38.0]:
        assert stats.normal_cdf(x) == ref.cdf(x), x


def test_w_test_size_and_delta0_as_with_normaldist():
    ref = NormalDist()
    assert reliability.ALPHA == 2.0 * ref.cdf(-3.5)
    for alpha, power in ((reliability.ALPHA, 0.8), (0.001, 0.8), (0.05, 0.5), (1e-6, 0.99)):
        want = ref.inv_cdf(1.0 - alpha / 2.0) + ref.inv_cdf(power)
        assert _close(reliability.delta0(alpha, power), want), (alpha, power)
