"""The physics back end of the batched vector envs: what the engine asks of one (a Protocol).

A back end steps the simulations of one batch of Morph envs and keeps, in ``(n, ...)`` arrays,
the ``MjData`` fields that the robot's batched step (:class:`~gym_morph.envs.base.BatchStep`)
reads. The engine (:class:`~gym_morph.vector.engine.Batch`) uses exactly the members of
:class:`PhysicsBackend`, and nothing else; an engine of the registry
(:mod:`gym_morph.vector.engine_registry`) names the back-end classes it runs on. The shipped ones
are :class:`~gym_morph.vector.batched_physics.BatchedPhysics` (``mujoco.batch``),
:class:`~gym_morph.vector.threaded_physics.ThreadedPhysics` (``mj_step`` on a thread pool) and
:class:`~gym_morph.vector.warp_physics.WarpPhysics` (MuJoCo Warp).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol, runtime_checkable

from numpy.typing import NDArray


@runtime_checkable
class PhysicsBackend(Protocol):
    """Steps the simulations of a batch of Morph envs (one class, one set of arguments).

    A back-end class is built by its engine as ``Backend(envs, fields, n_threads, device)``:
    the envs of the batch, the ``MjData`` fields their robot's batched step reads
    (``BatchStep.fields``), the threads it may use (at least 1, at most one per env) and the
    engine's device (what the engine's ``resolve_device`` returned; None for an engine that
    takes no device). The constructor gathers every env (as :meth:`gather` does).

    Each env keeps its own ``MjModel``, into which its design is written at its reset: a back
    end reads the body from there (at :meth:`gather`), never computes it. It may step a copy of
    the simulation (a row of ``mujoco.batch``, a world on a GPU) and let the env's own
    ``MjData`` fall behind, as long as :meth:`sync` brings it up to date before the env is
    handed out and :meth:`reclaim` takes it back before the next step.

    Attributes:
        arrays: Field name -> ``(n, ...)`` array of every field of ``fields`` (float64, one row
            per env), plus ``"warnings"``: ``(n, 3)`` integers, MuJoCo's counters of bad
            qpos, qvel and qacc warnings (``INSTABILITY_WARNINGS``) of each env. Current after
            every :meth:`step` and :meth:`gather`; the engine reads them (a counter that grew
            during a step marks the env unstable) and never writes them.
        n_threads: The threads the back end steps with (what ``n_threads`` of the vector envs
            reports).
    """

    arrays: dict[str, NDArray]
    n_threads: int

    @classmethod
    def supports(cls, fields: frozenset[str]) -> bool:
        """Whether this back end can step a robot whose batched step reads ``fields`` (an
        engine runs each robot on the first of its back ends that can)."""
        ...

    def gather(self, i: int) -> None:
        """Take env ``i``'s state (and its body, which its reset may have switched) from its own
        ``MjModel`` and ``MjData`` into the simulation and :attr:`arrays`, after its reset."""
        ...

    def step(self, actions: NDArray, ids: Sequence[int] | None = None) -> None:
        """Step envs ``ids`` (all by default) by one env step each (the env's frame skip), with
        control ``actions[i]``; the rows of the other envs stay as they were."""
        ...

    def reclaim(self) -> None:
        """Before a step: take back the ``MjData`` of every env handed out (:meth:`sync`) since
        the last step, since a state may have been written to it (``set_state``)."""
        ...

    def sync(self, i: int) -> None:
        """Bring env ``i``'s own ``MjData`` up to its simulation (the whole ``MjData``, derived
        fields and ``cfrc_ext`` too, as ``MujocoEnv.do_simulation`` leaves it) before it is
        handed out (rendering, ``get_attr``, ``env_method``); the next step starts from it."""
        ...

    def close(self) -> None:
        """Free what the back end holds (threads, device memory); called once, at the end."""
        ...
