"""The methods of the baselines and studies: one record each, in one registry that every part
reads.

A :class:`Method` record says what a method is: its kind (how its runs are built and run), its
spec-table keys, its default budget, how the report and the figures show it, and for a search
its search (:mod:`baselines.search`). The spec (:mod:`baselines.spec`), the sweeps
(:mod:`baselines.sweep`), the study (:mod:`baselines.study`), the report, the figures, the
comparisons and the command read :data:`METHODS`; none keeps a table of method names. A new
method is one :func:`register_method` call (and, for a new search, the module of its search)::

    from baselines.methods import SEARCH, Method, register_method

    register_method(Method(
        name="grid", kind=SEARCH, search=GridSearch, budget_factor=1,
        description="a grid over the designs, one policy each; the best re-evaluated",
        color="C8", shows_designs=True, path="my_package.grid:GRID",
    ))

The kinds:

- ``codesign`` (:data:`CODESIGN`): a co-design run (:func:`codesign.train`) with the record's
  ``design_learning`` (``codesign``, and its controls ``null`` and ``frozen``; every other
  registered design learner, :data:`codesign.design_learner.DESIGN_LEARNERS`, is a method of
  its own name once a spec asks for it, :func:`design_learner_method`);
- ``retrain`` (:data:`RETRAIN`): the learner from scratch on another run's final design, that
  of the spec's ``source`` method of the same seed (:func:`baselines.trainer.retrain`);
- ``fixed`` (:data:`FIXED`): the learner on one body, the default (``default``) or a given one
  (``fixed``, ``baselines default --design``), a sweep of one trial;
- ``search`` (:data:`SEARCH`): a sweep of trials on the designs its search asks for, the best
  re-evaluated on fresh episodes (``random``, ``bayesopt``);
- ``runner`` (:data:`RUNNER`): a method that makes its runs itself, through its record's
  ``runner`` (``ranking``, :mod:`codesign.ranking`), with its spec table's ``options``.

A worker process (a local one, or a Ray task) resolves a study run's method by its name. A
method registered at run time, which the worker has not registered, is found through its
``path``, ``"module:attr"`` of the record: the worker imports it and registers it there too.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from baselines.bayesopt import BayesOpt
from baselines.random_search import RandomSearch
from baselines.search import SearchFactory
from codesign.design_learner import DESIGN_LEARNERS

#: A co-design run, with the record's ``design_learning``.
CODESIGN = "codesign"
#: The learner from scratch on another run's final design.
RETRAIN = "retrain"
#: The learner on one body (a sweep of one trial).
FIXED = "fixed"
#: A sweep of trials on the designs a search asks for; the best re-evaluated.
SEARCH = "search"
#: A method that makes its runs itself (its record's ``runner``).
RUNNER = "runner"
#: The kinds of method, each a way of building and running a method's runs.
KINDS = (CODESIGN, RETRAIN, FIXED, SEARCH, RUNNER)
#: The keys of a method's spec table (``[methods.NAME]``), by kind.
KIND_KEYS = {
    CODESIGN: ("seeds", "overrides"),
    RETRAIN: ("seeds", "overrides", "source"),
    FIXED: ("seeds", "overrides"),
    SEARCH: ("seeds", "overrides", "budget", "trial_fraction"),
    RUNNER: ("seeds", "overrides", "options"),
}
#: The colour of a method that names none.
OTHER_COLOR = "C7"


@dataclass(frozen=True)
class Method:
    """One method of the baselines and studies.

    Attributes:
        name: Its name: the spec's ``[methods.NAME]``, the ``method`` of its records.
        kind: One of :data:`KINDS`: how its runs are built and run.
        description: What it is, a phrase for the report's table of methods.
        color: Its matplotlib colour in every figure.
        budget_factor: (a search) The sweep's budget as a multiple of T when the spec or the
            command gives none.
        design_learning: (a co-design kind) The ``design_learning`` its runs train with
            (:data:`codesign.presets.DESIGN_LEARNINGS`).
        search: (a search) Makes its search (a :class:`~baselines.search.SearchFactory`).
        search_options: (a search) The keywords of :func:`~baselines.sweep.run_baseline` its
            search takes (``n_initial_points``), recorded in ``sweep.json``.
        source: (a retrain) The method whose final designs it retrains when the spec names
            none.
        design_variant: (a fixed kind) The method that runs it on a given body instead
            (``default`` -> ``fixed``, ``baselines default --design``).
        given_design: (a fixed kind) Whether it trains on a body it is given.
        study: Whether a study spec may run it (``fixed``'s body is given on the command line).
        command_help: The help of its ``baselines NAME`` command; None for no command.
        shows_designs: Whether the report draws and tables its final designs.
        shows_trend: Whether the report draws its design distribution over training.
        compared_with_all: Whether the report compares it with every other method of a study.
        compared_with: The methods the report also compares it with.
        note: A paragraph for the report's reading of the numbers when a study runs it.
        runner: (a runner) ``"module:attr"`` of the function that makes one of its runs:
            ``runner(env_id, timesteps, *, seed, out, preset, options, command, env_kwargs,
            **overrides) -> RunResult``, continuing the run in ``out`` if there is one.
        check_options: (a runner) ``"module:attr"`` of the function that checks its spec
            table's ``options`` before any run: ``check(options, *, timesteps, settings,
            envs) -> options`` (``envs``: ``{env_id: env_kwargs}``), raising ValueError.
        keys: The keys of its spec table (default: its kind's, :data:`KIND_KEYS`).
        path: ``"module:attr"`` of this record, for a method registered at run time: a worker
            that does not know the method imports it from there. None for the built-ins.
    """

    name: str
    kind: str
    description: str
    color: str = OTHER_COLOR
    budget_factor: float | None = None
    design_learning: str | None = None
    search: SearchFactory | None = None
    search_options: tuple[str, ...] = ()
    source: str | None = None
    design_variant: str | None = None
    given_design: bool = False
    study: bool = True
    command_help: str | None = None
    shows_designs: bool = False
    shows_trend: bool = False
    compared_with_all: bool = False
    compared_with: tuple[str, ...] = ()
    note: str = ""
    runner: str | None = None
    check_options: str | None = None
    keys: tuple[str, ...] = field(default=())
    path: str | None = None

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"method {self.name!r}: kind={self.kind!r} must be one of {KINDS}")
        if not self.keys:
            object.__setattr__(self, "keys", KIND_KEYS[self.kind])
        needs = {
            CODESIGN: ("design_learning",),
            SEARCH: ("search", "budget_factor"),
            RETRAIN: ("source",),
            RUNNER: ("runner",),
        }.get(self.kind, ())
        missing = [f for f in needs if getattr(self, f) is None]
        if missing:
            raise ValueError(
                f"method {self.name!r} of kind {self.kind!r} needs {', '.join(missing)}"
            )


def load_path(path: str) -> Any:
    """The object ``"module:attr"`` names (imported now)."""
    module, _, attr = path.partition(":")
    return getattr(importlib.import_module(module), attr)


_REGISTRY: dict[str, Method] = {}
#: Every registered method by name, in the report's order (the order of every table and
#: figure of runs): a read-only view of the registry.
METHODS: Mapping[str, Method] = MappingProxyType(_REGISTRY)


def register_method(method: Method, replace: bool = False) -> Method:
    """Add ``method`` to :data:`METHODS` (after the methods registered before it); return it.

    Args:
        method: The record.
        replace: Replace a registered method of the same name (in its place) instead of
            refusing it.

    Raises:
        ValueError: If a method of that name is registered and ``replace`` is false.
    """
    if method.name in _REGISTRY and not replace:
        raise ValueError(
            f"a method named {method.name!r} is registered already; choose another name, or "
            "pass replace=True"
        )
    _REGISTRY[method.name] = method
    return method


def unregister_method(name: str) -> None:
    """Remove the method ``name`` from :data:`METHODS` (a test's, or one replaced for good)."""
    _REGISTRY.pop(name, None)


def design_learner_method(name: str) -> Method | None:
    """The co-design method of a registered design learner that no method record names (a
    plugin's, such as the guide's ``cem``), registered now; None if there is none.

    A design learner becomes a study method when it is first asked for by name (a spec's
    ``[methods.NAME]``, a worker's task), so that the registry, and with it every report's
    comparisons, holds only the methods that are used.
    """
    if name in _REGISTRY:
        return _REGISTRY[name]
    learner = DESIGN_LEARNERS.get(name)
    if learner is None or learner.method != name:
        return None
    return register_method(
        Method(
            name=name, kind=CODESIGN, design_learning=name, description=learner.label,
            shows_designs=True,
        )
    )  # fmt: skip


def get_method(name: str, path: str | None = None) -> Method:
    """The registered method ``name``; where it is not registered in this process (a worker)
    and ``path`` (``"module:attr"``) is given, the record found there, registered first; else a
    registered design learner's method (:func:`design_learner_method`).

    Raises:
        ValueError: If no method of that name is registered (or found at ``path``).
    """
    if name not in _REGISTRY and path is None:
        design_learner_method(name)
    if name not in _REGISTRY and path is not None:
        record = load_path(path)
        if not isinstance(record, Method) or record.name != name:
            raise ValueError(f"{path} is not the record of the method {name!r}")
        register_method(record)
    if name not in _REGISTRY:
        raise ValueError(
            f"unknown method {name!r}; the methods are {list(_REGISTRY)}. A method registered "
            "at run time must be registered in every worker: give its record a path "
            "('module:attr')"
        )
    return _REGISTRY[name]


def method_names(
    kind: str | tuple[str, ...] | None = None, study: bool | None = None
) -> tuple[str, ...]:
    """The names of the registered methods, in the report's order, of ``kind`` (one or
    several; None: every kind), those a study may run (``study=True``) or not."""
    kinds = (kind,) if isinstance(kind, str) else kind
    return tuple(
        m.name
        for m in _REGISTRY.values()
        if (kinds is None or m.kind in kinds) and (study is None or m.study == study)
    )


def method_key(name: str) -> tuple[int, str]:
    """Sort key of a method: the order of :data:`METHODS`, then other names alphabetically."""
    names = list(_REGISTRY)
    return (names.index(name) if name in names else len(names), name)


def color(name: str) -> str:
    """The figure colour of the method ``name`` (:data:`OTHER_COLOR` for an unknown one)."""
    method = _REGISTRY.get(name)
    return method.color if method is not None else OTHER_COLOR


def comparisons() -> tuple[tuple[str, str], ...]:
    """The report's comparisons ``(method, against)``: each method compared with every other
    (co-design) against each other method a study may run, then each method's own
    ``compared_with`` (the retrained designs against the default body)."""
    study = method_names(study=True)
    pairs = [
        (m.name, other)
        for m in _REGISTRY.values()
        if m.compared_with_all
        for other in study
        if other != m.name
    ]
    pairs += [(m.name, against) for m in _REGISTRY.values() for against in m.compared_with]
    return tuple(pairs)


def _builtins() -> list[Method]:
    """The paper's methods, in the report's order."""
    return [
        Method(
            name="codesign", kind=CODESIGN, design_learning="reinforce", color="C0",
            description="co-design: its final design under its own policy",
            shows_designs=True, shows_trend=True, compared_with_all=True,
        ),
        Method(
            name="retrain", kind=RETRAIN, source="codesign", color="C4",
            description="the learner from scratch on a co-design run's final design",
            compared_with=("default",),
            note="`codesign` against `retrain` separates the body from the policy: the same "
            "final designs, under co-design's own policy and under a policy trained from "
            "scratch for T. `retrain` against `default` asks whether co-design's bodies are "
            "better bodies when each is trained from scratch.",
        ),
        Method(
            name="null", kind=CODESIGN, design_learning="null", color="C5",
            description="co-design with the returns of every design batch permuted at random",
            shows_designs=True, shows_trend=True,
        ),
        Method(
            name="frozen", kind=CODESIGN, design_learning="frozen", color="C6",
            description="co-design without design updates or pruning: the initial mixture, "
            "then its mode",
        ),
        Method(
            name="ranking", kind=RUNNER, color="C8", runner="codesign.ranking:study_run",
            check_options="codesign.ranking:check_options",
            description="the ranking learner: a shared policy, then successive halving of "
            "bodies each fine-tuned alone; every step in T",
            shows_designs=True, compared_with=("default", "codesign"),
        ),
        Method(
            name="default", kind=FIXED, color="C1", design_variant="fixed",
            description="the learner on the default design",
            command_help="the learner (--algo, PPO by default) on the default design for the "
            "budget T",
        ),
        Method(
            # The paper gives random sampling three times the method's budget.
            name="random", kind=SEARCH, search=RandomSearch, budget_factor=3, color="C2",
            description="random designs, one policy each; the best re-evaluated",
            command_help="random designs, one policy each, best pair (budget 3 T)",
            shows_designs=True,
        ),
        Method(
            # The paper gives Bayesian optimization the method's budget ("about 10 designs").
            name="bayesopt", kind=SEARCH, search=BayesOpt, budget_factor=1, color="C3",
            search_options=("n_initial_points",),
            description="Bayesian optimization, one policy per design; the best re-evaluated",
            command_help="Bayesian optimization over designs, one policy per proposal "
            "(budget T)",
            shows_designs=True,
        ),
        Method(
            name="fixed", kind=FIXED, given_design=True, study=False,
            description="the learner on a hand-chosen design",
        ),
    ]  # fmt: skip


for _method in _builtins():
    register_method(_method)
