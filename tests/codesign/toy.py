"""A toy design-dependent env with a known best design: small, fast, no MuJoCo.

The design is two numbers in [0, 1]; an episode lasts ``LENGTH`` steps and each step pays
``1 - |u - U_BEST|^2 - 0.1 a^2 + bonus``, with ``u`` the normalized design, so the best design is
``U_BEST`` whatever the policy does, and the policy's best action is 0. ``bonus`` (an env
keyword, default 0) lets tests see which envs were made with which env keywords.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from gym_morph import DesignAPI, DesignSpace

SPACE = DesignSpace(("width", "height"), [0.5, 0.5], [0.0, 0.0], [1.0, 1.0])
U_BEST = np.array([0.6, -0.5])
LENGTH = 8
ENV_ID = "tests.codesign.toy:ToyDesign-v0"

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
#: Every seed given to a toy env's reset() in this process, in order (for tests of the
#: evaluation protocol's seeds).
RESET_SEEDS: list[int] = []
#: The ``bonus`` of every toy env made in this process, in order (for tests of env keywords).
BONUSES: list[float] = []


class ToyDesignEnv(DesignAPI, gym.Env):
    """See the module docstring."""

    def __init__(self, design=None, bonus: float = 0.0) -> None:
        BONUSES.append(bonus)
        self.bonus = float(bonus)
        self._init_design(design)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, (3,), np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)
        self._t = 0

    @property
    def design_space(self) -> DesignSpace:
        return SPACE

    def _apply_design(self, design) -> None:
        pass  # nothing to rebuild: the design enters the reward only

    def _obs(self) -> np.ndarray:
        return np.concatenate([[self._t / LENGTH], SPACE.normalize(self._design)])

    def reset(self, *, seed=None, options=None):
        if seed is not None:
            RESET_SEEDS.append(seed)
        super().reset(seed=seed)
        self._begin_episode(seed)
        self._t = 0
        return self._obs(), self._info({})

    def step(self, action):
        self._t += 1
        u = SPACE.normalize(self._design)
        reward = 1.0 - float(np.sum((u - U_BEST) ** 2)) - 0.1 * float(np.sum(np.square(action)))
        reward += self.bonus
        return self._obs(), reward, False, self._t >= LENGTH, self._info({})


gym.register("ToyDesign-v0", entry_point=ToyDesignEnv)


class Interrupt(BaseCallback):
    """Raises KeyboardInterrupt (as Ctrl-C would) once training has passed ``at`` steps."""

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def _on_step(self) -> bool:
        if self.num_timesteps >= self.at:
            raise KeyboardInterrupt
        return True
