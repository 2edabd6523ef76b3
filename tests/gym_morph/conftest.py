"""Test setup of the Morph envs."""

import pytest


@pytest.fixture
def mujoco_log_in_tmp(tmp_path, monkeypatch):
    """Run the test in a temporary directory, the one MuJoCo writes ``MUJOCO_LOG.TXT`` into.

    MuJoCo logs its warnings (an unstable simulation, say) to ``MUJOCO_LOG.TXT`` in the current
    directory; a test that causes one on purpose would leave that file in the repository.
    """
    monkeypatch.chdir(tmp_path)
    return tmp_path
