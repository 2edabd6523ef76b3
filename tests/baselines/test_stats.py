"""The statistics primitives: Holm's correction, the cases of too few seeds, the t-interval and
the power."""

import numpy as np
import pytest
from scipy import stats as scipy_stats

from baselines import stats


def test_holm_and_the_small_cases():
    assert stats.holm([0.01, 0.04, 0.03, None]) == pytest.approx([0.03, 0.06, 0.06, None])
    assert stats.holm([0.5, 0.9]) == [1.0, 1.0]
    one = stats.mean_ci([3.0])
    assert one.mean == 3.0 and one.low is None
    same = stats.compare([1.0, 1.0], [1.0, 1.0])
    assert same.difference == 0.0 and same.welch_p is None and same.mwu_p is not None
    assert stats.mean_ci([1.0, 2.0, 4.0], rng=5) == stats.mean_ci([1.0, 2.0, 4.0], rng=5)
    with pytest.raises(ValueError, match="at least one"):
        stats.compare([], [1.0])


def test_the_t_interval_and_the_power_match_scipy_and_a_simulation():
    a, b = [2662.0, 2836.0, 1714.0, 2101.0, 2499.0], [2884.0, 1391.0, 2380.0, 1143.0, 3107.0]
    c = stats.compare(a, b)
    ci = scipy_stats.ttest_ind(a, b, equal_var=False).confidence_interval(0.95)
    assert (c.t_low, c.t_high) == pytest.approx((ci.low, ci.high))
    # The t-interval is wider than the percentile bootstrap's at five seeds a side.
    assert c.t_high - c.t_low > c.high - c.low
    # The power for +20% of b's mean, against a simulation of the same test.
    sd_a, sd_b, effect = np.std(a, ddof=1), np.std(b, ddof=1), 0.2 * np.mean(b)
    rng = np.random.default_rng(0)
    x = rng.normal(effect, sd_a, (20_000, 5))
    y = rng.normal(0.0, sd_b, (20_000, 5))
    p = scipy_stats.ttest_ind(x, y, axis=1, equal_var=False, alternative="greater").pvalue
    assert c.power == pytest.approx(np.mean(p < 0.05), abs=0.015)
    assert stats.welch_power(10, 10, 1.0, 1.0, 1.0) > stats.welch_power(5, 5, 1.0, 1.0, 1.0)
    assert stats.welch_power(1, 5, 1.0, 1.0, 1.0) is None


def test_rank_correlation_is_spearman_with_the_exact_permutation_p():
    from itertools import permutations

    x, y = [3.0, 1.0, 4.0, 1.5, 5.0, 9.0], [2.0, 7.0, 1.0, 8.0, 2.5, 8.5]
    r = stats.rank_correlation(x, y)
    assert r.exact and r.n == 6
    assert r.rho == pytest.approx(scipy_stats.spearmanr(x, y).statistic)
    # By hand: the share of the 720 orderings of x whose |rho| is at least the observed one.
    null = [scipy_stats.spearmanr(p, y).statistic for p in permutations(x)]
    assert r.p == pytest.approx(np.mean(np.abs(null) >= abs(r.rho) - 1e-12))
    # A perfect ranking of 8 is the most extreme of 8! orderings, with its mirror.
    assert stats.rank_correlation(range(8), [v**2 for v in range(8)]).p == pytest.approx(2 / 40320)
    # Above 9! orderings the p-value is drawn, and seeded.
    rng = np.random.default_rng(1)
    a = rng.normal(size=11)
    b = a + rng.normal(size=11)
    big = stats.rank_correlation(a, b, rng=3)
    assert not big.exact and big == stats.rank_correlation(a, b, rng=3)
    assert big.p == pytest.approx(scipy_stats.spearmanr(a, b).pvalue, abs=0.02)
    for bad, match in (([1.0, 2.0], "at least 3"), ([1.0, 1.0, 1.0], "constant")):
        with pytest.raises(ValueError, match=match):
            stats.rank_correlation(bad, [1.0, 2.0, 3.0][: len(bad)])
    with pytest.raises(ValueError, match="same items"):
        stats.rank_correlation([1.0, 2.0, 3.0], [1.0, 2.0])
