"""Random search: designs drawn uniformly within the bounds, one policy each (the paper's
``random`` baseline).

The draws are ``numpy.random.default_rng(seed).uniform(-1, 1, size=(n, dim))`` over the
normalized design space; asked for every trial at once, as the sweep does, they are the draws
of one call. It is told nothing it uses (:attr:`RandomSearch.adaptive` is false), so all its
trials run in parallel.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np


class RandomSearch:
    """Uniform draws over ``[-1, 1]^dim`` (a :class:`~baselines.search.Search`).

    Args:
        dim: The number of design parameters.
        seed: Seeds the draws.
        n_trials: The sweep's trials (unused: every draw is independent of the others).
    """

    adaptive = False
    log = None

    def __init__(self, dim: int, *, seed: int, n_trials: int = 0, **options: Any) -> None:
        self.dim = int(dim)
        self._rng = np.random.default_rng(seed)

    def ask(self, n: int) -> list[np.ndarray]:
        """``n`` uniform points (successive asks continue the same stream of draws)."""
        return list(self._rng.uniform(-1.0, 1.0, size=(n, self.dim)))

    def tell(self, points: Sequence[Sequence[float]], values: Sequence[float | None]) -> None:
        """Random search learns nothing from the values."""
