"""The training-episode log: one row per finished episode, with its own design, across resumes."""

import json
import os

import numpy as np
import pytest

import codesign
from codesign.episodes import NO_COMPONENT, EpisodeLog, has_episodes, read_episodes
from codesign.rundir import DESIGN_HISTORY, EPISODES, RunDir, RunDirError
from tests.codesign.toy import ENV_ID, LENGTH, SPACE, TOTAL, TOY, U_BEST, Interrupt, make_toy_run

# The toy's 4 envs end their 8-step episodes together: 4 episodes every 32 steps.
PER = TOY["n_envs"] * LENGTH


def assert_each_episode_once(episodes):
    assert len(episodes) == TOTAL // LENGTH
    assert np.all(episodes.length == LENGTH)
    steps, counts = np.unique(episodes.timestep, return_counts=True)
    assert np.array_equal(steps, np.arange(PER, TOTAL + 1, PER)) and np.all(counts == 4)
    assert np.all(np.diff(episodes.timestep) >= 0)


@pytest.fixture(scope="module")
def toy_run(made_once):
    """The toy's seed-0 run, shared with test_callback."""
    return made_once("toy-seed0", make_toy_run(0))[0]


@pytest.mark.heavy
def test_every_training_episode_is_logged_once_with_its_own_design(toy_run):
    episodes = read_episodes(toy_run)
    assert episodes.names == SPACE.names
    assert_each_episode_once(episodes)
    # The toy pays 1 - |u - U_BEST|^2 - 0.1 a^2 a step, |a| <= 1: the return is fixed by the
    # row's design up to the actions' cost, which it could not be were it another episode's.
    ceiling = LENGTH * (1.0 - np.sum((episodes.design - U_BEST) ** 2, axis=1))
    assert np.all(episodes.returns <= ceiling + 0.01)
    assert np.all(episodes.returns >= ceiling - 0.1 * LENGTH - 0.01)
    assert np.all(np.abs(episodes.design) <= 1.0)
    assert np.allclose(episodes.physical(SPACE), SPACE.denormalize(episodes.design))


def test_components_follow_the_mixture_then_the_mode_design(toy_run):
    episodes = read_episodes(toy_run)
    history = RunDir(toy_run).records(DESIGN_HISTORY)
    finetune = next(h["timesteps"] for h in history if h["event"] == "finetune")
    before, after = episodes.timestep <= finetune, episodes.timestep > finetune + PER
    assert set(episodes.component[before]) <= set(range(TOY["n_components"]))
    assert np.all(episodes.component[after] == NO_COMPONENT)
    # Once a pruning has ended the episodes begun before it, its removed components are gone.
    for prune in (h for h in history if h["event"] == "prune"):
        later = episodes.component[(episodes.timestep > prune["timesteps"] + PER) & before]
        assert not set(later) & set(prune["removed"])


@pytest.mark.heavy
def test_a_resumed_run_logs_each_episode_once(tmp_path):
    out = str(tmp_path / "run")
    with pytest.raises(KeyboardInterrupt):
        codesign.train(
            ENV_ID, TOTAL, seed=0, out=out, checkpoint_every=4096,
            callbacks=lambda cd: [Interrupt(9000)], **TOY,
        )  # fmt: skip
    # Saved at 8960, the start of the interrupted rollout: every episode to there is written.
    assert read_episodes(out).timestep.max() == 8960
    # As if killed later, after another append and in the middle of the next one.
    with open(os.path.join(out, EPISODES), "a") as f:
        f.write("8992,0,5.0,8,0.1000,0.2000\n" * 4 + "9024,1,4.")
    # And after a design update past the checkpoint, and in the middle of the next record.
    history = os.path.join(out, DESIGN_HISTORY)
    with open(history) as f:
        last = json.loads(f.read().splitlines()[-1])
    with open(history, "a") as f:
        f.write(json.dumps({**last, "timesteps": 8992, "event": "stale"}) + '\n{"timesteps": 90')
    codesign.train(ENV_ID, TOTAL, out=out, resume=True)
    assert_each_episode_once(read_episodes(out))
    with open(history) as f:
        records = [json.loads(line) for line in f]
    steps = [r["timesteps"] for r in records]
    assert steps == sorted(steps) and steps[-1] > 8960 and records[0]["event"] == "init"
    assert "stale" not in {r["event"] for r in records}


def test_rows_are_appended_per_rollout_from_the_infos_of_finished_episodes(tmp_path):
    log = EpisodeLog(tmp_path / "run", SPACE)
    info = {"episode": {"r": 3.25, "l": 8}, "design": SPACE.denormalize([0.5, -0.25])}
    log.num_timesteps = 64
    log.locals = {
        "dones": np.array([False, True, True]),
        "infos": [
            {"design": SPACE.default},  # not finished: not looked at
            {**info, "design_info": {"component": 2, "u": np.array([0.5, -0.25])}},
            info,  # a design not drawn from the mixture (fine-tuning, a fixed-design run)
        ],
    }
    assert log._on_step()
    assert not os.path.exists(log.path)  # nothing is written before the rollout ends
    log._on_rollout_end()
    episodes = read_episodes(tmp_path / "run")
    assert episodes.component.tolist() == [2, NO_COMPONENT]
    assert episodes.timestep.tolist() == [64, 64] and episodes.length.tolist() == [8, 8]
    assert episodes.returns.tolist() == [3.25, 3.25]
    assert episodes.design.tolist() == [[0.5, -0.25]] * 2


def test_truncate_drops_the_rows_after_a_step_and_a_line_cut_short(tmp_path):
    log = EpisodeLog(tmp_path, SPACE)
    assert log.truncate(0) == 0 and not has_episodes(tmp_path)
    rows = "".join(f"{t},0,1.5,8,0.1000,0.2000\n" for t in (32, 64, 64, 96))
    with open(log.path, "w") as f:
        f.write("timestep,component,return,length,width,height\n" + rows + "128,0,1")
    assert len(read_episodes(tmp_path)) == 4  # the line being written is left out
    assert log.truncate(64) == 2
    assert read_episodes(tmp_path).timestep.tolist() == [32, 64, 64]
    assert log.truncate(64) == 0
    assert log.truncate(0) == 3 and has_episodes(tmp_path) is False
    assert len(read_episodes(tmp_path)) == 0


def test_a_damaged_or_foreign_log_is_refused_with_its_line(tmp_path):
    path = os.path.join(tmp_path, EPISODES)
    with pytest.raises(RunDirError, match="no episodes.csv"):
        read_episodes(tmp_path)
    with open(path, "w") as f:
        f.write("timestep,component,return,length,width,height\n32,0,1.5,8,0.1\n64,0,1,8,0,0\n")
    with pytest.raises(RunDirError, match="damaged at line 2"):
        read_episodes(tmp_path)
    with open(path, "w") as f:
        f.write("timestep,component,return,length,leg\n")
    with pytest.raises(RunDirError, match="belongs to another run"):
        EpisodeLog(tmp_path, SPACE).truncate(0)
