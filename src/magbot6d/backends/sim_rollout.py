"""The simulation backend's fast path: the rows of a setpoint block that need no Python between steps, in C.

:class:`magbot6d.backends.sim.SimBackend` executes each queued block row by row in Python (one
``set_mover_targets`` and ``mj_step`` per physics step). Where nothing has to decide between steps (no ``on_step``
hook such as a docking station's latch state machine) the rows run instead through
:class:`magbot6d.sim.rollout.BlockRollout`, one ``mujoco.rollout`` call for the block, and give the same
:class:`~magbot6d.cell.backend.BackendState` per row. What still runs in Python:

- nothing else where every row of the block passes: its last cycle is stepped on the simulation's own data
  (``BlockRollout.run(..., tail=True)``), so the simulation's derived quantities, e.g. the last step's actuator
  forces, are exactly those the Python loop leaves;
- from the first row that does not clearly pass the checks ``set_mover_targets`` makes per row (finite values,
  the tiles, the mechanism's mover distance and yaw offsets; a margin of 1e-9 of the scalar check's own slack):
  that row and the rest of the block, where the scalar check raises exactly as before;
- a block whose rollout warned or diverged: replayed from its start, which raises the usual error at the first
  failing instant.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.backend import SetpointBlock
from magbot6d.sim.base import SimulationBase
from magbot6d.sim.rollout_inputs import BlockInputs

FloatArray = NDArray[np.float64]

MIN_ROWS = 4
"""Blocks shorter than this run in Python (a rollout call costs about as much as a few Python rows)."""
_MARGIN = 1e-12
"""Rows this close to a bound are left to the scalar check (it decides them, with its own slack)."""


def rows_for_rollout(
    sim: SimulationBase,
    block: SetpointBlock,
    feed_forward: bool,
    steps: int = 1,
    interpolate: bool = False,
) -> int:
    """How many leading rows of ``block`` pass the per-row checks clearly (all of them: ``len(block)``)."""
    n = len(block)
    if n < MIN_ROWS:
        return 0
    if not (feed_forward and interpolate and steps > 1) and _all_clear(sim, block, feed_forward):
        return n
    pos = block.position[:n][:, :, [0, 1, 5]]
    ok = np.isfinite(pos).all(axis=(1, 2))
    coupled = block.is_coupled()[:n]
    if feed_forward:
        vel = block.velocity[:n][:, :, [0, 1, 5]]
        acc = block.acceleration[:n][:, :, [0, 1, 5]]
        ok &= np.isfinite(block.velocity[:n]).all(axis=(1, 2)) & np.isfinite(block.acceleration[:n]).all(axis=(1, 2))
        if block.wrench_feedforward is not None:
            ok &= np.isfinite(block.wrench_feedforward[:n]).all(axis=(1, 2))
        if interpolate:
            for k in range(1, steps):  # the setpoints extrapolated inside a cycle are checked as well
                dt = k * sim.timestep
                ok &= _clear(sim, pos + vel * dt + 0.5 * acc * dt * dt, coupled)
    ok &= _clear(sim, pos, coupled)
    bad = np.flatnonzero(~ok)
    rows = int(bad[0]) if bad.size else n
    return rows if rows >= MIN_ROWS else 0


def _all_clear(sim: SimulationBase, block: SetpointBlock, feed_forward: bool) -> bool:
    """Whether every row of ``block`` passes the checks of :func:`_clear` (and is finite): the same conditions on
    the whole block at once, as extremes (NaN fails every comparison); False sends the block to the per-row test,
    which finds the first row that does not pass."""
    position = block.position
    if not np.isfinite(position).all():
        return False
    if feed_forward:
        ff = block.wrench_feedforward
        if not (np.isfinite(block.velocity).all() and np.isfinite(block.acceleration).all()):
            return False
        if ff is not None and not np.isfinite(ff).all():
            return False
    x, y = position[:, :, 0], position[:, :, 1]
    width, depth = sim._width, sim._depth
    if not (x.min() >= _MARGIN and x.max() <= width - _MARGIN and y.min() >= _MARGIN and y.max() <= depth - _MARGIN):
        return False
    if block.coupled is not None and not bool(np.all(block.coupled)):
        return False  # detached rows skip the mechanism's checks: the per-row test knows which
    dx, dy = x[:, 1] - x[:, 0], y[:, 1] - y[:, 0]
    distance = np.hypot(dx, dy)
    if not (distance.min() >= sim._d_min + _MARGIN and distance.max() <= sim._d_max - _MARGIN):
        return False
    heading = np.arctan2(dy, dx)
    offset = np.abs((position[:, :, 5] - heading[:, None] + np.pi) % (2.0 * np.pi) - np.pi)
    return bool((offset.max(axis=0) <= np.asarray(sim._yaw_offset_max) - _MARGIN).all())


def _clear(sim: SimulationBase, pos: FloatArray, coupled: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """(n,) rows of (n, 2, 3) mover setpoints clearly on the tiles and, where coupled, within the mechanism."""
    with np.errstate(invalid="ignore"):
        x, y = pos[:, :, 0], pos[:, :, 1]
        width, depth = sim._width, sim._depth
        ok = ((x >= _MARGIN) & (x <= width - _MARGIN) & (y >= _MARGIN) & (y <= depth - _MARGIN)).all(axis=1)
        dx, dy = x[:, 1] - x[:, 0], y[:, 1] - y[:, 0]
        distance = np.hypot(dx, dy)
        heading = np.arctan2(dy, dx)
        mech = (distance >= sim._d_min + _MARGIN) & (distance <= sim._d_max - _MARGIN)
        for k in range(2):
            offset = np.abs((pos[:, k, 2] - heading + np.pi) % (2.0 * np.pi) - np.pi)
            mech &= offset <= sim._yaw_offset_max[k] - _MARGIN
    out: NDArray[np.bool_] = ok & np.isfinite(pos).all(axis=(1, 2)) & (mech | ~coupled)
    return out


def free_rows_for_rollout(sim: SimulationBase, block: SetpointBlock, columns: list[int], steps: int) -> int:
    """How many leading rows of ``block`` pass the checks ``set_free_mover_target`` makes per physics step for the
    free movers in ``columns`` (finite, clearly on the tiles; the setpoint extrapolated inside a cycle too)."""
    n = len(block)
    pos = block.position[:n, columns][:, :, [0, 1, 5]]
    vel = block.velocity[:n, columns][:, :, [0, 1, 5]]
    acc = block.acceleration[:n, columns]
    ok = np.isfinite(pos).all(axis=(1, 2)) & np.isfinite(vel).all(axis=(1, 2)) & np.isfinite(acc).all(axis=(1, 2))
    if block.wrench_feedforward is not None:
        ok &= np.isfinite(block.wrench_feedforward[:n, columns]).all(axis=(1, 2))
    with np.errstate(invalid="ignore"):
        for k in range(steps):
            dt = k * sim.timestep
            p = pos + vel * dt + 0.5 * acc[:, :, [0, 1, 5]] * dt * dt
            x, y = p[:, :, 0], p[:, :, 1]
            on = (x >= _MARGIN) & (x <= sim._width - _MARGIN) & (y >= _MARGIN) & (y <= sim._depth - _MARGIN)
            ok &= on.all(axis=1) & np.isfinite(p).all(axis=(1, 2))
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else n


def block_inputs(
    block: SetpointBlock, rows: int, wrench: FloatArray | None, feed_forward: bool, steps: int, interpolate: bool
) -> BlockInputs:
    """The first ``rows`` rows of ``block`` as :class:`BlockInputs` (what the Python loop would command)."""
    position = np.ascontiguousarray(block.position[:rows][:, :, [0, 1, 5]], dtype=float)
    if not feed_forward:
        return BlockInputs(position, None, None, None, steps, False)
    velocity = np.ascontiguousarray(block.velocity[:rows][:, :, [0, 1, 5]], dtype=float)
    acceleration = np.ascontiguousarray(block.acceleration[:rows], dtype=float)
    return BlockInputs(position, velocity, acceleration, wrench, steps, interpolate)
