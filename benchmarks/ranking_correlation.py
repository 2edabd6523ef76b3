"""How well the ranking learner's scores, and the shared policy's, rank bodies as PPO trained on
each alone ranks them (issue 36, section 3).

For every candidate body of finished ranking runs (``codesign rank``, or a study's ``ranking``
runs) it puts three numbers side by side:

- ``zero-shot``: the shared phase's policy on the body, untouched, scored on the same selection
  episodes as the rounds (evaluated here, from ``shared/checkpoint``: no step of the run);
- ``round 0``: the learner's own score of the body, after its first fine-tuning (``ranking.json``);
- ``alone``: the final return of PPO trained on that body alone for T (``--alone``: finished
  fixed-design runs, ``baselines default --design``, matched to a candidate by its body).

Per env it prints the table and Spearman's rank correlation of ``zero-shot`` and of
``round 0`` with ``alone`` (:func:`baselines.stats.rank_correlation`, with its permutation
p-value): within each run whose candidates all have an ``alone`` run (the learner compares
bodies only within a run), and pooled over every candidate that has one (descriptive: it mixes
runs' policies, and counts the default body once per run). Beside them: the seed noise of one
``alone`` run, from the bodies trained alone on several seeds; for each fully trained run, the
share of its alone returns' variance that is between bodies (1 - noise^2 / spread^2, so a
ranker that knew each body's expected return would correlate with these single runs at about
its square root), and where the learner's winner and the best body alone stand; and the
commands that would train the bodies that have no ``alone`` run yet.

Usage::

    python benchmarks/ranking_correlation.py \\
        --runs runs/ranking/a-frozen/MorphHopper-v1__ranking__s* --alone runs/alone/* \\
        --out results/ranking/correlation.json

The zero-shot scores need each run's ``shared/checkpoint``, which a committed export does not
keep: ``--out`` them while the run directories are there, then give that file as ``--rows`` on
any machine (with ``--alone`` runs as they finish).
"""

from __future__ import annotations

import argparse
import json
import os

import numpy as np

from baselines import stats
from codesign.checkpoint import load_policy
from codesign.evaluation import DESIGN_EVAL_SEED_OFFSET, selection_scores
from codesign.presets import resolve_settings
from codesign.ranking import RANKING, SHARED, resolve_ranking
from codesign.rundir import RunDir
from gym_morph import DesignSpace


def _key(design: dict[str, float]) -> tuple:
    return tuple(round(float(v), 9) for v in design.values())


def candidates(run_dir: str) -> list[dict]:
    """The candidates of one finished ranking run: body, round-0 score, zero-shot score."""
    run = RunDir(run_dir)
    config = run.config()
    with open(run.file(RANKING)) as f:
        ranking = json.load(f)
    settings = resolve_settings(config["preset"])
    config_ranking = resolve_ranking(config["ranking"])
    rounds = settings.replace(eval_episodes=config_ranking.rank_episodes)
    model, normalizer = load_policy(RunDir(os.path.join(run_dir, SHARED)))
    space = DesignSpace(
        **{k: config["design_space"][k] for k in ("names", "default", "low", "high")}
    )
    out = []
    for name, design in ranking["candidates"].items():
        zero = selection_scores(
            model, config["env_id"], space.validate(design), rounds,
            n_envs=int(config.get("eval_envs", 8)),
            seed=int(config["seed"]) + DESIGN_EVAL_SEED_OFFSET, normalizer=normalizer,
            env_kwargs=config.get("env_kwargs") or {},
        )  # fmt: skip
        out.append({
            "run": os.path.basename(os.path.normpath(run_dir)), "env_id": config["env_id"],
            "seed": config["seed"], "candidate": name,
            "design": design, "zero_shot": zero["return_mean"],
            "round0": ranking["rounds"][0]["scores"].get(name) if ranking["rounds"] else None,
            "winner": ranking.get("winner") == name,
        })  # fmt: skip
    return out


def alone_returns(run_dirs: list[str]) -> dict[tuple, list[float]]:
    """Final returns of finished fixed-design runs (or sweeps of one trial), by env and body."""
    by_seed: dict[tuple, dict[int, float]] = {}
    for path in run_dirs:
        final = RunDir(path).final()
        # A retrain of a winner that is the default body, at a seed the default runs have too,
        # is the same run again (training is deterministic per seed): it counts once.
        seeds = by_seed.setdefault((final.env_id, _key(final.design)), {})
        seeds[int(final.seed)] = float(final.return_mean)
    return {key: list(seeds.values()) for key, seeds in by_seed.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", nargs="*", default=[], help="finished ranking runs")
    parser.add_argument(
        "--rows", default=None,
        help="the rows an earlier --out wrote, in place of (or beside) --runs: their zero-shot "
        "scores were evaluated from shared/checkpoint, which a committed export does not keep",
    )  # fmt: skip
    parser.add_argument("--alone", nargs="*", default=[], help="finished fixed-design runs")
    parser.add_argument("--timesteps", default="1e6", help="T of the alone runs to suggest")
    parser.add_argument("--out", default=None, help="write every row to this JSON file")
    args = parser.parse_args()
    if not args.runs and args.rows is None:
        parser.error("give --runs (finished ranking runs with their shared/ stage) or --rows")
    rows = []
    if args.rows is not None:
        with open(args.rows) as f:
            rows = json.load(f)
    rows += [row for run in args.runs for row in candidates(run)]
    alone = alone_returns(args.alone)
    for row in rows:
        returns = alone.get((row["env_id"], _key(row["design"])))
        row["alone"] = float(np.mean(returns)) if returns else None
        row["alone_runs"] = len(returns or [])
    for env in sorted({r["env_id"] for r in rows}):
        mine = [r for r in rows if r["env_id"] == env]
        print(f"{env}: {len(mine)} candidate bodies of {len({r['run'] for r in mine})} runs")
        print(f"  {'run':>4} {'body':>5} {'zero-shot':>10} {'round 0':>9} {'alone':>9}")
        for r in mine:
            alone_text = "-" if r["alone"] is None else f"{r['alone']:9.1f}"
            round0 = "-" if r["round0"] is None else f"{r['round0']:9.1f}"
            mark = " (winner)" if r["winner"] else ""
            print(f"  s{r['seed']:>3} {r['candidate']:>5} {r['zero_shot']:10.1f} {round0:>9} "
                  f"{alone_text:>9}{mark}")  # fmt: skip
        full = [r for r in mine if r["alone"] is not None and r["round0"] is not None]
        groups = [(f"run s{seed}", [r for r in full if r["seed"] == seed])
                  for seed in sorted({r["seed"] for r in full})]  # fmt: skip
        groups.append(("pooled, every run's candidates", full))
        for where, group in groups:
            bodies = len({_key(r["design"]) for r in group})
            if len(group) < 3 or (where.startswith("run") and len(group) < len(
                    [r for r in mine if r["seed"] == group[0]["seed"]])):  # fmt: skip
                continue  # a run is reported once each of its candidates has an alone run
            truth = [r["alone"] for r in group]
            for label, key in (("zero-shot", "zero_shot"), ("round 0", "round0")):
                c = stats.rank_correlation([r[key] for r in group], truth)
                kind = "exact" if c.exact else "sampled"
                print(f"  {where}: Spearman of {label} with alone over {c.n} candidates "
                      f"({bodies} bodies): {c.rho:+.2f} "
                      f"(permutation p = {c.p:.3f}, {kind})")  # fmt: skip
        repeated = {k: v for k, v in alone.items() if k[0] == env and len(v) >= 2}
        noise = None
        for (_, body), returns in repeated.items():
            names = sorted({r["candidate"] for r in mine if _key(r["design"]) == body})
            noise = float(np.std(returns, ddof=1))
            print(f"  seed noise: body {'/'.join(names)} alone over {len(returns)} seeds: "
                  f"{np.mean(returns):.1f} +- {noise:.1f} (the sd of one run)")  # fmt: skip
        for where, group in groups[:-1]:
            if len(group) < 3 or noise is None:
                continue
            spread = float(np.std([r["alone"] for r in group], ddof=1))
            between = max(0.0, 1.0 - (noise / spread) ** 2)
            best = max(group, key=lambda r: r["alone"])
            won = [r for r in group if r["winner"]]
            rank = 1 + sum(r["alone"] > won[0]["alone"] for r in group) if won else None
            print(f"  {where}: the alone returns' sd over its bodies is {spread:.1f}; with one "
                  f"run's seed sd {noise:.1f}, about {between:.0%} of their variance is between "
                  "bodies, so a perfect ranker of the bodies' expected returns would reach a "
                  f"correlation of about {np.sqrt(between):.2f} with these runs")  # fmt: skip
            if won:
                print(f"  {where}: the winner {won[0]['candidate']} is {rank} of {len(group)} "
                      f"alone ({won[0]['alone']:.1f}); the best alone is {best['candidate']} "
                      f"({best['alone']:.1f}, round 0 {best['round0']:.1f}, zero-shot "
                      f"{best['zero_shot']:.1f})")  # fmt: skip
        missing = {_key(r["design"]): r for r in mine if r["alone"] is None}
        for r in missing.values():
            body = ",".join(f"{k}={v!r}" for k, v in r["design"].items())
            out = f"runs/alone/{env}__s{r['seed']}{r['candidate']}"
            print(f"  to train: baselines default {env} --timesteps {args.timesteps} "
                  f"--design {body} --out {out}")  # fmt: skip
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
