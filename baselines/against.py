"""A study's runs beside a committed reference: ``baselines study report DIR --against REF``.

The reference is a study's export (``baselines study report ... --export``), or a folder of
them such as ``results/benchmark``, whose runs are not run again: their ``final.json`` records
are read as they are. Every method of the user's study is compared with every arm of the
reference on each env they share, with the study's own tests (:func:`baselines.compare.
statistics`: one-sided Welch and Mann-Whitney, bootstrap and t-intervals, power), Holm-corrected
over each env's comparisons. The reference's arms are named ``ARM (reference)``, so that a user
method of the same name stands beside them.

A run is comparable only under the reference's protocol (:func:`protocol`): the same env id
(its version too: v0 and v1 differ in their health rule), the same T, the same env keywords and
the same evaluation (episodes, deterministic or sampled actions). A user run that differs is
refused, with the reason, and left out; a study none of whose runs is comparable is refused
whole, before anything is written.
"""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, replace
from typing import Any

from baselines import stats
from baselines.compare import comparisons_table, interval, number, statistics, tests_note
from baselines.methods import method_key
from baselines.studydir import STUDY
from codesign.presets import resolve_settings
from codesign.record import RunResult

#: What the reference's arms are called beside the user's methods.
REFERENCE_SUFFIX = " (reference)"
#: The reference arm each ratio of the table is taken against: PPO on the default body.
RATIO_ARM = "default"
#: The figure of the user's runs beside the reference's (in the study directory).
FIG_AGAINST = "against.png"


def reference_label(method: str, study: str | None = None) -> str:
    """The name of a reference arm beside the user's methods (with its ``study``'s folder when
    two of the reference's studies run that arm on one env)."""
    if study is None:
        return method + REFERENCE_SUFFIX
    return f"{method} (reference {study})"


def reference_studies(path: str, given: str | None = None) -> list[str]:
    """The study directories of a reference: ``path`` itself if it is one (it holds
    ``study.json``), else the folders right under it that are, in name order.

    Args:
        path: The reference.
        given: How the messages name it (default: ``--against PATH``).

    Raises:
        ValueError: If ``path`` does not exist or holds no study.
    """
    given = f"--against {path}" if given is None else given
    if not os.path.isdir(path):
        raise ValueError(
            f"{given}: no such directory; give a study's export (the --export of "
            "`baselines study report`) or a folder of them, e.g. results/benchmark"
        )
    if os.path.exists(os.path.join(path, STUDY)):
        return [path]
    found = sorted(
        os.path.join(path, name)
        for name in os.listdir(path)
        if os.path.exists(os.path.join(path, name, STUDY))
    )
    if not found:
        raise ValueError(
            f"{given}: neither it nor a folder right under it holds a {STUDY}; give a "
            "study's export (the --export of `baselines study report`) or a folder of them"
        )
    return found


def protocol(spec: Any, method: str, result: RunResult) -> dict[str, Any]:
    """What a run's score depends on besides its method and seed, from its study's spec: T, the
    env's keywords, and the evaluation's episodes and action mode (the method's settings)."""
    settings = resolve_settings(spec.preset, **spec.methods[method].get("overrides", {}))
    return {
        "T": int(spec.timesteps),
        "env_kwargs": dict(spec.env_kwargs.get(result.env_id, {})),
        "eval_episodes": int(settings.eval_episodes),
        "eval_deterministic": bool(settings.eval_deterministic),
    }


def _describe(key: str, value: Any) -> str:
    if key == "T":
        return f"T = {value:,}"
    if key == "env_kwargs":
        return f"env keywords {value or '{}'}"
    if key == "eval_episodes":
        return f"{value} evaluation episodes"
    return "deterministic evaluation" if value else "sampled-action evaluation"


def _base(env_id: str) -> str:
    return re.sub(r"-v\d+$", "", env_id)


def _why_not(env_id: str, mine: dict[str, Any], theirs: dict[str, list[dict]]) -> str | None:
    """Why a run of ``env_id`` under protocol ``mine`` cannot be compared, or None."""
    if env_id not in theirs:
        same = sorted(e for e in theirs if _base(e) == _base(env_id))
        if same:
            return (
                f"the reference has {', '.join(same)}, not {env_id}: another env version "
                "(its rewards or health rule differ), so its scores are another benchmark's"
            )
        return f"{env_id} is not among the reference's envs ({', '.join(sorted(theirs))})"
    for key in mine:
        seen = {repr(p[key]): p[key] for p in theirs[env_id]}
        if repr(mine[key]) not in seen:
            ref = " or ".join(_describe(key, v) for v in seen.values())
            return f"{_describe(key, mine[key])}, the reference's is {ref}"
    return None


@dataclass(frozen=True)
class Against:
    """A study's runs beside a reference.

    Attributes:
        path: The reference as given.
        studies: Its study directories.
        runs: The comparable runs of the study, then the reference's runs of the same envs
            with their method renamed (:func:`reference_label`).
        refused: Why each run of the study that is not comparable was left out, by run name.
        envs: The envs compared, in the study's order.
        numbers: :func:`baselines.compare.statistics` of ``runs``: each user method against
            each reference arm, Holm's family each env's comparisons.
        descriptions: Each reference study's description, by directory.
    """

    path: str
    studies: list[str]
    runs: list[RunResult]
    refused: dict[str, str]
    envs: list[str]
    numbers: dict[str, Any]
    descriptions: dict[str, str]


def against(
    results: Any, references: dict[str, Any], path: str, seed: int = stats.BOOTSTRAP_SEED
) -> Against:
    """The finished runs of a study beside a reference's
    (:func:`baselines.report.against_reference` loads both from their directories).

    Args:
        results: The study's :class:`baselines.report.StudyResults`.
        references: The reference's studies' results, by directory
            (:func:`reference_studies`).
        path: The reference as given, for the messages and the summary.
        seed: Seed of every bootstrap.

    Raises:
        ValueError: If the reference has no finished run, or no finished run of the study is
            comparable with it (the message lists each run's reason).
    """
    studies = list(references)
    references = list(references.values())
    theirs: dict[str, list[dict]] = {}
    reference_runs: list[RunResult] = []
    owners: dict[tuple[str, str], set[str]] = {}
    for study, ref in zip(studies, references):
        for planned in ref.runs:
            owners.setdefault((planned.env_id, planned.method), set()).add(study)
    for study, ref in zip(studies, references):
        for planned in ref.runs:
            if planned.name in ref.results:
                r = ref.results[planned.name]
                theirs.setdefault(r.env_id, []).append(protocol(ref.spec, planned.method, r))
                # Two reference studies with the same arm on an env stay two arms.
                shared = len(owners[(planned.env_id, planned.method)]) > 1
                label = reference_label(planned.method, os.path.basename(study) if shared else None)
                reference_runs.append(replace(r, method=label))
    if not reference_runs:
        raise ValueError(f"--against {path}: the reference has no finished run to compare with")
    mine, refused = [], {}
    for planned in results.runs:
        if planned.name not in results.results:
            continue
        r = results.results[planned.name]
        why = _why_not(r.env_id, protocol(results.spec, planned.method, r), theirs)
        if why is None:
            mine.append(r)
        else:
            refused[planned.name] = why
    if not mine:
        listed = "".join(f"\n  {name}: {why}" for name, why in refused.items())
        raise ValueError(
            f"--against {path}: no finished run of this study is comparable with the "
            f"reference's, which ran {', '.join(sorted(theirs))}:{listed}"
        )
    envs = [e for e in results.spec.envs if any(r.env_id == e for r in mine)]
    runs = mine + [r for r in reference_runs if r.env_id in envs]
    numbers: dict[str, Any] = {"methods": [], "comparisons": []}
    for env in envs:
        users = sorted({r.method for r in mine if r.env_id == env}, key=method_key)
        arms = sorted(
            {r.method for r in runs if r.env_id == env and r not in mine},
            key=lambda m: (method_key(m.split(" (reference")[0]), m),
        )
        pairs = [(u, a) for u in users for a in arms]
        part = statistics(runs, pairs, [env], seed)
        order = {m: i for i, m in enumerate(users + arms)}
        numbers["methods"] += sorted(part["methods"], key=lambda row: order[row["method"]])
        numbers["comparisons"] += part["comparisons"]
    descriptions = {study: ref.spec.description for study, ref in zip(studies, references)}
    return Against(path, studies, runs, refused, envs, numbers, descriptions)


def ratios(numbers: dict[str, Any]) -> dict[tuple[str, str], float | None]:
    """Each method row's mean over the reference's :data:`RATIO_ARM` mean on its env (the first
    such arm's, in the table's order)."""
    base: dict[str, float] = {}
    for row in numbers["methods"]:
        # The arm itself, or the first of its namesakes when two reference studies ran it.
        if row["method"].startswith(reference_label(RATIO_ARM).removesuffix(")")):
            base.setdefault(row["env_id"], row["mean"].mean)
    out = {}
    for row in numbers["methods"]:
        b = base.get(row["env_id"])
        out[(row["env_id"], row["method"])] = row["mean"].mean / b if b else None
    return out


def render(result: Against) -> list[str]:
    """The summary's section: the reference, the table with ratios, the tests, the refusals."""
    lines = [
        "## Against the reference",
        "",
        f"The finished runs of this study beside the committed records of `{result.path}` "
        f"({', '.join(f'`{w}`' for w in result.studies)}), which were not run again. The "
        f"reference's arms are named `ARM{REFERENCE_SUFFIX}`. A run is compared only under the "
        "reference's protocol: the same env id and version, T, env keywords, and evaluation "
        "episodes and action mode.",
        "",
    ]
    for study, text in result.descriptions.items():
        if text:
            lines += [f"- `{study}`: {text}"]
    if result.descriptions:
        lines += [""]
    ratio = ratios(result.numbers)
    lines += [
        "| env | method | seeds | mean final return [95% bootstrap CI] | ratio to the "
        f"reference's `{RATIO_ARM}` | steps used per run (train + eval) |",
        "|---|---|---|---|---|---|",
    ]
    for row in result.numbers["methods"]:
        m, x = row["mean"], ratio[(row["env_id"], row["method"])]
        steps = row["timesteps_train"] + row["timesteps_eval"]
        lines.append(
            f"| {row['env_id']} | {row['method']} | {len(row['seeds'])} | {m.mean:,.1f} "
            f"{interval(m.low, m.high)} | {'n/a' if x is None else f'{x:.2f}x'} | "
            f"{number(steps, 0)} |"
        )
    lines += [""]
    if result.numbers["comparisons"]:
        lines += [
            tests_note(
                result.numbers,
                family="each env's comparisons of this study's methods with the reference's arms",
            ),
            "",
            comparisons_table(result.numbers),
            "",
        ]
    else:
        lines += ["No comparison: no env has finished runs of both sides.", ""]
    if result.refused:
        lines += [
            f"Left out: {len(result.refused)} run(s) of this study, not comparable with the "
            "reference:",
            "",
        ]
        lines += [f"- `{name}`: {why}" for name, why in result.refused.items()]
        lines += [""]
    lines += [f"![This study's runs beside the reference's]({FIG_AGAINST})", ""]
    return lines
