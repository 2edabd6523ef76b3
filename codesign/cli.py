"""The ``codesign`` command.

::

    codesign train ENV_ID --timesteps 2e6 --seed 0 --out runs/NAME
                   [--preset default|small|paper] [--vec auto|batch|dummy|subproc] [--resume]
                   [--env-kwargs JSON] [--pictures] [--start-from RUN_DIR|universal]
                   [--n-envs 8] [--prune-designs 100] ...
    codesign rank ENV_ID --timesteps 1e6 --seed 0 --out runs/NAME [--resume]
                  [--ranking default] [--shared 0.3] [--candidates 7] [--halving 0.4] ...
    codesign eval RUN_DIR --episodes 100 [--rewrite-final]
    codesign render RUN_DIR     (gait.mp4 and gait.png in RUN_DIR; --video, --filmstrip: elsewhere)

Every field of :class:`~codesign.presets.Preset` is also a flag (``--n-envs``,
``--learning-rate``, ``--schedule '{"warmup": 0.05}'``, ...), made from the dataclass by
:func:`add_preset_arguments`; the ``baselines`` command shares them.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import sys
import typing
from collections.abc import Sequence
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback
from tqdm import tqdm

from codesign.envs import AUTO_VEC, DEFAULT_VEC, TORCH_THREADS, VECS
from codesign.evaluation import EVAL_EPISODES
from codesign.policies import UNIVERSAL
from codesign.presets import DEFAULT_PRESET, PRESETS, Preset, get_preset
from codesign.ranking import RANKING_PRESETS, RankingConfig
from codesign.rundir import RunDirError
from gym_morph.registration import MAX_EPISODE_STEPS


class ProgressBar(BaseCallback):
    """A tqdm bar over training steps, showing the phase, a mixture's alive components and the
    recent return (``codesign``: the run's :class:`~codesign.callback.DesignCallback`)."""

    def __init__(self, total: int, codesign) -> None:
        super().__init__()
        self.total = total
        self.codesign = codesign
        self.bar: tqdm | None = None

    def _on_training_start(self) -> None:
        # The learner stops at the first whole rollout at or past the budget.
        per_env = getattr(self.model, "n_steps", None) or self.model.train_freq.frequency
        rollout = per_env * self.model.n_envs
        total = -(-self.total // rollout) * rollout
        self.bar = tqdm(
            total=total,
            initial=self.num_timesteps,
            unit="step",
            dynamic_ncols=True,
            mininterval=0.5,
        )

    def _on_step(self) -> bool:
        if self.bar is not None:
            self.bar.update(self.num_timesteps - self.bar.n)
        return True

    def _on_rollout_start(self) -> None:
        if self.bar is None:
            return
        cd = self.codesign
        phase = cd.phase()
        returns = [ep["r"] for ep in self.model.ep_info_buffer] if self.model.ep_info_buffer else []
        # Not drawn here (an off-policy learner starts a rollout every step): the bar redraws
        # itself at most every half second.
        shown: dict[str, Any] = {"phase": phase}
        distribution = getattr(cd.learner, "distribution", None)  # a mixture's
        if distribution is not None:
            shown["alive"] = distribution.n_alive
        self.bar.set_postfix(
            **shown,
            ret=f"{sum(returns) / len(returns):.0f}" if returns else "-",
            eval_steps=cd.eval_timesteps,
            refresh=False,
        )

    def _on_training_end(self) -> None:
        if self.bar is not None:
            self.bar.close()


def _timesteps(text: str) -> int:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--timesteps must be a number such as 2e6, got {text!r}")
    if value <= 0 or value != int(value):
        raise argparse.ArgumentTypeError(f"--timesteps must be a positive whole number, got {text}")
    return int(value)


def _whole(text: str) -> int:
    # Whole numbers may be written as 2e5 too.
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if value != int(value):
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text}")
    return int(value)


def _json(text: str) -> Any:
    try:
        return json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(
            f"expected JSON: an object such as '{{\"learning_starts\": 1000}}' (--algo-kwargs, "
            f"--schedule, --design-optim) or a list such as '[64, 64]' (--net-arch), got "
            f"{text!r}: {err}"
        ) from None


def _env_kwargs(text: str) -> dict[str, Any]:
    value = _json(text)
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(
            f'--env-kwargs must be a JSON object such as {{"healthy_reward": 0.5}}, got {text!r}'
        )
    return value


def add_env_kwargs_argument(parser: argparse.ArgumentParser) -> None:
    """Add ``--env-kwargs JSON``: keywords for every env of the run (None when not given)."""
    parser.add_argument(
        "--env-kwargs",
        type=_env_kwargs,
        default=None,
        metavar="JSON",
        help="keywords of every env of the run (training and evaluation), e.g. "
        "'{\"healthy_reward\": 0.5}'; recorded in config.json (default: none)",
    )


def _field_docs(cls: type) -> dict[str, str]:
    """The one-line description of each field, from the class docstring's Attributes section."""
    section = (cls.__doc__ or "").split("Attributes:", 1)[-1]
    docs: dict[str, str] = {}
    for name, text in re.findall(r"^\s{8}(\w+): (.*(?:\n\s{12}.*)*)", section, re.M):
        docs[name] = " ".join(text.split())
    return docs


def add_field_arguments(
    parser: argparse.ArgumentParser, cls: type, default: Any, title: str, description: str,
    exclude: Sequence[str] = (),
) -> None:  # fmt: skip
    """Add a flag for every field of the dataclass ``cls`` (but ``name`` and ``exclude``), its
    help from the class docstring and ``default``'s value (see :func:`add_preset_arguments`)."""
    group = parser.add_argument_group(title, description)
    docs, hints = _field_docs(cls), typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        if f.name == "name" or f.name in exclude:
            continue
        flag, hint, value = "--" + f.name.replace("_", "-"), hints[f.name], getattr(default, f.name)
        if dataclasses.is_dataclass(value):
            value = dataclasses.asdict(value)
        shown = json.dumps(value) if isinstance(value, (dict, tuple)) else value
        text = f"{docs.get(f.name, f.name)} (default {default.name}: {shown})".replace("%", "%%")
        if hint is bool:
            group.add_argument(flag, action=argparse.BooleanOptionalAction, default=None, help=text)
        elif hint is int or hint == (int | None):
            group.add_argument(flag, type=_whole, default=None, help=text)
        elif hint is float or hint == (float | None):
            group.add_argument(flag, type=float, default=None, help=text)
        elif hint is str:
            group.add_argument(flag, default=None, help=text)
        else:
            group.add_argument(flag, type=_json, default=None, metavar="JSON", help=text)


def field_values(args: argparse.Namespace, cls: type) -> dict[str, Any]:
    """The fields of the dataclass ``cls`` given on the command line."""
    names = [f.name for f in dataclasses.fields(cls) if f.name != "name"]
    return {name: getattr(args, name) for name in names if getattr(args, name, None) is not None}


def add_preset_arguments(parser: argparse.ArgumentParser, exclude: Sequence[str] = ()) -> None:
    """Add a flag for every :class:`~codesign.presets.Preset` field (but ``name``).

    Numbers, strings and booleans (``--norm-reward`` / ``--no-norm-reward``) are plain flags;
    tuples and the nested ``schedule`` and ``design_optim`` take JSON. A flag not given leaves
    the preset's value; :func:`preset_overrides` collects the given ones.

    Args:
        parser: The (sub)command's parser.
        exclude: Fields that get no flag, as they do nothing in that command (a fixed-design
            command's :data:`~codesign.presets.DESIGN_FIELDS`).
    """
    add_field_arguments(
        parser, Preset, get_preset(DEFAULT_PRESET), "settings",
        "fields of the preset, each overriding the value of --preset", exclude,
    )  # fmt: skip


def preset_overrides(args: argparse.Namespace) -> dict[str, Any]:
    """The preset fields given on the command line (see :func:`add_preset_arguments`)."""
    return field_values(args, Preset)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="codesign", description="Joint design and control optimization."
    )
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("train", help="co-design a robot's body and its policy")
    t.add_argument("env_id", help="e.g. MorphHopper-v1")
    t.add_argument("--timesteps", type=_timesteps, required=True, help="training steps, e.g. 2e6")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--out", required=True, help="run directory (must not exist, unless --resume)")
    t.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET)
    t.add_argument(
        "--vec",
        choices=[AUTO_VEC, *sorted(VECS)],
        default=DEFAULT_VEC,
        help="vector env: batch (the Morph envs stepped as one batch), dummy, subproc, or auto "
        "(batch where it can run the env, else dummy), the same run with each; or warp (batch on "
        'MuJoCo Warp, float32, on a GPU where there is one: pip install "gym-morph[warp]")',
    )
    t.add_argument("--resume", action="store_true", help="continue the run in --out")
    t.add_argument(
        "--checkpoint-every", type=_whole, default=None, help="steps between checkpoints"
    )
    t.add_argument(
        "--pictures",
        action="store_true",
        help="when the run ends, write the gait's filmstrip (gait.png) and the design's "
        "evolution (design_evolution.png) into the run directory",
    )
    t.add_argument(
        "--start-from",
        metavar="RUN_DIR",
        default=None,
        help="start the learner from this run's checkpoint (its policy, optimizer and "
        f"observation statistics; the design distribution starts anew), or '{UNIVERSAL}': the "
        "universal policy shipped for the env (python -m codesign.policies list). Its learner "
        "settings must be this run's (default: a new learner)",
    )
    add_env_kwargs_argument(t)
    add_preset_arguments(t)
    k = sub.add_parser(
        "rank",
        help="the ranking learner: bodies ranked by what they score once trained on them",
        description="A shared policy on a mixture of bodies, then successive halving: each "
        "candidate body (the default and the mixture's modes) gets a copy of the policy "
        "fine-tuned on it alone and is scored on selection episodes; the better half goes on, "
        "and the last body trains to the end of the budget. Every step counts in --timesteps. "
        "See codesign/ranking.py.",
    )
    k.add_argument("env_id", help="e.g. MorphHopper-v1")
    k.add_argument(
        "--timesteps", type=_timesteps, required=True,
        help="the budget T of every step: training and selection episodes, e.g. 1e6",
    )  # fmt: skip
    k.add_argument("--seed", type=int, default=0)
    k.add_argument("--out", required=True, help="run directory (must not exist, unless --resume)")
    k.add_argument("--preset", choices=sorted(PRESETS), default=DEFAULT_PRESET,
                   help="the learner's settings")  # fmt: skip
    k.add_argument("--ranking", choices=sorted(RANKING_PRESETS), default="default",
                   help="the ranking's settings")  # fmt: skip
    k.add_argument("--vec", choices=[AUTO_VEC, *sorted(VECS)], default=DEFAULT_VEC,
                   help="vector env (as codesign train's)")  # fmt: skip
    k.add_argument("--resume", action="store_true", help="continue the run in --out from its stage")
    add_env_kwargs_argument(k)
    add_field_arguments(
        k, RankingConfig, RANKING_PRESETS["default"], "ranking",
        "fields of the ranking's settings, each overriding the value of --ranking",
    )  # fmt: skip
    add_preset_arguments(k)
    r = sub.add_parser(
        "render",
        help="render the final design's gait: video and filmstrip",
        description="Render a finished run's final design under its final policy. With neither "
        "--video nor --filmstrip, write both into the run directory: RUN_DIR/gait.mp4 and "
        "RUN_DIR/gait.png. The video draws every step: a whole 1000-step episode takes about "
        "a minute on 2 cores; the filmstrip alone takes seconds. Progress bars show the steps "
        "run and the frames drawn.",
    )
    r.add_argument("run_dir")
    r.add_argument(
        "--video",
        default=None,
        help="MP4 to write (tracking camera); RUN_DIR/gait.mp4 when neither option is given",
    )
    r.add_argument(
        "--filmstrip",
        default=None,
        help="PNG to write: frames at fixed intervals, overlaid; RUN_DIR/gait.png when neither "
        "option is given",
    )
    r.add_argument("--frames", type=int, default=8, help="frames in the filmstrip (default: 8)")
    r.add_argument(
        "--max-steps",
        type=int,
        default=MAX_EPISODE_STEPS,
        help=f"steps of the episode at most (default: {MAX_EPISODE_STEPS}, a whole episode; "
        "the video costs about 0.05 s a step on 2 cores)",
    )
    r.add_argument("--seed", type=int, default=0, help="the episode's reset seed (default: 0)")
    e = sub.add_parser("eval", help="re-evaluate a finished run")
    e.add_argument("run_dir")
    e.add_argument("--episodes", type=int, default=EVAL_EPISODES)
    e.add_argument("--seed", type=int, default=0)
    e.add_argument(
        "--rewrite-final",
        action="store_true",
        help="re-make a lost or damaged final.json from the run's checkpoint, by the run's own "
        "protocol (the damaged file is kept as final.json.damaged)",
    )
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``codesign`` command; returns the exit status."""
    args = _parser().parse_args(argv)
    # Imported here so that `codesign --help` answers at once.
    from codesign import lifecycle, reevaluation, training

    if args.command == "render":
        from codesign.render import render_gait

        bars: dict[str, tqdm] = {}

        def progress(stage: str, done: int, total: int) -> None:
            # One bar per stage: the steps of the episode, then the frames of each picture.
            if stage not in bars:
                unit = "step" if stage == "episode" else "frame"
                bars[stage] = tqdm(
                    total=total, desc=stage, unit=unit, dynamic_ncols=True, mininterval=0.5
                )
            bar = bars[stage]
            bar.total = total  # an episode that ends early is shorter than --max-steps
            bar.update(done - bar.n)
            if done >= total:
                bar.close()

        try:
            report = render_gait(
                args.run_dir,
                video=args.video,
                filmstrip_path=args.filmstrip,
                n_frames=args.frames,
                max_steps=args.max_steps,
                seed=args.seed,
                progress=progress,
            )
        except (ValueError, OSError) as err:
            print(f"codesign render: error: {err}", file=sys.stderr)
            return 2
        finally:
            for bar in bars.values():
                bar.close()
        print(
            f"{report['steps']} steps, return {report['return']:.1f}"
            + "".join(f"\n{k}: {report[k]}" for k in ("video", "filmstrip") if report[k])
        )
        return 0

    if args.command == "eval":
        try:
            if args.rewrite_final:
                result = reevaluation.rewrite_final(args.run_dir)
                print(f"{args.run_dir}/final.json re-made from the checkpoint")
                print(summary(result))
                return 0
            report = reevaluation.evaluate(args.run_dir, episodes=args.episodes, seed=args.seed)
        except (ValueError, OSError) as err:
            print(f"codesign eval: error: {err}", file=sys.stderr)
            return 2
        if report["versions_differ"]:
            from codesign.config import describe_differences

            differ = {k: tuple(v) for k, v in report["versions_differ"].items()}
            print(
                f"codesign eval: note: {args.run_dir} was made with other versions than the "
                f"lock's: {describe_differences(differ)}; its numbers may not reproduce here "
                "(docs/rundirs.md, 'Reproduce a record exactly')",
                file=sys.stderr,
            )
        print(json.dumps(report, indent=2))
        return 0

    if args.command == "rank":
        return _rank(args, argv)

    try:
        # Every check first: bad input is refused here, before any work. An error raised by
        # the run itself is not caught below, and keeps its traceback.
        setup = training.prepare(
            args.env_id,
            args.timesteps,
            seed=args.seed,
            out=args.out,
            preset=args.preset,
            vec=args.vec,
            resume=args.resume,
            checkpoint_every=args.checkpoint_every,
            env_kwargs=args.env_kwargs,
            start_from=args.start_from,
            **preset_overrides(args),
        )
    except ValueError as err:
        print(f"codesign train: error: {err}", file=sys.stderr)
        return 2
    try:
        result = lifecycle.run(
            setup,
            ["codesign", *(argv if argv is not None else sys.argv[1:])],
            callbacks=lambda codesign: [ProgressBar(args.timesteps, codesign)],
            torch_threads=TORCH_THREADS,
        )
    except RunDirError as err:  # a run directory found damaged only as it is read
        print(f"codesign train: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: checkpoint written; continue with\n  codesign train {args.env_id} "
            f"--timesteps {args.timesteps} --out {args.out} --resume",
            file=sys.stderr,
        )
        return 130
    print(summary(result))
    if args.pictures:
        from codesign.plots import design_evolution
        from codesign.render import save_filmstrip

        print(f"gait (filmstrip of the final design): {save_filmstrip(args.out)}")
        print(f"design distribution over training:    {design_evolution(args.out)}")
    return 0


def _rank(args: argparse.Namespace, argv: Sequence[str] | None) -> int:
    """``codesign rank``: checks first, then the stages."""
    from codesign import ranking

    try:
        setup = ranking.prepare(
            args.env_id, args.timesteps, seed=args.seed, out=args.out, preset=args.preset,
            ranking=args.ranking, ranking_overrides=field_values(args, RankingConfig),
            resume=args.resume, vec=args.vec, env_kwargs=args.env_kwargs,
            **preset_overrides(args),
        )  # fmt: skip
    except ValueError as err:
        print(f"codesign rank: error: {err}", file=sys.stderr)
        return 2
    command = ["codesign", *(argv if argv is not None else sys.argv[1:])]
    try:
        result = ranking.run(setup, command, progress=True, torch_threads=TORCH_THREADS)
    except RunDirError as err:
        print(f"codesign rank: error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(
            f"\ninterrupted: every finished stage is kept, and the stage in progress has its "
            f"checkpoint; continue with\n  codesign rank {args.env_id} --timesteps "
            f"{args.timesteps} --seed {args.seed} --out {args.out} --resume",
            file=sys.stderr,
        )
        return 130
    print(summary(result))
    rounds = result.extra["rounds"]
    for r in rounds:
        scores = ", ".join(f"{k} {v:.1f}" for k, v in r["scores"].items())
        print(f"round {r['round']} ({r['steps']} steps each): {scores}")
    print(f"winner {result.extra['winner']}; steps of T spent: {result.extra['timesteps_budget']}")
    return 0


#: How the summary names a run by its method.
_METHOD_NAMES = {"codesign": "co-design", "default": "PPO on the default body"}


def summary(result) -> str:
    """The final summary: design by parameter, evaluation return, steps used."""
    lines = [
        "",
        f"{_METHOD_NAMES.get(result.method, result.method)} of {result.env_id} "
        f"(seed {result.seed}) finished in {result.wall_time_s:.0f} s",
        f"final design ({len(result.design)} parameters, metres):",
    ]
    width = max(len(n) for n in result.design)
    lines += [f"  {name:<{width}}  {value:.4f}" for name, value in result.design.items()]
    lines += [
        f"evaluation return: {result.return_mean:.1f} +- {result.return_std:.1f} "
        f"over {result.eval_episodes} episodes",
        f"steps used: {result.timesteps_train:,} training + {result.timesteps_eval:,} evaluation "
        f"= {result.timesteps_train + result.timesteps_eval:,}",
    ]
    if result.run_dir:
        lines.append(f"run directory: {result.run_dir}")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
