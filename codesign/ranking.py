"""The ranking learner: bodies ranked by what they score once trained on them.

The paper's design gradient ranks bodies by what the shared policy scores on them, and the
pre-registered study found that ranking misdirected: bodies the shared policy scores well are no
better when trained alone. This learner ranks them after training on each, as ECoDe does
(successive halving from a universal policy, arXiv 2309.04085). A run of budget T has three
stages, each a run directory of its own inside the run's:

1. ``shared/``: one policy learns on a mixture of bodies (a co-design run of ``shared`` x T
   steps, its ``shared_learning`` moving the mixture or not, without pruning or fine-tuning).
   The candidates are the default body and the mode of every component of its final mixture.
2. ``round-R/cK/``: successive halving. In every round each candidate left gets a copy of the
   policy of its last stage (the shared one in the first round), with its optimizer state and
   observation statistics, fine-tuned on that body alone, and is scored on the evaluation
   protocol's selection episodes (``rank_episodes`` of them); the better half goes on. The
   rounds together train for ``halving`` x T steps, the same number in every round, so a
   candidate that goes on gets twice the steps in the next.
3. ``final/``: the last candidate goes on training to the end of the budget and is scored by
   the protocol on the final-score seeds, as every method is.

Every environment step counts in T: the stages' training and the rounds' selection episodes
(recorded as ``timesteps_budget``; only the final score's episodes are outside it, as for every
method). Every stage is an ordinary run of :mod:`codesign.lifecycle` with its checkpoints, so a
killed run continues from the stage it was in, within a round too: ``rank(..., resume=True)``
(``codesign rank ... --resume``). Its directory holds the winner's policy (``checkpoint/``, a
copy of the final stage's), so ``codesign eval``, ``codesign render`` and ``retrain`` take it as
they take any run.

Its settings are a :class:`RankingConfig`, from the named presets :data:`RANKING_PRESETS`;
every field is a flag of ``codesign rank`` and a key of a study method's ``options``.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import time
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.callbacks import BaseCallback

from codesign import lifecycle
from codesign.checkpoint import checkpoint_state
from codesign.config import make_config
from codesign.distribution import DesignDistribution
from codesign.envs import (
    DEFAULT_VEC,
    TORCH_THREADS,
    check_design_env,
    check_env_kwargs,
    make_env,
    resolve_vec,
)
from codesign.evaluation import EVAL_ENVS
from codesign.presets import DEFAULT_PRESET, Preset, Schedule, resolve_settings
from codesign.record import RunResult, make_result
from codesign.rundir import CHECKPOINT, RANKING, RunDir, RunDirError, write_json_atomic

#: The method its runs record.
METHOD = "ranking"
#: The mixture learners a shared phase may use (their checkpoints hold the mixture).
SHARED_LEARNINGS = ("frozen", "reinforce", "null")
#: The stages' directories (the record of the rounds is :data:`codesign.rundir.RANKING`).
SHARED, FINAL = "shared", "final"


@dataclass(frozen=True)
class RankingConfig:
    """The settings of a ranking run (the learner's own are the run's :class:`Preset`).

    Attributes:
        name: Its preset's name.
        shared: Fraction of T for the shared phase: one policy on a mixture of bodies.
        shared_learning: The shared phase's design learner, one of :data:`SHARED_LEARNINGS`:
            ``frozen`` (the initial mixture: a universal policy over spread bodies, as
            ECoDe's), ``reinforce`` (the paper's gradient moves it) or ``null``.
        shared_init: Initial means of the shared mixture: ``uniform`` in [-0.8, 0.8] or
            ``default`` (the default body; with ``frozen`` every candidate is then the
            default).
        candidates: Components of the shared mixture; their modes and the default body enter
            the first round.
        halving: Fraction of T the halving rounds train for, together, the same in every
            round (their selection episodes come out of the last body's budget).
        rank_episodes: Selection episodes that score a candidate in each round.
    """

    name: str = "default"
    shared: float = 0.3
    shared_learning: str = "frozen"
    shared_init: str = "uniform"
    candidates: int = 7
    halving: float = 0.4
    rank_episodes: int = 5

    def validate(self) -> None:
        """Raise ValueError, saying what to change, on a bad setting."""
        for key in ("shared", "halving"):
            value = getattr(self, key)
            if not 0 < value < 1:
                raise ValueError(f"ranking {key}={value} must be a fraction of T in (0, 1)")
        if self.shared + self.halving >= 1:
            raise ValueError(
                f"ranking shared={self.shared} and halving={self.halving} leave nothing of T to "
                "train the last body on: make them sum to less than 1"
            )
        if self.shared_learning not in SHARED_LEARNINGS:
            raise ValueError(
                f"ranking shared_learning={self.shared_learning!r} must be one of "
                f"{list(SHARED_LEARNINGS)} (a mixture, whose components give the candidates)"
            )
        if self.shared_init not in ("uniform", "default"):
            raise ValueError(
                f"ranking shared_init={self.shared_init!r} must be 'uniform' or 'default'"
            )
        for key in ("candidates", "rank_episodes"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"ranking {key}={value!r} must be a whole number >= 1")

    def replace(self, **changes: Any) -> RankingConfig:
        """A copy with some fields changed (None values are ignored: a flag not given)."""
        names = [f.name for f in dataclasses.fields(self)]
        given = {k: v for k, v in changes.items() if v is not None}
        unknown = sorted(set(given) - set(names))
        if unknown:
            raise ValueError(f"unknown ranking setting(s) {unknown}; valid: {names[1:]}")
        return dataclasses.replace(self, **given)

    def to_dict(self) -> dict[str, Any]:
        """Every setting, JSON-ready."""
        return dataclasses.asdict(self)


#: The named settings of the ranking learner (``codesign rank --ranking NAME``).
RANKING_PRESETS: dict[str, RankingConfig] = {
    # A third of T for the universal policy on eight spread bodies, two fifths for three rounds
    # of halving (8 -> 4 -> 2 -> 1), the rest for the winner.
    "default": RankingConfig(),
}


def resolve_ranking(
    preset: str | RankingConfig | Mapping[str, Any] = "default", **overrides: Any
) -> RankingConfig:
    """The ranking settings of a run: a named preset (or a saved one) with fields changed,
    validated.

    Raises:
        ValueError: On an unknown preset or field, or a bad value.
    """
    if isinstance(preset, RankingConfig):
        base = preset
    elif isinstance(preset, str):
        if preset not in RANKING_PRESETS:
            raise ValueError(
                f"unknown ranking preset {preset!r}; choose one of {sorted(RANKING_PRESETS)}"
            )
        base = RANKING_PRESETS[preset]
    else:
        saved = dict(preset)
        base = RANKING_PRESETS["default"].replace(**saved)
    config = base.replace(**overrides)
    config.validate()
    return config


def round_sizes(n: int) -> list[int]:
    """Candidates in each round of halving ``n`` of them until one is left (8: [8, 4, 2])."""
    sizes = []
    while n > 1:
        sizes.append(n)
        n = (n + 1) // 2
    return sizes


@dataclass(frozen=True)
class Plan:
    """The steps of a ranking run's stages.

    Attributes:
        shared: Training steps of the shared phase.
        rounds: Training steps of each candidate in each round.
        sizes: Candidates in each round.
    """

    shared: int
    rounds: tuple[int, ...]
    sizes: tuple[int, ...]

    @property
    def halving_steps(self) -> int:
        """Training steps of all the rounds."""
        return sum(k * s for k, s in zip(self.sizes, self.rounds))


def make_plan(total: int, config: RankingConfig, rollout: int, n: int) -> Plan:
    """The stages' steps for ``n`` candidates, each a whole number of rollouts (a learner stops
    at the first whole rollout at or past its budget)."""
    whole = lambda steps: int(steps // rollout) * rollout  # noqa: E731
    sizes = round_sizes(n)
    per_round = config.halving * total / len(sizes) if sizes else 0.0
    return Plan(whole(config.shared * total), tuple(whole(per_round / k) for k in sizes),
                tuple(sizes))  # fmt: skip


@dataclass(frozen=True)
class RankingSetup:
    """A ranking run, resolved and checked before anything runs.

    Attributes:
        env_id: The Gymnasium id.
        total_timesteps: The budget T of every step (training and selection episodes).
        seed: Seeds every stage (the same bodies see the same episodes).
        out: The run directory.
        settings: The learner's settings (every stage's).
        config: The ranking's own.
        resume: Whether the run continues in ``out``.
        vec: The training vector env.
        eval_envs: Evaluation envs stepped together.
        env_kwargs: Keywords of every env.
        episode_limit: The env's episode limit, or None.
    """

    env_id: str
    total_timesteps: int
    seed: int
    out: str
    settings: Preset
    config: RankingConfig
    resume: bool
    vec: str
    eval_envs: int
    env_kwargs: dict[str, Any]
    episode_limit: int | None

    @property
    def run(self) -> RunDir:
        return RunDir(self.out)

    def shared_settings(self) -> Preset:
        """The shared phase's settings: the run's, with its mixture, without pruning or
        fine-tuning."""
        c = self.config
        return self.settings.replace(
            design_learning=c.shared_learning, n_components=c.candidates, init=c.shared_init,
            schedule=Schedule(warmup=self.settings.schedule.warmup, prune_at=(), finetune=0.0),
        )  # fmt: skip

    def round_settings(self) -> Preset:
        """A round's settings: the run's, scored on ``rank_episodes`` selection episodes."""
        return self.settings.replace(eval_episodes=self.config.rank_episodes)

    def plan(self, n: int) -> Plan:
        return make_plan(self.total_timesteps, self.config, self.settings.rollout_size, n)


def prepare(
    env_id: str,
    total_timesteps: int,
    *,
    seed: int = 0,
    out: str,
    preset: str | Preset | Mapping[str, Any] = DEFAULT_PRESET,
    ranking: str | RankingConfig | Mapping[str, Any] = "default",
    ranking_overrides: Mapping[str, Any] | None = None,
    resume: bool = False,
    vec: str = DEFAULT_VEC,
    eval_envs: int = EVAL_ENVS,
    env_kwargs: Mapping[str, Any] | None = None,
    **overrides: Any,
) -> RankingSetup:
    """Every check of a ranking run, before anything runs or is written.

    Raises:
        ValueError: On bad settings, a budget too small for the plan (with the smallest that
            would do), an existing ``out`` without ``resume``, or one that is not this run
            (:class:`~codesign.rundir.RunDirError`).
    """
    total = int(total_timesteps)
    if total <= 0:
        raise ValueError(f"total_timesteps={total} must be positive")
    run = RunDir(out)
    if resume:
        if not run.has_config:
            raise RunDirError(f"--resume needs an existing ranking run directory; got {out!r}")
        saved = run.config()
        if saved.get("method") != METHOD:
            raise RunDirError(f"{out} is a {saved.get('method')} run, not a ranking run")
        if run.is_finished:
            raise RunDirError(f"{out} has already finished (final.json exists)")
        mine = {"env_id": env_id, "total_timesteps": total, "seed": int(seed)}
        theirs = {k: saved[k] for k in mine}
        if mine != theirs:
            raise RunDirError(
                f"{out} is the ranking run {theirs}; resume it with the same env id, "
                "--timesteps and --seed"
            )
        given = {k: v for k, v in overrides.items() if v is not None}
        given_ranking = {k: v for k, v in (ranking_overrides or {}).items() if v is not None}
        settings = resolve_settings(saved["preset"])
        config = resolve_ranking(saved["ranking"])
        if (given and resolve_settings(saved["preset"], **given) != settings) or (
            given_ranking and config.replace(**given_ranking) != config
        ):
            raise ValueError(
                "a resumed ranking run keeps the settings in its config.json: drop the "
                "settings flags, or start a new run"
            )
        env_kwargs = dict(saved.get("env_kwargs") or {})
        vec, eval_envs = saved.get("vec", vec), int(saved.get("eval_envs", eval_envs))
    else:
        if os.path.exists(out):
            raise RunDirError(
                f"run directory {out} already exists; choose another --out, or pass --resume "
                "to continue it"
            )
        settings = resolve_settings(preset, **overrides)
        config = resolve_ranking(ranking, **(ranking_overrides or {}))
        env_kwargs = check_env_kwargs(env_kwargs or {})
    if not settings.learner.on_policy:
        raise ValueError(
            f"the ranking learner copies an on-policy learner's policy between bodies; "
            f"algo={settings.algo!r} is off-policy (its replay buffer would mix the bodies)"
        )
    if eval_envs < 1:
        raise ValueError(f"eval_envs={eval_envs} must be >= 1")
    check_design_env(env_id, env_kwargs)
    setup = RankingSetup(
        env_id=env_id, total_timesteps=total, seed=int(seed), out=out, settings=settings,
        config=config, resume=bool(resume), vec=resolve_vec(env_id, vec),
        eval_envs=int(eval_envs), env_kwargs=env_kwargs,
        episode_limit=_episode_limit(env_id, env_kwargs),
    )  # fmt: skip
    check_budget(setup)
    return setup


def check_budget(setup: RankingSetup) -> None:
    """Refuse a budget too small for the plan: every stage must hold a rollout, and the rounds'
    selection episodes at their longest must leave the last body one.

    Raises:
        ValueError: Saying what falls short and the smallest budget that would do.
    """
    setup.shared_settings().validate()
    total = setup.total_timesteps
    short = _shortfalls(setup, total)
    if short:
        need = total
        while _shortfalls(setup, need) and need < 1000 * total:
            need = int(need * 1.1) + 1
        raise ValueError(
            f"total_timesteps={total} is too small for the ranking learner: "
            + "; ".join(short)
            + f". Use --timesteps {need} or more, fewer --candidates or --rank-episodes, or a "
            "smaller rollout (--n-envs, --n-steps)"
        )


def _episode_limit(env_id: str, env_kwargs: Mapping[str, Any]) -> int | None:
    env = make_env(env_id, **env_kwargs)
    try:
        return env.spec.max_episode_steps if env.spec is not None else None
    finally:
        env.close()


def _shortfalls(setup: RankingSetup, total: int) -> list[str]:
    """What of the plan at budget ``total`` holds less than a rollout: the shared phase's
    schedule, a round, or the last body's training after the rounds' selection episodes at
    their longest (an env without an episode limit: not counted, it is checked as they end)."""
    c, rollout = setup.config, setup.settings.rollout_size
    plan = make_plan(total, c, rollout, c.candidates + 1)
    worst_eval = sum(plan.sizes) * c.rank_episodes * (setup.episode_limit or 0)
    final = total - plan.shared - plan.halving_steps - worst_eval
    short = []
    try:
        setup.shared_settings().schedule.validate(plan.shared, rollout)
    except ValueError as err:
        short.append(f"the shared phase ({plan.shared} steps): {err}")
    if any(s < rollout for s in plan.rounds):
        short.append(
            f"a candidate's round ({min(plan.rounds)} steps) is less than one rollout "
            f"({rollout} steps)"
        )
    if final < rollout:
        short.append(
            f"the last body's training ({final} steps, after {worst_eval} steps of selection "
            f"episodes at their longest) is less than one rollout ({rollout} steps)"
        )
    return short


# ------------------------------------------------------------------------------ the run
def rank(
    env_id: str,
    total_timesteps: int,
    *,
    seed: int = 0,
    out: str,
    preset: str | Preset | Mapping[str, Any] = DEFAULT_PRESET,
    ranking: str | RankingConfig | Mapping[str, Any] = "default",
    ranking_overrides: Mapping[str, Any] | None = None,
    resume: bool = False,
    vec: str = DEFAULT_VEC,
    eval_envs: int = EVAL_ENVS,
    env_kwargs: Mapping[str, Any] | None = None,
    command: list[str] | None = None,
    progress: bool = False,
    torch_threads: int | None = TORCH_THREADS,
    **overrides: Any,
) -> RunResult:
    """A whole ranking run (see the module docstring) of ``env_id`` with budget T.

    Args:
        env_id: A Gymnasium id of an env with the gym_morph design API.
        total_timesteps: T: every training step and selection-episode step of every stage.
        seed: Seeds every stage.
        out: The run directory; it must not exist unless ``resume``.
        preset: The learner's settings (a :class:`Preset` name, or one).
        ranking: The ranking's settings (a name of :data:`RANKING_PRESETS`, or one).
        ranking_overrides: :class:`RankingConfig` fields over ``ranking``.
        resume: Continue the run in ``out`` from the stage it stopped in.
        vec: The training vector env (:func:`codesign.envs.resolve_vec`).
        eval_envs: Evaluation envs stepped together.
        env_kwargs: Keywords of every env.
        command: The command line to record in ``config.json``.
        progress: Show a progress bar over T.
        torch_threads: ``torch.set_num_threads`` for this process (None leaves it).
        **overrides: :class:`Preset` fields.

    Returns:
        The result, also in ``out/final.json``: the winner's body and its final score, the
        steps of every stage, the rounds (``rounds``) and ``timesteps_budget``.
    """
    setup = prepare(
        env_id, total_timesteps, seed=seed, out=out, preset=preset, ranking=ranking,
        ranking_overrides=ranking_overrides, resume=resume, vec=vec, eval_envs=eval_envs,
        env_kwargs=env_kwargs, **overrides,
    )  # fmt: skip
    return run(setup, command, progress=progress, torch_threads=torch_threads)


def run(
    setup: RankingSetup,
    command: list[str] | None = None,
    *,
    progress: bool = False,
    torch_threads: int | None = TORCH_THREADS,
) -> RunResult:
    """Run (or continue) the stages of ``setup`` (from :func:`prepare`); see :func:`rank`."""
    run_dir = setup.run
    space = check_design_env(setup.env_id, setup.env_kwargs)
    if not setup.resume:
        run_dir.create(make_config(
            setup.env_id, method=METHOD, seed=setup.seed, total_timesteps=setup.total_timesteps,
            settings=setup.settings, space=space, command=command, env_kwargs=setup.env_kwargs,
            vec=setup.vec, eval_envs=setup.eval_envs, ranking=setup.config.to_dict(),
        ))  # fmt: skip
    bar = _Bar(setup.total_timesteps) if progress else None
    stages = _Stages(setup, space, bar, torch_threads, command)
    try:
        return stages.run()
    finally:
        if bar is not None:
            bar.close()


class _Stages:
    """The stages of one ranking run, each run or read back when it has finished."""

    def __init__(
        self, setup: RankingSetup, space: Any, bar: _Bar | None, threads: int | None,
        command: list[str] | None,
    ) -> None:  # fmt: skip
        self.setup, self.space, self.bar, self.threads = setup, space, bar, threads
        self.command = command
        self.results: list[RunResult] = []
        self.spent = 0  # steps of T spent so far: training and selection episodes

    def stage(
        self, name: str, steps: int, *, design: NDArray[np.float64] | None, init: str | None,
        settings: Preset, evaluation: str, extra: dict[str, Any] | None = None,
    ) -> RunResult:  # fmt: skip
        """Run the stage ``name`` (or read it back), and count its steps."""
        s = self.setup
        path = os.path.join(s.out, name)
        stage = RunDir(path)
        if stage.is_finished:
            result = stage.final()
        else:
            if stage.exists() and not stage.has_config:
                shutil.rmtree(path)  # killed before it had begun: nothing in it to keep
            common = dict(
                seed=s.seed, out=path, preset=settings, overrides={}, vec=s.vec,
                checkpoint_every=None, eval_envs=s.eval_envs, env_kwargs=s.env_kwargs,
                init=init,
            )  # fmt: skip
            if design is None:  # the shared phase: a co-design run on the mixture
                resume = stage.has_config
                setup = lifecycle.resolve(
                    s.env_id, steps, resume=resume, evaluation=evaluation, **common
                )
            else:
                setup = lifecycle.resolve(
                    s.env_id, steps, resume="auto", method=METHOD, design=design,
                    evaluation=evaluation, extra=extra, **common,
                )  # fmt: skip
            if self.bar is not None:
                self.bar.stage(name, self.spent)
            callbacks = None if self.bar is None else (lambda _: [self.bar.callback()])
            result = lifecycle.run(
                setup, self.command, callbacks=callbacks,
                torch_threads=self.threads, logs=("csv",),
            )  # fmt: skip
        selection = result.timesteps_eval if evaluation != "final" else 0
        self.spent += result.timesteps_train + selection
        if self.bar is not None:
            self.bar.goto(self.spent)
        self.results.append(result)
        return result

    def run(self) -> RunResult:
        s, c = self.setup, self.setup.config
        start = time.perf_counter()
        plan = s.plan(c.candidates + 1)
        shared = self.stage(SHARED, plan.shared, design=None, init=None,
                            settings=s.shared_settings(), evaluation="none")  # fmt: skip
        designs = candidates(RunDir(os.path.join(s.out, SHARED)), self.space)
        plan = s.plan(len(designs))
        alive = list(range(len(designs)))
        last = {k: os.path.join(s.out, SHARED) for k in alive}
        rounds: list[dict[str, Any]] = []
        for r, steps in enumerate(plan.rounds):
            scores = {}
            for k in alive:
                name = os.path.join(f"round-{r}", f"c{k}")
                result = self.stage(
                    name, steps, design=designs[k], init=last[k], settings=s.round_settings(),
                    evaluation="selection", extra={"round": r, "candidate": k},
                )  # fmt: skip
                scores[k] = float(result.return_mean)
                last[k] = os.path.join(s.out, name)
            kept = sorted(alive, key=lambda k: (-scores[k], k))[: (len(alive) + 1) // 2]
            rounds.append({
                "round": r, "steps": steps,
                "scores": {f"c{k}": scores[k] for k in alive}, "kept": sorted(kept),
            })  # fmt: skip
            alive = sorted(kept)
            self._write_ranking(designs, rounds, None)
        (winner,) = alive
        final_steps = int((s.total_timesteps - self.spent) // s.settings.rollout_size)
        final_steps *= s.settings.rollout_size
        if final_steps < s.settings.rollout_size:
            raise ValueError(
                f"the rounds' selection episodes left {s.total_timesteps - self.spent} steps of "
                f"T, less than one rollout ({s.settings.rollout_size}) for the last body: the "
                "env has no episode limit to plan with; give a larger --timesteps"
            )
        final = self.stage(FINAL, final_steps, design=designs[winner], init=last[winner],
                           settings=s.settings, evaluation="final",
                           extra={"candidate": winner})  # fmt: skip
        self._write_ranking(designs, rounds, winner)
        return self._finish(shared, final, designs[winner], rounds, winner, start)

    def _write_ranking(self, designs: list, rounds: list, winner: int | None) -> None:
        write_json_atomic(RunDir(self.setup.out).file(RANKING), {
            "candidates": {f"c{k}": self.space.as_dict(d) for k, d in enumerate(designs)},
            "rounds": rounds, "winner": None if winner is None else f"c{winner}",
        })  # fmt: skip

    def _finish(self, shared, final, design, rounds, winner, start) -> RunResult:
        s, run_dir = self.setup, self.setup.run
        # The winner's policy, where `codesign eval`, `render` and `retrain` look for a run's.
        target = run_dir.checkpoint_dir
        shutil.rmtree(target, ignore_errors=True)
        shutil.copytree(os.path.join(s.out, FINAL, CHECKPOINT), target)
        train = sum(r.timesteps_train for r in self.results)
        evaluation = sum(r.timesteps_eval for r in self.results)
        result = make_result(
            s.env_id, method=METHOD, seed=s.seed, design=self.space.as_dict(design),
            scores={
                "return_mean": final.return_mean, "return_std": final.return_std,
                "stochastic_return_mean": final.stochastic_return_mean,
                "stochastic_return_std": final.stochastic_return_std,
                "timesteps_eval": evaluation,
            },
            eval_episodes=final.eval_episodes, timesteps_train=train,
            wall_time_s=sum(r.wall_time_s for r in self.results),
            extra={
                "eval_seeds": "final", "timesteps_budget": self.spent, "winner": f"c{winner}",
                "rounds": rounds, "shared_timesteps": shared.timesteps_train,
            },
            run_dir=s.out,
        )  # fmt: skip
        run_dir.write_final(result)
        return result


def candidates(shared: RunDir, space: Any) -> list[NDArray[np.float64]]:
    """The bodies of the first round: the default, then the mode of each alive component of the
    shared phase's final mixture (physical units), without repeats."""
    state = checkpoint_state(shared)["callback"]
    mixture = DesignDistribution.from_dict(state["distribution"])
    bodies = [space.default.copy()]
    for k in np.flatnonzero(mixture.alive):
        body = space.from_unit(mixture.means[k])
        if not any(np.array_equal(body, b) for b in bodies):
            bodies.append(body)
    return bodies


# ------------------------------------------------------------------------------ progress
class _Bar:
    """One tqdm bar over T for every stage of a ranking run."""

    def __init__(self, total: int) -> None:
        from tqdm import tqdm

        self.bar = tqdm(total=total, unit="step", dynamic_ncols=True, mininterval=0.5)
        self.offset = 0
        self.name = ""

    def stage(self, name: str, offset: int) -> None:
        self.offset, self.name = offset, name
        self.bar.set_postfix(stage=name, refresh=False)

    def goto(self, steps: int) -> None:
        self.bar.update(min(steps, self.bar.total) - self.bar.n)

    def callback(self) -> BaseCallback:
        bar = self

        class _Step(BaseCallback):
            def _on_step(self) -> bool:
                bar.goto(bar.offset + self.num_timesteps)
                return True

        return _Step()

    def close(self) -> None:
        self.bar.close()


# -------------------------------------------------------------------------- study method
def check_options(
    options: Mapping[str, Any], *, timesteps: int, settings: Preset,
    envs: Mapping[str, Mapping[str, Any]],
) -> dict[str, Any]:  # fmt: skip
    """A study method's ``options`` table: :class:`RankingConfig` fields (and ``preset``, a
    name of :data:`RANKING_PRESETS`), checked against the study's budget, settings and envs
    (``{env_id: env_kwargs}``); returns them as given.

    Raises:
        ValueError: On an unknown key, a bad value, or a budget too small for the plan.
    """
    given = dict(options)
    config = resolve_ranking(given.pop("preset", "default"), **given)
    for env_id, env_kwargs in envs.items():
        check_budget(RankingSetup(
            env_id=env_id, total_timesteps=int(timesteps), seed=0, out="", settings=settings,
            config=config, resume=False, vec=DEFAULT_VEC, eval_envs=EVAL_ENVS,
            env_kwargs=dict(env_kwargs), episode_limit=_episode_limit(env_id, env_kwargs),
        ))  # fmt: skip
    return dict(options)


def study_run(
    env_id: str, timesteps: int, *, seed: int, out: str, preset: Any, options: Mapping[str, Any],
    command: list[str] | None = None, **common: Any,
) -> RunResult:  # fmt: skip
    """A study's ranking run (a method of kind ``runner``): a new one, or the one in ``out``
    continued from the stage it stopped in."""
    options = dict(options)
    name = options.pop("preset", "default")
    resume = RunDir(out).has_config
    return rank(
        env_id, timesteps, seed=seed, out=out, preset=preset, ranking=name,
        ranking_overrides=None if resume else options, resume=resume, command=command,
        **({} if resume else common),
    )  # fmt: skip
