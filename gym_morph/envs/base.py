"""The shared machinery of the design-parameterized MuJoCo envs.

:class:`MorphMujocoEnv` is Gymnasium's ``MujocoEnv`` with three additions: the model is built from
a design (and an inclined floor), the design can change between episodes at almost no cost
(:class:`gym_morph.build.DesignWriter`), and the normalized design is appended to the observation.
The physics, reward, termination and reset noise of each robot follow its Gymnasium v5 twin; the
subclasses hold those, line for line.
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Sequence
from typing import Any, ClassVar

import mujoco
import numpy as np
from gymnasium import utils
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv
from gymnasium.spaces import Box
from numpy.typing import NDArray

from gym_morph.build import DesignWriter, apply_to_spec, make_spec
from gym_morph.design import DesignLike, DesignSpace
from gym_morph.envs.design_api import DesignAPI
from gym_morph.robots import Robot, get_robot

#: The health rules: how the v5 twin's healthy height range scales with the design. ``"v0"``
#: scales both bounds by the standing height; ``"v1"`` scales the lower bound by the height of
#: the lowest resting pose (:meth:`gym_morph.robots.Robot.rest_height`) and the upper bound as
#: each robot derives it (:meth:`gym_morph.robots.Robot.healthy_z_bounds`). See
#: ``docs/envs.md``, 'Health rules'.
HEALTH_RULES = ("v1", "v0")

# MuJoCo's warnings of a bad qpos, qvel or qacc (it resets the simulation on each): the counters
# an env watches to tell a blown-up step (the batched vector envs watch the same ones).
INSTABILITY_WARNINGS = slice(
    int(mujoco.mjtWarning.mjWARN_BADQPOS), int(mujoco.mjtWarning.mjWARN_BADQACC) + 1
)


class MorphMujocoEnv(DesignAPI, MujocoEnv, utils.EzPickle):
    """Base class of the Morph envs; see the robot envs for the documentation of each.

    Subclasses set ``robot_name`` (the name of their robot's entry in
    :mod:`gym_morph.robot_registry`, whose body :func:`gym_morph.robots.get_robot` builds),
    declare their arguments in a typed signature (Gymnasium style) whose body is
    ``self._init_env(locals())``, implement ``step``, ``reset_model``, ``_v5_obs_parts`` and
    ``_v5_reset_info`` as their v5 twin does, and set ``batch_step`` to their batched twin.
    """

    robot_name: str = ""
    metadata = {"render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"]}
    #: The batched twin of the robot's ``step`` (see :class:`BatchStep`); None: not batchable.
    batch_step: ClassVar[type[BatchStep] | None] = None

    def __init__(
        self,
        design: DesignLike | None = None,
        incline_deg: float = 0.0,
        design_in_obs: bool = True,
        joint_limit_cost_weight: float = 0.0,
        health_rule: str = "v1",
        frame_skip: int = 4,
        default_camera_config: dict[str, float | np.ndarray] | None = None,
        **kwargs: Any,
    ) -> None:
        self.robot: Robot = get_robot(self.robot_name)
        if health_rule not in HEALTH_RULES:
            raise ValueError(
                f"health_rule={health_rule!r} is not one of {HEALTH_RULES}: 'v1' (the default, "
                "of the -v1 ids) or 'v0' (the deprecated rule of the -v0 ids)"
            )
        self._health_rule = health_rule
        space = self.robot.design_space
        self._init_design(design)
        if not math.isfinite(incline_deg) or abs(incline_deg) >= 45:
            raise ValueError(f"incline_deg={incline_deg} must be a finite angle in (-45, 45)")
        if joint_limit_cost_weight < 0:
            raise ValueError(f"joint_limit_cost_weight={joint_limit_cost_weight} must be >= 0")
        self._incline_deg = float(incline_deg)
        self._slope = math.tan(math.radians(incline_deg))
        self._design_in_obs = design_in_obs
        self._joint_limit_cost_weight = float(joint_limit_cost_weight)
        self._geometry = self.robot.geometry(self._design)
        MujocoEnv.__init__(
            self,
            self.robot.xml_path,
            frame_skip,
            observation_space=None,
            default_camera_config=default_camera_config,
            **kwargs,
        )
        self.metadata = {
            "render_modes": ["human", "rgb_array", "depth_array", "rgbd_tuple"],
            "render_fps": int(np.round(1.0 / self.dt)),
        }
        self._writer = DesignWriter(self.model, self.robot)
        # A live view of MuJoCo's counters of bad qpos, qvel and qacc warnings (consecutive).
        self._instability_counts = self.data.warning.number[INSTABILITY_WARNINGS]
        self._set_design_constants(self._design)
        limited = [
            j
            for j in range(self.model.njnt)
            if self.model.jnt_limited[j] and self.model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE
        ]
        self._limit_qposadr = self.model.jnt_qposadr[limited]
        self._limit_low = self.model.jnt_range[limited, 0].copy()
        self._limit_span = self.model.jnt_range[limited, 1] - self._limit_low
        v5_size = self._v5_obs().size
        high = np.full(v5_size + (space.dim if design_in_obs else 0), np.inf)
        if design_in_obs:
            high[v5_size:] = 1.0
        self.observation_space = Box(low=-high, high=high, dtype=np.float64)

    def _init_env(self, arguments: dict[str, Any]) -> None:
        """Set up a robot env from the ``locals()`` of its ``__init__``, called first thing there.

        The env is pickled by its arguments (as keywords), every robot-specific (v5) argument
        ``name`` is stored as ``self._name`` as v5 names it, and the arguments common to every
        robot go to :class:`MorphMujocoEnv`'s own setup.

        Args:
            arguments: The subclass's ``locals()``: its named arguments, ``self``, and ``kwargs``.

        Raises:
            TypeError: If ``kwargs`` holds an argument that neither the robot nor
                :class:`MorphMujocoEnv` (with ``MujocoEnv``'s rendering arguments) takes.
        """
        named = {k: v for k, v in arguments.items() if k not in ("self", "__class__", "kwargs")}
        extra = arguments.get("kwargs", {})
        # Only ``kwargs`` can hold a stranger: Python has already checked the named arguments.
        unknown = [k for k in extra if k not in _COMMON_ARGUMENTS]
        if unknown:
            plural = "s" if len(unknown) > 1 else ""
            raise TypeError(
                f"{type(self).__name__}.__init__() got unexpected keyword argument{plural} "
                + ", ".join(map(repr, unknown))
            )
        everything = {**named, **extra}
        utils.EzPickle.__init__(self, **everything)
        common = {}
        for name, value in everything.items():
            if name in _COMMON_ARGUMENTS:
                common[name] = value
            else:
                setattr(self, f"_{name}", value)  # before the setup, which builds observations
        MorphMujocoEnv.__init__(self, **common)

    # ----------------------------------------------------------------------- the design API
    @property
    def design_space(self) -> DesignSpace:
        """The robot's design space (names, units, default, bounds)."""
        return self.robot.design_space

    @property
    def incline_deg(self) -> float:
        """Slope of the ground along +x, in degrees."""
        return self._incline_deg

    @property
    def standing_height(self) -> float:
        """Height of the root body at the start of an episode (before reset noise), in metres."""
        return self._geometry.root_height

    @property
    def health_rule(self) -> str:
        """The health rule, ``"v1"`` or ``"v0"`` (see :data:`HEALTH_RULES`)."""
        return self._health_rule

    @property
    def healthy_z_bounds(self) -> tuple[float, float]:
        """This design's healthy range of the torso's height above the local ground, in metres.

        The v5 twin's ``healthy_z_range`` scaled to the design by the health rule; v5's own at
        the default design. The ends are excluded (Hopper, Walker) or included (Ant) as in v5.
        """
        return self._z_low, self._z_high

    # ---------------------------------------------------------------------------- internals
    def _initialize_simulation(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        spec = make_spec(self.robot, self._incline_deg)
        apply_to_spec(spec, self._geometry)
        model = spec.compile()
        model.vis.global_.offwidth = max(model.vis.global_.offwidth, self.width)
        model.vis.global_.offheight = max(model.vis.global_.offheight, self.height)
        return model, mujoco.MjData(model)

    def _set_design_constants(self, design: NDArray[np.float64]) -> None:
        self._design_obs = self.design_space.normalize(design)
        # v1's lower bound scales with the height of the lowest resting pose, so that no body
        # can rest above it; v0's with the standing height.
        self._z_low, self._z_high = self.robot.healthy_z_bounds(
            self._healthy_z_range, design, self._geometry, self._health_rule
        )
        self.init_qpos = self.model.qpos0.copy()

    def _apply_design(self, design: NDArray[np.float64]) -> None:
        geometry = self.robot.geometry(design, validate=False)  # validated by the caller
        self._writer.apply(geometry)
        self._geometry = geometry
        self._set_design_constants(design)  # DesignAPI records the design itself

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[NDArray[np.float64], dict[str, Any]]:
        self._begin_episode(seed)
        return super().reset(seed=seed, options=options)

    def _get_obs(self) -> NDArray[np.float64]:
        if self._design_in_obs:
            return np.concatenate((*self._v5_obs_parts(), self._design_obs))
        return np.concatenate(self._v5_obs_parts())

    def _v5_obs(self) -> NDArray[np.float64]:
        """The observation of the v5 twin (without the design)."""
        return np.concatenate(self._v5_obs_parts())

    def _v5_obs_parts(self) -> tuple[NDArray[np.float64], ...]:
        raise NotImplementedError

    def _height_above_ground(self, x: float, z: float) -> float:
        """Height of the point (x, z) above the inclined ground directly below it."""
        return z - x * self._slope

    def _healthy_z(self, z: float, x: float) -> bool:
        # v5's exclusive range, against the range scaled to this design by the health rule.
        height = self._height_above_ground(x, z)
        return self._z_low < height < self._z_high

    def _joint_limit_count(self) -> int:
        # Roboschool's definition: a joint is at its limit when its angle, normalized to
        # [-1, 1] over its range, is beyond 0.99 in magnitude.
        q = self.data.qpos[self._limit_qposadr]
        u = 2.0 * (q - self._limit_low) / self._limit_span - 1.0
        return int(np.count_nonzero(np.abs(u) > 0.99))

    def _finish_reward(self, terms: dict[str, float]) -> float:
        weight = self._joint_limit_cost_weight
        terms["reward_joint_limit"] = -weight * self._joint_limit_count() if weight else 0.0
        reward = 0.0
        for value in terms.values():
            reward += value
        return reward

    def _simulate(self, action: NDArray[np.float32]) -> bool:
        """Step the physics; return whether MuJoCo had to reset a blown-up simulation."""
        # On a NaN, infinite or huge qpos, qvel or qacc MuJoCo resets the data in the middle of
        # the step and counts a warning. It checks qacc before integrating, so a step that
        # passed leaves a finite state: the counters are all there is to watch.
        counts = self._instability_counts
        before = counts.tobytes()
        self.do_simulation(action, self.frame_skip)
        return counts.tobytes() != before

    def _get_reset_info(self) -> dict[str, Any]:
        return self._info(self._v5_reset_info())

    def _v5_reset_info(self) -> dict[str, Any]:
        raise NotImplementedError

    def _end_step(
        self, unstable: bool, reward: float, healthy: bool, info: dict[str, Any]
    ) -> tuple:
        """The step's return value, as v5 makes it, or the end of an unstable episode."""
        if unstable:
            return self._unstable_step(info)
        obs = self._get_obs()
        info["sim_unstable"] = False
        terminated = (not healthy) and self._terminate_when_unhealthy
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, False, self._info(info)

    def _unstable_step(self, info: dict[str, Any]) -> tuple:
        # Report a blown-up simulation as the end of the episode, never as an exception; the
        # reward terms are zero so that one bad design cannot poison a batch of returns.
        for key in list(info):
            if key.startswith("reward_"):
                info[key] = 0.0
        info["sim_unstable"] = True
        obs = np.nan_to_num(self._get_obs(), nan=0.0, posinf=0.0, neginf=0.0)
        return obs, 0.0, True, False, self._info(info)

    # --------------------------------------------------------------------------- pickling
    def __getstate__(self) -> dict[str, Any]:
        state = utils.EzPickle.__getstate__(self)
        state["design_api"] = self._design_state()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        design_state = state.pop("design_api", None)
        utils.EzPickle.__setstate__(self, state)
        if design_state is not None:
            self._load_design_state(design_state)


class BatchStep:
    """A Morph env's ``step``, computed for a batch of envs of one class and arguments in numpy.

    Each robot module holds the subclass next to its env's ``step``, of which it is the batched
    twin, line for line: given the physics of every env of the batch after the same ``mj_step``
    calls, it returns for each what that env's ``step`` would have returned, bit for bit
    (``tests/gym_morph/vector/`` checks it against ``DummyVecEnv`` for every id). Every
    constant is read from the envs, the per-design ones again after each reset (:meth:`refresh`).
    The engine of the batched vector envs (:class:`gym_morph.vector.engine.Batch`) steps the
    physics and calls it.

    The physics comes in ``g``: a dict from the MjData field names of :attr:`fields` (and
    ``"qpos"``, ``"qvel"``) to ``(n, ...)`` arrays, one row per env, of their values after the
    env's last step or reset.

    Args:
        envs: The envs of the batch, all of this twin's class, made with the same arguments.
    """

    #: MjData fields that the step reads, gathered into ``g`` after every step and reset.
    fields: ClassVar[tuple[str, ...]] = ("qpos", "qvel")
    #: Attributes the step reads that are the same for every env of the batch (the env's
    #: arguments and what derives from them): copied from the first env. A subclass adds its
    #: own with ``shared = BatchStep.shared + (...)``.
    shared: ClassVar[tuple[str, ...]] = (
        "dt",
        "_slope",
        "_design_in_obs",
        "_joint_limit_cost_weight",
        "_limit_qposadr",
        "_limit_low",
        "_limit_span",
        "_terminate_when_unhealthy",
        "_forward_reward_weight",
        "_ctrl_cost_weight",
        "_healthy_reward",
        "_healthy_z_range",
        "_exclude_current_positions_from_observation",
    )

    def __init__(self, envs: Sequence[MorphMujocoEnv]) -> None:
        first = envs[0]
        n = len(envs)
        self.n = n
        for name in self.shared:
            setattr(self, name, getattr(first, name))
        # The env tests its truth (``and``); the batch masks with ``&``, which needs a bool.
        self._terminate_when_unhealthy = bool(self._terminate_when_unhealthy)
        self._z_low = np.empty(n)
        self._z_high = np.empty(n)
        self.init_qpos = np.empty((n, first.model.nq))
        self._design_obs = np.empty((n, first.design_space.dim))
        for i, env in enumerate(envs):
            self.refresh(i, env)

    def refresh(self, i: int, env: MorphMujocoEnv) -> None:
        """Read env ``i``'s per-design constants (after its reset, which may switch design)."""
        self._z_low[i] = env._z_low
        self._z_high[i] = env._z_high
        self.init_qpos[i] = env.init_qpos
        self._design_obs[i] = env._design_obs

    def before(self, g: dict[str, NDArray]) -> Any:
        """What the step needs of the state before the physics steps (positions, say)."""
        raise NotImplementedError

    def step(
        self, g: dict[str, NDArray], before: Any, actions: NDArray, unstable: NDArray[np.bool_]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], dict[str, NDArray]]:
        """Observations, rewards, terminations and the step infos' values of every env.

        Args:
            g: The physics after the step.
            before: What :meth:`before` returned before the step.
            actions: ``(n, nu)``, as given to the envs.
            unstable: Which envs MuJoCo had to reset in the middle of the step.

        Returns:
            ``(obs, reward, terminated, columns)``: ``columns`` maps each key of the step info
            before ``sim_unstable`` and the design (in the env's order) to its ``(n,)`` values.
        """
        raise NotImplementedError

    def observe(self, g: dict[str, NDArray]) -> NDArray[np.float64]:
        """The observations of every env (``_get_obs``)."""
        parts = self._v5_obs_parts(g)
        if self._design_in_obs:
            return np.concatenate((*parts, self._design_obs), axis=1)
        return np.concatenate(parts, axis=1)

    def _v5_obs_parts(self, g: dict[str, NDArray]) -> tuple[NDArray[np.float64], ...]:
        raise NotImplementedError

    def _height_above_ground(self, x: NDArray, z: NDArray) -> NDArray[np.float64]:
        return z - x * self._slope

    def _healthy_z(self, z: NDArray, x: NDArray) -> NDArray[np.bool_]:
        height = self._height_above_ground(x, z)
        return (self._z_low < height) & (height < self._z_high)

    def _ctrl_cost(self, weight: float, actions: NDArray) -> NDArray:
        # ``-weight * np.sum(np.square(action))`` of each env: a row's sum adds in the order of
        # the 1-D sum, and the product takes the type that numpy gives the scalar product (the
        # action's float32 under numpy 2's promotion, float64 under numpy 1's).
        sums = np.sum(np.square(actions), axis=1)
        dtype = (-weight * sums.dtype.type(1)).dtype
        return -weight * sums.astype(dtype, copy=False)

    def _joint_limit_count(self, qpos: NDArray[np.float64]) -> NDArray[np.int64]:
        u = 2.0 * (qpos[:, self._limit_qposadr] - self._limit_low) / self._limit_span - 1.0
        return np.count_nonzero(np.abs(u) > 0.99, axis=1)

    def _end_step(
        self,
        g: dict[str, NDArray],
        terms: dict[str, NDArray],
        info: dict[str, NDArray],
        healthy: NDArray[np.bool_],
        unstable: NDArray[np.bool_],
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.bool_], dict[str, NDArray]]:
        """``_finish_reward``, ``_end_step`` and ``_unstable_step`` of the batch."""
        weight = self._joint_limit_cost_weight
        terms["reward_joint_limit"] = (
            -weight * self._joint_limit_count(g["qpos"]) if weight else np.zeros(self.n)
        )
        reward: Any = 0.0
        for value in terms.values():
            reward = reward + value  # in the env's order of terms
        obs = self.observe(g)
        terminated = unstable | (~healthy & self._terminate_when_unhealthy)
        if unstable.any():
            for key, value in terms.items():
                terms[key] = np.where(unstable, 0.0, value)
            reward = np.where(unstable, 0.0, reward)
            obs[unstable] = np.nan_to_num(obs[unstable], nan=0.0, posinf=0.0, neginf=0.0)
        info.update(terms)
        return obs, reward, terminated, info


def _common_arguments() -> frozenset[str]:
    # What MorphMujocoEnv.__init__ takes by name, plus MujocoEnv's rendering arguments (all but
    # the model path and observation space, which the base class sets itself).
    own = inspect.signature(MorphMujocoEnv.__init__).parameters
    mujoco_env = inspect.signature(MujocoEnv.__init__).parameters
    names = {n for n, p in own.items() if p.kind is p.POSITIONAL_OR_KEYWORD}
    names |= set(mujoco_env) - {"model_path", "observation_space"}
    return frozenset(names - {"self"})


#: The arguments of every Morph env; :meth:`MorphMujocoEnv._init_env` takes the others for v5's.
_COMMON_ARGUMENTS = _common_arguments()
