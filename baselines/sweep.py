"""The paper's three baselines as sweeps of fixed-design trials (section "Baselines").

- ``default``: the learner (PPO unless ``algo`` says otherwise) on the default design for T;
  ``fixed`` is the same on a hand-chosen design (``baselines default --design``), labelled
  apart so that it is never averaged with the default body;
- ``random``: designs uniform within the bounds, one policy each, a total budget of 3 T by
  default (the paper's allowance) split into trials of ``design_timesteps`` (default T / 10);
  the best design-policy pair is reported;
- ``bayesopt``: scikit-optimize's ask/tell optimizer with a GP surrogate over the normalized
  design space; each evaluation trains a policy on the proposed design (``design_timesteps``,
  default T / 10, so about 10 designs in T as in the paper) and returns its mean evaluation
  return. With several workers it asks for a batch of points.

No winner's curse: random search and Bayesian optimization score their trials on the seeds of
choices (:func:`codesign.evaluation.selection_scores`, the protocol's number of episodes), choose
the best by that score, then score the chosen trial's design and policy again on fresh seeds
(:func:`codesign.evaluation.final_scores`). Their ``final.json`` reports the re-evaluation
(``return_mean``, ...) beside the score that chose it (``selection_return_mean``); the trials'
records keep their selection scores. Every evaluation step (Bayesian optimization's objective
episodes, the re-evaluation) is counted in ``timesteps_eval``. The ``default`` baseline chooses
nothing: its one trial is scored by the protocol directly.

A sweep directory (:class:`~baselines.sweepdir.SweepDir`)::

    sweep.json                 the settings
    trials/tNNN/               each trial: config.json, progress.csv, checkpoint/ (its final
                               policy), final.json (or failed.json)
    trials.csv                 one row per trial: id, status, return, design
    bayesopt.json              (bayesopt) every evaluated point and value, after each evaluation
    reevaluation.json          (random, bayesopt) the best trial scored again on fresh seeds
    final.json                 the best trial's design and (re-evaluated) return; steps summed
                               over all trials and the re-evaluation

Running the same sweep again skips the trials that finished (their final.json is kept) and a
re-evaluation already done; a trial killed midway continues from its last checkpoint.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from tqdm import tqdm

from baselines.bayesopt import N_INITIAL_POINTS
from baselines.executors import LocalExecutor, TrialFn
from baselines.methods import FIXED, METHODS, SEARCH, Method, get_method, method_names
from baselines.search import Search
from baselines.sweepdir import SweepDir
from baselines.trainer import train_fixed_design
from codesign.checkpoint import load_policy
from codesign.envs import check_design_env, check_env_kwargs
from codesign.evaluation import EVAL_ENVS, FINAL_EVAL_SEED_OFFSET, final_scores
from codesign.presets import DEFAULT_PRESET, Preset, resolve_settings
from codesign.record import RunResult
from codesign.rundir import RunDir
from gym_morph import DesignLike, DesignSpace

#: The paper gives random sampling three times the method's budget (its method record's).
RANDOM_BUDGET_FACTOR = METHODS["random"].budget_factor
#: The paper gives Bayesian optimization the method's budget ("about 10 designs").
BAYESOPT_BUDGET_FACTOR = METHODS["bayesopt"].budget_factor
#: Default budget of one trial of a search, as a fraction of T.
DESIGN_FRACTION = 0.1
#: The built-in methods that choose among trials, and so re-evaluate the chosen one on fresh
#: seeds (the registry's searches: :func:`baselines.methods.method_names`).
SEARCHES = method_names(SEARCH)
#: The built-in methods of :func:`run_baseline`: the fixed bodies and the searches.
BASELINES = method_names((FIXED, SEARCH))
#: Settings that sweeps of older versions did not record, and what their absence meant.
_SETTINGS_BEFORE = {"env_kwargs": {}, "reevaluate": False, "design": None}


def smallest_budget(fraction: float, steps: int, trial: Callable[[float], int] = int) -> int:
    """The smallest budget T whose trials, ``trial(T * fraction)`` steps each, have ``steps``.

    Args:
        fraction: A trial's share of T.
        steps: The steps a trial needs (one rollout of the learner).
        trial: How a trial's steps are rounded: ``int``, as :func:`run_baseline` makes its
            default trials, or ``round``, as a study's plan does.
    """
    budget = max(1, math.ceil(steps / fraction))
    while budget > 1 and int(trial((budget - 1) * fraction)) >= steps:
        budget -= 1
    while int(trial(budget * fraction)) < steps:
        budget += 1
    return budget


def train_trial(spec: dict[str, Any]) -> dict[str, Any]:
    """A real trial: the learner on ``spec["design"]`` (the fixed-design trainer)."""
    return train_fixed_design(
        spec["env_id"],
        spec["design"],
        spec["timesteps"],
        seed=spec["seed"],
        out=spec["out"],
        preset=spec["preset"],
        method=spec["method"],
        extra={"trial": spec["trial"], "u": spec["u"]},
        evaluation=spec.get("evaluation", "final"),
        env_kwargs=spec.get("env_kwargs"),
        command=spec.get("command"),
        **spec.get("overrides", {}),
    ).to_dict()


def reevaluate_trial(spec: dict[str, Any]) -> dict[str, Any]:
    """The chosen trial's design and final policy scored again by the protocol, on the seeds of
    final scores (``spec``: ``trial_dir``, ``seed``, ``env_kwargs``).

    Returns:
        The scores of :func:`codesign.evaluation.final_scores` and ``eval_episodes``.
    """
    trial = RunDir(spec["trial_dir"])
    record = trial.final()
    settings = resolve_settings(trial.config()["preset"])
    model, normalizer = load_policy(trial)
    env_kwargs = spec.get("env_kwargs") or {}
    design = check_design_env(record.env_id, env_kwargs).validate(record.design)
    scores = final_scores(
        model, record.env_id, design, settings, n_envs=EVAL_ENVS, seed=int(spec["seed"]),
        normalizer=normalizer, env_kwargs=env_kwargs,
    )  # fmt: skip
    return {**scores, "eval_episodes": settings.eval_episodes}


def check_sweep_dir(out: str, settings: dict[str, Any]) -> bool:
    """Whether ``out`` holds the sweep of ``settings`` already (False: no sweep yet).

    Raises:
        ValueError: If it holds a different sweep.
    """
    saved = SweepDir(out).sweep_settings()
    if saved is None:
        return False
    saved = {**_SETTINGS_BEFORE, **saved}
    if saved != json.loads(json.dumps(settings)):
        changed = sorted(k for k in set(saved) | set(settings) if saved.get(k) != settings.get(k))
        raise ValueError(
            f"{out} holds a different sweep (settings differ in {changed}); choose "
            "another --out, or repeat the original command to resume it"
        )
    return True


class Sweep:
    """The trials of one baseline run, in a directory that survives being killed.

    Args:
        out: The sweep directory.
        settings: Written to ``sweep.json``; a later run of the same sweep must match it.
        trial_fn: Runs one trial spec (top-level, picklable).
        executor: Where trials run.
        progress: Show a progress bar over trials.
        reevaluate_fn: Scores the chosen trial again (top-level, picklable; see
            :func:`reevaluate_trial`).
    """

    def __init__(
        self,
        out: str,
        settings: dict[str, Any],
        *,
        trial_fn: TrialFn = train_trial,
        executor: Any = None,
        progress: bool = False,
        reevaluate_fn: TrialFn = reevaluate_trial,
    ) -> None:
        self.out = out
        self.dir = SweepDir(out)
        self.trial_fn = trial_fn
        self.reevaluate_fn = reevaluate_fn
        self.executor = executor if executor is not None else LocalExecutor(1)
        self.progress = progress
        if not check_sweep_dir(out, settings):
            self.dir.create_sweep(settings)
        self.settings = settings
        self.records: dict[str, dict[str, Any]] = {}
        self.failures: dict[str, dict[str, Any]] = {}

    def trial_dir(self, trial: str) -> RunDir:
        """Directory of trial ``trial``."""
        return self.dir.trial(trial)

    def finished(self, trial: str) -> dict[str, Any] | None:
        """The record of a trial that finished in an earlier or this run, else None."""
        run = self.trial_dir(trial)
        return run.final().to_dict() if run.is_finished else None

    def run(
        self,
        specs: list[dict[str, Any]],
        bar: tqdm | None = None,
        on_outcome: Callable[[dict[str, Any], dict[str, Any]], None] | None = None,
    ) -> list[dict[str, Any]]:
        """Run the specs that have not finished; return one outcome per spec, in order.

        ``on_outcome(spec, outcome)`` is called as each trial ends (or is found finished).
        """
        outcomes: dict[str, dict[str, Any]] = {}
        todo = []
        for spec in specs:
            record = self.finished(spec["trial"])
            if record is not None:
                outcomes[spec["trial"]] = {"status": "ok", "record": record}
                self.records[spec["trial"]] = record
                if on_outcome is not None:
                    on_outcome(spec, outcomes[spec["trial"]])
                if bar is not None:
                    bar.update(1)
            else:
                todo.append(spec)
        for spec, outcome in self.executor.map(self.trial_fn, todo):
            trial = spec["trial"]
            run = self.trial_dir(trial)
            if outcome["status"] == "ok":
                run.write_final(outcome["record"])
                run.clear_failure()
                self.records[trial] = outcome["record"]
            else:
                run.write_failure({"spec": spec, **outcome})
                self.failures[trial] = outcome
            outcomes[trial] = outcome
            if on_outcome is not None:
                on_outcome(spec, outcome)
            if bar is not None:
                bar.update(1)
                best = self.best()
                if best is not None:
                    bar.set_postfix(best=f"{best['return_mean']:.1f}", failed=len(self.failures))
        return [outcomes[spec["trial"]] for spec in specs]

    def best(self) -> dict[str, Any] | None:
        """The successful trial with the highest mean return."""
        if not self.records:
            return None
        return max(self.records.values(), key=lambda r: r["return_mean"])

    def finish(self, method: str, seed: int, *, reevaluate: bool = False) -> RunResult:
        """Write ``trials.csv`` and the sweep's ``final.json``; return the latter.

        With ``reevaluate`` (a search), the best trial by its selection score is scored again
        on fresh seeds (through the executor, once: ``reevaluation.json`` keeps it), and
        ``final.json`` reports that score, with the selection score beside it.

        Raises:
            RuntimeError: If every trial failed, or the re-evaluation did.
        """
        rows = []
        for trial in sorted(set(self.records) | set(self.failures)):
            record = self.records.get(trial)
            rows.append(
                {
                    "trial": trial,
                    "status": "ok" if record else "failed",
                    "return_mean": record["return_mean"] if record else "",
                    "return_std": record["return_std"] if record else "",
                    "design": json.dumps(record["design"]) if record else "",
                    "eval_seeds": record.get("eval_seeds", "final") if record else "",
                    "error": "" if record else self.failures[trial]["error"],
                }
            )
        self.dir.write_trials_table(rows)
        best = self.best()
        if best is None:
            raise RuntimeError(
                f"every trial of {self.out} failed; see the failed.json files in its trials/"
            )
        records = list(self.records.values())
        final = RunResult.from_dict(best, run_dir=self.out)
        final.method, final.seed = method, seed
        final.extra = {
            "best_trial": best.get("trial"),
            "trials": len(records),
            "failed_trials": len(self.failures),
        }
        # The sweep's cost, for honest budget comparisons: every trial's steps.
        final.timesteps_train = int(sum(r["timesteps_train"] for r in records))
        final.timesteps_eval = int(sum(r["timesteps_eval"] for r in records))
        final.wall_time_s = float(sum(r["wall_time_s"] for r in records))
        if reevaluate:
            again = self._reevaluate(best)
            scores = again["scores"]
            final.extra["selection_return_mean"] = best["return_mean"]
            final.extra["selection_return_std"] = best["return_std"]
            final.return_mean, final.return_std = scores["return_mean"], scores["return_std"]
            final.stochastic_return_mean = scores["stochastic_return_mean"]
            final.stochastic_return_std = scores["stochastic_return_std"]
            final.eval_episodes = int(scores["eval_episodes"])
            final.timesteps_eval += int(scores["timesteps_eval"])
            final.wall_time_s += float(again["wall_time_s"])
        self.dir.write_final(final)
        return final

    def _reevaluate(self, best: dict[str, Any]) -> dict[str, Any]:
        """The best trial's re-evaluation: done once, kept in ``reevaluation.json``."""
        done = self.dir.reevaluation()
        if done is not None and done["trial"] == best["trial"] and done["design"] == best["design"]:
            return done
        spec = {
            "trial": best["trial"],
            "trial_dir": self.trial_dir(best["trial"]).path,
            "seed": int(best["seed"]) + FINAL_EVAL_SEED_OFFSET,
            "env_kwargs": self.settings.get("env_kwargs", {}),
        }
        start = time.perf_counter()
        ((_, outcome),) = self.executor.map(self.reevaluate_fn, [spec])
        if outcome["status"] != "ok":
            raise RuntimeError(
                f"re-evaluating the best trial {best['trial']} of {self.out} failed: "
                f"{outcome['error']}; repeat the command to try again"
            )
        record = {
            "trial": best["trial"],
            "design": best["design"],
            "seed": spec["seed"],
            "scores": outcome["record"],
            "wall_time_s": time.perf_counter() - start,
        }
        self.dir.write_reevaluation(record)
        return record

    def close(self) -> None:
        """Release the executor."""
        self.executor.close()


def _spec(
    *, env_id: str, trial: str, design_u: Any, space: DesignSpace, timesteps: int, seed: int,
    preset: str, method: str, out: str, overrides: dict[str, Any], evaluation: str,
    env_kwargs: dict[str, Any], command: list[str] | None, design: Any = None,
) -> dict[str, Any]:  # fmt: skip
    """One trial's spec (what :func:`train_trial` gets), JSON-ready."""
    if design is not None:  # a hand-chosen body, as given (not through the normalized cube)
        u = [float(v) for v in space.normalize(design)]
        design = space.as_dict(design)
    else:
        u = None if design_u is None else [float(v) for v in design_u]
        design = None if u is None else space.as_dict(space.from_unit(u))
    return {
        "env_id": env_id,
        "trial": trial,
        "u": u,
        "design": design,
        "timesteps": int(timesteps),
        "seed": int(seed),
        "preset": preset,
        "method": method,
        "out": SweepDir(out).trial(trial).path,
        "overrides": overrides,
        "evaluation": evaluation,
        "env_kwargs": env_kwargs,
        "command": command,
    }


def _budgets(
    timesteps: int, design_timesteps: int | None, total: int | None, factor: int
) -> tuple[int, int]:
    design_timesteps = int(design_timesteps or max(1, int(timesteps * DESIGN_FRACTION)))
    total = int(total or factor * timesteps)
    if design_timesteps <= 0 or total <= 0:
        raise ValueError("budgets must be positive")
    if total < design_timesteps:
        raise ValueError(
            f"the total budget {total} is smaller than one trial ({design_timesteps} steps)"
        )
    return design_timesteps, total


def _check_rollout(settings: Preset, steps: int, what: str) -> None:
    """Refuse a run or trial of fewer steps than one rollout of the learner: it would fail."""
    rollout = settings.rollout_size
    if steps >= rollout:
        return
    short = f"is less than one rollout of the learner ({settings.algo}: {rollout:,} steps)"
    fewer = "or fewer envs or steps per rollout (--n-envs, --n-steps)"
    if what == "timesteps":
        raise ValueError(f"timesteps={steps} {short}; use --timesteps {rollout} or more, {fewer}")
    if what == "design_timesteps":
        raise ValueError(
            f"a trial of design_timesteps={steps} steps {short}: every trial would fail; use "
            f"--design-timesteps {rollout} or more, {fewer}"
        )
    raise ValueError(
        f"a trial of T x {DESIGN_FRACTION:g} = {steps} steps {short}: every trial would fail; use "
        f"--timesteps {smallest_budget(DESIGN_FRACTION, rollout)} or more, or --design-timesteps "
        f"{rollout} or more, {fewer}"
    )


@dataclass(frozen=True, kw_only=True)
class _Plan:
    """A baseline's run, checked: what :func:`run_baseline` needs before its first trial."""

    method: Method
    space: DesignSpace
    body: Any
    env_kwargs: dict[str, Any]
    design_timesteps: int
    n_trials: int
    options: dict[str, Any]
    settings: dict[str, Any]


def _plan(
    method: str, env_id: str, timesteps: int, *, seed: int, design_timesteps: int | None,
    total_timesteps: int | None, preset: str, workers: int, space: DesignSpace | None,
    n_initial_points: int, env_kwargs: Mapping[str, Any] | None, design: DesignLike | None,
    overrides: dict[str, Any],
) -> _Plan:  # fmt: skip
    """Check a baseline's settings whole (see :func:`run_baseline`), before anything runs."""
    runs = method_names((FIXED, SEARCH))
    if method not in runs:
        raise ValueError(f"method={method!r} must be one of {list(runs)}")
    record = get_method(method)
    if (design is not None) != record.given_design:
        given = [m for m in runs if METHODS[m].given_design]
        raise ValueError(
            f"method={given[0]!r} trains on the given design: pass design=...; the other "
            f"methods choose theirs (for a hand-chosen body use method={given[0]!r})"
        )
    if timesteps <= 0:
        raise ValueError(f"timesteps={timesteps} must be positive")
    if workers < 1:
        raise ValueError(f"workers={workers} must be >= 1")
    env_kwargs = check_env_kwargs(env_kwargs)
    space = space if space is not None else check_design_env(env_id, env_kwargs)
    try:
        body = None if design is None else space.validate(design)
    except KeyError as err:  # an unknown parameter name: a bad value like the others
        raise ValueError(err.args[0]) from None
    resolved = resolve_settings(preset, **overrides)
    searches = record.kind == SEARCH
    if not searches:
        design_timesteps, total = int(timesteps), int(timesteps)
        _check_rollout(resolved, timesteps, "timesteps")
    else:
        given = design_timesteps
        design_timesteps, total = _budgets(
            timesteps, design_timesteps, total_timesteps, record.budget_factor
        )
        _check_rollout(resolved, design_timesteps, "design_timesteps" if given else "trial")
    n_trials = total // design_timesteps
    options = {k: v for k, v in {"n_initial_points": n_initial_points}.items()
               if k in record.search_options}  # fmt: skip
    settings = {
        "method": method,
        "env_id": env_id,
        "timesteps": int(timesteps),
        "seed": int(seed),
        "design_timesteps": design_timesteps,
        "total_timesteps": total,
        "trials": n_trials,
        "preset": preset,
        "overrides": overrides,
        "n_initial_points": options.get("n_initial_points"),
        "env_kwargs": env_kwargs,
        "reevaluate": searches,
        "design": None if body is None else space.as_dict(body),
    }
    return _Plan(
        method=record, space=space, body=body, env_kwargs=env_kwargs,
        design_timesteps=design_timesteps, n_trials=n_trials, options=options, settings=settings,
    )  # fmt: skip


def check_baseline(
    method: str,
    env_id: str,
    timesteps: int,
    *,
    seed: int = 0,
    out: str = "runs/baseline",
    design_timesteps: int | None = None,
    total_timesteps: int | None = None,
    preset: str = DEFAULT_PRESET,
    workers: int = 1,
    space: DesignSpace | None = None,
    n_initial_points: int = N_INITIAL_POINTS,
    env_kwargs: Mapping[str, Any] | None = None,
    design: DesignLike | None = None,
    **overrides: Any,
) -> None:
    """Check what :func:`run_baseline` would check before its first trial, and run nothing:
    the method, budgets, settings, env keywords, design, and that ``out`` holds no other sweep
    (the command refuses bad input with this before any work).

    Raises:
        ValueError: What is wrong, and how to fix it.
    """
    plan = _plan(
        method, env_id, timesteps, seed=seed, design_timesteps=design_timesteps,
        total_timesteps=total_timesteps, preset=preset, workers=workers, space=space,
        n_initial_points=n_initial_points, env_kwargs=env_kwargs, design=design,
        overrides=overrides,
    )  # fmt: skip
    check_sweep_dir(out, plan.settings)


def run_baseline(
    method: str,
    env_id: str,
    timesteps: int,
    *,
    seed: int = 0,
    out: str = "runs/baseline",
    design_timesteps: int | None = None,
    total_timesteps: int | None = None,
    preset: str = DEFAULT_PRESET,
    executor: Any = None,
    workers: int = 1,
    trial_fn: TrialFn = train_trial,
    space: DesignSpace | None = None,
    n_initial_points: int = N_INITIAL_POINTS,
    progress: bool = False,
    env_kwargs: Mapping[str, Any] | None = None,
    reevaluate_fn: TrialFn = reevaluate_trial,
    command: list[str] | None = None,
    design: DesignLike | None = None,
    **overrides: Any,
) -> RunResult:
    """Run one baseline; return its result (also its ``final.json``).

    Everything is checked before the first trial: the settings, the env keywords, the design,
    and that a trial holds at least one rollout of the learner (else every trial would fail).

    Args:
        method: A registered method of kind ``fixed`` or ``search``
            (:mod:`baselines.methods`): ``"default"``, ``"fixed"`` (the learner on ``design``
            for T), ``"random"``, ``"bayesopt"``, or one registered since.
        env_id: An env with the gym_morph design API.
        timesteps: T, the co-design budget the baseline is compared with.
        seed: Seeds the design draws, the optimizer and every trial.
        out: The sweep directory (resumed if it holds the same sweep).
        design_timesteps: Budget of one trial (a search; default T / 10).
        total_timesteps: Budget of the whole sweep (a search; default: the method's
            ``budget_factor`` T, :data:`RANDOM_BUDGET_FACTOR` T for ``random``,
            :data:`BAYESOPT_BUDGET_FACTOR` T for ``bayesopt``; a fixed body always uses T in
            one trial).
        preset: The preset (the method's).
        executor: A :mod:`baselines.executors` executor; default local processes.
        workers: Trials at once (also the size of an adaptive search's batches).
        trial_fn: Runs one trial (tests pass cheap synthetic objectives here).
        space: The design space (default: read from ``env_id``).
        n_initial_points: Random points before the GP proposes (``bayesopt``).
        progress: Show a progress bar over trials.
        env_kwargs: Keywords of every env of every trial (and of the re-evaluation).
        reevaluate_fn: Scores the chosen trial again (tests pass synthetic ones).
        command: The command line, recorded in every trial's ``config.json``.
        design: The body of ``fixed`` (array or dict name -> value, physical units; a dict may
            name some parameters, the others keep their default).
        **overrides: Preset fields for every trial.

    Raises:
        ValueError: On a bad method, budget, setting, env keyword or design, before any trial.
    """
    plan = _plan(
        method, env_id, timesteps, seed=seed, design_timesteps=design_timesteps,
        total_timesteps=total_timesteps, preset=preset, workers=workers, space=space,
        n_initial_points=n_initial_points, env_kwargs=env_kwargs, design=design,
        overrides=overrides,
    )  # fmt: skip
    record, space, body, env_kwargs = plan.method, plan.space, plan.body, plan.env_kwargs
    design_timesteps, n_trials, options = plan.design_timesteps, plan.n_trials, plan.options
    searches = record.kind == SEARCH
    executor = executor or LocalExecutor(workers)
    sweep = Sweep(
        out, plan.settings, trial_fn=trial_fn, executor=executor, progress=progress,
        reevaluate_fn=reevaluate_fn,
    )  # fmt: skip
    bar = tqdm(total=n_trials, unit="trial", desc=method, disable=not progress)
    spec = lambda trial, u, i: _spec(  # noqa: E731
        env_id=env_id, trial=trial, design_u=u, space=space, timesteps=design_timesteps,
        seed=seed * 1000 + i, preset=preset, method=method, out=out, overrides=overrides,
        evaluation="selection" if searches else "final", env_kwargs=env_kwargs,
        command=command, design=body,
    )  # fmt: skip
    try:
        if searches:
            search = record.search(space.dim, seed=seed, n_trials=n_trials, **options)
            _run_search(sweep, search, n_trials=n_trials, workers=workers, spec=spec, bar=bar)
        else:
            sweep.run([spec("t000", None, 0)], bar)
        return sweep.finish(method, seed, reevaluate=searches)
    finally:
        bar.close()
        sweep.close()


def _run_search(
    sweep: Sweep,
    search: Search,
    *,
    n_trials: int,
    workers: int,
    spec: Callable[[str, Any, int], dict[str, Any]],
    bar: tqdm,
) -> None:
    """The sweep's trials on the points ``search`` asks for, told to it as each batch ends.

    Trial ``i`` is ``tNNN``, the i-th point asked. A search that is not adaptive is asked for
    every trial at once (they run in parallel); an adaptive one for a batch of ``workers``.
    The search's ``log`` file keeps every evaluated point (``x``), its value (``y``: minus its
    return, as an optimizer minimizes; null for a failed trial), trial id and status, in the
    order they ended, written as each evaluation ends, before its batch is told.
    """
    log: dict[str, list] = {"trials": [], "x": [], "y": [], "status": []}
    done = 0
    while done < n_trials:
        left = n_trials - done
        points = search.ask(min(workers, left) if search.adaptive else left)
        specs = [spec(f"t{done + j:03d}", x, done + j) for j, x in enumerate(points)]
        if search.adaptive:
            # A trial that finished before a kill is reused only if it ran the point asked now
            # (the same seed and the same told values make the search ask the same points).
            for s in specs:
                record = sweep.finished(s["trial"])
                if record is not None and not np.allclose(record.get("u") or [], s["u"]):
                    sweep.trial_dir(s["trial"]).remove_final()
        values: dict[str, float | None] = {}

        def evaluated(s: dict[str, Any], outcome: dict[str, Any]) -> None:
            ok = outcome["status"] == "ok"
            values[s["trial"]] = outcome["record"]["return_mean"] if ok else None
            if search.log is not None:
                log["trials"].append(s["trial"])
                log["x"].append(s["u"])
                log["y"].append(-values[s["trial"]] if ok else None)
                log["status"].append(outcome["status"])
                sweep.dir.write_evaluations(search.log, log)

        sweep.run(specs, bar, on_outcome=evaluated)
        search.tell(points, [values[s["trial"]] for s in specs])
        done += len(points)
