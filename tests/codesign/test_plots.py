"""Plots from a run directory alone, and what the notebook says a run holds and lacks."""

import os
import shutil

import numpy as np
import pytest

import codesign
from codesign import plots
from codesign.rundir import DESIGN_HISTORY, EPISODES, FINAL, HISTOGRAMS, RunDirError
from tests.codesign.toy import ENV_ID

LEGACY_RUN = os.path.join(os.path.dirname(__file__), "..", "data", "run_v0_1_0", "codesign_run")


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """A toy run at the default preset, but for its sizes: no evaluation histograms."""
    out = str(tmp_path_factory.mktemp("plots") / "run")
    codesign.train(ENV_ID, 8192, seed=0, out=out, n_envs=4, n_steps=64, batch_size=128,
                   n_epochs=2, eval_episodes=2, stochastic_eval_episodes=2)  # fmt: skip
    return out


@pytest.mark.heavy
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
    with pytest.raises(RunDirError, match="no histograms.jsonl and no episodes.csv"):
        plots.plot_reward_histograms(str(tmp_path))


def test_evaluation_histograms_come_first_and_training_episodes_are_there_too(hopper_run):
    _, out = hopper_run
    assert plots.histogram_source(out) == plots.EVALUATION
    title = plots.plot_reward_histograms(out).axes[0].get_title()
    assert "drawn from the distribution" in title and "deterministic actions" in title
    title = plots.plot_reward_histograms(out, source=plots.TRAINING).axes[0].get_title()
    assert "training episodes (sampled actions)" in title


@pytest.mark.heavy
def test_without_histograms_the_training_episodes_are_drawn_and_labelled(default_run, tmp_path):
    assert not os.path.exists(os.path.join(default_run, HISTOGRAMS))
    assert plots.histogram_source(default_run) == plots.TRAINING
    path = str(tmp_path / "hist.png")
    ax = plots.plot_reward_histograms(default_run, path).axes[0]
    assert os.path.getsize(path) > 2000
    assert "training episodes (sampled actions)" in ax.get_title()
    # Each column is the histogram of the episodes that ended in it: fractions summing to 1.
    density = ax.images[0].get_array()
    sums = density.sum(axis=0)
    assert np.allclose(sums[~np.ma.getmaskarray(sums)], 1.0) and sums.count() > 10
    with pytest.raises(RunDirError, match="no histograms.jsonl records"):
        plots.plot_reward_histograms(default_run, source=plots.EVALUATION)


@pytest.mark.heavy
def test_design_evolution_is_written_into_the_run_directory(default_run, tmp_path):
    path = plots.design_evolution(default_run)
    assert path == os.path.join(default_run, "design_evolution.png")
    assert os.path.getsize(path) > 2000
    other = str(tmp_path / "d.png")
    assert plots.design_evolution(default_run, other) == other and os.path.exists(other)


def test_describe_says_what_a_run_holds(default_run, hopper_run):
    text = str(plots.describe(default_run))
    assert "training episodes of `episodes.csv`" in text and "histogram_every` is 0" in text
    assert "Final design: return" in text and "- Gait: the final design" in text
    assert "evaluation samples of 2 designs" in str(plots.describe(hopper_run[1]))
    legacy = str(plots.describe(LEGACY_RUN))
    assert "evaluation samples of 3 designs" in legacy and "Gait: the final design" in legacy
    assert plots.Note("*x*")._repr_markdown_() == "*x*"


def test_a_run_that_lacks_a_figure_gets_a_note_instead(default_run, tmp_path):
    run = str(tmp_path / "run")
    shutil.copytree(default_run, run)
    for name in (EPISODES, DESIGN_HISTORY, FINAL):
        os.remove(os.path.join(run, name))
    assert plots.missing(run, "learning_curve") is None
    hist, design = plots.show(run, "reward_histograms"), plots.show(run, "design_evolution")
    assert isinstance(hist, plots.Note) and "No reward histograms" in str(hist)
    assert isinstance(design, plots.Note) and "no `design_history.jsonl`" in str(design)
    assert plots.show(run, "learning_curve").axes  # progress.csv is still there
    text = str(plots.describe(run))
    assert "Not finished" in text and "No reward histograms" in text
    assert "No gait: the run has not finished" in text
    with pytest.raises(ValueError, match="unknown figure"):
        plots.show(run, "gait")
