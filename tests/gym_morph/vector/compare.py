"""Bit-for-bit comparison of the batched vector envs with their references."""

import gymnasium as gym
import numpy as np
from stable_baselines3.common.monitor import Monitor
from stable_baselines3.common.vec_env import DummyVecEnv

from gym_morph import UniformDesignSampler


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
