"""``python -m gym_morph.tour``: a tour of the Morph envs with random bodies (``make tour``).

For every registered env it samples a few random designs, runs random actions on each with a
new body per episode, renders one frame of each env, and prints a summary. Frames go to
``demo_frames/`` (one PNG per env).
"""

from __future__ import annotations

import argparse
import os

import gymnasium as gym
import imageio.v3 as iio
import numpy as np
from tqdm import tqdm

import gym_morph
from gym_morph import UniformDesignSampler


def tour(env_id: str, episodes: int, rng: np.random.Generator, out_dir: str) -> dict:
    """Run ``episodes`` random-action episodes of ``env_id``, a new random body each."""
    env = gym.make(env_id, render_mode="rgb_array", width=320, height=240)
    u = env.unwrapped
    u.set_design_sampler(UniformDesignSampler(u.design_space))
    returns, lengths = [], []
    obs, info = env.reset(seed=int(rng.integers(2**31)))
    frame_path = os.path.join(out_dir, f"{env_id}.png")
    for episode in range(episodes):
        total, steps, done = 0.0, 0, False
        while not done:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            total += reward
            steps += 1
            done = terminated or truncated
            # Frame of step 10 of the first episode, or of its last step if it ends sooner
            # (a random Walker falls in about 20 steps, some bodies sooner).
            if episode == 0 and (steps == 10 or (done and steps < 10)):
                iio.imwrite(frame_path, env.render())
        returns.append(total)
        lengths.append(steps)
        env.reset()
    env.close()
    return {
        "env": env_id,
        "episodes": episodes,
        "return": (float(np.mean(returns)), float(np.std(returns))),
        "length": float(np.mean(lengths)),
        "frame": frame_path,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=20, help="episodes per env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default="demo_frames", help="folder for the rendered frames")
    args = parser.parse_args()
    if args.episodes < 1:
        parser.error("--episodes must be at least 1")
    os.makedirs(args.out, exist_ok=True)
    rng = np.random.default_rng(args.seed)
    rows = [
        tour(env_id, args.episodes, rng, args.out)
        for env_id in tqdm(gym_morph.ENV_IDS, desc="envs", unit="env")
    ]
    print(f"\n{args.episodes} random-action episodes per env, a new random body each episode:\n")
    print(f"{'env':<24} {'return (mean +- std)':>22} {'mean length':>12}  frame")
    for row in rows:
        mean, std = row["return"]
        print(
            f"{row['env']:<24} {mean:>12.1f} +- {std:<7.1f} {row['length']:>12.0f}  {row['frame']}"
        )


if __name__ == "__main__":
    main()
