"""The thread-pool physics back end (the Ant's): its threads end with the vector env."""

import threading

import numpy as np
import pytest

from gym_morph.vector.sb3 import MorphVecEnv


def pool_threads():
    return {t for t in threading.enumerate() if t.name.startswith("MorphVecEnv")}


def test_close_releases_the_threads():
    before = pool_threads()  # of other vector envs, if any are left
    venv = MorphVecEnv("MorphAnt-v1", 4, n_threads=3)
    venv.reset()
    for _ in range(5):
        venv.step(np.zeros((4, 8), np.float32))
    threads = pool_threads() - before
    # The caller steps too; the pool starts a second thread only when its first is still busy
    # at the next request (on a busy machine it may not be).
    assert 1 <= len(threads) <= 2
    venv.close()
    assert not any(t.is_alive() for t in threads)
    venv.close()  # again: nothing to do
    with pytest.raises(RuntimeError, match="closed"):
        venv.step(np.zeros((4, 8), np.float32))
