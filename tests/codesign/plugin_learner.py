"""A design learner outside the package's registry, which registers itself on import (as a
user's plugin module would): every batch of episodes nudges the body toward the best one."""

from codesign.design_learner import DesignLearnerEntry, register_design_learner
from codesign.examples.cem import CrossEntropy

register_design_learner(
    DesignLearnerEntry("nudge", CrossEntropy, "a test plugin", method="nudge"), replace=True
)
