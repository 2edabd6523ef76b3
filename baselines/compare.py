"""Compare co-design and baseline runs: a markdown table and a plot like the paper's Fig. 3."""

from __future__ import annotations

from collections import defaultdict

from codesign.rundir import RunDir, RunResult

#: Left to right on the plot, as in the paper.
METHOD_ORDER = ("codesign", "default", "random", "bayesopt")


def load_runs(run_dirs: list[str]) -> list[RunResult]:
    """The result of each run directory (co-design runs and baseline sweeps alike).

    Raises:
        RunDirError: If a directory is not a finished run (the message says why).
    """
    return [RunDir(run_dir).final() for run_dir in run_dirs]


def _order(method: str) -> tuple[int, str]:
    return (METHOD_ORDER.index(method) if method in METHOD_ORDER else len(METHOD_ORDER), method)


def markdown_table(runs: list[RunResult]) -> str:
    """One row per run: env, method, seed, final design, mean +- std return, steps used."""
    lines = [
        "| env | method | seed | final design | return | steps used (train + eval) |",
        "|---|---|---|---|---|---|",
    ]
    for r in sorted(runs, key=lambda r: (r.env_id, _order(r.method), r.seed)):
        design = ", ".join(f"{k}={v:.3g}" for k, v in r.design.items())
        steps = r.timesteps_train + r.timesteps_eval
        lines.append(
            f"| {r.env_id} | {r.method} | {r.seed} | {design} | "
            f"{r.return_mean:.1f} +- {r.return_std:.1f} | {steps:,} "
            f"({r.timesteps_train:,} + {r.timesteps_eval:,}) |"
        )
    return "\n".join(lines)


def plot(runs: list[RunResult], path: str | None = None):
    """Final return of every seed of every method, one panel per env (the paper's Fig. 3).

    Returns the matplotlib figure; saves it as a PNG when ``path`` is given.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    by_env: dict[str, list[RunResult]] = defaultdict(list)
    for r in runs:
        by_env[r.env_id].append(r)
    envs = sorted(by_env)
    fig, axes = plt.subplots(1, len(envs), figsize=(4.2 * len(envs), 3.6), squeeze=False)
    for ax, env in zip(axes[0], envs):
        methods = sorted({r.method for r in by_env[env]}, key=_order)
        for i, method in enumerate(methods):
            rs = sorted((r for r in by_env[env] if r.method == method), key=lambda r: r.seed)
            offsets = (
                [0.0] if len(rs) == 1 else [(j / (len(rs) - 1) - 0.5) * 0.3 for j in range(len(rs))]
            )
            ax.errorbar(
                [i + o for o in offsets],
                [r.return_mean for r in rs],
                yerr=[r.return_std for r in rs],
                fmt="o",
                capsize=3,
                label=method,
            )
        ax.set_xticks(range(len(methods)), methods)
        ax.set_title(env)
        ax.set_ylabel("final return")
        ax.set_xlim(-0.5, len(methods) - 0.5)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle("one dot per seed: mean +- std of the final evaluation episodes", fontsize=9)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
