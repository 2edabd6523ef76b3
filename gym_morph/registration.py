"""Registration of the Morph env ids with Gymnasium (done on ``import gym_morph``)."""

from __future__ import annotations

import gymnasium as gym

#: Slope of the ``-Incline`` envs, in degrees (the paper's).
INCLINE_DEG = 5.0
#: Episode length of every Morph env, as their v5 twins.
MAX_EPISODE_STEPS = 1000

#: id -> (entry point, v5 twin). The twin is the Gymnasium env the level id reproduces.
ENV_IDS: dict[str, tuple[str, str]] = {}
#: id -> its ``vector_entry_point``: the batched Gymnasium vector env of
#: :mod:`gym_morph.vector.vector_env`, which ``gym.make_vec`` uses unless told
#: ``vectorization_mode="sync"`` or ``"async"``.
VECTOR_ENTRY_POINTS: dict[str, str] = {}
for _robot, _cls, _twin in (
    ("Hopper", "MorphHopperEnv", "Hopper-v5"),
    ("Walker", "MorphWalkerEnv", "Walker2d-v5"),
    ("Ant", "MorphAntEnv", "Ant-v5"),
):
    for _id in (f"Morph{_robot}-v0", f"Morph{_robot}-Incline-v0"):
        ENV_IDS[_id] = (f"gym_morph.envs:{_cls}", _twin)
        VECTOR_ENTRY_POINTS[_id] = f"gym_morph.vector.vector_env:{_robot.lower()}_vector_env"


def register_envs() -> None:
    """Register every Morph id; safe to call more than once."""
    for env_id, (entry_point, _) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        kwargs = {"incline_deg": INCLINE_DEG} if "-Incline-" in env_id else {}
        gym.register(
            id=env_id,
            entry_point=entry_point,
            vector_entry_point=VECTOR_ENTRY_POINTS[env_id],
            max_episode_steps=MAX_EPISODE_STEPS,
            kwargs=kwargs,
        )
