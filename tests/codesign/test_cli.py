"""Training and the ``codesign`` command: files, bad input, interruption and resumption."""

import json
import os

import pytest

import codesign
from codesign import cli
from codesign.record import FINAL_KEYS
from codesign.rundir import RunDir
from tests.codesign.toy import ENV_ID, TOTAL, TOY, Interrupt


def read_progress(run_dir):
    return RunDir(run_dir).progress()


@pytest.mark.heavy
def test_cli_run_writes_every_file(hopper_run, capsys):
    code, out = hopper_run
    assert code == 0
    files = set(os.listdir(out))
    assert {
        "config.json",
        "progress.csv",
        "design_history.jsonl",
        "histograms.jsonl",
        "final.json",
        "checkpoint",
    } <= files
    assert any(f.startswith("events.out.tfevents") for f in files)
    assert set(os.listdir(os.path.join(out, "checkpoint"))) == {
        "model.zip",
        "vecnormalize.pkl",
        "state.json",
        "torch_rng.pt",
    }
    with open(os.path.join(out, "final.json")) as f:
        final = json.load(f)
    assert tuple(final) == FINAL_KEYS
    assert final["method"] == "codesign" and final["timesteps_train"] == 5120
    assert set(final["design"]) == {
        "torso_length",
        "torso_radius",
        "thigh_length",
        "thigh_radius",
        "leg_length",
        "leg_radius",
        "foot_length",
        "foot_radius",
    }
    with open(os.path.join(out, "config.json")) as f:
        config = json.load(f)
    assert config["seed"] == 0 and config["preset"]["n_envs"] == 2
    assert {"mujoco", "stable_baselines3", "gymnasium"} <= set(config["versions"])
    assert config["command"][:3] == ["codesign", "train", "MorphHopper-v1"]
    rows = read_progress(out)
    assert rows and "design/alive" in rows[-1]


def test_cli_eval_re_evaluates_a_finished_run(hopper_run, capsys):
    _, out = hopper_run
    capsys.readouterr()
    assert cli.main(["eval", out, "--episodes", "3"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["episodes"] == 3 and report["timesteps_eval"] > 0


def test_existing_run_directory_is_refused_untouched(hopper_run, hopper_flags, capsys):
    _, out = hopper_run
    before = {f: os.path.getmtime(os.path.join(out, f)) for f in os.listdir(out)}
    code = cli.main(["train", "MorphHopper-v1", "--timesteps", "5120", "--out", out, *hopper_flags])
    assert code == 2
    assert "already exists" in capsys.readouterr().err
    assert before == {f: os.path.getmtime(os.path.join(out, f)) for f in os.listdir(out)}


@pytest.mark.parametrize(
    "args, words",
    [
        (["NoSuchEnv-v0", "--timesteps", "1e4"], ["unknown env id", "MorphHopper-v1"]),
        (["CartPole-v1", "--timesteps", "1e4"], ["no design API"]),
        (["MorphHopper-v1", "--timesteps", "1000"], ["too small", "at least"]),
        (["MorphHopper-v1", "--timesteps", "1e5", "--n-envs", "-2"], ["n_envs=-2"]),
        (["MorphHopper-v1", "--timesteps", "1e5", "--prune-designs", "0"], ["prune_designs=0"]),
    ],
)
def test_bad_input_is_refused_before_training(tmp_path, capsys, args, words):
    out = str(tmp_path / "run")
    assert cli.main(["train", *args, "--out", out]) == 2
    err = capsys.readouterr().err
    for word in words:
        assert word in err
    assert not os.path.exists(out)


def test_bad_timesteps_are_refused_by_the_parser(capsys):
    with pytest.raises(SystemExit):
        cli.main(["train", "MorphHopper-v1", "--timesteps", "lots", "--out", "x"])
    assert "--timesteps must be a number" in capsys.readouterr().err


@pytest.mark.heavy
def test_an_interrupted_run_resumes_to_the_same_total(tmp_path):
    out = str(tmp_path / "run")
    with pytest.raises(KeyboardInterrupt):
        codesign.train(
            ENV_ID,
            TOTAL,
            seed=0,
            out=out,
            checkpoint_every=4096,
            callbacks=lambda cd: [Interrupt(9000)],
            **TOY,
        )
    assert not os.path.exists(os.path.join(out, "final.json"))
    with open(os.path.join(out, "checkpoint", "state.json")) as f:
        assert json.load(f)["num_timesteps"] == 8960  # the start of the interrupted rollout
    result = codesign.train(ENV_ID, TOTAL, out=out, resume=True)
    assert result.timesteps_train == TOTAL
    assert os.path.exists(os.path.join(out, "progress.0.csv"))
    steps = [float(r["time/total_timesteps"]) for r in read_progress(out)]
    assert steps == sorted(steps) and steps[-1] == TOTAL
    with pytest.raises(ValueError, match="already finished"):
        codesign.train(ENV_ID, TOTAL, out=out, resume=True)
    with pytest.raises(ValueError, match="same env id and --timesteps"):
        codesign.train(ENV_ID, TOTAL * 2, out=out, resume=True)


def test_every_preset_field_is_a_flag():
    import dataclasses

    from codesign.presets import Preset

    parser = cli._parser()
    args = parser.parse_args(
        ["train", "MorphHopper-v1", "--timesteps", "1e5", "--out", "x", "--n-steps", "128"]
        + ["--learning-rate", "1e-4", "--no-lr-decay", "--net-arch", "[64, 64]"]
        + ["--schedule", '{"warmup": 0.05}', "--histogram-every", "2.5e5", "--init", "default"]
    )
    assert cli.preset_overrides(args) == {
        "n_steps": 128,
        "learning_rate": 1e-4,
        "lr_decay": False,
        "net_arch": [64, 64],
        "schedule": {"warmup": 0.05},
        "histogram_every": 250000,
        "init": "default",
    }
    flags = {a.dest for a in parser._subparsers._group_actions[0].choices["train"]._actions}
    assert {f.name for f in dataclasses.fields(Preset)} - flags == {"name"}


@pytest.mark.heavy
def test_a_resumed_run_refuses_other_settings(tmp_path):
    out = str(tmp_path / "run")
    with pytest.raises(KeyboardInterrupt):
        codesign.train(ENV_ID, TOTAL, out=out, callbacks=lambda cd: [Interrupt(5000)], **TOY)
    with pytest.raises(ValueError, match=r"\['n_steps'\] differ"):
        codesign.train(ENV_ID, TOTAL, out=out, resume=True, n_steps=32)
    assert not os.path.exists(os.path.join(out, "final.json"))


def test_a_bad_json_flag_shows_an_object_as_its_example(capsys):
    with pytest.raises(SystemExit):
        cli.main(
            [
                "train",
                "MorphHopper-v1",
                "--timesteps",
                "1e5",
                "--out",
                "x",
                "--algo-kwargs",
                "{lr: 1}",
            ]
        )
    err = capsys.readouterr().err
    assert "argument --algo-kwargs" in err and '{"learning_starts": 1000}' in err
    assert (
        cli.main(
            ["train", "MorphHopper-v1", "--timesteps", "1e5", "--out", "x", "--algo-kwargs", "[1]"]
        )
        == 2
    )
    assert 'must be a mapping such as {"learning_starts": 1000}' in capsys.readouterr().err


def test_an_error_of_the_run_itself_keeps_its_traceback(tmp_path, monkeypatch):
    # Bad input is refused before any work (exit code 2); an error raised once the run has
    # begun is not turned into a one-line message: it propagates with its traceback.
    from codesign import lifecycle

    def broken(*args, **kwargs):
        raise ValueError("raised mid-run")

    monkeypatch.setattr(lifecycle, "run", broken)
    args = ["train", ENV_ID, "--timesteps", "2048", "--out", str(tmp_path / "run")]
    with pytest.raises(ValueError, match="raised mid-run"):
        cli.main(args + ["--n-envs", "4", "--n-steps", "64", "--batch-size", "128"])
    assert cli.main(args + ["--n-envs", "0"]) == 2  # and bad input still gets its message
