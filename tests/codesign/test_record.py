"""The result record of every run: final.json's keys and their reading."""

import pytest

from codesign.record import FINAL_KEYS, RunResult
from codesign.rundir import RunDir, RunDirError


def test_final_json_keys_derive_from_the_result_fields(tmp_path):
    result = RunResult(
        "E-v0", "random", 3, {"a": 1.0}, 2.0, 0.5, 4, 100, 10, 1.5, 1.0, 0.2, {"trial": "t1"}
    )
    record = result.to_dict()
    assert tuple(record) == FINAL_KEYS + ("trial",)
    assert RunResult.from_dict(record) == result
    with pytest.raises(ValueError, match="lacks"):
        RunResult.from_dict({"env_id": "E-v0"})
    # Read from a run directory, the same record names the file.
    RunDir(tmp_path).write_final({"env_id": "E-v0"})
    with pytest.raises(RunDirError, match="final.json: the record lacks"):
        RunDir(tmp_path).final()
