"""``baselines study report DIR --against REF``: a user's study beside a committed reference, with
the study's tests, and the refusal of runs under another protocol."""

import os

import numpy as np
import pytest
from scipy import stats as scipy_stats

from baselines import cli
from baselines.against import REFERENCE_SUFFIX, _why_not, reference_studies
from baselines.executors import SerialExecutor
from baselines.report import load_results
from baselines.study import run_study
from codesign.rundir import RunDir
from tests.baselines import study_fns
from tests.baselines.study_fns import write
from tests.codesign.toy import ENV_ID as TOY_ID

REFERENCE = f"""\
description = "the reference: co-design and the default body"
envs = ["{TOY_ID}"]
timesteps = 8192
[overrides]
n_envs = 4
n_steps = 64
batch_size = 128
[methods.codesign]
seeds = [0, 1, 2, 3, 4]
[methods.default]
seeds = [0, 1, 2, 3, 4]
"""

#: The user's method scores the reference's co-design values plus this.
GAIN = 900.0


def users_run(task):
    """A constructed run of the user's method: the reference co-design's value plus GAIN."""
    record = study_fns.constructed_run({**task, "method": "codesign"})
    record.update(method=task["method"], return_mean=record["return_mean"] + GAIN)
    RunDir(task["out"]).write_final(record)
    return record


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The reference study, run and exported under ``benchmark/level`` of a folder of its own."""
    tmp_path = tmp_path_factory.mktemp("reference")
    out = str(tmp_path / "ref-runs")
    run_study(
        write(tmp_path / "ref.toml", REFERENCE), out, SerialExecutor(), study_fns.constructed_run
    )
    dest = str(tmp_path / "benchmark" / "level")
    assert cli.main(["study", "report", out, "--export", dest]) == 0
    return str(tmp_path / "benchmark")


def _users_study(tmp_path, text):
    out = str(tmp_path / "mine")
    run_study(write(tmp_path / "mine.toml", text), out, SerialExecutor(), users_run)
    return out


def test_a_users_study_is_set_beside_the_reference_with_the_same_tests(tmp_path, capsys, reference):
    assert reference_studies(reference) == [os.path.join(reference, "level")]
    mine = _users_study(
        tmp_path, REFERENCE.replace("[methods.default]\nseeds = [0, 1, 2, 3, 4]\n", "")
    )
    assert cli.main(["study", "report", mine, "--against", reference]) == 0
    summary = (tmp_path / "mine" / "summary.md").read_text()
    section = summary.split("## Against the reference")[1].split("\n## ")[0]
    # The user's method against each reference arm, scipy's tests, Holm over the env's two.
    ours = np.array(study_fns.VALUES["codesign"]) + GAIN
    ps = []
    for arm in ("codesign", "default"):
        theirs = study_fns.VALUES[arm]
        w = scipy_stats.ttest_ind(ours, theirs, equal_var=False, alternative="greater")
        ps.append(w.pvalue)
        difference = ours.mean() - np.mean(theirs)
        assert f"| {TOY_ID} | codesign | {arm}{REFERENCE_SUFFIX} | {difference:+,.1f}" in section
    holm = sorted(ps)
    holm = {ps.index(holm[0]): 2 * holm[0], ps.index(holm[1]): max(2 * holm[0], holm[1])}
    for i in (0, 1):
        assert f"| {min(1.0, holm[i]):.3f} |" in section
    # The ratio is to the reference's PPO on the default body.
    ratio = ours.mean() / np.mean(study_fns.VALUES["default"])
    assert f"| {ratio:.2f}x |" in section and "| 1.00x |" in section
    assert "the reference: co-design and the default body" in section
    assert os.path.exists(tmp_path / "mine" / "against.png")
    # The reference's records are read, not rewritten; the export keeps the figure.
    assert not os.path.exists(os.path.join(reference, "level", "against.png"))
    dest = str(tmp_path / "export")
    assert cli.main(["study", "report", mine, "--against", reference, "--export", dest]) == 0
    assert os.path.exists(os.path.join(dest, "against.png"))
    # Reported again without --against, the section and its figure are gone.
    assert cli.main(["study", "report", mine]) == 0
    assert "## Against the reference" not in (tmp_path / "mine" / "summary.md").read_text()
    assert not os.path.exists(tmp_path / "mine" / "against.png")


@pytest.mark.parametrize(
    "change, words",
    [
        (("timesteps = 8192", "timesteps = 4096"), "T = 4,096, the reference's is T = 8,192"),
        (("batch_size = 128", "batch_size = 128\neval_episodes = 7"),
         "7 evaluation episodes, the reference's is 100 evaluation episodes"),
        (("batch_size = 128", "batch_size = 128\neval_deterministic = false"),
         "sampled-action evaluation, the reference's is deterministic evaluation"),
    ],
)  # fmt: skip
def test_a_study_under_another_protocol_is_refused_before_anything_is_written(
    tmp_path, capsys, reference, change, words
):
    mine = _users_study(tmp_path, REFERENCE.replace(*change))
    capsys.readouterr()
    assert cli.main(["study", "report", mine, "--against", reference]) == 2
    err = capsys.readouterr().err
    assert "no finished run of this study is comparable" in err and words in err
    assert not os.path.exists(os.path.join(mine, "summary.md"))
    assert load_results(mine).results  # the study itself is untouched


def test_the_reasons_name_another_env_version_and_other_env_keywords(tmp_path, capsys):
    protocol = {"T": 10, "env_kwargs": {}, "eval_episodes": 100, "eval_deterministic": True}
    theirs = {"MorphHopper-v1": [protocol], "MorphWalker-v1": [protocol]}
    assert _why_not("MorphHopper-v1", protocol, theirs) is None
    assert "the reference has MorphHopper-v1, not MorphHopper-v0: another env version" in (
        _why_not("MorphHopper-v0", protocol, theirs)
    )
    assert "MorphAnt-v1 is not among the reference's envs (MorphHopper-v1, MorphWalker-v1)" in (
        _why_not("MorphAnt-v1", protocol, theirs)
    )
    kwargs = {**protocol, "env_kwargs": {"healthy_reward": 0.5}}
    assert "env keywords {'healthy_reward': 0.5}, the reference's is env keywords {}" in (
        _why_not("MorphHopper-v1", kwargs, theirs)
    )
    assert cli.main(["study", "report", str(tmp_path), "--against", str(tmp_path / "none")]) == 2
    assert "not a study directory" in capsys.readouterr().err
    mine = _users_study(tmp_path, REFERENCE)
    (tmp_path / "empty").mkdir()
    assert cli.main(["study", "report", mine, "--against", str(tmp_path / "empty")]) == 2
    assert "neither it nor a folder right under it holds a study.json" in capsys.readouterr().err


def test_the_docs_template_is_a_valid_spec_on_the_benchmark_s_protocol():
    from baselines.spec import load_spec, parse_spec

    root = os.path.join(os.path.dirname(__file__), "..", "..")
    with open(os.path.join(root, "docs", "baselines.md")) as f:
        text = f.read().split("### Against a committed reference")[1]
    template = text.split("```toml\n")[1].split("```")[0]
    spec = parse_spec(template.replace("MYMETHOD", "codesign"))
    level, _ = load_spec(os.path.join(root, "results", "benchmark", "level", "spec.toml"))
    assert set(spec.envs) <= set(level.envs)
    assert (spec.timesteps, spec.preset, spec.overrides) == (
        level.timesteps, level.preset, level.overrides
    )  # fmt: skip
    assert spec.methods["codesign"]["seeds"] == level.methods["codesign"]["seeds"]
