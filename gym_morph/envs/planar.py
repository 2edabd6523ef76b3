"""MorphHopper and MorphWalker: Hopper-v5 and Walker2d-v5 with bodies that are design parameters.

The module of two robots: their envs, the envs' batched twins, the poses that probe their health
rule, and their entries of the robot registry (:data:`HOPPER`, :data:`WALKER`), which
:mod:`gym_morph.registration` registers. Their bodies are :class:`gym_morph.robots.Hopper` and
:class:`gym_morph.robots.Walker`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.envs.mujoco.hopper_v5 import DEFAULT_CAMERA_CONFIG as HOPPER_CAMERA_CONFIG
from gymnasium.envs.mujoco.walker2d_v5 import DEFAULT_CAMERA_CONFIG as WALKER_CAMERA_CONFIG
from numpy.typing import NDArray

from gym_morph.design import DesignLike
from gym_morph.envs.base import BatchStep, MorphMujocoEnv
from gym_morph.poses import Pose
from gym_morph.robot_registry import RobotEntry
from gym_morph.robots import Hopper, Walker


class _PlanarBatchStep(BatchStep):
    """The batched twin of :class:`_PlanarMorphEnv`'s ``step``; see :class:`BatchStep`."""

    shared = BatchStep.shared + ("_healthy_angle_range",)

    def is_healthy(self, g: dict[str, NDArray]) -> NDArray[np.bool_]:
        """Which envs are healthy (the env's ``is_healthy``)."""
        qpos = g["qpos"]
        x, z, angle = qpos[:, 0], qpos[:, 1], qpos[:, 2]
        min_angle, max_angle = self._healthy_angle_range
        healthy_z = self._healthy_z(z, x)
        healthy_angle = (min_angle < angle) & (angle < max_angle)
        return healthy_z & healthy_angle & self._healthy_state(g)

    def _healthy_state(self, g: dict[str, NDArray]) -> NDArray[np.bool_] | bool:
        return True

    def _v5_obs_parts(self, g: dict[str, NDArray]) -> tuple[NDArray[np.float64], ...]:
        position = g["qpos"]
        velocity = np.clip(g["qvel"], -10, 10)
        if self._exclude_current_positions_from_observation:
            position = position[:, 1:]
        return position, velocity

    def before(self, g: dict[str, NDArray]) -> NDArray[np.float64]:
        return g["qpos"][:, 0].copy()

    def step(
        self, g: dict[str, NDArray], before: NDArray, actions: NDArray, unstable: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], dict[str, NDArray]]:
        qpos = g["qpos"]
        x_position_after = qpos[:, 0].copy()
        x_velocity = (x_position_after - before) / self.dt
        info = {
            "x_position": x_position_after,
            "z_distance_from_origin": qpos[:, 1] - self.init_qpos[:, 1],
            "x_velocity": x_velocity,
        }
        healthy = self.is_healthy(g)
        terms = {
            "reward_forward": self._forward_reward_weight * x_velocity,
            "reward_ctrl": self._ctrl_cost(self._ctrl_cost_weight, actions),
            "reward_survive": healthy * self._healthy_reward,
        }
        return self._end_step(g, terms, info, healthy, unstable)


class _HopperBatchStep(_PlanarBatchStep):
    """The batched twin of :class:`MorphHopperEnv`'s ``step``."""

    def __init__(self, envs: Sequence[MorphMujocoEnv]) -> None:
        super().__init__(envs)
        self._healthy_state_range = envs[0]._healthy_state_range

    def _healthy_state(self, g: dict[str, NDArray]) -> NDArray[np.bool_]:
        state = np.concatenate((g["qpos"], g["qvel"]), axis=1)[:, 2:]
        min_state, max_state = self._healthy_state_range
        return np.all((min_state < state) & (state < max_state), axis=1)


class _PlanarMorphEnv(MorphMujocoEnv):
    """Step, observation and reset of Hopper-v5 and Walker2d-v5, which share this code."""

    @property
    def is_healthy(self) -> bool:
        """Whether the robot is healthy (v5's rule, with heights scaled to the design)."""
        x, z, angle = self.data.qpos[0:3]
        min_angle, max_angle = self._healthy_angle_range
        healthy_z = self._healthy_z(z, x)
        healthy_angle = min_angle < angle < max_angle
        return bool(healthy_z and healthy_angle and self._healthy_state())

    def _healthy_state(self) -> bool:
        return True

    def _v5_obs_parts(self) -> tuple[NDArray[np.float64], ...]:
        position = self.data.qpos.flatten()
        velocity = np.clip(self.data.qvel.flatten(), -10, 10)
        if self._exclude_current_positions_from_observation:
            position = position[1:]
        return position, velocity

    def step(self, action: NDArray[np.float32]) -> tuple:
        x_position_before = self.data.qpos[0]
        unstable = self._simulate(action)
        x_position_after = self.data.qpos[0]
        x_velocity = (x_position_after - x_position_before) / self.dt
        info = {
            "x_position": x_position_after,
            "z_distance_from_origin": self.data.qpos[1] - self.init_qpos[1],
            "x_velocity": x_velocity,
        }
        healthy = self.is_healthy
        terms = {
            "reward_forward": self._forward_reward_weight * x_velocity,
            "reward_ctrl": -self._ctrl_cost_weight * np.sum(np.square(action)),
            "reward_survive": healthy * self._healthy_reward,
        }
        reward = self._finish_reward(terms)
        info.update(terms)
        return self._end_step(unstable, reward, healthy, info)

    def reset_model(self) -> NDArray[np.float64]:
        noise_low = -self._reset_noise_scale
        noise_high = self._reset_noise_scale
        qpos = self.init_qpos + self.np_random.uniform(
            low=noise_low, high=noise_high, size=self.model.nq
        )
        qvel = self.init_qvel + self.np_random.uniform(
            low=noise_low, high=noise_high, size=self.model.nv
        )
        self.set_state(qpos, qvel)
        return self._get_obs()

    def _v5_reset_info(self) -> dict[str, Any]:
        return {
            "x_position": self.data.qpos[0],
            "z_distance_from_origin": self.data.qpos[1] - self.init_qpos[1],
        }


class MorphHopperEnv(_PlanarMorphEnv):
    r"""
    ## Description
    Gymnasium's ``Hopper-v5`` (a one-legged planar robot: torso, thigh, leg, foot) whose link
    lengths and radii are design parameters, after Schaff et al., *Jointly Learning to Construct
    and Control Agents using Deep Reinforcement Learning* (ICRA 2019). At the default design and
    default arguments it reproduces ``Hopper-v5`` exactly (same seed, same actions: the same
    observations, rewards and terminations). The design can change at every reset at almost no
    cost, and is appended to the observation so that one policy can control every body.

    ## Design Space
    8 parameters; bounds are 0.5x to 1.5x of the v5 geometry. Lengths are capsule (cylinder)
    lengths; the foot spans 1/3 of its length behind the ankle and 2/3 in front.

    | name | unit | default | low | high |
    |---|---|---|---|---|
    | `torso_length` | m | 0.4 | 0.2 | 0.6 |
    | `torso_radius` | m | 0.05 | 0.025 | 0.075 |
    | `thigh_length` | m | 0.45 | 0.225 | 0.675 |
    | `thigh_radius` | m | 0.05 | 0.025 | 0.075 |
    | `leg_length` | m | 0.5 | 0.25 | 0.75 |
    | `leg_radius` | m | 0.04 | 0.02 | 0.06 |
    | `foot_length` | m | 0.39 | 0.195 | 0.585 |
    | `foot_radius` | m | 0.06 | 0.03 | 0.09 |

    Child links stay attached to the end of their parent, masses and inertias follow the geometry
    (density 1000), and the robot starts with the default model's 4 cm of ground clearance.

    ## Action Space
    ``Box(-1, 1, (3,), float32)``: torques of the thigh, leg and foot hinges (gear 200), as v5.

    ## Observation Space
    ``Box(-inf, inf, (11 + 8,), float64)``: the v5 observation (qpos[1:], qvel clipped to +-10;
    with ``exclude_current_positions_from_observation=False`` qpos[0] too), followed by the
    normalized design ``2 (x - low) / (high - low) - 1`` in [-1, 1] (left out with
    ``design_in_obs=False``).

    ## Rewards
    ``reward = reward_forward + reward_ctrl + reward_survive + reward_joint_limit``, each term in
    ``info`` under that name (the sum is exact):
    - ``reward_forward``: ``forward_reward_weight * dx/dt`` of the torso;
    - ``reward_ctrl``: ``-ctrl_cost_weight * sum(action**2)``;
    - ``reward_survive``: ``healthy_reward`` while healthy;
    - ``reward_joint_limit``: ``-joint_limit_cost_weight`` per hinge within 1% of a range end
      (Roboschool's cost, used by the paper with weight 0.2; off by default).

    ## Starting State
    The design's standing pose (torso at its standing height, joints at 0), with uniform noise
    of scale ``reset_noise_scale`` on qpos and qvel from ``np_random``, as v5.

    ## Episode End
    Terminated when unhealthy (if ``terminate_when_unhealthy``): state[2:] outside
    ``healthy_state_range``, torso height above the local ground below ``healthy_z_range``'s
    lower end scaled to the design (``healthy_z_bounds``), or torso angle outside
    ``healthy_angle_range``; or when the simulation goes unstable (``info["sim_unstable"]``).
    Under ``health_rule="v1"`` (the -v1 ids) the lower end scales by the torso's height when
    kneeling, ``max(thigh_radius, leg_radius) + thigh_length + torso_length / 2`` over the
    default's 0.7 m, so that no body can kneel healthy; under ``"v0"`` (the deprecated -v0 ids)
    by the standing height over the default's 1.25 m. Derivation: ``docs/envs.md``, 'Health
    rules'. Truncated at 1000 steps by the registration's ``TimeLimit``.

    ## Arguments
    ``design`` (array or dict name -> value; default design if omitted), ``incline_deg``
    (0; the ``-Incline`` ids use 5: a floor rising along +x), ``design_in_obs`` (True),
    ``joint_limit_cost_weight`` (0.0), ``health_rule`` (``"v1"``; the -v0 ids give ``"v0"``),
    and every ``Hopper-v5`` argument with its v5 default:
    ``frame_skip``, ``default_camera_config``, ``forward_reward_weight``, ``ctrl_cost_weight``,
    ``healthy_reward``, ``terminate_when_unhealthy``, ``healthy_state_range``,
    ``healthy_z_range`` (for the default design), ``healthy_angle_range``, ``reset_noise_scale``,
    ``exclude_current_positions_from_observation``, plus ``MujocoEnv``'s rendering arguments.

    ## Version History
    - v1: the lower height bound scales with the body's kneeling height, not its standing
      height (v0 let a short-shinned body kneel healthy); the same as v0 at the default design.
    - v0 (deprecated): initial version, on the physics and reward of Hopper-v5.
    """

    robot_name = "Hopper"
    batch_step = _HopperBatchStep

    def __init__(
        self,
        design: DesignLike | None = None,
        incline_deg: float = 0.0,
        design_in_obs: bool = True,
        joint_limit_cost_weight: float = 0.0,
        health_rule: str = "v1",
        frame_skip: int = 4,
        default_camera_config: dict[str, float | np.ndarray] = HOPPER_CAMERA_CONFIG,
        forward_reward_weight: float = 1.0,
        ctrl_cost_weight: float = 1e-3,
        healthy_reward: float = 1.0,
        terminate_when_unhealthy: bool = True,
        healthy_state_range: tuple[float, float] = (-100.0, 100.0),
        healthy_z_range: tuple[float, float] = (0.7, float("inf")),
        healthy_angle_range: tuple[float, float] = (-0.2, 0.2),
        reset_noise_scale: float = 5e-3,
        exclude_current_positions_from_observation: bool = True,
        **kwargs: Any,
    ) -> None:
        self._init_env(locals())

    def _healthy_state(self) -> bool:
        state = self.state_vector()[2:]
        min_state, max_state = self._healthy_state_range
        return bool(np.all(np.logical_and(min_state < state, state < max_state)))


class MorphWalkerEnv(_PlanarMorphEnv):
    r"""
    ## Description
    Gymnasium's ``Walker2d-v5`` (a two-legged planar robot: a torso over two legs of thigh, leg
    and foot) whose link lengths and radii are design parameters, after Schaff et al., *Jointly
    Learning to Construct and Control Agents using Deep Reinforcement Learning* (ICRA 2019). At
    the default design and default arguments it reproduces ``Walker2d-v5`` exactly. The design
    can change at every reset at almost no cost, and is appended to the observation.

    ## Design Space
    8 parameters, shared by both legs (symmetry, as in the paper); bounds are 0.5x to 1.5x of
    the v5 geometry. Lengths are capsule (cylinder) lengths; the foot extends forward from the
    ankle.

    | name | unit | default | low | high |
    |---|---|---|---|---|
    | `torso_length` | m | 0.4 | 0.2 | 0.6 |
    | `torso_radius` | m | 0.05 | 0.025 | 0.075 |
    | `thigh_length` | m | 0.45 | 0.225 | 0.675 |
    | `thigh_radius` | m | 0.05 | 0.025 | 0.075 |
    | `leg_length` | m | 0.5 | 0.25 | 0.75 |
    | `leg_radius` | m | 0.04 | 0.02 | 0.06 |
    | `foot_length` | m | 0.2 | 0.1 | 0.3 |
    | `foot_radius` | m | 0.06 | 0.03 | 0.09 |

    Child links stay attached to the end of their parent, masses and inertias follow the geometry
    (density 1000), and the robot starts with the default model's 4 cm of ground clearance.

    ## Action Space
    ``Box(-1, 1, (6,), float32)``: torques of the right then left thigh, leg and foot hinges
    (gear 100), as v5.

    ## Observation Space
    ``Box(-inf, inf, (17 + 8,), float64)``: the v5 observation (qpos[1:], qvel clipped to +-10),
    followed by the normalized design in [-1, 1] (left out with ``design_in_obs=False``).

    ## Rewards
    ``reward = reward_forward + reward_ctrl + reward_survive + reward_joint_limit``, each term in
    ``info`` under that name (the sum is exact); the terms are those of MorphHopper.

    ## Starting State
    The design's standing pose with uniform noise of scale ``reset_noise_scale`` on qpos and qvel
    from ``np_random``, as v5.

    ## Episode End
    Terminated when unhealthy (if ``terminate_when_unhealthy``): torso height above the local
    ground outside ``healthy_z_range`` scaled to the design (``healthy_z_bounds``), or torso
    angle outside ``healthy_angle_range``; or when the simulation goes unstable
    (``info["sim_unstable"]``). The upper end scales by the standing height over the default's
    (1.25 m); the lower end, under ``health_rule="v1"`` (the -v1 ids), by the kneeling height
    over the default's (0.7 m), as MorphHopper's, and under ``"v0"`` by the standing height.
    Truncated at 1000 steps by the registration.

    ## Arguments
    ``design``, ``incline_deg``, ``design_in_obs``, ``joint_limit_cost_weight``,
    ``health_rule`` as MorphHopper, and every ``Walker2d-v5`` argument with its v5 default:
    ``frame_skip``,
    ``default_camera_config``, ``forward_reward_weight``, ``ctrl_cost_weight``,
    ``healthy_reward``, ``terminate_when_unhealthy``, ``healthy_z_range`` (for the default
    design), ``healthy_angle_range``, ``reset_noise_scale``,
    ``exclude_current_positions_from_observation``, plus ``MujocoEnv``'s rendering arguments.

    ## Version History
    - v1: the lower height bound scales with the body's kneeling height (v0: its standing
      height); the same as v0 at the default design.
    - v0 (deprecated): initial version, on the physics and reward of Walker2d-v5.
    """

    robot_name = "Walker"
    batch_step = _PlanarBatchStep

    def __init__(
        self,
        design: DesignLike | None = None,
        incline_deg: float = 0.0,
        design_in_obs: bool = True,
        joint_limit_cost_weight: float = 0.0,
        health_rule: str = "v1",
        frame_skip: int = 4,
        default_camera_config: dict[str, float | np.ndarray] = WALKER_CAMERA_CONFIG,
        forward_reward_weight: float = 1.0,
        ctrl_cost_weight: float = 1e-3,
        healthy_reward: float = 1.0,
        terminate_when_unhealthy: bool = True,
        healthy_z_range: tuple[float, float] = (0.8, 2.0),
        healthy_angle_range: tuple[float, float] = (-1.0, 1.0),
        reset_noise_scale: float = 5e-3,
        exclude_current_positions_from_observation: bool = True,
        **kwargs: Any,
    ) -> None:
        self._init_env(locals())


def _planar_kneels(prefix: tuple[str, ...]) -> tuple[Pose, ...]:
    def both(**angles: float) -> dict[str, float]:
        return {f"{joint}{side}_joint": v for joint, v in angles.items() for side in prefix}

    return (
        Pose("kneel120", "knee bent 120 degrees, shin near the ground", both(leg=-120.0)),
        Pose("kneel135", "kneeling, knee bent 135 degrees, shin on the ground", both(leg=-135.0)),
        Pose("kneel150", "kneeling, knee bent 150 degrees, shin on the ground", both(leg=-150.0)),
        Pose("sit", "sitting back: hip 45 and knee 135 degrees", both(thigh=-45.0, leg=-135.0)),
        Pose("fold", "folded at the hip, 150 degrees: falls on its front", both(thigh=-150.0)),
    )


#: The Hopper in the robot registry. The default body's episode ends in the kneels beyond 120
#: degrees, the sit and the fold, as in v5.
HOPPER = RobotEntry(
    name="Hopper",
    robot=Hopper,
    env_class=MorphHopperEnv,
    twin="Hopper-v5",
    poses=_planar_kneels(("",)),
    entry_point="gym_morph.envs:MorphHopperEnv",
)

#: The Walker in the robot registry. The default body's episode ends in the kneels beyond 120
#: degrees (either knee), the sit, the fold and the launch, as in v5.
WALKER = RobotEntry(
    name="Walker",
    robot=Walker,
    env_class=MorphWalkerEnv,
    twin="Walker2d-v5",
    poses=_planar_kneels(("", "_left"))
    + (
        Pose(
            "kneel1",
            "one knee down (right, 135 degrees), the other leg straight",
            {"leg_joint": -135.0},
        ),
        Pose("thrown", "standing, thrown up by its own height", launch=1.0),
    ),
    entry_point="gym_morph.envs:MorphWalkerEnv",
)
