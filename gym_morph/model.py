"""Models from designs: a full ``MjSpec`` compile, and a fast in-place writer that equals it.

A full compile costs about 1.3-2 ms here, as much as a whole episode of an untrained Hopper, so
the envs change body with :class:`DesignWriter`: it writes the design's geometry into the live
``MjModel`` and recomputes, with MuJoCo's own formulas, everything the compiler derives from it
(geom masses and inertias, body inertial frames, bounding spheres and boxes, model statistics),
then calls ``mj_setConst`` for the rest. ``tests/gym_morph/test_model.py`` proves that every model
array equals a fresh compile of the same design and that trajectories are identical.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from numpy.typing import NDArray

from gym_morph.robots import Geometry, Robot

#: Name of the ground geom in the shipped XMLs.
FLOOR_GEOM = "floor"

_CAPSULE = int(mujoco.mjtGeom.mjGEOM_CAPSULE)
_SPHERE = int(mujoco.mjtGeom.mjGEOM_SPHERE)
_PLANE = int(mujoco.mjtGeom.mjGEOM_PLANE)
_BALL = int(mujoco.mjtJoint.mjJNT_BALL)
_HINGE = int(mujoco.mjtJoint.mjJNT_HINGE)
_FREE = int(mujoco.mjtJoint.mjJNT_FREE)
_MJEPS = 1e-14  # mjEPS of MuJoCo's compiler (user_util.h)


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


def _capsule_mass_inertia(
    density: NDArray[np.float64], radius: NDArray[np.float64], half: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    # The order of operations is MuJoCo's (user_objects.cc, mjCGeom::GetVolume/SetInertia), so
    # the results are bit-identical to the compiler's (numpy's elementwise float64 arithmetic
    # rounds exactly as C does).
    height = 2 * half
    volume = np.pi * (radius * radius * height + 4 * radius * radius * radius / 3)
    mass = density * volume
    sphere_mass = mass * 4 * radius / (4 * radius + 3 * height)
    cylinder_mass = mass - sphere_mass
    ixx = cylinder_mass * (3 * radius * radius + height * height) / 12
    izz = cylinder_mass * radius * radius / 2
    sphere_inertia = 2 * sphere_mass * radius * radius / 5
    ixx = ixx + (sphere_inertia + sphere_mass * height * (3 * radius + 2 * height) / 8)
    izz = izz + sphere_inertia
    return mass, np.stack([ixx, ixx, izz], axis=-1)


def _sphere_mass_inertia(
    density: NDArray[np.float64], radius: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    mass = density * (4 * np.pi * radius * radius * radius / 3)
    inertia = 2 * mass * radius * radius / 5
    return mass, np.stack([inertia, inertia, inertia], axis=-1)


def _sequential_sum(values: NDArray[np.float64]) -> float:
    # Left to right, as MuJoCo's C loops add (numpy's pairwise sum rounds differently).
    total = 0.0
    for v in values.tolist():
        total += v
    return total


def _dist3(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    dif = a - b  # mju_dist3, row by row
    return np.sqrt(dif[:, 0] * dif[:, 0] + dif[:, 1] * dif[:, 1] + dif[:, 2] * dif[:, 2])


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
                + "; compile it with gym_morph.model.compile_design(robot, design)"
            )
        self.model = model
        self.robot = robot
        self._data = mujoco.MjData(model)  # scratch space for mj_setConst and statistics
        m = model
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
        self._geoms = np.array(geoms, dtype=int)
        self._is_sphere = np.array([int(m.geom_type[i]) == _SPHERE for i in geoms])
        self._density = np.array([robot.spec.geoms[i].density for i in geoms], dtype=np.float64)
        self._bodies = m.geom_bodyid[self._geoms]
        self._bvh = m.body_bvhadr[self._bodies]
        self._qposadr = {j: int(m.jnt_qposadr[j]) for j in geometry.joint_ref}
        # A free joint's qpos0 (and spring reference) is its body's position at compile time.
        self._free_qposadr = {
            int(m.jnt_bodyid[j]): int(m.jnt_qposadr[j])
            for j in range(m.njnt)
            if int(m.jnt_type[j]) == _FREE and int(m.jnt_bodyid[j]) in geometry.body_pos
        }
        # Fixed parts of the model statistics.
        self._plane_rbound = np.zeros(m.ngeom)
        for i in range(m.ngeom):
            if int(m.geom_type[i]) == _PLANE:
                size = m.geom_size[i]
                self._plane_rbound[i] = max(size[0], size[1]) * 0.1 if (size[0] or size[1]) else 1.0
        self._geom_in_body = np.flatnonzero(m.geom_bodyid > 0)
        rotational = []
        for i in range(m.nv):
            joint = m.dof_jntid[i]
            kind = int(m.jnt_type[joint])
            rotational.append(
                kind in (_BALL, _HINGE) or (kind == _FREE and i - m.jnt_dofadr[joint] >= 3)
            )
        self._rotational = np.array(rotational, dtype=bool)
        self._diag = m.M_rowadr + m.M_rownnz - 1  # diagonal entries of the CSR mass matrix

    def apply(self, geometry: Geometry) -> None:
        """Write ``geometry`` and everything derived from it into the model."""
        m = self.model
        m.body_pos[list(geometry.body_pos)] = list(geometry.body_pos.values())
        for i, adr in self._free_qposadr.items():
            m.qpos0[adr : adr + 3] = geometry.body_pos[i]
            m.qpos_spring[adr : adr + 3] = geometry.body_pos[i]
        if geometry.joint_pos:
            m.jnt_pos[list(geometry.joint_pos)] = list(geometry.joint_pos.values())
        for j, ref in geometry.joint_ref.items():
            m.qpos0[self._qposadr[j]] = ref
        if geometry.geom_pos:
            m.geom_pos[list(geometry.geom_pos)] = list(geometry.geom_pos.values())
        for i, fromto in geometry.geom_fromto.items():
            # As the compiler does: the capsule sits at the midpoint, half as long as the segment,
            # oriented along from - to.
            m.geom_pos[i] = (fromto[:3] + fromto[3:]) / 2
            vec = [fromto[0] - fromto[3], fromto[1] - fromto[4], fromto[2] - fromto[5]]
            geometry.geom_size[i][1] = _normvec(vec) / 2
            m.geom_quat[i] = _z2quat(vec)
        geoms = self._geoms
        size = np.array([geometry.geom_size[i] for i in geoms.tolist()])
        radius, half = size[:, 0], size[:, 1]
        mass, inertia = _capsule_mass_inertia(self._density, radius, half)
        if self._is_sphere.any():
            s = self._is_sphere
            mass[s], inertia[s] = _sphere_mass_inertia(self._density[s], radius[s])
        m.geom_size[geoms] = size
        m.geom_rbound[geoms] = np.where(self._is_sphere, radius, radius + half)
        aabb = np.zeros((len(geoms), 6))
        aabb[:, 3] = radius
        aabb[:, 4] = radius
        aabb[:, 5] = np.where(self._is_sphere, radius, radius + half)
        m.geom_aabb[geoms] = aabb
        bodies = self._bodies
        m.body_mass[bodies] = mass
        m.body_inertia[bodies] = inertia
        m.body_ipos[bodies] = m.geom_pos[geoms]
        m.body_iquat[bodies] = m.geom_quat[geoms]
        m.bvh_aabb[self._bvh] = aabb
        mujoco.mj_setConst(m, self._data)
        self._set_statistics()

    def _set_statistics(self) -> None:
        # The compiler's model statistics (engine_setconst.c, setStat), which mj_setConst of this
        # MuJoCo leaves alone. They matter: stat.meaninertia scales the solver's tolerance.
        m, d = self.model, self._data
        d.qpos[:] = m.qpos0
        mujoco.mj_kinematics(m, d)
        mujoco.mj_comPos(m, d)
        mujoco.mj_crb(m, d)
        rbound = np.where(m.geom_rbound > 0, m.geom_rbound, self._plane_rbound)
        points = np.concatenate([d.xpos[1:], d.xipos[1:], d.xanchor, d.site_xpos])
        xmin = np.minimum(points.min(axis=0), (d.geom_xpos - rbound[:, None]).min(axis=0))
        xmax = np.maximum(points.max(axis=0), (d.geom_xpos + rbound[:, None]).max(axis=0))
        stat = m.stat
        stat.center[:] = (xmin + xmax) * 0.5
        extent = stat.extent
        if xmax[0] > xmin[0]:
            span = xmax - xmin
            extent = max(1e-5, max(span[0], max(span[1], span[2])))
        # Body sizes: the farthest joint anchor or geom surface from the body's centre of mass.
        body = np.zeros(m.nbody)
        jb = m.jnt_bodyid
        np.maximum.at(body, jb, _dist3(d.xipos[jb], d.xanchor))
        parent = m.body_parentid[jb]
        np.maximum.at(body, parent, _dist3(d.xipos[parent], d.xanchor))
        body[0] = 0.0
        g = self._geom_in_body[m.geom_rbound[self._geom_in_body] > 0]
        gb = m.geom_bodyid[g]
        np.maximum.at(body, gb, m.geom_rbound[g] + _dist3(d.xipos[gb], d.geom_xpos[g]))
        body[1:] = np.maximum(body[1:], 1e-5)
        meansize = _sequential_sum(body[1:] / (m.nbody - 1))
        stat.meansize = meansize
        m.dof_length[:] = np.where(self._rotational, body[m.dof_bodyid], 1.0)
        stat.extent = max(extent, 2 * meansize)
        stat.meanmass = _sequential_sum(m.body_mass[1:]) / (m.nbody - 1)
        stat.meaninertia = _sequential_sum(d.M[self._diag]) / m.nv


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
