"""Platform motions of a MagBot in the cell: the paper's motions centred on it, or a pose and back.

The MagBot stands at its transport pose (:mod:`magbot6d.planning.grid`); the motion is one platform
trajectory -- a point-to-point move (ruckig) to the motion's first pose, the motion, and a move back -- checked
alone by the one guard's trajectory form (mechanism limits, tiles, the yaw rule, the mover limits) and refused
with the guard's reason if it fails. It holds every tile its movers' footprints and hull come within the
clearance (plus 1 mm) of, for the whole motion, from the earliest tick at which all of them are free; idle
agents parked there are moved aside first.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from magbot6d.cell import Segment
from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.footprints import _corners
from magbot6d.kinematics import Kinematics
from magbot6d.motion.guard import check_trajectory
from magbot6d.motion.motions import circle_sine_z, helix
from magbot6d.motion.timing import point_to_point
from magbot6d.motion.trajectory import PlatformTrajectory, concatenate
from magbot6d.planning.reservations import FOREVER, earliest_start
from magbot6d.planning.tasks import PlatformMotion
from magbot6d.planning.timeline import Piece

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.planning.planner import Agent, CellPlanner

TILE_MARGIN = 0.001
"""Extra margin beyond the clearance when a motion's footprints pick the tiles it holds, m."""


def transport_pose(planner: CellPlanner, agent: Agent) -> np.ndarray:
    """The MagBot's platform pose at its anchor (forward kinematics of its movers there)."""
    movers = planner.grid.mover_poses(agent.anchor, agent.shape)
    pose = Kinematics(planner.cell.plant.platform).forward(tuple(movers[0]), tuple(movers[1]))
    return np.array(pose)


def motion_trajectory(planner: CellPlanner, agent: Agent, task: PlatformMotion) -> PlatformTrajectory:
    """The whole motion from the transport pose back to it, at the planner's period."""
    plant, period = planner.cell.plant, planner.period
    home = transport_pose(planner, agent)
    parts: list[PlatformTrajectory]
    if task.motion is None:
        assert task.pose is not None
        target = home + np.array([task.pose[0], task.pose[1], 0.0, *task.pose[3:]])
        target[2] = task.pose[2]
        there = point_to_point(home, target, plant, period=period, name="to pose")
        parts = [there, PlatformTrajectory.dwell(target, task.hold, period, "hold"),
                 point_to_point(target, home, plant, period=period, name="back")]  # fmt: skip
    else:
        centre = (float(home[0]), float(home[1]))
        if task.motion == "helix":
            motion = helix(plant, centre=centre, period=period)
        else:
            motion = circle_sine_z(plant, centre=centre, period=period)
        parts = [
            point_to_point(home, motion.start_pose, plant, period=period, name="to start"),
            motion,
            point_to_point(motion.end_pose, home, plant, period=period, name="back"),
        ]
    return concatenate(parts, name=task.motion or "pose")


def plan_platform_motion(
    planner: CellPlanner, agent: Agent, task: PlatformMotion, now: int, index: int
) -> tuple[Agent, int, int, int]:
    """Plan ``task`` for the MagBot ``agent`` (see the module docstring); Refused with the reason."""
    from magbot6d.planning.planner import MOVE_ASIDE_ROUNDS, Refused

    first_start = None
    planner._planning.add(agent.name)
    if task.tile is not None and task.tile != agent.anchor:
        _, first_start, _, _ = planner._legs(agent, [(task.tile, 0)], now, index, "move")
    try:
        trajectory = motion_trajectory(planner, agent, task)
        movers = check_trajectory(trajectory, planner.cell.plant)
    except (OutOfWorkspace, ConfigError) as exc:
        raise Refused(f"not a motion this MagBot can make here: {exc}") from None
    grid, spec = planner.grid, planner.cell.plant.mover
    n = movers.position.shape[0]
    xyg = movers.position.reshape(-1, 3)
    corners = _corners(xyg[:, 0], xyg[:, 1], xyg[:, 2], spec).reshape(n, 8, 2)
    tiles = grid.tiles_touched(corners, planner.cell.plant.mover_clearance + TILE_MARGIN)
    off = sorted(t for t in tiles if not grid.has(t))
    if off:
        raise Refused(f"it needs tiles {off} that the plant does not have")
    home_tiles = grid.covered(agent.anchor, agent.shape)
    windows = [(t, 0, n + 1) for t in sorted(tiles)]
    stuck: set[str] = set()
    start = None
    for _ in range(MOVE_ASIDE_ROUNDS + 1):
        t0 = planner._start_tick(agent, now)
        latest = planner.table.free_until(home_tiles, t0, agent.name)
        start = earliest_start(planner.table, windows, t0, min(latest, FOREVER - 1), agent.name)
        if start is not None or not planner.clear(agent, set(tiles), now, stuck):
            break
    if start is None:
        raise Refused(f"the {len(tiles)} tiles it sweeps are not free (held by agents that "
                      "cannot move aside)")  # fmt: skip
    table = planner.table
    table.release(agent.name, home_tiles, start)
    for tile in tiles:
        table.reserve(tile, start, start + n + 1, agent.name)
    for tile in home_tiles:
        table.reserve(tile, start + n - 1, FOREVER, agent.name)
    for j, mover in enumerate(agent.movers):
        planner.timelines.add(
            mover,
            Piece(start, movers.position[:, j], movers.velocity[:, j], movers.acceleration[:, j]),
        )
    agent.free = start + n - 1
    name = f"task {index + 1}: {task.motion or 'pose'} {agent.name}"
    planner.timelines.phases.append(Segment(name, start, agent.free + 1))
    return agent, start if first_start is None else first_start, agent.free, n - 1
