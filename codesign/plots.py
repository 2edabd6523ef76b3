"""Pictures of a co-design run, drawn from its run directory alone (the paper's Fig. 4).

Every function takes a run directory, returns a matplotlib figure, and saves it as a PNG when
given a path; none needs the training process. The files are read through
:class:`~codesign.rundir.RunDir`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from codesign.rundir import DESIGN_HISTORY, HISTOGRAMS, RunDir


def _pyplot():
    # Imported late: matplotlib picks a headless backend by itself when there is no display,
    # and a notebook's inline one inside Jupyter.
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | None):
    if path is not None:
        fig.savefig(path, dpi=110)
    return fig


def plot_reward_histograms(run_dir: str, path: str | None = None, bins: int = 30):
    """The reward-histogram evolution: at each recorded point, the histogram of the episode
    returns of designs drawn from the distribution, over training time (Fig. 4, top).

    Columns are training steps, rows are returns, and the shade is the fraction of the designs.
    """
    plt = _pyplot()
    records = RunDir(run_dir).records(HISTOGRAMS)
    if not records:
        raise ValueError(f"{run_dir}/{HISTOGRAMS} is empty: the run recorded no histograms")
    returns = [np.asarray(r["returns"], dtype=float) for r in records]
    steps = np.array([r["timesteps"] for r in records], dtype=float)
    lo = min(float(r.min()) for r in returns)
    hi = max(float(r.max()) for r in returns)
    if hi <= lo:
        hi = lo + 1.0
    edges = np.linspace(lo, hi, bins + 1)
    density = np.stack([np.histogram(r, bins=edges)[0] / max(1, len(r)) for r in returns], axis=1)
    fig, ax = plt.subplots(figsize=(7, 3.6))
    if len(steps) > 1:
        half = np.diff(steps).min() / 2 if len(steps) > 1 else 1.0
        extent = (steps[0] - half, steps[-1] + half, lo, hi)
    else:
        extent = (steps[0] - 0.5, steps[0] + 0.5, lo, hi)
    image = ax.imshow(density, origin="lower", aspect="auto", extent=extent, cmap="viridis")
    ax.plot(steps, [float(np.mean(r)) for r in returns], "w.-", lw=1, label="mean")
    ax.set_xlabel("training steps")
    ax.set_ylabel("episode return")
    ax.set_title(
        f"Reward histograms of designs drawn from the distribution ({len(returns[0])} each)"
    )
    ax.legend(loc="upper left", fontsize=8)
    fig.colorbar(image, ax=ax, label="fraction of designs")
    fig.tight_layout()
    return _save(fig, path)


def plot_design_evolution(run_dir: str, path: str | None = None, names: list[str] | None = None):
    """Every design parameter over training, in physical units: the mean and +- one std of each
    component while it is alive, pruning events marked (Fig. 4, bottom).

    Args:
        run_dir: A co-design run directory.
        path: Where to save the PNG.
        names: Parameters to draw (default: all).
    """
    plt = _pyplot()
    run = RunDir(run_dir)
    history = run.records(DESIGN_HISTORY)
    space = run.config()["design_space"]
    all_names = space["names"]
    names = names or all_names
    unknown = [n for n in names if n not in all_names]
    if unknown:
        raise ValueError(f"unknown design parameter(s) {unknown}; valid names: {all_names}")
    steps = np.array([h["timesteps"] for h in history], dtype=float)
    means = np.array([h["means"] for h in history])  # (T, K, d)
    stds = np.array([h["stds"] for h in history])
    alive = np.array([h["alive"] for h in history])  # (T, K)
    prunes = [h["timesteps"] for h in history if h["event"] == "prune"]
    finetune = [h["timesteps"] for h in history if h["event"] == "finetune"]
    cols = 2 if len(names) > 1 else 1
    rows = -(-len(names) // cols)
    fig, axes = plt.subplots(
        rows, cols, figsize=(6.5 * cols, 2.2 * rows), squeeze=False, sharex=True
    )
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for ax, name in zip(axes.flat, names):
        i = all_names.index(name)
        for k in range(means.shape[1]):
            live = alive[:, k]
            if not live.any():
                continue
            color = colors[k % len(colors)]
            m = np.where(live, means[:, k, i], np.nan)
            s = np.where(live, stds[:, k, i], np.nan)
            ax.plot(steps, m, color=color, lw=1.2, label=f"component {k}")
            ax.fill_between(steps, m - s, m + s, color=color, alpha=0.15)
        for t in prunes:
            ax.axvline(t, color="k", ls=":", lw=0.8)
        for t in finetune:
            ax.axvline(t, color="r", ls="--", lw=0.8)
        ax.axhline(space["low"][i], color="0.6", lw=0.6)
        ax.axhline(space["high"][i], color="0.6", lw=0.6)
        ax.set_ylabel(f"{name} (m)", fontsize=8)
    for ax in axes.flat[len(names) :]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("training steps")
    fig.suptitle(
        "Design distribution: mean +- std per component (dotted: pruning, dashed: fine-tuning)",
        fontsize=9,
    )
    fig.tight_layout()
    return _save(fig, path)


def plot_learning_curve(run_dir: str, path: str | None = None):
    """Mean training-episode return (SB3's ``rollout/ep_rew_mean``) against training steps."""
    plt = _pyplot()
    run = RunDir(run_dir)
    rows = [r for r in run.progress() if r.get("rollout/ep_rew_mean")]
    if not rows:
        raise ValueError(f"{run_dir} has no episode returns in its progress.csv yet")
    steps = [float(r["time/total_timesteps"]) for r in rows]
    returns = [float(r["rollout/ep_rew_mean"]) for r in rows]
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(steps, returns)
    ax.set_xlabel("training steps")
    ax.set_ylabel("episode return (last 100 episodes)")
    ax.set_title(f"Learning curve: {run.config()['env_id']}")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return _save(fig, path)


def run_summary(run_dir: str) -> dict[str, Any]:
    """The run's ``final.json`` (if finished) with its id and budget, for a notebook's header."""
    run = RunDir(run_dir)
    config = run.config()
    summary = {
        "env_id": config["env_id"],
        "seed": config["seed"],
        "total_timesteps": config["total_timesteps"],
    }
    if run.is_finished:
        summary.update(run.final().to_dict())
    return summary
