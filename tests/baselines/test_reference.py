"""``baselines study table REF``: the reference table of committed studies, from their records."""

import json
import os
import shutil

import numpy as np
import pytest

from baselines import cli, stats
from baselines.executors import SerialExecutor
from baselines.reference import reference_table, render
from baselines.study import run_study
from tests.baselines import study_fns
from tests.baselines.study_fns import name, write
from tests.codesign.toy import ENV_ID as TOY_ID

ROOT = os.path.join(os.path.dirname(__file__), "..", "..")

SPEC = f"""\
description = "a reference of the toy env"
envs = ["{TOY_ID}"]
timesteps = 8192
[overrides]
n_envs = 4
n_steps = 64
batch_size = 128
[methods.codesign]
seeds = [0, 1, 2, 3, 4]
[methods.default]
seeds = [0, 1, 2, 3, 4]
[methods.random]
seeds = [0, 1, 2]
budget = 1
trial_fraction = 0.5
"""


@pytest.fixture(scope="module")
def benchmark(tmp_path_factory):
    """A folder of two exported studies of constructed runs; the second lacks co-design's s4."""
    tmp_path = tmp_path_factory.mktemp("table")
    for study in ("a", "b"):
        out = str(tmp_path / f"{study}-runs")
        spec = write(tmp_path / f"{study}.toml", SPEC)
        run_study(spec, out, SerialExecutor(), study_fns.constructed_run)
        assert cli.main(["study", "report", out, "--export", str(tmp_path / "bench" / study)]) == 0
    shutil.rmtree(tmp_path / "bench" / "b" / name("codesign", 4))
    return str(tmp_path / "bench")


def test_the_table_has_each_arm_s_mean_interval_and_ratio_to_the_default_body(benchmark):
    table = reference_table(benchmark)
    assert [os.path.basename(s) for s in table.studies] == ["a", "b"]
    assert table.finished == {table.studies[0]: 13, table.studies[1]: 12}
    assert table.planned == dict.fromkeys(table.studies, 13) and not table.complete
    rows = {(r["study"], r["method"]): r for r in table.rows}
    assert [(r["study"], r["method"]) for r in table.rows] == [
        (s, m) for s in "ab" for m in ("codesign", "default", "random")
    ]
    default = np.mean(study_fns.VALUES["default"])
    for study, cut in (("a", 5), ("b", 4)):
        values = study_fns.VALUES["codesign"][:cut]
        row = rows[(study, "codesign")]
        # The reports' own bootstrap: the same seed gives the same interval.
        assert row["mean"] == stats.mean_ci(values, rng=stats.BOOTSTRAP_SEED)
        assert row["seeds"] == list(range(cut)) and row["registered"] == [0, 1, 2, 3, 4]
        assert row["ratio"] == pytest.approx(np.mean(values) / default)
        assert rows[(study, "default")]["ratio"] == 1.0
    # The steps per run are training and evaluation's, the mean over seeds (1,000 + seed each).
    assert rows[("a", "default")]["steps"] == 8192 + 1002
    lines = render(table)
    assert lines[0].startswith("**Interim: 25 of 26 registered runs finished** (`a` 13 of 13, `b`")
    text = "\n".join(lines)
    mean = np.mean(study_fns.VALUES["codesign"][:4])
    assert f"| {TOY_ID} | codesign | 4 of 5 | {mean:,.1f} [" in text
    assert f"| {np.mean(values) / default:.2f}x |" in text
    assert f"| {TOY_ID} | random | 3 | " in text


def test_a_finished_benchmark_has_no_interim_line_and_the_command_prints_the_table(
    benchmark, tmp_path, capsys
):
    whole = str(tmp_path / "whole")
    shutil.copytree(os.path.join(benchmark, "a"), os.path.join(whole, "a"))
    assert reference_table(whole).complete
    assert cli.main(["study", "table", whole]) == 0
    out = capsys.readouterr().out
    assert out.startswith("| env | arm | seeds |") and "Interim" not in out
    assert out.strip().splitlines() == render(reference_table(whole))


def test_a_reference_without_a_finished_study_is_refused(benchmark, tmp_path, capsys):
    assert cli.main(["study", "table", str(tmp_path / "missing")]) == 2
    assert "missing: no such directory" in capsys.readouterr().err
    (tmp_path / "empty").mkdir()
    assert cli.main(["study", "table", str(tmp_path / "empty")]) == 2
    assert "neither it nor a folder right under it holds a study.json" in capsys.readouterr().err
    # A study none of whose runs has finished has no row.
    nothing = str(tmp_path / "nothing" / "a")
    shutil.copytree(os.path.join(benchmark, "a"), nothing)
    for entry in os.listdir(nothing):
        if "__" in entry:  # a run's folder
            shutil.rmtree(os.path.join(nothing, entry))
    assert cli.main(["study", "table", os.path.dirname(nothing)]) == 2
    assert "has finished: no table yet" in capsys.readouterr().err


def test_the_committed_benchmark_s_table_is_its_records_means():
    """Each row of results/benchmark's table is the mean of its arm's committed final.json."""
    path = os.path.join(ROOT, "results", "benchmark")
    table = reference_table(path)
    records: dict[tuple[str, str, str], list[float]] = {}
    for study in table.studies:
        for entry in os.listdir(study):
            final = os.path.join(study, entry, "final.json")
            if os.path.exists(final):
                with open(final) as f:
                    r = json.load(f)
                env, method, _ = entry.split("__")
                key = (os.path.basename(study), env, method)
                records.setdefault(key, []).append(r["return_mean"])
    assert {(r["study"], r["env_id"], r["method"]) for r in table.rows} == set(records)
    for row in table.rows:
        values = records[(row["study"], row["env_id"], row["method"])]
        assert len(row["seeds"]) == len(values)
        assert row["mean"].mean == pytest.approx(np.mean(values))
        base = records.get((row["study"], row["env_id"], "default"))
        if base:
            assert row["ratio"] == pytest.approx(np.mean(values) / np.mean(base))
    assert sum(table.finished.values()) == sum(len(v) for v in records.values())


def test_a_study_registered_but_not_yet_exported_keeps_the_table_interim(benchmark, tmp_path):
    # A benchmark's second study, its spec committed before its first run: no study.json yet.
    whole = str(tmp_path / "whole")
    shutil.copytree(os.path.join(benchmark, "a"), os.path.join(whole, "a"))
    os.makedirs(os.path.join(whole, "c"))
    write(tmp_path / "whole" / "c" / "spec.toml", SPEC)
    table = reference_table(whole)
    assert [os.path.basename(s) for s in table.studies] == ["a", "c"] and not table.complete
    assert table.finished == {table.studies[0]: 13, table.studies[1]: 0}
    assert table.planned == dict.fromkeys(table.studies, 13)
    assert render(table)[0].startswith(
        "**Interim: 13 of 26 registered runs finished** (`a` 13 of 13, `c` 0 of 13)"
    )
    assert {r["study"] for r in table.rows} == {"a"}  # no row of a study with no finished run
