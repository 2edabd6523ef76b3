"""The co-design callback with PPO, on a toy env whose best design is known."""

import json
import os

import numpy as np
import pytest

import codesign
from codesign.distribution import DesignDistribution
from tests.codesign.toy import ENV_ID, LENGTH, SPACE, TOTAL, TOY, U_BEST


@pytest.fixture(scope="module")
def toy_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("toy") / "run")
    return codesign.train(ENV_ID, TOTAL, seed=0, out=out, **TOY), out


def read_jsonl(path):
    with open(path) as f:
        return [json.loads(line) for line in f]


def test_the_distribution_moves_to_the_best_design(toy_run):
    result, _ = toy_run
    final = SPACE.normalize(np.array([result.design[n] for n in SPACE.names]))
    initial = DesignDistribution(2, 4, rng=np.random.default_rng(0)).means
    start = np.min(np.linalg.norm(initial - U_BEST, axis=1))
    assert np.linalg.norm(final - U_BEST) < 0.15 < start
    assert result.return_mean > LENGTH * 0.95


def test_pruning_happens_on_schedule_and_halves_the_alive_components(toy_run):
    _, out = toy_run
    history = read_jsonl(os.path.join(out, "design_history.jsonl"))
    prunes = [h for h in history if h["event"] == "prune"]
    assert [sum(h["alive"]) for h in prunes] == [2, 1]
    rollout = TOY["n_envs"] * TOY["n_steps"]
    for h, fraction in zip(prunes, (0.3, 0.5)):
        # at the first PPO iteration boundary at or after the scheduled step
        assert fraction * TOTAL <= h["timesteps"] < fraction * TOTAL + rollout
    # only the components alive before a pruning were scored
    alive_before = [[True] * 4, prunes[0]["alive"]]
    for h, before in zip(prunes, alive_before):
        assert [s is not None for s in h["scores"]] == before
    updates = [h for h in history if h["event"] == "update"]
    assert updates and all(0.1 * TOTAL <= h["timesteps"] < 0.9 * TOTAL + rollout for h in updates)
    assert [h["event"] for h in history].count("finetune") == 1


def test_evaluation_steps_are_counted(toy_run):
    result, out = toy_run
    histograms = read_jsonl(os.path.join(out, "histograms.jsonl"))
    assert [h["timesteps"] for h in histograms] == [0, 8192, 16384]
    assert all(len(h["returns"]) == TOY["histogram_designs"] for h in histograms)
    episodes = (
        len(histograms) * TOY["histogram_designs"]
        + (4 + 2) * TOY["prune_designs"]
        + TOY["eval_episodes"]
        + codesign.get_preset("default").stochastic_eval_episodes  # the sampled-action score
    )
    assert result.timesteps_eval == episodes * LENGTH
    assert result.timesteps_train == TOTAL


def test_same_seed_same_result(toy_run, tmp_path):
    first, out = toy_run
    second = codesign.train(ENV_ID, TOTAL, seed=0, out=str(tmp_path / "again"), **TOY)
    a, b = first.to_dict(), second.to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    history = read_jsonl(os.path.join(out, "design_history.jsonl"))
    assert history == read_jsonl(str(tmp_path / "again" / "design_history.jsonl"))


def test_subproc_vec_env_reaches_every_env_and_learns(tmp_path):
    schedule = {**TOY["schedule"], "prune_at": (0.5,)}
    small = {**TOY, "histogram_every": 0, "n_components": 2, "schedule": schedule}
    result = codesign.train(ENV_ID, 8192, seed=1, out=str(tmp_path / "sub"), vec="subproc", **small)
    history = read_jsonl(str(tmp_path / "sub" / "design_history.jsonl"))
    updates = [h for h in history if h["event"] == "update"]
    assert len(updates) >= 20 and all(h["batch"] > 0 for h in updates)
    assert [sum(h["alive"]) for h in history if h["event"] == "prune"] == [1]
    assert result.timesteps_train == 8192
