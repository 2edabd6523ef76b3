"""DesignSpace: the named, bounded, normalized design parameters."""

import pickle

import numpy as np
import pytest

from gym_morph import DesignSpace
from gym_morph.robots import get_robot


@pytest.fixture
def space():
    return DesignSpace.scaled(["a_length", "a_radius", "b_length"], [0.4, 0.05, 0.2])


def test_scaled_bounds_and_default_maps_to_zero(space):
    np.testing.assert_allclose(space.low, [0.2, 0.025, 0.1])
    np.testing.assert_allclose(space.high, [0.6, 0.075, 0.3])
    np.testing.assert_allclose(space.normalize(space.default), 0.0, atol=1e-15)
    np.testing.assert_allclose(space.normalize(space.low), -1.0)
    np.testing.assert_allclose(space.normalize(space.high), 1.0)
    assert space.dim == 3 and space.units == ("m", "m", "m")


def test_normalize_roundtrip(space):
    rng = np.random.default_rng(0)
    u = rng.uniform(-1, 1, size=(100, 3))
    np.testing.assert_allclose(space.normalize(space.denormalize(u)), u, atol=1e-12)
    # the reference's formula: p = default * (1 + 0.5 u)
    np.testing.assert_allclose(space.denormalize(u), space.default * (1 + 0.5 * u), rtol=1e-12)


def test_sample_is_seeded_and_within_bounds(space):
    a = np.array([space.sample(np.random.default_rng(3)) for _ in range(2)])
    assert np.array_equal(a[0], a[1])
    rng = np.random.default_rng(1)
    xs = np.array([space.sample(rng) for _ in range(500)])
    assert all(space.contains(x) for x in xs)
    # uniform: the samples reach close to both bounds of every parameter
    span = space.high - space.low
    assert np.all(xs.min(axis=0) < space.low + 0.05 * span)
    assert np.all(xs.max(axis=0) > space.high - 0.05 * span)


def test_immutable(space):
    with pytest.raises(ValueError):
        space.default[0] = 1.0
    with pytest.raises(AttributeError):
        space.names = ("x",)


def test_validate_accepts_dicts_and_returns_copies(space):
    x = space.validate({"b_length": 0.25})
    np.testing.assert_array_equal(x, [0.4, 0.05, 0.25])
    x[0] = 0.3  # a copy, not a view of the default
    assert space.default[0] == 0.4
    assert space.as_dict(x) == {"a_length": 0.3, "a_radius": 0.05, "b_length": 0.25}


@pytest.mark.parametrize(
    "bad, error, words",
    [
        ([0.4, 0.05], ValueError, ["3 values", "shape (2,)"]),
        ([0.4, np.nan, 0.2], ValueError, ["a_radius=nan", "finite"]),
        ([0.4, 0.05, np.inf], ValueError, ["b_length=inf"]),
        ([0.7, 0.05, 0.2], ValueError, ["a_length=0.7", "[0.2, 0.6]"]),
        ({"c_length": 0.1}, KeyError, ["c_length", "a_length", "a_radius", "b_length"]),
        ("abc", TypeError, ["array of 3 numbers"]),
    ],
)
def test_validate_errors_say_what_is_wrong(space, bad, error, words):
    with pytest.raises(error) as info:
        space.validate(bad)
    for word in words:
        assert word in str(info.value)
    assert not space.contains(bad)


def test_pickle_and_equality(space):
    clone = pickle.loads(pickle.dumps(space))
    assert clone == space and hash(clone) == hash(space)
    assert clone != DesignSpace.scaled(["a_length", "a_radius", "b_length"], [0.4, 0.05, 0.3])


@pytest.mark.parametrize(
    "robot, dim, defaults",
    [
        (
            "Hopper",
            8,
            {
                "torso_length": 0.4,
                "thigh_length": 0.45,
                "foot_length": 0.39,
                "foot_radius": 0.06,
                "leg_radius": 0.04,
            },
        ),
        ("Walker", 8, {"torso_length": 0.4, "leg_length": 0.5, "foot_length": 0.2}),
        (
            "Ant",
            25,
            {
                "torso_radius": 0.25,
                "leg1_hip_length": 0.2828427,
                "leg3_ankle_length": 0.5656854,
                "leg4_upper_radius": 0.08,
            },
        ),
    ],
)
def test_robot_spaces_match_the_paper(robot, dim, defaults):
    space = get_robot(robot).design_space
    assert space.dim == dim
    for name, value in defaults.items():
        i = space.index(name)
        assert space.default[i] == pytest.approx(value, rel=1e-6)
        assert space.low[i] == pytest.approx(0.5 * value, rel=1e-6)
        assert space.high[i] == pytest.approx(1.5 * value, rel=1e-6)
