"""Comparing runs: the table of co-design and baseline runs, and the per-method statistics of
``baselines compare``, which are the study report's."""

import os
import shutil

import numpy as np
import pytest
from scipy import stats as scipy_stats

from baselines import cli, load_runs, markdown_table, stats
from baselines.compare import every_pair, p_value, statistics
from baselines.report import COMPARISONS
from codesign.record import RunResult
from codesign.rundir import RunDir
from tests.baselines.study_fns import VALUES


@pytest.mark.heavy
def test_compare_reads_codesign_and_baseline_runs(baseline_runs, toy_codesign_run, capsys):
    root, default, rnd = baseline_runs
    co = toy_codesign_run
    runs = load_runs([co, default, rnd])
    table = markdown_table(runs)
    assert table.count("\n") == 4  # header, rule and three rows
    assert "| codesign | 0 |" in table and "| random | 0 |" in table
    assert cli.main(["compare", co, default, rnd, "--plot", str(root / "again.png")]) == 0
    assert "| default |" in capsys.readouterr().out
    assert os.path.getsize(root / "again.png") > 1000
    assert cli.main(["compare", str(root)]) == 2
    assert "no final.json" in capsys.readouterr().err


def constructed(root, env="Env-v0"):
    """Finished runs whose final returns are :data:`VALUES` (codesign, default, random)."""
    dirs = []
    for method in ("codesign", "default", "random"):
        for seed, value in enumerate(VALUES[method]):
            out = os.path.join(root, f"{method}{seed}")
            RunDir(out).write_final(
                RunResult(
                    env_id=env, method=method, seed=seed, design={"a": 0.5}, return_mean=value,
                    return_std=1.0, eval_episodes=10, timesteps_train=1000, timesteps_eval=10,
                    wall_time_s=5.0, stochastic_return_mean=value - 1.0,
                )
            )  # fmt: skip
            dirs.append(out)
    return dirs


def test_compare_prints_each_method_s_mean_and_the_tests_between_methods(tmp_path, capsys):
    dirs = constructed(tmp_path)
    assert cli.main(["compare", *dirs]) == 0
    out = capsys.readouterr().out
    for method in ("codesign", "default", "random"):
        x = np.array(VALUES[method])
        ci = scipy_stats.bootstrap(
            (x,), np.mean, n_resamples=stats.BOOTSTRAP_RESAMPLES, method="percentile",
            rng=np.random.default_rng(stats.BOOTSTRAP_SEED),
        ).confidence_interval  # fmt: skip
        seeds = ", ".join(map(str, range(len(x))))
        row = f"| Env-v0 | {method} | {len(x)} ({seeds}) | {x.mean():,.1f} [{ci.low:,.1f}, "
        assert row + f"{ci.high:,.1f}] | {x.mean() - 1:,.1f} |" in out, out
    # Each method against each later one, one-sided, Holm-corrected over the three.
    pairs = [("codesign", "default"), ("codesign", "random"), ("default", "random")]
    welch = [
        scipy_stats.ttest_ind(VALUES[a], VALUES[b], equal_var=False, alternative="greater").pvalue
        for a, b in pairs
    ]
    holm = stats.holm(welch)
    assert "Holm-corrected over the 3 comparison(s) of these runs" in out
    for (a, b), p, q in zip(pairs, welch, holm):
        line = next(line for line in out.splitlines() if line.startswith(f"| Env-v0 | {a} | {b} |"))
        assert f"| {p_value(p)} | {p_value(q)} |" in line, line
    assert every_pair(["random", "codesign", "default"]) == pairs
    # One method alone: its row, and no test.
    assert cli.main(["compare", *dirs[:5]]) == 0
    assert "No comparison" in capsys.readouterr().out


def test_compare_and_the_study_report_share_their_numbers(tmp_path):
    runs = load_runs(constructed(tmp_path))
    numbers = statistics(runs, COMPARISONS, ["Env-v0"])
    # The study's pairs present here, in the study's order; Holm over those two.
    assert [(c["method"], c["against"]) for c in numbers["comparisons"]] == [
        ("codesign", "default"),
        ("codesign", "random"),
    ]
    direct = stats.compare(VALUES["codesign"], VALUES["random"])
    assert numbers["comparisons"][1]["result"] == direct
    assert numbers["comparisons"][1]["welch_p_holm"] == pytest.approx(
        stats.holm([numbers["comparisons"][0]["result"].welch_p, direct.welch_p])[1]
    )
    assert [r["method"] for r in numbers["methods"]] == ["codesign", "default", "random"]


def test_runs_of_gym_morph_0_1_0_still_compare(tmp_path, capsys):
    legacy = os.path.join(os.path.dirname(__file__), "..", "data", "run_v0_1_0")
    shutil.copytree(legacy, tmp_path / "v0_1_0")
    run, sweep = (str(tmp_path / "v0_1_0" / name) for name in ("codesign_run", "default_sweep"))
    assert cli.main(["compare", run, sweep]) == 0
    table = capsys.readouterr().out
    assert "| codesign |" in table and "| default |" in table
