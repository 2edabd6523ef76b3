"""Cheap synthetic trials that go through the same sweep code path as real PPO trials."""

from __future__ import annotations

import json
import os

import numpy as np

from gym_morph import DesignSpace

SPACE = DesignSpace(("a", "b"), [0.5, 0.5], [0.0, 0.0], [1.0, 1.0])
U_BEST = np.array([0.3, -0.6])


def record(spec, value):
    return {
        "env_id": spec["env_id"],
        "method": spec["method"],
        "seed": spec["seed"],
        "design": spec["design"] or SPACE.as_dict(SPACE.default),
        "return_mean": float(value),
        "return_std": 0.0,
        "eval_episodes": 1,
        "timesteps_train": spec["timesteps"],
        "timesteps_eval": 10,
        "wall_time_s": 0.0,
        "trial": spec["trial"],
        "u": spec["u"],
    }


def quadratic(u):
    """100 - 100 |u - U_BEST|^2: the best design is U_BEST."""
    u = np.zeros(2) if u is None else np.asarray(u)
    return 100.0 - 100.0 * float(np.sum((u - U_BEST) ** 2))


def quadratic_trial(spec):
    """Return :func:`quadratic` of the trial's design."""
    return record(spec, quadratic(spec["u"]))


#: What the synthetic re-evaluation takes off a trial's score (a winner's curse, made visible).
REEVALUATION_GAP = 7.0


def reevaluation(spec):
    """The re-evaluation of a synthetic trial: its score less :data:`REEVALUATION_GAP`, from the
    record the trial left (the real one loads the trial's policy)."""
    with open(os.path.join(spec["trial_dir"], "final.json")) as f:
        trial = json.load(f)
    return {
        "return_mean": trial["return_mean"] - REEVALUATION_GAP,
        "return_std": 1.0,
        "stochastic_return_mean": trial["return_mean"] - 2 * REEVALUATION_GAP,
        "stochastic_return_std": 2.0,
        "timesteps_eval": 5,
        "eval_episodes": 3,
    }


def flaky_trial(spec):
    """quadratic_trial, except that trial t002 raises."""
    if spec["trial"] == "t002":
        raise RuntimeError("simulated crash in trial t002")
    return quadratic_trial(spec)


def counting_trial(spec):
    """quadratic_trial that leaves a mark per run, so tests can count how often trials ran."""
    marks = os.path.join(os.path.dirname(os.path.dirname(spec["out"])), "marks")
    os.makedirs(marks, exist_ok=True)
    with open(os.path.join(marks, spec["trial"]), "a") as f:
        f.write("ran\n")
    return quadratic_trial(spec)
