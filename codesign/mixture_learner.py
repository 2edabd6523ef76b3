"""The paper's design learner: a Gaussian mixture over designs moved by REINFORCE-Adam.

Every training env draws its body from the mixture at each reset
(:class:`~codesign.distribution.MixtureSampler`; the env reports the component and the unclipped
sample in its infos). As soon as ``design_batch`` finished design-phase episodes of alive
components are in, one REINFORCE-Adam step is taken (episodes accumulate across rollouts). With
``design_per_rollout`` it follows the reference instead: one design per env per rollout, the
mean return of its episodes one sample, one update per rollout. Its pruning is
:class:`~codesign.pruning.Pruner`'s.

Three registered learners are made here (:mod:`codesign.design_learner`): ``reinforce`` (the
method), ``null`` (the returns of every batch permuted at random before the update: the design
moves by noise alone) and ``frozen`` (no update and no pruning: the initial mixture, then its
mode).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from codesign.design_learner import BaseDesignLearner, DesignContext, Episode, Now
from codesign.distribution import Adam, DesignDistribution, FixedSample, MixtureSampler

#: Seeds the null control's permutations, apart from every other stream of a run.
NULL_STREAM = 0x6E756C6C


def initial_mixture(context: DesignContext) -> DesignDistribution:
    """The run's initial mixture, seeded by the run's seed, as its settings say."""
    s = context.settings
    return DesignDistribution(
        context.space.dim,
        s.n_components,
        rng=np.random.default_rng(context.seed),
        init=s.init,
        init_std=s.init_std,
    )


def reinforce(context: DesignContext) -> MixtureLearner:
    """The method's learner (registered as ``reinforce``)."""
    return MixtureLearner(initial_mixture(context), context)


def null(context: DesignContext) -> MixtureLearner:
    """The null control (registered as ``null``)."""
    return MixtureLearner(initial_mixture(context), context, learning="null")


def frozen(context: DesignContext) -> MixtureLearner:
    """The frozen control (registered as ``frozen``)."""
    return MixtureLearner(initial_mixture(context), context, learning="frozen")


class MixtureLearner(BaseDesignLearner):
    """The mixture and its REINFORCE-Adam updates (see the module docstring).

    Args:
        distribution: The mixture to learn (modified in place).
        context: The run's context; its settings give ``design_optim`` (``lr=None`` is the
            step-size rule, :meth:`design_lr`), ``design_batch`` and ``design_per_rollout``.
        learning: ``"reinforce"``, ``"null"`` or ``"frozen"``.

    Attributes:
        return_permutation: When set to a generator, the returns of every design batch are
            permuted at random before the update (a null that keeps everything but the
            signal): ``learning="null"`` sets it (and a checkpoint keeps its state);
            ``benchmarks/design_signal.py`` sets it too.
    """

    def __init__(
        self, distribution: DesignDistribution, context: DesignContext, learning: str = "reinforce"
    ) -> None:
        settings = context.settings
        self.distribution = distribution
        self.space = context.space
        self.context = context
        self.learning = learning
        self.optimizer = Adam(settings.design_optim, distribution.params.shape)
        self.design_batch = int(settings.design_batch)
        self.design_per_rollout = settings.design_per_rollout
        self.return_permutation: np.random.Generator | None = None
        if learning == "null":
            # Its own stream: the designs drawn and the evaluation episodes stay those of the
            # method's run with the same seed.
            self.return_permutation = np.random.default_rng([context.choice_seed, NULL_STREAM])
        self.design_updates = 0
        self.last_stats: dict[str, float] = {}
        # Finished design-phase episodes not yet used: (u, component, return).
        self._episodes: list[tuple[np.ndarray, int, float]] = []
        # Accounting of design-phase episodes: collected = used + dropped + pending.
        self.episodes_collected = 0
        self.episodes_used = 0
        self.episodes_dropped = 0
        # Updates so far in the current interval between phase changes (for the lr rule).
        self._interval_index = -1
        self._interval_updates = 0
        # With design_per_rollout: the designs of the current rollout, whose last episode (begun
        # before the next designs are installed) may still be running.
        self._installed: set[bytes] = set()

    @property
    def learns(self) -> bool:
        """Whether the design moves (not the frozen control)."""
        return self.learning != "frozen"

    # ------------------------------------------------------------------------- protocol
    def install(self, vec_env: Any) -> None:
        if self.design_per_rollout:
            # One draw per env, kept for the whole rollout (the reference's semantics).
            self._installed = set()
            for i in range(vec_env.num_envs):
                u, component = self.distribution.sample(self.context.rng)
                design = self.space.from_unit(u)
                fixed = FixedSample(design, {"component": component, "u": u})
                self._installed.add(np.asarray(u).tobytes())
                vec_env.env_method("set_design_sampler", fixed, indices=[i])
        else:
            vec_env.env_method("set_design_sampler", MixtureSampler(self.distribution, self.space))

    def tell(self, episodes: Sequence[Episode], now: Now) -> bool:
        if now.phase != "design" or not self.learns:
            return False
        for episode in episodes:
            if "component" not in episode.facts:
                continue  # an env without the mixture's sampler
            u, c = np.asarray(episode.facts["u"]), int(episode.facts["component"])
            self._episodes.append((u, c, float(episode.episode_return)))
            self.episodes_collected += 1
        if not self.design_per_rollout and self._batch_ready():
            self._update(now)
            return True
        return False

    def on_rollout(self, now: Now) -> bool:
        # With design_per_rollout the design update follows the policy update, as in the
        # reference, and every rollout gets new designs.
        if not self.design_per_rollout:
            return False
        if now.phase == "design" and self.learns and self._batch_ready():
            self._update(now)
        return True

    def finetune(self, now: Now) -> None:
        self._drop(len(self._episodes))

    def final_design(self) -> NDArray[np.float64]:
        """The mode of the distribution, in physical units."""
        return self.space.denormalize(self.distribution.mode())

    def sample_designs(self, n: int, rng: np.random.Generator) -> NDArray[np.float64]:
        """``n`` designs drawn from the mixture (physical units), for histograms."""
        us = [self.distribution.sample(rng)[0] for _ in range(n)]
        return self.space.from_unit(np.stack(us))

    def describe(self) -> dict[str, Any]:
        means, stds = self._physical()
        return {
            "alive": self.distribution.alive.tolist(),
            "means": means.tolist(),
            "stds": stds.tolist(),
            "mode": self.final_design().tolist(),
        }

    def metrics(self) -> dict[str, float]:
        means, stds = self._physical()
        out: dict[str, float] = {
            "alive": self.distribution.n_alive,
            "updates": self.design_updates,
            "pending_episodes": len(self._episodes),
        }
        out.update({k: v for k, v in self.last_stats.items() if v is not None})
        for k in np.flatnonzero(self.distribution.alive):
            for i, name in enumerate(self.space.names):
                out[f"c{k}/{name}_mean"] = float(means[k, i])
                out[f"c{k}/{name}_std"] = float(stds[k, i])
        return out

    @property
    def pending_episodes(self) -> int:
        """Finished design-phase episodes waiting for the next design update."""
        return len(self._episodes)

    # ---------------------------------------------------------------------------- the work
    def _batch(self) -> tuple[list[tuple[np.ndarray, int, float]], list[int]]:
        """The samples of the next update and the pending episodes they consume.

        A sample is an episode or, per rollout, a design with the mean return of its episodes;
        a design of the rollout in progress is not complete yet (its env's current episode,
        begun before the rollout's designs were installed, ends with it later).
        """
        if not self.design_per_rollout:
            alive = [e for e in self._episodes if self.distribution.alive[e[1]]]
            return alive, list(range(len(self._episodes)))
        groups: dict[bytes, list[int]] = {}
        for i, (u, _, _) in enumerate(self._episodes):
            groups.setdefault(u.tobytes(), []).append(i)
        samples, consumed = [], []
        for key, members in groups.items():
            if key in self._installed:
                continue
            consumed += members
            u, c, _ = self._episodes[members[0]]
            if self.distribution.alive[c]:
                samples.append((u, c, float(np.mean([self._episodes[i][2] for i in members]))))
        return samples, consumed

    def _batch_ready(self) -> bool:
        if len(self._episodes) < self.design_batch:
            return False
        return len(self._batch()[0]) >= self.design_batch

    def _drop(self, n: int) -> None:
        self.episodes_dropped += n
        del self._episodes[:n]

    def design_lr(self, t: float) -> float:
        """The design learning rate of the next update, at step ``t``.

        With a fixed ``design_optim.lr`` it is that rate (decayed linearly to 0 over the design
        phase with ``linear_decay``, as the reference). With ``lr=None`` it is the step-size
        rule: an Adam step moves a parameter by about the learning rate, so a mean can travel
        about ``lr x N`` in ``N`` updates; the rule sets ``lr = travel x w / N``, where ``w`` is
        the alive components' mean standard deviation (their width, normalized units) and ``N``
        the number of updates expected between the last phase change (end of warm-up, a
        pruning) and the next one, estimated from the rate of updates since the last change.
        Every component's mean can then travel ``travel`` of its own width before the next
        pruning, at any budget.
        """
        config, clock = self.optimizer.config, self.context.clock
        t = float(t)
        if config.lr is not None:
            if not config.linear_decay:
                return config.lr
            total = clock.total_timesteps
            start = clock.effective.warmup * total
            end = (1.0 - clock.effective.finetune) * total
            remaining = (end - t) / max(1.0, end - start)
            return config.lr * min(1.0, max(0.0, remaining))
        k, start, end = clock.interval(t)
        done = self._interval_updates if self._interval_index == k else 0
        per_update = max(1.0, t - start) / (done + 1)
        expected = done + 1 + max(0.0, end - t) / per_update
        width = float(np.mean(self.distribution.stds[self.distribution.alive]))
        return config.travel * width / expected

    def _update(self, now: Now) -> None:
        batch, consumed = self._batch()
        taken = set(consumed)
        dead = sum(1 for i in taken if not self.distribution.alive[self._episodes[i][1]])
        used = len(taken) - dead
        self._episodes = [e for i, e in enumerate(self._episodes) if i not in taken]
        self.episodes_used += used
        self.episodes_dropped += dead  # begun before a pruning, from a component pruned since
        if not batch:
            return
        us, components, returns = zip(*batch)
        returns = np.asarray(returns, dtype=np.float64)
        if self.return_permutation is not None:
            returns = self.return_permutation.permutation(returns)
        us = np.stack(us)
        grad, stats = self.distribution.reinforce_gradient(us, components, returns)
        stats["split_cosine"] = self._split_cosine(us, np.asarray(components), returns)
        lr = self.design_lr(now.timesteps)
        interval = now.clock.interval(now.timesteps)[0]
        if interval != self._interval_index:
            self._interval_index, self._interval_updates = interval, 0
        self._interval_updates += 1
        params, norm = self.optimizer.step(self.distribution.params, grad, lr)
        self.distribution.params = params
        self.design_updates += 1
        self.last_stats = {**stats, "episodes": float(used), "grad_norm": norm, "lr": lr}
        self.context.record("update", **self.last_stats)

    def _split_cosine(
        self, us: np.ndarray, components: np.ndarray, returns: np.ndarray
    ) -> float | None:
        # The agreement of the gradients of two random halves of the batch, a measure of its
        # signal to noise: for gradients s + noise, cos ~ |s|^2 / (|s|^2 + 2 var / n). The
        # batch-size rule of docs/method.md is read off it. Its own generator: it changes
        # nothing else.
        n = len(returns)
        if n < 4:
            return None
        order = np.random.default_rng(self.design_updates).permutation(n)
        halves = [order[: n // 2], order[n // 2 :]]
        g = [
            self.distribution.reinforce_gradient(us[h], components[h], returns[h])[0].ravel()
            for h in halves
        ]
        norms = float(np.linalg.norm(g[0]) * np.linalg.norm(g[1]))
        return float(g[0] @ g[1] / norms) if norms > 0 else None

    def _physical(self) -> tuple[np.ndarray, np.ndarray]:
        dist, space = self.distribution, self.space
        return space.from_unit(dist.means), dist.stds * space.unit_scale

    # ----------------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, Any]:
        return {
            "distribution": self.distribution.to_dict(),
            "optimizer": self.optimizer.to_dict(),
            "design_updates": self.design_updates,
            "last_stats": self.last_stats,
            "episodes": [[u.tolist(), c, r] for u, c, r in self._episodes],
            "episodes_collected": self.episodes_collected,
            "episodes_used": self.episodes_used,
            "episodes_dropped": self.episodes_dropped,
            "interval": [self._interval_index, self._interval_updates],
            "installed": [np.frombuffer(k).tolist() for k in self._installed],
            "permutation_rng": None
            if self.return_permutation is None
            else self.return_permutation.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        restored = DesignDistribution.from_dict(state["distribution"])
        self.distribution.means = restored.means
        self.distribution.log_stds = restored.log_stds
        self.distribution.alive = restored.alive
        self.optimizer.load_dict(state["optimizer"])
        self.design_updates = int(state["design_updates"])
        self.last_stats = dict(state["last_stats"])
        # Checkpoints of gym-morph 0.1.0 hold no pending episodes (it dropped them per rollout),
        # no episode accounting, no interval of the step-size rule and no installed designs.
        self._episodes = [
            (np.asarray(u), int(c), float(r)) for u, c, r in state.get("episodes", [])
        ]
        self.episodes_collected = int(state.get("episodes_collected", 0))
        self.episodes_used = int(state.get("episodes_used", 0))
        self.episodes_dropped = int(state.get("episodes_dropped", 0))
        self._interval_index, self._interval_updates = state.get("interval", [-1, 0])
        self._installed = {
            np.asarray(u, dtype=np.float64).tobytes() for u in state.get("installed", [])
        }
        if state.get("permutation_rng") is not None and self.return_permutation is not None:
            self.return_permutation.bit_generator.state = state["permutation_rng"]
