"""The analysis notebook runs top to bottom on a tiny co-design run (so it cannot rot silently)."""

import os
import shutil

import nbformat
import pytest
from nbclient import NotebookClient

NOTEBOOK = os.path.join(os.path.dirname(__file__), "..", "notebooks", "analysis.ipynb")
#: A run directory written by gym-morph 0.1.0 (see tests/data/README.md).
LEGACY_RUN = os.path.join(os.path.dirname(__file__), "data", "run_v0_1_0", "codesign_run")


@pytest.fixture(params=["this version", "gym-morph 0.1.0"])
def tiny_run(request, tmp_path):
    # A copy: the notebook writes its filmstrip into the run directory.
    if request.param == "this version":
        code, source = request.getfixturevalue("hopper_run")
        assert code == 0
    else:
        source = LEGACY_RUN
    copy = str(tmp_path / "run")
    shutil.copytree(source, copy)
    return copy


def test_notebook_executes_on_a_tiny_run(tiny_run):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    parameters = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(parameters) == 1
    parameters[0].source = f"RUN_DIR = {tiny_run!r}\nRENDER_GAIT = True"
    NotebookClient(
        nb,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": os.path.dirname(NOTEBOOK)}},
    ).execute()
    images = [
        o
        for c in nb.cells
        if c.cell_type == "code"
        for o in c.get("outputs", [])
        if "image/png" in o.get("data", {})
    ]
    assert len(images) >= 4  # three plots and the filmstrip
    errors = [o for c in nb.cells for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    assert os.path.getsize(os.path.join(tiny_run, "gait.png")) > 1000


def test_notebook_holds_no_analysis_logic():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    assert "def " not in code and "import numpy" not in code and "for " not in code
