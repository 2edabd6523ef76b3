"""Sweep directories: opened as what they are, their record files and settings, and sweeps of
older versions."""

import os
import shutil

from baselines import run_baseline
from baselines.executors import SerialExecutor
from baselines.sweepdir import SweepDir, open_run
from codesign.rundir import RunDir
from tests.baselines.synthetic import SPACE, quadratic_trial, reevaluation

LEGACY = os.path.join(os.path.dirname(__file__), "..", "data", "run_v0_1_0")


def test_a_sweep_opens_as_a_sweep_and_its_trials_as_runs(tmp_path):
    out = tmp_path / "rnd"
    run_baseline(
        "random", "Synthetic-v0", 1000, out=str(out), trial_fn=quadratic_trial, space=SPACE,
        reevaluate_fn=reevaluation, executor=SerialExecutor(), design_timesteps=500, n_envs=1,
        n_steps=16, batch_size=16,
    )  # fmt: skip
    sweep = open_run(out)
    assert isinstance(sweep, SweepDir) and sweep.is_started and sweep.is_finished
    trial = open_run(out / "trials" / "t000")
    assert type(trial) is RunDir and trial.is_finished
    assert sweep.trial("t001").path == str(out / "trials" / "t001")
    assert sorted(sweep.record_files()) == sorted(
        ["final.json", "sweep.json", "trials.csv", "reevaluation.json"]
    )
    # No trial of these kept a config.json: the settings are the sweep's preset and overrides.
    settings = sweep.settings()
    assert settings["name"] == "default" and settings["n_envs"] == 1 and settings["n_steps"] == 16
    assert sweep.env_kwargs() == {} and sweep.training_progress() == []
    assert "run the sweep's command again" in sweep.final_advice()
    assert type(open_run(tmp_path / "nothing")) is RunDir


def test_a_sweep_of_an_older_version_means_no_env_kwargs(tmp_path):
    copy = tmp_path / "legacy"
    shutil.copytree(LEGACY, copy)
    assert SweepDir(copy / "default_sweep").env_kwargs() == {}
    assert isinstance(open_run(copy / "default_sweep"), SweepDir)
    assert open_run(copy / "default_sweep").final().method == "default"
