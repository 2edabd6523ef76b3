"""The statistics of a study: confidence intervals over seeds and one-sided tests, with scipy.

A study compares methods by their runs' final returns, one number per seed. These functions take
those numbers and nothing else, so that the report's figures can be checked against scipy
directly:

- :func:`mean_ci`: the mean over seeds with a percentile bootstrap confidence interval;
- :func:`compare`: the difference of two methods' means with a bootstrap interval (each sample
  resampled on its own), a one-sided Welch t-test and a one-sided Mann-Whitney U test, both
  asking whether the first method is better;
- :func:`holm`: Holm's step-down correction of a family of p-values.

Every bootstrap takes a seeded generator: the same numbers and seed give the same interval.
The percentile method, not BCa: with 3-5 seeds BCa's acceleration estimate is unstable (and
undefined for a sample of identical values), and the interval is rough either way; read it as
the spread the seeds allow, not as a precise bound.
"""

from __future__ import annotations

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
    low = high = welch_t = welch_p = None
    if x.size >= 2 and y.size >= 2:
        if np.ptp(x) == 0 and np.ptp(y) == 0:
            low = high = difference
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
    mwu = stats.mannwhitneyu(x, y, alternative="greater")
    return Comparison(
        int(x.size), int(y.size), difference, low, high, welch_t, welch_p,
        _finite(mwu.statistic), _finite(mwu.pvalue),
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
