"""Shared test setup: headless rendering and small helpers."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
