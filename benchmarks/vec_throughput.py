"""Vector-env throughput: the batched MorphVecEnv against DummyVecEnv over Monitor(gym.make).

Three measurements, each in one process with its variants interleaved (rotating order, so that
a shared, noisy machine slows them alike), medians over repeats and the median of per-repeat
ratios:

- ``envs``: env steps per second of 8 envs (``--n-envs``) per robot, random actions, a new
  uniform random design every episode: DummyVecEnv over Monitor(gym.make(id)), MorphVecEnv on
  one thread, and MorphVecEnv on ``--threads`` threads (default: one per CPU); and where a
  batched vector step's time goes (the engine's physics call, the robot's batched step, the
  envs' own resets, the rest), against the time that 2x DummyVecEnv's rate allows;
- ``engines``: the physics alone (``mj_step`` with the frame skip for 8 bodies of random designs):
  a plain loop and the thread pool (both with ``mj_rnePostConstraint`` after each step, as
  Gymnasium's ``do_simulation``; the pool is MorphVecEnv's engine for the Ant),
  ``mujoco.rollout`` (a persistent ``Rollout``) and ``mujoco.batch`` (a persistent ``Batch`` on
  the envs' models, MorphVecEnv's engine for the Hopper and the Walker, which need no
  ``mj_rnePostConstraint``), with each one's largest deviation in qpos from the plain loop
  after the measured steps: the engines that MorphVecEnv could use, and why it uses the ones it
  does;
- ``training``: co-design training steps per second (the co-design callback with a design update
  per ``design_batch`` episodes, pruning, histograms and evaluation off) of PPO at a preset
  (``default``) on DummyVecEnv against the batched env, in alternating chunks; and where a
  training step's time goes: inside the vector env's ``step_wait``, inside ``mujoco.batch``'s
  physics call, and the rest (the policy, the rollout buffer, PPO's update).

Usage::

    python benchmarks/vec_throughput.py [--parts envs engines training] [--robots Hopper Walker]
        [--steps 2000] [--repeats 7] [--chunk 8192] [--train-repeats 5] [--threads N]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time
from collections.abc import Callable
from functools import partial

import gymnasium as gym
import mujoco
import numpy as np
import torch
from mujoco import batch as mj_batch
from mujoco import rollout as mj_rollout
from stable_baselines3.common.vec_env import VecEnv

import gym_morph
from codesign.callback import CoDesignCallback
from codesign.distribution import DesignDistribution
from codesign.envs import TORCH_THREADS, check_design_env, make_env, make_vec_env
from codesign.lifecycle import build_model
from codesign.presets import Schedule, get_preset
from gym_morph import UniformDesignSampler
from gym_morph.vector import default_threads
from gym_morph.vector.batched_physics import _BatchedPhysics
from gym_morph.vector.sb3 import MorphVecEnv
from gym_morph.vector.threaded_physics import _ThreadedPhysics

ROBOTS = ("Hopper", "Walker", "Ant")


def median_ratio(rates: dict[str, list[float]], name: str, base: str) -> float:
    return statistics.median(a / b for a, b in zip(rates[name], rates[base]))


def interleaved(
    variants: dict[str, Callable[[int], float]], repeats: int
) -> dict[str, list[float]]:
    """Run ``variants[name](rep)`` (each returns a rate) for every repeat, in rotating order."""
    names = list(variants)
    rates: dict[str, list[float]] = {name: [] for name in names}
    for rep in range(repeats):
        k = rep % len(names)
        for name in names[k:] + names[:k]:
            rates[name].append(variants[name](rep))
    return rates


# --------------------------------------------------------------------------------------- envs
#: The parts of a batched vector step that the envs part times.
ENV_PARTS = ("physics", "robot step", "resets")


def vec_steps_per_second(venv: VecEnv, actions: np.ndarray) -> float:
    start = time.perf_counter()
    for action in actions:
        venv.step(action)
    return actions.size / actions.shape[-1] / (time.perf_counter() - start)


def bench_envs(robot: str, n_envs: int, threads: int, steps: int, repeats: int, seed: int):
    env_id = f"Morph{robot}-v0"
    venvs: dict[str, VecEnv] = {
        "dummy": make_vec_env(env_id, n_envs, vec="dummy"),
        "batch, 1 thread": MorphVecEnv(env_id, n_envs, n_threads=1),
        f"batch, {threads} threads": MorphVecEnv(env_id, n_envs, n_threads=threads),
    }
    space = venvs["dummy"].get_attr("design_space")[0]
    rng = np.random.default_rng(seed)
    shape = (n_envs, *venvs["dummy"].action_space.shape)
    for venv in venvs.values():
        venv.env_method("set_design_sampler", UniformDesignSampler(space))
        venv.seed(seed)
        venv.reset()
        vec_steps_per_second(venv, rng.uniform(-1, 1, (50, *shape)).astype(np.float32))

    # Where a batched vector step's time goes: timers on the engine's physics call, the robot's
    # batched step and the envs' resets (the rest: the time limit, the infos, Monitor's records).
    spent = {name: dict.fromkeys(ENV_PARTS, 0.0) for name in venvs if name != "dummy"}
    for name, parts in spent.items():
        batch = venvs[name]._batch
        batch.physics.step = _timed(batch.physics.step, parts, "physics")
        batch.step_twin.step = _timed(batch.step_twin.step, parts, "robot step")
        batch.reset = _timed(batch.reset, parts, "resets")
    split: dict[str, dict[str, list[float]]] = {name: {} for name in venvs}

    def run(name: str, rep: int) -> float:
        actions = np.random.default_rng(seed + rep).uniform(-1, 1, (steps, *shape))
        for key in spent.get(name, {}):
            spent[name][key] = 0.0
        rate = vec_steps_per_second(venvs[name], actions.astype(np.float32))
        split[name].setdefault("step", []).append(1e6 * venvs[name].num_envs / rate)
        for key, seconds in spent.get(name, {}).items():
            split[name].setdefault(key, []).append(1e6 * seconds / steps)
        return rate

    rates = interleaved({name: partial(run, name) for name in venvs}, repeats)
    for venv in venvs.values():
        venv.close()
    return rates, split


# ------------------------------------------------------------------------------------ engines
def bench_engines(robot: str, n_envs: int, threads: int, steps: int, repeats: int, seed: int):
    """Physics-only steps/s of four engines on the same bodies, and their deviation in qpos."""
    env_id = f"Morph{robot}-v0"
    envs = [gym.make(env_id).unwrapped for _ in range(n_envs)]
    rng = np.random.default_rng(seed)
    for i, env in enumerate(envs):
        env.set_design(env.design_space.sample(rng))
        env.reset(seed=seed + i)
    models, datas = [e.model for e in envs], [e.data for e in envs]
    frame_skip, nq = envs[0].frame_skip, models[0].nq
    full = mujoco.mjtState.mjSTATE_INTEGRATION
    start = np.zeros((n_envs, mujoco.mj_stateSize(models[0], full)))
    for i in range(n_envs):
        mujoco.mj_getState(models[i], datas[i], start[i], full)
    actions = rng.uniform(-1, 1, (steps, n_envs, models[0].nu))

    def restart() -> None:
        for model, data, state in zip(models, datas, start):
            mujoco.mj_setState(model, data, state, full)
            mujoco.mj_forward(model, data)

    def loop() -> np.ndarray:
        for action in actions:
            for model, data, a in zip(models, datas, action):
                data.ctrl[:] = a
                mujoco.mj_step(model, data, nstep=frame_skip)
                mujoco.mj_rnePostConstraint(model, data)
        return np.stack([d.qpos.copy() for d in datas])

    pool = _ThreadedPhysics(envs, ("qpos",), threads)

    def thread_pool() -> np.ndarray:
        for action in actions:
            pool.step(action)
        return pool.arrays["qpos"].copy()

    # mujoco.rollout: from each env's physics state, the controls held for the frame skip; it
    # takes no warm start back out, so the next call starts without one.
    physics = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(models[0], physics)
    roller = mj_rollout.Rollout(nthread=threads)
    scratch = [mujoco.MjData(models[0]) for _ in range(threads)]
    out = np.zeros((n_envs, frame_skip, nstate))
    sensors = np.zeros((n_envs, frame_skip, 0))

    def rollout() -> np.ndarray:
        state = np.zeros((n_envs, nstate))
        for i in range(n_envs):
            mujoco.mj_getState(models[i], datas[i], state[i], physics)
        for action in actions:
            control = np.ascontiguousarray(np.repeat(action[:, None], frame_skip, axis=1))
            roller.rollout(
                models, scratch, state, control, skip_checks=True, nstep=frame_skip,
                state=out, sensordata=sensors,
            )  # fmt: skip
            state = out[:, -1].copy()
        return state[:, 1 : 1 + nq]

    batch = mj_batch.Batch(models[0], n_envs, nthread=threads, persistent=True)
    batch.set_models(models)
    batch_ctrl = batch.bind("ctrl")

    def batched() -> np.ndarray:
        batch.state[:] = start
        for action in actions:
            batch_ctrl[:] = action
            batch.step(nstep=frame_skip)
        return batch.bind("qpos").copy()

    engines = {"loop": loop, "thread pool": thread_pool, "rollout": rollout, "batch": batched}
    finals: dict[str, np.ndarray] = {}

    def run(name: str, rep: int) -> float:
        restart()
        t = time.perf_counter()
        finals[name] = engines[name]()
        return steps * n_envs / (time.perf_counter() - t)

    rates = interleaved({name: partial(run, name) for name in engines}, repeats)
    deviation = {name: float(np.max(np.abs(q - finals["loop"]))) for name, q in finals.items()}
    pool.close()
    roller.close()
    return rates, deviation


# ----------------------------------------------------------------------------------- training
def codesign_model(env_id: str, venv: VecEnv, preset, total: int, seed: int, device: str = "cpu"):
    space = check_design_env(env_id)
    venv.seed(seed)
    model = build_model(venv, preset, space.dim, seed, device=device)
    callback = CoDesignCallback(
        DesignDistribution(space.dim, preset.n_components, rng=np.random.default_rng(seed)),
        space,
        total,
        partial(make_env, env_id),
        # Design updates from the first iteration on, no pruning, no fine-tuning.
        settings=preset.replace(
            schedule=Schedule(warmup=0.0, prune_at=(), finetune=0.0), histogram_every=0
        ),
    )
    callback.install(model.get_env())
    return model, callback


def bench_training(
    env_id: str, preset_name: str, threads: int, chunk: int, repeats: int, seed: int
):
    torch.set_num_threads(TORCH_THREADS)
    preset = get_preset(preset_name)
    total = chunk * (repeats + 1)
    venvs = {
        "dummy": make_vec_env(env_id, preset.n_envs, vec="dummy"),
        "batch, 1 thread": MorphVecEnv(env_id, preset.n_envs, n_threads=1),
        f"batch, {threads} threads": MorphVecEnv(env_id, preset.n_envs, n_threads=threads),
    }
    runs = {name: codesign_model(env_id, v, preset, total, seed) for name, v in venvs.items()}
    # Where a training step's time goes: inside the vector env's step_wait, and inside the
    # batch's native physics call (timers on the instances, read per chunk).
    spent = {name: {"env": 0.0, "physics": 0.0} for name in venvs}
    for name, venv in venvs.items():
        venv.step_wait = _timed(venv.step_wait, spent[name], "env")
        physics = getattr(venv, "_batch", None) and venv._batch.physics
        if isinstance(physics, _BatchedPhysics):
            physics._batch.step = _timed(physics._batch.step, spent[name], "physics")
    for model, callback in runs.values():  # one untimed chunk each: torch and env warm-up
        model.learn(chunk, callback=callback, reset_num_timesteps=False)
    split: dict[str, dict[str, list[float]]] = {name: {} for name in venvs}

    def run(name: str, rep: int) -> float:
        model, callback = runs[name]
        spent[name].update(env=0.0, physics=0.0)
        before, t = model.num_timesteps, time.perf_counter()
        model.learn(chunk, callback=callback, reset_num_timesteps=False)
        elapsed, steps = time.perf_counter() - t, model.num_timesteps - before
        for key, seconds in (("step", elapsed), *spent[name].items()):
            split[name].setdefault(key, []).append(1e6 * seconds / steps)
        return steps / elapsed

    rates = interleaved({name: partial(run, name) for name in runs}, repeats)
    updates = runs["dummy"][1].design_updates
    for model, _ in runs.values():
        model.get_env().close()
    return rates, preset, updates, split


def _timed(function: Callable, into: dict[str, float], key: str) -> Callable:
    def timed(*args, **kwargs):
        t = time.perf_counter()
        try:
            return function(*args, **kwargs)
        finally:
            into[key] += time.perf_counter() - t

    return timed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--parts", nargs="+", default=["envs", "engines", "training"],
        choices=["envs", "engines", "training"],
    )  # fmt: skip
    parser.add_argument("--robots", nargs="+", default=list(ROBOTS), choices=ROBOTS)
    parser.add_argument("--n-envs", type=int, default=8)
    parser.add_argument("--threads", type=int, default=None, help="default: one per CPU")
    parser.add_argument("--steps", type=int, default=2000, help="vector steps per repeat")
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--env", default="MorphHopper-v0", help="the training part's env")
    parser.add_argument("--preset", default="default")
    parser.add_argument("--chunk", type=int, default=8192, help="training steps per chunk")
    parser.add_argument("--train-repeats", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    threads = args.threads or default_threads(args.n_envs)
    print(
        f"gym-morph {gym_morph.__version__}, gymnasium {gym.__version__}, mujoco "
        f"{mujoco.__version__}, torch {torch.__version__}, python {platform.python_version()}; "
        f"{default_threads(1024)} CPUs, {threads} threads, {args.n_envs} envs; medians"
    )
    if "envs" in args.parts:
        many = f"batch, {threads} threads"
        print(f"\nenv steps/s, random actions, a new design every episode ({args.repeats} x "
              f"{args.steps} vector steps)")  # fmt: skip
        print(f"| robot | DummyVecEnv | batch, 1 thread | {many} | ratio 1 thread | ratio |")
        print("|---|---|---|---|---|---|")
        splits = {}
        for robot in args.robots:
            r, splits[robot] = bench_envs(
                robot, args.n_envs, threads, args.steps, args.repeats, args.seed
            )
            m = {name: statistics.median(v) for name, v in r.items()}
            print(
                f"| {robot} | {m['dummy']:,.0f} | {m['batch, 1 thread']:,.0f} | {m[many]:,.0f} | "
                f"{median_ratio(r, 'batch, 1 thread', 'dummy'):.2f} | "
                f"{median_ratio(r, many, 'dummy'):.2f} |"
            )
        print(f"\nwhere a vector step's time goes, us per vector step of {args.n_envs} envs "
              "(medians over the repeats); the rest: the time limit, the infos, Monitor's "
              "records")  # fmt: skip
        print("| robot | vector env | whole step | physics | robot's batched step | resets "
              "(a new design each) | the rest | 2x DummyVecEnv's rate allows |")  # fmt: skip
        print("|---|---|---|---|---|---|---|---|")
        for robot, split in splits.items():
            budget = statistics.median(split["dummy"]["step"]) / 2
            for name, parts in split.items():
                m = {key: statistics.median(v) for key, v in parts.items()}
                if name == "dummy":
                    print(f"| {robot} | DummyVecEnv | {m['step']:.0f} | - | - | - | - | - |")
                    continue
                rest = m["step"] - sum(m[key] for key in ENV_PARTS)
                print(
                    f"| {robot} | {name} | {m['step']:.0f} | {m['physics']:.0f} | "
                    f"{m['robot step']:.0f} | {m['resets']:.0f} | {rest:.0f} | {budget:.0f} |"
                )
    if "engines" in args.parts:
        steps = max(1, args.steps // 4)
        print(f"\nphysics only, env steps/s ({args.repeats} x {steps} steps), and the largest "
              "qpos deviation from the plain loop at the end")  # fmt: skip
        print("| robot | loop | thread pool | mujoco.rollout | mujoco.batch | deviation: "
              "thread pool, rollout, batch |")  # fmt: skip
        print("|---|---|---|---|---|---|")
        for robot in args.robots:
            r, dev = bench_engines(robot, args.n_envs, threads, steps, args.repeats, args.seed)
            m = {name: statistics.median(v) for name, v in r.items()}
            print(
                f"| {robot} | {m['loop']:,.0f} | {m['thread pool']:,.0f} | {m['rollout']:,.0f} | "
                f"{m['batch']:,.0f} | {dev['thread pool']:.1e}, {dev['rollout']:.1e}, "
                f"{dev['batch']:.1e} |"
            )
    if "training" in args.parts:
        r, preset, updates, split = bench_training(
            args.env, args.preset, threads, args.chunk, args.train_repeats, args.seed
        )
        many = f"batch, {threads} threads"
        print(
            f"\nco-design training steps/s, {args.env}, preset {args.preset} ({preset.n_envs} "
            f"envs x {preset.n_steps} steps, {preset.n_epochs} epochs, torch "
            f"{TORCH_THREADS} thread), {args.train_repeats} chunks of {args.chunk} steps; "
            f"{updates} design updates"
        )
        print(f"| DummyVecEnv | batch, 1 thread | {many} | ratio 1 thread | ratio |")
        print("|---|---|---|---|---|")
        m = {name: statistics.median(v) for name, v in r.items()}
        print(
            f"| {m['dummy']:,.0f} | {m['batch, 1 thread']:,.0f} | {m[many]:,.0f} | "
            f"{median_ratio(r, 'batch, 1 thread', 'dummy'):.3f} | "
            f"{median_ratio(r, many, 'dummy'):.3f} |"
        )
        print("\nwhere a training step's time goes, us per step (medians over the chunks)")
        print("| vector env | whole step | in the vector env's step_wait | of it, mujoco.batch's "
              "physics | the rest of the step |")  # fmt: skip
        print("|---|---|---|---|---|")
        for name, parts in split.items():
            step, env = statistics.median(parts["step"]), statistics.median(parts["env"])
            physics = statistics.median(parts["physics"])
            print(f"| {name} | {step:.0f} | {env:.0f} | {physics:.0f} | {step - env:.0f} |")


if __name__ == "__main__":
    main()
