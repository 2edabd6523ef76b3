"""``codesign.train``: a whole co-design run, with its run directory, checkpoints and final score.

A run directory holds plain files::

    config.json            every setting, package versions, seed, command line
    progress.csv           SB3's log (rollout/, train/, design/ keys); TensorBoard files in tb/
    design_history.jsonl   the distribution after every update, pruning and phase change
    histograms.jsonl       reward-histogram samples (designs and their episode returns)
    checkpoint/            the latest checkpoint, replaced atomically
    final.json             final design (named, physical units), evaluation return, steps used
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import stable_baselines3
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.callbacks import BaseCallback, CallbackList
from stable_baselines3.common.logger import configure

import gym_morph
from codesign.callback import CoDesignCallback
from codesign.distribution import DesignDistribution
from codesign.envs import DesignVecNormalize, check_design_env, make_env, make_vec_env
from codesign.evaluation import EpisodeRunner, policy_actor
from codesign.presets import EVAL_DETERMINISTIC, Preset, get_preset

CHECKPOINT = "checkpoint"
#: Keys of final.json that other tools (baselines, compare, notebooks) read.
FINAL_KEYS = (
    "env_id",
    "method",
    "seed",
    "design",
    "return_mean",
    "return_std",
    "eval_episodes",
    "timesteps_train",
    "timesteps_eval",
    "wall_time_s",
)


@dataclass
class CoDesignResult:
    """What a finished run found; ``to_dict()`` is ``final.json``."""

    env_id: str
    method: str
    seed: int
    design: dict[str, float]
    return_mean: float
    return_std: float
    eval_episodes: int
    timesteps_train: int
    timesteps_eval: int
    wall_time_s: float
    run_dir: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """The ``final.json`` record."""
        return {key: getattr(self, key) for key in FINAL_KEYS}


def write_json_atomic(path: str, data: Any) -> None:
    """Write JSON so that a crash leaves either the old file or the new one, never half."""
    tmp = f"{path}.tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=2)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def versions() -> dict[str, str]:
    """Versions of everything that changes results (MuJoCo's numerics differ across versions)."""
    return {
        "gym_morph": gym_morph.__version__,
        "gymnasium": gym.__version__,
        "mujoco": mujoco.__version__,
        "stable_baselines3": stable_baselines3.__version__,
        "torch": torch.__version__,
        "numpy": np.__version__,
        "python": platform.python_version(),
    }


class _Checkpointer(BaseCallback):
    """Writes a checkpoint every ``every`` steps, between PPO iterations."""

    def __init__(self, save: Any, every: int) -> None:
        super().__init__()
        self.save = save
        self.every = every
        self.next = None

    def _on_training_start(self) -> None:
        self.next = (self.num_timesteps // self.every + 1) * self.every
        self.iteration_start = self.num_timesteps

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self.iteration_start = self.num_timesteps
        if self.num_timesteps >= self.next:
            self.save()
            self.next = (self.num_timesteps // self.every + 1) * self.every


def train(
    env_id: str,
    total_timesteps: int,
    seed: int = 0,
    out: str | None = None,
    preset: str | Preset = "default",
    n_envs: int | None = None,
    vec: str = "dummy",
    resume: bool = False,
    checkpoint_every: int | None = None,
    eval_envs: int = 4,
    callbacks: Callable[[CoDesignCallback], list[BaseCallback]] | None = None,
    command: list[str] | None = None,
    torch_threads: int | None = 1,
    **overrides: Any,
) -> CoDesignResult:
    """Run co-design on ``env_id`` for ``total_timesteps`` training steps.

    Args:
        env_id: A Gymnasium id of an env with the gym_morph design API.
        total_timesteps: Training budget T (evaluation steps are counted apart).
        seed: Seeds PPO, the envs, the initial distribution and the evaluations.
        out: Run directory; None keeps nothing on disk. It must not exist unless ``resume``.
        preset: A preset name (``"default"``, ``"paper"``) or a :class:`Preset`.
        n_envs: Overrides the preset's number of parallel envs.
        vec: ``"dummy"`` or ``"subproc"``.
        resume: Continue the run in ``out`` from its checkpoint, to the same total budget.
        checkpoint_every: Steps between checkpoints (default: a tenth of the budget).
        eval_envs: Evaluation envs stepped in lockstep for pruning, histograms and the score.
        callbacks: Builds more SB3 callbacks (a progress bar, say) from the co-design callback.
        command: The command line to record in config.json.
        torch_threads: Sets ``torch.set_num_threads`` for this process (None leaves it). The
            networks are small: one thread is faster than several that fight the envs for the
            cores.
        **overrides: Any :class:`Preset` field (``schedule={"warmup": 0.2}``, ``prune_designs=20``).

    Returns:
        The result; also written to ``out/final.json``.

    Raises:
        ValueError: On a bad id, an env without the design API, bad settings, a budget too small
            for the schedule, or an existing run directory without ``resume``, before training.
    """
    start = time.perf_counter()
    if resume:
        if out is None or not os.path.exists(os.path.join(out, "config.json")):
            raise ValueError(
                f"--resume needs an existing run directory with config.json; got {out!r}"
            )
        config = _read_json(os.path.join(out, "config.json"))
        if config["env_id"] != env_id or int(config["total_timesteps"]) != int(total_timesteps):
            raise ValueError(
                f"{out} is a run of {config['env_id']} for {config['total_timesteps']} steps; "
                f"resume it with the same env id and --timesteps"
            )
        if os.path.exists(os.path.join(out, "final.json")):
            raise ValueError(f"{out} has already finished (final.json exists)")
        settings = get_preset("default").replace(**_preset_fields(config["preset"]))
        seed, vec = int(config["seed"]), config["vec"]
        checkpoint_every = int(config["checkpoint_every"])
        eval_envs = int(config["eval_envs"])
        start -= float(config.get("wall_time_before_s", 0.0))
    else:
        settings = get_preset(preset) if isinstance(preset, str) else preset
        if n_envs is not None:
            overrides["n_envs"] = n_envs
        settings = settings.replace(**overrides)
    space = check_design_env(env_id)
    total_timesteps = int(total_timesteps)
    if total_timesteps <= 0:
        raise ValueError(f"total_timesteps={total_timesteps} must be positive")
    settings.validate()
    settings.schedule.validate(total_timesteps, settings.rollout_size)
    if vec not in ("dummy", "subproc"):
        raise ValueError(f"vec={vec!r} must be 'dummy' or 'subproc'")
    if eval_envs < 1:
        raise ValueError(f"eval_envs={eval_envs} must be >= 1")
    checkpoint_every = int(checkpoint_every or max(settings.rollout_size, total_timesteps // 10))
    if checkpoint_every <= 0:
        raise ValueError(f"checkpoint_every={checkpoint_every} must be positive")
    if out is not None and not resume and os.path.exists(out):
        raise ValueError(
            f"run directory {out} already exists; choose another --out, or pass --resume "
            "to continue it"
        )
    config = {
        "env_id": env_id,
        "method": "codesign",
        "total_timesteps": total_timesteps,
        "seed": seed,
        "vec": vec,
        "checkpoint_every": checkpoint_every,
        "eval_envs": eval_envs,
        "preset": settings.to_dict(),
        "design_space": {
            "names": list(space.names),
            "default": space.default.tolist(),
            "low": space.low.tolist(),
            "high": space.high.tolist(),
        },
        "versions": versions(),
        "command": command if command is not None else sys.argv,
    }

    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    rng = np.random.default_rng(seed)
    distribution = DesignDistribution(space.dim, settings.n_components, rng=rng, init=settings.init)
    venv = make_vec_env(env_id, settings.n_envs, vec=vec, seed=seed)
    make_eval = partial(make_env, env_id)
    codesign = CoDesignCallback(
        distribution,
        space,
        total_timesteps,
        make_eval,
        schedule=settings.schedule,
        design_optim=settings.design_optim,
        prune_designs=settings.prune_designs,
        histogram_every=settings.histogram_every,
        histogram_designs=settings.histogram_designs,
        eval_envs=eval_envs,
        run_dir=out,
        seed=seed + 1,
    )
    checkpoint_dir = os.path.join(out, CHECKPOINT) if out else None
    try:
        if resume and checkpoint_dir and os.path.exists(checkpoint_dir):
            venv = DesignVecNormalize.load(os.path.join(checkpoint_dir, "vecnormalize.pkl"), venv)
            model = PPO.load(os.path.join(checkpoint_dir, "model.zip"), env=venv, device="cpu")
            state = _read_json(os.path.join(checkpoint_dir, "state.json"))
            codesign.load_state_dict(state["callback"])
            model.num_timesteps = int(state["num_timesteps"])
            torch.set_rng_state(torch.load(os.path.join(checkpoint_dir, "torch_rng.pt")))
        else:
            model = build_ppo(venv, settings, space.dim, seed)
            venv = model.get_env()
        if out is not None:
            # The run directory appears only once everything is built, so that a setup error
            # leaves nothing behind to refuse the next attempt.
            if resume:
                _keep_progress(out)
            else:
                os.makedirs(out)
                write_json_atomic(os.path.join(out, "config.json"), config)
            model.set_logger(configure(out, ["csv", "tensorboard"]))
        codesign.install(venv)

        def save() -> None:
            if checkpoint_dir is not None:
                _save_checkpoint(checkpoint_dir, model, codesign, time.perf_counter() - start)

        checkpointer = _Checkpointer(save, checkpoint_every)
        all_callbacks: list[BaseCallback] = [codesign, checkpointer]
        all_callbacks += callbacks(codesign) if callbacks is not None else []
        remaining = total_timesteps - model.num_timesteps
        try:
            if remaining > 0:
                model.learn(
                    remaining,
                    callback=CallbackList(all_callbacks),
                    reset_num_timesteps=not resume,
                )
        except KeyboardInterrupt:
            # Ctrl-C: keep what was learnt. The policy and the distribution are those of the
            # start of the interrupted rollout, whose steps are dropped with it; counting from
            # there, a resumed run ends on the same total as an uninterrupted one.
            model.num_timesteps = checkpointer.iteration_start
            save()
            raise
        save()
        design = codesign.final_design()
        returns, lengths = evaluate_design(
            model, env_id, design, settings.eval_episodes, eval_envs, seed + 2
        )
        result = CoDesignResult(
            env_id=env_id,
            method="codesign",
            seed=seed,
            design=space.as_dict(design),
            return_mean=float(np.mean(returns)),
            return_std=float(np.std(returns)),
            eval_episodes=settings.eval_episodes,
            timesteps_train=int(model.num_timesteps),
            timesteps_eval=int(codesign.eval_timesteps + lengths.sum()),
            wall_time_s=time.perf_counter() - start,
            run_dir=out,
        )
        if out is not None:
            write_json_atomic(os.path.join(out, "final.json"), result.to_dict())
        return result
    finally:
        venv.close()


def build_ppo(venv, settings: Preset, design_dim: int, seed: int) -> PPO:
    """PPO with the preset's hyperparameters, on ``venv`` wrapped in design-aware normalization.

    The one place where the policy architecture and the observation scaling are set up: the
    co-design runner and the baselines' fixed-design trainer both build their models here.
    """
    venv = DesignVecNormalize(
        venv,
        design_dim=design_dim,
        norm_obs=True,
        norm_reward=settings.norm_reward,
        clip_obs=settings.clip_obs,
        gamma=settings.gamma,
    )
    return PPO("MlpPolicy", venv, seed=seed, device="cpu", verbose=0, **settings.ppo_kwargs())


def evaluate_design(
    model: PPO,
    env_id: str,
    design: np.ndarray,
    episodes: int,
    n_envs: int = 4,
    seed: int = 0,
    deterministic: bool = EVAL_DETERMINISTIC,
) -> tuple[np.ndarray, np.ndarray]:
    """The evaluation protocol: ``episodes`` episodes of ``design`` under ``model``'s policy.

    Returns the undiscounted returns and the lengths of the episodes.
    """
    runner = EpisodeRunner(partial(make_env, env_id), n_envs)
    try:
        return runner.run(
            [design] * episodes, policy_actor(model, deterministic), np.random.default_rng(seed)
        )
    finally:
        runner.close()


def evaluate(
    run_dir: str, episodes: int = 100, seed: int = 0, deterministic: bool = EVAL_DETERMINISTIC
) -> dict[str, Any]:
    """Re-evaluate a finished run's final design and policy over ``episodes`` episodes."""
    final = _read_json(os.path.join(run_dir, "final.json"))
    checkpoint_dir = os.path.join(run_dir, CHECKPOINT)
    if episodes < 1:
        raise ValueError(f"episodes={episodes} must be >= 1")
    venv = DesignVecNormalize.load(
        os.path.join(checkpoint_dir, "vecnormalize.pkl"), make_vec_env(final["env_id"], 1)
    )
    try:
        model = PPO.load(os.path.join(checkpoint_dir, "model.zip"), env=venv, device="cpu")
        space = check_design_env(final["env_id"])
        design = space.validate(final["design"])
        returns, lengths = evaluate_design(
            model, final["env_id"], design, episodes, seed=seed, deterministic=deterministic
        )
    finally:
        venv.close()
    return {
        "env_id": final["env_id"],
        "design": final["design"],
        "episodes": episodes,
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "timesteps_eval": int(lengths.sum()),
    }


def _save_checkpoint(path: str, model: PPO, codesign: CoDesignCallback, wall_time_s: float) -> None:
    # Build the new checkpoint beside the old one, then swap: a crash at any point leaves a
    # complete checkpoint behind.
    tmp, old = f"{path}.tmp", f"{path}.old"
    shutil.rmtree(tmp, ignore_errors=True)
    os.makedirs(tmp)
    model.save(os.path.join(tmp, "model.zip"))
    vec_normalize = model.get_vec_normalize_env()
    if vec_normalize is not None:
        vec_normalize.save(os.path.join(tmp, "vecnormalize.pkl"))
    torch.save(torch.get_rng_state(), os.path.join(tmp, "torch_rng.pt"))
    write_json_atomic(
        os.path.join(tmp, "state.json"),
        {
            "num_timesteps": int(model.num_timesteps),
            "callback": codesign.state_dict(),
            "wall_time_s": wall_time_s,
        },
    )
    if os.path.exists(path):
        os.replace(path, old)
    os.replace(tmp, path)
    shutil.rmtree(old, ignore_errors=True)
    run_dir = os.path.dirname(path)
    config_path = os.path.join(run_dir, "config.json")
    config = _read_json(config_path)
    config["wall_time_before_s"] = wall_time_s
    write_json_atomic(config_path, config)


def _keep_progress(run_dir: str) -> None:
    # SB3's CSV logger truncates progress.csv; keep the part before a resume beside it, as
    # progress.0.csv, progress.1.csv, ... (read_progress joins them in order).
    path = os.path.join(run_dir, "progress.csv")
    if os.path.exists(path) and os.path.getsize(path) > 0:
        k = 0
        while os.path.exists(os.path.join(run_dir, f"progress.{k}.csv")):
            k += 1
        os.replace(path, os.path.join(run_dir, f"progress.{k}.csv"))


def read_progress(run_dir: str) -> list[dict[str, str]]:
    """The rows of a run's ``progress.csv``, with the parts written before resumes first."""
    import csv

    names = sorted(
        (f for f in os.listdir(run_dir) if f.startswith("progress.") and f[9:-4].isdigit()),
        key=lambda f: int(f[9:-4]),
    )
    rows: list[dict[str, str]] = []
    for name in names + ["progress.csv"]:
        path = os.path.join(run_dir, name)
        if os.path.exists(path):
            with open(path, newline="", encoding="utf-8") as f:
                rows.extend(csv.DictReader(f))
    return rows


def _read_json(path: str) -> Any:
    with open(path, encoding="utf-8") as f:
        return json.load(f)


def _preset_fields(saved: dict[str, Any]) -> dict[str, Any]:
    fields = dict(saved)
    fields["schedule"] = {**fields["schedule"], "prune_at": tuple(fields["schedule"]["prune_at"])}
    fields["design_optim"] = {
        **fields["design_optim"],
        "betas": tuple(fields["design_optim"]["betas"]),
    }
    for key in ("adam_betas", "net_arch"):
        fields[key] = tuple(fields[key])
    return fields
