"""Where trials run: local processes, or a Ray cluster, through the same code path.

A trial is ``trial_fn(spec)`` with a top-level (picklable) ``trial_fn`` and a JSON-ready
``spec`` dict. An executor runs a batch of them and yields ``(spec, outcome)`` as each finishes;
an outcome is ``{"status": "ok", "record": ...}`` or ``{"status": "failed", "error": ...,
"traceback": ...}``: a trial that raises never stops the others.
"""

from __future__ import annotations

import multiprocessing
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

TrialFn = Callable[[dict[str, Any]], dict[str, Any]]


def run_trial(trial_fn: TrialFn, spec: dict[str, Any]) -> dict[str, Any]:
    """Run one trial and turn an exception into a failure record."""
    try:
        return {"status": "ok", "record": trial_fn(spec)}
    except Exception as err:  # noqa: BLE001 - any failure of a trial is data, not a crash
        return {
            "status": "failed",
            "error": f"{type(err).__name__}: {err}",
            "traceback": traceback.format_exc(),
        }


class LocalExecutor:
    """Trials in local worker processes (``workers`` at a time).

    Args:
        workers: Processes running trials at once.
    """

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"workers={workers} must be >= 1")
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None

    def map(
        self, trial_fn: TrialFn, specs: Sequence[dict[str, Any]]
    ) -> Iterator[tuple[dict, dict]]:
        """Run every spec; yield ``(spec, outcome)`` in the order they finish."""
        if not specs:
            return
        if self._pool is None:
            # One pool for the executor's life: Bayesian optimization maps one small batch at a
            # time, and a worker's start (importing torch, MuJoCo) costs about a second.
            context = multiprocessing.get_context("forkserver")
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=context)
        futures = {self._pool.submit(run_trial, trial_fn, spec): spec for spec in specs}
        for future in as_completed(futures):
            yield futures[future], future.result()

    def close(self) -> None:
        """Stop the worker processes."""
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None


class RayExecutor:
    """Trials as Ray tasks, on a local Ray instance or the cluster at ``address``.

    Args:
        address: A Ray cluster address (``"auto"``, ``"ray://host:10001"``), or None to start a
            local instance.
        num_cpus: CPUs of a local instance (None: all); ignored with ``address``.
        cpus_per_trial: CPUs Ray reserves for each trial.
    """

    def __init__(
        self, address: str | None = None, num_cpus: int | None = None, cpus_per_trial: float = 1
    ) -> None:
        try:
            import ray
        except ImportError:
            raise ImportError(
                "the Ray executor needs Ray: pip install 'gym-morph[ray]' (or 'ray[default]')"
            ) from None
        self._ray = ray
        self._started = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if address is not None:
                ray.init(address=address, **kwargs)
            else:
                ray.init(num_cpus=num_cpus, **kwargs)
            self._started = True
        self._remote = ray.remote(num_cpus=cpus_per_trial)(run_trial)

    def map(
        self, trial_fn: TrialFn, specs: Sequence[dict[str, Any]]
    ) -> Iterator[tuple[dict, dict]]:
        """Run every spec as a Ray task; yield ``(spec, outcome)`` in the order they finish."""
        ray = self._ray
        pending = {self._remote.remote(trial_fn, spec): spec for spec in specs}
        while pending:
            done, _ = ray.wait(list(pending), num_returns=1)
            for ref in done:
                yield pending.pop(ref), ray.get(ref)

    def close(self) -> None:
        """Shut down the Ray instance if this executor started it."""
        if self._started:
            self._ray.shutdown()
            self._started = False


def make_executor(kind: str = "local", workers: int = 1, address: str | None = None):
    """``LocalExecutor(workers)`` or ``RayExecutor(address)``, by ``kind``."""
    if kind == "local":
        return LocalExecutor(workers)
    if kind == "ray":
        return RayExecutor(address, num_cpus=None if address else workers)
    raise ValueError(f"executor={kind!r} must be 'local' or 'ray'")
