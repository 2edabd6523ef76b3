"""The analysis notebook runs top to bottom on a tiny co-design run (so it cannot rot silently)."""

import os

import nbformat
import pytest
from nbclient import NotebookClient

from codesign import cli

NOTEBOOK = os.path.join(os.path.dirname(__file__), "..", "notebooks", "analysis.ipynb")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("nb") / "run")
    code = cli.main(
        [
            "train",
            "MorphHopper-v0",
            "--timesteps",
            "5120",
            "--out",
            out,
            "--n-envs",
            "2",
            "--prune-designs",
            "2",
            "--histogram-every",
            "1024",
            "--histogram-designs",
            "4",
            "--eval-episodes",
            "2",
        ]
    )
    assert code == 0
    return out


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
