"""The engine of the batched vector envs: its back ends, its envs handed out, its checks."""

import numpy as np
import pytest

from gym_morph.vector import batchable, default_threads
from gym_morph.vector.batched_physics import BatchedPhysics
from gym_morph.vector.sb3 import MorphVecEnv
from gym_morph.vector.threaded_physics import ThreadedPhysics
from tests.gym_morph.vector.compare import assert_same, reference


@pytest.mark.parametrize(
    "env_id, engine",
    [
        ("MorphHopper-v1", BatchedPhysics),
        ("MorphWalker-Incline-v1", BatchedPhysics),
        ("MorphAnt-v1", ThreadedPhysics),  # its step reads cfrc_ext: not a state-row field
    ],
)
@pytest.mark.heavy
def test_envs_handed_out_hold_their_simulation_and_writes_to_them_count(env_id, engine):
    kwargs = {"render_mode": "rgb_array", "width": 64, "height": 48}
    ref = reference(env_id, 2, **kwargs)
    new = MorphVecEnv(env_id, 2, n_threads=2, **kwargs)
    assert type(new._batch.physics) is engine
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
        venv = MorphVecEnv("MorphHopper-v1", 3, seed=0, n_threads=2)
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
    "args, words",
    [
        (("Hopper-v5", 2), ["Hopper-v5", "MorphHopper-v1", "DummyVecEnv"]),
        (("NoSuchEnv-v0", 2), ["NoSuchEnv-v0", "MorphAnt-v1"]),
        (("MorphHopper-v1", 0), ["n_envs=0"]),
        (("MorphHopper-v1", 2, None, 0), ["n_threads=0"]),
    ],
)
def test_bad_arguments_are_refused(args, words):
    with pytest.raises(ValueError) as info:
        MorphVecEnv(*args)
    for word in words:
        assert word in str(info.value)


def test_batchable_and_default_threads():
    assert batchable("MorphHopper-v1") and batchable("gym_morph:MorphAnt-Incline-v1")
    assert not batchable("Hopper-v5") and not batchable("NoSuchEnv-v0")
    assert default_threads(1) == 1 and 1 <= default_threads(64) <= 64
