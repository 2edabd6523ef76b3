"""Health rule v1: no body can rest healthy in a pose that ends the default body's episode."""

import gymnasium as gym
import numpy as np
import pytest

import gym_morph
from gym_morph.poses import PLACE_CLEARANCE, POSES, hold, place

ENV_IDS = list(gym_morph.ENV_IDS)
#: Slack of the edge, in metres: v5 lets its own body rest just above the bound (the Hopper,
#: its knee bent 120 degrees and held up by its foot, a millimetre above 0.7; about 4 mm on the
#: incline, whose ground under the knee lies below the ground under the torso). A body may rest
#: as close to its bound as the default body does, plus this.
SLACK = 1e-3
#: The whole registered episode: a pose a body survives this long earns it every survival reward.
N = 1000


def robot_of(env_id):
    return gym.spec(env_id).entry_point.rpartition(":Morph")[2].removesuffix("Env")


def design_grid(space, n_random=64, seed=0):
    """Each parameter at both bounds (the rest default), then ``n_random`` random designs."""
    designs = []
    for i in range(space.dim):
        for bound in (space.low, space.high):
            design = space.default.copy()
            design[i] = bound[i]
            designs.append(design)
    rng = np.random.default_rng(seed)
    return designs + [space.sample(rng) for _ in range(n_random)]


@pytest.mark.heavy
@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_pose_that_ends_the_default_bodys_episode_ends_every_bodys(env_id):
    env = gym.make(env_id)
    designs = design_grid(env.unwrapped.design_space)
    ending = [p for p in POSES[robot_of(env_id)] if hold(env, p, steps=N).steps < N]
    # The poses that must end: every kneel past 120 degrees and the falls (Hopper, Walker),
    # the bounce (Walker, Ant).
    expected = {
        "Hopper": {"kneel135", "kneel150", "sit", "fold"},
        "Walker": {"kneel120", "kneel135", "kneel150", "sit", "fold", "kneel1", "thrown"},
        "Ant": {"thrown"},
    }[robot_of(env_id)]
    assert {p.name for p in ending} == expected
    kneel120 = [p for p in POSES[robot_of(env_id)] if p.name == "kneel120"]
    edge = hold(env, kneel120[0], steps=N) if kneel120 else None
    allowed = (edge.clearance if edge and edge.steps == N else 0.0) + SLACK
    survivors = []
    for pose in ending:
        for k, design in enumerate(designs):
            held = hold(env, pose, design, N)
            # A body may rest on v5's own edge, as the default body does kneeling at 120
            # degrees: its torso just above the bound, its knee held up by its foot.
            if held.steps == N and held.clearance > allowed:
                survivors.append((pose.name, k, held.clearance))
    env.close()
    assert survivors == []


@pytest.mark.heavy
@pytest.mark.parametrize("env_id", ["MorphAnt-v1", "MorphAnt-Incline-v1"])
def test_no_ant_is_ended_by_lying_on_its_back_as_the_default_is_not(env_id):
    # The other side of a fair rule: v5 lets the default Ant lie on its back, and v1 every body
    # (v0's bound, scaled by the start height, ended a small-torsoed body's episode at once).
    env = gym.make(env_id)
    flipped = next(p for p in POSES["Ant"] if p.name == "flipped")
    steps = 50  # v0 ended such bodies at the first step
    assert hold(env, flipped, steps=steps).steps == steps
    ended = [
        k
        for k, d in enumerate(design_grid(env.unwrapped.design_space))
        if hold(env, flipped, d, steps).steps < steps
    ]
    env.close()
    assert ended == []


def test_the_v0_rule_lets_a_short_shinned_hopper_kneel_and_v1_does_not():
    # The body of results/confirm's co-design seed 10 (rounded): shorter leg, thicker foot.
    design = {
        "torso_length": 0.38,
        "torso_radius": 0.042,
        "thigh_length": 0.53,
        "thigh_radius": 0.038,
        "leg_length": 0.35,
        "leg_radius": 0.039,
        "foot_length": 0.49,
        "foot_radius": 0.08,
    }
    kneel = next(p for p in POSES["Hopper"] if p.name == "kneel135")
    v0 = hold("MorphHopper-v0", kneel, design)
    assert v0.steps == N and v0.clearance > 0.05  # 6 cm above v0's bound
    assert hold("MorphHopper-v1", kneel, design).steps < 50


def test_the_default_hopper_rests_on_v5s_own_edge_kneeling_at_120_degrees():
    # Why the pose test allows the edge: v5 itself lets its body rest a millimetre above 0.7.
    kneel = next(p for p in POSES["Hopper"] if p.name == "kneel120")
    held = hold("MorphHopper-v1", kneel)
    assert held.steps == N and 0 < held.clearance < 2e-3


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_at_the_default_design_the_bounds_are_v5s(env_id):
    env = gym.make(env_id)
    u = env.unwrapped
    assert u.healthy_z_bounds == tuple(u._healthy_z_range)
    assert gym.make(env_id.replace("-v1", "-v0")).unwrapped.healthy_z_bounds == u.healthy_z_bounds


@pytest.mark.parametrize("robot", ["Hopper", "Walker"])
def test_the_rest_height_is_the_torsos_height_on_a_knee(robot):
    # The derivation of docs/envs.md: knee bent 150 degrees (the shin points up behind it), the
    # thigh and torso upright, the knee's capsule on the ground: the torso's centre is at the
    # rest height, and v1's lower bound is never below it (v5's 0.7 is the default Hopper's
    # rest height itself; the Walker's 0.8 lies 0.1 above its 0.7).
    env = gym.make(f"Morph{robot}-v1")
    u = env.unwrapped
    kneel = next(p for p in POSES[robot] if p.name == "kneel150")
    for design in design_grid(u.design_space, n_random=16):
        u.set_design(design)
        env.reset(seed=0)
        place(env, kneel)
        rest = u.robot.rest_height(u.design_space.validate(design))
        assert u.data.qpos[1] == pytest.approx(rest + PLACE_CLEARANCE, abs=1e-9)
        assert u.healthy_z_bounds[0] >= rest * (1 - 1e-12)
