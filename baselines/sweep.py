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
from typing import Any

import numpy as np
from tqdm import tqdm

from baselines.executors import LocalExecutor, TrialFn
from baselines.sweepdir import SweepDir
from baselines.trainer import train_fixed_design
from codesign.checkpoint import load_policy
from codesign.envs import check_design_env, check_env_kwargs
from codesign.evaluation import EVAL_ENVS, FINAL_EVAL_SEED_OFFSET, final_scores
from codesign.presets import DEFAULT_PRESET, Preset, resolve_settings
from codesign.record import RunResult
from codesign.rundir import RunDir
from gym_morph import DesignLike, DesignSpace

#: The paper gives random sampling three times the method's budget.
RANDOM_BUDGET_FACTOR = 3
#: The paper gives Bayesian optimization the method's budget ("about 10 designs").
BAYESOPT_BUDGET_FACTOR = 1
#: Default budget of one trial of random search and Bayesian optimization, as a fraction of T.
DESIGN_FRACTION = 0.1
#: The methods that choose among trials, and so re-evaluate the chosen one on fresh seeds.
SEARCHES = ("random", "bayesopt")
#: The methods of :func:`run_baseline`: the default body, a hand-chosen one, the searches.
BASELINES = ("default", "fixed", *SEARCHES)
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
        model, record.env_id, design, settings, EVAL_ENVS, int(spec["seed"]),
        normalizer=normalizer, env_kwargs=env_kwargs,
    )  # fmt: skip
    return {**scores, "eval_episodes": settings.eval_episodes}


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
        saved = self.dir.sweep_settings()
        if saved is not None:
            saved = {**_SETTINGS_BEFORE, **saved}
            if saved != json.loads(json.dumps(settings)):
                changed = sorted(
                    k for k in set(saved) | set(settings) if saved.get(k) != settings.get(k)
                )
                raise ValueError(
                    f"{out} holds a different sweep (settings differ in {changed}); choose "
                    "another --out, or repeat the original command to resume it"
                )
        else:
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

    def finish(self, method: str, seed: int, reevaluate: bool = False) -> RunResult:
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
    env_id, trial, design_u, space, timesteps, seed, preset, method, out, overrides, env_kwargs,
    command, design=None,
):  # fmt: skip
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
        "evaluation": "selection" if method in SEARCHES else "final",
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


def run_baseline(
    method: str,
    env_id: str,
    timesteps: int,
    seed: int = 0,
    out: str = "runs/baseline",
    design_timesteps: int | None = None,
    total_timesteps: int | None = None,
    preset: str = DEFAULT_PRESET,
    executor: Any = None,
    workers: int = 1,
    trial_fn: TrialFn = train_trial,
    space: DesignSpace | None = None,
    n_initial_points: int = 3,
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
        method: ``"default"``, ``"fixed"`` (the learner on ``design`` for T), ``"random"`` or
            ``"bayesopt"``.
        env_id: An env with the gym_morph design API.
        timesteps: T, the co-design budget the baseline is compared with.
        seed: Seeds the design draws, the optimizer and every trial.
        out: The sweep directory (resumed if it holds the same sweep).
        design_timesteps: Budget of one trial (``random``, ``bayesopt``; default T / 10).
        total_timesteps: Budget of the whole sweep (default: :data:`RANDOM_BUDGET_FACTOR` T
            for ``random``, :data:`BAYESOPT_BUDGET_FACTOR` T for ``bayesopt``; ``default``
            always uses T in one trial).
        preset: The preset (the method's).
        executor: A :mod:`baselines.executors` executor; default local processes.
        workers: Trials at once (also the size of Bayesian optimization's batches).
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
    if method not in BASELINES:
        raise ValueError(f"method={method!r} must be one of {list(BASELINES)}")
    if (design is not None) != (method == "fixed"):
        raise ValueError(
            "method='fixed' trains on the given design: pass design=...; the other methods "
            "choose theirs (for a hand-chosen body use method='fixed')"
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
    if method in ("default", "fixed"):
        design_timesteps, total = int(timesteps), int(timesteps)
        _check_rollout(resolved, timesteps, "timesteps")
    else:
        given = design_timesteps
        factor = RANDOM_BUDGET_FACTOR if method == "random" else BAYESOPT_BUDGET_FACTOR
        design_timesteps, total = _budgets(timesteps, design_timesteps, total_timesteps, factor)
        _check_rollout(resolved, design_timesteps, "design_timesteps" if given else "trial")
    n_trials = total // design_timesteps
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
        "n_initial_points": n_initial_points if method == "bayesopt" else None,
        "env_kwargs": env_kwargs,
        "reevaluate": method in SEARCHES,
        "design": None if body is None else space.as_dict(body),
    }
    executor = executor or LocalExecutor(workers)
    sweep = Sweep(out, settings, trial_fn, executor, progress, reevaluate_fn)
    bar = tqdm(total=n_trials, unit="trial", desc=method, disable=not progress)
    spec = lambda trial, u, i: _spec(  # noqa: E731
        env_id, trial, u, space, design_timesteps, seed * 1000 + i, preset, method, out,
        overrides, env_kwargs, command, body,
    )  # fmt: skip
    try:
        if method in ("default", "fixed"):
            sweep.run([spec("t000", None, 0)], bar)
        elif method == "random":
            rng = np.random.default_rng(seed)
            us = rng.uniform(-1.0, 1.0, size=(n_trials, space.dim))
            sweep.run([spec(f"t{i:03d}", us[i], i) for i in range(n_trials)], bar)
        else:
            _bayesopt(sweep, space, n_trials, workers, seed, n_initial_points, spec, bar)
        return sweep.finish(method, seed, reevaluate=method in SEARCHES)
    finally:
        bar.close()
        sweep.close()


def _bayesopt(
    sweep: Sweep,
    space: DesignSpace,
    n_trials: int,
    workers: int,
    seed: int,
    n_initial_points: int,
    spec: Callable[[str, Any, int], dict[str, Any]],
    bar: tqdm,
) -> None:
    from skopt import Optimizer

    # skopt minimizes: it is told -return. A failed evaluation (saved as null) is told the worst
    # value seen so far (or 0), so that the optimizer moves away from it instead of asking for it
    # again.
    optimizer = Optimizer(
        [(-1.0, 1.0)] * space.dim,
        base_estimator="GP",
        n_initial_points=min(n_initial_points, n_trials),
        random_state=seed,
    )
    state: dict[str, list] = {"trials": [], "x": [], "y": [], "status": []}
    done = 0
    while done < n_trials:
        k = min(workers, n_trials - done)
        xs = optimizer.ask(n_points=k) if k > 1 else [optimizer.ask()]
        specs = [spec(f"t{done + j:03d}", x, done + j) for j, x in enumerate(xs)]
        # A trial that finished before a kill is reused only if it ran the point asked now
        # (the same seed and the same told points make the optimizer ask the same points).
        for s in specs:
            record = sweep.finished(s["trial"])
            if record is not None and not np.allclose(record.get("u") or [], s["u"]):
                sweep.trial_dir(s["trial"]).remove_final()
        values: dict[str, float | None] = {}

        def record(s: dict[str, Any], outcome: dict[str, Any]) -> None:
            # Saved as each evaluation ends, before the batch is told to the optimizer.
            ok = outcome["status"] == "ok"
            values[s["trial"]] = -outcome["record"]["return_mean"] if ok else None
            state["trials"].append(s["trial"])
            state["x"].append(s["u"])
            state["y"].append(values[s["trial"]])
            state["status"].append(outcome["status"])
            sweep.dir.write_bayesopt(state)

        sweep.run(specs, bar, on_outcome=record)
        told = [y for y in state["y"] if y is not None]
        worst = max(told) if told else 0.0
        ys = [worst if values[s["trial"]] is None else values[s["trial"]] for s in specs]
        optimizer.tell([list(x) for x in xs], ys)
        done += k
