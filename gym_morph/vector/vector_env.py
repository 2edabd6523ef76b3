"""The Gymnasium front end of the batched engine: :class:`MorphVectorEnv`, a ``VectorEnv``.

Each Morph id's ``vector_entry_point`` (``hopper_vector_env``, ``walker_vector_env``,
``ant_vector_env``: one ``<robot>_vector_env`` per registered robot, made on first use), which
``gym.make_vec`` uses by default.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from gym_morph.design import DesignSpace
from gym_morph.envs.base import MorphMujocoEnv
from gym_morph.registration import VERSION, robot_env_ids, vector_entry_point_name
from gym_morph.robot_registry import robot_entries
from gym_morph.vector.engine import Batch
from gym_morph.vector.engine_registry import DEFAULT_ENGINE


class MorphVectorEnv(VectorEnv):
    """``num_envs`` Morph envs stepped as one batch: a Gymnasium ``VectorEnv``.

    The engine of :class:`~gym_morph.vector.sb3.MorphVecEnv` behind Gymnasium's vector API, and
    each Morph id's ``vector_entry_point``: ``gym.make_vec("MorphHopper-v1", num_envs=8,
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
        engine: A physics engine of the registry (:mod:`gym_morph.vector.engine_registry`):
            ``"mujoco"`` (the default, exact) or ``"warp"`` (MuJoCo Warp, float32), as
            :class:`~gym_morph.vector.sb3.MorphVecEnv`'s.
        device: The engine's device (Warp's for ``engine="warp"``; None: a GPU where there is
            one); None for ``"mujoco"``.
        **env_kwargs: Arguments of every env, as ``gym.make`` takes them.
    """

    def __init__(
        self,
        env_id: str,
        num_envs: int,
        n_threads: int | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        engine: str = DEFAULT_ENGINE,
        device: str | None = None,
        **env_kwargs: Any,
    ) -> None:
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self._batch = Batch(
            env_id,
            num_envs,
            n_threads=n_threads,
            max_episode_steps=max_episode_steps,
            env_kwargs=env_kwargs,
            engine=engine,
            device=device,
        )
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


def _vector_entry_point(env_id: str) -> Callable[..., MorphVectorEnv]:
    def make(num_envs: int = 1, **kwargs: Any) -> MorphVectorEnv:
        return MorphVectorEnv(env_id, num_envs, **kwargs)

    return make


def __getattr__(name: str) -> Any:
    # The ``vector_entry_point`` of every id of a registered robot, by the name registration
    # gives it (``hopper_vector_env``, ...): ``gym.make_vec`` passes the id's kwargs, an incline
    # and a health rule among them, but not the id, so each robot has its own (PEP 562: made on
    # first use, so that a robot registered later has one too).
    for entry in robot_entries():
        if name == vector_entry_point_name(entry.name):
            make = _vector_entry_point(robot_env_ids(entry.name, VERSION)[0])
            globals()[name] = make
            return make
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
