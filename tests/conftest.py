"""Fixtures shared across test modules: one tiny co-design run of the Hopper, made once."""

import pytest

from codesign import cli

#: Flags of the tiny Hopper run: 2 envs of 128-step rollouts, every kind of evaluation, a few
#: episodes each.
HOPPER_FLAGS = [
    "--n-envs",
    "2",
    "--n-steps",
    "128",
    "--batch-size",
    "128",
    "--prune-designs",
    "2",
    "--histogram-every",
    "2048",
    "--histogram-designs",
    "2",
    "--eval-episodes",
    "2",
]


@pytest.fixture(scope="session")
def hopper_flags():
    """The flags of :func:`hopper_run`, for tests that start runs of their own."""
    return list(HOPPER_FLAGS)


@pytest.fixture(scope="session")
def hopper_run(tmp_path_factory):
    """``(exit code, run directory)`` of a 5120-step ``codesign train`` of MorphHopper-v1."""
    out = str(tmp_path_factory.mktemp("cli") / "hop")
    code = cli.main(
        ["train", "MorphHopper-v1", "--timesteps", "5120", "--seed", "0", "--out", out]
        + HOPPER_FLAGS
    )
    return code, out
