"""One run lifecycle for co-design and fixed-design runs: resume, restart in place, the record."""

import os

import pytest

from codesign import lifecycle
from codesign.record import FINAL_KEYS
from codesign.rundir import RunDir, write_json_atomic
from tests.codesign.toy import ENV_ID, Interrupt

#: PPO sizes of the fixed-design toy runs here: 256-step rollouts, 4-episode scores.
SIZES = dict(n_envs=4, n_steps=64, batch_size=128, n_epochs=2, eval_episodes=4)
DESIGN = {"width": 0.7, "height": 0.2}
TOTAL = 2048


def _fixed(out, design=DESIGN, callbacks=None):
    """A fixed-design run of the lifecycle, as ``baselines.trainer.train_fixed_design`` makes it
    (an unfinished run of the same settings in ``out`` continues)."""
    setup = lifecycle.resolve(
        ENV_ID, TOTAL, seed=0, out=out, preset="default", overrides=SIZES, vec="dummy",
        resume="auto", checkpoint_every=256, eval_envs=2, method="default", design=design,
    )  # fmt: skip
    return lifecycle.run(setup, callbacks=callbacks, logs=("csv",))


def _interrupted(out, at):
    """A fixed-design run stopped by Ctrl-C at step ``at`` (it writes a checkpoint)."""
    with pytest.raises(KeyboardInterrupt):
        _fixed(out, callbacks=lambda _: [Interrupt(at)])


def test_a_killed_fixed_design_run_continues_from_its_checkpoint(tmp_path):
    out = str(tmp_path / "run")
    _interrupted(out, 1000)
    run = RunDir(out)
    assert run.has_checkpoint and not run.is_finished
    first, attempts = lifecycle.wall_time_spent(run)
    assert attempts == 1 and first > 0
    result = _fixed(out)
    assert result.timesteps_train == TOTAL
    # The wall time adds up both attempts, the first one's time after its checkpoint too.
    assert lifecycle.wall_time_spent(run)[1] == 2 and result.wall_time_s > first
    assert run.has("progress.0.csv")  # the part of the first attempt, kept: it resumed
    steps = [int(r["time/total_timesteps"]) for r in run.progress()]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)  # no step trained twice
    assert tuple(run.final().to_dict())[: len(FINAL_KEYS)] == FINAL_KEYS


@pytest.mark.heavy
def test_another_unfinished_run_in_the_directory_starts_again_from_scratch(tmp_path):
    out = str(tmp_path / "run")
    _interrupted(out, 1000)
    other = {"width": 0.3, "height": 0.8}
    result = _fixed(out, design=other)
    run = RunDir(out)
    assert result.design == pytest.approx(other) and run.config()["design"] == other
    assert not run.has("progress.0.csv")  # nothing of the other run's attempt is kept
    assert int(run.progress()[0]["time/total_timesteps"]) <= SIZES["n_envs"] * SIZES["n_steps"]


def test_a_codesign_directory_is_never_overwritten(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "note.txt").write_text("mine")
    with pytest.raises(ValueError, match="already exists"):
        lifecycle.resolve(
            ENV_ID, TOTAL, seed=0, out=str(out), preset="default", overrides=SIZES, vec="dummy",
            resume=False, checkpoint_every=None, eval_envs=2,
        )  # fmt: skip
    assert os.listdir(out) == ["note.txt"]


def test_the_wall_time_is_rewritten_every_few_seconds_and_at_the_end(tmp_path, monkeypatch):
    # Not at every rollout: an off-policy learner's rollout is one env step of every env.
    writes = []

    def spy(path, data):
        if os.path.basename(path) == lifecycle.WALL_TIME:
            writes.append(data)
        write_json_atomic(path, data)

    monkeypatch.setattr(lifecycle, "write_json_atomic", spy)
    monkeypatch.setattr(lifecycle, "WALL_TIME_EVERY_S", 3600.0)
    result = _fixed(str(tmp_path / "rare"))
    assert len(writes) == 2  # the first rollout's, and the end's
    assert writes[-1]["attempts"] == 1
    assert writes[-1]["wall_time_s"] == pytest.approx(result.wall_time_s, abs=1.0)
    writes.clear()
    monkeypatch.setattr(lifecycle, "WALL_TIME_EVERY_S", 0.0)
    _fixed(str(tmp_path / "always"))
    rollouts = TOTAL // (SIZES["n_envs"] * SIZES["n_steps"])
    assert len(writes) == rollouts + 1
