"""The design-parameterized envs; see each class's docstring for its documentation page."""

from gym_morph.envs.ant import MorphAntEnv
from gym_morph.envs.base import DesignSampler, MorphMujocoEnv
from gym_morph.envs.planar import MorphHopperEnv, MorphWalkerEnv

__all__ = ["DesignSampler", "MorphAntEnv", "MorphHopperEnv", "MorphMujocoEnv", "MorphWalkerEnv"]
