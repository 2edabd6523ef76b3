"""Checkpoints of a run: saving and restoring a learner mid-run, and loading a finished policy.

A checkpoint is the folder ``checkpoint/`` of a run directory (:class:`~codesign.rundir.RunDir`):
``model.zip``, ``vecnormalize.pkl``, ``state.json`` (the caller's state: steps, the co-design
callback's state, wall time), ``torch_rng.pt`` and, for an off-policy learner with
``save_replay_buffer``, ``replay_buffer.pkl``. It is replaced atomically, so a crash at any point
leaves a complete one behind.
"""

from __future__ import annotations

import os
import pickle
import shutil
import zipfile
from typing import Any

import numpy as np
import torch
from numpy.typing import NDArray

from codesign.envs import DesignVecNormalize, check_design_env
from codesign.learners import DEFAULT_ALGO, get_learner
from codesign.record import RunResult
from codesign.rundir import (
    CHECKPOINT,
    MODEL,
    REPLAY_BUFFER,
    STATE,
    TORCH_RNG,
    VEC_NORMALIZE,
    RunDir,
    RunDirError,
    read_json,
    write_json_atomic,
)


def save_checkpoint(
    run: RunDir, model: Any, state: dict[str, Any], save_replay_buffer: bool = False
) -> None:
    """Write a checkpoint: the model, its normalization statistics, ``state``, torch's RNG,
    and, with ``save_replay_buffer``, an off-policy learner's replay buffer.

    The new checkpoint is built beside the old one, then swapped in: a crash at any point
    leaves a complete checkpoint behind. ``state["wall_time_s"]`` is also recorded in
    ``config.json`` so that a resumed run reports its whole wall time.
    """
    path = run.checkpoint_dir
    tmp, old = f"{path}.tmp", f"{path}.old"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    model.save(os.path.join(tmp, MODEL))
    if save_replay_buffer and getattr(model, "replay_buffer", None) is not None:
        model.save_replay_buffer(os.path.join(tmp, REPLAY_BUFFER))
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None:
        vec_normalize.save(os.path.join(tmp, VEC_NORMALIZE))
    torch.save(torch.get_rng_state(), os.path.join(tmp, TORCH_RNG))
    write_json_atomic(os.path.join(tmp, STATE), state)
    if os.path.exists(path):
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)
    if "wall_time_s" in state:
        run.update_config(wall_time_before_s=state["wall_time_s"])


def checkpoint_state(run: RunDir) -> dict[str, Any]:
    """The ``state`` saved with the run's checkpoint (steps, callback state, wall time).

    Raises:
        RunDirError: If there is no checkpoint or its state file is missing or damaged.
    """
    advice = "The checkpoint cannot be restored; start the run again in a new --out."
    return read_json(_checkpoint_file(run, STATE), advice)


def check_checkpoint(run: RunDir) -> dict[str, Any]:
    """The checkpoint's state, once every file a resume loads is there (before any work).

    Raises:
        RunDirError: If there is no checkpoint, or a file of it is missing or its state damaged.
    """
    state = checkpoint_state(run)
    for name in (VEC_NORMALIZE, MODEL, TORCH_RNG):
        _checkpoint_file(run, name)
    return state


def load_checkpoint(run: RunDir, venv: Any, algo: type | None = None) -> tuple[Any, Any, dict]:
    """Restore the run's checkpoint onto ``venv`` (the raw training envs), and torch's RNG.

    Returns:
        ``(model, wrapped_venv, state)``: the model attached to ``venv`` wrapped in its saved
        normalization, and the ``state`` dict given to :func:`save_checkpoint`.

    Raises:
        RunDirError: If there is no checkpoint, or a file of it is missing or damaged.
    """
    algo = algo or learner_class(run)
    advice = "The checkpoint cannot be restored; start the run again in a new --out."
    state = checkpoint_state(run)
    buffer = os.path.join(run.checkpoint_dir, REPLAY_BUFFER)
    try:
        wrapped = DesignVecNormalize.load(_checkpoint_file(run, VEC_NORMALIZE), venv)
        model = algo.load(_checkpoint_file(run, MODEL), env=wrapped, device="cpu")
        if os.path.exists(buffer):
            model.load_replay_buffer(buffer)
        rng_state = torch.load(_checkpoint_file(run, TORCH_RNG))
    except (EOFError, pickle.UnpicklingError, zipfile.BadZipFile, RuntimeError) as err:
        raise RunDirError(f"{run.checkpoint_dir} is damaged ({err}). {advice}") from None
    torch.set_rng_state(rng_state)
    return model, wrapped, state


def restore_torch_rng(run: RunDir) -> None:
    """Set torch's RNG to its state at the run's checkpoint (the sampled-action episodes of a
    final score that follows the last checkpoint draw from it).

    Raises:
        RunDirError: If the checkpoint has no RNG state or it is damaged.
    """
    try:
        torch.set_rng_state(torch.load(_checkpoint_file(run, TORCH_RNG)))
    except (EOFError, pickle.UnpicklingError, RuntimeError) as err:
        raise RunDirError(f"{run.checkpoint_dir} is damaged ({err}); run it again") from None


def learner_class(run: RunDir) -> type:
    """The class of the run's learner (``algo`` in its settings; PPO in directories made before
    there was a choice)."""
    return get_learner(run.settings().get("algo", DEFAULT_ALGO)).load()


def load_policy(run: RunDir, algo: type | None = None) -> tuple[Any, Any]:
    """The run's final policy: ``(model, normalizer)``, with no env attached.

    ``normalizer`` holds the observation statistics of training (a
    :class:`~codesign.envs.DesignVecNormalize` without envs, or None); pass both to
    :func:`codesign.evaluation.policy_actor`.

    Raises:
        RunDirError: If the directory holds no policy (an unfinished run, or a baseline sweep,
            whose policies are its trials'), or a policy file is damaged.
    """
    run.require_dir()
    if not run.has_checkpoint:
        raise RunDirError(
            f"{run.path} has no {CHECKPOINT}/ folder, so no policy to load; give the directory "
            "of a `codesign train` run, or, for a baseline sweep directory, that of one of its "
            "trials (trials/tNNN: the best trial is named in the sweep's final.json; gym-morph "
            "0.1.0 kept no trial policies)"
        )
    algo = algo or learner_class(run)
    advice = "The policy cannot be loaded; run the training again."
    try:
        model = algo.load(_checkpoint_file(run, MODEL), device="cpu")
        normalizer = None
        if os.path.exists(os.path.join(run.checkpoint_dir, VEC_NORMALIZE)):
            with open(_checkpoint_file(run, VEC_NORMALIZE), "rb") as f:
                normalizer = pickle.load(f)
    except (EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError) as err:
        raise RunDirError(f"{run.checkpoint_dir} is damaged ({err}). {advice}") from None
    if normalizer is not None:
        normalizer.training = False  # evaluation never moves the statistics
    return model, normalizer


def load_final_policy(run_dir: str) -> tuple[RunResult, NDArray[np.float64], Any, Any]:
    """A finished run's result, final design (an array in physical units), model, normalizer.

    Raises:
        RunDirError: If ``run_dir`` is not a finished run with a policy (the message says why).
    """
    run = RunDir(run_dir)
    final = run.final()
    model, normalizer = load_policy(run)
    space = check_design_env(final.env_id, run.env_kwargs())
    return final, space.validate(final.design), model, normalizer


def _checkpoint_file(run: RunDir, name: str) -> str:
    path = os.path.join(run.checkpoint_dir, name)
    if not os.path.exists(path):
        raise RunDirError(
            f"{run.checkpoint_dir} is incomplete: no {name}. A checkpoint is replaced "
            "atomically, so it was removed by hand or never written by gym-morph; start the "
            "run again in a new --out"
        )
    return path
