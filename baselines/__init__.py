"""The paper's baselines: the default design, random sampling, Bayesian optimization.

Each trains the learner (PPO, or any of ``codesign.LEARNERS``) on fixed designs with the
co-design method's presets, policy and evaluation protocol (imported from ``codesign``), on
local processes or a Ray cluster::

    from baselines import run_baseline
    final = run_baseline("random", "MorphHopper-v1", timesteps=2_000_000, seed=0, out="runs/rnd")

Also: :func:`retrain` (the learner from scratch on the design another run found), comparisons
of runs (:mod:`baselines.compare`, :mod:`baselines.plots`) and studies (many runs from a TOML
spec, :mod:`baselines.spec`, :mod:`baselines.study`, their report, :mod:`baselines.report`, and
its export, :mod:`baselines.studyexport`). Every method is a record of one registry
(:mod:`baselines.methods`); a search is a :class:`~baselines.search.Search`.
"""

from baselines.compare import load_runs, markdown_table
from baselines.executors import (
    ClusterLostError,
    LocalExecutor,
    RayExecutor,
    SerialExecutor,
    make_executor,
)
from baselines.methods import METHODS, Method, get_method, register_method
from baselines.plots import plot
from baselines.report import write_report
from baselines.search import Search
from baselines.spec import SpecError, StudySpec, load_spec, parse_spec
from baselines.study import run_study
from baselines.studyexport import export
from baselines.sweep import RANDOM_BUDGET_FACTOR, Sweep, run_baseline, train_trial
from baselines.trainer import retrain, train_fixed_design

__all__ = [
    "ClusterLostError",
    "LocalExecutor",
    "METHODS",
    "Method",
    "RANDOM_BUDGET_FACTOR",
    "RayExecutor",
    "Search",
    "SerialExecutor",
    "SpecError",
    "StudySpec",
    "Sweep",
    "export",
    "get_method",
    "load_runs",
    "load_spec",
    "make_executor",
    "markdown_table",
    "parse_spec",
    "plot",
    "register_method",
    "retrain",
    "run_baseline",
    "run_study",
    "train_fixed_design",
    "train_trial",
    "write_report",
]
