"""A study's spec: the TOML file that says what a study runs, checked whole before anything runs.

A study is written as a TOML spec (read with the standard library's ``tomllib``)::

    description = "MorphHopper-v1 at 1M steps"   # optional, shown in the report
    envs = ["MorphHopper-v1"]
    timesteps = 1_000_000          # T: the training budget of a co-design run
    preset = "default"             # optional (the default preset)

    [overrides]                    # optional: preset fields for every run
    eval_episodes = 100

    [env_kwargs."MorphHopper-v1"]  # optional: env keywords of every run of that env
    healthy_reward = 0.5

    order = "budget"               # optional: the runs' order, "budget" (the longest first) or
                                   # "seed" (every run of a seed before the next seed's)
    hypotheses = ["codesign > default"]   # optional: the pre-registered comparisons, the
                                   # report's only ones (Holm's family: each env's)

    [methods.codesign]
    seeds = [0, 1, 2]
    [methods.default]              # the learner (PPO) on the default body for T
    seeds = [0, 1, 2]
    [methods.retrain]              # the learner from scratch for T on co-design's final design
    seeds = [0, 1, 2]              # (of the co-design run of the same seed)
    [methods.null]                 # co-design with the returns of every design batch permuted
    seeds = [0, 1, 2]
    [methods.frozen]               # co-design without design updates or pruning
    seeds = [0, 1, 2]
    [methods.random]
    seeds = [0, 1, 2]
    budget = 3                     # the whole sweep: 3 T (default 3, the paper's allowance)
    trial_fraction = 0.1           # one trial: T / 10 (default), so 30 trials
    [methods.bayesopt]
    seeds = [0, 1, 2]
    budget = 1                     # the whole sweep: T (default 1, the paper's), 10 trials

Every method table may also hold ``overrides`` (preset fields for that method's runs, on top of
the spec's); ``retrain`` may name its ``source`` method (default ``codesign``). The methods, and
the keys of their tables, are the registry's (:mod:`baselines.methods`): a method registered
there is a method of every spec. :func:`parse_spec`
checks a spec whole: every env is made, every method's settings resolved and its budget checked
against them; what is wrong is reported with the file's line (:mod:`baselines.tomlkeys`) and
how to fix it. :class:`StudySpec` is the checked spec; ``study.json`` keeps its JSON form.
"""

from __future__ import annotations

import json
import math
import tomllib
import types
import typing
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from baselines.methods import (
    CODESIGN,
    FIXED,
    RETRAIN,
    RUNNER,
    SEARCH,
    Method,
    design_learner_method,
    load_path,
    method_key,
    method_names,
)
from baselines.methods import METHODS as REGISTRY
from baselines.sweep import DESIGN_FRACTION, smallest_budget
from baselines.tomlkeys import KeyLines
from codesign.envs import check_design_env, check_env_kwargs
from codesign.presets import DEFAULT_PRESET, PRESETS, Preset, resolve_settings

#: The built-in methods a study can run, in the order of its report (and of every table and
#: plot of runs, :mod:`baselines.compare`): the registry's (:func:`baselines.methods.
#: method_names` with ``study=True`` reads it as it is now).
METHODS = method_names(study=True)
#: The built-in methods that are co-design runs, and the ``design_learning`` each runs with:
#: the method and its two controls (:data:`codesign.presets.DESIGN_LEARNINGS`).
CODESIGN_METHODS = {m: REGISTRY[m].design_learning for m in method_names(CODESIGN)}
#: The sweep budgets of the built-in searches, as multiples of T, when the spec gives none.
BUDGET_FACTORS = {m: REGISTRY[m].budget_factor for m in method_names(SEARCH)}
#: Keys of a spec.
SPEC_KEYS = (
    "description", "envs", "timesteps", "preset", "overrides", "env_kwargs", "methods", "order",
    "hypotheses",
)  # fmt: skip
#: The orders a study's runs can start in (:func:`baselines.study.plan`): ``budget``, the
#: longest first (the workers finish together); ``seed``, every run of a seed before those of
#: the next (a study cut short has whole seeds of every method, not every seed of a few).
ORDERS = ("budget", "seed")
#: The keys of each built-in method's table.
METHOD_KEYS = {m: REGISTRY[m].keys for m in METHODS}


class SpecError(ValueError):
    """A study spec that cannot run; the message names the file, the line and the key."""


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
        order: The order the runs start in, one of :data:`ORDERS`.
        hypotheses: The pre-registered comparisons ``(method, against)``, "is ``method``
            better?": the report makes only these, Holm-corrected over each env's; empty: the
            report's own (:data:`baselines.report.COMPARISONS`, Holm over the study's).
    """

    envs: tuple[str, ...]
    timesteps: int
    preset: str
    overrides: dict[str, Any]
    env_kwargs: dict[str, dict[str, Any]]
    methods: dict[str, dict[str, Any]]
    description: str = ""
    order: str = "budget"
    hypotheses: tuple[tuple[str, str], ...] = ()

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
                    # Only when set, so that the study.json of a spec without them still
                    # matches its spec.
                    **({"order": self.order} if self.order != "budget" else {}),
                    **(
                        {"hypotheses": [list(h) for h in self.hypotheses]}
                        if self.hypotheses
                        else {}
                    ),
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
            order=data.get("order", "budget"),
            hypotheses=tuple((a, b) for a, b in data.get("hypotheses", ())),
        )


class _Checker:
    def __init__(self, text: str, source: str) -> None:
        self.lines = KeyLines(text)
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
        raise check.fail(("envs",), f'envs = {envs!r} must list env ids: envs = ["MorphHopper-v1"]')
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
        checked[name] = _check_method(
            check, name, table, preset=preset, overrides=overrides, timesteps=timesteps,
            envs={env: env_kwargs.get(env, {}) for env in envs},
        )  # fmt: skip
    for name in checked:
        if REGISTRY[name].kind == RETRAIN:
            _check_retrain(check, name, checked)
    order = data.get("order", "budget")
    if order not in ORDERS:
        raise check.fail(("order",), f"order = {order!r} must be one of {list(ORDERS)}")
    hypotheses = _check_hypotheses(check, data.get("hypotheses", []), checked)
    return StudySpec(
        envs=tuple(envs),
        timesteps=timesteps,
        preset=preset,
        overrides=overrides,
        env_kwargs={env: env_kwargs.get(env, {}) for env in envs},
        methods={m: checked[m] for m in sorted(checked, key=method_key)},
        description=description,
        order=order,
        hypotheses=hypotheses,
    )


def _check_hypotheses(
    check: _Checker, given: Any, methods: dict[str, dict[str, Any]]
) -> tuple[tuple[str, str], ...]:
    """``["codesign > default", ...]`` as pairs of the spec's methods."""
    example = 'hypotheses = ["codesign > default", "retrain > default"]'
    if not isinstance(given, list) or not all(isinstance(h, str) for h in given):
        raise check.fail(("hypotheses",), f"hypotheses must list comparisons: {example}")
    pairs: list[tuple[str, str]] = []
    for text in given:
        parts = [p.strip() for p in text.split(">")]
        if len(parts) != 2 or not all(parts):
            raise check.fail(
                ("hypotheses",), f"hypothesis {text!r} must read 'METHOD > METHOD': {example}"
            )
        for method in parts:
            if method not in methods:
                raise check.fail(
                    ("hypotheses",),
                    f"hypothesis {text!r} names {method!r}, which is not a method of this spec "
                    f"({sorted(methods)})",
                )
        pair = (parts[0], parts[1])
        if pair[0] == pair[1] or pair in pairs:
            why = "compares a method with itself" if pair[0] == pair[1] else "is given twice"
            raise check.fail(("hypotheses",), f"hypothesis {text!r} {why}")
        pairs.append(pair)
    return tuple(pairs)


def _check_env_kwargs(check: _Checker, table: Any, envs: list[str]) -> dict[str, dict]:
    if not isinstance(table, dict):
        raise check.fail(
            ("env_kwargs",), 'env_kwargs must be a table per env: [env_kwargs."MorphHopper-v1"]'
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
    check: _Checker,
    preset: str,
    overrides: Any,
    path: tuple[str, ...],
    *,
    base: dict | None = None,
) -> dict[str, Any]:
    dotted = ".".join(path)
    if not isinstance(overrides, dict):
        raise check.fail(path, f"{dotted} must be a table of preset fields")
    given = {}
    for key, value in overrides.items():
        given[key], problem = _field_value(key, value)
        if problem is not None:
            raise check.fail(path + (key,), f"{dotted}.{key} = {value!r} {problem}")
    # Each field is checked on its own, so that an error points at its line, but with the
    # learner the table names: algo_kwargs are that learner's keywords, not the preset's.
    context = {**(base or {}), **{k: given[k] for k in ("algo",) if k in given}}
    for key, value in overrides.items():
        try:
            settings = resolve_settings(preset, **{**context, key: given[key]})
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
    union = typing.get_origin(hint) in (typing.Union, types.UnionType)
    # A union's members (``int | None``), or the one type; a mapping such as ``algo_kwargs``
    # (``dict[str, Any]``) is a type of its own, not a union of its arguments.
    members = typing.get_args(hint) if union else (typing.get_origin(hint) or hint,)
    allowed = {t for t in members if isinstance(t, type)}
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
    check: _Checker, name: str, table: Any, *, preset: str, overrides: dict, timesteps: int,
    envs: dict[str, dict[str, Any]],
) -> dict[str, Any]:  # fmt: skip
    path = ("methods", name)
    design_learner_method(name)  # a plugin's design learner is a method once it is named
    study = method_names(study=True)
    if name not in study:
        raise check.fail(path, f"unknown method {name!r}; the methods are {list(study)}")
    method = REGISTRY[name]
    if not isinstance(table, dict):
        raise check.fail(path, f"methods.{name} must be a table: [methods.{name}]")
    for key in table:
        if key not in method.keys:
            raise check.fail(
                path + (key,),
                f"unknown key {key!r} in [methods.{name}]; it takes {list(method.keys)}",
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
        check, preset, table.get("overrides", {}), path + ("overrides",), base=overrides
    )
    if method.kind == CODESIGN and "design_learning" in merged:
        others = " and ".join(f"[methods.{m}]" for m in method_names(CODESIGN) if m != name)
        raise check.fail(
            path,
            f"methods.{name} sets design_learning = {merged['design_learning']!r}; the method "
            f"sets it ({method.design_learning!r}): run the other design learnings as "
            f"{others}",
        )
    settings = resolve_settings(preset, **merged)
    out: dict[str, Any] = {"seeds": whole, "overrides": merged}
    if method.kind == CODESIGN:
        try:
            settings.schedule.validate(timesteps, settings.rollout_size)
        except ValueError as err:
            raise check.fail(("timesteps",), f"timesteps for methods.{name}: {err}") from None
    elif method.kind in (FIXED, RETRAIN):
        if timesteps < settings.rollout_size:
            raise check.fail(
                ("timesteps",),
                f"timesteps = {timesteps} is less than one rollout of methods.{name}'s "
                f"learner ({settings.algo}: {settings.rollout_size} steps); use timesteps = "
                f"{settings.rollout_size} or more, or fewer envs or steps per rollout",
            )
    elif method.kind == SEARCH:
        out.update(_check_search(check, method, table, timesteps=timesteps, settings=settings))
    elif method.kind == RUNNER:
        options = table.get("options", {})
        if not isinstance(options, dict):
            raise check.fail(
                path + ("options",), f"methods.{name}.options must be a table of its settings"
            )
        try:
            checker = load_path(method.check_options) if method.check_options else None
            if checker is not None:
                options = checker(options, timesteps=timesteps, settings=settings, envs=envs)
        except ValueError as err:
            raise check.fail(path + ("options",), f"methods.{name}.options: {err}") from None
        out["options"] = dict(options)
    if method.kind == RETRAIN:
        out["source"] = table.get("source", method.source)
    return out


def _check_search(
    check: _Checker, method: Method, table: dict, *, timesteps: int, settings: Any
) -> dict[str, float]:
    """A search's ``budget`` and ``trial_fraction``, checked against one rollout."""
    name, path = method.name, ("methods", method.name)
    budget = table.get("budget", method.budget_factor)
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
            f"steps); raise trial_fraction, or timesteps (to at least "
            f"{smallest_budget(fraction, settings.rollout_size, round)} at this "
            "trial_fraction)",
        )
    if total < trial:
        raise check.fail(
            path + ("budget",),
            f"methods.{name}: the sweep's budget x timesteps = {total} steps is less than one "
            f"trial ({trial} steps); raise budget or lower trial_fraction",
        )
    return {"budget": float(budget), "trial_fraction": float(fraction)}


def _check_retrain(check: _Checker, name: str, methods: dict[str, dict[str, Any]]) -> None:
    source = methods[name]["source"]
    path = ("methods", name, "source")
    others = [m for m in method_names(study=True) if REGISTRY[m].kind != RETRAIN]
    if source not in others:
        raise check.fail(path, f"methods.{name}.source = {source!r} must be one of {others}")
    if source not in methods:
        raise check.fail(
            path if check.lines.line(path) else ("methods", name),
            f"methods.{name} retrains the final designs of methods.{source}, which the spec "
            f"does not run; add [methods.{source}] with the same seeds",
        )
    missing = [s for s in methods[name]["seeds"] if s not in methods[source]["seeds"]]
    if missing:
        raise check.fail(
            ("methods", name, "seeds"),
            f"methods.{name}.seeds has {missing}, for which methods.{source} has no run to "
            f"retrain (its seeds are {methods[source]['seeds']})",
        )
