"""Models from designs: the fast writer equals a full compile; geometry follows the design."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest

from gym_morph.build import DesignWriter, compile_design, model_differences
from gym_morph.robot_registry import robot_entries, robot_entry
from gym_morph.robots import get_robot

#: Every registered robot (a new one is tested here with no edit).
ROBOTS = [entry.name for entry in robot_entries()]


def designs(space, seed=0):
    """All-low, all-high, mixed (alternating) and two random designs."""
    rng = np.random.default_rng(seed)
    mixed = np.where(np.arange(space.dim) % 2 == 0, space.low, space.high)
    return {
        "low": space.low.copy(),
        "high": space.high.copy(),
        "mixed": mixed,
        "random1": space.sample(rng),
        "random2": space.sample(rng),
    }


@pytest.mark.parametrize("robot", ROBOTS)
def test_default_design_compiles_to_the_v5_model(robot):
    r = get_robot(robot)
    twin = gym.make(robot_entry(robot).twin)  # its model is the twin's XML
    v5 = mujoco.MjModel.from_xml_path(twin.unwrapped.fullpath)
    twin.close()
    assert model_differences(compile_design(r, r.design_space.default), v5) == {}


@pytest.mark.parametrize("incline", [0.0, 5.0])
@pytest.mark.parametrize("robot", ROBOTS)
def test_fast_path_equals_full_compile(robot, incline):
    r = get_robot(robot)
    live = compile_design(r, r.design_space.default, incline)
    writer = DesignWriter(live, r)
    # Successive designs: what the writer leaves behind must never leak into the next one.
    for name, x in list(designs(r.design_space).items()) + [("default", r.design_space.default)]:
        writer.apply(r.geometry(x))
        reference = compile_design(r, x, incline)
        diff = model_differences(live, reference, atol=1e-12)
        assert diff == {}, f"{robot} {name}: {diff}"


@pytest.mark.parametrize("robot", ROBOTS)
def test_fast_path_gives_identical_trajectories(robot):
    r = get_robot(robot)
    space = r.design_space
    x = designs(space)["random1"]
    live = compile_design(r, space.high, 5.0)
    DesignWriter(live, r).apply(r.geometry(x))
    reference = compile_design(r, x, 5.0)
    rng = np.random.default_rng(1)
    d_live, d_ref = mujoco.MjData(live), mujoco.MjData(reference)
    for _ in range(2000):
        ctrl = rng.uniform(-1, 1, live.nu)
        d_live.ctrl[:] = ctrl
        d_ref.ctrl[:] = ctrl
        mujoco.mj_step(live, d_live)
        mujoco.mj_step(reference, d_ref)
    assert np.array_equal(d_live.qpos, d_ref.qpos)
    assert np.array_equal(d_live.qvel, d_ref.qvel)
    assert np.array_equal(d_live.cfrc_ext, d_ref.cfrc_ext)


def _capsule_sizes(model, geom):
    return model.geom_size[geom, 0], 2 * model.geom_size[geom, 1]


@pytest.mark.parametrize("robot", ROBOTS)
def test_compiled_lengths_and_radii_match_the_design(robot):
    r = get_robot(robot)
    space = r.design_space
    x = designs(space)["random1"]
    model = compile_design(r, x)
    for i, name in enumerate(space.names):
        part, quantity = name.rsplit("_", 1)
        geoms = [
            g
            for g in range(model.ngeom)
            if (model.geom(g).name or "").startswith(_geom_prefix(robot, part))
        ]
        assert geoms, name
        for g in geoms:
            radius, length = _capsule_sizes(model, g)
            got = radius if quantity == "radius" else length
            assert got == pytest.approx(x[i], abs=1e-12), (name, model.geom(g).name)


def _geom_prefix(robot, part):
    if robot != "Ant":
        return part + "_"  # torso_geom, thigh_geom and thigh_left_geom, ...
    if part == "torso":
        return "torso_geom"
    leg, segment = part.split("_")
    k = int(leg[3:])
    names = {
        1: ("aux_1_geom", "left_leg_geom", "left_ankle_geom"),
        2: ("aux_2_geom", "right_leg_geom", "right_ankle_geom"),
        3: ("aux_3_geom", "back_leg_geom", "third_ankle_geom"),
        4: ("aux_4_geom", "rightback_leg_geom", "fourth_ankle_geom"),
    }[k]
    return names[("hip", "upper", "ankle").index(segment)]


@pytest.mark.parametrize("robot", ROBOTS)
def test_mass_grows_with_radius_and_height_with_leg_length(robot):
    r = get_robot(robot)
    space = r.design_space
    base = compile_design(r, space.default)
    for i, name in enumerate(space.names):
        x = space.default.copy()
        x[i] = space.high[i]
        model = compile_design(r, x)
        if name.endswith("radius"):
            assert model.body_mass.sum() > base.body_mass.sum(), name
    leg = "leg_length" if robot != "Ant" else "leg1_ankle_length"
    short, tall = space.default.copy(), space.default.copy()
    short[space.index(leg)] = space.low[space.index(leg)]
    tall[space.index(leg)] = space.high[space.index(leg)]
    if robot == "Ant":
        # The Ant's legs lie flat at qpos0; it stands up on them: compare its resting height.
        assert _ant_rest_height(r, tall) > _ant_rest_height(r, short)
    else:
        assert r.geometry(tall).root_height > r.geometry(short).root_height
        assert r.geometry(tall).root_height - r.geometry(short).root_height == pytest.approx(
            space.high[space.index(leg)] - space.low[space.index(leg)]
        )


def _ant_rest_height(robot, x):
    model = compile_design(robot, x)
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=300)  # settle under gravity, no control
    return data.qpos[2]


@pytest.mark.parametrize("incline", [0.0, 5.0])
@pytest.mark.parametrize("robot", ROBOTS)
def test_start_keeps_default_ground_clearance(robot, incline):
    r = get_robot(robot)
    clearance = {"Hopper": 0.04, "Walker": 0.04, "Ant": 0.5}.get(robot)
    if clearance is None:  # a robot of its own: the clearance of its default design
        model = compile_design(r, r.design_space.default, incline)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        clearance = min(_lowest_point(model, data, g) for g in range(1, model.ngeom))
    for name, x in designs(r.design_space).items():
        model = compile_design(r, x, incline)
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        assert data.ncon == 0, f"{robot} {name} touches the ground at reset"
        lowest = min(_lowest_point(model, data, g) for g in range(1, model.ngeom))
        if robot != "Ant":
            assert lowest == pytest.approx(clearance, abs=1e-9), name
            continue
        # The Ant keeps both of the default's clearances, flat (0.5 m) and with its ankles at
        # the far end of their range (where they swing at the start); the tighter one binds.
        swung = data.qpos[2] - r._ankle_reach(r.design_space.validate(x))
        margins = (lowest - clearance, swung - (_ANT_DEFAULT_HEIGHT - r._ankle_reach_default))
        assert min(margins) == pytest.approx(0.0, abs=1e-9), name


_ANT_DEFAULT_HEIGHT = 0.75  # the torso's starting height in Ant-v5, metres


def _lowest_point(model, data, g):
    axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
    radius, half = model.geom_size[g, 0], model.geom_size[g, 1]
    if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
        half = 0.0
    return data.geom_xpos[g, 2] - abs(axis[2]) * half - radius


def test_writer_refuses_a_model_of_another_robot():
    hopper, ant = get_robot("Hopper"), get_robot("Ant")
    with pytest.raises(ValueError, match="not compiled from the Ant XML"):
        DesignWriter(compile_design(hopper, hopper.design_space.default), ant)
