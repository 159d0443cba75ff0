"""The sweep executor: same results on any number or kind of workers, dead workers retried, failures reported."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from magbot6d.errors import ConfigError
from magbot6d.experiments.parallel import Execution, TrialsFailed, run_tasks


def seeded_trial(task: tuple[int, int]) -> tuple[int, float]:
    """A trial whose result depends on its own seed only (as every sweep's trial does)."""
    index, seed = task
    return index, float(np.random.default_rng(seed).normal(size=1000).sum())


def dies_once(task: tuple[str, int]) -> int:
    """Kill the worker process the first time this task runs (a marker file remembers it across processes)."""
    folder, k = task
    marker = Path(folder) / f"died-{k}"
    if k == 3 and not marker.exists():
        marker.write_text("x")
        os._exit(7)  # no exception, no clean-up: the process is gone, as after a segfault or the OOM killer
    return k * k


def always_raises(k: int) -> int:
    if k == 1:
        raise ValueError("bad trial")
    return k


TASKS = [(k, 1000 + k) for k in range(12)]


def test_results_are_identical_on_one_and_two_workers() -> None:
    seen: list[tuple[int, int]] = []
    one = run_tasks(seeded_trial, TASKS, Execution(workers=1), progress=lambda d, t: seen.append((d, t)))
    two = run_tasks(seeded_trial, TASKS, Execution(workers=2), progress=lambda d, t: None)
    assert one.results == two.results == [seeded_trial(t) for t in TASKS]  # in task order, bit for bit
    assert seen[-1] == (12, 12) and [d for d, _ in seen] == sorted(d for d, _ in seen)
    assert one.retried == two.retried == {}


def test_a_dead_worker_is_retried_and_reported(tmp_path: Path) -> None:
    tasks = [(str(tmp_path), k) for k in range(6)]
    out = run_tasks(dies_once, tasks, Execution(workers=2), progress=lambda d, t: None)
    assert out.results == [k * k for k in range(6)]
    assert 3 in out.retried  # the task whose worker died ran again; a neighbour in flight may have too


def test_a_failing_trial_is_reported_never_lost() -> None:
    for workers in (1, 2):
        with pytest.raises(TrialsFailed, match=r"1 of 4 trials failed.*task 1: ValueError: bad trial") as err:
            run_tasks(always_raises, list(range(4)), Execution(workers=workers, retries=1), progress=lambda d, t: None)
        assert set(err.value.failed) == {1}


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ConfigError, match="--workers"):
        Execution(workers=0)
    with pytest.raises(ConfigError, match="--ray"):
        Execution(ray=" ")


@pytest.mark.slow
def test_a_local_ray_head_gives_the_same_results() -> None:
    ray = pytest.importorskip("ray")
    import sys

    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])  # workers cannot import the tests folder
    local = run_tasks(seeded_trial, TASKS, Execution(workers=1), progress=lambda d, t: None)
    on_ray = run_tasks(seeded_trial, TASKS, Execution(workers=2, ray="local"), progress=lambda d, t: None)
    assert on_ray.results == local.results


@pytest.mark.slow
def test_docking_trials_are_identical_on_one_and_two_workers() -> None:
    """The docking study's placement-noise trials and sweep on 1 and 2 workers: the same metrics (minutes)."""
    pytest.importorskip("mujoco")
    from magbot6d.experiments.docking import run_docking

    metrics = []
    for workers in (1, 2):
        result = run_docking(2, sweep={"x": (0.002,)}, execution=Execution(workers=workers))
        m = result.to_json()
        m.pop("wall_time_s")
        metrics.append(m)
    assert metrics[0] == metrics[1]
