"""Pictures of runs: Fig. 3, the final designs, the learning curves."""

import os

import pytest

from baselines import load_runs, plot
from baselines.plots import learning_curve, plot_designs, plot_learning_curves
from codesign.envs import check_design_env
from tests.codesign.toy import ENV_ID as TOY_ID


@pytest.mark.heavy
def test_the_pictures_of_codesign_and_baseline_runs(baseline_runs, toy_codesign_run):
    root, default, rnd = baseline_runs
    runs = load_runs([toy_codesign_run, default, rnd])
    figure = plot(runs, str(root / "fig3.png"))
    assert len(figure.axes) == 2 and os.path.getsize(root / "fig3.png") > 1000
    spaces = {env: check_design_env(env) for env in ("MorphHopper-v1", TOY_ID)}
    figure = plot_designs(runs, spaces, str(root / "designs.png"))
    assert len(figure.axes) == 2  # co-design's env and random search's
    with pytest.raises(ValueError, match="no finished run"):
        plot_designs(runs, spaces, methods=("bayesopt",))
    steps, returns = learning_curve(rnd)  # a sweep's: its best trial's
    assert len(steps) == len(returns) >= 1 and steps[-1] <= 1024
    figure = plot_learning_curves({(TOY_ID, "codesign"): [learning_curve(toy_codesign_run)]})
    assert len(figure.axes) == 1
    with pytest.raises(ValueError, match="no learning curves"):
        plot_learning_curves({})


def test_the_design_trends_average_the_seeds_held_between_records():
    import numpy as np

    from baselines.plots import plot_design_trends
    from tests.codesign.toy import SPACE

    def trend(steps, u):
        u = np.asarray(u, dtype=float)[:, None] * np.ones(SPACE.dim)
        return {"steps": np.array(steps, float), "events": np.array(["update"] * len(steps)),
                "mean": u, "std": np.full_like(u, 0.1)}  # fmt: skip

    # Seed A moves to 0.4 at step 50, seed B to -0.2 at step 80; both end at 100.
    seeds = [trend([0, 50, 100], [0.0, 0.4, 0.4]), trend([0, 80, 100], [0.0, -0.2, -0.2])]
    figure = plot_design_trends({(TOY_ID, "codesign"): seeds}, {TOY_ID: SPACE})
    bold = next(line for line in figure.axes[0].lines if line.get_label().startswith("codesign"))
    x, y = bold.get_data()
    assert x[0] == 0 and x[-1] == 100
    np.testing.assert_allclose(y[x < 50], 0.0)
    np.testing.assert_allclose(y[(x >= 50) & (x < 80)], 0.2)
    np.testing.assert_allclose(y[x >= 80], 0.1)
    with pytest.raises(ValueError, match="no design trends"):
        plot_design_trends({}, {TOY_ID: SPACE})


def test_the_design_trends_title_sits_above_every_panel_of_a_tall_figure():
    import numpy as np

    from baselines.plots import plot_design_trends
    from codesign.envs import check_design_env

    # 25 and 8 parameters: 9 rows of panels
    ant, hopper = check_design_env("MorphAnt-v1"), check_design_env("MorphHopper-v1")

    def trend(space):
        u = np.zeros((2, space.dim))
        return {"steps": np.array([0.0, 100.0]), "events": np.array(["update"] * 2),
                "mean": u, "std": np.full_like(u, 0.1)}  # fmt: skip

    figure = plot_design_trends(
        {
            ("MorphAnt-v1", "codesign"): [trend(ant)],
            ("MorphHopper-v1", "codesign"): [trend(hopper)],
        },
        {"MorphAnt-v1": ant, "MorphHopper-v1": hopper},
    )
    renderer = figure.canvas.get_renderer()
    bottom = figure._suptitle.get_window_extent(renderer).y0
    assert all(ax.title.get_window_extent(renderer).y1 < bottom for ax in figure.axes)
