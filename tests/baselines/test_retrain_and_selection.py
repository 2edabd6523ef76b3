"""Retrain (a run's design, trained from scratch) and a search's re-evaluation on fresh seeds."""

import json
import os

import numpy as np
import pytest

import codesign
from baselines import cli, retrain, run_baseline
from baselines.executors import SerialExecutor
from baselines.sweep import reevaluate_trial
from codesign.evaluation import FINAL_SEEDS, SELECTION_SEEDS
from codesign.rundir import FINAL_KEYS, RunDir, RunDirError
from tests.codesign import toy
from tests.codesign.toy import ENV_ID, TOY

#: PPO sizes of the toy runs here (no histograms).
SMALL = {**TOY, "histogram_every": 0}


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    """A finished tiny co-design run of the toy env, with an env keyword."""
    out = str(tmp_path_factory.mktemp("retrain") / "codesign")
    codesign.train(ENV_ID, 8192, seed=0, out=out, env_kwargs={"bonus": 2.0}, **SMALL)
    return out


def test_retrain_trains_from_scratch_on_the_run_s_final_design(toy_run, tmp_path):
    source = RunDir(toy_run)
    toy.BONUSES.clear()
    out = str(tmp_path / "retrain")
    result = retrain(toy_run, 2048, seed=1, out=out)
    record = json.loads(open(os.path.join(out, "final.json")).read())
    assert tuple(record)[: len(FINAL_KEYS)] == FINAL_KEYS and record == result.to_dict()
    assert record["method"] == "retrain" and record["source"] == os.path.normpath(toy_run)
    assert record["design"] == source.final().design and record["seed"] == 1
    assert record["timesteps_train"] == 2048 and record["eval_seeds"] == "final"
    assert record["stochastic_return_mean"] is not None
    # The run's own settings and env keywords, in every env the retrain made.
    config = RunDir(out).config()
    assert config["preset"] == source.config()["preset"] and config["method"] == "retrain"
    assert config["env_kwargs"] == {"bonus": 2.0} and config["source"] == record["source"]
    assert toy.BONUSES and set(toy.BONUSES) == {2.0}
    assert record["return_mean"] > toy.LENGTH  # the most an episode pays without the bonus
    assert RunDir(out).has_checkpoint  # the policy, for `codesign eval` and rendering
    with pytest.raises(RunDirError, match="finished run"):
        retrain(toy_run, 2048, seed=1, out=out)
    with pytest.raises(RunDirError, match="holds another run"):
        os.remove(os.path.join(out, "final.json"))
        retrain(toy_run, 4096, seed=1, out=out)


def test_the_retrain_command_takes_a_sweep_and_its_own_preset(tmp_path, capsys):
    sweep = str(tmp_path / "random")
    run_baseline(
        "random", ENV_ID, 4096, seed=0, out=sweep, design_timesteps=2048, executor=SerialExecutor(),
        total_timesteps=4096, **SMALL,
    )  # fmt: skip
    out = str(tmp_path / "retrain")
    flags = ["--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "2"]
    args = ["retrain", sweep, "--timesteps", "1024", "--seed", "3", "--out", out]
    assert cli.main(args + ["--preset", "default", *flags]) == 0
    assert "retrain of" in capsys.readouterr().out
    final = RunDir(out).final()
    assert final.method == "retrain" and final.design == RunDir(sweep).final().design
    preset = RunDir(out).config()["preset"]
    assert preset["name"] == "default" and preset["n_envs"] == 2 and final.eval_episodes == 2
    assert RunDir(out).config()["command"] == ["baselines", *args, "--preset", "default", *flags]
    # Without --preset: the sweep's settings (its best trial's).
    assert RunDir(sweep).settings()["n_components"] == TOY["n_components"]
    missing = str(tmp_path / "nowhere")
    assert cli.main(["retrain", missing, "--timesteps", "1024", "--out", str(tmp_path / "x")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


def test_a_search_reports_its_chosen_trial_re_evaluated_on_fresh_seeds(tmp_path):
    toy.RESET_SEEDS.clear()
    toy.BONUSES.clear()
    seen = {}

    def reevaluation(spec):  # in this process (a serial executor), so a closure will do
        start = len(toy.RESET_SEEDS)
        scores = reevaluate_trial(spec)
        seen["seeds"] = toy.RESET_SEEDS[start:]
        seen["scores"] = scores
        return scores

    out = str(tmp_path / "random")
    final = run_baseline(
        "random", ENV_ID, 4096, seed=0, out=out, design_timesteps=2048, total_timesteps=6144,
        executor=SerialExecutor(), reevaluate_fn=reevaluation, env_kwargs={"bonus": 1.0},
        **SMALL,
    ).to_dict()  # fmt: skip
    sweep = RunDir(out)
    trials = [sweep.trial(f"t{i:03d}").final().to_dict() for i in range(3)]
    best = max(trials, key=lambda r: r["return_mean"])
    # The trials chose on the seeds of choices, with the protocol's number of episodes ...
    assert all(
        r["eval_seeds"] == "selection" and r["stochastic_return_mean"] is None for r in trials
    )
    assert all(r["eval_episodes"] == TOY["eval_episodes"] for r in trials)
    chosen = toy.RESET_SEEDS[: len(toy.RESET_SEEDS) - len(seen["seeds"])]
    assert all(s in SELECTION_SEEDS for s in chosen)
    assert len([s for s in chosen if s >= 1000]) == 3 * TOY["eval_episodes"]  # (training: small)
    # ... and the chosen one was scored again on fresh ones, which final.json reports.
    stochastic = 20  # the preset's sampled-action episodes
    assert len(seen["seeds"]) == TOY["eval_episodes"] + stochastic
    assert all(s in FINAL_SEEDS for s in seen["seeds"]) and not set(seen["seeds"]) & set(chosen)
    assert final["best_trial"] == best["trial"] and final["design"] == best["design"]
    assert final["selection_return_mean"] == best["return_mean"]
    assert final["return_mean"] == seen["scores"]["return_mean"]
    assert final["stochastic_return_mean"] == seen["scores"]["stochastic_return_mean"]
    # Every evaluation step counted: the selection episodes of every trial and the re-evaluation.
    assert final["timesteps_eval"] == sum(r["timesteps_eval"] for r in trials) + int(
        seen["scores"]["timesteps_eval"]
    )
    assert final["timesteps_train"] == 3 * 2048
    assert set(toy.BONUSES) == {1.0} and sweep.env_kwargs() == {"bonus": 1.0}
    assert sweep.trial("t000").config()["env_kwargs"] == {"bonus": 1.0}
    # Deterministic: the re-evaluation, done again, gives the same numbers; a rerun of the
    # finished sweep reuses it instead of evaluating again.
    again = reevaluate_trial(
        {
            "trial_dir": sweep.trial(best["trial"]).path,
            "seed": best["seed"] + 2,
            "env_kwargs": {"bonus": 1.0},
        }
    )
    assert again == seen["scores"]
    seen.clear()
    rerun = run_baseline(
        "random", ENV_ID, 4096, seed=0, out=out, design_timesteps=2048, total_timesteps=6144,
        executor=SerialExecutor(), reevaluate_fn=reevaluation, env_kwargs={"bonus": 1.0},
        **SMALL,
    ).to_dict()  # fmt: skip
    assert not seen and rerun == final
    rows = (tmp_path / "random" / "trials.csv").read_text().splitlines()
    assert rows[0].split(",")[-2:] == ["eval_seeds", "error"] and rows[1].count("selection") == 1


def test_the_default_baseline_chooses_nothing_and_scores_its_trial_by_the_protocol(tmp_path):
    out = str(tmp_path / "default")
    final = run_baseline(
        "default", ENV_ID, 2048, out=out, executor=SerialExecutor(), **SMALL
    ).to_dict()
    trial = RunDir(out).trial("t000").final().to_dict()
    assert trial["eval_seeds"] == "final" and trial["return_mean"] == final["return_mean"]
    assert "selection_return_mean" not in final and not RunDir(out).has("reevaluation.json")
    assert np.isfinite(final["stochastic_return_mean"])
