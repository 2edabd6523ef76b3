"""Batched vector envs: every body of a batch stepped in one call, the env logic in numpy.

One engine (:class:`~gym_morph.vector.engine.Batch`) steps the physics on a back end
(:class:`~gym_morph.vector.physics.PhysicsBackend`) of the physics engine that its ``engine``
argument names in the registry (:mod:`gym_morph.vector.engine_registry`, which
:func:`register_engine` extends): ``"mujoco"``, the default, on
:mod:`~gym_morph.vector.batched_physics` (``mujoco.batch``) or
:mod:`~gym_morph.vector.threaded_physics` (a thread pool), and ``"warp"`` on
:mod:`~gym_morph.vector.warp_physics` (MuJoCo Warp, float32, an optional extra). Two front ends:

- :class:`~gym_morph.vector.vector_env.MorphVectorEnv`, a Gymnasium ``VectorEnv``: each Morph
  id's ``vector_entry_point``, for ``gym.make_vec``;
- :class:`~gym_morph.vector.sb3.MorphVecEnv`, a Stable-Baselines3 ``VecEnv``: import it as
  ``from gym_morph.vector.sb3 import MorphVecEnv``. The previous release's
  ``from gym_morph.vector import MorphVecEnv`` still works, lazily (so that ``gym.make_vec``
  does not import Stable-Baselines3), with a deprecation warning.

With the same seeds, designs and actions they give what ``DummyVecEnv([Monitor(gym.make(id)),
...])`` (or Gymnasium's ``SyncVectorEnv``) gives, bit for bit; ``tests/gym_morph/vector/``
checks every id over thousands of steps with resets and a new design every episode. The warp
engine agrees with them to float32's precision (``tests/gym_morph/vector/test_warp.py``).
"""

import warnings
from typing import Any

from gym_morph.vector.engine import Batch, batchable, default_threads
from gym_morph.vector.engine_registry import (
    DEFAULT_ENGINE,
    Engine,
    engine_names,
    get_engine,
    register_engine,
    unregister_engine,
)
from gym_morph.vector.physics import PhysicsBackend
from gym_morph.vector.vector_env import MorphVectorEnv

__all__ = [
    "DEFAULT_ENGINE",
    "Batch",
    "Engine",
    "MorphVectorEnv",
    "PhysicsBackend",
    "batchable",
    "default_threads",
    "engine_names",
    "get_engine",
    "register_engine",
    "unregister_engine",
]


def __getattr__(name: str) -> Any:
    # The name of the previous release, kept importing (PEP 562): only on use, so that a
    # Gymnasium user's ``import gym_morph.vector`` does not pay for Stable-Baselines3.
    if name == "MorphVecEnv":
        warnings.warn(
            "gym_morph.vector.MorphVecEnv moved to gym_morph.vector.sb3.MorphVecEnv; import it "
            "from there (this path will be removed in a later release)",
            DeprecationWarning,
            stacklevel=2,
        )
        from gym_morph.vector.sb3 import MorphVecEnv

        # Kept as an attribute: ``from ... import`` looks a name up twice, and should warn once.
        globals()[name] = MorphVecEnv
        return MorphVecEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
