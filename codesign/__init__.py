"""codesign: joint optimization of a robot's design and its control policy.

The method of Schaff et al., *Jointly Learning to Construct and Control Agents using Deep
Reinforcement Learning* (ICRA 2019), as a Stable-Baselines3 callback around PPO or any other SB3
or sb3-contrib learner::

    import codesign
    result = codesign.train("MorphHopper-v0", total_timesteps=2_000_000, seed=0, out="runs/hop")
    result.design, result.return_mean
    codesign.train("MorphHopper-v0", 300_000, algo="tqc", out="runs/hop-tqc")

One module per concept:

- :mod:`codesign.distribution`: the design mixture, its REINFORCE-Adam optimizer, and the
  sampler the training envs draw bodies from;
- :mod:`codesign.callback`: the co-design optimizer as an SB3 callback;
- :mod:`codesign.presets`: every hyperparameter (learners, presets, schedule) and
  ``resolve_settings``;
- :mod:`codesign.evaluation`: the evaluation protocol, its constants and episode runner;
- :mod:`codesign.rundir`: run and sweep directories, and the result record of every method;
- :mod:`codesign.training`: ``train`` and ``build_model``;
- :mod:`codesign.envs`: training env factories and design-aware observation normalization;
- :mod:`codesign.plots`, :mod:`codesign.render`, :mod:`codesign.cli`: pictures, gaits, command.
"""

from codesign.callback import CoDesignCallback
from codesign.distribution import Adam, AdamConfig, DesignDistribution, MixtureSampler
from codesign.evaluation import (
    EVAL_DETERMINISTIC,
    EVAL_ENVS,
    EVAL_EPISODES,
    EpisodeRunner,
    evaluate,
    evaluate_design,
)
from codesign.presets import (
    LEARNERS,
    PRESETS,
    Preset,
    Schedule,
    get_learner,
    get_preset,
    resolve_settings,
)
from codesign.rundir import RunDir, RunDirError, RunResult
from codesign.training import build_model, train

__all__ = [
    "Adam",
    "AdamConfig",
    "CoDesignCallback",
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
    "get_learner",
    "get_preset",
    "resolve_settings",
    "train",
]
