"""The cost of keeping ``wall_time.json`` up to date: an off-policy run that rewrites it at
every rollout (``WALL_TIME_EVERY_S = 0``, as before) against one that rewrites it every 10 s
(the default), in one process, interleaved.

An off-policy learner's rollout is ``train_freq`` env steps of every env (one at the Zoo's
settings), so a rewrite at every rollout is a synced file write every few steps. The run is a
co-design run of a small SAC, by default on the toy design env, whose env steps cost next to
nothing (the write's share of a cheap step); ``--env MorphHopper-v1`` gives a MuJoCo env's. The
script prints each variant's median wall time and the median of the per-pair ratios.

Usage::

    python benchmarks/wall_time_note.py [--env codesign.toy:ToyDesign-v0] [--steps 4096]
        [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time

import torch

import codesign
from codesign import lifecycle
from codesign.toy import ENV_ID

#: A small SAC on the toy env: one gradient step per env step of each of 4 envs.
SAC = {
    "algo": "sac",
    "n_envs": 4,
    "algo_kwargs": {
        "learning_starts": 256,
        "batch_size": 32,
        "train_freq": 1,
        "gradient_steps": 1,
        "policy_kwargs": {"net_arch": [32, 32]},
    },
    "histogram_every": 0,
    "eval_episodes": 4,
    "stochastic_eval_episodes": 4,
}


def timed(env_id: str, steps: int, every: float, seed: int) -> float:
    lifecycle.WALL_TIME_EVERY_S = every
    with tempfile.TemporaryDirectory() as root:
        start = time.perf_counter()
        codesign.train(env_id, steps, seed=seed, out=f"{root}/run", **SAC)
        return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default=ENV_ID)
    parser.add_argument("--steps", type=int, default=4096)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    torch.set_num_threads(1)
    default = lifecycle.WALL_TIME_EVERY_S
    timed(args.env, 1024, default, 0)  # warm-up: imports, first allocations
    every, throttled = [], []
    for i in range(args.repeats):
        every.append(timed(args.env, args.steps, 0.0, i))
        throttled.append(timed(args.env, args.steps, default, i))
    ratios = [a / b for a, b in zip(every, throttled)]
    print(f"{args.steps} steps of SAC on {args.env}, {args.repeats} pairs")
    print(f"wall_time.json at every rollout: {statistics.median(every):.2f} s (median)")
    print(f"wall_time.json every {default:g} s: {statistics.median(throttled):.2f} s (median)")
    ratio = statistics.median(ratios)
    print(f"every rollout / every {default:g} s: {ratio:.3f}x (median of pairs)")


if __name__ == "__main__":
    main()
