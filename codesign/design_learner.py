"""Design learners: what moves the body between episodes, declared once, and the registry of them.

A run's training envs draw a body at every reset; a *design learner* decides what they draw.
The paper's is the Gaussian mixture moved by REINFORCE and pruned by halves
(:class:`~codesign.mixture_learner.MixtureLearner`, registered as ``reinforce``, with its two
controls ``null`` and ``frozen``); a fixed-design run's is one body
(:class:`~codesign.fixed_design.FixedDesign`). Every learner answers to :class:`DesignLearner`,
and :class:`~codesign.callback.DesignCallback` drives it from inside the SB3 learner:

- it is **told** every finished training episode of the design phase, with its body and return
  (:class:`Episode`), and the clock (:class:`Now`) at every step and every rollout's start;
- it **answers** with the bodies of the training envs (:meth:`DesignLearner.install`), its
  state for checkpoints, its final design, and the evaluation steps it spent on its own.

:data:`DESIGN_LEARNERS` is the one registry: a preset's ``design_learning`` names an entry,
``codesign train --design-learning NAME`` and a study's methods read it, and
:func:`register_design_learner` adds one (``docs/extending.md`` walks through an example).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # types only: the registry names the modules and imports them lazily
    from codesign.clock import DesignClock
    from codesign.presets import Preset
    from gym_morph import DesignSpace


@dataclass(frozen=True)
class Episode:
    """A finished training episode of the design phase.

    Attributes:
        design: The body it ran on (physical units).
        facts: What the env's design sampler reported of the body (``info["design_info"]``:
            the mixture's component and unclipped sample ``u``, say).
        episode_return: Its undiscounted return (Monitor's ``r``).
        length: Its steps.
    """

    design: NDArray[np.float64] | None
    facts: Mapping[str, Any]
    episode_return: float
    length: int


@dataclass(frozen=True)
class Now:
    """The clock as a learner is told it.

    Attributes:
        timesteps: Training steps so far.
        phase: ``"warmup"``, ``"design"`` or ``"finetune"``.
        clock: The run's :class:`~codesign.clock.DesignClock` (its schedule, intervals).
    """

    timesteps: int
    phase: str
    clock: DesignClock


@dataclass
class DesignContext:
    """What a design learner is built from (by its registry entry's ``build``).

    Attributes:
        space: The robot's design space.
        settings: The run's preset (a learner reads its own fields from it).
        total_timesteps: The training budget T.
        seed: The run's seed (the mixture's initial means come from it).
        choice_seed: The seed of the run's choices, apart from training's (``rng``'s).
        rng: The generator of the run's choices, shared with pruning and histograms, in the
            order they draw (saved in checkpoints).
        clock: The run's clock.
        record: Appends an event to ``design_history.jsonl``: ``record(event, **fields)``, with
            the step and the learner's :meth:`DesignLearner.describe` (a no-op without a run
            directory).
    """

    space: DesignSpace
    settings: Preset
    total_timesteps: int
    seed: int
    choice_seed: int
    rng: np.random.Generator
    clock: DesignClock
    record: Callable[..., None]


@runtime_checkable
class DesignLearner(Protocol):
    """What a design learner answers; :class:`BaseDesignLearner` gives the optional parts.

    Attributes:
        eval_timesteps: Env steps it ran on its own (outside training), counted in the
            run's ``timesteps_eval``.
    """

    eval_timesteps: int

    def install(self, vec_env: Any) -> None:
        """Give the training envs their bodies now: a design sampler
        (``vec_env.env_method("set_design_sampler", sampler)``) or a fixed body
        (``"set_design"``). It takes effect at each env's next reset."""

    def tell(self, episodes: Sequence[Episode], now: Now) -> bool:
        """Episodes that just ended in the design phase (none is told twice); True when the
        bodies changed, so that they are installed again."""

    def on_rollout(self, now: Now) -> bool:
        """Called before every rollout; True when the bodies changed."""

    def finetune(self, now: Now) -> None:
        """The fine-tuning phase begins: the envs get :meth:`final_design` from now on."""

    def final_design(self) -> NDArray[np.float64]:
        """The body the run ends on and is scored on (physical units)."""

    def describe(self) -> dict[str, Any]:
        """What ``design_history.jsonl`` records of it at each event (JSON-ready)."""

    def metrics(self) -> dict[str, float]:
        """Numbers for the SB3 logger, under ``design/`` (logged before every rollout)."""

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue (JSON-ready; the callback's own keys aside:
        ``eval_timesteps``, ``prunes_done``, ``finetuning``, ``design_start``,
        ``next_histogram``, ``rng``)."""

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved."""


class BaseDesignLearner:
    """Defaults of the optional parts of :class:`DesignLearner`: no rollout hook, nothing
    described, logged or saved, no evaluation steps. A learner defines ``install``, ``tell``
    and ``final_design``."""

    eval_timesteps: int = 0

    def on_rollout(self, now: Now) -> bool:
        return False

    def finetune(self, now: Now) -> None:
        pass

    def describe(self) -> dict[str, Any]:
        return {"mode": self.final_design().tolist()}

    def metrics(self) -> dict[str, float]:
        return {}

    def state_dict(self) -> dict[str, Any]:
        return {}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        pass

    def final_design(self) -> NDArray[np.float64]:
        raise NotImplementedError


@dataclass(frozen=True)
class DesignLearnerEntry:
    """A registered design learner.

    Attributes:
        name: The name ``design_learning`` takes.
        build: ``"module:attr"`` (imported when the learner is first built, so that the
            registry imports nothing) or a callable: ``build(context) -> DesignLearner``.
        label: One line for help texts and reports.
        method: The study method that runs it (``reinforce`` is the method ``codesign``).
        prunes: Whether the run's schedule prunes its mixture components (only a learner with
            a ``distribution`` and an ``optimizer``, a :class:`MixtureLearner`, can be pruned).
    """

    name: str
    build: str | Callable[[DesignContext], DesignLearner]
    label: str
    method: str
    prunes: bool = False

    def builder(self) -> Callable[[DesignContext], DesignLearner]:
        """The ``build`` callable (imported if it is named by path)."""
        if callable(self.build):
            return self.build
        module, _, attr = self.build.partition(":")
        return getattr(importlib.import_module(module), attr)


#: Every design learner a run can use, by name.
DESIGN_LEARNERS: dict[str, DesignLearnerEntry] = {}


def register_design_learner(entry: DesignLearnerEntry, replace: bool = False) -> None:
    """Add ``entry`` to :data:`DESIGN_LEARNERS` (``replace``: over one of the same name)."""
    if entry.name in DESIGN_LEARNERS and not replace:
        raise ValueError(
            f"a design learner named {entry.name!r} is registered already; choose another name, "
            "or pass replace=True"
        )
    DESIGN_LEARNERS[entry.name] = entry


def get_design_learner(name: str) -> DesignLearnerEntry:
    """The entry called ``name``; ``"module:name"`` imports the module first (which registers
    it), as Gymnasium's ids do."""
    module, _, short = name.rpartition(":")
    if module and short not in DESIGN_LEARNERS:
        importlib.import_module(module)
    if short not in DESIGN_LEARNERS:
        raise ValueError(
            f"unknown design learner {name!r}; choose one of {sorted(DESIGN_LEARNERS)}, or "
            "register yours (docs/extending.md, 'Add a design learner')"
        )
    return DESIGN_LEARNERS[short]


for _entry in (
    DesignLearnerEntry(
        "reinforce", "codesign.mixture_learner:reinforce",
        "the paper's method: a Gaussian mixture moved by REINFORCE-Adam, pruned by halves",
        method="codesign", prunes=True,
    ),
    DesignLearnerEntry(
        "null", "codesign.mixture_learner:null",
        "control: the method with the returns of every design batch permuted at random",
        method="null", prunes=True,
    ),
    DesignLearnerEntry(
        "frozen", "codesign.mixture_learner:frozen",
        "control: the initial mixture without design updates or pruning, then its mode",
        method="frozen",
    ),
    DesignLearnerEntry(
        "cem", "codesign.examples.cem:CrossEntropy",
        "example plugin: the cross-entropy method on the body (docs/extending.md)",
        method="cem",
    ),
):  # fmt: skip
    register_design_learner(_entry)
