"""The toy design env of :mod:`codesign.toy` as the tests run it, recording what they check,
and the settings and helpers of its tests."""

from __future__ import annotations

import gymnasium as gym
from stable_baselines3.common.callbacks import BaseCallback

import codesign
from codesign.toy import LENGTH, SPACE, U_BEST, ToyDesignEnv

#: Every seed given to a test toy env's reset() in this process, in order (for tests of the
#: evaluation protocol's seeds).
RESET_SEEDS: list[int] = []
#: The ``bonus`` of every test toy env made in this process, in order (for tests of env
#: keywords).
BONUSES: list[float] = []


class RecordingToyEnv(ToyDesignEnv):
    """:class:`~codesign.toy.ToyDesignEnv`, recording its reset seeds and env keywords."""

    def __init__(self, design=None, bonus: float = 0.0) -> None:
        BONUSES.append(bonus)
        super().__init__(design, bonus)

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            RESET_SEEDS.append(seed)
        return super().reset(seed=seed, options=options)


gym.register("RecordingToyDesign-v0", entry_point=RecordingToyEnv)
#: Its id; the module prefix makes ``gym.make`` import (and so register) it in any process.
ENV_ID = "tests.codesign.toy:RecordingToyDesign-v0"

__all__ = ["BONUSES", "ENV_ID", "LENGTH", "RESET_SEEDS", "SPACE", "TOTAL", "TOY", "U_BEST"]
__all__ += ["Interrupt", "RecordingToyEnv", "ToyDesignEnv", "make_toy_run"]

#: Settings of a small co-design run on the toy env (a few seconds).
TOY = dict(
    n_envs=4,
    n_steps=64,
    batch_size=128,
    n_epochs=2,
    n_components=4,
    init="uniform",
    design_optim={"lr": 0.05},
    design_batch=16,
    prune_designs=8,
    histogram_every=8192,
    histogram_designs=10,
    eval_episodes=4,
    schedule={"warmup": 0.1, "prune_at": (0.3, 0.5), "finetune": 0.1},
)
#: Its budget.
TOTAL = 24576


def make_toy_run(seed: int):
    """A ``make`` for the tests' ``made_once`` fixture: the toy's co-design run of ``seed`` at
    :data:`TOTAL` steps and the :data:`TOY` settings, written to the folder it is given."""

    def make(out: str) -> None:
        codesign.train(ENV_ID, TOTAL, seed=seed, out=out, **TOY)

    return make


class Interrupt(BaseCallback):
    """Raises KeyboardInterrupt (as Ctrl-C would) once training has passed ``at`` steps."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True
