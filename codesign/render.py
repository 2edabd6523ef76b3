"""Gaits: the final design under the final policy, as a video and as a filmstrip (Fig. 1).

The filmstrip shows the robot at fixed time intervals, overlaid on one picture taken by a fixed
side camera, so that a faster robot appears farther to the right; it works on the incline too.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from codesign.envs import make_env
from codesign.evaluation import EVAL_DETERMINISTIC, load_final_policy, policy_actor
from codesign.rundir import RunDir
from gym_morph.registration import MAX_EPISODE_STEPS


def record_episode(
    run_dir: str,
    max_steps: int = MAX_EPISODE_STEPS,
    seed: int = 0,
    deterministic: bool = EVAL_DETERMINISTIC,
) -> dict[str, Any]:
    """Run the run's final design with its final policy; return its states and return.

    The env is made with the run's recorded ``env_kwargs``.

    Raises:
        RunDirError: If ``run_dir`` is not a finished co-design run (the message says why).
    """
    final, design, model, normalizer = load_final_policy(run_dir)
    act = policy_actor(model, deterministic, normalizer)
    env = make_env(final.env_id, design=design, **RunDir(run_dir).env_kwargs())
    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    states = [(u.data.qpos.copy(), u.data.qvel.copy())]
    total = 0.0
    for _ in range(max_steps):
        obs, reward, terminated, truncated, _ = env.step(act(obs[None])[0])
        total += reward
        states.append((u.data.qpos.copy(), u.data.qvel.copy()))
        if terminated or truncated:
            break
    return {"env": env, "states": states, "return": total, "final": final.to_dict()}


def _free_camera(lookat, distance: float) -> mujoco.MjvCamera:
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.lookat[:] = lookat
    cam.distance = distance
    cam.azimuth = 90.0  # from -y, looking along +y: +x runs to the right of the picture
    cam.elevation = -8.0
    return cam


def _render_states(env, states, indices, camera, width: int, height: int) -> list[NDArray]:
    u = env.unwrapped
    model, data = u.model, mujoco.MjData(u.model)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    renderer = mujoco.Renderer(model, height, width)
    frames = []
    try:
        for i in indices:
            data.qpos[:], data.qvel[:] = states[i]
            mujoco.mj_forward(model, data)
            if callable(camera):
                renderer.update_scene(data, camera=camera(data))
            else:
                renderer.update_scene(data, camera=camera)
            frames.append(renderer.render().copy())
    finally:
        renderer.close()
    return frames


def filmstrip(env, states, n_frames: int = 8, width: int = 1200, height: int = 360) -> NDArray:
    """The states at ``n_frames`` fixed time intervals, overlaid on a fixed side view."""
    root = env.unwrapped.model.jnt_qposadr[0]
    xs = np.array([q[root] for q, _ in states])
    x0, x1 = float(xs.min()), float(xs.max())
    span = max(x1 - x0, 1.5)
    height_m = env.unwrapped.standing_height
    slope = np.tan(np.radians(env.unwrapped.incline_deg))
    xm = 0.5 * (x0 + x1)
    lookat = [xm, 0.0, 0.5 * height_m + xm * slope]
    # Far enough that the whole run fits across and the robot's height fits up and down.
    tan = np.tan(np.radians(env.unwrapped.model.vis.global_.fovy / 2))
    distance = max(1.15 * span / (2 * tan * width / height), 2.0 * height_m / (2 * tan))
    camera = _free_camera(lookat, distance=distance)
    indices = np.unique(np.linspace(0, len(states) - 1, n_frames).round().astype(int))
    frames = _render_states(env, states, indices, camera, width, height)
    stack = np.stack(frames).astype(np.int16)
    # The robot moves, the scene does not: the per-pixel median of the frames is the empty
    # scene, and each frame's robot is where it differs from it.
    background = np.median(stack, axis=0)
    out = background.copy()
    for frame in stack:
        mask = np.abs(frame - background).sum(axis=-1) > 40
        out[mask] = frame[mask]
    return out.astype(np.uint8)


def render_gait(
    run_dir: str,
    video: str | None = None,
    filmstrip_path: str | None = None,
    n_frames: int = 8,
    max_steps: int = MAX_EPISODE_STEPS,
    seed: int = 0,
    width: int = 640,
    height: int = 360,
) -> dict[str, Any]:
    """Render a run's final design and policy: an MP4 with a tracking camera and/or a filmstrip.

    Returns ``{"return": ..., "steps": ..., "video": ..., "filmstrip": ...}``.
    """
    import imageio.v3 as iio

    if video is None and filmstrip_path is None:
        raise ValueError("nothing to render: give a video path, a filmstrip path, or both")
    episode = record_episode(run_dir, max_steps=max_steps, seed=seed)
    env, states = episode["env"], episode["states"]
    try:
        if video is not None:
            root = env.unwrapped.model.jnt_qposadr[0]
            height_m = env.unwrapped.standing_height

            def follow(data) -> mujoco.MjvCamera:
                x = float(data.qpos[root])
                slope = np.tan(np.radians(env.unwrapped.incline_deg))
                return _free_camera([x, 0.0, 0.6 * height_m + x * slope], 3.0 * height_m + 1.0)

            frames = _render_states(env, states, range(len(states)), follow, width, height)
            fps = int(round(1.0 / env.unwrapped.dt))
            iio.imwrite(video, np.stack(frames), fps=fps, codec="libx264", macro_block_size=8)
        if filmstrip_path is not None:
            iio.imwrite(
                filmstrip_path, filmstrip(env, states, n_frames, width=2 * width, height=height)
            )
    finally:
        env.close()
    return {
        "return": episode["return"],
        "steps": len(states) - 1,
        "video": video,
        "filmstrip": filmstrip_path,
    }
