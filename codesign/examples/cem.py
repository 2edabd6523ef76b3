"""A design learner in one file: the cross-entropy method on the body.

The example of ``docs/extending.md``: every training env draws its body from one Gaussian over
the normalized designs; after every ``design_batch`` design-phase episodes, the Gaussian moves
to the mean and spread of the best quarter of them (the elite). The run ends on its mean.
Registered as ``cem`` (:data:`codesign.design_learner.DESIGN_LEARNERS`), so that
``codesign train ENV --design-learning cem`` and a study's ``[methods.cem]`` run it.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from codesign.design_learner import BaseDesignLearner, DesignContext, Episode, Now
from gym_morph import DesignSpace

ELITE = 0.25  # the share of a batch the Gaussian moves to
MIN_STD = 0.05  # normalized units: the spread never collapses to a point


class GaussianSampler:
    """A picklable sampler (it may go to subprocess envs): draws ``u``, reports it."""

    def __init__(self, mean: np.ndarray, std: np.ndarray, space: DesignSpace) -> None:
        self.mean, self.std, self.space = mean.copy(), std.copy(), space

    def __call__(self, rng: np.random.Generator) -> tuple[np.ndarray, dict[str, Any]]:
        u = self.mean + self.std * rng.standard_normal(self.mean.shape)
        return self.space.from_unit(u), {"u": u}


class CrossEntropy(BaseDesignLearner):
    """The cross-entropy method (see the module docstring), from the default design."""

    def __init__(self, context: DesignContext) -> None:
        self.space, self.record = context.space, context.record
        self.batch = int(context.settings.design_batch)
        self.mean = self.space.normalize(self.space.default)
        self.std = np.full(self.space.dim, context.settings.init_std)
        self.pending: list[tuple[list[float], float]] = []
        self.updates = 0

    def install(self, vec_env: Any) -> None:
        vec_env.env_method("set_design_sampler", GaussianSampler(self.mean, self.std, self.space))

    def tell(self, episodes: Sequence[Episode], now: Now) -> bool:
        if now.phase != "design":
            return False
        self.pending += [(list(e.facts["u"]), e.episode_return) for e in episodes]
        if len(self.pending) < self.batch:
            return False
        batch, self.pending = self.pending[: self.batch], self.pending[self.batch :]
        us, returns = np.array([u for u, _ in batch]), np.array([r for _, r in batch])
        elite = us[np.argsort(returns)[-max(2, int(ELITE * len(us))) :]]
        self.mean, self.std = elite.mean(axis=0), np.maximum(elite.std(axis=0), MIN_STD)
        self.updates += 1
        self.record("update", best=float(returns.max()))  # into design_history.jsonl
        return True  # new bodies: the callback installs them

    def final_design(self) -> np.ndarray:
        return self.space.from_unit(self.mean)

    def sample_designs(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """Designs for the reward histograms."""
        return self.space.from_unit(self.mean + self.std * rng.standard_normal((n, self.space.dim)))

    def describe(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "std": self.std.tolist(),
                "mode": self.final_design().tolist()}  # fmt: skip

    def metrics(self) -> dict[str, float]:
        return {"updates": self.updates, "pending_episodes": len(self.pending)}

    def state_dict(self) -> dict[str, Any]:
        return {"mean": self.mean.tolist(), "std": self.std.tolist(), "pending": self.pending,
                "updates": self.updates}  # fmt: skip

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.mean, self.std = np.array(state["mean"]), np.array(state["std"])
        self.pending = [(list(u), float(r)) for u, r in state["pending"]]
        self.updates = int(state["updates"])
