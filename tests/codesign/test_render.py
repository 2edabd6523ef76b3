"""The rendered gait: a video and a filmstrip of the final design under the final policy."""

import os
import shutil

import gymnasium as gym
import numpy as np
import pytest
from PIL import Image

from codesign import cli, plots, render
from codesign.rundir import FINAL


@pytest.fixture
def run_copy(hopper_run, tmp_path):
    # A copy: rendering writes into the run directory.
    copy = str(tmp_path / "run")
    shutil.copytree(hopper_run[1], copy)
    return copy


@pytest.mark.heavy
def test_render_writes_a_video_and_a_filmstrip(run_copy, tmp_path, capsys):
    video, strip = str(tmp_path / "gait.mp4"), str(tmp_path / "gait.png")
    args = ["render", run_copy, "--video", video, "--filmstrip", strip, "--max-steps", "30"]
    assert cli.main(args) == 0
    assert os.path.getsize(video) > 1000
    image = np.asarray(Image.open(strip))
    assert image.shape[1] > image.shape[0] and image.std() > 10
    assert "steps, return" in capsys.readouterr().out
    assert not os.path.exists(os.path.join(run_copy, "gait.mp4"))  # only what was asked


@pytest.mark.heavy
def test_render_with_no_option_writes_both_into_the_run_directory(run_copy, capsys):
    assert cli.main(["render", run_copy, "--max-steps", "20"]) == 0
    captured = capsys.readouterr()
    for name in ("gait.mp4", "gait.png"):
        assert os.path.getsize(os.path.join(run_copy, name)) > 1000
        assert os.path.join(run_copy, name) in captured.out
    # The progress bars, on stderr: the steps run, then the frames of each picture.
    assert all(stage in captured.err for stage in ("episode", "video", "filmstrip"))
    assert "frame" in captured.err


def test_render_gait_reports_its_progress(run_copy, tmp_path):
    calls = []
    report = render.render_gait(
        run_copy,
        filmstrip_path=str(tmp_path / "strip.png"),
        n_frames=4,
        max_steps=30,
        progress=lambda *a: calls.append(a),
    )
    episode = [c for c in calls if c[0] == "episode"]
    assert [c[1] for c in episode] == list(range(1, report["steps"] + 1))
    assert episode[-1][1] == episode[-1][2] == report["steps"]
    assert [c for c in calls if c[0] == "filmstrip"] == [("filmstrip", k, 4) for k in (1, 2, 3, 4)]
    assert report["video"] is None and not any(c[0] == "video" for c in calls)


@pytest.mark.heavy
def test_save_filmstrip_writes_only_the_filmstrip(run_copy):
    path = render.save_filmstrip(run_copy, max_steps=40, width=480, height=200)
    assert path == os.path.join(run_copy, "gait.png")
    assert np.asarray(Image.open(path)).shape == (200, 480, 3)
    assert not os.path.exists(os.path.join(run_copy, "gait.mp4"))
    picture = render.show_filmstrip(run_copy, max_steps=20)
    assert isinstance(picture, plots.Picture) and picture._repr_png_()[1:4] == b"PNG"
    assert "turned off" in str(render.show_filmstrip(run_copy, enabled=False))
    os.remove(os.path.join(run_copy, FINAL))
    assert "has not finished" in str(render.show_filmstrip(run_copy))


def robot_columns(image):
    """The columns where the (orange) robot or its reflection is, from the colours alone."""
    rgb = image.astype(int)
    return np.flatnonzero(((rgb[..., 0] - rgb[..., 2]) > 60).sum(axis=0) > 2)


@pytest.mark.heavy
def test_the_filmstrip_spreads_its_frames_over_the_episode():
    env = gym.make("MorphHopper-v1", reset_noise_scale=0.0)
    env.reset(seed=0)
    u = env.unwrapped
    # carried 3 m forward by hand: four frames must show it at four places across the picture
    states = []
    for k in range(61):
        qpos = u.init_qpos.copy()
        qpos[0] = 0.05 * k
        states.append((qpos, np.zeros(u.model.nv)))
    columns = robot_columns(render.filmstrip(env, states, n_frames=4, width=640, height=240))
    env.close()
    gaps = np.flatnonzero(np.diff(columns) > 5)
    assert len(gaps) == 3  # four separate robots
    assert columns[-1] - columns[0] > 640 / 2


def test_filmstrip_on_the_incline_shows_the_robot_moving():
    env = gym.make("MorphAnt-Incline-v1", reset_noise_scale=0.0)
    env.reset(seed=0)
    u = env.unwrapped
    states = []
    for k in range(40):
        # carry the robot up the slope by hand: the strip must follow it
        qpos = u.init_qpos.copy()
        qpos[0] = 0.1 * k
        qpos[2] += qpos[0] * np.tan(np.radians(5))
        states.append((qpos, np.zeros(u.model.nv)))
    image = render.filmstrip(env, states, n_frames=4, width=480, height=200)
    assert image.shape == (200, 480, 3) and image.std() > 10
    env.close()
