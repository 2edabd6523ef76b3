"""The batched vector envs: exactly DummyVecEnv over Monitor(gym.make), and SyncVectorEnv."""

import os
import threading

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

import gym_morph
from gym_morph import UniformDesignSampler
from gym_morph.registration import MAX_EPISODE_STEPS
from gym_morph.vector import MorphVecEnv, MorphVectorEnv

ENV_IDS = list(gym_morph.ENV_IDS)


def assert_same(a, b, where=""):
    """Equal values, bit for bit, in the same structure and key order (Monitor's ``t`` aside)."""
    if isinstance(a, dict):
        assert list(a) == list(b), (where, list(a), list(b))
        for key in a:
            if not (key == "t" and where.endswith("episode")):
                assert_same(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}[{k}]")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert_same(list(a), list(b), where)
    else:
        x, y = np.asarray(a), np.asarray(b)
        assert x.dtype == y.dtype and x.shape == y.shape, (where, x.dtype, y.dtype)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), (where, a, b)


def reference(env_id, n, **kwargs):
    return DummyVecEnv([lambda: Monitor(gym.make(env_id, **kwargs)) for _ in range(n)])


def assert_same_runs(ref, new, steps, seed, reseed_at=None):
    """Step both with the same random actions; compare everything at every step."""
    space = ref.get_attr("design_space")[0]
    for venv in (ref, new):
        venv.env_method("set_design_sampler", UniformDesignSampler(space))
        venv.seed(seed)
    assert_same(ref.reset(), new.reset(), "reset")
    assert_same(ref.reset_infos, new.reset_infos, "reset_infos")
    rng = np.random.default_rng(seed)
    shape = (ref.num_envs, *ref.action_space.shape)
    episodes = truncations = costs = 0
    for t in range(steps):
        if t == reseed_at:  # seeds reach the envs at the next reset()
            assert ref.seed(seed + 100) == new.seed(seed + 100)
            assert_same(ref.reset(), new.reset(), f"reset at {t}")
        actions = rng.uniform(-1, 1, shape).astype(np.float32)
        assert_same(ref.step(actions), new.step(actions), f"step {t}")
        assert_same(ref.reset_infos, new.reset_infos, f"reset_infos {t}")
        episodes += sum("episode" in info for info in ref.buf_infos)
        truncations += sum(info["TimeLimit.truncated"] for info in ref.buf_infos)
        costs += sum(info["reward_joint_limit"] != 0 for info in ref.buf_infos)
    return episodes, truncations, costs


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


def test_same_with_any_thread_count_and_the_registered_time_limit():
    # Hopper episodes that cannot fall run into the 1000-step limit of the registration.
    kwargs = {"terminate_when_unhealthy": False}
    for n_threads in (1, 3):
        ref = reference("MorphHopper-v0", 3, **kwargs)
        new = MorphVecEnv("MorphHopper-v0", 3, n_threads=n_threads, **kwargs)
        episodes, truncations, _ = assert_same_runs(ref, new, MAX_EPISODE_STEPS + 5, seed=1)
        assert new.n_threads == n_threads
        new.close()
        assert episodes == truncations == 3


@pytest.mark.parametrize(
    "env_id, kwargs",
    [
        ("MorphHopper-v0", {"joint_limit_cost_weight": 0.2, "design_in_obs": False}),
        (
            "MorphWalker-Incline-v0",
            {"exclude_current_positions_from_observation": False, "max_episode_steps": 50},
        ),
        (
            "MorphAnt-v0",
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
    venv = MorphVecEnv("MorphWalker-v0", 3, seed=5)
    ref = reference("MorphWalker-v0", 3)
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
        MorphVecEnv("MorphWalker-v0", 2).step(np.zeros((2, 6), np.float32))


@pytest.mark.parametrize(
    "env_id, engine",
    [
        ("MorphHopper-v0", "_BatchedPhysics"),
        ("MorphWalker-Incline-v0", "_BatchedPhysics"),
        ("MorphAnt-v0", "_ThreadedPhysics"),  # its step reads cfrc_ext: not a state-row field
    ],
)
def test_envs_handed_out_hold_their_simulation_and_writes_to_them_count(env_id, engine):
    kwargs = {"render_mode": "rgb_array", "width": 64, "height": 48}
    ref = reference(env_id, 2, **kwargs)
    new = MorphVecEnv(env_id, 2, n_threads=2, **kwargs)
    assert type(new._batch.physics).__name__ == engine
    for venv in (ref, new):
        venv.seed(4)
        venv.reset()
    rng = np.random.default_rng(4)
    for _ in range(15):
        actions = rng.uniform(-1, 1, (2, *ref.action_space.shape)).astype(np.float32)
        assert_same(ref.step(actions), new.step(actions))
    # The whole MjData, derived fields too (cfrc_ext: mj_rnePostConstraint, as do_simulation).
    for a, b in zip(ref.get_attr("data"), new.get_attr("data")):
        for name in ("time", "qpos", "qvel", "qacc", "qacc_warmstart", "xpos", "cfrc_ext"):
            assert_same(getattr(a, name), getattr(b, name), name)
    assert_same(ref.get_images(), new.get_images(), "frames")
    # A state written to an env handed out is where its next step starts, as on DummyVecEnv.
    qpos, qvel = ref.get_attr("init_qpos", [1])[0], ref.get_attr("init_qvel", [1])[0] + 0.3
    for venv in (ref, new):
        venv.env_method("set_state", qpos, qvel, indices=[1])
        venv.get_attr("data", [0])[0].qvel[:2] += 0.5
    for _ in range(5):
        actions = rng.uniform(-1, 1, (2, *ref.action_space.shape)).astype(np.float32)
        assert_same(ref.step(actions), new.step(actions))
    new.close()


@pytest.mark.usefixtures("mujoco_log_in_tmp")
def test_a_diverging_simulation_ends_its_own_episode_only():
    runs = []
    for blow_up in (False, True):
        venv = MorphVecEnv("MorphHopper-v0", 3, seed=0, n_threads=2)
        venv.reset()
        if blow_up:
            venv.get_attr("data", indices=[1])[0].qvel[:] = 1e30
        runs.append(venv.step(np.full((3, 3), 0.5, np.float32)))
        runs[-1] += (venv.step(np.zeros((3, 3), np.float32)),)
        venv.close()
    (obs_a, rew_a, done_a, info_a, _), (obs_b, rew_b, done_b, info_b, after) = runs
    for i in (0, 2):  # the others are untouched
        assert_same(obs_a[i], obs_b[i])
        assert_same([rew_a[i], done_a[i], info_a[i]], [rew_b[i], done_b[i], info_b[i]])
    assert done_b[1] and info_b[1]["sim_unstable"] and rew_b[1] == 0.0
    assert info_b[1]["reward_forward"] == 0.0 and info_b[1]["episode"]["l"] == 1
    assert np.isfinite(info_b[1]["terminal_observation"]).all() and np.isfinite(obs_b).all()
    assert not any(info["sim_unstable"] for info in after[3])  # it recovered at its reset


@pytest.mark.parametrize(
    "design, error", [({"leg_length": 2.0}, ValueError), ({"shin": 0.3}, KeyError)]
)
def test_bad_designs_are_refused_before_any_env_changes(design, error):
    venv = MorphVecEnv("MorphHopper-v0", 3, seed=0)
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


def pool_threads():
    return {t for t in threading.enumerate() if t.name.startswith("MorphVecEnv")}


def test_close_releases_the_threads():
    before = pool_threads()  # of other vector envs, if any are left
    venv = MorphVecEnv("MorphAnt-v0", 4, n_threads=3)
    venv.reset()
    for _ in range(5):
        venv.step(np.zeros((4, 8), np.float32))
    threads = pool_threads() - before
    # The caller steps too; the pool starts a second thread only when its first is still busy
    # at the next request (on a busy machine it may not be).
    assert 1 <= len(threads) <= 2
    venv.close()
    assert not any(t.is_alive() for t in threads)
    venv.close()  # again: nothing to do
    with pytest.raises(RuntimeError, match="closed"):
        venv.step(np.zeros((4, 8), np.float32))


def native_threads():
    return len(os.listdir("/proc/self/task"))


def test_close_releases_the_batchs_native_threads():
    before = native_threads()
    venv = MorphVecEnv("MorphWalker-v0", 4, n_threads=3)  # the Walker runs on mujoco.batch
    venv.reset()
    venv.step(np.zeros((4, 6), np.float32))
    assert native_threads() >= before + 2  # the caller and two more
    venv.close()
    assert native_threads() == before


@pytest.mark.parametrize(
    "args, words",
    [
        (("Hopper-v5", 2), ["Hopper-v5", "MorphHopper-v0", "DummyVecEnv"]),
        (("NoSuchEnv-v0", 2), ["NoSuchEnv-v0", "MorphAnt-v0"]),
        (("MorphHopper-v0", 0), ["n_envs=0"]),
        (("MorphHopper-v0", 2, None, 0), ["n_threads=0"]),
    ],
)
def test_bad_arguments_are_refused(args, words):
    with pytest.raises(ValueError) as info:
        MorphVecEnv(*args)
    for word in words:
        assert word in str(info.value)


def test_render_tiles_every_envs_frame():
    kwargs = {"render_mode": "rgb_array", "width": 64, "height": 48}
    venv = MorphVecEnv("MorphHopper-v0", 2, seed=0, **kwargs)
    venv.reset()
    frame = venv.render()
    assert frame.shape == (2 * 48, 64, 3) and frame.std() > 5  # SB3 tiles them
    venv.close()


def sync_and_batch(env_id, n, **kwargs):
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs=kwargs)
    batch = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    return sync, batch


@pytest.mark.parametrize(
    "env_id, mode",
    [
        ("MorphHopper-v0", AutoresetMode.NEXT_STEP),
        ("MorphWalker-Incline-v0", AutoresetMode.SAME_STEP),
        ("MorphAnt-Incline-v0", AutoresetMode.NEXT_STEP),
        ("MorphHopper-Incline-v0", AutoresetMode.DISABLED),
    ],
)
def test_gymnasium_vector_entry_point_is_sync_vector_env_exactly(env_id, mode):
    sync, batch = sync_and_batch(env_id, 3, autoreset_mode=mode)
    assert isinstance(batch.unwrapped, MorphVectorEnv)
    assert batch.metadata["autoreset_mode"] == mode == sync.metadata["autoreset_mode"]
    assert batch.observation_space == sync.observation_space
    space = batch.get_attr("design_space")[0]
    assert space == sync.get_attr("design_space")[0] == batch.unwrapped.design_space
    for venv in (sync, batch):
        venv.call("set_design_sampler", UniformDesignSampler(space))
    assert_same(sync.reset(seed=2), batch.reset(seed=2), "reset")
    rng = np.random.default_rng(2)
    ends = 0
    for t in range(300 if "Ant" not in env_id else 150):
        actions = rng.uniform(-1, 1, batch.action_space.shape).astype(np.float32)
        expected, got = sync.step(actions), batch.step(actions)
        assert_same(expected, got, f"step {t}")
        done = expected[2] | expected[3]
        ends += int(np.sum(done))
        if mode == AutoresetMode.DISABLED and done.any():
            with pytest.raises(RuntimeError, match="reset_mask"):
                batch.step(actions)
            options = {"reset_mask": done}
            assert_same(sync.reset(options=dict(options)), batch.reset(options=dict(options)))
    mask = np.array([True, False, True])
    assert_same(
        sync.reset(options={"reset_mask": mask.copy()}),
        batch.reset(options={"reset_mask": mask.copy()}),
    )
    assert ends >= (2 if "Ant" in env_id else 20)
    sync.close()
    batch.close()
    assert batch.closed


def test_make_vec_defaults_to_the_batched_engine():
    venv = gym.make_vec("MorphHopper-Incline-v0", num_envs=2)
    assert isinstance(venv.unwrapped, MorphVectorEnv)
    assert venv.unwrapped.envs[0].incline_deg == gym_morph.registration.INCLINE_DEG
    assert venv.spec.id == "MorphHopper-Incline-v0"
    venv.close()
