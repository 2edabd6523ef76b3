"""The design distribution: a Gaussian mixture over the normalized design cube, and its optimizer.

Following the paper (equations 2-3) and its reference code:

- K components (8), each a diagonal Gaussian with per-dimension log std, initialised to
  ``log(0.577)`` so that one component spans the bounds; means uniform in [-0.8, 0.8] or all at
  the default design (``u = 0``);
- mixture weights are not learned: uniform over the components still alive;
- a design is sampled by picking an alive component uniformly and sampling its Gaussian; the
  unclipped sample is kept for the gradient, the sample clipped to [-1, 1] drives the robot;
- REINFORCE: ``loss = mean(-log p(u, c) * R~)`` through the sampled component ``c``
  (log of its weight + log of its density), with returns standardized over the batch;
- components are pruned by halves, keeping the best-scoring alive ones.

:class:`MixtureSampler` is the distribution as the training envs see it: a picklable snapshot
that each env draws its next body from at every reset.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from gym_morph import DesignSpace

#: The reference's initial standard deviation: a component then spans the normalized bounds.
INIT_STD = 0.577
_LOG_2PI = math.log(2.0 * math.pi)


class DesignDistribution:
    """A Gaussian mixture with uniform weights over the alive components.

    Args:
        dim: Number of design parameters.
        n_components: K, the number of components at the start.
        rng: Generator for the initial means.
        init: ``"uniform"`` (means uniform in [-0.8, 0.8]) or ``"default"`` (all at ``u = 0``).
        init_std: Initial standard deviation of every component and dimension.
    """

    def __init__(
        self,
        dim: int,
        n_components: int = 8,
        rng: np.random.Generator | None = None,
        init: str = "uniform",
        init_std: float = INIT_STD,
    ) -> None:
        if dim < 1 or n_components < 1:
            raise ValueError(f"need dim >= 1 and n_components >= 1, got {dim}, {n_components}")
        if not init_std > 0:
            raise ValueError(f"init_std={init_std} must be positive")
        if init == "uniform":
            rng = np.random.default_rng() if rng is None else rng
            means = rng.uniform(-0.8, 0.8, size=(n_components, dim))
        elif init == "default":
            means = np.zeros((n_components, dim))
        else:
            raise ValueError(f"init={init!r} must be 'uniform' or 'default'")
        self.means = means
        self.log_stds = np.full((n_components, dim), math.log(init_std))
        self.alive = np.ones(n_components, dtype=bool)

    # ------------------------------------------------------------------------- properties
    @property
    def dim(self) -> int:
        """Number of design parameters."""
        return self.means.shape[1]

    @property
    def n_components(self) -> int:
        """Number of components, alive or not."""
        return self.means.shape[0]

    @property
    def n_alive(self) -> int:
        """Number of components still alive."""
        return int(self.alive.sum())

    @property
    def stds(self) -> NDArray[np.float64]:
        """Standard deviations, (K, dim)."""
        return np.exp(self.log_stds)

    @property
    def params(self) -> NDArray[np.float64]:
        """Means and log stds stacked, (2, K, dim): the optimizer's parameter vector."""
        return np.stack([self.means, self.log_stds])

    @params.setter
    def params(self, value: NDArray[np.float64]) -> None:
        self.means, self.log_stds = np.array(value[0]), np.array(value[1])

    # -------------------------------------------------------------------------- sampling
    def sample(self, rng: np.random.Generator) -> tuple[NDArray[np.float64], int]:
        """Draw ``(u, c)``: an unclipped normalized design and the alive component it came from.

        Clip ``u`` to [-1, 1] before giving it to the robot; keep it unclipped for the gradient.
        """
        component = int(rng.choice(np.flatnonzero(self.alive)))
        return self.sample_component(component, 1, rng)[0], component

    def sample_component(self, component: int, n: int, rng: np.random.Generator) -> NDArray:
        """``n`` unclipped normalized designs from the Gaussian of ``component``, (n, dim)."""
        self._check_component(component)
        return self.means[component] + self.stds[component] * rng.standard_normal((n, self.dim))

    def log_prob(self, u: ArrayLike, component: int) -> float:
        """``log p(u, c)``: the log weight of component ``c`` plus its log density at ``u``."""
        self._check_component(component)
        u = np.asarray(u, dtype=np.float64)
        z = (u - self.means[component]) * np.exp(-self.log_stds[component])
        log_density = (
            -0.5 * np.sum(z * z) - np.sum(self.log_stds[component]) - 0.5 * self.dim * _LOG_2PI
        )
        return float(-math.log(self.n_alive) + log_density)

    def grad_log_prob(
        self, u: ArrayLike, component: int
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Gradient of :meth:`log_prob` with respect to (means, log stds), each (K, dim).

        Only the row of ``component`` is non-zero: the weights are fixed, so no other
        component's parameters enter ``log p(u, c)``.
        """
        self._check_component(component)
        u = np.asarray(u, dtype=np.float64)
        grad_means = np.zeros_like(self.means)
        grad_log_stds = np.zeros_like(self.log_stds)
        inv_var = np.exp(-2.0 * self.log_stds[component])
        diff = u - self.means[component]
        grad_means[component] = diff * inv_var
        grad_log_stds[component] = diff * diff * inv_var - 1.0
        return grad_means, grad_log_stds

    def mixture_log_density(self, u: ArrayLike) -> float:
        """Log density of the whole mixture (alive components, uniform weights) at ``u``."""
        u = np.asarray(u, dtype=np.float64)
        alive = np.flatnonzero(self.alive)
        z = (u - self.means[alive]) * np.exp(-self.log_stds[alive])
        logs = -0.5 * np.sum(z * z, axis=1) - np.sum(self.log_stds[alive], axis=1)
        logs = logs - 0.5 * self.dim * _LOG_2PI - math.log(len(alive))
        top = logs.max()
        return float(top + math.log(np.exp(logs - top).sum()))

    def mode(self) -> NDArray[np.float64]:
        """The design the distribution believes in most, clipped to [-1, 1].

        With one component alive this is its mean (the paper's final design). With several, it
        is the alive component mean at which the mixture density is highest.
        """
        alive = np.flatnonzero(self.alive)
        best = max(alive, key=lambda k: self.mixture_log_density(self.means[k]))
        return np.clip(self.means[best], -1.0, 1.0)

    # --------------------------------------------------------------------------- learning
    def reinforce_gradient(
        self, us: ArrayLike, components: ArrayLike, returns: ArrayLike
    ) -> tuple[NDArray[np.float64], dict[str, float]]:
        """Gradient of ``mean(-log p(u_i, c_i) * R~_i)`` with respect to :attr:`params`.

        Args:
            us: Unclipped samples, (n, dim).
            components: Their components, (n,).
            returns: Their undiscounted episode returns, (n,); standardized here over the batch
                (``(R - mean) / (std + 1e-8)``).

        Returns:
            The loss gradient, shaped like :attr:`params`, and statistics of the batch.
        """
        us = np.asarray(us, dtype=np.float64).reshape(-1, self.dim)
        components = np.asarray(components, dtype=int).reshape(-1)
        returns = np.asarray(returns, dtype=np.float64).reshape(-1)
        if not (len(us) == len(components) == len(returns)) or len(us) == 0:
            raise ValueError(
                f"need as many samples, components and returns (> 0), got "
                f"{len(us)}, {len(components)}, {len(returns)}"
            )
        advantages = (returns - returns.mean()) / (returns.std() + 1e-8)
        grad = np.zeros((2, self.n_components, self.dim))
        for u, c, a in zip(us, components, advantages):
            g_mean, g_log_std = self.grad_log_prob(u, int(c))
            grad[0] -= a * g_mean
            grad[1] -= a * g_log_std
        grad /= len(us)
        stats = {
            "batch": float(len(us)),
            "return_mean": float(returns.mean()),
            "return_std": float(returns.std()),
            "return_max": float(returns.max()),
        }
        return grad, stats

    def prune(self, scores: ArrayLike) -> NDArray[np.int64]:
        """Keep the better half of the alive components (rounded up); return the removed ones.

        Args:
            scores: One score per component, (K,); dead components' scores are ignored.
        """
        scores = np.asarray(scores, dtype=np.float64)
        if scores.shape != (self.n_components,):
            raise ValueError(
                f"need one score per component ({self.n_components}), got {scores.shape}"
            )
        alive = np.flatnonzero(self.alive)
        if len(alive) <= 1:
            return np.array([], dtype=np.int64)
        if not np.all(np.isfinite(scores[alive])):
            raise ValueError("scores of alive components must be finite")
        keep = (len(alive) + 1) // 2
        # Stable: among equal scores the lower index stays, so pruning is deterministic.
        ranked = alive[np.argsort(-scores[alive], kind="stable")]
        removed = np.sort(ranked[keep:])
        self.alive[removed] = False
        return removed

    # ----------------------------------------------------------------------- persistence
    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready state: means, log stds, alive mask."""
        return {
            "means": self.means.tolist(),
            "log_stds": self.log_stds.tolist(),
            "alive": self.alive.tolist(),
        }

    @classmethod
    def from_dict(cls, state: dict[str, Any]) -> DesignDistribution:
        """Rebuild a distribution saved by :meth:`to_dict`."""
        means = np.asarray(state["means"], dtype=np.float64)
        dist = cls(means.shape[1], means.shape[0], init="default")
        dist.means = means
        dist.log_stds = np.asarray(state["log_stds"], dtype=np.float64)
        dist.alive = np.asarray(state["alive"], dtype=bool)
        return dist

    def _check_component(self, component: int) -> None:
        if not (0 <= component < self.n_components) or not self.alive[component]:
            raise ValueError(f"component {component} is not an alive component")


def mixture_marginals(
    alive: ArrayLike, means: ArrayLike, stds: ArrayLike
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The mean and standard deviation of every coordinate's marginal of a mixture with uniform
    weights over its alive components (the distribution before designs are clipped to the bounds).

    Args:
        alive: (K,) which components are alive.
        means: (K, dim) the components' means.
        stds: (K, dim) their standard deviations (in the same units as ``means``).

    Returns:
        ``(mean, std)``, each (dim,): the mixture's mean, and the square root of its variance
        (the mean of the components' variances plus the variance of their means).

    Raises:
        ValueError: If no component is alive or the shapes disagree.
    """
    alive = np.asarray(alive, dtype=bool)
    means, stds = np.asarray(means, dtype=np.float64), np.asarray(stds, dtype=np.float64)
    if means.ndim != 2 or means.shape != stds.shape or alive.shape != (means.shape[0],):
        raise ValueError(
            f"need alive (K,), means and stds (K, dim); got {alive.shape}, {means.shape}, "
            f"{stds.shape}"
        )
    if not alive.any():
        raise ValueError("no component is alive: a mixture needs at least one")
    m, s = means[alive], stds[alive]
    mean = m.mean(axis=0)
    variance = (s * s + m * m).mean(axis=0) - mean * mean
    return mean, np.sqrt(np.maximum(variance, 0.0))


@dataclass(frozen=True)
class AdamConfig:
    """Adam for the design distribution (the reference's values).

    Attributes:
        lr: Initial learning rate, decayed linearly to 0 over the design-update phase when
            ``linear_decay``; None is the step-size rule of
            :meth:`codesign.mixture_learner.MixtureLearner.design_lr` (``linear_decay`` is then
            ignored).
        betas: Adam's moment decay rates.
        eps: Adam's epsilon.
        max_grad_norm: The gradient is rescaled to at most this norm (0 disables clipping).
        linear_decay: Decay ``lr`` linearly to 0.
        travel: With ``lr=None``: how many of its own widths a component's mean can travel
            between two phase changes.
    """

    lr: float | None = 1e-3
    betas: tuple[float, float] = (0.9, 0.999)
    eps: float = 1e-5
    max_grad_norm: float = 0.5
    linear_decay: bool = True
    travel: float = 1.0


class Adam:
    """Adam on a numpy parameter array, with gradient-norm clipping and a savable state."""

    def __init__(self, config: AdamConfig, shape: tuple[int, ...]) -> None:
        self.config = config
        self.shape = shape
        self.reset()

    def reset(self) -> None:
        """Forget the moment estimates (the reference does this after every pruning)."""
        self.m = np.zeros(self.shape)
        self.v = np.zeros(self.shape)
        self.t = 0

    def step(self, params: NDArray[np.float64], grad: NDArray[np.float64], lr: float) -> tuple:
        """Return ``(new_params, grad_norm)`` after one step of size ``lr`` on ``grad``."""
        c = self.config
        norm = float(np.sqrt(np.sum(grad * grad)))
        if c.max_grad_norm and norm > c.max_grad_norm:
            grad = grad * (c.max_grad_norm / norm)
        self.t += 1
        b1, b2 = c.betas
        self.m = b1 * self.m + (1 - b1) * grad
        self.v = b2 * self.v + (1 - b2) * grad * grad
        m_hat = self.m / (1 - b1**self.t)
        v_hat = self.v / (1 - b2**self.t)
        return params - lr * m_hat / (np.sqrt(v_hat) + c.eps), norm

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready state."""
        return {"m": self.m.tolist(), "v": self.v.tolist(), "t": self.t}

    def load_dict(self, state: dict[str, Any]) -> None:
        """Restore a state saved by :meth:`to_dict`."""
        self.m = np.asarray(state["m"], dtype=np.float64).reshape(self.shape)
        self.v = np.asarray(state["v"], dtype=np.float64).reshape(self.shape)
        self.t = int(state["t"])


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
        design = self.space.from_unit(u)
        return design, {"component": component, "u": u}


class FixedSample:
    """A picklable sampler that returns one draw again and again, with its facts.

    The reference's batches (``design_per_rollout``): each env keeps one design for a whole
    rollout, and reports its component and unclipped sample like :class:`MixtureSampler`.
    """

    def __init__(self, design: NDArray[np.float64], facts: dict[str, Any]) -> None:
        self.design = np.asarray(design, dtype=np.float64)
        self.facts = facts

    def __call__(self, rng: np.random.Generator) -> tuple[NDArray[np.float64], dict[str, Any]]:
        return self.design.copy(), dict(self.facts)
