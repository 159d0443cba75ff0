"""The guard's quick test of a short one-MagBot chunk is sufficient: whatever it passes, the full checks pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d.cell.plan import Plan
from magbot6d.envs import PlatformReachEnv
from magbot6d.errors import GuardViolation
from magbot6d.motion import guard
from magbot6d.motion.guard_quick import passes_quickly


def _chunks(count: int) -> list[tuple[Plan, tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    """Real environment chunks (10 rows) with the row before each, from a random episode."""
    env = PlatformReachEnv(workspace_mode="clip", time_limit=count * 0.01)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(count):
        env.step(rng.uniform(-1.0, 1.0, 6).astype(np.float32))
    plan = env.adapter.record().plan
    out = []
    for start in range(10, len(plan) - 10, 10):
        rows = slice(start, start + 10)
        chunk = Plan(
            plan.time[rows], plan.position[rows], plan.velocity[rows], plan.acceleration[rows], plan.magbots,
            plan.coupled[rows],
        )  # fmt: skip
        previous = (plan.position[start - 1], plan.velocity[start - 1], plan.acceleration[start - 1])
        out.append((chunk, previous))
    return out


def _full_passes(chunk: Plan, previous: tuple[np.ndarray, ...], monkeypatch: pytest.MonkeyPatch) -> bool:
    with monkeypatch.context() as m:
        m.setattr(guard, "passes_quickly", lambda *a, **k: False)
        try:
            guard.check_plan(chunk, previous=previous)  # type: ignore[arg-type]
        except GuardViolation:
            return False
    return True


def _quick(chunk: Plan, previous: tuple[np.ndarray, ...]) -> bool:
    return passes_quickly(
        chunk, guard.LAB_PLANT, guard.MotionLimits.from_plant(guard.LAB_PLANT), previous, 0.001,  # type: ignore[arg-type]
        limit_slack=guard.LIMIT_SLACK, step_slack=guard.STEP_SLACK, abs_slack=guard._ABS_SLACK,
        coupling_tolerance=guard.COUPLING_TOLERANCE,
    )  # fmt: skip


def test_quick_passes_only_what_the_full_checks_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    chunks = _chunks(20)
    assert all(_quick(c, p) for c, p in chunks)  # the environment's chunks take the quick path
    rng = np.random.default_rng(0)
    verdicts = []
    for trial in range(96):  # each chunk nudged towards (or over) one bound: the two must never disagree that way
        chunk, previous = chunks[trial % len(chunks)]
        position, velocity, acceleration = (a.copy() for a in (chunk.position, chunk.velocity, chunk.acceleration))
        row, mover = int(rng.integers(10)), int(rng.integers(2))
        kind = trial % 6
        scale = float(rng.choice([1e-12, 1e-9, 1e-6, 1e-3])) * float(rng.choice([-1.0, 1.0]))
        if kind == 0:  # the setpoint steps: a position offset from one row on
            position[row:, mover, 0] += scale * 100.0
        elif kind == 1:  # the yaw rule: +-10 deg
            position[row:, mover, 5] = math.copysign(math.radians(10.0), scale) + scale
        elif kind == 2:  # the velocity limit
            velocity[row, mover, 0] = 2.0 + scale
        elif kind == 3:  # the acceleration limit
            acceleration[row, mover, 1] = 10.0 + scale
        elif kind == 4:  # the mechanism's mover distance: move mover 2 along the pair
            d = position[row, 1, :2] - position[row, 0, :2]
            want = guard.LAB_PLANT.platform.mover_distance_max + scale
            position[row:, 1, :2] = position[row, 0, :2] + d / np.linalg.norm(d) * want
        else:  # flat at the flight height
            position[row, mover, 2] += scale
        nudged = Plan(chunk.time, position, velocity, acceleration, chunk.magbots, chunk.coupled)
        quick, full = _quick(nudged, previous), _full_passes(nudged, previous, monkeypatch)
        assert full or not quick, (trial, kind, scale)
        verdicts.append((quick, full))
    assert {(True, True), (False, False)} <= set(verdicts)  # both outcomes were exercised
