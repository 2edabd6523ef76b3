"""Registration of the robots and of their Morph env ids with Gymnasium (on ``import gym_morph``).

:data:`ROBOTS` lists the shipped robots' entries (each declared by its robot's module), which are
registered in the robot registry (:mod:`gym_morph.robot_registry`) here, in this order; every id
table below is made from that registry, one row per id of every registered robot.
"""

from __future__ import annotations

import gymnasium as gym

from gym_morph.envs.ant import ANT
from gym_morph.envs.planar import HOPPER, WALKER
from gym_morph.robot_registry import RobotEntry, register_robot, robot_entries

#: Slope of the ``-Incline`` envs, in degrees (the paper's).
INCLINE_DEG = 5.0
#: Episode length of every Morph env, as their v5 twins.
MAX_EPISODE_STEPS = 1000
#: The version of the current ids, and the health rule of each version (``health_rule``).
VERSION = 1
HEALTH_RULE_OF_VERSION = {0: "v0", 1: "v1"}

#: The shipped robots, in the order of their ids (a new robot's entry goes here).
ROBOTS: tuple[RobotEntry, ...] = (HOPPER, WALKER, ANT)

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


def robot_env_ids(robot: str, version: int = VERSION) -> tuple[str, str]:
    """The level and the ``-Incline`` id of robot ``robot`` at ``version``."""
    return f"Morph{robot}-v{version}", f"Morph{robot}-Incline-v{version}"


def vector_entry_point_name(robot: str) -> str:
    """The name, in :mod:`gym_morph.vector.vector_env`, of robot ``robot``'s vector entry point
    (``"hopper_vector_env"``)."""
    return f"{robot.lower()}_vector_env"


def env_version(env_id: str) -> int:
    """The version of a Morph id (``"MorphHopper-v1"`` -> 1; a ``module:`` prefix is allowed)."""
    return int(env_id.rpartition("-v")[2])


def _add_ids(entry: RobotEntry) -> None:
    vector_entry_point = f"gym_morph.vector.vector_env:{vector_entry_point_name(entry.name)}"
    for version, table in ((VERSION, ENV_IDS), (0, DEPRECATED_ENV_IDS)):
        for env_id in robot_env_ids(entry.name, version):
            table[env_id] = (entry.entry_point, entry.twin)
            VECTOR_ENTRY_POINTS[env_id] = vector_entry_point


def register_envs() -> None:
    """Register every Morph id of every registered robot, current and deprecated; safe to call
    more than once (after :func:`~gym_morph.robot_registry.register_robot`, it adds that
    robot's ids).

    Gymnasium's registry then warns whoever makes a v0 id that a newer version exists.
    """
    for entry in robot_entries():
        _add_ids(entry)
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


for _entry in ROBOTS:
    register_robot(_entry)
    _add_ids(_entry)
