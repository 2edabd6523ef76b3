"""benchmarks/episode_ends.py: which health check it names for an episode's end, and the
episodes it cuts at the default body's upper bound."""

import gymnasium as gym
import numpy as np
import pytest

import gym_morph  # noqa: F401  (registers the ids)
from benchmarks.episode_ends import ending


def placed(env_id, index, value, design=None):
    """The unwrapped env of ``env_id`` reset, with qpos[index] set to ``value``."""
    env = gym.make(env_id)
    unwrapped = env.unwrapped
    if design is not None:
        unwrapped.set_design(design)
    env.reset(seed=0)
    qpos = unwrapped.data.qpos.copy()
    qpos[index] = value
    unwrapped.set_state(qpos, unwrapped.data.qvel.copy())
    return unwrapped


@pytest.mark.parametrize(
    ("env_id", "index", "value", "expected"),
    [
        ("MorphHopper-Incline-v1", 1, 0.3, "low"),  # the torso's height
        ("MorphHopper-v1", 2, 1.0, "angle"),  # the torso's angle
        ("MorphWalker-v1", 1, 2.5, "high"),
        ("MorphAnt-v1", 2, 0.1, "low"),
        ("MorphAnt-Incline-v1", 2, 5.0, "high"),
    ],
)
def test_it_names_the_check_that_ended_the_episode(env_id, index, value, expected):
    env = placed(env_id, index, value)
    assert not env.is_healthy
    assert ending(env, truncated=False) == expected
    assert ending(env, truncated=True) == "full"


def test_an_ant_with_a_long_ankle_has_a_higher_upper_bound_than_the_default_body():
    # The limit the robots report measures: one long ankle raises the Ant's v1 upper bound, so a
    # height that ends the default body's episode is healthy for that body.
    env = gym.make("MorphAnt-v1").unwrapped
    space = env.design_space
    design = space.default.copy()
    design[space.index("leg1_ankle_length")] = space.high[space.index("leg1_ankle_length")]
    long_ankle = placed("MorphAnt-v1", 2, 1.05, design)
    assert long_ankle.healthy_z_bounds[1] > 1.05
    assert long_ankle.is_healthy
    assert not placed("MorphAnt-v1", 2, 1.05).is_healthy
    assert np.isclose(env.healthy_z_bounds[1], 1.0)
