"""The statistics primitives: Holm's correction and the cases of too few seeds."""

import pytest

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
