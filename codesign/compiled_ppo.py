"""SB3's PPO with its whole update compiled: every epoch and minibatch as one JAX program.

:class:`CompiledPPO` is ``stable_baselines3.PPO`` (its rollouts, rollout buffer, policy,
callbacks, VecNormalize, checkpoints) with :meth:`~CompiledPPO.train` replaced: the policy's
parameters and Adam's state go to JAX, one jitted ``lax.scan`` runs the update SB3's ``train``
runs, and they come back. The math is SB3's, step for step:

- the minibatches of SB3's rollout buffer, in its order: one ``numpy.random.permutation`` of the
  rollout per epoch, drawn from numpy's global generator as SB3 draws it (an early stop by
  ``target_kl`` draws only the epochs that ran);
- the clipped surrogate loss, value clipping when ``clip_range_vf`` is set, advantages
  normalized per minibatch (Bessel-corrected std, ``+ 1e-8``), the entropy and value
  coefficients, the approximate KL and its early stop before the step;
- one gradient-norm clip over all parameters (``clip_grad_norm_``: ``max_norm / (norm +
  1e-6)``, at most 1) and one Adam over all of them (torch's, its ``eps`` outside the square
  root, its bias corrections in double precision as torch computes them);
- the same ``train/`` logs.

It runs in float32, as SB3's does; summation orders differ, so the parameters after an update
agree with SB3's to float32's rounding, not bit for bit (``tests/codesign/test_compiled_ppo.py``
derives the tolerance from a float64 reference). The policy must be SB3's ``MlpPolicy`` on a
``Box`` action space (a diagonal Gaussian with a state-independent ``log_std``), without gSDE,
and the rollout must split into whole minibatches. JAX comes with the ``sbx`` extra.
"""

from __future__ import annotations

from functools import lru_cache

import jax
import jax.numpy as jnp
import numpy as np
import torch
from gymnasium import spaces
from stable_baselines3 import PPO
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.torch_layers import FlattenExtractor
from stable_baselines3.common.utils import explained_variance

#: The activations the compiled policy knows, by torch class.
_ACTIVATIONS = {torch.nn.Tanh: jnp.tanh, torch.nn.ReLU: jax.nn.relu, torch.nn.ELU: jax.nn.elu}
_LOG_SQRT_2PI = float(np.log(np.sqrt(2.0 * np.pi)))


def _mlp_spec(net: torch.nn.Sequential) -> tuple[tuple[int, str], ...]:
    """``(index of a Linear, activation name)`` for each layer of an SB3 ``MlpExtractor`` net."""
    modules = list(net)
    layers = []
    for i, module in enumerate(modules):
        if isinstance(module, torch.nn.Linear):
            following = modules[i + 1] if i + 1 < len(modules) else None
            if type(following) not in _ACTIVATIONS:
                raise ValueError(f"CompiledPPO: a linear layer without a known activation: {net}")
            layers.append((i, type(following).__name__))
    return tuple(layers)


def _activation(name: str):
    return {cls.__name__: fn for cls, fn in _ACTIVATIONS.items()}[name]


def _forward(params, obs, spec):
    """``(mean actions, log_std, values)`` of SB3's ``ActorCriticPolicy`` on ``obs``."""
    pi_spec, vf_spec = spec

    def mlp(x, prefix, layers):
        for i, act in layers:
            weight, bias = params[f"{prefix}.{i}.weight"], params[f"{prefix}.{i}.bias"]
            x = _activation(act)(x @ weight.T + bias)
        return x

    latent_pi = mlp(obs, "mlp_extractor.policy_net", pi_spec)
    latent_vf = mlp(obs, "mlp_extractor.value_net", vf_spec)
    mean = latent_pi @ params["action_net.weight"].T + params["action_net.bias"]
    values = (latent_vf @ params["value_net.weight"].T + params["value_net.bias"])[:, 0]
    return mean, params["log_std"], values


def _minibatch_loss(params, batch, coefs, spec, options):
    obs, actions, old_values, old_log_prob, advantages, returns = batch
    clip_range, clip_range_vf, ent_coef, vf_coef = coefs
    normalize_advantage, clip_values = options
    mean, log_std, values = _forward(params, obs, spec)
    # DiagGaussianDistribution: Normal(mean, exp(log_std)), log-probabilities and entropies
    # summed over the action's dimensions.
    std = jnp.exp(log_std)
    log_prob = jnp.sum(-((actions - mean) ** 2) / (2.0 * std**2) - log_std - _LOG_SQRT_2PI, axis=1)
    entropy = jnp.sum(0.5 + _LOG_SQRT_2PI + log_std) * jnp.ones(obs.shape[0])
    if normalize_advantage and advantages.shape[0] > 1:
        advantages = (advantages - advantages.mean()) / (jnp.std(advantages, ddof=1) + 1e-8)
    ratio = jnp.exp(log_prob - old_log_prob)
    clipped = jnp.clip(ratio, 1 - clip_range, 1 + clip_range)
    policy_loss = -jnp.mean(jnp.minimum(advantages * ratio, advantages * clipped))
    clip_fraction = jnp.mean((jnp.abs(ratio - 1) > clip_range).astype(jnp.float32))
    if clip_values:
        values = old_values + jnp.clip(values - old_values, -clip_range_vf, clip_range_vf)
    value_loss = jnp.mean((returns - values) ** 2)
    entropy_loss = -jnp.mean(entropy)
    loss = policy_loss + ent_coef * entropy_loss + vf_coef * value_loss
    log_ratio = jax.lax.stop_gradient(log_prob - old_log_prob)
    approx_kl = jnp.mean(jnp.exp(log_ratio) - 1 - log_ratio)
    metrics = (policy_loss, value_loss, entropy_loss, clip_fraction, approx_kl, loss)
    return loss, metrics


@lru_cache(maxsize=16)
def _compiled_update(spec, options, n_steps_total: int, batch_size: int):
    """The jitted update for one policy shape and minibatch split (made once per process)."""
    grad_fn = jax.value_and_grad(_minibatch_loss, has_aux=True)
    normalize_advantage, clip_values, early_stop = options

    def update(params, m, v, step, data, order, corrections, hyper):
        beta1, beta2, eps, max_grad_norm, target_kl, *coefs = hyper

        def one(carry, xs):
            idx, (step_size, bc2_sqrt) = xs
            params, m, v, step, stopped = carry
            batch = tuple(x[idx] for x in data)
            (_, metrics), grads = grad_fn(
                params, batch, tuple(coefs), spec, (normalize_advantage, clip_values)
            )
            approx_kl = metrics[4]
            stop_here = jnp.logical_and(early_stop, approx_kl > 1.5 * target_kl)
            ran = jnp.logical_not(stopped)  # this minibatch's losses count, as SB3 logs them
            take = jnp.logical_and(ran, jnp.logical_not(stop_here))  # and its step is taken
            leaves = jax.tree_util.tree_leaves(grads)
            norm = jnp.sqrt(sum(jnp.sum(g.astype(jnp.float32) ** 2) for g in leaves))
            scale = jnp.minimum(max_grad_norm / (norm + 1e-6), 1.0)
            new_step = step + 1.0

            tree_map = jax.tree_util.tree_map
            m_new = tree_map(lambda m_, g: beta1 * m_ + (1 - beta1) * (g * scale), m, grads)
            v_new = tree_map(lambda v_, g: beta2 * v_ + (1 - beta2) * (g * scale) ** 2, v, grads)
            p_new = tree_map(
                lambda p, m_, v_: p - step_size * m_ / (jnp.sqrt(v_) / bc2_sqrt + eps),
                params, m_new, v_new,
            )  # fmt: skip
            keep = lambda new, old: jnp.where(take, new, old)  # noqa: E731
            params = tree_map(keep, p_new, params)
            m = tree_map(keep, m_new, m)
            v = tree_map(keep, v_new, v)
            step = jnp.where(take, new_step, step)
            stopped = jnp.logical_or(stopped, stop_here)
            return (params, m, v, step, stopped), (metrics, ran)

        init = (params, m, v, step, jnp.array(False))
        (params, m, v, step, _), (metrics, ran) = jax.lax.scan(one, init, (order, corrections))
        return params, m, v, step, metrics, ran

    del n_steps_total, batch_size  # part of the cache key: the shapes jit specializes on
    return jax.jit(update)


class CompiledPPO(PPO):
    """``stable_baselines3.PPO`` whose update runs as one compiled JAX program (see the module
    docstring); every argument is PPO's."""

    def _setup_model(self) -> None:
        super()._setup_model()
        self._check_compilable()

    def _check_compilable(self) -> None:
        policy = self.policy
        why = None
        if not isinstance(self.action_space, spaces.Box):
            why = "a Box action space"
        elif self.use_sde or not isinstance(policy.action_dist, DiagGaussianDistribution):
            why = "a diagonal Gaussian policy without gSDE"
        elif not isinstance(policy.features_extractor, FlattenExtractor) or not getattr(
            policy, "share_features_extractor", True
        ):
            why = "SB3's MlpPolicy (a flatten features extractor)"
        elif (self.n_steps * self.n_envs) % self.batch_size:
            why = (
                f"a rollout of whole minibatches (n_steps x n_envs = "
                f"{self.n_steps * self.n_envs} is not a multiple of batch_size={self.batch_size})"
            )
        if why is not None:
            raise ValueError(f"CompiledPPO needs {why}; use algo 'ppo' for this setting")
        self._spec = (
            _mlp_spec(policy.mlp_extractor.policy_net),
            _mlp_spec(policy.mlp_extractor.value_net),
        )

    # ----------------------------------------------------------------------------- update
    def train(self) -> None:
        """One update on the rollout buffer: SB3's ``PPO.train``, compiled."""
        self.policy.set_training_mode(True)
        self._update_learning_rate(self.policy.optimizer)
        clip_range = float(self.clip_range(self._current_progress_remaining))
        clip_range_vf = (
            float(self.clip_range_vf(self._current_progress_remaining))
            if self.clip_range_vf is not None
            else 0.0
        )
        buffer = self.rollout_buffer
        total = buffer.buffer_size * buffer.n_envs
        data = tuple(
            jnp.asarray(buffer.swap_and_flatten(a).reshape(total, -1).astype(np.float32))
            for a in (buffer.observations, buffer.actions)
        ) + tuple(
            jnp.asarray(buffer.swap_and_flatten(a).reshape(total).astype(np.float32))
            for a in (buffer.values, buffer.log_probs, buffer.advantages, buffer.returns)
        )
        # SB3's order: one permutation per epoch from numpy's global generator.
        state = np.random.get_state()
        perms = np.stack([np.random.permutation(total) for _ in range(self.n_epochs)])
        order = jnp.asarray(perms.reshape(-1, self.batch_size).astype(np.int32))

        names, params, m, v, step = self._jax_state()
        group = self.policy.optimizer.param_groups[0]
        beta1, beta2 = group["betas"]
        target_kl = float(self.target_kl) if self.target_kl is not None else 0.0
        hyper = (
            float(beta1), float(beta2), float(group["eps"]), float(self.max_grad_norm),
            target_kl, clip_range, clip_range_vf, float(self.ent_coef), float(self.vf_coef),
        )  # fmt: skip
        # Adam's bias corrections as torch computes them, in double precision on the host (in
        # float32, beta2 ** step drifts by a few 1e-6 over thousands of steps): its step size
        # lr / (1 - beta1^t) and sqrt(1 - beta2^t), for every step t this update may take.
        t = float(step) + 1.0 + np.arange(len(order), dtype=np.float64)
        corrections = jnp.asarray(
            np.stack([float(group["lr"]) / (1 - beta1**t), np.sqrt(1 - beta2**t)], axis=1),
            dtype=jnp.float32,
        )
        options = (bool(self.normalize_advantage), self.clip_range_vf is not None,
                   self.target_kl is not None)  # fmt: skip
        update = _compiled_update(self._spec, options, total, self.batch_size)
        params, m, v, step, metrics, ran = update(
            params, m, v, step, data, order, corrections, hyper
        )
        self._set_jax_state(names, params, m, v, step)

        ran = np.asarray(ran)
        per_epoch = total // self.batch_size
        epochs = int(np.ceil(ran.sum() / per_epoch))
        if epochs < self.n_epochs:  # an early stop: SB3 drew only the epochs that ran
            np.random.set_state(state)
            for _ in range(epochs):
                np.random.permutation(total)
        self._n_updates += epochs
        pg, value, entropy, clip_fraction, approx_kl, loss = (np.asarray(x)[ran] for x in metrics)
        last_epoch = np.asarray(metrics[4])[(epochs - 1) * per_epoch : epochs * per_epoch]
        last_epoch = last_epoch[ran[(epochs - 1) * per_epoch : epochs * per_epoch]]
        explained_var = explained_variance(buffer.values.flatten(), buffer.returns.flatten())
        self.logger.record("train/entropy_loss", np.mean(entropy))
        self.logger.record("train/policy_gradient_loss", np.mean(pg))
        self.logger.record("train/value_loss", np.mean(value))
        self.logger.record("train/approx_kl", np.mean(last_epoch))
        self.logger.record("train/clip_fraction", np.mean(clip_fraction))
        self.logger.record("train/loss", float(loss[-1]))
        self.logger.record("train/explained_variance", explained_var)
        self.logger.record("train/std", torch.exp(self.policy.log_std).mean().item())
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        self.logger.record("train/clip_range", clip_range)
        if self.clip_range_vf is not None:
            self.logger.record("train/clip_range_vf", clip_range_vf)

    # ----------------------------------------------------------------- torch <-> JAX state
    def _jax_state(self):
        """The policy's parameters and Adam's moments and step, as JAX arrays by name."""
        optimizer = self.policy.optimizer
        names, params, m, v = [], {}, {}, {}
        step = 0.0
        for name, p in self.policy.named_parameters():
            names.append(name)
            params[name] = jnp.asarray(p.detach().numpy())
            state = optimizer.state.get(p, {})
            if state:
                m[name] = jnp.asarray(state["exp_avg"].numpy())
                v[name] = jnp.asarray(state["exp_avg_sq"].numpy())
                step = float(state["step"])
            else:
                m[name] = jnp.zeros_like(params[name])
                v[name] = jnp.zeros_like(params[name])
        return names, params, m, v, jnp.asarray(step, dtype=jnp.float32)

    def _set_jax_state(self, names, params, m, v, step) -> None:
        optimizer = self.policy.optimizer
        step = float(step)
        with torch.no_grad():
            for name, p in self.policy.named_parameters():
                p.copy_(torch.from_numpy(np.array(params[name])))
                if step > 0:
                    optimizer.state[p] = {
                        "step": torch.tensor(step),
                        "exp_avg": torch.from_numpy(np.array(m[name])),
                        "exp_avg_sq": torch.from_numpy(np.array(v[name])),
                    }
