"""The robot registry: every table of robots is read from it, and a new robot is one record."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.envs.registration import load_env_creator

from gym_morph import robot_registry
from gym_morph.envs import MorphHopperEnv
from gym_morph.poses import POSES
from gym_morph.registration import (
    DEPRECATED_ENV_IDS,
    ENV_IDS,
    ROBOTS,
    VECTOR_ENTRY_POINTS,
    register_envs,
    robot_env_ids,
)
from gym_morph.robot_registry import RobotEntry, register_robot, robot_entries, robot_entry
from gym_morph.robots import Hopper, get_robot
from gym_morph.vector import MorphVectorEnv


def test_the_shipped_robots_are_registered_in_order():
    assert [entry.name for entry in ROBOTS] == ["Hopper", "Walker", "Ant"]
    assert robot_entries()[: len(ROBOTS)] == ROBOTS


@pytest.mark.parametrize("entry", robot_entries(), ids=lambda entry: entry.name)
def test_the_registry_is_what_the_ids_the_bodies_and_the_poses_are_made_of(entry):
    for version, table in ((1, ENV_IDS), (0, DEPRECATED_ENV_IDS)):
        for env_id in robot_env_ids(entry.name, version):
            assert table[env_id] == (entry.entry_point, entry.twin)
            spec = gym.spec(env_id)
            assert spec.entry_point == entry.entry_point
            assert load_env_creator(spec.entry_point) is entry.env_class
            assert spec.vector_entry_point == VECTOR_ENTRY_POINTS[env_id]
            assert callable(load_env_creator(spec.vector_entry_point))
    assert entry.env_class.robot_name == entry.robot.name == entry.name
    assert entry.env_class.batch_step is not None
    assert isinstance(get_robot(entry.name), entry.robot)
    assert POSES[entry.name] == entry.poses
    gym.spec(entry.twin)  # the twin is a Gymnasium id


def test_every_id_belongs_to_a_registered_robot():
    ids = {i for entry in robot_entries() for v in (1, 0) for i in robot_env_ids(entry.name, v)}
    assert set(ENV_IDS) | set(DEPRECATED_ENV_IDS) == ids == set(VECTOR_ENTRY_POINTS)
    assert list(POSES) == [entry.name for entry in robot_entries()]


def test_unknown_and_inconsistent_robots_are_refused():
    with pytest.raises(ValueError, match="unknown robot 'Snake'; choose one of.*'Hopper'"):
        get_robot("Snake")
    with pytest.raises(ValueError, match="'Hopper' is already registered"):
        register_robot(robot_entry("Hopper"))
    with pytest.raises(ValueError, match="Hopper.name is 'Hopper'; it must be the same"):
        register_robot(RobotEntry("Hopper2", Hopper, MorphHopperEnv, "Hopper-v5"))
    assert "Hopper2" not in POSES


@pytest.fixture
def registries_restored():
    """Undo what a test registers: the robot registry, the id tables and Gymnasium's."""
    tables = [robot_registry._ROBOTS, ENV_IDS, DEPRECATED_ENV_IDS, VECTOR_ENTRY_POINTS]
    tables.append(gym.registry)
    saved = [dict(table) for table in tables]
    yield
    for table, content in zip(tables, saved):
        table.clear()
        table.update(content)


class _StiltBody(Hopper):
    name = "Stilt"


class _MorphStiltEnv(MorphHopperEnv):
    robot_name = "Stilt"
    batch_step = MorphHopperEnv.batch_step


def test_a_new_robot_is_one_record_and_every_table_has_it(registries_restored):
    # The robot's module declares the record; registering it is all the rest needs.
    entry = register_robot(RobotEntry("Stilt", _StiltBody, _MorphStiltEnv, "Hopper-v5"))
    register_envs()
    assert entry.entry_point == f"{__name__}:_MorphStiltEnv"
    assert "MorphStilt-v1" in ENV_IDS and "MorphStilt-Incline-v0" in DEPRECATED_ENV_IDS
    assert POSES["Stilt"] == ()
    env = gym.make("MorphStilt-Incline-v1")
    assert isinstance(env.unwrapped, _MorphStiltEnv) and env.unwrapped.incline_deg == 5.0
    obs, _ = env.reset(seed=0)
    env.close()
    venv = gym.make_vec("MorphStilt-Incline-v1", num_envs=2)
    try:
        assert isinstance(venv.unwrapped, MorphVectorEnv)
        batch_obs, _ = venv.reset(seed=0)
        np.testing.assert_array_equal(batch_obs[0], obs)
    finally:
        venv.close()
