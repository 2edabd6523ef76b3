"""Pruning by halves: at the schedule's points, each alive mixture component is scored on
designs drawn from it, run on separate evaluation envs, and the worse half is dropped.

After a pruning both optimizers start afresh, as in the reference: the mixture's Adam and every
optimizer of the SB3 learner (:func:`reset_learner_optimizers`).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch

from codesign.clock import DesignClock
from codesign.design_learner import DesignContext
from codesign.evaluation import DesignEpisodes
from codesign.mixture_learner import MixtureLearner

#: Budget-scaled pruning (``prune_designs=None``) scores each alive component with at least
#: this many designs, and at most the paper's 100.
PRUNE_DESIGNS_MIN = 3
PRUNE_DESIGNS_MAX = 100


def learner_optimizers(model: Any) -> list[torch.optim.Optimizer]:
    """Every torch optimizer of an SB3 model: PPO's one, SAC's actor, critic and entropy ones.

    Found where SB3 keeps them, through public attributes only: on the model (an entropy
    coefficient's optimizer) and on its policy's modules (``policy.optimizer``,
    ``actor.optimizer``, ``critic.optimizer``).
    """
    owners = [model]
    policy = getattr(model, "policy", None)
    if isinstance(policy, torch.nn.Module):
        owners += list(policy.modules())
    found: dict[int, torch.optim.Optimizer] = {}
    for owner in owners:
        for value in vars(owner).values():
            if isinstance(value, torch.optim.Optimizer):
                found.setdefault(id(value), value)
    return list(found.values())


def learner_train_states(model: Any) -> list[tuple[Any, str]]:
    """Where an SBX (JAX) model keeps its optimizers: ``(owner, attribute)`` of every flax
    ``TrainState`` of the model and its policy (actor, critics, entropy coefficient)."""
    found = []
    for owner in (model, getattr(model, "policy", None)):
        for name, value in vars(owner).items() if owner is not None else ():
            if all(hasattr(value, a) for a in ("tx", "opt_state", "params", "replace")):
                found.append((owner, name))
    return found


def reset_learner_optimizers(model: Any) -> int:
    """Start every optimizer of the learner afresh (torch's or, for SBX, optax's moment
    estimates); the number reset."""
    optimizers = learner_optimizers(model)
    for optimizer in optimizers:
        optimizer.state.clear()
    states = learner_train_states(model)
    for owner, name in states:
        state = getattr(owner, name)
        setattr(owner, name, state.replace(opt_state=state.tx.init(state.params)))
    return len(optimizers) + len(states)


class Pruner:
    """The schedule's prunings of a :class:`~codesign.mixture_learner.MixtureLearner`.

    Args:
        learner: The mixture's learner.
        context: The run's context; its settings give ``prune_designs`` (None: scaled by
            ``prune_budget``, :meth:`designs_now`).
        episodes: Runs the scoring episodes (and counts their steps).
    """

    def __init__(
        self, learner: MixtureLearner, context: DesignContext, episodes: DesignEpisodes
    ) -> None:
        self.learner = learner
        self.context = context
        self.episodes = episodes
        self.prune_designs = context.settings.prune_designs
        self.prune_budget = context.settings.prune_budget
        self.prunes_done = 0

    def due(self, t: int, clock: DesignClock) -> bool:
        """Whether a pruning is due at step ``t`` (outside the warm-up)."""
        prune_at = clock.effective.prune_at
        return (
            self.prunes_done < len(prune_at)
            and t >= prune_at[self.prunes_done] * clock.total_timesteps
        )

    def designs_now(self, model: Any) -> int:
        """Designs per alive component at the pruning about to run.

        A fixed ``prune_designs``, or, when it is None, as many as ``prune_budget`` of T split
        over the prunings allows at the current mean training-episode length (at least
        :data:`PRUNE_DESIGNS_MIN`, at most :data:`PRUNE_DESIGNS_MAX`).
        """
        if self.prune_designs is not None:
            return int(self.prune_designs)
        buffer = model.ep_info_buffer if model is not None else None
        length = float(np.mean([e["l"] for e in buffer])) if buffer else 1000.0
        clock = self.context.clock
        per_pruning = self.prune_budget * clock.total_timesteps / len(clock.effective.prune_at)
        n = int(per_pruning // (self.learner.distribution.n_alive * max(1.0, length)))
        return int(min(PRUNE_DESIGNS_MAX, max(PRUNE_DESIGNS_MIN, n)))

    def prune(self, model: Any) -> None:
        """Score every alive component, drop the worse half, reset the optimizers, record it."""
        dist, space, rng = self.learner.distribution, self.context.space, self.context.rng
        scores = np.full(dist.n_components, -np.inf)
        n = self.designs_now(model)
        for k in np.flatnonzero(dist.alive):
            designs = space.from_unit(dist.sample_component(k, n, rng))
            returns, _ = self.episodes.run(designs, model)
            scores[k] = float(np.mean(returns))
        removed = dist.prune(np.where(np.isfinite(scores), scores, 0.0))
        self.prunes_done += 1
        self.learner.optimizer.reset()
        if model is not None:
            reset_learner_optimizers(model)
        self.context.record(
            "prune",
            scores=[None if not math.isfinite(s) else s for s in scores.tolist()],
            removed=removed.tolist(),
            designs=n,
        )
