"""The MuJoCo Warp physics back end: every body of a batch stepped in one call, on a GPU.

The :class:`~gym_morph.vector.physics.PhysicsBackend` of the ``warp`` engine
(:mod:`gym_morph.vector.engine_registry`), which ``engine="warp"`` picks for every robot: MuJoCo
Warp (``mujoco_warp``, on NVIDIA's Warp) steps all the worlds of one model in one call,
and its model fields whose shape starts with ``*`` (the body poses, masses, inertias, geom sizes
and bounds, ``qpos0`` and what ``mj_setConst`` derives from them) take a leading per-world
dimension: a batch of different bodies of one topology without recompiling.

One source of truth for geometry: every env keeps its own ``MjModel``, into which its
:class:`~gym_morph.build.DesignWriter` writes its design at each reset, as on the other
engines; this back end copies the fields a design changes (:data:`DESIGN_FIELDS`) from that
``MjModel`` into the env's world. Nothing about a body is computed twice.

What differs from the ``mujoco`` engine:

- Warp computes in float32, MuJoCo in float64: trajectories agree to float32's precision and then
  drift apart as any two chaotic simulations do (``tests/gym_morph/vector/test_warp.py`` derives
  its tolerances from that); episode returns of a policy agree in distribution, not bit for bit.
- A simulation that goes unstable (a NaN or a huge acceleration, Warp's ``BADQACC``) counts a
  ``mjWARN_BADQACC`` warning and is reset to its model's reference pose at the end of the env
  step (MuJoCo resets it within the physics step at which it happened); either way the env's
  episode ends with ``sim_unstable``.
- The contact and constraint buffers have a fixed size per world (``mujoco_warp``'s defaults for
  the model); a step that overflows them raises, rather than dropping contacts silently.

Runs are reproducible: the model's ``opt.deterministic`` is ``DeterminismType.ALL`` (contacts
sorted, constraint rows and atomic sums in a fixed order), so the same seed gives the same run on
a GPU as well.

The state lives on the device; after every step its rows come back to the host (the robot's
batched step is numpy), and the rows an env's reset or a hand-out wrote go to the device before
the next one. On a CUDA device the physics steps of an env step run as one captured graph.
"""

from __future__ import annotations

import dataclasses
import importlib.util
from collections.abc import Iterable, Sequence
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from gym_morph.envs.base import INSTABILITY_WARNINGS, MorphMujocoEnv

#: How to install the back end.
INSTALL = 'pip install "gym-morph[warp]"'
#: The import names of the packages it needs (the ``warp`` extra).
REQUIRES = ("warp", "mujoco_warp")

#: The ``MjModel`` fields that a design writes (:class:`~gym_morph.build.DesignWriter.apply`
#: and the ``mj_setConst`` it runs), copied into each env's world. ``tests/gym_morph/vector/
#: test_warp.py`` checks that two designs of every robot differ in no other field but those of
#: :data:`NOT_IN_WARP`.
DESIGN_FIELDS: tuple[str, ...] = (
    "body_pos",
    "body_ipos",
    "body_iquat",
    "body_mass",
    "body_subtreemass",
    "body_inertia",
    "body_invweight0",
    "jnt_pos",
    "dof_invweight0",
    "dof_length",
    "geom_size",
    "geom_pos",
    "geom_quat",
    "geom_rbound",
    "geom_aabb",
    "qpos0",
    "qpos_spring",
    "actuator_acc0",
    "cam_pos0",
    "cam_poscom0",
    "light_poscom0",
)

#: Fields a design changes that MuJoCo Warp's physics does not read: ``bvh_aabb`` (the static
#: bounding volumes, for rendering; collisions use the geoms' own bounds), ``dof_M0`` (not in its
#: model). ``stat.meaninertia`` changes too: Warp scales its solver per world instead.
NOT_IN_WARP: tuple[str, ...] = ("bvh_aabb", "dof_M0")

# The state of a simulation, as the host holds it per world (``time`` and ``ctrl`` besides).
_STATE = ("qpos", "qvel", "act", "qacc_warmstart")
_BADQACC = int(mujoco.mjtWarning.mjWARN_BADQACC)


def warp_available() -> bool:
    """Whether MuJoCo Warp is installed (the ``warp`` extra)."""
    return all(importlib.util.find_spec(name) is not None for name in REQUIRES)


def _import_warp() -> tuple[Any, Any]:
    if not warp_available():
        raise ImportError(
            f'engine="warp" needs MuJoCo Warp, which is not installed: {INSTALL} '
            '(or use engine="mujoco", the default)'
        )
    import mujoco_warp
    import warp

    return warp, mujoco_warp


def resolve_device(device: str | None) -> Any:
    """Warp's device ``device`` (``"cpu"``, ``"cuda"``, ``"cuda:0"``; None: Warp's preferred
    one, a GPU where there is one), refused with the devices there are if there is no such."""
    wp, _ = _import_warp()
    if device is not None and not isinstance(device, str):
        raise ValueError(f"device={device!r} must be a Warp device name such as 'cpu' or 'cuda:0'")
    try:
        return wp.get_preferred_device() if device is None else wp.get_device(device)
    except (RuntimeError, ValueError) as err:
        names = ", ".join(repr(d.alias) for d in wp.get_devices())
        raise ValueError(f"device={device!r}: {err}; this machine has {names}") from None


class WarpPhysics:
    """Steps the envs' simulations as the worlds of one MuJoCo Warp model, on one device.

    A :class:`~gym_morph.vector.physics.PhysicsBackend`: :attr:`arrays` holds, per env, float64
    copies of the fields the robot's step reads and MuJoCo's three instability counters, current
    after every step and reset. :meth:`sync` writes an env's state into its own ``MjData`` (and runs
    ``mj_forward`` and ``mj_rnePostConstraint``) before the env is handed out; its ``MjData``
    is taken back before the next step, so that a state written to it is the simulation's.

    Args:
        envs: The envs of the batch (one class, one set of arguments).
        fields: The ``MjData`` fields the robot's batched step reads.
        n_threads: Ignored: Warp's CPU device runs on the calling thread (kept for the
            interface; :attr:`n_threads` is 1).
        device: Warp's device, from :func:`resolve_device`.
    """

    arrays: dict[str, NDArray]
    n_threads: int

    @classmethod
    def supports(cls, fields: frozenset[str]) -> bool:
        """Any fields: they are read from Warp's data after each step (``cfrc_ext`` and
        ``cfrc_int`` after ``rne_postconstraint``, which the step runs when the robot reads
        them)."""
        return True

    def __init__(
        self,
        envs: Sequence[MorphMujocoEnv],
        fields: Iterable[str],
        n_threads: int,
        device: Any,
    ) -> None:
        wp, mjw = _import_warp()
        self._wp, self._mjw = wp, mjw
        self._envs = list(envs)
        self.device = device
        self.n_threads = 1
        n = len(self._envs)
        self.n = n
        first = self._envs[0]
        model = first.model
        self._frame_skip = first.frame_skip
        fields = tuple(fields)
        self._fields = tuple(f for f in fields if f not in _STATE)
        self._post_constraint = "cfrc_ext" in fields or "cfrc_int" in fields
        batched = {
            f.name
            for f in dataclasses.fields(mjw.Model)
            if getattr(f.type, "shape", ("",))[:1] == ("*",)
        }
        self._design_fields = [f for f in DESIGN_FIELDS if f in batched]
        with wp.ScopedDevice(device):
            self._model = mjw.put_model(model, batch_sizes=dict.fromkeys(self._design_fields, n))
            self._data = mjw.make_data(model, nworld=n)
        # The same seed gives the same run on a GPU too: contacts sorted, constraint rows in a
        # canonical order, atomic sums in a fixed order (Warp's CPU device is serial anyway).
        self._model.opt.deterministic = int(mjw.DeterminismType.ALL)
        # Host mirrors: the design fields in Warp's layout (float32), the state in float64.
        self._model_host = {
            name: np.zeros(self._host_shape(getattr(self._model, name)), np.float32)
            for name in self._design_fields
        }
        self._state = {name: np.zeros((n, getattr(first.data, name).size)) for name in _STATE}
        self._time = np.zeros(n)
        self._ctrl = np.zeros((n, model.nu))
        self.arrays: dict[str, NDArray] = {"qpos": self._state["qpos"], "qvel": self._state["qvel"]}
        for name in self._fields:
            self.arrays[name] = np.zeros((n, *getattr(first.data, name).shape))
        self.arrays["warnings"] = np.zeros((n, first._instability_counts.size), np.int64)
        self._designs: list[NDArray | None] = [None] * n
        self._lent = np.zeros(n, np.bool_)
        self._stale = np.zeros(n, np.bool_)  # the device's world is ahead of the env's MjData
        self._state_dirty = True
        self._model_dirty = True
        self._graph = None
        self._stepped = False
        # Warp's overflow bits, read after every step: a bad qacc, and the buffers running full.
        types = mjw.OverflowType
        self._badqacc = int(types.BADQACC)
        self._full = int(
            types.NEFC | types.NJMAX_NNZ | types.BROADPHASE | types.NARROWPHASE | types.CCD
        )
        for i in range(n):
            self.gather(i)

    @staticmethod
    def _host_shape(array: Any) -> tuple[int, ...]:
        return (*array.shape, *getattr(array.dtype, "_shape_", ()))

    # ----------------------------------------------------------------------------- the rows
    def gather(self, i: int) -> None:
        """Write env ``i``'s state (and its body, if it changed) into its row, after its reset
        or a hand-out."""
        env = self._envs[i]
        data = env.data
        for name in _STATE:
            self._state[name][i] = getattr(data, name)
        self._time[i] = data.time
        self._ctrl[i] = data.ctrl
        for name in self._fields:
            self.arrays[name][i] = getattr(data, name)
        self.arrays["warnings"][i] = env._instability_counts
        self._stale[i] = False
        design = env.design
        if self._designs[i] is None or not np.array_equal(design, self._designs[i]):
            for name in self._design_fields:
                target = self._model_host[name]
                target[i] = np.reshape(getattr(env.model, name), target.shape[1:])
            self._designs[i] = design.copy()
            self._model_dirty = True
        self._state_dirty = True

    def _upload(self) -> None:
        if self._model_dirty:
            for name in self._design_fields:
                getattr(self._model, name).assign(self._model_host[name])
            self._model_dirty = False
        if self._state_dirty:
            d = self._data
            for name in _STATE:
                if self._state[name].shape[1]:
                    getattr(d, name).assign(self._state[name].astype(np.float32))
            d.time.assign(self._time.astype(np.float32))
            self._state_dirty = False

    def _download(self) -> None:
        d = self._data
        for name in _STATE:
            if self._state[name].shape[1]:
                self._state[name][...] = getattr(d, name).numpy()
        self._time[...] = d.time.numpy()
        for name in self._fields:
            target = self.arrays[name]
            target[...] = getattr(d, name).numpy().reshape(target.shape)

    # ---------------------------------------------------------------------------- the step
    def _physics(self) -> None:
        mjw = self._mjw
        for _ in range(self._frame_skip):
            mjw.step(self._model, self._data)
        if self._post_constraint:
            mjw.rne_postconstraint(self._model, self._data)

    def launch(self) -> None:
        """One env step's physics of every world, on the device, without host copies: the
        captured graph on a CUDA device (captured at the second call, once the first has
        compiled the kernels), the calls themselves elsewhere. Asynchronous on a GPU."""
        wp = self._wp
        with wp.ScopedDevice(self.device):
            if self._graph is not None:
                wp.capture_launch(self._graph)
            elif self._stepped and self.device.is_cuda:
                with wp.ScopedCapture() as capture:
                    self._physics()
                self._graph = capture.graph
                wp.capture_launch(self._graph)
            else:
                self._physics()
        self._stepped = True

    def step(self, actions: NDArray, ids: Sequence[int] | None = None) -> None:
        """Step envs ``ids`` (all by default) by one env step each, with ``actions[i]``.

        Warp steps every world; the rows of the others are put back as they were.
        """
        wp = self._wp
        keep = None
        if ids is not None:
            rows = np.ones(self.n, np.bool_)
            rows[np.asarray(ids, dtype=np.int64)] = False
            keep = self._copy_rows(rows)
            self._ctrl[~rows] = actions[~rows]
        else:
            self._ctrl[...] = actions
        with wp.ScopedDevice(self.device):
            self._upload()
            self._data.ctrl.assign(self._ctrl.astype(np.float32))
            self._data.overflow.zero_()
            self.launch()
            overflow = self._data.overflow.numpy()
            self._download()
        self._check_capacity(overflow)
        bad = ((overflow & self._badqacc) != 0) | ~(
            np.isfinite(self._state["qpos"]).all(axis=1) & np.isfinite(self._state["qvel"]).all(1)
        )
        if keep is None:
            self._stale[...] = True
        else:
            self._stale[~keep[0]] = True
        for i in np.flatnonzero(bad).tolist():
            self._reset_unstable(i)
        if keep is not None:
            self._restore_rows(*keep)

    def _check_capacity(self, overflow: NDArray) -> None:
        worlds = np.flatnonzero(overflow & self._full)
        if worlds.size:
            types = self._mjw.OverflowType
            flags = [f.name for f in types if f.value & self._full & int(overflow[worlds[0]])]
            raise RuntimeError(
                f"MuJoCo Warp's contact or constraint buffers overflowed in {worlds.size} "
                f"world(s) (env {int(worlds[0])}: {', '.join(flags)}); the batch's state is no "
                "longer the simulation's: reset the vector env. A body this far out of its "
                "robot's design space is not supported on the warp engine"
            )

    def _reset_unstable(self, i: int) -> None:
        # As MuJoCo does on a bad qacc: a warning, and the data reset to the model's defaults.
        env = self._envs[i]
        mujoco.mj_resetData(env.model, env.data)
        mujoco.mj_forward(env.model, env.data)
        mujoco.mj_rnePostConstraint(env.model, env.data)
        counts = self.arrays["warnings"][i].copy()
        self.gather(i)
        counts[_BADQACC - INSTABILITY_WARNINGS.start] += 1
        self.arrays["warnings"][i] = counts

    def _copy_rows(self, rows: NDArray[np.bool_]) -> tuple[NDArray, dict[str, NDArray]]:
        saved = {name: array[rows].copy() for name, array in self._state.items()}
        saved["time"] = self._time[rows].copy()
        for name in self._fields:
            saved["field:" + name] = self.arrays[name][rows].copy()
        return rows, saved

    def _restore_rows(self, rows: NDArray[np.bool_], saved: dict[str, NDArray]) -> None:
        for name, array in self._state.items():
            array[rows] = saved[name]
        self._time[rows] = saved["time"]
        for name in self._fields:
            self.arrays[name][rows] = saved["field:" + name]
        self._state_dirty = True

    # ------------------------------------------------------------------- hand-outs, closing
    def reclaim(self) -> None:
        """Before a step: an env handed out since the last one may have had its state written
        (``set_state``, a write to its data); its row takes its ``MjData`` again."""
        if self._lent.any():
            for i in np.flatnonzero(self._lent).tolist():
                self.gather(i)
            self._lent[...] = False

    def sync(self, i: int) -> None:
        """Bring env ``i``'s own ``MjData`` up to its simulation's (the whole world, derived
        fields too, as Warp left them; ``cfrc_ext`` by ``mj_rnePostConstraint`` as
        ``MujocoEnv.do_simulation`` does) before it is handed out."""
        self._lent[i] = True
        if not self._stale[i]:
            return
        env = self._envs[i]
        data = env.data
        self._mjw.get_data_into(data, env.model, self._data, world_id=i)
        # The state in float64 (the same values), and what the host wrote since the step.
        for name in _STATE:
            getattr(data, name)[:] = self._state[name][i]
        data.time = self._time[i]
        data.ctrl[:] = self._ctrl[i]
        if not self._post_constraint:
            mujoco.mj_rnePostConstraint(env.model, data)
        self._stale[i] = False

    def close(self) -> None:
        """Free the device's arrays."""
        self._graph = self._model = self._data = None


#: The name of the previous release (kept importing).
_WarpPhysics = WarpPhysics
