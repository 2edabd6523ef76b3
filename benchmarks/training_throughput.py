"""Whole-run throughput: a co-design run and a fixed-design run, end to end, against a frozen
checkout of an earlier commit, and where a run's time goes.

``ratio`` (the default part): for each env and trainer (``codesign``: ``codesign.train``;
``fixed``: ``baselines.trainer.train_fixed_design`` on the default body), a whole run
(training, pruning, the final evaluation, logging and checkpoints, into a run directory) of
this working tree at ``--preset`` (its default preset unless told) and of ``--baseline`` (a
commit, checked out once into ``.bench/<commit>``) at that tree's default preset, as a study
runs them: one process per core, each pinned to its core. The two versions run side by side
in each round and swap cores every round, so that the machine's noise falls on both; the
figure is the median over rounds of the per-round ratio of steps per second of wall time
(training and evaluation steps, as a run's ``final.json`` counts them).

``profile``: one co-design run of this tree (at ``--preset``) under cProfile, its wall time
split into the parts of a run: the physics, the envs' Python, the policy's forward pass in
rollouts, the learner's update, the callbacks, evaluation (pruning and the final score),
logging and checkpoints.

Usage::

    python benchmarks/training_throughput.py [--parts ratio profile]
        [--envs MorphHopper-v0 MorphWalker-v0 MorphAnt-v0] [--trainers codesign fixed]
        [--timesteps 100000] [--rounds 3] [--baseline 49db269] [--seed 0] [--preset fast]
        [--algo ppo_compiled]
"""

from __future__ import annotations

import argparse
import cProfile
import json
import os
import pstats
import shutil
import statistics
import subprocess
import sys
import tempfile
import time

import torch

import codesign

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

#: What one child process runs: a whole run in a fresh run directory, then its record.
CHILD = """
import json, sys, tempfile, time
env_id, trainer, timesteps, seed = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
preset = {"preset": sys.argv[5]} if len(sys.argv) > 5 and sys.argv[5] else {}  # else the default
preset.update(json.loads(sys.argv[6]) if len(sys.argv) > 6 else {})  # more settings (--algo)
out = tempfile.mkdtemp() + "/run"
if trainer == "codesign":
    import codesign
    start = time.perf_counter()
    result = codesign.train(env_id, timesteps, seed=seed, out=out, **preset)
else:
    from baselines.trainer import train_fixed_design
    start = time.perf_counter()
    result = train_fixed_design(env_id, None, timesteps, seed=seed, out=out, **preset)
wall = time.perf_counter() - start
import codesign
print(json.dumps({"wall": wall, "train": result.timesteps_train, "eval": result.timesteps_eval,
                  "return": result.return_mean, "code": codesign.__file__}))
"""


def checkout(commit: str) -> str:
    """A copy of ``commit``'s tree in ``.bench/<commit>`` (made once; git ignores it)."""
    path = os.path.join(ROOT, ".bench", commit)
    if not os.path.isdir(path):
        os.makedirs(path)
        archive = subprocess.run(
            ["git", "-C", ROOT, "archive", commit], check=True, capture_output=True
        ).stdout
        subprocess.run(["tar", "-x", "-C", path], input=archive, check=True)
    return path


def launch(
    tree: str, cpu: int | None, env_id: str, trainer: str, timesteps: int, seed: int,
    preset: str | None = None, settings: dict | None = None,
):  # fmt: skip
    """Start one run in a child process that imports the packages of ``tree`` (at ``preset``,
    or the tree's default preset, with ``settings`` on top)."""
    env = {**os.environ, "PYTHONPATH": tree, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}
    args = [sys.executable, "-c", CHILD, env_id, trainer, str(timesteps), str(seed)]
    args += [preset or "", json.dumps(settings or {})]
    pin = (lambda: os.sched_setaffinity(0, {cpu})) if cpu is not None else None
    return subprocess.Popen(
        args, cwd=tree, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=pin,
    )  # fmt: skip


def result_of(proc: subprocess.Popen, tree: str) -> dict[str, float]:
    out, err = proc.communicate()
    if proc.returncode != 0:
        raise RuntimeError(f"a benchmark run failed:\n{err[-3000:]}")
    record = json.loads(out.strip().splitlines()[-1])
    if not record["code"].startswith(tree + os.sep):
        raise RuntimeError(f"the run of {tree} imported {record['code']}")
    record["rate"] = (record["train"] + record["eval"]) / record["wall"]
    return record


def ratio_part(args: argparse.Namespace) -> None:
    old_tree = checkout(args.baseline)
    cpus = sorted(os.sched_getaffinity(0))
    pair = cpus[:2] if len(cpus) >= 2 else [None, None]
    preset = args.preset or "its default preset"
    preset += f" with algo {args.algo}" if args.algo else ""
    print(
        f"whole runs, {args.timesteps:,} training steps, seed {args.seed}: this tree at {preset} "
        f"against {args.baseline} at its default preset, side by side, one core each, "
        f"{args.rounds} rounds"
    )
    print(
        f"{'env':<18} {'trainer':<9} {'old steps/s':>12} {'new steps/s':>12} {'ratio':>7}  rounds"
    )
    for env_id in args.envs:
        for trainer in args.trainers:
            old, new, ratios = [], [], []
            for r in range(args.rounds):
                cores = pair if r % 2 == 0 else pair[::-1]
                procs = [
                    launch(old_tree, cores[0], env_id, trainer, args.timesteps, args.seed),
                    launch(
                        ROOT,
                        cores[1],
                        env_id,
                        trainer,
                        args.timesteps,
                        args.seed,
                        args.preset,
                        {"algo": args.algo} if args.algo else None,
                    ),
                ]
                a, b = result_of(procs[0], old_tree), result_of(procs[1], ROOT)
                old.append(a["rate"])
                new.append(b["rate"])
                ratios.append(b["rate"] / a["rate"])
            print(
                f"{env_id:<18} {trainer:<9} {statistics.median(old):>12,.0f} "
                f"{statistics.median(new):>12,.0f} {statistics.median(ratios):>6.2f}x  "
                + " ".join(f"{x:.2f}" for x in ratios),
                flush=True,
            )


#: The parts of a run, each the cumulative time of the functions named (file part, name).
PARTS = {
    "physics": [("batched_physics.py", "step"), ("threaded_physics.py", "step")],
    "vector env step": [("base_vec_env.py", "step")],
    "policy forward in rollouts": [("policies.py", "forward")],
    "learner update": [("ppo/ppo.py", "train"), ("codesign/compiled_ppo.py", "train")],
    "callbacks in rollouts": [("callbacks.py", "on_step"), ("callbacks.py", "on_rollout_end")],
    "evaluation": [("evaluation.py", "run")],
    "logging": [("logger.py", "dump")],
    "checkpoints": [("checkpoint.py", "save_checkpoint")],
    "whole run": [("training.py", "train")],
}
#: The rows printed: a part, or a difference of parts (``a - b``), and what it holds.
ROWS = (
    ("physics", "physics", "training's mujoco.batch (Hopper, Walker) or mj_step threads (Ant)"),
    ("env Python", "vector env step - physics", "the envs' Python, Monitor, the normalizer"),
    ("policy forward in rollouts", "policy forward in rollouts", "SB3's ActorCriticPolicy"),
    ("learner update", "learner update", "PPO.train: epochs of minibatches"),
    ("callbacks in rollouts", "callbacks in rollouts", "co-design, checkpointer, episode log"),
    ("evaluation", "evaluation", "pruning, histograms, the final score"),
    ("logging", "logging", "SB3's logger: CSV and TensorBoard"),
    ("checkpoints", "checkpoints", "codesign.checkpoint.save_checkpoint"),
)


def _cumulative(stats: pstats.Stats, where: str, name: str) -> float:
    total = 0.0
    for (filename, _, func), (_, _, _, ct, callers) in stats.stats.items():  # type: ignore[attr-defined]
        if func != name or not filename.endswith(where):
            continue
        # Only the outermost calls: a call from the same function counts once.
        if not any(c[2] == name and c[0].endswith(where) for c in callers):
            total += ct
    return total


def _by_caller(stats: pstats.Stats, function: tuple[str, str]) -> dict[tuple, float]:
    """The cumulative time of ``function`` (file part, name) per direct caller."""
    where, name = function
    out: dict[tuple, float] = {}
    for (filename, _, func), (_, _, _, _, callers) in stats.stats.items():  # type: ignore[attr-defined]
        if func == name and filename.endswith(where):
            for caller, (_, _, _, ct) in callers.items():
                out[caller] = out.get(caller, 0.0) + ct
    return out


def profile_part(args: argparse.Namespace) -> None:
    torch.set_num_threads(1)
    for env_id in args.envs:
        out = os.path.join(tempfile.mkdtemp(), "run")
        profiler = cProfile.Profile()
        start = time.perf_counter()
        profiler.enable()
        preset = {"preset": args.preset} if args.preset else {}
        preset.update({"algo": args.algo} if args.algo else {})
        codesign.train(env_id, args.timesteps, seed=args.seed, out=out, **preset)
        profiler.disable()
        wall = time.perf_counter() - start
        stats = pstats.Stats(profiler)
        print(
            f"\n{env_id}: one co-design run at {args.preset or 'the default preset'}, "
            f"{args.timesteps:,} steps, "
            f"{wall:.1f} s of wall time under cProfile (which slows Python code most)"
        )
        seconds = {
            part: sum(_cumulative(stats, w, n) for w, n in functions)
            for part, functions in PARTS.items()
        }
        # The evaluation episodes run on the batched engine too: their physics is in the
        # evaluation row. cProfile attributes a function's time to its direct callers only, so
        # the physics of evaluation is estimated as the engine's time called from evaluation
        # times the physics' share of the engine's time.
        engine = _by_caller(stats, ("engine.py", "step"))
        engine_total = sum(engine.values())
        if engine_total > 0:
            from_eval = sum(t for (f, _, n), t in engine.items() if f.endswith("evaluation.py"))
            seconds["physics"] *= 1 - from_eval / engine_total
        whole = seconds["whole run"]
        shown = 0.0
        for label, formula, what in ROWS:
            names = formula.split(" - ")
            value = seconds[names[0]] - sum(seconds[n] for n in names[1:])
            shown += value
            print(f"  {label:<28} {value:7.1f} s  {100 * value / whole:5.1f}%   {what}")
        rest = whole - shown
        print(f"  {'the rest':<28} {rest:7.1f} s  {100 * rest / whole:5.1f}%   rollout buffer, GAE")
        shutil.rmtree(os.path.dirname(out), ignore_errors=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--parts", nargs="+", default=["ratio"], choices=["ratio", "profile"])
    parser.add_argument(
        "--envs", nargs="+", default=["MorphHopper-v0", "MorphWalker-v0", "MorphAnt-v0"]
    )
    parser.add_argument("--trainers", nargs="+", default=["codesign", "fixed"])
    parser.add_argument("--timesteps", type=int, default=100_000)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--baseline", default="49db269")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--preset", default=None, help="this tree's preset (default: its default preset)"
    )
    parser.add_argument(
        "--algo", default=None, help="this tree's learner (default: its preset's): ppo_compiled"
    )
    args = parser.parse_args()
    if "ratio" in args.parts:
        ratio_part(args)
    if "profile" in args.parts:
        profile_part(args)


if __name__ == "__main__":
    main()
