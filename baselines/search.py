"""What a design search is to a sweep: a :class:`Search` asks for points and is told their values.

A search works on the normalized design space, ``[-1, 1]^dim`` (the
:class:`~gym_morph.DesignSpace` maps a point to a body). The sweep (:func:`baselines.sweep.
run_baseline`) asks it for points, trains a policy on each (a trial), and tells it the trials'
returns, until the sweep's trials are spent::

    search = factory(dim, seed=seed, n_trials=n_trials, **options)
    while trials are left:
        points = search.ask(n)          # n: every trial left, or one batch of the workers
        ... train on each point ...
        search.tell(points, returns)    # None for a trial that failed

A search that is not :attr:`~Search.adaptive` (its points depend on nothing it is told) is asked
for every trial at once, so that they all run in parallel; an adaptive one is asked for a batch
of as many points as there are workers. The searches of the paper are
:class:`baselines.random_search.RandomSearch` and :class:`baselines.bayesopt.BayesOpt`; a search
is made known to the baselines by a method record (:mod:`baselines.methods`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Protocol, runtime_checkable


@runtime_checkable
class Search(Protocol):
    """A search over the normalized design space ``[-1, 1]^dim``.

    Attributes:
        adaptive: Whether the points it asks depend on the values it is told. A search that is
            not adaptive is asked for every trial at once (they run in parallel); a sweep
            resumed after a kill reuses its finished trials by their ids. An adaptive one is
            asked in batches of the workers, and a finished trial is reused only if it ran the
            point asked again (the same seed and the same told values give the same points).
        log: A file of the sweep directory that keeps every evaluated point and value, written
            after each evaluation (``bayesopt.json``), or None for none.
    """

    adaptive: bool
    log: str | None

    def ask(self, n: int) -> list[Sequence[float]]:
        """``n`` points to evaluate next, each ``dim`` values in ``[-1, 1]``."""
        ...

    def tell(self, points: Sequence[Sequence[float]], values: Sequence[float | None]) -> None:
        """The values of ``points`` (the mean return of each trial, higher is better; None
        for a trial that failed), in the order they were asked."""
        ...


class SearchFactory(Protocol):
    """Makes a method's search for one sweep (a method record's ``search``)."""

    def __call__(self, dim: int, *, seed: int, n_trials: int, **options: Any) -> Search:
        """A search over ``[-1, 1]^dim`` for a sweep of ``n_trials`` trials, seeded by ``seed``;
        ``options`` are the sweep's keywords the method names (its ``search_options``)."""
        ...
