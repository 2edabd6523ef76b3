"""The design distribution: log-density and its gradient, sampling, REINFORCE, pruning, Adam."""

import math

import numpy as np
import pytest

from codesign.distribution import INIT_STD, Adam, AdamConfig, DesignDistribution


def make(k=4, d=3, seed=0):
    dist = DesignDistribution(d, k, rng=np.random.default_rng(seed))
    dist.log_stds = np.random.default_rng(seed + 1).normal(np.log(0.4), 0.2, size=(k, d))
    return dist


def test_initialization_follows_the_reference():
    dist = DesignDistribution(5, 8, rng=np.random.default_rng(0))
    assert dist.means.shape == (8, 5) and np.all(np.abs(dist.means) <= 0.8)
    np.testing.assert_allclose(dist.stds, INIT_STD)
    assert dist.n_alive == 8
    np.testing.assert_array_equal(DesignDistribution(5, 8, init="default").means, 0.0)
    with pytest.raises(ValueError, match="init"):
        DesignDistribution(5, 8, init="random")


def test_log_prob_is_the_weighted_gaussian_density():
    dist = make()
    u = np.array([0.1, -0.3, 0.5])
    c = 2
    var = dist.stds[c] ** 2
    density = np.prod(np.exp(-((u - dist.means[c]) ** 2) / (2 * var)) / np.sqrt(2 * np.pi * var))
    assert dist.log_prob(u, c) == pytest.approx(math.log(density / 4), rel=1e-12)
    dist.alive[0] = False
    assert dist.log_prob(u, c) == pytest.approx(math.log(density / 3), rel=1e-12)
    with pytest.raises(ValueError, match="not an alive"):
        dist.log_prob(u, 0)


def test_gradient_matches_finite_differences():
    dist = make()
    rng = np.random.default_rng(3)
    for _ in range(5):
        u = rng.normal(size=3)
        c = int(rng.integers(4))
        g_means, g_log_stds = dist.grad_log_prob(u, c)
        for grad, name in ((g_means, "means"), (g_log_stds, "log_stds")):
            numeric = np.zeros_like(grad)
            for index in np.ndindex(grad.shape):
                param = getattr(dist, name)
                old = param[index]
                param[index] = old + 1e-6
                up = dist.log_prob(u, c)
                param[index] = old - 1e-6
                down = dist.log_prob(u, c)
                param[index] = old
                numeric[index] = (up - down) / 2e-6
            np.testing.assert_allclose(grad, numeric, atol=1e-6)
            assert np.all(np.delete(grad, c, axis=0) == 0.0)


def test_sampling_statistics():
    dist = make()
    dist.alive[1] = False
    rng = np.random.default_rng(0)
    draws = [dist.sample(rng) for _ in range(12000)]
    components = np.array([c for _, c in draws])
    assert 1 not in components
    counts = np.bincount(components, minlength=4)[[0, 2, 3]]
    assert np.all(np.abs(counts / len(draws) - 1 / 3) < 0.02)
    for c in (0, 2, 3):
        us = np.array([u for u, k in draws if k == c])
        np.testing.assert_allclose(us.mean(axis=0), dist.means[c], atol=0.05)
        np.testing.assert_allclose(us.std(axis=0), dist.stds[c], rtol=0.06)
    # unclipped: samples may leave the cube; the sampler of the envs clips them
    wide = DesignDistribution(2, 1, init="default", init_std=2.0)
    assert np.abs(np.array([wide.sample(rng)[0] for _ in range(100)])).max() > 1.0


def test_reinforce_moves_means_towards_high_returns():
    dist = DesignDistribution(2, 1, init="default")
    us = np.array([[0.5, 0.0], [-0.5, 0.0]])
    grad, stats = dist.reinforce_gradient(us, [0, 0], [10.0, 0.0])
    assert grad[0, 0, 0] < 0  # descending the loss raises the mean towards u = 0.5
    assert stats["return_mean"] == 5.0 and stats["batch"] == 2
    # standardized returns: scaling or shifting all returns changes nothing
    grad2, _ = dist.reinforce_gradient(us, [0, 0], [1000.0, -50.0])
    np.testing.assert_allclose(grad, grad2, atol=1e-9)
    with pytest.raises(ValueError, match="as many"):
        dist.reinforce_gradient(us, [0], [1.0, 2.0])


def test_prune_keeps_the_best_half_and_never_ranks_dead_components():
    dist = DesignDistribution(2, 8, rng=np.random.default_rng(0))
    scores = np.array([5.0, 1.0, 7.0, 3.0, 8.0, 2.0, 6.0, 4.0])
    removed = dist.prune(scores)
    np.testing.assert_array_equal(np.flatnonzero(dist.alive), [0, 2, 4, 6])
    np.testing.assert_array_equal(removed, [1, 3, 5, 7])
    # Dead components get the best scores now: they must stay dead and not count.
    scores = np.array([5.0, 99.0, 7.0, 99.0, 1.0, 99.0, 6.0, 99.0])
    dist.prune(scores)
    np.testing.assert_array_equal(np.flatnonzero(dist.alive), [2, 6])
    dist.prune(scores)
    np.testing.assert_array_equal(np.flatnonzero(dist.alive), [2])
    assert len(dist.prune(scores)) == 0 and dist.n_alive == 1
    with pytest.raises(ValueError, match="one score per component"):
        dist.prune([1.0, 2.0])


def test_mode_and_state_roundtrip():
    dist = make()
    dist.means[2] = [2.0, 0.1, -0.2]
    dist.alive[[0, 1, 3]] = False
    np.testing.assert_array_equal(dist.mode(), [1.0, 0.1, -0.2])  # clipped mean
    clone = DesignDistribution.from_dict(dist.to_dict())
    for attr in ("means", "log_stds", "alive"):
        np.testing.assert_array_equal(getattr(clone, attr), getattr(dist, attr))


def test_adam_clips_the_gradient_and_resets():
    adam = Adam(AdamConfig(lr=0.1, max_grad_norm=0.5), (2,))
    params, norm = adam.step(np.zeros(2), np.array([30.0, 40.0]), lr=0.1)
    assert norm == pytest.approx(50.0)
    np.testing.assert_allclose(params, [-0.1, -0.1], rtol=1e-3)  # Adam's first step: lr * sign
    assert adam.t == 1
    state = adam.to_dict()
    adam.reset()
    assert adam.t == 0 and not adam.m.any()
    adam.load_dict(state)
    assert adam.t == 1 and adam.m.any()


def test_component_samples_and_their_designs():
    from tests.codesign.toy import SPACE

    dist = DesignDistribution(2, 3, rng=np.random.default_rng(0))
    us = dist.sample_component(1, 4000, np.random.default_rng(1))
    assert us.shape == (4000, 2)
    assert np.allclose(us.mean(axis=0), dist.means[1], atol=0.03)
    assert np.allclose(us.std(axis=0), dist.stds[1], rtol=0.05)
    designs = SPACE.from_unit(us)
    assert np.all((designs >= SPACE.low) & (designs <= SPACE.high))
    assert np.allclose(SPACE.from_unit([0.3, 7.0]), SPACE.denormalize([0.3, 1.0]))
    assert np.allclose(SPACE.unit_scale, (SPACE.high - SPACE.low) / 2)
    dist.alive[2] = False
    with pytest.raises(ValueError, match="not an alive component"):
        dist.sample_component(2, 1, np.random.default_rng(0))


def test_the_mixture_s_marginals_are_those_of_its_alive_components():
    from codesign.distribution import mixture_marginals

    # Components at 0 and 2 with std 1 (and a dead one far away): mean 1, variance 1 + 1.
    alive = [True, True, False]
    means = [[0.0, 5.0], [2.0, 5.0], [100.0, -100.0]]
    stds = [[1.0, 0.5], [1.0, 0.5], [9.0, 9.0]]
    mean, std = mixture_marginals(alive, means, stds)
    np.testing.assert_allclose(mean, [1.0, 5.0])
    np.testing.assert_allclose(std, [np.sqrt(2.0), 0.5])
    # The same as the sample moments of the mixture it describes.
    d = DesignDistribution(dim=2, n_components=3, rng=np.random.default_rng(0), init_std=0.3)
    d.alive[1] = False
    rng = np.random.default_rng(1)
    samples = np.array([d.sample(rng)[0] for _ in range(20000)])
    mean, std = mixture_marginals(d.alive, d.means, d.stds)
    np.testing.assert_allclose(samples.mean(axis=0), mean, atol=0.02)
    np.testing.assert_allclose(samples.std(axis=0), std, rtol=0.03)
    with pytest.raises(ValueError, match="no component is alive"):
        mixture_marginals([False, False], means[:2], stds[:2])
    with pytest.raises(ValueError, match=r"need alive \(K,\)"):
        mixture_marginals([True], means, stds)
