"""How long each held pose survives under health rules v0 and v1, per robot.

For every pose of :data:`gym_morph.poses.POSES` (kneels, sits, falls, lying, flipped, a bounce)
and every body of a panel (the default body, the committed co-design final bodies of
``results/confirm``, both corners of the design box and random designs), a PD controller holds
the pose for a whole episode on the v0 and the v1 id. Printed per pose: how long the default
body survives, how many bodies of the panel survive all 1,000 steps under each rule, and how
high the highest survivor's torso rests above its lower bound (v5's own edge, which the default
Hopper rests on kneeling at 120 degrees, is a millimetre; 4 mm on the incline). A body
that survives a pose that ends the default body's episode earns the survival reward without
moving: the hole v1 closes.

    python benchmarks/health_rule.py                       # level and incline, all robots
    python benchmarks/health_rule.py --robots Hopper --random 16
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import warnings

import gymnasium as gym
import numpy as np

import gym_morph  # noqa: F401  (registers the ids)
from gym_morph.poses import POSES, hold

RESULTS = os.path.join(os.path.dirname(__file__), os.pardir, "results", "confirm")
STEPS = 1000


def committed_bodies(robot: str) -> list[dict[str, float]]:
    """The final designs of results/confirm's co-design runs of ``robot`` (level, v0)."""
    pattern = f"**/Morph{robot}-v0__codesign__s*/final.json"
    files = sorted(glob.glob(os.path.join(RESULTS, pattern), recursive=True))
    return [json.load(open(f, encoding="utf-8"))["design"] for f in files]


def panel(robot: str, n_random: int, seed: int) -> tuple[list, int]:
    """The bodies held (the default first) and how many of them are committed co-design bodies."""
    space = gym.make(f"Morph{robot}-v1").unwrapped.design_space
    rng = np.random.default_rng(seed)
    committed = committed_bodies(robot)
    bodies = [space.default, *committed, space.low, space.high]
    bodies += [space.sample(rng) for _ in range(n_random)]
    return bodies, len(committed)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", nargs="+", default=["Hopper", "Walker", "Ant"])
    parser.add_argument("--random", type=int, default=32, help="random designs in the panel")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    warnings.filterwarnings("ignore", message=".*out of date.*")
    print(f"gymnasium {gym.__version__}, mujoco {__import__('mujoco').__version__}")
    print(
        "| env | pose | default body, v0 / v1 (steps) | co-design bodies surviving, v0 / v1 "
        "| all bodies surviving, v0 / v1 | highest survivor above its bound, v0 / v1 (mm) |"
    )
    print("|---|---|---|---|---|---|")
    for robot in args.robots:
        bodies, n_committed = panel(robot, args.random, args.seed)
        for suffix in ("", "-Incline"):
            envs = {v: gym.make(f"Morph{robot}{suffix}-{v}") for v in ("v0", "v1")}
            for pose in POSES[robot]:
                held = {v: [hold(e, pose, b, STEPS) for b in bodies] for v, e in envs.items()}
                steps = {v: [h.steps for h in hs] for v, hs in held.items()}
                survive = {v: np.asarray(s) == STEPS for v, s in steps.items()}
                top = {
                    v: max((h.clearance for h in hs if h.steps == STEPS), default=None)
                    for v, hs in held.items()
                }
                mm = {v: "-" if c is None else f"{1000 * c:.1f}" for v, c in top.items()}
                committed = {v: int(s[1 : 1 + n_committed].sum()) for v, s in survive.items()}
                print(
                    f"| Morph{robot}{suffix} | {pose.name} | {steps['v0'][0]} / {steps['v1'][0]} "
                    f"| {committed['v0']} / {committed['v1']} of {n_committed} "
                    f"| {int(survive['v0'].sum())} / {int(survive['v1'].sum())} of {len(bodies)} "
                    f"| {mm['v0']} / {mm['v1']} |",
                    flush=True,
                )
            for env in envs.values():
                env.close()


if __name__ == "__main__":
    main()
