"""A run's curves over training, as a study's report draws them and its export keeps them.

Two curves, each read from a run's logs, or from the thinned file an exported study keeps in
their place (an export keeps no logs):

- the learning curve (:func:`curve`): SB3's mean return and length of the last 100 training
  episodes against steps, from ``progress.csv`` (a sweep's, its best trial's), kept as
  ``curve.csv`` (:data:`CURVE`, at most :data:`CURVE_POINTS` rows);
- the design distribution (:func:`design_trend`): a co-design run's mixture marginals after
  each record of ``design_history.jsonl``, kept as ``design_trend.csv`` (:data:`DESIGN_TREND`).

:func:`write_curve` and :func:`write_design_trend` write the kept files
(:func:`baselines.studyexport.export`).
"""

from __future__ import annotations

import csv
from typing import Any

from codesign.distribution import mixture_marginals
from codesign.rundir import DESIGN_HISTORY, RunDir

#: A run's learning curve, thinned, as an exported study keeps it (progress.csv is not kept).
CURVE = "curve.csv"
#: Rows of ``curve.csv`` at most: evenly spaced in training steps.
CURVE_POINTS = 200
#: A co-design run's design distribution over training, as an exported study keeps it
#: (``design_history.jsonl`` is not kept): a row per record of the history.
DESIGN_TREND = "design_trend.csv"


def curve(run: RunDir) -> list[dict[str, float]]:
    """The learning curve of ``run``: ``timesteps``, ``return`` and ``length`` (SB3's mean
    return and length of the last 100 training episodes, ``rollout/ep_rew_mean`` and
    ``ep_len_mean``), at most :data:`CURVE_POINTS` rows evenly spaced in steps, and the last;
    read from ``curve.csv`` where the progress logs are gone (an exported run). A sweep's
    (:class:`~baselines.sweepdir.SweepDir`) is its best trial's."""
    rows = [r for r in run.training_progress() if r.get("rollout/ep_rew_mean")]
    if not rows:
        if not run.has(CURVE):
            return []
        with open(run.file(CURVE), newline="", encoding="utf-8") as f:
            return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(f)]
    steps = [float(r["time/total_timesteps"]) for r in rows]
    keep, mark = [], 0.0
    for i, step in enumerate(steps):
        if step >= mark or i == len(steps) - 1:
            keep.append(i)
            mark = step + steps[-1] / CURVE_POINTS
    return [
        {
            "timesteps": steps[i],
            "return": float(rows[i]["rollout/ep_rew_mean"]),
            "length": float(rows[i].get("rollout/ep_len_mean") or "nan"),
        }
        for i in keep
    ]


def write_curve(run: RunDir, path: str) -> bool:
    """Write :func:`curve` of ``run`` to ``path`` as CSV; False (nothing written) if there is
    none."""
    rows = curve(run)
    if not rows:
        return False
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=["timesteps", "return", "length"])
        writer.writeheader()
        writer.writerows({k: repr(v) for k, v in r.items()} for r in rows)
    return True


def design_trend(run: RunDir) -> list[dict[str, Any]]:
    """The design distribution of ``run`` over training, a row per record of
    ``design_history.jsonl``: ``timesteps``, ``event`` (init, design, update, prune, finetune,
    ...), ``alive`` (the number of alive components) and, for every design parameter ``NAME``
    in physical units, ``NAME_mean`` and ``NAME_std`` (the mixture's marginal over its alive
    components: see :func:`~codesign.distribution.mixture_marginals`) and ``NAME_mode`` (the
    design the run would fix now). Read from ``design_trend.csv`` where the history is gone (an
    exported run); empty for a run with neither (not a co-design run).

    Raises:
        RunDirError: If the history is damaged, or the run has a history but no config.json
            (which names the parameters).
    """
    if not run.has(DESIGN_HISTORY):
        if not run.has(DESIGN_TREND):
            return []
        with open(run.file(DESIGN_TREND), newline="", encoding="utf-8") as f:
            return [
                {k: v if k == "event" else float(v) for k, v in r.items()}
                for r in csv.DictReader(f)
            ]
    names = run.config()["design_space"]["names"]
    rows: list[dict[str, Any]] = []
    for record in run.records(DESIGN_HISTORY):
        # A run of an older version, resumed from a checkpoint, recorded again what it had
        # recorded after that checkpoint (now the callback drops those records when it
        # resumes): from where the steps go back, the later records replace the earlier.
        if rows and rows[-1]["timesteps"] > record["timesteps"]:
            while rows and rows[-1]["timesteps"] >= record["timesteps"]:
                rows.pop()
        mean, std = mixture_marginals(record["alive"], record["means"], record["stds"])
        row: dict[str, Any] = {
            "timesteps": float(record["timesteps"]),
            "event": record["event"],
            "alive": float(sum(record["alive"])),
        }
        for i, name in enumerate(names):
            row[f"{name}_mean"] = float(mean[i])
            row[f"{name}_std"] = float(std[i])
            row[f"{name}_mode"] = float(record["mode"][i])
        rows.append(row)
    return rows


def write_design_trend(run: RunDir, path: str) -> bool:
    """Write :func:`design_trend` of ``run`` to ``path`` as CSV; False (nothing written) if
    there is none."""
    rows = design_trend(run)
    if not rows:
        return False
    with open(path, "w", newline="", encoding="utf-8") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(
            {k: v if isinstance(v, str) else repr(v) for k, v in r.items()} for r in rows
        )
    return True
