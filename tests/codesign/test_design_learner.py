"""Design learners: the protocol, the registry, and the guide's example (the cross-entropy
method of ``codesign/examples/cem.py``) run through ``codesign train``, resumed, on the toy env."""

import json
import os

import numpy as np
import pytest

from codesign import cli
from codesign.callback import CoDesignCallback, DesignCallback
from codesign.design_learner import (
    DESIGN_LEARNERS,
    DesignLearner,
    DesignLearnerEntry,
    get_design_learner,
    register_design_learner,
)
from codesign.distribution import DesignDistribution
from codesign.examples.cem import CrossEntropy
from codesign.fixed_design import FixedDesign
from codesign.presets import resolve_settings
from codesign.rundir import DESIGN_HISTORY, RunDir
from tests.codesign.toy import ENV_ID, SPACE, U_BEST, Interrupt

#: A few seconds of the toy: a design phase of ~20 CEM batches.
FLAGS = ["--n-envs", "4", "--n-steps", "32", "--batch-size", "128", "--n-epochs", "2",
         "--design-batch", "8", "--histogram-every", "2048", "--histogram-designs", "4",
         "--eval-episodes", "4", "--schedule", '{"warmup": 0.1, "prune_at": [], "finetune": 0.1}',
         "--design-learning", "cem"]  # fmt: skip
T = 4096


def _train(out, *extra):
    return cli.main(["train", ENV_ID, "--timesteps", str(T), "--seed", "0", "--out", out,
                     *FLAGS, *extra])  # fmt: skip


def test_every_registered_learner_answers_to_the_protocol():
    settings = resolve_settings("default")
    for name in ("reinforce", "null", "frozen", "cem"):
        entry = get_design_learner(name)
        cb = DesignCallback(entry.builder(), SPACE, 10_000, lambda: None, settings=settings,
                            prunes=entry.prunes)  # fmt: skip
        assert isinstance(cb.learner, DesignLearner), name
        assert (cb.pruner is not None) == (name in ("reinforce", "null"))
    assert isinstance(FixedDesign(SPACE.default), DesignLearner)
    assert {"reinforce", "null", "frozen", "cem"} <= set(DESIGN_LEARNERS)
    assert get_design_learner("reinforce").method == "codesign"


def test_unknown_and_repeated_learners_are_refused_with_the_fix():
    with pytest.raises(ValueError, match="unknown design learner 'nope'.*docs/extending.md"):
        get_design_learner("nope")
    with pytest.raises(ValueError, match="design_learning='nope'"):
        resolve_settings("default", design_learning="nope")
    entry = DesignLearnerEntry("cem", CrossEntropy, "again", method="cem")
    with pytest.raises(ValueError, match="registered already"):
        register_design_learner(entry)
    with pytest.raises(ValueError, match="learns a mixture"):
        dist = DesignDistribution(SPACE.dim, 2, rng=np.random.default_rng(0))
        CoDesignCallback(dist, SPACE, 10_000, lambda: None,
                         settings=resolve_settings("default", design_learning="cem"))  # fmt: skip


def test_a_module_path_names_a_learner_that_registers_itself():
    # As Gymnasium's ids: "module:name" imports the module, which registers the learner.
    entry = get_design_learner("tests.codesign.plugin_learner:nudge")
    assert entry.name == "nudge" and "nudge" in DESIGN_LEARNERS
    assert resolve_settings("default", design_learning="nudge").design_learning == "nudge"


@pytest.fixture(scope="module")
def cem_run(tmp_path_factory):
    out = str(tmp_path_factory.mktemp("cem") / "run")
    assert _train(out) == 0
    return out


def test_the_example_learner_runs_through_codesign_train(cem_run):
    run = RunDir(cem_run)
    final = run.final()
    assert final.method == "cem" and run.config()["method"] == "cem"
    history = run.records(DESIGN_HISTORY)
    events = [h["event"] for h in history]
    assert events[0] == "init" and events.count("update") >= 10 and events[-1] == "finetune"
    # The run ends on the learner's last mean, and the toy's best design pulls it.
    last = np.array(history[-1]["mean"])
    assert [final.design[n] for n in SPACE.names] == pytest.approx(SPACE.from_unit(last))
    assert np.linalg.norm(np.clip(last, -1, 1) - U_BEST) < np.linalg.norm(U_BEST)
    assert final.timesteps_eval > 0 and len(run.records("histograms.jsonl")) >= 2


def test_the_example_learner_resumes_from_its_checkpoint(tmp_path, monkeypatch):
    out = str(tmp_path / "run")
    stop = Interrupt(2500)
    monkeypatch.setattr(cli, "ProgressBar", lambda total, cd: stop)
    assert _train(out) == 130  # Ctrl-C: the CLI's exit code, a checkpoint written
    monkeypatch.undo()
    with open(os.path.join(out, "checkpoint", "state.json")) as f:
        saved = json.load(f)["callback"]
    assert saved["updates"] > 0 and len(saved["mean"]) == SPACE.dim
    assert _train(out, "--resume") == 0
    run = RunDir(out)
    with open(os.path.join(out, "checkpoint", "state.json")) as f:
        end = json.load(f)["callback"]
    updates = [h for h in run.records(DESIGN_HISTORY) if h["event"] == "update"]
    # The learner went on from its saved state: its count of updates is the history's, whose
    # records after the checkpoint's step were written once.
    assert end["updates"] == len(updates) > saved["updates"]
    steps = [h["timesteps"] for h in updates]
    assert steps == sorted(steps) and len(set(steps)) == len(steps)
    assert run.final().timesteps_train == T and run.final().method == "cem"
