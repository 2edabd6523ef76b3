"""Reward histograms: every ``histogram_every`` steps, designs drawn from the design learner are
each run for one episode with the training policy, and their returns, lengths and designs
appended to ``histograms.jsonl`` (the paper's Figure 3; ``codesign.plots`` draws them)."""

from __future__ import annotations

from typing import Any

import numpy as np

from codesign.design_learner import DesignContext
from codesign.evaluation import DesignEpisodes
from codesign.rundir import HISTOGRAMS, RunDir


class HistogramRecorder:
    """Records a reward histogram sample every ``histogram_every`` steps.

    Args:
        learner: A design learner with ``sample_designs(n, rng)`` (the mixture's).
        context: The run's context; its settings give ``histogram_every`` and
            ``histogram_designs``.
        episodes: Runs the episodes (and counts their steps).
        run_dir: Where ``histograms.jsonl`` goes; None writes nothing.
    """

    def __init__(
        self, learner: Any, context: DesignContext, episodes: DesignEpisodes, run_dir: RunDir | None
    ) -> None:
        self.learner = learner
        self.context = context
        self.episodes = episodes
        self.run_dir = run_dir
        self.every = context.settings.histogram_every
        self.designs = context.settings.histogram_designs
        self.next: int | None = 0 if self.every else None

    def due(self, t: int) -> bool:
        """Whether a sample is due at step ``t``."""
        return self.next is not None and t >= self.next

    def record(self, t: int, model: Any, final: np.ndarray | None) -> None:
        """One sample at step ``t``: of the learner's designs, or of ``final`` repeated (while
        fine-tuning; the draws are made all the same, so that the stream of choices is)."""
        designs = self.learner.sample_designs(self.designs, self.context.rng)
        if final is not None:
            designs = np.repeat(final[None], self.designs, axis=0)
        returns, lengths = self.episodes.run(designs, model)
        if self.run_dir is not None:
            self.run_dir.append(
                HISTOGRAMS,
                {
                    "timesteps": t,
                    "phase": "finetune" if final is not None else "mixture",
                    "returns": returns.tolist(),
                    "lengths": lengths.tolist(),
                    "designs": designs.tolist(),
                },
            )
        self.next = (t // self.every + 1) * self.every
