"""How far the Warp engine's state drifts from MuJoCo's, in units of float32's own drift.

For every Morph id: 8 different bodies (the default and 7 uniform random designs), 50 env steps of
random actions from the same start, on Warp's CPU device. Printed per id: the largest distance so
far (qpos, qvel) of Warp's state from MuJoCo's after 1 and 50 steps, the same for MuJoCo with its
state rounded to float32 after every physics step (the reference of "as close as float32
allows"), and the largest ratio of the two over the 50 steps. The test
``tests/gym_morph/vector/test_warp.py`` allows a ratio of 100 and shares this measurement's code.

Usage::

    python benchmarks/warp_agreement.py [--ids MorphHopper-v0 ...] [--steps 50] [--n 8]
"""

from __future__ import annotations

import argparse
import pathlib
import sys

import warp as wp

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parents[1]))
from gym_morph.registration import ENV_IDS  # noqa: E402
from tests.gym_morph.vector.test_warp import _distances  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--ids", nargs="+", default=list(ENV_IDS), choices=ENV_IDS)
    parser.add_argument("--steps", type=int, default=50)
    parser.add_argument("--n", type=int, default=8)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    wp.config.quiet = True
    wp.config.log_level = wp.LOG_WARNING  # no line per kernel module loaded
    print(f"Warp {wp.config.version}, CPU device; {args.n} bodies, {args.steps} env steps")
    print("| id | Warp after 1 step (qpos, qvel) | Warp after the last | float32 MuJoCo after "
          "the last | largest ratio (qpos, qvel) |")  # fmt: skip
    print("|---|---|---|---|---|")
    for env_id in args.ids:
        warp, float32 = _distances(env_id, args.n, args.steps, args.seed)
        ratio = (warp / float32).max(axis=0)
        print(
            f"| {env_id} | {warp[0, 0]:.1e}, {warp[0, 1]:.1e} | {warp[-1, 0]:.1e}, "
            f"{warp[-1, 1]:.1e} | {float32[-1, 0]:.1e}, {float32[-1, 1]:.1e} | "
            f"{ratio[0]:.1f}, {ratio[1]:.1f} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
