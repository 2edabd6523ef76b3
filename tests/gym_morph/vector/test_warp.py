"""The MuJoCo Warp engine (``engine="warp"``) against the MuJoCo engine, on Warp's CPU device.

Warp computes in float32 and MuJoCo in float64, so the two agree to float32's precision and then
drift apart, as two chaotic simulations do. The tolerances here are derived from that rather than
picked: the reference for "as close as float32 allows" is MuJoCo itself with its state
(``qpos``, ``qvel``, the solver's warm start) rounded to float32 after every physics step. Over
50 env steps of 8 different bodies with random actions, Warp's largest distance from MuJoCo so
far is at most 23 times that reference's for every id (``benchmarks/warp_agreement.py``, which
shares :func:`_distances`; Warp also rounds every intermediate and stops its solver at float32's
tolerance), so the tests allow 100 times it. Episode returns of a fixed policy are compared as
distributions (Welch's t and Kolmogorov-Smirnov at alpha 0.01) and episode by episode.

The tests skip where MuJoCo Warp is not installed (``pip install "gym-morph[warp]"``); the dev
extra installs it, so CI runs them. The first use of each robot compiles Warp's kernels (about
40 s; cached under ``~/.cache/warp`` after).
"""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from scipy import stats

from gym_morph import UniformDesignSampler
from gym_morph.registration import ENV_IDS
from gym_morph.vector import warp_physics
from gym_morph.vector.engine import Batch
from gym_morph.vector.sb3 import MorphVecEnv
from gym_morph.vector.vector_env import MorphVectorEnv
from gym_morph.vector.warp_physics import DESIGN_FIELDS, NOT_IN_WARP, warp_available

# One xdist worker runs them all (``make test`` distributes by group): each process compiles
# Warp's kernels once, and two compiling the same ones at once would only double the cost.
pytestmark = pytest.mark.xdist_group("warp")

needs_warp = pytest.mark.skipif(
    not warp_available(), reason='MuJoCo Warp is not installed: pip install "gym-morph[warp]"'
)

# Warp's largest distance from MuJoCo over the horizon, in units of float32 MuJoCo's (above).
_FLOAT32_FACTOR = 100.0


def _bodies(env_id, n, seed):
    space = gym.make(env_id).unwrapped.design_space
    rng = np.random.default_rng(seed)
    return [space.default] + [space.sample(rng) for _ in range(n - 1)]


def _array_fields(model):
    return {
        name: getattr(model, name)
        for name in dir(model)
        if not name.startswith("_")
        and isinstance(getattr(model, name), np.ndarray)
        and getattr(model, name).dtype != object
    }


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_the_fields_copied_into_each_world_are_all_that_a_design_changes(env_id):
    # One source of truth: a world gets its body from its env's MjModel, field by field; a field
    # a design changes and the copy misses would leave the world with the default's.
    designs = _bodies(env_id, 3, seed=1)
    envs = [gym.make(env_id).unwrapped for _ in designs]
    for env, design in zip(envs, designs):
        env.set_design(design)
        env.reset(seed=0)
    fields = [_array_fields(env.model) for env in envs]
    changed = {
        name
        for name, value in fields[0].items()
        if any(not np.array_equal(value, other[name]) for other in fields[1:])
    }
    assert changed, "the designs should differ"
    assert changed <= set(DESIGN_FIELDS) | set(NOT_IN_WARP), changed - set(DESIGN_FIELDS)


def test_bad_engines_and_devices_are_refused_with_the_fix(monkeypatch):
    with pytest.raises(ValueError, match="engine='gpu' is not an engine.*'mujoco', 'warp'"):
        MorphVecEnv("MorphHopper-v1", 2, engine="gpu")
    with pytest.raises(ValueError, match="device='cpu' is for engine='warp'"):
        MorphVectorEnv("MorphHopper-v1", 2, device="cpu")
    monkeypatch.setattr(warp_physics, "warp_available", lambda: False)
    with pytest.raises(ImportError, match=r'pip install "gym-morph\[warp\]"'):
        MorphVecEnv("MorphHopper-v1", 2, engine="warp")


@needs_warp
def test_an_unknown_device_is_refused_with_the_devices_there_are():
    with pytest.raises(ValueError, match="device='cuda:7'.*'cpu'"):
        MorphVecEnv("MorphHopper-v1", 2, engine="warp", device="cuda:7")


def _distances(env_id, n=8, steps=50, seed=0):
    """Per env step, the largest distance so far of Warp's and of float32 MuJoCo's state
    (qpos, qvel) from MuJoCo's, over ``n`` different bodies stepped with random actions."""
    designs = _bodies(env_id, n, seed)
    batch = Batch(env_id, n, n_threads=1, engine="warp", device="cpu")
    exact = [gym.make(env_id).unwrapped for _ in range(n)]
    rounded = [gym.make(env_id).unwrapped for _ in range(n)]
    for i, design in enumerate(designs):
        for env in (batch.envs[i], exact[i], rounded[i]):
            env.set_design(design)
        batch.reset(i, seed=seed + i)
        exact[i].reset(seed=seed + i)
        rounded[i].reset(seed=seed + i)
    assert len({float(env.model.body_mass[1]) for env in batch.envs}) == n
    frame_skip = exact[0].frame_skip
    rng = np.random.default_rng(seed)
    warp, float32 = [], []
    for _ in range(steps):
        actions = rng.uniform(-1, 1, (n, exact[0].model.nu))
        batch.physics.step(actions)
        for i in range(n):
            exact[i].data.ctrl[:] = actions[i]
            mujoco.mj_step(exact[i].model, exact[i].data, nstep=frame_skip)
            model, data = rounded[i].model, rounded[i].data
            data.ctrl[:] = actions[i]
            for _ in range(frame_skip):
                mujoco.mj_step(model, data)
                for x in (data.qpos, data.qvel, data.qacc_warmstart):
                    x[:] = x.astype(np.float32)
        state = {
            name: np.stack([getattr(e.data, name) for e in exact]) for name in ("qpos", "qvel")
        }
        ours = batch.physics.arrays
        near = {name: np.stack([getattr(e.data, name) for e in rounded]) for name in state}
        warp.append([np.abs(ours[k] - state[k]).max() for k in state])
        float32.append([np.abs(near[k] - state[k]).max() for k in state])
    batch.close()
    return np.maximum.accumulate(warp), np.maximum.accumulate(float32)


#: The ids of the heavy agreement tests: every robot, and the incline once (an incline changes
#: the floor's tilt and gravity's direction, not what the engine computes). The slow
#: long-horizon test below runs every id (``pytest -m slow``).
AGREEMENT_IDS = ("MorphHopper-v1", "MorphWalker-v1", "MorphAnt-v1", "MorphHopper-Incline-v1")


@needs_warp
@pytest.mark.heavy
@pytest.mark.parametrize("env_id", AGREEMENT_IDS)
def test_every_body_of_a_batch_follows_mujoco_to_float32_precision(env_id):
    warp, float32 = _distances(env_id)
    # One env step from the same state: float32's precision (a few hundred ulps of the state).
    assert warp[0].max() < 1e-4, warp[0]
    worst = (warp / float32).max(axis=0)
    assert np.all(warp <= _FLOAT32_FACTOR * float32), f"{env_id}: {worst} x float32's distance"


def _policy_returns(env_id, engine, n, steps, seed=0):
    """Returns of the episodes that end within ``steps`` of a fixed linear policy, with a new
    body from the design space every episode."""
    venv = MorphVecEnv(
        env_id, n, seed=seed, engine=engine, **({"device": "cpu"} if engine == "warp" else {})
    )
    space = venv.get_attr("design_space")[0]
    venv.env_method("set_design_sampler", UniformDesignSampler(space))
    obs = venv.reset()
    weights = np.random.default_rng(seed).normal(
        0, 1 / np.sqrt(obs.shape[1]), (obs.shape[1], venv.action_space.shape[0])
    )
    returns = {}
    for _ in range(steps):
        obs, _, dones, infos = venv.step(np.tanh(obs @ weights))
        for i in np.flatnonzero(dones):
            returns.setdefault(i, []).append(infos[i]["episode"]["r"])
    venv.close()
    return returns


@needs_warp
@pytest.mark.heavy
@pytest.mark.parametrize("env_id", AGREEMENT_IDS)
def test_episode_returns_of_a_fixed_policy_are_those_of_mujoco(env_id):
    # 64 envs: Warp's CPU device costs about as much per call for 64 worlds as for 8. The v1
    # Ant's episodes end later: 80 steps give 40-43 ends on the mujoco engine.
    n, steps = 64, (80 if "Ant" in env_id else 60)
    ours = _policy_returns(env_id, "warp", n, steps)
    theirs = _policy_returns(env_id, "mujoco", n, steps)
    a = np.concatenate([r for r in ours.values()])
    b = np.concatenate([r for r in theirs.values()])
    assert min(a.size, b.size) >= (35 if "Ant" in env_id else 40), (a.size, b.size)
    assert stats.ttest_ind(a, b, equal_var=False).pvalue > 0.01
    assert stats.ks_2samp(a, b).pvalue > 0.01
    # Episode by episode: each env's first episode starts from the same state and body in both.
    first = [(ours[i][0], theirs[i][0]) for i in ours if i in theirs]
    gaps = np.abs(np.subtract(*zip(*first)))
    assert np.median(gaps) < 0.01 * np.std(b), (np.median(gaps), np.std(b))


@needs_warp
@pytest.mark.slow
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_returns_over_long_horizons_are_those_of_mujoco(env_id):
    # 300 steps: long enough for float32 to have decorrelated the two engines' episodes (the
    # test above compares episodes that end before it has), so this compares distributions.
    # 30-50 s per id on Warp's CPU device, so it is left to ``pytest -m slow``.
    ours = _policy_returns(env_id, "warp", 64, 300)
    theirs = _policy_returns(env_id, "mujoco", 64, 300)
    a = np.concatenate(list(ours.values()))
    b = np.concatenate(list(theirs.values()))
    assert min(a.size, b.size) >= 60, (a.size, b.size)
    assert stats.ttest_ind(a, b, equal_var=False).pvalue > 0.01
    assert stats.ks_2samp(a, b).pvalue > 0.01


@pytest.mark.heavy
@needs_warp
def test_the_same_seed_gives_the_same_run():
    runs = []
    for _ in range(2):
        venv = MorphVecEnv("MorphWalker-v1", 4, seed=5, engine="warp", device="cpu")
        space = venv.get_attr("design_space")[0]
        venv.env_method("set_design_sampler", UniformDesignSampler(space))
        rng = np.random.default_rng(5)
        steps = [venv.reset()]
        for _ in range(8):
            steps.append(venv.step(rng.uniform(-1, 1, (4, 6)))[0])
        runs.append(np.stack(steps))
        venv.close()
    np.testing.assert_array_equal(*runs)


@pytest.mark.heavy
@needs_warp
def test_a_diverging_simulation_ends_its_own_episode_only():
    venv = MorphVecEnv("MorphHopper-v1", 3, seed=0, engine="warp", device="cpu")
    venv.reset()
    venv.get_attr("data", indices=[1])[0].qvel[:] = 1e30
    _, _, dones, infos = venv.step(np.full((3, 3), 0.5, np.float32))
    assert dones.tolist() == [False, True, False]
    assert [info["sim_unstable"] for info in infos] == [False, True, False]
    # The episode that ended was reset; the batch goes on, finite.
    obs, _, dones, _ = venv.step(np.zeros((3, 3), np.float32))
    assert np.isfinite(obs).all() and not dones.any()
    venv.close()


@needs_warp
@pytest.mark.heavy
def test_envs_handed_out_and_envs_left_out_of_a_step_match_mujoco():
    kwargs = {"max_episode_steps": 12}
    # NEXT_STEP autoreset steps only the envs that are not resetting (the engine's ``ids``).
    ref = MorphVectorEnv("MorphAnt-v1", 3, **kwargs)
    new = MorphVectorEnv("MorphAnt-v1", 3, engine="warp", device="cpu", **kwargs)
    out = [venv.reset(seed=3)[0] for venv in (ref, new)]
    np.testing.assert_array_equal(*out)
    rng = np.random.default_rng(3)
    for t in range(16):
        if t == 5:  # a state written to an env handed out is where its next step starts
            for venv in (ref, new):
                env = venv.envs[1]
                env.set_state(env.init_qpos, env.init_qvel + 0.3)
        actions = rng.uniform(-1, 1, (3, 8))
        (a, _, ta, tra, _), (b, _, tb, trb, _) = ref.step(actions), new.step(actions)
        np.testing.assert_array_equal(ta | tra, tb | trb)
        np.testing.assert_allclose(a, b, atol=1e-3, err_msg=f"step {t}")
    # Handed out, the env's MjData holds its simulation's state and what derives from it.
    for x, y in zip(ref.envs, new.envs):
        np.testing.assert_allclose(x.data.qpos, y.data.qpos, atol=1e-3)
        np.testing.assert_allclose(
            x.data.cfrc_ext, y.data.cfrc_ext, atol=1e-2 * np.abs(x.data.cfrc_ext).max()
        )
    ref.close()
    new.close()
