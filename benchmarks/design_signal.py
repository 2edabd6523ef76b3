"""Design-learning signal: does the REINFORCE update follow the returns, or just drift?

For each seed, two co-design runs at the ``default`` preset that differ in one thing only: in the
*null* arm the returns of every design batch are permuted at random before the update, which
keeps the batch sizes, the step sizes, the policy's training and every other source of
movement, and removes the signal. Pruning and fine-tuning are off (``prune_at=()``,
``finetune=0``) so that the gradient is all that moves the distribution. After training, the
script measures for each run:

- **travel**: how far the components' means moved, RMS over dimensions and components, in
  normalized units (the bounds are -1 and +1);
- **gain**: the mean return of designs drawn from the final distribution minus that of designs
  drawn from the initial one, both under the run's final policy (deterministic actions, the same
  reset seeds), so that the difference is the designs' alone.

Real must beat the null clearly; it prints both with their spread over seeds, in how many seeds
real beats null, and one-sided tests: Welch's t, Mann-Whitney U, and Wilcoxon's signed rank
(the two arms of a seed are paired: the same initial policy, env seeds and designs until the
first update). It also trains the toy env of the tests (known optimum) at the default preset for
``--toy-timesteps`` and prints the distance of the final design to the optimum.

Runs go to ``--out`` and are reused when the script is run again (it resumes a killed study).

Usage::

    python benchmarks/design_signal.py --env MorphHopper-v0 --timesteps 300000 --seeds 0 1 2 \\
        --out runs/design_signal
"""

from __future__ import annotations

import argparse
import json
import os
import statistics

import numpy as np
from scipy import stats

import codesign
from codesign.checkpoint import load_policy
from codesign.distribution import DesignDistribution
from codesign.envs import check_design_env, make_env
from codesign.evaluation import EpisodeRunner, policy_actor
from codesign.presets import DEFAULT_PRESET, get_preset
from codesign.rundir import DESIGN_HISTORY, RunDir
from codesign.toy import ENV_ID, SPACE, U_BEST

# Only the gradient moves the distribution: the default preset's warm-up, then no pruning and
# no fine-tuning.
SIGNAL_SCHEDULE = {
    "warmup": get_preset(DEFAULT_PRESET).schedule.warmup,
    "prune_at": (),
    "finetune": 0.0,
}


def _train(env_id: str, timesteps: int, seed: int, out: str, null: bool) -> str:
    run = RunDir(out)
    if run.is_finished:
        return out

    def permute(cd):
        if null:
            cd.learner.return_permutation = np.random.default_rng(10_000 + seed)
        return []

    codesign.train(
        env_id,
        timesteps,
        seed=seed,
        out=out,
        resume=run.has_config,
        schedule=None if run.has_config else SIGNAL_SCHEDULE,
        stochastic_eval_episodes=None if run.has_config else 0,
        eval_episodes=None if run.has_config else 10,  # the gain below is the measurement
        callbacks=permute,
    )
    return out


def _measure(out: str, designs: int, seed: int) -> dict[str, float]:
    run = RunDir(out)
    history = run.records(DESIGN_HISTORY)
    first, last = history[0], history[-1]
    space = check_design_env(run.config()["env_id"])
    init_u = space.normalize(np.asarray(first["means"]))
    final_u = space.normalize(np.asarray(last["means"]))
    travel = float(np.sqrt(np.mean((final_u - init_u) ** 2)))
    state = run.config()
    k = len(first["alive"])
    dists = []
    for record in (first, last):
        d = DesignDistribution(space.dim, k, init="default")
        d.means = space.normalize(np.asarray(record["means"]))
        d.log_stds = np.log(np.asarray(record["stds"]) / space.unit_scale)
        dists.append(d)
    model, normalizer = load_policy(run)
    act = policy_actor(model, True, normalizer)
    runner = EpisodeRunner(lambda: make_env(state["env_id"]))
    try:
        returns = []
        for d in dists:
            rng = np.random.default_rng(seed)
            us = np.stack([d.sample(rng)[0] for _ in range(designs)])
            r, _ = runner.run(list(space.from_unit(us)), act, np.random.default_rng(seed + 1))
            returns.append(float(np.mean(r)))
    finally:
        runner.close()
    return {"travel": travel, "return_initial": returns[0], "return_final": returns[1],
            "gain": returns[1] - returns[0]}  # fmt: skip


def _toy(timesteps: int, seed: int) -> float:
    result = codesign.train(
        ENV_ID, timesteps, seed=seed, n_envs=4, n_steps=64, batch_size=128, n_epochs=2,
        eval_episodes=4, stochastic_eval_episodes=0,
    )  # fmt: skip
    final = SPACE.normalize(np.array([result.design[n] for n in SPACE.names]))
    return float(np.linalg.norm(final - U_BEST))


def _spread(values: list[float]) -> str:
    sd = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.3f} +- {sd:.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="MorphHopper-v0")
    parser.add_argument("--timesteps", type=int, default=300_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--designs", type=int, default=24, help="designs per gain measurement")
    parser.add_argument("--out", default="runs/design_signal")
    parser.add_argument("--toy-timesteps", type=int, default=100_000)
    parser.add_argument("--toy-seeds", type=int, nargs="+", default=[0, 1, 2])
    args = parser.parse_args()
    os.makedirs(args.out, exist_ok=True)
    rows = {"real": [], "null": []}
    for seed in args.seeds:
        for arm in ("real", "null"):
            out = os.path.join(args.out, f"{args.env}-{arm}-s{seed}")
            _train(args.env, args.timesteps, seed, out, null=arm == "null")
            cache = os.path.join(out, "signal.json")
            if os.path.exists(cache):
                with open(cache, encoding="utf-8") as f:
                    measured = json.load(f)
            else:
                measured = _measure(out, args.designs, seed)
                with open(cache, "w", encoding="utf-8") as f:
                    json.dump(measured, f, indent=2)
            rows[arm].append(measured)
            print(f"{arm} seed {seed}: {measured}", flush=True)
    print(
        f"\n{args.env}, default preset without pruning or fine-tuning, T = {args.timesteps:,}, "
        f"seeds {args.seeds}, {args.designs} designs per gain (mean +- std over seeds):\n"
    )
    print("| arm | travel (normalized) | gain (return) |")
    print("|---|---|---|")
    for arm in ("real", "null"):
        travel = [r["travel"] for r in rows[arm]]
        gain = [r["gain"] for r in rows[arm]]
        print(f"| {arm} | {_spread(travel)} | {_spread(gain)} |")
    for key in ("travel", "gain"):
        real = np.array([r[key] for r in rows["real"]])
        null = np.array([r[key] for r in rows["null"]])
        wins = int(np.sum(real > null))
        line = f"{key}: real > null in {wins} of {len(real)} seeds"
        if len(real) > 1:
            # The arms of a seed share the policy's initialization, the envs' seeds and every
            # design until the first update: the signed-rank test pairs them by seed.
            welch = stats.ttest_ind(real, null, equal_var=False, alternative="greater")
            mann = stats.mannwhitneyu(real, null, alternative="greater")
            paired = stats.wilcoxon(real - null, alternative="greater")
            line += (
                f"; one-sided Welch t = {welch.statistic:.2f}, p = {welch.pvalue:.3f}; "
                f"Mann-Whitney U p = {mann.pvalue:.3f}; Wilcoxon signed-rank (paired by seed) "
                f"p = {paired.pvalue:.3f}"
            )
        print(line)
    toy = [_toy(args.toy_timesteps, s) for s in args.toy_seeds]
    print(
        f"\ntoy env, default preset, {args.toy_timesteps:,} steps, seeds {args.toy_seeds}: "
        f"distance to the optimum {', '.join(f'{d:.3f}' for d in toy)}"
    )


if __name__ == "__main__":
    main()
