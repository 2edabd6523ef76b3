"""The ``mujoco.batch`` physics back end: every env's simulation stepped in one native call.

A :class:`~gym_morph.vector.physics.PhysicsBackend` of the ``mujoco`` engine
(:mod:`gym_morph.vector.engine_registry`), for the robots whose step reads only the simulation's
state (the Hopper and the Walker): ``mujoco.batch`` (one ``MjData`` per env, each on its env's
``MjModel``, stepped with the frame skip on native threads without the GIL).

Why not ``mujoco.rollout``: it restarts every call from the physics state without the solver's
warm start and keeps no ``MjData`` per env, so its trajectories leave the env's (after 500 steps
of 8 random bodies, qpos differed by 2e-10 for the Hopper, 3e-6 for the Walker and 2.7 for the
Ant, ``benchmarks/vec_throughput.py``). ``mujoco.batch`` holds each simulation as its
integration state (warm start included) and is exact; its envs' own ``MjData`` are brought up
to date only when an env is handed out (rendering, ``get_attr``, ``env_method``), and what is
written to them there is where the next step starts, as on DummyVecEnv.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import mujoco
import numpy as np
from mujoco import batch as mj_batch
from numpy.typing import NDArray

from gym_morph.envs.base import INSTABILITY_WARNINGS, MorphMujocoEnv

# The MjData fields that a ``mujoco.batch`` state row holds: a step that reads only these can run
# on the batch (its bound views of them are live, and a reset writes them with the row).
_STATE_FIELDS = frozenset(("qpos", "qvel", "act", "ctrl", "qacc_warmstart", "time"))
_INTEGRATION = mujoco.mjtState.mjSTATE_INTEGRATION


class BatchedPhysics:
    """Steps the envs' simulations in one native call per step: ``mujoco.batch``.

    A persistent :class:`mujoco.batch.Batch` keeps one ``MjData`` per env, runs each env on its
    own ``MjModel`` (``set_models``: a design written in place is the batch's at once), and
    holds each simulation as its ``mjSTATE_INTEGRATION`` row (positions, velocities, controls,
    the solver's warm start), which makes it bit-identical to ``mj_step`` on each env's own
    ``MjData``. A step writes the controls into the rows and calls ``Batch.step`` with the frame
    skip, on ``n_threads`` native threads without the GIL. :attr:`arrays` are the batch's live
    views of the rows (the robot's step reads only row fields) and of its warning counters.

    The envs' own ``MjData`` fall behind while the batch steps: :meth:`sync` copies a
    simulation's whole ``MjData`` back (and runs ``mj_rnePostConstraint``, as
    ``MujocoEnv.do_simulation`` does) before the env is handed out (rendering, ``get_attr``,
    ``env_method``), and the next step starts from the env's ``MjData``, so that a state
    written to it there (``set_state``, a write to ``data.qvel``) is the simulation's, as on
    DummyVecEnv. :meth:`gather` writes an env's state into its row after the env's own reset.
    ``mj_rnePostConstraint`` is not run per step: no row field depends on it.

    Args:
        envs: The envs of the batch (one class, one set of arguments).
        fields: The ``MjData`` fields the robot's batched step reads (state-row fields only:
            :meth:`supports`).
        n_threads: Native threads of the batch (the caller's included).
        device: None: it runs on the CPU (the ``mujoco`` engine takes no device).
    """

    arrays: dict[str, NDArray]
    n_threads: int

    @classmethod
    def supports(cls, fields: frozenset[str]) -> bool:
        """Whether every field of ``fields`` is in a ``mujoco.batch`` state row (the Hopper's
        and the Walker's step; the Ant's reads ``cfrc_ext`` and ``xpos``)."""
        return set(fields) <= _STATE_FIELDS

    def __init__(
        self,
        envs: Sequence[MorphMujocoEnv],
        fields: Iterable[str],
        n_threads: int,
        device: Any = None,
    ) -> None:
        self._envs = list(envs)
        self._models = [env.model for env in self._envs]
        self._frame_skip = self._envs[0].frame_skip
        n = len(self._envs)
        self._batch = mj_batch.Batch(self._models[0], n, nthread=n_threads, persistent=True)
        self._batch.set_models(self._models)
        self._state = self._batch.state
        self._ctrl = self._batch.bind("ctrl")
        # (n, warnings, 2): each simulation's MjData.warning (lastinfo, number), writable.
        self._warning = self._batch.warning
        self.arrays: dict[str, NDArray] = {name: self._batch.bind(name) for name in fields}
        self.arrays["warnings"] = self._warning[:, INSTABILITY_WARNINGS, 1]
        self._stale = np.zeros(n, np.bool_)
        self._lent = np.zeros(n, np.bool_)
        self._models_edited = False
        self.n_threads = n_threads
        for i in range(n):
            self.gather(i)

    def gather(self, i: int) -> None:
        """Write env ``i``'s state into its row (after its reset, which may switch design)."""
        env = self._envs[i]
        mujoco.mj_getState(env.model, env.data, self._state[i], _INTEGRATION)
        # MuJoCo's reset zeroes the counters; the row does not hold them.
        self._warning[i, :, 0] = env.data.warning.lastinfo
        self._warning[i, :, 1] = env.data.warning.number
        self._stale[i] = False
        # The batch reads the models in place, but asks to be given them again after an edit.
        self._models_edited = True

    def step(self, actions: NDArray, ids: Sequence[int] | None = None) -> None:
        """Step envs ``ids`` (all by default) by one env step each, with ``actions[i]``."""
        if self._models_edited:
            self._batch.set_models(self._models)
            self._models_edited = False
        if ids is None:
            self._ctrl[...] = actions
            self._batch.step(nstep=self._frame_skip)
            self._stale[...] = True
        else:
            rows = np.asarray(ids, dtype=np.int64)
            self._ctrl[rows] = actions[rows]
            self._batch.step(rows, nstep=self._frame_skip)
            self._stale[rows] = True

    def reclaim(self) -> None:
        """Before a step: an env handed out since the last one may have had its state written
        (``set_state``, a write to its data); its row takes its ``MjData`` again (the row
        itself, if untouched)."""
        if self._lent.any():
            for i in np.flatnonzero(self._lent).tolist():
                self.gather(i)
            self._lent[...] = False

    def sync(self, i: int) -> None:
        """Bring env ``i``'s own ``MjData`` up to its simulation's (whole, derived fields too),
        before it is handed out; the next step starts from that ``MjData`` (with any change made
        to it in the meantime)."""
        self._lent[i] = True
        if self._stale[i]:
            env = self._envs[i]
            self._batch.get_data(i, env.data)
            mujoco.mj_rnePostConstraint(env.model, env.data)
            self._stale[i] = False

    def close(self) -> None:
        """Free the batch and stop its threads (its views keep it alive: they go too)."""
        self._batch = self._state = self._ctrl = self._warning = None
        self.arrays = {}


#: The name of the previous release (kept importing).
_BatchedPhysics = BatchedPhysics
