"""A finished run scored again from its saved policy: ``codesign eval``.

:func:`evaluate` re-scores a run's final design and policy on any number of episodes;
:func:`rewrite_final` re-makes a lost or damaged ``final.json`` from the run's checkpoint by the
run's own protocol (its settings, seeds and final body), so that the finished work of a run is
never lost to a damaged record.
"""

from __future__ import annotations

import os
import time
from typing import Any

import numpy as np

from codesign.callback import DesignCallback
from codesign.checkpoint import (
    checkpoint_state,
    load_final_policy,
    load_policy,
    restore_torch_rng,
)
from codesign.config import versions_differ
from codesign.design_learner import get_design_learner
from codesign.envs import check_design_env
from codesign.evaluation import (
    DESIGN_EVAL_SEED_OFFSET,
    EVAL_DETERMINISTIC,
    EVAL_ENVS,
    EVAL_EPISODES,
    EvalEnv,
    evaluate_design,
    protocol_scores,
)
from codesign.presets import resolve_settings
from codesign.record import RunResult, make_result
from codesign.rundir import FINAL, RunDir, RunDirError


def evaluate(
    run_dir: str,
    episodes: int = EVAL_EPISODES,
    seed: int = 0,
    deterministic: bool = EVAL_DETERMINISTIC,
) -> dict[str, Any]:
    """Re-evaluate a finished run's final design and policy over ``episodes`` episodes.

    The env is made with the run's recorded ``env_kwargs``.

    Raises:
        RunDirError: If ``run_dir`` is not a finished run with a policy (the message says why).
    """
    if episodes < 1:
        raise ValueError(f"episodes={episodes} must be >= 1")
    final, design, model, normalizer = load_final_policy(run_dir)
    returns, lengths = evaluate_design(
        model,
        final.env_id,
        design,
        episodes,
        seed=seed,
        deterministic=deterministic,
        normalizer=normalizer,
        env_kwargs=RunDir(run_dir).env_kwargs(),
    )
    differ = versions_differ(RunDir(run_dir).versions())
    return {
        "env_id": final.env_id,
        "design": final.design,
        # The packages the run was made with at other versions than the lock's: its policy
        # may score differently here (docs/rundirs.md, 'Reproduce a record exactly').
        "versions_differ": None if differ is None else {k: list(v) for k, v in differ.items()},
        "episodes": episodes,
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "timesteps_eval": int(lengths.sum()),
    }


def rewrite_final(run_dir: str) -> RunResult:
    """Re-make ``final.json`` of a run whose training ended, from its checkpoint.

    The final body is the one the run would have scored (co-design: the mode of the mixture in
    the checkpoint; a fixed-design run: its design), scored by the run's protocol on the run's
    own seeds, so the record is the one the run wrote, up to its wall time (the time of this
    re-scoring is added). A damaged ``final.json`` is kept beside it as ``final.json.damaged``.

    Raises:
        RunDirError: If the run has no checkpoint, or its training had not ended (resume it).
    """
    run = RunDir(run_dir)
    config = run.config()
    if not run.has_checkpoint:
        raise RunDirError(f"{run.path} keeps no checkpoint to re-make {FINAL} from; run it again")
    state = checkpoint_state(run)
    total = int(config["total_timesteps"])
    if int(state["num_timesteps"]) < total:
        raise RunDirError(
            f"{run.path} stopped at {state['num_timesteps']} of {total} steps: it did not finish "
            "training; resume it by repeating its command (codesign train: with --resume)"
        )
    start = time.perf_counter()
    env_id, method, seed = config["env_id"], config["method"], int(config["seed"])
    env_kwargs = dict(config.get("env_kwargs") or {})
    settings = resolve_settings(config["preset"])
    space = check_design_env(env_id, env_kwargs)
    if "design" not in config:  # the body was learned: its learner's final design
        entry = get_design_learner(settings.design_learning)
        designer = DesignCallback(
            entry.builder(), space, total, EvalEnv(env_id, env_kwargs), settings=settings,
            seed=seed + DESIGN_EVAL_SEED_OFFSET, run_seed=seed, prunes=entry.prunes,
        )  # fmt: skip
        designer.load_state_dict(state["callback"])
        design, eval_before = designer.final_design(), designer.eval_timesteps
        evaluation, extra = "final", {}
    else:
        design = space.validate(config["design"])
        eval_before = 0
        evaluation = config.get("eval_seeds", "final")
        extra = {"eval_seeds": evaluation}
        extra.update((k, v) for k, v in config.items() if k not in _CONFIG_KEYS)
    model, normalizer = load_policy(run)
    restore_torch_rng(run)  # the sampled-action episodes draw what the run's own did
    scores = protocol_scores(
        model, env_id, design, settings, eval_envs=int(config.get("eval_envs", EVAL_ENVS)),
        seed=seed, evaluation=evaluation, env_kwargs=env_kwargs, normalizer=normalizer,
    )  # fmt: skip
    wall = float(state.get("wall_time_s", config.get("wall_time_before_s", 0.0)))
    result = make_result(
        env_id, method=method, seed=seed, design=space.as_dict(design), scores=scores,
        eval_episodes=settings.eval_episodes, timesteps_train=int(state["num_timesteps"]),
        timesteps_eval_before=eval_before, wall_time_s=wall + time.perf_counter() - start,
        extra=extra, run_dir=run.path,
    )  # fmt: skip
    if run.is_finished:
        os.replace(run.file(FINAL), run.file(FINAL) + ".damaged")
    run.write_final(result)
    return result


#: Keys of every ``config.json`` that are not a fixed-design run's record extras.
_CONFIG_KEYS = (
    "format", "env_id", "method", "total_timesteps", "seed", "env_kwargs", "preset",
    "design_space", "versions", "command", "design", "vec", "checkpoint_every", "eval_envs",
    "wall_time_before_s", "eval_seeds", "code",
)  # fmt: skip
