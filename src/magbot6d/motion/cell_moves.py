"""Simple whole-cell plans made of independent moves: a MagBot's platform transfer, a free mover's straight line,
side by side in one :class:`~magbot6d.cell.plan.Plan` (each column held at rest after its own end).

For exercising a cell's backends (tests, ``benchmarks/bench_cell_backends.py``) and for hand-made cell motions whose
movers stay apart by construction; nothing here avoids collisions: the one guard
(:func:`magbot6d.motion.guard.check_plan`) checks every plan before it runs; tasks, timing around each other and
collision avoidance are a cell planner's job.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.plan import Plan
from magbot6d.geometry import Plant
from magbot6d.motion.motions import transfer
from magbot6d.motion.timing import sample_unit_profile, unit_profile

FloatArray = NDArray[np.float64]
Columns = tuple[FloatArray, FloatArray, FloatArray]


def mover_line(
    start: Sequence[float],
    end: Sequence[float],
    plant: Plant,
    *,
    period: float = 0.001,
    speed: float = 0.5,
    accel: float = 3.0,
    jerk: float = 50.0,
) -> Columns:
    """(n, 1, 6) position, velocity, acceleration of one free mover moving straight from x-y ``start`` to ``end``,
    rest to rest, jerk-limited (ruckig)."""
    p0 = np.array([start[0], start[1], plant.platform.flight_height, 0.0, 0.0, 0.0])
    p1 = np.array([end[0], end[1], plant.platform.flight_height, 0.0, 0.0, 0.0])
    length = float(np.hypot(*(p1[:2] - p0[:2])))
    _, profile = unit_profile(speed / length, accel / length, jerk / length, period, "mover line")
    _, s, ds, dds = sample_unit_profile(profile, period)
    d = p1 - p0
    return (p0 + s[:, None] * d)[:, None], (ds[:, None] * d)[:, None], (dds[:, None] * d)[:, None]


def magbot_move(start: Sequence[float], end: Sequence[float], plant: Plant, period: float = 0.001) -> Columns:
    """(n, 2, 6) setpoints of a MagBot's two movers for a platform transfer ``start`` -> ``end`` (m, rad)."""
    block = transfer(start, end, plant, period=period).to_setpoints(plant)
    return block.position, block.velocity, block.acceleration


def side_by_side(
    columns: Sequence[Columns], magbots: Sequence[tuple[int, int]], period: float = 0.001, hold: float = 0.0
) -> Plan:
    """One plan of the movers' columns side by side (in mover order), each held at rest after its own end, and all
    for ``hold`` seconds more after the last one ends; ``magbots`` names the MagBots' mover pairs (coupled in every
    row)."""
    n = max(len(c[0]) for c in columns) + max(0, round(hold / period))

    def pad(values: FloatArray, rate: bool) -> FloatArray:
        out = np.repeat(values[-1:], n, axis=0)
        out[: len(values)] = values
        if rate:
            out[len(values) :] = 0.0
        return out

    pos = np.concatenate([pad(c[0], False) for c in columns], axis=1)
    vel = np.concatenate([pad(c[1], True) for c in columns], axis=1)
    acc = np.concatenate([pad(c[2], True) for c in columns], axis=1)
    pairs = np.array(magbots, dtype=np.intp).reshape(-1, 2)
    return Plan(
        np.arange(n, dtype=np.float64) * period,
        pos,
        vel,
        acc,
        pairs,
        np.ones((n, len(pairs)), bool),
        name="side by side",
    )
