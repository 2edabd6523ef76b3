"""Studies: the spec's checks, running, killing and resuming one, its report and statistics."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest
from scipy import stats as scipy_stats

from baselines import cli, stats
from baselines.executors import LocalExecutor, SerialExecutor
from baselines.study import SpecError, load_results, parse_spec, report, run_study, statistics
from codesign.rundir import RunDir, RunDirError, StudyDir
from tests.baselines import study_fns
from tests.codesign.toy import ENV_ID as TOY_ID

TOY_NAME = "tests.codesign.toy_ToyDesign-v0"
ROOT = os.path.join(os.path.dirname(__file__), "..", "..")

#: A tiny study of the toy env: every method, two co-design seeds (one of which fails).
TINY = f"""\
description = "a tiny study of the toy env"
envs = ["{TOY_ID}"]
timesteps = 4096

[overrides]
n_envs = 4
n_steps = 64
batch_size = 128
n_epochs = 2
n_components = 4
design_optim = {{lr = 0.05}}
prune_designs = 4
eval_episodes = 4
stochastic_eval_episodes = 4
schedule = {{warmup = 0.1, prune_at = [0.3, 0.5], finetune = 0.1}}

[methods.codesign]
seeds = [0, 1]

[methods.retrain]
seeds = [0, 1]

[methods.default]
seeds = [0]

[methods.random]
seeds = [0]
budget = 1
trial_fraction = 0.5

[methods.bayesopt]
seeds = [0]
budget = 1
trial_fraction = 0.5
"""


def write(path, text):
    path.write_text(text)
    return str(path)


def marks(root):
    folder = root / "marks"
    return {name: (folder / name).read_text().count("ran") for name in os.listdir(folder)}


def name(method, seed):
    return f"{TOY_NAME}__{method}__s{seed}"


def test_a_study_runs_survives_a_kill_and_a_failure_resumes_and_reports(tmp_path):
    spec = write(tmp_path / "tiny.toml", TINY)
    out = tmp_path / "study"
    # First attempt, one worker (a known order): killed while the random search runs.
    (tmp_path / f"interrupt_{name('random', 0)}").touch()
    events = []
    executor = LocalExecutor(1)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_study(spec, str(out), executor, study_fns.instrumented_run, events.append)
    finally:
        executor.close()
    state = json.loads((out / "study.json").read_text())["runs"]
    assert state[name("codesign", 0)]["status"] == "done"
    assert state[name("codesign", 1)]["status"] == "failed"
    assert "simulated crash" in state[name("codesign", 1)]["error"]
    assert state[name("retrain", 1)]["status"] == "skipped"  # its source failed
    assert state[name("random", 0)]["status"] == "pending"  # killed: to be run again
    assert state[name("bayesopt", 0)]["status"] == "pending"
    failure = json.loads((out / name("codesign", 1) / "failed.json").read_text())
    assert "Traceback" in failure["traceback"] and "instrumented_run" in failure["traceback"]
    assert events[-1].event == "interrupted" and events[-1].steps_total == 7 * 4096
    # The report works on a study in progress: it reports what finished, lists the rest.
    assert f"| {name('random', 0)} | pending |" in open(report(str(out))).read()

    # The same command continues: finished runs are skipped, the failed one is tried again.
    executor = LocalExecutor(2)
    try:
        state = run_study(spec, str(out), executor, study_fns.instrumented_run)
    finally:
        executor.close()
    assert marks(tmp_path) == {
        name("codesign", 0): 1,
        name("codesign", 1): 2,
        name("retrain", 0): 1,
        name("default", 0): 1,
        name("random", 0): 2,
        name("bayesopt", 0): 1,
    }
    statuses = {k: v["status"] for k, v in state["runs"].items()}
    assert sorted(statuses.values()) == ["done"] * 5 + ["failed", "skipped"]
    retrain = RunDir(out / name("retrain", 0)).final()
    source = RunDir(out / name("codesign", 0)).final()
    assert retrain.method == "retrain" and retrain.design == source.design
    assert retrain.extra["source"] == os.path.normpath(out / name("codesign", 0))
    sweep = RunDir(out / name("random", 0)).final()
    assert sweep.extra["trials"] == 2 and "selection_return_mean" in sweep.extra

    summary = open(report(str(out))).read()
    for figure in ("fig3.png", "designs.png", "learning_curves.png"):
        assert os.path.getsize(out / figure) > 1000 and f"]({figure})" in summary
    assert f"| {name('codesign', 1)} | failed: RuntimeError: simulated crash" in summary
    assert f"| {name('retrain', 1)} | skipped: its source run" in summary
    assert "| codesign | retrain |" in summary  # a comparison row
    # What a study keeps in git: records and the report, no policies or logs.
    files = cli.main(["study", "report", str(out), "--export", str(tmp_path / "kept")])
    assert files == 0
    kept = {os.path.relpath(os.path.join(d, f), tmp_path / "kept")
            for d, _, fs in os.walk(tmp_path / "kept") for f in fs}  # fmt: skip
    assert {"spec.toml", "study.json", "summary.md", "fig3.png"} <= kept
    assert os.path.join(name("codesign", 0), "config.json") in kept
    assert os.path.join(name("random", 0), "sweep.json") in kept
    assert os.path.join(name("codesign", 1), "failed.json") in kept
    assert not any("checkpoint" in f or "progress" in f or "events" in f for f in kept)


def test_a_study_refuses_another_spec_and_a_second_process(tmp_path):
    one = """envs = ["MorphHopper-v0"]\ntimesteps = 4096\n[methods.default]\nseeds = [0]\n"""
    out = str(tmp_path / "study")
    spec = write(tmp_path / "a.toml", one)
    run_study(spec, out, SerialExecutor(), study_fns.constructed_run)
    other = write(tmp_path / "b.toml", one.replace("4096", "8192"))
    with pytest.raises(RunDirError, match=r"different study \(the specs differ in \['timesteps'\]"):
        run_study(other, out, SerialExecutor(), study_fns.constructed_run)
    # A lock held by a live process refuses; a stale one (its process is gone) does not.
    lock = tmp_path / "study" / "study.lock"
    lock.write_text(str(os.getppid()))
    with pytest.raises(RunDirError, match="being run by another process"):
        run_study(spec, out, SerialExecutor(), study_fns.constructed_run)
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    lock.write_text(str(gone.pid))
    state = run_study(spec, out, SerialExecutor(), study_fns.constructed_run)
    assert state["runs"]["MorphHopper-v0__default__s0"]["status"] == "done"
    assert not lock.exists()
    not_a_study = tmp_path / "other"
    not_a_study.mkdir()
    (not_a_study / "notes.txt").write_text("mine")
    with pytest.raises(RunDirError, match="not a study directory"):
        run_study(spec, str(not_a_study), SerialExecutor(), study_fns.constructed_run)


def test_the_study_command_runs_resumes_and_checks_specs(tmp_path, capsys):
    spec = write(
        tmp_path / "one.toml",
        TINY.split("[methods.codesign]")[0] + "[methods.default]\nseeds = [0]\n",
    )
    out = str(tmp_path / "study")
    assert cli.main(["study", "run", spec, "--out", out]) == 0
    assert "1 of 1 runs done" in capsys.readouterr().out
    trial = RunDir(os.path.join(out, name("default", 0))).trial("t000")
    assert trial.config()["command"] == ["baselines", "study", "run", spec, "--out", out]
    before = os.path.getmtime(os.path.join(out, name("default", 0), "final.json"))
    assert cli.main(["study", "run", spec, "--out", out, "--workers", "2"]) == 0
    assert os.path.getmtime(os.path.join(out, name("default", 0), "final.json")) == before
    committed = os.path.join(ROOT, "results", "hopper-1m", "spec.toml")
    assert cli.main(["study", "run", committed, "--out", str(tmp_path / "x"), "--dry-run"]) == 0
    text = capsys.readouterr().out
    assert "21 runs, 27,000,000 training steps" in text and "the spec is valid" in text
    assert not (tmp_path / "x").exists()
    bad = write(tmp_path / "bad.toml", "envs = ['MorphHopper-v0']\ntimesteps = -1\n[methods]\n")
    assert cli.main(["study", "run", bad, "--out", str(tmp_path / "y")]) == 2
    assert "bad.toml:2: timesteps = -1 must be a positive" in capsys.readouterr().err
    assert not (tmp_path / "y").exists()


GOOD = """\
envs = ["MorphHopper-v0"]
timesteps = 100_000

[overrides]
n_envs = 2

[methods.codesign]
seeds = [0, 1]

[methods.retrain]
seeds = [0, 1]

[methods.random]
seeds = [0]
budget = 3
"""


@pytest.mark.parametrize(
    "old, new, line, words",
    [
        ("[methods.random]", "[methods.grid]", 13, ["unknown method 'grid'", "codesign"]),
        ('"MorphHopper-v0"', '"NoSuch-v0"', 1, ["envs: unknown env id 'NoSuch-v0'"]),
        ("seeds = [0]\n", "", 13, ["[methods.random] has no seeds", "seeds = [0"]),
        ("seeds = [0]\n", "seeds = []\n", 14, ["methods.random.seeds = [] must list seeds"]),
        ("100_000", "0", 2, ["timesteps = 0 must be a positive whole number"]),
        ("100_000", "1000", 2, ["timesteps for methods.codesign", "too small"]),
        ("budget = 3", "budget = 3\ntrial_fraction = 0.001", 16, ["less than one rollout"]),
        ("budget = 3", "budget = 0.05", 15, ["less than one trial", "raise budget"]),
        ("budget = 3", "budget = 'lots'", 15, ["budget = 'lots' must be a positive number"]),
        ("n_envs = 2", "n_envs = 2\nn_evns = 4", 6, ["overrides.n_evns", "unknown setting"]),
        ("n_envs = 2", "n_envs = -2", 5, ["overrides.n_envs = -2", "must be positive"]),
        (
            "seeds = [0, 1]\n\n[methods.random]",
            "seeds = [0, 7]\n\n[methods.random]",
            11,
            ["retrain.seeds has [7]", "no run to retrain"],
        ),  # fmt: skip
        ("[methods.retrain]", "[methods.retrain]\nbatch = 4", 11, ["unknown key 'batch'"]),
        (
            "[overrides]",
            '[env_kwargs."MorphHopper-v0"]\nfoo = 1\n\n[overrides]',
            4,
            ["refuses env_kwargs={'foo': 1}"],
        ),  # fmt: skip
        (
            "[overrides]",
            '[env_kwargs."MorphAnt-v0"]\nfoo = 1\n\n[overrides]',
            4,
            ["'MorphAnt-v0' is not in envs"],
        ),  # fmt: skip
        (
            "[overrides]",
            '[env_kwargs."MorphHopper-v0"]\ndesign = [1]\n\n[overrides]',
            4,
            ["cannot set ['design']"],
        ),  # fmt: skip
        ("timesteps = 100_000", "timesteps = 100_000\nworkers = 2", 3, ["unknown key 'workers'"]),
        ("[methods.codesign]", "[methods.codesign", 7, ["not valid TOML", "line 7"]),
    ],
)
def test_a_bad_spec_is_refused_with_the_line_that_is_wrong(tmp_path, old, new, line, words):
    assert old in GOOD
    text = GOOD.replace(old, new, 1)
    spec = write(tmp_path / "spec.toml", text)
    with pytest.raises(SpecError) as err:
        run_study(spec, str(tmp_path / "study"), SerialExecutor(), study_fns.constructed_run)
    message = str(err.value)
    if "not valid TOML" not in message:
        assert message.startswith(f"{spec}:{line}: "), message
    for word in words:
        assert word in message, message
    assert not (tmp_path / "study").exists()


def test_a_good_spec_is_normalized():
    spec = parse_spec(GOOD)
    assert spec.timesteps == 100_000 and spec.preset == "default"
    assert spec.env_kwargs == {"MorphHopper-v0": {}}
    assert spec.methods["random"] == {
        "seeds": [0], "overrides": {"n_envs": 2}, "budget": 3.0, "trial_fraction": 0.1,
    }  # fmt: skip
    assert spec.methods["retrain"]["source"] == "codesign"
    assert list(spec.methods) == ["codesign", "retrain", "random"]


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


def test_holm_and_the_small_cases():
    assert stats.holm([0.01, 0.04, 0.03, None]) == pytest.approx([0.03, 0.06, 0.06, None])
    assert stats.holm([0.5, 0.9]) == [1.0, 1.0]
    one = stats.mean_ci([3.0])
    assert one.mean == 3.0 and one.low is None
    same = stats.compare([1.0, 1.0], [1.0, 1.0])
    assert same.difference == 0.0 and same.welch_p is None and same.mwu_p is not None
    assert stats.mean_ci([1.0, 2.0, 4.0], rng=5) == stats.mean_ci([1.0, 2.0, 4.0], rng=5)
    with pytest.raises(ValueError, match="at least one"):
        stats.compare([], [1.0])


def test_a_study_dir_that_is_not_one_is_refused(tmp_path, capsys):
    assert cli.main(["study", "report", str(tmp_path)]) == 2
    assert "not a study directory: no study.json" in capsys.readouterr().err
    assert StudyDir(tmp_path).state() is None
