"""The result record of every run, co-design or fixed-design: :class:`RunResult`, ``final.json``.

:func:`make_result` is the one builder of the record from a run's scores, so that co-design, the
baselines' trials and retrains report the same keys from the same numbers.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any


@dataclass
class RunResult:
    """What a finished run found, for every method; :meth:`to_dict` is its ``final.json``.

    Attributes:
        env_id: The Gymnasium id.
        method: ``codesign``, ``default``, ``random``, ``bayesopt`` (or a trial's method).
        seed: The run's seed.
        design: The final design, ``{name: value}`` in physical units.
        return_mean: Mean return of the evaluation episodes (the protocol's action mode); None
            for a stage of a longer run, which is not scored (``evaluation="none"``).
        return_std: Their standard deviation (None: not scored).
        eval_episodes: Number of evaluation episodes.
        timesteps_train: Training steps used (a sweep: of every trial).
        timesteps_eval: Evaluation steps used, pruning and histograms included.
        wall_time_s: Wall-clock seconds (a sweep: summed over its trials).
        stochastic_return_mean: Mean return of more evaluation episodes of the same design and
            policy with sampled actions (None in runs of gym-morph 0.1.0).
        stochastic_return_std: Their standard deviation.
        extra: Method-specific keys written after the common ones (a trial's ``trial`` and
            ``u``, a sweep's ``best_trial``, ``trials``, ``failed_trials``).
        run_dir: Where the run lives (not written to ``final.json``).
    """

    env_id: str
    method: str
    seed: int
    design: dict[str, float]
    return_mean: float | None
    return_std: float | None
    eval_episodes: int
    timesteps_train: int
    timesteps_eval: int
    wall_time_s: float
    stochastic_return_mean: float | None = None
    stochastic_return_std: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    run_dir: str | None = field(default=None, compare=False)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The common keys of every ``final.json``, in their order."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.name not in ("extra", "run_dir"))

    def to_dict(self) -> dict[str, Any]:
        """The ``final.json`` record: the common keys, then :attr:`extra`."""
        record = {key: getattr(self, key) for key in self.keys()}
        record.update(self.extra)
        return record

    @classmethod
    def from_dict(cls, record: dict[str, Any], run_dir: str | None = None) -> RunResult:
        """Rebuild a result from a ``final.json`` record (its other keys go to :attr:`extra`).

        Raises:
            ValueError: If a common key is missing (the record was not written by gym-morph).
        """
        optional = {f.name for f in dataclasses.fields(cls) if f.default is None}
        missing = [key for key in cls.keys() if key not in record and key not in optional]
        if missing:
            raise ValueError(f"the record lacks {missing}: it was not written by gym-morph")
        common = {key: record[key] for key in cls.keys() if key in record}
        extra = {k: v for k, v in record.items() if k not in common and k != "run_dir"}
        return cls(**common, extra=extra, run_dir=run_dir)


#: The keys of every final.json, derived from :class:`RunResult`.
FINAL_KEYS = RunResult.keys()


def make_result(
    env_id: str,
    *,
    method: str,
    seed: int,
    design: dict[str, float],
    scores: Mapping[str, Any],
    eval_episodes: int,
    timesteps_train: int,
    timesteps_eval_before: int = 0,
    wall_time_s: float = 0.0,
    extra: dict[str, Any] | None = None,
    run_dir: str | None = None,
) -> RunResult:
    """The record of a finished run from the protocol's scores.

    Args:
        env_id: The Gymnasium id.
        method: ``codesign``, ``default``, ``retrain``, a search's method.
        seed: The run's seed.
        design: The design scored, ``{name: value}`` in physical units.
        scores: What :func:`codesign.evaluation.final_scores` (or ``selection_scores``) returns.
        eval_episodes: Episodes behind ``scores["return_mean"]``.
        timesteps_train: Training steps used.
        timesteps_eval_before: Evaluation steps spent during training (co-design's pruning and
            histograms), added to those of ``scores``.
        wall_time_s: Wall-clock seconds of the whole run.
        extra: Method-specific keys (see :attr:`RunResult.extra`).
        run_dir: The run directory, or None.
    """
    return RunResult(
        env_id=env_id,
        method=method,
        seed=int(seed),
        design=dict(design),
        return_mean=_number(scores["return_mean"]),
        return_std=_number(scores["return_std"]),
        eval_episodes=int(eval_episodes) if scores["return_mean"] is not None else 0,
        timesteps_train=int(timesteps_train),
        timesteps_eval=int(timesteps_eval_before + scores["timesteps_eval"]),
        wall_time_s=float(wall_time_s),
        stochastic_return_mean=scores.get("stochastic_return_mean"),
        stochastic_return_std=scores.get("stochastic_return_std"),
        extra=dict(extra or {}),
        run_dir=run_dir,
    )


def _number(value: Any) -> float | None:
    return None if value is None else float(value)
