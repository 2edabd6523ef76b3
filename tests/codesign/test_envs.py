"""The training envs of a run (codesign/envs.py): the vector envs, which all give the same run,
and env keywords, recorded with a run, used by every env it makes and refused when wrong."""

import json
import os
import shutil

import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import codesign
from codesign import cli
from codesign.envs import DEFAULT_VEC, VECS, check_design_env, make_vec_env, resolve_vec
from codesign.reevaluation import evaluate
from codesign.rundir import RunDir
from gym_morph.vector.sb3 import MorphVecEnv
from gym_morph.vector.warp_physics import warp_available
from tests.codesign import toy
from tests.codesign.conftest import LEGACY
from tests.codesign.toy import ENV_ID, TOY
from tests.codesign.toy import ENV_ID as TOY_ID

#: A tiny co-design run: 2 envs of 64-step rollouts, a design update per 4 episodes, pruning.
TINY = dict(
    n_envs=2,
    n_steps=64,
    batch_size=64,
    n_epochs=2,
    design_batch=4,
    prune_designs=2,
    histogram_every=0,
    eval_episodes=2,
    stochastic_eval_episodes=0,
)
TOTAL = 2560


def without_wall_time(result):
    record = result.to_dict()
    record.pop("wall_time_s")
    record.pop("run_dir", None)
    return record


def test_the_default_is_batch_where_it_can_run_the_env():
    assert VECS["batch"] is MorphVecEnv and DEFAULT_VEC == "auto"
    assert resolve_vec("MorphAnt-Incline-v1", "auto") == "batch"
    assert resolve_vec(TOY_ID, "auto") == "dummy"
    assert resolve_vec(TOY_ID, "subproc") == "subproc"
    venv = make_vec_env("MorphWalker-v1", 2, seed=0)
    assert isinstance(venv, MorphVecEnv) and venv.num_envs == 2
    venv.close()
    assert isinstance(make_vec_env(TOY_ID, 2), DummyVecEnv)
    with pytest.raises(ValueError, match="DummyVecEnv"):
        make_vec_env(TOY_ID, 2, vec="batch")
    with pytest.raises(ValueError, match="'auto' or one of"):
        make_vec_env(TOY_ID, 2, vec="threads")


@pytest.mark.heavy
def test_codesign_on_batch_is_the_run_on_dummy(tmp_path):
    dummy = codesign.train("MorphHopper-v1", TOTAL, seed=4, vec="dummy", **TINY)
    out = str(tmp_path / "batch")
    argv = ["train", "MorphHopper-v1", "--timesteps", str(TOTAL), "--seed", "4", "--out", out]
    argv += ["--vec", "batch"]
    for key, value in TINY.items():
        argv += [f"--{key.replace('_', '-')}", str(value)]
    assert cli.main(argv) == 0
    with open(f"{out}/config.json") as f:
        assert json.load(f)["vec"] == "batch"
    with open(f"{out}/final.json") as f:
        batch = json.load(f)
    batch.pop("wall_time_s"), batch.pop("run_dir", None)
    assert batch == without_wall_time(dummy)
    assert dummy.timesteps_train == TOTAL


@pytest.mark.heavy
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
    for bad, words in (
        ('{"foo": 1}', ["refuses env_kwargs={'foo': 1}", "unexpected keyword argument 'foo'"]),
        ('{"design": [0.5]}', ["cannot set ['design']", "the body is what the method chooses"]),
    ):
        target = str(tmp_path / "bad")
        code = cli.main(
            ["train", "MorphHopper-v1", "--timesteps", "1e5", "--out", target, "--env-kwargs", bad]
        )
        assert code == 2
        err = capsys.readouterr().err
        assert all(word in err for word in words), err
        assert not os.path.exists(target)
    with pytest.raises(SystemExit):
        cli.main(
            ["train", "MorphHopper-v1", "--timesteps", "1e5", "--out", "x", "--env-kwargs", "[1]"]
        )
    assert "--env-kwargs must be a JSON object" in capsys.readouterr().err


def test_directories_of_older_versions_mean_no_env_kwargs(tmp_path):
    copy = tmp_path / "legacy"
    shutil.copytree(LEGACY, copy)
    assert RunDir(copy / "codesign_run").env_kwargs() == {}
    assert check_design_env("MorphHopper-v1", {"healthy_reward": 0.5}).dim == 8


@pytest.mark.heavy
@pytest.mark.xdist_group("warp")  # on the worker that has compiled Warp's kernels
@pytest.mark.skipif(not warp_available(), reason='needs pip install "gym-morph[warp]"')
def test_warp_is_the_batch_on_mujoco_warp():
    venv = make_vec_env("MorphHopper-v1", 2, vec="warp", seed=0)
    assert isinstance(venv, MorphVecEnv) and venv._batch.engine == "warp"
    assert venv.reset().shape == (2, venv.observation_space.shape[0])
    venv.close()
