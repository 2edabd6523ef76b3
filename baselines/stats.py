"""The statistics of a study: confidence intervals over seeds and one-sided tests, with scipy.

A study compares methods by their runs' final returns, one number per seed. These functions take
those numbers and nothing else, so that the report's figures can be checked against scipy
directly:

- :func:`mean_ci`: the mean over seeds with a percentile bootstrap confidence interval;
- :func:`compare`: the difference of two methods' means with a bootstrap interval (each sample
  resampled on its own) and Welch's t-interval beside it, a one-sided Welch t-test and a
  one-sided Mann-Whitney U test, both asking whether the first method is better, and the power
  the seeds gave the Welch test (:func:`welch_power`);
- :func:`holm`: Holm's step-down correction of a family of p-values;
- :func:`rank_correlation`: Spearman's rank correlation of two scores of the same items, with a
  permutation p-value (exact over every ordering up to :data:`EXACT_PERMUTATIONS`).

Every bootstrap takes a seeded generator: the same numbers and seed give the same interval.
The percentile method, not BCa: with 3-5 seeds BCa's acceleration estimate is unstable (and
undefined for a sample of identical values), and the interval is rough either way; read it as
the spread the seeds allow, not as a precise bound. The percentile bootstrap under-covers at
small n (its interval of a mean is about sqrt((n - 1) / n) times too narrow, and more so in the
tails), which is why Welch's t-interval stands beside it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from scipy import stats

#: Resamples of every bootstrap.
BOOTSTRAP_RESAMPLES = 10_000
#: Confidence level of every interval.
CONFIDENCE = 0.95
#: Seed of the report's bootstraps.
BOOTSTRAP_SEED = 0
#: The effect :func:`compare`'s power is computed for: a difference of this fraction of the
#: second method's mean (issue 21's target for co-design against the default body: 1.2x).
POWER_EFFECT = 0.2
#: The one-sided level of that power.
POWER_ALPHA = 0.05
#: :func:`rank_correlation` enumerates every ordering up to this many (9! = 362,880), and draws
#: this many at random above it.
EXACT_PERMUTATIONS = 362_880


@dataclass(frozen=True)
class MeanCI:
    """A mean over seeds with its bootstrap confidence interval (None with fewer than two)."""

    n: int
    mean: float
    low: float | None
    high: float | None


@dataclass(frozen=True)
class Comparison:
    """Method ``a`` against method ``b``: is ``a`` better?

    Attributes:
        n_a: Seeds of ``a``.
        n_b: Seeds of ``b``.
        difference: ``mean(a) - mean(b)``.
        low: Bootstrap confidence interval of the difference (None when it cannot be made).
        high: Its upper end.
        welch_t: Welch's t statistic (None when undefined: fewer than two seeds, or no spread).
        welch_p: Its one-sided p-value (alternative: ``a`` greater).
        mwu_u: The Mann-Whitney U statistic of ``a``.
        mwu_p: Its one-sided p-value (alternative: ``a`` greater).
        t_low: Welch's two-sided t-interval of the difference, at the same level (None when
            undefined).
        t_high: Its upper end.
        power: The power of the one-sided Welch test at :data:`POWER_ALPHA` (uncorrected) to
            find a difference of :data:`POWER_EFFECT` times ``mean(b)``, at these seed counts
            and the spreads seen (None when undefined).
    """

    n_a: int
    n_b: int
    difference: float
    low: float | None
    high: float | None
    welch_t: float | None
    welch_p: float | None
    mwu_u: float | None
    mwu_p: float | None
    t_low: float | None = None
    t_high: float | None = None
    power: float | None = None


def welch_power(
    n_a: int, n_b: int, sd_a: float, sd_b: float, effect: float, alpha: float = POWER_ALPHA
) -> float | None:
    """The power of the one-sided Welch t-test at ``alpha`` to find a true difference of means
    ``effect`` (> 0) between samples of ``n_a`` and ``n_b`` with standard deviations ``sd_a``
    and ``sd_b``: ``P(t > t_crit)`` under the noncentral t with the Welch-Satterthwaite degrees
    of freedom. None when undefined (fewer than two seeds a side, or no spread)."""
    if n_a < 2 or n_b < 2:
        return None
    va, vb = sd_a**2 / n_a, sd_b**2 / n_b
    if va + vb <= 0:
        return None
    df = (va + vb) ** 2 / (va**2 / (n_a - 1) + vb**2 / (n_b - 1))
    critical = stats.t.ppf(1 - alpha, df)
    return float(stats.nct.sf(critical, df, effect / np.sqrt(va + vb)))


def _finite(value: float) -> float | None:
    value = float(value)
    return value if np.isfinite(value) else None


def mean_ci(
    values: Sequence[float],
    rng: np.random.Generator | int = BOOTSTRAP_SEED,
    confidence: float = CONFIDENCE,
    n_resamples: int = BOOTSTRAP_RESAMPLES,
) -> MeanCI:
    """The mean of ``values`` and its percentile bootstrap confidence interval.

    Args:
        values: One number per seed.
        rng: A generator, or the seed of one.
        confidence: The interval's level.
        n_resamples: Bootstrap resamples.

    Raises:
        ValueError: If ``values`` is empty.
    """
    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        raise ValueError("mean_ci needs at least one value")
    if x.size < 2:
        return MeanCI(1, float(x[0]), None, None)
    if np.ptp(x) == 0:
        return MeanCI(x.size, float(x[0]), float(x[0]), float(x[0]))
    result = stats.bootstrap(
        (x,),
        np.mean,
        confidence_level=confidence,
        n_resamples=n_resamples,
        method="percentile",
        rng=np.random.default_rng(rng),
    )
    ci = result.confidence_interval
    return MeanCI(x.size, float(np.mean(x)), float(ci.low), float(ci.high))


def _difference(a: np.ndarray, b: np.ndarray, axis: int = -1) -> np.ndarray:
    return np.mean(a, axis=axis) - np.mean(b, axis=axis)


def compare(
    a: Sequence[float],
    b: Sequence[float],
    rng: np.random.Generator | int = BOOTSTRAP_SEED,
    confidence: float = CONFIDENCE,
    n_resamples: int = BOOTSTRAP_RESAMPLES,
) -> Comparison:
    """Is method ``a`` better than method ``b``? (One number per seed each.)

    The difference of means gets a bootstrap interval that resamples each method's seeds on
    its own (they are independent runs); the tests are
    ``scipy.stats.ttest_ind(a, b, equal_var=False, alternative="greater")`` and
    ``scipy.stats.mannwhitneyu(a, b, alternative="greater")``.

    Raises:
        ValueError: If either sample is empty.
    """
    x, y = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    if x.size == 0 or y.size == 0:
        raise ValueError("compare needs at least one value on each side")
    difference = float(np.mean(x) - np.mean(y))
    low = high = welch_t = welch_p = t_low = t_high = power = None
    if x.size >= 2 and y.size >= 2:
        if np.ptp(x) == 0 and np.ptp(y) == 0:
            low = high = t_low = t_high = difference
        else:
            ci = stats.bootstrap(
                (x, y),
                _difference,
                confidence_level=confidence,
                n_resamples=n_resamples,
                method="percentile",
                paired=False,
                rng=np.random.default_rng(rng),
            ).confidence_interval
            low, high = float(ci.low), float(ci.high)
            welch = stats.ttest_ind(x, y, equal_var=False, alternative="greater")
            welch_t, welch_p = _finite(welch.statistic), _finite(welch.pvalue)
            two_sided = stats.ttest_ind(x, y, equal_var=False).confidence_interval(confidence)
            t_low, t_high = _finite(two_sided.low), _finite(two_sided.high)
            effect = POWER_EFFECT * abs(float(np.mean(y)))
            if effect > 0:
                sds = float(np.std(x, ddof=1)), float(np.std(y, ddof=1))
                power = welch_power(int(x.size), int(y.size), *sds, effect)
    mwu = stats.mannwhitneyu(x, y, alternative="greater")
    return Comparison(
        int(x.size), int(y.size), difference, low, high, welch_t, welch_p,
        _finite(mwu.statistic), _finite(mwu.pvalue), t_low, t_high, power,
    )  # fmt: skip


def holm(pvalues: Sequence[float | None]) -> list[float | None]:
    """Holm's step-down correction: adjusted p-values in the order given (None stays None).

    With ``m`` p-values sorted ascending, the ``i``-th (from 0) is multiplied by ``m - i``, the
    running maximum is taken so that the order is kept, and the result is capped at 1. It
    controls the family-wise error rate under any dependence between the tests.
    """
    present = [(p, i) for i, p in enumerate(pvalues) if p is not None]
    adjusted: list[float | None] = [None] * len(pvalues)
    m, running = len(present), 0.0
    for rank, (p, i) in enumerate(sorted(present)):
        running = max(running, min(1.0, (m - rank) * float(p)))
        adjusted[i] = running
    return adjusted


@dataclass(frozen=True)
class RankCorrelation:
    """Spearman's rank correlation of two scores of the same ``n`` items.

    Attributes:
        n: Items.
        rho: Spearman's rho (ties get their average rank).
        p: Two-sided permutation p-value of "no association": the share of pairings of the two
            scores whose rho is at least as far from 0. Exact (every ordering) when
            ``n! <= EXACT_PERMUTATIONS``, else from that many random orderings.
        exact: Whether ``p`` enumerated every ordering.
    """

    n: int
    rho: float
    p: float
    exact: bool


def rank_correlation(
    x: Sequence[float], y: Sequence[float], rng: np.random.Generator | int = BOOTSTRAP_SEED
) -> RankCorrelation:
    """Spearman's rho of ``x`` against ``y`` and its permutation p-value.

    With the handful of items a study trains (8 bodies, say), the t-approximation that
    ``scipy.stats.spearmanr`` gives its p-value is rough; the permutation test is exact there.

    Raises:
        ValueError: If ``x`` and ``y`` differ in length, have fewer than 3 items, or either is
            constant (rho is then undefined).
    """
    a, b = np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64)
    if a.shape != b.shape or a.ndim != 1:
        raise ValueError(
            f"rank_correlation needs two scores of the same items: {a.shape} and {b.shape}"
        )
    if a.size < 3:
        raise ValueError(f"rank_correlation needs at least 3 items, got {a.size}")
    if np.ptp(a) == 0 or np.ptp(b) == 0:
        raise ValueError("rank_correlation is undefined when either score is constant")
    ra, rb = stats.rankdata(a), stats.rankdata(b)

    db = rb - rb.mean()

    def rho(u: np.ndarray, axis: int = -1) -> np.ndarray:
        # Pearson's r of ranks, over the batch of orderings of x that scipy passes; y stays put,
        # so the orderings are n!, not n! squared.
        du = u - u.mean(axis=axis, keepdims=True)
        return (du * db).sum(axis=axis) / np.sqrt((du**2).sum(axis=axis) * (db**2).sum())

    exact = bool(math.factorial(a.size) <= EXACT_PERMUTATIONS)
    result = stats.permutation_test(
        (ra,), rho, permutation_type="pairings", vectorized=True,
        n_resamples=np.inf if exact else EXACT_PERMUTATIONS, rng=rng,
    )  # fmt: skip
    return RankCorrelation(
        n=int(a.size), rho=float(result.statistic), p=float(result.pvalue), exact=exact
    )
