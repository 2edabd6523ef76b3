"""The ``baselines`` command.

::

    baselines default|random|bayesopt ENV_ID --timesteps T --seed S --out DIR
              [--workers N] [--executor local|ray] [--address ADDR] [--preset NAME]
              [--design-timesteps N] [--total-timesteps N] [--env-kwargs JSON]
              [--n-envs N] [--eval-episodes N] ...
    baselines default ENV_ID --design thigh_length=0.5,foot_length=0.3 ...   (a chosen body)
    baselines retrain RUN_DIR --timesteps T --seed S --out DIR [--preset NAME] [--env-kwargs JSON]
    baselines compare RUN_DIR... [--plot fig3.png]
    baselines study run SPEC.toml --out DIR [--executor local|ray] [--workers N] [--address A]
                        [--restore EXPORT] [--dry-run]
    baselines study report DIR [--export RESULTS_DIR] [--against REFERENCE]
    baselines study table REFERENCE        (the reference table of committed studies)

The preset flags (``--n-envs``, ``--eval-episodes``, ``--learning-rate``, ...) are those of
``codesign train``, made from the :class:`~codesign.presets.Preset` fields; the fixed-design
commands leave out the design-learning ones (:data:`~codesign.presets.DESIGN_FIELDS`), which do
nothing there. The baseline commands are the registered methods with a ``command_help``
(:mod:`baselines.methods`); the spec's methods, in ``study run -h``, are the registry's too.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

import numpy as np
from tqdm import tqdm

from baselines import study
from baselines.against import RATIO_ARM
from baselines.compare import (
    comparisons_table,
    load_runs,
    markdown_table,
    methods_table,
    statistics,
    tests_note,
)
from baselines.executors import ClusterLostError, make_executor
from baselines.methods import METHODS, SEARCH, method_names
from baselines.plots import plot
from baselines.reference import reference_table
from baselines.reference import render as render_table
from baselines.report import against_reference, check_report, write_report
from baselines.spec import load_spec
from baselines.studydir import STUDY_SPEC
from baselines.studyexport import check_export, export
from baselines.sweep import check_baseline, run_baseline
from baselines.trainer import check_retrain, retrain
from codesign.cli import _timesteps, add_env_kwargs_argument, add_preset_arguments, preset_overrides
from codesign.envs import check_design_env
from codesign.presets import DEFAULT_PRESET, DESIGN_FIELDS, PRESETS
from codesign.rundir import RunDirError
from gym_morph import DesignSpace

STUDY_HELP = """\
A study spec is TOML:

  envs = ["MorphHopper-v1"]
  timesteps = 1_000_000            # T
  preset = "default"               # optional
  order = "seed"                   # optional: whole seeds one after another (default "budget":
                                   # the longest runs first)
  hypotheses = ["codesign > default"]  # optional: the pre-registered comparisons, the report's
                                   # only ones, Holm-corrected over each env's
  [overrides]                      # optional: preset fields of every run
  [env_kwargs."MorphHopper-v1"]    # optional: env keywords, e.g. healthy_reward = 0.5
  [methods.codesign]
  seeds = [0, 1, 2]
  [methods.default]
  seeds = [0, 1, 2]
  [methods.retrain]                # the learner from scratch on each co-design final design
  seeds = [0, 1, 2]
  [methods.random]                 # budget: the sweep's steps as a multiple of T (default 3)
  seeds = [0, 1, 2]                # trial_fraction: one trial's, default 0.1
  [methods.bayesopt]               # budget default 1 (the paper's)
  seeds = [0, 1, 2]

Each run is one task of the executor (a sweep's trials run one after another inside it).
Running the same command again continues a killed study. On another machine, where the run
directories are gone, --restore EXPORT continues it from its committed export (the records of
`baselines study report DIR --export EXPORT`): the finished runs are copied in, the others run.
The exit status is 1 when a run
failed or was skipped (the study went on without it), 2 when the spec is wrong, 3 when the Ray
cluster went away mid-study (the finished runs are kept: the same command continues).
"""


def _methods_help() -> str:
    """The spec's methods and the keys of their tables, from the registry."""
    lines = ["The methods of a spec ([methods.NAME]) and the keys of their tables:", ""]
    for m in METHODS.values():
        if m.study:
            budget = f"; budget default {m.budget_factor:g}" if m.budget_factor else ""
            lines.append(f"  {m.name:<10} {m.description}")
            lines.append(f"  {'':<10} keys: {', '.join(m.keys)}{budget}")
    return "\n".join(lines) + "\n"


DESIGN_HELP = (
    "train on this body instead of the default one (the run's method is then `{variant}`): "
    "NAME=METRES,... sets some parameters (the others keep their default), e.g. "
    "thigh_length=0.5,foot_length=0.3; u:V,V,... gives every parameter, in order, as a "
    "normalized value in [-1, 1] (-1 the lower bound, 0 the default of the Morph envs, +1 the "
    "upper). An error lists the env's parameters and bounds"
)


def _design(text: str) -> tuple[str, object]:
    """``--design``'s syntax: ``("metres", {name: value})`` or ``("u", [values])``."""
    usage = (
        "--design takes NAME=METRES,... (e.g. thigh_length=0.5,foot_length=0.3) or u:V,V,... "
        f"(a value in [-1, 1] per parameter, in order); got {text!r}"
    )
    text = text.strip()
    try:
        if text.startswith("u:"):
            values = [float(v) for v in text[2:].split(",")]
            return "u", values
        if "=" not in text:
            # Bare numbers could be metres or normalized values (a Hopper's metres all lie in
            # [-1, 1]): the prefix says which.
            raise argparse.ArgumentTypeError(
                f"--design {text!r}: say what the numbers are: u:{text} for normalized values "
                "in [-1, 1], or NAME=METRES,... for values in metres"
            )
        pairs = [item.split("=") for item in text.split(",")]
        if not pairs or any(len(p) != 2 or not p[0].strip() for p in pairs):
            raise ValueError
        names = [p[0].strip() for p in pairs]
        if len(set(names)) != len(names):
            raise argparse.ArgumentTypeError(f"--design names a parameter twice: {text!r}")
        return "metres", {p[0].strip(): float(p[1]) for p in pairs}
    except ValueError:
        raise argparse.ArgumentTypeError(usage) from None


def _bounds(space: DesignSpace) -> str:
    rows = zip(space.names, space.units, space.default, space.low, space.high)
    return "; ".join(
        f"{n} in [{lo:.4g}, {hi:.4g}] {unit} (default {d:.4g})" for n, unit, d, lo, hi in rows
    )


def design_of(given: tuple[str, object], space: DesignSpace, env_id: str) -> np.ndarray:
    """The body ``--design`` gives, checked by the env's design space (physical units).

    Raises:
        ValueError: On an unknown name, a value outside its bounds or a vector of the wrong
            length; the message lists the env's parameters and bounds.
    """
    kind, values = given
    valid = f"{env_id}'s parameters: {_bounds(space)}"
    if kind == "u":
        u = np.asarray(values, dtype=np.float64)
        if u.shape != (space.dim,):
            raise ValueError(
                f"--design u:... has {u.size} value(s); {env_id} has {space.dim} parameters, "
                f"in this order: {', '.join(space.names)}"
            )
        outside = [f"{space.names[i]}: u={u[i]:g}" for i in np.flatnonzero(np.abs(u) > 1)]
        if outside:
            raise ValueError(
                f"--design u:... must lie in [-1, 1] (the bounds); {', '.join(outside)} do not. "
                + valid
            )
        return space.validate(space.denormalize(u))
    try:
        return space.validate(values)
    except KeyError as err:
        raise ValueError(f"--design: {err.args[0]}. {valid}") from None
    except ValueError as err:
        raise ValueError(f"--design: {err}. {valid}") from None


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="baselines", description="The paper's baselines.")
    sub = parser.add_subparsers(dest="command", required=True)
    commands = [m for m in METHODS.values() if m.command_help is not None]
    for record in commands:
        method = record.name
        p = sub.add_parser(method, help=record.command_help)
        p.add_argument("env_id")
        p.add_argument(
            "--timesteps", type=_timesteps, required=True, help="T, the co-design budget"
        )
        p.add_argument("--seed", type=int, default=0)
        p.add_argument(
            "--out", required=True, help="sweep directory (resumed if it holds this sweep)"
        )
        _add_executor_arguments(p)
        p.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
        if record.design_variant is not None:
            p.add_argument("--design", type=_design, default=None, metavar="DESIGN",
                           help=DESIGN_HELP.format(variant=record.design_variant))  # fmt: skip
        if record.kind == SEARCH:
            p.add_argument(
                "--design-timesteps",
                type=_timesteps,
                default=None,
                help="steps of one trial (default T/10)",
            )
            p.add_argument(
                "--total-timesteps",
                type=_timesteps,
                default=None,
                help="steps of the sweep (default "
                + ", ".join(f"{METHODS[m].budget_factor:g} T for {m}" for m in method_names(SEARCH))
                + ")",
            )
        add_env_kwargs_argument(p)
        add_preset_arguments(p, exclude=DESIGN_FIELDS)
    r = sub.add_parser(
        "retrain",
        help="the learner from scratch on the final design of a run (co-design's or a baseline's)",
    )
    r.add_argument("run_dir", help="a finished run or sweep directory: its final.json's design")
    r.add_argument("--timesteps", type=_timesteps, required=True, help="training steps")
    r.add_argument("--seed", type=int, default=0)
    r.add_argument("--out", required=True, help="the retrain's run directory (must not exist)")
    r.add_argument(
        "--preset",
        choices=sorted(PRESETS),
        default=None,
        help="start from this preset instead of RUN_DIR's settings",
    )
    add_env_kwargs_argument(r)
    add_preset_arguments(r, exclude=DESIGN_FIELDS)
    c = sub.add_parser(
        "compare",
        help="table of finished runs, per-method means and tests, and a plot",
        description="One row per run; per env and method the mean final return over seeds with "
        "a bootstrap interval; each method against each later one ("
        + ", ".join(method_names())
        + ", then others), one-sided Welch and Mann-Whitney tests, "
        "Holm-corrected over the comparisons printed. The statistics of a study's report (a "
        "study's null and frozen controls are co-design runs by their records: compare them "
        "with `baselines study report`).",
    )
    c.add_argument("run_dirs", nargs="+")
    c.add_argument("--plot", default=None, help="write the Fig. 3-like plot to this PNG")
    s = sub.add_parser("study", help="a whole study from a TOML spec, and its report")
    study = s.add_subparsers(dest="study_command", required=True)
    sr = study.add_parser(
        "run",
        help="run (or continue) the study of a spec",
        description=STUDY_HELP + "\n" + _methods_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sr.add_argument("spec", help="the study's TOML spec")
    sr.add_argument("--out", required=True, help="study directory (continued if it holds it)")
    sr.add_argument(
        "--restore",
        default=None,
        metavar="EXPORT",
        help="first copy the finished runs of this study's export (the folder that `baselines "
        "study report DIR --export EXPORT` wrote, the records a repository keeps) into --out, "
        "so that the study continues on a machine without its run directories",
    )
    _add_executor_arguments(sr, what="runs")
    sr.add_argument(
        "--dry-run",
        action="store_true",
        help="check the spec (and --restore's export) and show the runs; run nothing",
    )
    sp = study.add_parser(
        "report",
        help="summary.md and figures of a study's finished runs",
        description="Write summary.md and the figures from the finished runs (a study in "
        "progress too). A run whose final.json is damaged is named in summary.md and left out "
        "of its numbers; the exit status is then 1, and the error says how to fix it.",
    )
    sp.add_argument("study_dir")
    sp.add_argument(
        "--export",
        default=None,
        metavar="DIR",
        help="then copy what a study keeps in git (spec, report, each run's config.json and "
        "final.json; no checkpoints or logs) to DIR",
    )
    sp.add_argument(
        "--against",
        default=None,
        metavar="REF",
        help="also set the study's runs beside a committed reference, a study's export or a "
        "folder of them (e.g. results/benchmark), with the same tests: each method against "
        "each reference arm per env, Holm-corrected over the env's. Runs whose env version, T, "
        "env keywords or evaluation differ from the reference's are left out, with the reason",
    )
    st = study.add_parser(
        "table",
        help="the reference table of committed studies (e.g. results/benchmark), as markdown",
        description="Print, from the records of a study's export or a folder of them (e.g. "
        "results/benchmark), a markdown row per env and arm: the seeds finished, the mean final "
        f"return with its 95% bootstrap interval, the ratio to `{RATIO_ARM}` (PPO on the default "
        "body) of the same study and env, and the steps per run. Nothing is run again; the "
        "tests of a study's hypotheses are in its summary.md.",
    )
    st.add_argument("reference", help="a study's export or a folder of them")
    return parser


def _add_executor_arguments(p: argparse.ArgumentParser, what: str = "trials") -> None:
    p.add_argument("--workers", type=int, default=1, help=f"{what} at once")
    p.add_argument("--executor", choices=["local", "ray"], default="local")
    p.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``baselines`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    command = ["baselines", *(argv if argv is not None else sys.argv[1:])]
    if args.command == "compare":
        return _compare(args)
    if args.command == "study":
        return _study(args, command)
    if args.command == "retrain":
        return _retrain(args, command)
    method, design = args.command, None
    given = dict(
        seed=args.seed,
        out=args.out,
        design_timesteps=getattr(args, "design_timesteps", None),
        total_timesteps=getattr(args, "total_timesteps", None),
        preset=args.preset,
        workers=args.workers,
        env_kwargs=args.env_kwargs,
        **preset_overrides(args),
    )
    # Bad input is refused before any work, with what to fix; an error of the run itself keeps
    # its traceback.
    try:
        if getattr(args, "design", None) is not None:
            space = check_design_env(args.env_id, args.env_kwargs)
            method = METHODS[args.command].design_variant
            design = design_of(args.design, space, args.env_id)
        check_baseline(method, args.env_id, args.timesteps, design=design, **given)
        executor = make_executor(args.executor, args.workers, args.address)
    except (ValueError, ImportError) as err:
        print(f"baselines {args.command}: error: {err}", file=sys.stderr)
        return 2
    try:
        final = run_baseline(
            method, args.env_id, args.timesteps, executor=executor, progress=True,
            command=command, design=design, **given,
        )  # fmt: skip
    except ClusterLostError as err:
        print(
            f"baselines {args.command}: error: {err}: the finished trials are kept in "
            f"{args.out}; once the cluster is back, the same command continues the sweep",
            file=sys.stderr,
        )
        return 3
    selection = final.extra.get("selection_return_mean")
    chosen = "" if selection is None else f" (chosen on other episodes at {selection:.1f})"
    print(
        f"\n{final.method} on {final.env_id} (seed {final.seed}): best return "
        f"{final.return_mean:.1f} +- {final.return_std:.1f} over {final.eval_episodes} "
        f"episodes{chosen}, {final.extra['trials']} trials ({final.extra['failed_trials']} "
        f"failed), steps used {final.timesteps_train:,} + {final.timesteps_eval:,}"
    )
    for name, value in final.design.items():
        print(f"  {name:<20} {value:.4f}")
    return 0


def _compare(args: argparse.Namespace) -> int:
    try:
        runs = load_runs(args.run_dirs)
    except ValueError as err:
        print(f"baselines compare: error: {err}", file=sys.stderr)
        return 2
    numbers = statistics(runs)
    print(markdown_table(runs))
    print("\nPer method, the final return over seeds:\n")
    print(methods_table(numbers))
    if numbers["comparisons"]:
        print(f"\n{tests_note(numbers, of='these runs')}\n")
        print(comparisons_table(numbers))
    else:
        print("\nNo comparison: these runs hold one method per env.")
    if args.plot:
        plot(runs, args.plot)
        print(f"\nplot: {args.plot}")
    return 0


def _retrain(args: argparse.Namespace, command: list[str]) -> int:
    given = dict(
        seed=args.seed,
        out=args.out,
        preset=args.preset,
        env_kwargs=args.env_kwargs,
        **preset_overrides(args),
    )
    try:
        check_retrain(args.run_dir, args.timesteps, **given)
    except ValueError as err:
        print(f"baselines retrain: error: {err}", file=sys.stderr)
        return 2
    result = retrain(args.run_dir, args.timesteps, command=command, **given)
    print(
        f"retrain of {result.extra['source']} on {result.env_id} (seed {result.seed}): return "
        f"{result.return_mean:.1f} +- {result.return_std:.1f} over {result.eval_episodes} "
        f"episodes, steps used {result.timesteps_train:,} + {result.timesteps_eval:,}\n"
        f"run directory: {args.out}"
    )
    return 0


def _study(args: argparse.Namespace, command: list[str]) -> int:
    if args.study_command == "report":
        return _study_report(args)
    if args.study_command == "table":
        try:
            table = reference_table(args.reference)
        except (ValueError, RunDirError) as err:
            print(f"baselines study table: error: {err}", file=sys.stderr)
            return 2
        print("\n".join(render_table(table)))
        return 0
    if args.dry_run:
        try:
            spec, _ = load_spec(args.spec)
        except ValueError as err:
            print(f"baselines study run: error: {err}", file=sys.stderr)
            return 2
        runs = study.plan(spec, args.out)
        copied: set[str] = set()
        if args.restore is not None:
            try:
                copied = {r.name for r in study.restorable(spec, args.out, args.restore)}
            except ValueError as err:
                print(f"baselines study run: error: {err}", file=sys.stderr)
                return 2
        for r in runs:
            after = f"  (after {r.source})" if r.source else ""
            after += "  (restored, finished)" if r.name in copied else ""
            print(f"{r.name:<48} {r.steps:>12,} steps{after}")
        total = sum(r.steps for r in runs)
        restored = f"; {len(copied)} to copy from {args.restore}" if args.restore else ""
        print(f"{len(runs)} runs, {total:,} training steps in all{restored}; the spec is valid")
        return 0
    return _study_run(args, command)


def _study_report(args: argparse.Namespace) -> int:
    beside = None
    try:
        results = check_report(args.study_dir)
        if args.against is not None:
            beside = against_reference(results, args.against)
    except ValueError as err:
        print(f"baselines study report: error: {err}", file=sys.stderr)
        return 2
    if args.against is not None:
        for name, why in beside.refused.items():
            print(f"baselines study report: {name} left out of --against: {why}", file=sys.stderr)
    written = write_report(args.study_dir, against=beside if args.against else None)
    print(f"report: {written.path}")
    if written.damaged:
        spec = os.path.join(args.study_dir, STUDY_SPEC)
        print(
            f"baselines study report: error: {len(written.damaged)} run(s) left out of the "
            "report, their final.json damaged:",
            file=sys.stderr,
        )
        for name, why in written.damaged.items():
            print(f"  {name}: {why}", file=sys.stderr)
        print(
            "Fix each as its message says, or delete its final.json and continue the study, "
            f"which does that run again:\n  baselines study run {spec} --out {args.study_dir}\n"
            "then report again." + (" Nothing was exported." if args.export else ""),
            file=sys.stderr,
        )
        return 1
    if args.export:
        try:
            check_export(args.study_dir)
        except ValueError as err:
            print(f"baselines study report: error: {err}", file=sys.stderr)
            return 2
        files = export(args.study_dir, args.export)
        print(f"exported {len(files)} files to {args.export}")
    return 0


def _study_run(args: argparse.Namespace, command: list[str]) -> int:
    bar: tqdm | None = None

    def show(p: study.StudyProgress) -> None:
        nonlocal bar
        if bar is None:
            # Over training steps, so that the time left weighs a 3 T sweep as three runs.
            bar = tqdm(
                total=p.steps_total, initial=p.steps_done, unit="step", unit_scale=True,
                dynamic_ncols=True, desc="study",
            )  # fmt: skip
        bar.update(p.steps_done - bar.n)
        bar.set_postfix(
            done=p.done, running=p.running, left=p.left, failed=p.failed, skipped=p.skipped
        )
        if p.event and p.event.startswith(("failed", "skipped")):
            bar.write(p.event.splitlines()[0])

    # A bad spec, study directory or export is refused before any executor starts; an error of
    # the study itself keeps its traceback.
    try:
        study.check_study(args.spec, args.out, restore=args.restore)
        executor = make_executor(args.executor, args.workers, args.address)
    except (ValueError, ImportError) as err:
        print(f"baselines study run: error: {err}", file=sys.stderr)
        return 2
    try:
        state = study.run_study(
            args.spec, args.out, executor, progress=show, command=command, restore=args.restore
        )
    except ClusterLostError as err:
        if bar is not None:
            bar.close()
            bar = None
        print(
            f"baselines study run: error: {err}: baselines study run {args.spec} --out "
            f"{args.out}" + (f" --restore {args.restore}" if args.restore else ""),
            file=sys.stderr,
        )
        return 3
    except KeyboardInterrupt:
        print(
            f"\ninterrupted; continue with the same command:\n  baselines study run {args.spec} "
            f"--out {args.out}",
            file=sys.stderr,
        )
        return 130
    finally:
        if bar is not None:
            bar.close()
        executor.close()
    statuses = [entry["status"] for entry in state["runs"].values()]
    failed = statuses.count("failed") + statuses.count("skipped")
    print(
        f"{statuses.count('done')} of {len(statuses)} runs done"
        + (f", {failed} failed or skipped (see {args.out}/study.json)" if failed else "")
        + f"; report with: baselines study report {args.out}"
    )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
