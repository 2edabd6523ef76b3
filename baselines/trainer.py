"""The fixed-design trainer: PPO on one body for a step budget, scored by the co-design protocol.

It imports everything that must match co-design (settings resolution, policy setup, observation
scaling, evaluation protocol, run-directory format, result record) from ``codesign``, so a
baseline differs from the method only in how the body is chosen.
"""

from __future__ import annotations

import time
from typing import Any

import torch
from stable_baselines3.common.logger import configure

from codesign.envs import (
    DEFAULT_VEC,
    TORCH_THREADS,
    check_design_env,
    make_vec_env,
    resolve_vec,
)
from codesign.evaluation import EVAL_ENVS, FINAL_EVAL_SEED_OFFSET, final_scores
from codesign.presets import DEFAULT_PRESET, Preset, resolve_settings
from codesign.rundir import RunDir, RunResult, make_config
from codesign.training import build_ppo


def train_fixed_design(
    env_id: str,
    design: Any,
    total_timesteps: int,
    seed: int = 0,
    out: str | None = None,
    preset: str | Preset = DEFAULT_PRESET,
    method: str = "default",
    n_envs: int | None = None,
    eval_envs: int = EVAL_ENVS,
    vec: str = DEFAULT_VEC,
    torch_threads: int | None = TORCH_THREADS,
    extra: dict[str, Any] | None = None,
    **overrides: Any,
) -> RunResult:
    """Train PPO on ``design`` for ``total_timesteps`` steps and evaluate the final policy.

    Args:
        env_id: An env with the gym_morph design API.
        design: The body (array or dict name -> value, physical units); None is the default.
        total_timesteps: PPO training steps.
        seed: Seeds PPO, the envs and the evaluation.
        out: Trial directory (``config.json``, ``progress.csv``, ``final.json``); None: nothing.
        preset: Preset name or :class:`~codesign.presets.Preset` (the method's, by default).
        method: What to write as ``method`` in the record (``default``, ``random``, ...).
        n_envs: Overrides the preset's number of envs.
        eval_envs: Evaluation envs stepped together.
        vec: The training vector env, as co-design's (:func:`codesign.envs.resolve_vec`).
        torch_threads: ``torch.set_num_threads`` for this process (None leaves it).
        extra: More keys for the record (a trial id, the normalized design, ...).
        **overrides: :class:`~codesign.presets.Preset` fields.

    Returns:
        The result, also written to ``out/final.json`` (the keys of every ``final.json``, then
        ``extra``).
    """
    start = time.perf_counter()
    space = check_design_env(env_id)
    x = space.default.copy() if design is None else space.validate(design)
    vec = resolve_vec(env_id, vec)
    settings = resolve_settings(preset, n_envs=n_envs, **overrides)
    if total_timesteps < settings.rollout_size:
        raise ValueError(
            f"total_timesteps={total_timesteps} is less than one PPO rollout "
            f"({settings.rollout_size} steps)"
        )
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    run = RunDir(out) if out is not None else None
    venv = make_vec_env(env_id, settings.n_envs, vec=vec, seed=seed)
    try:
        venv.env_method("set_design", x)  # takes effect at learn()'s first reset
        model = build_ppo(venv, settings, space.dim, seed)
        venv = model.get_env()
        if run is not None:
            config = make_config(
                env_id,
                method,
                seed,
                total_timesteps,
                settings,
                space,
                design=space.as_dict(x),
                vec=vec,
            )
            run.create(config, exist_ok=True)  # a sweep reruns a trial killed midway
            model.set_logger(configure(run.path, ["csv"]))
        model.learn(int(total_timesteps))
        scores = final_scores(model, env_id, x, settings, eval_envs, seed + FINAL_EVAL_SEED_OFFSET)
    finally:
        venv.close()
    result = RunResult(
        env_id=env_id,
        method=method,
        seed=seed,
        design=space.as_dict(x),
        return_mean=scores["return_mean"],
        return_std=scores["return_std"],
        eval_episodes=settings.eval_episodes,
        timesteps_train=int(model.num_timesteps),
        timesteps_eval=scores["timesteps_eval"],
        wall_time_s=time.perf_counter() - start,
        stochastic_return_mean=scores["stochastic_return_mean"],
        stochastic_return_std=scores["stochastic_return_std"],
        extra=dict(extra or {}),
        run_dir=out,
    )
    if run is not None:
        run.write_final(result)
    return result
