"""The environments drive their simulation through the one execution loop: every setpoint row passes the guard.

Checked independently of the environment's own path: the episode's Record is re-checked with ``check_plan``, and
the rows' rates are compared with the movers' limits directly (finite differences of the executed setpoints).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from magbot6d.envs import PlatformReachEnv, parallel_env
from magbot6d.motion.guard import check_plan
from magbot6d.motion.timing import MotionLimits

STEPS = 40


def _check_rows_against_the_limits(plan: object, limits: MotionLimits) -> None:
    """The executed rows' x-y speed, acceleration and jerk (by differences of the setpoints) within the limits."""
    dt = plan.period  # type: ignore[attr-defined]
    pos = plan.position[:, :, :2]  # type: ignore[attr-defined]
    vel = plan.velocity[:, :, :2]  # type: ignore[attr-defined]
    acc = plan.acceleration[:, :, :2]  # type: ignore[attr-defined]
    assert np.linalg.norm(np.diff(pos, axis=0), axis=2).max() <= limits.velocity * dt * 1.001
    assert np.linalg.norm(vel, axis=2).max() <= limits.velocity
    assert np.linalg.norm(np.diff(vel, axis=0), axis=2).max() <= limits.acceleration * dt * 1.001
    assert np.linalg.norm(acc, axis=2).max() <= limits.acceleration
    assert np.linalg.norm(np.diff(acc, axis=0), axis=2).max() <= limits.jerk * dt * 1.001
    # the feed-forward is the setpoints' own rate: the mean velocity over a row equals the mean of its ends
    mean = 0.5 * (vel[1:] + vel[:-1])
    np.testing.assert_allclose(np.diff(pos, axis=0) / dt, mean, atol=limits.jerk * dt * dt)


@pytest.mark.parametrize("mode", ["clip", "terminate"])
def test_a_random_episode_records_rows_that_all_pass_the_guard(mode: str) -> None:
    env = PlatformReachEnv(workspace_mode=mode, time_limit=STEPS * 0.01)
    env.reset(seed=3)
    rng = np.random.default_rng(3)
    steps = 0
    for _ in range(STEPS):  # full-scale random actions: the requests jump as much as the action ramp lets them
        _, _, terminated, truncated, info = env.step(rng.uniform(-1.0, 1.0, 6).astype(np.float32))
        steps += 1
        assert info["termination"] != "guard", info["termination_detail"]
        if terminated or truncated:
            break
    record = env.adapter.record()
    assert len(record) == 10 * steps - (10 if info["termination"] == "out_of_workspace" else 0)
    np.testing.assert_allclose(np.diff(record.time), 0.001, atol=1e-12)
    summary = check_plan(record.plan, env.adapter.cell)  # every row, every mover, the whole episode at once
    assert summary.rows == len(record)
    _check_rows_against_the_limits(record.plan, MotionLimits.from_plant(env.adapter.plant))
    # the simulation followed: the movers are within a few mm of their setpoints throughout
    assert record.following_error().max() < 0.005


def test_two_magbots_random_episode_passes_the_guard() -> None:
    env = parallel_env(magbots=2, workspace_mode="clip", time_limit=0.15)
    env.reset(seed=1)
    rng = np.random.default_rng(1)
    while env.agents:
        _, _, _, _, infos = env.step({a: rng.uniform(-1.0, 1.0, 6).astype(np.float32) for a in env.agents})
        assert all(i["termination"] != "guard" for i in infos.values())
    record = env.adapter.record()
    assert record.plan.mover_count == 4 and len(record) >= 10
    check_plan(record.plan, env.adapter.cell)


def test_a_chunk_the_guard_refuses_ends_the_episode_with_its_message_and_nothing_moves() -> None:
    env = PlatformReachEnv(reset_noise=0.0)
    env.reset(seed=0)
    env.step(np.zeros(6, dtype=np.float32))
    adapter = env.adapter
    honest = adapter.filter.rows

    def jumping(poses: object) -> object:  # a filter that steps the setpoint 5 mm within one cycle
        rows = honest(poses)  # type: ignore[arg-type]
        position = rows.position.copy()
        position[5:, :, 0] += 0.005  # both movers: a valid MagBot pose, only 5 mm further in one cycle
        return replace(rows, position=position)

    adapter.filter.rows = jumping  # type: ignore[method-assign]
    time = adapter.time
    _, _, terminated, _, info = env.step(np.zeros(6, dtype=np.float32))
    assert terminated and info["termination"] == "guard"
    assert "refused" in info["termination_detail"] and "position step" in info["termination_detail"]
    assert adapter.time == time  # nothing of the refused chunk ran
