"""The analysis notebook runs top to bottom on every co-design run (so it cannot rot silently):
one of this version, one of gym-morph 0.1.0, one at the ``default`` preset (no evaluation
histograms), and one that has not finished (no gait)."""

import os
import shutil

import nbformat
import pytest
from nbclient import NotebookClient

import codesign
from codesign.rundir import FINAL, HISTOGRAMS

NOTEBOOK = os.path.join(os.path.dirname(__file__), "..", "..", "notebooks", "analysis.ipynb")
#: A run directory written by gym-morph 0.1.0 (see tests/data/README.md).
LEGACY_RUN = os.path.join(os.path.dirname(__file__), "..", "data", "run_v0_1_0", "codesign_run")


@pytest.fixture(scope="module")
def default_run(tmp_path_factory):
    """A tiny Hopper run at the ``default`` preset (only its sizes changed): it records no
    evaluation histograms, only its training episodes."""
    out = str(tmp_path_factory.mktemp("analysis") / "default")
    codesign.train("MorphHopper-v1", 2560, seed=0, out=out, n_envs=2, n_steps=128,
                   batch_size=128, eval_episodes=2, stochastic_eval_episodes=2)  # fmt: skip
    assert not os.path.exists(os.path.join(out, HISTOGRAMS))
    return out


@pytest.fixture(params=["this version", "gym-morph 0.1.0", "default preset", "unfinished"])
def tiny_run(request, tmp_path):
    # A copy: the notebook writes its filmstrip into the run directory.
    if request.param == "this version":
        code, source = request.getfixturevalue("hopper_run")
        assert code == 0
    elif request.param == "gym-morph 0.1.0":
        source = LEGACY_RUN
    else:
        source = request.getfixturevalue("default_run")
    copy = str(tmp_path / "run")
    shutil.copytree(source, copy)
    if request.param == "unfinished":
        os.remove(os.path.join(copy, FINAL))
    return request.param, copy


def execute(run_dir):
    nb = nbformat.read(NOTEBOOK, as_version=4)
    parameters = [c for c in nb.cells if "parameters" in c.metadata.get("tags", [])]
    assert len(parameters) == 1
    parameters[0].source = f"RUN_DIR = {run_dir!r}\nRENDER_GAIT = True"
    NotebookClient(
        nb,
        timeout=300,
        kernel_name="python3",
        resources={"metadata": {"path": os.path.dirname(NOTEBOOK)}},
    ).execute()
    return nb


@pytest.mark.heavy
def test_notebook_executes_on_every_run(tiny_run):
    kind, run_dir = tiny_run
    nb = execute(run_dir)
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", [])]
    assert not [o for o in outputs if o.get("output_type") == "error"]
    images = [o for o in outputs if "image/png" in o.get("data", {})]
    words = "\n".join(o.get("data", {}).get("text/markdown", "") for o in outputs)
    assert "What the run holds" in words
    if kind == "unfinished":
        assert len(images) == 3  # three plots, and no gait
        assert "No gait: the run has not finished" in words
        assert not os.path.exists(os.path.join(run_dir, "gait.png"))
        return
    assert len(images) == 4  # three plots and the filmstrip, each shown once
    assert os.path.getsize(os.path.join(run_dir, "gait.png")) > 1000
    if kind == "default preset":
        assert "drawn from the" in words and "training episodes of `episodes.csv`" in words
    else:
        assert "evaluation samples" in words


def test_notebook_holds_no_analysis_logic():
    nb = nbformat.read(NOTEBOOK, as_version=4)
    code = "\n".join(c.source for c in nb.cells if c.cell_type == "code")
    for word in ("def ", "import numpy", "for ", "if ", "try:", "print("):
        assert word not in code
