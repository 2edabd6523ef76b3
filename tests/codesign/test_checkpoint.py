"""Checkpoints: a damaged or incomplete one is named, with what to do."""

import os

import pytest

from codesign import cli
from codesign.checkpoint import load_policy
from codesign.rundir import RunDir, RunDirError


def test_a_damaged_checkpoint_names_the_file_and_what_to_do(legacy, capsys):
    run, _ = legacy
    os.remove(os.path.join(run, "final.json"))
    state = os.path.join(run, "checkpoint", "state.json")
    with open(state) as f:
        text = f.read()
    with open(state, "w") as f:
        f.write(text[:100])  # cut short, as by a full disk
    args = ["train", "MorphHopper-v0", "--timesteps", "4096", "--out", run, "--resume"]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert state in err and "damaged" in err and "not valid JSON" in err
    assert "start the run again" in err
    assert not os.path.exists(os.path.join(run, "final.json"))
    os.remove(os.path.join(run, "checkpoint", "model.zip"))
    with pytest.raises(RunDirError, match="incomplete: no model.zip"):
        load_policy(RunDir(run))
