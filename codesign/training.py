"""``codesign.train``: a whole co-design run, with its run directory, checkpoints and final score.

The run's lifecycle (settings, envs and learner, checkpointed learning, the final score) is
:mod:`codesign.lifecycle`'s, shared with fixed-design training; the body is moved by the design
learner its settings' ``design_learning`` names (:mod:`codesign.design_learner`: the paper's
mixture by default), driven by :class:`~codesign.callback.DesignCallback`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from codesign import lifecycle, policies
from codesign.callback import DesignCallback
from codesign.envs import DEFAULT_VEC, TORCH_THREADS
from codesign.evaluation import EVAL_ENVS
from codesign.presets import DEFAULT_PRESET, Preset
from codesign.record import RunResult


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
    callbacks: Callable[[DesignCallback], list[BaseCallback]] | None = None,
    command: list[str] | None = None,
    torch_threads: int | None = TORCH_THREADS,
    env_kwargs: Mapping[str, Any] | None = None,
    start_from: str | None = None,
    **overrides: Any,
) -> RunResult:
    """Run co-design on ``env_id`` for ``total_timesteps`` training steps.

    Args:
        env_id: A Gymnasium id of an env with the gym_morph design API.
        total_timesteps: Training budget T (evaluation steps are counted apart).
        seed: Seeds the learner, the envs, the initial distribution and the evaluations.
        out: Run directory; None keeps nothing on disk. It must not exist unless ``resume``.
        preset: A preset name (``"default"``, ``"small"``, ``"paper"``) or a :class:`Preset`.
        n_envs: Overrides the preset's number of parallel envs.
        vec: The vector env: ``"batch"`` (the Morph envs stepped as one batch,
            :class:`gym_morph.vector.sb3.MorphVecEnv`), ``"dummy"``, ``"subproc"``, or
            ``"auto"``: ``batch`` where it can run the env, else ``dummy`` (see
            :func:`codesign.envs.resolve_vec`; ``config.json`` records the one used). All give
            the same run, at different speeds; ``"warp"`` (``batch`` on MuJoCo Warp, float32)
            gives a run of the same method whose physics agrees to float32's precision.
        resume: Continue the run in ``out`` from its checkpoint, to the same total budget; its
            settings come from its ``config.json``.
        checkpoint_every: Steps between checkpoints (default: a tenth of the budget).
        eval_envs: Evaluation envs stepped in lockstep for pruning, histograms and the score.
        callbacks: Builds more SB3 callbacks (a progress bar, say) from the design callback.
        command: The command line to record in config.json.
        torch_threads: Sets ``torch.set_num_threads`` for this process (None leaves it); see
            :data:`codesign.envs.TORCH_THREADS`.
        env_kwargs: Keywords of every env of the run (training, pruning, histograms, the final
            score), such as ``{"healthy_reward": 0.5}``; recorded in ``config.json``. A resumed
            run keeps its own (None), and refuses others.
        start_from: A run directory whose checkpoint the learner starts from (its policy,
            optimizer state and observation statistics; the design distribution starts anew),
            or ``"universal"``: the policy shipped for ``env_id`` (:mod:`codesign.policies`).
            Its learner settings must be the run's. None: a new learner.
        **overrides: Any :class:`Preset` field (``schedule={"warmup": 0.2}``, ``prune_designs=20``;
            ``design_learning="null"``, or any registered design learner's name).

    Returns:
        The result; also written to ``out/final.json``.

    Raises:
        ValueError: On a bad id, an env without the design API, env keywords the env refuses,
            bad settings, a budget too small for the schedule, an existing run directory
            without ``resume``, or a run directory that cannot be resumed, before training.
    """
    setup = prepare(
        env_id, total_timesteps, seed=seed, out=out, preset=preset, n_envs=n_envs, vec=vec,
        resume=resume, checkpoint_every=checkpoint_every, eval_envs=eval_envs,
        env_kwargs=env_kwargs, start_from=start_from, **overrides,
    )  # fmt: skip
    return lifecycle.run(setup, command, callbacks=callbacks, torch_threads=torch_threads)


def prepare(
    env_id: str,
    total_timesteps: int,
    *,
    seed: int = 0,
    out: str | None = None,
    preset: str | Preset = DEFAULT_PRESET,
    n_envs: int | None = None,
    vec: str = DEFAULT_VEC,
    resume: bool = False,
    checkpoint_every: int | None = None,
    eval_envs: int = EVAL_ENVS,
    env_kwargs: Mapping[str, Any] | None = None,
    start_from: str | None = None,
    **overrides: Any,
) -> lifecycle.Setup:
    """:func:`train`'s checks, all of them, and nothing run or written: the
    :class:`~codesign.lifecycle.Setup` that :func:`codesign.lifecycle.run` runs (the CLI refuses
    bad input with it before any work, and lets an error of the run itself keep its traceback).

    Raises:
        ValueError: As :func:`train`, before training.
    """
    if start_from is not None and resume:
        raise ValueError(
            "a resumed run continues from its own checkpoint; drop --start-from (start_from)"
        )
    init = None if start_from is None else policies.resolve(start_from, env_id)
    return lifecycle.resolve(
        env_id, total_timesteps, seed=seed, out=out, preset=preset,
        overrides={**overrides, "n_envs": n_envs}, vec=vec, resume=resume,
        checkpoint_every=checkpoint_every, eval_envs=eval_envs, env_kwargs=env_kwargs,
        init=init,
    )  # fmt: skip
