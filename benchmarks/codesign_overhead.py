"""Co-design overhead: PPO with the co-design callback against plain PPO, in one process.

Both train on the same env id with the same PPO hyperparameters (a preset) and the same number
of steps: plain SB3 PPO on the fixed default design, and co-design training (a new body from the
mixture at every episode, a REINFORCE update per ``design_batch`` episodes) with pruning, histograms
and the final evaluation off, so that what is measured is the cost of the method's machinery.
The two alternate in chunks of ``--chunk`` steps; the script prints the steps per second of each
(medians over chunks) and the median of the per-chunk ratios.

Usage::

    python benchmarks/codesign_overhead.py [--env MorphHopper-v0] [--chunk 8192] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time
from functools import partial

import numpy as np
import torch
from stable_baselines3 import PPO

from codesign.callback import CoDesignCallback
from codesign.distribution import DesignDistribution
from codesign.envs import check_design_env, make_env, make_vec_env
from codesign.lifecycle import build_model
from codesign.presets import Schedule, get_preset


def build(env_id: str, preset, seed: int) -> PPO:
    space = check_design_env(env_id)
    return build_model(make_vec_env(env_id, preset.n_envs, seed=seed), preset, space.dim, seed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="MorphHopper-v0")
    parser.add_argument("--preset", default="default")
    parser.add_argument("--chunk", type=int, default=8192, help="steps per variant per repeat")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    torch.set_num_threads(1)
    preset = get_preset(args.preset)
    total = args.chunk * (args.repeats + 1)
    plain = build(args.env, preset, args.seed)
    co = build(args.env, preset, args.seed)
    space = check_design_env(args.env)
    callback = CoDesignCallback(
        DesignDistribution(space.dim, preset.n_components, rng=np.random.default_rng(args.seed)),
        space,
        total,
        partial(make_env, args.env),
        # Design updates from the first iteration on, no pruning, no fine-tuning.
        settings=preset.replace(
            schedule=Schedule(warmup=0.0, prune_at=(), finetune=0.0), histogram_every=0
        ),
    )
    callback.install(co.get_env())
    rates: dict[str, list[float]] = {"plain": [], "codesign": []}
    # One untimed chunk each: torch and env warm-up.
    plain.learn(args.chunk, reset_num_timesteps=False)
    co.learn(args.chunk, callback=callback, reset_num_timesteps=False)
    for rep in range(args.repeats):
        order = [("plain", plain, None), ("codesign", co, callback)]
        if rep % 2:
            order.reverse()
        for name, model, cb in order:
            before = model.num_timesteps
            start = time.perf_counter()
            model.learn(args.chunk, callback=cb, reset_num_timesteps=False)
            rates[name].append((model.num_timesteps - before) / (time.perf_counter() - start))
    ratios = [c / p for c, p in zip(rates["codesign"], rates["plain"])]
    print(
        f"{args.env}, preset {args.preset} ({preset.n_envs} envs x {preset.n_steps} steps, "
        f"{preset.n_epochs} epochs), {args.repeats} chunks of {args.chunk} steps, medians; "
        f"{callback.learner.design_updates} design updates"
    )
    print("| plain PPO steps/s | co-design steps/s | ratio |")
    print("|---|---|---|")
    print(
        f"| {statistics.median(rates['plain']):,.0f} | {statistics.median(rates['codesign']):,.0f} "
        f"| {statistics.median(ratios):.3f} |"
    )


if __name__ == "__main__":
    main()
