"""One run's lifecycle, for co-design and for fixed-design training alike.

A run goes through four stages: :func:`resolve` (settings from a preset and overrides, or from
the run directory when resuming; every check before anything is built), :func:`_build` (the
envs, the learner, restored from the checkpoint when resuming, and the run directory),
:func:`_learn` (the learner with its callbacks and periodic checkpoints; Ctrl-C saves one) and
:func:`_finish` (the final score and ``final.json``). :func:`run` does all four.
:func:`codesign.training.train` is this lifecycle with the co-design callback;
:func:`baselines.trainer.train_fixed_design` is it on one body. Both resume after a kill from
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

from codesign.checkpoint import load_checkpoint, save_checkpoint
from codesign.config import make_config
from codesign.envs import (
    DesignVecNormalize,
    check_design_env,
    check_env_kwargs,
    make_vec_env,
    resolve_vec,
)
from codesign.episodes import EpisodeLog
from codesign.evaluation import (
    DESIGN_EVAL_SEED_OFFSET,
    FINAL_EVAL_SEED_OFFSET,
    final_scores,
    selection_scores,
)
from codesign.presets import Preset, resolve_settings
from codesign.record import RunResult, make_result
from codesign.rundir import EPISODES, RunDir, RunDirError
from gym_morph import DesignSpace

logger = logging.getLogger(__name__)

#: Checkpoints per run when ``checkpoint_every`` is not given.
CHECKPOINTS_PER_RUN = 10

#: How a run is scored: ``final`` by the protocol on the final-score seeds (a run whose score is
#: reported as it is: co-design, ``default``, ``retrain``), ``selection`` on the seeds of choices
#: (a search's trial, scored again on fresh seeds if it is chosen).
EVALUATIONS = ("final", "selection")

#: What must equal for a fixed-design run to continue the unfinished run in its directory.
_SAME_RUN_KEYS = ("env_id", "method", "seed", "total_timesteps", "design", "preset")


@dataclass
class Setup:
    """Everything a run is made from, resolved and validated before anything is built.

    Attributes:
        env_id: The Gymnasium id.
        method: ``codesign``, or a fixed-design method (``default``, ``retrain``, a search's).
        total_timesteps: The training budget.
        seed: Seeds the learner, the envs and the evaluations.
        vec: The training vector env (:func:`codesign.envs.resolve_vec`).
        checkpoint_every: Steps between checkpoints.
        eval_envs: Evaluation envs stepped in lockstep.
        settings: The run's settings.
        space: The env's design space.
        run: The run directory, or None.
        resume: Whether the run continues from the checkpoint in ``run``.
        design: The body of a fixed-design run (physical units); None for co-design.
        evaluation: One of :data:`EVALUATIONS`.
        extra: More keys for ``config.json`` and the record (a trial id, a retrain's source).
        env_kwargs: Keywords of every env of the run.
        wall_time_before_s: Wall time spent before the last resume.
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

    @property
    def codesign(self) -> bool:
        """Whether the body is learned (else it is :attr:`design`)."""
        return self.design is None


def resolve(
    env_id: str,
    total_timesteps: int,
    seed: int,
    out: str | None,
    preset: str | Preset | Mapping[str, Any],
    overrides: Mapping[str, Any],
    vec: str,
    resume: bool | str,
    checkpoint_every: int | None,
    eval_envs: int,
    env_kwargs: Mapping[str, Any] | None = None,
    method: str = "codesign",
    design: Any = None,
    evaluation: str = "final",
    extra: Mapping[str, Any] | None = None,
) -> Setup:
    """The run's settings and options, all validated; nothing is written.

    Args:
        resume: True: continue the run in ``out`` (it must be there, unfinished); False: ``out``
            must not exist; ``"auto"`` (fixed-design runs): continue the unfinished run in
            ``out`` if it is the same run, else start it (again) there.
        method: ``codesign`` learns the body; any other method trains on ``design``.
        design: A fixed-design run's body (array or dict, physical units; None: the default).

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
    wall_time_before_s = 0.0
    fixed = method != "codesign"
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
        wall_time_before_s = float(config.get("wall_time_before_s", 0.0))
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
        settings.schedule.validate(total_timesteps, settings.rollout_size)
    vec = resolve_vec(env_id, vec)
    if eval_envs < 1:
        raise ValueError(f"eval_envs={eval_envs} must be >= 1")
    checkpoint_every = int(
        checkpoint_every or max(settings.rollout_size, total_timesteps // CHECKPOINTS_PER_RUN)
    )
    if checkpoint_every <= 0:
        raise ValueError(f"checkpoint_every={checkpoint_every} must be positive")
    return Setup(
        env_id, method, total_timesteps, int(seed), vec, checkpoint_every, eval_envs, settings,
        space, run, bool(resume), x, evaluation, dict(extra or {}), env_kwargs,
        wall_time_before_s,
    )  # fmt: skip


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
    make_codesign: Callable[[Setup], Any] | None = None,
    callbacks: Callable[[Any], list[BaseCallback]] | None = None,
    torch_threads: int | None = None,
    logs: tuple[str, ...] = ("csv", "tensorboard"),
) -> RunResult:
    """Build, learn, checkpoint, score: the whole run of ``setup``.

    Args:
        setup: From :func:`resolve`.
        command: The command line to record in ``config.json``.
        make_codesign: Builds the co-design callback from the setup (co-design runs only); it
            gives the bodies of training (``install``), a state to checkpoint (``state_dict``)
            and the final body (``final_design``).
        callbacks: Builds more SB3 callbacks (a progress bar) from the co-design callback (None
            for a fixed-design run).
        torch_threads: ``torch.set_num_threads`` for this process (None leaves it).
        logs: SB3 logger formats written into the run directory.

    Returns:
        The result, also written to ``final.json``.
    """
    start = time.perf_counter() - setup.wall_time_before_s
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    codesign = make_codesign(setup) if make_codesign is not None else None
    model = _build(setup, command, codesign, logs)
    venv = model.get_env()
    try:
        # Every training episode into episodes.csv; on a resume the log first drops the rows
        # of the steps after the checkpoint, which are run again.
        extra: list[BaseCallback] = [EpisodeLog(setup.run, setup.space)] if setup.run else []
        extra += callbacks(codesign) if callbacks is not None else []
        _learn(model, codesign, setup, start, extra)
        return _finish(model, codesign, setup, start)
    finally:
        venv.close()


def _build(setup: Setup, command: list[str] | None, codesign: Any, logs: tuple[str, ...]):
    """The envs and the learner (restored when resuming), and the run directory.

    The run directory appears only once everything is built, so that a setup error leaves
    nothing behind to refuse the next attempt.
    """
    s, run = setup.settings, setup.run
    venv: VecEnv = make_vec_env(
        setup.env_id, s.n_envs, vec=setup.vec, seed=setup.seed, env_kwargs=setup.env_kwargs
    )
    try:
        if setup.design is not None:
            venv.env_method("set_design", setup.design)  # takes effect at learn()'s first reset
        if setup.resume and run is not None and run.has_checkpoint:
            model, venv, state = load_checkpoint(run, venv)
            if codesign is not None:
                codesign.load_state_dict(state["callback"])
            model.num_timesteps = int(state["num_timesteps"])
        else:
            model = build_model(venv, s, setup.space.dim, setup.seed, setup.total_timesteps)
            venv = model.get_env()
        if run is not None:
            if setup.resume:
                run.keep_progress()
            else:
                extra = dict(setup.extra)
                if setup.design is not None:
                    extra["design"] = setup.space.as_dict(setup.design)
                if setup.method != "codesign":
                    extra.setdefault("eval_seeds", setup.evaluation)
                config = make_config(
                    setup.env_id, setup.method, setup.seed, setup.total_timesteps, s,
                    setup.space, command, env_kwargs=setup.env_kwargs, vec=setup.vec,
                    checkpoint_every=setup.checkpoint_every, eval_envs=setup.eval_envs, **extra,
                )  # fmt: skip
                if run.exists():
                    _clear_attempt(run)  # a fixed-design run that starts again in place
                run.create(config, exist_ok=setup.method != "codesign")
            model.set_logger(configure(run.path, list(logs)))
        if codesign is not None:
            codesign.install(venv)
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
        if name == EPISODES or name.startswith("progress.") or name.startswith("events.out"):
            os.remove(run.file(name))


class _Checkpointer(BaseCallback):
    """Writes a checkpoint every ``every`` steps, between iterations of the learner.

    It keeps the caller's state of the start of the current rollout (``snapshot``), so that
    Ctrl-C can save the run as it stood there: the interrupted rollout's steps are dropped, and
    with them the episodes and design updates they brought.
    """

    def __init__(
        self, save: Callable[[dict[str, Any]], None], every: int, snapshot: Callable[[], dict]
    ) -> None:
        super().__init__()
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
        self.iteration_start = self.num_timesteps
        self.state = self.snapshot()
        if self.num_timesteps >= self.next:
            self.save(self.state)
            self.next = (self.num_timesteps // self.every + 1) * self.every


def _learn(
    model: BaseAlgorithm, codesign: Any, setup: Setup, start: float, callbacks: list[BaseCallback]
) -> None:
    """The learner and its callbacks to the budget, checkpointed; Ctrl-C saves one."""

    def save(state: dict[str, Any]) -> None:
        if setup.run is not None:
            record: dict[str, Any] = {"num_timesteps": int(model.num_timesteps)}
            if codesign is not None:
                record["callback"] = state
            record["wall_time_s"] = time.perf_counter() - start
            save_checkpoint(
                setup.run, model, record, save_replay_buffer=setup.settings.save_replay_buffer
            )

    snapshot = codesign.state_dict if codesign is not None else dict
    checkpointer = _Checkpointer(save, setup.checkpoint_every, snapshot)
    first = [codesign] if codesign is not None else []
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


def _finish(model: BaseAlgorithm, codesign: Any, setup: Setup, start: float) -> RunResult:
    """The final score of the run's body (co-design: the mode design); ``final.json``."""
    design = codesign.final_design() if codesign is not None else setup.design
    scores = protocol_scores(
        model, setup.env_id, design, setup.settings, setup.eval_envs, setup.seed,
        setup.evaluation, setup.env_kwargs,
    )  # fmt: skip
    extra = {} if setup.codesign else {"eval_seeds": setup.evaluation, **setup.extra}
    result = make_result(
        setup.env_id,
        setup.method,
        setup.seed,
        setup.space.as_dict(design),
        scores,
        setup.settings.eval_episodes,
        timesteps_train=int(model.num_timesteps),
        timesteps_eval_before=int(codesign.eval_timesteps) if codesign is not None else 0,
        wall_time_s=time.perf_counter() - start,
        extra=extra,
        run_dir=None if setup.run is None else setup.run.path,
    )
    if setup.run is not None:
        setup.run.write_final(result)
    return result


def protocol_scores(
    model: BaseAlgorithm,
    env_id: str,
    design: NDArray[np.float64],
    settings: Preset,
    eval_envs: int,
    seed: int,
    evaluation: str,
    env_kwargs: Mapping[str, Any],
    normalizer: Any = None,
) -> dict[str, Any]:
    """A finished run's score by the protocol: :func:`~codesign.evaluation.final_scores` on the
    final-score seeds, or (``evaluation="selection"``, a search's trial)
    :func:`~codesign.evaluation.selection_scores`, each from the run's seed and its offset.
    ``normalizer``: the observation statistics of a loaded policy (None: the model's env's)."""
    score = final_scores if evaluation == "final" else selection_scores
    offset = FINAL_EVAL_SEED_OFFSET if evaluation == "final" else DESIGN_EVAL_SEED_OFFSET
    return score(
        model, env_id, design, settings, eval_envs, seed + offset, normalizer=normalizer,
        env_kwargs=env_kwargs,
    )  # fmt: skip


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
