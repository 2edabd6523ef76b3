"""Run directories: the one place that knows the files of a run and their formats.

A run directory (``codesign train``, a baseline's trial, a retrain) holds plain files::

    config.json            every setting, package versions, seed, command line (codesign.config)
    progress.csv           SB3's log (rollout/, train/, design/ keys); progress.K.csv before resumes
    episodes.csv           every training episode: step, component, return, length, design
    design_history.jsonl   (co-design) the distribution after every update, pruning, phase change
    design_trend.csv       (an exported co-design run) the history's marginals, in its place
    curve.csv              (an exported run) its learning curve, thinned, in progress.csv's place
    histograms.jsonl       (co-design) reward-histogram samples: designs and their returns
    checkpoint/            the latest checkpoint, replaced atomically (codesign.checkpoint)
    final.json             the result (codesign.record.RunResult): design, return, steps used
    failed.json            (a trial or a study's run that raised) what it raised
    ranking.json           (a ranking run) its candidate bodies, their round scores, the winner
    gait.mp4, gait.png, design_evolution.png
                           pictures (``codesign render``, the demo)

Sweep and study directories are the baselines' (:mod:`baselines.sweepdir`,
:mod:`baselines.studydir`); they build on :class:`RunDir`. The learning curve and the design
distribution over training, and the files an exported study keeps of them, are the report's
(:mod:`baselines.curves`). Writes that must survive a crash are
atomic (write, then rename); a missing or damaged file raises :class:`RunDirError`, which names
the file, says what is wrong and what to do.
"""

from __future__ import annotations

import csv
import json
import os
from typing import Any

from codesign.record import RunResult

CONFIG = "config.json"
FINAL = "final.json"
PROGRESS = "progress.csv"
EPISODES = "episodes.csv"
DESIGN_HISTORY = "design_history.jsonl"
HISTOGRAMS = "histograms.jsonl"
CHECKPOINT = "checkpoint"
MODEL = "model.zip"
VEC_NORMALIZE = "vecnormalize.pkl"
STATE = "state.json"
TORCH_RNG = "torch_rng.pt"
REPLAY_BUFFER = "replay_buffer.pkl"
FAILED = "failed.json"
#: A ranking run's candidates, their round scores and the winner (:mod:`codesign.ranking`).
RANKING = "ranking.json"
GAIT_VIDEO = "gait.mp4"
GAIT_FILMSTRIP = "gait.png"
DESIGN_EVOLUTION = "design_evolution.png"
#: The small files that record what a run was and found (no policies, logs or curves): what a
#: committed study keeps of each run.
RECORD_FILES = (CONFIG, FINAL, FAILED, RANKING)


class RunDirError(ValueError):
    """A run, sweep or study directory is missing, unfinished, damaged or of another kind."""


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


class Directory:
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


class RunDir(Directory):
    """A run directory on disk.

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
        self.require_dir()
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
        """The env keywords the run was made with (``config.json``).

        Directories written before env keywords existed were made without any: ``{}``.
        """
        return dict(self.config().get("env_kwargs") or {})

    def settings(self) -> dict[str, Any]:
        """Every setting of the run (a saved :class:`~codesign.presets.Preset`, as a dict).

        Raises:
            RunDirError: If the directory is not a run directory.
        """
        return dict(self.config()["preset"])

    def code(self) -> dict[str, Any] | None:
        """The gym-morph commit the run ran on (``config.json``'s ``code``: ``commit`` and
        ``dirty``), or None where it recorded none.

        Raises:
            RunDirError: If the directory is not a run directory.
        """
        return self.config().get("code")

    def versions(self) -> dict[str, str] | None:
        """The package versions the run was made with (``config.json``'s ``versions``), or None
        where it recorded none.

        Raises:
            RunDirError: If the directory is not a run directory.
        """
        return self.config().get("versions")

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

    @property
    def is_started(self) -> bool:
        """Whether the directory holds a run that was started (its ``config.json``)."""
        return self.has_config

    def final(self) -> RunResult:
        """The run's result, from ``final.json``.

        Raises:
            RunDirError: If the run has not finished, or the file is damaged.
        """
        self.require_dir()
        if not self.is_finished:
            if self.is_started:
                raise RunDirError(
                    f"{self.path} is not a finished run: no {FINAL}; is the run still going or "
                    "was it killed? resume it by repeating its command (codesign train: with "
                    "--resume)"
                )
            raise RunDirError(
                f"{self.path} is not a finished run: no {FINAL} and no {CONFIG} (it is not a "
                "run directory of gym-morph)"
            )
        record = read_json(self.file(FINAL), self.final_advice())
        try:
            return RunResult.from_dict(record, run_dir=self.path)
        except ValueError as err:
            raise RunDirError(f"{self.file(FINAL)}: {err}") from None

    def final_advice(self) -> str:
        """What to do about a damaged ``final.json``: re-make it from the checkpoint where
        there is one (``codesign eval RUN_DIR --rewrite-final``), else run again."""
        if self.has_checkpoint:
            return (
                f"Re-make it from the run's checkpoint: codesign eval {self.path} "
                "--rewrite-final (it scores the final policy again by the run's protocol)"
            )
        return "The run keeps no checkpoint to re-make it from; run it again."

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
        return [record for _, record in _json_lines(path)]

    def truncate_records(self, name: str, after_timestep: int) -> int:
        """Drop the records of the JSON-lines file ``name`` made after step ``after_timestep``
        (their ``timesteps`` field), and a last line cut short (a process killed while
        appending): a run resumed from a checkpoint runs those steps again, and records them
        again.

        Returns:
            The number of records dropped.

        Raises:
            RunDirError: If a line before the last is damaged.
        """
        path = self.file(name)
        if not os.path.exists(path):
            return 0
        lines = _json_lines(path, cut_short_ok=True)
        kept = [line for line, record in lines if record.get("timesteps", 0) <= after_timestep]
        with open(path, encoding="utf-8") as f:
            dropped = sum(1 for line in f if line.strip()) - len(kept)
        if dropped:
            tmp = f"{path}.tmp"
            with open(tmp, "w", encoding="utf-8") as f:
                f.write("".join(line + "\n" for line in kept))
            os.replace(tmp, path)
        return dropped

    def training_progress(self) -> list[dict[str, str]]:
        """The learning curve's rows (a sweep's are its best trial's: see
        :class:`baselines.sweepdir.SweepDir`)."""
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
        """The checkpoint folder (written and read by :mod:`codesign.checkpoint`)."""
        return self.file(CHECKPOINT)

    @property
    def has_checkpoint(self) -> bool:
        """Whether a checkpoint exists."""
        return os.path.isdir(self.checkpoint_dir)

    # ------------------------------------------------------------------------ failures
    def write_failure(self, record: dict[str, Any]) -> None:
        """Record that this run (a trial, a study's run) raised (``failed.json``)."""
        os.makedirs(self.path, exist_ok=True)
        write_json_atomic(self.file(FAILED), record)

    def clear_failure(self) -> None:
        """Forget an earlier failure of this run."""
        if os.path.exists(self.file(FAILED)):
            os.remove(self.file(FAILED))

    @property
    def failure(self) -> dict[str, Any] | None:
        """The ``failed.json`` record of a run that raised, or None."""
        if not self.has(FAILED):
            return None
        return read_json(self.file(FAILED), "Delete it: it only records an earlier failure.")

    def record_files(self) -> list[str]:
        """The :data:`RECORD_FILES` this directory holds, as paths inside it."""
        return [name for name in RECORD_FILES if self.has(name)]

    def require_dir(self) -> None:
        """Raise :class:`RunDirError` unless the directory exists."""
        if not os.path.isdir(self.path):
            what = "is a file" if os.path.exists(self.path) else "does not exist"
            raise RunDirError(f"{self.path} {what}: give the directory of a run (its --out)")


def _json_lines(path: str, cut_short_ok: bool = False) -> list[tuple[str, dict[str, Any]]]:
    """Each non-empty line of the JSON-lines file ``path`` with its record; with
    ``cut_short_ok``, a last line that does not parse (a process killed while appending) is left
    out.

    Raises:
        RunDirError: If another line is damaged.
    """
    with open(path, encoding="utf-8") as f:
        lines = [(n, line.rstrip("\n")) for n, line in enumerate(f, start=1) if line.strip()]
    out = []
    for i, (number, line) in enumerate(lines):
        try:
            out.append((line, json.loads(line)))
        except json.JSONDecodeError as err:
            if cut_short_ok and i == len(lines) - 1:
                break
            raise RunDirError(
                f"{path} is damaged at line {number} ({err}); delete that line to read the others"
            ) from None
    return out


def _progress_part(name: str) -> int | None:
    # progress.K.csv -> K
    stem = name[len("progress.") : -len(".csv")]
    if name.startswith("progress.") and name.endswith(".csv") and stem.isdigit():
        return int(stem)
    return None
