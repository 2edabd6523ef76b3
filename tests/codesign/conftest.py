"""Fixtures of the codesign tests: the run directories of gym-morph 0.1.0."""

import os
import shutil

import pytest

LEGACY = os.path.join(os.path.dirname(__file__), "..", "data", "run_v0_1_0")


@pytest.fixture
def legacy(tmp_path):
    """A copy of the run and sweep directories written by gym-morph 0.1.0."""
    copy = tmp_path / "v0_1_0"
    shutil.copytree(LEGACY, copy)
    return str(copy / "codesign_run"), str(copy / "default_sweep")
