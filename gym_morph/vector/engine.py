"""The engine of the batched vector envs: one batch of Morph envs, stepped per call.

Both front ends (:class:`~gym_morph.vector.sb3.MorphVecEnv` and
:class:`~gym_morph.vector.vector_env.MorphVectorEnv`) run on an :class:`_Batch`:

- one Morph env per slot, with its own ``MjModel`` and ``MjData``, its own design (switched in
  place by the env's :class:`~gym_morph.build.DesignWriter`), design sampler and generators;
- per step, the physics of every env in one native call: ``mujoco.batch``
  (:mod:`gym_morph.vector.batched_physics`) for the robots whose step reads only the
  simulation's state (the Hopper and the Walker); for the Ant, whose step reads ``cfrc_ext``
  (computed by ``mj_rnePostConstraint``, which the batch does not run), ``mj_step`` and
  ``mj_rnePostConstraint`` on each env's own ``MjData`` on a pool of threads
  (:mod:`gym_morph.vector.threaded_physics`); with ``engine="warp"``, every robot on MuJoCo
  Warp, all the worlds in one call on a GPU or on Warp's CPU device
  (:mod:`gym_morph.vector.warp_physics`);
- the robot's step (observation, reward terms, health, termination, instability) for the whole
  batch in numpy, by the robot module's :class:`~gym_morph.envs.base.BatchStep`, the batched
  twin of the env's ``step``; truncation after the registration's episode length;
- resets by the envs' own ``reset`` (reset noise, the next design from the env's sampler).
"""

from __future__ import annotations

import importlib
import os
from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator
from numpy.typing import NDArray

from gym_morph.design import DesignSpace
from gym_morph.envs.base import BatchStep, MorphMujocoEnv
from gym_morph.registration import ENV_IDS
from gym_morph.vector.batched_physics import _STATE_FIELDS, _BatchedPhysics
from gym_morph.vector.threaded_physics import _ThreadedPhysics
from gym_morph.vector.warp_physics import _WarpPhysics, resolve_device

#: The physics engines of the batched vector envs.
ENGINES = ("mujoco", "warp")


def default_threads(n_envs: int) -> int:
    """Threads that step a batch of ``n_envs``: one per CPU this process may use, at most one per
    env."""
    try:
        cpus = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        cpus = os.cpu_count() or 1
    return max(1, min(n_envs, cpus))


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
        engine: ``"mujoco"`` (MuJoCo on the CPU, exact) or ``"warp"`` (MuJoCo Warp, every
            world in one call, float32; :mod:`gym_morph.vector.warp_physics`).
        device: Warp's device for ``engine="warp"`` (None: a GPU where there is one, else the
            CPU); must be None for ``engine="mujoco"``.
    """

    def __init__(
        self,
        env_id: str,
        n_envs: int,
        n_threads: int | None,
        max_episode_steps: int | None,
        env_kwargs: dict[str, Any],
        engine: str = "mujoco",
        device: str | None = None,
    ) -> None:
        if engine not in ENGINES:
            choices = ", ".join(map(repr, ENGINES))
            raise ValueError(f"engine={engine!r} is not an engine; choose one of: {choices}")
        if engine == "mujoco" and device is not None:
            raise ValueError(
                f"device={device!r} is for engine='warp'; the mujoco engine runs on the CPU"
            )
        warp_device = resolve_device(device) if engine == "warp" else None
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
        threads = min(int(n_threads), self.n)
        self.engine = engine
        if engine == "warp":
            self.physics = _WarpPhysics(self.envs, self.step_twin.fields, threads, warp_device)
        elif set(self.step_twin.fields) <= _STATE_FIELDS:
            self.physics = _BatchedPhysics(self.envs, self.step_twin.fields, threads)
        else:
            self.physics = _ThreadedPhysics(self.envs, self.step_twin.fields, threads)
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
