"""The method registry: every part reads it, a method registered at run time runs through the
sweeps, studies, workers, report and figures; the searches' ask/tell; moved names still import."""

import json
import os

import numpy as np
import pytest

from baselines import methods
from baselines.executors import SerialExecutor
from baselines.methods import METHODS, get_method, register_method, unregister_method
from baselines.random_search import RandomSearch
from baselines.search import Search
from baselines.spec import SpecError, parse_spec
from baselines.study import plan, run_study
from baselines.sweep import run_baseline
from tests.baselines import study_fns
from tests.baselines.lattice import LATTICE
from tests.baselines.synthetic import SPACE, flaky_trial, quadratic_trial, reevaluation
from tests.codesign.toy import ENV_ID as TOY_ID

SIZES = dict(n_envs=1, n_steps=16, batch_size=16)

#: What Bayesian optimization asked before it went through the ask/tell interface (seed 0, six
#: trials of flaky_trial, whose t002 fails; one worker, and batches of two), from that code.
BAYESOPT_POINTS = {
    1: [
        [0.18568923645003688, 0.6885314971620351], [0.715891235245514, 0.6945034775682513],
        [0.2471273935719449, -0.23123658541460013], [0.2033201153300317, 0.6858867677541343],
        [0.2866523302632673, 0.5325806329790761], [-0.6036840294698176, 0.5735824360731174],
    ],
    2: [
        [0.061928329904294754, 0.3521590177538272], [0.2454195052588739, 0.2933598821433143],
        [-0.48325667605450373, 0.9578073168527232], [0.2641131323811745, 0.10614766699476563],
        [1.0, -0.026722239105236856], [-0.8443108862683992, -0.3607313683312152],
    ],
}  # fmt: skip


@pytest.fixture
def lattice():
    """The lattice search registered for one test."""
    register_method(LATTICE)
    yield LATTICE
    unregister_method(LATTICE.name)


def test_the_built_in_methods_are_the_records_of_the_previous_tables():
    from baselines import plots, report, spec, sweep

    builtin = ("codesign", "retrain", "null", "frozen", "ranking", "default", "random", "bayesopt")
    assert spec.METHODS == builtin
    assert spec.CODESIGN_METHODS == {"codesign": "reinforce", "null": "null", "frozen": "frozen"}
    assert spec.BUDGET_FACTORS == {"random": 3, "bayesopt": 1} and sweep.SEARCHES == (
        "random", "bayesopt",
    )  # fmt: skip
    assert set(sweep.BASELINES) == {"default", "fixed", "random", "bayesopt"}
    assert report.DESIGN_METHODS == ("codesign", "null", "ranking", "random", "bayesopt")
    assert report.TREND_METHODS == ("codesign", "null")
    assert report.COMPARISONS[-3:] == (
        ("retrain", "default"), ("ranking", "default"), ("ranking", "codesign"),
    ) and len(report.COMPARISONS) == 10  # fmt: skip
    assert plots.COLORS["codesign"] == "C0" and plots.COLORS["bayesopt"] == "C3"
    assert all(isinstance(m.search(2, seed=0, n_trials=3), Search)
               for m in METHODS.values() if m.kind == methods.SEARCH)  # fmt: skip
    with pytest.raises(ValueError, match="registered already"):
        register_method(METHODS["random"])
    with pytest.raises(ValueError, match="needs search, budget_factor"):
        methods.Method(name="x", kind=methods.SEARCH, description="")


def test_random_search_asks_the_draws_of_one_call():
    expected = np.random.default_rng(7).uniform(-1.0, 1.0, size=(9, 3))
    assert np.array_equal(RandomSearch(3, seed=7, n_trials=9).ask(9), expected)
    search = RandomSearch(3, seed=7, n_trials=9)
    assert np.array_equal(search.ask(4) + search.ask(5), expected)  # the same stream


@pytest.mark.parametrize("workers", [1, 2])
def test_bayesopt_asks_the_points_it_asked_before_the_ask_tell_interface(tmp_path, workers):
    # Four of the six trials: the fourth is the GP's first proposal, after a failed trial.
    run_baseline(
        "bayesopt", "Synthetic-v0", 400, seed=0, out=str(tmp_path), trial_fn=flaky_trial,
        space=SPACE, reevaluate_fn=reevaluation, workers=workers, executor=SerialExecutor(),
        design_timesteps=100, n_initial_points=3, **SIZES,
    )  # fmt: skip
    state = json.loads((tmp_path / "bayesopt.json").read_text())
    assert state["x"] == BAYESOPT_POINTS[workers][:4]
    assert state["status"] == ["ok", "ok", "failed", "ok"] and state["y"][2] is None


def test_a_registered_search_is_a_method_of_sweeps_specs_studies_and_reports(tmp_path, lattice):
    final = run_baseline(
        "lattice", "Synthetic-v0", 1000, seed=0, out=str(tmp_path / "sweep"),
        trial_fn=quadratic_trial, space=SPACE, reevaluate_fn=reevaluation,
        executor=SerialExecutor(), design_timesteps=200, **SIZES,
    )  # fmt: skip
    assert final.method == "lattice" and final.extra["trials"] == 5  # budget_factor 1: T
    assert final.design == SPACE.as_dict(SPACE.from_unit([0.5, -0.5]))  # nearest U_BEST
    assert not (tmp_path / "sweep" / "bayesopt.json").exists()
    text = study_fns.TINY.replace("[methods.random]", "[methods.lattice]")
    spec = parse_spec(text)
    assert list(spec.methods) == ["codesign", "retrain", "default", "bayesopt", "lattice"]
    with pytest.raises(SpecError, match=r"unknown key 'source' in \[methods.lattice\]"):
        parse_spec(text.replace("[methods.lattice]", "[methods.lattice]\nsource = 'x'"))
    runs = plan(spec, str(tmp_path / "study"))
    task = next(r.task for r in runs if r.method == "lattice")
    assert task["method_path"] == LATTICE.path and "design_timesteps" in task
    assert all("method_path" not in r.task for r in runs if r.method != "lattice")
    # A worker that has not registered it finds it through its record's path.
    unregister_method("lattice")
    assert get_method("lattice", LATTICE.path) is LATTICE
    out = str(tmp_path / "study")
    path = study_fns.write(tmp_path / "spec.toml", text)
    run_study(path, out, SerialExecutor(), study_fns.synthetic_sweep_run)
    from baselines.report import write_report

    summary = open(write_report(out).path).read()
    assert f"| lattice | {LATTICE.description} |" in summary
    assert f"| {TOY_ID} | codesign | lattice |" in summary  # co-design against every method
    assert methods.color("lattice") == "C9" and methods.method_key("lattice")[0] == 9


def test_the_report_reads_a_control_s_method_from_the_study_old_records_and_new(tmp_path):
    from baselines.report import load_results, statistics

    text = study_fns.TINY.split("[methods.codesign]")[0] + (
        "[methods.codesign]\nseeds = [0, 1]\n\n[methods.null]\nseeds = [0, 1]\n"
    )
    out = str(tmp_path / "study")
    run_study(study_fns.write(tmp_path / "s.toml", text), out, SerialExecutor(),
              study_fns.control_run)  # fmt: skip
    names = {m: [study_fns.name(m, s) for s in (0, 1)] for m in ("codesign", "null")}
    written = [json.load(open(os.path.join(out, n, "final.json")))["method"] for n in names["null"]]
    assert written == ["codesign", "null"]  # an earlier version's record, and today's
    results = load_results(out)
    assert [results.results[n].method for n in names["null"]] == ["null", "null"]
    rows = statistics(results)["methods"]
    assert [(r["method"], r["seeds"]) for r in rows] == [("codesign", [0, 1]), ("null", [0, 1])]


def test_the_export_moved_and_its_old_names_warn():
    from baselines import studyexport

    with pytest.warns(DeprecationWarning, match="moved to baselines.studyexport.export"):
        from baselines.report import export
    assert export is studyexport.export
    with pytest.warns(DeprecationWarning, match="relative_paths"):
        from baselines.report import relative_paths
    assert relative_paths is studyexport.relative_paths


@pytest.mark.heavy
def test_the_guide_s_design_learner_runs_through_baselines_study_run(tmp_path, capsys):
    # docs/extending.md's example (codesign/examples/cem.py) is one file and one registry
    # entry; a spec names it as a method, a study runs it, and the report compares it.
    from baselines import cli

    overrides = study_fns.TINY.split("[methods.codesign]")[0].replace(
        "timesteps = 4096", "timesteps = 2560"
    )
    spec = study_fns.write(
        tmp_path / "cem.toml",
        overrides + "[methods.codesign]\nseeds = [0]\n\n[methods.cem]\nseeds = [0]\n",
    )
    out = str(tmp_path / "study")
    assert cli.main(["study", "run", spec, "--out", out]) == 0
    assert "2 of 2 runs done" in capsys.readouterr().out
    with open(os.path.join(out, study_fns.name("cem", 0), "final.json")) as f:
        final = json.load(f)
    assert final["method"] == "cem" and final["timesteps_train"] == 2560
    assert get_method("cem").design_learning == "cem"
    assert cli.main(["study", "report", out]) == 0
    with open(os.path.join(out, "summary.md")) as f:
        summary = f.read()
    assert "the cross-entropy method on the body" in summary
    assert "codesign against cem" in summary


RANKING_SPEC = f"""\
description = "the ranking learner beside the default body, and its bodies retrained"
envs = ["{study_fns.TOY_ID}"]
timesteps = 4096

[overrides]
n_envs = 2
n_steps = 32
batch_size = 64
n_epochs = 1
eval_episodes = 3

[methods.ranking]
seeds = [0]
options = {{candidates = 2, rank_episodes = 1}}

[methods.default]
seeds = [0]

[methods.retrain]
seeds = [0]
source = "ranking"
"""


@pytest.mark.heavy
def test_the_ranking_learner_runs_through_baselines_study_run(tmp_path, capsys):
    # A method of kind "runner": its record's runner makes its runs, with its spec options.
    from baselines import cli

    spec = study_fns.write(tmp_path / "ranking.toml", RANKING_SPEC)
    out = str(tmp_path / "study")
    assert cli.main(["study", "run", spec, "--out", out]) == 0
    assert "3 of 3 runs done" in capsys.readouterr().out
    with open(os.path.join(out, study_fns.name("ranking", 0), "final.json")) as f:
        final = json.load(f)
    with open(os.path.join(out, study_fns.name("ranking", 0), "config.json")) as f:
        config = json.load(f)
    assert final["method"] == "ranking" and final["timesteps_budget"] <= 4096
    assert config["ranking"]["candidates"] == 2 and config["ranking"]["rank_episodes"] == 1
    with open(os.path.join(out, study_fns.name("retrain", 0), "final.json")) as f:
        assert json.load(f)["design"] == final["design"]
    assert cli.main(["study", "report", out]) == 0
    with open(os.path.join(out, "summary.md")) as f:
        summary = f.read()
    assert "successive halving" in summary and "ranking against default" in summary
    # The export keeps a ranking run's candidates and round scores (what section 3's rank
    # correlations are computed from on another machine), and no stage directory.
    export = str(tmp_path / "export")
    assert cli.main(["study", "report", out, "--export", export]) == 0
    kept = os.path.join(export, study_fns.name("ranking", 0))
    with open(os.path.join(kept, "ranking.json")) as f:
        ranks = json.load(f)
    assert ranks["winner"] in ranks["candidates"] and ranks["rounds"][0]["scores"]
    assert not os.path.exists(os.path.join(kept, "shared"))


def test_a_runner_s_options_are_checked_with_the_spec(tmp_path):
    from baselines.spec import SpecError, load_spec

    bad = RANKING_SPEC.replace("candidates = 2", "candidatez = 2")
    with pytest.raises(SpecError, match="methods.ranking.options: unknown ranking setting"):
        load_spec(study_fns.write(tmp_path / "bad.toml", bad))
    short = RANKING_SPEC.replace("timesteps = 4096", "timesteps = 640")
    with pytest.raises(SpecError, match="too small for the ranking learner"):
        load_spec(study_fns.write(tmp_path / "short.toml", short))
