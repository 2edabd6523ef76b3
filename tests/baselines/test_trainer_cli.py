"""The fixed-design trainer and the ``baselines`` command on a real env, and ``compare``."""

import json
import os

import numpy as np
import pytest

import codesign
from baselines import cli, load_runs, markdown_table, plot, train_fixed_design
from codesign.rundir import FINAL_KEYS
from tests.codesign.toy import ENV_ID as TOY_ID
from tests.codesign.toy import TOY

SMALL = ["--n-envs", "2", "--eval-episodes", "2"]


def test_fixed_design_trainer_uses_the_design_and_the_protocol(tmp_path):
    design = {"leg_length": 0.7, "foot_radius": 0.08}
    record = train_fixed_design(
        "MorphHopper-v0",
        design,
        1024,
        seed=3,
        out=str(tmp_path / "t"),
        method="random",
        n_envs=2,
        eval_episodes=3,
    )
    record = record.to_dict()
    assert tuple(record)[: len(FINAL_KEYS)] == FINAL_KEYS
    assert record["method"] == "random" and record["seed"] == 3
    assert record["design"]["leg_length"] == 0.7 and record["design"]["foot_radius"] == 0.08
    assert record["eval_episodes"] == 3 and record["timesteps_train"] == 1024
    assert record["timesteps_eval"] > 0 and np.isfinite(record["return_mean"])
    with open(tmp_path / "t" / "final.json") as f:
        assert json.load(f) == record
    assert (tmp_path / "t" / "progress.csv").exists()


@pytest.fixture(scope="module")
def baseline_runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("baselines")
    default = str(root / "default")
    rnd = str(root / "random")
    assert (
        cli.main(["default", "MorphHopper-v0", "--timesteps", "1024", "--out", default, *SMALL])
        == 0
    )
    assert (
        cli.main(
            [
                "random",
                "MorphHopper-v0",
                "--timesteps",
                "1024",
                "--design-timesteps",
                "1024",
                "--total-timesteps",
                "2048",
                "--workers",
                "2",
                "--out",
                rnd,
                *SMALL,
            ]
        )
        == 0
    )
    return root, default, rnd


def test_cli_sweeps_write_their_files(baseline_runs):
    _, default, rnd = baseline_runs
    for out, method, trials in ((default, "default", 1), (rnd, "random", 2)):
        with open(os.path.join(out, "final.json")) as f:
            final = json.load(f)
        assert final["method"] == method and final["trials"] == trials
        assert final["timesteps_train"] == 1024 * trials  # the whole sweep's cost
        assert set(os.listdir(os.path.join(out, "trials"))) == {f"t{i:03d}" for i in range(trials)}
        assert os.path.exists(os.path.join(out, "trials.csv"))


def test_compare_reads_codesign_and_baseline_runs(baseline_runs, capsys):
    root, default, rnd = baseline_runs
    co = str(root / "codesign")
    codesign.train(TOY_ID, 8192, seed=0, out=co, **{**TOY, "histogram_every": 0})
    runs = load_runs([co, default, rnd])
    table = markdown_table(runs)
    assert table.count("\n") == 4  # header, rule and three rows
    assert "| codesign | 0 |" in table and "| random | 0 |" in table
    figure = plot(runs, str(root / "fig3.png"))
    assert len(figure.axes) == 2 and os.path.getsize(root / "fig3.png") > 1000
    assert cli.main(["compare", co, default, rnd, "--plot", str(root / "again.png")]) == 0
    assert "| default |" in capsys.readouterr().out
    assert cli.main(["compare", str(root)]) == 2
    assert "no final.json" in capsys.readouterr().err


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
                "MorphHopper-v0",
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
