"""The design-parameterized envs; see each class's docstring for its documentation page."""

from gym_morph.envs.ant import MorphAntEnv
from gym_morph.envs.base import MorphMujocoEnv
from gym_morph.envs.design_api import DesignAPI, DesignSampler
from gym_morph.envs.planar import MorphHopperEnv, MorphWalkerEnv

__all__ = [
    "DesignAPI",
    "DesignSampler",
    "MorphAntEnv",
    "MorphHopperEnv",
    "MorphMujocoEnv",
    "MorphWalkerEnv",
]
