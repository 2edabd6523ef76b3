"""Bayesian optimization: scikit-optimize's ask/tell optimizer with a GP surrogate over the
normalized design space (the paper's ``bayesopt`` baseline).

The optimizer minimizes, so it is told minus each trial's return. A failed trial is told the
worst value seen so far (or 0), so that the optimizer moves away from it instead of asking for
it again. Asked for a batch (several workers), it proposes that many points at once
(``Optimizer.ask(n_points=...)``). The sweep keeps every evaluated point and value in
``bayesopt.json`` (:attr:`BayesOpt.log`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from baselines.sweepdir import BAYESOPT

#: Random points before the GP proposes, by default.
N_INITIAL_POINTS = 3


class BayesOpt:
    """A GP-based :class:`skopt.Optimizer` over ``[-1, 1]^dim`` (a
    :class:`~baselines.search.Search`).

    Args:
        dim: The number of design parameters.
        seed: The optimizer's ``random_state``.
        n_trials: The sweep's trials (the random initial points are at most these).
        n_initial_points: Random points before the GP proposes.
    """

    adaptive = True
    log = BAYESOPT

    def __init__(
        self,
        dim: int,
        *,
        seed: int,
        n_trials: int,
        n_initial_points: int = N_INITIAL_POINTS,
        **options: Any,
    ) -> None:
        # scikit-optimize is imported when a sweep needs it: the other methods do without.
        from skopt import Optimizer

        self._optimizer = Optimizer(
            [(-1.0, 1.0)] * dim,
            base_estimator="GP",
            n_initial_points=min(n_initial_points, n_trials),
            random_state=seed,
        )
        self._seen: list[float] = []  # every value told, as minimized (-return)

    def ask(self, n: int) -> list[Sequence[float]]:
        """``n`` points: one ``Optimizer.ask()``, or a batch ``Optimizer.ask(n_points=n)``."""
        return self._optimizer.ask(n_points=n) if n > 1 else [self._optimizer.ask()]

    def tell(self, points: Sequence[Sequence[float]], values: Sequence[float | None]) -> None:
        """Tell the optimizer ``-value`` of each point; a failed one (None) the worst value seen
        so far, this batch's included (0 before any)."""
        ys = [None if v is None else -v for v in values]
        self._seen += [y for y in ys if y is not None]
        worst = max(self._seen) if self._seen else 0.0
        self._optimizer.tell([list(x) for x in points], [worst if y is None else y for y in ys])
