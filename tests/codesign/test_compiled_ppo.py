"""The compiled PPO update is SB3's, to float32's rounding: from the same parameters, optimizer
state and rollout, one update of :class:`~codesign.compiled_ppo.CompiledPPO` lands as close to
SB3's update computed in float64 as SB3's own float32 update does (within a small factor), for
the shapes of the ``default`` and ``small`` presets, with value clipping and an early stop by
``target_kl`` too; it draws the minibatches SB3 draws and logs what SB3 logs."""

import copy

import numpy as np
import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common import policies
from stable_baselines3.common.logger import configure
from stable_baselines3.common.preprocessing import preprocess_obs

from codesign.compiled_ppo import CompiledPPO
from codesign.envs import make_vec_env
from codesign.lifecycle import build_model
from codesign.presets import resolve_settings

#: How much farther from the float64 reference the compiled update may land than float32's
#: rounding takes SB3's: each tensor's bound is the larger of SB3's own float32 distance to the
#: reference and the worst case of rounding the parameter at every Adam step of the update
#: (steps x half an ulp of its largest value). Measured on the three cases below: 0.03-2.7 of
#: that bound (XLA's tanh and exp round otherwise than torch's; torch's Adam is matched op for
#: op, its bias corrections in double precision included).
FACTOR = 4.0


def _rounding_bound(reference, steps):
    """The worst case of float32 rounding of a tensor at each of ``steps`` updates."""
    return steps * 0.5 * np.spacing(np.float32(np.abs(reference).max()))


class _Log:
    """A logger stand-in that keeps what was recorded."""

    def __init__(self):
        self.values = {}

    def record(self, key, value, exclude=None):
        self.values[key] = value


def _rollout(preset, **overrides):
    """An SB3 PPO model of ``preset`` on the Hopper with one rollout in its buffer."""
    settings = resolve_settings(preset, **overrides)
    venv = make_vec_env("MorphHopper-v1", settings.n_envs, vec="batch", seed=0)
    model = build_model(venv, settings, 8, seed=0)
    model.set_logger(configure(None, []))
    _, callback = model._setup_learn(settings.rollout_size, None)
    callback.on_training_start(locals(), globals())
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    # A second update's optimizer state is not empty: start from a state SB3 left.
    np.random.seed(1)
    model.train()
    model.collect_rollouts(model.env, callback, model.rollout_buffer, model.n_steps)
    return model, settings


def _update(model, cls, dtype=torch.float32, seed=7):
    """A copy of ``model`` as ``cls``, after one update; the logs and numpy's RNG after it."""
    other = cls.__new__(cls)
    other.__dict__.update(copy.deepcopy({k: v for k, v in model.__dict__.items() if k != "env"}))
    other.env = model.env
    if cls is CompiledPPO:
        other._check_compilable()
    if dtype == torch.float64:
        # SB3 casts a Box observation to float32 before the policy: not in the reference.
        policies.preprocess_obs = lambda obs, space, normalize_images=True: obs
        other.policy.double()
        for state in other.policy.optimizer.state.values():
            for key in ("exp_avg", "exp_avg_sq"):
                state[key] = state[key].double()
        buffer = other.rollout_buffer
        for name in ("observations", "actions", "values", "log_probs", "advantages", "returns"):
            setattr(buffer, name, getattr(buffer, name).astype(np.float64))
    log = _Log()
    other._logger = log
    np.random.seed(seed)
    try:
        other.train()
    finally:
        policies.preprocess_obs = preprocess_obs
    params = {k: v.detach().double().numpy() for k, v in other.policy.named_parameters()}
    return params, log.values, np.random.get_state()[1].copy(), other


@pytest.mark.heavy
@pytest.mark.parametrize(
    "preset, overrides",
    [("default", {}), ("small", {}), ("small", {"clip_range_vf": 0.2, "n_epochs": 3})],
)
def test_one_update_is_sb3_s_to_float32_rounding(preset, overrides):
    model, _ = _rollout(preset, **overrides)
    ref, _, _, _ = _update(model, PPO, torch.float64)
    sb3, sb3_log, sb3_rng, _ = _update(model, PPO)
    ours, our_log, our_rng, compiled = _update(model, CompiledPPO)
    steps = compiled.n_epochs * (compiled.n_steps * compiled.n_envs // compiled.batch_size)
    for name in ref:
        theirs = np.abs(sb3[name] - ref[name]).max()
        mine = np.abs(ours[name] - ref[name]).max()
        bound = FACTOR * max(theirs, _rounding_bound(ref[name], steps))
        assert mine <= bound, f"{name}: {mine:.2e} from float64's, SB3's {theirs:.2e}"
    # Every parameter moved: the update is not the identity.
    before = {k: v.detach().double().numpy() for k, v in model.policy.named_parameters()}
    assert all(np.abs(ours[k] - before[k]).max() > 0 for k in ours)
    # The same minibatch order (numpy's global generator where SB3 leaves it) and the same logs.
    assert np.array_equal(our_rng, sb3_rng)
    assert set(our_log) == set(sb3_log)
    for key in ("train/n_updates", "train/clip_range", "train/learning_rate"):
        assert our_log.get(key) == sb3_log.get(key), key
    for key in ("train/policy_gradient_loss", "train/value_loss", "train/entropy_loss",
                "train/approx_kl", "train/clip_fraction", "train/loss", "train/std"):  # fmt: skip
        assert our_log[key] == pytest.approx(sb3_log[key], rel=1e-3, abs=1e-5), key
    # Adam's state went back to torch: the next update (SB3's own) goes on from it.
    state = compiled.policy.optimizer.state
    before = float(next(iter(model.policy.optimizer.state.values()))["step"])
    assert {float(s["step"]) for s in state.values()} == {before + steps}


@pytest.mark.heavy
def test_an_early_stop_by_target_kl_is_sb3_s():
    model, _ = _rollout("small", n_epochs=10)
    model.target_kl = 1e-4  # stops within the first epochs
    sb3, sb3_log, sb3_rng, _ = _update(model, PPO)
    ours, our_log, our_rng, _ = _update(model, CompiledPPO)
    assert our_log["train/n_updates"] == sb3_log["train/n_updates"]
    assert sb3_log["train/n_updates"] - model._n_updates < model.n_epochs  # it did stop early
    assert np.array_equal(our_rng, sb3_rng)  # only the epochs that ran drew a permutation
    assert our_log["train/approx_kl"] == pytest.approx(sb3_log["train/approx_kl"], rel=1e-3)
    assert max(np.abs(ours[k] - sb3[k]).max() for k in ours) < 1e-5


def test_settings_it_cannot_compile_are_refused_with_the_fix():
    venv = make_vec_env("MorphHopper-v1", 2, vec="batch", seed=0)
    with pytest.raises(ValueError, match="whole minibatches.*use algo 'ppo'"):
        CompiledPPO("MlpPolicy", venv, n_steps=100, batch_size=64, device="cpu")
    venv.close()
