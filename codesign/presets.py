"""Every hyperparameter of a run, in one place: :class:`Preset`, :class:`Schedule`, :data:`PRESETS`.

The co-design optimizer and the baselines import these; nothing else defines them. The
evaluation protocol's constants live with the protocol (:mod:`codesign.evaluation`), the
learners with theirs (:mod:`codesign.learners`). :func:`resolve_settings` is the one way a run's
settings are made (a preset, overrides, or the settings a run directory saved). A preset is
frozen all the way down: changing a field makes a new one (:meth:`Preset.replace`).

- ``paper``: the reference implementation's values (``docs/reference.md``, "PPO settings of the
  reference" and "Design distribution and its update"), made for 1e9 steps.
- ``default``: for 1-5M steps on a small machine. It differs from ``paper`` in the PPO rollout
  and update (``n_steps`` 256, ``batch_size`` 256, ``n_epochs`` 10, constant learning rate 3e-4,
  constant clip range, no value clipping, SB3's Adam) and in the design learning (the step-size
  rule, batches of 64 episodes, every component at the default body, a 20% warm-up): the
  evidence is in ``results/design-learning/README.md``.
- ``fast``: ``default``'s design learning with a learner that costs about half as much per
  step (16 x 128-step rollouts, minibatches of 512, 2 x 64 nets, fused Adam), which learns worse
  at 1M steps: ``results/throughput-1m/README.md``.
- ``small``: for budgets up to 5e5 steps (the demo's); see its entry below.
"""

from __future__ import annotations

import dataclasses
import inspect
import typing
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.noise import NormalActionNoise

from codesign.design_learner import DESIGN_LEARNERS, get_design_learner
from codesign.distribution import INIT_STD, AdamConfig
from codesign.evaluation import EVAL_DETERMINISTIC, EVAL_EPISODES, STOCHASTIC_EVAL_EPISODES
from codesign.frozen import freeze, thaw
from codesign.learners import (
    ACTIVATIONS,
    DEFAULT_ALGO,
    OFF_POLICY_SETTINGS,
    PPO_FIELDS,
    Learner,
    get_learner,
    linear,
    parse_schedule,
)

#: The paper's design learners (``Preset.design_learning``; every registered one is allowed,
#: :data:`~codesign.design_learner.DESIGN_LEARNERS`): ``reinforce`` is the method; the
#: other two are its controls, which keep everything else of a run. ``null`` permutes the
#: returns of every design batch at random before the update (the design moves, by noise
#: alone: what the schedule, pruning and the curriculum of bodies give without the signal);
#: ``frozen`` makes no design update and no pruning (one policy trained on the initial mixture,
#: then fine-tuned at its mode).
DESIGN_LEARNINGS = ("reinforce", "null", "frozen")

#: The gates a :class:`Schedule` can wait on before its design phase (``Schedule.gate``).
GATES = ("length",)


@dataclass(frozen=True)
class Schedule:
    """When the design distribution is frozen, learned, pruned and fixed, as budget fractions.

    By default the clock alone decides. With a ``gate`` the warm-up lasts until the policy
    passes it (checked before every rollout from ``warmup`` on), or until ``deadline``,
    whichever comes first; the prunings and the start of fine-tuning move by the same delay, so
    the design phase keeps its length and fine-tuning is what gets shorter.

    Attributes:
        warmup: First fraction of the budget: the policy learns, designs are sampled, the
            distribution does not move. With a gate: the shortest warm-up.
        prune_at: Fractions at which the worse half of the alive components is dropped.
        finetune: Last fraction: every env uses the mode design and only the policy learns.
            With a gate: the longest fine-tuning (the delay comes out of it).
        gate: None (the clock alone) or ``"length"``: the mean length of the last training
            episodes over the mixture (Monitor's window of 100) reaches ``gate_level`` times
            the env's episode limit; so the design is scored by a policy that stays up, whose
            returns then rank the bodies by how they move rather than by how long they last.
        gate_level: The gate's threshold, a fraction of the episode limit.
        deadline: With a gate: the latest fraction at which the design phase starts.
    """

    warmup: float = 0.1
    prune_at: tuple[float, ...] = (0.2, 0.3, 0.4)
    finetune: float = 0.1
    gate: str | None = None
    gate_level: float = 0.5
    deadline: float | None = None

    def validate(self, total_timesteps: int, rollout_size: int) -> None:
        """Check the fractions and that each phase holds at least one PPO rollout (with a gate,
        at the deadline too).

        Raises:
            ValueError: With what is wrong and the smallest budget that would do.
        """
        fractions = [self.warmup, *self.prune_at, 1.0 - self.finetune]
        if not (0.0 <= self.warmup and 0.0 <= self.finetune and self.warmup + self.finetune < 1):
            raise ValueError(
                f"schedule warmup={self.warmup} and finetune={self.finetune} must be >= 0 and "
                "sum to less than 1"
            )
        if any(b < a for a, b in zip(fractions, fractions[1:])):
            raise ValueError(
                f"schedule prune_at={self.prune_at} must be increasing and lie between "
                f"warmup={self.warmup} and 1 - finetune={1 - self.finetune}"
            )
        self._validate_gate()
        latest = self.shifted(self.deadline - self.warmup) if self.gate else self
        design_phase = 1.0 - latest.finetune - latest.warmup
        shortest = min(f for f in (self.warmup, design_phase, latest.finetune) if f > 0)
        needed = int(-(-rollout_size // shortest))  # ceil
        if total_timesteps < needed:
            raise ValueError(
                f"total_timesteps={total_timesteps} is too small for this schedule: every phase "
                f"needs at least one rollout of the learner ({rollout_size} steps: n_envs x "
                f"n_steps, or n_envs for an off-policy learner); use at least {needed} steps, or "
                "fewer envs or steps per rollout"
            )

    def _validate_gate(self) -> None:
        if self.gate is None:
            if self.deadline is not None:
                raise ValueError(
                    f"schedule deadline={self.deadline} needs a gate to wait on; set gate to "
                    f"one of {list(GATES)}, or drop the deadline"
                )
            return
        if self.gate not in GATES:
            raise ValueError(f"schedule gate={self.gate!r} is not one of {list(GATES)} (or None)")
        if not 0 < self.gate_level <= 1:
            raise ValueError(
                f"schedule gate_level={self.gate_level} must be in (0, 1]: a fraction of the "
                "episode limit"
            )
        if self.deadline is None:
            raise ValueError(
                f"schedule gate={self.gate!r} needs a deadline, the latest budget fraction at "
                f"which the design phase starts (between warmup={self.warmup} and "
                f"warmup + finetune={self.warmup + self.finetune}), e.g. "
                f'{{"deadline": {round(self.warmup + self.finetune / 2, 3)}}}'
            )
        if not self.warmup <= self.deadline < self.warmup + self.finetune:
            raise ValueError(
                f"schedule deadline={self.deadline} must be at least warmup={self.warmup} and "
                f"less than warmup + finetune={self.warmup + self.finetune}, so that a run whose "
                "gate never opens still fine-tunes a body"
            )

    def shifted(self, delay: float) -> Schedule:
        """The clock schedule of a design phase that starts ``delay`` (a budget fraction) after
        ``warmup``: every phase change moves by it, fine-tuning is that much shorter."""
        return Schedule(
            warmup=self.warmup + delay,
            prune_at=tuple(p + delay for p in self.prune_at),
            finetune=self.finetune - delay,
        )

    def phase(self, timesteps: int, total_timesteps: int) -> str:
        """``"warmup"``, ``"design"`` or ``"finetune"`` at ``timesteps`` of the budget, by the
        clock (a gated schedule's phase is the callback's, :meth:`CoDesignCallback.phase`)."""
        if timesteps < self.warmup * total_timesteps:
            return "warmup"
        if timesteps < (1.0 - self.finetune) * total_timesteps:
            return "design"
        return "finetune"


@dataclass(frozen=True)
class Preset:
    """A complete hyperparameter set for co-design training (and the baselines' learner).

    Attributes:
        name: Preset name.
        algo: The learner, a name in :data:`LEARNERS` (``ppo``, ``a2c``, ``trpo``,
            ``recurrent_ppo``, ``sac``, ``td3``, ``tqc``, ``crossq``).
        algo_kwargs: Keyword arguments of the learner's class, on top of its settings (for
            ``ppo``, those made from the fields below), e.g. ``{"learning_starts": 1000}``.
        save_replay_buffer: Checkpoints hold an off-policy learner's replay buffer, so that a
            resumed run continues where it stopped (off: a resumed run refills it).
        n_envs: Parallel environments (the paper's 8).
        n_steps: Steps per env per PPO rollout (this and the fields down to ``log_std_init``
            are PPO's; any other learner's go in ``algo_kwargs``).
        batch_size: PPO minibatch size.
        n_epochs: PPO epochs per rollout.
        learning_rate: PPO Adam learning rate (initial value when decayed).
        lr_decay: Decay the learning rate (and the clip range, if ``clip_decay``) linearly to 0.
        clip_range: PPO clip range.
        clip_decay: Decay the clip range with the learning rate.
        clip_range_vf: Value-function clip range, or None.
        ent_coef: Entropy bonus.
        vf_coef: Value loss weight.
        gamma: Discount.
        gae_lambda: GAE lambda.
        max_grad_norm: PPO gradient-norm clip.
        adam_betas: PPO Adam betas.
        adam_eps: PPO Adam epsilon.
        adam_fused: PPO's Adam as torch's fused kernel (``torch.optim.Adam(fused=True)``): the
            same update in one call instead of a loop over the parameters, 15-20% of PPO's
            update time on a CPU, different in the last bits of the floats
            (``benchmarks/README.md``).
        net_arch: Hidden layers of the separate policy and value MLPs (tanh).
        log_std_init: Initial log std of the state-independent Gaussian policy.
        clip_obs: Normalized observations are clipped to +- this.
        norm_reward: Normalize rewards (the paper did not).
        n_components: Mixture components at the start.
        init: Initial means: ``"uniform"`` in [-0.8, 0.8] or ``"default"`` (the default design).
        init_std: Initial standard deviation of every component and dimension, normalized units
            (the paper's 0.577: one component spans the bounds).
        design_optim: Adam for the design distribution.
        schedule: Budget fractions of the phases.
        design_batch: Finished episodes per design update (they accumulate across rollouts);
            with ``design_per_rollout``, designs per update.
        design_per_rollout: The reference's batches: one design per env per rollout, the mean
            return of its episodes one sample, at most one update per rollout (on-policy).
        prune_designs: Designs sampled per alive component at each pruning, one episode each;
            None scales them with the budget (``prune_budget``).
        prune_budget: With ``prune_designs=None``: the fraction of the budget that all the
            prunings together may spend on their episodes.
        histogram_designs: Designs per reward histogram.
        histogram_every: Steps between reward histograms (0: none).
        design_learning: The design learner (a name of
            :data:`~codesign.design_learner.DESIGN_LEARNERS`): ``reinforce`` (the method), a
            control, ``null`` (the returns of every design batch permuted at random) or
            ``frozen`` (no design update, no pruning), or a plugin's; see
            :data:`DESIGN_LEARNINGS`.
        eval_episodes: Episodes of the final evaluation.
        eval_deterministic: The protocol's action mode: pruning, reward histograms and the
            final score act with the policy's mean action (False: sampled actions).
        stochastic_eval_episodes: Final-evaluation episodes with sampled actions, reported as
            ``stochastic_return_mean`` beside the protocol's score (0: none).
    """

    name: str
    algo: str = DEFAULT_ALGO
    algo_kwargs: dict[str, Any] = field(default_factory=dict)
    save_replay_buffer: bool = True
    n_envs: int = 8
    n_steps: int = 256
    batch_size: int = 256
    n_epochs: int = 10
    learning_rate: float = 3e-4
    lr_decay: bool = False
    clip_range: float = 0.2
    clip_decay: bool = False
    clip_range_vf: float | None = None
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    gamma: float = 0.99
    gae_lambda: float = 0.95
    max_grad_norm: float = 0.5
    adam_betas: tuple[float, float] = (0.9, 0.999)
    adam_eps: float = 1e-5
    adam_fused: bool = False
    net_arch: tuple[int, ...] = (128, 128, 128)
    log_std_init: float = 0.0
    clip_obs: float = 5.0
    norm_reward: bool = False
    n_components: int = 8
    init: str = "uniform"
    init_std: float = INIT_STD
    design_optim: AdamConfig = field(default_factory=AdamConfig)
    schedule: Schedule = field(default_factory=Schedule)
    design_batch: int = 1
    design_per_rollout: bool = False
    prune_designs: int | None = 100
    prune_budget: float = 0.03
    histogram_designs: int = 100
    histogram_every: int = 0
    eval_episodes: int = EVAL_EPISODES
    eval_deterministic: bool = EVAL_DETERMINISTIC
    stochastic_eval_episodes: int = STOCHASTIC_EVAL_EPISODES
    design_learning: str = "reinforce"

    def __post_init__(self) -> None:
        # Frozen all the way down: a preset cannot be changed through its algo_kwargs.
        object.__setattr__(self, "algo_kwargs", freeze(self.algo_kwargs))

    @property
    def learner(self) -> Learner:
        """The learner ``algo`` names."""
        return get_learner(self.algo)

    @property
    def rollout_size(self) -> int:
        """Steps per iteration of the learner: ``n_envs`` x its ``n_steps`` (on-policy) or
        ``train_freq`` (off-policy)."""
        kwargs = self._learner_settings()
        per_env = kwargs["n_steps"] if self.learner.on_policy else kwargs["train_freq"]
        if isinstance(per_env, (list, tuple)):  # SB3's (frequency, "step")
            per_env = per_env[0]
        return self.n_envs * int(per_env)

    def validate(self) -> None:
        """Raise ValueError on a negative, zero or inconsistent setting."""
        positive = {
            "n_envs": self.n_envs,
            "n_steps": self.n_steps,
            "batch_size": self.batch_size,
            "n_epochs": self.n_epochs,
            "learning_rate": self.learning_rate,
            "clip_range": self.clip_range,
            "n_components": self.n_components,
            "design_batch": self.design_batch,
            "prune_designs": 1 if self.prune_designs is None else self.prune_designs,
            "histogram_designs": self.histogram_designs,
            "eval_episodes": self.eval_episodes,
        }
        for key, value in positive.items():
            if not value > 0:
                raise ValueError(f"{key}={value} must be positive")
        for key in (
            "ent_coef",
            "vf_coef",
            "max_grad_norm",
            "histogram_every",
            "stochastic_eval_episodes",
        ):
            if getattr(self, key) < 0:
                raise ValueError(f"{key}={getattr(self, key)} must be >= 0")
        if not (0 < self.gamma <= 1 and 0 <= self.gae_lambda <= 1):
            raise ValueError(f"gamma={self.gamma} must be in (0, 1] and gae_lambda in [0, 1]")
        learner = get_learner(self.algo)
        if not isinstance(self.algo_kwargs, Mapping):
            raise ValueError(
                f"algo_kwargs={self.algo_kwargs!r} must be a mapping such as "
                '{"learning_starts": 1000}'
            )
        accepted = set(inspect.signature(learner.load()).parameters) - {"policy", "env"}
        unknown = sorted(set(self.algo_kwargs) - accepted - {"action_noise_std"})
        if unknown:
            raise ValueError(
                f"algo_kwargs {unknown} are not keywords of {learner.class_name} "
                f"(algo={self.algo!r}); valid: {sorted(accepted)}"
            )
        if self.design_per_rollout and not learner.on_policy:
            raise ValueError(
                f"design_per_rollout (the reference's one design per env per rollout) needs an "
                f"on-policy learner; {self.algo} is off-policy: use design_batch instead"
            )
        if self.learner.ppo_fields and self.batch_size > self.rollout_size:
            raise ValueError(
                f"batch_size={self.batch_size} is larger than a rollout "
                f"(n_envs x n_steps = {self.rollout_size})"
            )
        if self.init not in ("uniform", "default"):
            raise ValueError(f"init={self.init!r} must be 'uniform' or 'default'")
        if not self.init_std > 0:
            raise ValueError(f"init_std={self.init_std} must be positive (0.577 spans the bounds)")
        lr, travel = self.design_optim.lr, self.design_optim.travel
        if lr is not None and lr <= 0:
            raise ValueError(f"design_optim.lr={lr} must be positive (or None: the rule)")
        if not travel > 0:
            raise ValueError(f"design_optim.travel={travel} must be positive")
        if self.design_learning not in DESIGN_LEARNERS:
            try:
                get_design_learner(self.design_learning)  # "module:name" registers it
            except ValueError as err:
                raise ValueError(f"design_learning={self.design_learning!r}: {err}") from None
        if not 0 < self.prune_budget < 1:
            raise ValueError(f"prune_budget={self.prune_budget} must be in (0, 1)")

    def replace(self, **changes: Any) -> Preset:
        """A copy with some fields changed.

        ``schedule`` and ``design_optim`` take dicts of their own fields too (the others keep
        their values), and lists are taken for tuples, so JSON and TOML values work as they are.
        """
        names = [f.name for f in dataclasses.fields(self)]
        unknown = set(changes) - set(names)
        if unknown:
            raise ValueError(f"unknown setting(s) {sorted(unknown)}; valid: {names}")
        hints = typing.get_type_hints(Preset)
        for key, value in changes.items():
            current = getattr(self, key)
            if dataclasses.is_dataclass(current) and isinstance(value, Mapping):
                changes[key] = _replace_fields(current, value)
            else:
                changes[key] = _coerce(hints[key], value)
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Preset:
        """The inverse of :meth:`to_dict` (a preset saved in a run's ``config.json``)."""
        if "name" not in data:
            raise ValueError(f"a saved preset needs a name; got keys {sorted(data)}")
        rest = {k: v for k, v in data.items() if k != "name"}
        return cls(name=data["name"]).replace(**rest)

    def learner_kwargs(
        self, action_space: Any = None, total_timesteps: int | None = None
    ) -> dict[str, Any]:
        """Keyword arguments of the learner's class (but the policy and the env).

        Args:
            action_space: The env's action space (needed for ``action_noise_std``).
            total_timesteps: The budget: a replay buffer is never made larger than it (the
                same learning, less memory and smaller checkpoints).
        """
        kwargs = self._learner_settings()
        noise_std = kwargs.pop("action_noise_std", None)
        if noise_std is not None:
            if action_space is None:
                raise ValueError(f"{self.algo}'s action noise needs the env's action space")
            dim = int(np.prod(action_space.shape))
            kwargs["action_noise"] = NormalActionNoise(np.zeros(dim), noise_std * np.ones(dim))
        lr = kwargs.get("learning_rate")
        if isinstance(lr, str):
            kwargs["learning_rate"] = parse_schedule(lr)
        policy_kwargs = dict(kwargs.get("policy_kwargs") or {})
        if isinstance(policy_kwargs.get("activation_fn"), str):
            name = policy_kwargs["activation_fn"]
            if name not in ACTIVATIONS:
                raise ValueError(
                    f"activation_fn={name!r} is unknown; choose one of {sorted(ACTIVATIONS)}"
                )
            policy_kwargs["activation_fn"] = ACTIVATIONS[name]
        if policy_kwargs:
            kwargs["policy_kwargs"] = policy_kwargs
        if not self.learner.on_policy and total_timesteps is not None:
            kwargs["buffer_size"] = int(min(kwargs.get("buffer_size", 1_000_000), total_timesteps))
        return kwargs

    def _learner_settings(self) -> dict[str, Any]:
        # The learner's settings with algo_kwargs on top (policy_kwargs merged key by key).
        learner = get_learner(self.algo)
        if learner.ppo_fields:
            base = self.ppo_kwargs()
        else:
            base = {**(OFF_POLICY_SETTINGS if not learner.on_policy else {}), **learner.settings}
        extra = thaw(self.algo_kwargs)
        policy_kwargs = {**base.get("policy_kwargs", {}), **extra.pop("policy_kwargs", {})}
        merged = {**thaw(base), **extra}
        if policy_kwargs:
            merged["policy_kwargs"] = thaw(policy_kwargs)
        return merged

    def ppo_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for ``stable_baselines3.PPO`` (policy ``"MlpPolicy"``)."""
        lr: Any = linear(self.learning_rate) if self.lr_decay else self.learning_rate
        clip: Any = linear(self.clip_range) if self.clip_decay else self.clip_range
        clip_vf: Any = self.clip_range_vf
        if clip_vf is not None and self.clip_decay:
            clip_vf = linear(clip_vf)
        arch = list(self.net_arch)
        return {
            "n_steps": self.n_steps,
            "batch_size": self.batch_size,
            "n_epochs": self.n_epochs,
            "learning_rate": lr,
            "clip_range": clip,
            "clip_range_vf": clip_vf,
            "ent_coef": self.ent_coef,
            "vf_coef": self.vf_coef,
            "gamma": self.gamma,
            "gae_lambda": self.gae_lambda,
            "max_grad_norm": self.max_grad_norm,
            "normalize_advantage": True,
            "policy_kwargs": {
                "net_arch": {"pi": arch, "vf": arch},
                "activation_fn": torch.nn.Tanh,
                "log_std_init": self.log_std_init,
                "ortho_init": True,  # the policy head starts small (gain 0.01), as the paper's
                "optimizer_kwargs": {
                    "betas": self.adam_betas,
                    "eps": self.adam_eps,
                    **({"fused": True} if self.adam_fused else {}),
                },
            },
        }

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready, changeable copy of every setting."""
        return thaw(dataclasses.asdict(self))


#: The :class:`Preset` fields of the design learning (the distribution, its updates, pruning,
#: the reward histograms): co-design's alone; a fixed-design run ignores them.
DESIGN_FIELDS = (
    "n_components",
    "init",
    "init_std",
    "design_optim",
    "schedule",
    "design_batch",
    "design_per_rollout",
    "prune_designs",
    "prune_budget",
    "histogram_designs",
    "histogram_every",
    "design_learning",
)


#: The fields of a :class:`Preset` that make its learner: its class, hyperparameters, network
#: and observation statistics (every field but the design learning's, the final score's, the
#: name and a checkpoint option). A run that starts from another's checkpoint (``init``) keeps
#: the learner it loads, so these must be the same in both.
LEARNER_FIELDS: tuple[str, ...] = tuple(
    f.name
    for f in dataclasses.fields(Preset)
    if f.name not in DESIGN_FIELDS
    and f.name not in ("name", "save_replay_buffer")
    and not f.name.startswith(("eval_", "stochastic_eval_"))
)

#: The preset a run uses unless told otherwise.
DEFAULT_PRESET = "default"

PRESETS: dict[str, Preset] = {
    "paper": Preset(
        name="paper",
        n_envs=8,
        n_steps=1024,
        batch_size=512,
        n_epochs=4,
        learning_rate=1e-4,
        lr_decay=True,
        clip_range=0.2,
        clip_decay=True,
        clip_range_vf=0.2,
        adam_betas=(0.95, 0.999),
        adam_eps=1e-5,
        design_optim=AdamConfig(lr=1e-3),
        # One design per env per rollout, one update per rollout (8 designs per update).
        design_per_rollout=True,
        design_batch=1,
        prune_designs=100,
        histogram_every=5_000_000,
    ),
    "default": Preset(
        name="default",
        # The step-size rule instead of a hand-set rate (MixtureLearner.design_lr), with half a
        # component's width per interval: at 1M steps a full width let single intervals carry
        # Hopper components to the bound of the foot (results/design-learning/README.md, arms (d)
        # and (e)).
        design_optim=AdamConfig(lr=None, travel=0.5),
        # Every component starts at the default design (the reference's option; it beat
        # uniform means in the mean in a 1M-step pilot, results/design-learning/README.md).
        init="default",
        # 64 episodes per update: the split-half cosine measured a signal-to-noise ratio of
        # about 0.003-0.01 per episode, so a batch of 64 points at the true gradient with a
        # cosine of about 0.4-0.6.
        design_batch=64,
        # Phases for budgets of 1e5-1e7 steps: a 20% warm-up, so that the returns reward moving
        # rather than merely staying up when designs start to be scored by them (with updates
        # from 5%, the Hopper's foot went to its bound and its policy to standing still), the
        # prunings every 5% after it, and the last half to fine-tune the policy on the chosen
        # body (results/design-learning/README.md).
        schedule=Schedule(warmup=0.2, prune_at=(0.3, 0.35, 0.4), finetune=0.5),
        # Pruning scaled to 2% of the budget; no reward histograms (turn them on for analysis).
        prune_designs=None,
        prune_budget=0.02,
        histogram_designs=100,
        histogram_every=0,
    ),
    "small": Preset(
        name="small",
        # For budgets up to 5e5 steps (the demo's 4e5): a policy of 2 x 64 (a quarter of the
        # default's update cost per step, and at these budgets it learned faster), the mixture
        # spread over the bounds and moved early (a 5% warm-up, prunings at 10-15-20%) with a
        # component's full width per interval, and the last half to fine-tune on the chosen
        # body. Measured on the Hopper: results/demo/README.md.
        net_arch=(64, 64),
        init="uniform",
        design_optim=AdamConfig(lr=None, travel=1.0),
        design_batch=16,
        schedule=Schedule(warmup=0.05, prune_at=(0.1, 0.15, 0.2), finetune=0.5),
        prune_designs=None,
        prune_budget=0.03,
        histogram_every=0,
    ),
}


# The default's design learning and schedule with a cheaper learner (issue 20): the same
# 2,048-step rollouts from 16 envs of 128 steps (one policy call per 16 env steps), minibatches
# of 512 (40 gradient steps per rollout instead of 80), a policy and value net of 2 x 64
# (Stable-Baselines3's default for MuJoCo; the small preset's) and torch's fused Adam. What it
# costs and learns: results/throughput-1m/README.md.
PRESETS["fast"] = dataclasses.replace(
    PRESETS["default"],
    name="fast",
    n_envs=16,
    n_steps=128,
    batch_size=512,
    net_arch=(64, 64),
    adam_fused=True,
)


def get_preset(name: str) -> Preset:
    """The preset called ``name``."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {sorted(PRESETS)}")
    return PRESETS[name]


def resolve_settings(
    preset: str | Preset | Mapping[str, Any] = DEFAULT_PRESET, **overrides: Any
) -> Preset:
    """The settings of a run: a preset with some fields changed, validated.

    The co-design runner and the baselines' trainer both make their settings here.

    Args:
        preset: A preset name, a :class:`Preset`, or a preset saved by :meth:`Preset.to_dict`
            (a run directory's ``config.json["preset"]``).
        **overrides: :class:`Preset` fields; None values are ignored (a CLI flag not given).

    Raises:
        ValueError: On an unknown preset or field, or a bad value.
    """
    if isinstance(preset, str):
        base = get_preset(preset)
    elif isinstance(preset, Preset):
        base = preset
    else:
        base = Preset.from_dict(preset)
    given = {k: v for k, v in overrides.items() if v is not None}
    settings = base.replace(**given)
    if not settings.learner.ppo_fields:
        ppo_only = sorted(
            k for k in given if k in PPO_FIELDS and getattr(settings, k) != getattr(base, k)
        )
        if ppo_only:
            raise ValueError(
                f"{ppo_only} are PPO's settings and do not apply to algo={settings.algo!r}; "
                f"give that learner's as algo_kwargs (--algo-kwargs "
                f"'{{\"{ppo_only[0]}\": ...}}'), see codesign.presets.LEARNERS"
            )
    settings.validate()
    return settings


def _coerce(hint: Any, value: Any) -> Any:
    # JSON and TOML have lists where the dataclasses have tuples.
    if isinstance(value, list) and typing.get_origin(hint) is tuple:
        return tuple(value)
    return value


def _replace_fields(current: Any, changes: Mapping[str, Any]) -> Any:
    names = [f.name for f in dataclasses.fields(current)]
    unknown = set(changes) - set(names)
    if unknown:
        kind = type(current).__name__
        raise ValueError(f"unknown {kind} setting(s) {sorted(unknown)}; valid: {names}")
    hints = typing.get_type_hints(type(current))
    return dataclasses.replace(current, **{k: _coerce(hints[k], v) for k, v in changes.items()})
