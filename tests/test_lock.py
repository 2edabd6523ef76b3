"""The lock (``make lock``: requirements/base.txt and dev.txt) satisfies setup.py's ranges, the
demo's lock is the tests' lock cut down, the reproduction records hold for its versions, and
the open pre-registered study's frozen lock is the lock."""

import ast
import json
import os

from packaging.requirements import Requirement
from packaging.utils import canonicalize_name
from packaging.version import Version

from codesign.config import lock_versions, versions_differ

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def _setup_requirements() -> tuple[list[Requirement], dict[str, list[Requirement]]]:
    """install_requires and extras_require, read from setup.py's source (not run)."""
    with open(os.path.join(ROOT, "setup.py")) as f:
        tree = ast.parse(f.read())
    call = next(
        n for n in ast.walk(tree)
        if isinstance(n, ast.Call) and getattr(n.func, "id", None) == "setup"
    )  # fmt: skip
    keywords = {k.arg: k.value for k in call.keywords}
    install = [Requirement(r) for r in ast.literal_eval(keywords["install_requires"])]
    extras = {
        name: [Requirement(r) for r in reqs]
        for name, reqs in ast.literal_eval(keywords["extras_require"]).items()
    }
    return install, extras


def _pins(name: str) -> dict[str, str]:
    pins = lock_versions.__wrapped__(os.path.join(ROOT, "requirements", name))
    assert pins, f"requirements/{name} holds no pins: run `make lock`"
    return {canonicalize_name(k): v for k, v in pins.items()}


def _check(requirements: list[Requirement], pins: dict[str, str], lock: str) -> None:
    for req in requirements:
        name = canonicalize_name(req.name)
        assert name in pins, f"{req} is not in requirements/{lock}: run `make lock`"
        version = Version(pins[name])
        assert req.specifier.contains(version, prereleases=True), (
            f"requirements/{lock} pins {req.name}=={version}, outside setup.py's {req}: "
            "run `make lock`"
        )


def test_the_locks_satisfy_setup_py_s_ranges():
    install, extras = _setup_requirements()
    base, dev = _pins("base.txt"), _pins("dev.txt")
    _check(install, base, "base.txt")
    _check(install + extras["dev"], dev, "dev.txt")
    # The demo's lock is the tests' lock cut down: the same version of every package it has.
    assert {k: dev.get(k) for k in base} == base
    assert len(base) < len(dev)
    # torch is the CPU build (requirements/constraints.txt), and pulls no CUDA packages.
    assert dev["torch"].endswith("+cpu") and not any(k.startswith("nvidia") for k in dev)


def test_the_reproduction_records_hold_for_the_lock_s_versions():
    with open(os.path.join(ROOT, "tests", "data", "reproduction.json")) as f:
        environment = json.load(f)["environment"]
    dev = _pins("dev.txt")
    for package, version in environment.items():
        if package in ("python", "machine"):
            continue
        assert dev[canonicalize_name(package)] == version, (
            f"tests/data/reproduction.json was written with {package} {version}, the lock pins "
            f"{dev[canonicalize_name(package)]}: write it again at the lock's versions "
            "(python -m tests.reproduction --write)"
        )


def test_a_record_s_versions_are_compared_with_the_lock():
    lock = {"mujoco": "4.2.0", "torch": "2.13.0+cpu", "stable-baselines3": "2.9.2"}
    recorded = {"mujoco": "4.1.0", "torch": "2.13.0+cpu", "stable_baselines3": "2.9.2",
                "gym_morph": "0.1.0", "python": "3.11.7"}  # fmt: skip
    assert versions_differ(recorded, lock) == {"mujoco": ("4.1.0", "4.2.0")}
    assert versions_differ({"mujoco": "4.2.0"}, lock) == {}
    assert versions_differ(None, lock) is None and versions_differ(recorded, {}) is None


def test_the_lock_is_the_one_the_open_pre_registered_study_froze():
    # results/benchmark runs over several sessions and machines, each installing from the lock:
    # a new version of any package a run imports would make its later runs another study than
    # its earlier ones. Move the lock (`make lock UPGRADE=1`) only once that study has ended (its
    # README says so), and this test with it.
    with open(os.path.join(ROOT, "results", "benchmark", "versions.json")) as f:
        frozen = {canonicalize_name(k): v for k, v in json.load(f).items()}
    moved = {
        name: (frozen.get(name), pinned)
        for name, pinned in _pins("base.txt").items()
        if frozen.get(name) != pinned
    }  # fmt: skip
    moved.update({name: (v, None) for name, v in frozen.items() if name not in _pins("base.txt")})
    assert not moved, f"the lock moved from results/benchmark/versions.json: {moved}"
