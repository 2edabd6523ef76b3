"""A study's report: ``summary.md`` and its figures, from the finished runs of a study directory.

:func:`write_report` writes, per env and method, the mean final return over seeds with a bootstrap
interval, the sampled-action return, the steps used and the wall time; co-design against each
other method (and the retrained designs against the default body): difference of means with a
bootstrap interval, one-sided Welch and Mann-Whitney p-values, Holm-corrected (the numbers of
:func:`baselines.compare.statistics`); where the final designs ended (:func:`final_designs`);
the settings every method ran with, as its runs recorded
them; the figures (:mod:`baselines.plots`); and the status of every run. It works on a study in
progress too, and on one with damaged runs: they are named, and left out of every number.
What it says of each method (its description, whether its designs are drawn, the comparisons)
is the method's record (:mod:`baselines.methods`). What a study keeps in version control is
:mod:`baselines.studyexport`'s (``baselines.report.export``, the previous release's name, still
imports, with a warning).
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import warnings
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines import stats
from baselines.against import FIG_AGAINST, Against, reference_studies
from baselines.against import against as _against
from baselines.against import render as render_against
from baselines.compare import (
    comparisons_table,
    duration,
    interval,
    methods_table,
    number,
    p_value,
    tests_note,
)
from baselines.compare import statistics as compare_statistics
from baselines.curves import curve
from baselines.methods import CODESIGN, METHODS, RETRAIN, SEARCH, comparisons, method_key
from baselines.methods import get_method as _method
from baselines.plots import (
    design_trend,
    learning_curve,
    plot,
    plot_design_trends,
    plot_designs,
    plot_learning_curves,
)
from baselines.spec import StudySpec
from baselines.study import PlannedRun, plan
from baselines.studydir import (
    FIG_CURVES,
    FIG_DESIGNS,
    FIG_RETURNS,
    FIG_TRENDS,
    STUDY,
    StudyDir,
)
from baselines.sweepdir import open_run
from codesign.config import describe_differences, lock_versions, versions_differ
from codesign.envs import check_design_env
from codesign.presets import DESIGN_FIELDS, PRESETS
from codesign.record import RunResult
from codesign.rundir import FINAL, RunDirError

# The built-in methods' tables of the previous release, read from their records (the report
# itself reads the registry when it runs, so that a method registered since is in it).
#: The methods whose final designs the report draws (``default``'s is the default body,
#: ``retrain``'s and ``frozen``'s are another run's or the initial mixture's mode).
DESIGN_METHODS = tuple(m.name for m in METHODS.values() if m.shows_designs)
#: The methods whose design distribution moves during training: the report draws its trend.
TREND_METHODS = tuple(m.name for m in METHODS.values() if m.shows_trend)
#: What each method is, for the report.
METHOD_TEXT = {m.name: m.description for m in METHODS.values() if m.study}
#: The methods that learn a design (the others ignore the design-learning fields).
DESIGN_LEARNING = tuple(m.name for m in METHODS.values() if m.kind == CODESIGN)
#: The comparisons of the report: (method, against). Co-design against every other method,
#: and its designs retrained against the default body (a better body, apart from the policy):
#: :func:`baselines.methods.comparisons`.
COMPARISONS = comparisons()
#: Significance level the report's sentences use (on Holm-corrected p-values).
ALPHA = 0.05


@dataclass
class StudyResults:
    """A study's spec, runs and what each found (the report's input).

    Attributes:
        spec: The spec.
        runs: The planned runs.
        results: The result of every finished run, by name.
        status: ``study.json``'s status of every run, by name.
        damaged: Why each finished run whose ``final.json`` cannot be read was left out, by
            name (the message says how to re-make the file).
    """

    spec: StudySpec
    runs: list[PlannedRun]
    results: dict[str, RunResult]
    status: dict[str, dict[str, Any]]
    damaged: dict[str, str] = field(default_factory=dict)

    def values(self, env: str, method: str, key: str = "return_mean") -> list[float]:
        """``key`` of every finished run of ``method`` on ``env``, by seed."""
        rs = sorted(self.finished(env, method), key=lambda r: r.seed)
        return [float(getattr(r, key)) for r in rs if getattr(r, key) is not None]

    def finished(self, env: str, method: str) -> list[RunResult]:
        """The finished runs of ``method`` on ``env``."""
        return [
            self.results[r.name]
            for r in self.runs
            if r.env_id == env and r.method == method and r.name in self.results
        ]


@dataclass(frozen=True)
class Report:
    """What :func:`write_report` wrote.

    Attributes:
        path: ``summary.md``.
        damaged: The runs left out because their ``final.json`` is damaged, by name, with what
            is wrong and how to fix it (empty when every finished run was read).
    """

    path: str
    damaged: dict[str, str]


def load_results(out: str) -> StudyResults:
    """The spec, plan and finished results of the study in ``out``.

    A run whose ``final.json`` cannot be read (cut short, edited by hand) is not a result: it is
    listed in :attr:`StudyResults.damaged`, with status ``damaged``.

    Raises:
        RunDirError: If ``out`` is not a study directory, or its ``study.json`` is damaged.
    """
    study = StudyDir(out)
    if not study.exists():
        raise RunDirError(f"{out} does not exist: give the directory of a study (its --out)")
    state = study.state()
    if state is None:
        raise RunDirError(
            f"{out} is not a study directory: no {STUDY} (`baselines study run` writes it)"
        )
    spec = StudySpec.from_dict(state["spec"])
    runs = plan(spec, out)
    results, damaged = {}, {}
    for r in runs:
        run = open_run(r.out)
        if run.is_finished:
            try:
                # A control's record is a co-design run's: the study's method names it.
                results[r.name] = dataclasses.replace(run.final(), method=r.method)
            except RunDirError as err:
                damaged[r.name] = str(err)
    status = {r.name: dict(state.get("runs", {}).get(r.name, {"status": "pending"})) for r in runs}
    for r in runs:
        if r.name in results:
            status[r.name]["status"] = "done"
        elif r.name in damaged:
            status[r.name].update(status="damaged", error=f"{FINAL} is damaged")
    return StudyResults(spec, runs, results, status, damaged)


def against_reference(
    results: StudyResults, path: str, seed: int = stats.BOOTSTRAP_SEED
) -> Against:
    """The finished runs of a study beside the committed reference at ``path`` (a study's
    export or a folder of them): :func:`baselines.against.against` on the studies it holds.

    Raises:
        ValueError: If ``path`` holds no study, or no finished run is comparable.
        RunDirError: If a reference study's ``study.json`` is damaged.
    """
    studies = reference_studies(path)
    return _against(results, {study: load_results(study) for study in studies}, path, seed)


def statistics(results: StudyResults, seed: int = stats.BOOTSTRAP_SEED) -> dict[str, Any]:
    """The report's numbers: a row per env and method, and every comparison, Holm-corrected.

    Those of :func:`baselines.compare.statistics` over the finished runs, with the study's
    envs and the registry's comparisons (:func:`baselines.methods.comparisons`; Holm's
    family: every comparison of the study, one per test),
    or the spec's pre-registered ``hypotheses`` alone (Holm's family: each env's).
    """
    finished = [results.results[r.name] for r in results.runs if r.name in results.results]
    if not results.spec.hypotheses:
        return compare_statistics(finished, comparisons(), results.spec.envs, seed)
    # The pre-registered comparisons alone, Holm's family each env's (one robot's hypotheses).
    numbers: dict[str, Any] = {"methods": [], "comparisons": []}
    for env in results.spec.envs:
        part = compare_statistics(finished, results.spec.hypotheses, [env], seed)
        numbers["methods"] += part["methods"]
        numbers["comparisons"] += part["comparisons"]
    return numbers


def _no_comparison(methods: Iterable[str], pairs: Iterable[tuple[str, str]], paired: bool) -> str:
    """Why the Comparisons section is empty: no finished pair yet, or no pair in the spec."""
    listed = ", ".join(f"{a} against {b}" for a, b in pairs)
    if paired:
        return f"None: a comparison needs finished runs of both its methods on an env ({listed})."
    return (
        f"None: this study's methods ({', '.join(methods)}) make none of the report's "
        f"comparisons ({listed}); its numbers are descriptive."
    )


def _reading(c: dict[str, Any], values: StudyResults) -> str:
    """One plain sentence on a comparison: the means, the difference, what the tests say."""
    r = c["result"]
    a, b, env = c["method"], c["against"], c["env_id"]
    mean_a, mean_b = np.mean(values.values(env, a)), np.mean(values.values(env, b))
    ratio = f" ({mean_a / mean_b:.2f}x)" if mean_b > 0 else ""
    head = (
        f"- {env}, {a} against {b}: {mean_a:,.1f} against {mean_b:,.1f}{ratio}, a difference "
        f"of {r.difference:+,.1f} (95% CI {interval(r.low, r.high)}); "
    )
    welch, mwu = c["welch_p_holm"], c["mwu_p_holm"]
    if welch is None and mwu is None:
        return head + "too few seeds for a test."
    ps = f"Holm-corrected p = {p_value(welch)} (Welch), {p_value(mwu)} (Mann-Whitney)"
    welch_ok, mwu_ok = welch is not None and welch < ALPHA, mwu is not None and mwu < ALPHA
    if welch_ok and mwu_ok:
        verdict = f"{a} is better: significant at {ALPHA} in both tests ({ps})."
    elif welch_ok or mwu_ok:
        which = "Welch's test" if welch_ok else "the Mann-Whitney test"
        verdict = f"significant at {ALPHA} in {which} only ({ps}): not conclusive."
    elif r.difference > 0:
        verdict = f"{a} is ahead, but not significantly at {ALPHA} ({ps})."
    else:
        verdict = f"no evidence that {a} is better ({ps})."
    if r.high is not None and r.high < 0 and r.t_high is not None and r.t_high < 0:
        # The tests are one-sided (is a better?); the intervals are two-sided and say more.
        verdict += (
            f" Both 95% intervals of the difference lie below zero: {a} scored lower than {b} "
            "(read from the intervals; the one-sided tests ask only whether it is better)."
        )
    # A rank test cannot go below 1 / C(n_a + n_b, n_a): say so when it is there already.
    floor = 1.0 / math.comb(r.n_a + r.n_b, r.n_a)
    if r.mwu_p is not None and r.mwu_p <= floor * (1 + 1e-9):
        verdict += (
            f" The Mann-Whitney p-value before correction, {p_value(r.mwu_p)}, is the smallest "
            f"that {r.n_a} and {r.n_b} seeds allow: only more seeds can make it smaller."
        )
    return head + verdict


# ------------------------------------------------------------------------- the final designs
def final_designs(results: StudyResults, spaces: dict[str, Any]) -> list[dict[str, Any]]:
    """Where each design method's final designs ended, per env and parameter (descriptive).

    Args:
        results: The study's results.
        spaces: The design space of each env id.

    Returns:
        One row per env, method whose record ``shows_designs`` with finished runs, and
        parameter, in the report's order: ``env_id``, ``method``, ``parameter``, ``default``
        (its value), ``seeds``, ``mean`` (the mean final value over seeds), ``u_mean`` and
        ``u_sd`` (of the value normalized to the bounds, -1 the lower, +1 the upper; the sd over
        seeds, 0 with one seed), ``above`` and ``below`` (how many seeds ended above and below
        the default).
    """
    rows = []
    for env in results.spec.envs:
        space = spaces[env]
        u_default = space.normalize(space.default)
        for method in (m.name for m in METHODS.values() if m.shows_designs):
            rs = sorted(results.finished(env, method), key=lambda r: r.seed)
            if not rs:
                continue
            xs = np.array([space.validate(r.design) for r in rs])
            us = np.array([space.normalize(x) for x in xs])
            for i, name in enumerate(space.names):
                delta = us[:, i] - u_default[i]
                rows.append({
                    "env_id": env, "method": method, "parameter": name,
                    "default": float(space.default[i]), "seeds": len(rs),
                    "mean": float(xs[:, i].mean()), "u_mean": float(us[:, i].mean()),
                    "u_sd": float(us[:, i].std(ddof=1)) if len(rs) > 1 else 0.0,
                    "above": int((delta > 1e-9).sum()), "below": int((delta < -1e-9).sum()),
                })  # fmt: skip
    return rows


def _design_lines(results: StudyResults, spaces: dict[str, Any]) -> list[str]:
    rows = final_designs(results, spaces)
    if not rows:
        return []
    lines = [
        "## Final designs",
        "",
        "Where the final designs ended, per parameter (descriptive: no test). The mean final "
        "value over seeds; normalized to the bounds (-1 the lower, +1 the upper, the default "
        "body at 0 for the Morph envs), its mean and sd over seeds; and how many seeds ended "
        "above and below the default value.",
        "",
    ]
    for env in results.spec.envs:
        cell = {(r["method"], r["parameter"]): r for r in rows if r["env_id"] == env}
        methods = list(dict.fromkeys(m for m, _ in cell))
        if not methods:
            continue
        names = list(dict.fromkeys(p for _, p in cell))
        seeds = [cell[(m, names[0])]["seeds"] for m in methods]
        head = " | ".join(f"{m} ({n} seed{'s' * (n != 1)})" for m, n in zip(methods, seeds))
        lines += [
            f"{env}:",
            "",
            f"| parameter | default | {head} |",
            "|---|---|" + "---|" * len(methods),
        ]
        for name in names:
            cells = [
                f"{r['mean']:.4g}: {r['u_mean']:+.2f} (sd {r['u_sd']:.2f}), "
                f"{r['above']} above, {r['below']} below"
                for r in (cell[(m, name)] for m in methods)
            ]
            default = cell[(methods[0], name)]["default"]
            lines.append(f"| {name} | {default:.4g} | " + " | ".join(cells) + " |")
        lines.append("")
    return lines


# ------------------------------------------------------------------------ the end of training

#: The last share of each run's training steps over which :func:`end_of_training` averages.
END_OF_TRAINING = 0.1


def end_of_training(results: StudyResults) -> list[dict[str, Any]]:
    """How long the training episodes lasted at the end of training, and what they returned
    per step, per env and method (descriptive): whether a return comes from staying up (each
    robot's survival reward is 1 a step) or from moving.

    Each run's learning curve (a sweep's, its best trial's; SB3's mean return and length of the
    last 100 training episodes, sampled actions) is averaged over its rows in the last
    :data:`END_OF_TRAINING` of its steps; the table's values are means over seeds.

    Returns:
        One row per env and method with finished runs that have a curve: ``env_id``,
        ``method``, ``seeds`` (the runs with a curve), ``return``, ``length`` and ``per_step``
        (the mean over seeds of each seed's return divided by its length).
    """
    rows = []
    for env in results.spec.envs:
        for method in results.spec.methods:
            returns, lengths = [], []
            for r in results.runs:
                if r.env_id != env or r.method != method or r.name not in results.results:
                    continue
                points = curve(open_run(r.out))
                if not points:
                    continue
                start = (1.0 - END_OF_TRAINING) * points[-1]["timesteps"]
                tail = [c for c in points if c["timesteps"] >= start]
                returns.append(float(np.mean([c["return"] for c in tail])))
                lengths.append(float(np.mean([c["length"] for c in tail])))
            if returns:
                rows.append({
                    "env_id": env, "method": method, "seeds": len(returns),
                    "return": float(np.mean(returns)), "length": float(np.mean(lengths)),
                    "per_step": float(np.mean(np.array(returns) / np.array(lengths))),
                })  # fmt: skip
    return rows


def _end_of_training_lines(results: StudyResults) -> list[str]:
    rows = end_of_training(results)
    if not rows:
        return []
    lines = [
        "## The end of training",
        "",
        "The training episodes over the last "
        f"{END_OF_TRAINING:.0%} of each run's steps (descriptive: no test): SB3's mean return "
        "and length of the last 100 training episodes (sampled actions; a search's best trial), "
        "averaged over that stretch, then over seeds. A return of about 1 a step is the "
        "survival reward alone; a robot that moves earns more.",
        "",
        "| env | method | seeds | training return | episode length (steps) | return per step |",
        "|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['env_id']} | {r['method']} | {r['seeds']} | {r['return']:,.1f} | "
        f"{r['length']:,.0f} | {r['per_step']:.2f} |"
        for r in rows
    ]
    return lines + [""]


# ------------------------------------------------------------------------------ the settings
def _flat(values: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    # design_optim.travel, schedule.warmup, ...: the fields a person would name.
    out: dict[str, Any] = {}
    for key, value in values.items():
        if isinstance(value, dict) and value:
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _json(value: Any) -> str:
    return json.dumps(value)


def _lookup(values: dict[str, Any], dotted: str) -> Any:
    # The value at a dotted field, or "not a setting" where today's preset has none.
    for part in dotted.split("."):
        if not isinstance(values, dict) or part not in values:
            return "not a setting"
        values = values[part]
    return values


def method_settings(results: StudyResults) -> list[dict[str, Any]]:
    """The settings each method ran with, as its finished runs recorded them.

    A run's settings are its ``config.json``'s (a sweep's: its best trial's). Runs of a method
    with the same settings are one group.

    Returns:
        One group per env, method and distinct settings, in the report's order: ``env_id``,
        ``method``, ``seeds``, ``preset`` (the name), ``differs`` (``{field: (value, today's
        value)}`` for every recorded value unlike today's preset of that name, dotted for
        nested fields; the design-learning fields only for a method that learns a design; None
        when no preset has that name today), ``design_learning`` (``{field: value}`` of
        :data:`~codesign.presets.DESIGN_FIELDS`, for a method that learns a design, else None).
        Runs whose directory records no settings are left out.
    """
    groups: dict[tuple, dict[str, Any]] = {}
    for r in sorted(results.runs, key=lambda r: (r.env_id, method_key(r.method), r.seed)):
        if r.name not in results.results:
            continue
        try:
            saved = open_run(r.out).settings()
        except (RunDirError, KeyError):
            continue
        name = saved.get("name")
        learns = _method(r.method).kind == CODESIGN
        differs = None
        if name in PRESETS:
            today = json.loads(_json(PRESETS[name].to_dict()))
            differs = {}
            for key, value in _flat(json.loads(_json(saved))).items():
                if key == "name" or (not learns and key.split(".")[0] in DESIGN_FIELDS):
                    continue
                now = _lookup(today, key)
                if _json(now) != _json(value):
                    differs[key] = (value, now)
        design = {k: saved[k] for k in DESIGN_FIELDS if k in saved} if learns else None
        key = (r.env_id, r.method, name, _json(differs), _json(design))
        group = groups.setdefault(
            key,
            {
                "env_id": r.env_id,
                "method": r.method,
                "seeds": [],
                "preset": name,
                "differs": differs,
                "design_learning": design,
            },
        )
        group["seeds"].append(r.seed)
    return list(groups.values())


def _settings_lines(results: StudyResults) -> list[str]:
    groups = method_settings(results)
    lines = [
        "## Settings",
        "",
        "What each method ran with, as its runs recorded it (each run's `config.json`; a "
        "sweep's, its best trial's): the preset, and every value that differs from today's "
        "preset of that name. The design-learning fields "
        f"({', '.join(f'`{f}`' for f in DESIGN_FIELDS)}) apply to co-design only.",
        "",
    ]
    if not groups:
        return lines + ["No finished run records its settings.", ""]
    lines += [
        "| env | method | seeds | preset | values that differ from today's preset |",
        "|---|---|---|---|---|",
    ]
    for g in groups:
        if g["differs"] is None:
            differs = "no preset of that name today"
        elif not g["differs"]:
            differs = "none"
        else:
            differs = "; ".join(
                f"`{k}` = {_json(v)} (today: {_json(t)})" for k, (v, t) in g["differs"].items()
            )
        seeds = ", ".join(map(str, g["seeds"]))
        lines.append(f"| {g['env_id']} | {g['method']} | {seeds} | `{g['preset']}` | {differs} |")
    for g in groups:
        if g["design_learning"] is not None:
            values = ", ".join(f"`{k}` = {_json(v)}" for k, v in g["design_learning"].items())
            seeds = ", ".join(map(str, g["seeds"]))
            what = f"Design learning of {g['method']} on {g['env_id']} (seeds {seeds})"
            lines += ["", f"{what}: {values}."]
    return lines + ["", code_line(results), "", versions_line(results), ""]


def code_line(results: StudyResults) -> str:
    """Which commits of gym-morph the finished runs ran on (their ``config.json``'s ``code``)."""
    counts: dict[tuple[str, bool] | None, int] = {}
    for r in results.runs:
        if r.name not in results.results:
            continue
        try:
            code = open_run(r.out).code()
        except RunDirError:
            code = None
        key = (code["commit"][:12], bool(code["dirty"])) if code else None
        counts[key] = counts.get(key, 0) + 1
    if not counts:
        return "Code: no finished run yet."
    parts = []
    for key, n in sorted(counts.items(), key=lambda kv: (kv[0] is None, -kv[1])):
        runs = f"{n} run{'s' if n > 1 else ''}"
        if key is None:
            parts.append(
                f"{runs} recorded none (run before runs recorded it, or not from a git checkout)"
            )
        else:
            changes = " with uncommitted changes" if key[1] else ""
            parts.append(f"commit `{key[0]}`{changes} ({runs})")
    head = "Code the runs ran on (gym-morph's git commit, from each `config.json`)"
    return f"{head}: {'; '.join(parts)}."


def versions_line(results: StudyResults) -> str:
    """Which finished runs were made with other package versions than the lock's (their
    ``config.json``'s ``versions`` against ``requirements/dev.txt``), and which versions."""
    if lock_versions() is None:
        return "Versions: no lock to compare the runs' versions with (not a source checkout)."
    groups: dict[str, list[str]] = {}
    unknown = 0
    for r in results.runs:
        if r.name not in results.results:
            continue
        try:
            differ = versions_differ(open_run(r.out).versions())
        except RunDirError:
            differ = None
        if differ is None:
            unknown += 1
        elif differ:
            groups.setdefault(describe_differences(differ), []).append(r.name)
    if not groups and not unknown:
        return "Versions: every finished run was made with the lock's versions (`make lock`)."
    parts = []
    for what, names in sorted(groups.items(), key=lambda kv: -len(kv[1])):
        shown = ", ".join(f"`{n}`" for n in names[:3]) + (", ..." if len(names) > 3 else "")
        parts.append(f"{len(names)} run{'s' if len(names) > 1 else ''} ({shown}) with {what}")
    if unknown:
        parts.append(f"{unknown} run{'s' if unknown > 1 else ''} recorded no versions")
    return (
        "Versions: runs made with other versions than the lock's, whose numbers may not "
        "reproduce at the lock's (docs/rundirs.md): " + "; ".join(parts) + "."
    )


# ------------------------------------------------------------------------------- the summary
def render_summary(
    results: StudyResults,
    numbers: dict[str, Any],
    figures: list[str],
    spaces: dict[str, Any] | None = None,
    reference: list[str] | None = None,
) -> str:
    """``summary.md``: the tables, what they show, the study beside a ``reference`` (the lines
    of :func:`baselines.against.render`), the final designs (given the envs' design
    ``spaces``), the settings, the figures, the runs."""
    spec = results.spec
    lines = ["# Study: does co-design beat the baselines?", ""]
    done = sum(1 for r in results.runs if r.name in results.results)
    left = sum(
        1 for r in results.runs if results.status[r.name]["status"] in ("pending", "running")
    )
    if left:
        # A study in progress: its p-values are not the study's (and a pre-registered one's
        # decide nothing until every registered run has finished).
        lines += [
            f"**Interim: {done} of {len(results.runs)} runs finished, {left} still to run.** "
            "The numbers below are of the finished runs only; the study's are those of its "
            "report once every run has finished.",
            "",
        ]
    if spec.description:
        lines += [spec.description, ""]
    T = spec.timesteps
    lines += [
        f"Envs: {', '.join(spec.envs)}. Budget T = {T:,} training steps per co-design run, "
        f"preset `{spec.preset}`"
        + (f" with {json.dumps(spec.overrides)}" if spec.overrides else "")
        + " (the values each method ran with are under Settings).",
    ]
    for env, kwargs in spec.env_kwargs.items():
        if kwargs:
            lines.append(f"Env keywords of {env}: `{json.dumps(kwargs)}`.")
    lines += ["", "| method | what | seeds | budget |", "|---|---|---|---|"]
    for method, m in spec.methods.items():
        record = _method(method)
        if record.kind == SEARCH:
            trials = int(round(m["budget"] * T)) // int(round(m["trial_fraction"] * T))
            budget = (
                f"{m['budget']:g} T in {trials} trials of {m['trial_fraction']:g} T "
                f"({int(round(m['trial_fraction'] * T)):,} steps)"
            )
        else:
            budget = "T"
        if record.kind == RETRAIN:
            budget += f" (the final design of `{m['source']}` of the same seed)"
        seeds = ", ".join(str(s) for s in m["seeds"])
        lines.append(f"| {method} | {record.description} | {seeds} | {budget} |")
    lines += [
        "",
        "Every final return is the protocol's: the mean over the final evaluation episodes "
        "(deterministic actions, reset seeds never used by a choice). Random search and Bayesian "
        "optimization choose their best trial on other episodes and report its re-evaluation. "
        "Steps used count training and every evaluation episode (pruning, the searches' "
        "selection episodes, the final score).",
    ]
    if results.damaged:
        lines += [
            "",
            "## Damaged runs",
            "",
            f"{len(results.damaged)} finished run(s) cannot be read and are left out of every "
            "number below:",
            "",
        ]
        lines += [f"- `{name}`: {why}" for name, why in results.damaged.items()]
    lines += [
        "",
        "## Final return per method",
        "",
        methods_table(numbers),
        "",
        "## Comparisons",
        "",
    ]
    pairs = results.spec.hypotheses or comparisons()
    paired = any(a in spec.methods and b in spec.methods for a, b in pairs)
    if results.spec.hypotheses:
        lines += [
            "The spec's pre-registered hypotheses, one-sided, and no other comparison: "
            + ", ".join(f"{a} > {b}" for a, b in pairs)
            + ". Holm's correction is over each env's hypotheses (the p-values of one env "
            "do not correct another's).",
            "",
        ]
    if numbers["comparisons"]:
        family = "each env's hypotheses" if results.spec.hypotheses else None
        lines += [tests_note(numbers, family=family), "", comparisons_table(numbers)]
    else:
        lines += [_no_comparison(spec.methods, pairs, paired)]
    lines += ["", "## What the numbers show", ""]
    lines += [_reading(c, results) for c in numbers["comparisons"]] or [
        "- no comparison yet."
        if paired
        else "- no comparison: the final returns above, and "
        "the steps each method used, are the study's numbers."
    ]
    for method in spec.methods:
        if _method(method).note:
            lines += ["", _method(method).note]
    lines += [""]
    lines += reference or []
    if spaces is not None:
        lines += _design_lines(results, spaces)
    lines += _end_of_training_lines(results)
    lines += _settings_lines(results)
    lines += ["## Figures", ""]
    captions = {
        FIG_RETURNS: "Each seed's final return per method (the paper's Fig. 3)",
        FIG_DESIGNS: "Final designs across seeds per parameter, normalized to the bounds",
        FIG_CURVES: "Learning curves (training episodes), mean and band over seeds; a search's "
        "curve is that of its best trial",
        FIG_TRENDS: "The design distribution over training, per parameter: each seed's mixture "
        "mean, the mean over seeds and the mixture's width (co-design and its null control; "
        "`frozen` keeps its initial mixture)",
    }
    lines += [f"![{captions[f]}]({f})\n\n{captions[f]}.\n" for f in figures]
    lines += [
        "## Runs",
        "",
        "| run | status | final return | sampled-action return | train steps | eval steps "
        "| wall time |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sorted(results.runs, key=lambda r: (r.env_id, method_key(r.method), r.seed)):
        entry = results.status.get(r.name, {})
        if r.name in results.results:
            x = results.results[r.name]
            lines.append(
                f"| {r.name} | done | {x.return_mean:,.1f} +- {x.return_std:,.1f} | "
                f"{number(x.stochastic_return_mean)} | {x.timesteps_train:,} | "
                f"{x.timesteps_eval:,} | {duration(x.wall_time_s)} |"
            )
        else:
            why = entry.get("error") or ""
            why = why.splitlines()[0][:120] if why else ""
            lines.append(
                f"| {r.name} | {entry.get('status', 'pending')}{': ' + why if why else ''} "
                "| | | | | |"
            )
    lines.append("")
    return "\n".join(lines)


def check_report(out: str) -> StudyResults:
    """The results of the study in ``out``, checked for a report (the command refuses a bad
    directory with this before any work).

    Raises:
        RunDirError: If ``out`` is not a study directory.
        ValueError: If no run has finished yet (or every finished one is damaged).
    """
    results = load_results(out)
    if not results.results:
        damaged = "".join(f"\n  {name}: {why}" for name, why in results.damaged.items())
        raise ValueError(
            f"no run of the study in {out} has finished yet: nothing to report"
            + (f"; the finished ones are damaged:{damaged}" if damaged else "")
        )
    return results


def write_report(
    out: str, seed: int = stats.BOOTSTRAP_SEED, against: str | Against | None = None
) -> Report:
    """Write ``summary.md`` and the figures of the study in ``out``; with ``against`` (a
    study's export or a folder of them, or what :func:`baselines.against.against` made of
    one), its runs beside that reference's too.

    Works on a study in progress too: it reports the finished runs and lists the others. A run
    whose ``final.json`` is damaged is named in the report and left out of its numbers; the
    returned :class:`Report` lists it. A figure that cannot be drawn again (the learning curves
    of an exported study, which keeps no progress logs) is kept as it is.

    Raises:
        RunDirError: If ``out`` is not a study directory.
        ValueError: If no run has finished yet (or every finished one is damaged), or
            ``against`` holds no comparable run (before anything is written).
    """
    results = check_report(out)
    numbers = statistics(results, seed)
    study = StudyDir(out)
    beside = against
    if isinstance(against, str):
        beside = against_reference(results, against, seed)
    finished = list(results.results.values())
    figures = []
    plot(finished, study.figure(FIG_RETURNS))
    figures.append(FIG_RETURNS)
    spaces = {
        env: check_design_env(env, results.spec.env_kwargs.get(env)) for env in results.spec.envs
    }
    drawn = tuple(m.name for m in METHODS.values() if m.shows_designs)
    if any(r.method in drawn for r in finished):
        plot_designs(finished, spaces, study.figure(FIG_DESIGNS), methods=drawn)
        figures.append(FIG_DESIGNS)
    curves: dict[tuple[str, str], list] = {}
    for r in results.runs:
        if r.name in results.results:
            steps, returns = learning_curve(r.out)
            if len(steps) >= 2:
                curves.setdefault((r.env_id, r.method), []).append((steps, returns))
    if curves:
        labels = {m.name: f"{m.name} (best trial)" for m in METHODS.values() if m.kind == SEARCH}
        plot_learning_curves(curves, study.figure(FIG_CURVES), labels=labels)
        figures.append(FIG_CURVES)
    elif os.path.exists(study.figure(FIG_CURVES)):
        figures.append(FIG_CURVES)
    trends: dict[tuple[str, str], list] = {}
    for r in results.runs:
        if r.name in results.results and _method(r.method).shows_trend:
            trend = design_trend(r.out, spaces[r.env_id])
            if trend is not None and len(trend["steps"]) >= 2:
                trends.setdefault((r.env_id, r.method), []).append(trend)
    if trends:
        plot_design_trends(trends, spaces, study.figure(FIG_TRENDS))
        figures.append(FIG_TRENDS)
    elif os.path.exists(study.figure(FIG_TRENDS)):
        figures.append(FIG_TRENDS)
    reference = None
    if beside is not None:
        plot(beside.runs, study.figure(FIG_AGAINST))
        reference = render_against(beside)
    elif os.path.exists(study.figure(FIG_AGAINST)):
        os.remove(study.figure(FIG_AGAINST))  # an earlier --against's, not this summary's
    import matplotlib.pyplot as plt

    plt.close("all")
    path = study.write_summary(render_summary(results, numbers, figures, spaces, reference))
    return Report(path, dict(results.damaged))


def __getattr__(name: str) -> Any:
    # The previous release's names of the export (PEP 562), handed on with a warning.
    if name in ("export", "relative_paths"):
        warnings.warn(
            f"baselines.report.{name} moved to baselines.studyexport.{name}; import it from there "
            "(this path will be removed in a later release)",
            DeprecationWarning,
            stacklevel=2,
        )
        from baselines.studyexport import export, relative_paths

        value = export if name == "export" else relative_paths
        # Kept as an attribute: ``from ... import`` looks a name up twice, and should warn once.
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
