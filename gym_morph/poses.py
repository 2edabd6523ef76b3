"""Poses held by a PD controller: how the health rule treats a body that kneels, sits or lies.

A health rule that scales with the design is part of the reward a design can buy: if a body
can rest healthy in a pose that ends the default body's episode, it earns the survival reward
without moving. :func:`hold` puts a Morph env's body into a :class:`Pose`, resting on the
ground, holds it there with a PD controller on the joints, and counts the steps until the
episode ends. ``tests/gym_morph/test_poses.py`` checks over the design space that every pose
that ends the default body's episode ends every body's; ``benchmarks/health_rule.py`` tables
the steps each pose survives under the v0 and v1 rules.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field

import gymnasium as gym
import mujoco
import numpy as np
from numpy.typing import NDArray

from gym_morph.design import DesignLike
from gym_morph.robot_registry import robot_entries, robot_entry

#: Lift of the body above the ground when it is placed, in metres: it settles within a step.
PLACE_CLEARANCE = 1e-3


@dataclass(frozen=True)
class Held:
    """How a held pose went.

    Attributes:
        steps: Steps until the episode ended, or the steps held if it never did.
        clearance: Median height of the torso above its lower healthy bound over the last 100
            steps held, in metres (negative: below it).
    """

    steps: int
    clearance: float


@dataclass(frozen=True)
class Pose:
    """A pose of one robot: joint targets, the torso's orientation, a launch.

    Attributes:
        name: Short name (``kneel135``, ``flipped``, ...).
        description: What the pose is, in a few words.
        joints: Joint name -> target angle in degrees; joints not named are held at 0, and
            targets are clipped to each joint's range.
        ankles: The Ant's ankles, in degrees from the level, as a magnitude: each leg's range
            (30..70 or -70..-30 degrees, mirrored by leg) gives its sign.
        flipped: Start upside down (the torso rotated by 180 degrees about x).
        launch: Upward speed at the start as a multiple of ``sqrt(2 g h)``, ``h`` the design's
            standing height: 1 lifts a free body by its own height (a bounce of the same size
            relative to every body, as Froude similarity scales it).
    """

    name: str
    description: str
    joints: dict[str, float] = field(default_factory=dict)
    ankles: float | None = None
    flipped: bool = False
    launch: float = 0.0


class _Poses(Mapping[str, tuple[Pose, ...]]):
    """Robot name -> its poses, read from the robot registry at each use."""

    def __getitem__(self, name: str) -> tuple[Pose, ...]:
        for entry in robot_entries():
            if entry.name == name:
                return entry.poses
        raise KeyError(name)

    def __iter__(self) -> Iterator[str]:
        return iter([entry.name for entry in robot_entries()])

    def __len__(self) -> int:
        return len(robot_entries())

    def __repr__(self) -> str:
        return repr(dict(self))


#: The poses of each robot: robot name -> its poses, as each robot's module declares them in
#: its entry of the robot registry (:class:`gym_morph.robot_registry.RobotEntry`, ``poses``).
POSES: Mapping[str, tuple[Pose, ...]] = _Poses()


def _targets(model: mujoco.MjModel, pose: Pose) -> dict[str, float]:
    targets = dict(pose.joints)
    if pose.ankles is not None:
        for k in range(1, 5):
            low, high = model.joint(f"ankle_{k}").range
            targets[f"ankle_{k}"] = math.copysign(pose.ankles, low + high)
    return targets


def _height_index(model: mujoco.MjModel) -> int:
    # Where the root's height lies in qpos: a free joint's z (the Ant), or the planar robots'
    # rootz slide, after rootx.
    return 2 if model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE else 1


def pose_targets(
    env: gym.Env, pose: Pose
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.float64]]:
    """Where each actuator's joint lies in qpos and qvel, and its target angle (radians).

    In actuator order (the action's), which is not always the joints' (the Ant's).
    """
    model = env.unwrapped.model
    targets = _targets(model, pose)
    joints = [int(model.actuator_trnid[a, 0]) for a in range(model.nu)]
    unknown = set(targets) - {model.joint(j).name for j in joints}
    if unknown:
        raise ValueError(f"pose {pose.name!r} names joints the model lacks: {sorted(unknown)}")
    angles = []
    for j in joints:
        angle = math.radians(targets.get(model.joint(j).name, 0.0))
        low, high = model.jnt_range[j]
        angles.append(min(max(angle, low), high))
    return model.jnt_qposadr[joints], model.jnt_dofadr[joints], np.array(angles)


def lowest_point(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """Height of the lowest point of the robot's capsules and spheres (the floor left out)."""
    lowest = math.inf
    for g in range(model.ngeom):
        kind = model.geom_type[g]
        if kind == mujoco.mjtGeom.mjGEOM_PLANE:
            continue
        radius = model.geom_size[g, 0]
        drop = radius
        if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
            drop += abs(model.geom_size[g, 1] * data.geom_xmat[g, 8])  # half-length x axis z
        lowest = min(lowest, data.geom_xpos[g, 2] - drop)
    return lowest


def place(env: gym.Env, pose: Pose) -> None:
    """Put the (reset) env's body into ``pose``, at rest on the ground below it.

    The body keeps its reset position along the ground; the inclined envs' ground below the
    body is at that position's height.
    """
    u = env.unwrapped
    addresses, _, angles = pose_targets(env, pose)
    qpos = u.data.qpos.copy()
    qvel = np.zeros(u.model.nv)
    qpos[addresses] = angles
    z = _height_index(u.model)
    if z == 1:
        qpos[2] = 0.0  # the planar robots' root angle: upright
    else:
        qpos[3:7] = (0.0, 1.0, 0.0, 0.0) if pose.flipped else (1.0, 0.0, 0.0, 0.0)
    u.set_state(qpos, qvel)
    ground = u.data.qpos[0] * math.tan(math.radians(u.incline_deg))
    qpos[z] += ground + PLACE_CLEARANCE - lowest_point(u.model, u.data)
    if pose.launch:
        qvel[z] = pose.launch * math.sqrt(2.0 * 9.81 * u.standing_height)
    u.set_state(qpos, qvel)


def hold(
    env_id: str | gym.Env,
    pose: Pose,
    design: DesignLike | None = None,
    steps: int = 1000,
    seed: int = 0,
    kp: float | None = None,
    kd: float | None = None,
    **env_kwargs: object,
) -> Held:
    """How long the episode of a body held in ``pose`` lasts, and how high its torso rests.

    The action is a PD law on the actuated joints, ``clip(kp (q* - q) - kd dq/dt, -1, 1)`` in
    the env's normalized action units.

    Args:
        env_id: A Morph id (``"MorphHopper-v1"``), or an env made from one (its time limit and
            arguments are kept, ``design`` is set on it, ``steps`` still bounds the hold).
        pose: One of :data:`POSES` for the id's robot.
        design: The body (default design if omitted).
        steps: Most steps to hold the pose for (the registered episode is 1000).
        seed: Seed of the env's reset.
        kp: Proportional gain, per radian; default the robot's (its registry entry's
            ``pose_kp``): 5 for the planar robots and 1 for the Ant, whose light body
            (density 5) the stiffer gain throws off the ground.
        kd: Damping gain, per radian per second; default ``kp / 10``.
        env_kwargs: More keywords for ``gym.make``.
    """
    if isinstance(env_id, gym.Env):
        env = env_id
        space = env.unwrapped.design_space
        env.unwrapped.set_design(space.default if design is None else design)
    else:
        env = gym.make(env_id, design=design, max_episode_steps=steps, **env_kwargs)
    try:
        u = env.unwrapped
        if kp is None:
            kp = robot_entry(u.robot.name).pose_kp
        if kd is None:
            kd = kp / 10.0
        env.reset(seed=seed)
        place(env, pose)
        addresses, velocities, angles = pose_targets(env, pose)
        z = _height_index(u.model)
        low = u.healthy_z_bounds[0]
        clearances: list[float] = []
        held = steps
        for t in range(steps):
            error = angles - u.data.qpos[addresses]
            action = np.clip(kp * error - kd * u.data.qvel[velocities], -1.0, 1.0)
            _, _, terminated, truncated, _ = env.step(action.astype(np.float32))
            clearances.append(u._height_above_ground(u.data.qpos[0], u.data.qpos[z]) - low)
            if terminated or truncated:
                held = t + 1 if terminated else steps
                break
        return Held(held, float(np.median(clearances[-100:])))
    finally:
        if env is not env_id:
            env.close()
