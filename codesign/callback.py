"""The co-design optimizer as a Stable-Baselines3 callback (the paper's Algorithm 1).

The learner (PPO by default, or any SB3 or sb3-contrib algorithm) trains one policy on every
body; this callback owns the design distribution around it:

- it installs a :class:`~codesign.distribution.MixtureSampler` in every training env (through
  ``env_method``, so it reaches envs behind wrappers and in subprocesses); each env then draws a
  new body at every reset and reports it, with the mixture component and the unclipped sample,
  in its step infos;
- it pairs every finished episode's raw return (Monitor's) with the design info of that same
  episode, and as soon as ``design_batch`` of them are in takes one REINFORCE-Adam step;
- at the scheduled points it scores each alive component on designs drawn from it, run on
  separate evaluation envs, and drops the worse half;
- in the fine-tuning phase it fixes every env to the mode design;
- every ``histogram_every`` steps it records a reward histogram sample (designs drawn from the
  current distribution, one episode each), and after every change it records the distribution.

Its episodes run through the evaluation protocol's runner
(:func:`~codesign.evaluation.episode_runner`); its records go to the run directory through
:class:`~codesign.rundir.RunDir`.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3.common.callbacks import BaseCallback

from codesign.distribution import (
    Adam,
    DesignDistribution,
    FixedSample,
    MixtureSampler,
)
from codesign.evaluation import EVAL_ENVS, EpisodeRunner, episode_runner, policy_actor
from codesign.presets import DEFAULT_PRESET, Preset, Schedule, get_preset
from codesign.rundir import DESIGN_HISTORY, HISTOGRAMS, RunDir
from gym_morph import DesignSpace

#: Seeds the null control's permutations, apart from every other stream of a run.
NULL_STREAM = 0x6E756C6C

#: Budget-scaled pruning (``prune_designs=None``) scores each alive component with at least
#: this many designs, and at most the paper's 100.
PRUNE_DESIGNS_MIN = 3
PRUNE_DESIGNS_MAX = 100


def learner_optimizers(model: Any) -> list[torch.optim.Optimizer]:
    """Every torch optimizer of an SB3 model: PPO's one, SAC's actor, critic and entropy ones."""
    names = model._get_torch_save_params()[0]  # "policy", "actor.optimizer", ...
    found = [operator.attrgetter(name)(model) for name in names]
    return [o for o in found if isinstance(o, torch.optim.Optimizer)]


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


class CoDesignCallback(BaseCallback):
    """Learns the design distribution while PPO (or any SB3 learner) learns the policy.

    Design updates are triggered by finished episodes, counted in ``_on_step``: as soon as
    ``design_batch`` episodes of alive components are in, one REINFORCE-Adam step is taken
    (episodes accumulate across rollouts). With ``design_per_rollout`` it follows the reference
    instead: one design per env per rollout, the mean return of its episodes one sample, one
    update per rollout. Pruning, phase changes and histograms follow the step count, from the
    start of the design phase: the end of the warm-up, or, for a schedule with a ``gate``, the
    first rollout from ``warmup`` on at which the gate is open (at the latest its ``deadline``).

    Args:
        distribution: The mixture to learn (modified in place).
        design_space: The robot's design space (for physical units and names).
        total_timesteps: The training budget T that the schedule's fractions refer to.
        make_eval_env: Builds one evaluation env (same id as training, no SB3 wrappers); an
            :class:`~codesign.evaluation.EvalEnv` of a Morph id runs the episodes on the
            batched engine (:func:`~codesign.evaluation.episode_runner`).
        settings: The run's :class:`~codesign.presets.Preset` (None: the ``default`` preset).
            The callback reads its design-learning fields: ``schedule``, ``design_optim``
            (``lr=None`` is the step-size rule, :meth:`design_lr`), ``design_batch``,
            ``design_per_rollout``, ``prune_designs`` and ``prune_budget``,
            ``histogram_every`` and ``histogram_designs``, and ``eval_deterministic``.
        eval_envs: Evaluation envs stepped in lockstep.
        run_dir: Where ``design_history.jsonl`` and ``histograms.jsonl`` go; None writes nothing.
        seed: Seeds the evaluation episodes (and the per-rollout designs).
        verbose: SB3 verbosity.

    Attributes:
        return_permutation: When set to a generator, the returns of every design batch are
            permuted at random before the update (a null that keeps everything but the
            signal): the settings' ``design_learning="null"`` sets it (and a checkpoint keeps
            its state); ``benchmarks/design_signal.py`` sets it too.
    """

    def __init__(
        self,
        distribution: DesignDistribution,
        design_space: DesignSpace,
        total_timesteps: int,
        make_eval_env: Callable[[], gym.Env],
        settings: Preset | None = None,
        eval_envs: int = EVAL_ENVS,
        run_dir: str | RunDir | None = None,
        seed: int = 0,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        if distribution.dim != design_space.dim:
            raise ValueError(
                f"the distribution has {distribution.dim} dimensions, "
                f"the design space {design_space.dim}"
            )
        settings = get_preset(DEFAULT_PRESET) if settings is None else settings
        self.settings = settings
        self.distribution = distribution
        self.design_space = design_space
        self.total_timesteps = int(total_timesteps)
        self.make_eval_env = make_eval_env
        self.schedule = settings.schedule
        self.optimizer = Adam(settings.design_optim, distribution.params.shape)
        self.design_batch = int(settings.design_batch)
        self.design_per_rollout = settings.design_per_rollout
        self.prune_designs = settings.prune_designs
        self.prune_budget = settings.prune_budget
        self.histogram_every = settings.histogram_every
        self.histogram_designs = settings.histogram_designs
        self.eval_envs = eval_envs
        self.eval_deterministic = settings.eval_deterministic
        self.run_dir = None if run_dir is None else RunDir(run_dir)
        self.rng = np.random.default_rng(seed)
        self.design_learning = settings.design_learning
        self.return_permutation: np.random.Generator | None = None
        if self.design_learning == "null":
            # Its own stream: the designs drawn and the evaluation episodes stay those of the
            # method's run with the same seed.
            self.return_permutation = np.random.default_rng([seed, NULL_STREAM])
        # Progress, saved in checkpoints.
        self.eval_timesteps = 0
        self.design_updates = 0
        self.prunes_done = 0
        self.finetuning = False
        # The step at which the design phase began (None: not yet; it sets the clock of a
        # gated schedule), and the env's episode limit that the gate measures against.
        self.design_start: int | None = None
        self._episode_limit: int | None = None
        self._clock: tuple[int | None, Schedule] | None = None  # (design_start, its clock)
        self.next_histogram = 0 if self.histogram_every else None
        # Finished design-phase episodes not yet used: (u, component, return).
        self._episodes: list[tuple[np.ndarray, int, float]] = []
        # Accounting of design-phase episodes: collected = used + dropped + pending.
        self.episodes_collected = 0
        self.episodes_used = 0
        self.episodes_dropped = 0
        # Updates so far in the current interval between phase changes (for the lr rule).
        self._interval_index = -1
        self._interval_updates = 0
        self._runner: EpisodeRunner | None = None
        self.last_stats: dict[str, float] = {}
        # With design_per_rollout: the designs of the current rollout, whose last episode (begun
        # before the next designs are installed) may still be running.
        self._installed: set[bytes] = set()

    # ------------------------------------------------------------------------------ envs
    def install(self, vec_env) -> None:
        """Give ``vec_env``'s envs their bodies for the current phase (before ``learn()``, too).

        ``learn()`` resets the envs before ``on_training_start``, so the runner calls this on the
        envs first; the first episodes then already come from the distribution.
        """
        if self.finetuning:
            vec_env.env_method("set_design", self.final_design())
        elif self.design_per_rollout:
            # One draw per env, kept for the whole rollout (the reference's semantics).
            self._installed = set()
            for i in range(vec_env.num_envs):
                u, component = self.distribution.sample(self.rng)
                design = self.design_space.from_unit(u)
                fixed = FixedSample(design, {"component": component, "u": u})
                self._installed.add(np.asarray(u).tobytes())
                vec_env.env_method("set_design_sampler", fixed, indices=[i])
        else:
            vec_env.env_method(
                "set_design_sampler", MixtureSampler(self.distribution, self.design_space)
            )

    def final_design(self) -> np.ndarray:
        """The mode of the distribution, in physical units."""
        return self.design_space.denormalize(self.distribution.mode())

    @property
    def pending_episodes(self) -> int:
        """Finished design-phase episodes waiting for the next design update."""
        return len(self._episodes)

    # ----------------------------------------------------------------------------- hooks
    def _on_training_start(self) -> None:
        if self.schedule.gate is not None and self._episode_limit is None:
            self._episode_limit = self._find_episode_limit()
        self.install(self.training_env)
        if self.run_dir is not None:
            # A resumed run goes on from its checkpoint's step: what it recorded after that
            # step, before it stopped, it records again.
            for name in (DESIGN_HISTORY, HISTOGRAMS):
                self.run_dir.truncate_records(name, self.num_timesteps)
            if not self.run_dir.has(DESIGN_HISTORY):
                self._record("init")

    def _on_step(self) -> bool:
        designing = self._learning() and self.phase() == "design"
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            if not done:
                continue
            episode, facts = info.get("episode"), info.get("design_info")
            if episode is None or facts is None or "component" not in facts:
                continue  # fine-tuning episodes, or an env without a sampler
            if designing:
                self._episodes.append(
                    (np.asarray(facts["u"]), int(facts["component"]), float(episode["r"]))
                )
                self.episodes_collected += 1
        if designing and not self.design_per_rollout and self._batch_ready():
            self._update()
            self.install(self.training_env)
        return True

    def _on_rollout_start(self) -> None:
        # Called before every rollout: after every PPO update but the first (for an off-policy
        # learner, every few steps). Phase changes, pruning and histograms follow the step
        # count; with ``design_per_rollout`` the design update follows the policy update, as
        # in the reference.
        t = self.num_timesteps
        if self.design_start is None:
            self._check_design_start()
        phase = self.phase()
        changed = self.design_per_rollout
        if self.design_per_rollout and phase == "design" and self._learning():
            if self._batch_ready():
                self._update()
        clock = self.clock
        while (
            phase != "warmup"
            and self.design_learning != "frozen"
            and self.prunes_done < len(clock.prune_at)
            and t >= clock.prune_at[self.prunes_done] * self.total_timesteps
            and not self.finetuning
        ):
            self._prune()
            changed = True
        if phase == "finetune" and not self.finetuning:
            self.finetuning = True
            self._drop(len(self._episodes))
            self._record("finetune")
            changed = True
        if changed:
            self.install(self.training_env)
        if self.next_histogram is not None and t >= self.next_histogram:
            self._histogram()
            self.next_histogram = (t // self.histogram_every + 1) * self.histogram_every
        self._log()

    def _on_training_end(self) -> None:
        if self._runner is not None:
            self._runner.close()
            self._runner = None

    # ---------------------------------------------------------------------------- the work
    @property
    def clock(self) -> Schedule:
        """The schedule of phase changes by the step count: the schedule itself, or for a gated
        one, shifted by the delay of the design phase's start (while the gate is closed, as if
        it opened at the deadline)."""
        s = self.schedule
        if s.gate is None:
            return s
        start = self.design_start
        if self._clock is None or self._clock[0] != start:
            # Made once per start (phase() reads it at every step), not at every call.
            delay = (s.deadline if start is None else start / self.total_timesteps) - s.warmup
            self._clock = (start, s.shifted(max(0.0, delay)))
        return self._clock[1]

    def phase(self) -> str:
        """``"warmup"``, ``"design"`` or ``"finetune"`` now (a closed gate keeps the warm-up)."""
        if self.schedule.gate is not None and self.design_start is None:
            return "warmup"
        return self.clock.phase(self.num_timesteps, self.total_timesteps)

    def _learning(self) -> bool:
        # Whether the design can move now (not fine-tuning, not the frozen control).
        return not self.finetuning and self.design_learning != "frozen"

    def gate_value(self) -> float | None:
        """What the schedule's gate measures now: the mean length of the last training
        episodes over the episode limit (None for a clock schedule, or before a full window of
        episodes)."""
        if self.schedule.gate is None or self.model is None:
            return None
        buffer = self.model.ep_info_buffer
        if buffer is None or len(buffer) < (buffer.maxlen or 1):
            return None
        limit = self._episode_limit or self._find_episode_limit()
        return float(np.mean([e["l"] for e in buffer])) / limit

    def _check_design_start(self) -> None:
        # Before a rollout: begin the design phase when the clock (and the gate) say so, and
        # record why.
        s, t = self.schedule, self.num_timesteps
        if t < s.warmup * self.total_timesteps:
            return
        value, reason = self.gate_value(), "clock"
        if s.gate is not None:
            if value is not None and value >= s.gate_level:
                reason = "gate"
            elif t >= s.deadline * self.total_timesteps:
                reason = "deadline"
            else:
                return
        self.design_start = int(t)
        self._record("design", reason=reason, gate=value)

    def _find_episode_limit(self) -> int:
        env = self.make_eval_env()
        try:
            limit = env.spec.max_episode_steps if env.spec is not None else None
        finally:
            env.close()
        if not limit:
            raise ValueError(
                f"schedule gate={self.schedule.gate!r} measures episode lengths against the "
                "env's episode limit, and the evaluation env has none; register the env with "
                "max_episode_steps, or use a schedule without a gate"
            )
        return int(limit)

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

    def _interval(self, t: float) -> tuple[int, float, float]:
        """``(index, start, end)`` of the interval between phase changes (end of warm-up, each
        pruning, start of fine-tuning) that holds step ``t``."""
        s, total = self.clock, self.total_timesteps
        bounds = [f * total for f in (s.warmup, *s.prune_at, 1.0 - s.finetune)]
        k = max(0, sum(b <= t for b in bounds) - 1)
        return k, bounds[k], bounds[min(k + 1, len(bounds) - 1)]

    def design_lr(self) -> float:
        """The design learning rate of the next update.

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
        config = self.optimizer.config
        t = float(self.num_timesteps)
        if config.lr is not None:
            if not config.linear_decay:
                return config.lr
            start = self.clock.warmup * self.total_timesteps
            end = (1.0 - self.clock.finetune) * self.total_timesteps
            remaining = (end - t) / max(1.0, end - start)
            return config.lr * min(1.0, max(0.0, remaining))
        k, start, end = self._interval(t)
        done = self._interval_updates if self._interval_index == k else 0
        per_update = max(1.0, t - start) / (done + 1)
        expected = done + 1 + max(0.0, end - t) / per_update
        width = float(np.mean(self.distribution.stds[self.distribution.alive]))
        return config.travel * width / expected

    def _update(self) -> None:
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
        lr = self.design_lr()
        interval = self._interval(self.num_timesteps)[0]
        if interval != self._interval_index:
            self._interval_index, self._interval_updates = interval, 0
        self._interval_updates += 1
        params, norm = self.optimizer.step(self.distribution.params, grad, lr)
        self.distribution.params = params
        self.design_updates += 1
        self.last_stats = {**stats, "episodes": float(used), "grad_norm": norm, "lr": lr}
        self._record("update", **self.last_stats)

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

    def prune_designs_now(self) -> int:
        """Designs per alive component at the pruning about to run.

        A fixed ``prune_designs``, or, when it is None, as many as ``prune_budget`` of T split
        over the prunings allows at the current mean training-episode length (at least
        :data:`PRUNE_DESIGNS_MIN`, at most :data:`PRUNE_DESIGNS_MAX`).
        """
        if self.prune_designs is not None:
            return int(self.prune_designs)
        buffer = self.model.ep_info_buffer if self.model is not None else None
        length = float(np.mean([e["l"] for e in buffer])) if buffer else 1000.0
        per_pruning = self.prune_budget * self.total_timesteps / len(self.clock.prune_at)
        n = int(per_pruning // (self.distribution.n_alive * max(1.0, length)))
        return int(min(PRUNE_DESIGNS_MAX, max(PRUNE_DESIGNS_MIN, n)))

    def _prune(self) -> None:
        dist = self.distribution
        scores = np.full(dist.n_components, -np.inf)
        n = self.prune_designs_now()
        for k in np.flatnonzero(dist.alive):
            designs = self.design_space.from_unit(dist.sample_component(k, n, self.rng))
            returns, _ = self._run(designs)
            scores[k] = float(np.mean(returns))
        removed = dist.prune(np.where(np.isfinite(scores), scores, 0.0))
        self.prunes_done += 1
        # The reference resets both optimizers after a pruning: the surviving components and
        # the policy start fresh moment estimates (every optimizer of the learner: an actor's
        # and a critic's too).
        self.optimizer.reset()
        if self.model is not None:
            reset_learner_optimizers(self.model)
        self._record(
            "prune",
            scores=[None if not math.isfinite(s) else s for s in scores.tolist()],
            removed=removed.tolist(),
            designs=n,
        )

    def _histogram(self) -> None:
        us = [self.distribution.sample(self.rng)[0] for _ in range(self.histogram_designs)]
        designs = self.design_space.from_unit(np.stack(us))
        if self.finetuning:
            designs = np.repeat(self.final_design()[None], self.histogram_designs, axis=0)
        returns, lengths = self._run(designs)
        if self.run_dir is not None:
            self.run_dir.append(
                HISTOGRAMS,
                {
                    "timesteps": self.num_timesteps,
                    "phase": "finetune" if self.finetuning else "mixture",
                    "returns": returns.tolist(),
                    "lengths": lengths.tolist(),
                    "designs": designs.tolist(),
                },
            )

    def _run(self, designs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        # Reset seeds from SELECTION_SEEDS: never those of a final score.
        if self._runner is None:
            self._runner = episode_runner(self.make_eval_env, self.eval_envs)
        returns, lengths = self._runner.run(
            list(designs), policy_actor(self.model, self.eval_deterministic), self.rng
        )
        self.eval_timesteps += int(lengths.sum())
        return returns, lengths

    # ------------------------------------------------------------------------ bookkeeping
    def _physical(self) -> tuple[np.ndarray, np.ndarray]:
        dist, space = self.distribution, self.design_space
        return space.from_unit(dist.means), dist.stds * space.unit_scale

    def _log(self) -> None:
        means, stds = self._physical()
        self.logger.record("design/alive", self.distribution.n_alive)
        self.logger.record("design/updates", self.design_updates)
        self.logger.record("design/eval_timesteps", self.eval_timesteps)
        self.logger.record("design/pending_episodes", len(self._episodes))
        gate = self.gate_value()
        if gate is not None:
            self.logger.record("design/gate", gate)
        for key, value in self.last_stats.items():
            if value is not None:
                self.logger.record(f"design/{key}", value)
        for k in np.flatnonzero(self.distribution.alive):
            for i, name in enumerate(self.design_space.names):
                self.logger.record(f"design/c{k}/{name}_mean", float(means[k, i]))
                self.logger.record(f"design/c{k}/{name}_std", float(stds[k, i]))

    def _record(self, event: str, **extra: Any) -> None:
        if self.run_dir is None:
            return
        means, stds = self._physical()
        self.run_dir.append(
            DESIGN_HISTORY,
            {
                "timesteps": self.num_timesteps,
                "event": event,
                "alive": self.distribution.alive.tolist(),
                "means": means.tolist(),
                "stds": stds.tolist(),
                "mode": self.final_design().tolist(),
                **extra,
            },
        )

    # ----------------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue: distribution, optimizer, counters, RNG."""
        return {
            "distribution": self.distribution.to_dict(),
            "optimizer": self.optimizer.to_dict(),
            "eval_timesteps": self.eval_timesteps,
            "design_updates": self.design_updates,
            "prunes_done": self.prunes_done,
            "finetuning": self.finetuning,
            "design_start": self.design_start,
            "next_histogram": self.next_histogram,
            "last_stats": self.last_stats,
            "rng": self.rng.bit_generator.state,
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
        """Restore what :meth:`state_dict` saved."""
        restored = DesignDistribution.from_dict(state["distribution"])
        self.distribution.means = restored.means
        self.distribution.log_stds = restored.log_stds
        self.distribution.alive = restored.alive
        self.optimizer.load_dict(state["optimizer"])
        self.eval_timesteps = int(state["eval_timesteps"])
        self.design_updates = int(state["design_updates"])
        self.prunes_done = int(state["prunes_done"])
        self.finetuning = bool(state["finetuning"])
        # Checkpoints from before gated schedules hold no start; a clock schedule's is its
        # warm-up's end (it decides no phase, only whether the start is still to be recorded).
        start = state.get("design_start", self.schedule.warmup * self.total_timesteps)
        self.design_start = None if start is None else int(start)
        self.next_histogram = state["next_histogram"]
        self.last_stats = dict(state["last_stats"])
        self.rng.bit_generator.state = state["rng"]
        # Checkpoints of gym-morph 0.1.0 hold no pending episodes (it dropped them per rollout).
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
