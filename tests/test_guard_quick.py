"""The guard's quick test of a short one-MagBot chunk is sufficient: whatever it passes, the full checks pass."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d.cell.model import Cell
from magbot6d.cell.plan import Plan
from magbot6d.envs import PlatformReachEnv, parallel_env
from magbot6d.errors import GuardViolation
from magbot6d.motion import guard
from magbot6d.motion.guard_quick import pass_quickly_batch, passes_quickly, passes_quickly_cell


def _ten_row_chunks(plan: Plan) -> list[tuple[Plan, tuple[np.ndarray, ...]]]:
    """The executed ``plan`` cut into 10-row chunks as an environment sends them (no platform column, no phases),
    each with the row before it."""
    out = []
    for start in range(10, len(plan) - 10, 10):
        rows = slice(start, start + 10)
        chunk = Plan(
            plan.time[rows], plan.position[rows], plan.velocity[rows], plan.acceleration[rows], plan.magbots,
            plan.coupled[rows],
        )  # fmt: skip
        out.append((chunk, (plan.position[start - 1], plan.velocity[start - 1], plan.acceleration[start - 1])))
    return out


def _chunks(count: int) -> list[tuple[Plan, tuple[np.ndarray, ...]]]:
    """Real environment chunks (10 rows) with the row before each, from a random episode."""
    env = PlatformReachEnv(workspace_mode="clip", time_limit=count * 0.01)
    env.reset(seed=5)
    rng = np.random.default_rng(5)
    for _ in range(count):
        env.step(rng.uniform(-1.0, 1.0, 6).astype(np.float32))
    return _ten_row_chunks(env.adapter.record().plan)


def _full_passes(
    chunk: Plan, previous: tuple[np.ndarray, ...], monkeypatch: pytest.MonkeyPatch, cell: Cell | None = None
) -> bool:
    with monkeypatch.context() as m:
        m.setattr(guard, "passes_quickly", lambda *a, **k: False)
        m.setattr(guard, "passes_quickly_cell", lambda *a, **k: False)
        try:
            guard.check_plan(chunk, cell, previous=previous)  # type: ignore[arg-type]
        except GuardViolation:
            return False
    return True


def _quick(chunk: Plan, previous: tuple[np.ndarray, ...]) -> bool:
    return passes_quickly(
        chunk, guard.LAB_PLANT, guard.MotionLimits.from_plant(guard.LAB_PLANT), previous, 0.001,  # type: ignore[arg-type]
        limit_slack=guard.LIMIT_SLACK, step_slack=guard.STEP_SLACK, abs_slack=guard._ABS_SLACK,
        coupling_tolerance=guard.COUPLING_TOLERANCE,
    )  # fmt: skip


Chunk = tuple[Plan, tuple[np.ndarray, ...]]


def _nudged(chunks: list[Chunk], trials: int) -> list[Chunk]:
    """Each chunk nudged towards (or over) one bound: where the quick tests and the full checks must never disagree
    the dangerous way."""
    rng = np.random.default_rng(0)
    out = []
    for trial in range(trials):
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
        out.append((Plan(chunk.time, position, velocity, acceleration, chunk.magbots, chunk.coupled), previous))
    return out


def test_batched_quick_test_passes_only_what_the_full_checks_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    """The vectorised form for many chunks at once (a vectorised environment's step): the same guarantee."""
    chunks = _chunks(12)
    nudged = _nudged(chunks, 48)
    every = chunks + nudged
    quick = pass_quickly_batch(
        np.array([c.position for c, _ in every]), np.array([c.velocity for c, _ in every]),
        np.array([c.acceleration for c, _ in every]), np.array([np.stack(p) for _, p in every]),
        guard.LAB_PLANT, guard.MotionLimits.from_plant(guard.LAB_PLANT), 0.001,
        limit_slack=guard.LIMIT_SLACK, step_slack=guard.STEP_SLACK, abs_slack=guard._ABS_SLACK,
        coupling_tolerance=guard.COUPLING_TOLERANCE,
    )  # fmt: skip
    assert quick[: len(chunks)].all()  # the environment's chunks take the quick path
    verdicts = set()
    for ok, (chunk, previous) in zip(quick[len(chunks) :], nudged, strict=True):
        full = _full_passes(chunk, previous, monkeypatch)
        assert full or not ok
        verdicts.add((bool(ok), full))
    assert {(True, True), (False, False)} <= verdicts  # both outcomes were exercised


def test_quick_passes_only_what_the_full_checks_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    chunks = _chunks(20)
    assert all(_quick(c, p) for c, p in chunks)  # the environment's chunks take the quick path
    verdicts = []
    for trial, (nudged, previous) in enumerate(_nudged(chunks, 96)):  # the two must never disagree that way
        quick, full = _quick(nudged, previous), _full_passes(nudged, previous, monkeypatch)
        assert full or not quick, trial
        verdicts.append((quick, full))
    assert {(True, True), (False, False)} <= set(verdicts)  # both outcomes were exercised


def _cell_chunks(count: int) -> tuple[list[Chunk], Cell]:
    """Real 10-row chunks of the two-MagBot parallel environment (4 movers) with the row before each."""
    env = parallel_env(magbots=2, workspace_mode="clip", time_limit=count * 0.01)
    env.reset(seed=2)
    rng = np.random.default_rng(2)
    for _ in range(count):
        env.step({a: rng.uniform(-1.0, 1.0, 6).astype(np.float32) for a in env.possible_agents})
    adapter = env.adapter
    return _ten_row_chunks(adapter.record().plan), adapter.cell


def test_quick_cell_test_passes_only_what_the_full_checks_pass(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two MagBots: each one's checks and the capsule clearance between them are sufficient; MagBot 1 is also
    pushed towards MagBot 0 to around the capsule bound and the real clearance."""
    chunks, cell = _cell_chunks(8)
    plant, limits = cell.plant, guard.MotionLimits.from_plant(cell.plant)

    def quick(chunk: Plan, previous: tuple[np.ndarray, ...]) -> bool:
        return passes_quickly_cell(
            chunk, plant, limits, previous, 0.001,  # type: ignore[arg-type]
            limit_slack=guard.LIMIT_SLACK, step_slack=guard.STEP_SLACK, abs_slack=guard._ABS_SLACK,
            coupling_tolerance=guard.COUPLING_TOLERANCE,
        )  # fmt: skip

    assert all(quick(c, p) for c, p in chunks)  # the environment's chunks take the quick path
    rng = np.random.default_rng(3)
    size = np.hypot(plant.mover.size_x, plant.mover.size_y)
    verdicts = set()
    for trial in range(40):
        chunk, previous = chunks[trial % len(chunks)]
        position = chunk.position.copy()
        if trial % 2:  # one bound of one MagBot's own checks, as for one MagBot
            (one, _), = _nudged([(Plan(chunk.time, position[:, 2:], chunk.velocity[:, 2:], chunk.acceleration[:, 2:],
                                      np.array([[0, 1]]), chunk.coupled[:, :1]), tuple(p[2:] for p in previous))],
                                1 + int(rng.integers(6)))[-1:]  # fmt: skip
            position[:, 2:] = one.position
            velocity, acceleration = chunk.velocity.copy(), chunk.acceleration.copy()
            velocity[:, 2:], acceleration[:, 2:] = one.velocity, one.acceleration
        else:  # the clearance: MagBot 1 moved rigidly towards MagBot 0, to around either bound
            velocity, acceleration = chunk.velocity, chunk.acceleration
            mid0, mid1 = position[:, :2, :2].mean(axis=1), position[:, 2:, :2].mean(axis=1)
            direction = (mid1 - mid0)[0] / np.linalg.norm((mid1 - mid0)[0])
            centres = position[:, :, :2]
            gap = float(
                np.min([np.linalg.norm(centres[:, a] - centres[:, b], axis=1).min() for a in (0, 1) for b in (2, 3)])
            )
            target = float(rng.choice([size + plant.mover_clearance, plant.mover_clearance + 0.5 * size, size]))
            target += float(rng.choice([-1e-3, -1e-9, 0.0, 1e-9, 1e-3]))
            position[:, 2:, :2] -= (gap - target) * direction
        nudged = Plan(chunk.time, position, velocity, acceleration, chunk.magbots, chunk.coupled)
        q, full = quick(nudged, previous), _full_passes(nudged, previous, monkeypatch, cell)
        assert full or not q, trial
        verdicts.add((q, full))
    assert {(True, True), (False, False)} <= verdicts  # both outcomes were exercised


def test_segment_distance_is_the_distance_between_the_segments() -> None:
    """Against dense sampling of both segments (random, crossing, parallel and collinear ones)."""
    from magbot6d.motion.guard_quick import _segment_distance

    rng = np.random.default_rng(4)
    p = rng.uniform(-1.0, 1.0, (60, 2, 2))
    q = rng.uniform(-1.0, 1.0, (60, 2, 2))
    q[:15, :, 1] = p[:15, :, 1] = 0.3  # collinear (on y = 0.3): apart or overlapping
    q[15:30] = p[15:30] + rng.uniform(-0.5, 0.5, (15, 1, 2))  # parallel
    got = _segment_distance(p, q)
    t = np.linspace(0.0, 1.0, 201)
    for i in range(60):
        a = p[i, 0] + t[:, None] * (p[i, 1] - p[i, 0])
        b = q[i, 0] + t[:, None] * (q[i, 1] - q[i, 0])
        sampled = np.hypot(*(a[:, None] - b[None]).transpose(2, 0, 1)).min()
        assert got[i] <= sampled + 1e-12 and sampled - got[i] <= 0.02, i  # sampling overestimates by <= a step
