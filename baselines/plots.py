"""Pictures of many runs, co-design's and the baselines' alike.

- :func:`plot`: each seed's final return per method (the paper's Fig. 3);
- :func:`plot_designs`: the final designs across seeds per parameter, normalized, against the
  default design (the design trends of the paper's discussion);
- :func:`plot_learning_curves`: training curves, mean and band over seeds, per method
  (:func:`learning_curve` reads one run's);
- :func:`plot_design_trends`: the design distribution over training, per parameter, each seed's
  and the mean over seeds, per method (the design trends of the paper's Fig. 4, across seeds;
  :func:`design_trend` reads one run's).

Every picture takes results or run directories (read through
:func:`~baselines.sweepdir.open_run`); methods are drawn in the order of the registry,
:data:`baselines.methods.METHODS`, in each one's colour. matplotlib is imported when a picture is
drawn.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Mapping, Sequence

import numpy as np

from baselines import curves
from baselines.methods import METHODS, color, method_key
from baselines.sweepdir import open_run
from codesign.record import RunResult
from gym_morph import DesignSpace

#: Points of the common step grid learning curves are averaged on.
CURVE_POINTS = 200


def _pyplot():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def _seeds(n: int) -> str:
    return f"{n} seed" if n == 1 else f"{n} seeds"


#: Each built-in method's colour in every figure (the controls' between co-design's and the
#: baselines'): each method record's (:func:`baselines.methods.color` reads the registry).
COLORS = {m.name: m.color for m in METHODS.values() if m.study}


def _color(method: str) -> str:
    return color(method)


def plot(runs: list[RunResult], path: str | None = None):
    """Final return of every seed of every method, one panel per env (the paper's Fig. 3).

    A dot per seed (its mean return over the final evaluation episodes, with their standard
    deviation as a bar) and a line at the method's mean over seeds. Returns the matplotlib
    figure; saves it as a PNG when ``path`` is given.
    """
    plt = _pyplot()
    by_env: dict[str, list[RunResult]] = defaultdict(list)
    for r in runs:
        by_env[r.env_id].append(r)
    envs = sorted(by_env)
    width = max(4.2, 1.0 * max(len({r.method for r in by_env[e]}) for e in envs) + 1.5)
    fig, axes = plt.subplots(1, len(envs), figsize=(width * len(envs), 3.8), squeeze=False)
    for ax, env in zip(axes[0], envs):
        methods = sorted({r.method for r in by_env[env]}, key=method_key)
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
                color=_color(method),
                label=method,
            )
            mean = float(np.mean([r.return_mean for r in rs]))
            ax.hlines(mean, i - 0.25, i + 0.25, colors=_color(method), lw=2, alpha=0.6)
        ax.set_xticks(range(len(methods)), methods)
        ax.set_title(env)
        ax.set_ylabel("final return")
        ax.set_xlim(-0.5, len(methods) - 0.5)
        ax.grid(axis="y", alpha=0.3)
    fig.suptitle(
        "one dot per seed: mean +- std over its final evaluation episodes\n"
        "line: the method's mean over seeds",
        fontsize=8,
    )
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def plot_designs(
    runs: list[RunResult],
    spaces: Mapping[str, DesignSpace],
    path: str | None = None,
    methods: Sequence[str] | None = None,
):
    """The final designs across seeds, per parameter, normalized to the design space's bounds.

    One panel per env; for each parameter a dot per seed of each method (``u = -1`` is the
    lower bound, ``+1`` the upper), and a line at the default design (``u`` of the default,
    0 for the Morph envs). Methods whose designs are not chosen (``default``) or are another's
    (``retrain``) are left out by default: those drawn are the ones whose record
    ``shows_designs``.

    Args:
        runs: Finished runs.
        spaces: The design space of each env id.
        path: Where to save the PNG.
        methods: The methods to draw (default: those whose record ``shows_designs``).
    """
    plt = _pyplot()
    if methods is None:
        methods = tuple(m.name for m in METHODS.values() if m.shows_designs)
    chosen = [r for r in runs if r.method in methods]
    envs = sorted({r.env_id for r in chosen})
    if not envs:
        raise ValueError(f"no finished run of {list(methods)} to draw designs of")
    widths = [max(6.0, 0.75 * spaces[e].dim + 1.5) for e in envs]
    fig, axes = plt.subplots(len(envs), 1, figsize=(max(widths), 3.4 * len(envs)), squeeze=False)
    for ax, env in zip(axes[:, 0], envs):
        space = spaces[env]
        present = sorted({r.method for r in chosen if r.env_id == env}, key=method_key)
        for j, method in enumerate(present):
            rs = sorted((r for r in chosen if r.env_id == env and r.method == method),
                        key=lambda r: r.seed)  # fmt: skip
            us = np.array([space.normalize(space.validate(r.design)) for r in rs])
            shift = (j - (len(present) - 1) / 2) * 0.22
            x = np.arange(space.dim)[None, :] + shift + np.zeros((len(rs), 1))
            ax.plot(x.ravel(), us.ravel(), "o", ms=4, alpha=0.75, color=_color(method),
                    label=f"{method} ({_seeds(len(rs))})")  # fmt: skip
        ax.plot(np.arange(space.dim), space.normalize(space.default), "k_", ms=16, mew=1.5,
                label="default design")  # fmt: skip
        ax.axhline(-1.0, color="0.6", lw=0.6)
        ax.axhline(1.0, color="0.6", lw=0.6)
        ax.set_ylim(-1.15, 1.15)
        ax.set_xticks(range(space.dim), space.names, rotation=30, ha="right", fontsize=8)
        ax.set_ylabel("normalized value\n(-1 low bound, +1 high)", fontsize=8)
        ax.set_title(f"{env}: final designs, one dot per seed", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def learning_curve(run_dir: str) -> tuple[np.ndarray, np.ndarray]:
    """``(steps, returns)``: SB3's ``rollout/ep_rew_mean`` (the mean return of the last 100
    training episodes) against training steps, of a run or a sweep's best trial (thinned, see
    :func:`~baselines.curves.curve`; an exported run's from its ``curve.csv``)."""
    rows = curves.curve(open_run(run_dir))
    steps = np.array([r["timesteps"] for r in rows])
    returns = np.array([r["return"] for r in rows])
    return steps, returns


def plot_learning_curves(
    curves: Mapping[tuple[str, str], Sequence[tuple[np.ndarray, np.ndarray]]],
    path: str | None = None,
    labels: Mapping[str, str] | None = None,
):
    """Learning curves per method, the mean over seeds with the band from the lowest to the
    highest seed, one panel per env.

    Each seed's curve is interpolated onto a common grid of training steps, up to the shortest
    seed's last step (a mean is drawn only where every seed has data).

    Args:
        curves: ``{(env_id, method): [(steps, returns), ...]}``, one pair per seed (see
            :func:`learning_curve`).
        path: Where to save the PNG.
        labels: A legend label per method (default: the method's name).
    """
    plt = _pyplot()
    envs = sorted({env for env, _ in curves})
    if not envs:
        raise ValueError("no learning curves to draw")
    fig, axes = plt.subplots(1, len(envs), figsize=(6.2 * len(envs), 3.8), squeeze=False)
    for ax, env in zip(axes[0], envs):
        methods = sorted((m for e, m in curves if e == env), key=method_key)
        for method in methods:
            seeds = [(s, r) for s, r in curves[(env, method)] if len(s) >= 2]
            if not seeds:
                continue
            end = min(float(s[-1]) for s, _ in seeds)
            start = max(float(s[0]) for s, _ in seeds)
            grid = np.linspace(start, end, CURVE_POINTS) if end > start else np.array([end])
            ys = np.stack([np.interp(grid, s, r) for s, r in seeds])
            label = (labels or {}).get(method, method)
            color = _color(method)
            ax.plot(grid, ys.mean(axis=0), color=color, lw=1.5,
                    label=f"{label} ({_seeds(len(seeds))})")  # fmt: skip
            if len(seeds) > 1:
                ax.fill_between(grid, ys.min(axis=0), ys.max(axis=0), color=color, alpha=0.15)
        ax.set_xlabel("training steps")
        ax.set_ylabel("training episode return\n(mean of the last 100 episodes)")
        ax.set_title(f"{env}: mean over seeds, band from lowest to highest seed", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


#: Points of the common step grid design trends are averaged on.
TREND_POINTS = 400


def design_trend(run_dir: str, space: DesignSpace) -> dict[str, np.ndarray] | None:
    """A co-design run's design distribution over training, normalized to ``space``'s bounds
    (``u = -1`` the lower bound, ``+1`` the upper), or None for a run without one.

    Returns:
        ``steps`` (T,), and ``mean`` and ``std`` (T, dim): the mixture's marginal mean and
        standard deviation of every parameter after each record of the run's history (read
        through :func:`~baselines.curves.design_trend`, an exported run's from its
        ``design_trend.csv``); ``events`` (T,), the records' events.

    Raises:
        ValueError: If the run's parameters are not ``space``'s.
    """
    rows = curves.design_trend(open_run(run_dir))
    if not rows:
        return None
    missing = [n for n in space.names if f"{n}_mean" not in rows[0]]
    if missing:
        raise ValueError(
            f"the design trend of {run_dir} has no parameter(s) {missing}: is it a run of an "
            f"env with the parameters {list(space.names)}?"
        )
    mean = np.array([[r[f"{n}_mean"] for n in space.names] for r in rows], dtype=float)
    std = np.array([[r[f"{n}_std"] for n in space.names] for r in rows], dtype=float)
    half = 0.5 * (np.asarray(space.high) - np.asarray(space.low))
    return {
        "steps": np.array([r["timesteps"] for r in rows], dtype=float),
        "events": np.array([r["event"] for r in rows]),
        "mean": space.normalize(mean),
        "std": std / half,
    }


def _held(grid: np.ndarray, steps: np.ndarray, values: np.ndarray) -> np.ndarray:
    # The distribution holds between records: the value of the last record at or before each
    # point of the grid.
    index = np.clip(np.searchsorted(steps, grid, side="right") - 1, 0, len(steps) - 1)
    return values[index]


def plot_design_trends(
    trends: Mapping[tuple[str, str], Sequence[dict[str, np.ndarray]]],
    spaces: Mapping[str, DesignSpace],
    path: str | None = None,
):
    """The design distribution over training: one row of panels per env, one panel per design
    parameter, normalized to the bounds.

    For every method a thin line per seed (the mixture's mean), a bold line for the mean over
    seeds, and a band of +- the mixture's own standard deviation (the mean over seeds) around
    it: how far the designs travel, whether the seeds agree, and how wide the distribution
    still is. A dashed line marks the default design; the vertical dotted lines, the median step
    of each pruning and of the start of fine-tuning (the design is fixed at the mode after it).

    Args:
        trends: ``{(env_id, method): [trend, ...]}``, one :func:`design_trend` per seed.
        path: Where to save the PNG.
    """
    plt = _pyplot()
    envs = sorted({env for env, _ in trends if trends[(env, _)]})
    if not envs:
        raise ValueError("no design trends to draw")
    cols = min(4, max(spaces[e].dim for e in envs))
    rows_of = {e: -(-spaces[e].dim // cols) for e in envs}
    n_rows = sum(rows_of.values())
    fig, axes = plt.subplots(
        n_rows, cols, figsize=(3.3 * cols, 2.3 * n_rows + 0.6), squeeze=False, sharex=False
    )
    row = 0
    for env in envs:
        space = spaces[env]
        methods = sorted((m for e, m in trends if e == env and trends[(e, m)]), key=method_key)
        end = min(float(t["steps"][-1]) for m in methods for t in trends[(env, m)])
        grid = np.linspace(0.0, end, TREND_POINTS)
        marks: dict[str, list[float]] = defaultdict(list)
        for m in methods:
            for t in trends[(env, m)]:
                for event in ("prune", "finetune"):
                    hits = t["steps"][t["events"] == event]
                    for k, step in enumerate(hits):
                        marks[f"{event}{k}"].append(float(step))
        panels = axes[row : row + rows_of[env]].ravel()
        for i, ax in enumerate(panels):
            if i >= space.dim:
                ax.set_visible(False)
                continue
            for m in methods:
                color = _color(m)
                seeds = trends[(env, m)]
                means = np.stack([_held(grid, t["steps"], t["mean"][:, i]) for t in seeds])
                widths = np.stack([_held(grid, t["steps"], t["std"][:, i]) for t in seeds])
                for t in seeds:
                    ax.plot(t["steps"], t["mean"][:, i], color=color, lw=0.6, alpha=0.35,
                            drawstyle="steps-post")  # fmt: skip
                centre, width = means.mean(axis=0), widths.mean(axis=0)
                ax.plot(grid, centre, color=color, lw=1.8,
                        label=f"{m} ({_seeds(len(seeds))})" if i == 0 else None)  # fmt: skip
                ax.fill_between(grid, centre - width, centre + width, color=color, alpha=0.1)
            ax.axhline(float(space.normalize(space.default)[i]), color="k", ls="--", lw=0.8,
                       label="default design" if i == 0 else None)  # fmt: skip
            for key, steps in marks.items():
                if steps and np.median(steps) <= end:
                    style = "--" if key.startswith("finetune") else ":"
                    ax.axvline(float(np.median(steps)), color="0.45", ls=style, lw=0.7)
            ax.set_ylim(-1.15, 1.15)
            ax.set_xlim(0.0, end)
            ax.set_title(f"{env}: {space.names[i]}", fontsize=8)
            ax.tick_params(labelsize=7)
            ax.xaxis.get_offset_text().set_fontsize(7)
            ax.grid(alpha=0.3)
            if i % cols == 0:
                ax.set_ylabel("normalized value", fontsize=7)
            if i == 0:
                ax.legend(fontsize=6, loc="lower left")
        row += rows_of[env]
    for ax in axes[-1]:
        ax.set_xlabel("training steps", fontsize=7)
    fig.suptitle(
        "The design distribution over training (normalized: -1 lower bound, +1 upper). Thin: each"
        " seed's mixture mean; bold: the mean over seeds, band +- the mixture's std.\nDotted: "
        "the median step of each pruning; dashed (grey): fine-tuning starts, the design is fixed "
        "at the mode.",
        fontsize=8,
    )
    # Keep the top 0.6 inch for the two-line title (tight_layout alone lets the first row's
    # titles run into it).
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.6 / fig.get_figheight()))
    if path is not None:
        fig.savefig(path, dpi=100)
    return fig
