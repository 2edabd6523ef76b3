"""The evaluation protocol's runners: the batched engine's episodes are the single envs'."""

import numpy as np
import pytest

from codesign.evaluation import BatchedEpisodeRunner, EpisodeRunner, EvalEnv, episode_runner
from tests.codesign.toy import ENV_ID as TOY_ID

#: A short time limit keeps the Ant's episodes (which rarely fall) cheap; it also checks that
#: the runners take the env keywords.
KWARGS = {"max_episode_steps": 60}


def linear_actor(obs_dim: int, act_dim: int, seed: int = 0):
    """A fixed random linear policy: deterministic, and its bodies fall at different steps."""
    weights = np.random.default_rng(seed).normal(0, 0.5, (obs_dim, act_dim))

    def act(obs, slots=None, first=None):
        return np.tanh(obs @ weights)

    return act


@pytest.mark.parametrize("env_id", ["MorphHopper-v1", "MorphWalker-v1", "MorphAnt-v1"])
def test_the_batched_runner_gives_the_single_envs_episodes_bit_for_bit(env_id):
    single = EpisodeRunner(EvalEnv(env_id, KWARGS), 3)
    space = single.envs[0].unwrapped.design_space
    obs_dim = single.envs[0].observation_space.shape[0]
    act_dim = single.envs[0].action_space.shape[0]
    rng = np.random.default_rng(1)
    # Seven bodies over three slots: slots are refilled as episodes end, at different steps.
    designs = [space.from_unit(rng.uniform(-1, 1, space.dim)) for _ in range(7)]
    act = linear_actor(obs_dim, act_dim)
    expected = single.run(designs, act, np.random.default_rng(2))
    single.close()
    batched = BatchedEpisodeRunner(env_id, 3, KWARGS)
    got = batched.run(designs, act, np.random.default_rng(2))
    batched.close()
    np.testing.assert_array_equal(got[0], expected[0])
    np.testing.assert_array_equal(got[1], expected[1])
    assert got[1].max() <= KWARGS["max_episode_steps"]
    if env_id != "MorphAnt-v1":  # the Hopper and the Walker fall, each at its own step
        assert len(set(got[1].tolist())) > 1


def test_episode_runner_runs_morph_ids_on_the_batched_engine_and_others_on_single_envs():
    morph = episode_runner(EvalEnv("MorphHopper-v1"), 2)
    toy = episode_runner(EvalEnv(TOY_ID), 2)
    plain = episode_runner(EvalEnv("MorphHopper-v1").__call__, 2)
    try:
        assert isinstance(morph, BatchedEpisodeRunner) and morph.batch.n == 2
        assert isinstance(toy, EpisodeRunner) and len(toy.envs) == 2
        assert isinstance(plain, EpisodeRunner)
    finally:
        for runner in (morph, toy, plain):
            runner.close()
    with pytest.raises(ValueError, match="eval_envs=0"):
        BatchedEpisodeRunner("MorphHopper-v1", 0)
