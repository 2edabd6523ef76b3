"""Executors: the Ray executor gives the records of the local one."""

import json

import pytest

from baselines import LocalExecutor, RayExecutor, run_baseline
from tests.baselines.synthetic import SPACE, quadratic_trial, reevaluation


def synthetic(out, executor=None, **budgets):
    """A random search of synthetic trials (no env, no learner); its final.json record."""
    executor = executor if executor is not None else LocalExecutor(2)
    return run_baseline(
        "random", "Synthetic-v0", 1000, seed=0, out=str(out), trial_fn=quadratic_trial,
        space=SPACE, reevaluate_fn=reevaluation, executor=executor, n_envs=1, n_steps=16,
        batch_size=16, **budgets,
    ).to_dict()  # fmt: skip


@pytest.mark.heavy
def test_ray_executor_gives_the_records_of_the_local_one(tmp_path, monkeypatch):
    local = synthetic(tmp_path / "local", design_timesteps=250, total_timesteps=1000)
    # Ray starts its workers at nice 15 (its ``worker_niceness``): beside the suite's other
    # worker they starve, and importing the library took them 80 s of this test's 90.
    monkeypatch.setenv("RAY_worker_niceness", "0")
    ray_executor = RayExecutor(num_cpus=2)
    try:
        remote = synthetic(
            tmp_path / "ray",
            design_timesteps=250,
            total_timesteps=1000,
            executor=ray_executor,
        )
    finally:
        ray_executor.close()
    # Equal but for the wall time, which now includes the re-evaluation's.
    assert local.pop("wall_time_s") > 0 and remote.pop("wall_time_s") > 0
    assert local == remote
    for trial in ("t000", "t003"):
        with open(tmp_path / "local" / "trials" / trial / "final.json") as f:
            a = json.load(f)
        with open(tmp_path / "ray" / "trials" / trial / "final.json") as f:
            b = json.load(f)
        assert a == b


def test_a_ray_executor_whose_head_stops_answering_says_the_cluster_is_lost(monkeypatch):
    import socket
    import types

    from baselines import executors

    with socket.socket() as s:  # a port nothing listens on
        s.bind(("127.0.0.1", 0))
        closed = f"127.0.0.1:{s.getsockname()[1]}"
    assert not executors.head_reachable(closed, timeout=0.5) and executors.head_reachable(None)
    waits = []
    fake = types.SimpleNamespace(
        wait=lambda refs, num_returns, timeout: waits.append(timeout) or ([], refs),
        exceptions=types.SimpleNamespace(RayError=Exception),
        cancel=lambda ref: pytest.fail("a lost cluster is not asked to cancel"),
    )
    executor = object.__new__(executors.RayExecutor)
    executor._ray, executor._refs, executor._started = fake, {"ref": {"trial": "t000"}}, False
    executor._lost_errors, executor.address, executor.lost = (ConnectionError,), closed, False
    with pytest.raises(executors.ClusterLostError, match=rf"its head at {closed}\) stopped"):
        executor.next_done()
    assert len(waits) == executors.RAY_LOST_CHECKS and executor.lost
    executor.stop()  # nothing to cancel on a lost cluster
    # Ray's own errors that mean a lost cluster say the same.
    fake.wait = lambda *a, **k: (_ for _ in ()).throw(ConnectionError("client gone"))
    executor._refs = {"ref": {}}
    with pytest.raises(executors.ClusterLostError, match="ConnectionError: client gone"):
        executor.next_done()
