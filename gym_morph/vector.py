"""Batched vector envs: every body of a batch stepped in one call, the env logic in numpy.

:class:`MorphVecEnv` is a Stable-Baselines3 ``VecEnv`` and :class:`MorphVectorEnv` a Gymnasium
``VectorEnv`` (each Morph id's ``vector_entry_point``, for ``gym.make_vec``) over one engine:

- one Morph env per slot, with its own ``MjModel`` and ``MjData``, its own design (switched in
  place by the env's :class:`~gym_morph.build.DesignWriter`), design sampler and generators;
- per step, the physics of every env in one native call: ``mujoco.batch`` (one ``MjData`` per
  env, each on its env's ``MjModel``, stepped with the frame skip on native threads without the
  GIL) for the robots whose step reads only the simulation's state (the Hopper and the Walker);
  for the Ant, whose step reads ``cfrc_ext`` (computed by ``mj_rnePostConstraint``, which the
  batch does not run), ``mj_step`` and ``mj_rnePostConstraint`` on each env's own ``MjData``,
  as Gymnasium's ``MujocoEnv.do_simulation``, on a pool of threads (MuJoCo releases the GIL
  while it steps);
- the robot's step (observation, reward terms, health, termination, instability) for the whole
  batch in numpy, by the robot module's :class:`~gym_morph.envs.base.BatchStep`, the batched
  twin of the env's ``step``; truncation after the registration's episode length;
- resets by the envs' own ``reset`` (reset noise, the next design from the env's sampler).

With the same seeds, designs and actions it gives what ``DummyVecEnv([Monitor(gym.make(id)),
...])`` (or Gymnasium's ``SyncVectorEnv``) gives, bit for bit; ``tests/gym_morph/test_vector.py``
checks every id over thousands of steps with resets and a new design every episode.

Why not ``mujoco.rollout``: it restarts every call from the physics state without the solver's
warm start and keeps no ``MjData`` per env, so its trajectories leave the env's (after 500 steps
of 8 random bodies, qpos differed by 2e-10 for the Hopper, 3e-6 for the Walker and 2.7 for the
Ant, ``benchmarks/vec_throughput.py``). ``mujoco.batch`` holds each simulation as its
integration state (warm start included) and is exact; its envs' own ``MjData`` are brought up
to date only when an env is handed out (rendering, ``get_attr``, ``env_method``), and what is
written to them there is where the next step starts, as on DummyVecEnv.
"""

from __future__ import annotations

import importlib
import os
import time
from collections.abc import Iterable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.registration import load_env_creator
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from mujoco import batch as mj_batch
from numpy.typing import NDArray
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from gym_morph.design import DesignSpace
from gym_morph.envs.base import INSTABILITY_WARNINGS, BatchStep, MorphMujocoEnv
from gym_morph.registration import ENV_IDS

__all__ = ["MorphVecEnv", "MorphVectorEnv", "batchable", "default_threads"]


def default_threads(n_envs: int) -> int:
    """Threads that step a batch of ``n_envs``: one per CPU this process may use, at most one per
    env."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(n_envs, cpus))


class _ThreadedPhysics:
    """Steps each env's own ``MjModel`` and ``MjData`` as ``MujocoEnv.do_simulation`` does.

    The calling thread and ``n_threads - 1`` pool threads take the envs of a step one at a time
    from a shared iterator, so a thread that the OS schedules late takes fewer (on a machine
    whose cores are busy, the caller may step them all); a pool thread that has not started by
    the time the envs run out is cancelled rather than waited for. After every step and reset,
    the fields a robot's step reads are copied into ``(n, ...)`` arrays (:attr:`arrays`), with
    MuJoCo's instability counters.
    """

    def __init__(self, envs: Sequence[MorphMujocoEnv], fields: Iterable[str], n_threads: int):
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


# The MjData fields that a ``mujoco.batch`` state row holds: a step that reads only these can run
# on the batch (its bound views of them are live, and a reset writes them with the row).
_STATE_FIELDS = frozenset(("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "time"))
_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


class _BatchedPhysics:
    """Steps the envs' simulations in one native call per step: ``mujoco.batch``.

    A persistent :class:`mujoco.batch.Batch` keeps one ``MjData`` per env, runs each env on its
    own ``MjModel`` (``set_models``: a design written in place is the batch's at once), and
    holds each simulation as its ``mjSTATE_INTEGRATION`` row (positions, velocities, controls,
    the solver's warm start), which makes it bit-identical to ``mj_step`` on each env's own
    ``MjData``. A step writes the controls into the rows and calls ``Batch.step`` with the frame
    skip, on ``n_threads`` native threads without the GIL. :attr:`arrays` are the batch's live
    views of the rows (the robot's step reads only row fields) and of its warning counters.

    The envs' own ``MjData`` fall behind while the batch steps: :meth:`sync` copies a
    simulation's whole ``MjData`` back (and runs ``mj_rnePostConstraint``, as
    ``MujocoEnv.do_simulation`` does) before the env is handed out (rendering, ``get_attr``,
    ``env_method``), and the next step starts from the env's ``MjData``, so that a state
    written to it there (``set_state``, a write to ``data.qvel``) is the simulation's, as on
    DummyVecEnv. :meth:`gather` writes an env's state into its row after the env's own reset.
    ``mj_rnePostConstraint`` is not run per step: no row field depends on it.
    """

    def __init__(self, envs: Sequence[MorphMujocoEnv], fields: Iterable[str], n_threads: int):
        self._envs = list(envs)
        self._models = [env.model for env in self._envs]
        self._frame_skip = self._envs[0].frame_skip
        n = len(self._envs)
        self._batch = mj_batch.Batch(self._models[0], n, nthread=n_threads, persistent=True)
        self._batch.set_models(self._models)
        self._state = self._batch.state
        self._ctrl = self._batch.bind("ctrl")
        # (n, warnings, 2): each simulation's MjData.warning (lastinfo, number), writable.
        self._warning = self._batch.warning
        self.arrays: dict[str, NDArray] = {name: self._batch.bind(name) for name in fields}
        self.arrays["warnings"] = self._warning[:, INSTABILITY_WARNINGS, 1]
        self._stale = np.zeros(n, np.bool_)
        self._lent = np.zeros(n, np.bool_)
        self._models_edited = False
        self.n_threads = n_threads
        for i in range(n):
            self.gather(i)

    def gather(self, i: int) -> None:
        """Write env ``i``'s state into its row (after its reset, which may switch design)."""
        env = self._envs[i]
        mujoco.mj_getState(env.model, env.data, self._state[i], _INTEGRATION)
        # MuJoCo's reset zeroes the counters; the row does not hold them.
        self._warning[i, :, 0] = env.data.warning.lastinfo
        self._warning[i, :, 1] = env.data.warning.number
        self._stale[i] = False
        # The batch reads the models in place, but asks to be given them again after an edit.
        self._models_edited = True

    def step(self, actions: NDArray, ids: Sequence[int] | None = None) -> None:
        """Step envs ``ids`` (all by default) by one env step each, with ``actions[i]``."""
        if self._models_edited:
            self._batch.set_models(self._models)
            self._models_edited = False
        if ids is None:
            self._ctrl[...] = actions
            self._batch.step(nstep=self._frame_skip)
            self._stale[...] = True
        else:
            rows = np.asarray(ids, dtype=np.int64)
            self._ctrl[rows] = actions[rows]
            self._batch.step(rows, nstep=self._frame_skip)
            self._stale[rows] = True

    def reclaim(self) -> None:
        """Before a step: an env handed out since the last one may have had its state written
        (``set_state``, a write to its data); its row takes its ``MjData`` again (the row
        itself, if untouched)."""
        if self._lent.any():
            for i in np.flatnonzero(self._lent).tolist():
                self.gather(i)
            self._lent[...] = False

    def sync(self, i: int) -> None:
        """Bring env ``i``'s own ``MjData`` up to its simulation's (whole, derived fields too),
        before it is handed out; the next step starts from that ``MjData`` (with any change made
        to it in the meantime)."""
        self._lent[i] = True
        if self._stale[i]:
            env = self._envs[i]
            self._batch.get_data(i, env.data)
            mujoco.mj_rnePostConstraint(env.model, env.data)
            self._stale[i] = False

    def close(self) -> None:
        """Free the batch and stop its threads (its views keep it alive: they go too)."""
        self._batch = self._state = self._ctrl = self._warning = None
        self.arrays = {}


def _env_class(env_id: str) -> tuple[type[MorphMujocoEnv], gym.envs.registration.EnvSpec]:
    # As gym.make: "module:Name-v0" imports the module (which registers the id) first.
    module, _, name = env_id.rpartition(":")
    try:
        if module:
            importlib.import_module(module)
        spec = gym.spec(name)
    except (gym.error.Error, ImportError) as err:
        raise ValueError(
            f"unknown env id {env_id!r} ({err}); the batched envs are: {', '.join(ENV_IDS)}"
        ) from None
    creator = spec.entry_point
    if isinstance(creator, str):
        creator = load_env_creator(creator)
    # Only a class that declares its own twin: a subclass may have changed ``step``.
    if not (
        isinstance(creator, type)
        and issubclass(creator, MorphMujocoEnv)
        and vars(creator).get("batch_step") is not None
    ):
        raise ValueError(
            f"{env_id} has no batched step: the batched vector envs run the Morph envs "
            f"({', '.join(ENV_IDS)}); use DummyVecEnv or SubprocVecEnv for others"
        )
    return creator, spec


def batchable(env_id: str) -> bool:
    """Whether the batched vector envs can run ``env_id`` (the Morph ids can)."""
    try:
        _env_class(env_id)
    except ValueError:
        return False
    return True


class _Batch:
    """The engine of both vector envs: the envs, their physics, the batched step, the time limit.

    Args:
        env_id: A Morph id.
        n_envs: Number of envs.
        n_threads: Threads that step the physics; None: :func:`default_threads`.
        max_episode_steps: Truncation; None: the registration's.
        env_kwargs: Arguments of every env (``gym.make``'s).
    """

    def __init__(
        self,
        env_id: str,
        n_envs: int,
        n_threads: int | None,
        max_episode_steps: int | None,
        env_kwargs: dict[str, Any],
    ) -> None:
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs={n_envs!r} must be a positive integer")
        if n_threads is None:
            n_threads = default_threads(int(n_envs))
        if isinstance(n_threads, bool) or not isinstance(n_threads, (int, np.integer)):
            raise ValueError(f"n_threads={n_threads!r} must be a positive integer or None")
        if n_threads < 1:
            raise ValueError(f"n_threads={n_threads} must be >= 1 (or None for one per CPU)")
        env_class, spec = _env_class(env_id)
        env_kwargs = dict(env_kwargs)
        # As gym.make takes it: the time limit is an argument of make, not of the env.
        max_episode_steps = env_kwargs.pop("max_episode_steps", max_episode_steps)
        max_steps = spec.max_episode_steps if max_episode_steps is None else max_episode_steps
        if max_steps is None or max_steps < 1:
            raise ValueError(f"max_episode_steps={max_steps!r} must be a positive integer")
        self.env_id = env_id
        self.n = int(n_envs)
        self.max_episode_steps = int(max_steps)
        kwargs = {**spec.kwargs, **env_kwargs}
        self.envs: list[MorphMujocoEnv] = [env_class(**kwargs) for _ in range(self.n)]
        self.step_twin: BatchStep = env_class.batch_step(self.envs)
        # The batch when the robot's step reads only state-row fields (the Hopper and the
        # Walker); threads over the envs' own MjData otherwise (the Ant reads cfrc_ext, which
        # only mj_rnePostConstraint computes, and xpos).
        engine = (
            _BatchedPhysics if set(self.step_twin.fields) <= _STATE_FIELDS else _ThreadedPhysics
        )
        self.physics = engine(self.envs, self.step_twin.fields, min(int(n_threads), self.n))
        self.elapsed = np.zeros(self.n, np.int64)
        self.render_mode = self.envs[0].render_mode
        self.closed = False

    @property
    def design_space(self) -> DesignSpace:
        return self.envs[0].design_space

    def synced(self, ids: Iterable[int] | None = None) -> list[MorphMujocoEnv]:
        """Envs ``ids`` (all by default), their own ``MjData`` brought up to date first."""
        ids = range(self.n) if ids is None else ids
        out = []
        for i in ids:
            self.physics.sync(i)
            out.append(self.envs[i])
        return out

    def reset(
        self, i: int, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Reset env ``i`` with its own ``reset`` (which draws its next design)."""
        self._check_open()
        env = self.envs[i]
        obs, info = env.reset(seed=seed, options=options)
        self.step_twin.refresh(i, env)
        self.physics.gather(i)
        self.elapsed[i] = 0
        return obs, info

    def step(
        self, actions: NDArray, ids: Sequence[int] | None = None
    ) -> tuple[NDArray, NDArray, NDArray, NDArray, dict[str, NDArray], NDArray[np.bool_]]:
        """Step envs ``ids`` (all by default): rows of the other envs are to be ignored.

        Returns:
            ``(obs, reward, terminated, truncated, columns, unstable)`` of every env, where
            ``columns`` holds the values of the step infos (:meth:`infos` makes the dicts).
        """
        self._check_open()
        if actions.shape != (self.n, *self.envs[0].action_space.shape):
            raise ValueError(
                f"actions of shape {actions.shape}; expected "
                f"{(self.n, *self.envs[0].action_space.shape)}, one action per env"
            )
        self.physics.reclaim()
        g = self.physics.arrays
        before = self.step_twin.before(g)
        warnings_before = g["warnings"].copy()
        self.physics.step(actions, ids)
        unstable = np.any(g["warnings"] != warnings_before, axis=1)
        obs, reward, terminated, columns = self.step_twin.step(g, before, actions, unstable)
        if ids is None:
            self.elapsed += 1
        else:
            self.elapsed[np.asarray(ids, dtype=np.int64)] += 1
        truncated = self.elapsed >= self.max_episode_steps
        if self.render_mode == "human":
            for env in self.synced(ids):
                env.render()
        return obs, reward, terminated, truncated, columns, unstable

    def infos(
        self, columns: dict[str, NDArray], unstable: NDArray[np.bool_], ids: Iterable[int]
    ) -> list[dict[str, Any]]:
        """The step infos of envs ``ids``, as each env's ``step`` makes them."""
        items = list(columns.items())
        flags = unstable.tolist()
        out = []
        for i in ids:
            info = {key: values[i] for key, values in items}
            info["sim_unstable"] = flags[i]
            out.append(self.envs[i]._info(info))
        return out

    def close(self) -> None:
        if self.closed:
            return
        self.physics.close()
        for env in self.envs:
            env.close()
        self.closed = True

    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError("this vector env is closed; make a new one")


class MorphVecEnv(VecEnv):
    """``n_envs`` Morph envs stepped as one batch: a Stable-Baselines3 ``VecEnv``.

    It behaves as ``DummyVecEnv([lambda: Monitor(gym.make(env_id, **env_kwargs))] * n_envs)``,
    bit for bit: the same observations, float32 rewards, dones and infos (``episode`` with
    Monitor's ``r`` and ``l``, ``terminal_observation``, ``TimeLimit.truncated``, ``design``,
    ``design_info``, the reward terms, ``sim_unstable``), auto-reset inside ``step`` with each
    env's design sampler, and ``seed(s)`` giving env ``i`` the seed ``s + i`` at the next reset.
    Only Monitor's ``t`` (wall time) differs. The physics of the envs runs on ``n_threads``
    threads (see the module docstring); the rest of the step is numpy over the batch.

    ``env_method("set_design", ...)``, ``env_method("set_design_sampler", ...)`` and
    ``get_attr("design_space")`` reach the envs themselves, as through DummyVecEnv's wrappers;
    ``set_attr`` sets an attribute of the envs. A diverging simulation ends its own env's
    episode (``sim_unstable``) and no other's. :meth:`close` stops the threads.

    Args:
        env_id: A Morph id (``MorphHopper-v0``, ..., ``MorphAnt-Incline-v0``).
        n_envs: Number of envs.
        seed: If given, env ``i`` is reset with ``seed + i`` at the first reset.
        n_threads: Threads that step the physics (the caller's included); None: one per CPU
            that the process may use, at most ``n_envs``.
        **env_kwargs: Arguments of every env, as ``gym.make(env_id, **env_kwargs)`` takes them.

    Raises:
        ValueError: If ``env_id`` is not a Morph id, or ``n_envs`` or ``n_threads`` is not a
            positive integer; or as the env's constructor on bad arguments.
    """

    def __init__(
        self,
        env_id: str,
        n_envs: int,
        seed: int | None = None,
        n_threads: int | None = None,
        **env_kwargs: Any,
    ) -> None:
        self._batch = _Batch(env_id, n_envs, n_threads, None, env_kwargs)
        first = self._batch.envs[0]
        super().__init__(self._batch.n, first.observation_space, first.action_space)
        self._obs = np.zeros((self.num_envs, *first.observation_space.shape))
        self._actions: NDArray | None = None
        # Monitor's per-episode record: the rewards of each env's episode so far, as floats.
        self._episode_rewards: list[list[float]] = [[] for _ in range(self.num_envs)]
        self._t_start = time.time()
        self._needs_reset = True
        if seed is not None:
            self.seed(seed)

    @property
    def env_id(self) -> str:
        """The id of the envs."""
        return self._batch.env_id

    @property
    def n_threads(self) -> int:
        """Threads that step the physics."""
        return self._batch.physics.n_threads

    @property
    def envs(self) -> list[MorphMujocoEnv]:
        """The envs (unwrapped Morph envs, whose physics this vector env steps), their
        ``MjData`` current; a list kept across steps is not brought up to date: ask again."""
        return self._batch.synced()

    def reset(self) -> VecEnvObs:
        for i in range(self.num_envs):
            options = self._options[i] or None
            self._obs[i], self.reset_infos[i] = self._batch.reset(i, self._seeds[i], options)
            self._episode_rewards[i] = []
        self._reset_seeds()
        self._reset_options()
        self._needs_reset = False
        return self._obs.copy()

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._needs_reset:
            raise RuntimeError(
                "this vector env needs reset(): it has not been reset yet, or its last step "
                "failed (an exception from an env)"
            )
        if self._actions is None:
            raise RuntimeError("step_wait() without step_async(actions)")
        actions, self._actions = self._actions, None
        # Until this step has finished, a failure (a sampler's bad design at an auto-reset, a
        # bad action shape) leaves the envs partly stepped: reset() is then required.
        self._needs_reset = True
        obs, reward, terminated, truncated, columns, unstable = self._batch.step(actions)
        infos = self._batch.infos(columns, unstable, range(self.num_envs))
        dones = terminated | truncated
        time_limit = (truncated & ~terminated).tolist()
        for i, (done, value) in enumerate(zip(dones.tolist(), reward.tolist())):
            rewards = self._episode_rewards[i]
            rewards.append(value)
            info = infos[i]
            if done:
                # Monitor's record (its sum of the rewards as floats: Python's own sum).
                info["episode"] = {
                    "r": round(sum(rewards), 6),
                    "l": len(rewards),
                    "t": round(time.time() - self._t_start, 6),
                }
            info["TimeLimit.truncated"] = time_limit[i]
            if done:
                info["terminal_observation"] = obs[i].copy()
                obs[i], self.reset_infos[i] = self._batch.reset(i)
                self._episode_rewards[i] = []
        self._needs_reset = False
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self._batch.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        if self.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return [env.render() for env in self._batch.synced()]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        envs = self._batch.synced(self._get_indices(indices))
        return [getattr(env, attr_name) for env in envs]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        for env in self._batch.synced(self._get_indices(indices)):
            setattr(env, attr_name, value)

    def env_method(
        self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs
    ) -> list[Any]:
        targets = self._batch.synced(self._get_indices(indices))
        return [getattr(env, method_name)(*method_args, **method_kwargs) for env in targets]

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        # The envs are not wrapped, but this vector env does what Monitor and TimeLimit do
        # (SB3's evaluate_policy asks, to read Monitor's episode records).
        wrapped = any(issubclass(w, wrapper_class) for w in (Monitor, gym.wrappers.TimeLimit))
        return [wrapped for _ in self._get_indices(indices)]


class MorphVectorEnv(VectorEnv):
    """``num_envs`` Morph envs stepped as one batch: a Gymnasium ``VectorEnv``.

    The engine of :class:`MorphVecEnv` behind Gymnasium's vector API, and each Morph id's
    ``vector_entry_point``: ``gym.make_vec("MorphHopper-v0", num_envs=8,
    vectorization_mode="vector_entry_point")`` makes one. It gives what Gymnasium's
    ``SyncVectorEnv`` over ``gym.make(env_id)`` gives with the same ``autoreset_mode``: infos as
    dicts of arrays with their ``_key`` masks, and with ``NEXT_STEP`` (Gymnasium's default) an
    extra step that resets a finished env (reward 0), with ``SAME_STEP`` the finished episode's
    last observation and info in ``final_obs`` and ``final_info``.

    Args:
        env_id: A Morph id.
        num_envs: Number of envs.
        n_threads: Threads that step the physics; None: one per CPU, at most ``num_envs``.
        max_episode_steps: Truncation; None: the registration's (1000).
        autoreset_mode: ``NEXT_STEP``, ``SAME_STEP`` or ``DISABLED`` (an ``AutoresetMode`` or its
            value).
        **env_kwargs: Arguments of every env, as ``gym.make`` takes them.
    """

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        n_threads: int | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **env_kwargs: Any,
    ) -> None:
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self._batch = _Batch(env_id, num_envs, n_threads, max_episode_steps, env_kwargs)
        first = self._batch.envs[0]
        self.num_envs = self._batch.n
        self.metadata = {**first.metadata, "autoreset_mode": self.autoreset_mode}
        self.render_mode = first.render_mode
        self.single_observation_space = first.observation_space
        self.single_action_space = first.action_space
        self.observation_space = batch_space(first.observation_space, self.num_envs)
        self.action_space = batch_space(first.action_space, self.num_envs)
        self._obs = np.zeros(self.observation_space.shape)
        self._autoreset = np.zeros(self.num_envs, np.bool_)
        self._needs_reset = True

    @property
    def envs(self) -> list[MorphMujocoEnv]:
        """The envs (unwrapped Morph envs), their ``MjData`` current (ask again after a step)."""
        return self._batch.synced()

    @property
    def design_space(self) -> DesignSpace:
        """The envs' design space."""
        return self._batch.design_space

    def reset(
        self,
        *,
        seed: int | Sequence[int | None] | None = None,
        options: dict[str, Any] | None = None,
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        """Reset the envs (those of ``options["reset_mask"]`` only, if given), as
        ``SyncVectorEnv`` does: an int seed gives env ``i`` the seed ``seed + i``."""
        if seed is None:
            seeds: list[int | None] = [None] * self.num_envs
        elif isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(
                    f"{len(seeds)} seeds for {self.num_envs} envs: give one per env, or an int"
                )
        mask = np.ones(self.num_envs, np.bool_)
        if options is not None and "reset_mask" in options:
            options = dict(options)
            mask = np.asarray(options.pop("reset_mask"))
            if mask.shape != (self.num_envs,) or mask.dtype != np.bool_ or not mask.any():
                raise ValueError(
                    f"options['reset_mask'] must be a bool array of shape ({self.num_envs},) "
                    f"with at least one True, got {mask!r}"
                )
        infos: dict[str, Any] = {}
        for i in np.flatnonzero(mask).tolist():
            self._obs[i], info = self._batch.reset(i, seeds[i], options)
            infos = self._add_info(infos, info, i)
        self._autoreset[mask] = False
        self._needs_reset = False
        return self._obs.copy(), infos

    def step(
        self, actions: NDArray
    ) -> tuple[NDArray, NDArray[np.float64], NDArray[np.bool_], NDArray[np.bool_], dict]:
        if self._needs_reset:
            raise RuntimeError("step() before reset(): call reset() first")
        actions = np.asarray(actions)
        finished = self._autoreset
        if self.autoreset_mode == AutoresetMode.DISABLED and finished.any():
            raise RuntimeError(
                f"envs {np.flatnonzero(finished).tolist()} have finished their episodes: with "
                "autoreset_mode=DISABLED, reset them with options={'reset_mask': ...} first"
            )
        # NEXT_STEP: a finished env is reset by this step, instead of being stepped.
        resetting = finished & (self.autoreset_mode == AutoresetMode.NEXT_STEP)
        ids = np.flatnonzero(~resetting).tolist()
        obs, reward, terminated, truncated, columns, unstable = self._batch.step(
            actions, None if len(ids) == self.num_envs else ids
        )
        infos: dict[str, Any] = {}
        step_infos = dict(zip(ids, self._batch.infos(columns, unstable, ids)))
        for i in range(self.num_envs):
            if resetting[i]:
                obs[i], info = self._batch.reset(i)
                reward[i], terminated[i], truncated[i] = 0.0, False, False
            else:
                info = step_infos[i]
                if self.autoreset_mode == AutoresetMode.SAME_STEP and (
                    terminated[i] or truncated[i]
                ):
                    final = {"final_obs": obs[i].copy(), "final_info": info}
                    infos = self._add_info(infos, final, i)
                    obs[i], info = self._batch.reset(i)
            infos = self._add_info(infos, info, i)
        self._obs[:] = obs
        self._autoreset = terminated | truncated
        return obs, reward, terminated, truncated, infos

    def render(self) -> tuple[Any, ...]:
        """Each env's frame (its ``render()``)."""
        return tuple(env.render() for env in self._batch.synced())

    def call(self, name: str, *args: Any, **kwargs: Any) -> tuple[Any, ...]:
        """Call method ``name`` of every env (or get the attribute, if not callable)."""
        out = []
        for env in self._batch.synced():
            value = getattr(env, name)
            out.append(value(*args, **kwargs) if callable(value) else value)
        return tuple(out)

    def get_attr(self, name: str) -> tuple[Any, ...]:
        """Attribute ``name`` of every env."""
        return tuple(getattr(env, name) for env in self._batch.synced())

    def set_attr(self, name: str, values: Any) -> None:
        """Set attribute ``name`` of the envs: one value for all, or a list with one per env."""
        if not isinstance(values, (list, tuple)):
            values = [values] * self.num_envs
        if len(values) != self.num_envs:
            raise ValueError(f"{len(values)} values for {self.num_envs} envs")
        for env, value in zip(self._batch.synced(), values):
            setattr(env, name, value)

    def close_extras(self, **kwargs: Any) -> None:
        self._batch.close()


def _vector_entry_point(env_id: str):
    def make(num_envs: int = 1, **kwargs: Any) -> MorphVectorEnv:
        return MorphVectorEnv(env_id, num_envs, **kwargs)

    return make


# The ``vector_entry_point`` of every id of a robot (``gym.make_vec`` passes the id's kwargs,
# an incline among them, but not the id).
hopper_vector_env = _vector_entry_point("MorphHopper-v0")
walker_vector_env = _vector_entry_point("MorphWalker-v0")
ant_vector_env = _vector_entry_point("MorphAnt-v0")
