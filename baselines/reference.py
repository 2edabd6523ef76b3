"""The reference table of a committed benchmark: ``baselines study table REF``.

``REF`` is a study's export or a folder of them, such as ``results/benchmark``
(:func:`baselines.against.reference_studies`). The table has a row per env and arm: the seeds
finished (of those registered), the mean final return with its 95% percentile bootstrap
interval, the ratio of that mean to PPO on the default body's (:data:`baselines.against.
RATIO_ARM`) in the same study and env, and the steps each run used. The numbers are those of
:func:`baselines.compare.statistics`, the same code as a study's report and ``--against``, read
from the records as they are: nothing is run again.

It is descriptive. The tests of a study's hypotheses are in its own report (``summary.md``),
and a new method is tested against the records with ``baselines study report DIR --against
REF``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Any

from baselines import stats
from baselines.against import RATIO_ARM, reference_studies
from baselines.compare import interval, number
from baselines.compare import statistics as compare_statistics
from baselines.report import load_results
from baselines.spec import load_spec
from baselines.study import plan
from baselines.studydir import STUDY, STUDY_SPEC


@dataclass(frozen=True)
class ReferenceTable:
    """The reference table of a benchmark's studies.

    Attributes:
        path: The reference as given.
        studies: Its study directories, in name order, with those registered but with no run
            exported yet (:func:`registered_only`).
        rows: One per study, env and arm with a finished run, in the studies' order, each
            study's env order and the registry's method order: ``study`` (the folder's name),
            ``env_id``, ``method``, ``seeds`` (those finished), ``registered`` (the seeds the
            spec registers), ``mean`` (a :class:`~baselines.stats.MeanCI` of the final
            returns), ``ratio`` (``mean`` over the same study and env's :data:`RATIO_ARM`
            mean; None without one), ``steps`` (training and evaluation steps per run, the
            mean over seeds).
        finished: Runs finished, by study directory.
        planned: Runs registered, by study directory.
    """

    path: str
    studies: list[str]
    rows: list[dict[str, Any]]
    finished: dict[str, int]
    planned: dict[str, int]

    @property
    def complete(self) -> bool:
        """Whether every registered run of every study has finished."""
        return all(self.finished[s] == self.planned[s] for s in self.studies)


def reference_table(path: str, seed: int = stats.BOOTSTRAP_SEED) -> ReferenceTable:
    """The reference table of the studies in ``path`` (a study's export or a folder of them).

    Args:
        path: The reference.
        seed: Seed of every bootstrap (the reports' own, so that the intervals are theirs).

    Raises:
        ValueError: If ``path`` holds no study, or no run of it has finished.
        RunDirError: If a study's ``study.json`` is damaged.
    """
    studies = reference_studies(path, given=path)
    rows: list[dict[str, Any]] = []
    # A study registered beside them whose runs have not been exported yet counts too, with
    # none of its runs finished: without it the table of an unfinished benchmark would look
    # complete.
    planned = registered_only(path)
    finished = dict.fromkeys(planned, 0)
    for study in studies:
        results = load_results(study)
        finished[study] = sum(1 for r in results.runs if r.name in results.results)
        planned[study] = len(results.runs)
        done = [results.results[r.name] for r in results.runs if r.name in results.results]
        for env in results.spec.envs:
            numbers = compare_statistics(done, [], [env], seed)
            arms = {r["method"]: r["mean"].mean for r in numbers["methods"]}
            base = arms.get(RATIO_ARM)
            for row in numbers["methods"]:
                m = row["mean"]
                rows.append(
                    {
                        "study": os.path.basename(os.path.normpath(study)),
                        "env_id": env,
                        "method": row["method"],
                        "seeds": row["seeds"],
                        "registered": sorted(
                            int(s) for s in results.spec.methods[row["method"]]["seeds"]
                        ),
                        "mean": m,
                        "ratio": m.mean / base if base else None,
                        "steps": row["timesteps_train"] + row["timesteps_eval"],
                    }
                )
    if not rows:
        raise ValueError(
            f"{path}: no run of its studies ({', '.join(studies)}) has finished: no table yet"
        )
    return ReferenceTable(path, sorted(planned), rows, finished, planned)


def registered_only(path: str) -> dict[str, int]:
    """The studies right under ``path`` that are registered (their ``spec.toml``) with no run
    exported yet (no ``study.json``): their runs, by study directory.

    Raises:
        baselines.spec.SpecError: If such a ``spec.toml`` is not a valid spec.
    """
    if os.path.exists(os.path.join(path, STUDY)):
        return {}
    found = {}
    for name in sorted(os.listdir(path)):
        folder = os.path.join(path, name)
        spec = os.path.join(folder, STUDY_SPEC)
        if os.path.isfile(spec) and not os.path.exists(os.path.join(folder, STUDY)):
            found[folder] = len(plan(load_spec(spec)[0], folder))
    return found


def render(table: ReferenceTable) -> list[str]:
    """The table as markdown lines, with a line above it while a study is unfinished."""
    lines = []
    if not table.complete:
        done = sum(table.finished.values())
        lines += [
            f"**Interim: {done} of {sum(table.planned.values())} registered runs finished** "
            + "("
            + ", ".join(
                f"`{os.path.basename(os.path.normpath(s))}` {table.finished[s]} of "
                f"{table.planned[s]}"
                for s in table.studies
            )
            + "). The rows are of the finished seeds only.",
            "",
        ]
    lines += [
        "| env | arm | seeds | mean final return [95% bootstrap CI] | ratio to "
        f"`{RATIO_ARM}` | steps per run (train + eval) |",
        "|---|---|---|---|---|---|",
    ]
    for row in table.rows:
        m, ratio = row["mean"], row["ratio"]
        seeds = f"{len(row['seeds'])}"
        if len(row["seeds"]) != len(row["registered"]):
            seeds += f" of {len(row['registered'])}"
        lines.append(
            f"| {row['env_id']} | {row['method']} | {seeds} | {m.mean:,.1f} "
            f"{interval(m.low, m.high)} | {'n/a' if ratio is None else f'{ratio:.2f}x'} | "
            f"{number(row['steps'], 0)} |"
        )
    return lines
