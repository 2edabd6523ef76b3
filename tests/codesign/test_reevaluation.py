"""A finished run scored again, and a damaged final.json re-made from the checkpoint."""

import json
import shutil

import pytest

from codesign import cli, lifecycle
from codesign.checkpoint import checkpoint_state
from codesign.evaluation import FINAL_EVAL_SEED_OFFSET
from codesign.record import RunResult
from codesign.reevaluation import evaluate, rewrite_final
from codesign.rundir import RunDir, RunDirError
from codesign.training import train
from tests.codesign.toy import ENV_ID, TOTAL, TOY, Interrupt, make_toy_run


@pytest.fixture(scope="module")
def toy_run(made_once):
    """A finished tiny co-design run of the toy env (its tests damage copies of it)."""
    return made_once("toy-seed3", make_toy_run(3))[0]


def _damage(path):
    with open(path, "r+", encoding="utf-8") as f:
        f.truncate(40)


@pytest.mark.heavy
def test_a_damaged_final_json_says_how_to_remake_it_and_the_command_does(toy_run, tmp_path, capsys):
    run = str(tmp_path / "run")
    shutil.copytree(toy_run, run)
    before = RunDir(run).final()
    _damage(RunDir(run).file("final.json"))
    assert cli.main(["eval", run]) == 2
    err = capsys.readouterr().err
    assert "damaged" in err and f"codesign eval {run} --rewrite-final" in err
    assert "Re-evaluate the run with `codesign eval`" not in err  # not the command that failed
    assert cli.main(["eval", run, "--rewrite-final"]) == 0
    assert "re-made from the checkpoint" in capsys.readouterr().out
    after = RunDir(run).final()
    # The same record, by the same protocol on the same seeds; only the wall time grew.
    same = {k: v for k, v in before.to_dict().items() if k != "wall_time_s"}
    assert {k: v for k, v in after.to_dict().items() if k != "wall_time_s"} == same
    # The wall time is the training's (at the last checkpoint) plus this re-scoring's.
    assert after.wall_time_s > checkpoint_state(RunDir(run))["wall_time_s"]
    assert RunDir(run).has("final.json.damaged")  # the damaged file is kept, not lost
    assert cli.main(["eval", run, "--episodes", "2"]) == 0
    assert json.loads(capsys.readouterr().out)["episodes"] == 2


def test_a_fixed_design_run_is_remade_with_its_own_keys(tmp_path):
    out = str(tmp_path / "fixed")
    sizes = {k: TOY[k] for k in ("n_envs", "n_steps", "batch_size", "n_epochs", "eval_episodes")}
    setup = lifecycle.resolve(
        ENV_ID, 1024, seed=1, out=out, preset="default", overrides=sizes, vec="dummy",
        resume="auto", checkpoint_every=None, eval_envs=2, method="random",
        design={"width": 0.7, "height": 0.2}, evaluation="selection", extra={"trial": "t7"},
    )  # fmt: skip
    result = lifecycle.run(setup)
    (tmp_path / "fixed" / "final.json").unlink()
    again = rewrite_final(out)
    assert isinstance(again, RunResult)
    drop = {"wall_time_s"}
    assert {k: v for k, v in again.to_dict().items() if k not in drop} == {
        k: v for k, v in result.to_dict().items() if k not in drop
    }
    assert again.extra == {"eval_seeds": "selection", "trial": "t7"}


@pytest.mark.heavy
def test_an_unfinished_run_is_not_remade(tmp_path):
    out = str(tmp_path / "cut")
    with pytest.raises(KeyboardInterrupt):
        train(ENV_ID, TOTAL, out=out, callbacks=lambda cd: [Interrupt(5000)], **TOY)
    with pytest.raises(RunDirError, match="did not finish training; resume it"):
        rewrite_final(out)
    with pytest.raises(RunDirError, match="no checkpoint"):
        rewrite_final(str(_empty_run(tmp_path)))


def _empty_run(tmp_path):
    path = tmp_path / "empty"
    path.mkdir()
    (path / "config.json").write_text(
        json.dumps({"env_id": ENV_ID, "method": "codesign", "total_timesteps": 10, "seed": 0})
    )
    return path


def test_the_final_score_is_the_evaluation_protocol(hopper_run):
    # `codesign eval` with the run's own seed and episodes gives the score of final.json.
    _, out = hopper_run
    final = RunDir(out).final()
    seed = final.seed + FINAL_EVAL_SEED_OFFSET
    report = evaluate(out, episodes=final.eval_episodes, seed=seed)
    assert report["return_mean"] == final.return_mean


def test_eval_names_the_versions_that_differ_from_the_lock(toy_run, tmp_path, capsys):
    copy = str(tmp_path / "run")
    shutil.copytree(toy_run, copy)
    assert cli.main(["eval", copy, "--episodes", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["versions_differ"] == {}  # made here, at the lock's versions
    run = RunDir(copy)
    run.update_config(versions={**run.config()["versions"], "mujoco": "4.1.0"})
    assert cli.main(["eval", copy, "--episodes", "1"]) == 0
    captured = capsys.readouterr()
    assert json.loads(captured.out)["versions_differ"]["mujoco"][0] == "4.1.0"
    assert "other versions than the lock's: mujoco 4.1.0 (lock " in captured.err
