"""codesign: joint optimization of a robot's design and its control policy.

The method of Schaff et al., *Jointly Learning to Construct and Control Agents using Deep
Reinforcement Learning* (ICRA 2019), as a Stable-Baselines3 PPO callback::

    import codesign
    result = codesign.train("MorphHopper-v0", total_timesteps=2_000_000, seed=0, out="runs/hop")
    result.design, result.return_mean
"""

from codesign.callback import CoDesignCallback
from codesign.distribution import Adam, AdamConfig, DesignDistribution
from codesign.evaluation import EpisodeRunner, MixtureSampler
from codesign.presets import (
    EVAL_DETERMINISTIC,
    EVAL_EPISODES,
    PRESETS,
    Preset,
    Schedule,
    get_preset,
)
from codesign.runner import CoDesignResult, evaluate, read_progress, train

__all__ = [
    "Adam",
    "AdamConfig",
    "CoDesignCallback",
    "CoDesignResult",
    "DesignDistribution",
    "EVAL_DETERMINISTIC",
    "EVAL_EPISODES",
    "EpisodeRunner",
    "MixtureSampler",
    "PRESETS",
    "Preset",
    "Schedule",
    "evaluate",
    "get_preset",
    "read_progress",
    "train",
]
