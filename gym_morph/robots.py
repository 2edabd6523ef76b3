"""The robots' bodies: their design parameters and how a design becomes geometry.

:class:`Robot` is the base of every body; :class:`Hopper`, :class:`Walker` and :class:`Ant` are
the shipped ones. Which bodies there are is the robot registry's
(:mod:`gym_morph.robot_registry`): :func:`get_robot` builds the body of a registered robot.

Each robot reads its reference geometry from the shipped Gymnasium v5 XML (``assets/``), so the
default design *is* the v5 model, bit for bit. A design is turned into a :class:`Geometry`: the
positions and sizes of every element that a design moves, written as ``reference + change``
so that the default design reproduces the XML values exactly. The same :class:`Geometry` is
written into an ``MjSpec`` for a full compile (:func:`gym_morph.build.compile_design`) or into a
live ``MjModel`` by the fast path (:class:`gym_morph.build.DesignWriter`); tests prove the two
agree.

The rules (as in the paper's reference code; see ``docs/reference.md``, section 'Design
parameters'):

- a capsule's length changes along its axis; child bodies and the joints on a link move with
  the end of the link they hang from;
- the foot scales about the ankle and keeps its back/front split;
- radii are set directly; masses and inertias follow from the geometry and the density;
- the root is placed so that the robot keeps the default model's ground clearance; for the Ant,
  also with its ankles at the far end of their range, where v5's initial pose (ankles at 0,
  outside their 30-70 degree range) swings them within its first steps.
"""

from __future__ import annotations

import functools
import math
import os
from dataclasses import dataclass, field

import mujoco
import numpy as np
from numpy.typing import NDArray

from gym_morph.design import DesignLike, DesignSpace
from gym_morph.robot_registry import robot_entry

ASSET_DIR = os.path.join(os.path.dirname(__file__), "assets")


@dataclass
class Geometry:
    """Every model value that a design sets, keyed by compiled element id.

    Attributes:
        body_pos: Body id -> position in the parent frame.
        geom_size: Geom id -> size (radius, half-length, 0) or (radius, 0, 0) for spheres and
            ``fromto`` capsules.
        geom_pos: Geom id -> position in the body frame (geoms given by pos/quat).
        geom_fromto: Geom id -> end points in the body frame (geoms given by ``fromto``).
        joint_pos: Joint id -> position in the body frame.
        joint_ref: Joint id -> reference position (qpos0 of slide/hinge joints).
        root_height: Height of the root body above the ground at qpos0, in metres.
    """

    body_pos: dict[int, list[float]] = field(default_factory=dict)
    geom_size: dict[int, list[float]] = field(default_factory=dict)
    geom_pos: dict[int, list[float]] = field(default_factory=dict)
    geom_fromto: dict[int, list[float]] = field(default_factory=dict)
    joint_pos: dict[int, list[float]] = field(default_factory=dict)
    joint_ref: dict[int, float] = field(default_factory=dict)
    root_height: float = 0.0


class Robot:
    """A robot whose link lengths and radii are design parameters.

    Subclasses read their reference geometry from ``self.spec`` (the parsed v5 XML) in
    ``_setup`` and turn a design into a :class:`Geometry` in ``_geometry``.
    """

    #: Robot name, used in error messages and docs (its registry entry's name).
    name: str = ""
    #: The model's XML file: a name in ``gym_morph/assets/``, or an absolute path (a robot of
    #: another package ships its XML next to its module).
    xml_file: str = ""
    #: Id of the root body (the torso).
    root_body: str = "torso"

    def __init__(self) -> None:
        self.xml_path = os.path.join(ASSET_DIR, self.xml_file)
        self.spec = mujoco.MjSpec.from_file(self.xml_path)
        self.model = self.spec.compile()
        self.root_id = self.spec.body(self.root_body).id
        self.design_space = self._setup()
        self.default_height = self.geometry(self.design_space.default).root_height
        self.default_rest_height = self.rest_height(self.design_space.default)

    def _setup(self) -> DesignSpace:
        raise NotImplementedError

    def _geometry(self, x: NDArray[np.float64]) -> Geometry:
        raise NotImplementedError

    def geometry(self, design: DesignLike, validate: bool = True) -> Geometry:
        """The geometry that ``design`` implies.

        Args:
            design: A design of :attr:`design_space`.
            validate: Check ``design`` first; ``False`` is for callers that already hold a
                validated float64 array (the env's hot path).
        """
        x = self.design_space.validate(design) if validate else design
        return self._geometry(x)  # type: ignore[arg-type]

    def height_scale(self, geometry: Geometry) -> float:
        """Standing height of a design relative to the default design's."""
        return geometry.root_height / self.default_height

    def rest_height(self, design: NDArray[np.float64]) -> float:
        """Highest the root body's centre can be in the robot's lowest resting pose, in metres.

        The planar robots rest on a knee (the end of the thigh on the ground, the thigh and
        torso upright above it); the Ant lies on its torso. Health rule v1 scales the lower
        bound of the healthy height range by this height (``docs/envs.md``, 'Health rules').

        Args:
            design: A validated design of :attr:`design_space` (float64).
        """
        raise NotImplementedError

    def rest_scale(self, design: NDArray[np.float64]) -> float:
        """:meth:`rest_height` of a design relative to the default design's (1.0 exactly there)."""
        return self.rest_height(design) / self.default_rest_height

    def healthy_z_bounds(
        self,
        z_range: tuple[float, float],
        design: NDArray[np.float64],
        geometry: Geometry,
        rule: str,
    ) -> tuple[float, float]:
        """The healthy range of the torso's height for a design, from the v5 twin's range.

        Rule ``"v0"`` scales both ends by the standing height; ``"v1"`` scales the lower end by
        :meth:`rest_height` and the upper end by :meth:`_v1_high`. Both give ``z_range`` itself
        at the default design. The derivation is in ``docs/envs.md``, 'Health rules'.

        Args:
            z_range: The v5 twin's ``healthy_z_range`` (for the default design).
            design: The validated design.
            geometry: Its geometry (:meth:`geometry`).
            rule: ``"v0"`` or ``"v1"``.
        """
        low, high = z_range
        scale = self.height_scale(geometry)
        if rule == "v0":
            return low * scale, high * scale
        return low * self.rest_scale(design), self._v1_high(high, design, geometry)

    def _v1_high(self, high: float, design: NDArray[np.float64], geometry: Geometry) -> float:
        # The torso may rise above its standing height by as much, relative to that height,
        # as the default body's may.
        return high * self.height_scale(geometry)

    # Helpers that read reference values from the spec (copies, never views).
    def _body(self, name: str) -> mujoco.MjsBody:
        return self.spec.body(name)

    @staticmethod
    def _vec(values) -> tuple[float, ...]:
        return tuple(float(v) for v in values)


class _PlanarWalker(Robot):
    """Hopper and Walker: a torso over one (Hopper) or two identical (Walker) legs.

    Parameters, in order: torso, thigh, leg, foot x (length, radius). Lengths are the
    capsules' cylinder lengths (twice the half-length in the XML).
    """

    #: Body names of each leg, (thigh, leg, foot); the Walker's legs share the parameters.
    legs: tuple[tuple[str, str, str], ...] = (("thigh", "leg", "foot"),)
    root_slide_z: str = "rootz"

    _parts = ("torso", "thigh", "leg", "foot")

    def _setup(self) -> DesignSpace:
        torso = self._body(self.root_body)
        self._torso_geom = torso.geoms[0]
        self._rootz = self.spec.joint(self.root_slide_z)
        thigh, leg, foot = (self._body(n) for n in self.legs[0])
        capsules = [self._torso_geom, thigh.geoms[0], leg.geoms[0], foot.geoms[0]]
        # The foot geom's centre sits this far in front of the ankle (the foot joint) along x.
        self._foot_centre = foot.geoms[0].pos[0] - foot.joints[0].pos[0]
        default = []
        for geom in capsules:
            default += [2.0 * geom.size[1], geom.size[0]]
        names = [f"{part}_{q}" for part in self._parts for q in ("length", "radius")]
        self._ref = {
            "torso_pos": self._vec(torso.pos),
            "rootz_ref": float(self._rootz.ref),
            "torso_size": self._vec(self._torso_geom.size),
        }
        self._leg_ref = []
        for thigh_name, leg_name, foot_name in self.legs:
            thigh, leg, foot = (self._body(n) for n in (thigh_name, leg_name, foot_name))
            self._leg_ref.append(
                {
                    "thigh": (thigh.id, self._vec(thigh.pos)),
                    "thigh_geom": (
                        thigh.geoms[0].id,
                        self._vec(thigh.geoms[0].pos),
                        self._vec(thigh.geoms[0].size),
                    ),
                    "leg": (leg.id, self._vec(leg.pos)),
                    "leg_geom": (leg.geoms[0].id, self._vec(leg.geoms[0].size)),
                    "leg_joint": (leg.joints[0].id, self._vec(leg.joints[0].pos)),
                    "foot": (foot.id, self._vec(foot.pos)),
                    "foot_geom": (
                        foot.geoms[0].id,
                        self._vec(foot.geoms[0].pos),
                        self._vec(foot.geoms[0].size),
                    ),
                }
            )
        return DesignSpace.scaled(names, default)

    def rest_height(self, design: NDArray[np.float64]) -> float:
        # Kneeling: the knee (thigh end or leg start, whichever capsule is wider) on the
        # ground, the thigh upright above it, the hip at the torso's lower end. A tilted thigh
        # or torso only lowers the torso's centre, so no pose with a knee down is higher.
        torso_length, _, thigh_length, thigh_radius, _, leg_radius = design[:6].tolist()
        return max(thigh_radius, leg_radius) + thigh_length + 0.5 * torso_length

    def _geometry(self, x: NDArray[np.float64]) -> Geometry:
        default = self.design_space.default
        # Changes of length, exactly zero at the default design, so that it reproduces the XML.
        # Plain floats: this runs at every design change, and numpy is slow on 3-vectors.
        d_torso, d_thigh, d_leg, d_foot = (x[0::2] - default[0::2]).tolist()
        r_torso, r_thigh, r_leg, r_foot = x[1::2].tolist()
        foot_scale = float(x[6] / default[6])
        g = Geometry()
        # Lowest point at qpos0: the bottom of the foot or of the leg capsule, whichever is
        # wider, below the ankle; keep its clearance.
        d_height = (
            0.5 * d_torso
            + d_thigh
            + d_leg
            + (max(r_foot, r_leg) - max(float(default[7]), float(default[5])))
        )
        ref = self._ref
        g.body_pos[self.root_id] = _shifted(ref["torso_pos"], 2, d_height)
        g.joint_ref[self._rootz.id] = ref["rootz_ref"] + d_height
        g.root_height = ref["torso_pos"][2] + d_height
        g.geom_size[self._torso_geom.id] = [r_torso, ref["torso_size"][1] + 0.5 * d_torso, 0.0]
        for leg_ref in self._leg_ref:
            body, pos = leg_ref["thigh"]
            g.body_pos[body] = _shifted(pos, 2, -0.5 * d_torso)
            geom, pos, size = leg_ref["thigh_geom"]
            g.geom_pos[geom] = _shifted(pos, 2, -0.5 * d_thigh)
            g.geom_size[geom] = [r_thigh, size[1] + 0.5 * d_thigh, 0.0]
            body, pos = leg_ref["leg"]
            g.body_pos[body] = _shifted(pos, 2, -(d_thigh + 0.5 * d_leg))
            geom, size = leg_ref["leg_geom"]
            g.geom_size[geom] = [r_leg, size[1] + 0.5 * d_leg, 0.0]
            joint, pos = leg_ref["leg_joint"]
            g.joint_pos[joint] = _shifted(pos, 2, 0.5 * d_leg)
            body, pos = leg_ref["foot"]
            g.body_pos[body] = _shifted(pos, 2, -0.5 * d_leg)
            geom, pos, size = leg_ref["foot_geom"]
            g.geom_pos[geom] = _shifted(pos, 0, self._foot_centre * (foot_scale - 1.0))
            g.geom_size[geom] = [r_foot, size[1] + 0.5 * d_foot, 0.0]
        return g


def _shifted(vec: tuple[float, ...], axis: int, delta: float) -> list[float]:
    """``vec`` with ``delta`` added to one component."""
    out = list(vec)
    out[axis] += delta
    return out


class Hopper(_PlanarWalker):
    """The Hopper-v5 body: torso, thigh, leg, foot."""

    name = "Hopper"
    xml_file = "hopper.xml"


class Walker(_PlanarWalker):
    """The Walker2d-v5 body; both legs share one set of parameters (symmetry, as in the paper)."""

    name = "Walker"
    xml_file = "walker2d.xml"
    legs = (("thigh", "leg", "foot"), ("thigh_left", "leg_left", "foot_left"))


class Ant(Robot):
    """The Ant-v5 body: a torso sphere and four legs of three capsules each.

    Parameters, in order: ``torso_radius``, then for ``leg1`` .. ``leg4`` (the XML's
    ``front_left_leg``, ``front_right_leg``, ``back_leg``, ``right_back_leg``, whose joints are
    ``hip_1/ankle_1`` .. ``hip_4/ankle_4``) the ``hip`` segment, ``upper`` leg and ``ankle``
    capsules x (length, radius). Legs are independent.
    """

    name = "Ant"
    xml_file = "ant.xml"
    leg_bodies = ("front_left_leg", "front_right_leg", "back_leg", "right_back_leg")
    _segments = ("hip", "upper", "ankle")

    def _setup(self) -> DesignSpace:
        torso = self._body(self.root_body)
        self._torso_geom = torso.geoms[0]
        self._torso_pos = self._vec(torso.pos)
        names = ["torso_radius"]
        default = [self._torso_geom.size[0]]
        self._legs = []
        # sin of the steepest angle each leg's ankle joint admits (70 degrees in v5).
        self._ankle_sin: list[float] = []
        for k, leg_name in enumerate(self.leg_bodies, start=1):
            body = self._body(leg_name)
            segments = []
            for segment in self._segments:
                if segment == "ankle":
                    low, high = self.model.jnt_range[body.joints[0].id]
                    self._ankle_sin.append(math.sin(max(abs(low), abs(high))))
                geom = body.geoms[0]
                fromto = self._vec(geom.fromto)
                axis = [fromto[3 + k] - fromto[k] for k in range(3)]
                length = math.sqrt(axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2])
                child = body.bodies[0] if body.bodies else None
                segments.append(
                    {
                        "geom": geom.id,
                        "fromto": fromto,
                        "unit": tuple(a / length for a in axis),
                        "child": None if child is None else (child.id, self._vec(child.pos)),
                    }
                )
                names += [f"leg{k}_{segment}_length", f"leg{k}_{segment}_radius"]
                default += [length, geom.size[0]]
                body = child
            self._legs.append(segments)
        space = DesignSpace.scaled(names, default)
        self._ankles = [space.index(f"leg{k}_ankle_length") for k in range(1, 5)]
        self._ankle_reach_default = self._ankle_reach(space.default)
        return space

    def rest_height(self, design: NDArray[np.float64]) -> float:
        # Lying level on the ground (belly or back): the hip segments and upper legs lie in
        # the torso's plane, so the widest of the sphere and the capsules holds the centre up.
        return float(np.max(design[0::2]))

    def _v1_high(self, high: float, design: NDArray[np.float64], geometry: Geometry) -> float:
        # The Ant starts in the air (v5's 0.75 m) and drops onto its feet, so its start height
        # says little of its size: a short-legged body starts high above the stance it lands
        # in. The room above the start is the default's (1.0 - 0.75 m) scaled by how high the
        # body stands on its steepest ankles, so that the same bounce, relative to the body,
        # ends every body's episode.
        stance = self._ankle_reach(design) / self._ankle_reach_default
        return geometry.root_height + (high - self.default_height) * stance

    def _ankle_reach(self, x: NDArray[np.float64]) -> float:
        # Depth of the lowest ankle tip below the torso centre when every ankle is at the far
        # end of its range (the hip segments and upper legs stay level: their joints turn about
        # z), radius included.
        xs = x.tolist()
        return max(xs[i] * sin + xs[i + 1] for i, sin in zip(self._ankles, self._ankle_sin))

    def _geometry(self, x: NDArray[np.float64]) -> Geometry:
        default = self.design_space.default
        d = (x - default).tolist()
        xs = x.tolist()
        g = Geometry()
        # At qpos0 the legs lie flat through the torso centre: the lowest point is the widest
        # of the torso sphere and the capsules, below the centre. The ankles then swing into
        # their range at once, overshooting to its far end; long ankles would strike the floor
        # and throw the body upwards (up to 5 times its starting height, far above the healthy
        # range), so the root also keeps the default's clearance for the ankles at that end.
        # Both changes are exactly 0 at the default design, which stays v5's.
        d_flat = float(np.max(x[0::2]) - np.max(default[0::2]))
        d_height = max(d_flat, self._ankle_reach(x) - self._ankle_reach_default)
        g.body_pos[self.root_id] = _shifted(self._torso_pos, 2, d_height)
        g.root_height = self._torso_pos[2] + d_height
        g.geom_size[self._torso_geom.id] = [xs[0], 0.0, 0.0]
        i = 1
        for segments in self._legs:
            for seg in segments:
                d_length, radius = d[i], xs[i + 1]
                unit = seg["unit"]
                fromto = list(seg["fromto"])
                for k in range(3):
                    fromto[3 + k] += unit[k] * d_length
                g.geom_fromto[seg["geom"]] = fromto
                g.geom_size[seg["geom"]] = [radius, 0.0, 0.0]
                if seg["child"] is not None:
                    body, pos = seg["child"]
                    g.body_pos[body] = [pos[k] + unit[k] * d_length for k in range(3)]
                i += 2
        return g


@functools.cache
def get_robot(name: str) -> Robot:
    """The shared, read-only body of the registered robot ``name`` (``Hopper``, ``Walker``,
    ``Ant``, or one added with :func:`gym_morph.robot_registry.register_robot`).

    Raises:
        ValueError: If no robot of that name is registered, with the names there are.
    """
    return robot_entry(name).robot()
