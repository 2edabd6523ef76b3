"""The evaluation protocol: how designs and policies are scored, for every method.

Evaluation (pruning, reward histograms, the final score of co-design and of every baseline) runs
on envs of its own, never on the training envs, and counts its steps so that budgets can be
compared honestly. This module holds the protocol's constants, :class:`EpisodeRunner` (one
episode per design over a few envs in lockstep), :func:`policy_actor`, :func:`evaluate_design`
(the protocol itself), :func:`final_scores` and :func:`selection_scores` (the two uses of the
protocol: a reported score, and the score a search chooses by). A finished run scored again:
:mod:`codesign.reevaluation`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from codesign.envs import make_env
from gym_morph.vector import batchable
from gym_morph.vector.engine import Batch

#: Final evaluation: episodes of the final design under the final policy (the paper's 100).
EVAL_EPISODES = 100
#: The final evaluation acts deterministically (the policy's mean action), as SB3's
#: ``evaluate_policy`` does; pruning and reward histograms sample actions, as the reference did.
EVAL_DETERMINISTIC = True
#: Evaluation envs stepped in lockstep (the policy acts on them as one batch). With the
#: protocol's deterministic actions only speed depends on it: episode i always gets the i-th
#: reset seed. (Sampled actions draw from torch's generator in lockstep order, so their
#: episodes, though not their distribution, change with it.)
EVAL_ENVS = 16
#: Episodes of the final evaluation with sampled actions, reported beside the protocol's score
#: (``stochastic_return_mean``): the gap between the two shows in every final.json.
STOCHASTIC_EVAL_EPISODES = 20
#: A run of seed ``s`` seeds PPO, the training envs and the initial distribution with ``s``;
#: the episodes of pruning and reward histograms with ``s + DESIGN_EVAL_SEED_OFFSET``; the
#: final evaluation with ``s + FINAL_EVAL_SEED_OFFSET``.
DESIGN_EVAL_SEED_OFFSET = 1
FINAL_EVAL_SEED_OFFSET = 2
#: Reset seeds of the episodes that choose (pruning, histograms, a baseline's trials) and of
#: those that report the final score: disjoint ranges, so that no final score is measured on an
#: episode that took part in a choice.
SELECTION_SEEDS = range(0, 2**30)
FINAL_SEEDS = range(2**30, 2**31)


class EvalEnv:
    """What evaluation episodes run on: an env id and the keywords of its envs.

    Calling it makes one env (``gym.make``), so it is a ``make_env`` for :class:`EpisodeRunner`;
    :func:`episode_runner` runs a Morph id's episodes on the batched engine instead.
    """

    def __init__(self, env_id: str, env_kwargs: Mapping[str, Any] | None = None) -> None:
        self.env_id = env_id
        self.env_kwargs = dict(env_kwargs or {})

    def __call__(self) -> gym.Env:
        return make_env(self.env_id, **self.env_kwargs)

    def __repr__(self) -> str:
        return f"EvalEnv({self.env_id!r}, {self.env_kwargs!r})"


def episode_runner(make_env: Callable[[], gym.Env], n_envs: int = EVAL_ENVS) -> EpisodeRunner:
    """The runner of evaluation episodes on ``make_env``'s envs: for an :class:`EvalEnv` of a
    Morph id, :class:`BatchedEpisodeRunner` (the same episodes, bit for bit, in a fraction of
    the time); for any other env (or a plain callable), :class:`EpisodeRunner`."""
    if isinstance(make_env, EvalEnv) and batchable(make_env.env_id):
        return BatchedEpisodeRunner(make_env.env_id, n_envs, make_env.env_kwargs)
    return EpisodeRunner(make_env, n_envs)


class EpisodeRunner:
    """Runs one episode per design with a policy, over a few envs stepped in lockstep.

    Args:
        make_env: Builds one evaluation env (the training env id, without wrappers of SB3).
        n_envs: Envs stepped together (the policy acts on them as one batch).
    """

    def __init__(self, make_env: Callable[[], gym.Env], n_envs: int = EVAL_ENVS) -> None:
        _check_n_envs(n_envs)
        self.envs = [make_env() for _ in range(n_envs)]

    @property
    def n_envs(self) -> int:
        """Envs stepped together."""
        return len(self.envs)

    def run(
        self,
        designs: Sequence[NDArray[np.float64]],
        act: Callable[[NDArray[np.float64]], NDArray[np.float64]],
        rng: np.random.Generator,
        seeds: range = SELECTION_SEEDS,
    ) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
        """Return the undiscounted return and length of one episode of each design.

        Episode ``i`` gets the ``i``-th reset seed drawn from ``rng`` and starts in the first
        slot that is free; every step, the policy acts on the running episodes as one batch,
        in the order of their slots.

        Args:
            designs: Designs in physical units.
            act: Maps a batch of raw observations, the env slots they come from and whether
                each is its episode's first, to a batch of actions (:func:`policy_actor`).
            rng: Draws each episode's reset seed.
            seeds: The range the reset seeds come from (:data:`SELECTION_SEEDS` or
                :data:`FINAL_SEEDS`).
        """
        returns = np.zeros(len(designs))
        lengths = np.zeros(len(designs), dtype=np.int64)
        queue = list(range(len(designs)))
        active: dict[int, int] = {}  # env slot -> design index
        obs: dict[int, NDArray[np.float64]] = {}

        def start(slot: int) -> None:
            index = queue.pop(0)
            seed = seeds.start + int(rng.integers(len(seeds)))
            obs[slot] = self._reset(slot, designs[index], seed)
            active[slot] = index

        for slot in range(min(self.n_envs, len(queue))):
            start(slot)
        while active:
            slots = sorted(active)
            first = np.array([lengths[active[s]] == 0 for s in slots])
            actions = act(np.stack([obs[s] for s in slots]), slots, first)
            for slot, (new_obs, reward, done) in zip(slots, self._step(slots, actions)):
                index = active[slot]
                obs[slot] = new_obs
                returns[index] += reward
                lengths[index] += 1
                if done:
                    del active[slot]
                    if queue:
                        start(slot)
        return returns, lengths

    def _reset(self, slot: int, design: NDArray[np.float64], seed: int) -> NDArray[np.float64]:
        """Give env ``slot`` the body ``design`` and start its episode; its first observation."""
        env = self.envs[slot]
        env.unwrapped.set_design(design)
        return env.reset(seed=seed)[0]

    def _step(self, slots: list[int], actions: NDArray) -> list[tuple[NDArray, float, bool]]:
        """Step envs ``slots`` with ``actions``: each one's observation, reward and whether its
        episode ended."""
        out = []
        for slot, action in zip(slots, actions):
            obs, reward, terminated, truncated, _ = self.envs[slot].step(action)
            out.append((obs, reward, terminated or truncated))
        return out

    def close(self) -> None:
        """Close every env."""
        for env in self.envs:
            env.close()


class BatchedEpisodeRunner(EpisodeRunner):
    """:class:`EpisodeRunner` on the batched engine of :mod:`gym_morph.vector`: the physics of
    every running episode in one native call per step and the robot's step in numpy over the
    batch, instead of one ``gym.make`` env's ``step`` per episode. Its episodes are the
    single envs' bit for bit (the engine is; ``tests/codesign/test_evaluation.py`` checks the
    returns and lengths), for the Morph ids only.

    Args:
        env_id: A Morph id.
        n_envs: Envs stepped together (the policy acts on them as one batch).
        env_kwargs: Keywords of every env (``gym.make``'s).
    """

    def __init__(
        self, env_id: str, n_envs: int = EVAL_ENVS, env_kwargs: Mapping[str, Any] | None = None
    ) -> None:
        _check_n_envs(n_envs)
        # One thread: evaluation runs inside a training process that has one core of its own.
        self.batch = Batch(env_id, n_envs, n_threads=1, env_kwargs=env_kwargs)
        self.actions = np.zeros((self.batch.n, *self.batch.envs[0].action_space.shape))

    @property
    def n_envs(self) -> int:
        """Envs stepped together."""
        return self.batch.n

    def _reset(self, slot: int, design: NDArray[np.float64], seed: int) -> NDArray[np.float64]:
        (env,) = self.batch.synced([slot])
        env.set_design(design)
        return self.batch.reset(slot, seed=seed)[0]

    def _step(self, slots: list[int], actions: NDArray) -> list[tuple[NDArray, float, bool]]:
        self.actions[slots] = actions
        obs, reward, terminated, truncated, _, _ = self.batch.step(self.actions, slots)
        done = (terminated | truncated).tolist()
        rewards = reward.tolist()
        return [(obs[slot].copy(), rewards[slot], done[slot]) for slot in slots]

    def close(self) -> None:
        """Close the engine and its envs."""
        self.batch.close()


def _check_n_envs(n_envs: int) -> None:
    if n_envs < 1:
        raise ValueError(f"eval_envs={n_envs} must be >= 1")


class PolicyActor:
    """The ``act`` function of :meth:`EpisodeRunner.run` for an SB3 model.

    Observations are normalized with the training statistics (``normalizer``), without updating
    them. A recurrent policy (RecurrentPPO's) keeps one hidden state per env slot, started anew
    at each episode's first step.

    Args:
        model: An SB3 model.
        deterministic: Act with the policy's mean action.
        normalizer: A ``VecNormalize`` whose statistics scale the observations, or None.
    """

    def __init__(self, model: Any, deterministic: bool, normalizer: Any = None) -> None:
        self.model = model
        self.deterministic = deterministic
        self.normalizer = normalizer
        self.recurrent = hasattr(model.policy, "lstm_hidden_state_shape")
        self.states: tuple[NDArray, ...] | None = None

    def __call__(
        self,
        obs: NDArray[np.float64],
        slots: Sequence[int] | None = None,
        first: NDArray[np.bool_] | None = None,
    ) -> NDArray:
        """Actions for ``obs`` (a batch); ``slots`` and ``first`` as :meth:`EpisodeRunner.run`
        gives them (by default: slots 0..n-1, each episode's first step at the first call)."""
        if self.normalizer is not None:
            obs = self.normalizer.normalize_obs(obs)
        if not self.recurrent:
            return self.model.predict(obs, deterministic=self.deterministic)[0]
        slots = list(range(len(obs))) if slots is None else list(slots)
        width = max(slots) + 1
        if first is None:
            first = np.full(len(slots), self.states is None)
        if self.states is None or self.states[0].shape[1] < width:
            layers, _, hidden = self.model.policy.lstm_hidden_state_shape
            grown = tuple(np.zeros((layers, width, hidden), dtype=np.float32) for _ in range(2))
            if self.states is not None:
                for new, old in zip(grown, self.states):
                    new[:, : old.shape[1]] = old
            self.states = grown
        state = tuple(s[:, slots] for s in self.states)
        actions, state = self.model.predict(
            obs, state=state, episode_start=np.asarray(first, dtype=np.float32),
            deterministic=self.deterministic,
        )  # fmt: skip
        for stored, new in zip(self.states, state):
            stored[:, slots] = new
        return actions


def policy_actor(model: Any, deterministic: bool, normalizer: Any = None) -> PolicyActor:
    """An ``act`` function for :meth:`EpisodeRunner.run` from an SB3 model.

    Observations are normalized with the training ``VecNormalize`` statistics (without updating
    them): ``normalizer``'s, or, when it is None, those of the model's env if it has some.
    """
    if normalizer is None:
        normalizer = model.get_vec_normalize_env()
    return PolicyActor(model, deterministic, normalizer)


def evaluate_design(
    model: Any,
    env_id: str,
    design: NDArray[np.float64],
    episodes: int,
    n_envs: int = EVAL_ENVS,
    seed: int = 0,
    deterministic: bool = EVAL_DETERMINISTIC,
    normalizer: Any = None,
    seeds: range = FINAL_SEEDS,
    env_kwargs: Mapping[str, Any] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.int64]]:
    """The evaluation protocol: ``episodes`` episodes of ``design`` under ``model``'s policy.

    Args:
        model: An SB3 model.
        env_id: The env id the model was trained on.
        design: The body, in physical units.
        episodes: Number of episodes.
        n_envs: Envs stepped in lockstep.
        seed: Seeds the episodes' resets.
        deterministic: Act with the policy's mean action.
        normalizer: Observation statistics (default: those of the model's env).
        seeds: The range of the reset seeds (by default those of final scores).
        env_kwargs: Keywords of the env (the run's ``env_kwargs``).

    Returns:
        The undiscounted returns and the lengths of the episodes.
    """
    if episodes < 1:
        raise ValueError(f"episodes={episodes} must be >= 1")
    runner = episode_runner(EvalEnv(env_id, env_kwargs), n_envs)
    try:
        return runner.run(
            [design] * episodes,
            policy_actor(model, deterministic, normalizer),
            np.random.default_rng(seed),
            seeds,
        )
    finally:
        runner.close()


def final_scores(
    model: Any,
    env_id: str,
    design: NDArray[np.float64],
    settings: Any,
    *,
    n_envs: int = EVAL_ENVS,
    seed: int = 0,
    normalizer: Any = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> dict[str, float | int | None]:
    """A final design and policy scored by the protocol, for every method.

    ``settings.eval_episodes`` episodes in the protocol's action mode
    (``settings.eval_deterministic``) give ``return_mean`` and ``return_std``;
    ``settings.stochastic_eval_episodes`` more with sampled actions give
    ``stochastic_return_mean`` and ``stochastic_return_std`` (None when 0). Reset seeds come from
    :data:`FINAL_SEEDS`, never used by a choice. ``timesteps_eval`` counts both. ``normalizer``
    is the policy's observation statistics when ``model`` has no env (a loaded policy), and
    ``env_kwargs`` the run's env keywords.
    """
    common = {"n_envs": n_envs, "normalizer": normalizer, "env_kwargs": env_kwargs}
    scores = _protocol_scores(
        model, env_id, design, settings, seed=seed, seeds=FINAL_SEEDS, **common
    )
    if settings.stochastic_eval_episodes:
        # Its own seed stream: the protocol's episodes stay those of a run without it.
        sampled, sampled_lengths = evaluate_design(
            model, env_id, design, settings.stochastic_eval_episodes, seed=seed + 1,
            deterministic=False, **common,
        )  # fmt: skip
        scores["stochastic_return_mean"] = float(np.mean(sampled))
        scores["stochastic_return_std"] = float(np.std(sampled))
        scores["timesteps_eval"] += int(sampled_lengths.sum())
    return scores


def selection_scores(
    model: Any,
    env_id: str,
    design: NDArray[np.float64],
    settings: Any,
    *,
    n_envs: int = EVAL_ENVS,
    seed: int = 0,
    normalizer: Any = None,
    env_kwargs: Mapping[str, Any] | None = None,
) -> dict[str, float | int | None]:
    """The score a search chooses by: the protocol's episodes, on :data:`SELECTION_SEEDS`.

    A baseline's trial (random search, Bayesian optimization) is scored here, with as many
    episodes as a final score (``settings.eval_episodes``, in the protocol's action mode); the
    trial chosen is then scored again by :func:`final_scores` on fresh seeds, so that the
    reported number never comes from the episodes that chose it (no winner's curse). The
    sampled-action episodes are left out: they choose nothing. Same keys as
    :func:`final_scores`.
    """
    return _protocol_scores(
        model, env_id, design, settings, seed=seed, seeds=SELECTION_SEEDS, n_envs=n_envs,
        normalizer=normalizer, env_kwargs=env_kwargs,
    )  # fmt: skip


def _protocol_scores(
    model: Any,
    env_id: str,
    design: NDArray[np.float64],
    settings: Any,
    *,
    seed: int,
    seeds: range,
    **common: Any,
) -> dict[str, float | int | None]:
    """The keys of :func:`final_scores` from the protocol's episodes alone, on ``seeds``."""
    returns, lengths = evaluate_design(
        model, env_id, design, settings.eval_episodes, seed=seed,
        deterministic=settings.eval_deterministic, seeds=seeds, **common,
    )  # fmt: skip
    return {
        "return_mean": float(np.mean(returns)),
        "return_std": float(np.std(returns)),
        "stochastic_return_mean": None,
        "stochastic_return_std": None,
        "timesteps_eval": int(lengths.sum()),
    }


class DesignEpisodes:
    """The episodes a design learner runs to choose (pruning, reward histograms), on separate
    evaluation envs, with the training policy; it counts their steps.

    Args:
        make_env: Builds one evaluation env (:func:`episode_runner` picks the runner).
        n_envs: Evaluation envs stepped in lockstep.
        deterministic: Whether the policy acts with its mean action.
        rng: Draws the episodes' reset seeds from :data:`SELECTION_SEEDS`: never those of a
            final score.
    """

    def __init__(
        self,
        make_env: Callable[[], gym.Env],
        n_envs: int,
        deterministic: bool,
        rng: np.random.Generator,
    ) -> None:
        self.make_env = make_env
        self.n_envs = n_envs
        self.deterministic = deterministic
        self.rng = rng
        self.timesteps = 0
        self._runner: EpisodeRunner | None = None

    def run(self, designs: NDArray[np.float64], model: Any) -> tuple[NDArray, NDArray]:
        """``(returns, lengths)`` of one episode of ``model``'s policy per design."""
        if self._runner is None:
            self._runner = episode_runner(self.make_env, self.n_envs)
        returns, lengths = self._runner.run(
            list(designs), policy_actor(model, self.deterministic), self.rng
        )
        self.timesteps += int(lengths.sum())
        return returns, lengths

    def close(self) -> None:
        """Release the evaluation envs."""
        if self._runner is not None:
            self._runner.close()
            self._runner = None


def protocol_scores(
    model: Any,
    env_id: str,
    design: NDArray[np.float64],
    settings: Any,
    *,
    eval_envs: int,
    seed: int,
    evaluation: str,
    env_kwargs: Mapping[str, Any],
    normalizer: Any = None,
) -> dict[str, Any]:
    """A finished run's score by the protocol: :func:`final_scores` on the final-score seeds, or
    (``evaluation="selection"``, a search's trial) :func:`selection_scores`, each from the run's
    seed and its offset; ``evaluation="none"``: no episodes, no score. ``normalizer``: the
    observation statistics of a loaded policy (None: the model's env's)."""
    if evaluation == "none":  # a stage of a longer run: nothing scored, nothing spent
        return {
            "return_mean": None, "return_std": None, "stochastic_return_mean": None,
            "stochastic_return_std": None, "timesteps_eval": 0,
        }  # fmt: skip
    score = final_scores if evaluation == "final" else selection_scores
    offset = FINAL_EVAL_SEED_OFFSET if evaluation == "final" else DESIGN_EVAL_SEED_OFFSET
    return score(
        model, env_id, design, settings, n_envs=eval_envs, seed=seed + offset,
        normalizer=normalizer, env_kwargs=env_kwargs,
    )  # fmt: skip
