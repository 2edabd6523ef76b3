"""The universal policies shipped with the package, and runs that start from a checkpoint."""

import json
import os

import pytest
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback

from codesign import cli, policies
from codesign.presets import LEARNER_FIELDS, get_preset, resolve_settings
from codesign.rundir import CHECKPOINT, MODEL, RunDir, RunDirError
from codesign.training import prepare, train

#: A co-design run of the `small` preset that fits a test: four rollouts of 8 x 256 steps.
TINY = dict(
    preset="small",
    schedule={"warmup": 0.25, "prune_at": [], "finetune": 0.25},
    eval_episodes=1,
    stochastic_eval_episodes=0,
)


def test_the_hopper_policy_is_shipped_small_and_fits_the_demo_preset():
    assert "MorphHopper-v1" in policies.shipped()
    run = RunDir(policies.path("MorphHopper-v1"))
    assert policies.size(run.path) <= policies.MAX_BYTES
    assert os.path.isfile(os.path.join(run.checkpoint_dir, MODEL))
    config = run.config()
    assert config["env_id"] == "MorphHopper-v1"
    settings = resolve_settings(config["preset"])
    assert settings.design_learning == "frozen"  # a mixture that never moved
    small = get_preset("small")
    assert [getattr(settings, f) for f in LEARNER_FIELDS] == [
        getattr(small, f) for f in LEARNER_FIELDS
    ]
    # It was made by the committed command (wherever its run directory was).
    made = config["command"]
    assert made[1:] == policies.command("MorphHopper-v1", made[made.index("--out") + 1])


def test_an_env_without_a_shipped_policy_is_refused_with_those_that_have_one():
    with pytest.raises(ValueError, match="no universal policy is shipped for MorphAnt-v1.*Hopper"):
        prepare("MorphAnt-v1", 8192, start_from=policies.UNIVERSAL, **TINY)
    assert policies.resolve("./universal", "MorphAnt-v1") == "./universal"
    with pytest.raises(ValueError, match="no command makes a universal policy for MorphAnt-v1"):
        policies.command("MorphAnt-v1", "runs/x")


@pytest.mark.heavy
def test_a_run_starts_from_the_shipped_policy(tmp_path):
    seen = {}

    class FirstParameters(BaseCallback):
        def _on_training_start(self):
            seen["params"] = {k: v.clone() for k, v in self.model.policy.state_dict().items()}

        def _on_step(self):
            return True

    out = str(tmp_path / "run")
    train(
        "MorphHopper-v1", 8192, seed=3, out=out, start_from=policies.UNIVERSAL,
        callbacks=lambda _: [FirstParameters()], **TINY,
    )  # fmt: skip
    shipped = PPO.load(os.path.join(policies.path("MorphHopper-v1"), CHECKPOINT, MODEL))
    for k, v in shipped.policy.state_dict().items():
        assert torch.equal(seen["params"][k], v), k
    run = RunDir(out)
    assert run.config()["init"] == policies.path("MorphHopper-v1")
    assert run.is_finished
    # Its own steps only: the shipped policy's are not this run's.
    assert run.final().timesteps_train == 8192


def test_a_learner_of_other_settings_is_refused_before_any_work(tmp_path):
    out = str(tmp_path / "run")
    with pytest.raises(ValueError, match=r"net_arch=\(64, 64\) \(not \(128, 128\)\)"):
        prepare(
            "MorphHopper-v1", 8192, out=out, start_from=policies.UNIVERSAL,
            **{**TINY, "net_arch": (128, 128)},
        )  # fmt: skip
    assert not os.path.exists(out)


def test_the_cli_refuses_start_from_with_resume(tmp_path, capsys):
    code = cli.main(
        ["train", "MorphHopper-v1", "--timesteps", "8192", "--out", str(tmp_path / "r"),
         "--resume", "--start-from", "universal"]
    )  # fmt: skip
    assert code == 2
    assert "drop --start-from" in capsys.readouterr().err


def test_ship_copies_a_finished_run_and_refuses_an_unfinished_one(hopper_run, tmp_path):
    code, run_dir = hopper_run
    assert code == 0
    dest = policies.ship(run_dir, str(tmp_path / "shipped"))
    assert sorted(os.listdir(dest)) == ["checkpoint", "config.json"]
    with open(os.path.join(dest, "config.json")) as f:
        assert json.load(f) == RunDir(run_dir).config()
    checkpoint = policies.size(os.path.join(run_dir, CHECKPOINT))
    assert policies.size(dest) == checkpoint + os.path.getsize(os.path.join(run_dir, "config.json"))
    unfinished = tmp_path / "unfinished"
    unfinished.mkdir()
    with pytest.raises(RunDirError, match="must be a finished run with a checkpoint"):
        policies.ship(str(unfinished), str(tmp_path / "no"))
    assert not (tmp_path / "no").exists()


def test_the_user_run_it_starts_from_is_checked_like_the_shipped_one(hopper_run):
    _, run_dir = hopper_run
    # The tiny run's learner is 2 envs x 128 steps: the small preset's is not.
    with pytest.raises(ValueError, match="n_envs=2 .not 8."):
        prepare("MorphHopper-v1", 8192, start_from=run_dir, **TINY)
    with pytest.raises(ValueError, match="is a run of MorphHopper-v1, not of MorphWalker-v1"):
        prepare("MorphWalker-v1", 8192, start_from=run_dir, **TINY)
