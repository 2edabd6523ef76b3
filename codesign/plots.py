"""Pictures of a co-design run, drawn from its run directory alone (the paper's Fig. 4).

Every ``plot_*`` function takes a run directory, returns a matplotlib figure, and saves it as a
PNG when given a path; none needs the training process. The files are read through
:class:`~codesign.rundir.RunDir` and :mod:`codesign.episodes`.

For the analysis notebook, :func:`describe` says in words what a run holds and lacks, and
:func:`show` draws a figure or, when the run lacks what it needs, returns a :class:`Note` that
says so: the notebook then runs top to bottom on every run.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from codesign.episodes import NO_COMPONENT, has_episodes, read_episodes
from codesign.rundir import (
    CHECKPOINT,
    DESIGN_EVOLUTION,
    DESIGN_HISTORY,
    EPISODES,
    FINAL,
    HISTOGRAMS,
    PROGRESS,
    RunDir,
    RunDirError,
)

#: Where the reward histograms come from: evaluation episodes of designs drawn for them
#: (``histograms.jsonl``), or the training episodes (``episodes.csv``).
EVALUATION, TRAINING = "evaluation", "training"


class Note:
    """Words about a run, in markdown: a notebook shows them as such, ``str()`` gives them.

    Args:
        text: The markdown.
    """

    def __init__(self, text: str) -> None:
        self.text = text

    def __str__(self) -> str:
        return self.text

    def __repr__(self) -> str:
        return f"Note({self.text!r})"

    def _repr_markdown_(self) -> str:
        return self.text


class Picture:
    """A PNG file that a notebook shows as the picture it is (``str()`` gives its path).

    Args:
        path: The PNG.
    """

    def __init__(self, path: str) -> None:
        self.path = path

    def __str__(self) -> str:
        return self.path

    def __repr__(self) -> str:
        return f"Picture({self.path!r})"

    def _repr_png_(self) -> bytes:
        with open(self.path, "rb") as f:
            return f.read()


def _pyplot():
    # Imported late: matplotlib picks a headless backend by itself when there is no display,
    # and a notebook's inline one inside Jupyter.
    import matplotlib.pyplot as plt

    return plt


def _save(fig, path: str | None):
    if path is not None:
        fig.savefig(path, dpi=110)
    # Closed, so that a notebook shows the returned figure once (pyplot's inline backend would
    # show an open one a second time) and a loop of plots keeps no figures alive; a closed
    # figure still saves and displays.
    _pyplot().close(fig)
    return fig


def _histograms(run: RunDir) -> list[dict[str, Any]]:
    return run.records(HISTOGRAMS) if run.has(HISTOGRAMS) else []


def _eval_deterministic(run: RunDir) -> bool:
    # Directories of gym-morph 0.1.0 have no such setting: they evaluated deterministically.
    return bool(run.config()["preset"].get("eval_deterministic", True))


def histogram_source(run_dir: str) -> str | None:
    """Where the run's reward histograms come from: :data:`EVALUATION` when it recorded
    evaluation histograms, else :data:`TRAINING` when it logged training episodes, else None."""
    run = RunDir(run_dir)
    if _histograms(run):
        return EVALUATION
    if has_episodes(run):
        return TRAINING
    return None


def plot_reward_histograms(
    run_dir: str,
    path: str | None = None,
    bins: int = 30,
    source: str | None = None,
    time_bins: int = 40,
):
    """The reward-histogram evolution: over training time, the histogram of the returns of the
    designs drawn from the distribution (Fig. 4, top).

    Columns are training steps, rows are returns, and the shade is the fraction of the
    episodes. By default the histograms are the run's evaluation histograms
    (``histograms.jsonl``: designs drawn for them, one episode each, the protocol's action
    mode); a run without them (the ``default`` preset records none) gets the training episodes
    of ``episodes.csv`` instead, binned by step and labelled as such (their actions are
    sampled from the policy, and each design is run once).

    Args:
        run_dir: A co-design run directory.
        path: Where to save the PNG.
        bins: Return bins.
        source: :data:`EVALUATION` or :data:`TRAINING` to choose; None takes the first there.
        time_bins: Step bins of the training episodes.

    Raises:
        RunDirError: If the run holds neither (or not the one asked for).
    """
    source = source or histogram_source(run_dir)
    if source == EVALUATION:
        return _evaluation_histograms(run_dir, path, bins)
    if source == TRAINING:
        return _training_histograms(run_dir, path, bins, time_bins)
    if source is not None:
        raise ValueError(f"source={source!r}; choose {EVALUATION!r}, {TRAINING!r} or None")
    raise RunDirError(
        f"{run_dir} has no {HISTOGRAMS} and no {EPISODES}: the run recorded neither reward "
        "histograms (the preset's histogram_every is 0) nor its training episodes; train with "
        "--histogram-every N to record histograms"
    )


def _evaluation_histograms(run_dir: str, path: str | None, bins: int):
    plt = _pyplot()
    run = RunDir(run_dir)
    records = _histograms(run)
    if not records:
        raise RunDirError(f"{run_dir} has no {HISTOGRAMS} records: the run recorded none")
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
    mode = "deterministic" if _eval_deterministic(run) else "sampled"
    ax.set_title(
        f"Reward histograms of designs drawn from the distribution ({len(returns[0])} each, "
        f"{mode} actions)",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=8)
    fig.colorbar(image, ax=ax, label="fraction of designs")
    fig.tight_layout()
    return _save(fig, path)


def _training_histograms(run_dir: str, path: str | None, bins: int, time_bins: int):
    plt = _pyplot()
    episodes = read_episodes(run_dir)
    if not len(episodes):
        raise RunDirError(f"{run_dir}/{EPISODES} holds no finished episode yet")
    t, returns = episodes.timestep.astype(float), episodes.returns
    lo, hi = float(returns.min()), float(returns.max())
    if hi <= lo:
        hi = lo + 1.0
    t_end = max(float(t.max()), 1.0)
    t_edges = np.linspace(0.0, t_end, time_bins + 1)
    r_edges = np.linspace(lo, hi, bins + 1)
    which = np.clip(np.searchsorted(t_edges, t, side="left") - 1, 0, time_bins - 1)
    counts = np.bincount(which, minlength=time_bins)
    density = np.full((bins, time_bins), np.nan)
    means = np.full(time_bins, np.nan)
    for k in np.flatnonzero(counts):
        r = returns[which == k]
        density[:, k] = np.histogram(r, bins=r_edges)[0] / len(r)
        means[k] = r.mean()
    fig, ax = plt.subplots(figsize=(7, 3.6))
    image = ax.imshow(
        np.ma.masked_invalid(density),
        origin="lower",
        aspect="auto",
        extent=(0.0, t_end, lo, hi),
        cmap="viridis",
    )
    centres = 0.5 * (t_edges[:-1] + t_edges[1:])
    ax.plot(centres, means, "w.-", lw=1, label="mean")
    fixed = t[episodes.component == NO_COMPONENT]
    if len(fixed):
        ax.axvline(fixed.min(), color="r", ls="--", lw=0.8, label="fine-tuning (mode design)")
    ax.set_xlabel("training steps")
    ax.set_ylabel("episode return")
    ax.set_title(
        f"Reward histograms of training episodes (sampled actions): {len(episodes):,} "
        f"episodes, {t_end / time_bins:,.0f} steps a column",
        fontsize=9,
    )
    ax.legend(loc="upper left", fontsize=8)
    fig.colorbar(image, ax=ax, label="fraction of the column's episodes")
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


def design_evolution(run_dir: str, path: str | None = None) -> str:
    """Write the design-evolution plot (:func:`plot_design_evolution`) and return its path.

    Args:
        run_dir: A co-design run directory.
        path: The PNG (default: ``design_evolution.png`` in the run directory).
    """
    path = path if path is not None else RunDir(run_dir).file(DESIGN_EVOLUTION)
    plot_design_evolution(run_dir, path)
    return path


#: The figures :func:`show` draws, by name.
FIGURES = ("reward_histograms", "design_evolution", "learning_curve")


def _has_curve(run: RunDir) -> bool:
    return any(r.get("rollout/ep_rew_mean") for r in run.progress())


def missing(run_dir: str, figure: str) -> str | None:
    """Why the run cannot draw ``figure`` (one of :data:`FIGURES`, or ``"gait"``: the final
    design under the final policy, :mod:`codesign.render`), in words; None if it can."""
    run = RunDir(run_dir)
    if figure == "reward_histograms":
        if histogram_source(run_dir) is None:
            return (
                f"No reward histograms: the run recorded no evaluation histograms "
                f"(`{HISTOGRAMS}`: the preset's `histogram_every` is "
                f"{run.config()['preset'].get('histogram_every')}) and no training episodes "
                f"(`{EPISODES}`, which runs of gym-morph before the episode log lack). Train "
                "with `--histogram-every N` to record histograms."
            )
        return None
    if figure == "design_evolution":
        if not run.has(DESIGN_HISTORY):
            return (
                f"No design evolution: the run has no `{DESIGN_HISTORY}` (it is not a "
                "co-design run, or it was stopped before its first record)."
            )
        return None
    if figure == "learning_curve":
        if not _has_curve(run):
            return f"No learning curve: `{PROGRESS}` holds no episode returns yet."
        return None
    if figure == "gait":
        if not run.is_finished:
            return (
                f"No gait: the run has not finished (no `{FINAL}`), and the gait is its final "
                "design's under its final policy; resume the run (`codesign train ... "
                "--resume`) to finish it."
            )
        if not run.has_checkpoint:
            return (
                f"No gait: the run keeps no `{CHECKPOINT}/`, so no policy to run its final "
                "design with."
            )
        return None
    raise ValueError(f"unknown figure {figure!r}; choose one of {(*FIGURES, 'gait')}")


def show(run_dir: str, figure: str):
    """For a notebook: the figure ``figure`` of the run (one of :data:`FIGURES`), or a
    :class:`Note` that says what the run lacks for it.

    Raises:
        ValueError: On an unknown figure name.
    """
    if figure not in FIGURES:
        raise ValueError(f"unknown figure {figure!r}; choose one of {FIGURES}")
    reason = missing(run_dir, figure)
    if reason is not None:
        return Note(reason)
    draw = {
        "reward_histograms": plot_reward_histograms,
        "design_evolution": plot_design_evolution,
        "learning_curve": plot_learning_curve,
    }[figure]
    return draw(run_dir)


def describe(run_dir: str) -> Note:
    """What the run is, what it found, and in words what it holds and lacks (a notebook's
    header): reward histograms (evaluation ones, or the training episodes instead), the
    design history, the learning curve, and the gait (which needs the final result and the
    checkpoint's policy).

    Raises:
        RunDirError: If ``run_dir`` is not a run directory.
    """
    run = RunDir(run_dir)
    config = run.config()
    preset = config["preset"]
    lines = [
        f"**{config['env_id']}**, seed {config['seed']}, {int(config['total_timesteps']):,} "
        f"training steps, preset `{preset.get('name', '?')}` ({config.get('method', 'codesign')})",
        "",
    ]
    if run.is_finished:
        final = run.final()
        text = (
            f"Final design: return {final.return_mean:.1f} +- {final.return_std:.1f} over "
            f"{final.eval_episodes} evaluation episodes"
        )
        if final.stochastic_return_mean is not None:
            text += (
                f" ({final.stochastic_return_mean:.1f} +- {final.stochastic_return_std:.1f} "
                "with sampled actions)"
            )
        lines += [text + f", after {final.timesteps_train:,} training steps.", ""]
        lines += ["| parameter | value |", "|---|---|"]
        lines += [f"| `{name}` | {value:.4f} |" for name, value in final.design.items()]
        lines.append("")
    else:
        lines += [
            f"Not finished: no `{FINAL}` (the run is still going, or was stopped; resume it "
            "with `codesign train ... --resume`).",
            "",
        ]
    lines += ["What the run holds:", ""]
    source = histogram_source(run_dir)
    if source == EVALUATION:
        records = _histograms(run)
        mode = "deterministic" if _eval_deterministic(run) else "sampled"
        lines.append(
            f"- Reward histograms: {len(records)} evaluation samples of "
            f"{len(records[0]['returns'])} designs each (`{HISTOGRAMS}`, {mode} actions)."
        )
    elif source == TRAINING:
        episodes = read_episodes(run_dir)
        lines.append(
            f"- Reward histograms: no evaluation histograms (the preset's `histogram_every` is "
            f"{preset.get('histogram_every')}), so they are drawn from the {len(episodes):,} "
            f"training episodes of `{EPISODES}`: sampled actions, each design run once."
        )
    else:
        lines.append("- " + str(missing(run_dir, "reward_histograms")))
    if run.has(DESIGN_HISTORY):
        history = run.records(DESIGN_HISTORY)
        prunes = sum(1 for h in history if h["event"] == "prune")
        lines.append(
            f"- Design evolution: {len(history)} records of the distribution "
            f"(`{DESIGN_HISTORY}`), {prunes} prunings."
        )
    else:
        lines.append("- " + str(missing(run_dir, "design_evolution")))
    if _has_curve(run):
        lines.append(f"- Learning curve: SB3's `{PROGRESS}`.")
    else:
        lines.append("- " + str(missing(run_dir, "learning_curve")))
    gait = missing(run_dir, "gait")
    if gait is None:
        lines.append(f"- Gait: the final design under the final policy (`{CHECKPOINT}/`).")
    else:
        lines.append(f"- {gait}")
    return Note("\n".join(lines))
