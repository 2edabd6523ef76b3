"""Env keywords: recorded with a run and used by every env it makes, and refused when wrong."""

import json
import os
import shutil

import pytest

import codesign
from baselines import cli as baselines_cli
from codesign import cli
from codesign.envs import check_design_env
from codesign.evaluation import evaluate
from codesign.rundir import RunDir
from tests.codesign import toy
from tests.codesign.toy import ENV_ID, TOY

LEGACY = os.path.join(os.path.dirname(__file__), "..", "data", "run_v0_1_0")


def test_env_kwargs_reach_every_env_of_a_run_and_a_resume_keeps_them(tmp_path):
    out = str(tmp_path / "run")
    toy.BONUSES.clear()
    result = codesign.train(ENV_ID, 8192, seed=0, out=out, env_kwargs={"bonus": 10.0}, **TOY)
    # Training envs, pruning and histogram envs, the final evaluation's: all with the bonus.
    assert len(toy.BONUSES) >= 1 + TOY["n_envs"] + 4 and set(toy.BONUSES) == {10.0}
    assert result.return_mean > toy.LENGTH  # the most an episode pays without the bonus
    assert RunDir(out).config()["env_kwargs"] == {"bonus": 10.0}
    history = RunDir(out).records("histograms.jsonl")
    assert history and min(min(h["returns"]) for h in history) > toy.LENGTH
    # `codesign eval` makes its envs with the run's keywords
    toy.BONUSES.clear()
    assert evaluate(out, episodes=2)["return_mean"] > toy.LENGTH and set(toy.BONUSES) == {10.0}
    # A resume keeps them, and refuses others.
    os.remove(os.path.join(out, "final.json"))
    with pytest.raises(ValueError, match="keeps its env keywords"):
        codesign.train(ENV_ID, 8192, out=out, resume=True, env_kwargs={"bonus": 1.0})
    toy.BONUSES.clear()
    codesign.train(ENV_ID, 8192, out=out, resume=True)
    assert set(toy.BONUSES) == {10.0}


def test_the_commands_take_env_kwargs_and_refuse_bad_ones(tmp_path, capsys):
    out = str(tmp_path / "default")
    args = ["default", "MorphHopper-v0", "--timesteps", "1024", "--out", out]
    small = ["--n-envs", "2", "--eval-episodes", "2", "--stochastic-eval-episodes", "0"]
    assert baselines_cli.main([*args, *small, "--env-kwargs", '{"healthy_reward": 0.5}']) == 0
    assert RunDir(out).env_kwargs() == {"healthy_reward": 0.5}
    trial = RunDir(out).trial("t000")
    assert trial.config()["env_kwargs"] == {"healthy_reward": 0.5}
    assert json.loads(open(os.path.join(out, "sweep.json")).read())["env_kwargs"] == {
        "healthy_reward": 0.5
    }
    for bad, words in (
        ('{"foo": 1}', ["refuses env_kwargs={'foo': 1}", "unexpected keyword argument 'foo'"]),
        ('{"design": [0.5]}', ["cannot set ['design']", "the body is what the method chooses"]),
    ):
        target = str(tmp_path / "bad")
        code = cli.main(
            ["train", "MorphHopper-v0", "--timesteps", "1e5", "--out", target, "--env-kwargs", bad]
        )
        assert code == 2
        err = capsys.readouterr().err
        assert all(word in err for word in words), err
        assert not os.path.exists(target)
    with pytest.raises(SystemExit):
        cli.main(
            ["train", "MorphHopper-v0", "--timesteps", "1e5", "--out", "x", "--env-kwargs", "[1]"]
        )
    assert "--env-kwargs must be a JSON object" in capsys.readouterr().err


def test_directories_of_older_versions_mean_no_env_kwargs(tmp_path):
    copy = tmp_path / "legacy"
    shutil.copytree(LEGACY, copy)
    assert RunDir(copy / "codesign_run").env_kwargs() == {}
    assert RunDir(copy / "default_sweep").env_kwargs() == {}
    assert check_design_env("MorphHopper-v0", {"healthy_reward": 0.5}).dim == 8
