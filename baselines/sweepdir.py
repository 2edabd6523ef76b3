"""Sweep directories (``baselines default|random|bayesopt``): their files, on top of a run's.

A sweep directory holds::

    sweep.json             the sweep's settings
    trials/tNNN/           each trial, a run directory (or failed.json when it raised); its
                           checkpoint/ holds the trial's final policy
    trials.csv             one row per trial: id, status, return (the score it was chosen by),
                           design
    bayesopt.json          (bayesopt) every evaluated point and value
    reevaluation.json      (random, bayesopt) the best trial scored again on fresh episodes
    final.json             the best trial's result (re-evaluated), with the steps of every trial
                           and of the re-evaluation summed

:func:`open_run` opens a path as what it is, a sweep or a run.
"""

from __future__ import annotations

import csv
import os
from typing import Any

from codesign.presets import resolve_settings
from codesign.rundir import CONFIG, RECORD_FILES, RunDir, read_json, write_json_atomic

SWEEP = "sweep.json"
TRIALS = "trials"
TRIALS_TABLE = "trials.csv"
BAYESOPT = "bayesopt.json"
REEVALUATION = "reevaluation.json"
#: A sweep's record files, beside a run's (:data:`codesign.rundir.RECORD_FILES`).
SWEEP_RECORD_FILES = (SWEEP, TRIALS_TABLE, BAYESOPT, REEVALUATION)


def open_run(path: str | os.PathLike) -> RunDir:
    """The directory at ``path`` as what it holds: a :class:`SweepDir` where there is a
    ``sweep.json``, else a :class:`~codesign.rundir.RunDir`."""
    if os.path.exists(os.path.join(os.fspath(path), SWEEP)):
        return SweepDir(path)
    return RunDir(path)


class SweepDir(RunDir):
    """A sweep directory on disk: its trials are run directories.

    Args:
        path: The directory (it need not exist yet).
    """

    @property
    def is_started(self) -> bool:
        """Whether the sweep was started (its ``sweep.json``)."""
        return self.has(SWEEP) or self.has_config

    def final_advice(self) -> str:
        """A sweep's final.json is remade by running the sweep's command again."""
        return "Delete it and run the sweep's command again: it re-scores the best trial."

    def env_kwargs(self) -> dict[str, Any]:
        """The env keywords of the sweep (``sweep.json``; ``{}`` before they existed)."""
        if self.has_config:
            return super().env_kwargs()
        settings = self.sweep_settings()
        if settings is None:
            self.config()  # raises the error that says what the directory lacks
        return dict(settings.get("env_kwargs") or {})

    def code(self) -> dict[str, Any] | None:
        """The commit the sweep ran on: its best trial's (None before it finished)."""
        if self.has_config:
            return super().code()
        best = self._best_trial()
        return None if best is None else best.code()

    def versions(self) -> dict[str, str] | None:
        """The package versions the sweep ran on: its best trial's (None before it finished)."""
        if self.has_config:
            return super().versions()
        best = self._best_trial()
        return None if best is None else best.versions()

    def _best_trial(self) -> RunDir | None:
        """The finished sweep's best trial, where its config.json is there (else None)."""
        if not self.is_finished:
            return None
        best = self.trial(str(self.final().extra.get("best_trial")))
        return best if best.has_config else None

    def settings(self) -> dict[str, Any]:
        """Every setting of the sweep's learner: its best trial's (or, when that is gone, the
        preset and overrides in ``sweep.json``).

        Raises:
            RunDirError: If the directory is neither a run nor a sweep.
        """
        if self.has_config:
            return super().settings()
        settings = self.sweep_settings()
        if settings is None:
            self.config()  # raises the error that says what the directory lacks
        if self.is_finished:
            best = self.trial(str(self.final().extra.get("best_trial")))
            if best.has_config:
                return best.settings()
        return resolve_settings(settings["preset"], **settings.get("overrides", {})).to_dict()

    def training_progress(self) -> list[dict[str, str]]:
        """The learning curve's rows: for a finished sweep those of its best trial (its trials
        learn one after another, on different designs)."""
        if not self.has_config and self.sweep_settings() is not None and self.is_finished:
            return self.trial(str(self.final().extra.get("best_trial"))).progress()
        return self.progress()

    def trial(self, trial: str) -> RunDir:
        """The run directory of trial ``trial`` of this sweep."""
        return RunDir(os.path.join(self.path, TRIALS, trial))

    def sweep_settings(self) -> dict[str, Any] | None:
        """The settings in ``sweep.json``, or None for a new sweep."""
        if not os.path.exists(self.file(SWEEP)):
            return None
        return read_json(
            self.file(SWEEP), "Choose another --out, or delete the sweep to start it again."
        )

    def create_sweep(self, settings: dict[str, Any]) -> None:
        """Make the sweep's folders and write ``sweep.json``."""
        os.makedirs(os.path.join(self.path, TRIALS), exist_ok=True)
        write_json_atomic(self.file(SWEEP), settings)

    def write_trials_table(self, rows: list[dict[str, Any]]) -> None:
        """Write ``trials.csv``: one row per trial."""
        with open(self.file(TRIALS_TABLE), "w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["trial"])
            writer.writeheader()
            writer.writerows(rows)

    def write_bayesopt(self, state: dict[str, Any]) -> None:
        """Write ``bayesopt.json``: every evaluated point and value so far."""
        self.write_evaluations(BAYESOPT, state)

    def write_evaluations(self, name: str, state: dict[str, Any]) -> None:
        """Write a search's log ``name`` (``bayesopt.json``): every evaluated point and value so
        far (atomically)."""
        write_json_atomic(self.file(name), state)

    def reevaluation(self) -> dict[str, Any] | None:
        """The sweep's ``reevaluation.json`` (the best trial scored again), or None."""
        if not self.has(REEVALUATION):
            return None
        return read_json(self.file(REEVALUATION), "Delete it: the next run of the sweep redoes it.")

    def write_reevaluation(self, record: dict[str, Any]) -> None:
        """Write ``reevaluation.json`` (atomically)."""
        write_json_atomic(self.file(REEVALUATION), record)

    def record_files(self) -> list[str]:
        """The record files this directory holds and, for a finished sweep, its best trial's
        ``config.json`` (the full settings and versions), as paths inside it."""
        names = [n for n in (*RECORD_FILES, *SWEEP_RECORD_FILES) if self.has(n)]
        if self.has(SWEEP) and self.is_finished:
            best = self.final().extra.get("best_trial")
            if best is not None and self.trial(str(best)).has_config:
                names.append(os.path.join(TRIALS, str(best), CONFIG))
        return names
