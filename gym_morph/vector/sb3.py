"""The Stable-Baselines3 front end of the batched engine: :class:`MorphVecEnv`, a ``VecEnv``.

It is the only module of :mod:`gym_morph.vector` that imports Stable-Baselines3: import it as
``from gym_morph.vector.sb3 import MorphVecEnv``.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)

from gym_morph.envs.base import MorphMujocoEnv
from gym_morph.vector.engine import Batch
from gym_morph.vector.engine_registry import DEFAULT_ENGINE


class MorphVecEnv(VecEnv):
    """``n_envs`` Morph envs stepped as one batch: a Stable-Baselines3 ``VecEnv``.

    It behaves as ``DummyVecEnv([lambda: Monitor(gym.make(env_id, **env_kwargs))] * n_envs)``,
    bit for bit: the same observations, float32 rewards, dones and infos (``episode`` with
    Monitor's ``r`` and ``l``, ``terminal_observation``, ``TimeLimit.truncated``, ``design``,
    ``design_info``, the reward terms, ``sim_unstable``), auto-reset inside ``step`` with each
    env's design sampler, and ``seed(s)`` giving env ``i`` the seed ``s + i`` at the next reset.
    Only Monitor's ``t`` (wall time) differs. The physics of the envs runs on ``n_threads``
    threads (see :mod:`gym_morph.vector.engine`); the rest of the step is numpy over the batch.

    ``env_method("set_design", ...)``, ``env_method("set_design_sampler", ...)`` and
    ``get_attr("design_space")`` reach the envs themselves, as through DummyVecEnv's wrappers;
    ``set_attr`` sets an attribute of the envs. A diverging simulation ends its own env's
    episode (``sim_unstable``) and no other's. :meth:`close` stops the threads.

    Args:
        env_id: A Morph id (``MorphHopper-v1``, ..., ``MorphAnt-Incline-v1``).
        n_envs: Number of envs.
        seed: If given, env ``i`` is reset with ``seed + i`` at the first reset.
        n_threads: Threads that step the physics (the caller's included); None: one per CPU
            that the process may use, at most ``n_envs``.
        engine: A physics engine of the registry (:mod:`gym_morph.vector.engine_registry`):
            ``"mujoco"`` (the default: MuJoCo on the CPU, bit for bit as DummyVecEnv) or
            ``"warp"``: MuJoCo Warp steps every env's body in one call, in float32, on
            ``device`` (``pip install "gym-morph[warp]"``; see
            :mod:`gym_morph.vector.warp_physics` for what differs); or one added with
            ``register_engine``.
        device: The engine's device: Warp's for ``engine="warp"`` (``"cuda:0"``, ``"cpu"``;
            None: a GPU where there is one, else the CPU); None for ``"mujoco"``.
        **env_kwargs: Arguments of every env, as ``gym.make(env_id, **env_kwargs)`` takes them.

    Raises:
        ValueError: If ``env_id`` is not a Morph id, or ``n_envs`` or ``n_threads`` is not a
            positive integer, or ``engine`` (the message lists the registered engines) or
            ``device`` is not one; or as the env's constructor on bad arguments.
        ImportError: For an engine whose optional packages are missing (``engine="warp"``
            without MuJoCo Warp), with the command that installs them.
    """

    def __init__(
        self,
        env_id: str,
        n_envs: int,
        seed: int | None = None,
        n_threads: int | None = None,
        engine: str = DEFAULT_ENGINE,
        device: str | None = None,
        **env_kwargs: Any,
    ) -> None:
        self._batch = Batch(
            env_id,
            n_envs,
            n_threads=n_threads,
            env_kwargs=env_kwargs,
            engine=engine,
            device=device,
        )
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
