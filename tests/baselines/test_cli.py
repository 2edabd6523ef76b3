"""The ``baselines`` command: sweeps, a hand-chosen body, retrain, studies, and what it refuses."""

import dataclasses
import json
import os

import numpy as np
import pytest

from baselines import cli, run_baseline
from baselines.executors import SerialExecutor
from baselines.sweepdir import SweepDir
from codesign import cli as codesign_cli
from codesign.envs import check_design_env
from codesign.presets import DESIGN_FIELDS, Preset
from codesign.rundir import RunDir
from tests.baselines.conftest import SMALL
from tests.baselines.study_fns import TINY, name, write
from tests.codesign.toy import ENV_ID, TOY

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
#: PPO sizes of the toy runs here (no histograms).
TOY_SMALL = {**TOY, "histogram_every": 0}


@pytest.mark.heavy
def test_cli_sweeps_write_their_files(baseline_runs):
    _, default, rnd = baseline_runs
    for out, method, trials in ((default, "default", 1), (rnd, "random", 2)):
        with open(os.path.join(out, "final.json")) as f:
            final = json.load(f)
        assert final["method"] == method and final["trials"] == trials
        assert final["timesteps_train"] == 1024 * trials  # the whole sweep's cost
        assert set(os.listdir(os.path.join(out, "trials"))) == {f"t{i:03d}" for i in range(trials)}
        assert os.path.exists(os.path.join(out, "trials.csv"))


def test_cli_refuses_bad_input(tmp_path, capsys):
    assert (
        cli.main(["random", "NoSuchEnv-v0", "--timesteps", "1e4", "--out", str(tmp_path / "a")])
        == 2
    )
    assert "unknown env id" in capsys.readouterr().err
    assert (
        cli.main(
            [
                "bayesopt",
                "MorphHopper-v1",
                "--timesteps",
                "1e4",
                "--design-timesteps",
                "2e4",
                "--out",
                str(tmp_path / "b"),
            ]
        )
        == 2
    )
    assert "smaller than one trial" in capsys.readouterr().err
    assert not (tmp_path / "a").exists() and not (tmp_path / "b").exists()


@pytest.mark.heavy
def test_the_retrain_command_takes_a_sweep_and_its_own_preset(tmp_path, capsys):
    sweep = str(tmp_path / "random")
    run_baseline(
        "random", ENV_ID, 4096, seed=0, out=sweep, design_timesteps=2048, executor=SerialExecutor(),
        total_timesteps=4096, **TOY_SMALL,
    )  # fmt: skip
    out = str(tmp_path / "retrain")
    flags = ["--n-envs", "2", "--n-steps", "64", "--batch-size", "64", "--eval-episodes", "2"]
    args = ["retrain", sweep, "--timesteps", "1024", "--seed", "3", "--out", out]
    assert cli.main(args + ["--preset", "default", *flags]) == 0
    assert "retrain of" in capsys.readouterr().out
    final = RunDir(out).final()
    assert final.method == "retrain" and final.design == SweepDir(sweep).final().design
    preset = RunDir(out).config()["preset"]
    assert preset["name"] == "default" and preset["n_envs"] == 2 and final.eval_episodes == 2
    assert RunDir(out).config()["command"] == ["baselines", *args, "--preset", "default", *flags]
    # Without --preset: the sweep's settings (its best trial's).
    assert SweepDir(sweep).settings()["n_components"] == TOY["n_components"]
    missing = str(tmp_path / "nowhere")
    assert cli.main(["retrain", missing, "--timesteps", "1024", "--out", str(tmp_path / "x")]) == 2
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


@pytest.mark.heavy
def test_the_commands_take_env_kwargs(tmp_path):
    out = str(tmp_path / "default")
    args = ["default", "MorphHopper-v1", "--timesteps", "1024", "--out", out]
    small = ["--n-envs", "2", "--eval-episodes", "2", "--stochastic-eval-episodes", "0"]
    assert cli.main([*args, *small, "--env-kwargs", '{"healthy_reward": 0.5}']) == 0
    assert SweepDir(out).env_kwargs() == {"healthy_reward": 0.5}
    trial = SweepDir(out).trial("t000")
    assert trial.config()["env_kwargs"] == {"healthy_reward": 0.5}
    assert json.loads(open(os.path.join(out, "sweep.json")).read())["env_kwargs"] == {
        "healthy_reward": 0.5
    }


@pytest.mark.heavy
def test_default_with_a_design_trains_the_learner_on_a_hand_chosen_body(tmp_path, capsys):
    out = tmp_path / "chosen"
    args = ["default", "MorphHopper-v1", "--timesteps", "1024", "--out", str(out), *SMALL]
    assert cli.main([*args, "--design", "thigh_length=0.5, foot_length=0.3"]) == 0
    assert "fixed on MorphHopper-v1" in capsys.readouterr().out
    final = SweepDir(out).final()
    space = check_design_env("MorphHopper-v1")
    expected = space.as_dict(space.validate({"thigh_length": 0.5, "foot_length": 0.3}))
    assert final.method == "fixed" and final.design == expected  # the others at their default
    trial = SweepDir(out).trial("t000")
    assert trial.config()["design"] == expected and trial.final().design == expected
    assert trial.config()["method"] == "fixed" and final.timesteps_train == 1024
    # A normalized vector: every parameter in order, -1 the lower bound, +1 the upper.
    u = [0.2, 0, -1, 1, 0, 0, 0.5, 0]
    args = cli._parser().parse_args(["default", "MorphHopper-v1", "--timesteps", "1", "--out",
                                     "x", "--design", "u:" + ",".join(map(str, u))])  # fmt: skip
    body = cli.design_of(args.design, space, "MorphHopper-v1")
    assert np.allclose(body, space.denormalize(u)) and body[2] == space.low[2]
    # What is wrong is said with the env's names and bounds, before anything is made.
    bounds = "thigh_length in [0.225, 0.675] m (default 0.45)"
    for design, words in (
        ("thigh_lenght=0.5", ["unknown design parameter(s) ['thigh_lenght']", bounds]),
        ("thigh_length=0.9", ["thigh_length=0.9 is outside [0.225, 0.675]", bounds]),
        ("u:0.2,0", ["has 2 value(s); MorphHopper-v1 has 8 parameters", "torso_length, "]),
        ("u:0,0,0,0,0,0,0,1.5", ["must lie in [-1, 1]", "foot_radius: u=1.5", bounds]),
    ):
        target = tmp_path / "bad"
        code = cli.main(["default", "MorphHopper-v1", "--timesteps", "1024", "--out",
                         str(target), "--design", design])  # fmt: skip
        err = capsys.readouterr().err
        assert code == 2 and all(w in err for w in words), err
        assert not target.exists()
    for bad, words in (
        ("thigh_length", "NAME=METRES"),
        ("u:a,b", "u:V,V,..."),
        ("a=1,a=2", "names a parameter twice"),
        ("0,0.5,0", "say what the numbers are: u:0,0.5,0 for normalized values"),
    ):
        with pytest.raises(SystemExit):
            cli.main(["default", "MorphHopper-v1", "--timesteps", "1024", "--out", "x",
                      "--design", bad])  # fmt: skip
        assert words in capsys.readouterr().err


def test_fixed_design_commands_offer_only_the_flags_that_apply(capsys):
    assert set(DESIGN_FIELDS) < {f.name for f in dataclasses.fields(Preset)}
    design_flags = ["--" + name.replace("_", "-") for name in DESIGN_FIELDS]
    for command in (["default", "X"], ["random", "X"], ["bayesopt", "X"], ["retrain", "RUN"]):
        with pytest.raises(SystemExit):
            cli.main([*command, "--help"])
        text = capsys.readouterr().out
        assert "--n-envs" in text and "--learning-rate" in text and "--eval-episodes" in text
        assert not [flag for flag in design_flags if flag + " " in text], text
        assert ("--design DESIGN" in text) == (command[0] == "default")
        with pytest.raises(SystemExit):
            cli.main([*command, "--timesteps", "1024", "--out", "x", "--design-batch", "4"])
        assert "unrecognized arguments: --design-batch" in capsys.readouterr().err
    # Co-design keeps them all.
    with pytest.raises(SystemExit):
        codesign_cli.main(["train", "--help"])
    text = capsys.readouterr().out
    assert all(flag + " " in text for flag in design_flags)


def test_a_search_smaller_than_a_rollout_is_refused_before_any_trial(tmp_path, capsys):
    for method, timesteps in (("bayesopt", "10"), ("random", "1000")):
        out = tmp_path / method
        assert cli.main([method, "MorphHopper-v1", "--timesteps", timesteps, "--out",
                         str(out)]) == 2  # fmt: skip
        err = capsys.readouterr().err
        assert "less than one rollout of the learner (ppo: 2,048 steps)" in err, err
        assert "use --timesteps 20480 or more" in err and "every trial would fail" in err
        assert not out.exists()


@pytest.mark.heavy
def test_the_study_command_runs_resumes_and_checks_specs(tmp_path, capsys):
    spec = write(
        tmp_path / "one.toml",
        TINY.split("[methods.codesign]")[0] + "[methods.default]\nseeds = [0]\n",
    )
    out = str(tmp_path / "study")
    assert cli.main(["study", "run", spec, "--out", out]) == 0
    assert "1 of 1 runs done" in capsys.readouterr().out
    trial = SweepDir(os.path.join(out, name("default", 0))).trial("t000")
    assert trial.config()["command"] == ["baselines", "study", "run", spec, "--out", out]
    before = os.path.getmtime(os.path.join(out, name("default", 0), "final.json"))
    assert cli.main(["study", "run", spec, "--out", out, "--workers", "2"]) == 0
    assert os.path.getmtime(os.path.join(out, name("default", 0), "final.json")) == before
    committed = os.path.join(ROOT, "results", "hopper-1m", "spec.toml")
    assert cli.main(["study", "run", committed, "--out", str(tmp_path / "x"), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "21 runs, 27,000,000 training steps" in text and "the spec is valid" in text
    assert not (tmp_path / "x").exists()
    # With --restore, the dry run checks the export and says which runs it would copy.
    export = os.path.dirname(committed)
    args = ["study", "run", committed, "--out", str(tmp_path / "x"), "--dry-run"]
    assert cli.main(args + ["--restore", export]) == 0
    text = capsys.readouterr().out
    assert text.count("(restored, finished)") == 21 and f"21 to copy from {export}" in text
    assert cli.main(args + ["--restore", str(tmp_path)]) == 2
    assert "is not an exported study" in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
    bad = write(tmp_path / "bad.toml", "envs = ['MorphHopper-v1']\ntimesteps = -1\n[methods]\n")
    assert cli.main(["study", "run", bad, "--out", str(tmp_path / "y")]) == 2
    assert "bad.toml:2: timesteps = -1 must be a positive" in capsys.readouterr().err
    assert not (tmp_path / "y").exists()
