"""A run's ``config.json``: what it is, every setting, and the versions and code it ran on."""

from __future__ import annotations

import functools
import os
import platform
import subprocess
import sys
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import stable_baselines3
import torch

import gym_morph

#: The run-directory format. Directories written before the field existed (gym-morph 0.1.0)
#: have the same files and read as format 1.
FORMAT_VERSION = 1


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


#: The lock of the tests' environment (``make lock``), from the root of a source checkout.
LOCK_FILE = os.path.join("requirements", "dev.txt")
#: The distribution each key of :func:`versions` names (None: not a locked package).
VERSION_PACKAGES = {
    "gym_morph": None,
    "gymnasium": "gymnasium",
    "mujoco": "mujoco",
    "stable_baselines3": "stable-baselines3",
    "torch": "torch",
    "numpy": "numpy",
    "python": None,
}


def _normalized(name: str) -> str:
    return name.lower().replace("_", "-").replace(".", "-")


@functools.cache
def lock_versions(path: str | None = None) -> dict[str, str] | None:
    """The lock's ``{package: version}`` (``requirements/dev.txt`` of the source checkout the
    package runs from, or ``path``); None where there is none (an installed wheel)."""
    if path is None:
        root = os.path.dirname(os.path.dirname(os.path.abspath(gym_morph.__file__)))
        path = os.path.join(root, LOCK_FILE)
    if not os.path.exists(path):
        return None
    pins = {}
    with open(path, encoding="utf-8") as f:
        for line in f:
            line = line.split("#", 1)[0].strip()
            if "==" in line and not line.startswith("-"):
                name, version = line.split("==", 1)
                pins[_normalized(name.split("[")[0])] = version.strip()
    return pins


def versions_differ(
    recorded: dict[str, str] | None, lock: dict[str, str] | None = None
) -> dict[str, tuple[str, str]] | None:
    """The packages a run's recorded ``versions`` (``config.json``) hold at other versions than
    the lock: ``{key: (recorded, locked)}``, empty when none differs; None when there is no lock
    or the run recorded no versions, so nothing can be compared."""
    lock = lock_versions() if lock is None else lock
    if not lock or not recorded:
        return None
    differ = {}
    for key, version in recorded.items():
        package = VERSION_PACKAGES.get(key, key)
        locked = lock.get(_normalized(package)) if package else None
        if locked is not None and locked != version:
            differ[key] = (version, locked)
    return differ


def describe_differences(differ: dict[str, tuple[str, str]]) -> str:
    """``mujoco 4.1.0 (lock 4.2.0), torch ...``."""
    return ", ".join(f"{k} {got} (lock {want})" for k, (got, want) in sorted(differ.items()))


@functools.cache
def code_revision() -> dict[str, Any] | None:
    """The git commit of the gym-morph source that runs, and whether its tracked files differ
    from it (``{"commit": "...", "dirty": False}``); None where the package is not a git
    checkout (an installed wheel) or git is not there."""
    root = os.path.dirname(os.path.dirname(os.path.abspath(gym_morph.__file__)))

    def git(*args: str) -> str:
        done = subprocess.run(
            ["git", "-C", root, *args], capture_output=True, text=True, timeout=10, check=True
        )
        return done.stdout.strip()

    try:
        if os.path.realpath(git("rev-parse", "--show-toplevel")) != os.path.realpath(root):
            return None  # the package sits inside some other repository
        commit = git("rev-parse", "HEAD")
        dirty = bool(git("status", "--porcelain", "--untracked-files=no"))
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit, "dirty": dirty}


def make_config(
    env_id: str,
    *,
    method: str,
    seed: int,
    total_timesteps: int,
    settings: Any,
    space: gym_morph.DesignSpace,
    command: list[str] | None = None,
    env_kwargs: dict[str, Any] | None = None,
    **extra: Any,
) -> dict[str, Any]:
    """The ``config.json`` of a run: what it is, its settings, and what it ran on.

    Args:
        env_id: The Gymnasium id.
        method: The method (``codesign``, ``default``, ...).
        seed: The run's seed.
        total_timesteps: The training budget.
        settings: The :class:`~codesign.presets.Preset` used.
        space: The env's design space (recorded so that plots need no env).
        command: The command line (default ``sys.argv``).
        env_kwargs: The env's keywords, used by every env of the run (training, evaluation,
            rendering); ``{}`` when none.
        **extra: Method-specific settings (the co-design runner's ``vec``, a trial's design).
    """
    return {
        "format": FORMAT_VERSION,
        "env_id": env_id,
        "method": method,
        "total_timesteps": int(total_timesteps),
        "seed": int(seed),
        "env_kwargs": dict(env_kwargs or {}),
        **extra,
        "preset": settings.to_dict(),
        "design_space": {
            "names": list(space.names),
            "default": space.default.tolist(),
            "low": space.low.tolist(),
            "high": space.high.tolist(),
        },
        "versions": versions(),
        "code": code_revision(),
        "command": list(command) if command is not None else list(sys.argv),
    }
