"""Studies: running, killing and resuming one, failures, and what a study directory refuses."""

import json
import os
import shutil
import subprocess
import sys

import pytest

from baselines import cli
from baselines.curves import curve
from baselines.executors import ClusterLostError, LocalExecutor, SerialExecutor
from baselines.report import write_report
from baselines.study import run_study
from codesign.config import code_revision
from codesign.rundir import RunDir, RunDirError
from tests.baselines import study_fns
from tests.baselines.study_fns import TINY, marks, name, write


@pytest.mark.heavy
def test_a_study_runs_survives_a_kill_and_a_failure_resumes_and_reports(tmp_path):
    spec = write(tmp_path / "tiny.toml", TINY)
    out = tmp_path / "study"
    # First attempt, one worker (a known order): killed while the random search runs.
    (tmp_path / f"interrupt_{name('random', 0)}").touch()
    events = []
    executor = LocalExecutor(1)
    try:
        with pytest.raises(KeyboardInterrupt):
            run_study(spec, str(out), executor, study_fns.instrumented_run, progress=events.append)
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
    interim = open(write_report(str(out)).path).read()
    assert f"| {name('random', 0)} | pending |" in interim
    assert "**Interim: 3 of 7 runs finished, 2 still to run.**" in interim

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

    summary = open(write_report(str(out)).path).read()
    assert "Interim" not in summary  # ended, with a failure and a skip: nothing left to run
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
    # Each run's learning curve is kept thinned (curve.csv), so its figure can be drawn again.
    kept_curve = curve(RunDir(tmp_path / "kept" / name("codesign", 0)))
    assert os.path.join(name("codesign", 0), "curve.csv") in kept and 2 <= len(kept_curve) <= 201
    assert kept_curve == curve(RunDir(out / name("codesign", 0)))
    assert not any("checkpoint" in f or "progress" in f or "events" in f for f in kept)
    # Exported records name no path of the machine: the retrain's source is relative to the study.
    for f in kept:
        text = (tmp_path / "kept" / f).read_text(errors="ignore")
        assert str(out) not in text, f
    kept_retrain = json.loads((tmp_path / "kept" / name("retrain", 0) / "config.json").read_text())
    assert kept_retrain["source"] == name("codesign", 0)


def test_a_study_refuses_another_spec_and_a_second_process(tmp_path):
    one = """envs = ["MorphHopper-v1"]\ntimesteps = 4096\n[methods.default]\nseeds = [0]\n"""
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
    assert state["runs"]["MorphHopper-v1__default__s0"]["status"] == "done"
    assert not lock.exists()
    not_a_study = tmp_path / "other"
    not_a_study.mkdir()
    (not_a_study / "notes.txt").write_text("mine")
    with pytest.raises(RunDirError, match="not a study directory"):
        run_study(spec, str(not_a_study), SerialExecutor(), study_fns.constructed_run)


@pytest.mark.heavy
def test_the_null_and_frozen_controls_are_methods_of_a_study(tmp_path):
    controls = TINY.split("[methods.codesign]")[0] + (
        "[methods.codesign]\nseeds = [0]\n[methods.null]\nseeds = [0]\n"
        '[methods.frozen]\nseeds = [0]\n[methods.retrain]\nseeds = [0]\nsource = "frozen"\n'
    )
    out = tmp_path / "study"
    state = run_study(write(tmp_path / "controls.toml", controls), str(out), SerialExecutor())
    assert {v["status"] for v in state["runs"].values()} == {"done"}
    learning = {
        m: json.loads((out / name(m, 0) / "config.json").read_text())["preset"]["design_learning"]
        for m in ("codesign", "null", "frozen")
    }
    assert learning == {"codesign": "reinforce", "null": "null", "frozen": "frozen"}
    frozen = RunDir(out / name("frozen", 0))
    assert not [h for h in frozen.records("design_history.jsonl") if h["event"] == "update"]
    retrain = RunDir(out / name("retrain", 0)).final()
    assert retrain.design == frozen.final().design
    # The report names each control by its method, and compares co-design with both.
    summary = open(write_report(str(out)).path).read()
    for method in ("null", "frozen"):
        assert f"| {method} | 1 (0) |" in summary and f"| codesign | {method} |" in summary
    # The report says which commit of the code the runs ran on (a git checkout here).
    revision = code_revision()
    assert revision is None or f"commit `{revision['commit'][:12]}`" in summary
    assert "Code the runs ran on" in summary and "(4 runs)" in summary


class _LockWatchingExecutor(SerialExecutor):
    """Records whether the study's lock was still held when it was told to stop."""

    def __init__(self, lock):
        super().__init__()
        self.lock, self.stopped_with_lock = lock, None

    def stop(self):
        self.stopped_with_lock = os.path.exists(self.lock)
        super().stop()


def test_an_interrupted_study_ends_its_runs_before_it_lets_go_of_its_lock(tmp_path):
    # Else a second `study run` could start the same runs while the first one's workers still
    # write them (a signal to the main process alone leaves its workers running).
    spec = write(tmp_path / "tiny.toml", TINY)
    out = tmp_path / "study"
    (tmp_path / f"interrupt_{name('codesign', 0)}").touch()
    executor = _LockWatchingExecutor(str(out / "study.lock"))
    with pytest.raises(KeyboardInterrupt):
        run_study(spec, str(out), executor, study_fns.instrumented_run)
    assert executor.stopped_with_lock is True and not (out / "study.lock").exists()


def test_restore_from_a_registered_spec_s_folder_with_no_export_yet_runs_the_study(tmp_path):
    # A registration commits each study's spec in a folder of its own, which its export fills
    # later: --restore that folder before the first export has nothing to copy, and runs.
    text = 'envs = ["MorphHopper-v1"]\ntimesteps = 4096\n[methods.default]\nseeds = [0, 1]\n'
    registered = tmp_path / "registered"
    registered.mkdir()
    spec = write(registered / "spec.toml", text)
    out = tmp_path / "study"
    state = run_study(spec, str(out), SerialExecutor(), study_fns.constructed_run,
                      restore=str(registered))  # fmt: skip
    assert [s["status"] for s in state["runs"].values()] == ["done", "done"]
    assert sorted(os.listdir(registered)) == ["spec.toml"]  # the source is only read


@pytest.mark.heavy
def test_a_study_continues_from_its_export_on_a_machine_without_its_run_directories(tmp_path):
    # Machine A: co-design seed 0 finishes, seed 1 fails, the study is killed at retrain 0.
    text = TINY.split("[methods.codesign]")[0] + (
        "[methods.codesign]\nseeds = [0, 1]\n[methods.retrain]\nseeds = [0, 1]\n"
        "[methods.default]\nseeds = [0]\n"
    )
    spec = write(tmp_path / "tiny.toml", text)
    first, second = tmp_path / "study-a", tmp_path / "study-b"
    (tmp_path / f"interrupt_{name('retrain', 0)}").touch()
    with pytest.raises(KeyboardInterrupt):
        run_study(spec, str(first), SerialExecutor(), study_fns.instrumented_run)
    write_report(str(first))
    kept = tmp_path / "kept"
    assert cli.main(["study", "report", str(first), "--export", str(kept)]) == 0
    assert not (kept / name("retrain", 0)).exists()
    assert marks(tmp_path) == {name("codesign", 0): 1, name("codesign", 1): 1,
                               name("retrain", 0): 1}  # fmt: skip

    # What is refused, before anything is copied: not an export, an export of another spec, an
    # unfinished run in --out where the export has it finished.
    def again(spec_path, restore):
        return run_study(spec_path, str(second), SerialExecutor(), study_fns.instrumented_run,
                         restore=restore)  # fmt: skip

    with pytest.raises(RunDirError, match="is not an exported study"):
        again(spec, str(tmp_path))
    # A folder with a spec of its own and no export is refused too, unless the spec is this
    # study's (a registered study not yet exported: nothing to restore, the study runs).
    registered = tmp_path / "registered"
    registered.mkdir()
    write(registered / "spec.toml", text.replace("timesteps = 4096", "timesteps = 8192"))
    with pytest.raises(RunDirError, match="holds the spec of another study and no export"):
        again(spec, str(registered))
    other = write(tmp_path / "other.toml", text.replace("timesteps = 4096", "timesteps = 8192"))
    with pytest.raises(RunDirError, match=r"different study \(the specs differ in \['timesteps'\]"):
        again(other, str(kept))
    (second / name("codesign", 0)).mkdir(parents=True)  # a study here with that run started
    for f in ("study.json", "spec.toml"):
        shutil.copyfile(first / f, second / f)
    with pytest.raises(RunDirError, match="holds an unfinished run that .* has finished"):
        again(spec, str(kept))
    assert sorted(os.listdir(second)) == sorted([name("codesign", 0), "spec.toml", "study.json"])
    assert os.listdir(second / name("codesign", 0)) == []
    shutil.rmtree(second)

    # Machine B, from the export alone: the finished run is not run again; the retrain of its
    # body runs from its records; the failed and never-started runs run.
    state = again(spec, str(kept))["runs"]
    assert marks(tmp_path) == {name("codesign", 0): 1, name("codesign", 1): 2,
                               name("retrain", 0): 2, name("default", 0): 1}  # fmt: skip
    assert state[name("codesign", 1)]["status"] == "failed"
    assert state[name("retrain", 1)]["status"] == "skipped"
    exported = json.loads((kept / "study.json").read_text())["runs"]
    assert state[name("codesign", 0)]["wall_time_s"] == exported[name("codesign", 0)]["wall_time_s"]
    source = RunDir(second / name("codesign", 0)).final()
    assert source == RunDir(first / name("codesign", 0)).final()
    retrain = RunDir(second / name("retrain", 0)).final()
    assert retrain.method == "retrain" and retrain.design == source.design
    assert RunDir(second / name("default", 0)).is_finished
    summary = open(write_report(str(second)).path).read()
    assert "| codesign | retrain |" in summary
    # Run again with the same --restore: nothing is copied over what is now here, nothing reruns.
    again(spec, str(kept))
    assert marks(tmp_path)[name("retrain", 0)] == 2 and marks(tmp_path)[name("codesign", 0)] == 1
    args = cli._parser().parse_args(["study", "run", spec, "--out", "x", "--restore", str(kept)])
    assert args.restore == str(kept)


class _LostCluster(SerialExecutor):
    """An executor whose cluster goes away after ``runs`` runs, as a Ray cluster whose head
    stopped does (:class:`~baselines.executors.ClusterLostError`)."""

    def __init__(self, runs):
        super().__init__()
        self.runs = runs

    def next_done(self):
        if self.runs == 0:
            raise ClusterLostError("the Ray cluster (its head at 10.0.0.9:6379) stopped answering")
        self.runs -= 1
        return super().next_done()


def test_a_study_whose_cluster_goes_away_keeps_its_runs_and_says_how_to_continue(
    tmp_path, monkeypatch, capsys
):
    spec, out = write(tmp_path / "spec.toml", TINY), str(tmp_path / "study")
    kept = r"1 finished run\(s\) are kept in .*the same command"
    with pytest.raises(ClusterLostError, match=kept):
        run_study(spec, out, _LostCluster(1), study_fns.constructed_run)
    state = json.load(open(os.path.join(out, "study.json")))
    assert sorted(s["status"] for s in state["runs"].values()) == ["done"] + ["pending"] * 6
    # The command says so in one line, with the command that continues, and no traceback.
    monkeypatch.setattr(cli, "make_executor", lambda *args: _LostCluster(0))
    assert cli.main(["study", "run", spec, "--out", out]) == 3
    err = capsys.readouterr().err
    line = err.strip().splitlines()[-1]  # after the progress bar's
    assert "Traceback" not in err and line.startswith("baselines study run: error: the Ray")
    assert "head at 10.0.0.9:6379) stopped answering" in line
    command = f"baselines study run {spec} --out {out}"
    assert line.endswith(f"the same command continues the study: {command}")
    # and it does.
    state = run_study(spec, out, SerialExecutor(), study_fns.constructed_run)
    assert sorted(s["status"] for s in state["runs"].values()) == ["done"] * 7
