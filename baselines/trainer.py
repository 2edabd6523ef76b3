"""The fixed-design trainer: the learner on one body for a budget, scored by the co-design protocol.

It imports everything that must match co-design (settings resolution, policy setup, observation
scaling, evaluation protocol, run-directory format, result record) from ``codesign``, so a
baseline differs from the method only in how the body is chosen. :func:`retrain` is the same
trainer on the design another run found: it tells a good body apart from the policy that found
it.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from typing import Any

from baselines.sweepdir import open_run
from codesign import lifecycle
from codesign.envs import DEFAULT_VEC, TORCH_THREADS, check_env_kwargs
from codesign.evaluation import EVAL_ENVS
from codesign.presets import DEFAULT_PRESET, Preset, resolve_settings
from codesign.record import RunResult
from codesign.rundir import RunDir, RunDirError

logger = logging.getLogger(__name__)

#: How a run is scored (:data:`codesign.lifecycle.EVALUATIONS`).
EVALUATIONS = lifecycle.EVALUATIONS


def train_fixed_design(
    env_id: str,
    design: Any,
    total_timesteps: int,
    *,
    seed: int = 0,
    out: str | None = None,
    preset: str | Preset | Mapping[str, Any] = DEFAULT_PRESET,
    method: str = "default",
    n_envs: int | None = None,
    eval_envs: int = EVAL_ENVS,
    vec: str = DEFAULT_VEC,
    torch_threads: int | None = TORCH_THREADS,
    extra: dict[str, Any] | None = None,
    evaluation: str = "final",
    env_kwargs: Mapping[str, Any] | None = None,
    command: list[str] | None = None,
    **overrides: Any,
) -> RunResult:
    """Train the preset's learner (PPO by default) on ``design`` for ``total_timesteps`` steps
    and evaluate the final policy.

    Args:
        env_id: An env with the gym_morph design API.
        design: The body (array or dict name -> value, physical units); None is the default.
        total_timesteps: PPO training steps.
        seed: Seeds PPO, the envs and the evaluation.
        out: Trial directory (``config.json``, ``progress.csv``, ``episodes.csv``,
            ``checkpoint/`` with the latest policy, ``final.json``); None keeps nothing. An
            unfinished run of the same settings there (killed, even by ``kill -9``) continues
            from its last checkpoint; anything else unfinished there starts again.
        preset: Preset name, :class:`~codesign.presets.Preset` or saved preset (the method's,
            by default).
        method: What to write as ``method`` in the record (``default``, ``random``, ...).
        n_envs: Overrides the preset's number of envs.
        eval_envs: Evaluation envs stepped together.
        vec: The training vector env, as co-design's (:func:`codesign.envs.resolve_vec`).
        torch_threads: ``torch.set_num_threads`` for this process (None leaves it).
        extra: More keys for the record and ``config.json`` (a trial id, the normalized
            design, a retrain's source, ...).
        evaluation: ``"final"`` (:func:`~codesign.evaluation.final_scores`) or
            ``"selection"`` (:func:`~codesign.evaluation.selection_scores`, for a search's
            trial); see :data:`EVALUATIONS`.
        env_kwargs: Keywords of every env (training and evaluation); recorded in
            ``config.json``.
        command: The command line to record in ``config.json`` (default: this process's).
        **overrides: :class:`~codesign.presets.Preset` fields.

    Returns:
        The result, also written to ``out/final.json`` (the keys of every ``final.json``, then
        ``eval_seeds`` and ``extra``).
    """
    setup = lifecycle.resolve(
        env_id, total_timesteps, seed=seed, out=out, preset=preset,
        overrides={**overrides, "n_envs": n_envs}, vec=vec, resume="auto", checkpoint_every=None,
        eval_envs=eval_envs, env_kwargs=env_kwargs, method=method, design=design,
        evaluation=evaluation, extra=extra,
    )  # fmt: skip
    return lifecycle.run(setup, command, torch_threads=torch_threads, logs=("csv",))


def retrain(
    run_dir: str,
    total_timesteps: int,
    *,
    seed: int = 0,
    out: str | None = None,
    preset: str | Preset | Mapping[str, Any] | None = None,
    n_envs: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    eval_envs: int = EVAL_ENVS,
    torch_threads: int | None = TORCH_THREADS,
    command: list[str] | None = None,
    **overrides: Any,
) -> RunResult:
    """The learner (``run_dir``'s, unless told otherwise) from scratch on the design in
    ``run_dir``'s ``final.json``: the design's quality apart from the policy that found it.

    Args:
        run_dir: A finished run or sweep directory (co-design or any baseline).
        total_timesteps: PPO training steps.
        seed: Seeds PPO, the envs and the evaluation.
        out: The retrain's run directory (a run directory like a trial's). It must not exist,
            unless it holds an unfinished retrain of the same run, budget and seed (a killed
            one, which continues from its last checkpoint).
        preset: The settings; None takes ``run_dir``'s own (its full preset).
        n_envs: Overrides the preset's number of envs.
        env_kwargs: Env keywords; None takes ``run_dir``'s.
        eval_envs: Evaluation envs stepped together.
        torch_threads: ``torch.set_num_threads`` for this process (None leaves it).
        command: The command line to record in ``config.json``.
        **overrides: :class:`~codesign.presets.Preset` fields, on top of ``preset``.

    Returns:
        The result, also ``out/final.json``: ``method`` is ``"retrain"`` and ``source`` the run
        the design came from.

    Raises:
        RunDirError: If ``run_dir`` is not a finished run, or ``out`` holds something else.
        ValueError: On bad settings, before training.
    """
    found, settings, env_kwargs, origin = _resolve_retrain(
        run_dir, total_timesteps, seed=seed, out=out, preset=preset, n_envs=n_envs,
        env_kwargs=env_kwargs, overrides=overrides,
    )  # fmt: skip
    return train_fixed_design(
        found.env_id,
        found.design,
        int(total_timesteps),
        seed=seed,
        out=out,
        preset=settings,
        method="retrain",
        eval_envs=eval_envs,
        torch_threads=torch_threads,
        extra={"source": origin},
        env_kwargs=env_kwargs,
        command=command,
    )


def check_retrain(
    run_dir: str,
    total_timesteps: int,
    *,
    seed: int = 0,
    out: str | None = None,
    preset: str | Preset | Mapping[str, Any] | None = None,
    n_envs: int | None = None,
    env_kwargs: Mapping[str, Any] | None = None,
    **overrides: Any,
) -> None:
    """Check what :func:`retrain` checks before it trains, and train nothing (the command
    refuses bad input with this before any work).

    Raises:
        RunDirError: If ``run_dir`` is not a finished run, or ``out`` holds something else.
        ValueError: On bad settings.
    """
    _resolve_retrain(
        run_dir, total_timesteps, seed=seed, out=out, preset=preset, n_envs=n_envs,
        env_kwargs=env_kwargs, overrides=overrides,
    )  # fmt: skip


def _resolve_retrain(
    run_dir: str,
    total_timesteps: int,
    *,
    seed: int,
    out: str | None,
    preset: str | Preset | Mapping[str, Any] | None,
    n_envs: int | None,
    env_kwargs: Mapping[str, Any] | None,
    overrides: dict[str, Any],
) -> tuple[RunResult, Preset, dict[str, Any], str]:
    """The source's result, the settings, the env keywords and the source's path, checked."""
    source = open_run(run_dir)
    found = source.final()
    base = source.settings() if preset is None else preset
    settings = resolve_settings(base, n_envs=n_envs, **overrides)
    env_kwargs = source.env_kwargs() if env_kwargs is None else check_env_kwargs(env_kwargs)
    origin = os.path.normpath(source.path)
    if out is not None:
        _check_retrain_dir(
            RunDir(out), origin=origin, env_id=found.env_id, timesteps=total_timesteps,
            seed=seed, env_kwargs=env_kwargs,
        )  # fmt: skip
    return found, settings, env_kwargs, origin


def _check_retrain_dir(
    run: RunDir,
    *,
    origin: str,
    env_id: str,
    timesteps: int,
    seed: int,
    env_kwargs: dict[str, Any],
) -> None:
    """Refuse an ``out`` that holds anything but an unfinished retrain of the same run."""
    if not run.exists():
        return
    if run.is_finished:
        raise RunDirError(
            f"{run.path} holds a finished run (final.json exists); choose another --out"
        )
    if not run.has_config:
        if os.listdir(run.path):
            raise RunDirError(f"{run.path} exists and is not a run directory; choose another --out")
        return
    config = run.config()
    same = (
        config.get("method") == "retrain"
        and config.get("source") == origin
        and config.get("env_id") == env_id
        and int(config.get("total_timesteps", -1)) == int(timesteps)
        and int(config.get("seed", -1)) == int(seed)
        and dict(config.get("env_kwargs") or {}) == env_kwargs
    )
    if not same:
        raise RunDirError(
            f"{run.path} holds another run ({config.get('method')} of {config.get('env_id')}, "
            f"seed {config.get('seed')}); choose another --out"
        )
    logger.info("%s: an unfinished retrain of %s; continuing it", run.path, origin)
