"""Registration of the Morph env ids with Gymnasium (done on ``import gym_morph``)."""

from __future__ import annotations

import gymnasium as gym

#: Slope of the ``-Incline`` envs, in degrees (the paper's).
INCLINE_DEG = 5.0
#: Episode length of every Morph env, as their v5 twins.
MAX_EPISODE_STEPS = 1000
#: The version of the current ids, and the health rule of each version (``health_rule``).
VERSION = 1
HEALTH_RULE_OF_VERSION = {0: "v0", 1: "v1"}

#: id -> (entry point, v5 twin) of the current (v1) ids. The twin is the Gymnasium env the level
#: id reproduces at the default design.
ENV_IDS: dict[str, tuple[str, str]] = {}
#: The same for the deprecated v0 ids, kept so that every record made on them reproduces: their
#: health rule lets some bodies rest healthy on a knee (``docs/envs.md``, 'Health rules').
DEPRECATED_ENV_IDS: dict[str, tuple[str, str]] = {}
#: id -> its ``vector_entry_point``: the batched Gymnasium vector env of
#: :mod:`gym_morph.vector.vector_env`, which ``gym.make_vec`` uses unless told
#: ``vectorization_mode="sync"`` or ``"async"``.
VECTOR_ENTRY_POINTS: dict[str, str] = {}
for _robot, _cls, _twin in (
    ("Hopper", "MorphHopperEnv", "Hopper-v5"),
    ("Walker", "MorphWalkerEnv", "Walker2d-v5"),
    ("Ant", "MorphAntEnv", "Ant-v5"),
):
    for _version, _table in ((VERSION, ENV_IDS), (0, DEPRECATED_ENV_IDS)):
        for _id in (f"Morph{_robot}-v{_version}", f"Morph{_robot}-Incline-v{_version}"):
            _table[_id] = (f"gym_morph.envs:{_cls}", _twin)
            VECTOR_ENTRY_POINTS[_id] = f"gym_morph.vector.vector_env:{_robot.lower()}_vector_env"


def env_version(env_id: str) -> int:
    """The version of a Morph id (``"MorphHopper-v1"`` -> 1; a ``module:`` prefix is allowed)."""
    return int(env_id.rpartition("-v")[2])


def register_envs() -> None:
    """Register every Morph id, current and deprecated; safe to call more than once.

    Gymnasium's registry then warns whoever makes a v0 id that a newer version exists.
    """
    for env_id, (entry_point, _) in {**ENV_IDS, **DEPRECATED_ENV_IDS}.items():
        if env_id in gym.registry:
            continue
        kwargs: dict[str, object] = {"health_rule": HEALTH_RULE_OF_VERSION[env_version(env_id)]}
        if "-Incline-" in env_id:
            kwargs["incline_deg"] = INCLINE_DEG
        gym.register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=VECTOR_ENTRY_POINTS[env_id],
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=kwargs,
        )
