"""Training on the batched vector env: the same run as on DummyVecEnv, through every entry."""

import json

import pytest
from stable_baselines3.common.vec_env import DummyVecEnv

import codesign
from baselines import train_fixed_design
from codesign import cli
from codesign.envs import DEFAULT_VEC, VECS, make_vec_env, resolve_vec
from gym_morph.vector import MorphVecEnv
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
    assert resolve_vec("MorphAnt-Incline-v0", "auto") == "batch"
    assert resolve_vec(TOY_ID, "auto") == "dummy"
    assert resolve_vec(TOY_ID, "subproc") == "subproc"
    venv = make_vec_env("MorphWalker-v0", 2, seed=0)
    assert isinstance(venv, MorphVecEnv) and venv.num_envs == 2
    venv.close()
    assert isinstance(make_vec_env(TOY_ID, 2), DummyVecEnv)
    with pytest.raises(ValueError, match="DummyVecEnv"):
        make_vec_env(TOY_ID, 2, vec="batch")
    with pytest.raises(ValueError, match="'auto' or one of"):
        make_vec_env(TOY_ID, 2, vec="threads")


def test_codesign_on_batch_is_the_run_on_dummy(tmp_path):
    dummy = codesign.train("MorphHopper-v0", TOTAL, seed=4, vec="dummy", **TINY)
    out = str(tmp_path / "batch")
    argv = ["train", "MorphHopper-v0", "--timesteps", str(TOTAL), "--seed", "4", "--out", out]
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


def test_fixed_design_trainer_on_batch_is_the_run_on_dummy():
    runs = [
        train_fixed_design(
            "MorphAnt-v0", {"torso_radius": 0.3}, 1024, seed=2, n_envs=2, eval_episodes=2, vec=vec
        )
        for vec in ("batch", "dummy")
    ]
    assert without_wall_time(runs[0]) == without_wall_time(runs[1])
