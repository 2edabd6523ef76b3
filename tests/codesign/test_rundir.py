"""The run directory: one owner of the files, clear errors, and directories of older versions."""

import os

import numpy as np
import pytest
from stable_baselines3 import PPO

import codesign
from codesign import cli, plots
from codesign.checkpoint import load_policy
from codesign.envs import DesignVecNormalize, make_vec_env
from codesign.evaluation import policy_actor
from codesign.reevaluation import evaluate
from codesign.rundir import RunDir, RunDirError


@pytest.mark.heavy
def test_a_legacy_run_evaluates_renders_and_plots(legacy, tmp_path, capsys):
    run, sweep = legacy
    final = RunDir(run).final()
    report = evaluate(run, episodes=2)
    assert np.isfinite(report["return_mean"]) and report["timesteps_eval"] > 0
    # The policy loads as 0.1.0 saved it: the same actions as through SB3's own loaders.
    model, normalizer = load_policy(RunDir(run))
    venv = DesignVecNormalize.load(
        os.path.join(run, "checkpoint", "vecnormalize.pkl"), make_vec_env(final.env_id, 1)
    )
    reference = PPO.load(os.path.join(run, "checkpoint", "model.zip"), env=venv, device="cpu")
    obs = np.random.default_rng(0).normal(size=(16, venv.observation_space.shape[0]))
    ours = policy_actor(model, True, normalizer)(obs)
    theirs = policy_actor(reference, True)(obs)
    venv.close()
    assert np.array_equal(ours, theirs)
    strip = str(tmp_path / "gait.png")
    assert cli.main(["render", run, "--filmstrip", strip, "--max-steps", "30"]) == 0
    assert os.path.getsize(strip) > 1000
    for draw in (
        plots.plot_reward_histograms,
        plots.plot_design_evolution,
        plots.plot_learning_curve,
    ):
        assert draw(run).axes
    assert plots.run_summary(run)["return_mean"] == final.return_mean


def test_a_legacy_run_killed_before_its_end_resumes(legacy):
    run, _ = legacy
    os.remove(os.path.join(run, "final.json"))
    result = codesign.train("MorphHopper-v0", 4096, out=run, resume=True)  # a v0 record
    assert result.timesteps_train == 4096 and RunDir(run).final() == result


def test_an_unfinished_run_says_how_to_resume_it(legacy, capsys):
    run, _ = legacy
    os.remove(os.path.join(run, "final.json"))
    assert cli.main(["eval", run]) == 2
    err = capsys.readouterr().err
    assert "is not a finished run: no final.json" in err and "--resume" in err
    assert cli.main(["render", run, "--filmstrip", "x.png"]) == 2
    assert "still going or was it killed" in capsys.readouterr().err


def test_directories_that_are_not_runs_get_clear_errors(legacy, tmp_path, capsys):
    run, sweep = legacy
    missing = str(tmp_path / "nowhere")
    assert cli.main(["eval", missing]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert cli.main(["eval", str(tmp_path)]) == 2
    assert "not a finished run: no final.json and no config.json" in capsys.readouterr().err
    assert cli.main(["eval", sweep]) == 2
    assert "baseline sweep directory" in capsys.readouterr().err
    with open(os.path.join(run, "design_history.jsonl"), "a") as f:
        f.write('{"timesteps": 4\n')
    with pytest.raises(RunDirError, match="damaged at line"):
        plots.plot_design_evolution(run)


def test_progress_joins_the_parts_written_before_resumes(tmp_path):
    run = RunDir(tmp_path)
    for name, steps in (("progress.csv", 3), ("progress.1.csv", 2), ("progress.0.csv", 1)):
        (tmp_path / name).write_text(f"time/total_timesteps\n{steps}\n")
    assert [r["time/total_timesteps"] for r in run.progress()] == ["1", "2", "3"]
    run.keep_progress()
    assert (tmp_path / "progress.2.csv").exists() and not (tmp_path / "progress.csv").exists()


def test_records_after_a_checkpoint_s_step_and_a_line_cut_short_are_dropped(tmp_path):
    from codesign.rundir import DESIGN_HISTORY, RunDir

    run = RunDir(tmp_path)
    assert run.truncate_records(DESIGN_HISTORY, 0) == 0 and not run.has(DESIGN_HISTORY)
    for steps in (0, 100, 100, 200):
        run.append(DESIGN_HISTORY, {"timesteps": steps})
    with open(run.file(DESIGN_HISTORY), "a") as f:
        f.write('{"timesteps": 3')  # killed while appending
    assert run.truncate_records(DESIGN_HISTORY, 100) == 2
    assert [r["timesteps"] for r in run.records(DESIGN_HISTORY)] == [0, 100, 100]
    assert run.truncate_records(DESIGN_HISTORY, 100) == 0
    with open(run.file(DESIGN_HISTORY), "a") as f:
        f.write('{"timesteps": \n{"timesteps": 400}\n')  # damaged before the last line
    with pytest.raises(RunDirError, match="damaged at line 4"):
        run.truncate_records(DESIGN_HISTORY, 100)
