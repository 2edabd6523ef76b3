"""Co-design with every learner of ``codesign.LEARNERS``, on-policy and off-policy."""

import importlib.util
import json
import os

import numpy as np
import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import codesign
from codesign import cli
from codesign.callback import learner_optimizers, learner_train_states, reset_learner_optimizers
from codesign.checkpoint import load_checkpoint
from codesign.envs import DesignVecNormalize, check_design_env, make_vec_env
from codesign.evaluation import EpisodeRunner, policy_actor
from codesign.learners import LEARNERS
from codesign.lifecycle import build_model
from codesign.presets import resolve_settings
from codesign.rundir import DESIGN_HISTORY, RunDir
from tests.codesign.toy import ENV_ID, SPACE, TOY, U_BEST, Interrupt

#: Small networks and short rollouts per learner, so that a run takes seconds.
OFF_POLICY = {"learning_starts": 256, "batch_size": 32, "train_freq": 4, "gradient_steps": 1}
TINY = {
    "ppo": {},
    "ppo_compiled": {},
    "a2c": {"n_steps": 16},
    "trpo": {"n_steps": 64, "batch_size": 64, "n_critic_updates": 2, "cg_max_steps": 5},
    "recurrent_ppo": {
        "n_steps": 64, "batch_size": 64, "n_epochs": 2,
        "policy_kwargs": {"net_arch": {"pi": [16], "vf": [16]}, "lstm_hidden_size": 8},
    },
    "sac": {**OFF_POLICY, "policy_kwargs": {"net_arch": [32, 32]}},
    "td3": {**OFF_POLICY, "policy_kwargs": {"net_arch": [32, 32]}},
    "tqc": {**OFF_POLICY, "policy_kwargs": {"net_arch": [32, 32], "n_quantiles": 5}},
    "crossq": {**OFF_POLICY, "policy_kwargs": {"net_arch": {"pi": [32, 32], "qf": [32, 32]}}},
    "sbx_sac": {**OFF_POLICY, "policy_kwargs": {"net_arch": [32, 32]}},
    "sbx_tqc": {**OFF_POLICY, "policy_kwargs": {"net_arch": [32, 32], "n_quantiles": 5}},
    "sbx_crossq": {
        **OFF_POLICY, "policy_kwargs": {"net_arch": {"pi": [32, 32], "qf": [32, 32]}},
    },
}  # fmt: skip
#: Whether the optional SBX learners can run here (the test extra installs them).
SBX = importlib.util.find_spec("sbx") is not None
#: Every learner, those of an extra that is not installed skipped with the reason.
ALGOS = [
    pytest.param(
        algo,
        marks=pytest.mark.skipif(
            LEARNERS[algo].extra is not None and not SBX,
            reason=f"{algo} is the optional extra gym-morph[{LEARNERS[algo].extra}]",
        ),
    )
    for algo in sorted(LEARNERS)
]
#: Through a checkpoint and a resume on the Morph Hopper: every learner, and of SBX's three
#: (which share SBX's base class, and cost 20-40 s of JIT compilation each here) sbx_sac.
RESUME_ALGOS = [p for p in ALGOS if p.values[0] not in ("sbx_tqc", "sbx_crossq")]
#: The toy settings without PPO's own fields (the other learners take theirs from algo_kwargs).
CODESIGN = {k: v for k, v in TOY.items() if k not in ("n_steps", "batch_size", "n_epochs")}


def settings(algo, **more):
    takes_ppo_fields = LEARNERS[algo].ppo_fields
    ppo = {k: TOY[k] for k in ("n_steps", "batch_size", "n_epochs")} if takes_ppo_fields else {}
    return {**CODESIGN, **ppo, "algo": algo, "algo_kwargs": TINY[algo], **more}


@pytest.mark.heavy
@pytest.mark.parametrize("algo", RESUME_ALGOS)
def test_every_learner_runs_codesign_on_the_morph_hopper_through_a_kill_and_a_resume(
    algo, tmp_path, capsys
):
    # One run per learner checks what two did (co-design on the Morph Hopper through the CLI;
    # a checkpoint, a kill and a resume to the same total): killed past 5000 steps, then
    # resumed and re-evaluated through the CLI.
    env_id, out, total = "MorphHopper-v1", str(tmp_path / "hop"), 8192
    with pytest.raises(KeyboardInterrupt):
        codesign.train(
            env_id, total, out=out, checkpoint_every=1024, callbacks=lambda cd: [Interrupt(5000)],
            **settings(algo, histogram_every=0),
        )  # fmt: skip
    run = RunDir(out)
    with open(os.path.join(run.checkpoint_dir, "state.json")) as f:
        saved = json.load(f)["num_timesteps"]
    assert 0 < saved <= 5000
    off_policy = not LEARNERS[algo].on_policy
    assert os.path.exists(os.path.join(run.checkpoint_dir, "replay_buffer.pkl")) == off_policy
    model, venv, _ = load_checkpoint(run, make_vec_env(env_id, TOY["n_envs"], vec="dummy"))
    assert type(model).__name__ == LEARNERS[algo].class_name
    # The design part of the observation stays raw for every learner.
    space = check_design_env(env_id)
    assert isinstance(venv, DesignVecNormalize) and venv.design_dim == space.dim
    if off_policy:
        # The buffer came back with every transition until the checkpoint, and those of the
        # interrupted rollout (less than one rollout of train_freq steps per env: kept, they
        # are valid experience).
        extra = model.replay_buffer.size() * model.n_envs - saved
        assert 0 <= extra < TOY["n_envs"] * TINY[algo]["train_freq"]
    venv.close()

    args = ["train", env_id, "--timesteps", str(total), "--out", out, "--resume"]
    assert cli.main(args) == 0, capsys.readouterr().err
    final = run.final()
    assert final.method == "codesign" and final.timesteps_train >= total
    assert np.isfinite(final.return_mean) and final.timesteps_eval > 0
    assert run.config()["preset"]["algo"] == algo
    events = {h["event"] for h in run.records(DESIGN_HISTORY)}
    assert {"init", "update", "prune", "finetune"} <= events
    assert cli.main(["eval", out, "--episodes", "1"]) == 0


@pytest.mark.heavy
@pytest.mark.parametrize("algo", ["ppo", "sac"])
def test_the_toy_optimum_is_reached_on_policy_and_off_policy(algo):
    result = codesign.train(ENV_ID, 16384, seed=0, **settings(algo, histogram_every=0))
    final = SPACE.normalize(np.array([result.design[n] for n in SPACE.names]))
    assert np.linalg.norm(final - U_BEST) < 0.2


def test_a_bad_learner_or_a_setting_it_does_not_take_is_refused(capsys):
    with pytest.raises(ValueError, match="unknown algo 'dqn'; choose one of .*'crossq'.*'tqc'"):
        resolve_settings("default", algo="dqn")
    with pytest.raises(ValueError, match=r"\['learning_rate'\] are PPO's settings .*--algo-kwargs"):
        resolve_settings("default", algo="sac", learning_rate=1e-3)
    with pytest.raises(ValueError, match=r"algo_kwargs \['learnin_starts'\] are not keywords"):
        resolve_settings("default", algo="sac", algo_kwargs={"learnin_starts": 10})
    with pytest.raises(ValueError, match="design_per_rollout .* sac is off-policy"):
        resolve_settings("paper", algo="sac")
    args = ["train", "MorphHopper-v1", "--timesteps", "1e4", "--out", "x", "--algo", "dqn"]
    assert cli.main(args) == 2
    assert "unknown algo 'dqn'; choose one of" in capsys.readouterr().err
    assert not os.path.exists("x")


def test_learner_settings_come_from_the_zoo_and_algo_kwargs_change_them():
    tqc = resolve_settings("default", algo="tqc", algo_kwargs={"policy_kwargs": {"n_critics": 3}})
    kwargs = tqc.learner_kwargs(total_timesteps=300_000)
    assert kwargs["learning_starts"] == 10_000 and kwargs["top_quantiles_to_drop_per_net"] == 5
    assert kwargs["buffer_size"] == 300_000  # never larger than the budget
    assert kwargs["gradient_steps"] == -1 and kwargs["policy_kwargs"] == {"n_critics": 3}
    assert tqc.rollout_size == tqc.n_envs  # one env step of every env between updates
    lstm = resolve_settings("default", algo="recurrent_ppo").learner_kwargs()
    assert lstm["policy_kwargs"]["activation_fn"].__name__ == "ReLU"
    a2c = resolve_settings("default", algo="a2c").learner_kwargs()
    assert a2c["learning_rate"](1.0) == 0.00096 and a2c["learning_rate"](0.5) == 0.00048
    ppo = resolve_settings("default")
    assert ppo.learner_kwargs() == ppo.ppo_kwargs()


def test_pruning_resets_every_optimizer_of_the_learner():
    venv = DummyVecEnv([lambda: codesign.envs.make_env(ENV_ID)])
    sac = build_model(venv, resolve_settings("default", algo="sac"), SPACE.dim, 0)
    assert len(learner_optimizers(sac)) == 3  # actor, critic, entropy coefficient
    ppo = build_model(venv, resolve_settings("default"), SPACE.dim, 0)
    assert learner_optimizers(ppo) == [ppo.policy.optimizer]
    assert reset_learner_optimizers(sac) == 3 and reset_learner_optimizers(ppo) == 1


@pytest.mark.heavy
@pytest.mark.skipif(not SBX, reason="SBX is the optional extra gym-morph[sbx]")
def test_pruning_resets_the_optax_states_of_an_sbx_learner():
    import jax

    venv = DummyVecEnv([lambda: codesign.envs.make_env(ENV_ID)])
    s = resolve_settings("default", algo="sbx_tqc", algo_kwargs=TINY["sbx_tqc"])
    tqc = build_model(venv, s, SPACE.dim, 0)
    tqc.learn(600)  # past learning_starts: the moments are no longer zero
    states = learner_train_states(tqc)
    names = sorted(name for _, name in states)
    assert names == ["actor_state", "ent_coef_state", "qf1_state", "qf2_state"]

    def moments():
        leaves = [jax.tree_util.tree_leaves(getattr(o, n).opt_state) for o, n in states]
        return sum(float(abs(np.asarray(x, dtype=float)).sum()) for xs in leaves for x in xs)

    params = [getattr(o, n).params for o, n in states]
    before = moments()
    assert before > 0 and reset_learner_optimizers(tqc) == 4
    assert moments() < before
    # The weights stay: only the optimizer's state starts afresh.
    after = [getattr(o, n).params for o, n in states]
    for a, b in zip(params, after):
        assert all(np.array_equal(x, y) for x, y in zip(*map(jax.tree_util.tree_leaves, (a, b))))


def test_a_recurrent_policy_keeps_one_state_per_env_slot():
    # Episodes in lockstep over 3 envs must give what they give one at a time: a state shared
    # across slots, or one not started anew at each episode, would change the actions.
    s = resolve_settings("default", algo="recurrent_ppo", n_envs=1)
    space = check_design_env("MorphHopper-v1")
    model = build_model(make_vec_env("MorphHopper-v1", 1, vec="dummy"), s, space.dim, 0)
    designs = [space.default * f for f in (1.0, 0.9, 1.1, 0.95, 1.05)]
    act = policy_actor(model, deterministic=True)
    results = []
    for n in (1, 3):
        runner = EpisodeRunner(lambda: codesign.envs.make_env("MorphHopper-v1"), n)
        results.append(runner.run(designs, act, np.random.default_rng(0)))
        runner.close()
    np.testing.assert_allclose(results[0][0], results[1][0], rtol=1e-5)
    assert (results[0][1] == results[1][1]).all() and len(set(results[0][1])) > 1


@pytest.mark.heavy
def test_a_baseline_trains_with_the_learner_and_a_retrain_keeps_it(tmp_path):
    from baselines import retrain
    from baselines.trainer import train_fixed_design

    small = {"eval_episodes": 2, "stochastic_eval_episodes": 1, "n_envs": 2}
    first = train_fixed_design(
        ENV_ID, None, 2048, out=str(tmp_path / "td3"), algo="td3", algo_kwargs=TINY["td3"],
        **small,
    )  # fmt: skip
    assert first.method == "default" and RunDir(first.run_dir).config()["preset"]["algo"] == "td3"
    again = retrain(first.run_dir, 2048, out=str(tmp_path / "retrain"))
    config = RunDir(again.run_dir).config()
    assert again.method == "retrain" and config["preset"]["algo"] == "td3"
    assert config["preset"]["algo_kwargs"] == TINY["td3"]


def test_a_learner_of_an_extra_that_is_not_installed_says_how_to_install_it():
    from codesign.learners import Learner

    missing = Learner("sbx_ghost", "gym_morph_no_such_package", "TQC", on_policy=False, extra="sbx")
    with pytest.raises(ValueError, match=r"needs the package .*pip install \"gym-morph\[sbx\]\""):
        missing.load()
    bare = Learner("ghost", "gym_morph_no_such_package", "TQC", on_policy=False)
    with pytest.raises(ImportError):  # a package gym-morph installs itself: a broken install
        bare.load()
