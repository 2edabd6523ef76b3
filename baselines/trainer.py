"""The fixed-design trainer: PPO on one body for a step budget, scored by the co-design protocol.

It imports everything that must match co-design (presets, policy setup, observation scaling,
evaluation protocol) from ``codesign``, so a baseline differs from the method only in how the
body is chosen.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np
import torch
from stable_baselines3.common.logger import configure

from codesign.envs import check_design_env, make_vec_env
from codesign.presets import Preset, get_preset
from codesign.runner import FINAL_KEYS, build_ppo, evaluate_design, versions, write_json_atomic


def train_fixed_design(
    env_id: str,
    design: Any,
    total_timesteps: int,
    seed: int = 0,
    out: str | None = None,
    preset: str | Preset = "default",
    method: str = "default",
    n_envs: int | None = None,
    eval_envs: int = 4,
    torch_threads: int | None = 1,
    extra: dict[str, Any] | None = None,
    **overrides: Any,
) -> dict[str, Any]:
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
        torch_threads: ``torch.set_num_threads`` for this process (None leaves it).
        extra: More keys for the record (a trial id, the normalized design, ...).
        **overrides: :class:`~codesign.presets.Preset` fields.

    Returns:
        The record, with the keys of co-design's ``final.json`` (and ``extra``).
    """
    start = time.perf_counter()
    space = check_design_env(env_id)
    x = space.default.copy() if design is None else space.validate(design)
    settings = get_preset(preset) if isinstance(preset, str) else preset
    if n_envs is not None:
        overrides["n_envs"] = n_envs
    settings = settings.replace(**overrides)
    settings.validate()
    if total_timesteps < settings.rollout_size:
        raise ValueError(
            f"total_timesteps={total_timesteps} is less than one PPO rollout "
            f"({settings.rollout_size} steps)"
        )
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    venv = make_vec_env(env_id, settings.n_envs, seed=seed)
    try:
        venv.env_method("set_design", x)  # takes effect at learn()'s first reset
        model = build_ppo(venv, settings, space.dim, seed)
        if out is not None:
            os.makedirs(out, exist_ok=True)
            write_json_atomic(
                os.path.join(out, "config.json"),
                {
                    "env_id": env_id,
                    "method": method,
                    "design": space.as_dict(x),
                    "total_timesteps": int(total_timesteps),
                    "seed": seed,
                    "preset": settings.to_dict(),
                    "versions": versions(),
                },
            )
            model.set_logger(configure(out, ["csv"]))
        model.learn(int(total_timesteps))
        returns, lengths = evaluate_design(
            model, env_id, x, settings.eval_episodes, eval_envs, seed + 2
        )
    finally:
        venv.close()
    record: dict[str, Any] = {
        "env_id": env_id,
        "method": method,
        "seed": seed,
        "design": space.as_dict(x),
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "eval_episodes": settings.eval_episodes,
        "timesteps_train": int(model.num_timesteps),
        "timesteps_eval": int(lengths.sum()),
        "wall_time_s": time.perf_counter() - start,
    }
    assert tuple(record) == FINAL_KEYS
    record.update(extra or {})
    if out is not None:
        write_json_atomic(os.path.join(out, "final.json"), record)
    return record
