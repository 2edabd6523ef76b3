"""The registry of robots: one record per robot, declared by the robot's own module.

A robot's module (``gym_morph/envs/planar.py`` for the Hopper and the Walker,
``gym_morph/envs/ant.py`` for the Ant) declares a :class:`RobotEntry`: its name, its body (the
:class:`~gym_morph.robots.Robot` class: design space and geometry), its env class, its
Gymnasium v5 twin and the poses that probe its health rule. :mod:`gym_morph.registration` lists
the shipped ones, registers them here and registers their ids with Gymnasium; everything else
reads this registry instead of a table of its own: :func:`gym_morph.robots.get_robot` (the
body), :data:`gym_morph.poses.POSES` and :func:`gym_morph.poses.hold` (the poses and their
gain), the id tables of :mod:`gym_morph.registration` (``ENV_IDS``, ...) and the vector entry
points of :mod:`gym_morph.vector.vector_env`. Adding a robot: ``docs/extending.md``, 'Add a
robot'.

This module imports nothing of gym_morph at run time (the types are for annotations), so that
every module can read it.
"""

from __future__ import annotations

from dataclasses import KW_ONLY, dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # annotations only: those modules read this registry
    from gym_morph.envs.base import MorphMujocoEnv
    from gym_morph.poses import Pose
    from gym_morph.robots import Robot


@dataclass(frozen=True)
class RobotEntry:
    """What the rest of gym_morph reads about one robot.

    Attributes:
        name: The robot's name (``"Hopper"``): its ids are ``Morph{name}-v1`` and
            ``Morph{name}-Incline-v1`` (and the deprecated v0 ids); it is also the body's
            ``Robot.name`` and the env class's ``robot_name``.
        robot: The body: a :class:`~gym_morph.robots.Robot` subclass (design space, geometry,
            rest height), built once by :func:`gym_morph.robots.get_robot`.
        env_class: The env, a :class:`~gym_morph.envs.base.MorphMujocoEnv` subclass with its
            batched twin (``batch_step``).
        twin: The Gymnasium env that the default design reproduces (``"Hopper-v5"``).
        poses: The poses that probe the health rule (:func:`gym_morph.poses.hold`).
        pose_kp: The default proportional gain of :func:`gym_morph.poses.hold`, per radian.
        entry_point: Gymnasium's entry point of the ids; empty: the env class's
            ``module:qualname``.
    """

    name: str
    robot: type[Robot]
    env_class: type[MorphMujocoEnv]
    twin: str
    _: KW_ONLY
    poses: tuple[Pose, ...] = ()
    pose_kp: float = 5.0
    entry_point: str = ""

    def __post_init__(self) -> None:
        if not self.entry_point:
            cls = self.env_class
            object.__setattr__(self, "entry_point", f"{cls.__module__}:{cls.__qualname__}")


_ROBOTS: dict[str, RobotEntry] = {}


def register_robot(entry: RobotEntry, *, replace: bool = False) -> RobotEntry:
    """Add ``entry`` to the registry (its ids are registered with Gymnasium by
    :func:`gym_morph.registration.register_envs`); returns it.

    Raises:
        ValueError: If the name is taken (unless ``replace``), or the body's ``name`` or the env
            class's ``robot_name`` is not the entry's name.
    """
    if not isinstance(entry.name, str) or not entry.name.isidentifier():
        raise ValueError(f"a robot's name must be an identifier such as 'Hopper': {entry.name!r}")
    if entry.name in _ROBOTS and not replace:
        raise ValueError(
            f"robot {entry.name!r} is already registered; give another name, or replace=True"
        )
    for owner, value in (
        (f"{entry.robot.__name__}.name", entry.robot.name),
        (f"{entry.env_class.__name__}.robot_name", entry.env_class.robot_name),
    ):
        if value != entry.name:
            raise ValueError(f"robot {entry.name!r}: {owner} is {value!r}; it must be the same")
    _ROBOTS[entry.name] = entry
    return entry


def robot_entry(name: str) -> RobotEntry:
    """The registered robot ``name``.

    Raises:
        ValueError: If there is none, with the names there are.
    """
    entry = _ROBOTS.get(name) if isinstance(name, str) else None
    if entry is None:
        raise ValueError(f"unknown robot {name!r}; choose one of {sorted(_ROBOTS)}")
    return entry


def robot_entries() -> tuple[RobotEntry, ...]:
    """Every registered robot, in the order of registration."""
    return tuple(_ROBOTS.values())
