"""The thread-pool physics back end: each env's own ``MjData`` stepped by ``mj_step``.

A :class:`~gym_morph.vector.physics.PhysicsBackend` of the ``mujoco`` engine
(:mod:`gym_morph.vector.engine_registry`), for the robots whose step reads a field that
``mujoco.batch`` does not compute (the Ant reads ``cfrc_ext``, which only
``mj_rnePostConstraint`` computes): ``mj_step`` and ``mj_rnePostConstraint`` on each env's own
``MjData``, as Gymnasium's ``MujocoEnv.do_simulation``, on a pool of threads (MuJoCo releases the
GIL while it steps).
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from gym_morph.envs.base import MorphMujocoEnv


class ThreadedPhysics:
    """Steps each env's own ``MjModel`` and ``MjData`` as ``MujocoEnv.do_simulation`` does.

    The calling thread and ``n_threads - 1`` pool threads take the envs of a step one at a time
    from a shared iterator, so a thread that the OS schedules late takes fewer (on a machine
    whose cores are busy, the caller may step them all); a pool thread that has not started by
    the time the envs run out is cancelled rather than waited for. After every step and reset,
    the fields a robot's step reads are copied into ``(n, ...)`` arrays (:attr:`arrays`), with
    MuJoCo's instability counters.

    Args:
        envs: The envs of the batch (one class, one set of arguments).
        fields: The ``MjData`` fields the robot's batched step reads (any: :meth:`supports`).
        n_threads: Threads that step the envs (the caller's included).
        device: None: it runs on the CPU (the ``mujoco`` engine takes no device).
    """

    arrays: dict[str, NDArray]
    n_threads: int

    @classmethod
    def supports(cls, fields: frozenset[str]) -> bool:
        """Any fields: each env's own ``MjData`` is stepped, and has them all."""
        return True

    def __init__(
        self,
        envs: Sequence[MorphMujocoEnv],
        fields: Iterable[str],
        n_threads: int,
        device: Any = None,
    ) -> None:
        self._models = [env.model for env in envs]
        self._datas = [env.data for env in envs]
        self._ctrl = [data.ctrl for data in self._datas]
        self._frame_skip = envs[0].frame_skip
        n = len(envs)
        # An MjData attribute access builds a new numpy view each time; the views are cached,
        # and stay valid for the life of the MjData.
        self.arrays: dict[str, NDArray] = {}
        sources: list[list[NDArray]] = [[] for _ in range(n)]
        for name in fields:
            shape = getattr(self._datas[0], name).shape
            self.arrays[name] = np.zeros((n, *shape))
            for i, data in enumerate(self._datas):
                sources[i].append(getattr(data, name))
        # The counters of bad qpos, qvel and qacc warnings: the env's own live view.
        self.arrays["warnings"] = np.zeros((n, envs[0]._instability_counts.size), np.int64)
        for i, env in enumerate(envs):
            sources[i].append(env._instability_counts)
        targets = [[self.arrays[name][i] for name in self.arrays] for i in range(n)]
        self._copies = [list(zip(targets[i], sources[i])) for i in range(n)]
        self._all = list(range(n))
        self._lent: set[int] = set()
        self.n_threads = n_threads
        self._pool = (
            ThreadPoolExecutor(n_threads - 1, thread_name_prefix="MorphVecEnv")
            if n_threads > 1
            else None
        )
        for i in range(n):
            self.gather(i)

    def gather(self, i: int) -> None:
        """Copy env ``i``'s fields into :attr:`arrays` (after its reset)."""
        for target, source in self._copies[i]:
            target[...] = source

    def step(self, actions: NDArray, ids: Sequence[int] | None = None) -> None:
        """Step envs ``ids`` (all by default) by one env step each, with ``actions[i]``."""
        # A list iterator hands each env to exactly one thread: its next() holds the GIL.
        todo = iter(self._all if ids is None else ids)
        if self._pool is None:
            self._run(todo, actions)
            return
        helpers = [self._pool.submit(self._run, todo, actions) for _ in range(self.n_threads - 1)]
        try:
            self._run(todo, actions)
        finally:
            # Never go on while a thread is stepping (even on an error); one not yet started
            # finds nothing left to do, and is dropped.
            errors = [f.exception() for f in helpers if not f.cancel()]
        for error in errors:
            if error is not None:
                raise error

    def _run(self, todo: Iterator[int], actions: NDArray) -> None:
        models, datas, ctrl, copies = self._models, self._datas, self._ctrl, self._copies
        frame_skip = self._frame_skip
        for i in todo:
            model, data = models[i], datas[i]
            ctrl[i][:] = actions[i]
            mujoco.mj_step(model, data, nstep=frame_skip)
            mujoco.mj_rnePostConstraint(model, data)
            for target, source in copies[i]:
                target[...] = source

    def reclaim(self) -> None:
        """Before a step: the fields of an env handed out since the last one are gathered
        again, since its state may have been written (``set_state``, a write to its data)."""
        if self._lent:
            for i in sorted(self._lent):
                self.gather(i)
            self._lent.clear()

    def sync(self, i: int) -> None:
        """Env ``i``'s own ``MjData`` is the one stepped, always current; it is handed out."""
        self._lent.add(i)

    def close(self) -> None:
        """Stop the threads, waiting for them to end."""
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None


#: The name of the previous release (kept importing).
_ThreadedPhysics = ThreadedPhysics
