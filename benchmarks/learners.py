"""Co-design with other learners against PPO: final return and training speed, same budget.

For every learner of ``--algos`` and every seed, one co-design run at the ``default`` preset
(only ``algo`` differs; each learner's hyperparameters are its own, see
``codesign.presets.LEARNERS``) for ``--timesteps`` training steps, in ``--workers`` local
processes. It prints, per learner, each seed's final return (the protocol's: deterministic
actions, 100 episodes), their mean, the ratio of means against the anchor (``ppo``), a one-sided
Welch t-test and Mann-Whitney U test against the anchor, and the training speed (training steps
per second of wall time, evaluation included) with its ratio to the anchor's.

Runs go to ``--out/{algo}_s{seed}`` and are reused when the script is run again: finished runs
are read, killed ones resume from their checkpoint (the same command continues a killed
benchmark).

Usage::

    python benchmarks/learners.py --env MorphHopper-v0 --timesteps 300000 --seeds 0 1 \\
        --algos ppo tqc --out runs/learners --workers 2
"""

from __future__ import annotations

import argparse
import os
import statistics

from baselines import stats
from baselines.executors import LocalExecutor
from codesign.learners import LEARNERS
from codesign.rundir import RunDir

#: The learner every other is compared with.
ANCHOR = "ppo"


def train_run(spec: dict) -> dict:
    """One co-design run (resumed if it was killed); its ``final.json`` as a dict."""
    import codesign

    run = RunDir(spec["out"])
    if run.is_finished:
        return run.final().to_dict()
    result = codesign.train(
        spec["env_id"],
        spec["timesteps"],
        seed=spec["seed"],
        out=spec["out"],
        resume=run.has_config,
        **({} if run.has_config else {"algo": spec["algo"]}),
    )
    return result.to_dict()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="MorphHopper-v0")
    parser.add_argument("--timesteps", type=float, default=300_000)
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    parser.add_argument("--algos", nargs="+", default=[ANCHOR, "tqc"], choices=sorted(LEARNERS))
    parser.add_argument("--out", default="runs/learners")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    algos = [ANCHOR, *[a for a in args.algos if a != ANCHOR]]
    specs = [
        {
            "env_id": args.env,
            "timesteps": int(args.timesteps),
            "seed": seed,
            "algo": algo,
            "out": os.path.join(args.out, f"{algo}_s{seed}"),
        }
        for algo in algos
        for seed in args.seeds
    ]
    records: dict[str, list[dict]] = {a: [] for a in algos}
    executor = LocalExecutor(args.workers)
    try:
        for spec, outcome in executor.map(train_run, specs):
            if outcome["status"] != "ok":
                raise SystemExit(f"{spec['out']} failed:\n{outcome['traceback']}")
            record = outcome["record"]
            records[spec["algo"]].append(record)
            speed = record["timesteps_train"] / record["wall_time_s"]
            print(
                f"{spec['algo']} seed {spec['seed']}: return {record['return_mean']:.0f}, "
                f"{speed:.0f} steps/s",
                flush=True,
            )
    finally:
        executor.close()

    def returns(algo: str) -> list[float]:
        return [r["return_mean"] for r in sorted(records[algo], key=lambda r: r["seed"])]

    def speed(algo: str) -> float:
        return statistics.median(r["timesteps_train"] / r["wall_time_s"] for r in records[algo])

    print(
        f"\n{args.env}, co-design at the default preset, T = {int(args.timesteps):,}, "
        f"seeds {args.seeds}\n"
    )
    print(
        "| learner | final return per seed | mean | ratio to ppo | Welch p | MWU p "
        "| steps/s (median) | speed ratio |"
    )
    print("|---|---|---|---|---|---|---|---|")
    anchor = returns(ANCHOR)
    for algo in algos:
        x = returns(algo)
        mean = statistics.fmean(x)
        ratio = mean / statistics.fmean(anchor)
        if algo == ANCHOR:
            p_welch = p_mwu = "-"
        else:
            c = stats.compare(x, anchor)
            p_welch = "-" if c.welch_p is None else f"{c.welch_p:.2f}"
            p_mwu = "-" if c.mwu_p is None else f"{c.mwu_p:.2f}"
        print(
            f"| {algo} | {', '.join(f'{v:.0f}' for v in x)} | {mean:.0f} | {ratio:.2f}x "
            f"| {p_welch} | {p_mwu} | {speed(algo):.0f} | {speed(algo) / speed(ANCHOR):.3g}x |"
        )


if __name__ == "__main__":
    main()
