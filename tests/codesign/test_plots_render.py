"""Plots from a run directory alone, and the rendered gait."""

import os

import numpy as np
import pytest
from PIL import Image

from codesign import cli, plots


def test_plots_draw_from_the_run_directory(hopper_run, tmp_path):
    _, out = hopper_run
    for name, draw in (
        ("hist", plots.plot_reward_histograms),
        ("design", plots.plot_design_evolution),
        ("curve", plots.plot_learning_curve),
    ):
        path = str(tmp_path / f"{name}.png")
        fig = draw(out, path)
        assert fig.axes and os.path.getsize(path) > 2000
    fig = plots.plot_design_evolution(out, names=["leg_length", "foot_radius"])
    assert len([a for a in fig.axes if a.get_visible()]) == 2
    with pytest.raises(ValueError, match="valid names"):
        plots.plot_design_evolution(out, names=["tail_length"])
    with pytest.raises(ValueError, match="no histograms.jsonl"):
        plots.plot_reward_histograms(str(tmp_path))


def test_render_writes_a_video_and_a_filmstrip(hopper_run, tmp_path, capsys):
    _, out = hopper_run
    video, strip = str(tmp_path / "gait.mp4"), str(tmp_path / "gait.png")
    assert (
        cli.main(["render", out, "--video", video, "--filmstrip", strip, "--max-steps", "60"]) == 0
    )
    assert os.path.getsize(video) > 1000
    image = np.asarray(Image.open(strip))
    assert image.shape[1] > image.shape[0] and image.std() > 10
    assert "steps, return" in capsys.readouterr().out
    assert cli.main(["render", out]) == 2  # nothing asked


def test_filmstrip_on_the_incline_shows_the_robot_moving():
    import gymnasium as gym

    from codesign.render import filmstrip

    env = gym.make("MorphAnt-Incline-v0", reset_noise_scale=0.0)
    env.reset(seed=0)
    u = env.unwrapped
    states = []
    for k in range(40):
        # carry the robot up the slope by hand: the strip must follow it
        qpos = u.init_qpos.copy()
        qpos[0] = 0.1 * k
        qpos[2] += qpos[0] * np.tan(np.radians(5))
        states.append((qpos, np.zeros(u.model.nv)))
    image = filmstrip(env, states, n_frames=4, width=480, height=200)
    assert image.shape == (200, 480, 3) and image.std() > 10
    env.close()
