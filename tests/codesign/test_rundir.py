"""The run directory: one owner of the files, clear errors, and directories of older versions."""

import os
import shutil

import numpy as np
import pytest
from stable_baselines3 import PPO

import codesign
from baselines import cli as baselines_cli
from codesign import cli, plots
from codesign.envs import DesignVecNormalize, make_vec_env
from codesign.evaluation import FINAL_EVAL_SEED_OFFSET, evaluate, policy_actor
from codesign.rundir import FINAL_KEYS, RunDir, RunDirError, RunResult

LEGACY = os.path.join(os.path.dirname(__file__), "..", "data", "run_v0_1_0")


@pytest.fixture
def legacy(tmp_path):
    """A copy of the run and sweep directories written by gym-morph 0.1.0."""
    copy = tmp_path / "v0_1_0"
    shutil.copytree(LEGACY, copy)
    return str(copy / "codesign_run"), str(copy / "default_sweep")


def test_final_json_keys_derive_from_the_result_fields():
    result = RunResult(
        "E-v0", "random", 3, {"a": 1.0}, 2.0, 0.5, 4, 100, 10, 1.5, 1.0, 0.2, {"trial": "t1"}
    )
    record = result.to_dict()
    assert tuple(record) == FINAL_KEYS + ("trial",)
    assert RunResult.from_dict(record) == result
    with pytest.raises(RunDirError, match="lacks"):
        RunResult.from_dict({"env_id": "E-v0"})


def test_the_final_score_is_the_evaluation_protocol(hopper_run):
    # `codesign eval` with the run's own seed and episodes gives the score of final.json.
    _, out = hopper_run
    final = RunDir(out).final()
    seed = final.seed + FINAL_EVAL_SEED_OFFSET
    report = evaluate(out, episodes=final.eval_episodes, seed=seed)
    assert report["return_mean"] == final.return_mean


def test_a_legacy_run_evaluates_renders_compares_and_plots(legacy, tmp_path, capsys):
    run, sweep = legacy
    final = RunDir(run).final()
    report = evaluate(run, episodes=2)
    assert np.isfinite(report["return_mean"]) and report["timesteps_eval"] > 0
    # The policy loads as 0.1.0 saved it: the same actions as through SB3's own loaders.
    model, normalizer = RunDir(run).load_policy()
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
    assert baselines_cli.main(["compare", run, sweep]) == 0
    table = capsys.readouterr().out
    assert "| codesign |" in table and "| default |" in table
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
    result = codesign.train("MorphHopper-v0", 4096, out=run, resume=True)
    assert result.timesteps_train == 4096 and RunDir(run).final() == result


def test_an_unfinished_run_says_how_to_resume_it(legacy, capsys):
    run, _ = legacy
    os.remove(os.path.join(run, "final.json"))
    assert cli.main(["eval", run]) == 2
    err = capsys.readouterr().err
    assert "is not a finished run: no final.json" in err and "--resume" in err
    assert cli.main(["render", run, "--filmstrip", "x.png"]) == 2
    assert "still going or was it killed" in capsys.readouterr().err


def test_a_damaged_checkpoint_names_the_file_and_what_to_do(legacy, capsys):
    run, _ = legacy
    os.remove(os.path.join(run, "final.json"))
    state = os.path.join(run, "checkpoint", "state.json")
    with open(state) as f:
        text = f.read()
    with open(state, "w") as f:
        f.write(text[:100])  # cut short, as by a full disk
    args = ["train", "MorphHopper-v0", "--timesteps", "4096", "--out", run, "--resume"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert state in err and "damaged" in err and "not valid JSON" in err
    assert "start the run again" in err
    assert not os.path.exists(os.path.join(run, "final.json"))
    os.remove(os.path.join(run, "checkpoint", "model.zip"))
    with pytest.raises(RunDirError, match="incomplete: no model.zip"):
        RunDir(run).load_policy()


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
