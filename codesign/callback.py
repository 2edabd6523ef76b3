"""The co-design optimizer as a Stable-Baselines3 callback (the paper's Algorithm 1).

The learner (PPO by default, or any SB3 or sb3-contrib algorithm) trains one policy on every
body; :class:`DesignCallback` drives a design learner around it
(:class:`~codesign.design_learner.DesignLearner`) and holds no design logic of its own:

- before training, and whenever the learner says its bodies changed, it has the learner install
  them in the training envs (through ``env_method``, so it reaches envs behind wrappers and in
  subprocesses); in the fine-tuning phase it fixes every env to the learner's final design;
- it tells the learner every finished design-phase episode (Monitor's return, with the body and
  the facts the env's sampler reported) and the clock (:class:`~codesign.clock.DesignClock`);
- at the scheduled points it has the :class:`~codesign.pruning.Pruner` drop the worse half of a
  mixture's components, and every ``histogram_every`` steps the
  :class:`~codesign.histograms.HistogramRecorder` record a reward histogram;
- it writes the learner's state to ``design_history.jsonl`` at every event, logs its metrics
  under ``design/``, and gathers the state of every part for checkpoints.

:class:`CoDesignCallback` is it on the paper's mixture. Episodes of pruning and histograms run
through :class:`~codesign.evaluation.DesignEpisodes`; records go to the run directory through
:class:`~codesign.rundir.RunDir`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from codesign.clock import DesignClock
from codesign.design_learner import (
    DesignContext,
    DesignLearner,
    Episode,
    Now,
    get_design_learner,
)
from codesign.distribution import DesignDistribution
from codesign.evaluation import EVAL_ENVS, DesignEpisodes
from codesign.histograms import HistogramRecorder
from codesign.mixture_learner import NULL_STREAM, MixtureLearner
from codesign.presets import DEFAULT_PRESET, Preset, get_preset
from codesign.pruning import (
    PRUNE_DESIGNS_MAX,
    PRUNE_DESIGNS_MIN,
    Pruner,
    learner_optimizers,
    learner_train_states,
    reset_learner_optimizers,
)
from codesign.rundir import DESIGN_HISTORY, HISTOGRAMS, RunDir
from gym_morph import DesignSpace

__all__ = [
    "CoDesignCallback",
    "DesignCallback",
    "NULL_STREAM",
    "PRUNE_DESIGNS_MAX",
    "PRUNE_DESIGNS_MIN",
    "learner_optimizers",
    "learner_train_states",
    "reset_learner_optimizers",
]


class DesignCallback(BaseCallback):
    """Drives a design learner while PPO (or any SB3 learner) learns the policy.

    Phase changes, pruning and histograms follow the step count, from the start of the design
    phase: the end of the warm-up, or, for a schedule with a ``gate``, the first rollout from
    ``warmup`` on at which the gate is open (at the latest its ``deadline``).

    Args:
        build: Makes the design learner from the run's
            :class:`~codesign.design_learner.DesignContext` (a registry entry's ``build``).
        design_space: The robot's design space.
        total_timesteps: The training budget T that the schedule's fractions refer to.
        make_eval_env: Builds one evaluation env (same id as training, no SB3 wrappers); an
            :class:`~codesign.evaluation.EvalEnv` of a Morph id runs the episodes on the
            batched engine.
        settings: The run's :class:`~codesign.presets.Preset` (None: the ``default`` preset):
            ``schedule``, ``histogram_every``, ``histogram_designs``, ``eval_deterministic``,
            and the learner's own fields.
        eval_envs: Evaluation envs stepped in lockstep.
        run_dir: Where ``design_history.jsonl`` and ``histograms.jsonl`` go; None writes nothing.
        seed: Seeds the run's choices: the evaluation episodes, the designs drawn to score.
        run_seed: The run's seed, which the learner's initial state may come from (None: seed).
        prunes: Whether the schedule prunes the learner's mixture (a MixtureLearner's).
        verbose: SB3 verbosity.
    """

    def __init__(
        self,
        build: Callable[[DesignContext], DesignLearner],
        design_space: DesignSpace,
        total_timesteps: int,
        make_eval_env: Callable[[], gym.Env],
        *,
        settings: Preset | None = None,
        eval_envs: int = EVAL_ENVS,
        run_dir: str | RunDir | None = None,
        seed: int = 0,
        run_seed: int | None = None,
        prunes: bool = False,
        verbose: int = 0,
    ) -> None:
        super().__init__(verbose)
        settings = get_preset(DEFAULT_PRESET) if settings is None else settings
        self.settings = settings
        self.design_space = design_space
        self.total_timesteps = int(total_timesteps)
        self.make_eval_env = make_eval_env
        self.schedule = settings.schedule
        self.clock = DesignClock(self.schedule, self.total_timesteps)
        self.run_dir = None if run_dir is None else RunDir(run_dir)
        self.rng = np.random.default_rng(seed)
        self.context = DesignContext(
            space=design_space, settings=settings, total_timesteps=self.total_timesteps,
            seed=seed if run_seed is None else run_seed, choice_seed=seed, rng=self.rng,
            clock=self.clock, record=self._record,
        )  # fmt: skip
        self.learner = build(self.context)
        self.episodes = DesignEpisodes(
            make_eval_env, eval_envs, settings.eval_deterministic, self.rng
        )
        self.pruner = Pruner(self.learner, self.context, self.episodes) if prunes else None
        self.histograms = (
            HistogramRecorder(self.learner, self.context, self.episodes, self.run_dir)
            if settings.histogram_every and hasattr(self.learner, "sample_designs")
            else None
        )
        self.finetuning = False
        # The env's episode limit, which the gate measures against.
        self._episode_limit: int | None = None

    # ------------------------------------------------------------------------------ envs
    def install(self, vec_env: Any) -> None:
        """Give ``vec_env``'s envs their bodies for the current phase (before ``learn()``, too).

        ``learn()`` resets the envs before ``on_training_start``, so the runner calls this on the
        envs first; the first episodes then already come from the learner.
        """
        if self.finetuning:
            vec_env.env_method("set_design", self.final_design())
        else:
            self.learner.install(vec_env)

    def final_design(self) -> np.ndarray:
        """The learner's final design, in physical units."""
        return self.learner.final_design()

    @property
    def eval_timesteps(self) -> int:
        """Evaluation steps spent so far: pruning, histograms and the learner's own."""
        return self.episodes.timesteps + int(getattr(self.learner, "eval_timesteps", 0))

    @property
    def design_start(self) -> int | None:
        """The step at which the design phase began (None: not yet)."""
        return self.clock.design_start

    def phase(self) -> str:
        """``"warmup"``, ``"design"`` or ``"finetune"`` now (a closed gate keeps the warm-up)."""
        return self.clock.phase(self.num_timesteps)

    def _now(self) -> Now:
        return Now(self.num_timesteps, self.phase(), self.clock)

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
        finished = []
        for done, info in zip(self.locals["dones"], self.locals["infos"]):
            episode, facts = info.get("episode"), info.get("design_info")
            if done and episode is not None and facts is not None:
                finished.append(
                    Episode(info.get("design"), facts, float(episode["r"]), int(episode["l"]))
                )
        if not self.finetuning and self.learner.tell(finished, self._now()):
            self.install(self.training_env)
        return True

    def _on_rollout_start(self) -> None:
        # Called before every rollout: after every PPO update but the first (for an off-policy
        # learner, every few steps).
        t = self.num_timesteps
        if self.clock.design_start is None:
            self._check_design_start()
        now = self._now()
        changed = self.learner.on_rollout(now)
        if self.pruner is not None and now.phase != "warmup" and not self.finetuning:
            while self.pruner.due(t, self.clock):
                self.pruner.prune(self.model)
                changed = True
        if now.phase == "finetune" and not self.finetuning:
            self.finetuning = True
            self.learner.finetune(now)
            self._record("finetune")
            changed = True
        if changed:
            self.install(self.training_env)
        if self.histograms is not None and self.histograms.due(t):
            final = self.final_design() if self.finetuning else None
            self.histograms.record(t, self.model, final)
        self._log()

    def _on_training_end(self) -> None:
        self.episodes.close()

    # ------------------------------------------------------------------------- the clock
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
        t = self.num_timesteps
        if t < self.schedule.warmup * self.total_timesteps:
            return
        value = self.gate_value()
        reason = self.clock.start_reason(t, value)
        if reason is None:
            return
        self.clock.design_start = int(t)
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

    # ------------------------------------------------------------------------ bookkeeping
    def _log(self) -> None:
        for key, value in self.learner.metrics().items():
            self.logger.record(f"design/{key}", value)
        self.logger.record("design/eval_timesteps", self.eval_timesteps)
        gate = self.gate_value()
        if gate is not None:
            self.logger.record("design/gate", gate)

    def _record(self, event: str, **extra: Any) -> None:
        if self.run_dir is None:
            return
        self.run_dir.append(
            DESIGN_HISTORY,
            {
                "timesteps": self.num_timesteps,
                "event": event,
                **self.learner.describe(),
                **extra,
            },
        )

    # ----------------------------------------------------------------------- checkpoints
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue: the learner's state, the clock, the parts' counters,
        the generator of choices."""
        return {
            **self.learner.state_dict(),
            "eval_timesteps": self.episodes.timesteps,
            "prunes_done": 0 if self.pruner is None else self.pruner.prunes_done,
            "finetuning": self.finetuning,
            "design_start": self.clock.design_start,
            "next_histogram": None if self.histograms is None else self.histograms.next,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""
        self.learner.load_state_dict(state)
        self.episodes.timesteps = int(state["eval_timesteps"])
        if self.pruner is not None:
            self.pruner.prunes_done = int(state["prunes_done"])
        self.finetuning = bool(state["finetuning"])
        # Checkpoints from before gated schedules hold no start; a clock schedule's is its
        # warm-up's end (it decides no phase, only whether the start is still to be recorded).
        start = state.get("design_start", self.schedule.warmup * self.total_timesteps)
        self.clock.design_start = None if start is None else int(start)
        if self.histograms is not None:
            self.histograms.next = state["next_histogram"]
        self.rng.bit_generator.state = state["rng"]


class CoDesignCallback(DesignCallback):
    """The paper's co-design: :class:`DesignCallback` on a Gaussian mixture
    (:class:`~codesign.mixture_learner.MixtureLearner`), pruned by halves.

    Args:
        distribution: The mixture to learn (modified in place).
        design_space: The robot's design space (for physical units and names).
        total_timesteps: The training budget T that the schedule's fractions refer to.
        make_eval_env: Builds one evaluation env (see :class:`DesignCallback`).
        settings: The run's :class:`~codesign.presets.Preset` (None: the ``default`` preset);
            its ``design_learning`` is ``reinforce``, ``null`` or ``frozen``.
        eval_envs: Evaluation envs stepped in lockstep.
        run_dir: Where ``design_history.jsonl`` and ``histograms.jsonl`` go; None writes nothing.
        seed: Seeds the evaluation episodes (and the per-rollout designs).
        verbose: SB3 verbosity.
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
        if distribution.dim != design_space.dim:
            raise ValueError(
                f"the distribution has {distribution.dim} dimensions, "
                f"the design space {design_space.dim}"
            )
        settings = get_preset(DEFAULT_PRESET) if settings is None else settings
        entry = get_design_learner(settings.design_learning)
        if entry.name not in ("reinforce", "null", "frozen"):
            raise ValueError(
                f"CoDesignCallback learns a mixture; design_learning={entry.name!r} is another "
                "learner: use DesignCallback(get_design_learner(name).builder(), ...)"
            )
        super().__init__(
            lambda context: MixtureLearner(distribution, context, learning=entry.name),
            design_space, total_timesteps, make_eval_env, settings=settings,
            eval_envs=eval_envs, run_dir=run_dir, seed=seed, prunes=entry.prunes,
            verbose=verbose,
        )  # fmt: skip

    @property
    def distribution(self) -> DesignDistribution:
        """The mixture being learned."""
        return self.learner.distribution
