"""Universal policies shipped with the package: a run to start from (``codesign train
--start-from universal``) instead of a new learner.

A universal policy is PPO trained on a spread mixture of bodies that never moves (the
``frozen`` design learner), so that it controls every body of the design space a little,
none in particular. A short co-design run that starts from it spends its budget choosing a body
and learning that body's gait, not learning to stand: the demo (``make demo``) does this.

Each one is a trimmed run directory in this package (its ``config.json`` and ``checkpoint/``,
under 1 MB), made by a committed command (:data:`COMMANDS`). ``make policy`` runs it and ships
the result (``python -m codesign.policies make ENV_ID --out RUN_DIR``; the command line is
:mod:`codesign.policies.cli`), and ``python -m codesign.policies ship RUN_DIR`` copies any
finished run here. The shipped policy's record is in ``results/demo``.
"""

from __future__ import annotations

import os
import shlex
import shutil
from importlib import resources

from codesign.rundir import CHECKPOINT, CONFIG, RunDir, RunDirError

#: The word ``--start-from`` takes for the shipped policy of the run's env.
UNIVERSAL = "universal"

#: The commands that made the shipped policies, by env id (``make policy`` runs them).
COMMANDS: dict[str, str] = {
    "MorphHopper-v1": (
        "codesign train MorphHopper-v1 --preset small --design-learning frozen "
        '--schedule \'{"warmup": 0.05, "prune_at": [], "finetune": 0}\' --timesteps 2e6 '
        "--seed 0 --eval-episodes 5 --stochastic-eval-episodes 0 --out runs/universal-hopper"
    ),
}

#: The most a shipped policy may weigh (bytes): the package stays small.
MAX_BYTES = 1_000_000


def shipped() -> list[str]:
    """The env ids with a universal policy in this package."""
    root = resources.files(__name__)
    return sorted(p.name for p in root.iterdir() if p.is_dir() and p.joinpath(CONFIG).is_file())


def path(env_id: str) -> str:
    """The run directory of ``env_id``'s shipped universal policy.

    Raises:
        ValueError: If the package ships none for ``env_id``.
    """
    if env_id not in shipped():
        raise ValueError(
            f"no universal policy is shipped for {env_id}; there is one for {shipped()}. "
            "Give --start-from a run directory of your own with a checkpoint (a finished "
            "`codesign train` run of the same env and learner settings)"
        )
    return str(resources.files(__name__).joinpath(env_id))


def resolve(start_from: str, env_id: str) -> str:
    """The run directory ``--start-from`` names: :data:`UNIVERSAL` for the env's shipped
    policy, else the path itself (write ``./universal`` for a directory of that name)."""
    return path(env_id) if start_from == UNIVERSAL else start_from


def size(run_dir: str) -> int:
    """The bytes of a shipped policy's files."""
    return sum(
        os.path.getsize(os.path.join(d, f)) for d, _, files in os.walk(run_dir) for f in files
    )


def ship(run_dir: str, dest: str | None = None) -> str:
    """Copy the finished run ``run_dir``'s ``config.json`` and checkpoint into this package
    (or ``dest``), as its env's universal policy; returns where it went.

    Raises:
        RunDirError: If ``run_dir`` is not a finished run with a checkpoint.
        ValueError: If the copy would weigh more than :data:`MAX_BYTES`.
    """
    run = RunDir(run_dir)
    if not (run.is_finished and run.has_checkpoint):
        raise RunDirError(f"{run_dir} must be a finished run with a checkpoint to ship")
    env_id = run.config()["env_id"]
    if dest is None:
        dest = os.path.join(os.path.dirname(os.path.abspath(__file__)), env_id)
    staged = dest + ".shipping"
    shutil.rmtree(staged, ignore_errors=True)
    os.makedirs(staged)
    shutil.copy2(run.file(CONFIG), staged)
    shutil.copytree(run.checkpoint_dir, os.path.join(staged, CHECKPOINT))
    if (weight := size(staged)) > MAX_BYTES:
        shutil.rmtree(staged)
        raise ValueError(f"{run_dir}'s checkpoint weighs {weight:,} bytes, over {MAX_BYTES:,}")
    shutil.rmtree(dest, ignore_errors=True)
    os.replace(staged, dest)
    return dest


def command(env_id: str, out: str) -> list[str]:
    """The ``codesign`` arguments of :data:`COMMANDS`' command for ``env_id``, into ``out``.

    Raises:
        ValueError: If no command makes a policy for ``env_id``.
    """
    if env_id not in COMMANDS:
        raise ValueError(
            f"no command makes a universal policy for {env_id}; see {sorted(COMMANDS)}"
        )
    args = shlex.split(COMMANDS[env_id])[1:]
    i = args.index("--out")
    return args[:i] + ["--out", out] + args[i + 2 :]
