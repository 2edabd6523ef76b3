"""A toy design problem with a known best design: a small, fast env without MuJoCo.

The design is two numbers in [0, 1]; an episode lasts ``LENGTH`` steps and each step pays
``1 - |u - U_BEST|^2 - 0.1 a^2 + bonus``, with ``u`` the normalized design, so the best design is
``U_BEST`` whatever the policy does, and the policy's best action is 0. ``bonus`` (an env
keyword, default 0) lets tests see which envs were made with which env keywords. The tests
and ``benchmarks/design_signal.py`` use it: co-design must move the mixture to ``U_BEST``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

from gym_morph import DesignAPI, DesignSpace

SPACE = DesignSpace(("width", "height"), [0.5, 0.5], [0.0, 0.0], [1.0, 1.0])
U_BEST = np.array([0.6, -0.5])
LENGTH = 8
#: Its id; the module prefix makes ``gym.make`` import (and so register) it in any process.
ENV_ID = "codesign.toy:ToyDesign-v0"


class ToyDesignEnv(DesignAPI, gym.Env):
    """See the module docstring."""

    def __init__(self, design=None, bonus: float = 0.0) -> None:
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
