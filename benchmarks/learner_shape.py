"""What each lever of the learner's rollout and update shape costs: the time per env step,
collecting rollouts and updating, for shapes against the ``default`` preset's PPO.

Each shape is a set of :class:`~codesign.presets.Preset` fields on top of ``default`` (PPO on
the default body of ``--env``, the batched vector env, the design-aware normalizer, as a run
builds them: :func:`codesign.lifecycle.build_model`). It is measured in a child process of its
own, pinned to one core (two for the rows with two torch threads), as a study's runs are: one
rollout to warm up, then ``--rollouts`` rollouts and updates, timed apart. The shapes take turns
within every round, so the machine's noise falls on all; the figures are medians over rounds,
and the ratio is the default's time per step over the shape's (above 1: faster). The learning
that each costs is not measured here but at 1M steps (``results/throughput-1m/README.md``).

``--set off-policy`` measures the off-policy learners instead (issue 21): sb3-contrib's TQC and
SBX's TQC, SAC and CrossQ (the extra ``gym-morph[sbx]``) at one gradient step per env step and
cheaper ratios (``gradient_steps`` per ``train_freq`` call of the 8 envs) and sizes, each after
a warm-up past ``learning_starts`` that also compiles SBX's JAX functions; ``--rollouts`` is
then the number of 8-env calls, at least 250.

Usage::

    python benchmarks/learner_shape.py [--env MorphHopper-v0] [--rounds 3] [--rollouts 10]
    python benchmarks/learner_shape.py --set off-policy --env MorphWalker-v0 --rollouts 250
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys

#: The shapes: a name, the Preset fields on top of ``default``, and torch threads.
SHAPES: list[tuple[str, dict, int]] = [
    ("default (8 x 256, minibatch 256, 3 x 128)", {}, 1),
    ("+ fused Adam", {"adam_fused": True}, 1),
    ("16 x 128 envs x steps", {"n_envs": 16, "n_steps": 128}, 1),
    ("16 x 128, minibatch 512", {"n_envs": 16, "n_steps": 128, "batch_size": 512}, 1),
    (
        "16 x 128, minibatch 512, fused Adam",
        {"n_envs": 16, "n_steps": 128, "batch_size": 512, "adam_fused": True},
        1,
    ),
    ("2 x 64 nets", {"net_arch": (64, 64)}, 1),
    ("fast preset (16 x 128, 512, 2 x 64, fused)", {"preset": "fast"}, 1),
    (
        "16 x 128, minibatch 512, 5 epochs",
        {"n_envs": 16, "n_steps": 128, "batch_size": 512, "n_epochs": 5},
        1,
    ),  # fmt: skip
    ("default, 2 torch threads on 2 cores", {}, 2),
]

#: Off-policy learners against the default PPO: replay from 1,000 transitions, 2 x 256 nets
#: (the learners' own default sizes) unless the name says otherwise. With 8 envs and
#: ``train_freq`` 1, ``gradient_steps`` 8 is one gradient step per env step (the runs' ratio,
#: ``gradient_steps=-1``), 2 a quarter.
_REPLAY = {"learning_starts": 1000}
OFF_POLICY_SHAPES: list[tuple[str, dict, int]] = [
    ("ppo default (8 x 256, minibatch 256, 3 x 128)", {}, 1),
    ("tqc (sb3-contrib), 1 grad step / env step", {"algo": "tqc", "algo_kwargs": _REPLAY}, 1),
    ("sbx_tqc, 1 grad step / env step", {"algo": "sbx_tqc", "algo_kwargs": _REPLAY}, 1),
    (
        "sbx_tqc, 1/4 grad step / env step",
        {"algo": "sbx_tqc", "algo_kwargs": {**_REPLAY, "gradient_steps": 2}},
        1,
    ),
    (
        "sbx_tqc, 1/4, 2 x 128 nets",
        {
            "algo": "sbx_tqc",
            "algo_kwargs": {
                **_REPLAY, "gradient_steps": 2, "policy_kwargs": {"net_arch": [128, 128]},
            },
        },
        1,
    ),
    ("sbx_sac, 1 grad step / env step", {"algo": "sbx_sac", "algo_kwargs": _REPLAY}, 1),
    (
        "sbx_crossq, 1, critics 2 x 256",
        {
            "algo": "sbx_crossq",
            "algo_kwargs": {
                **_REPLAY, "policy_kwargs": {"net_arch": {"pi": [256, 256], "qf": [256, 256]}},
            },
        },
        1,
    ),
]  # fmt: skip
SETS = {"ppo": SHAPES, "off-policy": OFF_POLICY_SHAPES}

#: One measurement, in a child process: per env step, microseconds of rollouts and updates.
CHILD = """
import json, sys, time
import torch
env_id, fields, threads, rollouts = sys.argv[1], json.loads(sys.argv[2]), int(sys.argv[3]), \\
    int(sys.argv[4])
torch.set_num_threads(threads)
from codesign.envs import check_design_env, make_vec_env
from codesign.lifecycle import build_model
from codesign.presets import resolve_settings
preset = fields.pop("preset", "default")
if "net_arch" in fields:
    fields["net_arch"] = tuple(fields["net_arch"])
s = resolve_settings(preset, **fields)
space = check_design_env(env_id)
model = build_model(make_vec_env(env_id, s.n_envs, seed=0), s, space.dim, 0)
# Past the replay's learning_starts, and through SBX's JIT compilation, before timing.
warmup = max(s.rollout_size, s.algo_kwargs.get("learning_starts", 0) + 8 * s.rollout_size)
spent = {"collect_rollouts": 0.0, "train": 0.0}
def timed(name):
    method = getattr(model, name)
    def wrapper(*args, **kwargs):
        start = time.perf_counter()
        out = method(*args, **kwargs)
        spent[name] += time.perf_counter() - start
        return out
    return wrapper
model.learn(warmup)
model.collect_rollouts = timed("collect_rollouts")
model.train = timed("train")
model.learn(rollouts * s.rollout_size, reset_num_timesteps=False)
steps = rollouts * s.rollout_size
print(json.dumps({k: 1e6 * v / steps for k, v in spent.items()}))
"""


def measure(env_id: str, fields: dict, threads: int, rollouts: int) -> dict[str, float]:
    cpus = sorted(os.sched_getaffinity(0))[:threads]
    proc = subprocess.run(
        [sys.executable, "-c", CHILD, env_id, json.dumps(fields), str(threads), str(rollouts)],
        capture_output=True, text=True, preexec_fn=lambda: os.sched_setaffinity(0, set(cpus)),
    )  # fmt: skip
    if proc.returncode != 0:
        raise RuntimeError(f"a measurement failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="MorphHopper-v0")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--rollouts", type=int, default=10)
    parser.add_argument("--set", choices=sorted(SETS), default="ppo")
    args = parser.parse_args()
    shapes = SETS[args.set]
    if args.set == "off-policy" and args.rollouts < 250:
        parser.error("--set off-policy needs --rollouts of at least 250 (2,000 env steps)")
    times: list[list[dict[str, float]]] = [[] for _ in shapes]
    for _ in range(args.rounds):
        for i, (_, fields, threads) in enumerate(shapes):
            # PPO's rollout is 2,048 steps, an off-policy call 8: the same env steps for all.
            rollouts = args.rollouts
            if args.set == "off-policy" and "algo" not in fields:
                rollouts = max(1, args.rollouts * 8 // 2048)
            times[i].append(measure(args.env, dict(fields), threads, rollouts))
    print(
        f"{args.env}, on the default body: microseconds per env step, median of "
        f"{args.rounds} rounds"
    )
    print(f"{'shape':<46} {'rollout':>8} {'update':>8} {'total':>8} {'ratio':>7}")
    base = None
    for (name, _, _), rounds in zip(shapes, times):
        rollout = statistics.median(t["collect_rollouts"] for t in rounds)
        update = statistics.median(t["train"] for t in rounds)
        total = statistics.median(t["collect_rollouts"] + t["train"] for t in rounds)
        base = total if base is None else base
        print(f"{name:<46} {rollout:>8.0f} {update:>8.0f} {total:>8.0f} {base / total:>6.2f}x")


if __name__ == "__main__":
    main()
