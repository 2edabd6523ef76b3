"""A study's report: scipy's statistics, damaged runs, the settings of every method, and the
committed study's report made again with the same numbers."""

import json
import os
import shutil

import numpy as np
import pytest
from scipy import stats as scipy_stats

from baselines import cli, stats
from baselines.executors import SerialExecutor
from baselines.report import load_results, statistics, write_report
from baselines.study import run_study
from baselines.studyexport import export
from codesign.presets import get_preset, resolve_settings
from codesign.rundir import RunDirError
from tests.baselines import study_fns
from tests.baselines.study_fns import write
from tests.codesign.toy import ENV_ID as TOY_ID

CONSTRUCTED = f"""\
envs = ["{TOY_ID}"]
timesteps = 8192
[overrides]
n_envs = 4
n_steps = 64
batch_size = 128
[methods.codesign]
seeds = [0, 1, 2, 3, 4]
[methods.retrain]
seeds = [0, 1, 2, 3, 4]
[methods.default]
seeds = [0, 1, 2, 3, 4]
[methods.random]
seeds = [0, 1, 2]
trial_fraction = 0.5
[methods.bayesopt]
seeds = [0, 1, 2]
trial_fraction = 0.5
"""


def holm_by_hand(ps):
    order = np.argsort(ps)
    adjusted, running = np.empty(len(ps)), 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(ps) - rank) * ps[i]))
        adjusted[i] = running
    return adjusted


def test_the_report_s_statistics_are_scipy_s_on_constructed_numbers(tmp_path, capsys):
    spec = write(tmp_path / "spec.toml", CONSTRUCTED)
    out = str(tmp_path / "study")
    run_study(spec, out, SerialExecutor(), study_fns.constructed_run)
    assert cli.main(["study", "report", out]) == 0
    summary = (tmp_path / "study" / "summary.md").read_text()
    numbers = statistics(load_results(out))
    values = study_fns.VALUES
    rows = {row["method"]: row for row in numbers["methods"]}
    for method, row in rows.items():
        x = np.array(values[method])
        expected = scipy_stats.bootstrap(
            (x,), np.mean, n_resamples=stats.BOOTSTRAP_RESAMPLES, method="percentile",
            rng=np.random.default_rng(stats.BOOTSTRAP_SEED),
        ).confidence_interval  # fmt: skip
        m = row["mean"]
        assert m.mean == pytest.approx(x.mean()) and m.low < m.mean < m.high
        assert (m.low, m.high) == pytest.approx((expected.low, expected.high))
        assert row["stochastic_mean"] == pytest.approx(x.mean() - 10.0)
        assert row["timesteps_eval"] == pytest.approx(1000 + np.mean(range(len(x))))
        assert f"{m.mean:,.1f} [{m.low:,.1f}, {m.high:,.1f}]" in summary
    pairs = [(c["method"], c["against"]) for c in numbers["comparisons"]]
    assert pairs == [("codesign", m) for m in ("retrain", "default", "random", "bayesopt")] + [
        ("retrain", "default")
    ]
    welch, mwu = [], []
    for c in numbers["comparisons"]:
        a, b = values[c["method"]], values[c["against"]]
        w = scipy_stats.ttest_ind(a, b, equal_var=False, alternative="greater")
        u = scipy_stats.mannwhitneyu(a, b, alternative="greater")
        r = c["result"]
        assert r.difference == pytest.approx(np.mean(a) - np.mean(b))
        assert r.welch_t == pytest.approx(w.statistic) and r.welch_p == pytest.approx(w.pvalue)
        assert r.mwu_u == pytest.approx(u.statistic) and r.mwu_p == pytest.approx(u.pvalue)
        assert r.low < r.difference < r.high
        welch.append(w.pvalue)
        mwu.append(u.pvalue)
    assert [c["welch_p_holm"] for c in numbers["comparisons"]] == pytest.approx(holm_by_hand(welch))
    assert [c["mwu_p_holm"] for c in numbers["comparisons"]] == pytest.approx(holm_by_hand(mwu))
    for c in numbers["comparisons"]:
        assert f"{c['welch_p_holm']:.3f}" in summary and f"{c['mwu_p_holm']:.3f}" in summary
    # co-design's 5 seeds are clearly above the searches', not above the default body's
    readings = summary.split("## What the numbers show")[1].split("##")[0]
    lines = {line.split(": ")[0].split(", ")[1]: line for line in readings.split("\n- ")[1:]}
    assert "codesign is ahead, but not significantly" in lines["codesign against default"]
    # Welch's test separates co-design from the searches; with 5 and 3 seeds the rank test
    # cannot (its smallest p-value, 1/56, times Holm's 5 is above 0.05), and the report says so.
    assert "in Welch's test only" in lines["codesign against random"]
    assert "the smallest that 5 and 3 seeds allow" in lines["codesign against random"]
    assert "no evidence that retrain is better" in lines["retrain against default"]
    assert os.path.exists(tmp_path / "study" / "designs.png")
    assert not os.path.exists(tmp_path / "study" / "learning_curves.png")  # no progress kept


def test_a_study_dir_that_is_not_one_is_refused(tmp_path, capsys):
    assert cli.main(["study", "report", str(tmp_path)]) == 2
    assert "not a study directory: no study.json" in capsys.readouterr().err


def constructed_study(tmp_path):
    spec = write(tmp_path / "spec.toml", CONSTRUCTED)
    out = str(tmp_path / "study")
    run_study(spec, out, SerialExecutor(), study_fns.constructed_run)
    return out


def test_a_damaged_run_is_named_left_out_and_the_command_fails(tmp_path, capsys):
    out = constructed_study(tmp_path)
    damaged = study_fns.name("codesign", 2)
    final = os.path.join(out, damaged, "final.json")
    text = open(final).read()
    with open(final, "w") as f:
        f.write(text[: len(text) // 2])  # cut short, as a crash or a full disk would
    written = write_report(out)
    assert list(written.damaged) == [damaged] and "not valid JSON" in written.damaged[damaged]
    summary = open(written.path).read()
    assert "## Damaged runs" in summary and f"- `{damaged}`: {final} is damaged" in summary
    assert f"| {damaged} | damaged: final.json is damaged |" in summary
    # The rest is reported: co-design over its four readable seeds.
    rest = [v for s, v in enumerate(study_fns.VALUES["codesign"]) if s != 2]
    row = next(r for r in statistics(load_results(out))["methods"] if r["method"] == "codesign")
    assert row["seeds"] == [0, 1, 3, 4] and row["mean"].mean == pytest.approx(np.mean(rest))
    assert f"| codesign | 4 (0, 1, 3, 4) | {np.mean(rest):,.1f} [" in summary
    # The command says which run and how to fix it, exits non-zero, and exports nothing.
    assert cli.main(["study", "report", out, "--export", str(tmp_path / "kept")]) == 1
    captured = capsys.readouterr()
    assert f"report: {written.path}" in captured.out
    assert f"{damaged}: {final} is damaged" in captured.err
    assert f"baselines study run {os.path.join(out, 'spec.toml')} --out {out}" in captured.err
    assert "Nothing was exported" in captured.err and not (tmp_path / "kept").exists()
    with pytest.raises(RunDirError, match="damaged runs"):
        export(out, str(tmp_path / "kept"))
    # Re-made (here: the run again), the report is whole and the command succeeds.
    os.remove(final)
    run_study(os.path.join(out, "spec.toml"), out, SerialExecutor(), study_fns.constructed_run)
    assert cli.main(["study", "report", out]) == 0
    assert "Damaged" not in open(written.path).read()


def test_the_report_states_the_settings_every_method_ran_with(tmp_path):
    out = constructed_study(tmp_path)
    # The runs' records: co-design ran at a former default (travel 1), the baselines did too
    # (a design-learning value, which does not apply to them).
    former = resolve_settings("default", n_envs=4, n_steps=64, batch_size=128).to_dict()
    former["design_optim"]["travel"] = 1.0
    for r in load_results(out).runs:
        retired = {"retired_field": 3} if r.method == "bayesopt" else {}  # a field since removed
        with open(os.path.join(r.out, "config.json"), "w") as f:
            json.dump({"preset": {**former, **retired}}, f)
    summary = open(write_report(out).path).read()
    settings = summary.split("## Settings")[1].split("## Figures")[0]
    today = get_preset("default")
    changed = (
        f"`n_envs` = 4 (today: {today.n_envs}); `n_steps` = 64 (today: {today.n_steps}); "
        f"`batch_size` = 128 (today: {today.batch_size})"
    )
    lines = {line.split(" | ")[1]: line for line in settings.splitlines() if line.startswith("| ")}
    assert lines["codesign"].endswith(
        f"| `default` | {changed}; `design_optim.travel` = 1.0 (today: "
        f"{today.design_optim.travel}) |"
    )
    for method in ("retrain", "default", "random"):
        assert lines[method].endswith(f"| `default` | {changed} |"), lines[method]
    assert lines["bayesopt"].endswith(f'{changed}; `retired_field` = 3 (today: "not a setting") |')
    assert "Design learning of codesign on " in settings and '"travel": 1.0' in settings
    assert "`schedule` = {" in settings and "`design_batch` = 64" in settings
    # Without records, the report says so.
    for r in load_results(out).runs:
        os.remove(os.path.join(r.out, "config.json"))
    assert "No finished run records its settings." in open(write_report(out).path).read()


COMMITTED = os.path.join(os.path.dirname(__file__), "..", "..", "results", "hopper-1m")


def test_the_committed_study_s_report_is_made_again_with_its_numbers(tmp_path):
    copy = tmp_path / "hopper-1m"
    shutil.copytree(COMMITTED, copy)
    before = (copy / "summary.md").read_text()
    written = write_report(str(copy))
    after = open(written.path).read()
    assert not written.damaged

    def section(text, title):
        return text.split(f"## {title}")[1].split("\n## ")[0]

    for title in ("Final return per method", "Comparisons", "What the numbers show", "Runs"):
        assert section(after, title) == section(before, title)
    # It ran at a former default: the settings say so, from the runs' config.json files.
    settings = section(after, "Settings")
    assert '"travel": 1.0' in settings and "`design_optim.travel` = 1.0" in settings
    # An exported study keeps no progress logs: its learning curves stay as they were drawn.
    assert "](learning_curves.png)" in after and (copy / "learning_curves.png").exists()


def test_a_study_of_one_method_says_it_has_no_comparison(tmp_path):
    one = 'envs = ["MorphHopper-v0"]\ntimesteps = 4096\n[methods.default]\nseeds = [0, 1]\n'
    out = str(tmp_path / "study")
    run_study(write(tmp_path / "one.toml", one), out, SerialExecutor(), study_fns.constructed_run)
    summary = open(write_report(out).path).read()
    section = summary.split("## Comparisons")[1].split("## What the numbers show")[0]
    assert "None: this study's methods (default) make none of the report's comparisons" in section
    assert "| env | method | against |" not in section


def test_a_study_of_the_searches_alone_is_said_to_be_descriptive(tmp_path):
    searches = (
        CONSTRUCTED.split("[methods.codesign]")[0]
        + "[methods.random]"
        + (CONSTRUCTED.split("[methods.random]")[1])
    )
    out = str(tmp_path / "study")
    run_study(
        write(tmp_path / "s.toml", searches), out, SerialExecutor(), study_fns.constructed_run
    )
    summary = open(write_report(out).path).read()
    section = summary.split("## Comparisons")[1].split("## Final designs")[0]
    assert "(random, bayesopt) make none of the report's comparisons" in section
    assert "its numbers are descriptive" in section and "- no comparison yet." not in section
    assert "- no comparison: the final returns above" in section
    # The sentence on what `retrain` separates belongs to studies that have it.
    assert "`retrain`" not in summary
    full = str(tmp_path / "full")
    run_study(
        write(tmp_path / "f.toml", CONSTRUCTED), full, SerialExecutor(), study_fns.constructed_run
    )
    assert "separates the body from the policy" in open(write_report(full).path).read()


def test_a_pair_whose_runs_are_not_finished_is_named_as_waiting(tmp_path):
    head = CONSTRUCTED.split("[methods.codesign]")[0]
    two = head + "[methods.codesign]\nseeds = [0, 1]\n[methods.default]\nseeds = [0, 1]\n"

    def only_default(task):
        if task["method"] != "default":
            raise RuntimeError("this run fails, so its method has no finished run")
        return study_fns.constructed_run(task)

    out = str(tmp_path / "study")
    run_study(write(tmp_path / "two.toml", two), out, SerialExecutor(), only_default)
    summary = open(write_report(out).path).read()
    section = summary.split("## Comparisons")[1].split("## What the numbers show")[0]
    assert "None: a comparison needs finished runs of both its methods" in section


def test_pre_registered_hypotheses_are_the_only_comparisons_holm_corrected_per_env(tmp_path):
    # Two envs (the toy under its two ids), with the same numbers in each.
    other = "ToyDesign-v0"
    hypotheses = 'hypotheses = ["codesign > default", "retrain > default"]'
    text = CONSTRUCTED.replace(
        f'envs = ["{TOY_ID}"]', f'envs = ["{TOY_ID}", "{other}"]\n{hypotheses}'
    )
    out = str(tmp_path / "study")
    run_study(write(tmp_path / "spec.toml", text), out, SerialExecutor(), study_fns.constructed_run)
    numbers = statistics(load_results(out))
    made = [(c["env_id"], c["method"], c["against"]) for c in numbers["comparisons"]]
    assert made == [(e, m, "default") for e in (TOY_ID, other) for m in ("codesign", "retrain")]
    values = study_fns.VALUES
    welch = [
        scipy_stats.ttest_ind(values[m], values["default"], equal_var=False, alternative="greater")
        for m in ("codesign", "retrain")
    ]
    welch = [w.pvalue for w in welch]
    for env in (TOY_ID, other):  # each env's two, not all four together
        held = [c["welch_p_holm"] for c in numbers["comparisons"] if c["env_id"] == env]
        assert held == pytest.approx(holm_by_hand(welch))
    assert not np.allclose(holm_by_hand(welch), holm_by_hand(welch + welch)[:2])
    summary = open(write_report(out).path).read()
    registered = "codesign > default, retrain > default"
    assert f"pre-registered hypotheses, one-sided, and no other comparison: {registered}" in summary
    assert "Holm-corrected over each env's hypotheses" in summary
    assert "| codesign | random |" not in summary


def test_the_report_draws_the_design_trends_and_the_export_keeps_them(tmp_path):
    from baselines.curves import DESIGN_TREND, design_trend
    from codesign.rundir import DESIGN_HISTORY, RunDir
    from tests.codesign.toy import SPACE

    out = constructed_study(tmp_path)
    half = 0.5 * (SPACE.high - SPACE.low)
    for r in load_results(out).runs:
        run = RunDir(r.out)
        with open(run.file("config.json"), "w") as f:
            json.dump({"design_space": {"names": list(SPACE.names)}}, f)
        if r.method != "codesign":
            continue
        for k, steps in enumerate((0, 4096, 8192)):  # drifting up by 0.1 of the range a record
            means = [list(SPACE.default + 0.1 * k * half)] * 2
            run.append(DESIGN_HISTORY, {
                "timesteps": steps, "event": "update", "alive": [True, True], "means": means,
                "stds": [list(0.2 * half)] * 2, "mode": means[0],
            })  # fmt: skip
    summary = open(write_report(out).path).read()
    assert "](design_trends.png)" in summary and os.path.exists(
        os.path.join(out, "design_trends.png")
    )
    dest = tmp_path / "exported"
    written = export(out, str(dest))
    trends = sorted(f for f in written if f.endswith(DESIGN_TREND))
    assert trends == [os.path.join(study_fns.name("codesign", s), DESIGN_TREND) for s in range(5)]
    assert (
        "design_trends.png" in written
        and not (dest / study_fns.name("default", 0) / DESIGN_TREND).exists()
    )
    kept = RunDir(str(dest / study_fns.name("codesign", 3)))
    assert not kept.has(DESIGN_HISTORY)
    source = RunDir(os.path.join(out, study_fns.name("codesign", 3)))
    assert design_trend(kept) == design_trend(source)
    # The exported study draws them again, from design_trend.csv alone.
    os.remove(dest / "design_trends.png")
    assert "](design_trends.png)" in open(write_report(str(dest)).path).read()
    assert (dest / "design_trends.png").exists()


def test_the_report_tables_where_the_final_designs_ended(tmp_path):
    import dataclasses

    from baselines.report import final_designs
    from tests.codesign.toy import SPACE

    out = constructed_study(tmp_path)
    results = load_results(out)
    # Co-design seed 4 ends below the default in height: its row counts it so.
    name = study_fns.name("codesign", 4)
    results.results[name] = dataclasses.replace(
        results.results[name], design={"width": 1.0, "height": 0.2}
    )
    rows = {(r["method"], r["parameter"]): r for r in final_designs(results, {TOY_ID: SPACE})}
    # Only the methods that choose a design: default's is the default, retrain's another's.
    assert {m for m, _ in rows} == {"codesign", "random", "bayesopt"}
    width, height = rows[("codesign", "width")], rows[("codesign", "height")]
    # Constructed designs: 0.5 + 0.1 (seed + 1) on [0, 1], so u = 2 x - 1.
    assert width["mean"] == pytest.approx(0.8) and width["default"] == 0.5
    assert width["u_mean"] == pytest.approx(0.6)
    assert width["u_sd"] == pytest.approx(np.std([0.2, 0.4, 0.6, 0.8, 1.0], ddof=1))
    assert (width["above"], width["below"], width["seeds"]) == (5, 0, 5)
    assert height["mean"] == pytest.approx((0.6 + 0.7 + 0.8 + 0.9 + 0.2) / 5)
    assert (height["above"], height["below"]) == (4, 1)
    assert rows[("random", "width")]["u_mean"] == pytest.approx(0.4)
    summary = open(write_report(out).path).read()
    table = summary.split("## Final designs")[1].split("## Settings")[0]
    head = "| parameter | default | codesign (5 seeds) | random (3 seeds) | bayesopt (3 seeds) |"
    assert head in table
    assert "| width | 0.5 | 0.8: +0.60 (sd 0.32), 5 above, 0 below |" in table


def test_a_method_whose_intervals_lie_below_zero_is_said_to_score_lower(tmp_path, monkeypatch):
    # Retrain far below the default body (1,143-3,107): both intervals of its difference < 0.
    monkeypatch.setitem(study_fns.VALUES, "retrain", [100.0, 120.0, 90.0, 110.0, 105.0])
    out = constructed_study(tmp_path)
    numbers = statistics(load_results(out))
    (c,) = [
        c for c in numbers["comparisons"] if (c["method"], c["against"]) == ("retrain", "default")
    ]
    assert c["result"].high < 0 and c["result"].t_high < 0
    summary = open(write_report(out).path).read()
    readings = summary.split("## What the numbers show")[1].split("##")[0]
    lines = {line.split(": ")[0].split(", ")[1]: line for line in readings.split("\n- ")[1:]}
    below = "Both 95% intervals of the difference lie below zero"
    assert f"{below}: retrain scored lower than default" in lines["retrain against default"]
    # Co-design's intervals against the default body straddle zero: no such sentence.
    assert below not in lines["codesign against default"]


CONFIRM = os.path.join(os.path.dirname(__file__), "..", "..", "results", "confirm")
#: The sections of a committed summary.md that its records make again, figure for figure.
REMADE = ("Final return per method", "Comparisons", "What the numbers show", "Final designs")


def section(text, title):
    """The markdown section ``## title`` of ``text``, to the next ``## ``."""
    return text.split(f"## {title}")[1].split("\n## ")[0]


def made_again(folder, runs, titles=REMADE):
    """``(results, summary)`` of the committed study in ``folder``: all ``runs`` finished, none
    damaged, its summary made again from the records alone (no figure drawn), and each of
    ``titles`` the committed summary.md's."""
    from baselines.report import render_summary
    from codesign.envs import check_design_env

    results = load_results(folder)
    assert len(results.results) == len(results.runs) == runs and not results.damaged
    spaces = {env: check_design_env(env) for env in results.spec.envs}
    after = render_summary(results, statistics(results), [], spaces)
    with open(os.path.join(folder, "summary.md"), encoding="utf-8") as f:
        before = f.read()
    for title in titles:
        assert section(after, title) == section(before, title)
    return results, after


def test_the_pre_registered_report_is_made_again_and_its_readme_quotes_it():
    _, after = made_again(CONFIRM, 100)
    # Every difference and interval the README's report quotes is the summary's.
    with open(os.path.join(CONFIRM, "README.md"), encoding="utf-8") as f:
        report = section(f.read(), "Report: the primary study")
    rows = [r for r in section(after, "Comparisons").splitlines() if r.startswith("| Morph")]
    assert len(rows) == 8
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert f"| {cells[3]} | {cells[5]} | {cells[6]} | {cells[9]} | {cells[10]} |" in report


def test_the_end_of_training_table_averages_each_curve_s_last_tenth_then_the_seeds(tmp_path):
    from baselines.report import end_of_training

    out = constructed_study(tmp_path)
    for r in load_results(out).runs:
        if r.method != "codesign":
            continue  # the other methods have no curve, and no row
        k = r.seed + 1
        rows = [(0, 0, 1), (50, 0, 1), (90, 10 * k, 10), (95, 20 * k, 10), (100, 30 * k, 10)]
        with open(os.path.join(r.out, "curve.csv"), "w") as f:
            f.write("timesteps,return,length\n")
            f.writelines(f"{t},{ret},{n}\n" for t, ret, n in rows)
    # The rows from step 90 on: a return of 20 k over 10 steps for seed k - 1, k = 1..5.
    assert end_of_training(load_results(out)) == [
        {"env_id": TOY_ID, "method": "codesign", "seeds": 5, "return": 60.0, "length": 10.0,
         "per_step": 6.0}
    ]  # fmt: skip
    summary = open(write_report(out).path).read()
    section = summary.split("## The end of training")[1].split("\n## ")[0]
    assert f"| {TOY_ID} | codesign | 5 | 60.0 | 10 | 6.00 |" in section
    assert "| default |" not in section


def test_the_secondary_report_is_made_again_and_its_readme_quotes_it():
    from baselines.report import end_of_training

    robots = os.path.join(CONFIRM, "robots")
    results, after = made_again(robots, 20, REMADE + ("The end of training",))
    with open(os.path.join(CONFIRM, "README.md"), encoding="utf-8") as f:
        report = section(f.read(), "Report: the secondary study")
    # The returns, the tests and the end-of-training figures it quotes are the summary's.
    for row in section(after, "Final return per method").splitlines():
        if row.startswith("| Morph"):
            cells = [c.strip() for c in row.strip("|").split("|")]
            assert f"| {cells[3]} | {cells[4]} |" in report
    rows = [r for r in section(after, "Comparisons").splitlines() if r.startswith("| Morph")]
    assert len(rows) == 2
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        assert f"| {cells[3]} | {cells[5]} | {cells[8]} | {cells[10]} | yes |" in report
        assert float(cells[6]) < 0.05  # holds: its Holm-corrected Welch p, a family of one
    for r in end_of_training(results):
        assert f"{r['length']:,.0f}" in report and f"{r['per_step']:.2f}" in report


def test_the_searches_report_quotes_the_summaries_of_the_studies_it_sets_side_by_side():
    from baselines.report import methods_table

    def rows(folder):
        results = load_results(folder)
        assert not results.damaged
        table = methods_table(statistics(results))
        out = {}
        for row in table.splitlines():
            if row.startswith("| MorphHopper-v0 |"):
                cells = [c.strip() for c in row.strip("|").split("|")]
                out[cells[1]] = cells
        return results, out

    with open(os.path.join(CONFIRM, "README.md"), encoding="utf-8") as f:
        text = f.read()
    report = text.split("## Report: the searches")[1].split("\n## ")[0]
    _, primary = rows(CONFIRM)
    for title, folder in (
        ("At the paper's budgets", "searches-paper"),
        ("With trials of 300k steps", "searches-long"),
    ):
        part = report.split(f"### {title}")[1].split("\n### ")[0]
        searches, found = rows(os.path.join(CONFIRM, folder))
        assert len(searches.results) == len(searches.runs) == 6
        quoted = {"codesign": primary["codesign"], "default": primary["default"], **found}
        assert sorted(quoted) == ["bayesopt", "codesign", "default", "random"]
        for method, cells in quoted.items():
            # The mean with its interval, and the steps used per run: the summary's cells.
            line = next(r for r in part.splitlines() if r.startswith(f"| `{method}`"))
            assert f"| {cells[3]} | {cells[5]} |" in line


def test_the_health_rule_page_quotes_its_report_and_the_v0_figures_beside_it():
    from baselines.report import end_of_training, render_summary
    from codesign.envs import check_design_env

    folder = os.path.join(os.path.dirname(__file__), "..", "..", "results", "health-rule")
    with open(os.path.join(folder, "README.md"), encoding="utf-8") as f:
        page = f.read()
    table = page.split("## Results")[1].split("\n## ")[0]
    for version, study, n in (("v1", folder, 6), ("v0", os.path.join(CONFIRM, "robots"), 20)):
        results = load_results(study)
        assert len(results.results) == len(results.runs) == n and not results.damaged
        numbers = statistics(results)
        spaces = {env: check_design_env(env) for env in results.spec.envs}
        summary = render_summary(results, numbers, [], spaces)
        ends = {r["method"]: r for r in end_of_training(results) if "Hopper-Incline" in r["env_id"]}
        returns = summary.split("## Final return per method")[1].split("\n## ")[0]
        for row in returns.splitlines():
            if row.startswith("| MorphHopper-Incline"):
                cells = [c.strip() for c in row.strip("|").split("|")]
                method, seeds = cells[1], cells[2].split(" ")[0]
                end = ends[method]
                assert (
                    f"| {version} | {method} | {seeds} | {cells[3]} | {end['length']:,.0f} "
                    f"| {end['per_step']:.2f} |"
                ) in table


def test_the_report_names_the_runs_made_at_other_versions_than_the_lock(tmp_path):
    from baselines.report import versions_line
    from codesign.config import versions

    spec = write(tmp_path / "spec.toml", CONSTRUCTED)
    out = str(tmp_path / "study")
    run_study(spec, out, SerialExecutor(), study_fns.constructed_run)
    results = load_results(out)
    names = sorted(results.results)
    for i, name in enumerate(names):
        recorded = versions()
        if i < 2:
            recorded["mujoco"] = "4.1.0"  # as the demo record of MuJoCo 4.1.0 was made
        with open(os.path.join(out, name, "config.json"), "w") as f:
            json.dump({"env_id": TOY_ID, "versions": recorded}, f)
    line = versions_line(load_results(out))
    assert f"2 runs (`{names[0]}`, `{names[1]}`) with mujoco 4.1.0 (lock " in line, line
    assert names[2] not in line
    for name in names[:2]:
        with open(os.path.join(out, name, "config.json"), "w") as f:
            json.dump({"env_id": TOY_ID, "versions": versions()}, f)
    assert "every finished run was made with the lock's versions" in versions_line(
        load_results(out)
    )


BENCHMARK = os.path.join(os.path.dirname(__file__), "..", "..", "results", "benchmark")


def check_benchmark_report(name, runs, hypotheses, ends):
    """The benchmark's study ``name`` is made again from its ``runs`` committed records, and its
    README report quotes its reference table whole, each of its ``hypotheses`` Comparisons rows,
    and the end-of-training length and return per step of each ``(env, method)`` of ``ends``."""
    from baselines.reference import reference_table, render
    from baselines.report import end_of_training

    folder = os.path.join(BENCHMARK, name)
    results, after = made_again(folder, runs, REMADE + ("The end of training",))
    with open(os.path.join(BENCHMARK, "README.md"), encoding="utf-8") as f:
        report = section(f.read(), f"Report: the {name} study")
    # The reference table it quotes is `baselines study table results/benchmark/NAME`'s, whole,
    # and no longer interim.
    table = render(reference_table(folder))
    assert not any(line.startswith("**Interim") for line in table)
    assert "\n".join(table) in report
    # Each test's difference, intervals, p-values and power are the summary's, and it holds
    # exactly where its Holm-corrected Welch p is below 0.05.
    rows = [r for r in section(after, "Comparisons").splitlines() if r.startswith("| Morph")]
    assert len(rows) == hypotheses
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        holds = "yes" if float(cells[6]) < 0.05 else "no"
        quoted = f"| {cells[3]} | {cells[5]} | {cells[6]} | {cells[9]} | {cells[10]} | {holds} |"
        assert quoted in report
    # The end-of-training figures it quotes.
    found = {(r["env_id"], r["method"]): r for r in end_of_training(results)}
    for key in ends:
        end = found[key]
        assert f"{end['length']:,.0f}" in report and f"{end['per_step']:.2f}" in report


def test_the_benchmark_s_level_report_is_made_again_and_its_readme_quotes_it():
    # Its end of training quoted: the Hopper's co-design against its default body.
    hopper = [("MorphHopper-v1", method) for method in ("codesign", "default")]
    check_benchmark_report("level", 92, 4, hopper)


def test_the_benchmark_s_robots_report_is_made_again_and_its_readme_quotes_it():
    # Its end of training quoted: both arms on every env.
    envs = (
        "MorphHopper-Incline-v1",
        "MorphWalker-Incline-v1",
        "MorphAnt-v1",
        "MorphAnt-Incline-v1",
    )
    check_benchmark_report(
        "robots", 80, 4, [(env, method) for env in envs for method in ("codesign", "default")]
    )


def test_the_robots_report_quotes_the_ants_episode_ends_as_recorded():
    # The Ants' co-design returns, whole and cut at the default body's upper bound, as the
    # robots report quotes them: the means over the runs of results/episode-ends/ends.md.
    folder = os.path.join(BENCHMARK, "..", "episode-ends")
    with open(os.path.join(folder, "ends.md"), encoding="utf-8") as f:
        rows = [[c.strip() for c in r.strip("|").split("|")] for r in f if r.startswith("| Morph")]
    with open(os.path.join(BENCHMARK, "README.md"), encoding="utf-8") as f:
        report = section(f.read(), "Report: the robots study")
    for env in ("MorphAnt-v1", "MorphAnt-Incline-v1"):
        runs = [r for r in rows if r[0] == env and r[1] == "codesign"]
        assert len(runs) == 7
        whole, cut = (np.mean([float(r[i].replace(",", "")) for r in runs]) for i in (3, 12))
        kept = f"{round(100 * cut / whole)}%"
        assert f"| {env} | {whole:,.1f} (" in report and f"| {cut:,.1f} (" in report
        assert f"| {kept} |" in report
        # Every run's own upper bound is above the default body's 1.0 m.
        assert all(float(r[11].split(", ")[1].rstrip(")")) > 1.0 for r in runs)
