"""MorphVectorEnv: exactly Gymnasium's SyncVectorEnv, and what gym.make_vec makes by default."""

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode

import gym_morph
from gym_morph import UniformDesignSampler
from gym_morph.vector import MorphVectorEnv
from tests.gym_morph.vector.compare import assert_same


def sync_and_batch(env_id, n, **kwargs):
    sync = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", vector_kwargs=kwargs)
    batch = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    return sync, batch


@pytest.mark.parametrize(
    "env_id, mode",
    [
        ("MorphHopper-v1", AutoresetMode.NEXT_STEP),
        ("MorphWalker-Incline-v1", AutoresetMode.SAME_STEP),
        ("MorphAnt-Incline-v1", AutoresetMode.NEXT_STEP),
        ("MorphHopper-Incline-v1", AutoresetMode.DISABLED),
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
    # Random actions seldom end a v1 Ant's episode: run it into its time limit.
    for t in range(1000 if "Ant" in env_id else 300):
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
    venv = gym.make_vec("MorphHopper-Incline-v1", num_envs=2)
    assert isinstance(venv.unwrapped, MorphVectorEnv)
    assert venv.unwrapped.envs[0].incline_deg == gym_morph.registration.INCLINE_DEG
    assert venv.spec.id == "MorphHopper-Incline-v1"
    venv.close()


#: Run in a fresh interpreter: Stable-Baselines3 made unimportable before anything is imported,
#: then the Gymnasium path used end to end (what a user without an RL library does).
WITHOUT_SB3 = """
import sys


class BlockSB3:
    tried = []

    def find_spec(self, name, path=None, target=None):
        if name.partition(".")[0] == "stable_baselines3":
            self.tried.append(name)
            raise ImportError(f"{name} is blocked by the test")
        return None


blocker = BlockSB3()
sys.meta_path.insert(0, blocker)

import gymnasium as gym
import numpy as np

import gym_morph
import gym_morph.vector

venv = gym.make_vec("MorphHopper-v1", 2)
obs, _ = venv.reset(seed=0)
for _ in range(3):
    obs, reward, terminated, truncated, _ = venv.step(np.zeros((2, 3)))
assert obs.shape == (2, *venv.single_observation_space.shape) and np.isfinite(obs).all()
assert type(venv.unwrapped).__module__ == "gym_morph.vector.vector_env", type(venv.unwrapped)
venv.close()
loaded = sorted(m for m in sys.modules if m.partition(".")[0] == "stable_baselines3")
assert not loaded and not blocker.tried, (loaded, blocker.tried)
try:
    import stable_baselines3  # noqa: F401
except ImportError:
    print("ok")
else:
    raise AssertionError("the blocker did not block stable_baselines3")
"""


@pytest.mark.heavy
def test_make_vec_does_not_import_stable_baselines3():
    # From the repository's root, so that "-c" finds this checkout's gym_morph, installed or not.
    root = Path(gym_morph.__file__).resolve().parents[1]
    result = subprocess.run(
        [sys.executable, "-c", WITHOUT_SB3],
        cwd=root,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[-1] == "ok", result.stdout
