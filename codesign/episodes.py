"""The training-episode log: every finished training episode of a run, in ``episodes.csv``.

One row per episode, appended as the run goes::

    timestep,component,return,length,torso_length,torso_radius,...
    2048,3,18.5234,21,-0.1234,0.5021,...

- ``timestep``: the learner's step count when the episode ended;
- ``component``: the mixture component its design was drawn from, or :data:`NO_COMPONENT`
  (-1) for a design that was not drawn (the fine-tuning phase's mode design);
- ``return``: Monitor's raw return (``info["episode"]["r"]``, never a normalized reward);
- ``length``: its steps;
- then the design, one column per parameter, in normalized units (-1 and +1 at the bounds,
  :meth:`gym_morph.DesignSpace.normalize`).

These are training episodes: their actions are sampled from the policy, and each design is run
once. :func:`codesign.plots.plot_reward_histograms` draws the reward-histogram evolution from them
when a run recorded no evaluation histograms (the ``default`` preset's ``histogram_every=0``).
"""

from __future__ import annotations

import io
import math
import os
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from stable_baselines3.common.callbacks import BaseCallback

from codesign.rundir import EPISODES, RunDir, RunDirError
from gym_morph import DesignSpace

#: The ``component`` of an episode whose design was not drawn from the mixture.
NO_COMPONENT = -1
#: The columns before the design's.
FIELDS = ("timestep", "component", "return", "length")
_DTYPES = (np.int64, np.int64, np.float64, np.int64)


class EpisodeLog(BaseCallback):
    """Appends every finished training episode to the run directory's ``episodes.csv``.

    It looks at the infos of the envs whose ``dones`` are true only, keeps their rows in
    memory and appends them at the end of each rollout (and of training). At the start of
    training it drops the rows of episodes that ended after the learner's step count
    (:meth:`truncate`): a resumed run runs those steps again from its checkpoint.

    Args:
        run_dir: The run directory (made on the first write if it does not exist).
        space: The env's design space: the names of the design columns and the normalization.
        verbose: SB3 verbosity.
    """

    def __init__(self, run_dir: str | RunDir, space: DesignSpace, verbose: int = 0) -> None:
        super().__init__(verbose)
        self.run = RunDir(run_dir)
        self.space = space
        self.header = ",".join((*FIELDS, *space.names))
        self._width = len(FIELDS) + space.dim
        self._rows: list[str] = []

    @property
    def path(self) -> str:
        """The ``episodes.csv`` written."""
        return self.run.file(EPISODES)

    def truncate(self, after_timestep: int) -> int:
        """Drop the rows of episodes that ended after step ``after_timestep``.

        Also drops a last line cut short (a process killed while appending). Call it with the
        checkpoint's step count before a resumed run goes on; training does it by itself at its
        start (with the learner's step count).

        Returns:
            The number of rows dropped.

        Raises:
            RunDirError: If the file's columns are not those of this design space.
        """
        if not os.path.exists(self.path):
            return 0
        with open(self.path, encoding="utf-8", newline="") as f:
            lines = f.read().split("\n")
        # The last element is "" after a final line end, else a line cut short.
        head, rows = (lines[0], lines[1:-1]) if len(lines) > 1 else ("", [])
        if head and head != self.header:
            raise RunDirError(
                f"{self.path} has the columns {head!r}, not {self.header!r} of this run's design "
                "space: it belongs to another run; move it away or choose another run directory"
            )
        kept = [r for r in rows if _row_timestep(r, self._width) <= after_timestep]
        dropped = sum(1 for r in lines[1:] if r) - len(kept)
        if dropped or not head:
            tmp = f"{self.path}.tmp"
            with open(tmp, "w", encoding="utf-8", newline="") as f:
                f.write("".join(line + "\n" for line in [self.header, *kept]))
            os.replace(tmp, self.path)
        return dropped

    def flush(self) -> None:
        """Append the rows kept in memory (with the header first in a new file)."""
        if not self._rows:
            return
        os.makedirs(self.run.path, exist_ok=True)
        new = not os.path.exists(self.path) or os.path.getsize(self.path) == 0
        with open(self.path, "a", encoding="utf-8", newline="") as f:
            f.write((self.header + "\n" if new else "") + "".join(self._rows))
        self._rows.clear()

    def _on_training_start(self) -> None:
        self._rows.clear()
        self.truncate(self.num_timesteps)

    def _on_step(self) -> bool:
        dones = self.locals["dones"]
        if not np.any(dones):
            return True
        infos = self.locals["infos"]
        for i in np.flatnonzero(dones):
            info = infos[i]
            episode, design = info.get("episode"), info.get("design")
            if episode is None or design is None:
                continue  # no Monitor, or an env without the design API
            component = info.get("design_info", {}).get("component", NO_COMPONENT)
            u = ",".join(f"{x:.4f}" for x in self.space.normalize(design))
            self._rows.append(
                f"{self.num_timesteps},{int(component)},{float(episode['r']):.6g},"
                f"{int(episode['l'])},{u}\n"
            )
        return True

    def _on_rollout_end(self) -> None:
        self.flush()

    def _on_training_end(self) -> None:
        self.flush()


def _row_timestep(row: str, width: int) -> float:
    """The timestep of a row of ``episodes.csv``; infinite for a damaged row."""
    if row.count(",") + 1 != width:
        return math.inf
    try:
        return int(row.split(",", 1)[0])
    except ValueError:
        return math.inf


@dataclass(frozen=True)
class Episodes:
    """The rows of an ``episodes.csv``, as arrays (one entry per episode, in order).

    Attributes:
        names: The design parameters, in the order of :attr:`design`'s columns.
        timestep: The learner's step count when each episode ended.
        component: The mixture component its design came from (:data:`NO_COMPONENT`: none).
        returns: Its raw return.
        length: Its steps.
        design: Its design in normalized units, ``(n, len(names))``.
    """

    names: tuple[str, ...]
    timestep: NDArray[np.int64]
    component: NDArray[np.int64]
    returns: NDArray[np.float64]
    length: NDArray[np.int64]
    design: NDArray[np.float64]

    def __len__(self) -> int:
        return len(self.timestep)

    def physical(self, space: DesignSpace) -> NDArray[np.float64]:
        """The designs in physical units, ``(n, dim)``."""
        return space.denormalize(self.design)


def has_episodes(run_dir: str | RunDir) -> bool:
    """Whether the run directory holds an ``episodes.csv`` with at least one episode."""
    path = RunDir(run_dir).file(EPISODES)
    if not os.path.exists(path):
        return False
    with open(path, encoding="utf-8") as f:
        f.readline()
        first = f.readline()
    return first.endswith("\n") and bool(first.strip())


def read_episodes(run_dir: str | RunDir) -> Episodes:
    """The training episodes of a run, from its ``episodes.csv``.

    A last line without its line end (one being appended right now, or cut short by a kill)
    is left out.

    Raises:
        RunDirError: If the file is missing or a line is damaged.
    """
    run = RunDir(run_dir)
    path = run.file(EPISODES)
    if not os.path.exists(path):
        raise RunDirError(
            f"{run.path} has no {EPISODES}: the run recorded no training episodes (runs of "
            "gym-morph before the episode log, or a directory that is not a co-design run)"
        )
    with open(path, encoding="utf-8", newline="") as f:
        lines = f.read().split("\n")
    if len(lines) == 1:  # not even the header is complete: killed at its first append
        return Episodes((), *(np.zeros(0, dtype) for dtype in _DTYPES), np.zeros((0, 0)))
    header, rows = lines[0].split(","), lines[1:-1]
    if tuple(header[: len(FIELDS)]) != FIELDS:
        raise RunDirError(f"{path} is damaged: its header {lines[0]!r} does not start {FIELDS}")
    width = len(header)
    for number, row in enumerate(rows, start=2):
        if row.count(",") + 1 != width:
            raise RunDirError(
                f"{path} is damaged at line {number} ({row!r} does not have {width} columns); "
                "delete that line to read the others"
            )
    if not rows:
        table = np.zeros((0, width))
    else:
        try:
            table = np.loadtxt(io.StringIO("\n".join(rows)), delimiter=",", ndmin=2)
        except ValueError as err:
            raise RunDirError(
                f"{path} is damaged ({err}); delete that line to read the others"
            ) from None
    columns = (table[:, i].astype(dtype) for i, dtype in enumerate(_DTYPES))
    return Episodes(tuple(header[len(FIELDS) :]), *columns, table[:, len(FIELDS) :])
