"""One small run of every committed method, reduced to the records it writes.

:func:`records` runs co-design, its ``null`` and ``frozen`` controls, the ``default`` body, a
retrain of the co-design run's final design, random search and Bayesian optimization on the
Hopper at tiny budgets, each through the public API, and returns every record of their
directories that a run computes: ``final.json``, ``config.json``, the design history, the
histograms, the episode log, the learner's ``progress.csv``, a sweep's tables, with the fields
that measure time or name a place left out. ``tests/test_reproduction.py`` checks that they
equal, bit for bit, the ones in ``tests/data/reproduction.json``, written by::

    python -m tests.reproduction --write

on the package versions the file records. A change that means to change what a run computes
writes it anew, and its commit says why. The runs are made in a process of their own, with
numpy's AVX-512 loops off (:data:`NUMPY_CPU`), so that every x86-64 machine computes the same
records.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import sys
from importlib import metadata
from typing import Any

#: The tiny runs' settings: 2 envs of 128-step rollouts, short evaluations.
SETTINGS: dict[str, Any] = {
    "n_envs": 2,
    "n_steps": 128,
    "batch_size": 128,
    "design_batch": 8,
    "prune_designs": 2,
    "histogram_every": 1024,
    "histogram_designs": 2,
    "eval_episodes": 2,
    "stochastic_eval_episodes": 1,
}
ENV_ID = "MorphHopper-v1"
#: Co-design's budget: ten rollouts (warm-up, design phase with a pruning, fine-tuning).
TIMESTEPS = 2560
SEED = 3
#: The packages whose versions the records hold for.
PACKAGES = ("numpy", "torch", "mujoco", "stable-baselines3", "scikit-optimize", "gymnasium")
#: Keys of a record that measure time, name a path, the command line or the commit, or hold the
#: package version.
VOLATILE = {"wall_time_s", "wall_time_before_s", "run_dir", "command", "out", "trial_dir",
            "gym_morph_version", "version", "versions", "created", "host", "python", "code",
            "source"}  # fmt: skip
#: Columns of progress.csv that measure time.
VOLATILE_COLUMNS = ("time/",)
#: numpy's dispatch targets above AVX2, turned off for the runs (numpy reads this when it is
#: imported). Their float64 ``exp`` (at least) rounds differently in the last bit from the
#: AVX2 and scalar loops, so with them on, a machine with AVX-512 writes other records than one
#: without (co-design's mixture, and through it every later step; the GP of Bayesian
#: optimization). Names a machine lacks are ignored.
NUMPY_CPU = {"NPY_DISABLE_CPU_FEATURES": "X86_V4 AVX512_ICL AVX512_SPR"}


def environment() -> dict[str, str]:
    """The versions the records hold for: Python, the machine, the packages."""
    versions = {name: metadata.version(name) for name in PACKAGES}
    return {"python": platform.python_version(), "machine": platform.machine(), **versions}


def _clean(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items() if k not in VOLATILE}
    if isinstance(value, list):
        return [_clean(v) for v in value]
    return value


def _csv(path: str) -> list[dict[str, str]]:
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    return [
        {k: v for k, v in row.items() if not any(k.startswith(p) for p in VOLATILE_COLUMNS)}
        for row in rows
    ]


def _json_lines(path: str) -> list[Any]:
    with open(path) as f:
        return [_clean(json.loads(line)) for line in f if line.strip()]


def directory_records(path: str) -> dict[str, Any]:
    """Every record file under ``path`` (recursively; checkpoints and event files aside), by
    its path relative to ``path``."""
    out: dict[str, Any] = {}
    for root, dirs, files in os.walk(path):
        dirs[:] = sorted(d for d in dirs if d != "checkpoint")
        for name in sorted(files):
            full = os.path.join(root, name)
            rel = os.path.relpath(full, path)
            if name.endswith(".json"):
                with open(full) as f:
                    out[rel] = _clean(json.load(f))
            elif name.endswith(".jsonl"):
                out[rel] = _json_lines(full)
            elif name.endswith(".csv"):
                out[rel] = _csv(full)
    return out


def records(root: str) -> dict[str, dict[str, Any]]:
    """Run every method under ``root``; its records by run name."""
    import torch

    from baselines.sweep import run_baseline
    from baselines.trainer import retrain
    from codesign.training import train

    torch.set_num_threads(1)
    runs: dict[str, str] = {}
    for name, learning in (("codesign", "reinforce"), ("null", "null"), ("frozen", "frozen")):
        runs[name] = os.path.join(root, name)
        train(ENV_ID, TIMESTEPS, seed=SEED, out=runs[name], design_learning=learning,
              torch_threads=1, **SETTINGS)  # fmt: skip
    runs["retrain"] = os.path.join(root, "retrain")
    retrain(runs["codesign"], TIMESTEPS // 4, seed=SEED, out=runs["retrain"], torch_threads=1)
    sweeps = {
        "default": {"timesteps": TIMESTEPS // 4},
        "random": {"timesteps": TIMESTEPS, "design_timesteps": 256, "total_timesteps": 768},
        "bayesopt": {"timesteps": TIMESTEPS, "design_timesteps": 256, "total_timesteps": 1024,
                     "n_initial_points": 2},
    }  # fmt: skip
    for method, budget in sweeps.items():
        runs[method] = os.path.join(root, method)
        run_baseline(method, ENV_ID, seed=SEED, out=runs[method], **budget, **SETTINGS)
    return {name: directory_records(path) for name, path in runs.items()}


def main(argv: list[str]) -> None:
    """``--write``: write ``tests/data/reproduction.json``; ``--out PATH``: write the records to
    PATH; neither: print them."""
    import tempfile

    if "numpy" in sys.modules:  # too late to turn its AVX-512 loops off
        raise RuntimeError("run this as `python -m tests.reproduction`, before numpy is imported")
    os.environ.update(NUMPY_CPU)
    path = os.path.join(os.path.dirname(__file__), "data", "reproduction.json")
    if "--out" in argv:
        path = argv[argv.index("--out") + 1]
    with tempfile.TemporaryDirectory() as root:
        data = {"environment": environment(), "runs": records(root)}
    if "--write" in argv or "--out" in argv:
        with open(path, "w") as f:
            json.dump(data, f, indent=1, sort_keys=True)
            f.write("\n")
        print(f"wrote {path}")
    else:
        json.dump(data, sys.stdout, indent=1, sort_keys=True)


if __name__ == "__main__":
    main(sys.argv[1:])
