"""``codesign.train``: a whole co-design run, with its run directory, checkpoints and final score.

A run goes through four stages, one function each: :func:`_resolve` (settings from a preset and
overrides, or from the run directory when resuming), :func:`_build` (envs, distribution,
callback and the learner, PPO unless the preset's ``algo`` says otherwise, restored from the
checkpoint when resuming), :func:`_learn` (the learner with the co-design callback and
checkpoints, interrupt-safe) and :func:`_finish` (the final evaluation and ``final.json``). The
files of the run directory are those of :mod:`codesign.rundir`; :func:`build_model` is the one
place where the learner, its policy and its observation scaling are set up.
"""

from __future__ import annotations

import dataclasses
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from functools import partial
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.base_class import BaseAlgorithm
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure
from stable_baselines3.common.vec_env import VecEnv

from codesign.callback import CoDesignCallback
from codesign.distribution import DesignDistribution
from codesign.envs import (
    DEFAULT_VEC,
    TORCH_THREADS,
    DesignVecNormalize,
    check_design_env,
    check_env_kwargs,
    make_env,
    make_vec_env,
    resolve_vec,
)
from codesign.evaluation import (
    DESIGN_EVAL_SEED_OFFSET,
    EVAL_ENVS,
    FINAL_EVAL_SEED_OFFSET,
    final_scores,
)
from codesign.presets import DEFAULT_PRESET, Preset, resolve_settings
from codesign.rundir import RunDir, RunDirError, RunResult, make_config
from gym_morph import DesignSpace

#: Checkpoints per run when ``checkpoint_every`` is not given.
CHECKPOINTS_PER_RUN = 10


@dataclass
class _Setup:
    """Everything a run is made from, resolved and validated before anything is built."""

    env_id: str
    total_timesteps: int
    seed: int
    vec: str
    checkpoint_every: int
    eval_envs: int
    settings: Preset
    space: DesignSpace
    run: RunDir | None
    resume: bool
    wall_time_before_s: float = 0.0
    env_kwargs: dict[str, Any] = dataclasses.field(default_factory=dict)


def train(
    env_id: str,
    total_timesteps: int,
    seed: int = 0,
    out: str | None = None,
    preset: str | Preset = DEFAULT_PRESET,
    n_envs: int | None = None,
    vec: str = DEFAULT_VEC,
    resume: bool = False,
    checkpoint_every: int | None = None,
    eval_envs: int = EVAL_ENVS,
    callbacks: Callable[[CoDesignCallback], list[BaseCallback]] | None = None,
    command: list[str] | None = None,
    torch_threads: int | None = TORCH_THREADS,
    env_kwargs: Mapping[str, Any] | None = None,
    **overrides: Any,
) -> RunResult:
    """Run co-design on ``env_id`` for ``total_timesteps`` training steps.

    Args:
        env_id: A Gymnasium id of an env with the gym_morph design API.
        total_timesteps: Training budget T (evaluation steps are counted apart).
        seed: Seeds the learner, the envs, the initial distribution and the evaluations.
        out: Run directory; None keeps nothing on disk. It must not exist unless ``resume``.
        preset: A preset name (``"default"``, ``"paper"``) or a :class:`Preset`.
        n_envs: Overrides the preset's number of parallel envs.
        vec: The vector env: ``"batch"`` (the Morph envs stepped as one batch,
            :class:`gym_morph.vector.MorphVecEnv`), ``"dummy"``, ``"subproc"``, or ``"auto"``:
            ``batch`` where it can run the env, else ``dummy`` (see
            :func:`codesign.envs.resolve_vec`; ``config.json`` records the one used). All give
            the same run, at different speeds.
        resume: Continue the run in ``out`` from its checkpoint, to the same total budget; its
            settings come from its ``config.json``.
        checkpoint_every: Steps between checkpoints (default: a tenth of the budget).
        eval_envs: Evaluation envs stepped in lockstep for pruning, histograms and the score.
        callbacks: Builds more SB3 callbacks (a progress bar, say) from the co-design callback.
        command: The command line to record in config.json.
        torch_threads: Sets ``torch.set_num_threads`` for this process (None leaves it); see
            :data:`codesign.envs.TORCH_THREADS`.
        env_kwargs: Keywords of every env of the run (training, pruning, histograms, the final
            score), such as ``{"healthy_reward": 0.5}``; recorded in ``config.json``. A resumed
            run keeps its own (None), and refuses others.
        **overrides: Any :class:`Preset` field (``schedule={"warmup": 0.2}``, ``prune_designs=20``).

    Returns:
        The result; also written to ``out/final.json``.

    Raises:
        ValueError: On a bad id, an env without the design API, env keywords the env refuses,
            bad settings, a budget too small for the schedule, an existing run directory
            without ``resume``, or a run directory that cannot be resumed, before training.
    """
    start = time.perf_counter()
    setup = _resolve(
        env_id, total_timesteps, seed, out, preset, n_envs, vec, resume, checkpoint_every,
        eval_envs, overrides, env_kwargs,
    )  # fmt: skip
    start -= setup.wall_time_before_s
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    model, codesign = _build(setup, command)
    venv = model.get_env()
    try:
        _learn(model, codesign, setup, start, callbacks)
        return _finish(model, codesign, setup, start)
    finally:
        venv.close()


def _resolve(
    env_id: str,
    total_timesteps: int,
    seed: int,
    out: str | None,
    preset: str | Preset,
    n_envs: int | None,
    vec: str,
    resume: bool,
    checkpoint_every: int | None,
    eval_envs: int,
    overrides: dict[str, Any],
    env_kwargs: Mapping[str, Any] | None = None,
) -> _Setup:
    """Settings and options of the run, all validated; nothing is written."""
    run = RunDir(out) if out is not None else None
    given_env_kwargs = None if env_kwargs is None else check_env_kwargs(env_kwargs)
    env_kwargs = given_env_kwargs or {}
    total_timesteps = int(total_timesteps)
    wall_time_before_s = 0.0
    overrides = {**overrides, "n_envs": n_envs}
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
        seed, vec = int(config["seed"]), config["vec"]
        checkpoint_every = int(config["checkpoint_every"])
        eval_envs = int(config["eval_envs"])
        wall_time_before_s = float(config.get("wall_time_before_s", 0.0))
    else:
        settings = resolve_settings(preset, **overrides)
        if run is not None and os.path.exists(run.path):
            raise RunDirError(
                f"run directory {out} already exists; choose another --out, or pass --resume "
                "to continue it"
            )
    space = check_design_env(env_id, env_kwargs)
    if total_timesteps <= 0:
        raise ValueError(f"total_timesteps={total_timesteps} must be positive")
    settings.schedule.validate(total_timesteps, settings.rollout_size)
    vec = resolve_vec(env_id, vec)
    if eval_envs < 1:
        raise ValueError(f"eval_envs={eval_envs} must be >= 1")
    checkpoint_every = int(
        checkpoint_every or max(settings.rollout_size, total_timesteps // CHECKPOINTS_PER_RUN)
    )
    if checkpoint_every <= 0:
        raise ValueError(f"checkpoint_every={checkpoint_every} must be positive")
    return _Setup(
        env_id, total_timesteps, int(seed), vec, checkpoint_every, eval_envs, settings, space,
        run, resume, wall_time_before_s, env_kwargs,
    )  # fmt: skip


def _build(setup: _Setup, command: list[str] | None) -> tuple[BaseAlgorithm, CoDesignCallback]:
    """The envs, the distribution, the callback and the learner (restored when resuming).

    The run directory appears only once everything is built, so that a setup error leaves
    nothing behind to refuse the next attempt.
    """
    s, run = setup.settings, setup.run
    rng = np.random.default_rng(setup.seed)
    distribution = DesignDistribution(
        setup.space.dim, s.n_components, rng=rng, init=s.init, init_std=s.init_std
    )
    codesign = CoDesignCallback(
        distribution,
        setup.space,
        setup.total_timesteps,
        partial(make_env, setup.env_id, **setup.env_kwargs),
        schedule=s.schedule,
        design_optim=s.design_optim,
        design_batch=s.design_batch,
        design_per_rollout=s.design_per_rollout,
        prune_designs=s.prune_designs,
        prune_budget=s.prune_budget,
        histogram_every=s.histogram_every,
        histogram_designs=s.histogram_designs,
        eval_envs=setup.eval_envs,
        eval_deterministic=s.eval_deterministic,
        run_dir=run,
        seed=setup.seed + DESIGN_EVAL_SEED_OFFSET,
    )
    venv: VecEnv = make_vec_env(
        setup.env_id, s.n_envs, vec=setup.vec, seed=setup.seed, env_kwargs=setup.env_kwargs
    )
    try:
        if setup.resume and run is not None and run.has_checkpoint:
            model, venv, state = run.load_checkpoint(venv)
            codesign.load_state_dict(state["callback"])
            model.num_timesteps = int(state["num_timesteps"])
        else:
            model = build_model(venv, s, setup.space.dim, setup.seed, setup.total_timesteps)
            venv = model.get_env()
        if run is not None:
            if setup.resume:
                run.keep_progress()
            else:
                run.create(
                    make_config(
                        setup.env_id,
                        "codesign",
                        setup.seed,
                        setup.total_timesteps,
                        s,
                        setup.space,
                        command,
                        env_kwargs=setup.env_kwargs,
                        vec=setup.vec,
                        checkpoint_every=setup.checkpoint_every,
                        eval_envs=setup.eval_envs,
                    )
                )
            model.set_logger(configure(run.path, ["csv", "tensorboard"]))
        codesign.install(venv)
    except BaseException:
        venv.close()
        raise
    return model, codesign


class _Checkpointer(BaseCallback):
    """Writes a checkpoint every ``every`` steps, between iterations of the learner.

    It keeps the co-design state of the start of the current rollout (``snapshot``), so that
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
    model: BaseAlgorithm,
    codesign: CoDesignCallback,
    setup: _Setup,
    start: float,
    callbacks: Callable[[CoDesignCallback], list[BaseCallback]] | None,
) -> None:
    """The learner and the co-design callback to the budget, checkpointed; Ctrl-C saves one."""

    def save(state: dict[str, Any]) -> None:
        if setup.run is not None:
            setup.run.save_checkpoint(
                model,
                {
                    "num_timesteps": int(model.num_timesteps),
                    "callback": state,
                    "wall_time_s": time.perf_counter() - start,
                },
                save_replay_buffer=setup.settings.save_replay_buffer,
            )

    checkpointer = _Checkpointer(save, setup.checkpoint_every, codesign.state_dict)
    all_callbacks: list[BaseCallback] = [codesign, checkpointer]
    all_callbacks += callbacks(codesign) if callbacks is not None else []
    remaining = setup.total_timesteps - model.num_timesteps
    try:
        if remaining > 0:
            model.learn(
                remaining,
                callback=CallbackList(all_callbacks),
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
    save(codesign.state_dict())


def _finish(
    model: BaseAlgorithm, codesign: CoDesignCallback, setup: _Setup, start: float
) -> RunResult:
    """The final evaluation of the mode design; ``final.json``."""
    design = codesign.final_design()
    scores = final_scores(
        model,
        setup.env_id,
        design,
        setup.settings,
        setup.eval_envs,
        setup.seed + FINAL_EVAL_SEED_OFFSET,
        env_kwargs=setup.env_kwargs,
    )
    result = RunResult(
        env_id=setup.env_id,
        method="codesign",
        seed=setup.seed,
        design=setup.space.as_dict(design),
        return_mean=scores["return_mean"],
        return_std=scores["return_std"],
        eval_episodes=setup.settings.eval_episodes,
        timesteps_train=int(model.num_timesteps),
        timesteps_eval=int(codesign.eval_timesteps + scores["timesteps_eval"]),
        wall_time_s=time.perf_counter() - start,
        stochastic_return_mean=scores["stochastic_return_mean"],
        stochastic_return_std=scores["stochastic_return_std"],
        run_dir=None if setup.run is None else setup.run.path,
    )
    if setup.run is not None:
        setup.run.write_final(result)
    return result


def build_model(
    venv: VecEnv,
    settings: Preset,
    design_dim: int,
    seed: int,
    total_timesteps: int | None = None,
) -> BaseAlgorithm:
    """The preset's learner (``settings.algo``) on ``venv`` wrapped in design-aware normalization.

    The one place where the learner, its policy and the observation scaling are set up: the
    co-design runner, the baselines' fixed-design trainer and the benchmarks build their models
    here. ``total_timesteps`` caps an off-policy learner's replay buffer at the budget.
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
    return learner.load()(learner.policy, venv, seed=seed, device="cpu", verbose=0, **kwargs)
