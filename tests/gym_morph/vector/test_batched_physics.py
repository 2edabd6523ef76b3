"""The mujoco.batch physics back end (the Hopper's and the Walker's): its threads end too."""

import os

import numpy as np

from gym_morph.vector.sb3 import MorphVecEnv


def native_threads():
    return len(os.listdir("/proc/self/task"))


def test_close_releases_the_batchs_native_threads():
    before = native_threads()
    venv = MorphVecEnv("MorphWalker-v1", 4, n_threads=3)  # the Walker runs on mujoco.batch
    venv.reset()
    venv.step(np.zeros((4, 6), np.float32))
    assert native_threads() >= before + 2  # the caller and two more
    venv.close()
    assert native_threads() == before
