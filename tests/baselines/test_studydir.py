"""Study directories: run names, the state file, the summary, the lock."""

import os

import pytest

from baselines.studydir import STUDY_LOCK, StudyDir, run_name
from codesign.rundir import RunDirError


def test_run_names_are_folder_names():
    assert run_name("MorphHopper-v1", "random", 2) == "MorphHopper-v1__random__s2"
    assert run_name("codesign.toy:ToyDesign-v0", "codesign", 3.0) == (
        "codesign.toy_ToyDesign-v0__codesign__s3"
    )


def test_a_study_directory_s_files(tmp_path):
    study = StudyDir(tmp_path / "study")
    assert study.state() is None and not study.exists()
    study.create("envs = []\n")
    study.write_state({"format": 1, "runs": {}})
    assert study.state() == {"format": 1, "runs": {}}
    path = study.write_summary("# a summary\n")
    assert open(path).read() == "# a summary\n" and not os.path.exists(path + ".tmp")
    with study.locked():
        assert open(study.file(STUDY_LOCK)).read() == str(os.getpid())
    assert not os.path.exists(study.file(STUDY_LOCK))
    with open(study.file("study.json"), "w") as f:
        f.write('{"format": 1, "ru')
    with pytest.raises(RunDirError, match="study.json is damaged.*Delete it"):
        study.state()
    assert StudyDir(tmp_path).state() is None


def test_a_run_outside_a_study_is_exported_with_its_records_and_relative_paths(tmp_path):
    import json

    from baselines.studyexport import export_run
    from codesign.rundir import RunDir
    from tests.baselines import study_fns

    run = tmp_path / "runs" / "alone"
    task = {"env_id": "E-v1", "method": "default", "seed": 3, "timesteps": 10, "out": str(run)}
    with pytest.raises(RunDirError, match="not a finished run"):
        export_run(str(run), str(tmp_path / "export"))
    study_fns.constructed_run(task)
    (run / "config.json").write_text(json.dumps({"out": str(run), "other": "/elsewhere"}))
    (run / "progress.csv").write_text("a log, not a record\n")
    written = export_run(str(run), str(tmp_path / "export"))
    assert sorted(written) == ["config.json", "final.json"]
    config = json.loads((tmp_path / "export" / "config.json").read_text())
    assert config == {"out": "alone", "other": "/elsewhere"}
    assert not (tmp_path / "export" / "progress.csv").exists()
    assert RunDir(str(tmp_path / "export")).final() == RunDir(str(run)).final()
