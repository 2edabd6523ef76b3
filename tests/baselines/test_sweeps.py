"""Sweeps: Bayesian optimization's ask/tell loop, failures, resumption, the Ray executor."""

import json
import os

import numpy as np
import pytest

from baselines import LocalExecutor, RayExecutor, run_baseline
from tests.baselines.synthetic import (
    REEVALUATION_GAP,
    SPACE,
    U_BEST,
    counting_trial,
    flaky_trial,
    quadratic_trial,
    reevaluation,
)

ENV = "Synthetic-v0"  # never made: the synthetic trials do not touch an env


def synthetic(method, out, trial_fn=quadratic_trial, **kwargs):
    """The baseline's final.json record."""
    kwargs.setdefault("executor", LocalExecutor(2))
    return run_baseline(
        method, ENV, 1000, seed=0, out=str(out), trial_fn=trial_fn, space=SPACE,
        reevaluate_fn=reevaluation, **kwargs,
    ).to_dict()  # fmt: skip


def test_bayesopt_finds_the_optimum_of_a_synthetic_objective(tmp_path):
    final = synthetic("bayesopt", tmp_path / "bo", design_timesteps=50, n_initial_points=5)
    assert final["trials"] == 20
    best_u = SPACE.normalize(np.array([final["design"][n] for n in SPACE.names]))
    assert np.linalg.norm(best_u - U_BEST) < 0.15
    with open(tmp_path / "bo" / "bayesopt.json") as f:
        state = json.load(f)
    # The sweep chose by the selection scores, and reports the chosen trial's re-evaluation.
    assert len(state["x"]) == 20 and min(state["y"]) == -final["selection_return_mean"]
    assert final["return_mean"] == final["selection_return_mean"] - REEVALUATION_GAP
    # and better than random sampling with the same number of evaluations
    rnd = synthetic("random", tmp_path / "rnd", design_timesteps=50, total_timesteps=1000)
    assert final["return_mean"] > rnd["return_mean"]


def test_batched_asks_with_several_workers(tmp_path):
    final = synthetic("bayesopt", tmp_path / "bo", design_timesteps=100, workers=3)
    assert final["trials"] == 10 and final["failed_trials"] == 0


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


def test_ray_executor_gives_the_records_of_the_local_one(tmp_path):
    local = synthetic("random", tmp_path / "local", design_timesteps=250, total_timesteps=1000)
    ray_executor = RayExecutor(num_cpus=2)
    try:
        remote = synthetic(
            "random",
            tmp_path / "ray",
            design_timesteps=250,
            total_timesteps=1000,
            executor=ray_executor,
        )
    finally:
        ray_executor.close()
    # Equal but for the wall time, which now includes the re-evaluation's.
    assert local.pop("wall_time_s") > 0 and remote.pop("wall_time_s") > 0
    assert local == remote
    for trial in ("t000", "t003"):
        with open(tmp_path / "local" / "trials" / trial / "final.json") as f:
            a = json.load(f)
        with open(tmp_path / "ray" / "trials" / trial / "final.json") as f:
            b = json.load(f)
        assert a == b


def test_bad_budgets_are_refused(tmp_path):
    with pytest.raises(ValueError, match="smaller than one trial"):
        synthetic("random", tmp_path / "x", design_timesteps=2000, total_timesteps=1000)
    with pytest.raises(ValueError, match="method"):
        synthetic("grid", tmp_path / "y")
    with pytest.raises(ValueError, match="workers"):
        synthetic("random", tmp_path / "z", workers=0)
