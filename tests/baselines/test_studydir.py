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
