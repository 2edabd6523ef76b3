"""The rollout's policy forward: SB3's ``ActorCriticPolicy`` call against the same forward
jitted in JAX (``codesign.compiled_ppo``'s network, the action drawn from torch's generator as
SB3 draws it), per call of one vector step, interleaved in one process on one thread.

It asks whether compiling the rollout's forward too would carry ``ppo_compiled`` to issue 35's
1.5x: the forward is the share of a run that ``benchmarks/training_throughput.py --parts
profile`` names "policy forward in rollouts".

Usage::

    python benchmarks/policy_forward.py [--env MorphHopper-v1] [--preset default] [--rounds 7]
"""

from __future__ import annotations

import argparse
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np
import torch

from codesign import compiled_ppo
from codesign.envs import make_vec_env
from codesign.lifecycle import build_model
from codesign.presets import get_preset


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--env", default="MorphHopper-v1")
    parser.add_argument("--preset", default="default")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--calls", type=int, default=500)
    args = parser.parse_args()
    torch.set_num_threads(1)
    settings = get_preset(args.preset)
    venv = make_vec_env(args.env, settings.n_envs, vec="batch", seed=0)
    model = build_model(venv, settings, venv.get_attr("design_space")[0].dim, seed=0)
    policy = model.policy
    obs = venv.reset().astype(np.float32)
    n, dim = obs.shape[0], venv.action_space.shape[0]
    spec = (
        compiled_ppo._mlp_spec(policy.mlp_extractor.policy_net),
        compiled_ppo._mlp_spec(policy.mlp_extractor.value_net),
    )
    params = {k: jnp.asarray(v.detach().numpy()) for k, v in policy.named_parameters()}

    @jax.jit
    def forward(params, obs, eps):
        mean, log_std, values = compiled_ppo._forward(params, obs, spec)
        actions = mean + jnp.exp(log_std) * eps
        log_prob = jnp.sum(-0.5 * eps**2 - log_std - compiled_ppo._LOG_SQRT_2PI, axis=1)
        return actions, values, log_prob

    def sb3() -> None:
        with torch.no_grad():
            actions, values, log_prob = policy(torch.as_tensor(obs))
        actions.numpy(), values.numpy(), log_prob.numpy()

    def jitted() -> None:
        eps = torch.randn(n, dim).numpy()  # torch's generator, as SB3's Normal.rsample draws
        out = forward(params, obs, eps)
        [np.asarray(x) for x in out]

    jitted()  # compile
    times: dict[str, list[float]] = {"sb3": [], "jax": []}
    for _ in range(args.rounds):
        for name, fn in (("sb3", sb3), ("jax", jitted)):
            start = time.perf_counter()
            for _ in range(args.calls):
                fn()
            times[name].append((time.perf_counter() - start) / args.calls * 1e6)
    ratios = [a / b for a, b in zip(times["sb3"], times["jax"])]
    print(
        f"{args.env}, {n} envs ({args.preset}): SB3 {statistics.median(times['sb3']):.0f} us, "
        f"jitted {statistics.median(times['jax']):.0f} us per call; ratio "
        f"{statistics.median(ratios):.2f}x (rounds {', '.join(f'{r:.2f}' for r in ratios)})"
    )


if __name__ == "__main__":
    main()
