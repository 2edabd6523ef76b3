"""MorphVecEnv: exactly DummyVecEnv over Monitor(gym.make), through Stable-Baselines3's API."""

import subprocess
import sys
import textwrap

import numpy as np
import pytest
from stable_baselines3.common.monitor import Monitor

import gym_morph
from gym_morph import UniformDesignSampler
from gym_morph.registration import MAX_EPISODE_STEPS
from gym_morph.vector.sb3 import MorphVecEnv
from tests.gym_morph.vector.compare import assert_same, assert_same_runs, reference

ENV_IDS = list(gym_morph.ENV_IDS)


@pytest.mark.heavy
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_same_as_dummy_vec_env_over_monitor(env_id):
    # A new design every episode, resets mid-run with new seeds, and a time limit short enough
    # for both kinds of episode end to come often (random Hopper and Walker bodies fall in about
    # 20 steps, the Ant seldom does).
    kwargs = {"max_episode_steps": 60 if "Ant" in env_id else 20}
    ref = reference(env_id, 4, **kwargs)
    new = MorphVecEnv(env_id, 4, n_threads=2, **kwargs)
    try:
        episodes, truncations, _ = assert_same_runs(ref, new, 600, seed=3, reseed_at=250)
    finally:
        new.close()
    assert episodes >= 30 and truncations >= 4
    infos = new.reset_infos
    assert len({tuple(info["design"]) for info in infos}) == 4  # one body per env


@pytest.mark.heavy
def test_same_with_any_thread_count_and_the_registered_time_limit():
    # Hopper episodes that cannot fall run into the 1000-step limit of the registration.
    kwargs = {"terminate_when_unhealthy": False}
    for n_threads in (1, 3):
        ref = reference("MorphHopper-v1", 3, **kwargs)
        new = MorphVecEnv("MorphHopper-v1", 3, n_threads=n_threads, **kwargs)
        episodes, truncations, _ = assert_same_runs(ref, new, MAX_EPISODE_STEPS + 5, seed=1)
        assert new.n_threads == n_threads
        new.close()
        assert episodes == truncations == 3


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("MorphHopper-v1", {"joint_limit_cost_weight": 0.2, "design_in_obs": False}),
        (
            "MorphWalker-Incline-v1",
            {"exclude_current_positions_from_observation": False, "max_episode_steps": 50},
        ),
        (
            "MorphAnt-v1",
            {
                "include_cfrc_ext_in_observation": False,
                "main_body": "torso",
                "joint_limit_cost_weight": 0.2,
                "terminate_when_unhealthy": False,
                "max_episode_steps": 40,
            },
        ),
    ],
)
def test_same_with_other_env_arguments(env_id, kwargs):
    new = MorphVecEnv(env_id, 3, n_threads=2, **kwargs)
    episodes, _, costs = assert_same_runs(reference(env_id, 3, **kwargs), new, 150, seed=8)
    new.close()
    assert episodes >= 6
    assert costs > 0 or "joint_limit_cost_weight" not in kwargs


def test_constructor_seed_and_sb3_api():
    venv = MorphVecEnv("MorphWalker-v1", 3, seed=5)
    ref = reference("MorphWalker-v1", 3)
    ref.seed(5)
    assert_same(ref.reset(), venv.reset())
    assert venv.num_envs == 3 and venv.observation_space == ref.observation_space
    space = venv.get_attr("design_space")[0]
    assert space == ref.get_attr("design_space")[0]
    assert venv.get_attr("design_space", indices=[1]) == [space]
    assert venv.env_is_wrapped(Monitor) == [True] * 3
    assert venv.env_method("set_design", space.high, indices=[2]) == [None]
    venv.reset()
    np.testing.assert_array_equal(venv.reset_infos[2]["design"], space.high)
    np.testing.assert_array_equal(venv.reset_infos[0]["design"], space.default)
    venv.close()
    with pytest.raises(RuntimeError, match="step"):
        MorphVecEnv("MorphWalker-v1", 2).step(np.zeros((2, 6), np.float32))


@pytest.mark.parametrize(
    "design, error", [({"leg_length": 2.0}, ValueError), ({"shin": 0.3}, KeyError)]
)
def test_bad_designs_are_refused_before_any_env_changes(design, error):
    venv = MorphVecEnv("MorphHopper-v1", 3, seed=0)
    space = venv.get_attr("design_space")[0]
    venv.env_method("set_design", space.low)
    with pytest.raises(error):
        venv.env_method("set_design", design)
    with pytest.raises(TypeError, match="callable"):
        venv.env_method("set_design_sampler", "not a sampler")
    venv.reset()
    for info in venv.reset_infos:  # the last valid request stands, in every env
        np.testing.assert_array_equal(info["design"], space.low)

    def bad_sampler(rng):
        return design

    venv.env_method("set_design_sampler", bad_sampler)
    with pytest.raises(error):
        for _ in range(100):  # the first episode end draws a design
            venv.step(np.ones((3, 3), np.float32))
    assert [list(d) for d in venv.get_attr("design")] == [list(space.low)] * 3
    with pytest.raises(RuntimeError, match="reset"):
        venv.step(np.ones((3, 3), np.float32))
    venv.env_method("set_design_sampler", UniformDesignSampler(space))
    venv.reset()
    venv.step(np.ones((3, 3), np.float32))
    venv.close()


@pytest.mark.heavy
def test_render_tiles_every_envs_frame():
    kwargs = {"render_mode": "rgb_array", "width": 64, "height": 48}
    venv = MorphVecEnv("MorphHopper-v1", 2, seed=0, **kwargs)
    venv.reset()
    frame = venv.render()
    assert frame.shape == (2 * 48, 64, 3) and frame.std() > 5  # SB3 tiles them
    venv.close()


def test_the_previous_releases_import_still_works_lazily_with_a_warning():
    code = textwrap.dedent(
        """
        import sys, warnings
        import gym_morph.vector
        assert "stable_baselines3" not in sys.modules, "gym_morph.vector imported SB3"
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            from gym_morph.vector import MorphVecEnv
        from gym_morph.vector.sb3 import MorphVecEnv as moved
        assert MorphVecEnv is moved
        # Importing SB3 may warn of its own things; ours is the one naming the new path.
        ours = [w for w in caught if "gym_morph.vector.sb3.MorphVecEnv" in str(w.message)]
        assert [w.category for w in ours] == [DeprecationWarning], caught
        try:
            gym_morph.vector.NoSuchName
        except AttributeError as err:
            assert "NoSuchName" in str(err)
        print("ok")
        """
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "ok"
