"""Gaits: the final design under the final policy, as a video and as a filmstrip (Fig. 1).

The filmstrip shows the robot at fixed time intervals, overlaid on one picture taken by a fixed
side camera, so that a faster robot appears farther to the right; it works on the incline too.

Drawing is the cost: on 2 cores with Mesa's EGL, a 640x360 video frame takes about 0.05 s, so
the video of a whole 1000-step episode takes about a minute (54 s measured on a busy machine),
while a filmstrip draws only its few frames and takes seconds (:func:`save_filmstrip`).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from functools import partial
from typing import Any

import mujoco
import numpy as np
import torch
from numpy.typing import NDArray

from codesign.checkpoint import load_final_policy
from codesign.envs import TORCH_THREADS, make_env
from codesign.evaluation import EVAL_DETERMINISTIC, policy_actor
from codesign.plots import Note, Picture, missing
from codesign.rundir import GAIT_FILMSTRIP, GAIT_VIDEO, RunDir
from gym_morph.registration import MAX_EPISODE_STEPS

#: Called as ``progress(stage, done, total)`` while rendering: ``stage`` is ``"episode"``
#: (steps run), ``"video"`` or ``"filmstrip"`` (frames drawn). An episode that ends before
#: ``max_steps`` ends with a call whose ``done == total``, the steps it ran.
Progress = Callable[[str, int, int], None]
#: Called as ``tick(done, total)`` after each frame drawn.
Tick = Callable[[int, int], None]


def record_episode(
    run_dir: str,
    max_steps: int = MAX_EPISODE_STEPS,
    seed: int = 0,
    deterministic: bool = EVAL_DETERMINISTIC,
    progress: Progress | None = None,
    torch_threads: int | None = TORCH_THREADS,
) -> dict[str, Any]:
    """Run the run's final design with its final policy; return its states and return.

    The env is made with the run's recorded ``env_kwargs``. ``torch_threads`` sets
    ``torch.set_num_threads`` for this process (None leaves it): the policy's small network
    runs one observation at a time, and on a busy 2-core machine several threads made each
    step 20 times slower than one.

    Returns:
        ``{"env": ..., "states": [(qpos, qvel), ...], "return": ..., "final": {...}}``, the
        states from the reset on (one more than the steps run).

    Raises:
        RunDirError: If ``run_dir`` is not a finished co-design run (the message says why).
    """
    if torch_threads is not None:
        torch.set_num_threads(torch_threads)
    final, design, model, normalizer = load_final_policy(run_dir)
    act = policy_actor(model, deterministic, normalizer)
    env = make_env(final.env_id, design=design, **RunDir(run_dir).env_kwargs())
    u = env.unwrapped
    obs, _ = env.reset(seed=seed)
    states = [(u.data.qpos.copy(), u.data.qvel.copy())]
    total = 0.0
    for step in range(1, max_steps + 1):
        obs, reward, terminated, truncated, _ = env.step(act(obs[None])[0])
        total += reward
        states.append((u.data.qpos.copy(), u.data.qvel.copy()))
        done = terminated or truncated
        if progress is not None:
            progress("episode", step, step if done else max_steps)
        if done:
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


def _frames(env, states, indices, camera, width: int, height: int) -> Iterator[NDArray]:
    """The pictures of ``states[i]`` for ``i`` in ``indices``, drawn one at a time (a whole
    episode's would take gigabytes at once). ``camera`` is one, or a function of the data."""
    u = env.unwrapped
    model, data = u.model, mujoco.MjData(u.model)
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    renderer = mujoco.Renderer(model, height, width)
    # No shadows or floor reflections: on a CPU renderer they made a frame four times dearer
    # (640x360: 0.165 s against 0.039 s on 2 cores) and add nothing to a gait.
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
    renderer.scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
    try:
        for i in indices:
            data.qpos[:], data.qvel[:] = states[i]
            mujoco.mj_forward(model, data)
            renderer.update_scene(data, camera=camera(data) if callable(camera) else camera)
            yield renderer.render().copy()
    finally:
        renderer.close()


def filmstrip(
    env,
    states,
    n_frames: int = 8,
    width: int = 1200,
    height: int = 360,
    tick: Tick | None = None,
) -> NDArray:
    """The states at ``n_frames`` fixed time intervals, overlaid on a fixed side view.

    The frames are spread over the whole of ``states``, first and last included, and the view
    spans the whole distance travelled. ``tick(k, n)`` is called after the k-th of the n frames
    is drawn.
    """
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
    frames = []
    for frame in _frames(env, states, indices, camera, width, height):
        frames.append(frame)
        if tick is not None:
            tick(len(frames), len(indices))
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
    progress: Progress | None = None,
) -> dict[str, Any]:
    """Render a run's final design and policy: an MP4 with a tracking camera and/or a filmstrip.

    With neither ``video`` nor ``filmstrip_path`` it writes both into the run directory
    (``gait.mp4`` and ``gait.png``). The video draws every step: about a minute for a whole
    1000-step episode on 2 cores (see the module docstring).

    Args:
        run_dir: A finished co-design run directory (with its ``checkpoint/``).
        video: The MP4 to write, or None.
        filmstrip_path: The PNG to write, or None.
        n_frames: Frames of the filmstrip.
        max_steps: Steps of the episode at most (a whole episode by default).
        seed: The episode's reset seed.
        width: Width of a video frame in pixels (the filmstrip is twice as wide).
        height: Height of a frame and of the filmstrip.
        progress: Told of the steps run and the frames drawn (see :data:`Progress`).

    Returns:
        ``{"return": ..., "steps": ..., "video": ..., "filmstrip": ...}``: the episode's return
        and steps, and the paths written (None for one not asked for).

    Raises:
        RunDirError: If ``run_dir`` is not a finished co-design run (the message says why).
    """
    import imageio.v2 as imageio  # its writer takes a video frame by frame
    import imageio.v3 as iio

    if video is None and filmstrip_path is None:
        run = RunDir(run_dir)
        video, filmstrip_path = run.file(GAIT_VIDEO), run.file(GAIT_FILMSTRIP)
    episode = record_episode(run_dir, max_steps=max_steps, seed=seed, progress=progress)
    env, states = episode["env"], episode["states"]
    try:
        if video is not None:
            root = env.unwrapped.model.jnt_qposadr[0]
            height_m = env.unwrapped.standing_height

            def follow(data) -> mujoco.MjvCamera:
                x = float(data.qpos[root])
                slope = np.tan(np.radians(env.unwrapped.incline_deg))
                return _free_camera([x, 0.0, 0.6 * height_m + x * slope], 3.0 * height_m + 1.0)

            fps = int(round(1.0 / env.unwrapped.dt))
            frames = _frames(env, states, range(len(states)), follow, width, height)
            writer = imageio.get_writer(video, fps=fps, codec="libx264", macro_block_size=8)
            with contextlib.closing(frames), writer as out:
                for k, frame in enumerate(frames, start=1):
                    out.append_data(frame)  # streamed to the encoder, one frame at a time
                    if progress is not None:
                        progress("video", k, len(states))
        if filmstrip_path is not None:
            image = filmstrip(
                env,
                states,
                n_frames,
                width=2 * width,
                height=height,
                tick=None if progress is None else partial(progress, "filmstrip"),
            )
            iio.imwrite(filmstrip_path, image)
    finally:
        env.close()
    return {
        "return": episode["return"],
        "steps": len(states) - 1,
        "video": video,
        "filmstrip": filmstrip_path,
    }


def save_filmstrip(
    run_dir: str,
    path: str | None = None,
    max_steps: int = MAX_EPISODE_STEPS,
    n_frames: int = 8,
    seed: int = 0,
    width: int = 1280,
    height: int = 360,
) -> str:
    """Write only the filmstrip of a run's gait, quickly (seconds: no video is drawn).

    Args:
        run_dir: A finished co-design run directory.
        path: The PNG to write (default: ``gait.png`` in the run directory).
        max_steps: Steps of the episode at most; the frames are spread over the steps run.
        n_frames: Frames overlaid.
        seed: The episode's reset seed.
        width: Width of the picture in pixels.
        height: Its height.

    Returns:
        The path written.

    Raises:
        RunDirError: If ``run_dir`` is not a finished co-design run (the message says why).
    """
    path = path if path is not None else RunDir(run_dir).file(GAIT_FILMSTRIP)
    render_gait(
        run_dir,
        filmstrip_path=path,
        n_frames=n_frames,
        max_steps=max_steps,
        seed=seed,
        width=width // 2,
        height=height,
    )
    return path


def show_filmstrip(
    run_dir: str, enabled: bool = True, max_steps: int = MAX_EPISODE_STEPS
) -> Picture | Note:
    """For a notebook: the filmstrip of the run's gait, written to ``gait.png`` in the run
    directory (:func:`save_filmstrip`), or a note that says why there is none.

    Args:
        run_dir: A co-design run directory.
        enabled: False renders nothing and says so (a notebook's switch).
        max_steps: Steps of the episode at most.
    """
    if not enabled:
        return Note("Gait not rendered: rendering is turned off.")
    reason = missing(run_dir, "gait")
    if reason is not None:
        return Note(reason)
    return Picture(save_filmstrip(run_dir, max_steps=max_steps))
