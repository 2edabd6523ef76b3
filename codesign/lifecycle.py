"""One run's lifecycle, for co-design and for fixed-design training alike.

A run goes through four stages: :func:`resolve` (settings from a preset and overrides, or from
the run directory when resuming; every check before anything is built), :func:`_build` (the
envs, the learner, restored from the checkpoint when resuming, and the run directory),
:func:`_learn` (the learner with its callbacks and periodic checkpoints; Ctrl-C saves one) and
:func:`_finish` (the final score and ``final.json``). :func:`run` does all four. The run's
bodies come from its design learner (:mod:`codesign.design_learner`), which the lifecycle asks
for them, for its state and for the final design: :func:`codesign.training.train` is this
lifecycle with the settings' design learner; :func:`baselines.trainer.train_fixed_design` is it
with :class:`~codesign.fixed_design.FixedDesign`, one body. Both resume after a kill from
their last checkpoint. :func:`build_model` is the one place where the learner, its policy and
its observation scaling are set up.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnv

from codesign.callback import DesignCallback
from codesign.checkpoint import check_checkpoint, load_checkpoint, save_checkpoint
from codesign.config import make_config
from codesign.design_learner import get_design_learner
from codesign.envs import (
    DesignVecNormalize,
    check_design_env,
    check_env_kwargs,
    make_vec_env,
    resolve_vec,
)
from codesign.episodes import EpisodeLog
from codesign.evaluation import DESIGN_EVAL_SEED_OFFSET, EvalEnv, protocol_scores
from codesign.fixed_design import FixedDesign
from codesign.presets import LEARNER_FIELDS, Preset, resolve_settings
from codesign.record import RunResult, make_result
from codesign.rundir import EPISODES, RunDir, RunDirError, read_json, write_json_atomic
from gym_morph import DesignSpace

logger = logging.getLogger(__name__)

#: Checkpoints per run when ``checkpoint_every`` is not given.
CHECKPOINTS_PER_RUN = 10

#: How a run is scored: ``final`` by the protocol on the final-score seeds (a run whose score is
#: reported as it is: co-design, ``default``, ``retrain``), ``selection`` on the seeds of choices
#: (a search's trial, scored again on fresh seeds if it is chosen), ``none`` not at all (a stage
#: of a longer run whose policy goes on training: the ranking learner's shared phase).
EVALUATIONS = ("final", "selection", "none")

#: The wall time a run's attempts have spent, kept up to date while it runs: ``wall_time_s``
#: (over every attempt, a resumed run's included) and ``attempts``.
WALL_TIME = "wall_time.json"
#: Seconds between two rewrites of :data:`WALL_TIME` while a run trains; it is also written at
#: the first rollout and at the end (Ctrl-C and errors included), so a run killed outright
#: (SIGKILL, a lost machine) under-counts by at most this and one rollout. Every rollout was
#: too often: an off-policy learner's rollout is one env step of every env at the Zoo's
#: settings, so that was a synced write per step: 1.30x the wall time of a small SAC on the
#: Morph Hopper (benchmarks/README.md, "Wall-time record").
WALL_TIME_EVERY_S = 10.0

#: What must equal for a fixed-design run to continue the unfinished run in its directory.
_SAME_RUN_KEYS = ("env_id", "method", "seed", "total_timesteps", "design", "preset")


@dataclass(kw_only=True)
class Setup:
    """Everything a run is made from, resolved and validated before anything is built.

    Attributes:
        env_id: The Gymnasium id.
        method: The method recorded in ``config.json`` and ``final.json``: a design learner's
            (``codesign``, ``null``, ``frozen``, a plugin's), or a fixed-design method
            (``default``, ``retrain``, a search's).
        total_timesteps: The training budget.
        seed: Seeds the learner, the envs and the evaluations.
        vec: The training vector env (:func:`codesign.envs.resolve_vec`).
        checkpoint_every: Steps between checkpoints.
        eval_envs: Evaluation envs stepped in lockstep.
        settings: The run's settings.
        space: The env's design space.
        run: The run directory, or None.
        resume: Whether the run continues from the checkpoint in ``run``.
        design: The body of a fixed-design run (physical units); None when a design learner
            (the settings' ``design_learning``) moves it.
        evaluation: One of :data:`EVALUATIONS`.
        extra: More keys for ``config.json`` and the record (a trial id, a retrain's source).
        env_kwargs: Keywords of every env of the run.
        wall_time_before_s: Wall time the run's earlier attempts spent (a resumed run's).
        attempt: Which attempt at the run this is (1: the first).
        init: A run directory whose checkpoint the run starts from instead of a new learner
            (its policy, optimizer state and observation statistics; its steps are not this
            run's), or None. Recorded in ``config.json``.
    """

    env_id: str
    method: str
    total_timesteps: int
    seed: int
    vec: str
    checkpoint_every: int
    eval_envs: int
    settings: Preset
    space: DesignSpace
    run: RunDir | None
    resume: bool
    design: NDArray[np.float64] | None = None
    evaluation: str = "final"
    extra: dict[str, Any] = dataclasses.field(default_factory=dict)
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)
    wall_time_before_s: float = 0.0
    attempt: int = 1
    init: str | None = None

    @property
    def fixed(self) -> bool:
        """Whether the run trains on one body (:attr:`design`) rather than a learned one."""
        return self.design is not None

    def design_learner(self) -> Any:
        """What gives the run its bodies: :class:`~codesign.fixed_design.FixedDesign`, or the
        :class:`~codesign.callback.DesignCallback` of the settings' ``design_learning``
        (seeded by the run's seed)."""
        if self.fixed:
            return FixedDesign(self.design)
        entry = get_design_learner(self.settings.design_learning)
        return DesignCallback(
            entry.builder(), self.space, self.total_timesteps,
            EvalEnv(self.env_id, self.env_kwargs), settings=self.settings,
            eval_envs=self.eval_envs, run_dir=self.run, seed=self.seed + DESIGN_EVAL_SEED_OFFSET,
            run_seed=self.seed, prunes=entry.prunes,
        )  # fmt: skip

    def config_fields(self) -> dict[str, Any]:
        """The run's own keys of ``config.json``: a fixed-design run's body and the seeds it
        is scored on, and :attr:`extra`."""
        extra = dict(self.extra)
        if self.init is not None:
            extra["init"] = self.init
        if self.fixed:
            extra["design"] = self.space.as_dict(self.design)
            extra.setdefault("eval_seeds", self.evaluation)
        return extra

    def result_fields(self) -> dict[str, Any]:
        """The run's own keys of ``final.json`` (a fixed-design run's seeds and extra)."""
        return {"eval_seeds": self.evaluation, **self.extra} if self.fixed else {}


def resolve(
    env_id: str,
    total_timesteps: int,
    *,
    seed: int,
    out: str | None,
    preset: str | Preset | Mapping[str, Any],
    overrides: Mapping[str, Any],
    vec: str,
    resume: bool | str,
    checkpoint_every: int | None,
    eval_envs: int,
    env_kwargs: Mapping[str, Any] | None = None,
    method: str | None = None,
    design: Any = None,
    evaluation: str = "final",
    extra: Mapping[str, Any] | None = None,
    init: str | None = None,
) -> Setup:
    """The run's settings and options, all validated; nothing is written.

    Args:
        resume: True: continue the run in ``out`` (it must be there, unfinished); False: ``out``
            must not exist; ``"auto"`` (fixed-design runs): continue the unfinished run in
            ``out`` if it is the same run, else start it (again) there.
        method: None: the settings' design learner (``design_learning``) moves the body, and
            the run records that learner's method (``codesign`` for ``reinforce``); a
            fixed-design method (``default``, ``retrain``, a search's) trains on ``design``.
        design: A fixed-design run's body (array or dict, physical units; None: the default).
        init: A run directory with a checkpoint to start the learner from (see
            :attr:`Setup.init`); its learner must be the settings'.

    Other arguments are those of :func:`codesign.training.train` and
    :func:`baselines.trainer.train_fixed_design`.

    Raises:
        ValueError: On anything that would make the run fail, before it starts
            (:class:`~codesign.rundir.RunDirError` for the run directory).
    """
    if evaluation not in EVALUATIONS:
        raise ValueError(f"evaluation={evaluation!r} must be one of {list(EVALUATIONS)}")
    run = RunDir(out) if out is not None else None
    given_env_kwargs = None if env_kwargs is None else check_env_kwargs(env_kwargs)
    env_kwargs = given_env_kwargs or {}
    total_timesteps = int(total_timesteps)
    if total_timesteps <= 0:
        raise ValueError(f"total_timesteps={total_timesteps} must be positive")
    wall_time_before_s, attempt = 0.0, 1
    fixed = method is not None
    if resume == "auto":
        resume = run is not None and _same_unfinished_run(
            run, env_id, method, seed, total_timesteps, preset, overrides, design, env_kwargs
        )
    if resume:
        if run is None or not run.has_config:
            raise RunDirError(
                f"--resume needs an existing run directory with config.json; got {out!r}"
            )
        config = run.config()
        if config["env_id"] != env_id or int(config["total_timesteps"]) != total_timesteps:
            raise RunDirError(
                f"{out} is a run of {config['env_id']} for {config['total_timesteps']} steps; "
                f"resume it with the same env id and --timesteps"
            )
        if run.is_finished:
            raise RunDirError(f"{out} has already finished (final.json exists)")
        if run.has_checkpoint:
            check_checkpoint(run)  # a damaged one is refused here, before anything is built
        settings = resolve_settings(config["preset"])
        given = {k: v for k, v in overrides.items() if v is not None}
        changed = {k for k, v in given.items() if settings.replace(**{k: v}) != settings}
        if changed:
            raise ValueError(
                f"a resumed run keeps the settings in its config.json; {sorted(changed)} differ "
                "from them: drop those options, or start a new run"
            )
        # Directories written before env keywords existed were made without any.
        saved = dict(config.get("env_kwargs") or {})
        if given_env_kwargs is not None and given_env_kwargs != saved:
            raise ValueError(
                f"a resumed run keeps its env keywords; {out} was made with env_kwargs={saved}, "
                f"not {given_env_kwargs}: drop --env-kwargs, or start a new run"
            )
        env_kwargs = saved
        seed, vec = int(config["seed"]), config.get("vec", vec)
        checkpoint_every = config.get("checkpoint_every", checkpoint_every)
        eval_envs = int(config.get("eval_envs", eval_envs))
        wall_time_before_s, attempts = wall_time_spent(run)
        attempt = attempts + 1
    else:
        settings = resolve_settings(preset, **overrides)
        if run is not None and os.path.exists(run.path) and not fixed:
            raise RunDirError(
                f"run directory {out} already exists; choose another --out, or pass --resume "
                "to continue it"
            )
    space = check_design_env(env_id, env_kwargs)
    x = None
    if fixed:
        x = space.default.copy() if design is None else space.validate(design)
        if total_timesteps < settings.rollout_size:
            raise ValueError(
                f"total_timesteps={total_timesteps} is less than one rollout of the learner "
                f"({settings.algo}: {settings.rollout_size} steps)"
            )
    else:
        method = get_design_learner(settings.design_learning).method
        settings.schedule.validate(total_timesteps, settings.rollout_size)
    if init is not None:
        _check_init(RunDir(init), env_id, settings)
    vec = resolve_vec(env_id, vec)
    if eval_envs < 1:
        raise ValueError(f"eval_envs={eval_envs} must be >= 1")
    checkpoint_every = int(
        checkpoint_every or max(settings.rollout_size, total_timesteps // CHECKPOINTS_PER_RUN)
    )
    if checkpoint_every <= 0:
        raise ValueError(f"checkpoint_every={checkpoint_every} must be positive")
    return Setup(
        env_id=env_id, method=method, total_timesteps=total_timesteps, seed=int(seed), vec=vec,
        checkpoint_every=checkpoint_every, eval_envs=eval_envs, settings=settings, space=space,
        run=run, resume=bool(resume), design=x, evaluation=evaluation, extra=dict(extra or {}),
        env_kwargs=env_kwargs, wall_time_before_s=wall_time_before_s, attempt=attempt,
        init=None if init is None else str(init),
    )  # fmt: skip


def _check_init(init: RunDir, env_id: str, settings: Preset) -> None:
    """Refuse a run to start from that cannot: no checkpoint, another env or another learner."""
    if not init.has_config or not init.has_checkpoint:
        raise RunDirError(
            f"init={init.path!r} must be a run directory with a checkpoint to start from"
        )
    check_checkpoint(init)
    config = init.config()
    if config["env_id"] != env_id:
        raise ValueError(f"init={init.path!r} is a run of {config['env_id']}, not of {env_id}")
    algo = init.settings().get("algo")
    if algo != settings.algo:
        raise ValueError(
            f"init={init.path!r} trained algo={algo!r}; a run that starts from it must use the "
            f"same learner, not algo={settings.algo!r}"
        )
    # The loaded learner keeps its own hyperparameters and network: the run's must be those.
    theirs = resolve_settings(config["preset"])
    differ = [f for f in LEARNER_FIELDS if getattr(theirs, f) != getattr(settings, f)]
    if differ:
        shown = ", ".join(
            f"{f}={getattr(theirs, f)!r} (not {getattr(settings, f)!r})" for f in differ
        )
        raise ValueError(
            f"init={init.path!r} trained its learner with other settings: {shown}; a run that "
            "starts from it keeps its learner's, so give the same (its config.json's preset)"
        )


def _same_unfinished_run(
    run: RunDir,
    env_id: str,
    method: str,
    seed: int,
    total_timesteps: int,
    preset: Any,
    overrides: Mapping[str, Any],
    design: Any,
    env_kwargs: dict[str, Any],
) -> bool:
    """Whether ``run`` holds an unfinished, checkpointed run that these arguments would make."""
    if not (run.has_config and run.has_checkpoint) or run.is_finished:
        return False
    try:
        config = run.config()
        space = check_design_env(env_id, env_kwargs)
        x = space.default.copy() if design is None else space.validate(design)
        wanted = {
            "env_id": env_id,
            "method": method,
            "seed": int(seed),
            "total_timesteps": int(total_timesteps),
            "design": space.as_dict(x),
            "preset": resolve_settings(preset, **overrides).to_dict(),
        }
        saved = {key: config.get(key) for key in _SAME_RUN_KEYS}
        saved["preset"] = resolve_settings(saved["preset"]).to_dict()
    except (ValueError, KeyError, TypeError):
        return False
    same = _json_equal(saved, wanted) and dict(config.get("env_kwargs") or {}) == env_kwargs
    if not same:
        logger.info("%s holds another unfinished run; starting this one there", run.path)
    return same


def _json_equal(a: Any, b: Any) -> bool:
    # Settings read back from JSON have lists where fresh ones have tuples.
    return json.dumps(a, sort_keys=True, default=str) == json.dumps(b, sort_keys=True, default=str)


def run(
    setup: Setup,
    command: list[str] | None = None,
    *,
    callbacks: Callable[[Any], list[BaseCallback]] | None = None,
    torch_threads: int | None = None,
    logs: tuple[str, ...] = ("csv", "tensorboard"),
) -> RunResult:
    """Build, learn, checkpoint, score: the whole run of ``setup``.

    The run's bodies come from its design learner (:meth:`Setup.design_learner`): it installs
    them in the training envs, its state goes into every checkpoint, and the run ends on, and
    is scored on, its final design.

    Args:
        setup: From :func:`resolve`.
        command: The command line to record in ``config.json``.
        callbacks: Builds more SB3 callbacks (a progress bar) from the design learner.
        torch_threads: ``torch.set_num_threads`` for this process (None leaves it).
        logs: SB3 logger formats written into the run directory.

    Returns:
        The result, also written to ``final.json``.
    """
    start = time.perf_counter() - setup.wall_time_before_s
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    designer = setup.design_learner()
    model = _build(setup, command, designer, logs)
    venv = model.get_env()
    try:
        # Every training episode into episodes.csv; on a resume the log first drops the rows
        # of the steps after the checkpoint, which are run again.
        extra: list[BaseCallback] = [EpisodeLog(setup.run, setup.space)] if setup.run else []
        extra += callbacks(designer) if callbacks is not None else []
        _learn(model, designer, setup, start, extra)
        return _finish(model, designer, setup, start)
    finally:
        _note_wall_time(setup, start)
        venv.close()


def _build(setup: Setup, command: list[str] | None, designer: Any, logs: tuple[str, ...]):
    """The envs and the learner (restored when resuming), and the run directory.

    The run directory appears only once everything is built, so that a setup error leaves
    nothing behind to refuse the next attempt.
    """
    s, run = setup.settings, setup.run
    venv: VecEnv = make_vec_env(
        setup.env_id, s.n_envs, vec=setup.vec, seed=setup.seed, env_kwargs=setup.env_kwargs
    )
    try:
        if setup.resume and run is not None and run.has_checkpoint:
            model, venv, state = load_checkpoint(run, venv)
            # A fixed-design run's checkpoints hold no learner state.
            designer.load_state_dict(state.get("callback", {}))
            model.num_timesteps = int(state["num_timesteps"])
        elif setup.init is not None:
            # The policy, its optimizer and the observation statistics of another run; its
            # steps are not this run's (learn() counts from 0).
            model, venv, _ = load_checkpoint(RunDir(setup.init), venv)
            model.num_timesteps = 0
        else:
            model = build_model(venv, s, setup.space.dim, setup.seed, setup.total_timesteps)
            venv = model.get_env()
        if run is not None:
            if setup.resume:
                run.keep_progress()
            else:
                config = make_config(
                    setup.env_id, method=setup.method, seed=setup.seed,
                    total_timesteps=setup.total_timesteps, settings=s, space=setup.space,
                    command=command, env_kwargs=setup.env_kwargs, vec=setup.vec,
                    checkpoint_every=setup.checkpoint_every, eval_envs=setup.eval_envs,
                    **setup.config_fields(),
                )  # fmt: skip
                if run.exists():
                    _clear_attempt(run)  # a fixed-design run that starts again in place
                run.create(config, exist_ok=setup.fixed)
            model.set_logger(configure(run.path, list(logs)))
        # Takes effect at learn()'s first reset.
        designer.install(venv)
    except BaseException:
        venv.close()
        raise
    return model


def _clear_attempt(run: RunDir) -> None:
    """Remove what an earlier attempt of a run left (its checkpoint and logs), before it starts
    again in the same directory (a fixed-design run killed before its first checkpoint, or one
    whose settings changed)."""
    if run.has_checkpoint:
        shutil.rmtree(run.checkpoint_dir)
    for name in os.listdir(run.path):
        if name in (EPISODES, WALL_TIME) or name.startswith(("progress.", "events.out")):
            os.remove(run.file(name))


class _Checkpointer(BaseCallback):
    """Writes a checkpoint every ``every`` steps, between iterations of the learner.

    It keeps the caller's state of the start of the current rollout (``snapshot``), so that
    Ctrl-C can save the run as it stood there: the interrupted rollout's steps are dropped, and
    with them the episodes and design updates they brought.
    """

    def __init__(
        self,
        save: Callable[[dict[str, Any]], None],
        every: int,
        snapshot: Callable[[], dict],
        tick: Callable[[], None] = lambda: None,
    ) -> None:
        super().__init__()
        self.tick = tick
        self.save = save
        self.every = every
        self.snapshot = snapshot
        self.next = 0
        self.iteration_start = 0
        self.state: dict[str, Any] = {}

    def _on_training_start(self) -> None:
        self.next = (self.num_timesteps // self.every + 1) * self.every
        self.iteration_start = self.num_timesteps
        self.state = self.snapshot()

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self.tick()
        self.iteration_start = self.num_timesteps
        self.state = self.snapshot()
        if self.num_timesteps >= self.next:
            self.save(self.state)
            self.next = (self.num_timesteps // self.every + 1) * self.every


def _learn(
    model: BaseAlgorithm, designer: Any, setup: Setup, start: float, callbacks: list[BaseCallback]
) -> None:
    """The learner and its callbacks to the budget, checkpointed; Ctrl-C saves one."""

    def save(state: dict[str, Any]) -> None:
        if setup.run is not None:
            record: dict[str, Any] = {"num_timesteps": int(model.num_timesteps)}
            if state:
                record["callback"] = state
            record["wall_time_s"] = time.perf_counter() - start
            save_checkpoint(
                setup.run, model, record, save_replay_buffer=setup.settings.save_replay_buffer
            )

    snapshot = designer.state_dict
    checkpointer = _Checkpointer(
        save, setup.checkpoint_every, snapshot, tick=_Every(lambda: _note_wall_time(setup, start))
    )
    # A design learner that learns is driven from inside the learner, by its callback.
    first = [designer] if isinstance(designer, BaseCallback) else []
    remaining = setup.total_timesteps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(
                remaining,
                callback=CallbackList([*first, checkpointer, *callbacks]),
                reset_num_timesteps=not setup.resume,
            )
    except KeyboardInterrupt:
        # Ctrl-C: keep what was learnt. The policy and the distribution are those of the start
        # of the interrupted rollout, whose steps are dropped with it; counting from there, a
        # resumed run ends on the same total as an uninterrupted one. (An off-policy learner's
        # replay buffer keeps the transitions of the interrupted rollout, one env step per env
        # at the Zoo's settings: valid experience.)
        model.num_timesteps = checkpointer.iteration_start
        save(checkpointer.state)
        raise
    save(snapshot())


def _finish(model: BaseAlgorithm, designer: Any, setup: Setup, start: float) -> RunResult:
    """The final score of the run's body (the design learner's final design); ``final.json``."""
    design = designer.final_design()
    scores = protocol_scores(
        model, setup.env_id, design, setup.settings, eval_envs=setup.eval_envs, seed=setup.seed,
        evaluation=setup.evaluation, env_kwargs=setup.env_kwargs,
    )  # fmt: skip
    result = make_result(
        setup.env_id,
        method=setup.method,
        seed=setup.seed,
        design=setup.space.as_dict(design),
        scores=scores,
        eval_episodes=setup.settings.eval_episodes,
        timesteps_train=int(model.num_timesteps),
        timesteps_eval_before=int(designer.eval_timesteps),
        wall_time_s=time.perf_counter() - start,
        extra=setup.result_fields(),
        run_dir=None if setup.run is None else setup.run.path,
    )
    if setup.run is not None:
        setup.run.write_final(result)
    return result


def wall_time_spent(run: RunDir) -> tuple[float, int]:
    """``(seconds, attempts)``: the wall time a run's attempts have spent so far, and how many
    there were (:data:`WALL_TIME`; a run written before it: the time up to its last
    checkpoint, in one attempt)."""
    path = run.file(WALL_TIME)
    if os.path.exists(path):
        spent = read_json(path)
        return float(spent["wall_time_s"]), int(spent["attempts"])
    return float(run.config().get("wall_time_before_s", 0.0)), 1


class _Every:
    """Calls ``note`` when called, at most once every ``seconds`` of wall time (the first call
    always): :data:`WALL_TIME`'s rewrites between rollouts."""

    def __init__(self, note: Callable[[], None], seconds: float | None = None) -> None:
        self.note = note
        self.seconds = WALL_TIME_EVERY_S if seconds is None else seconds
        self.last = -float("inf")

    def __call__(self) -> None:
        now = time.perf_counter()
        if now - self.last >= self.seconds:
            self.last = now
            self.note()


def _note_wall_time(setup: Setup, start: float) -> None:
    # Kept up to date while the run trains (every WALL_TIME_EVERY_S) and at the end, so that
    # the time an attempt spent after its last checkpoint counts too when the run is resumed.
    if setup.run is not None and setup.run.has_config:
        write_json_atomic(
            setup.run.file(WALL_TIME),
            {"wall_time_s": time.perf_counter() - start, "attempts": setup.attempt},
        )


def build_model(
    venv: VecEnv,
    settings: Preset,
    design_dim: int,
    seed: int,
    total_timesteps: int | None = None,
    device: str = "cpu",
) -> BaseAlgorithm:
    """The preset's learner (``settings.algo``) on ``venv`` wrapped in design-aware normalization.

    The one place where the learner, its policy and the observation scaling are set up: the
    co-design runner, the baselines' fixed-design trainer and the benchmarks build their models
    here. ``total_timesteps`` caps an off-policy learner's replay buffer at the budget;
    ``device`` is torch's (the CPU: the networks are small; a GPU pays for thousands of envs).
    """
    kwargs = settings.learner_kwargs(venv.action_space, total_timesteps)
    venv = DesignVecNormalize(
        venv,
        design_dim=design_dim,
        norm_obs=True,
        norm_reward=settings.norm_reward,
        clip_obs=settings.clip_obs,
        gamma=kwargs.get("gamma", 0.99),
    )
    learner = settings.learner
    return learner.load()(learner.policy, venv, seed=seed, device=device, verbose=0, **kwargs)
