"""Fixtures shared across test modules: one tiny co-design run of the Hopper, made once; the
helper that makes a training fixture's run once for the whole session, across xdist's workers;
and the rule that a test using a fixture that trains is heavy (`make check` leaves it out)."""

import json
import os
import shutil

import pytest
from filelock import FileLock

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
def made_once(tmp_path_factory):
    """``made_once(name, make)``: the folder that ``make(folder)`` fills, and what ``make``
    returned (JSON), made once for the whole session however many workers ask for it.

    A session- or module-scoped fixture is made once per pytest-xdist worker that runs one of
    its tests: on three workers a 25-s training fixture ran three times. Here the first worker
    to ask makes it, in the folder all of this session's workers share, while any other waits
    on its lock; the rest read it. The folder is shared, so its tests must not change what is
    in it (copy it first, as ``shutil.copytree`` does in the tests that damage a run). A
    ``make`` that fails leaves nothing behind, and the next worker to ask tries again.
    """
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # pytest-N/, which holds every worker's own basetemp
    root = root / "made-once"
    root.mkdir(parents=True, exist_ok=True)

    def get(name, make):
        out, done = root / name, root / f"{name}.json"
        with FileLock(str(root / f"{name}.lock")):
            if not done.exists():
                shutil.rmtree(out, ignore_errors=True)  # a failed attempt's
                value = make(str(out))
                done.write_text(json.dumps({"value": value}), encoding="utf-8")
        return str(out), json.loads(done.read_text(encoding="utf-8"))["value"]

    return get


@pytest.fixture(scope="session")
def hopper_run(made_once):
    """``(exit code, run directory)`` of a 5120-step ``codesign train`` of MorphHopper-v1."""

    def make(out):
        args = ["train", "MorphHopper-v1", "--timesteps", "5120", "--seed", "0", "--out", out]
        return cli.main(args + HOPPER_FLAGS)

    out, code = made_once("hopper", make)
    return code, out


#: The fixtures that train a run (a few seconds to tens of seconds each, once per module or
#: session): a test that uses one trains, so it is ``heavy`` wherever it is and whatever it
#: checks. Add a new training fixture's name here.
TRAINING_FIXTURES = frozenset(
    {
        "hopper_run",  # tests/conftest.py
        "toy_run",  # tests/codesign: test_callback, test_episodes, test_reevaluation; baselines
        "batch_run",  # tests/codesign/test_callback.py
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
