"""The design API, as a mixin any Gymnasium env can adopt.

It is what the co-design optimizer relies on, and what third-party envs implement to be
co-designed: ``design_space``, ``design``, ``set_design``, ``set_design_sampler``, and
``info["design"]`` (plus ``info["design_info"]`` when a sampler reports facts) in every reset
and step info. The Morph envs use it; so does the toy env of the tests.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, Union

import numpy as np
from numpy.typing import NDArray

from gym_morph.design import DesignLike, DesignSpace

#: What a design sampler returns: a design, or a design and a dict of facts about how it was
#: drawn (a mixture component, an unclipped sample, ...) that the env reports in
#: ``info["design_info"]``.
SamplerResult = Union[DesignLike, tuple[DesignLike, dict[str, Any]]]
#: A design sampler: called with the env's design generator at every reset.
DesignSampler = Callable[[np.random.Generator], SamplerResult]

# Seeds the env's design generator apart from ``np_random``, so that drawing designs never
# changes the reset noise.
_DESIGN_STREAM = 0x6D6F7270


class DesignAPI:
    """Per-episode designs for an env.

    The env calls :meth:`_init_design` in its constructor, :meth:`_begin_episode` at the start
    of ``reset()`` (it switches to the episode's design if that is new), and :meth:`_info` on
    every info dict it returns; it implements ``design_space`` and ``_apply_design``.
    """

    _design: NDArray[np.float64]

    @property
    def design_space(self) -> DesignSpace:
        """The design space (names, units, default, bounds)."""
        raise NotImplementedError

    def _apply_design(self, design: NDArray[np.float64]) -> None:
        """Make ``design`` (validated) the body of the episode about to start.

        The mixin records it as the current design once this returns.
        """
        raise NotImplementedError

    def _init_design(self, design: DesignLike | None) -> NDArray[np.float64]:
        space = self.design_space
        self._design = space.default.copy() if design is None else space.validate(design)
        self._pending: NDArray[np.float64] | None = None
        self._sampler: DesignSampler | None = None
        self._design_info: dict[str, Any] = {}
        self._design_rng = np.random.default_rng()
        return self._design

    @property
    def design(self) -> NDArray[np.float64]:
        """A copy of the design of the current episode, in physical units."""
        return self._design.copy()

    def set_design(self, design: DesignLike) -> None:
        """Use ``design`` from the next ``reset()`` on, and remove any installed sampler.

        Raises:
            ValueError, KeyError: If ``design`` is invalid; nothing changes then.
        """
        self._pending = self.design_space.validate(design)
        self._sampler = None

    def set_design_sampler(self, sampler: DesignSampler | None) -> None:
        """Draw a new design from ``sampler`` at every ``reset()``; ``None`` stops it.

        ``sampler(rng)`` gets the env's own design generator (seeded by ``reset(seed=...)``,
        apart from the reset-noise generator) and returns a design, or ``(design, facts)`` where
        ``facts`` is a dict reported in ``info["design_info"]``. Install it with
        ``vec_env.env_method("set_design_sampler", sampler)`` so that it reaches the env through
        wrappers and subprocesses; it must then be picklable. After ``None``, the design of the
        last episode stays.
        """
        if sampler is not None and not callable(sampler):
            raise TypeError(f"a design sampler must be callable as sampler(rng), got {sampler!r}")
        self._sampler = sampler
        self._pending = None

    def _begin_episode(self, seed: int | None) -> None:
        """Seed the design generator if asked, then switch to the next design if it differs."""
        if seed is not None:
            self._design_rng = np.random.default_rng([seed, _DESIGN_STREAM])
        if self._sampler is None:
            self._design_info = {}  # facts describe sampled episodes only; this one is not
        design = self._next_design()
        if design is not None:
            self._switch_design(design)

    def _next_design(self) -> NDArray[np.float64] | None:
        if self._sampler is not None:
            result = self._sampler(self._design_rng)
            facts: dict[str, Any] = {}
            if isinstance(result, tuple):
                result, facts = result
            design = self.design_space.validate(result)  # before anything changes
            self._design_info = dict(facts)
            return design
        pending, self._pending = self._pending, None
        return pending

    def _switch_design(self, design: NDArray[np.float64]) -> None:
        # The body is rewritten only when the design changes (bit for bit), so a fixed design
        # and an unpickled env at its current design cost nothing.
        if design.tobytes() != self._design.tobytes():
            self._apply_design(design)
            self._design = design

    def _info(self, info: dict[str, Any]) -> dict[str, Any]:
        info["design"] = self._design.copy()
        if self._design_info:
            # Fresh containers at every call: callers keep infos, and must not see them change.
            info["design_info"] = {
                k: v.copy() if isinstance(v, np.ndarray) else v
                for k, v in self._design_info.items()
            }
        return info

    def _design_state(self) -> dict[str, Any]:
        return {
            "design": self._design,
            "pending": self._pending,
            "sampler": self._sampler,
            "design_info": self._design_info,
            "design_rng": self._design_rng.bit_generator.state,
        }

    def _load_design_state(self, state: dict[str, Any]) -> None:
        self._switch_design(np.array(state["design"]))
        self._pending = state["pending"]
        self._sampler = state["sampler"]
        self._design_info = state["design_info"]
        self._design_rng.bit_generator.state = state["design_rng"]
