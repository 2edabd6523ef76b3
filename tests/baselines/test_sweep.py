"""Sweeps: Bayesian optimization's ask/tell loop, failures, resumption, the searches'
re-evaluation on fresh seeds, a hand-chosen body, and budgets refused before any trial."""

import json
import os

import numpy as np
import pytest

from baselines import LocalExecutor, run_baseline
from baselines.executors import SerialExecutor
from baselines.sweep import reevaluate_trial, smallest_budget
from baselines.sweepdir import SweepDir
from codesign.evaluation import FINAL_SEEDS, SELECTION_SEEDS
from tests.baselines.synthetic import (
    REEVALUATION_GAP,
    SPACE,
    U_BEST,
    counting_trial,
    flaky_trial,
    quadratic_trial,
    reevaluation,
)
from tests.codesign import toy
from tests.codesign.toy import ENV_ID, TOY

#: PPO sizes of the toy runs here (no histograms).
SMALL = {**TOY, "histogram_every": 0}


ENV = "Synthetic-v0"  # never made: the synthetic trials do not touch an env


#: A learner's rollout of 16 steps, so that the synthetic trials of 50 steps and more hold one.
SIZES = dict(n_envs=1, n_steps=16, batch_size=16)


def synthetic(method, out, trial_fn=quadratic_trial, **kwargs):
    """The baseline's final.json record."""
    kwargs.setdefault("executor", LocalExecutor(2))
    return run_baseline(
        method, ENV, 1000, seed=0, out=str(out), trial_fn=trial_fn, space=SPACE,
        reevaluate_fn=reevaluation, **{**SIZES, **kwargs},
    ).to_dict()  # fmt: skip


@pytest.mark.heavy
def test_bayesopt_finds_the_optimum_of_a_synthetic_objective(tmp_path):
    final = synthetic(
        "bayesopt", tmp_path / "bo", design_timesteps=50, n_initial_points=5,
        executor=SerialExecutor(),
    )  # fmt: skip
    assert final["trials"] == 20
    best_u = SPACE.normalize(np.array([final["design"][n] for n in SPACE.names]))
    assert np.linalg.norm(best_u - U_BEST) < 0.15
    with open(tmp_path / "bo" / "bayesopt.json") as f:
        state = json.load(f)
    # The sweep chose by the selection scores, and reports the chosen trial's re-evaluation.
    assert len(state["x"]) == 20 and min(state["y"]) == -final["selection_return_mean"]
    assert final["return_mean"] == final["selection_return_mean"] - REEVALUATION_GAP
    # and better than random sampling with the same number of evaluations
    rnd = synthetic(
        "random", tmp_path / "rnd", design_timesteps=50, total_timesteps=1000,
        executor=SerialExecutor(),
    )  # fmt: skip
    assert final["return_mean"] > rnd["return_mean"]


@pytest.mark.heavy
def test_batched_asks_with_several_workers(tmp_path):
    # In this process: the batches are the optimizer's, whatever runs their trials.
    final = synthetic(
        "bayesopt", tmp_path / "bo", design_timesteps=100, workers=3, executor=SerialExecutor()
    )
    assert final["trials"] == 10 and final["failed_trials"] == 0


@pytest.mark.heavy
def test_a_failing_trial_is_recorded_and_the_sweep_finishes(tmp_path):
    out = tmp_path / "rnd"
    final = synthetic(
        "random", out, trial_fn=flaky_trial, design_timesteps=200, total_timesteps=1000
    )
    assert final["trials"] == 4 and final["failed_trials"] == 1
    with open(out / "trials" / "t002" / "failed.json") as f:
        failed = json.load(f)
    assert "simulated crash in trial t002" in failed["error"]
    assert "Traceback" in failed["traceback"] and "flaky_trial" in failed["traceback"]
    assert not (out / "trials" / "t002" / "final.json").exists()
    rows = (out / "trials.csv").read_text().splitlines()
    assert len(rows) == 6 and any(r.startswith("t002,failed") for r in rows)
    # Bayesian optimization goes on past a failure too
    bo = synthetic(
        "bayesopt",
        tmp_path / "bo",
        trial_fn=flaky_trial,
        design_timesteps=200,
        executor=LocalExecutor(1),
    )
    assert bo["trials"] == 4 and bo["failed_trials"] == 1
    with open(tmp_path / "bo" / "bayesopt.json") as f:
        state = json.load(f)
    assert state["status"] == ["ok", "ok", "failed", "ok", "ok"] and state["y"][2] is None


@pytest.mark.heavy
def test_a_killed_sweep_resumes_without_redoing_finished_trials(tmp_path):
    out = tmp_path / "rnd"
    first = synthetic(
        "random", out, trial_fn=counting_trial, design_timesteps=200, total_timesteps=1000
    )
    # "kill": trial t003 never finished
    os.remove(out / "trials" / "t003" / "final.json")
    second = synthetic(
        "random", out, trial_fn=counting_trial, design_timesteps=200, total_timesteps=1000
    )
    marks = {
        name: (out / "marks" / name).read_text().count("ran") for name in os.listdir(out / "marks")
    }
    assert marks == {"t000": 1, "t001": 1, "t002": 1, "t003": 2, "t004": 1}
    assert first == second
    with pytest.raises(ValueError, match="different sweep"):
        synthetic(
            "random", out, trial_fn=counting_trial, design_timesteps=100, total_timesteps=1000
        )


@pytest.mark.heavy
def test_bayesopt_resumes_from_its_saved_points(tmp_path):
    out = tmp_path / "bo"
    first = synthetic(
        "bayesopt", out, trial_fn=counting_trial, design_timesteps=100, executor=LocalExecutor(1)
    )
    for trial in ("t008", "t009"):
        os.remove(out / "trials" / trial / "final.json")
    second = synthetic(
        "bayesopt", out, trial_fn=counting_trial, design_timesteps=100, executor=LocalExecutor(1)
    )
    marks = {
        name: (out / "marks" / name).read_text().count("ran") for name in os.listdir(out / "marks")
    }
    assert marks["t000"] == 1 and marks["t008"] == 2 and marks["t009"] == 2
    assert first == second


def test_bad_budgets_are_refused(tmp_path):
    with pytest.raises(ValueError, match="smaller than one trial"):
        synthetic("random", tmp_path / "x", design_timesteps=2000, total_timesteps=1000)
    with pytest.raises(ValueError, match="method"):
        synthetic("grid", tmp_path / "y")
    with pytest.raises(ValueError, match="workers"):
        synthetic("random", tmp_path / "z", workers=0)


def test_a_search_of_trials_smaller_than_a_rollout_is_refused_before_any_trial(tmp_path):
    # The default preset's rollout: 8 envs x 256 steps.
    cases = [
        ("bayesopt", 10, {}, ["a trial of T x 0.1 = 1 steps", "--timesteps 20480 or more"]),
        ("random", 1000, {}, ["= 100 steps", "(ppo: 2,048 steps)", "--timesteps 20480"]),
        ("random", 100_000, {"design_timesteps": 100}, ["--design-timesteps 2048 or more"]),
        ("default", 1000, {}, ["timesteps=1000 is less than one rollout", "--timesteps 2048"]),
    ]
    for method, timesteps, budgets, words in cases:
        out = tmp_path / method
        with pytest.raises(ValueError) as err:
            run_baseline(
                method, "MorphHopper-v1", timesteps, out=str(out), trial_fn=counting_trial,
                executor=SerialExecutor(), **budgets,
            )  # fmt: skip
        for word in words:
            assert word in str(err.value), str(err.value)
        assert not out.exists() and not (tmp_path / "marks").exists()  # no trial ran
    # Settings that shrink the rollout let the same budget through.
    final = run_baseline(
        "random", ENV_ID, 1000, out=str(tmp_path / "small"), trial_fn=quadratic_trial,
        reevaluate_fn=reevaluation, executor=SerialExecutor(), space=SPACE, total_timesteps=300,
        n_envs=1, n_steps=64, batch_size=64,
    )  # fmt: skip
    assert final.extra["trials"] == 3
    # The smallest budget is the smallest: one step less and a trial is short of the rollout.
    assert smallest_budget(0.1, 2048) == 20480 and int(20479 * 0.1) < 2048
    assert smallest_budget(0.3, 100, round) == 332 and round(331 * 0.3) < 100 <= round(332 * 0.3)


def test_a_fixed_design_sweep_trains_the_body_it_is_given(tmp_path):
    out = tmp_path / "fixed"
    final = synthetic("fixed", out, design={"a": 0.2}, executor=SerialExecutor())
    assert final["method"] == "fixed" and final["design"] == {"a": 0.2, "b": 0.5}
    assert final["trials"] == 1 and final["timesteps_train"] == 1000
    settings = json.loads((out / "sweep.json").read_text())
    assert settings["method"] == "fixed" and settings["design"] == {"a": 0.2, "b": 0.5}
    trial = json.loads((out / "trials" / "t000" / "final.json").read_text())
    assert trial["u"] == pytest.approx([-0.6, 0.0])  # its normalized design, for the record
    # The same sweep again is resumed; another body in the same directory is another sweep.
    assert synthetic("fixed", out, design={"a": 0.2}, executor=SerialExecutor()) == final
    with pytest.raises(ValueError, match="different sweep"):
        synthetic("fixed", out, design={"a": 0.3}, executor=SerialExecutor())
    for method, design, words in (
        ("default", {"a": 0.2}, "method='fixed' trains on the given design"),
        ("fixed", None, "pass design="),
        ("fixed", {"c": 0.2}, "unknown design parameter(s) ['c']; valid names: ['a', 'b']"),
        ("fixed", {"a": 1.5}, "a=1.5 is outside [0, 1]"),
    ):
        with pytest.raises(ValueError) as err:
            synthetic(method, tmp_path / "bad", design=design, executor=SerialExecutor())
        assert words in str(err.value)
        assert not (tmp_path / "bad").exists()


@pytest.mark.heavy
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
    sweep = SweepDir(out)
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


@pytest.mark.heavy
def test_the_default_baseline_chooses_nothing_and_scores_its_trial_by_the_protocol(tmp_path):
    out = str(tmp_path / "default")
    final = run_baseline(
        "default", ENV_ID, 2048, out=out, executor=SerialExecutor(), **SMALL
    ).to_dict()
    trial = SweepDir(out).trial("t000").final().to_dict()
    assert trial["eval_seeds"] == "final" and trial["return_mean"] == final["return_mean"]
    assert "selection_return_mean" not in final and not SweepDir(out).has("reevaluation.json")
    assert np.isfinite(final["stochastic_return_mean"])
