"""How the episodes of finished runs end: which health check ends them, and when.

For each run directory given (a finished `codesign train` or study run, with its checkpoint; for
a baseline sweep such as a study's `default` run, its best trial's), its final policy acts on
its final design for deterministic episodes, their reset seeds drawn from the evaluation
protocol's range. Each episode ends in one of:
- ``full``: it lasted the whole episode (1,000 steps, truncated);
- ``low``: the torso's height above the local ground fell below the design's lower bound;
- ``high``: the torso rose above the design's upper bound (an Ant thrown or bouncing);
- ``angle``: a Hopper's or Walker's torso tilted outside v5's angle range;
- ``state``: a Hopper's state left v5's range;
- ``unstable``: the simulation went non-finite.

Printed per run: its env, method, seed, the mean return and length, and the count of each
ending with the median step it came at. It explains where a gain in episode length comes from.
Beside them: the median height of the torso above the ground over every step, with the
design's healthy bounds; and the mean return and length the same episodes would have had under
the default body's upper bound (v5's own: 1.0 m for the Ant, 2.0 m for the Walker, none for the
Hopper), the design's lower bound kept, each episode cut at the first step its torso rose above
that bound. Nothing before a termination depends on the bound, so this is the episode an env
with that upper bound would have run (but for the last step's survival reward, which that env
would not pay). Where it falls short of the mean return, the
design earned that return above the default body's bound, which its own, higher bound allows.

    python benchmarks/episode_ends.py runs/benchmark/robots/MorphAnt-v1__*__s39 --episodes 50
    python benchmarks/episode_ends.py RUN_DIR ... --episodes 20 --seed 0
"""

from __future__ import annotations

import argparse
import json
import os
import warnings

import gymnasium as gym
import numpy as np

import gym_morph  # noqa: F401  (registers the ids)
from codesign.checkpoint import load_final_policy
from codesign.evaluation import FINAL_SEEDS, policy_actor
from codesign.rundir import RunDir

ENDINGS = ("full", "low", "high", "angle", "state", "unstable")


def _planar(env: gym.Env) -> bool:
    """Hopper or Walker (qpos: x, z, angle, joints), not the Ant (x, y, z, quaternion, ...)."""
    return hasattr(env, "_healthy_angle_range")


def torso_height(env: gym.Env) -> float:
    """The torso's height above the local ground, as the health check of ``env`` measures it."""
    q = env.data.qpos
    return env._height_above_ground(q[0], q[1 if _planar(env) else 2])


def beyond(env: gym.Env, height: float, low: float, high: float) -> str | None:
    """``"low"`` or ``"high"`` if ``height`` is outside ``(low, high)`` by v5's rule for ``env``:
    the ends excluded for the Hopper and the Walker, included for the Ant; else None."""
    planar = _planar(env)
    if (height <= low) if planar else (height < low):
        return "low"
    if (height >= high) if planar else (height > high):
        return "high"
    return None


def ending(env: gym.Env, truncated: bool) -> str:
    """Which check ended the episode of ``env`` (unwrapped), in the order v5 makes them."""
    if truncated:
        return "full"
    state = np.concatenate((env.data.qpos, env.data.qvel))
    if not np.isfinite(state).all():
        return "unstable"
    side = beyond(env, torso_height(env), *env.healthy_z_bounds)
    if side is not None:
        return side
    if _planar(env):
        min_angle, max_angle = env._healthy_angle_range
        if not min_angle < env.data.qpos[2] < max_angle:
            return "angle"
    return "state"


def policy_dir(run_dir: str) -> str | None:
    """The folder holding the run's final policy: the run's own, or its best trial's (a
    baseline sweep); None if it has none."""
    if os.path.isdir(os.path.join(run_dir, "checkpoint")):
        return run_dir
    try:
        with open(os.path.join(run_dir, "final.json"), encoding="utf-8") as f:
            best = json.load(f).get("best_trial")
    except (OSError, ValueError):
        return None
    trial = os.path.join(run_dir, "trials", str(best))
    return trial if best and os.path.isdir(os.path.join(trial, "checkpoint")) else None


def run_ends(run_dir: str, episodes: int, seed: int) -> dict:
    """The mean return and length of ``episodes`` deterministic episodes of the run's final
    policy and design, and each ending's count and median length."""
    final = RunDir(run_dir).final()  # the run's own name, method and seed
    folder = policy_dir(run_dir)
    _, design, model, normalizer = load_final_policy(folder)
    env = gym.make(final.env_id, **RunDir(folder).env_kwargs())
    unwrapped = env.unwrapped
    unwrapped.set_design(design)
    act = policy_actor(model, True, normalizer)
    rng = np.random.default_rng(seed)
    default_high = unwrapped._healthy_z_range[1]  # the v5 twin's: the default body's bound
    returns, lengths, ends, capped, heights = [], [], [], [], []
    for _ in range(episodes):
        obs, _ = env.reset(seed=int(rng.integers(FINAL_SEEDS.start, FINAL_SEEDS.stop)))
        total, steps, done, cap = 0.0, 0, False, None
        while not done:
            action = act(obs[None])[0]
            obs, reward, terminated, truncated, _ = env.step(action)
            total, steps = total + float(reward), steps + 1
            done = terminated or truncated
            heights.append(torso_height(unwrapped))
            if cap is None and beyond(unwrapped, heights[-1], -np.inf, default_high) == "high":
                cap = (total, steps)
        returns.append(total)
        lengths.append(steps)
        ends.append(ending(unwrapped, truncated and not terminated))
        capped.append(cap or (total, steps))
    env.close()
    lengths = np.asarray(lengths)
    counts = {e: (sum(x == e for x in ends), lengths[[x == e for x in ends]]) for e in ENDINGS}
    return {
        "env": final.env_id,
        "method": final.method,
        "seed": final.seed,
        "return": float(np.mean(returns)),
        "length": float(np.mean(lengths)),
        "ends": {e: (n, float(np.median(ls)) if n else None) for e, (n, ls) in counts.items()},
        "height": float(np.median(heights)),
        "bounds": unwrapped.healthy_z_bounds,
        "capped_return": float(np.mean([c[0] for c in capped])),
        "capped_length": float(np.mean([c[1] for c in capped])),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", help="finished run directories, with checkpoints")
    parser.add_argument("--episodes", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error(f"--episodes {args.episodes} must be at least 1")
    missing = [r for r in args.runs if policy_dir(r) is None]
    if missing:
        parser.error(
            f"no policy in {', '.join(missing)} (no checkpoint/, nor a best trial's): give "
            "finished runs' directories (a study's run folders, not their export, which keeps "
            "no policy)"
        )
    warnings.filterwarnings("ignore", message=".*out of date.*")
    print(
        f"{args.episodes} deterministic episodes per run, reset seeds drawn with seed {args.seed}"
    )
    print(
        "| env | method | seed | mean return | mean length | "
        + " | ".join(ENDINGS)
        + " | median height (bounds), m | under the default body's upper bound: return | length |"
    )
    print("|---|---|---|---|---|" + "---|" * (len(ENDINGS) + 3))
    for run in args.runs:
        r = run_ends(run, args.episodes, args.seed)
        cells = [f"{n} (median {m:,.0f})" if n else "0" for n, m in r["ends"].values()]
        print(
            f"| {r['env']} | {r['method']} | {r['seed']} | {r['return']:,.1f} | "
            f"{r['length']:,.0f} | " + " | ".join(cells) + f" | {r['height']:.2f} "
            f"({r['bounds'][0]:.2f}, {r['bounds'][1]:.2f}) | {r['capped_return']:,.1f} | "
            f"{r['capped_length']:,.0f} |"
        )


if __name__ == "__main__":
    main()
