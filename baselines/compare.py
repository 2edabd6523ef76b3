"""Runs compared by method: their table, and the statistics of their final returns.

- :func:`load_runs`, :func:`markdown_table`: the runs, one row each;
- :func:`statistics`: per env and method the mean final return over seeds with a bootstrap
  interval, and one-sided tests of pairs of methods, Holm-corrected (:mod:`baselines.stats`);
  :func:`methods_table` and :func:`comparisons_table` write them as markdown.

``baselines compare`` and a study's report (:mod:`baselines.report`) give the same numbers
from the same code; the report tests the study's own pairs of methods, ``compare`` every pair.
Methods are in the registry's order (:func:`baselines.methods.method_key`, also importable from
here).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from baselines import stats
from baselines.methods import method_key
from baselines.sweepdir import open_run
from codesign.record import RunResult


def load_runs(run_dirs: list[str]) -> list[RunResult]:
    """The result of each run directory (co-design runs and baseline sweeps alike).

    Raises:
        RunDirError: If a directory is not a finished run (the message says why).
    """
    return [open_run(run_dir).final() for run_dir in run_dirs]


def markdown_table(runs: list[RunResult]) -> str:
    """One row per run: env, method, seed, final design, mean +- std return, steps used."""
    lines = [
        "| env | method | seed | final design | return | steps used (train + eval) |",
        "|---|---|---|---|---|---|",
    ]
    for r in sorted(runs, key=lambda r: (r.env_id, method_key(r.method), r.seed)):
        design = ", ".join(f"{k}={v:.3g}" for k, v in r.design.items())
        steps = r.timesteps_train + r.timesteps_eval
        lines.append(
            f"| {r.env_id} | {r.method} | {r.seed} | {design} | "
            f"{r.return_mean:.1f} +- {r.return_std:.1f} | {steps:,} "
            f"({r.timesteps_train:,} + {r.timesteps_eval:,}) |"
        )
    return "\n".join(lines)


def every_pair(methods: Sequence[str]) -> list[tuple[str, str]]:
    """Each method against each one after it (in :func:`~baselines.methods.method_key`'s
    order)."""
    ordered = sorted(set(methods), key=method_key)
    return [(a, b) for i, a in enumerate(ordered) for b in ordered[i + 1 :]]


def statistics(
    runs: Sequence[RunResult],
    pairs: Sequence[tuple[str, str]] | None = None,
    envs: Sequence[str] | None = None,
    seed: int = stats.BOOTSTRAP_SEED,
) -> dict[str, Any]:
    """Per env and method the mean final return with its interval; the one-sided tests.

    Args:
        runs: Finished runs, one per env, method and seed.
        pairs: The comparisons ``(method, against)``: is ``method`` better? Those whose two
            methods both have runs of an env are made, in this order. None: :func:`every_pair`
            of each env's methods.
        envs: The envs, in order (default: those of ``runs``, sorted).
        seed: Seed of every bootstrap.

    Returns:
        ``{"methods": [...], "comparisons": [...]}``. A method row: ``env_id``, ``method``,
        ``seeds``, ``mean`` (a :class:`~baselines.stats.MeanCI` of the final returns),
        ``stochastic_mean``, ``timesteps_train``, ``timesteps_eval`` (means per run),
        ``wall_time_s`` (mean per run). A comparison: ``env_id``, ``method``, ``against``,
        ``result`` (a :class:`~baselines.stats.Comparison`), ``welch_p_holm``,
        ``mwu_p_holm``. Holm's family is every comparison made, one per test.
    """
    envs = list(envs) if envs is not None else sorted({r.env_id for r in runs})
    rows, comparisons = [], []
    for env in envs:
        by_method: dict[str, list[RunResult]] = {}
        for r in sorted((r for r in runs if r.env_id == env), key=lambda r: r.seed):
            by_method.setdefault(r.method, []).append(r)
        for method in sorted(by_method, key=method_key):
            finished = by_method[method]
            stochastic = [
                float(r.stochastic_return_mean)
                for r in finished
                if r.stochastic_return_mean is not None
            ]
            rows.append(
                {
                    "env_id": env,
                    "method": method,
                    "seeds": [r.seed for r in finished],
                    "mean": stats.mean_ci([float(r.return_mean) for r in finished], rng=seed),
                    "stochastic_mean": float(np.mean(stochastic)) if stochastic else None,
                    "timesteps_train": float(np.mean([r.timesteps_train for r in finished])),
                    "timesteps_eval": float(np.mean([r.timesteps_eval for r in finished])),
                    "wall_time_s": float(np.mean([r.wall_time_s for r in finished])),
                }
            )
        for method, against in every_pair(list(by_method)) if pairs is None else pairs:
            if method in by_method and against in by_method:
                a = [float(r.return_mean) for r in by_method[method]]
                b = [float(r.return_mean) for r in by_method[against]]
                comparisons.append(
                    {
                        "env_id": env,
                        "method": method,
                        "against": against,
                        "result": stats.compare(a, b, rng=seed),
                    }
                )
    welch = stats.holm([c["result"].welch_p for c in comparisons])
    mwu = stats.holm([c["result"].mwu_p for c in comparisons])
    for c, w, u in zip(comparisons, welch, mwu):
        c["welch_p_holm"], c["mwu_p_holm"] = w, u
    return {"methods": rows, "comparisons": comparisons}


def number(value: float | None, digits: int = 1) -> str:
    """A number with thousands separators, or ``n/a``."""
    return "n/a" if value is None else f"{value:,.{digits}f}"


def p_value(value: float | None) -> str:
    """A p-value: three decimals, or scientific notation below 0.001."""
    if value is None:
        return "n/a"
    return f"{value:.3f}" if value >= 0.001 else f"{value:.1e}"


def interval(low: float | None, high: float | None) -> str:
    """A confidence interval, ``[low, high]``, or ``n/a``."""
    return "n/a" if low is None or high is None else f"[{low:,.1f}, {high:,.1f}]"


def duration(seconds: float) -> str:
    """Seconds, minutes or hours, whichever reads best."""
    if seconds >= 3600:
        return f"{seconds / 3600:.2f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def methods_table(numbers: dict[str, Any]) -> str:
    """The method rows of :func:`statistics` as a markdown table."""
    lines = [
        "| env | method | seeds | mean final return [95% bootstrap CI] | sampled-action return "
        "| steps used per run (train + eval) | wall time per run |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in numbers["methods"]:
        m = row["mean"]
        steps = row["timesteps_train"] + row["timesteps_eval"]
        lines.append(
            f"| {row['env_id']} | {row['method']} | {len(row['seeds'])} "
            f"({', '.join(map(str, row['seeds']))}) | {m.mean:,.1f} {interval(m.low, m.high)} | "
            f"{number(row['stochastic_mean'])} | {steps:,.0f} ({row['timesteps_train']:,.0f} + "
            f"{row['timesteps_eval']:,.0f}) | {duration(row['wall_time_s'])} |"
        )
    return "\n".join(lines)


def tests_note(numbers: dict[str, Any], of: str = "this study", family: str | None = None) -> str:
    """What the comparisons' tests and intervals are, for the text above their table;
    ``family`` says what Holm's correction is over (default: every comparison of ``of``)."""
    family = family or f"the {len(numbers['comparisons'])} comparison(s) of {of}"
    return (
        "One-sided: is the first method better? Welch's t-test (`scipy.stats.ttest_ind`, "
        "`equal_var=False`) and the Mann-Whitney U test over seeds; p-values Holm-corrected "
        f"over {family} (each test on its own). Confidence intervals: percentile bootstrap, "
        f"{stats.BOOTSTRAP_RESAMPLES:,} resamples, seeded, and Welch's t-interval beside it "
        "(the bootstrap under-covers with a handful of seeds; both are rough). Power: that of "
        f"the one-sided Welch test at {stats.POWER_ALPHA} before correction to find a "
        f"difference of {stats.POWER_EFFECT:.0%} of the second method's mean, at these seeds "
        "and the spreads seen."
    )


def comparisons_table(numbers: dict[str, Any]) -> str:
    """The comparisons of :func:`statistics` as a markdown table."""
    lines = [
        "| env | method | against | difference of means [95% CI: bootstrap; Welch t] | Welch t "
        "| p (Welch) | p (Welch, Holm) | U | p (Mann-Whitney) | p (Mann-Whitney, Holm) "
        f"| power (+{stats.POWER_EFFECT:.0%}) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in numbers["comparisons"]:
        r = c["result"]
        power = "-" if r.power is None else f"{r.power:.2f}"
        lines.append(
            f"| {c['env_id']} | {c['method']} | {c['against']} | {r.difference:+,.1f} "
            f"{interval(r.low, r.high)}; {interval(r.t_low, r.t_high)} | {number(r.welch_t, 2)} "
            f"| {p_value(r.welch_p)} | {p_value(c['welch_p_holm'])} | {number(r.mwu_u, 1)} | "
            f"{p_value(r.mwu_p)} | {p_value(c['mwu_p_holm'])} | {power} |"
        )
    return "\n".join(lines)
