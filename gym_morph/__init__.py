"""gym-morph: MuJoCo locomotion envs whose robot bodies are design parameters.

``import gym_morph`` registers ``MorphHopper-v1``, ``MorphWalker-v1``, ``MorphAnt-v1`` and their
``-Incline-v1`` variants (a 5 degree slope rising along +x), and the deprecated v0 ids, whose
health rule lets some bodies kneel healthy (kept so that records made on them reproduce)::

    import gymnasium as gym
    import gym_morph

    env = gym.make("MorphHopper-v1", design={"leg_length": 0.6})
    env.unwrapped.design_space   # names, default, bounds

:mod:`gym_morph.vector` steps a batch of them per call: ``MorphVectorEnv`` (Gymnasium, each id's
``vector_entry_point``) and ``gym_morph.vector.sb3.MorphVecEnv`` (Stable-Baselines3).
"""

from __future__ import annotations

import os
import sys

# Offscreen rendering needs an OpenGL backend; on a machine without a display, Gymnasium's first
# choice (GLFW) aborts the process, so default to EGL there unless the user chose one.
if sys.platform.startswith("linux") and not (
    os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
):
    os.environ.setdefault("MUJOCO_GL", "egl")

from gym_morph.design import DesignLike, DesignSpace, UniformDesignSampler  # noqa: E402
from gym_morph.envs import (  # noqa: E402
    DesignAPI,
    DesignSampler,
    MorphAntEnv,
    MorphHopperEnv,
    MorphMujocoEnv,
    MorphWalkerEnv,
)
from gym_morph.registration import ENV_IDS, register_envs  # noqa: E402

register_envs()

__version__ = "0.2.0"

__all__ = [
    "ENV_IDS",
    "DesignAPI",
    "DesignLike",
    "DesignSampler",
    "DesignSpace",
    "MorphAntEnv",
    "MorphHopperEnv",
    "MorphMujocoEnv",
    "MorphWalkerEnv",
    "UniformDesignSampler",
    "__version__",
]
