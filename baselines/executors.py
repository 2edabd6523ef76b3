"""Where trials run: local processes, or a Ray cluster, through the same code path.

A trial is ``trial_fn(spec)`` with a top-level (picklable) ``trial_fn`` and a JSON-ready
``spec`` dict. An executor runs a batch of them and yields ``(spec, outcome)`` as each finishes
(:meth:`map`), or takes them one at a time and reports each as it ends (:meth:`submit`,
:meth:`next_done`: a study schedules a run once the run it depends on has finished); an outcome
is ``{"status": "ok", "record": ...}`` or ``{"status": "failed", "error": ..., "traceback":
...}``: a trial that raises never stops the others.

- :class:`LocalExecutor`: local worker processes. A worker whose parent process dies stops, so
  that a killed sweep or study leaves no orphan writing into the directory the next attempt
  works on.
- :class:`RayExecutor`: Ray tasks, on a local instance or a cluster. A cluster that goes away
  (its head stopped) raises :class:`ClusterLostError`, within seconds and before Ray ends the
  process on its own (60 s after it loses the head): what finished is kept, and the same
  command continues.
- :class:`SerialExecutor`: in this process, one after another (a sweep run inside a study's
  worker).
"""

from __future__ import annotations

import multiprocessing
import os
import socket
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from typing import Any

TrialFn = Callable[[dict[str, Any]], dict[str, Any]]
#: Seconds between a local worker's checks that its parent is alive.
PARENT_CHECK_S = 2.0


class ClusterLostError(RuntimeError):
    """The executor's cluster went away (a Ray cluster whose head stopped) while work was in
    flight: nothing more can run there. What finished is kept (each result is written as it
    arrives); the same command, once the cluster is back, continues."""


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


def _exit_with_parent(parent: int) -> None:
    """Pool initializer: end this worker when the process that started the pool is gone.

    Two signs, as either can come first: ``parent`` no longer exists, or this worker was
    handed to another parent (the forkserver it was forked from exits with ``parent``).
    """
    forked_by = os.getppid()

    def gone() -> bool:
        if os.getppid() != forked_by:
            return True
        try:
            os.kill(parent, 0)
        except ProcessLookupError:
            return True
        except PermissionError:
            pass
        return False

    def watch() -> None:
        while not gone():
            time.sleep(PARENT_CHECK_S)
        os._exit(1)  # what this worker was writing is atomic, or redone on resume

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()


class _Queue:
    """The bookkeeping shared by the executors: submitted work, and map() built on it."""

    def map(
        self, trial_fn: TrialFn, specs: Sequence[dict[str, Any]]
    ) -> Iterator[tuple[dict, dict]]:
        """Run every spec; yield ``(spec, outcome)`` in the order they finish.

        Do not mix with :meth:`submit` on the same executor while it runs: it waits for
        everything submitted.
        """
        for spec in specs:
            self.submit(trial_fn, spec)
        for _ in specs:
            yield self.next_done()

    def submit(self, trial_fn: TrialFn, spec: dict[str, Any]) -> None:  # pragma: no cover
        """Start ``trial_fn(spec)``; :meth:`next_done` reports it."""
        raise NotImplementedError

    def next_done(self) -> tuple[dict, dict]:  # pragma: no cover
        """Wait for a submitted trial to end; return ``(spec, outcome)``."""
        raise NotImplementedError

    def stop(self) -> None:
        """End the trials in flight before returning (on an interrupt: a study holds its lock
        until then, so that no second process writes the same runs). The default closes."""
        self.close()

    @property
    def pending(self) -> int:  # pragma: no cover
        """Trials submitted and not yet reported by :meth:`next_done`."""
        raise NotImplementedError


class LocalExecutor(_Queue):
    """Trials in local worker processes (``workers`` at a time).

    Args:
        workers: Processes running trials at once.
    """

    def __init__(self, workers: int = 1) -> None:
        if workers < 1:
            raise ValueError(f"workers={workers} must be >= 1")
        self.workers = workers
        self._pool: ProcessPoolExecutor | None = None
        self._futures: dict[Future, dict[str, Any]] = {}

    def submit(self, trial_fn: TrialFn, spec: dict[str, Any]) -> None:
        """Start ``trial_fn(spec)`` in a worker process (queued while all are busy)."""
        if self._pool is None:
            # One pool for the executor's life: Bayesian optimization maps one small batch at a
            # time, and a worker's start (importing torch, MuJoCo) costs about a second.
            context = multiprocessing.get_context("forkserver")
            self._pool = ProcessPoolExecutor(
                max_workers=self.workers,
                mp_context=context,
                initializer=_exit_with_parent,
                initargs=(os.getpid(),),
            )
        self._futures[self._pool.submit(run_trial, trial_fn, spec)] = spec

    def next_done(self) -> tuple[dict, dict]:
        """Wait for a submitted trial to end; return ``(spec, outcome)``.

        A worker process that dies (killed, out of memory) breaks the pool: the trials it held
        and those in flight beside it are reported as failed, and the next submission starts a
        new pool.
        """
        if not self._futures:
            raise RuntimeError("next_done() with nothing submitted")
        done, _ = wait(self._futures, return_when=FIRST_COMPLETED)
        future = min(done, key=lambda f: list(self._futures).index(f))  # the earliest submitted
        spec = self._futures.pop(future)
        try:
            return spec, future.result()
        except BrokenProcessPool as err:
            if self._pool is not None:
                self._pool.shutdown(wait=False, cancel_futures=True)
                self._pool = None
            return spec, {
                "status": "failed",
                "error": (
                    f"BrokenProcessPool: the worker process died abruptly ({err}): killed, or out "
                    "of memory; trials in flight beside it failed with it. Run again to retry"
                ),
                "traceback": "".join(traceback.format_exception(err)),
            }

    @property
    def pending(self) -> int:
        """Trials submitted and not yet reported."""
        return len(self._futures)

    def close(self) -> None:
        """Stop the worker processes, after the trials in flight end (queued ones are dropped).

        Ctrl-C in a terminal reaches the workers too: each run saves a checkpoint and ends. A
        signal sent to this process alone leaves them running, and this waits for them.
        """
        if self._pool is not None:
            self._pool.shutdown(cancel_futures=True)
            self._pool = None
        self._futures.clear()


class SerialExecutor(_Queue):
    """Trials in this process, one after another, when :meth:`next_done` asks for them.

    A sweep that runs inside a study's worker uses it: the study already keeps every worker
    busy with one run.
    """

    workers = 1

    def __init__(self) -> None:
        self._queue: list[tuple[TrialFn, dict[str, Any]]] = []

    def submit(self, trial_fn: TrialFn, spec: dict[str, Any]) -> None:
        """Queue ``trial_fn(spec)``."""
        self._queue.append((trial_fn, spec))

    def next_done(self) -> tuple[dict, dict]:
        """Run the earliest queued trial; return ``(spec, outcome)``."""
        if not self._queue:
            raise RuntimeError("next_done() with nothing submitted")
        trial_fn, spec = self._queue.pop(0)
        return spec, run_trial(trial_fn, spec)

    @property
    def pending(self) -> int:
        """Trials queued."""
        return len(self._queue)

    def close(self) -> None:
        """Forget the queue."""
        self._queue.clear()


#: How long :meth:`RayExecutor.stop` waits for cancelled tasks to end.
RAY_STOP_TIMEOUT_S = 300
#: Seconds :meth:`RayExecutor.next_done` waits for a task before it checks that the cluster's
#: head still answers.
RAY_POLL_S = 5.0
#: Checks in a row that find the head unreachable before the cluster counts as lost: well
#: inside the 60 s after which Ray ends a process that lost its head
#: (``RAY_gcs_rpc_server_reconnect_timeout_s``) with only its own log line.
RAY_LOST_CHECKS = 3
#: Seconds one check waits for the head to accept a connection.
RAY_CHECK_TIMEOUT_S = 2.0
#: The exceptions of Ray that mean the cluster is gone, not that a task failed: its control
#: plane does not answer (``RpcError``, ``RaySystemError``), this node's raylet died
#: (``LocalRayletDiedError``), or a Ray Client connection broke (``ConnectionError``).
RAY_LOST_ERRORS = ("RpcError", "RaySystemError", "LocalRayletDiedError")


def head_reachable(address: str | None, timeout: float = RAY_CHECK_TIMEOUT_S) -> bool:
    """Whether ``address`` (``"host:port"``, a Ray cluster's GCS) accepts a TCP connection
    within ``timeout`` seconds; True for None (no address to check: a Ray Client connection)."""
    if not address:
        return True
    host, _, port = address.rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            return True
    except (OSError, ValueError):
        return False


class RayExecutor(_Queue):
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
        self.workers = int(num_cpus or ray.cluster_resources().get("CPU", 1) // cpus_per_trial)
        self._remote = ray.remote(num_cpus=cpus_per_trial)(run_trial)
        self._refs: dict[Any, dict[str, Any]] = {}
        self._lost_errors = (ConnectionError,) + tuple(
            getattr(ray.exceptions, name) for name in RAY_LOST_ERRORS
            if hasattr(ray.exceptions, name)
        )  # fmt: skip
        try:
            self.address: str | None = ray.get_runtime_context().gcs_address
        except Exception:  # noqa: BLE001 - a Ray Client connection has none to check
            self.address = None
        self.lost = False

    def submit(self, trial_fn: TrialFn, spec: dict[str, Any]) -> None:
        """Start ``trial_fn(spec)`` as a Ray task.

        Raises:
            ClusterLostError: If the cluster is gone.
        """
        try:
            self._refs[self._remote.remote(trial_fn, spec)] = spec
        except self._lost_errors as err:
            raise self._lose(err) from None

    def next_done(self) -> tuple[dict, dict]:
        """Wait for a submitted task to end; return ``(spec, outcome)``.

        While it waits it checks, every :data:`RAY_POLL_S` seconds, that the cluster's head
        still accepts connections.

        Raises:
            ClusterLostError: If the cluster went away: its head did not answer
                :data:`RAY_LOST_CHECKS` checks in a row, or Ray raised one of
                :data:`RAY_LOST_ERRORS`.
        """
        if not self._refs:
            raise RuntimeError("next_done() with nothing submitted")
        misses = 0
        try:
            while True:
                done, _ = self._ray.wait(list(self._refs), num_returns=1, timeout=RAY_POLL_S)
                if done:
                    break
                misses = 0 if head_reachable(self.address) else misses + 1
                if misses >= RAY_LOST_CHECKS:
                    raise self._lose(None)
            ref = done[0]
            spec = self._refs.pop(ref)
            try:
                return spec, self._ray.get(ref)
            except self._ray.exceptions.RayError:
                # A task of the head's node dies with the head: the cluster, not the task.
                if not head_reachable(self.address):
                    raise self._lose(None) from None
                raise
        except self._lost_errors as err:
            raise self._lose(err) from None

    def _lose(self, err: BaseException | None) -> ClusterLostError:
        """The error that says the cluster went away; no Ray call is made after it (each would
        wait for the head, until Ray ends the process)."""
        self.lost = True
        where = f" (its head at {self.address})" if self.address else ""
        why = "stopped answering" if err is None else f"failed: {type(err).__name__}: {err}"
        first = str(why).splitlines()[0][:200]
        return ClusterLostError(f"the Ray cluster{where} {first}")

    @property
    def pending(self) -> int:
        """Tasks submitted and not yet reported."""
        return len(self._refs)

    def stop(self) -> None:
        """Cancel the tasks in flight (Ray raises KeyboardInterrupt in each: a run saves its
        checkpoint), wait for them to end, then close. After the cluster went away there is
        nothing to cancel: it only closes."""
        refs = [] if self.lost else list(self._refs)
        for ref in refs:
            self._ray.cancel(ref)
        if refs:
            self._ray.wait(refs, num_returns=len(refs), timeout=RAY_STOP_TIMEOUT_S)
        self.close()

    def close(self) -> None:
        """Shut down the Ray instance if this executor started it."""
        self._refs.clear()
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
