"""Run and sweep directories: the one place that knows their file names and formats.

A run directory (``codesign train``, a baseline's trial, a retrain) holds plain files::

    config.json            every setting, package versions, seed, command line
    progress.csv           SB3's log (rollout/, train/, design/ keys); progress.K.csv before resumes
    design_history.jsonl   (co-design) the distribution after every update, pruning, phase change
    histograms.jsonl       (co-design) reward-histogram samples: designs and their returns
    checkpoint/            the latest checkpoint, replaced atomically: model.zip,
                           vecnormalize.pkl, state.json, torch_rng.pt, and for an
                           off-policy learner replay_buffer.pkl (``save_replay_buffer``)
    final.json             the result (:class:`RunResult`): design, evaluation return, steps used

A sweep directory (``baselines default|random|bayesopt``) holds::

    sweep.json             the sweep's settings
    trials/tNNN/           each trial, a run directory (or failed.json when it raised); its
                           checkpoint/ holds the trial's final policy
    trials.csv             one row per trial: id, status, return (the score it was chosen by),
                           design
    bayesopt.json          (bayesopt) every evaluated point and value
    reevaluation.json      (random, bayesopt) the best trial scored again on fresh episodes
    final.json             the best trial's result (re-evaluated), with the steps of every trial
                           and of the re-evaluation summed

A study directory (``baselines study run``, :class:`StudyDir`) holds::

    study.json             the validated spec, and the status of every run
    spec.toml              the spec as given
    study.lock             the process id of the ``baselines study run`` working on it
    {env}__{method}__s{seed}/   each run: a run directory or a sweep directory (or failed.json)
      summary.md, fig3.png, designs.png, learning_curves.png
                           the report (``baselines study report``)

Everything else reads and writes these files through :class:`RunDir` and :class:`StudyDir`.
Writes that must survive a crash are atomic (write, then rename); a missing or damaged file
raises :class:`RunDirError`, which names the file, says what is wrong and what to do.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import json
import os
import pickle
import platform
import re
import shutil
import sys
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import mujoco
import numpy as np
import stable_baselines3
import torch

import gym_morph

CONFIG = "config.json"
FINAL = "final.json"
PROGRESS = "progress.csv"
DESIGN_HISTORY = "design_history.jsonl"
HISTOGRAMS = "histograms.jsonl"
CHECKPOINT = "checkpoint"
MODEL = "model.zip"
VEC_NORMALIZE = "vecnormalize.pkl"
STATE = "state.json"
TORCH_RNG = "torch_rng.pt"
REPLAY_BUFFER = "replay_buffer.pkl"
SWEEP = "sweep.json"
TRIALS = "trials"
TRIALS_TABLE = "trials.csv"
BAYESOPT = "bayesopt.json"
REEVALUATION = "reevaluation.json"
FAILED = "failed.json"
STUDY = "study.json"
STUDY_SPEC = "spec.toml"
STUDY_LOCK = "study.lock"
SUMMARY = "summary.md"
#: The report's figures: each seed's final return per method (the paper's Fig. 3), the final
#: designs across seeds, the learning curves.
FIG_RETURNS = "fig3.png"
FIG_DESIGNS = "designs.png"
FIG_CURVES = "learning_curves.png"
#: The small files that record what a run or sweep was and found (no policies, logs or curves):
#: what a committed study keeps of each run.
RECORD_FILES = (CONFIG, FINAL, FAILED, SWEEP, TRIALS_TABLE, BAYESOPT, REEVALUATION)

#: Written into every new config.json. Directories written before it existed (gym-morph 0.1.0)
#: have the same files and read as format 1.
FORMAT_VERSION = 1


class RunDirError(ValueError):
    """A run or sweep directory is missing, unfinished, damaged or of another kind."""


@dataclass
class RunResult:
    """What a finished run found, for every method; :meth:`to_dict` is its ``final.json``.

    Attributes:
        env_id: The Gymnasium id.
        method: ``codesign``, ``default``, ``random``, ``bayesopt`` (or a trial's method).
        seed: The run's seed.
        design: The final design, ``{name: value}`` in physical units.
        return_mean: Mean return of the evaluation episodes (the protocol's action mode).
        return_std: Their standard deviation.
        eval_episodes: Number of evaluation episodes.
        timesteps_train: Training steps used (a sweep: of every trial).
        timesteps_eval: Evaluation steps used, pruning and histograms included.
        wall_time_s: Wall-clock seconds (a sweep: summed over its trials).
        stochastic_return_mean: Mean return of more evaluation episodes of the same design and
            policy with sampled actions (None in runs of gym-morph 0.1.0).
        stochastic_return_std: Their standard deviation.
        extra: Method-specific keys written after the common ones (a trial's ``trial`` and
            ``u``, a sweep's ``best_trial``, ``trials``, ``failed_trials``).
        run_dir: Where the run lives (not written to ``final.json``).
    """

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
    stochastic_return_mean: float | None = None
    stochastic_return_std: float | None = None
    extra: dict[str, Any] = field(default_factory=dict)
    run_dir: str | None = field(default=None, compare=False)

    @classmethod
    def keys(cls) -> tuple[str, ...]:
        """The common keys of every ``final.json``, in their order."""
        return tuple(f.name for f in dataclasses.fields(cls) if f.name not in ("extra", "run_dir"))

    def to_dict(self) -> dict[str, Any]:
        """The ``final.json`` record: the common keys, then :attr:`extra`."""
        record = {key: getattr(self, key) for key in self.keys()}
        record.update(self.extra)
        return record

    @classmethod
    def from_dict(cls, record: dict[str, Any], run_dir: str | None = None) -> RunResult:
        """Rebuild a result from a ``final.json`` record (its other keys go to :attr:`extra`).

        Raises:
            RunDirError: If a common key is missing.
        """
        optional = {f.name for f in dataclasses.fields(cls) if f.default is None}
        missing = [key for key in cls.keys() if key not in record and key not in optional]
        if missing:
            where = f"{run_dir}/{FINAL}" if run_dir else "the record"
            raise RunDirError(f"{where} lacks {missing}: it was not written by gym-morph")
        common = {key: record[key] for key in cls.keys() if key in record}
        extra = {k: v for k, v in record.items() if k not in common and k != "run_dir"}
        return cls(**common, extra=extra, run_dir=run_dir)


#: The keys of every final.json, derived from :class:`RunResult`.
FINAL_KEYS = RunResult.keys()


def write_json_atomic(path: str, data: Any) -> None:
    """Write JSON so that a crash leaves either the old file or the new one, never half."""
    tmp = f"{path}.tmp"
    with open(tmp, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=2)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def read_json(path: str, advice: str = "") -> Any:
    """Read a JSON file of a run directory; a damaged file raises an error that says so.

    Args:
        path: The file.
        advice: What the user can do about a damaged file, appended to the message.

    Raises:
        RunDirError: If the file is not valid JSON (truncated by a crash or a full disk, or
            edited by hand).
    """
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (json.JSONDecodeError, UnicodeDecodeError) as err:
        raise RunDirError(
            f"{path} is damaged: it is not valid JSON ({err}); it was cut short (a crash or a "
            f"full disk) or edited by hand. {advice}".rstrip()
        ) from None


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


def make_config(
    env_id: str,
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
        "command": list(command) if command is not None else list(sys.argv),
    }


class _Directory:
    """A directory on disk, path-like, that need not exist yet."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = os.fspath(path)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({self.path!r})"

    def __fspath__(self) -> str:
        return self.path

    def file(self, name: str) -> str:
        """Path of the file ``name`` inside the directory."""
        return os.path.join(self.path, name)

    def exists(self) -> bool:
        """Whether the directory exists."""
        return os.path.isdir(self.path)


class RunDir(_Directory):
    """A run or sweep directory on disk.

    Args:
        path: The directory (it need not exist yet); a RunDir is a path-like itself.
    """

    # ------------------------------------------------------------------------- config
    @property
    def has_config(self) -> bool:
        """Whether ``config.json`` exists (the run was started)."""
        return os.path.exists(self.file(CONFIG))

    def create(self, config: dict[str, Any], exist_ok: bool = False) -> None:
        """Make the directory and write ``config.json``.

        Raises:
            RunDirError: If the directory exists and ``exist_ok`` is false.
        """
        if os.path.exists(self.path) and not exist_ok:
            raise RunDirError(
                f"run directory {self.path} already exists; choose another --out, or pass "
                "--resume to continue it"
            )
        os.makedirs(self.path, exist_ok=True)
        write_json_atomic(self.file(CONFIG), config)

    def config(self) -> dict[str, Any]:
        """The run's ``config.json``.

        Raises:
            RunDirError: If the directory or the file is missing, or the file is damaged.
        """
        self._require_dir()
        path = self.file(CONFIG)
        if not os.path.exists(path):
            raise RunDirError(
                f"{self.path} is not a run directory: no {CONFIG} (a run writes it when it "
                "starts; is this the right path?)"
            )
        return read_json(
            path, "Without it the run cannot be resumed; start it again in a new --out."
        )

    def env_kwargs(self) -> dict[str, Any]:
        """The env keywords the run was made with (``config.json``, or a sweep's settings).

        Directories written before env keywords existed were made without any: ``{}``.
        """
        if self.has_config:
            return dict(self.config().get("env_kwargs") or {})
        settings = self.sweep_settings()
        if settings is not None:
            return dict(settings.get("env_kwargs") or {})
        self.config()  # raises the error that says what the directory lacks
        return {}

    def settings(self) -> dict[str, Any]:
        """Every setting of the run (a saved :class:`~codesign.presets.Preset`, as a dict).

        A run's come from its ``config.json``; a sweep's from its best trial's (or, when that
        is gone, from the preset and overrides in ``sweep.json``).

        Raises:
            RunDirError: If the directory is neither a run nor a sweep.
        """
        from codesign.presets import resolve_settings

        if self.has_config:
            return dict(self.config()["preset"])
        settings = self.sweep_settings()
        if settings is None:
            self.config()  # raises the error that says what the directory lacks
        if self.is_finished:
            best = self.trial(str(self.final().extra.get("best_trial")))
            if best.has_config:
                return dict(best.config()["preset"])
        return resolve_settings(settings["preset"], **settings.get("overrides", {})).to_dict()

    def update_config(self, **changes: Any) -> None:
        """Rewrite ``config.json`` with some keys changed (atomically)."""
        config = self.config()
        config.update(changes)
        write_json_atomic(self.file(CONFIG), config)

    # -------------------------------------------------------------------------- final
    @property
    def is_finished(self) -> bool:
        """Whether ``final.json`` exists."""
        return os.path.exists(self.file(FINAL))

    def final(self) -> RunResult:
        """The run's result, from ``final.json``.

        Raises:
            RunDirError: If the run has not finished, or the file is damaged.
        """
        self._require_dir()
        if not self.is_finished:
            if self.has_config or os.path.exists(self.file(SWEEP)):
                raise RunDirError(
                    f"{self.path} is not a finished run: no {FINAL}; is the run still going or "
                    "was it killed? resume it by repeating its command (codesign train: with "
                    "--resume)"
                )
            raise RunDirError(
                f"{self.path} is not a finished run: no {FINAL} and no {CONFIG} (it is not a "
                "run directory of gym-morph)"
            )
        record = read_json(
            self.file(FINAL), "Re-evaluate the run with `codesign eval`, or run it again."
        )
        return RunResult.from_dict(record, run_dir=self.path)

    def write_final(self, result: RunResult | dict[str, Any]) -> None:
        """Write ``final.json`` (atomically), making the directory if needed."""
        os.makedirs(self.path, exist_ok=True)
        record = result.to_dict() if isinstance(result, RunResult) else result
        write_json_atomic(self.file(FINAL), record)

    def remove_final(self) -> None:
        """Delete ``final.json`` (a trial whose result no longer applies)."""
        if self.is_finished:
            os.remove(self.file(FINAL))

    # ------------------------------------------------------------------ records, logs
    def append(self, name: str, record: dict[str, Any]) -> None:
        """Append one JSON record to the JSON-lines file ``name``."""
        with open(self.file(name), "a", encoding="utf-8") as f:
            f.write(json.dumps(record) + "\n")

    def has(self, name: str) -> bool:
        """Whether the file ``name`` exists."""
        return os.path.exists(self.file(name))

    def records(self, name: str) -> list[dict[str, Any]]:
        """The records of the JSON-lines file ``name`` (``design_history.jsonl``, ...).

        Raises:
            RunDirError: If the file is missing or a line is damaged.
        """
        path = self.file(name)
        if not os.path.exists(path):
            raise RunDirError(f"{self.path} has no {name}: is it a co-design run directory?")
        out = []
        with open(path, encoding="utf-8") as f:
            for number, line in enumerate(f, start=1):
                if not line.strip():
                    continue
                try:
                    out.append(json.loads(line))
                except json.JSONDecodeError as err:
                    raise RunDirError(
                        f"{path} is damaged at line {number} ({err}); delete that line to read "
                        "the others"
                    ) from None
        return out

    def training_progress(self) -> list[dict[str, str]]:
        """The learning curve's rows: the run's :meth:`progress`, or for a finished sweep that
        of its best trial (its trials learn one after another, on different designs)."""
        if not self.has_config and self.sweep_settings() is not None and self.is_finished:
            return self.trial(str(self.final().extra.get("best_trial"))).progress()
        return self.progress()

    def progress(self) -> list[dict[str, str]]:
        """The rows of ``progress.csv``, with the parts written before resumes first."""
        if not self.exists():
            return []
        parts = sorted(
            (f for f in os.listdir(self.path) if _progress_part(f) is not None),
            key=_progress_part,
        )
        rows: list[dict[str, str]] = []
        for name in parts + [PROGRESS]:
            if os.path.exists(self.file(name)):
                with open(self.file(name), newline="", encoding="utf-8") as f:
                    rows.extend(csv.DictReader(f))
        return rows

    def keep_progress(self) -> None:
        """Move ``progress.csv`` aside as ``progress.K.csv`` before a resume.

        SB3's CSV logger truncates the file it writes; :meth:`progress` joins the parts in order.
        """
        path = self.file(PROGRESS)
        if os.path.exists(path) and os.path.getsize(path) > 0:
            k = 0
            while os.path.exists(self.file(f"progress.{k}.csv")):
                k += 1
            os.replace(path, self.file(f"progress.{k}.csv"))

    # -------------------------------------------------------------------- checkpoints
    @property
    def checkpoint_dir(self) -> str:
        """The checkpoint folder."""
        return self.file(CHECKPOINT)

    @property
    def has_checkpoint(self) -> bool:
        """Whether a checkpoint exists."""
        return os.path.isdir(self.checkpoint_dir)

    def save_checkpoint(
        self, model: Any, state: dict[str, Any], save_replay_buffer: bool = False
    ) -> None:
        """Write a checkpoint: the model, its normalization statistics, ``state``, torch's RNG,
        and, with ``save_replay_buffer``, an off-policy learner's replay buffer.

        The new checkpoint is built beside the old one, then swapped in: a crash at any point
        leaves a complete checkpoint behind. ``state["wall_time_s"]`` is also recorded in
        ``config.json`` so that a resumed run reports its whole wall time.
        """
        path = self.checkpoint_dir
        tmp, old = f"{path}.tmp", f"{path}.old"
        shutil.rmtree(tmp, ignore_errors=True)
        os.makedirs(tmp)
        model.save(os.path.join(tmp, MODEL))
        if save_replay_buffer and getattr(model, "replay_buffer", None) is not None:
            model.save_replay_buffer(os.path.join(tmp, REPLAY_BUFFER))
        vec_normalize = model.get_vec_normalize_env()
        if vec_normalize is not None:
            vec_normalize.save(os.path.join(tmp, VEC_NORMALIZE))
        torch.save(torch.get_rng_state(), os.path.join(tmp, TORCH_RNG))
        write_json_atomic(os.path.join(tmp, STATE), state)
        if os.path.exists(path):
            os.replace(path, old)
        os.replace(tmp, path)
        shutil.rmtree(old, ignore_errors=True)
        if "wall_time_s" in state:
            self.update_config(wall_time_before_s=state["wall_time_s"])

    def load_checkpoint(self, venv: Any, algo: type | None = None) -> tuple[Any, Any, dict]:
        """Restore a checkpoint onto ``venv`` (the raw training envs), and torch's RNG.

        Returns:
            ``(model, wrapped_venv, state)``: the model attached to ``venv`` wrapped in its
            saved normalization, and the ``state`` dict given to :meth:`save_checkpoint`.

        Raises:
            RunDirError: If there is no checkpoint, or a file of it is missing or damaged.
        """
        from codesign.envs import DesignVecNormalize

        algo = algo or self.learner_class()
        advice = "The checkpoint cannot be restored; start the run again in a new --out."
        state = read_json(self._checkpoint_file(STATE), advice)
        buffer = os.path.join(self.checkpoint_dir, REPLAY_BUFFER)
        try:
            wrapped = DesignVecNormalize.load(self._checkpoint_file(VEC_NORMALIZE), venv)
            model = algo.load(self._checkpoint_file(MODEL), env=wrapped, device="cpu")
            if os.path.exists(buffer):
                model.load_replay_buffer(buffer)
            rng_state = torch.load(self._checkpoint_file(TORCH_RNG))
        except (EOFError, pickle.UnpicklingError, zipfile.BadZipFile, RuntimeError) as err:
            raise RunDirError(f"{self.checkpoint_dir} is damaged ({err}). {advice}") from None
        torch.set_rng_state(rng_state)
        return model, wrapped, state

    def learner_class(self) -> type:
        """The class of the run's learner (``algo`` in its settings; PPO in directories made
        before there was a choice)."""
        from codesign.presets import DEFAULT_ALGO, get_learner

        return get_learner(self.settings().get("algo", DEFAULT_ALGO)).load()

    def load_policy(self, algo: type | None = None) -> tuple[Any, Any]:
        """The run's final policy: ``(model, normalizer)``, with no env attached.

        ``normalizer`` holds the observation statistics of training (a
        :class:`~codesign.envs.DesignVecNormalize` without envs, or None); pass both to
        :func:`codesign.evaluation.policy_actor`.

        Raises:
            RunDirError: If the directory holds no policy (an unfinished run, or a baseline
                sweep, whose policies are its trials'), or a policy file is damaged.
        """
        self._require_dir()
        if not self.has_checkpoint:
            if os.path.exists(self.file(SWEEP)):
                raise RunDirError(
                    f"{self.path} is a baseline sweep directory: its policies are its trials' "
                    f"(gym-morph 0.1.0 kept none); give a trial's directory ({TRIALS}/tNNN, its "
                    "best trial's is in final.json) or a co-design run directory"
                )
            raise RunDirError(
                f"{self.path} has no {CHECKPOINT}/ folder, so no policy to load; is it a run "
                "directory of `codesign train`?"
            )
        algo = algo or self.learner_class()
        advice = "The policy cannot be loaded; run the training again."
        try:
            model = algo.load(self._checkpoint_file(MODEL), device="cpu")
            normalizer = None
            if os.path.exists(os.path.join(self.checkpoint_dir, VEC_NORMALIZE)):
                with open(self._checkpoint_file(VEC_NORMALIZE), "rb") as f:
                    normalizer = pickle.load(f)
        except (EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError) as err:
            raise RunDirError(f"{self.checkpoint_dir} is damaged ({err}). {advice}") from None
        if normalizer is not None:
            normalizer.training = False  # evaluation never moves the statistics
        return model, normalizer

    def _checkpoint_file(self, name: str) -> str:
        path = os.path.join(self.checkpoint_dir, name)
        if not os.path.exists(path):
            raise RunDirError(
                f"{self.checkpoint_dir} is incomplete: no {name}. A checkpoint is replaced "
                "atomically, so it was removed by hand or never written by gym-morph; start the "
                "run again in a new --out"
            )
        return path

    # ------------------------------------------------------------------------- sweeps
    def trial(self, trial: str) -> RunDir:
        """The run directory of trial ``trial`` of this sweep."""
        return RunDir(os.path.join(self.path, TRIALS, trial))

    def sweep_settings(self) -> dict[str, Any] | None:
        """The settings in ``sweep.json``, or None for a new sweep."""
        if not os.path.exists(self.file(SWEEP)):
            return None
        return read_json(
            self.file(SWEEP), "Choose another --out, or delete the sweep to start it again."
        )

    def create_sweep(self, settings: dict[str, Any]) -> None:
        """Make the sweep's folders and write ``sweep.json``."""
        os.makedirs(os.path.join(self.path, TRIALS), exist_ok=True)
        write_json_atomic(self.file(SWEEP), settings)

    def write_failure(self, record: dict[str, Any]) -> None:
        """Record that this trial raised (``failed.json``)."""
        os.makedirs(self.path, exist_ok=True)
        write_json_atomic(self.file(FAILED), record)

    def clear_failure(self) -> None:
        """Forget an earlier failure of this trial (or run)."""
        if os.path.exists(self.file(FAILED)):
            os.remove(self.file(FAILED))

    def write_trials_table(self, rows: list[dict[str, Any]]) -> None:
        """Write ``trials.csv``: one row per trial."""
        with open(self.file(TRIALS_TABLE), "w", newline="", encoding="utf-8") as f:
            writer = csv.DictWriter(f, fieldnames=list(rows[0]) if rows else ["trial"])
            writer.writeheader()
            writer.writerows(rows)

    def write_bayesopt(self, state: dict[str, Any]) -> None:
        """Write ``bayesopt.json``: every evaluated point and value so far."""
        write_json_atomic(self.file(BAYESOPT), state)

    def reevaluation(self) -> dict[str, Any] | None:
        """The sweep's ``reevaluation.json`` (the best trial scored again), or None."""
        if not self.has(REEVALUATION):
            return None
        return read_json(self.file(REEVALUATION), "Delete it: the next run of the sweep redoes it.")

    def write_reevaluation(self, record: dict[str, Any]) -> None:
        """Write ``reevaluation.json`` (atomically)."""
        write_json_atomic(self.file(REEVALUATION), record)

    @property
    def failure(self) -> dict[str, Any] | None:
        """The ``failed.json`` record of a run or trial that raised, or None."""
        if not self.has(FAILED):
            return None
        return read_json(self.file(FAILED), "Delete it: it only records an earlier failure.")

    def record_files(self) -> list[str]:
        """The :data:`RECORD_FILES` this directory holds, and for a finished sweep its best
        trial's ``config.json`` (the full settings and versions), as paths inside it."""
        names = [name for name in RECORD_FILES if self.has(name)]
        if self.has(SWEEP) and self.is_finished:
            best = self.final().extra.get("best_trial")
            if best is not None and self.trial(str(best)).has_config:
                names.append(os.path.join(TRIALS, str(best), CONFIG))
        return names

    def _require_dir(self) -> None:
        if not os.path.isdir(self.path):
            what = "is a file" if os.path.exists(self.path) else "does not exist"
            raise RunDirError(f"{self.path} {what}: give the directory of a run (its --out)")


def run_name(env_id: str, method: str, seed: int) -> str:
    """The folder of one run of a study: ``{env}__{method}__s{seed}``, readable by a person.

    Characters that do not belong in a folder name (the ``:`` of a module-qualified id) become
    ``_``.
    """
    env = re.sub(r"[^A-Za-z0-9._-]", "_", env_id)
    return f"{env}__{method}__s{int(seed)}"


class StudyDir(_Directory):
    """A study directory on disk (``baselines study run``): its runs, its state, its report.

    Args:
        path: The directory (it need not exist yet).
    """

    def run(self, name: str) -> RunDir:
        """The directory of the run ``name`` (see :func:`run_name`)."""
        return RunDir(self.file(name))

    def state(self) -> dict[str, Any] | None:
        """``study.json`` (the validated spec and the status of every run), or None."""
        if not os.path.exists(self.file(STUDY)):
            return None
        return read_json(
            self.file(STUDY), "Delete it: the next `baselines study run` rebuilds it from the runs."
        )

    def create(self, spec_text: str) -> None:
        """Make the directory and keep the spec as given (``spec.toml``)."""
        os.makedirs(self.path, exist_ok=True)
        tmp = f"{self.file(STUDY_SPEC)}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(spec_text)
        os.replace(tmp, self.file(STUDY_SPEC))

    def write_state(self, state: dict[str, Any]) -> None:
        """Write ``study.json`` (atomically)."""
        write_json_atomic(self.file(STUDY), state)

    def figure(self, name: str) -> str:
        """Path of the report's figure ``name`` (:data:`FIG_RETURNS`, ...)."""
        return self.file(name)

    def write_summary(self, text: str) -> str:
        """Write the report's ``summary.md``; return its path."""
        tmp = f"{self.file(SUMMARY)}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(text)
        os.replace(tmp, self.file(SUMMARY))
        return self.file(SUMMARY)

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold ``study.lock`` while working on the study: a second ``baselines study run`` of
        the same directory is refused instead of writing the same runs at the same time.

        Raises:
            RunDirError: If a live process holds the lock.
        """
        path = self.file(STUDY_LOCK)
        if os.path.exists(path):
            try:
                with open(path, encoding="utf-8") as f:
                    pid = int(f.read().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and pid != os.getpid() and _process_alive(pid):
                raise RunDirError(
                    f"{self.path} is being run by another process (pid {pid}); wait for it or "
                    f"stop it. If no such run is going, delete {path}"
                )
        os.makedirs(self.path, exist_ok=True)
        tmp = f"{path}.{os.getpid()}.tmp"
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(str(os.getpid()))
        os.replace(tmp, path)
        try:
            yield
        finally:
            with contextlib.suppress(OSError):
                os.remove(path)


def _process_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True  # alive, but another user's
    return True


def _progress_part(name: str) -> int | None:
    # progress.K.csv -> K
    stem = name[len("progress.") : -len(".csv")]
    if name.startswith("progress.") and name.endswith(".csv") and stem.isdigit():
        return int(stem)
    return None
