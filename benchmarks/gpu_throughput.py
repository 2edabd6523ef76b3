"""GPU throughput: the MuJoCo Warp engine (``engine="warp"``) on batches of thousands of bodies.

Two measurements, each in one process, medians over repeats:

- ``envs``: for every robot and batch size (``--sizes``, 1,024 to 16,384 by default), a batch of
  different bodies (a new uniform random design every episode, random actions):
  - physics steps/s of the device alone (the captured graph of an env step's ``mj_step`` calls,
    synchronized, no host copies): the figure the 1M physics steps/s target is about;
  - env steps/s of the whole ``MorphVecEnv.step`` (host copies, the robot's batched step in
    numpy, resets with each env's own sampler);
  - and, up to ``--anchor-max`` envs, the anchor: the ``mujoco`` engine on every CPU core of the
    same machine, interleaved with the warp engine, and the ratio of their env steps/s.
- ``training``: co-design training steps/s end to end (the callback with a design update per
  ``design_batch`` episodes) of PPO on ``--train-envs`` warp envs, torch on ``--torch-device``,
  with a learner shaped for thousands of envs (``--n-steps`` per env per rollout, minibatches of
  ``--batch-size``, ``--n-epochs``), and the time a 1e8-step run would take at that rate.

Without a GPU it runs on Warp's CPU device (``--device cpu``) as a check that it works, with
small sizes: its figures are not the engine's.

Usage::

    python benchmarks/gpu_throughput.py [--device cuda] [--robots Hopper Walker Ant]
        [--sizes 1024 4096 16384] [--steps 50] [--repeats 3] [--anchor-max 4096]
        [--parts envs training] [--train-envs 4096] [--train-iterations 3]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from functools import partial

import gymnasium as gym
import mujoco
import numpy as np
import torch
from vec_throughput import codesign_model, interleaved, median_ratio

import gym_morph
from codesign.presets import get_preset
from gym_morph import UniformDesignSampler
from gym_morph.vector import default_threads
from gym_morph.vector.sb3 import MorphVecEnv

ROBOTS = ("Hopper", "Walker", "Ant")


def _venv(env_id: str, n: int, engine: str, device: str | None, seed: int) -> MorphVecEnv:
    kwargs = {"device": device} if engine == "warp" else {}
    venv = MorphVecEnv(env_id, n, seed=seed, engine=engine, **kwargs)
    space = venv.get_attr("design_space", [0])[0]
    venv.env_method("set_design_sampler", UniformDesignSampler(space))
    venv.reset()
    return venv


def _env_rate(venv: MorphVecEnv, actions: np.ndarray, rep: int = 0) -> float:
    t = time.perf_counter()
    for action in actions:
        venv.step(action)
    return actions.shape[0] * venv.num_envs / (time.perf_counter() - t)


def _physics_rate(venv: MorphVecEnv, steps: int) -> float:
    """Physics steps/s of the device alone: the env step's physics, captured, ``steps`` times."""
    import warp as wp

    physics = venv._batch.physics
    with wp.ScopedDevice(physics.device):
        wp.synchronize()
        t = time.perf_counter()
        for _ in range(steps):
            physics.launch()
        wp.synchronize()
        elapsed = time.perf_counter() - t
    return steps * physics._frame_skip * venv.num_envs / elapsed


def bench_envs(robot: str, n: int, device: str | None, steps: int, repeats: int, anchor: bool,
               seed: int) -> tuple[dict[str, list[float]], float]:  # fmt: skip
    env_id = f"Morph{robot}-v0"
    venvs = {"warp": _venv(env_id, n, "warp", device, seed)}
    if anchor:
        venvs["mujoco"] = _venv(env_id, n, "mujoco", None, seed)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, (steps, n, venvs["warp"].action_space.shape[0]))
    for venv in venvs.values():  # compiles Warp's kernels and captures the step's graph
        _env_rate(venv, actions[:3])
    rates = interleaved({name: partial(_env_rate, v, actions) for name, v in venvs.items()},
                        repeats)  # fmt: skip
    physics = statistics.median(_physics_rate(venvs["warp"], steps) for _ in range(repeats))
    for venv in venvs.values():
        venv.close()
    return rates, physics


def bench_training(env_id: str, args: argparse.Namespace) -> tuple[float, int]:
    n = args.train_envs
    preset = get_preset(args.preset).replace(
        n_envs=n, n_steps=args.n_steps, batch_size=args.batch_size, n_epochs=args.n_epochs
    )
    rollout = n * args.n_steps
    venv = MorphVecEnv(env_id, n, engine="warp", device=args.device)
    total = rollout * (args.train_iterations + 1)
    model, callback = codesign_model(env_id, venv, preset, total, args.seed, args.torch_device)
    model.learn(rollout, callback=callback, reset_num_timesteps=False)  # compiles, warms up
    before, t = model.num_timesteps, time.perf_counter()
    model.learn(rollout * args.train_iterations, callback=callback, reset_num_timesteps=False)
    rate = (model.num_timesteps - before) / (time.perf_counter() - t)
    venv.close()
    return rate, rollout


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--parts", nargs="+", default=["envs", "training"],
                        choices=["envs", "training"])  # fmt: skip
    parser.add_argument("--device", default=None, help="Warp's; default: a GPU where there is one")
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    parser.add_argument("--sizes", nargs="+", type=int, default=[1024, 4096, 16384])
    parser.add_argument("--steps", type=int, default=50, help="vector steps per repeat")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--anchor-max", type=int, default=4096,
                        help="largest batch also run on the mujoco engine (CPU)")  # fmt: skip
    parser.add_argument("--env", default="MorphHopper-v0", help="the training part's env")
    parser.add_argument("--preset", default="default")
    parser.add_argument("--train-envs", type=int, default=4096)
    parser.add_argument("--n-steps", type=int, default=32)
    parser.add_argument("--batch-size", type=int, default=32768)
    parser.add_argument("--n-epochs", type=int, default=5)
    parser.add_argument("--train-iterations", type=int, default=3)
    parser.add_argument("--torch-device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING  # no line per kernel module loaded
    device = wp.get_preferred_device() if args.device is None else wp.get_device(args.device)
    print(
        f"gym-morph {gym_morph.__version__}, gymnasium {gym.__version__}, mujoco "
        f"{mujoco.__version__}, warp {wp.config.version}, torch {torch.__version__}, python "
        f"{platform.python_version()}; Warp device {device.alias} ({device.name}); "
        f"{default_threads(1 << 16)} CPUs; medians of {args.repeats}"
    )
    if "envs" in args.parts:
        print(f"\ndifferent bodies, random actions, a new design every episode, {args.steps} "
              "vector steps per repeat; anchor: the mujoco engine on every CPU core")  # fmt: skip
        print("| robot | envs | physics steps/s (device) | env steps/s (warp) | "
              "env steps/s (mujoco) | ratio |")  # fmt: skip
        print("|---|---|---|---|---|---|")
        for robot in args.robots:
            for n in args.sizes:
                anchor = n <= args.anchor_max
                r, physics = bench_envs(robot, n, args.device, args.steps, args.repeats, anchor,
                                        args.seed)  # fmt: skip
                warp = statistics.median(r["warp"])
                base = f"{statistics.median(r['mujoco']):,.0f}" if anchor else "-"
                ratio = f"{median_ratio(r, 'warp', 'mujoco'):.2f}" if anchor else "-"
                print(f"| {robot} | {n:,} | {physics:,.0f} | {warp:,.0f} | {base} | {ratio} |",
                      flush=True)  # fmt: skip
    if "training" in args.parts:
        rate, rollout = bench_training(args.env, args)
        print(
            f"\nco-design training, {args.env}, {args.train_envs:,} warp envs, PPO rollouts of "
            f"{rollout:,} steps, minibatches of {args.batch_size:,}, {args.n_epochs} epochs, "
            f"torch on {args.torch_device}: {rate:,.0f} training steps/s; a 1e8-step run: "
            f"{1e8 / rate / 3600:.2f} h"
        )


if __name__ == "__main__":
    main()
