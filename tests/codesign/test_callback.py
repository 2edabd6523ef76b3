"""The co-design callback with PPO, on a toy env whose best design is known: the mixture's
movement, pruning, design batches, the step-size rule, seeds and scores."""

import json
import os

import numpy as np
import pytest
from stable_baselines3.common.callbacks import BaseCallback

import codesign
from codesign.callback import CoDesignCallback
from codesign.distribution import AdamConfig, DesignDistribution
from codesign.evaluation import FINAL_SEEDS, SELECTION_SEEDS
from codesign.presets import get_preset, resolve_settings
from codesign.rundir import DESIGN_HISTORY, RunDir
from tests.codesign import toy
from tests.codesign.toy import ENV_ID, LENGTH, SPACE, TOTAL, TOY, U_BEST, Interrupt, make_toy_run


@pytest.fixture(scope="module")
def toy_run(made_once):
    """``(result, run directory)`` of the toy's seed-0 run, shared with test_episodes."""
    out, _ = made_once("toy-seed0", make_toy_run(0))
    return RunDir(out).final(), out


def read_jsonl(path):
    with open(path) as f:
        return [json.loads(line) for line in f]


@pytest.mark.heavy
def test_the_distribution_moves_to_the_best_design(toy_run):
    result, _ = toy_run
    final = SPACE.normalize(np.array([result.design[n] for n in SPACE.names]))
    initial = DesignDistribution(2, 4, rng=np.random.default_rng(0)).means
    start = np.min(np.linalg.norm(initial - U_BEST, axis=1))
    assert np.linalg.norm(final - U_BEST) < 0.15 < start
    assert result.return_mean > LENGTH * 0.95


def test_pruning_happens_on_schedule_and_halves_the_alive_components(toy_run):
    _, out = toy_run
    history = read_jsonl(os.path.join(out, "design_history.jsonl"))
    prunes = [h for h in history if h["event"] == "prune"]
    assert [sum(h["alive"]) for h in prunes] == [2, 1]
    rollout = TOY["n_envs"] * TOY["n_steps"]
    for h, fraction in zip(prunes, (0.3, 0.5)):
        # at the first PPO iteration boundary at or after the scheduled step
        assert fraction * TOTAL <= h["timesteps"] < fraction * TOTAL + rollout
    # only the components alive before a pruning were scored
    alive_before = [[True] * 4, prunes[0]["alive"]]
    for h, before in zip(prunes, alive_before):
        assert [s is not None for s in h["scores"]] == before
    updates = [h for h in history if h["event"] == "update"]
    assert updates and all(0.1 * TOTAL <= h["timesteps"] < 0.9 * TOTAL + rollout for h in updates)
    assert [h["event"] for h in history].count("finetune") == 1


def test_evaluation_steps_are_counted(toy_run):
    result, out = toy_run
    histograms = read_jsonl(os.path.join(out, "histograms.jsonl"))
    assert [h["timesteps"] for h in histograms] == [0, 8192, 16384]
    assert all(len(h["returns"]) == TOY["histogram_designs"] for h in histograms)
    episodes = (
        len(histograms) * TOY["histogram_designs"]
        + (4 + 2) * TOY["prune_designs"]
        + TOY["eval_episodes"]
        + codesign.get_preset("default").stochastic_eval_episodes  # the sampled-action score
    )
    assert result.timesteps_eval == episodes * LENGTH
    assert result.timesteps_train == TOTAL


@pytest.mark.heavy
def test_same_seed_same_result(toy_run, tmp_path):
    first, out = toy_run
    second = codesign.train(ENV_ID, TOTAL, seed=0, out=str(tmp_path / "again"), **TOY)
    a, b = first.to_dict(), second.to_dict()
    a.pop("wall_time_s"), b.pop("wall_time_s")
    assert a == b
    history = read_jsonl(os.path.join(out, "design_history.jsonl"))
    assert history == read_jsonl(str(tmp_path / "again" / "design_history.jsonl"))


@pytest.mark.heavy
def test_subproc_vec_env_reaches_every_env_and_learns(tmp_path):
    schedule = {**TOY["schedule"], "prune_at": (0.5,)}
    small = {**TOY, "histogram_every": 0, "n_components": 2, "schedule": schedule}
    result = codesign.train(ENV_ID, 8192, seed=1, out=str(tmp_path / "sub"), vec="subproc", **small)
    history = read_jsonl(str(tmp_path / "sub" / "design_history.jsonl"))
    updates = [h for h in history if h["event"] == "update"]
    assert len(updates) >= 20 and all(h["batch"] > 0 for h in updates)
    assert [sum(h["alive"]) for h in history if h["event"] == "prune"] == [1]
    assert result.timesteps_train == 8192


def test_the_callback_reads_its_settings_from_a_preset():
    dist = DesignDistribution(SPACE.dim, 2, rng=np.random.default_rng(0))
    plain = CoDesignCallback(dist, SPACE, 10_000, lambda: None)
    default = get_preset("default")
    assert plain.settings == default
    assert (plain.schedule, plain.learner.design_batch, plain.pruner.prune_budget) == (
        default.schedule, default.design_batch, default.prune_budget,
    )  # fmt: skip
    assert plain.learner.optimizer.config == default.design_optim
    mine = resolve_settings("paper", design_batch=7, histogram_every=500)
    cd = CoDesignCallback(dist, SPACE, 10_000, lambda: None, settings=mine)
    assert (cd.learner.design_batch, cd.histograms.every, cd.learner.design_per_rollout) == (
        7, 500, True,
    )  # fmt: skip
    assert cd.learner.optimizer.config == mine.design_optim and cd.histograms.next == 0


# Toy-env sizes: 4 envs whose 8-step episodes all end together, every 32 steps.
SIZE = dict(n_envs=4, n_steps=64, batch_size=128, n_epochs=2, eval_episodes=4)
BATCH = dict(
    SIZE,
    design_batch=10,
    n_components=4,
    init="uniform",
    prune_designs=4,
    stochastic_eval_episodes=4,
    schedule={"warmup": 0.1, "prune_at": (0.3, 0.5), "finetune": 0.2},
)
T = 16384


class Spy(BaseCallback):
    """Keeps the co-design callback, to read its counters after training."""

    def __init__(self, cd):
        super().__init__()
        self.cd = cd

    def _on_step(self):
        return True


def design_phase_episodes(total, schedule):
    # Episodes end at multiples of 32 steps, 4 at a time; the design phase is [a, b).
    a, b = schedule["warmup"] * total, (1 - schedule["finetune"]) * total
    per = BATCH["n_envs"] * LENGTH
    return BATCH["n_envs"] * sum(1 for t in range(per, total + 1, per) if a <= t < b)


def train(out, extra=(), **kwargs):
    spies = []

    def spy(cd):
        spies.append(Spy(cd))
        return [spies[-1], *extra]

    result = codesign.train(ENV_ID, T, seed=0, out=out, callbacks=spy, **{**BATCH, **kwargs})
    return result, spies[-1].cd


@pytest.fixture(scope="module")
def batch_run(tmp_path_factory):
    """``(result, callback, run directory, reset seeds)`` of :func:`train` at its defaults, read
    by several tests; they share one worker (their xdist group), so it trains once."""
    out = str(tmp_path_factory.mktemp("batch") / "run")
    toy.RESET_SEEDS.clear()
    result, cd = train(out)
    return result, cd, out, list(toy.RESET_SEEDS)


#: The tests that read :func:`batch_run`.
ON_BATCH_RUN = pytest.mark.xdist_group("callback-batch-run")


@ON_BATCH_RUN
def test_an_update_takes_a_batch_as_soon_as_it_is_in_and_no_episode_is_lost(batch_run):
    _, cd, out, _ = batch_run
    updates = [h for h in RunDir(out).records(DESIGN_HISTORY) if h["event"] == "update"]
    # 4 episodes end together: a batch of 10 is complete at the third group, 12 episodes (fewer
    # right after a pruning, when some pending ones came from a pruned component).
    assert updates and all(10 <= h["episodes"] <= 12 for h in updates)
    assert sum(h["episodes"] == 12 for h in updates) >= len(updates) - 2
    gaps = np.diff([h["timesteps"] for h in updates])
    assert np.median(gaps) == 3 * BATCH["n_envs"] * LENGTH
    expected = design_phase_episodes(T, BATCH["schedule"])
    mixture = cd.learner
    assert mixture.episodes_collected == expected
    assert mixture.episodes_used + mixture.episodes_dropped == expected  # none pending at the end
    assert mixture.episodes_dropped > 0  # those of pruned components, and the last partial batch
    assert sum(h["episodes"] for h in updates) == mixture.episodes_used


@pytest.mark.heavy
def test_pending_episodes_survive_a_checkpoint_and_a_resume(tmp_path):
    out = str(tmp_path / "run")
    with pytest.raises(KeyboardInterrupt):
        train(out, checkpoint_every=1024, extra=[Interrupt(6500)])
    with open(tmp_path / "run" / "checkpoint" / "state.json") as f:
        saved = json.load(f)
    # Saved as at the start of the interrupted rollout, with the episodes pending then.
    assert saved["num_timesteps"] == 6400
    state = saved["callback"]
    pending = len(state["episodes"])
    assert 0 < pending < BATCH["design_batch"]
    assert (
        state["episodes_collected"] == state["episodes_used"] + state["episodes_dropped"] + pending
    )
    result, cd = train(out, resume=True)
    assert result.timesteps_train == T
    expected = design_phase_episodes(T, BATCH["schedule"])
    assert cd.learner.episodes_collected == expected  # none lost, none counted twice
    assert cd.learner.episodes_used + cd.learner.episodes_dropped == expected


@pytest.mark.slow  # a minute: a measurement of the default preset more than a guard
def test_the_toy_optimum_is_reached_at_the_default_preset_in_100k_steps():
    # Only the budget and the sizes of the toy env change: the step-size rule, the batch size,
    # the schedule and the budget-scaled pruning are the default preset's.
    result = codesign.train(ENV_ID, 100_000, seed=0, stochastic_eval_episodes=4, **SIZE)
    final = SPACE.normalize(np.array([result.design[n] for n in SPACE.names]))
    assert np.linalg.norm(final - U_BEST) < 0.15


@ON_BATCH_RUN
def test_final_scores_use_seeds_no_choice_used_and_report_both_action_modes(batch_run):
    _, _, out, seeds = batch_run  # every reset seed of the run, in order
    final_episodes = BATCH["eval_episodes"] + BATCH["stochastic_eval_episodes"]
    training = BATCH["n_envs"]  # the training envs are seeded once, at the first reset
    chosen, final = seeds[training:-final_episodes], seeds[-final_episodes:]
    assert len(chosen) == 6 * BATCH["prune_designs"]  # 4 + 2 components scored
    assert all(s in SELECTION_SEEDS for s in chosen) and all(s in FINAL_SEEDS for s in final)
    record = RunDir(out).final().to_dict()
    assert np.isfinite(record["return_mean"]) and np.isfinite(record["stochastic_return_mean"])
    assert record["return_std"] >= 0 and record["stochastic_return_std"] >= 0


def test_the_step_size_rule_lets_a_mean_travel_its_width_per_interval():
    dist = DesignDistribution(2, 2, rng=np.random.default_rng(0))
    settings = resolve_settings(
        "default",
        schedule={"warmup": 0.1, "prune_at": (0.5,), "finetune": 0.2},
        design_optim={"lr": None, "travel": 1.0},
    )
    cd = CoDesignCallback(dist, SPACE, 10_000, lambda: None, settings=settings)
    # One update every 100 steps from the end of warm-up (1000) to the pruning (5000): 40.
    lr = cd.learner.design_lr(1100)
    assert lr * 40 == pytest.approx(np.mean(dist.stds), rel=1e-9)
    # Twice the travel, twice the rate; a fixed rate stays fixed.
    cd.learner.optimizer.config = AdamConfig(lr=None, travel=2.0)
    assert cd.learner.design_lr(1100) == pytest.approx(2 * lr)
    cd.learner.optimizer.config = AdamConfig(lr=0.01, linear_decay=False)
    assert cd.learner.design_lr(1100) == 0.01


@pytest.mark.heavy
def test_the_reference_batches_hold_one_design_per_env_per_rollout(tmp_path):
    result, cd = train(
        str(tmp_path / "run"), design_per_rollout=True, design_batch=1, prune_designs=2
    )
    updates = [
        h for h in RunDir(tmp_path / "run").records(DESIGN_HISTORY) if h["event"] == "update"
    ]
    # A 64-step rollout of 4 envs: 4 designs of 2 episodes each (8 episodes end per rollout).
    assert updates and all(h["batch"] <= BATCH["n_envs"] for h in updates)
    assert max(h["batch"] for h in updates) == BATCH["n_envs"]
    assert result.timesteps_train == T


def test_the_mixtures_initial_width_is_a_setting(tmp_path):
    class First(Spy):
        def _on_training_start(self):
            self.stds = self.cd.learner.distribution.stds.copy()

    spies = []
    codesign.train(
        ENV_ID, 2048, seed=0, out=str(tmp_path / "run"), init_std=0.2,
        callbacks=lambda cd: spies.append(First(cd)) or spies, **SIZE,
    )  # fmt: skip
    np.testing.assert_allclose(spies[0].stds, 0.2, rtol=1e-12)
    assert RunDir(tmp_path / "run").config()["preset"]["init_std"] == 0.2


# Gated schedules on the toy env: its episodes last 8 steps, and with an episode limit of 16
# the gate reads 0.5 from the first full window of episodes on.
GATED = dict(
    env_kwargs={"max_episode_steps": 2 * LENGTH},
    schedule={"warmup": 0.1, "prune_at": (0.3, 0.5), "finetune": 0.4, "deadline": 0.25},
)


def phase_changes(out):
    history = RunDir(out).records(DESIGN_HISTORY)
    return {e: [h for h in history if h["event"] == e] for e in ("design", "prune", "finetune")}


@ON_BATCH_RUN
def test_a_clock_schedule_records_the_start_of_its_design_phase(batch_run):
    _, cd, out, _ = batch_run
    (start,) = phase_changes(out)["design"]
    rollout = BATCH["n_envs"] * BATCH["n_steps"]
    assert 0.1 * T <= start["timesteps"] < 0.1 * T + rollout
    assert start["reason"] == "clock" and start["gate"] is None
    assert cd.design_start == start["timesteps"]


@pytest.mark.heavy
@pytest.mark.parametrize(
    "level, reason, start",
    [(0.5, "gate", 0.1), (0.9, "deadline", 0.25)],
)
def test_a_gated_design_phase_starts_when_the_gate_opens_or_at_its_deadline(
    tmp_path, level, reason, start
):
    schedule = {**GATED["schedule"], "gate": "length", "gate_level": level}
    out = str(tmp_path / "run")
    _, cd = train(out, **{**GATED, "schedule": schedule})
    changes = phase_changes(out)
    rollout = BATCH["n_envs"] * BATCH["n_steps"]
    (begun,) = changes["design"]
    assert begun["reason"] == reason and begun["gate"] == pytest.approx(0.5)
    assert start * T <= begun["timesteps"] < start * T + rollout
    delay = begun["timesteps"] / T - 0.1
    # Every later phase change moves by the delay; nothing is learned before the start.
    for h, fraction in zip(changes["prune"], (0.3, 0.5)):
        assert (fraction + delay) * T <= h["timesteps"] < (fraction + delay) * T + rollout
    (finetune,) = changes["finetune"]
    assert (0.6 + delay) * T <= finetune["timesteps"] < (0.6 + delay) * T + rollout
    updates = [h for h in RunDir(out).records(DESIGN_HISTORY) if h["event"] == "update"]
    assert updates and min(h["timesteps"] for h in updates) > begun["timesteps"]
    assert cd.design_start == begun["timesteps"]


def test_a_gate_needs_an_episode_limit_and_says_so_before_training(tmp_path):
    schedule = {**GATED["schedule"], "gate": "length"}
    with pytest.raises(ValueError, match="has no.*max_episode_steps|max_episode_steps"):
        train(str(tmp_path / "run"), schedule=schedule)


@pytest.mark.heavy
@pytest.mark.parametrize("interrupt", [3000, 6500])
def test_a_gated_run_resumes_with_its_design_start(tmp_path, interrupt):
    # Interrupted with the gate still closed (3000) or after the deadline opened it (6500).
    schedule = {**GATED["schedule"], "gate": "length", "gate_level": 0.9}
    out = str(tmp_path / "run")
    settings = {**GATED, "schedule": schedule}
    with pytest.raises(KeyboardInterrupt):
        train(out, checkpoint_every=1024, extra=[Interrupt(interrupt)], **settings)
    _, cd = train(out, resume=True, **settings)
    changes = phase_changes(out)
    (begun,) = changes["design"]
    assert begun["reason"] == "deadline" and cd.design_start == begun["timesteps"]
    delay = begun["timesteps"] / T - 0.1
    rollout = BATCH["n_envs"] * BATCH["n_steps"]
    for h, fraction in zip(changes["prune"], (0.3, 0.5)):
        assert (fraction + delay) * T <= h["timesteps"] < (fraction + delay) * T + rollout


@ON_BATCH_RUN
def test_the_controls_keep_the_run_but_the_design_signal(batch_run, tmp_path):
    runs = {}
    for learning in ("reinforce", "null", "frozen"):
        if learning == "reinforce":  # train()'s default: batch_run's
            result, cd, out, _ = batch_run
        else:
            out = str(tmp_path / learning)
            result, cd = train(out, design_learning=learning)
        history = RunDir(out).records(DESIGN_HISTORY)
        runs[learning] = (result, cd, {e: [h for h in history if h["event"] == e] for e in
                                       ("update", "prune", "finetune", "design")})  # fmt: skip
    (_, method, events), (_, null, null_events) = runs["reinforce"], runs["null"]
    # The null control takes as many updates, on the same batches, with the returns permuted.
    assert len(null_events["update"]) == len(events["update"]) > 0
    assert null.learner.episodes_collected == method.learner.episodes_collected
    assert len(null_events["prune"]) == 2 and null.learner.return_permutation is not None
    assert [h["means"] for h in null_events["update"]] != [h["means"] for h in events["update"]]
    # The frozen control never moves the mixture, prunes nothing, and fine-tunes at its mode.
    result, frozen, frozen_events = runs["frozen"]
    assert not frozen_events["update"] and not frozen_events["prune"]
    assert frozen.learner.distribution.n_alive == 4 and frozen.learner.episodes_collected == 0
    assert len(frozen_events["finetune"]) == 1 and len(frozen_events["design"]) == 1
    initial = RunDir(tmp_path / "frozen").records(DESIGN_HISTORY)[0]
    assert frozen_events["finetune"][0]["means"] == initial["means"]
    assert [result.design[n] for n in SPACE.names] == pytest.approx(initial["mode"])
    # Each run records its own method.
    assert [runs[k][0].method for k in ("reinforce", "null", "frozen")] == [
        "codesign", "null", "frozen",
    ]  # fmt: skip


@pytest.mark.heavy
def test_the_null_control_resumes_with_its_permutations(tmp_path):
    out = str(tmp_path / "run")
    with pytest.raises(KeyboardInterrupt):
        train(out, checkpoint_every=1024, extra=[Interrupt(6500)], design_learning="null")
    with open(tmp_path / "run" / "checkpoint" / "state.json") as f:
        state = json.load(f)["callback"]
    fresh = np.random.default_rng([0, 1]).bit_generator.state
    assert state["permutation_rng"] is not None and state["permutation_rng"] != fresh
    resumed, cd = train(out, resume=True, design_learning="null")
    assert resumed.timesteps_train >= T
    # The generator moved on after the checkpoint; its state loads back as it was saved.
    assert cd.learner.return_permutation.bit_generator.state != state["permutation_rng"]
    cd.load_state_dict(state)
    assert cd.learner.return_permutation.bit_generator.state == state["permutation_rng"]
