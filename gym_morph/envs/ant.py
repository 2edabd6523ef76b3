"""MorphAnt: Ant-v5 with a body that is a design parameter.

The Ant's module: its env, the env's batched twin, the poses that probe its health rule, and
its entry of the robot registry (:data:`ANT`), which :mod:`gym_morph.registration` registers.
Its body is :class:`gym_morph.robots.Ant`.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium.envs.mujoco.ant_v5 import DEFAULT_CAMERA_CONFIG
from numpy.typing import NDArray

from gym_morph.design import DesignLike
from gym_morph.envs.base import BatchStep, MorphMujocoEnv
from gym_morph.poses import Pose
from gym_morph.robot_registry import RobotEntry
from gym_morph.robots import Ant


class _AntBatchStep(BatchStep):
    """The batched twin of :class:`MorphAntEnv`'s ``step``; see :class:`BatchStep`."""

    fields = ("qpos", "qvel", "xpos", "cfrc_ext")
    shared = BatchStep.shared + (
        "_contact_cost_weight",
        "_contact_force_range",
        "_include_cfrc_ext_in_observation",
    )

    def __init__(self, envs: Sequence[MorphMujocoEnv]) -> None:
        super().__init__(envs)
        first = envs[0]
        self._main_body_id = first.data.body(first._main_body).id

    def contact_forces(self, g: dict[str, NDArray]) -> NDArray[np.float64]:
        """Each env's clipped external contact forces, ``(n, nbody, 6)``."""
        min_value, max_value = self._contact_force_range
        return np.clip(g["cfrc_ext"], min_value, max_value)

    def is_healthy(self, g: dict[str, NDArray]) -> NDArray[np.bool_]:
        """Which envs are healthy (the env's ``is_healthy``)."""
        qpos = g["qpos"]
        finite = np.isfinite(qpos).all(axis=1) & np.isfinite(g["qvel"]).all(axis=1)
        height = self._height_above_ground(qpos[:, 0], qpos[:, 2])
        return finite & (self._z_low <= height) & (height <= self._z_high)

    def _v5_obs_parts(self, g: dict[str, NDArray]) -> tuple[NDArray[np.float64], ...]:
        position = g["qpos"]
        velocity = g["qvel"]
        if self._exclude_current_positions_from_observation:
            position = position[:, 2:]
        if self._include_cfrc_ext_in_observation:
            forces = self.contact_forces(g)[:, 1:].reshape(self.n, -1)
            return position, velocity, forces
        return position, velocity

    def before(self, g: dict[str, NDArray]) -> NDArray[np.float64]:
        return g["xpos"][:, self._main_body_id, :2].copy()

    def step(
        self, g: dict[str, NDArray], before: NDArray, actions: NDArray, unstable: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], dict[str, NDArray]]:
        qpos = g["qpos"]
        xy_position_after = g["xpos"][:, self._main_body_id, :2]
        xy_velocity = (xy_position_after - before) / self.dt
        x_velocity, y_velocity = xy_velocity[:, 0].copy(), xy_velocity[:, 1].copy()
        info = {
            "x_position": qpos[:, 0].copy(),
            "y_position": qpos[:, 1].copy(),
            "distance_from_origin": _norms(qpos[:, 0:2]),
            "x_velocity": x_velocity,
            "y_velocity": y_velocity,
        }
        healthy = self.is_healthy(g)
        squares = np.square(self.contact_forces(g)).reshape(self.n, -1)
        terms = {
            "reward_forward": x_velocity * self._forward_reward_weight,
            "reward_ctrl": self._ctrl_cost(self._ctrl_cost_weight, actions),
            "reward_contact": -self._contact_cost_weight * np.sum(squares, axis=1),
            "reward_survive": healthy * self._healthy_reward,
        }
        return self._end_step(g, terms, info, healthy, unstable)


def _norms(xy: NDArray[np.float64]) -> NDArray[np.float64]:
    # np.linalg.norm(v, ord=2) of each row: sqrt(v.dot(v)), whose BLAS dot rounds unlike
    # v[0]**2 + v[1]**2; a stack of (1, 2) @ (2, 1) products goes through the same dot.
    rows = np.ascontiguousarray(xy)
    return np.sqrt((rows[:, None, :] @ rows[:, :, None])[:, 0, 0])


class MorphAntEnv(MorphMujocoEnv):
    r"""
    ## Description
    Gymnasium's ``Ant-v5`` (a torso sphere on four legs of three capsules each) whose link
    lengths and radii are design parameters, after Schaff et al., *Jointly Learning to Construct
    and Control Agents using Deep Reinforcement Learning* (ICRA 2019). At the default design and
    default arguments it reproduces ``Ant-v5`` exactly. The design can change at every reset at
    almost no cost, and is appended to the observation.

    ## Design Space
    25 parameters: the torso sphere's radius, then for each leg its ``hip`` segment, ``upper``
    leg and ``ankle`` capsules x (length, radius); the legs are independent. ``leg1`` .. ``leg4``
    are the XML's ``front_left_leg`` (+x +y), ``front_right_leg`` (-x +y), ``back_leg`` (-x -y)
    and ``right_back_leg`` (+x -y), with joints ``hip_k`` and ``ankle_k``. Bounds are 0.5x to
    1.5x of the v5 geometry.

    | name | unit | default | low | high |
    |---|---|---|---|---|
    | `torso_radius` | m | 0.25 | 0.125 | 0.375 |
    | `leg1_hip_length` | m | 0.2828 | 0.1414 | 0.4243 |
    | `leg1_hip_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg1_upper_length` | m | 0.2828 | 0.1414 | 0.4243 |
    | `leg1_upper_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg1_ankle_length` | m | 0.5657 | 0.2828 | 0.8485 |
    | `leg1_ankle_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg2_hip_length` | m | 0.2828 | 0.1414 | 0.4243 |
    | `leg2_hip_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg2_upper_length` | m | 0.2828 | 0.1414 | 0.4243 |
    | `leg2_upper_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg2_ankle_length` | m | 0.5657 | 0.2828 | 0.8485 |
    | `leg2_ankle_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg3_hip_length` | m | 0.2828 | 0.1414 | 0.4243 |
    | `leg3_hip_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg3_upper_length` | m | 0.2828 | 0.1414 | 0.4243 |
    | `leg3_upper_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg3_ankle_length` | m | 0.5657 | 0.2828 | 0.8485 |
    | `leg3_ankle_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg4_hip_length` | m | 0.2828 | 0.1414 | 0.4243 |
    | `leg4_hip_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg4_upper_length` | m | 0.2828 | 0.1414 | 0.4243 |
    | `leg4_upper_radius` | m | 0.08 | 0.04 | 0.12 |
    | `leg4_ankle_length` | m | 0.5657 | 0.2828 | 0.8485 |
    | `leg4_ankle_radius` | m | 0.08 | 0.04 | 0.12 |

    Each capsule grows along its axis from its start; the next segment and its joint move with
    its end. Masses and inertias follow the geometry (density 5). The torso starts as high above
    the floor as the wider of two clearances of v5's requires: the widest of its sphere and
    capsules with the legs flat (v5's initial pose), and the lowest ankle tip with every ankle at
    the far end of its range, where the ankles swing within the first steps (v5's initial ankle
    angle, 0, lies outside their 30-70 degree range). Without the second, long ankles strike the
    floor and throw the body far above its healthy range at zero action.

    ## Action Space
    ``Box(-1, 1, (8,), float32)``: hip and ankle torques (gear 150), in v5's actuator order.

    ## Observation Space
    ``Box(-inf, inf, (105 + 25,), float64)``: the v5 observation (qpos[2:], qvel, and the
    clipped external contact forces of the bodies, unless
    ``include_cfrc_ext_in_observation=False`` leaves those out: 27 + 25), followed by the
    normalized design in [-1, 1] (left out with ``design_in_obs=False``).

    ## Rewards
    ``reward = reward_forward + reward_ctrl + reward_contact + reward_survive +
    reward_joint_limit``, each term in ``info`` under that name (the sum is exact):
    ``reward_forward`` is ``forward_reward_weight`` times the x velocity of ``main_body``,
    ``reward_ctrl`` is ``-ctrl_cost_weight * sum(action**2)``, ``reward_contact`` is
    ``-contact_cost_weight * sum(clip(cfrc_ext)**2)``, ``reward_survive`` is ``healthy_reward``
    while healthy, and ``reward_joint_limit`` is ``-joint_limit_cost_weight`` per hinge within 1%
    of a range end (Roboschool's cost; off by default).

    ## Starting State
    The design's initial pose with uniform qpos noise and normal qvel noise of scale
    ``reset_noise_scale`` from ``np_random``, as v5.

    ## Episode End
    Terminated when unhealthy (if ``terminate_when_unhealthy``): a non-finite state, or the torso
    height above the local ground outside ``healthy_z_range`` scaled to the design
    (``healthy_z_bounds``); or when the simulation goes unstable (``info["sim_unstable"]``).
    Under ``health_rule="v1"`` (the -v1 ids) the lower end scales by the height of the body
    lying on the ground (its widest radius over the default's 0.25 m), so that no body is ended
    by lying as the default body is not, and the upper end is the start height plus the
    default's 0.25 m of room above its start, scaled by how high the body stands on its
    steepest ankles; under ``"v0"`` (the -v0 ids) both ends scale by the start height over the
    default's (0.75 m). Derivation: ``docs/envs.md``, 'Health rules'. Truncated at 1000 steps
    by the registration.

    ## Arguments
    ``design``, ``incline_deg``, ``design_in_obs``, ``joint_limit_cost_weight``,
    ``health_rule`` as MorphHopper, and every ``Ant-v5`` argument with its v5 default:
    ``frame_skip``,
    ``default_camera_config``, ``forward_reward_weight``, ``ctrl_cost_weight``,
    ``contact_cost_weight``, ``healthy_reward``, ``main_body``, ``terminate_when_unhealthy``,
    ``healthy_z_range`` (for the default design), ``contact_force_range``,
    ``reset_noise_scale``, ``exclude_current_positions_from_observation``,
    ``include_cfrc_ext_in_observation``, plus ``MujocoEnv``'s rendering arguments.

    ## Version History
    - v1: the height bounds scale with the body lying (lower) and standing on its ankles
      (upper) instead of its start height; the same as v0 at the default design.
    - v0 (deprecated): initial version, on the physics and reward of Ant-v5. Since gym-morph
      0.2 the start height also keeps the ankles' clearance (the default design is unchanged).
    """

    robot_name = "Ant"
    batch_step = _AntBatchStep

    def __init__(
        self,
        design: DesignLike | None = None,
        incline_deg: float = 0.0,
        design_in_obs: bool = True,
        joint_limit_cost_weight: float = 0.0,
        health_rule: str = "v1",
        frame_skip: int = 5,
        default_camera_config: dict[str, float | int] = DEFAULT_CAMERA_CONFIG,
        forward_reward_weight: float = 1,
        ctrl_cost_weight: float = 0.5,
        contact_cost_weight: float = 5e-4,
        healthy_reward: float = 1.0,
        main_body: int | str = 1,
        terminate_when_unhealthy: bool = True,
        healthy_z_range: tuple[float, float] = (0.2, 1.0),
        contact_force_range: tuple[float, float] = (-1.0, 1.0),
        reset_noise_scale: float = 0.1,
        exclude_current_positions_from_observation: bool = True,
        include_cfrc_ext_in_observation: bool = True,
        **kwargs: Any,
    ) -> None:
        self._init_env(locals())

    @property
    def contact_forces(self) -> NDArray[np.float64]:
        """External contact forces of every body, clipped to ``contact_force_range``."""
        min_value, max_value = self._contact_force_range
        return np.clip(self.data.cfrc_ext, min_value, max_value)

    @property
    def is_healthy(self) -> bool:
        """Whether the state is finite and the torso within its (scaled) height range."""
        state = self.state_vector()
        if not np.isfinite(state).all():
            return False
        # v5 admits the range's ends ([min, max]); so does this, above the local ground.
        height = self._height_above_ground(state[0], state[2])
        return bool(self._z_low <= height <= self._z_high)

    def _v5_obs_parts(self) -> tuple[NDArray[np.float64], ...]:
        position = self.data.qpos.flatten()
        velocity = self.data.qvel.flatten()
        if self._exclude_current_positions_from_observation:
            position = position[2:]
        if self._include_cfrc_ext_in_observation:
            return position, velocity, self.contact_forces[1:].flatten()
        return position, velocity

    def step(self, action: NDArray[np.float32]) -> tuple:
        xy_position_before = self.data.body(self._main_body).xpos[:2].copy()
        unstable = self._simulate(action)
        xy_position_after = self.data.body(self._main_body).xpos[:2].copy()
        xy_velocity = (xy_position_after - xy_position_before) / self.dt
        x_velocity, y_velocity = xy_velocity
        info = {
            "x_position": self.data.qpos[0],
            "y_position": self.data.qpos[1],
            "distance_from_origin": np.linalg.norm(self.data.qpos[0:2], ord=2),
            "x_velocity": x_velocity,
            "y_velocity": y_velocity,
        }
        healthy = self.is_healthy
        terms = {
            "reward_forward": x_velocity * self._forward_reward_weight,
            "reward_ctrl": -self._ctrl_cost_weight * np.sum(np.square(action)),
            "reward_contact": -self._contact_cost_weight * np.sum(np.square(self.contact_forces)),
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
        qvel = self.init_qvel + self._reset_noise_scale * self.np_random.standard_normal(
            self.model.nv
        )
        self.set_state(qpos, qvel)
        return self._get_obs()

    def _v5_reset_info(self) -> dict[str, Any]:
        return {
            "x_position": self.data.qpos[0],
            "y_position": self.data.qpos[1],
            "distance_from_origin": np.linalg.norm(self.data.qpos[0:2], ord=2),
        }


#: The Ant in the robot registry. The default body's episode ends in the launch; it survives
#: lying and flipped, as in v5. Its poses are held with a gain of 1: its light body (density 5)
#: the planar robots' 5 throws off the ground.
ANT = RobotEntry(
    name="Ant",
    robot=Ant,
    env_class=MorphAntEnv,
    twin="Ant-v5",
    poses=(
        Pose("tall", "standing on the ankles' steepest angle (70 degrees)", ankles=70.0),
        Pose("low", "standing on the ankles' shallowest angle (30 degrees)", ankles=30.0),
        Pose("flipped", "lying on its back, legs up", ankles=30.0, flipped=True),
        Pose("thrown", "standing, thrown up by its own height", launch=1.0),
    ),
    pose_kp=1.0,
    entry_point="gym_morph.envs:MorphAntEnv",
)
