"""Dropping a MagBot at a docking station and picking it up again, inside the cell.

The manoeuvres are the project's own (:mod:`magbot6d.motion.docking`: approach, insert, release, slide out,
retreat; and back), each checked by the one guard's manoeuvre form when it is built. A station on tile (c, r)
holds the platform over the edge between tiles (c, r) and (c + 1, r); the MagBot comes from its transport pose
one row in front, (c, r - 1), and its movers end free on tiles (c - 1, r - 1) and (c + 2, r - 1), beside the
spot they left. While a manoeuvre runs it holds every tile its movers' footprints and hull come near (as a
platform motion, :mod:`magbot6d.planning.platform`); the docked MagBot holds the station's two tiles until it is
picked up (a static obstacle that never moves aside); between the two it does not ride on its movers (the
plan's ``coupled`` is False).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from magbot6d.cell import Segment, Station
from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.footprints import _corners
from magbot6d.motion.docking import DockingParameters, MoverPlan, as_plan, drop_off, mover_phase, pick_up
from magbot6d.planning.grid import Tile, single_shape
from magbot6d.planning.platform import TILE_MARGIN, transport_pose
from magbot6d.planning.reservations import FOREVER, earliest_start
from magbot6d.planning.tasks import DropMagBot, PickUpMagBot
from magbot6d.planning.timeline import Piece

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell import Plan
    from magbot6d.planning.planner import Agent, CellPlanner


def station_of(planner: CellPlanner, tile: Tile) -> Station:
    s = planner.grid.tile
    return Station((tile[0] + 1) * s, (tile[1] + 0.5) * s, 0.0, Station(0.0, 0.0).z_hold)


def docking_stations(planner: CellPlanner) -> tuple[Station, ...]:
    """The stations at which the planner's done tasks leave a MagBot, in the order of their first drop: the
    cell a backend must build for the plan (its forks and spring-pin latches, :mod:`magbot6d.sim.docking`)."""
    from magbot6d.planning.tasks import DropMagBot

    tiles: list[Tile] = []
    for outcome in planner.outcomes:
        if outcome.done and isinstance(outcome.task, DropMagBot) and outcome.task.station not in tiles:
            tiles.append(outcome.task.station)
    return tuple(station_of(planner, tile) for tile in tiles)


def _spots(tile: Tile) -> tuple[Tile, Tile, Tile]:
    """(the MagBot's anchor in front of the station, mover 1's free tile, mover 2's free tile)."""
    c, r = tile
    return (c, r - 1), (c - 1, r - 1), (c + 2, r - 1)


def _reserve(
    planner: CellPlanner, plan: Plan, owners: frozenset[str], now_tick: int, index: int
) -> tuple[int, set[Tile]]:
    """The earliest tick from ``now_tick`` at which every tile the manoeuvre comes near is free (moving idle agents
    aside), and those tiles; Refused if there is none."""
    from magbot6d.planning.planner import MOVE_ASIDE_ROUNDS, Refused

    grid, spec = planner.grid, planner.cell.plant.mover
    n = len(plan)
    xyg = plan.position[:, :, [0, 1, 5]].reshape(-1, 3)
    corners = _corners(xyg[:, 0], xyg[:, 1], xyg[:, 2], spec).reshape(n, 8, 2)
    tiles = set(grid.tiles_touched(corners, planner.cell.plant.mover_clearance + TILE_MARGIN))
    off = sorted(t for t in tiles if not grid.has(t))
    if off:
        raise Refused(f"the manoeuvre needs tiles {off} that the plant does not have")
    windows = [(t, 0, n + 1) for t in sorted(tiles)]
    stuck: set[str] = set(owners)
    me = planner.agent(sorted(owners)[0])
    for _ in range(MOVE_ASIDE_ROUNDS + 1):
        start = earliest_start(planner.table, windows, now_tick, FOREVER - 1, owners)
        if start is not None:
            return start, tiles
        if not planner.clear(me, tiles - set(), now_tick, stuck, exclude=owners):
            break
    raise Refused(f"the {len(tiles)} tiles the manoeuvre sweeps are not free (held by agents that cannot move aside)")


def _lay(planner: CellPlanner, plan: Plan, movers: tuple[int, ...], start: int) -> None:
    for j, mover in enumerate(movers):
        planner.timelines.add(
            mover,
            Piece(start, plan.position[:, j][:, [0, 1, 5]], plan.velocity[:, j][:, [0, 1, 5]],
                  plan.acceleration[:, j][:, [0, 1, 5]]),
        )  # fmt: skip


def plan_drop(
    planner: CellPlanner, agent: Agent, task: DropMagBot, now: int, index: int
) -> tuple[Agent, int, int, int]:
    from magbot6d.planning.planner import Agent, Refused

    assert agent.magbot is not None
    front, left, right = _spots(task.station)
    grid = planner.grid
    if not all(grid.has(t) for t in (front, (front[0] + 1, front[1]), left, right, task.station)):
        raise Refused(f"a station on tile {list(task.station)} needs the tiles from {list(left)} to "
                      f"{[right[0], task.station[1]]} (one row in front, one column each side)")  # fmt: skip
    first = None
    planner._planning.add(agent.name)
    if agent.anchor != front:
        _, first, _, _ = planner._legs(agent, [(front, 0)], now, index, "to the station")
    station = station_of(planner, task.station)
    plant, period = planner.cell.plant, planner.period
    try:
        manoeuvre = drop_off(transport_pose(planner, agent), station, plant, period=period)
        free_at = grid.mover_poses(left, single_shape())[0], grid.mover_poses(right, single_shape())[0]
        limits = DockingParameters().limits(plant, False)
        manoeuvre.add(mover_phase("to the tiles", manoeuvre.end, np.array(free_at), limits, period))
        plan = as_plan(manoeuvre, plant)
    except (OutOfWorkspace, ConfigError) as exc:
        raise Refused(f"the drop-off cannot be planned here: {exc}") from None
    start, tiles = _reserve(planner, plan, frozenset({agent.name}), planner._start_tick(agent, now), index)
    n = len(plan)
    table = planner.table
    table.release(agent.name, grid.covered(agent.anchor, agent.shape), start)
    for tile in tiles:  # up to the last sample, from which the movers hold their own tiles
        table.reserve(tile, start, start + n - 1, agent.name)
    station_tiles = (task.station, (task.station[0] + 1, task.station[1]))
    for tile in station_tiles:
        table.reserve(tile, start + n - 1, FOREVER, agent.name)
    _lay(planner, plan, agent.movers, start)
    released = start + int(np.argmin(plan.coupled[:, 0]))
    assert agent.carriage is not None
    planner.timelines.uncoupled[agent.carriage].append((released, FOREVER))
    end = start + n - 1
    for mover, tile in zip(agent.movers, (left, right), strict=True):
        name = f"mover{mover + 1}"
        table.reserve(tile, end, FOREVER, name)
        planner.agents.append(Agent(name, single_shape(), (mover,), tile, end))
    agent.anchor, agent.free, agent.docked = task.station, end, True
    planner.timelines.phases.append(Segment(f"task {index + 1}: drop {agent.name}", start, end + 1))
    return agent, start if first is None else first, end, n - 1


PICK_UP_PAIRS = 3
"""Pairs of free movers tried for a pick-up (the quickest first) before it is refused."""


def _pick_up_pairs(planner: CellPlanner, agent: Agent, task: PickUpMagBot, now: int) -> list[tuple[Agent, Agent]]:
    """The pairs of free movers (mover 1, mover 2) to try for picking ``agent`` up: the task's, or the
    :data:`PICK_UP_PAIRS` that could stand on the two spots beside the station first (each from where and when it
    comes free, alone)."""
    from magbot6d.planning.planner import Refused

    _, left, right = _spots(agent.anchor)
    free = {a.name: a for a in planner.agents if a.magbot is None}
    if task.movers is not None:
        chosen = []
        for k in task.movers:
            mover = free.get(f"mover{k + 1}")
            if mover is None:
                raise Refused(f"mover{k + 1} is not a free mover (it carries a MagBot, or the cell has no such mover)")
            chosen.append(mover)
        return [(chosen[0], chosen[1])]
    if len(free) < 2:
        raise Refused(f"{agent.name} needs two free movers to pick it up; the cell has {len(free)}")

    def ready(mover: Agent, spot: Tile) -> int:
        return planner._start_tick(mover, now) + planner.search.heuristic(mover.anchor, spot)

    movers = sorted(free.values(), key=lambda a: a.name)
    pairs = [(a, b) for a in movers for b in movers if a is not b]
    pairs.sort(key=lambda ab: (max(ready(ab[0], left), ready(ab[1], right)), ready(ab[0], left) + ready(ab[1], right)))
    assert agent.carriage is not None
    own = tuple(free.get(f"mover{k + 1}") for k in planner.carriages[agent.carriage])
    tried = pairs[:PICK_UP_PAIRS]
    if own[0] is not None and own[1] is not None and (own[0], own[1]) not in tried:
        tried.append((own[0], own[1]))  # its own pair last: a plan every backend can run
    return tried


def plan_pick_up(
    planner: CellPlanner, agent: Agent, task: PickUpMagBot, now: int, index: int
) -> tuple[Agent, int, int, int]:
    """Pick the docked MagBot ``agent`` up with two free movers (:func:`_pick_up_pairs`). Where they are not
    its pair in the plan so far, the MagBot gets a new row in the plan's ``magbots`` (a new carriage, its
    ``magbot_ids`` the same MagBot), coupled from the moment the movers are seated in its rails."""
    from magbot6d.planning.planner import Refused

    assert agent.magbot is not None and agent.carriage is not None
    if not agent.docked:
        raise Refused(f"{agent.name} is not at a station (it rides on its movers)")
    last = ""
    for movers in _pick_up_pairs(planner, agent, task, now):
        snap, planning = planner.snapshot(), set(planner._planning)
        try:
            return _pick_up_with(planner, agent, list(movers), now, index)
        except Refused as exc:  # the next pair, from the plan as it was
            planner.restore(snap)
            planner._planning = planning
            last = str(exc)
    raise Refused(last)


def _pick_up_with(
    planner: CellPlanner, agent: Agent, movers: list[Agent], now: int, index: int
) -> tuple[Agent, int, int, int]:
    from magbot6d.planning.planner import Refused

    assert agent.magbot is not None and agent.carriage is not None
    front, left, right = _spots(agent.anchor)
    planner._planning.update({agent.name, *(m.name for m in movers)})
    first = None
    for mover, tile in zip(movers, (left, right), strict=True):
        if mover.anchor != tile:
            _, s, _, _ = planner._legs(mover, [(tile, 0)], now, index, "to the station")
            first = s if first is None else min(first, s)
    station = station_of(planner, agent.anchor)
    plant, period = planner.cell.plant, planner.period
    grid = planner.grid
    try:
        from magbot6d.motion.docking import retreat_movers

        limits = DockingParameters().limits(plant, False)
        at = np.array([grid.mover_poses(left, single_shape())[0], grid.mover_poses(right, single_shape())[0]])
        manoeuvre = MoverPlan("pick_up", period=period)
        manoeuvre.add(mover_phase("to the forks", at, retreat_movers(plant, station), limits, period))
        home = transport_pose(planner, _front_agent(agent, front))
        manoeuvre.extend(pick_up(retreat_movers(plant, station), station, plant, end_pose=home, period=period))
        plan = as_plan(manoeuvre, plant)
    except (OutOfWorkspace, ConfigError) as exc:
        raise Refused(f"the pick-up cannot be planned here: {exc}") from None
    owners = frozenset({agent.name, *(m.name for m in movers)})
    t0 = max(now, agent.free, *(m.free for m in movers))
    start, tiles = _reserve(planner, plan, owners, t0, index)
    n = len(plan)
    table = planner.table
    for who in (agent, *movers):
        table.release(who.name, grid.covered(who.anchor, who.shape), start)
    for tile in tiles:
        table.reserve(tile, start, start + n + 1, agent.name)
    end = start + n - 1
    for tile in grid.covered(front, agent.shape):
        table.reserve(tile, end, FOREVER, agent.name)
    pair = (movers[0].movers[0], movers[1].movers[0])
    _lay(planner, plan, pair, start)
    seated = start + int(np.argmax(plan.coupled[:, 0]))
    if pair == planner.carriages[agent.carriage]:  # its own movers: the same row of magbots rides again
        ranges = planner.timelines.uncoupled[agent.carriage]
        lo, _ = ranges.pop()
        ranges.append((lo, seated))
    else:  # other movers: a new row of magbots for this MagBot, riding from the moment they are seated
        agent.carriage = len(planner.carriages)
        planner.carriages.append(pair)
        planner.carriage_ids.append(agent.magbot)
        planner.timelines.uncoupled.append([(0, seated)])
    for m in movers:
        planner.agents.remove(m)
    agent.anchor, agent.free, agent.docked, agent.movers = front, end, False, pair
    planner.timelines.phases.append(Segment(f"task {index + 1}: pick up {agent.name}", start, end + 1))
    return agent, start if first is None else first, end, n - 1


def _front_agent(agent: Agent, front: Tile) -> Agent:
    from dataclasses import replace

    return replace(agent, anchor=front)
