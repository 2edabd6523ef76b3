"""A study's spec: every mistake refused with its line before anything runs, and a good spec
normalized."""

import glob
import os
import re

import pytest

from baselines.executors import SerialExecutor
from baselines.spec import SpecError, parse_spec
from baselines.study import plan, run_study
from tests.baselines import study_fns
from tests.baselines.study_fns import write

GOOD = """\
envs = ["MorphHopper-v1"]
timesteps = 100_000

[overrides]
n_envs = 2

[methods.codesign]
seeds = [0, 1]

[methods.retrain]
seeds = [0, 1]

[methods.random]
seeds = [0]
budget = 3
"""


@pytest.mark.parametrize(
    "old, new, line, words",
    [
        ("[methods.random]", "[methods.grid]", 13, ["unknown method 'grid'", "codesign"]),
        ('"MorphHopper-v1"', '"NoSuch-v0"', 1, ["envs: unknown env id 'NoSuch-v0'"]),
        ("seeds = [0]\n", "", 13, ["[methods.random] has no seeds", "seeds = [0"]),
        ("seeds = [0]\n", "seeds = []\n", 14, ["methods.random.seeds = [] must list seeds"]),
        ("100_000", "0", 2, ["timesteps = 0 must be a positive whole number"]),
        ("100_000", "1000", 2, ["timesteps for methods.codesign", "too small"]),
        ("budget = 3", "budget = 3\ntrial_fraction = 0.001", 16, ["less than one rollout"]),
        ("budget = 3", "budget = 0.05", 15, ["less than one trial", "raise budget"]),
        ("budget = 3", "budget = 'lots'", 15, ["budget = 'lots' must be a positive number"]),
        ("n_envs = 2", "n_envs = 2\nn_evns = 4", 6, ["overrides.n_evns", "unknown setting"]),
        ("n_envs = 2", "n_envs = -2", 5, ["overrides.n_envs = -2", "must be positive"]),
        (
            "seeds = [0, 1]\n\n[methods.random]",
            "seeds = [0, 7]\n\n[methods.random]",
            11,
            ["retrain.seeds has [7]", "no run to retrain"],
        ),  # fmt: skip
        ("[methods.retrain]", "[methods.retrain]\nbatch = 4", 11, ["unknown key 'batch'"]),
        (
            "[overrides]",
            '[env_kwargs."MorphHopper-v1"]\nfoo = 1\n\n[overrides]',
            4,
            ["refuses env_kwargs={'foo': 1}"],
        ),  # fmt: skip
        (
            "[overrides]",
            '[env_kwargs."MorphAnt-v1"]\nfoo = 1\n\n[overrides]',
            4,
            ["'MorphAnt-v1' is not in envs"],
        ),  # fmt: skip
        (
            "[overrides]",
            '[env_kwargs."MorphHopper-v1"]\ndesign = [1]\n\n[overrides]',
            4,
            ["cannot set ['design']"],
        ),  # fmt: skip
        ("timesteps = 100_000", "timesteps = 100_000\nworkers = 2", 3, ["unknown key 'workers'"]),
        ("[methods.codesign]", "[methods.codesign", 7, ["not valid TOML", "line 7"]),
        ("timesteps = 100_000", "timesteps = 100_000\norder = 'fast'", 3, ["must be one of"]),
        (
            "timesteps = 100_000",
            "timesteps = 100_000\nhypotheses = ['codesign > null']",
            3,
            ["names 'null', which is not a method of this spec"],
        ),  # fmt: skip
        (
            "timesteps = 100_000",
            "timesteps = 100_000\nhypotheses = ['codesign beats random']",
            3,
            ["must read 'METHOD > METHOD'"],
        ),  # fmt: skip
        (
            "timesteps = 100_000",
            "timesteps = 100_000\nhypotheses = ['codesign > random', 'codesign>random']",
            3,
            ["'codesign>random' is given twice"],
        ),  # fmt: skip
        ("timesteps = 100_000", "timesteps = 100_000\nhypotheses = 'a > b'", 3, ["must list"]),
        (
            "[methods.retrain]",
            '[methods.null]\nseeds = [0]\noverrides = {design_learning = "frozen"}\n\n'
            "[methods.retrain]",
            10,
            ["methods.null sets design_learning = 'frozen'", "the method sets it ('null')"],
        ),  # fmt: skip
    ],
)
def test_a_bad_spec_is_refused_with_the_line_that_is_wrong(tmp_path, old, new, line, words):
    assert old in GOOD
    text = GOOD.replace(old, new, 1)
    spec = write(tmp_path / "spec.toml", text)
    with pytest.raises(SpecError) as err:
        run_study(spec, str(tmp_path / "study"), SerialExecutor(), study_fns.constructed_run)
    message = str(err.value)
    if "not valid TOML" not in message:
        assert message.startswith(f"{spec}:{line}: "), message
    for word in words:
        assert word in message, message
    assert not (tmp_path / "study").exists()


def test_a_good_spec_is_normalized():
    spec = parse_spec(GOOD)
    assert spec.timesteps == 100_000 and spec.preset == "default"
    assert spec.env_kwargs == {"MorphHopper-v1": {}}
    assert spec.methods["random"] == {
        "seeds": [0], "overrides": {"n_envs": 2}, "budget": 3.0, "trial_fraction": 0.1,
    }  # fmt: skip
    assert spec.methods["retrain"]["source"] == "codesign"
    assert list(spec.methods) == ["codesign", "retrain", "random"]


def test_a_spec_s_order_and_hypotheses_are_kept_and_order_the_runs():
    spec = parse_spec(GOOD)
    assert spec.order == "budget" and spec.hypotheses == ()
    assert "order" not in spec.to_dict() and "hypotheses" not in spec.to_dict()  # as before them
    # By budget: the 3 T random search first, then co-design before the retrains.
    names = [(r.method, r.seed) for r in plan(spec, "out")]
    assert names == [
        ("random", 0),
        ("codesign", 0),
        ("codesign", 1),
        ("retrain", 0),
        ("retrain", 1),
    ]
    text = GOOD.replace(
        "timesteps = 100_000",
        'timesteps = 100_000\norder = "seed"\nhypotheses = ["codesign > random"]',
    )
    spec = parse_spec(text)
    assert spec.order == "seed" and spec.hypotheses == (("codesign", "random"),)
    assert type(spec).from_dict(spec.to_dict()) == spec
    names = [(r.method, r.seed) for r in plan(spec, "out")]
    assert names == [
        ("random", 0),
        ("codesign", 0),
        ("retrain", 0),
        ("codesign", 1),
        ("retrain", 1),
    ]


def test_a_spec_s_list_fields_are_lists_not_numbers():
    # net_arch (tuple[int, ...]) and adam_betas (tuple[float, float]) were once read as a number
    spec = parse_spec(GOOD.replace("n_envs = 2", "net_arch = [64, 64]\nadam_betas = [0.95, 0.999]"))
    overrides = spec.methods["codesign"]["overrides"]
    assert overrides["net_arch"] == [64, 64] and overrides["adam_betas"] == [0.95, 0.999]


def test_a_spec_names_another_learner_with_its_keywords_as_a_table():
    # algo_kwargs is a TOML table (not a string), checked as keywords of the learner the same
    # table names, wherever algo comes in it, and at the method's level on top of the spec's.
    tqc = 'algo = "tqc"\nalgo_kwargs = { gradient_steps = 2, policy_kwargs = { net_arch = [64] } }'
    spec = parse_spec(GOOD.replace("n_envs = 2", tqc))
    assert spec.methods["codesign"]["overrides"] == {
        "algo": "tqc", "algo_kwargs": {"gradient_steps": 2, "policy_kwargs": {"net_arch": [64]}},
    }  # fmt: skip
    after = 'algo_kwargs = { gradient_steps = 2 }\nalgo = "tqc"'
    assert parse_spec(GOOD.replace("n_envs = 2", after)).methods["random"]["overrides"] == {
        "algo": "tqc", "algo_kwargs": {"gradient_steps": 2},
    }  # fmt: skip
    method = GOOD.replace("n_envs = 2", 'algo = "tqc"').replace(
        "[methods.codesign]\nseeds = [0, 1]",
        "[methods.codesign]\nseeds = [0, 1]\noverrides = { algo_kwargs = { tau = 0.01 } }",
    )
    assert parse_spec(method).methods["codesign"]["overrides"]["algo_kwargs"] == {"tau": 0.01}
    with pytest.raises(SpecError) as err:
        parse_spec(GOOD.replace("n_envs = 2", tqc.replace("gradient_steps", "n_epochs")))
    message = str(err.value)
    assert message.startswith("spec.toml:6: ") and "['n_epochs'] are not keywords of TQC" in message
    with pytest.raises(SpecError, match=r"spec.toml:5: .*are not keywords of PPO"):
        parse_spec(GOOD.replace("n_envs = 2", "algo_kwargs = { gradient_steps = 2 }"))


def test_a_spec_of_runs_smaller_than_a_rollout_says_the_smallest_timesteps():
    # GOOD's n_envs = 2: a rollout of 2 x 256 steps; a trial of 0.001 T = 100 steps is short.
    short = GOOD.replace("budget = 3", "budget = 3\ntrial_fraction = 0.001")
    with pytest.raises(SpecError) as err:
        parse_spec(short)
    message = str(err.value)
    assert "less than one rollout of the learner (ppo: 512 steps)" in message, message
    smallest = int(re.search(r"timesteps \(to at least (\d+) at this trial_fraction", message)[1])
    parse_spec(short.replace("100_000", str(smallest)))  # enough ...
    with pytest.raises(SpecError, match="less than one rollout"):
        parse_spec(short.replace("100_000", str(smallest - 1)))  # ... and the least
    one = 'envs = ["MorphHopper-v1"]\ntimesteps = 100\n[methods.default]\nseeds = [0]\n'
    with pytest.raises(SpecError, match=r"spec.toml:2: timesteps = 100 is less than one rollout "
                       r".*\(ppo: 2048 steps\); use timesteps = 2048 or more"):  # fmt: skip
        parse_spec(one)


def test_every_committed_spec_still_parses():
    # A committed study (or a registered one) must stay runnable with its own spec.
    root = os.path.join(os.path.dirname(__file__), "..", "..", "results")
    specs = glob.glob(os.path.join(root, "**", "spec.toml"), recursive=True)
    assert any(os.path.join("confirm", "spec.toml") in s for s in specs)
    for path in specs:
        with open(path, encoding="utf-8") as f:
            parse_spec(f.read(), source=path)
