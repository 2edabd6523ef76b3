"""The fixed-design trainer: the design and the protocol, a retrain, a resume after kill -9."""

import csv
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

import codesign
from baselines import retrain, train_fixed_design
from codesign.record import FINAL_KEYS
from codesign.rundir import RunDir, RunDirError
from tests.codesign import toy
from tests.codesign.toy import ENV_ID, TOY

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")
#: PPO sizes of the toy runs here (no histograms).
SMALL = {**TOY, "histogram_every": 0}


@pytest.mark.heavy
def test_fixed_design_trainer_uses_the_design_and_the_protocol(tmp_path):
    design = {"leg_length": 0.7, "foot_radius": 0.08}
    record = train_fixed_design(
        "MorphHopper-v1",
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
def toy_run(tmp_path_factory):
    """A finished tiny co-design run of the toy env, with an env keyword."""
    out = str(tmp_path_factory.mktemp("retrain") / "codesign")
    codesign.train(ENV_ID, 8192, seed=0, out=out, env_kwargs={"bonus": 2.0}, **SMALL)
    return out


@pytest.mark.heavy
def test_retrain_trains_from_scratch_on_the_run_s_final_design(toy_run, tmp_path):
    source = RunDir(toy_run)
    toy.BONUSES.clear()
    out = str(tmp_path / "retrain")
    result = retrain(toy_run, 2048, seed=1, out=out)
    record = json.loads(open(os.path.join(out, "final.json")).read())
    assert tuple(record)[: len(FINAL_KEYS)] == FINAL_KEYS and record == result.to_dict()
    assert record["method"] == "retrain" and record["source"] == os.path.normpath(toy_run)
    assert record["design"] == source.final().design and record["seed"] == 1
    assert record["timesteps_train"] == 2048 and record["eval_seeds"] == "final"
    assert record["stochastic_return_mean"] is not None
    # The run's own settings and env keywords, in every env the retrain made.
    config = RunDir(out).config()
    assert config["preset"] == source.config()["preset"] and config["method"] == "retrain"
    assert config["env_kwargs"] == {"bonus": 2.0} and config["source"] == record["source"]
    assert toy.BONUSES and set(toy.BONUSES) == {2.0}
    assert record["return_mean"] > toy.LENGTH  # the most an episode pays without the bonus
    assert RunDir(out).has_checkpoint  # the policy, for `codesign eval` and rendering
    with pytest.raises(RunDirError, match="finished run"):
        retrain(toy_run, 2048, seed=1, out=out)
    with pytest.raises(RunDirError, match="holds another run"):
        os.remove(os.path.join(out, "final.json"))
        retrain(toy_run, 4096, seed=1, out=out)


#: A fixed-design run of the toy env: 64 rollouts of 256 steps, a checkpoint every 1,638.
KILLED = dict(n_envs=4, n_steps=64, batch_size=128, n_epochs=2, eval_episodes=4)
KILLED_TOTAL = 16384


@pytest.mark.heavy
def test_a_fixed_design_run_killed_with_sigkill_finishes_from_its_checkpoint(tmp_path):
    out = tmp_path / "run"
    call = (
        "from baselines.trainer import train_fixed_design\n"
        f"train_fixed_design({ENV_ID!r}, {{'width': 0.3}}, {KILLED_TOTAL}, seed=2, "
        f"out={str(out)!r}, **{KILLED!r})\n"
    )
    process = subprocess.Popen([sys.executable, "-c", call], cwd=ROOT)
    try:
        deadline = time.monotonic() + 300
        while not (out / "checkpoint").exists():
            assert process.poll() is None, "the run ended before its first checkpoint"
            assert time.monotonic() < deadline, "no checkpoint in 300 s"
            time.sleep(0.01)
    finally:
        process.send_signal(signal.SIGKILL)
        process.wait()
    assert not (out / "final.json").exists(), "the run finished before it was killed"
    # The same call again continues from the checkpoint ...
    result = train_fixed_design(ENV_ID, {"width": 0.3}, KILLED_TOTAL, seed=2, out=str(out),
                                **KILLED)  # fmt: skip
    assert (out / "progress.0.csv").exists()  # the killed attempt's log, kept aside
    with open(out / "progress.csv", newline="") as f:
        resumed = list(csv.DictReader(f))
    rollout = KILLED["n_envs"] * KILLED["n_steps"]
    assert int(float(resumed[0]["time/total_timesteps"])) > rollout  # not from step 0
    # ... to the same total steps as an uninterrupted run, on the same body.
    assert result.timesteps_train == KILLED_TOTAL and RunDir(out).final() == result
    assert result.design["width"] == 0.3 and result.method == "default"


@pytest.mark.heavy
def test_fixed_design_trainer_on_batch_is_the_run_on_dummy():
    def without_wall_time(result):
        record = result.to_dict()
        record.pop("wall_time_s")
        return record

    runs = [
        train_fixed_design(
            "MorphAnt-v1", {"torso_radius": 0.3}, 1024, seed=2, n_envs=2, eval_episodes=2, vec=vec
        )
        for vec in ("batch", "dummy")
    ]
    assert without_wall_time(runs[0]) == without_wall_time(runs[1])
