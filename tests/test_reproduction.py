"""Every committed method's records, bit for bit: a refactoring must not change what a run
computes (see :mod:`tests.reproduction`)."""

import json
import os
import subprocess
import sys

import pytest

from tests import reproduction

EXPECTED = os.path.join(os.path.dirname(__file__), "data", "reproduction.json")
ROOT = os.path.join(os.path.dirname(__file__), "..")


def _differences(got, want, path=""):
    """The first few places where two records differ, as readable lines."""
    if type(got) is not type(want):
        return [f"{path}: {want!r} became {got!r}"]
    if isinstance(want, dict):
        out = [f"{path}/{k}: missing" for k in want if k not in got]
        out += [f"{path}/{k}: new" for k in got if k not in want]
        for k in want:
            if k in got:
                out += _differences(got[k], want[k], f"{path}/{k}")
        return out
    if isinstance(want, list):
        if len(got) != len(want):
            return [f"{path}: {len(want)} entries became {len(got)}"]
        pairs = enumerate(zip(got, want))
        return [d for i, (g, w) in pairs for d in _differences(g, w, f"{path}[{i}]")]
    return [] if got == want else [f"{path}: {want!r} became {got!r}"]


@pytest.mark.heavy
@pytest.mark.xdist_group("reproduction")
def test_every_method_reproduces_its_records_bit_for_bit(tmp_path):
    with open(EXPECTED) as f:
        expected = json.load(f)
    here = reproduction.environment()
    assert here == expected["environment"], (
        "tests/data/reproduction.json was written on other package versions "
        f"({expected['environment']}, here {here}): run this test on those, or, after checking "
        "there that the code reproduces them, write the file anew on these with "
        "'python -m tests.reproduction --write'"
    )
    # In a process of its own, so that numpy starts with the loops every machine has.
    out = tmp_path / "records.json"
    made = subprocess.run(
        [sys.executable, "-m", "tests.reproduction", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert made.returncode == 0, made.stderr[-4000:]
    with open(out) as f:
        got = json.load(f)["runs"]
    assert sorted(got) == sorted(expected["runs"])
    differences = _differences(got, expected["runs"])
    assert not differences, "records changed:\n" + "\n".join(differences[:20])
