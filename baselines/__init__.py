"""The paper's baselines: the default design, random sampling, Bayesian optimization.

Each trains PPO on fixed designs with the co-design method's presets, policy and evaluation
protocol (imported from ``codesign``), on local processes or a Ray cluster::

    from baselines import run_baseline
    final = run_baseline("random", "MorphHopper-v0", timesteps=2_000_000, seed=0, out="runs/rnd")
"""

from baselines.compare import load_runs, markdown_table, plot
from baselines.executors import LocalExecutor, RayExecutor, make_executor
from baselines.sweep import RANDOM_BUDGET_FACTOR, Sweep, ppo_trial, run_baseline
from baselines.trainer import train_fixed_design

__all__ = [
    "LocalExecutor",
    "RANDOM_BUDGET_FACTOR",
    "RayExecutor",
    "Sweep",
    "load_runs",
    "make_executor",
    "markdown_table",
    "plot",
    "ppo_trial",
    "run_baseline",
    "train_fixed_design",
]
