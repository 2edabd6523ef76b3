"""The co-design optimizer as a Stable-Baselines3 callback (the paper's Algorithm 1).

PPO trains one policy on every body; this callback owns the design distribution around it:

- it installs a :class:`~codesign.distribution.MixtureSampler` in every training env (through
  ``env_method``, so it reaches envs behind wrappers and in subprocesses); each env then draws a
  new body at every reset and reports it, with the mixture component and the unclipped sample,
  in its step infos;
- it pairs every finished episode's raw return (Monitor's) with the design info of that same
  episode, and after each PPO update of the design phase takes one REINFORCE-Adam step;
- at the scheduled points it scores each alive component on designs drawn from it, run on
  separate evaluation envs, and drops the worse half;
- in the fine-tuning phase it fixes every env to the mode design;
- every ``histogram_every`` steps it records a reward histogram sample (designs drawn from the
  current distribution, one episode each), and after every change it records the distribution.

Its episodes run through the evaluation protocol's :class:`~codesign.evaluation.EpisodeRunner`;
its records go to the run directory through :class:`~codesign.rundir.RunDir`.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from codesign.distribution import Adam, AdamConfig, DesignDistribution, MixtureSampler
from codesign.evaluation import EVAL_ENVS, EpisodeRunner, policy_actor
from codesign.presets import Schedule
from codesign.rundir import DESIGN_HISTORY, HISTOGRAMS, RunDir
from gym_morph import DesignSpace


class CoDesignCallback(BaseCallback):
    """Learns the design distribution while PPO learns the policy.

    Args:
        distribution: The mixture to learn (modified in place).
        design_space: The robot's design space (for physical units and names).
        total_timesteps: The training budget T that the schedule's fractions refer to.
        make_eval_env: Builds one evaluation env (same id as training, no SB3 wrappers).
        schedule: Budget fractions of warm-up, pruning points and fine-tuning.
        design_optim: Adam settings for the distribution.
        prune_designs: Designs per alive component when pruning (the paper's 100).
        histogram_every: Steps between reward-histogram samples; 0 records none.
        histogram_designs: Designs per histogram sample (the paper's 100).
        eval_envs: Evaluation envs stepped in lockstep.
        run_dir: Where ``design_history.jsonl`` and ``histograms.jsonl`` go; None writes nothing.
        seed: Seeds the evaluation episodes.
        verbose: SB3 verbosity.
    """

    def __init__(
        self,
        distribution: DesignDistribution,
        design_space: DesignSpace,
        total_timesteps: int,
        make_eval_env: Callable[[], gym.Env],
        schedule: Schedule = Schedule(),
        design_optim: AdamConfig = AdamConfig(),
        prune_designs: int = 100,
        histogram_every: int = 0,
        histogram_designs: int = 100,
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
        self.distribution = distribution
        self.design_space = design_space
        self.total_timesteps = int(total_timesteps)
        self.make_eval_env = make_eval_env
        self.schedule = schedule
        self.optimizer = Adam(design_optim, distribution.params.shape)
        self.prune_designs = prune_designs
        self.histogram_every = histogram_every
        self.histogram_designs = histogram_designs
        self.eval_envs = eval_envs
        self.run_dir = None if run_dir is None else RunDir(run_dir)
        self.rng = np.random.default_rng(seed)
        # Progress, saved in checkpoints.
        self.eval_timesteps = 0
        self.design_updates = 0
        self.prunes_done = 0
        self.finetuning = False
        self.next_histogram = 0 if histogram_every else None
        self._episodes: list[tuple[np.ndarray, int, float]] = []
        self._runner: EpisodeRunner | None = None
        self.last_stats: dict[str, float] = {}

    # ------------------------------------------------------------------------------ envs
    def install(self, vec_env) -> None:
        """Give ``vec_env``'s envs their bodies for the current phase (before ``learn()``, too).

        ``learn()`` resets the envs before ``on_training_start``, so the runner calls this on the
        envs first; the first episodes then already come from the distribution.
        """
        if self.finetuning:
            vec_env.env_method("set_design", self.final_design())
        else:
            vec_env.env_method(
                "set_design_sampler", MixtureSampler(self.distribution, self.design_space)
            )

    def final_design(self) -> np.ndarray:
        """The mode of the distribution, in physical units."""
        return self.design_space.denormalize(self.distribution.mode())

    # ----------------------------------------------------------------------------- hooks
    def _on_training_start(self) -> None:
        self.install(self.training_env)
        if self.run_dir is not None and not self.run_dir.has(DESIGN_HISTORY):
            self._record("init")

    def _on_step(self) -> bool:
        dones, infos = self.locals["dones"], self.locals["infos"]
        for done, info in zip(dones, infos):
            if not done:
                continue
            episode, facts = info.get("episode"), info.get("design_info")
            if episode is None or facts is None or "component" not in facts:
                continue  # fine-tuning episodes, or an env without a sampler
            self._episodes.append(
                (np.asarray(facts["u"]), int(facts["component"]), float(episode["r"]))
            )
        return True

    def _on_rollout_start(self) -> None:
        # Called before every rollout, so after every PPO update but the first: the design
        # update follows the policy update, as in the reference.
        t = self.num_timesteps
        phase = self.schedule.phase(t, self.total_timesteps)
        changed = False
        if phase == "design" and self._episodes and not self.finetuning:
            self._update()
            changed = True
        while (
            self.prunes_done < len(self.schedule.prune_at)
            and t >= self.schedule.prune_at[self.prunes_done] * self.total_timesteps
            and not self.finetuning
        ):
            self._prune()
            changed = True
        if phase == "finetune" and not self.finetuning:
            self.finetuning = True
            self._record("finetune")
            changed = True
        if changed:
            self.install(self.training_env)
        self._episodes.clear()  # warm-up episodes, and those of the old distribution
        if self.next_histogram is not None and t >= self.next_histogram:
            self._histogram()
            self.next_histogram = (t // self.histogram_every + 1) * self.histogram_every
        self._log()

    def _on_training_end(self) -> None:
        if self._runner is not None:
            self._runner.close()
            self._runner = None

    # ---------------------------------------------------------------------------- the work
    def _design_lr(self) -> float:
        config = self.optimizer.config
        if not config.linear_decay:
            return config.lr
        start = self.schedule.warmup * self.total_timesteps
        end = (1.0 - self.schedule.finetune) * self.total_timesteps
        remaining = (end - self.num_timesteps) / max(1.0, end - start)
        return config.lr * min(1.0, max(0.0, remaining))

    def _update(self) -> None:
        # Episodes that began before a pruning may come from a component pruned since.
        episodes = [e for e in self._episodes if self.distribution.alive[e[1]]]
        if not episodes:
            return
        us, components, returns = zip(*episodes)
        grad, stats = self.distribution.reinforce_gradient(np.stack(us), components, returns)
        lr = self._design_lr()
        params, norm = self.optimizer.step(self.distribution.params, grad, lr)
        self.distribution.params = params
        self.design_updates += 1
        self.last_stats = {**stats, "grad_norm": norm, "lr": lr}
        self._record("update", **self.last_stats)

    def _prune(self) -> None:
        dist = self.distribution
        scores = np.full(dist.n_components, -np.inf)
        for k in np.flatnonzero(dist.alive):
            designs = self.design_space.from_unit(
                dist.sample_component(k, self.prune_designs, self.rng)
            )
            returns, _ = self._run(designs, deterministic=False)
            scores[k] = float(np.mean(returns))
        removed = dist.prune(np.where(np.isfinite(scores), scores, 0.0))
        self.prunes_done += 1
        # The reference resets both optimizers after a pruning: the surviving components and
        # the policy start fresh moment estimates.
        self.optimizer.reset()
        if self.model is not None:
            self.model.policy.optimizer.state.clear()
        self._record(
            "prune",
            scores=[None if not math.isfinite(s) else s for s in scores.tolist()],
            removed=removed.tolist(),
        )

    def _histogram(self) -> None:
        us = [self.distribution.sample(self.rng)[0] for _ in range(self.histogram_designs)]
        designs = self.design_space.from_unit(np.stack(us))
        if self.finetuning:
            designs = np.repeat(self.final_design()[None], self.histogram_designs, axis=0)
        returns, lengths = self._run(designs, deterministic=False)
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

    def _run(self, designs: np.ndarray, deterministic: bool) -> tuple[np.ndarray, np.ndarray]:
        if self._runner is None:
            self._runner = EpisodeRunner(self.make_eval_env, self.eval_envs)
        returns, lengths = self._runner.run(
            list(designs), policy_actor(self.model, deterministic), self.rng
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
        for key, value in self.last_stats.items():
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
            "next_histogram": self.next_histogram,
            "last_stats": self.last_stats,
            "rng": self.rng.bit_generator.state,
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
        self.next_histogram = state["next_histogram"]
        self.last_stats = dict(state["last_stats"])
        self.rng.bit_generator.state = state["rng"]
