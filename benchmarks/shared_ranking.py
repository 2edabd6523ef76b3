"""How one policy trained on the mixture ranks bodies, against how they rank trained alone.

Co-design moves its designs toward the bodies that score best under the one policy the
mixture shares. This script measures that ranking directly. It trains co-design's policy with
the mixture held still (the ``frozen`` control: the initial mixture, every component at the
default body with the spread of the bounds, no design update, no pruning). Every ``--every``
steps it scores a fixed panel of bodies under the policy of that moment, on the reset seeds of
the final scores (the same for every body), twice: with the policy's mean action (the
evaluation protocol's) and with sampled actions (what the training episodes, and so the design
gradient, are scored with). So the panel's differences are the bodies' alone, under a policy
that was trained on all of them.

The panel (normalized units, -1 the lower bound, 0 the default body, +1 the upper), for the
Walker:

- ``default``: the default body;
- ``probe``: long thin legs and small feet (thigh and leg +0.6, their radii -0.6, foot length
  and radius -0.5), 1.23x the default body for PPO trained on it alone at 1M steps;
- ``feet``: bigger feet alone (foot length +0.5, radius +0.25), the direction co-design took;
- ``codesign-3m``: the mean final body of the five co-design seeds at 3M steps.

Usage::

    python benchmarks/shared_ranking.py --env MorphWalker-v0 --timesteps 1000000 --seeds 0 1 \\
        --every 100000 --episodes 16 --out runs/shared-ranking

Each seed's scores go to ``OUT/SEED.json`` as they are made, and the run directory to
``OUT/run-sSEED``; a seed whose JSON is complete is not run again. It prints each checkpoint's
mean return per body and its ratio to the default body's, per action mode, then the ratios'
mean over the seeds.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

import codesign
import gym_morph  # noqa: F401  (registers the Morph envs)
from codesign.evaluation import evaluate_design

#: The action modes the panel is scored in: the protocol's mean action, and sampled actions.
MODES = {"deterministic": True, "sampled": False}

#: The Walker's panel, normalized (torso, torso radius, thigh, thigh radius, leg, leg radius,
#: foot, foot radius).
WALKER_PANEL = {
    "default": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
    "probe": [0.0, 0.0, 0.6, -0.6, 0.6, -0.6, -0.5, -0.5],
    "feet": [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.5, 0.25],
    "codesign-3m": [-0.25, -0.43, 0.0, -0.54, -0.21, -0.05, 0.48, 0.23],
}


class PanelScores(BaseCallback):
    """Scores the panel under the policy every ``every`` steps, and writes them to ``path``."""

    def __init__(
        self, env_id: str, panel: dict[str, np.ndarray], every: int, episodes: int, path: str,
        record: dict,
    ) -> None:  # fmt: skip
        super().__init__()
        self.env_id, self.panel, self.every, self.episodes = env_id, panel, every, episodes
        self.path, self.record = path, record
        self.next = every

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.next:
            self.next += self.every
            row: dict = {"timesteps": int(self.num_timesteps)}
            for mode, deterministic in MODES.items():
                row[mode] = {}
                for name, design in self.panel.items():
                    returns, lengths = evaluate_design(
                        self.model, self.env_id, design, self.episodes, seed=0,
                        deterministic=deterministic,
                    )  # fmt: skip
                    row[mode][name] = {
                        "return": float(np.mean(returns)), "length": float(np.mean(lengths)),
                    }  # fmt: skip
            self.record["scores"].append(row)
            _write(self.path, self.record)
            for mode in MODES:
                print(_line(row, mode, list(self.panel)), flush=True)
        return True


def _write(path: str, record: dict) -> None:
    with open(path + ".tmp", "w", encoding="utf-8") as f:
        json.dump(record, f, indent=1)
    os.replace(path + ".tmp", path)


def _line(row: dict, mode: str, names: list[str]) -> str:
    scores = row[mode]
    base = scores["default"]["return"]
    cells = [f"{scores[n]['return']:7.0f} ({scores[n]['return'] / base:4.2f}x)" for n in names]
    return f"{row['timesteps']:>9,}  {mode:<13}  " + "  ".join(cells)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--env", default="MorphWalker-v0")
    p.add_argument("--timesteps", type=int, default=1_000_000)
    p.add_argument("--seeds", type=int, nargs="+", default=[0])
    p.add_argument("--every", type=int, default=100_000)
    p.add_argument("--episodes", type=int, default=16)
    p.add_argument("--preset", default="default")
    p.add_argument("--out", default="runs/shared-ranking")
    args = p.parse_args()
    if args.env.split("-")[0] != "MorphWalker":
        raise SystemExit(f"--env {args.env}: the panel is the Walker's; give MorphWalker-v0")
    space = gym.make(args.env).unwrapped.design_space
    panel = {n: space.denormalize(np.array(u)) for n, u in WALKER_PANEL.items()}
    os.makedirs(args.out, exist_ok=True)
    names = list(panel)
    print(f"{'steps':>9}  {'actions':<13}  " + "  ".join(f"{n:>15}" for n in names))
    for seed in args.seeds:
        path = os.path.join(args.out, f"{seed}.json")
        if os.path.exists(path) and json.load(open(path)).get("complete"):
            record = json.load(open(path))
            for row in record["scores"]:
                for mode in MODES:
                    print(_line(row, mode, names))
            continue
        record = {
            "env_id": args.env, "seed": seed, "timesteps": args.timesteps, "preset": args.preset,
            "design_learning": "frozen", "episodes": args.episodes, "modes": list(MODES),
            "panel": {n: list(u) for n, u in WALKER_PANEL.items()}, "scores": [],
        }  # fmt: skip
        run = os.path.join(args.out, f"run-s{seed}")
        if os.path.exists(run):
            raise SystemExit(f"{run} holds an unfinished run: delete it to run seed {seed} again")
        result = codesign.train(
            args.env, args.timesteps, seed=seed, out=run, preset=args.preset,
            design_learning="frozen",
            callbacks=lambda cd, path=path, record=record: [
                PanelScores(args.env, panel, args.every, args.episodes, path, record)
            ],
        )  # fmt: skip
        record["final_return"] = result.return_mean
        record["complete"] = True
        _write(path, record)
    # The mean ratio to the default body over seeds, per checkpoint.
    records = [json.load(open(os.path.join(args.out, f"{s}.json"))) for s in args.seeds]
    print("\nmean over seeds of each body's return / the default body's, per checkpoint")
    for i, row in enumerate(records[0]["scores"]):
        for mode in MODES:
            ratios = {
                n: statistics.mean(
                    r["scores"][i][mode][n]["return"] / r["scores"][i][mode]["default"]["return"]
                    for r in records
                )
                for n in names
            }
            cells = "  ".join(f"{ratios[n]:15.2f}" for n in names)
            print(f"{row['timesteps']:>9,}  {mode:<13}  {cells}")


if __name__ == "__main__":
    main()
