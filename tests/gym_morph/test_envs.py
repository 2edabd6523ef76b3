"""The Morph envs: Gymnasium/SB3 conformance, determinism, the v5 anchor, the design API."""

import pickle
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env
from stable_baselines3.common.vec_env import SubprocVecEnv

import gym_morph
from gym_morph import UniformDesignSampler
from gym_morph.robot_registry import robot_entries

ENV_IDS = list(gym_morph.ENV_IDS)
LEVEL_IDS = [i for i in ENV_IDS if "-Incline-" not in i]


def space_of(env_id):
    env = gym.make(env_id)
    space = env.unwrapped.design_space
    env.close()
    return space


def named_design(env_id, which):
    space = space_of(env_id)
    return {
        "default": space.default,
        "low": space.low,
        "high": space.high,
        "random": space.sample(np.random.default_rng(7)),
    }[which]


def rollout(env, seed, steps=60):
    """Reset with ``seed`` and step seeded random actions through resets; return everything."""
    rng = np.random.default_rng(seed)
    obs, info = env.reset(seed=seed)
    out = [(obs, info)]
    for _ in range(steps):
        action = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        obs, reward, terminated, truncated, info = env.step(action)
        out.append((obs, reward, terminated, truncated, info))
        if terminated or truncated:
            obs, info = env.reset()
            out.append((obs, info))
    return out


def assert_same(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for key in a:
            assert_same(a[key], b[key])
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            assert_same(x, y)
    else:
        assert np.array_equal(a, b), (a, b)


@pytest.mark.parametrize("which", ["default", "low", "high", "random"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_conformance_determinism_reward_sum_and_pickling(env_id, which):
    design = named_design(env_id, which)
    env = gym.make(env_id, design=design)
    with warnings.catch_warnings():
        # Unbounded Box observations are v5's too.
        warnings.filterwarnings("ignore", message=".*Box observation space m.*")
        gym_check_env(env.unwrapped, skip_render_check=True)
        sb3_check_env(env.unwrapped, warn=False)

    first = rollout(env, seed=3)
    second = rollout(gym.make(env_id, design=design), seed=3)
    assert_same(first, second)

    space = env.unwrapped.design_space
    n_obs = env.observation_space.shape[0]
    for item in first:
        obs, info = item[0], item[-1]
        assert obs.shape == (n_obs,) and np.isfinite(obs).all()
        np.testing.assert_array_equal(obs[-space.dim :], space.normalize(design))
        np.testing.assert_array_equal(info["design"], design)
        if len(item) == 5:
            terms = [v for k, v in info.items() if k.startswith("reward_")]
            total = 0.0
            for term in terms:
                total += term
            assert item[1] == total  # exactly, not approximately
            assert len(terms) == (5 if "Ant" in env_id else 4)

    clone = pickle.loads(pickle.dumps(env))
    np.testing.assert_array_equal(clone.unwrapped.design, design)
    assert_same(rollout(clone, seed=3), first)


@pytest.mark.heavy
@pytest.mark.parametrize("env_id", LEVEL_IDS)
def test_default_design_reproduces_its_v5_twin(env_id):
    twin = gym_morph.ENV_IDS[env_id][1]
    morph, v5 = gym.make(env_id), gym.make(twin)
    dim = morph.unwrapped.design_space.dim
    steps, worst = 0, 0.0
    for episode in range(8):
        rng = np.random.default_rng(episode)
        obs_m, _ = morph.reset(seed=episode)
        obs_v, _ = v5.reset(seed=episode)
        worst = max(worst, np.max(np.abs(obs_m[:-dim] - obs_v)))
        for _ in range(1000):
            action = rng.uniform(-1, 1, v5.action_space.shape).astype(np.float32)
            obs_m, r_m, term_m, trunc_m, _ = morph.step(action)
            obs_v, r_v, term_v, trunc_v, _ = v5.step(action)
            steps += 1
            worst = max(worst, np.max(np.abs(obs_m[:-dim] - obs_v)), abs(r_m - r_v))
            assert (term_m, trunc_m) == (term_v, trunc_v)
            if term_v or trunc_v:
                break
    assert worst <= 1e-9
    assert steps > 100


def test_design_in_obs_false_gives_the_v5_observation():
    morph = gym.make("MorphHopper-v1", design_in_obs=False)
    v5 = gym.make("Hopper-v5")
    assert morph.observation_space.shape == v5.observation_space.shape
    np.testing.assert_array_equal(morph.reset(seed=1)[0], v5.reset(seed=1)[0])


def test_design_api():
    env = gym.make("MorphHopper-v1", design={"leg_length": 0.6})
    u = env.unwrapped
    assert u.design[u.design_space.index("leg_length")] == 0.6
    _, info = env.reset(seed=0)
    info["design"][0] = 123.0  # a copy: changing it changes nothing
    assert u.design[0] == u.design_space.default[0]

    new = u.design_space.high
    u.set_design(new)
    assert not np.array_equal(u.design, new)  # takes effect at the next reset
    _, _, _, _, step_info = env.step(env.action_space.sample())
    assert not np.array_equal(step_info["design"], new)
    obs, info = env.reset()
    np.testing.assert_array_equal(info["design"], new)
    np.testing.assert_array_equal(u.design, new)
    np.testing.assert_array_equal(obs[-8:], 1.0)
    np.testing.assert_array_equal(env.step(env.action_space.sample())[4]["design"], new)


def test_sampler_draws_a_new_seeded_design_at_every_reset():
    def run():
        env = gym.make("MorphWalker-v1")
        env.unwrapped.set_design_sampler(UniformDesignSampler(env.unwrapped.design_space))
        designs = [env.reset(seed=5)[1]["design"]]
        designs += [env.reset()[1]["design"] for _ in range(4)]
        return np.array(designs)

    a, b = run(), run()
    np.testing.assert_array_equal(a, b)
    assert len({tuple(d) for d in a}) == 5


def test_sampler_facts_are_reported_and_set_design_removes_the_sampler():
    env = gym.make("MorphHopper-v1")
    u = env.unwrapped
    space = u.design_space

    def sampler(rng):
        return space.low, {"component": 3}

    u.set_design_sampler(sampler)
    _, info = env.reset(seed=0)
    assert info["design_info"] == {"component": 3}
    assert env.step(env.action_space.sample())[4]["design_info"] == {"component": 3}
    u.set_design(space.high)
    # the running episode was sampled and still says so; the next one is not
    assert env.step(env.action_space.sample())[4]["design_info"] == {"component": 3}
    _, info = env.reset()
    np.testing.assert_array_equal(info["design"], space.high)
    assert "design_info" not in info
    np.testing.assert_array_equal(env.reset()[1]["design"], space.high)
    with pytest.raises(TypeError, match="callable"):
        u.set_design_sampler("not a sampler")


@pytest.mark.heavy
def test_sb3_subproc_vec_env_reports_each_envs_design():
    space = space_of("MorphHopper-v1")
    venv = SubprocVecEnv([lambda: gym.make("gym_morph:MorphHopper-v1") for _ in range(2)])
    try:
        venv.env_method("set_design", space.low, indices=[0])
        venv.env_method("set_design", space.high, indices=[1])
        venv.seed(0)
        venv.reset()
        np.testing.assert_array_equal(venv.reset_infos[0]["design"], space.low)
        np.testing.assert_array_equal(venv.reset_infos[1]["design"], space.high)
        _, _, _, infos = venv.step(np.zeros((2, 3), np.float32))
        np.testing.assert_array_equal(infos[0]["design"], space.low)
        np.testing.assert_array_equal(infos[1]["design"], space.high)

        # A sampler installed through env_method reaches the envs in their subprocesses, and
        # every finished episode reports the design it ran with.
        venv.env_method("set_design_sampler", UniformDesignSampler(space))
        seen = []
        for _ in range(150):
            _, _, dones, infos = venv.step(np.ones((2, 3), np.float32))
            for done, info in zip(dones, infos):
                if done:
                    seen.append(info["design"])
        assert len(seen) >= 4
        assert all(space.contains(d) for d in seen)
        assert len({tuple(d) for d in seen}) == len(seen)
    finally:
        venv.close()


def test_gymnasium_async_vector_env_reports_each_envs_design():
    space = space_of("MorphAnt-v1")
    designs = [space.low, space.default, space.high]
    venv = gym.vector.AsyncVectorEnv(
        [lambda d=d: gym.make("gym_morph:MorphAnt-v1", design=d) for d in designs]
    )
    try:
        _, infos = venv.reset(seed=0)
        np.testing.assert_array_equal(infos["design"], np.array(designs))
        _, _, _, _, infos = venv.step(np.zeros((3, 8), np.float32))
        np.testing.assert_array_equal(infos["design"], np.array(designs))
    finally:
        venv.close()


@pytest.mark.parametrize("robot", [entry.name for entry in robot_entries()])
def test_passive_robot_goes_downhill_on_the_incline(robot):
    final_x = {}
    for suffix in ("", "-Incline"):
        env = gym.make(
            f"Morph{robot}{suffix}-v0", reset_noise_scale=0.0, terminate_when_unhealthy=False
        )
        env.reset(seed=0)
        for _ in range(300):
            _, _, _, _, info = env.step(np.zeros(env.action_space.shape, np.float32))
        final_x[suffix] = info["x_position"]
    assert final_x["-Incline"] < final_x[""] - 0.01


def test_incline_health_is_measured_above_the_local_ground():
    # A Walker standing 0.875 m higher than its standing height: too high above level ground
    # (healthy z < 2.0), but at x = 10 m up the 5 degree slope it stands on the local ground.
    rise = 10 * np.tan(np.radians(5))
    for env_id, healthy in (("MorphWalker-v1", False), ("MorphWalker-Incline-v1", True)):
        u = gym.make(env_id).unwrapped
        u.reset(seed=0)
        qpos = u.init_qpos.copy()
        qpos[0], qpos[1] = 10.0, u.standing_height + rise
        u.set_state(qpos, np.zeros(u.model.nv))
        assert u.is_healthy == healthy, env_id


@pytest.mark.heavy
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_design_in_bounds_starts_healthy(env_id):
    # An honest design landscape: at zero action no body in the box ends its episode within
    # 20 steps (a long-legged Ant used to be thrown above its healthy range by the swing of its
    # ankles into their joint range). Random designs, the all-low and all-high corners, and
    # random corners.
    env = gym.make(env_id)
    space = env.unwrapped.design_space
    rng = np.random.default_rng(7)
    designs = [space.low, space.high] + [space.sample(rng) for _ in range(60)]
    designs += [np.where(rng.random(space.dim) < 0.5, space.low, space.high) for _ in range(30)]
    ended = []
    for k, design in enumerate(designs):
        env.unwrapped.set_design(design)
        env.reset(seed=k)
        for t in range(20):
            _, _, terminated, truncated, _ = env.step(np.zeros(env.action_space.shape))
            if terminated or truncated:
                ended.append((k, t))
                break
    env.close()
    assert ended == []


@pytest.mark.parametrize("which", ["low", "high"])
@pytest.mark.parametrize("env_id", LEVEL_IDS)
def test_short_and_tall_designs_are_not_terminated_at_reset(env_id, which):
    env = gym.make(env_id, design=named_design(env_id, which))
    env.reset(seed=0)
    assert env.unwrapped.is_healthy
    _, _, terminated, _, _ = env.step(np.zeros(env.action_space.shape, np.float32))
    assert not terminated


@pytest.mark.parametrize(
    "design, error, words",
    [
        (np.full(7, 0.1), ValueError, ["8 values"]),
        ([0.4, np.nan, 0.45, 0.05, 0.5, 0.04, 0.39, 0.06], ValueError, ["torso_radius=nan"]),
        ([0.4, 0.05, np.inf, 0.05, 0.5, 0.04, 0.39, 0.06], ValueError, ["thigh_length=inf"]),
        ({"leg_length": 2.0}, ValueError, ["leg_length=2", "[0.25, 0.75]"]),
        ({"shin_length": 0.3}, KeyError, ["shin_length", "leg_length", "foot_radius"]),
    ],
)
def test_bad_designs_are_refused_and_nothing_changes(design, error, words):
    with pytest.raises(error) as info:
        gym.make("MorphHopper-v1", design=design)
    for word in words:
        assert word in str(info.value)
    env = gym.make("MorphHopper-v1")
    u = env.unwrapped
    u.set_design(u.design_space.low)
    with pytest.raises(error):
        u.set_design(design)
    _, info = env.reset(seed=0)  # the last valid request still stands
    np.testing.assert_array_equal(info["design"], u.design_space.low)

    def bad_sampler(rng):
        return design

    u.set_design_sampler(bad_sampler)
    with pytest.raises(error):
        env.reset()
    np.testing.assert_array_equal(u.design, u.design_space.low)


def test_bad_env_options_are_refused():
    with pytest.raises(ValueError, match="incline_deg"):
        gym.make("MorphHopper-v1", incline_deg=float("nan"))
    with pytest.raises(ValueError, match="joint_limit_cost_weight"):
        gym.make("MorphHopper-v1", joint_limit_cost_weight=-1.0)


@pytest.mark.parametrize("which", ["low", "high", "mixed"])
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_extreme_designs_run_1000_random_steps_without_nan(env_id, which):
    space = space_of(env_id)
    design = {
        "low": space.low,
        "high": space.high,
        "mixed": np.where(np.arange(space.dim) % 2 == 0, space.low, space.high),
    }[which]
    env = gym.make(env_id, design=design, terminate_when_unhealthy=False)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    for _ in range(1000):
        obs, reward, terminated, truncated, info = env.step(
            rng.uniform(-1, 1, env.action_space.shape).astype(np.float32)
        )
        assert np.isfinite(obs).all() and np.isfinite(reward)
        assert not info["sim_unstable"]
        if terminated:
            break
    assert truncated


@pytest.mark.usefixtures("mujoco_log_in_tmp")
def test_an_unstable_simulation_ends_the_episode_instead_of_raising():
    env = gym.make("MorphHopper-v1")
    env.reset(seed=0)
    env.unwrapped.data.qvel[:] = 1e30  # a blow-up, as an absurd body or timestep would cause
    obs, reward, terminated, truncated, info = env.step(np.ones(3, np.float32))
    assert terminated and info["sim_unstable"]
    assert np.isfinite(obs).all() and reward == 0.0
    env.reset()  # and the env recovers
    assert not env.step(np.zeros(3, np.float32))[4]["sim_unstable"]


def test_joint_limit_cost_counts_joints_at_their_limits():
    env = gym.make("MorphHopper-v1", joint_limit_cost_weight=0.2)
    u = env.unwrapped
    env.reset(seed=0)
    qpos = u.init_qpos.copy()
    qpos[3] = np.radians(-150)  # thigh at the end of its [-150, 0] degree range
    u.set_state(qpos, np.zeros(u.model.nv))
    assert u._joint_limit_count() >= 1
    _, reward, _, _, info = env.step(np.zeros(3, np.float32))
    assert info["reward_joint_limit"] == pytest.approx(-0.2 * u._joint_limit_count())
    # Off by default: the same joints at their limits cost nothing.
    default = gym.make("MorphHopper-v1")
    obs, _ = default.reset(seed=0)
    assert obs.shape == default.observation_space.shape and np.isfinite(obs).all()
    default.unwrapped.set_state(qpos, np.zeros(u.model.nv))
    _, _, _, _, info = default.step(np.zeros(3, np.float32))
    assert default.unwrapped._joint_limit_count() >= 1
    assert info["reward_joint_limit"] == 0.0


@pytest.mark.parametrize("env_id", ["MorphHopper-v1", "MorphAnt-Incline-v1"])
def test_rgb_render_shows_the_current_body(env_id):
    env = gym.make(env_id, render_mode="rgb_array", width=160, height=120, reset_noise_scale=0.0)
    u = env.unwrapped
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (120, 160, 3) and frame.dtype == np.uint8
    assert frame.std() > 5  # not blank
    u.set_design(u.design_space.high)
    env.reset(seed=0)
    tall = env.render()
    assert np.abs(tall.astype(int) - frame.astype(int)).mean() > 1.0
    env.close()


@pytest.mark.parametrize("env_id", LEVEL_IDS)
def test_docstring_documents_the_design_space(env_id):
    u = gym.make(env_id).unwrapped
    doc = "\n".join(line.strip() for line in type(u).__doc__.splitlines())
    assert u.design_space.table() in doc
    for section in (
        "## Description",
        "## Action Space",
        "## Observation Space",
        "## Rewards",
        "## Starting State",
        "## Episode End",
        "## Arguments",
        "## Version History",
    ):
        assert section in doc


def test_infos_never_share_containers_across_calls():
    # Gymnasium's passive checker warns when infos share objects; design facts hold arrays.
    env = gym.make("MorphHopper-v1")
    space = env.unwrapped.design_space

    def sampler(rng):
        return space.sample(rng), {"u": rng.standard_normal(space.dim), "component": 0}

    env.unwrapped.set_design_sampler(sampler)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _, info0 = env.reset(seed=0)
        _, _, _, _, info1 = env.step(env.action_space.sample())
        _, _, _, _, info2 = env.step(env.action_space.sample())
    assert info0["design_info"]["u"] is not info1["design_info"]["u"]
    np.testing.assert_array_equal(info1["design_info"]["u"], info2["design_info"]["u"])
    assert info1["design"] is not info2["design"]
