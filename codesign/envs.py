"""Training envs for co-design: picklable factories, the design-API check, observation scaling."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import partial
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecEnv, VecNormalize

import gym_morph  # noqa: F401  (registers the Morph ids in every process that unpickles this)
from gym_morph import DesignSpace
from gym_morph.vector import batchable
from gym_morph.vector.sb3 import MorphVecEnv
from gym_morph.vector.warp_physics import warp_available


def make_env(env_id: str, **kwargs: Any) -> gym.Env:
    """``gym.make(env_id)``, importable by subprocess workers (it registers gym_morph first)."""
    return gym.make(env_id, **kwargs)


#: Env keywords a run cannot take from ``env_kwargs``, and why: the method chooses the body, and
#: the policy and its observation scaling (:class:`DesignVecNormalize`) expect the design at the
#: end of the observation.
RESERVED_ENV_KWARGS = {
    "design": "the body is what the method chooses",
    "design_in_obs": "the policy and its observation scaling expect the design in the observation",
}


def check_env_kwargs(env_kwargs: Any) -> dict[str, Any]:
    """``env_kwargs`` as a dict (None is ``{}``), or a ValueError saying what is wrong.

    Only the form is checked here; :func:`check_design_env` makes an env with them.
    """
    if env_kwargs is None:
        return {}
    if not isinstance(env_kwargs, Mapping) or not all(isinstance(k, str) for k in env_kwargs):
        raise ValueError(
            f"env_kwargs={env_kwargs!r} must be a mapping of keyword names to values, such as "
            '{"healthy_reward": 0.5}'
        )
    reserved = sorted(set(env_kwargs) & set(RESERVED_ENV_KWARGS))
    if reserved:
        why = "; ".join(f"{k}: {RESERVED_ENV_KWARGS[k]}" for k in reserved)
        raise ValueError(f"env_kwargs cannot set {reserved} ({why})")
    return dict(env_kwargs)


def check_design_env(env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> DesignSpace:
    """Make one env of ``env_id`` (with ``env_kwargs``) and return its design space.

    Raises:
        ValueError: If the id is unknown, the env refuses a keyword of ``env_kwargs``, or the env
            lacks the design API of gym_morph (``design_space``, ``set_design``,
            ``set_design_sampler``).
    """
    env_kwargs = check_env_kwargs(env_kwargs)
    try:
        env = make_env(env_id, **env_kwargs)
    except gym.error.Error as err:
        morph = ", ".join(gym_morph.ENV_IDS)
        raise ValueError(
            f"unknown env id {env_id!r} ({err}); the Morph envs are: {morph}"
        ) from None
    except (TypeError, ValueError) as err:
        if not env_kwargs:
            raise
        raise ValueError(
            f"{env_id} refuses env_kwargs={env_kwargs!r}: {err}; give keywords its "
            "constructor takes (the env class's docstring lists them under Arguments)"
        ) from None
    try:
        u = env.unwrapped
        missing = [
            a for a in ("design_space", "set_design", "set_design_sampler") if not hasattr(u, a)
        ]
        if missing:
            raise ValueError(
                f"{env_id} has no design API (missing {missing}): co-design needs an env whose "
                "body is a design parameter, such as MorphHopper-v1"
            )
        return u.design_space
    finally:
        env.close()


def _warp_vec(env_id: str, n_envs: int, **env_kwargs: Any) -> VecEnv:
    # A run's output is its progress bar: Warp's banner (``quiet``) and its line per kernel
    # module it loads (``log_level`` INFO) are not shown. MorphVecEnv itself leaves Warp's
    # settings to the program.
    if warp_available():
        import warp

        warp.config.quiet = True
        warp.config.log_level = warp.LOG_WARNING
    return MorphVecEnv(env_id, n_envs, engine="warp", **env_kwargs)


def _wrappers_vec(vec_class: type[VecEnv], env_id: str, n_envs: int, **env_kwargs: Any) -> VecEnv:
    return vec_class([partial(_monitored, env_id, **env_kwargs) for _ in range(n_envs)])


#: The vector envs a run can train on, by name: ``batch`` steps all bodies in one call
#: (:class:`gym_morph.vector.sb3.MorphVecEnv`, the Morph envs only, bit-identical to ``dummy``);
#: ``dummy`` and ``subproc`` are SB3's DummyVecEnv and SubprocVecEnv over Monitor-wrapped envs,
#: for any env with the design API; ``warp`` is ``batch`` on MuJoCo Warp's engine (float32, every
#: body in one call on a GPU where there is one; ``pip install "gym-morph[warp]"``). Each builds
#: ``n_envs`` envs of an id, made with the env keywords: ``f(env_id, n_envs, **env_kwargs)``.
VECS: dict[str, Callable[..., VecEnv]] = {
    "batch": MorphVecEnv,
    "warp": _warp_vec,
    "dummy": partial(_wrappers_vec, DummyVecEnv),
    "subproc": partial(_wrappers_vec, SubprocVecEnv),
}
#: The name that picks a vector env for the env id: ``batch`` where it can run it (the Morph
#: envs), ``dummy`` otherwise (see :func:`resolve_vec`).
AUTO_VEC = "auto"
#: The vector env a run uses unless told otherwise.
DEFAULT_VEC = AUTO_VEC
#: Torch threads of a training process: the networks are small, and one thread is faster than
#: several that fight the envs for the cores.
TORCH_THREADS = 1


def resolve_vec(env_id: str, vec: str) -> str:
    """The name in :data:`VECS` of the vector env ``vec`` means for ``env_id``.

    Raises:
        ValueError: If ``vec`` is neither a name of :data:`VECS` nor :data:`AUTO_VEC`.
    """
    if vec == AUTO_VEC:
        return "batch" if batchable(env_id) else "dummy"
    if vec not in VECS:
        raise ValueError(f"vec={vec!r} must be {AUTO_VEC!r} or one of {list(VECS)}")
    return vec


def make_vec_env(
    env_id: str,
    n_envs: int,
    vec: str = DEFAULT_VEC,
    seed: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> VecEnv:
    """``n_envs`` envs of ``env_id``, made with ``env_kwargs``, in the vector env named ``vec``
    (see :func:`resolve_vec`).

    Raises:
        ValueError: If ``vec`` is not a name of :data:`VECS` or :data:`AUTO_VEC`, or ``batch``
            is asked for an env that is not a Morph env.
    """
    venv: VecEnv = VECS[resolve_vec(env_id, vec)](env_id, n_envs, **dict(env_kwargs or {}))
    if seed is not None:
        venv.seed(seed)
    return venv


def _monitored(env_id: str, **env_kwargs: Any) -> gym.Env:
    return Monitor(make_env(env_id, **env_kwargs))


class DesignVecNormalize(VecNormalize):
    """``VecNormalize`` that leaves the design part of the observation alone.

    The design is already in [-1, 1] and differs across envs by construction; normalizing it
    by running statistics would blur exactly what the policy should read (the paper normalizes
    everything but the design).

    Args:
        venv: The envs.
        design_dim: Length of the design part at the end of each observation.
        **kwargs: ``VecNormalize``'s.
    """

    def __init__(self, venv: VecEnv, design_dim: int, **kwargs: Any) -> None:
        super().__init__(venv, **kwargs)
        self.design_dim = design_dim

    def _normalize_obs(self, obs: np.ndarray, obs_rms: Any) -> np.ndarray:
        normalized = super()._normalize_obs(obs, obs_rms)
        if self.design_dim:
            normalized[..., -self.design_dim :] = obs[..., -self.design_dim :]
        return normalized
