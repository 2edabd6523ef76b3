"""The learners co-design and the baselines can train with: SB3 and sb3-contrib algorithms.

:data:`LEARNERS` (chosen by a preset's ``algo``): ``ppo`` (default), ``ppo_compiled`` (SB3's
PPO with its update compiled by JAX, :mod:`codesign.compiled_ppo`; the ``sbx`` extra), ``a2c``,
``trpo`` and ``recurrent_ppo`` on-policy; ``sac``, ``td3``, ``tqc`` and ``crossq``
off-policy, and the same off-policy algorithms in JAX from SBX (``sbx_sac``, ``sbx_tqc``,
``sbx_crossq``: the optional extra ``pip install "gym-morph[sbx]"``; SBX subclasses SB3's base
classes, so the callbacks, vector envs, checkpoints and evaluation are the same). PPO's
hyperparameters are a preset's own fields (:data:`PPO_FIELDS` of :mod:`codesign.presets`); every
other learner starts from RL Baselines3 Zoo's MuJoCo settings, as :class:`Learner` ``settings``
say (file and entry in ``source``), and a preset's ``algo_kwargs`` changes any of them. What
each costs and learns at small budgets: ``results/learners/README.md``.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import torch

from codesign.frozen import freeze


@dataclass(frozen=True)
class Learner:
    """An SB3 or sb3-contrib algorithm that co-design and the baselines can train with.

    Attributes:
        name: The name ``algo`` takes (``"sac"``).
        package: ``"stable_baselines3"``, ``"sb3_contrib"`` or ``"sbx"``.
        class_name: The algorithm's class in that package (``"SAC"``).
        on_policy: Whether it learns from its own rollouts only (no replay buffer).
        policy: The policy class name it is built with.
        settings: Keyword arguments of the class beyond its own defaults. Two keys are ours:
            ``action_noise_std`` (a Gaussian action noise of that standard deviation, for
            TD3) and learning rates written ``"lin_X"`` (linear decay from X to 0, the Zoo's
            notation).
        source: Where ``settings`` come from.
        extra: The optional extra of gym-morph that installs ``package`` (None: installed
            with gym-morph).
        ppo_fields: Whether its hyperparameters are the preset's PPO fields
            (:data:`PPO_FIELDS`), as PPO's are, rather than ``settings``.
    """

    name: str
    package: str
    class_name: str
    on_policy: bool
    policy: str = "MlpPolicy"
    settings: Mapping[str, Any] = field(default_factory=dict)
    source: str = ""
    extra: str | None = None
    ppo_fields: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "settings", freeze(self.settings))

    def load(self) -> type:
        """The algorithm's class (importing sb3-contrib or SBX only when it is needed).

        Raises:
            ValueError: If its package is an optional extra that is not installed.
        """
        try:
            module = importlib.import_module(self.package)
        except ImportError as err:
            if self.extra is None:
                raise
            raise ValueError(
                f"algo {self.name!r} needs the package {self.package!r}, which is not "
                f'installed ({err}); install it with: pip install "gym-morph[{self.extra}]"'
            ) from None
        return getattr(module, self.class_name)


#: The learner a run uses unless told otherwise.
DEFAULT_ALGO = "ppo"

#: Every learner ``algo`` can name. PPO's hyperparameters are the :class:`Preset` fields listed
#: in :data:`PPO_FIELDS`; the others' come from RL Baselines3 Zoo (``hyperparams/*.yml``),
#: Hopper entries where the Zoo has one.
LEARNERS: dict[str, Learner] = {
    learner.name: learner
    for learner in (
        Learner(
            "ppo", "stable_baselines3", "PPO", on_policy=True, ppo_fields=True,
            source="the preset's fields (PPO_FIELDS); docs/method.md says how they were chosen",
        ),
        # SB3's PPO with its update (every epoch and minibatch) as one JAX program: the same
        # math to float32's rounding (tests/codesign/test_compiled_ppo.py).
        Learner(
            "ppo_compiled", "codesign.compiled_ppo", "CompiledPPO", on_policy=True,
            ppo_fields=True, extra="sbx",
            source="as ppo: the preset's fields (PPO_FIELDS)",
        ),
        Learner(
            "a2c", "stable_baselines3", "A2C", on_policy=True,
            settings={
                "n_steps": 8, "gamma": 0.99, "gae_lambda": 0.9, "ent_coef": 0.0,
                "vf_coef": 0.4, "max_grad_norm": 0.5, "use_rms_prop": True,
                "normalize_advantage": False, "learning_rate": "lin_0.00096", "use_sde": True,
                "policy_kwargs": {"log_std_init": -2, "ortho_init": False},
            },
            source="a2c.yml HopperBulletEnv-v0 (the Zoo has no MuJoCo Hopper entry for A2C), "
            "without its TimeFeatureWrapper",
        ),
        Learner(
            "trpo", "sb3_contrib", "TRPO", on_policy=True,
            settings={
                "n_steps": 1024, "batch_size": 128, "gamma": 0.99, "gae_lambda": 0.95,
                "sub_sampling_factor": 1, "cg_max_steps": 25, "cg_damping": 0.1,
                "n_critic_updates": 20, "learning_rate": 1e-3,
            },
            source="trpo.yml Hopper-v4",
        ),
        Learner(
            "recurrent_ppo", "sb3_contrib", "RecurrentPPO", on_policy=True,
            policy="MlpLstmPolicy",
            settings={
                "n_steps": 512, "batch_size": 32, "gamma": 0.999, "learning_rate": 9.80828e-05,
                "ent_coef": 0.00229519, "clip_range": 0.2, "n_epochs": 5, "gae_lambda": 0.99,
                "max_grad_norm": 0.7, "vf_coef": 0.835671,
                "policy_kwargs": {
                    "log_std_init": -2, "ortho_init": False, "activation_fn": "relu",
                    "net_arch": {"pi": [256, 256], "vf": [256, 256]},
                },
            },
            source="ppo_lstm.yml Hopper-v3",
        ),
        Learner(
            "sac", "stable_baselines3", "SAC", on_policy=False,
            settings={"learning_starts": 10_000},
            source="sac.yml Hopper-v3 (the MuJoCo defaults: SAC's own, learning_starts 10000)",
        ),
        Learner(
            "td3", "stable_baselines3", "TD3", on_policy=False,
            settings={"learning_starts": 10_000, "action_noise_std": 0.1},
            source="td3.yml HalfCheetah-v2, its MuJoCo entry: learning_starts 10000 and "
            "Gaussian action noise 0.1 (not its TimeFeatureWrapper, batch of 100 and 1000-step "
            "train_freq); TD3's own defaults otherwise",
        ),
        Learner(
            "tqc", "sb3_contrib", "TQC", on_policy=False,
            settings={"learning_starts": 10_000, "top_quantiles_to_drop_per_net": 5},
            source="the Zoo's MuJoCo setting of SAC, which TQC extends (learning_starts "
            "10000; the tqc.yml read lists PyBullet envs only), and top_quantiles_to_drop_per_net "
            "5, tqc.yml HopperBulletEnv-v0's and the TQC paper's Hopper value",
        ),
        Learner(
            "crossq", "sb3_contrib", "CrossQ", on_policy=False,
            settings={
                "buffer_size": 1_000_000, "learning_rate": 1e-3, "learning_starts": 5000,
                "policy_delay": 3,
                "policy_kwargs": {"net_arch": {"pi": [256, 256], "qf": [2048, 2048]}},
            },
            source="crossq.yml Hopper-v4 (critics of 2 x 2048: 15x TQC's time per gradient "
            "step on a CPU, see results/learners/README.md; "
            'algo_kwargs \'{"policy_kwargs": {"net_arch": {"pi": [256, 256], "qf": [256, 256]}}}\' '
            "is a lighter choice)",
        ),
        # SBX's algorithms take the settings of their SB3 and sb3-contrib counterparts.
        Learner(
            "sbx_sac", "sbx", "SAC", on_policy=False, extra="sbx",
            settings={"learning_starts": 10_000},
            source="as sac: sac.yml Hopper-v3",
        ),
        Learner(
            "sbx_tqc", "sbx", "TQC", on_policy=False, extra="sbx",
            settings={"learning_starts": 10_000, "top_quantiles_to_drop_per_net": 5},
            source="as tqc: the Zoo's MuJoCo setting of SAC, top_quantiles_to_drop_per_net 5",
        ),
        Learner(
            "sbx_crossq", "sbx", "CrossQ", on_policy=False, extra="sbx",
            settings={
                "buffer_size": 1_000_000, "learning_rate": 1e-3, "learning_starts": 5000,
                "policy_delay": 3,
                "policy_kwargs": {"net_arch": {"pi": [256, 256], "qf": [2048, 2048]}},
            },
            source="as crossq: crossq.yml Hopper-v4",
        ),
    )
}  # fmt: skip

#: Every off-policy learner takes one gradient step per env step (``gradient_steps=-1`` with
#: ``train_freq=1``: as many steps as transitions collected), the Zoo's ratio at one env, for
#: any ``n_envs``.
OFF_POLICY_SETTINGS: dict[str, Any] = {"train_freq": 1, "gradient_steps": -1}

#: Activation functions by the name JSON and TOML can give.
ACTIVATIONS = {"tanh": torch.nn.Tanh, "relu": torch.nn.ReLU, "elu": torch.nn.ELU}

#: The :class:`Preset` fields that are PPO's hyperparameters (``ppo``'s and ``ppo_compiled``'s):
#: with any other ``algo`` they do not apply (that learner's go in ``algo_kwargs``), and setting
#: one is refused.
PPO_FIELDS = (
    "n_steps", "batch_size", "n_epochs", "learning_rate", "lr_decay", "clip_range",
    "clip_decay", "clip_range_vf", "ent_coef", "vf_coef", "gamma", "gae_lambda",
    "max_grad_norm", "adam_betas", "adam_eps", "adam_fused", "net_arch", "log_std_init",
)  # fmt: skip


def get_learner(name: str) -> Learner:
    """The learner called ``name``."""
    if name not in LEARNERS:
        raise ValueError(f"unknown algo {name!r}; choose one of {sorted(LEARNERS)}")
    return LEARNERS[name]


def parse_schedule(text: str) -> Any:
    """The Zoo's ``"lin_X"`` notation: a linear schedule from X to 0."""
    if text.startswith("lin_"):
        try:
            return linear(float(text[4:]))
        except ValueError:
            pass
    raise ValueError(f"learning_rate={text!r} must be a number or 'lin_X' (linear from X to 0)")


class linear:
    """A picklable linear schedule from ``start`` to 0 over SB3's progress (1 -> 0)."""

    def __init__(self, start: float) -> None:
        self.start = start

    def __call__(self, progress_remaining: float) -> float:
        return self.start * progress_remaining

    def __repr__(self) -> str:
        return f"linear({self.start})"
