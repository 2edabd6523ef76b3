"""A study: co-design against the baselines over seeds, as one command.

A study is a TOML spec (:mod:`baselines.spec`) run into a study directory
(:class:`~baselines.studydir.StudyDir`). :func:`plan` turns the spec into runs, one per env,
method and seed; :func:`run_study` runs them through an executor of :mod:`baselines.executors`
(one run per worker; a sweep's trials run one after another inside its worker), a retrain once
its source run has finished (it is skipped, and recorded so, when that run failed). Running it
again continues a killed study: finished runs are skipped, a killed co-design run or retrain
resumes from its checkpoint, a killed sweep from its finished trials; failed runs are tried
again. A run that fails is recorded (``failed.json`` in its directory, and in ``study.json``)
and the study goes on. The report of its finished runs is :mod:`baselines.report`'s.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from baselines.executors import ClusterLostError, LocalExecutor, SerialExecutor, TrialFn
from baselines.methods import (
    CODESIGN,
    FIXED,
    RETRAIN,
    RUNNER,
    SEARCH,
    Method,
    get_method,
    load_path,
    method_key,
)
from baselines.spec import SpecError, StudySpec, load_spec
from baselines.studydir import STUDY, STUDY_SPEC, StudyDir, run_name
from baselines.sweep import run_baseline
from baselines.sweepdir import open_run
from baselines.trainer import retrain
from codesign.presets import DESIGN_LEARNINGS
from codesign.rundir import RunDir, RunDirError
from codesign.training import train

#: Format of study.json.
STUDY_FORMAT = 1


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
    retrains of its runs can start early). With the spec's ``order = "seed"``, that order
    within each seed, and the seeds one after another."""
    runs = []
    T = spec.timesteps
    for env in spec.envs:
        for method, m in spec.methods.items():
            record = get_method(method)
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
                if record.path is not None:  # a worker that does not know it imports it
                    task["method_path"] = record.path
                steps, source = T, None
                if record.kind == SEARCH:
                    trial = int(round(m["trial_fraction"] * T))
                    total = int(round(m["budget"] * T))
                    task.update(design_timesteps=trial, total_timesteps=total)
                    steps = (total // trial) * trial
                if record.kind == RETRAIN:
                    source = run_name(env, m["source"], seed)
                    task["source"] = os.path.join(out, source)
                if record.kind == RUNNER:
                    task["options"] = dict(m.get("options", {}))
                runs.append(PlannedRun(name, env, method, seed, steps, source, task))
    order = lambda r: method_key(r.method)[0]  # noqa: E731 - the report's order of methods
    if spec.order == "seed":  # whole seeds first; within one, as below
        return sorted(runs, key=lambda r: (r.seed, -r.steps, order(r), r.env_id))
    return sorted(runs, key=lambda r: (-r.steps, order(r), r.env_id, r.seed))


def run_study_run(task: dict[str, Any]) -> dict[str, Any]:
    """Run one run of a study (in a worker); return its ``final.json`` record.

    The method is the registry's of the task's name (:func:`baselines.methods.get_method`; one
    registered at run time is imported from its record's ``path``), and its kind says how the
    run is made. A co-design run with a ``config.json`` resumes from its checkpoint, and so
    does a retrain that was killed; a sweep resumes from its finished trials (and a killed
    trial from its checkpoint). An earlier failure is forgotten first.
    """
    method = get_method(task["method"], task.get("method_path"))
    run = open_run(task["out"])
    run.clear_failure()
    if run.exists() and not os.listdir(run.path):
        os.rmdir(run.path)  # left by a failure recorded before the run had made anything
    common = {"env_kwargs": task["env_kwargs"], **task["overrides"]}
    return _RUNS[method.kind](method, task, run, common).to_dict()


def _run_codesign(method: Method, task: dict[str, Any], run: RunDir, common: dict) -> Any:
    """A co-design run with the method's design learning."""
    if method.design_learning != DESIGN_LEARNINGS[0]:
        # A control sets its own; the method's (reinforce, the first) is the preset's, which a
        # spec may not override.
        common["design_learning"] = method.design_learning
    if run.exists() and not run.has_config:
        raise RunDirError(
            f"{run.path} exists but holds no config.json: it is not a run of this study; "
            "move it away and run the study again"
        )
    return train(
        task["env_id"], int(task["timesteps"]), seed=task["seed"], out=run.path,
        preset=task["preset"], resume=run.has_config, command=task.get("command") or None,
        **common,
    )  # fmt: skip


def _run_retrain(method: Method, task: dict[str, Any], run: RunDir, common: dict) -> Any:
    """The learner from scratch on the final design of the task's source run."""
    return retrain(
        task["source"], int(task["timesteps"]), seed=task["seed"], out=run.path,
        preset=task["preset"], command=task.get("command") or None, **common,
    )  # fmt: skip


def _run_sweep(method: Method, task: dict[str, Any], run: RunDir, common: dict) -> Any:
    """A baseline's sweep, its trials one after another in this worker."""
    return run_baseline(
        method.name, task["env_id"], int(task["timesteps"]), seed=task["seed"], out=run.path,
        design_timesteps=task.get("design_timesteps"),
        total_timesteps=task.get("total_timesteps"),
        preset=task["preset"], executor=SerialExecutor(),
        command=task.get("command") or None, **common,
    )  # fmt: skip


def _run_runner(method: Method, task: dict[str, Any], run: RunDir, common: dict) -> Any:
    """A run of a method that makes its runs itself (its record's ``runner``), continuing the
    one in the task's directory."""
    runner = load_path(method.runner)
    return runner(
        task["env_id"], int(task["timesteps"]), seed=task["seed"], out=run.path,
        preset=task["preset"], options=task.get("options", {}),
        command=task.get("command") or None, **common,
    )  # fmt: skip


#: How a study makes a run of each kind of method (:data:`baselines.methods.KINDS`).
_RUNS: dict[str, Callable[[Method, dict[str, Any], RunDir, dict], Any]] = {
    CODESIGN: _run_codesign,
    RETRAIN: _run_retrain,
    FIXED: _run_sweep,
    SEARCH: _run_sweep,
    RUNNER: _run_runner,
}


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
    *,
    progress: Callable[[StudyProgress], None] | None = None,
    command: list[str] | None = None,
    restore: str | None = None,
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
        restore: An exported study (``baselines study report DIR --export EXPORT``, the records
            a repository keeps) of this spec: its finished runs are copied into ``out`` first
            (those ``out`` lacks), so that the study continues on a machine that does not have
            its run directories. A retrain needs only its source's records, so a restored
            co-design run can be retrained; an unfinished run starts again from scratch.

    Raises:
        SpecError: If the spec is wrong, before anything runs.
        RunDirError: If ``out`` holds something else, another study, or is being run by
            another process; if ``restore`` is not an export of this spec, or one of its
            finished runs is in ``out`` unfinished (nothing is copied then).
        KeyboardInterrupt: Passed on after ``study.json`` is written and the runs in flight
            have ended (the executor's ``stop``; they keep what they saved: run the study again
            to continue), with the lock held until then.
        ClusterLostError: If the executor's cluster went away mid-study (a Ray cluster whose
            head stopped), after ``study.json`` is written with the runs in flight pending: the
            message says that the finished runs are kept and the same command continues.
    """
    spec, text, saved = _check_study(spec_path, out)
    study = StudyDir(out)
    runs = plan(spec, out, command)
    restored = _restorable(restore, spec, runs) if restore is not None else []
    executor = executor if executor is not None else LocalExecutor(1)
    capacity = max(1, int(getattr(executor, "workers", 1)))
    with study.locked():
        study.create(text)
        saved = _restore(restore, restored, saved) if restored else saved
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
        except BaseException as err:
            for name in running:
                status[name]["status"] = "pending"
                status[name].pop("started", None)
            emit("interrupted")
            # Still holding the lock: the runs in flight end (and save their checkpoints)
            # before another `study run` may start on the same directory.
            stop = getattr(executor, "stop", None)
            if callable(stop):
                stop()
            if isinstance(err, ClusterLostError):
                done = sum(1 for entry in status.values() if entry["status"] == "done")
                raise ClusterLostError(
                    f"{err}: the study's {done} finished run(s) are kept in {out}; once the "
                    "cluster is back, the same command continues the study"
                ) from None
            raise
    return state


def check_study(spec_path: str, out: str, restore: str | None = None) -> None:
    """Check what :func:`run_study` checks before it runs anything, and run nothing: the spec,
    that ``out`` holds this study or nothing, that no other process runs it, and ``restore``'s
    export (the command refuses bad input with this before an executor starts).

    Raises:
        SpecError: If the spec is wrong.
        RunDirError: As :func:`run_study` would, before its first run.
    """
    spec, _, _ = _check_study(spec_path, out)
    StudyDir(out).check_unlocked()
    if restore is not None:
        _restorable(restore, spec, plan(spec, out))


def _check_study(spec_path: str, out: str) -> tuple[StudySpec, str, dict[str, Any] | None]:
    """The spec, its text and the ``study.json`` in ``out`` (None: a new study), checked."""
    spec, text = load_spec(spec_path)
    study = StudyDir(out)
    saved = study.state()
    if saved is None and study.exists() and os.listdir(study.path):
        raise RunDirError(
            f"{out} exists and is not a study directory (no {STUDY}); choose another --out"
        )
    if saved is not None and (changed := _spec_changes(saved, spec)):
        raise RunDirError(
            f"{out} holds a different study (the specs differ in {changed}); choose another "
            f"--out, or run it with its own spec ({study.file(STUDY_SPEC)})"
        )
    return spec, text, saved


def _spec_changes(state: dict[str, Any], spec: StudySpec) -> list[str]:
    """The keys in which the spec a ``study.json`` holds differs from ``spec`` (none: the same
    study)."""
    old, new = state.get("spec") or {}, spec.to_dict()
    return sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))


def restorable(spec: StudySpec, out: str, source: str) -> list[PlannedRun]:
    """The runs that ``--restore source`` would copy into the study directory ``out``: those
    ``source`` holds finished and ``out`` does not (none where ``source`` is this study's
    registered spec's folder with no export yet).

    Raises:
        RunDirError: If ``source`` is not an export of this study, or ``out`` holds an
            unfinished run that ``source`` has finished (checked whole, before any copy).
    """
    return _restorable(source, spec, plan(spec, out))


def _nothing_exported(source: str, spec: StudySpec) -> bool:
    """Whether ``source`` holds this study's spec and no export yet: a registered study's
    folder before its first export, where --restore has nothing to copy (so that one command
    continues every study of a registration, run or not)."""
    exported = StudyDir(source)
    if os.path.isfile(exported.file(STUDY)) or not os.path.isfile(exported.file(STUDY_SPEC)):
        return False
    try:
        registered, _ = load_spec(exported.file(STUDY_SPEC))
    except SpecError:
        return False
    return registered.to_dict() == spec.to_dict()


def _restorable(source: str, spec: StudySpec, runs: list[PlannedRun]) -> list[PlannedRun]:
    """The runs of ``runs`` that the exported study ``source`` holds finished and ``out`` does
    not: checked whole before anything is copied. None where ``source`` is this study's
    registered folder before its first export."""
    if _nothing_exported(source, spec):
        return []
    exported = StudyDir(source)
    if not os.path.isfile(exported.file(STUDY)) and os.path.isfile(exported.file(STUDY_SPEC)):
        raise RunDirError(
            f"--restore {source} holds the spec of another study and no export (no {STUDY}); "
            "give this study's folder, or the one `baselines study report DIR --export FOLDER` "
            "wrote"
        )
    if not os.path.isfile(exported.file(STUDY)):
        raise RunDirError(
            f"--restore {source} is not an exported study (no {STUDY}); give the folder that "
            "`baselines study report DIR --export FOLDER` wrote"
        )
    if changed := _spec_changes(exported.state() or {}, spec):
        raise RunDirError(
            f"--restore {source} is an export of a different study (the specs differ in "
            f"{changed}); restore it with its own spec ({exported.file(STUDY_SPEC)})"
        )
    chosen = []
    for r in runs:
        if not open_run(os.path.join(source, r.name)).is_finished:
            continue
        here = open_run(r.out)
        if here.is_finished:
            continue  # finished here too: this directory's own record is kept
        if here.exists():
            raise RunDirError(
                f"{r.out} holds an unfinished run that {source} has finished; move it away to "
                "restore the finished one (or run without --restore to continue it)"
            )
        chosen.append(r)
    return chosen


def _restore(
    source: str, runs: list[PlannedRun], saved: dict[str, Any] | None
) -> dict[str, Any] | None:
    """Copy ``runs`` from the exported study ``source`` into their directories; ``saved`` with
    the export's wall times of those runs (the report's time per run)."""
    exported = StudyDir(source).state() or {}
    merged = json.loads(json.dumps(saved or {"runs": {}}))
    merged.setdefault("runs", {})
    for r in runs:
        # Through a temporary name, so that a copy cut short is not taken for a finished run.
        partial = r.out + ".restoring"
        shutil.rmtree(partial, ignore_errors=True)
        shutil.copytree(os.path.join(source, r.name), partial)
        os.replace(partial, r.out)
        wall = exported.get("runs", {}).get(r.name, {}).get("wall_time_s")
        if wall is not None:
            merged["runs"].setdefault(r.name, {})["wall_time_s"] = wall
    return merged


def _initial_state(
    spec: StudySpec, runs: list[PlannedRun], saved: dict[str, Any] | None
) -> dict[str, Any]:
    """``study.json`` at the start of an attempt: each run's status read from its directory."""
    before = (saved or {}).get("runs", {})
    status = {}
    for r in runs:
        run = open_run(r.out)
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
