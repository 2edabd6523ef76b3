"""A study's export: what a study keeps in version control, copied from its study directory.

:func:`export` copies the spec, ``study.json``, the report (``summary.md`` and its figures) and
each run's record files (``config.json``, ``final.json``, a sweep's ``sweep.json``,
``trials.csv``, ...) with its curves over training thinned (:mod:`baselines.curves`); no
policies, checkpoints or logs. Every path of the machine the study ran on becomes relative to
the study directory (:func:`relative_paths`). ``baselines study report DIR --export DEST`` runs
it; ``baselines study run --restore DEST`` continues a study from it.
"""

from __future__ import annotations

import json
import os
import shutil
from typing import Any

from baselines.against import FIG_AGAINST
from baselines.curves import CURVE, DESIGN_TREND, write_curve, write_design_trend
from baselines.report import StudyResults, load_results
from baselines.studydir import (
    FIG_CURVES,
    FIG_DESIGNS,
    FIG_RETURNS,
    FIG_TRENDS,
    STUDY,
    STUDY_SPEC,
    SUMMARY,
    StudyDir,
)
from baselines.sweepdir import open_run
from codesign.rundir import RunDirError


def check_export(out: str) -> StudyResults:
    """The results of the study in ``out``, checked for an export (the command refuses a bad
    directory with this before it copies anything).

    Raises:
        RunDirError: If ``out`` is not a study directory, has no report yet, or has damaged
            runs (a damaged record is not copied into version control).
    """
    results = load_results(out)
    if not os.path.exists(StudyDir(out).file(SUMMARY)):
        raise RunDirError(f"{out} has no {SUMMARY}: run `baselines study report {out}` first")
    if results.damaged:
        raise RunDirError(
            f"{out} has damaged runs ({', '.join(results.damaged)}); fix them before exporting "
            f"(`baselines study report {out}` says how)"
        )
    return results


def export(out: str, dest: str) -> list[str]:
    """Copy what a study keeps in version control: the spec, ``study.json``, the report, and
    each run's record files (config.json, final.json, a sweep's sweep.json, trials.csv, ...)
    and its thinned learning curve (``curve.csv``, at most 200 rows: the mean training return
    and episode length against steps); of a finished co-design run, its design distribution
    over training (``design_trend.csv``: see :func:`~baselines.curves.design_trend`); no
    policies, checkpoints, TensorBoard files, episode or progress logs.

    Returns:
        The files written, relative to ``dest``.

    Raises:
        RunDirError: If ``out`` is not a study directory, has no report yet, or has damaged
            runs (a damaged record is not copied into version control).
    """
    results = check_export(out)
    study = StudyDir(out)
    names = [STUDY_SPEC, STUDY, SUMMARY] + [
        f
        for f in (FIG_RETURNS, FIG_DESIGNS, FIG_CURVES, FIG_TRENDS, FIG_AGAINST)
        if os.path.exists(study.figure(f))
    ]
    curves = []
    for r in results.runs:
        run = open_run(r.out)
        if run.exists():
            names += [os.path.join(r.name, f) for f in run.record_files()]
            os.makedirs(os.path.join(dest, r.name), exist_ok=True)
            if write_curve(run, os.path.join(dest, r.name, CURVE)):
                curves.append(os.path.join(r.name, CURVE))
            # A finished co-design run's distribution over training (an unfinished one's
            # history would be cut short, and is left for its run to finish).
            if r.name in results.results and write_design_trend(
                run, os.path.join(dest, r.name, DESIGN_TREND)
            ):
                curves.append(os.path.join(r.name, DESIGN_TREND))
    root = os.path.abspath(out)
    for name in names:
        _copy(study.file(name), os.path.join(dest, name), root)
    return names + curves


def _copy(source: str, target: str, root: str) -> None:
    """Copy one record file; a JSON record's paths inside ``root`` made relative to it (paths
    of the machine a run ran on mean nothing in a repository)."""
    os.makedirs(os.path.dirname(target), exist_ok=True)
    if not source.endswith(".json"):
        shutil.copyfile(source, target)
        return
    with open(source, encoding="utf-8") as f:
        record = relative_paths(json.load(f), root)
    with open(target, "w", encoding="utf-8") as f:
        json.dump(record, f, indent=2)
        f.write("\n")


def relative_paths(value: Any, root: str) -> Any:
    """``value`` (a JSON record) with every string that is ``root`` or a path inside it made
    relative to ``root`` (``"."`` for ``root`` itself), so that a record moved with its study
    names no path outside it."""
    if isinstance(value, dict):
        return {k: relative_paths(v, root) for k, v in value.items()}
    if isinstance(value, list):
        return [relative_paths(v, root) for v in value]
    if isinstance(value, str) and (value == root or value.startswith(root + os.sep)):
        return os.path.relpath(value, root)
    return value


def export_run(run_dir: str, dest: str) -> list[str]:
    """Copy what version control keeps of one finished run outside a study (a ``codesign
    train`` run, a ``baselines default`` sweep, ...), as :func:`export` does for each run of a
    study: its record files and thinned ``curve.csv``; paths of this machine relative to the
    run's parent folder.

    Returns:
        The files written, relative to ``dest``.

    Raises:
        RunDirError: If ``run_dir`` is not a finished run.
    """
    run = open_run(run_dir)
    if not run.is_finished:
        raise RunDirError(f"{run_dir} is not a finished run: nothing to export")
    root = os.path.dirname(os.path.abspath(run_dir))
    names = list(run.record_files())
    os.makedirs(dest, exist_ok=True)
    for name in names:
        _copy(os.path.join(run_dir, name), os.path.join(dest, name), root)
    if write_curve(run, os.path.join(dest, CURVE)):
        names.append(CURVE)
    return names
