"""Fixtures shared across test modules: one tiny co-design run of the Hopper, made once; and
the rule that a test using a fixture that trains is heavy (`make check` leaves it out)."""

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


@pytest.fixture(scope="session", autouse=True)
def sb3_logdir(tmp_path_factory):
    """SB3's logger folder, under the tests' temporary folder: a model that learns without a
    logger of its own (SB3's ``configure(None, ...)``) makes an empty ``SB3-<time>`` folder in
    the system's temporary folder otherwise, one per ``learn``, left behind."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("SB3_LOGDIR", str(tmp_path_factory.mktemp("sb3")))
        yield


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


#: The fixtures that train a run (a few seconds to tens of seconds each, once per module or
#: session): a test that uses one trains, so it is ``heavy`` wherever it is and whatever it
#: checks. Add a new training fixture's name here.
TRAINING_FIXTURES = frozenset(
    {
        "hopper_run",  # tests/conftest.py
        "toy_run",  # tests/codesign: test_callback, test_episodes, test_reevaluation; baselines
        "default_run",  # tests/codesign/test_plots.py, tests/notebooks
        "baseline_runs",  # tests/baselines/conftest.py
        "toy_codesign_run",  # tests/baselines/conftest.py
        "cem_run",  # tests/codesign/test_design_learner.py
        "ranked",  # tests/codesign/test_ranking.py
    }
)


@pytest.hookimpl(tryfirst=True)  # before -m selects by marker
def pytest_collection_modifyitems(config, items):
    for item in items:
        if TRAINING_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.heavy)
