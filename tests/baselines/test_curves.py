"""A run's curves over training (:mod:`baselines.curves`): the learning curve and the design
distribution, thinned, read from the logs or from the files an exported study keeps."""

import json
import os

import numpy as np
import pytest

from baselines.curves import (
    CURVE,
    CURVE_POINTS,
    DESIGN_TREND,
    curve,
    design_trend,
    write_curve,
    write_design_trend,
)
from codesign.rundir import DESIGN_HISTORY, RunDir


def test_the_learning_curve_is_thinned_and_kept_where_the_logs_are_gone(tmp_path):
    run = RunDir(tmp_path / "run")
    os.makedirs(run.path)
    with open(run.file("progress.csv"), "w") as f:
        f.write("time/total_timesteps,rollout/ep_rew_mean,rollout/ep_len_mean,train/loss\n")
        f.write("2048,,,0.5\n")  # a row before any episode ended
        for i in range(1, 1001):
            f.write(f"{2048 * i},{i / 10},{i % 50},0.1\n")
    rows = curve(run)
    assert CURVE_POINTS <= len(rows) <= CURVE_POINTS + 1
    steps = [r["timesteps"] for r in rows]
    assert steps[0] == 2048 and steps[-1] == 2048 * 1000 and steps == sorted(steps)
    assert max(np.diff(steps)) <= 2 * 2048 * 1000 / CURVE_POINTS
    assert rows[-1] == {"timesteps": 2048000.0, "return": 100.0, "length": 0.0}
    # An exported copy keeps curve.csv alone, and reads the same curve from it.
    kept = RunDir(tmp_path / "kept")
    os.makedirs(kept.path)
    assert write_curve(run, kept.file(CURVE)) and curve(kept) == rows
    assert not write_curve(RunDir(tmp_path / "empty"), str(tmp_path / "none.csv"))


def _history(alive, means, stds, steps, event):
    return {"timesteps": steps, "event": event, "alive": alive, "means": means, "stds": stds,
            "mode": means[0]}  # fmt: skip


def test_the_design_trend_is_the_history_s_marginals_and_kept_where_the_history_is_gone(tmp_path):
    run = RunDir(tmp_path / "run")
    os.makedirs(run.path)
    with open(run.file("config.json"), "w") as f:
        json.dump({"design_space": {"names": ["a", "b"]}}, f)
    history = [
        _history([True, True], [[0.1, 0.2], [0.3, 0.2]], [[0.1, 0.1]] * 2, 0, "init"),
        _history([True, True], [[0.2, 0.2], [0.4, 0.2]], [[0.1, 0.1]] * 2, 100, "update"),
        _history([True, True], [[0.9, 0.9], [0.9, 0.9]], [[0.1, 0.1]] * 2, 200, "update"),
        _history([True, True], [[0.9, 0.9], [0.9, 0.9]], [[0.1, 0.1]] * 2, 300, "update"),
        # An older version, killed after 300 and resumed from a checkpoint at 150, recorded
        # 200 and 300 again: the later records replace the earlier.
        _history([True, True], [[0.25, 0.2], [0.45, 0.2]], [[0.1, 0.1]] * 2, 200, "update"),
        # Two prunings of one step (a short budget) are not a repeat.
        _history([False, True], [[0.25, 0.2], [0.45, 0.2]], [[0.1, 0.1]] * 2, 250, "prune"),
        _history([False, True], [[0.25, 0.2], [0.45, 0.2]], [[0.1, 0.1]] * 2, 250, "prune"),
    ]
    for record in history:
        run.append(DESIGN_HISTORY, record)
    rows = design_trend(run)
    assert [(r["timesteps"], r["event"], r["alive"]) for r in rows] == [
        (0.0, "init", 2.0), (100.0, "update", 2.0), (200.0, "update", 2.0),
        (250.0, "prune", 1.0), (250.0, "prune", 1.0),
    ]  # fmt: skip
    assert rows[2]["a_mean"] == pytest.approx(0.35) and rows[2]["a_mode"] == 0.25
    assert rows[2]["a_std"] == pytest.approx(np.sqrt(0.01 + 0.01)) and rows[2]["b_std"] == 0.1
    assert rows[3]["a_mean"] == 0.45 and rows[3]["a_std"] == pytest.approx(0.1)  # the alive one
    # An exported copy keeps design_trend.csv alone, and reads the same rows from it.
    kept = RunDir(tmp_path / "kept")
    os.makedirs(kept.path)
    assert write_design_trend(run, kept.file(DESIGN_TREND)) and design_trend(kept) == rows
    assert design_trend(RunDir(tmp_path / "empty")) == []
    assert not write_design_trend(RunDir(tmp_path / "empty"), str(tmp_path / "none.csv"))
