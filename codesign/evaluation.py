"""Running designs: the env-side mixture sampler, and episodes of given designs under a policy.

The sampler is what training envs draw their body from at every reset. Evaluation (pruning,
reward histograms, the final score) runs on envs of its own, never on the training envs, and
counts its steps so that budgets can be compared honestly.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from codesign.distribution import DesignDistribution
from gym_morph import DesignSpace


class MixtureSampler:
    """A picklable snapshot of a :class:`DesignDistribution`, for ``set_design_sampler``.

    Returns the clipped design in physical units, and reports the component and the unclipped
    normalized sample in ``info["design_info"]`` (keys ``component`` and ``u``), which is what
    the REINFORCE update pairs with each episode's return.
    """

    def __init__(self, distribution: DesignDistribution, space: DesignSpace) -> None:
        self.distribution = DesignDistribution.from_dict(distribution.to_dict())
        self.space = space

    def __call__(self, rng: np.random.Generator) -> tuple[NDArray[np.float64], dict[str, Any]]:
        u, component = self.distribution.sample(rng)
        design = self.space.denormalize(np.clip(u, -1.0, 1.0))
        return design, {"component": component, "u": u}


class EpisodeRunner:
    """Runs one episode per design with a policy, over a few envs stepped in lockstep.

    Args:
        make_env: Builds one evaluation env (the training env id, without wrappers of SB3).
        n_envs: Envs stepped together (the policy acts on them as one batch).
    """

    def __init__(self, make_env: Callable[[], gym.Env], n_envs: int = 4) -> None:
        self.envs = [make_env() for _ in range(n_envs)]

    def run(
        self,
        designs: Sequence[NDArray[np.float64]],
        act: Callable[[NDArray[np.float64]], NDArray[np.float64]],
        rng: np.random.Generator,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Return the undiscounted return and length of one episode of each design.

        Args:
            designs: Designs in physical units.
            act: Maps a batch of raw observations to a batch of actions.
            rng: Seeds each episode's reset.
        """
        returns = np.zeros(len(designs))
        lengths = np.zeros(len(designs), dtype=np.int64)
        queue = list(range(len(designs)))
        active: dict[int, int] = {}  # env slot -> design index
        obs: dict[int, NDArray[np.float64]] = {}

        def start(slot: int) -> None:
            index = queue.pop(0)
            env = self.envs[slot]
            env.unwrapped.set_design(designs[index])
            obs[slot], _ = env.reset(seed=int(rng.integers(2**31)))
            active[slot] = index

        for slot in range(min(len(self.envs), len(queue))):
            start(slot)
        while active:
            slots = sorted(active)
            actions = act(np.stack([obs[s] for s in slots]))
            for slot, action in zip(slots, actions):
                index = active[slot]
                obs[slot], reward, terminated, truncated, _ = self.envs[slot].step(action)
                returns[index] += reward
                lengths[index] += 1
                if terminated or truncated:
                    del active[slot]
                    if queue:
                        start(slot)
        return returns, lengths

    def close(self) -> None:
        """Close every env."""
        for env in self.envs:
            env.close()


def policy_actor(model: Any, deterministic: bool) -> Callable[[NDArray[np.float64]], NDArray]:
    """An ``act`` function for :meth:`EpisodeRunner.run` from an SB3 model.

    Observations are normalized with the training ``VecNormalize`` statistics (without updating
    them) when the model's env has one.
    """
    normalizer = model.get_vec_normalize_env()

    def act(obs: NDArray[np.float64]) -> NDArray:
        if normalizer is not None:
            obs = normalizer.normalize_obs(obs)
        actions, _ = model.predict(obs, deterministic=deterministic)
        return actions

    return act
