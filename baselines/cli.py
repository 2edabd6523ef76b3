"""The ``baselines`` command.

::

    baselines default|random|bayesopt ENV_ID --timesteps T --seed S --out DIR
              [--workers N] [--executor local|ray] [--address ADDR] [--preset NAME]
              [--design-timesteps N] [--total-timesteps N] [--env-kwargs JSON]
              [--n-envs N] [--eval-episodes N] ...
    baselines retrain RUN_DIR --timesteps T --seed S --out DIR [--preset NAME] [--env-kwargs JSON]
    baselines compare RUN_DIR... [--plot fig3.png]
    baselines study run SPEC.toml --out DIR [--executor local|ray] [--workers N] [--address A]
                        [--dry-run]
    baselines study report DIR [--export RESULTS_DIR]

The preset flags (``--n-envs``, ``--eval-episodes``, ``--learning-rate``, ...) are those of
``codesign train``, made from the :class:`~codesign.presets.Preset` fields.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from codesign.cli import _timesteps, add_env_kwargs_argument, add_preset_arguments, preset_overrides
from codesign.presets import DEFAULT_PRESET, PRESETS

STUDY_HELP = """\
A study spec is TOML:

  envs = ["MorphHopper-v0"]
  timesteps = 1_000_000            # T
  preset = "default"               # optional
  [overrides]                      # optional: preset fields of every run
  [env_kwargs."MorphHopper-v0"]    # optional: env keywords, e.g. healthy_reward = 0.5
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
Running the same command again continues a killed study. The exit status is 1 when a run
failed or was skipped (the study went on without it), 2 when the spec is wrong.
"""


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="baselines", description="The paper's baselines.")
    sub = parser.add_subparsers(dest="command", required=True)
    for method, text in (
        ("default", "the learner (--algo, PPO by default) on the default design for the budget T"),
        ("random", "random designs, one policy each, best pair (budget 3 T)"),
        ("bayesopt", "Bayesian optimization over designs, one policy per proposal (budget T)"),
    ):
        p = sub.add_parser(method, help=text)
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
        if method != "default":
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
                help="steps of the sweep (default 3 T for random, T for bayesopt)",
            )
        add_env_kwargs_argument(p)
        add_preset_arguments(p)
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
    add_preset_arguments(r)
    c = sub.add_parser("compare", help="table and plot of finished runs")
    c.add_argument("run_dirs", nargs="+")
    c.add_argument("--plot", default=None, help="write the Fig. 3-like plot to this PNG")
    s = sub.add_parser("study", help="a whole study from a TOML spec, and its report")
    study = s.add_subparsers(dest="study_command", required=True)
    sr = study.add_parser(
        "run",
        help="run (or continue) the study of a spec",
        description=STUDY_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sr.add_argument("spec", help="the study's TOML spec")
    sr.add_argument("--out", required=True, help="study directory (continued if it holds it)")
    _add_executor_arguments(sr, what="runs")
    sr.add_argument(
        "--dry-run", action="store_true", help="check the spec and show the runs; run nothing"
    )
    sp = study.add_parser("report", help="summary.md and figures of a study's finished runs")
    sp.add_argument("study_dir")
    sp.add_argument(
        "--export",
        default=None,
        metavar="DIR",
        help="then copy what a study keeps in git (spec, report, each run's config.json and "
        "final.json; no checkpoints or logs) to DIR",
    )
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
        from baselines.compare import load_runs, markdown_table, plot

        try:
            runs = load_runs(args.run_dirs)
        except ValueError as err:
            print(f"baselines compare: error: {err}", file=sys.stderr)
            return 2
        print(markdown_table(runs))
        if args.plot:
            plot(runs, args.plot)
            print(f"\nplot: {args.plot}")
        return 0
    if args.command == "study":
        return _study(args, command)
    if args.command == "retrain":
        return _retrain(args, command)

    from baselines.executors import make_executor
    from baselines.sweep import run_baseline

    try:
        executor = make_executor(args.executor, args.workers, args.address)
        final = run_baseline(
            args.command,
            args.env_id,
            args.timesteps,
            seed=args.seed,
            out=args.out,
            design_timesteps=getattr(args, "design_timesteps", None),
            total_timesteps=getattr(args, "total_timesteps", None),
            preset=args.preset,
            executor=executor,
            workers=args.workers,
            progress=True,
            env_kwargs=args.env_kwargs,
            command=command,
            **preset_overrides(args),
        )
    except (ValueError, ImportError, RuntimeError) as err:
        print(f"baselines {args.command}: error: {err}", file=sys.stderr)
        return 2
    selection = final.extra.get("selection_return_mean")
    chosen = "" if selection is None else f" (chosen on other episodes at {selection:.1f})"
    print(
        f"\n{args.command} on {final.env_id} (seed {final.seed}): best return "
        f"{final.return_mean:.1f} +- {final.return_std:.1f} over {final.eval_episodes} "
        f"episodes{chosen}, {final.extra['trials']} trials ({final.extra['failed_trials']} "
        f"failed), steps used {final.timesteps_train:,} + {final.timesteps_eval:,}"
    )
    for name, value in final.design.items():
        print(f"  {name:<20} {value:.4f}")
    return 0


def _retrain(args: argparse.Namespace, command: list[str]) -> int:
    from baselines.trainer import retrain

    try:
        result = retrain(
            args.run_dir,
            args.timesteps,
            seed=args.seed,
            out=args.out,
            preset=args.preset,
            env_kwargs=args.env_kwargs,
            command=command,
            **preset_overrides(args),
        )
    except ValueError as err:
        print(f"baselines retrain: error: {err}", file=sys.stderr)
        return 2
    print(
        f"retrain of {result.extra['source']} on {result.env_id} (seed {result.seed}): return "
        f"{result.return_mean:.1f} +- {result.return_std:.1f} over {result.eval_episodes} "
        f"episodes, steps used {result.timesteps_train:,} + {result.timesteps_eval:,}\n"
        f"run directory: {args.out}"
    )
    return 0


def _study(args: argparse.Namespace, command: list[str]) -> int:
    from baselines import study

    if args.study_command == "report":
        try:
            path = study.report(args.study_dir)
            print(f"report: {path}")
            if args.export:
                files = study.export(args.study_dir, args.export)
                print(f"exported {len(files)} files to {args.export}")
        except ValueError as err:
            print(f"baselines study report: error: {err}", file=sys.stderr)
            return 2
        return 0
    if args.dry_run:
        try:
            spec, _ = study.load_spec(args.spec)
        except ValueError as err:
            print(f"baselines study run: error: {err}", file=sys.stderr)
            return 2
        runs = study.plan(spec, args.out)
        for r in runs:
            after = f"  (after {r.source})" if r.source else ""
            print(f"{r.name:<48} {r.steps:>12,} steps{after}")
        total = sum(r.steps for r in runs)
        print(f"{len(runs)} runs, {total:,} training steps in all; the spec is valid")
        return 0
    return _study_run(args, command)


def _study_run(args: argparse.Namespace, command: list[str]) -> int:
    from tqdm import tqdm

    from baselines import study
    from baselines.executors import make_executor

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

    executor = None
    try:
        study.load_spec(args.spec)  # a bad spec is refused before any executor starts
        executor = make_executor(args.executor, args.workers, args.address)
        state = study.run_study(args.spec, args.out, executor, progress=show, command=command)
    except (ValueError, ImportError) as err:
        print(f"baselines study run: error: {err}", file=sys.stderr)
        return 2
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
        if executor is not None:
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
