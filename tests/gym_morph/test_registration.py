"""Registration: every Morph id, its time limit, its module id, its batched vector entry point."""

import subprocess
import sys
import textwrap

import gymnasium as gym
import pytest
from gymnasium.envs.registration import load_env_creator

import gym_morph
from gym_morph.registration import (
    DEPRECATED_ENV_IDS,
    INCLINE_DEG,
    MAX_EPISODE_STEPS,
    VECTOR_ENTRY_POINTS,
)
from gym_morph.robot_registry import robot_entries
from gym_morph.vector import MorphVectorEnv

ENV_IDS = list(gym_morph.ENV_IDS)


def test_every_id_is_registered_with_a_time_limit():
    for version, ids in ((1, ENV_IDS), (0, DEPRECATED_ENV_IDS)):
        assert sorted(ids) == sorted(
            f"Morph{entry.name}{s}-v{version}"
            for entry in robot_entries()
            for s in ("", "-Incline")
        )
    for env_id in [*ENV_IDS, *DEPRECATED_ENV_IDS]:
        assert gym.spec(env_id).max_episode_steps == 1000


@pytest.mark.parametrize("env_id", ["MorphHopper-v0", "MorphAnt-Incline-v0"])
def test_v0_ids_keep_their_rule_and_gymnasium_says_v1_exists(env_id, caplog):
    # Gymnasium's registry warns whoever makes an id whose newer version is registered.
    with pytest.warns(DeprecationWarning, match="out of date.*v1"):
        env = gym.make(env_id)
    assert env.unwrapped.health_rule == "v0"
    newer = gym.make(env_id.replace("-v0", "-v1"))
    assert newer.unwrapped.health_rule == "v1"
    assert type(env.unwrapped) is type(newer.unwrapped)
    assert env.unwrapped.incline_deg == newer.unwrapped.incline_deg
    # gym.make_vec's batched envs (the ids' vector entry points) keep each version's rule.
    for make_id, rule in ((env_id, "v0"), (env_id.replace("-v0", "-v1"), "v1")):
        venv = gym.make_vec(make_id, num_envs=1)
        assert venv.unwrapped.envs[0].health_rule == rule
        venv.close()


def test_an_unknown_health_rule_is_refused():
    with pytest.raises(ValueError, match="health_rule='v2' is not one of"):
        gym.make("MorphHopper-v1", health_rule="v2")


def test_fresh_process_can_make_an_env_by_module_id():
    code = textwrap.dedent(
        """
        import gymnasium as gym
        env = gym.make("gym_morph:MorphAnt-Incline-v1")
        obs, info = env.reset(seed=0)
        print(obs.shape[0], len(info["design"]))
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["130", "25"]


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_vector_entry_point_resolves_to_the_batched_vector_env(env_id):
    spec = gym.spec(env_id)
    assert spec.vector_entry_point == VECTOR_ENTRY_POINTS[env_id]
    assert callable(load_env_creator(spec.vector_entry_point))
    venv = gym.make_vec(env_id, num_envs=1)
    try:
        assert isinstance(venv.unwrapped, MorphVectorEnv)
        assert venv.unwrapped._batch.max_episode_steps == MAX_EPISODE_STEPS
        incline = venv.unwrapped.envs[0].incline_deg
        assert incline == (INCLINE_DEG if "-Incline-" in env_id else 0.0)
        assert venv.unwrapped.envs[0].health_rule == "v1"
    finally:
        venv.close()
