"""Study directories (``baselines study run``): their runs, their state, their report.

A study directory holds::

    study.json             the validated spec, and the status of every run
    spec.toml              the spec as given
    study.lock             the process id of the ``baselines study run`` working on it
    {env}__{method}__s{seed}/   each run: a run directory or a sweep directory (or failed.json)
    summary.md, fig3.png, designs.png, learning_curves.png
                           the report (``baselines study report``)
"""

from __future__ import annotations

import contextlib
import os
import re
from collections.abc import Iterator
from typing import Any

from baselines.sweepdir import open_run
from codesign.rundir import Directory, RunDir, RunDirError, read_json, write_json_atomic

STUDY = "study.json"
STUDY_SPEC = "spec.toml"
STUDY_LOCK = "study.lock"
SUMMARY = "summary.md"
#: The report's figures: each seed's final return per method (the paper's Fig. 3), the final
#: designs across seeds, the learning curves, the design distributions over training.
FIG_RETURNS = "fig3.png"
FIG_DESIGNS = "designs.png"
FIG_CURVES = "learning_curves.png"
FIG_TRENDS = "design_trends.png"


def run_name(env_id: str, method: str, seed: int) -> str:
    """The folder of one run of a study: ``{env}__{method}__s{seed}``, readable by a person.

    Characters that do not belong in a folder name (the ``:`` of a module-qualified id) become
    ``_``.
    """
    env = re.sub(r"[^A-Za-z0-9._-]", "_", env_id)
    return f"{env}__{method}__s{int(seed)}"


class StudyDir(Directory):
    """A study directory on disk (``baselines study run``): its runs, its state, its report.

    Args:
        path: The directory (it need not exist yet).
    """

    def run(self, name: str) -> RunDir:
        """The directory of the run ``name`` (see :func:`run_name`): a run or a sweep."""
        return open_run(self.file(name))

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

    def check_unlocked(self) -> None:
        """Raise unless no other live process holds ``study.lock``.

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

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold ``study.lock`` while working on the study: a second ``baselines study run`` of
        the same directory is refused instead of writing the same runs at the same time.

        Raises:
            RunDirError: If a live process holds the lock.
        """
        path = self.file(STUDY_LOCK)
        self.check_unlocked()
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
