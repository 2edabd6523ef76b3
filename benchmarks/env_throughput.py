"""Env throughput: each Morph env against its Gymnasium v5 twin, in one process, interleaved.

For every robot, four variants step random actions (resetting when an episode ends):

- ``v5``: Gymnasium's own env (the anchor);
- ``fixed``: the Morph env (v1 id) at a fixed (default) design;
- ``switch``: the Morph env (v1 id) drawing a new uniform random design at every reset;
- ``switch_v0``: the same on the deprecated v0 id, whose health rule costs less per switch.

Each repeat runs every variant for ``--steps`` steps, in a rotating order, so that the shared,
noisy machine slows them alike; the ratio of a repeat is Morph steps/s over v5 steps/s, and the
script prints the median over repeats. The raw ``mj_step`` rate of the v5 model (divided by the
frame skip) is printed as the physical ceiling of any env.

Usage::

    python benchmarks/env_throughput.py [--steps 4000] [--repeats 7] [--robots Hopper Walker Ant]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import gymnasium as gym
import mujoco
import numpy as np

import gym_morph
from gym_morph import UniformDesignSampler

TWINS = {"Hopper": "Hopper-v5", "Walker": "Walker2d-v5", "Ant": "Ant-v5"}


def steps_per_second(env: gym.Env, actions: np.ndarray, seed: int) -> tuple[float, int]:
    """Step ``actions`` through ``env`` (resetting at episode ends); return (steps/s, episodes)."""
    env.reset(seed=seed)
    episodes = 0
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
            episodes += 1
    return len(actions) / (time.perf_counter() - start), episodes


def raw_step_rate(env: gym.Env, n: int, rng: np.random.Generator) -> float:
    """Env steps/s that bare ``mj_step`` calls allow (physics only, no Python env code)."""
    model = env.unwrapped.model
    data = mujoco.MjData(model)
    frame_skip = env.unwrapped.frame_skip
    ctrl = rng.uniform(-1, 1, (n, model.nu))
    start = time.perf_counter()
    for c in ctrl:
        data.ctrl[:] = c
        mujoco.mj_step(model, data, nstep=frame_skip)
        if data.qpos[2 if model.nq > 9 else 1] < 0.3:  # fallen over: start again, as an env would
            mujoco.mj_resetData(model, data)
    return n / (time.perf_counter() - start)


def bench_robot(robot: str, steps: int, repeats: int, seed: int) -> dict[str, float]:
    morph_id = f"Morph{robot}-v1"
    envs = {
        "v5": gym.make(TWINS[robot]),
        "fixed": gym.make(morph_id),
        "switch": gym.make(morph_id),
        "switch_v0": gym.make(f"Morph{robot}-v0"),
    }
    space = envs["switch"].unwrapped.design_space
    for name in ("switch", "switch_v0"):
        envs[name].unwrapped.set_design_sampler(UniformDesignSampler(space))
    rng = np.random.default_rng(seed)
    shape = envs["v5"].action_space.shape
    names = list(envs)
    rates: dict[str, list[float]] = {n: [] for n in names}
    episodes: dict[str, int] = {n: 0 for n in names}
    # One untimed warm-up pass (imports, first-step checks, caches).
    for name in names:
        steps_per_second(envs[name], rng.uniform(-1, 1, (200, *shape)).astype(np.float32), seed)
    for rep in range(repeats):
        actions = rng.uniform(-1, 1, (steps, *shape)).astype(np.float32)
        order = names[rep % len(names) :] + names[: rep % len(names)]
        for name in order:
            rate, n_episodes = steps_per_second(envs[name], actions, seed + rep)
            rates[name].append(rate)
            episodes[name] += n_episodes
    ratio_fixed = statistics.median(f / v for f, v in zip(rates["fixed"], rates["v5"]))
    ratio_switch = statistics.median(s / v for s, v in zip(rates["switch"], rates["v5"]))
    ratio_rule = statistics.median(s / o for s, o in zip(rates["switch"], rates["switch_v0"]))
    return {
        "v5": statistics.median(rates["v5"]),
        "fixed": statistics.median(rates["fixed"]),
        "switch": statistics.median(rates["switch"]),
        "ratio_fixed": ratio_fixed,
        "ratio_switch": ratio_switch,
        "ratio_rule": ratio_rule,
        "mean_episode_len": steps * repeats / max(1, episodes["switch"]),
        "raw": raw_step_rate(envs["v5"], steps, rng),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=4000, help="steps per variant per repeat")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--robots", nargs="+", default=list(TWINS), choices=list(TWINS))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print(
        f"gym-morph {gym_morph.__version__}, gymnasium {gym.__version__}, mujoco "
        f"{mujoco.__version__}, python {platform.python_version()}; "
        f"{args.repeats} repeats x {args.steps} steps, medians"
    )
    print(
        "| robot | v5 steps/s | fixed design | new design every episode | ratio fixed | "
        "ratio switching | switching, v1 over v0 | switching: mean episode length | "
        "raw mj_step ceiling |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for robot in args.robots:
        r = bench_robot(robot, args.steps, args.repeats, args.seed)
        print(
            f"| {robot} | {r['v5']:,.0f} | {r['fixed']:,.0f} | {r['switch']:,.0f} | "
            f"{r['ratio_fixed']:.3f} | {r['ratio_switch']:.3f} | {r['ratio_rule']:.3f} | "
            f"{r['mean_episode_len']:.0f} | "
            f"{r['raw']:,.0f} |"
        )


if __name__ == "__main__":
    main()
