"""The registry of the batched vector envs' physics engines: what ``engine="..."`` names.

An engine is a small record (:class:`Engine`): its name, the back-end classes it runs on (each a
:class:`~gym_morph.vector.physics.PhysicsBackend`; a robot's batch runs on the first that
:meth:`~gym_morph.vector.physics.PhysicsBackend.supports` the fields its batched step reads),
the optional packages it needs with the command that installs them, and how it resolves a
``device``. Every consumer reads this registry: :class:`~gym_morph.vector.engine.Batch` (and so
:class:`~gym_morph.vector.sb3.MorphVecEnv`, :class:`~gym_morph.vector.vector_env.MorphVectorEnv`
and the evaluation of :mod:`codesign`) looks its ``engine`` argument up here, and its error
messages list the engines registered here. :func:`register_engine` adds one
(``docs/extending.md``, 'Add a physics engine').

The shipped engines:

- ``"mujoco"`` (the default): MuJoCo on the CPU, bit for bit as ``DummyVecEnv``;
  ``mujoco.batch`` (:class:`~gym_morph.vector.batched_physics.BatchedPhysics`) for the robots
  whose step reads only state-row fields (the Hopper and the Walker), each env's own ``MjData``
  on a thread pool (:class:`~gym_morph.vector.threaded_physics.ThreadedPhysics`) for the others
  (the Ant);
- ``"warp"``: MuJoCo Warp (:class:`~gym_morph.vector.warp_physics.WarpPhysics`), every world in
  one call on a GPU or on Warp's CPU device, float32; the ``warp`` extra.
"""

from __future__ import annotations

import importlib.util
from collections.abc import Callable, Iterable, Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any

from gym_morph.envs.base import MorphMujocoEnv
from gym_morph.vector.batched_physics import BatchedPhysics
from gym_morph.vector.physics import PhysicsBackend
from gym_morph.vector.threaded_physics import ThreadedPhysics
from gym_morph.vector.warp_physics import INSTALL, REQUIRES, WarpPhysics, resolve_device

#: The engine of the vector envs unless told otherwise.
DEFAULT_ENGINE = "mujoco"

# The methods a back-end class must have (its data members are set by its constructor).
_BACKEND_METHODS = ("supports", "gather", "step", "reclaim", "sync", "close")


@dataclass(frozen=True)
class Engine:
    """A physics engine of the batched vector envs.

    Attributes:
        name: What ``engine=`` names (``MorphVecEnv(env_id, n, engine=name)``).
        backends: Its back-end classes (:class:`~gym_morph.vector.physics.PhysicsBackend`), in
            order of preference: a robot's batch runs on the first whose ``supports`` takes the
            fields the robot's batched step reads.
        summary: What it is, in a few words (for error messages and listings).
        requires: The import names of the optional packages it needs (none: empty).
        install: The command that installs them (shown when one is missing).
        resolve_device: Turns the ``device`` argument of the vector envs (None: the engine's
            choice) into what the back end takes, refusing one that does not exist; None: the
            engine runs on the CPU, takes no device, and its back ends get None.
    """

    name: str
    backends: tuple[type[PhysicsBackend], ...]
    _: KW_ONLY
    summary: str = ""
    requires: tuple[str, ...] = ()
    install: str = ""
    resolve_device: Callable[[str | None], Any] | None = None

    def available(self) -> bool:
        """Whether the packages of :attr:`requires` are installed."""
        return all(importlib.util.find_spec(name) is not None for name in self.requires)

    def require(self) -> None:
        """Raise an ImportError that says how to install what is missing, if anything is."""
        missing = [name for name in self.requires if importlib.util.find_spec(name) is None]
        if missing:
            how = f": {self.install}" if self.install else ""
            raise ImportError(
                f"engine={self.name!r} needs {', '.join(missing)}, which is not installed{how} "
                f"(or use engine={DEFAULT_ENGINE!r}, the default)"
            )

    def backend_for(self, fields: Iterable[str]) -> type[PhysicsBackend]:
        """The back-end class that steps a robot whose batched step reads ``fields``."""
        fields = frozenset(fields)
        for backend in self.backends:
            if backend.supports(fields):
                return backend
        raise ValueError(
            f"engine={self.name!r} cannot step a robot whose step reads {sorted(fields)}: none "
            f"of its back ends ({', '.join(b.__name__ for b in self.backends)}) supports them"
        )

    def build(
        self,
        envs: Sequence[MorphMujocoEnv],
        fields: Sequence[str],
        n_threads: int,
        device: Any = None,
    ) -> PhysicsBackend:
        """The back end that steps ``envs`` (``device``: what :attr:`resolve_device` gave)."""
        return self.backend_for(fields)(envs, fields, n_threads, device)


_ENGINES: dict[str, Engine] = {}


def register_engine(engine: Engine, *, replace: bool = False) -> Engine:
    """Make ``engine`` what ``engine=engine.name`` names in every vector env; returns it.

    Raises:
        ValueError: If the name is taken (unless ``replace``), or the record is malformed.
        TypeError: If a back end lacks a method of
            :class:`~gym_morph.vector.physics.PhysicsBackend`.
    """
    if not isinstance(engine, Engine):
        raise TypeError(f"register_engine takes an Engine record, got {engine!r}")
    if not isinstance(engine.name, str) or not engine.name:
        raise ValueError(f"an engine's name must be a non-empty string, got {engine.name!r}")
    if engine.name in _ENGINES and not replace:
        raise ValueError(
            f"engine {engine.name!r} is already registered; give another name, or "
            "replace=True to replace it"
        )
    if not engine.backends:
        raise ValueError(f"engine {engine.name!r} names no back-end class")
    for backend in engine.backends:
        missing = [m for m in _BACKEND_METHODS if not callable(getattr(backend, m, None))]
        if missing:
            raise TypeError(
                f"engine {engine.name!r}: back end {backend!r} lacks {missing}, members of "
                "gym_morph.vector.physics.PhysicsBackend"
            )
    _ENGINES[engine.name] = engine
    return engine


def unregister_engine(name: str) -> None:
    """Remove engine ``name`` from the registry (a plugin's or a test's; KeyError if absent)."""
    if name == DEFAULT_ENGINE:
        raise ValueError(f"the default engine {DEFAULT_ENGINE!r} cannot be unregistered")
    del _ENGINES[name]


def engine_names() -> tuple[str, ...]:
    """The names of the registered engines, in the order they were registered."""
    return tuple(_ENGINES)


def get_engine(name: str) -> Engine:
    """The registered engine ``name``.

    Raises:
        ValueError: If there is none, with the names there are.
    """
    engine = _ENGINES.get(name) if isinstance(name, str) else None
    if engine is None:
        choices = ", ".join(map(repr, _ENGINES))
        raise ValueError(
            f"engine={name!r} is not an engine; choose one of: {choices} (registered in "
            "gym_morph.vector.engine_registry; register_engine adds one)"
        )
    return engine


register_engine(
    Engine(
        name="mujoco",
        backends=(BatchedPhysics, ThreadedPhysics),
        summary="MuJoCo on the CPU, bit for bit as DummyVecEnv",
    )
)
register_engine(
    Engine(
        name="warp",
        backends=(WarpPhysics,),
        summary="MuJoCo Warp, every world in one call on a GPU or Warp's CPU device, float32",
        requires=REQUIRES,
        install=INSTALL,
        resolve_device=resolve_device,
    )
)
