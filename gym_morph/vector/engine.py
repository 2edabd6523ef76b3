"""The engine of the batched vector envs: one batch of Morph envs, stepped per call.

Both front ends (:class:`~gym_morph.vector.sb3.MorphVecEnv` and
:class:`~gym_morph.vector.vector_env.MorphVectorEnv`) and the evaluation of :mod:`codesign` run
on a :class:`Batch`:

- one Morph env per slot, with its own ``MjModel`` and ``MjData``, its own design (switched in
  place by the env's :class:`~gym_morph.build.DesignWriter`), design sampler and generators;
- per step, the physics of every env in one call, by a back end
  (:class:`~gym_morph.vector.physics.PhysicsBackend`) of the physics engine that ``engine``
  names in the registry (:mod:`gym_morph.vector.engine_registry`). On ``"mujoco"`` (the
  default): ``mujoco.batch`` (:mod:`gym_morph.vector.batched_physics`) for the robots whose step
  reads only the simulation's state (the Hopper and the Walker); for the Ant, whose step reads
  ``cfrc_ext`` (computed by ``mj_rnePostConstraint``, which the batch does not run),
  ``mj_step`` and ``mj_rnePostConstraint`` on each env's own ``MjData`` on a pool of threads
  (:mod:`gym_morph.vector.threaded_physics`). On ``"warp"``: every robot on MuJoCo Warp, all
  the worlds in one call on a GPU or on Warp's CPU device (:mod:`gym_morph.vector.warp_physics`);
- the robot's step (observation, reward terms, health, termination, instability) for the whole
  batch in numpy, by the robot module's :class:`~gym_morph.envs.base.BatchStep`, the batched
  twin of the env's ``step``; truncation after the registration's episode length;
- resets by the envs' own ``reset`` (reset noise, the next design from the env's sampler).
"""

from __future__ import annotations

import importlib
import os
import warnings
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.envs.registration import load_env_creator
from numpy.typing import NDArray

from gym_morph.design import DesignSpace
from gym_morph.envs.base import BatchStep, MorphMujocoEnv
from gym_morph.registration import ENV_IDS
from gym_morph.vector.engine_registry import DEFAULT_ENGINE, engine_names, get_engine
from gym_morph.vector.physics import PhysicsBackend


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


class Batch:
    """The engine of both vector envs: the envs, their physics, the batched step, the time limit.

    Args:
        env_id: A Morph id.
        n_envs: Number of envs.
        n_threads: Threads that step the physics; None: :func:`default_threads`.
        max_episode_steps: Truncation; None: the registration's (a ``max_episode_steps`` in
            ``env_kwargs``, as ``gym.make`` takes it, wins).
        env_kwargs: Arguments of every env (``gym.make``'s); None: none.
        engine: A name of the engine registry (:mod:`gym_morph.vector.engine_registry`):
            ``"mujoco"`` (MuJoCo on the CPU, exact) or ``"warp"`` (MuJoCo Warp, every world in
            one call, float32; :mod:`gym_morph.vector.warp_physics`), or one registered with
            ``register_engine``.
        device: The engine's device (``"warp"``'s: None, a GPU where there is one, else the
            CPU); must be None for an engine that takes none (``"mujoco"``).

    Raises:
        ValueError: For an unknown id or engine (the message lists the registered ones), a
            device the engine does not take or have, or a bad count.
        ImportError: For an engine whose optional packages are missing, with the command that
            installs them.
    """

    def __init__(
        self,
        env_id: str,
        n_envs: int,
        *,
        n_threads: int | None = None,
        max_episode_steps: int | None = None,
        env_kwargs: Mapping[str, Any] | None = None,
        engine: str = DEFAULT_ENGINE,
        device: str | None = None,
    ) -> None:
        physics_engine = get_engine(engine)
        if physics_engine.resolve_device is None and device is not None:
            takers = [n for n in engine_names() if get_engine(n).resolve_device is not None]
            choices = " or ".join(f"engine={n!r}" for n in takers) or "no registered engine"
            raise ValueError(
                f"device={device!r} is for {choices}; the {engine!r} engine runs on the CPU "
                "and takes no device"
            )
        physics_engine.require()
        resolved_device = (
            None if physics_engine.resolve_device is None else physics_engine.resolve_device(device)
        )
        if isinstance(n_envs, bool) or not isinstance(n_envs, (int, np.integer)) or n_envs < 1:
            raise ValueError(f"n_envs={n_envs!r} must be a positive integer")
        if n_threads is None:
            n_threads = default_threads(int(n_envs))
        if isinstance(n_threads, bool) or not isinstance(n_threads, (int, np.integer)):
            raise ValueError(f"n_threads={n_threads!r} must be a positive integer or None")
        if n_threads < 1:
            raise ValueError(f"n_threads={n_threads} must be >= 1 (or None for one per CPU)")
        env_class, spec = _env_class(env_id)
        env_kwargs = dict(env_kwargs or {})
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
        threads = min(int(n_threads), self.n)
        #: The engine's name (``engine``).
        self.engine = physics_engine.name
        # The engine's first back end that can step what the robot's step reads: on "mujoco",
        # the batch for the Hopper and the Walker (state-row fields only), threads over the
        # envs' own MjData for the Ant (it reads cfrc_ext, which only mj_rnePostConstraint
        # computes, and xpos).
        self.physics: PhysicsBackend = physics_engine.build(
            self.envs, self.step_twin.fields, threads, resolved_device
        )
        self.elapsed = np.zeros(self.n, np.int64)
        self.render_mode = self.envs[0].render_mode
        self.closed = False

    @property
    def design_space(self) -> DesignSpace:
        """The envs' design space."""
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
        """Close the physics back end and the envs (once; later calls do nothing)."""
        if self.closed:
            return
        self.physics.close()
        for env in self.envs:
            env.close()
        self.closed = True

    def _check_open(self) -> None:
        if self.closed:
            raise RuntimeError("this vector env is closed; make a new one")


#: The name of the previous release (kept importing; its arguments after ``n_envs`` are now
#: keyword-only).
_Batch = Batch


def __getattr__(name: str) -> Any:
    # The previous release's tuple of engine names, kept importing (PEP 562): the engines are a
    # registry now, and this reads it at each use.
    if name == "ENGINES":
        warnings.warn(
            "gym_morph.vector.engine.ENGINES is deprecated: the engines are a registry, "
            "gym_morph.vector.engine_registry (engine_names(), get_engine(), register_engine())",
            DeprecationWarning,
            stacklevel=2,
        )
        return engine_names()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
