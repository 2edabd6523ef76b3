"""Building MuJoCo models from designs: a full ``MjSpec`` compile, and the in-place
:class:`DesignWriter` that equals it.

A full compile costs about 1.3-2 ms here, as much as a whole episode of an untrained Hopper, so
the envs change body with :class:`DesignWriter`: it writes the design's geometry into the live
``MjModel`` and recomputes, with MuJoCo's own formulas, everything the compiler derives from it
(geom masses and inertias, body inertial frames, bounding spheres and boxes, model statistics),
then calls ``mj_setConst`` for the rest. ``tests/gym_morph/test_build.py`` proves that every model
array equals a fresh compile of the same design and that trajectories are identical.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import mujoco
import numpy as np
from numpy.typing import NDArray

from gym_morph.robots import Geometry, Robot

#: Name of the ground geom in the shipped XMLs.
FLOOR_GEOM = "floor"

_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
_MJEPS = 1e-14  # mjEPS of MuJoCo's compiler (user_util.h)

_MODEL_ARRAYS = (
    "body_pos", "qpos0", "qpos_spring", "jnt_pos", "geom_pos", "geom_quat", "geom_size",
    "geom_rbound", "geom_aabb", "body_mass", "body_inertia", "body_ipos", "body_iquat",
    "bvh_aabb", "geom_bodyid",
)  # fmt: skip
_DATA_ARRAYS = ("qpos", "xpos", "xipos", "xanchor", "site_xpos", "geom_xpos", "M")


def floor_quat(incline_deg: float) -> NDArray[np.float64]:
    """Orientation of a ground plane that rises by ``incline_deg`` along +x.

    A rotation about +y by ``-incline_deg`` tilts the plane's normal towards -x, so the plane's
    height grows with x: ``z = x * tan(incline)``.
    """
    half = -0.5 * math.radians(incline_deg)
    return np.array([math.cos(half), 0.0, math.sin(half), 0.0])


def make_spec(robot: Robot, incline_deg: float = 0.0) -> mujoco.MjSpec:
    """A fresh spec of ``robot``'s XML at the default design, the floor inclined if asked."""
    spec = mujoco.MjSpec.from_file(robot.xml_path)
    if incline_deg:
        spec.geom(FLOOR_GEOM).quat = floor_quat(incline_deg)
    return spec


def apply_to_spec(spec: mujoco.MjSpec, geometry: Geometry) -> None:
    """Write ``geometry`` into ``spec`` (element ids are those of the compiled model)."""
    bodies, geoms, joints = spec.bodies, spec.geoms, spec.joints
    for i, pos in geometry.body_pos.items():
        bodies[i].pos = pos
    for i, size in geometry.geom_size.items():
        geoms[i].size = size
    for i, pos in geometry.geom_pos.items():
        geoms[i].pos = pos
    for i, fromto in geometry.geom_fromto.items():
        geoms[i].fromto = fromto
    for i, pos in geometry.joint_pos.items():
        joints[i].pos = pos
    for i, ref in geometry.joint_ref.items():
        joints[i].ref = ref


def compile_design(robot: Robot, design, incline_deg: float = 0.0) -> mujoco.MjModel:
    """Build and compile the model of ``design`` from the XML: the reference for the fast path."""
    spec = make_spec(robot, incline_deg)
    apply_to_spec(spec, robot.geometry(design))
    return spec.compile()


def _capsule_mass_inertia(density: float, radius: float, half: float) -> tuple[float, list]:
    # The order of operations is MuJoCo's (user_objects.cc, mjCGeom::GetVolume/SetInertia), so
    # the results are bit-identical to the compiler's. Plain floats: for a dozen geoms they are
    # several times faster than numpy's per-call overhead.
    height = 2 * half
    volume = math.pi * (radius * radius * height + 4 * radius * radius * radius / 3)
    mass = density * volume
    sphere_mass = mass * 4 * radius / (4 * radius + 3 * height)
    cylinder_mass = mass - sphere_mass
    ixx = cylinder_mass * (3 * radius * radius + height * height) / 12
    izz = cylinder_mass * radius * radius / 2
    sphere_inertia = 2 * sphere_mass * radius * radius / 5
    ixx += sphere_inertia + sphere_mass * height * (3 * radius + 2 * height) / 8
    izz += sphere_inertia
    return mass, [ixx, ixx, izz]


def _sphere_mass_inertia(density: float, radius: float) -> tuple[float, list]:
    mass = density * (4 * math.pi * radius * radius * radius / 3)
    inertia = 2 * mass * radius * radius / 5
    return mass, [inertia, inertia, inertia]


def _sequential_sum(values: list[float]) -> float:
    # Left to right, as MuJoCo's C loops add (numpy's pairwise sum rounds differently).
    total = 0.0
    for v in values:
        total += v
    return total


class DesignWriter:
    """Changes the body of a live ``MjModel`` in place, as a recompile would.

    The model keeps its identity, sizes and memory, so an ``MjData``, a renderer or anything else
    holding it stays valid. Only designs of ``robot`` are accepted, on a model compiled from the
    robot's XML (any incline).

    Args:
        model: A model compiled from ``robot``'s XML; it is modified by :meth:`apply`.
        robot: The robot whose designs will be written.
    """

    def __init__(self, model: mujoco.MjModel, robot: Robot) -> None:
        sizes = ("nbody", "njnt", "ngeom", "nu", "nq")
        if any(getattr(model, n) != getattr(robot.model, n) for n in sizes):
            raise ValueError(
                f"this model was not compiled from the {robot.name} XML: it has "
                + ", ".join(f"{n}={getattr(model, n)}" for n in sizes)
                + "; compile it with gym_morph.build.compile_design(robot, design)"
            )
        self.model = model
        self.robot = robot
        m = model
        self._data = mujoco.MjData(m)  # scratch space for mj_setConst and statistics
        # Views of the arrays written at every design change: an MjModel attribute access
        # builds a new numpy view each time, which costs as much as the write.
        self._m = SimpleNamespace(
            **{name: getattr(m, name) for name in _MODEL_ARRAYS},
            stat=m.stat,
            nbody=m.nbody,
            nv=m.nv,
        )
        self._d = SimpleNamespace(**{name: getattr(self._data, name) for name in _DATA_ARRAYS})
        geometry = robot.geometry(robot.design_space.default)
        geoms = sorted(geometry.geom_size)
        for i in geoms:
            body = m.geom_bodyid[i]
            # One geom per body lets the body's inertial frame be the geom's frame, as the
            # compiler then makes it.
            if m.body_geomnum[body] != 1 or m.body_bvhnum[body] != 1:
                raise ValueError(f"{robot.name}: body {body} must hold exactly one geom")
            if int(m.geom_type[i]) not in (_CAPSULE, _SPHERE):
                raise ValueError(f"{robot.name}: geom {i} is not a capsule or sphere")
        # (geom, body, bvh node, density, is sphere) of every geom a design resizes.
        self._geoms = [
            (
                i,
                int(m.geom_bodyid[i]),
                int(m.body_bvhadr[m.geom_bodyid[i]]),
                float(robot.spec.geoms[i].density),
                int(m.geom_type[i]) == _SPHERE,
            )
            for i in geoms
        ]
        self._geom_ids = np.array(geoms)
        self._body_ids = np.array([g[1] for g in self._geoms])
        self._bvh_ids = np.array([g[2] for g in self._geoms])
        self._qposadr = {j: int(m.jnt_qposadr[j]) for j in geometry.joint_ref}
        # A free joint's qpos0 (and spring reference) is its body's position at compile time.
        self._free_qposadr = {
            int(m.jnt_bodyid[j]): int(m.jnt_qposadr[j])
            for j in range(m.njnt)
            if int(m.jnt_type[j]) == _FREE and int(m.jnt_bodyid[j]) in geometry.body_pos
        }
        self._setup_statistics()

    def apply(self, geometry: Geometry) -> None:
        """Write ``geometry`` and everything derived from it into the model."""
        m = self._m
        m.body_pos[list(geometry.body_pos)] = list(geometry.body_pos.values())
        for i, adr in self._free_qposadr.items():
            m.qpos0[adr : adr + 3] = geometry.body_pos[i]
            m.qpos_spring[adr : adr + 3] = geometry.body_pos[i]
        if geometry.joint_pos:
            m.jnt_pos[list(geometry.joint_pos)] = list(geometry.joint_pos.values())
        if geometry.joint_ref:
            qpos0 = m.qpos0
            for j, ref in geometry.joint_ref.items():
                qpos0[self._qposadr[j]] = ref
        if geometry.geom_pos:
            m.geom_pos[list(geometry.geom_pos)] = list(geometry.geom_pos.values())
        halves = {}
        for i, fromto in geometry.geom_fromto.items():
            # As the compiler does: the capsule sits at the midpoint, half as long as the segment,
            # oriented along from - to.
            m.geom_pos[i] = [(fromto[k] + fromto[k + 3]) / 2 for k in range(3)]
            vec = [fromto[0] - fromto[3], fromto[1] - fromto[4], fromto[2] - fromto[5]]
            halves[i] = _normvec(vec) / 2
            m.geom_quat[i] = _z2quat(vec)
        sizes, masses, inertias, rbounds, aabbs = [], [], [], [], []
        for i, _, _, density, sphere in self._geoms:
            radius, half, third = geometry.geom_size[i]
            half = halves.get(i, half)
            size = [radius, half, third]
            if sphere:
                mass, inertia = _sphere_mass_inertia(density, radius)
                rbound = radius
            else:
                mass, inertia = _capsule_mass_inertia(density, radius, half)
                rbound = radius + half
            sizes.append(size)
            masses.append(mass)
            inertias.append(inertia)
            rbounds.append(rbound)
            aabbs.append([0.0, 0.0, 0.0, radius, radius, rbound])
        geoms, bodies = self._geom_ids, self._body_ids
        aabbs = np.array(aabbs)
        m.geom_size[geoms] = sizes
        m.geom_rbound[geoms] = rbounds
        m.geom_aabb[geoms] = aabbs
        # One geom per body: the body's inertial frame is the geom's frame.
        m.body_mass[bodies] = masses
        m.body_inertia[bodies] = inertias
        m.body_ipos[bodies] = m.geom_pos[geoms]
        if geometry.geom_fromto:  # the only geoms whose orientation a design changes
            m.body_iquat[bodies] = m.geom_quat[geoms]
        m.bvh_aabb[self._bvh_ids] = aabbs
        mujoco.mj_setConst(self.model, self._data)
        self._set_statistics()

    def _setup_statistics(self) -> None:
        m = self.model
        plane = np.zeros(m.ngeom)
        for i in range(m.ngeom):
            if int(m.geom_type[i]) == _PLANE:
                size = m.geom_size[i]
                plane[i] = max(size[0], size[1]) * 0.1 if (size[0] or size[1]) else 1.0
        self._plane_rbound = plane
        self._diag = m.M_rowadr + m.M_rownnz - 1  # diagonal entries of the CSR mass matrix
        # Candidates for each body's size (setStat's rules), grouped by body for one
        # maximum.reduceat: the distances from the centre of mass of a joint's body and of its
        # parent to the joint's anchor, and of a body to its geoms' centres plus their bounding
        # radii (all of them capsules and spheres, whose radii are positive).
        jnt_body = m.jnt_bodyid
        geoms = np.flatnonzero(m.geom_bodyid > 0)
        if not np.all(m.geom_rbound[geoms] > 0):
            raise ValueError(f"{self.robot.name}: a body geom has no bounding radius")
        owner = np.concatenate([jnt_body, m.body_parentid[jnt_body], m.geom_bodyid[geoms]])
        order = np.argsort(owner, kind="stable")
        order = order[owner[order] != 0]  # the world's size is never used
        self._size_from = owner  # whose centre of mass each distance starts at
        self._size_order = order
        owner = owner[order]
        starts = np.flatnonzero(np.r_[True, np.diff(owner) != 0])
        self._size_starts = starts
        self._size_bodies = owner[starts] - 1  # rows of the list of bodies without the world
        self._stat_geoms = geoms
        self._n_joint_candidates = 2 * m.njnt

    def _set_statistics(self) -> None:
        # The compiler's model statistics (engine_setconst.c, setStat), which mj_setConst of this
        # MuJoCo leaves alone. meaninertia scales the constraint solver's tolerance and meanmass
        # may scale perturbations: both are summed exactly as MuJoCo does. center, extent and
        # meansize only scale the visualization: numpy's sums and norms give them to rounding.
        model, data, m, d = self.model, self._data, self._m, self._d
        stat = m.stat
        nbody = m.nbody
        stat.meanmass = _sequential_sum(m.body_mass[1:].tolist()) / (nbody - 1)
        # mj_setConst left the mass matrix of qpos0 in the scratch data (its last stage moves
        # the bodies to qpos_spring, but does not touch the mass matrix).
        stat.meaninertia = _sequential_sum(d.M[self._diag].tolist()) / m.nv
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(model, data)
        xipos, xanchor, geom_xpos = d.xipos, d.xanchor, d.geom_xpos
        rbound = np.maximum(m.geom_rbound, self._plane_rbound)[:, None]
        # A geom's centre +- its radius can only widen the box on its own side, so one array
        # serves both the minimum and the maximum.
        points = np.concatenate(
            [d.xpos[1:], xipos[1:], xanchor, d.site_xpos, geom_xpos - rbound, geom_xpos + rbound]
        )
        xmin, xmax = points.min(axis=0), points.max(axis=0)
        stat.center[:] = (xmin + xmax) * 0.5
        extent = stat.extent
        if xmax[0] > xmin[0]:
            extent = max(1e-5, float((xmax - xmin).max()))
        g = self._stat_geoms
        dif = xipos[self._size_from] - np.concatenate([xanchor, xanchor, geom_xpos[g]])
        candidates = np.sqrt(np.einsum("ij,ij->i", dif, dif))
        candidates[self._n_joint_candidates :] += m.geom_rbound[g]
        body = np.zeros(nbody - 1)
        body[self._size_bodies] = np.maximum.reduceat(
            candidates[self._size_order], self._size_starts
        )
        meansize = float(np.maximum(body, 1e-5).sum()) / (nbody - 1)
        stat.meansize = meansize
        stat.extent = max(extent, 2 * meansize)
        # (dof_length, which setStat also sets, mj_setConst has already set.)


def _normvec(vec: list[float]) -> float:
    # mjuu_normvec: normalize in place unless already unit length, return the norm.
    norm = 0.0
    for v in vec:
        norm += v * v
    norm = math.sqrt(norm)
    if norm < _MJEPS:
        return 0.0
    if norm < 1 - _MJEPS or norm > 1 + _MJEPS:
        for k in range(len(vec)):
            vec[k] /= norm
    return norm


def _z2quat(vec: list[float]) -> list[float]:
    # mjuu_z2quat: the shortest rotation taking +z onto the unit vector ``vec``.
    # (0, 0, 1) x vec, term by term as mjuu_crossvec computes it
    axis = [0.0 * vec[2] - 1.0 * vec[1], 1.0 * vec[0] - 0.0 * vec[2], 0.0 * vec[1] - 0.0 * vec[0]]
    s = _normvec(axis)
    if s < 1e-10:
        axis = [1.0, 0.0, 0.0]
    ang = math.atan2(s, vec[2])
    half = math.sin(ang / 2)
    quat = [math.cos(ang / 2), axis[0] * half, axis[1] * half, axis[2] * half]
    _normvec(quat)
    return quat


def model_differences(a: mujoco.MjModel, b: mujoco.MjModel, atol: float = 0.0) -> dict[str, float]:
    """Every numeric field of two models that differs by more than ``atol``, with its max error.

    Used by the tests that prove the fast path equals a compile; also handy when debugging.
    """
    out: dict[str, float] = {}
    for name in dir(a):
        if name.startswith("_"):
            continue
        value = getattr(a, name)
        if isinstance(value, np.ndarray) and value.dtype.kind in "fiub":
            other = np.asarray(getattr(b, name))
            if value.shape != other.shape:
                out[name] = np.inf
                continue
            if value.size == 0:
                continue
            err = float(np.max(np.abs(value.astype(np.float64) - other.astype(np.float64))))
            if err > atol or np.isnan(err):
                out[name] = err
    for group in ("opt", "stat"):
        ga, gb = getattr(a, group), getattr(b, group)
        for name in dir(ga):
            if name.startswith("_"):
                continue
            va, vb = getattr(ga, name), getattr(gb, name)
            if isinstance(va, (int, float, np.ndarray)):
                err = float(np.max(np.abs(np.asarray(va, float) - np.asarray(vb, float))))
                if err > atol:
                    out[f"{group}.{name}"] = err
    return out
