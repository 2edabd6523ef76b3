"""Helpers of the study tests: their specs, and run functions (top-level, so that local worker
processes can unpickle them)."""

from __future__ import annotations

import os

from baselines.executors import SerialExecutor
from baselines.methods import SEARCH, get_method
from baselines.study import run_study_run
from baselines.studydir import run_name
from baselines.sweep import run_baseline
from codesign.record import RunResult
from codesign.rundir import RunDir
from tests.baselines.synthetic import quadratic_trial, reevaluation
from tests.codesign.toy import ENV_ID as TOY_ID
from tests.codesign.toy import SPACE

#: A tiny study of the toy env: every method, two co-design seeds (one of which fails).
TINY = f"""\
description = "a tiny study of the toy env"
envs = ["{TOY_ID}"]
timesteps = 4096

[overrides]
n_envs = 4
n_steps = 64
batch_size = 128
n_epochs = 2
n_components = 4
design_optim = {{lr = 0.05}}
prune_designs = 4
eval_episodes = 4
stochastic_eval_episodes = 4
schedule = {{warmup = 0.1, prune_at = [0.3, 0.5], finetune = 0.1}}

[methods.codesign]
seeds = [0, 1]

[methods.retrain]
seeds = [0, 1]

[methods.default]
seeds = [0]

[methods.random]
seeds = [0]
budget = 1
trial_fraction = 0.5

[methods.bayesopt]
seeds = [0]
budget = 1
trial_fraction = 0.5
"""


def write(path, text):
    """Write ``text`` to ``path``; return the path as a string."""
    path.write_text(text)
    return str(path)


def marks(root):
    """How often each run ran (the marks of :func:`instrumented_run`), by name."""
    folder = root / "marks"
    return {name: (folder / name).read_text().count("ran") for name in os.listdir(folder)}


def name(method, seed):
    """The folder of a run of the toy env in a study."""
    return run_name(TOY_ID, method, seed)


def _root(task):
    # The study directory's parent: where the tests keep their marks and triggers.
    return os.path.dirname(os.path.dirname(task["out"]))


def instrumented_run(task):
    """:func:`run_study_run`, leaving a mark per call; co-design seed 1 always fails, and a run
    whose ``interrupt_NAME`` file exists raises KeyboardInterrupt once (as a kill would)."""
    marks = os.path.join(_root(task), "marks")
    os.makedirs(marks, exist_ok=True)
    with open(os.path.join(marks, task["name"]), "a") as f:
        f.write("ran\n")
    trigger = os.path.join(_root(task), f"interrupt_{task['name']}")
    if os.path.exists(trigger):
        os.remove(trigger)
        raise KeyboardInterrupt
    if task["method"] == "codesign" and task["seed"] == 1:
        raise RuntimeError("simulated crash of co-design seed 1")
    return run_study_run(task)


#: The final return of each constructed run, by method and seed.
VALUES = {
    "codesign": [2662.0, 2836.0, 1714.0, 2101.0, 2499.0],
    "retrain": [1195.0, 2683.0, 330.0, 901.0, 1502.0],
    "default": [2884.0, 1391.0, 2380.0, 1143.0, 3107.0],
    "random": [800.0, 951.0, 702.0],
    "bayesopt": [417.0, 603.0, 505.0],
}


def constructed_run(task):
    """A run that trains nothing: its final.json holds the return :data:`VALUES` gives."""
    value = VALUES[task["method"]][task["seed"]]
    shift = 0.1 * (task["seed"] + 1)
    design = SPACE.as_dict(SPACE.default + (0.0 if task["method"] == "default" else shift))
    record = RunResult(
        env_id=task["env_id"],
        method=task["method"],
        seed=task["seed"],
        design=design,
        return_mean=value,
        return_std=1.0,
        eval_episodes=100,
        timesteps_train=int(task["timesteps"]),
        timesteps_eval=1000 + task["seed"],
        wall_time_s=60.0,
        stochastic_return_mean=value - 10.0,
        stochastic_return_std=2.0,
    )
    RunDir(task["out"]).write_final(record)
    return record.to_dict()


def synthetic_sweep_run(task):
    """A search's run of a study with synthetic trials (the method resolved by name, as a
    worker does); other methods: :func:`constructed_run`."""
    if get_method(task["method"], task.get("method_path")).kind != SEARCH:
        return constructed_run(task)
    return run_baseline(
        task["method"], task["env_id"], int(task["timesteps"]), seed=task["seed"],
        out=task["out"], design_timesteps=task["design_timesteps"],
        total_timesteps=task["total_timesteps"], preset=task["preset"],
        trial_fn=quadratic_trial, reevaluate_fn=reevaluation, space=SPACE,
        executor=SerialExecutor(), n_envs=1, n_steps=16, batch_size=16,
    ).to_dict()  # fmt: skip


def control_run(task):
    """:func:`constructed_run` whose ``final.json`` names the co-design method for a control
    of seed 0, as the records of earlier versions did, and its own method for seed 1."""
    record = dict(constructed_run({**task, "method": "codesign"}))
    if task["seed"] != 0:
        record["method"] = task["method"]
    RunDir(task["out"]).write_final(record)
    return record
