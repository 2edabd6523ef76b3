"""The ``baselines`` command.

::

    baselines default|random|bayesopt ENV_ID --timesteps T --seed S --out DIR
              [--workers N] [--executor local|ray] [--address ADDR] [--preset NAME]
              [--design-timesteps N] [--total-timesteps N] [--n-envs N] [--eval-episodes N] ...
    baselines compare RUN_DIR... [--plot fig3.png]

The preset flags (``--n-envs``, ``--eval-episodes``, ``--learning-rate``, ...) are those of
``codesign train``, made from the :class:`~codesign.presets.Preset` fields.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from codesign.cli import _timesteps, add_preset_arguments, preset_overrides
from codesign.presets import DEFAULT_PRESET, PRESETS


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="baselines", description="The paper's baselines.")
    sub = parser.add_subparsers(dest="command", required=True)
    for method, text in (
        ("default", "PPO on the default design for the budget T"),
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
        p.add_argument("--workers", type=int, default=1, help="trials at once")
        p.add_argument("--executor", choices=["local", "ray"], default="local")
        p.add_argument("--address", default=None, help="Ray cluster address (with --executor ray)")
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
        add_preset_arguments(p)
    c = sub.add_parser("compare", help="table and plot of finished runs")
    c.add_argument("run_dirs", nargs="+")
    c.add_argument("--plot", default=None, help="write the Fig. 3-like plot to this PNG")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``baselines`` command; returns the exit status."""
    args = _parser().parse_args(argv)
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
            **preset_overrides(args),
        )
    except (ValueError, ImportError, RuntimeError) as err:
        print(f"baselines {args.command}: error: {err}", file=sys.stderr)
        return 2
    print(
        f"\n{args.command} on {final.env_id} (seed {final.seed}): best return "
        f"{final.return_mean:.1f} +- {final.return_std:.1f} over {final.eval_episodes} "
        f"episodes, {final.extra['trials']} trials ({final.extra['failed_trials']} failed), "
        f"steps used {final.timesteps_train:,} + {final.timesteps_eval:,}"
    )
    for name, value in final.design.items():
        print(f"  {name:<20} {value:.4f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
