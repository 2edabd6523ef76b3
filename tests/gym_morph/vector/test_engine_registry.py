"""The engine registry: every engine's back ends are PhysicsBackends, a new engine is one record."""

import inspect

import gymnasium as gym
import numpy as np
import pytest

from gym_morph import UniformDesignSampler
from gym_morph.registration import robot_env_ids
from gym_morph.robot_registry import robot_entries
from gym_morph.vector import batched_physics, threaded_physics, warp_physics
from gym_morph.vector import engine as engine_module
from gym_morph.vector.engine import Batch
from gym_morph.vector.engine_registry import (
    DEFAULT_ENGINE,
    Engine,
    engine_names,
    get_engine,
    register_engine,
    unregister_engine,
)
from gym_morph.vector.physics import PhysicsBackend
from gym_morph.vector.sb3 import MorphVecEnv
from gym_morph.vector.threaded_physics import ThreadedPhysics
from tests.gym_morph.vector.compare import assert_same

# The Protocol's members: its data members (annotations) and its methods.
_DATA = sorted(PhysicsBackend.__annotations__)
_METHODS = sorted(
    name
    for name, value in vars(PhysicsBackend).items()
    if not name.startswith("_") and (callable(value) or isinstance(value, classmethod))
)


class DelegatingPhysics:
    """A back end of its own (the docs' example engine): every call goes to the thread pool's."""

    arrays: dict
    n_threads: int

    @classmethod
    def supports(cls, fields):
        return True

    def __init__(self, envs, fields, n_threads, device=None):
        self._inner = ThreadedPhysics(envs, fields, n_threads)
        self.arrays = self._inner.arrays
        self.n_threads = self._inner.n_threads

    def gather(self, i):
        self._inner.gather(i)

    def step(self, actions, ids=None):
        self._inner.step(actions, ids)

    def reclaim(self):
        self._inner.reclaim()

    def sync(self, i):
        self._inner.sync(i)

    def close(self):
        self._inner.close()


@pytest.fixture
def toy_engine():
    engine = register_engine(Engine("toy", (DelegatingPhysics,), summary="the thread pool's"))
    yield engine
    unregister_engine("toy")


def test_the_protocol_declares_every_member_the_engine_uses():
    assert _DATA == ["arrays", "n_threads"]
    assert _METHODS == ["close", "gather", "reclaim", "step", "supports", "sync"]


@pytest.mark.parametrize("name", engine_names())
def test_every_registered_engines_back_ends_satisfy_the_protocol(name):
    engine = get_engine(name)
    assert engine.name == name and engine.backends
    for backend in engine.backends:
        # Data members are set by the constructor: each class declares them.
        assert set(_DATA) <= set(inspect.get_annotations(backend)), backend
        for member in _METHODS:
            ours = inspect.signature(getattr(backend, member))
            declared = inspect.signature(getattr(PhysicsBackend, member))
            assert list(ours.parameters) == list(declared.parameters), (backend, member)
        # The constructor takes (envs, fields, n_threads, device), as the engine builds it.
        assert list(inspect.signature(backend).parameters)[:4] == [
            "envs",
            "fields",
            "n_threads",
            "device",
        ]
    assert not engine.requires or engine.install  # a missing package comes with its fix


@pytest.mark.parametrize("entry", robot_entries(), ids=lambda entry: entry.name)
def test_the_default_engine_picks_a_back_end_per_robot_and_it_is_a_physics_backend(entry):
    batch = Batch(robot_env_ids(entry.name)[0], 1, n_threads=1)
    try:
        expected = get_engine(DEFAULT_ENGINE).backend_for(entry.env_class.batch_step.fields)
        assert type(batch.physics) is expected
        assert isinstance(batch.physics, PhysicsBackend)
    finally:
        batch.close()


def test_a_registered_engine_is_what_engine_names_and_gives_the_default_engines_run(toy_engine):
    assert "toy" in engine_names()
    kwargs = {"max_episode_steps": 15}
    ref = MorphVecEnv("MorphHopper-v1", 3, seed=2, n_threads=2, **kwargs)
    new = MorphVecEnv("MorphHopper-v1", 3, seed=2, n_threads=2, engine="toy", **kwargs)
    try:
        assert type(new._batch.physics) is DelegatingPhysics and new._batch.engine == "toy"
        assert new.n_threads == 2
        space = ref.get_attr("design_space")[0]
        for venv in (ref, new):
            venv.env_method("set_design_sampler", UniformDesignSampler(space))
        assert_same(ref.reset(), new.reset(), "reset")
        rng = np.random.default_rng(2)
        episodes = 0
        for t in range(60):
            actions = rng.uniform(-1, 1, (3, 3)).astype(np.float32)
            expected, got = ref.step(actions), new.step(actions)
            assert_same(expected, got, f"step {t}")
            episodes += int(expected[2].sum())
        assert episodes >= 6
        # A hand-out: the env's own MjData brought up to its simulation, as on the default engine.
        assert_same(ref.get_attr("data")[1].qpos, new.get_attr("data")[1].qpos)
    finally:
        ref.close()
        new.close()
    # The Gymnasium front end too, through the id's vector entry point.
    runs = []
    for engine in (DEFAULT_ENGINE, "toy"):
        venv = gym.make_vec("MorphWalker-v1", num_envs=2, engine=engine)
        assert venv.unwrapped._batch.engine == engine
        zero = np.zeros(venv.action_space.shape, np.float32)
        runs.append([venv.reset(seed=1)] + [venv.step(zero) for _ in range(5)])
        venv.close()
    assert_same(*runs)


def test_unknown_engines_and_devices_are_refused_with_the_registry(toy_engine):
    with pytest.raises(ValueError) as info:
        MorphVecEnv("MorphHopper-v1", 2, engine="nope")
    message = str(info.value)
    assert "engine='nope' is not an engine" in message
    for name in engine_names():
        assert repr(name) in message
    with pytest.raises(ValueError, match="engine=None is not an engine"):
        Batch("MorphHopper-v1", 2, engine=None)
    takers = [n for n in engine_names() if get_engine(n).resolve_device is not None]
    with pytest.raises(ValueError, match=f"device='cpu' is for engine={takers[0]!r}"):
        Batch("MorphHopper-v1", 2, engine="toy", device="cpu")


def test_register_engine_checks_the_record():
    with pytest.raises(ValueError, match="'mujoco' is already registered"):
        register_engine(Engine("mujoco", (ThreadedPhysics,)))
    with pytest.raises(TypeError, match="lacks .*'gather'"):
        register_engine(Engine("bad", (object,)))
    with pytest.raises(ValueError, match="names no back-end class"):
        register_engine(Engine("empty", ()))
    with pytest.raises(ValueError, match="cannot be unregistered"):
        unregister_engine(DEFAULT_ENGINE)
    assert "bad" not in engine_names() and "empty" not in engine_names()


def test_a_missing_optional_package_is_refused_with_its_install_command():
    missing = Engine(
        "needs", (ThreadedPhysics,), requires=("no_such_package_xyz",), install="pip install xyz"
    )
    register_engine(missing)
    try:
        assert not missing.available()
        with pytest.raises(ImportError, match="no_such_package_xyz.*pip install xyz"):
            MorphVecEnv("MorphHopper-v1", 2, engine="needs")
    finally:
        unregister_engine("needs")


def test_the_previous_releases_names_keep_importing():
    assert engine_module._Batch is Batch
    assert batched_physics._BatchedPhysics is batched_physics.BatchedPhysics
    assert threaded_physics._ThreadedPhysics is ThreadedPhysics
    assert warp_physics._WarpPhysics is warp_physics.WarpPhysics
    with pytest.warns(DeprecationWarning, match="engine_registry"):
        assert engine_module.ENGINES == engine_names()
    with pytest.raises(TypeError):  # after env_id and n_envs, keywords only
        Batch("MorphHopper-v1", 2, 1)
