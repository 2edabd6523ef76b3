"""Presets and the schedule: one source of truth, validated before any training."""

import dataclasses
import json
import os
import pickle

import pytest

from codesign.envs import check_design_env, make_vec_env
from codesign.learners import LEARNERS
from codesign.lifecycle import build_model
from codesign.presets import PRESETS, Schedule, get_preset, resolve_settings


def test_schedule_phases_at_the_right_steps():
    s = Schedule(warmup=0.1, prune_at=(0.2, 0.3, 0.4), finetune=0.1)
    total = 1000
    assert [s.phase(t, total) for t in (0, 99, 100, 500, 899, 900, 1000)] == [
        "warmup",
        "warmup",
        "design",
        "design",
        "design",
        "finetune",
        "finetune",
    ]


@pytest.mark.parametrize(
    "schedule, words",
    [
        (Schedule(warmup=0.6, finetune=0.5), ["sum to less than 1"]),
        (Schedule(prune_at=(0.3, 0.2)), ["increasing"]),
        (Schedule(prune_at=(0.05,)), ["between"]),
        (Schedule(warmup=-0.1), [">= 0"]),
    ],
)
def test_bad_schedules_are_refused(schedule, words):
    with pytest.raises(ValueError) as info:
        schedule.validate(10**6, 2048)
    for word in words:
        assert word in str(info.value)


def test_a_budget_too_small_for_the_schedule_says_how_much_is_needed():
    with pytest.raises(ValueError, match="at least 20480 steps"):
        Schedule().validate(10_000, 2048)
    Schedule().validate(20_480, 2048)


def test_presets_validate_and_the_paper_preset_has_the_reference_values():
    for preset in PRESETS.values():
        preset.validate()
    paper = get_preset("paper")
    assert (paper.n_envs, paper.n_steps, paper.batch_size, paper.n_epochs) == (8, 1024, 512, 4)
    assert paper.learning_rate == 1e-4 and paper.lr_decay and paper.clip_decay
    assert paper.adam_betas == (0.95, 0.999) and paper.design_optim.lr == 1e-3
    kwargs = paper.ppo_kwargs()
    assert kwargs["learning_rate"](1.0) == 1e-4 and kwargs["learning_rate"](0.5) == 5e-5
    assert kwargs["policy_kwargs"]["net_arch"] == {"pi": [128] * 3, "vf": [128] * 3}
    with pytest.raises(ValueError, match="unknown preset"):
        get_preset("fastest")


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"n_envs": 0}, ["n_envs=0"]),
        ({"learning_rate": -1.0}, ["learning_rate=-1.0"]),
        ({"batch_size": 4096}, ["larger than a rollout"]),
        ({"ent_coef": -0.1}, ["ent_coef"]),
        ({"init": "zeros"}, ["init"]),
        ({"init_std": 0.0}, ["init_std=0.0", "0.577"]),
    ],
)
def test_bad_settings_are_refused(changes, words):
    with pytest.raises(ValueError) as info:
        get_preset("default").replace(**changes).validate()
    for word in words:
        assert word in str(info.value)


def test_unknown_settings_list_the_valid_ones():
    with pytest.raises(ValueError, match="unknown setting.*n_stepz.*valid"):
        get_preset("default").replace(n_stepz=12)
    default = get_preset("default")
    changed = default.replace(schedule={"warmup": 0.02}, design_optim={"lr": 0.1})
    assert (
        changed.schedule.warmup == 0.02 and changed.schedule.prune_at == default.schedule.prune_at
    )
    assert changed.design_optim.lr == 0.1


def test_a_saved_preset_reads_back_as_itself():
    import json

    from codesign.presets import Preset, resolve_settings

    for preset in PRESETS.values():
        saved = json.loads(json.dumps(preset.to_dict()))  # as config.json holds it
        assert Preset.from_dict(saved) == preset
        assert resolve_settings(saved) == preset
    changed = resolve_settings("paper", n_envs=4, eval_episodes=None, net_arch=[64, 64])
    assert changed.n_envs == 4 and changed.eval_episodes == 100 and changed.net_arch == (64, 64)
    with pytest.raises(ValueError, match="unknown Schedule setting"):
        resolve_settings("default", schedule={"warmpu": 0.2})
    with pytest.raises(ValueError, match="n_envs=0"):
        resolve_settings("default", n_envs=0)


def test_presets_cannot_be_changed_through_any_reference():
    default = get_preset("default")
    before = default.to_dict()
    with pytest.raises(dataclasses.FrozenInstanceError):
        default.n_steps = 1  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        default.design_optim.lr = 1.0  # type: ignore[misc]
    with pytest.raises(dataclasses.FrozenInstanceError):
        default.schedule.warmup = 0.9  # type: ignore[misc]
    custom = default.replace(algo_kwargs={"policy_kwargs": {"net_arch": [64, 64]}})
    with pytest.raises(TypeError, match="read-only"):
        custom.algo_kwargs["seed"] = 1
    with pytest.raises(TypeError, match="read-only"):
        custom.algo_kwargs["policy_kwargs"]["net_arch"].append(32)
    with pytest.raises(TypeError, match="read-only"):
        LEARNERS["sac"].settings["learning_starts"] = 0
    assert get_preset("default").to_dict() == before
    # What a learner is given is a plain copy: changing it changes no preset.
    kwargs = custom.learner_kwargs()
    kwargs["policy_kwargs"]["net_arch"].append(32)
    assert custom.algo_kwargs["policy_kwargs"]["net_arch"] == [64, 64]
    # A frozen preset still pickles (executors send settings to other processes) and reads back.
    assert pickle.loads(pickle.dumps(custom)) == custom
    assert type(custom.to_dict()["algo_kwargs"]) is dict


def test_adam_fused_gives_ppo_the_fused_adam_and_the_fast_preset_uses_it():
    fast, default = get_preset("fast"), get_preset("default")
    assert fast.adam_fused and not default.adam_fused
    assert fast.rollout_size == default.rollout_size == 2048
    space = check_design_env("MorphHopper-v1")
    for preset, fused in ((fast, True), (default, None)):
        venv = make_vec_env("MorphHopper-v1", 4, seed=0)
        model = build_model(venv, preset.replace(n_envs=4), space.dim, 0)
        assert model.policy.optimizer.defaults["fused"] is fused
        assert model.policy.optimizer.defaults["eps"] == preset.adam_eps
        venv.close()
    with pytest.raises(ValueError, match="PPO's settings"):
        resolve_settings("fast", algo="sac", adam_fused=False)


@pytest.mark.parametrize(
    "changes, words",
    [
        ({"gate": "length"}, ["needs a deadline", '{"deadline": 0.35}']),
        ({"deadline": 0.3}, ["needs a gate"]),
        ({"gate": "return", "deadline": 0.3}, ["not one of ['length']"]),
        ({"gate": "length", "gate_level": 1.5, "deadline": 0.3}, ["(0, 1]"]),
        ({"gate": "length", "deadline": 0.05}, ["at least warmup=0.1"]),
        ({"gate": "length", "deadline": 0.6}, ["less than warmup + finetune=0.6", "fine-tunes"]),
    ],
)
def test_bad_gates_are_refused(changes, words):
    schedule = dataclasses.replace(Schedule(warmup=0.1, finetune=0.5), **changes)
    with pytest.raises(ValueError) as info:
        schedule.validate(10**6, 2048)
    for word in words:
        assert word in str(info.value)


def test_a_gated_schedule_shifts_every_phase_change_and_shortens_fine_tuning():
    s = Schedule(warmup=0.2, prune_at=(0.3, 0.35, 0.4), finetune=0.5, gate="length", deadline=0.4)
    s.validate(10**6, 2048)
    late = s.shifted(0.2)
    assert late.warmup == pytest.approx(0.4) and late.finetune == pytest.approx(0.3)
    assert late.prune_at == pytest.approx((0.5, 0.55, 0.6)) and late.gate is None
    # The budget must give fine-tuning a rollout at the deadline too: at a deadline of 0.625
    # it is 0.125 of T, 2048 / 0.125 steps (at 0.2 it needed only 2048 / 0.2).
    tight = dataclasses.replace(s, warmup=0.25, deadline=0.625)
    with pytest.raises(ValueError, match="at least 16384 steps"):
        tight.validate(16_383, 2048)
    tight.validate(16_384, 2048)


def test_a_preset_takes_a_gate_from_json_values():
    preset = get_preset("default").replace(schedule={"gate": "length", "deadline": 0.4})
    assert preset.schedule.gate == "length" and preset.schedule.deadline == 0.4
    assert preset.schedule.warmup == 0.2 and preset.schedule.gate_level == 0.5
    assert get_preset("default").schedule.gate is None  # the default keeps the clock


#: The open pre-registered study, which froze the `default` preset when it was registered (the
#: v0 study, results/confirm, froze the same values and has ended).
BENCHMARK = os.path.join(os.path.dirname(__file__), "..", "..", "results", "benchmark")


def test_the_default_preset_is_the_one_the_open_pre_registered_study_froze():
    # results/benchmark runs `preset = "default"` over several sessions: a change of the preset's
    # values would make its later runs another study than its earlier ones. Change the default
    # only once that study has ended (its README says so), and this test with it.
    with open(os.path.join(BENCHMARK, "preset.json"), encoding="utf-8") as f:
        frozen = json.load(f)
    assert json.loads(json.dumps(get_preset("default").to_dict())) == frozen
