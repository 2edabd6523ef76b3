"""The ranking learner (codesign/ranking.py): its plan, its budget, its stages and their
policies, resuming after Ctrl-C within a round, and its refusals, on the toy env."""

import json
import os
import re

import numpy as np
import pytest
import torch
from stable_baselines3.common.callbacks import BaseCallback

from codesign import cli, lifecycle, ranking
from codesign.checkpoint import load_policy
from codesign.fixed_design import FixedDesign
from codesign.presets import resolve_settings
from codesign.rundir import RunDir, RunDirError
from tests.codesign.toy import ENV_ID, Interrupt

#: A few seconds of the toy: rollouts of 64 steps, four bodies (two rounds), T = 8,000.
FLAGS = ["--preset", "small", "--n-envs", "2", "--n-steps", "32", "--batch-size", "64",
         "--n-epochs", "1", "--eval-episodes", "3", "--candidates", "3",
         "--rank-episodes", "2"]  # fmt: skip
T = 8000
ROLLOUT = 64


def _rank(out, *extra):
    return cli.main(["rank", ENV_ID, "--timesteps", str(T), "--seed", "0", "--out", out,
                     *FLAGS, *extra])  # fmt: skip


def _final(path):
    with open(os.path.join(path, "final.json")) as f:
        return json.load(f)


def _config(path):
    with open(os.path.join(path, "config.json")) as f:
        return json.load(f)


@pytest.fixture(scope="module")
def ranked(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("ranking") / "run")
    assert _rank(out) == 0
    return out


def test_rounds_halve_the_candidates_with_equal_training_per_round():
    assert ranking.round_sizes(8) == [8, 4, 2]
    assert ranking.round_sizes(5) == [5, 3, 2]
    assert ranking.round_sizes(1) == []
    config = ranking.resolve_ranking("default")
    plan = ranking.make_plan(1_000_000, config, 2048, 8)
    assert plan.sizes == (8, 4, 2)
    assert all(s % 2048 == 0 and s > 0 for s in (plan.shared, *plan.rounds))
    per_round = [k * s for k, s in zip(plan.sizes, plan.rounds)]
    # Each round trains for a third of the halving budget, to within a rollout per candidate.
    target = config.halving * 1_000_000 / 3
    assert all(target - k * 2048 < r <= target for r, k in zip(per_round, plan.sizes))
    assert plan.rounds[0] < plan.rounds[1] < plan.rounds[2]


def test_bad_settings_are_refused_with_what_to_change():
    with pytest.raises(ValueError, match="leave nothing of T"):
        ranking.resolve_ranking("default", shared=0.7)
    with pytest.raises(ValueError, match="unknown ranking setting"):
        ranking.resolve_ranking("default", sharde=0.2)
    with pytest.raises(ValueError, match="shared_learning='cem' must be one of"):
        ranking.resolve_ranking("default", shared_learning="cem")
    with pytest.raises(ValueError, match="candidates=0 must be a whole number"):
        ranking.resolve_ranking("default", candidates=0)
    with pytest.raises(ValueError, match="unknown ranking preset"):
        ranking.resolve_ranking("nope")


@pytest.mark.heavy
def test_the_budget_holds_every_step_of_every_stage(ranked):
    final = _final(ranked)
    assert final["method"] == "ranking"
    stages = ["shared"] + [
        os.path.join(r, c) for r in ("round-0", "round-1") for c in sorted(os.listdir(
            os.path.join(ranked, r)))
    ] + ["final"]  # fmt: skip
    records = {s: _final(os.path.join(ranked, s)) for s in stages}
    train = sum(r["timesteps_train"] for r in records.values())
    chosen = sum(r["timesteps_eval"] for s, r in records.items() if s != "final")
    assert final["timesteps_train"] == train
    # Training and every selection episode count in T; only the final score is outside it.
    assert final["timesteps_budget"] == train + chosen <= T
    assert T - final["timesteps_budget"] < ROLLOUT + 2 * 2 * 8 * 6
    assert final["timesteps_eval"] == sum(r["timesteps_eval"] for r in records.values())
    assert records["shared"]["return_mean"] is None  # the shared phase is not scored
    assert records["shared"]["timesteps_eval"] == 0
    assert all(r["timesteps_train"] % ROLLOUT == 0 for r in records.values())


@pytest.mark.heavy
def test_the_better_half_goes_on_and_the_winner_trains_to_the_end(ranked):
    final, ranks = _final(ranked), json.load(open(os.path.join(ranked, ranking.RANKING)))
    assert len(ranks["candidates"]) == 4  # the default body and three component modes
    names, default = (_config(ranked)["design_space"][k] for k in ("names", "default"))
    assert ranks["candidates"]["c0"] == dict(zip(names, default))
    rounds = ranks["rounds"]
    assert [len(r["scores"]) for r in rounds] == [4, 2] and rounds == final["rounds"]
    for r in rounds:
        best = sorted(r["scores"], key=lambda k: -r["scores"][k])[: len(r["scores"]) // 2]
        assert sorted(f"c{k}" for k in r["kept"]) == sorted(best)
        for name, score in r["scores"].items():
            stage = _final(os.path.join(ranked, f"round-{r['round']}", name))
            assert stage["return_mean"] == score and stage["eval_episodes"] == 2
            assert stage["timesteps_train"] == r["steps"]
    assert set(rounds[1]["scores"]) == {f"c{k}" for k in rounds[0]["kept"]}
    (winner,) = rounds[1]["kept"]
    assert final["winner"] == ranks["winner"] == f"c{winner}"
    assert final["design"] == ranks["candidates"][f"c{winner}"]
    assert _final(os.path.join(ranked, "final"))["design"] == final["design"]
    # Each stage starts from the policy of the candidate's last stage.
    assert _config(os.path.join(ranked, "round-0", "c1"))["init"] == os.path.join(ranked, "shared")
    assert _config(os.path.join(ranked, "round-1", f"c{winner}"))["init"] == os.path.join(
        ranked, "round-0", f"c{winner}"
    )
    assert _config(os.path.join(ranked, "final"))["init"] == os.path.join(
        ranked, "round-1", f"c{winner}"
    )
    # The final score is the protocol's, on the final-score seeds, as every method's.
    assert final["return_mean"] == _final(os.path.join(ranked, "final"))["return_mean"]
    assert final["eval_episodes"] == 3 and final["eval_seeds"] == "final"


@pytest.mark.heavy
def test_the_run_directory_holds_the_winners_policy_for_eval(ranked, capsys):
    assert cli.main(["eval", ranked, "--episodes", "2"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["design"] == _final(ranked)["design"] and report["episodes"] == 2


@pytest.mark.heavy
def test_a_stage_starts_from_the_policy_it_is_given(ranked, tmp_path):
    shared = os.path.join(ranked, "shared")
    setup = lifecycle.resolve(
        ENV_ID, 128, seed=1, out=str(tmp_path / "s"), preset="small", overrides={"n_envs": 2,
        "n_steps": 32, "batch_size": 64, "n_epochs": 1}, vec="dummy", resume=False,
        checkpoint_every=None, eval_envs=2, method="ranking", design=[0.3, 0.7], init=shared,
    )  # fmt: skip
    model = lifecycle._build(setup, None, FixedDesign(setup.design), ())
    try:
        given, _ = load_policy(RunDir(shared))
        for a, b in zip(model.policy.parameters(), given.policy.parameters()):
            assert torch.equal(a, b)
        assert model.num_timesteps == 0
        assert np.array_equal(model.get_vec_normalize_env().obs_rms.mean,
                              _shared_obs_mean(shared))  # fmt: skip
    finally:
        model.get_env().close()
    with pytest.raises(RunDirError, match="with a checkpoint to start from"):
        lifecycle.resolve(
            ENV_ID, 4096, seed=1, out=None, preset="small", overrides={}, vec="dummy",
            resume=False, checkpoint_every=None, eval_envs=2, method="x", init=str(tmp_path),
        )  # fmt: skip
    with pytest.raises(ValueError, match=r"other settings: n_epochs=1 \(not 10\)"):
        lifecycle.resolve(
            ENV_ID, 4096, seed=1, out=None, preset="small", overrides={"n_envs": 2,
            "n_steps": 32, "batch_size": 64}, vec="dummy", resume=False, checkpoint_every=None,
            eval_envs=2, method="x", init=shared,
        )  # fmt: skip
    with pytest.raises(ValueError, match="same learner"):
        lifecycle.resolve(
            ENV_ID, 4096, seed=1, out=None, preset="small", overrides={"algo": "a2c"},
            vec="dummy", resume=False, checkpoint_every=None, eval_envs=2, method="x",
            init=shared,
        )  # fmt: skip


def _shared_obs_mean(shared):
    import pickle

    with open(os.path.join(shared, "checkpoint", "vecnormalize.pkl"), "rb") as f:
        return pickle.load(f).obs_rms.mean


class _Quiet(BaseCallback):
    def _on_step(self) -> bool:
        return True


@pytest.mark.heavy
def test_ctrl_c_within_a_round_resumes_from_that_stage(ranked, tmp_path, monkeypatch):
    out = str(tmp_path / "run")
    monkeypatch.setattr(
        ranking._Bar, "callback",
        lambda self: Interrupt(200) if self.name == os.path.join("round-0", "c1") else _Quiet(),
    )  # fmt: skip
    assert _rank(out) == 130
    monkeypatch.undo()
    stage = RunDir(os.path.join(out, "round-0", "c1"))
    assert stage.has_checkpoint and not stage.is_finished and not RunDir(out).is_finished
    kept = {s: os.path.getmtime(os.path.join(out, s, "final.json"))
            for s in ("shared", os.path.join("round-0", "c0"))}  # fmt: skip
    assert _rank(out, "--candidates", "5") == 2  # a resumed run keeps its settings
    assert _rank(out, "--resume") == 0
    # The finished stages were read back, not run again; the interrupted one went on from its
    # checkpoint, in a second attempt.
    for s, mtime in kept.items():
        assert os.path.getmtime(os.path.join(out, s, "final.json")) == mtime
    with open(stage.file("wall_time.json")) as f:
        assert json.load(f)["attempts"] == 2
    assert stage.final().timesteps_train == _final(ranked)["rounds"][0]["steps"]
    final = _final(out)
    assert final["timesteps_budget"] <= T and final["method"] == "ranking"
    # The stages before the interruption are the uninterrupted run's.
    for s in ("shared", os.path.join("round-0", "c0")):
        assert _final(os.path.join(out, s))["design"] == _final(os.path.join(ranked, s))["design"]
    assert _final(os.path.join(out, "round-0", "c0"))["return_mean"] == _final(
        os.path.join(ranked, "round-0", "c0"))["return_mean"]  # fmt: skip


@pytest.mark.parametrize(
    "extra, message",
    [
        (["--timesteps", "900"], "too small for the ranking learner.*--timesteps \\d+ or more"),
        (["--shared", "0.8"], "leave nothing of T"),
        (["--resume"], "needs an existing ranking run directory"),
        (None, "algo='sac' is off-policy"),
    ],
)
def test_bad_input_is_refused_before_any_work(tmp_path, capsys, extra, message):
    out = str(tmp_path / "run")
    if extra is None:  # an off-policy learner, with its own settings
        code = cli.main(["rank", ENV_ID, "--timesteps", "8000", "--out", out, "--algo", "sac"])
    else:
        code = _rank(out, *extra)
    assert code == 2 and not os.path.exists(out)
    err = capsys.readouterr().err
    assert "codesign rank: error:" in err and re.search(message, err), err


@pytest.mark.heavy
def test_an_existing_directory_is_not_overwritten(ranked, capsys):
    before = _final(ranked)
    assert _rank(ranked) == 2
    assert "already exists" in capsys.readouterr().err
    assert _final(ranked) == before


def test_the_shared_phase_has_no_pruning_or_finetuning():
    setup = ranking.prepare(
        "MorphHopper-v1", 1_000_000, out="/nonexistent/never-made", preset="default"
    )
    shared = setup.shared_settings()
    assert shared.schedule.prune_at == () and shared.schedule.finetune == 0.0
    assert shared.design_learning == "frozen" and shared.n_components == 7
    assert setup.round_settings().eval_episodes == 5
    assert setup.episode_limit == 1000
    assert resolve_settings("default").schedule.warmup == shared.schedule.warmup
