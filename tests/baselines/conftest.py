"""Runs shared by the tests of the baselines' command and of comparisons: made once a session."""

import os
import pathlib

import pytest

import codesign
from baselines import cli
from tests.codesign.toy import ENV_ID as TOY_ID
from tests.codesign.toy import TOY

#: Flags that make a MorphHopper run of the command small.
SMALL = ["--n-envs", "2", "--eval-episodes", "2"]


@pytest.fixture(scope="session")
def baseline_runs(made_once):
    """A ``default`` and a two-trial ``random`` sweep of MorphHopper-v1, made by the command."""

    def make(root):
        default, rnd = os.path.join(root, "default"), os.path.join(root, "random")
        args = ["--timesteps", "1024", "--out", default, *SMALL]
        assert cli.main(["default", "MorphHopper-v1", *args]) == 0
        budget = ["--design-timesteps", "1024", "--total-timesteps", "2048", "--workers", "2"]
        args = ["--timesteps", "1024", *budget, "--out", rnd, *SMALL]
        assert cli.main(["random", "MorphHopper-v1", *args]) == 0

    root, _ = made_once("baselines", make)
    return pathlib.Path(root), os.path.join(root, "default"), os.path.join(root, "random")


@pytest.fixture(scope="session")
def toy_codesign_run(made_once):
    """A finished tiny co-design run of the toy env."""

    def make(out):
        codesign.train(TOY_ID, 8192, seed=0, out=out, **{**TOY, "histogram_every": 0})

    return made_once("baselines-codesign", make)[0]
