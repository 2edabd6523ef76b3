"""Runs shared by the tests of the baselines' command and of comparisons: made once a session."""

import pytest

import codesign
from baselines import cli
from tests.codesign.toy import ENV_ID as TOY_ID
from tests.codesign.toy import TOY

#: Flags that make a MorphHopper run of the command small.
SMALL = ["--n-envs", "2", "--eval-episodes", "2"]


@pytest.fixture(scope="session")
def baseline_runs(tmp_path_factory):
    """A ``default`` and a two-trial ``random`` sweep of MorphHopper-v1, made by the command."""
    root = tmp_path_factory.mktemp("baselines")
    default = str(root / "default")
    rnd = str(root / "random")
    assert (
        cli.main(["default", "MorphHopper-v1", "--timesteps", "1024", "--out", default, *SMALL])
        == 0
    )
    assert (
        cli.main(
            [
                "random",
                "MorphHopper-v1",
                "--timesteps",
                "1024",
                "--design-timesteps",
                "1024",
                "--total-timesteps",
                "2048",
                "--workers",
                "2",
                "--out",
                rnd,
                *SMALL,
            ]
        )
        == 0
    )
    return root, default, rnd


@pytest.fixture(scope="session")
def toy_codesign_run(tmp_path_factory):
    """A finished tiny co-design run of the toy env."""
    out = str(tmp_path_factory.mktemp("codesign") / "codesign")
    codesign.train(TOY_ID, 8192, seed=0, out=out, **{**TOY, "histogram_every": 0})
    return out
