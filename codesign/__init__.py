"""codesign: joint optimization of a robot's design and its control policy.

The method of Schaff et al., *Jointly Learning to Construct and Control Agents using Deep
Reinforcement Learning* (ICRA 2019), as a Stable-Baselines3 callback around PPO or any other SB3
or sb3-contrib learner::

    import codesign
    result = codesign.train("MorphHopper-v1", total_timesteps=2_000_000, seed=0, out="runs/hop")
    result.design, result.return_mean
    codesign.train("MorphHopper-v1", 300_000, algo="tqc", out="runs/hop-tqc")

One module per concept:

- :mod:`codesign.distribution`: the design mixture, its REINFORCE-Adam optimizer, and the
  sampler the training envs draw bodies from;
- :mod:`codesign.design_learner`: what a design learner answers (a Protocol), and the registry
  of them; :mod:`codesign.mixture_learner` (the paper's mixture and its controls),
  :mod:`codesign.fixed_design` (one body), :mod:`codesign.examples.cem` (a plugin's example);
- :mod:`codesign.callback`: the SB3 callback that drives a design learner, composing
  :mod:`codesign.clock` (the schedule's phases), :mod:`codesign.pruning` and
  :mod:`codesign.histograms`;
- :mod:`codesign.learners`: the SB3 and sb3-contrib learners a run can use;
- :mod:`codesign.presets`: every hyperparameter (presets, schedule) and ``resolve_settings``;
- :mod:`codesign.evaluation`: the evaluation protocol, its constants and episode runner;
- :mod:`codesign.reevaluation`: a finished run scored again (``codesign eval``);
- :mod:`codesign.rundir`, :mod:`codesign.record`, :mod:`codesign.config`,
  :mod:`codesign.checkpoint`, :mod:`codesign.episodes`: a run directory, its result record,
  its ``config.json``, its checkpoints, its log of training episodes;
- :mod:`codesign.lifecycle`: one run's lifecycle, shared with fixed-design training;
- :mod:`codesign.training`: ``train``;
- :mod:`codesign.envs`: training env factories and design-aware observation normalization;
- :mod:`codesign.toy`: a toy design env with a known best design, for tests and benchmarks;
- :mod:`codesign.plots`, :mod:`codesign.render`, :mod:`codesign.cli`: pictures, gaits, command.
"""

from codesign.callback import CoDesignCallback, DesignCallback
from codesign.design_learner import (
    DESIGN_LEARNERS,
    BaseDesignLearner,
    DesignLearner,
    DesignLearnerEntry,
    get_design_learner,
    register_design_learner,
)
from codesign.distribution import Adam, AdamConfig, DesignDistribution, MixtureSampler
from codesign.evaluation import (
    EVAL_DETERMINISTIC,
    EVAL_ENVS,
    EVAL_EPISODES,
    EpisodeRunner,
    evaluate_design,
)
from codesign.learners import LEARNERS, get_learner
from codesign.lifecycle import build_model
from codesign.presets import PRESETS, Preset, Schedule, get_preset, resolve_settings
from codesign.record import RunResult
from codesign.reevaluation import evaluate
from codesign.rundir import RunDir, RunDirError
from codesign.training import train

__all__ = [
    "Adam",
    "AdamConfig",
    "BaseDesignLearner",
    "CoDesignCallback",
    "DESIGN_LEARNERS",
    "DesignCallback",
    "DesignLearner",
    "DesignLearnerEntry",
    "DesignDistribution",
    "EVAL_DETERMINISTIC",
    "EVAL_ENVS",
    "EVAL_EPISODES",
    "EpisodeRunner",
    "LEARNERS",
    "MixtureSampler",
    "PRESETS",
    "Preset",
    "RunDir",
    "RunDirError",
    "RunResult",
    "Schedule",
    "build_model",
    "evaluate",
    "evaluate_design",
    "get_design_learner",
    "get_learner",
    "get_preset",
    "register_design_learner",
    "resolve_settings",
    "train",
]
