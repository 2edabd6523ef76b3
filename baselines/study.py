"""A study: co-design against the baselines over seeds, as one command, with its statistics.

A study is written as a TOML spec (read with the standard library's ``tomllib``)::

    description = "MorphHopper-v0 at 1M steps"   # optional, shown in the report
    envs = ["MorphHopper-v0"]
    timesteps = 1_000_000          # T: the training budget of a co-design run
    preset = "default"             # optional (the default preset)

    [overrides]                    # optional: preset fields for every run
    eval_episodes = 100

    [env_kwargs."MorphHopper-v0"]  # optional: env keywords of every run of that env
    healthy_reward = 0.5

    [methods.codesign]
    seeds = [0, 1, 2]
    [methods.default]              # the learner (PPO) on the default body for T
    seeds = [0, 1, 2]
    [methods.retrain]              # the learner from scratch for T on co-design's final design
    seeds = [0, 1, 2]              # (of the co-design run of the same seed)
    [methods.random]
    seeds = [0, 1, 2]
    budget = 3                     # the whole sweep: 3 T (default 3, the paper's allowance)
    trial_fraction = 0.1           # one trial: T / 10 (default), so 30 trials
    [methods.bayesopt]
    seeds = [0, 1, 2]
    budget = 1                     # the whole sweep: T (default 1, the paper's), 10 trials

Every method table may also hold ``overrides`` (preset fields for that method's runs, on top of
the spec's); ``retrain`` may name its ``source`` method (default ``codesign``). A spec is
checked whole before anything runs (:func:`parse_spec`); what is wrong is reported with the
file's line.

:func:`run_study` runs every run through an executor of :mod:`baselines.executors` (one run per
worker; a sweep's trials run one after another inside its worker), a retrain once its source
run has finished (it is skipped, and recorded so, when that run failed). Running it again
continues a killed study: finished runs are skipped, a killed co-design run resumes from its
checkpoint, a killed sweep from its finished trials; failed runs are tried again. A run that
fails is recorded (``failed.json`` in its directory, and in ``study.json``) and the study goes
on. The layout of a study directory is :class:`~codesign.rundir.StudyDir`'s.

:func:`report` writes ``summary.md`` and the figures from the finished runs: per env and
method the mean final return over seeds with a bootstrap interval, the sampled-action return,
the steps used and the wall time; co-design against each other method (and the retrained
designs against the default body): difference of means with a bootstrap interval, one-sided
Welch and Mann-Whitney p-values, Holm-corrected (:mod:`baselines.stats`).
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import shutil
import time
import tomllib
import typing
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from baselines import stats
from baselines.executors import SerialExecutor, TrialFn
from baselines.sweep import (
    BAYESOPT_BUDGET_FACTOR,
    DESIGN_FRACTION,
    RANDOM_BUDGET_FACTOR,
    SEARCHES,
)
from codesign.envs import check_design_env, check_env_kwargs
from codesign.presets import DEFAULT_PRESET, PRESETS, Preset, resolve_settings
from codesign.rundir import (
    FIG_CURVES,
    FIG_DESIGNS,
    FIG_RETURNS,
    STUDY,
    STUDY_SPEC,
    SUMMARY,
    RunDir,
    RunDirError,
    RunResult,
    StudyDir,
    run_name,
)

logger = logging.getLogger(__name__)

#: The methods a study can run, in the order of the report.
METHODS = ("codesign", "retrain", "default", "random", "bayesopt")
#: What each method is, for the report.
METHOD_TEXT = {
    "codesign": "co-design: its final design under its own policy",
    "retrain": "the learner from scratch on a co-design run's final design",
    "default": "the learner on the default design",
    "random": "random designs, one policy each; the best re-evaluated",
    "bayesopt": "Bayesian optimization, one policy per design; the best re-evaluated",
}
#: The sweep budgets of the searches, as multiples of T, when the spec gives none.
BUDGET_FACTORS = {"random": RANDOM_BUDGET_FACTOR, "bayesopt": BAYESOPT_BUDGET_FACTOR}
#: Keys of a spec, and of its method tables.
SPEC_KEYS = ("description", "envs", "timesteps", "preset", "overrides", "env_kwargs", "methods")
METHOD_KEYS = {
    "codesign": ("seeds", "overrides"),
    "default": ("seeds", "overrides"),
    "retrain": ("seeds", "overrides", "source"),
    "random": ("seeds", "overrides", "budget", "trial_fraction"),
    "bayesopt": ("seeds", "overrides", "budget", "trial_fraction"),
}
#: Format of study.json.
STUDY_FORMAT = 1
#: The comparisons of the report: (method, against). Co-design against every other method,
#: and its designs retrained against the default body (a better body, apart from the policy).
COMPARISONS = tuple(("codesign", m) for m in METHODS if m != "codesign") + (("retrain", "default"),)
#: Significance level the report's sentences use (on Holm-corrected p-values).
ALPHA = 0.05


class SpecError(ValueError):
    """A study spec that cannot run; the message names the file, the line and the key."""


# ---------------------------------------------------------------------------------- the spec
@dataclass(frozen=True)
class StudySpec:
    """A validated study spec (see the module docstring); :meth:`to_dict` is its JSON form.

    Attributes:
        envs: Env ids.
        timesteps: T, the training budget of a co-design run.
        preset: The preset every run starts from.
        overrides: Preset fields for every run.
        env_kwargs: Env keywords per env id (every env listed; ``{}`` for none).
        methods: Per method: ``seeds``, ``overrides`` (the spec's merged with the method's),
            and for the searches ``budget`` and ``trial_fraction``, for ``retrain``
            ``source``.
        description: Free text for the report.
    """

    envs: tuple[str, ...]
    timesteps: int
    preset: str
    overrides: dict[str, Any]
    env_kwargs: dict[str, dict[str, Any]]
    methods: dict[str, dict[str, Any]]
    description: str = ""

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready copy (what ``study.json`` keeps)."""
        return json.loads(
            json.dumps(
                {
                    "description": self.description,
                    "envs": list(self.envs),
                    "timesteps": self.timesteps,
                    "preset": self.preset,
                    "overrides": self.overrides,
                    "env_kwargs": self.env_kwargs,
                    "methods": self.methods,
                }
            )
        )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> StudySpec:
        """The inverse of :meth:`to_dict`."""
        return cls(
            envs=tuple(data["envs"]),
            timesteps=int(data["timesteps"]),
            preset=data["preset"],
            overrides=dict(data["overrides"]),
            env_kwargs={k: dict(v) for k, v in data["env_kwargs"].items()},
            methods={k: dict(v) for k, v in data["methods"].items()},
            description=data.get("description", ""),
        )


_KEY = r"""[A-Za-z0-9_-]+|"(?:[^"\\]|\\.)*"|'[^']*'"""
_KEY_PATH = rf"(?:{_KEY})(?:\s*\.\s*(?:{_KEY}))*"


def _key_parts(text: str) -> tuple[str, ...]:
    return tuple(part.strip("\"'") for part in re.findall(_KEY, text))


class _KeyLines:
    """Where each key of a TOML text is written (tomllib reports lines of syntax errors only).

    Good enough for error messages: tables (``[a.b]``), keys (``k = ...``, ``a.b = ...``), and
    for a key inside an inline table, the line of the key that holds it.
    """

    def __init__(self, text: str) -> None:
        self.lines: dict[tuple[str, ...], int] = {}
        table: tuple[str, ...] = ()
        header = re.compile(rf"^\s*\[\s*({_KEY_PATH})\s*\]\s*(#.*)?$")
        assignment = re.compile(rf"^\s*({_KEY_PATH})\s*=")
        for number, line in enumerate(text.splitlines(), start=1):
            if m := header.match(line):
                table = _key_parts(m.group(1))
                for k in range(1, len(table) + 1):
                    self.lines.setdefault(table[:k], number)
            elif m := assignment.match(line):
                path = table + _key_parts(m.group(1))
                self.lines.setdefault(path, number)

    def line(self, path: tuple[str, ...]) -> int | None:
        """The line of ``path``, or of the longest part of it that is written (None: none)."""
        for k in range(len(path), 0, -1):
            if path[:k] in self.lines:
                return self.lines[path[:k]]
        return None


class _Checker:
    def __init__(self, text: str, source: str) -> None:
        self.lines = _KeyLines(text)
        self.source = source

    def fail(self, path: tuple[str, ...], message: str) -> SpecError:
        line = self.lines.line(path)
        where = f"{self.source}:{line}" if line is not None else self.source
        return SpecError(f"{where}: {message}")


def _whole(value: Any) -> int | None:
    # TOML writes 1e6 as a float; a whole float is a step count too.
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return value
    if isinstance(value, float) and math.isfinite(value) and value == int(value):
        return int(value)
    return None


def load_spec(path: str) -> tuple[StudySpec, str]:
    """Read and check the spec at ``path``; return it and its text.

    Raises:
        SpecError: If the file cannot be read or the spec is wrong (see :func:`parse_spec`).
    """
    try:
        with open(path, encoding="utf-8") as f:
            text = f.read()
    except OSError as err:
        raise SpecError(f"cannot read the study spec {path}: {err}") from None
    return parse_spec(text, path), text


def parse_spec(text: str, source: str = "spec.toml") -> StudySpec:
    """Check a study spec whole, before anything runs.

    Every env is made once (with its env keywords), every method's settings are resolved and
    its budget checked against them (a co-design schedule needs a rollout per phase, a trial at
    least one rollout), retrain seeds must have their source runs.

    Args:
        text: The TOML text.
        source: The file's name, for messages.

    Raises:
        SpecError: With ``source:line:`` and what is wrong with which key, and how to fix it.
    """
    check = _Checker(text, source)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise SpecError(f"{source}: not valid TOML: {err}") from None
    for key in data:
        if key not in SPEC_KEYS:
            raise check.fail((key,), f"unknown key {key!r}; a study spec has {list(SPEC_KEYS)}")
    for key in ("envs", "timesteps", "methods"):
        if key not in data:
            raise SpecError(f"{source}: the spec has no {key!r}; see `baselines study run -h`")

    description = data.get("description", "")
    if not isinstance(description, str):
        raise check.fail(("description",), "description must be a string")
    envs = data["envs"]
    if isinstance(envs, str):
        envs = [envs]
    if not isinstance(envs, list) or not envs or not all(isinstance(e, str) for e in envs):
        raise check.fail(("envs",), f'envs = {envs!r} must list env ids: envs = ["MorphHopper-v0"]')
    if len(set(envs)) != len(envs):
        raise check.fail(("envs",), f"envs = {envs!r} names an env twice")
    timesteps = _whole(data["timesteps"])
    if timesteps is None or timesteps <= 0:
        raise check.fail(
            ("timesteps",),
            f"timesteps = {data['timesteps']!r} must be a positive whole number of steps, such "
            "as 1_000_000 or 1e6",
        )
    preset = data.get("preset", DEFAULT_PRESET)
    if preset not in PRESETS:
        raise check.fail(("preset",), f"preset = {preset!r} must be one of {sorted(PRESETS)}")

    env_kwargs = _check_env_kwargs(check, data.get("env_kwargs", {}), envs)
    overrides = _check_overrides(check, preset, data.get("overrides", {}), ("overrides",))

    methods = data["methods"]
    if not isinstance(methods, dict) or not methods:
        raise check.fail(("methods",), "methods must hold at least one [methods.NAME] table")
    checked: dict[str, dict[str, Any]] = {}
    for name, table in methods.items():
        checked[name] = _check_method(check, name, table, preset, overrides, timesteps)
    if "retrain" in checked:
        _check_retrain(check, checked)
    return StudySpec(
        envs=tuple(envs),
        timesteps=timesteps,
        preset=preset,
        overrides=overrides,
        env_kwargs={env: env_kwargs.get(env, {}) for env in envs},
        methods={m: checked[m] for m in METHODS if m in checked},
        description=description,
    )


def _check_env_kwargs(check: _Checker, table: Any, envs: list[str]) -> dict[str, dict]:
    if not isinstance(table, dict):
        raise check.fail(
            ("env_kwargs",), 'env_kwargs must be a table per env: [env_kwargs."MorphHopper-v0"]'
        )
    for env in table:
        if env not in envs:
            raise check.fail(("env_kwargs", env), f"env_kwargs.{env}: {env!r} is not in envs")
        if not isinstance(table[env], dict):
            raise check.fail(
                ("env_kwargs", env),
                f'env_kwargs."{env}" must be a table of keywords, such as healthy_reward = 0.5',
            )
    for env in envs:
        try:
            check_design_env(env)
        except ValueError as err:
            raise check.fail(("envs",), f"envs: {err}") from None
        if table.get(env):
            try:
                check_design_env(env, check_env_kwargs(table[env]))
            except ValueError as err:
                raise check.fail(("env_kwargs", env), f'env_kwargs."{env}": {err}') from None
    return {env: dict(kwargs) for env, kwargs in table.items()}


def _check_overrides(
    check: _Checker, preset: str, overrides: Any, path: tuple[str, ...], base: dict | None = None
) -> dict[str, Any]:
    dotted = ".".join(path)
    if not isinstance(overrides, dict):
        raise check.fail(path, f"{dotted} must be a table of preset fields")
    given = {}
    for key, value in overrides.items():
        given[key], problem = _field_value(key, value)
        if problem is not None:
            raise check.fail(path + (key,), f"{dotted}.{key} = {value!r} {problem}")
        try:
            settings = resolve_settings(preset, **{**(base or {}), key: given[key]})
            settings.schedule.validate(2**62, settings.rollout_size)  # the fractions alone
        except (ValueError, TypeError) as err:
            raise check.fail(path + (key,), f"{dotted}.{key} = {value!r}: {err}") from None
    merged = {**(base or {}), **given}
    try:
        resolve_settings(preset, **merged)
    except (ValueError, TypeError) as err:
        raise check.fail(path, f"{dotted}: {err}") from None
    return merged


def _field_value(key: str, value: Any) -> tuple[Any, str | None]:
    """A preset field's value as the field takes it (a whole float is an int: TOML writes
    ``1e5`` as a float), and what is wrong with its type (None: nothing). TOML has types; a
    number written as a string would otherwise fail later, with a message about ``>``."""
    hints = typing.get_type_hints(Preset)
    if key not in hints:
        return value, None  # an unknown field: resolve_settings says so, with the valid names
    hint = hints[key]
    allowed = {t for t in (typing.get_args(hint) or (hint,)) if isinstance(t, type)}
    if bool in allowed:
        return value, None if isinstance(value, bool) else "must be true or false"
    if int in allowed:
        whole = _whole(value)
        return (value, "must be a whole number") if whole is None else (whole, None)
    if float in allowed:
        number = isinstance(value, int | float) and not isinstance(value, bool)
        return value, None if number else "must be a number"
    if str in allowed:
        return value, None if isinstance(value, str) else "must be a string"
    return value, None  # tuples and nested settings: checked by resolve_settings


def _check_method(
    check: _Checker, name: str, table: Any, preset: str, overrides: dict, timesteps: int
) -> dict[str, Any]:
    path = ("methods", name)
    if name not in METHOD_KEYS:
        raise check.fail(path, f"unknown method {name!r}; the methods are {list(METHODS)}")
    if not isinstance(table, dict):
        raise check.fail(path, f"methods.{name} must be a table: [methods.{name}]")
    for key in table:
        if key not in METHOD_KEYS[name]:
            raise check.fail(
                path + (key,),
                f"unknown key {key!r} in [methods.{name}]; it takes {list(METHOD_KEYS[name])}",
            )
    if "seeds" not in table:
        raise check.fail(path, f"[methods.{name}] has no seeds; list them: seeds = [0, 1, 2]")
    seeds = table["seeds"]
    whole = [_whole(s) for s in seeds] if isinstance(seeds, list) else [None]
    if not seeds or any(s is None or s < 0 for s in whole):
        raise check.fail(
            path + ("seeds",),
            f"methods.{name}.seeds = {seeds!r} must list seeds, whole numbers >= 0: [0, 1, 2]",
        )
    if len(set(whole)) != len(whole):
        raise check.fail(path + ("seeds",), f"methods.{name}.seeds = {seeds!r} repeats a seed")
    merged = _check_overrides(
        check, preset, table.get("overrides", {}), path + ("overrides",), overrides
    )
    settings = resolve_settings(preset, **merged)
    out: dict[str, Any] = {"seeds": whole, "overrides": merged}
    if name == "codesign":
        try:
            settings.schedule.validate(timesteps, settings.rollout_size)
        except ValueError as err:
            raise check.fail(("timesteps",), f"timesteps for methods.codesign: {err}") from None
    elif name in ("default", "retrain"):
        if timesteps < settings.rollout_size:
            raise check.fail(
                ("timesteps",),
                f"timesteps = {timesteps} is less than one rollout of methods.{name}'s "
                f"learner ({settings.algo}: {settings.rollout_size} steps)",
            )
    elif name in SEARCHES:
        budget = table.get("budget", BUDGET_FACTORS[name])
        fraction = table.get("trial_fraction", DESIGN_FRACTION)
        for key, value in (("budget", budget), ("trial_fraction", fraction)):
            if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
                raise check.fail(
                    path + (key,), f"methods.{name}.{key} = {value!r} must be a positive number"
                )
        total, trial = int(round(budget * timesteps)), int(round(fraction * timesteps))
        if trial < settings.rollout_size:
            raise check.fail(
                path + ("trial_fraction",),
                f"methods.{name}: a trial of trial_fraction x timesteps = {trial} steps is less "
                f"than one rollout of the learner ({settings.algo}: {settings.rollout_size} "
                "steps); raise trial_fraction or timesteps",
            )
        if total < trial:
            raise check.fail(
                path + ("budget",),
                f"methods.{name}: the sweep's budget x timesteps = {total} steps is less than one "
                f"trial ({trial} steps); raise budget or lower trial_fraction",
            )
        out.update(budget=float(budget), trial_fraction=float(fraction))
    if name == "retrain":
        out["source"] = table.get("source", "codesign")
    return out


def _check_retrain(check: _Checker, methods: dict[str, dict[str, Any]]) -> None:
    source = methods["retrain"]["source"]
    path = ("methods", "retrain", "source")
    if source not in METHODS or source == "retrain":
        others = [m for m in METHODS if m != "retrain"]
        raise check.fail(path, f"methods.retrain.source = {source!r} must be one of {others}")
    if source not in methods:
        raise check.fail(
            path if check.lines.line(path) else ("methods", "retrain"),
            f"methods.retrain retrains the final designs of methods.{source}, which the spec "
            f"does not run; add [methods.{source}] with the same seeds",
        )
    missing = [s for s in methods["retrain"]["seeds"] if s not in methods[source]["seeds"]]
    if missing:
        raise check.fail(
            ("methods", "retrain", "seeds"),
            f"methods.retrain.seeds has {missing}, for which methods.{source} has no run to "
            f"retrain (its seeds are {methods[source]['seeds']})",
        )


# ---------------------------------------------------------------------------------- the plan
@dataclass(frozen=True)
class PlannedRun:
    """One run of a study.

    Attributes:
        name: Its folder in the study directory (``{env}__{method}__s{seed}``).
        env_id: The env.
        method: The method.
        seed: The seed.
        steps: Its training budget (a sweep: all its trials).
        source: The run it depends on (a retrain's source), or None.
        task: What :func:`run_study_run` gets: everything the run needs, JSON-ready.
    """

    name: str
    env_id: str
    method: str
    seed: int
    steps: int
    source: str | None
    task: dict[str, Any] = field(repr=False)

    @property
    def out(self) -> str:
        """The run's directory."""
        return self.task["out"]


def plan(spec: StudySpec, out: str, command: list[str] | None = None) -> list[PlannedRun]:
    """The runs of a study, in the order they start: the longest first (so that the workers
    finish together), co-design before the other methods at equal budgets (so that the
    retrains of its runs can start early)."""
    runs = []
    T = spec.timesteps
    for env in spec.envs:
        for method, m in spec.methods.items():
            for seed in m["seeds"]:
                name = run_name(env, method, seed)
                task: dict[str, Any] = {
                    "name": name,
                    "env_id": env,
                    "method": method,
                    "seed": seed,
                    "out": os.path.join(out, name),
                    "timesteps": T,
                    "preset": spec.preset,
                    "overrides": m["overrides"],
                    "env_kwargs": spec.env_kwargs.get(env, {}),
                    "command": list(command or []),
                }
                steps, source = T, None
                if method in SEARCHES:
                    trial = int(round(m["trial_fraction"] * T))
                    total = int(round(m["budget"] * T))
                    task.update(design_timesteps=trial, total_timesteps=total)
                    steps = (total // trial) * trial
                if method == "retrain":
                    source = run_name(env, m["source"], seed)
                    task["source"] = os.path.join(out, source)
                runs.append(PlannedRun(name, env, method, seed, steps, source, task))
    order = {m: i for i, m in enumerate(METHODS)}
    return sorted(runs, key=lambda r: (-r.steps, order[r.method], r.env_id, r.seed))


def run_study_run(task: dict[str, Any]) -> dict[str, Any]:
    """Run one run of a study (in a worker); return its ``final.json`` record.

    A co-design run with a ``config.json`` resumes from its checkpoint; a sweep resumes from its
    finished trials; a retrain that was killed starts again. An earlier failure is forgotten
    first.
    """
    run = RunDir(task["out"])
    run.clear_failure()
    if run.exists() and not os.listdir(run.path):
        os.rmdir(run.path)  # left by a failure recorded before the run had made anything
    method, env_id, T = task["method"], task["env_id"], int(task["timesteps"])
    common = {"env_kwargs": task["env_kwargs"], **task["overrides"]}
    if method == "codesign":
        from codesign.training import train

        if run.exists() and not run.has_config:
            raise RunDirError(
                f"{run.path} exists but holds no config.json: it is not a run of this study; "
                "move it away and run the study again"
            )
        result = train(
            env_id, T, seed=task["seed"], out=run.path, preset=task["preset"],
            resume=run.has_config, command=task.get("command") or None, **common,
        )  # fmt: skip
    elif method == "retrain":
        from baselines.trainer import retrain

        result = retrain(
            task["source"], T, seed=task["seed"], out=run.path, preset=task["preset"],
            command=task.get("command") or None, **common,
        )  # fmt: skip
    else:
        from baselines.sweep import run_baseline

        result = run_baseline(
            method, env_id, T, seed=task["seed"], out=run.path,
            design_timesteps=task.get("design_timesteps"),
            total_timesteps=task.get("total_timesteps"),
            preset=task["preset"], executor=SerialExecutor(),
            command=task.get("command") or None, **common,
        )  # fmt: skip
    return result.to_dict()


# ----------------------------------------------------------------------------------- running
@dataclass(frozen=True)
class StudyProgress:
    """Where a study stands, given to the progress callback after every change.

    Attributes:
        done: Runs finished (in this or an earlier attempt).
        running: Runs in progress.
        left: Runs not started.
        failed: Runs that failed in this attempt.
        skipped: Retrains skipped because their source run failed.
        steps_done: Training budget of the finished runs.
        steps_total: Training budget of every run.
        event: What just happened (``"started NAME"``, ``"failed NAME: error"``, ...), or None.
    """

    done: int
    running: int
    left: int
    failed: int
    skipped: int
    steps_done: int
    steps_total: int
    event: str | None = None


def run_study(
    spec_path: str,
    out: str,
    executor: Any = None,
    run_fn: TrialFn = run_study_run,
    progress: Callable[[StudyProgress], None] | None = None,
    command: list[str] | None = None,
) -> dict[str, Any]:
    """Run (or continue) the study of ``spec_path`` in ``out``; return its ``study.json``.

    Args:
        spec_path: The TOML spec.
        out: The study directory (made if needed; continued if it holds this study).
        executor: Where runs go (:mod:`baselines.executors`; default one local worker). Its
            ``workers`` runs are in flight at once. Closed by the caller.
        run_fn: Runs one run (top-level, picklable; tests pass instrumented ones).
        progress: Called after every change with a :class:`StudyProgress`.
        command: The command line, recorded in the co-design runs' config.json.

    Raises:
        SpecError: If the spec is wrong, before anything runs.
        RunDirError: If ``out`` holds something else, another study, or is being run by
            another process.
        KeyboardInterrupt: Passed on after ``study.json`` is written (runs in flight keep
            what they saved: run the study again to continue).
    """
    from baselines.executors import LocalExecutor

    spec, text = load_spec(spec_path)
    study = StudyDir(out)
    saved = study.state()
    if saved is None and study.exists() and os.listdir(study.path):
        raise RunDirError(
            f"{out} exists and is not a study directory (no {STUDY}); choose another --out"
        )
    if saved is not None and saved.get("spec") != spec.to_dict():
        old = saved.get("spec") or {}
        changed = sorted(
            k for k in set(old) | set(spec.to_dict()) if old.get(k) != spec.to_dict().get(k)
        )
        raise RunDirError(
            f"{out} holds a different study (the specs differ in {changed}); choose another "
            f"--out, or run it with its own spec ({study.file(STUDY_SPEC)})"
        )
    runs = plan(spec, out, command)
    executor = executor if executor is not None else LocalExecutor(1)
    capacity = max(1, int(getattr(executor, "workers", 1)))
    with study.locked():
        study.create(text)
        state = _initial_state(spec, runs, saved)
        by_name = {r.name: r for r in runs}
        status = state["runs"]
        pending = [r for r in runs if status[r.name]["status"] == "pending"]
        running: set[str] = set()

        def emit(event: str | None) -> None:
            state["updated"] = time.strftime("%Y-%m-%dT%H:%M:%S%z")
            study.write_state(state)
            if progress is not None:
                progress(_progress(runs, status, event))

        emit(None)
        try:
            while pending or running:
                i = 0
                while len(running) < capacity and i < len(pending):
                    r = pending[i]
                    source = status[r.source]["status"] if r.source else "done"
                    if source in ("failed", "skipped"):
                        pending.pop(i)
                        status[r.name].update(
                            status="skipped", error=f"its source run {r.source} {source}"
                        )
                        emit(f"skipped {r.name}: its source run {r.source} {source}")
                        continue
                    if source != "done":
                        i += 1
                        continue
                    pending.pop(i)
                    executor.submit(run_fn, r.task)
                    running.add(r.name)
                    status[r.name].update(status="running", started=time.time(), error=None)
                    emit(f"started {r.name}")
                if not running:
                    for r in pending:  # waiting on a source that never ran: cannot happen
                        status[r.name].update(status="skipped", error="its source never ran")
                    pending.clear()
                    break
                task, outcome = executor.next_done()
                name = task["name"]
                running.discard(name)
                entry = status[name]
                entry["wall_time_s"] = time.time() - entry.pop("started", time.time())
                run = by_name[name]
                if outcome["status"] == "ok":
                    rundir = RunDir(run.out)
                    if not rundir.is_finished:  # written on another machine (a Ray cluster)
                        rundir.write_final(outcome["record"])
                    entry.update(status="done", error=None)
                    emit(f"done {name}: return {outcome['record']['return_mean']:.1f}")
                else:
                    RunDir(run.out).write_failure({"run": task, **outcome})
                    entry.update(status="failed", error=outcome["error"])
                    emit(f"failed {name}: {outcome['error']}")
        except BaseException:
            for name in running:
                status[name]["status"] = "pending"
                status[name].pop("started", None)
            emit("interrupted")
            raise
    return state


def _initial_state(
    spec: StudySpec, runs: list[PlannedRun], saved: dict[str, Any] | None
) -> dict[str, Any]:
    """``study.json`` at the start of an attempt: each run's status read from its directory."""
    before = (saved or {}).get("runs", {})
    status = {}
    for r in runs:
        run = RunDir(r.out)
        entry = {
            "env_id": r.env_id,
            "method": r.method,
            "seed": r.seed,
            "steps": r.steps,
            "source": r.source,
            "status": "done" if run.is_finished else "pending",
            "error": None,
        }
        if not run.is_finished and (failure := _failure(run)) is not None:
            entry["error"] = f"(earlier attempt) {failure}"
        if "wall_time_s" in before.get(r.name, {}):
            entry["wall_time_s"] = before[r.name]["wall_time_s"]
        status[r.name] = entry
    return {"format": STUDY_FORMAT, "spec": spec.to_dict(), "runs": status}


def _failure(run: RunDir) -> str | None:
    try:
        record = run.failure
    except RunDirError:
        return "failed.json is damaged"
    return None if record is None else str(record.get("error"))


def _progress(runs: list[PlannedRun], status: dict, event: str | None) -> StudyProgress:
    count = {s: 0 for s in ("done", "running", "pending", "failed", "skipped")}
    for r in runs:
        count[status[r.name]["status"]] += 1
    return StudyProgress(
        done=count["done"],
        running=count["running"],
        left=count["pending"],
        failed=count["failed"],
        skipped=count["skipped"],
        steps_done=sum(r.steps for r in runs if status[r.name]["status"] == "done"),
        steps_total=sum(r.steps for r in runs),
        event=event,
    )


# ------------------------------------------------------------------------------------ report
@dataclass
class StudyResults:
    """A study's spec, runs and what each found (the report's input).

    Attributes:
        spec: The spec.
        runs: The planned runs.
        results: The result of every finished run, by name.
        status: ``study.json``'s status of every run, by name.
    """

    spec: StudySpec
    runs: list[PlannedRun]
    results: dict[str, RunResult]
    status: dict[str, dict[str, Any]]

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


def load_results(out: str) -> StudyResults:
    """The spec, plan and finished results of the study in ``out``.

    Raises:
        RunDirError: If ``out`` is not a study directory, or a run's files are damaged.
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
    results = {}
    for r in runs:
        run = RunDir(r.out)
        if run.is_finished:
            results[r.name] = run.final()
    status = {r.name: dict(state.get("runs", {}).get(r.name, {"status": "pending"})) for r in runs}
    for r in runs:
        if r.name in results:
            status[r.name]["status"] = "done"
    return StudyResults(spec, runs, results, status)


def statistics(results: StudyResults, seed: int = stats.BOOTSTRAP_SEED) -> dict[str, Any]:
    """The report's numbers: a row per env and method, and every comparison, Holm-corrected.

    Returns:
        ``{"methods": [...], "comparisons": [...]}``. A method row: ``env_id``, ``method``,
        ``seeds``, ``mean`` (a :class:`~baselines.stats.MeanCI` of the final returns),
        ``stochastic_mean``, ``timesteps_train``, ``timesteps_eval`` (means per run),
        ``wall_time_s`` (mean per run). A comparison: ``env_id``, ``method``, ``against``,
        ``result`` (a :class:`~baselines.stats.Comparison`), ``welch_p_holm``,
        ``mwu_p_holm``. Holm's family is every comparison of the study, one per test.
    """
    rows, comparisons = [], []
    for env in results.spec.envs:
        for method in METHODS:
            finished = sorted(results.finished(env, method), key=lambda r: r.seed)
            if not finished:
                continue
            stochastic = results.values(env, method, "stochastic_return_mean")
            rows.append(
                {
                    "env_id": env,
                    "method": method,
                    "seeds": [r.seed for r in finished],
                    "mean": stats.mean_ci(results.values(env, method), rng=seed),
                    "stochastic_mean": float(np.mean(stochastic)) if stochastic else None,
                    "timesteps_train": float(np.mean([r.timesteps_train for r in finished])),
                    "timesteps_eval": float(np.mean([r.timesteps_eval for r in finished])),
                    "wall_time_s": float(np.mean([r.wall_time_s for r in finished])),
                }
            )
        for method, against in COMPARISONS:
            a, b = results.values(env, method), results.values(env, against)
            if a and b:
                comparisons.append(
                    {
                        "env_id": env,
                        "method": method,
                        "against": against,
                        "result": stats.compare(a, b, rng=seed),
                    }
                )
    welch = stats.holm([c["result"].welch_p for c in comparisons])
    mwu = stats.holm([c["result"].mwu_p for c in comparisons])
    for c, w, u in zip(comparisons, welch, mwu):
        c["welch_p_holm"], c["mwu_p_holm"] = w, u
    return {"methods": rows, "comparisons": comparisons}


def _num(value: float | None, digits: int = 1) -> str:
    return "n/a" if value is None else f"{value:,.{digits}f}"


def _p(value: float | None) -> str:
    if value is None:
        return "n/a"
    return f"{value:.3f}" if value >= 0.001 else f"{value:.1e}"


def _ci(low: float | None, high: float | None) -> str:
    return "n/a" if low is None or high is None else f"[{low:,.1f}, {high:,.1f}]"


def _duration(seconds: float) -> str:
    if seconds >= 3600:
        return f"{seconds / 3600:.2f} h"
    return f"{seconds / 60:.1f} min" if seconds >= 60 else f"{seconds:.0f} s"


def _reading(c: dict[str, Any], values: StudyResults) -> str:
    """One plain sentence on a comparison: the means, the difference, what the tests say."""
    r = c["result"]
    a, b, env = c["method"], c["against"], c["env_id"]
    mean_a, mean_b = np.mean(values.values(env, a)), np.mean(values.values(env, b))
    ratio = f" ({mean_a / mean_b:.2f}x)" if mean_b > 0 else ""
    head = (
        f"- {env}, {a} against {b}: {mean_a:,.1f} against {mean_b:,.1f}{ratio}, a difference "
        f"of {r.difference:+,.1f} (95% CI {_ci(r.low, r.high)}); "
    )
    welch, mwu = c["welch_p_holm"], c["mwu_p_holm"]
    if welch is None and mwu is None:
        return head + "too few seeds for a test."
    ps = f"Holm-corrected p = {_p(welch)} (Welch), {_p(mwu)} (Mann-Whitney)"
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
    # A rank test cannot go below 1 / C(n_a + n_b, n_a): say so when it is there already.
    floor = 1.0 / math.comb(r.n_a + r.n_b, r.n_a)
    if r.mwu_p is not None and r.mwu_p <= floor * (1 + 1e-9):
        verdict += (
            f" The Mann-Whitney p-value before correction, {_p(r.mwu_p)}, is the smallest that "
            f"{r.n_a} and {r.n_b} seeds allow: only more seeds can make it smaller."
        )
    return head + verdict


def render_summary(results: StudyResults, numbers: dict[str, Any], figures: list[str]) -> str:
    """``summary.md``: the tables, what they show, the figures, the runs."""
    spec = results.spec
    lines = ["# Study: does co-design beat the baselines?", ""]
    if spec.description:
        lines += [spec.description, ""]
    T = spec.timesteps
    lines += [
        f"Envs: {', '.join(spec.envs)}. Budget T = {T:,} training steps per co-design run, "
        f"preset `{spec.preset}`"
        + (f" with {json.dumps(spec.overrides)}" if spec.overrides else "")
        + ".",
    ]
    for env, kwargs in spec.env_kwargs.items():
        if kwargs:
            lines.append(f"Env keywords of {env}: `{json.dumps(kwargs)}`.")
    lines += ["", "| method | what | seeds | budget |", "|---|---|---|---|"]
    for method, m in spec.methods.items():
        if method in SEARCHES:
            trials = int(round(m["budget"] * T)) // int(round(m["trial_fraction"] * T))
            budget = (
                f"{m['budget']:g} T in {trials} trials of {m['trial_fraction']:g} T "
                f"({int(round(m['trial_fraction'] * T)):,} steps)"
            )
        else:
            budget = "T"
        if method == "retrain":
            budget += f" (the final design of `{m['source']}` of the same seed)"
        seeds = ", ".join(str(s) for s in m["seeds"])
        lines.append(f"| {method} | {METHOD_TEXT[method]} | {seeds} | {budget} |")
    lines += [
        "",
        "Every final return is the protocol's: the mean over the final evaluation episodes "
        "(deterministic actions, reset seeds never used by a choice). Random search and Bayesian "
        "optimization choose their best trial on other episodes and report its re-evaluation. "
        "Steps used count training and every evaluation episode (pruning, the searches' "
        "selection episodes, the final score).",
        "",
        "## Final return per method",
        "",
        "| env | method | seeds | mean final return [95% bootstrap CI] | sampled-action return "
        "| steps used per run (train + eval) | wall time per run |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in numbers["methods"]:
        m = row["mean"]
        steps = row["timesteps_train"] + row["timesteps_eval"]
        lines.append(
            f"| {row['env_id']} | {row['method']} | {len(row['seeds'])} "
            f"({', '.join(map(str, row['seeds']))}) | {m.mean:,.1f} {_ci(m.low, m.high)} | "
            f"{_num(row['stochastic_mean'])} | {steps:,.0f} ({row['timesteps_train']:,.0f} + "
            f"{row['timesteps_eval']:,.0f}) | {_duration(row['wall_time_s'])} |"
        )
    lines += [
        "",
        "## Comparisons",
        "",
        "One-sided: is the first method better? Welch's t-test (`scipy.stats.ttest_ind`, "
        "`equal_var=False`) and the Mann-Whitney U test over seeds; p-values Holm-corrected "
        f"over the {len(numbers['comparisons'])} comparison(s) of this study (each test on its "
        "own). Confidence intervals: percentile bootstrap, "
        f"{stats.BOOTSTRAP_RESAMPLES:,} resamples, seeded; with a handful of seeds they are "
        "rough.",
        "",
        "| env | method | against | difference of means [95% CI] | Welch t | p (Welch) "
        "| p (Welch, Holm) | U | p (Mann-Whitney) | p (Mann-Whitney, Holm) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in numbers["comparisons"]:
        r = c["result"]
        lines.append(
            f"| {c['env_id']} | {c['method']} | {c['against']} | {r.difference:+,.1f} "
            f"{_ci(r.low, r.high)} | {_num(r.welch_t, 2)} | {_p(r.welch_p)} | "
            f"{_p(c['welch_p_holm'])} | {_num(r.mwu_u, 1)} | {_p(r.mwu_p)} | "
            f"{_p(c['mwu_p_holm'])} |"
        )
    lines += ["", "## What the numbers show", ""]
    lines += [_reading(c, results) for c in numbers["comparisons"]] or ["- no comparison yet."]
    lines += [
        "",
        "`codesign` against `retrain` separates the body from the policy: the same final "
        "designs, under co-design's own policy and under a policy trained from scratch for T. "
        "`retrain` against `default` asks whether co-design's bodies are better bodies when "
        "each is trained from scratch.",
    ]
    lines += ["", "## Figures", ""]
    captions = {
        FIG_RETURNS: "Each seed's final return per method (the paper's Fig. 3)",
        FIG_DESIGNS: "Final designs across seeds per parameter, normalized to the bounds",
        FIG_CURVES: "Learning curves (training episodes), mean and band over seeds; a search's "
        "curve is that of its best trial",
    }
    lines += [f"![{captions[f]}]({f})\n\n{captions[f]}.\n" for f in figures]
    lines += [
        "## Runs",
        "",
        "| run | status | final return | sampled-action return | train steps | eval steps "
        "| wall time |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in sorted(results.runs, key=lambda r: (r.env_id, METHODS.index(r.method), r.seed)):
        entry = results.status.get(r.name, {})
        if r.name in results.results:
            x = results.results[r.name]
            lines.append(
                f"| {r.name} | done | {x.return_mean:,.1f} +- {x.return_std:,.1f} | "
                f"{_num(x.stochastic_return_mean)} | {x.timesteps_train:,} | "
                f"{x.timesteps_eval:,} | {_duration(x.wall_time_s)} |"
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


def report(out: str, seed: int = stats.BOOTSTRAP_SEED) -> str:
    """Write ``summary.md`` and the figures of the study in ``out``; return summary.md's path.

    Works on a study in progress too: it reports the finished runs and lists the others.

    Raises:
        RunDirError: If ``out`` is not a study directory.
        ValueError: If no run has finished yet.
    """
    from baselines.compare import learning_curve, plot, plot_designs, plot_learning_curves

    results = load_results(out)
    if not results.results:
        raise ValueError(f"no run of the study in {out} has finished yet: nothing to report")
    numbers = statistics(results, seed)
    study = StudyDir(out)
    finished = list(results.results.values())
    figures = []
    plot(finished, study.figure(FIG_RETURNS))
    figures.append(FIG_RETURNS)
    spaces = {
        env: check_design_env(env, results.spec.env_kwargs.get(env)) for env in results.spec.envs
    }
    if any(r.method in ("codesign", "random", "bayesopt") for r in finished):
        plot_designs(finished, spaces, study.figure(FIG_DESIGNS))
        figures.append(FIG_DESIGNS)
    curves: dict[tuple[str, str], list] = {}
    for r in results.runs:
        if r.name in results.results:
            steps, returns = learning_curve(r.out)
            if len(steps) >= 2:
                curves.setdefault((r.env_id, r.method), []).append((steps, returns))
    if curves:
        labels = {m: f"{m} (best trial)" for m in SEARCHES}
        plot_learning_curves(curves, study.figure(FIG_CURVES), labels=labels)
        figures.append(FIG_CURVES)
    import matplotlib.pyplot as plt

    plt.close("all")
    return study.write_summary(render_summary(results, numbers, figures))


def export(out: str, dest: str) -> list[str]:
    """Copy what a study keeps in version control: the spec, ``study.json``, the report, and
    each run's record files (config.json, final.json, a sweep's sweep.json, trials.csv, ...;
    no policies, checkpoints, TensorBoard files or progress logs).

    Returns:
        The files written, relative to ``dest``.

    Raises:
        RunDirError: If ``out`` is not a study directory or has no report yet.
    """
    results = load_results(out)
    study = StudyDir(out)
    if not os.path.exists(study.file(SUMMARY)):
        raise RunDirError(f"{out} has no {SUMMARY}: run `baselines study report {out}` first")
    names = [STUDY_SPEC, STUDY, SUMMARY] + [
        f for f in (FIG_RETURNS, FIG_DESIGNS, FIG_CURVES) if os.path.exists(study.figure(f))
    ]
    for r in results.runs:
        run = RunDir(r.out)
        if run.exists():
            names += [os.path.join(r.name, f) for f in run.record_files()]
    for name in names:
        target = os.path.join(dest, name)
        os.makedirs(os.path.dirname(target), exist_ok=True)
        shutil.copyfile(study.file(name), target)
    return names
