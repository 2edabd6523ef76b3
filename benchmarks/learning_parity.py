"""Does a faster learner learn as well? Final returns of two sets of runs, per env, by issue 20's
pre-registered test.

``--new`` and ``--old`` are finished run directories (co-design runs or baseline sweeps, as
``baselines compare`` takes them), one per seed, of the same method and bodies, at two presets.
Per env it prints each side's seeds, mean, standard deviation and mean wall time per run, the
ratio of the means, the one-sided Welch t-test and Mann-Whitney U test of "new is worse"
(:func:`baselines.stats.compare` of old against new), and the verdict of the test registered in
``results/throughput-1m/fast/spec.toml``: new passes when its mean is at most ``--max-drop``
below the old one's and Welch's p exceeds ``--min-p``.

Usage::

    python benchmarks/learning_parity.py --new results/throughput-1m/fast/MorphHopper-v0__* \\
        --old results/hopper-1m/MorphHopper-v0__default__s* \\
              results/throughput-1m/default-hopper/MorphHopper-v0__*
"""

from __future__ import annotations

import argparse

import numpy as np
from scipy import stats as scipy_stats

from baselines import stats
from baselines.compare import load_runs
from codesign.record import RunResult


def by_env(runs: list[RunResult]) -> dict[str, list[RunResult]]:
    out: dict[str, list[RunResult]] = {}
    for r in sorted(runs, key=lambda r: (r.env_id, r.seed)):
        out.setdefault(r.env_id, []).append(r)
    return out


def describe(runs: list[RunResult]) -> str:
    returns = np.array([r.return_mean for r in runs])
    wall = np.mean([r.wall_time_s for r in runs]) / 60
    seeds = ",".join(str(r.seed) for r in runs)
    low, high = t_interval(returns)
    return (
        f"n={len(runs)} seeds {seeds}: mean {returns.mean():,.0f} [95% t {low:,.0f}, "
        f"{high:,.0f}], sd {returns.std(ddof=1):,.0f}, {wall:.1f} min per run"
    )


def t_interval(values: np.ndarray) -> tuple[float, float]:
    """The two-sided 95% t-interval of the mean of ``values`` (nan with fewer than two)."""
    n = len(values)
    if n < 2:
        return float("nan"), float("nan")
    half = scipy_stats.t.ppf(0.975, n - 1) * np.std(values, ddof=1) / np.sqrt(n)
    return float(np.mean(values) - half), float(np.mean(values) + half)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--new", nargs="+", required=True, help="run directories of the new")
    parser.add_argument("--old", nargs="+", required=True, help="run directories of the old")
    parser.add_argument("--max-drop", type=float, default=0.05)
    parser.add_argument("--min-p", type=float, default=0.2)
    args = parser.parse_args()
    new, old = by_env(load_runs(args.new)), by_env(load_runs(args.old))
    for env in sorted(set(new) | set(old)):
        if env not in new or env not in old:
            print(f"{env}: runs on one side only; nothing to compare")
            continue
        a = [float(r.return_mean) for r in new[env]]
        b = [float(r.return_mean) for r in old[env]]
        worse = stats.compare(b, a)  # is old better than new?
        ratio = np.mean(a) / np.mean(b)
        passed = ratio >= 1 - args.max_drop and (worse.welch_p or 0.0) > args.min_p
        print(f"{env}")
        print(f"  new: {describe(new[env])}")
        print(f"  old: {describe(old[env])}")
        print(
            f"  new / old = {ratio:.3f}; 'new is worse': Welch one-sided p = "
            f"{worse.welch_p:.3f}, Mann-Whitney one-sided p = {worse.mwu_p:.3f}; "
            f"new - old = {-worse.difference:,.0f} [95% bootstrap {-worse.high:,.0f}, "
            f"{-worse.low:,.0f}]"
        )
        if worse.t_low is not None:
            lo, hi = -worse.t_high, -worse.t_low
            print(
                f"  new - old, Welch's 95% t-interval: [{lo:,.0f}, {hi:,.0f}], as a ratio of "
                f"old's mean [{1 + lo / np.mean(b):.3f}, {1 + hi / np.mean(b):.3f}]"
            )
        verdict = "passes" if passed else "fails"
        print(
            f"  {verdict} the registered test (mean at most {args.max_drop:.0%} below, "
            f"Welch p > {args.min_p})"
        )


if __name__ == "__main__":
    main()
