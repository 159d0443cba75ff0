"""The online cell planner: tasks arrive while the cell moves; each is planned from the current state.

Prioritised planning in arrival order (Erdmann and Lozano-Perez 1987; Silver 2005 "cooperative A*" with a
space-time reservation table; safe intervals after Phillips and Likhachev 2011): a new task is planned for its
agent from where that agent will be when it is free (``max(now, its last committed tick)``) against everything
planned before it, so nothing already planned (or moving) is disturbed, and then reserved. Every agent ends its
work parked, holding its tiles for ever, so a committed plan never depends on a later one: no deadlock can be
planned. Where a route is blocked by parked (idle) agents, they are first asked to move aside
(:meth:`CellPlanner._move_aside`, a bounded number of rounds: no livelock); a task that still finds no route is
refused with the reason and leaves the plan as it was. :meth:`CellPlanner.plan` lowers the whole schedule to one
:class:`~magbot6d.cell.Plan` and runs the one guard on every sample before returning it.
"""

from __future__ import annotations

import heapq
import math
import random
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from magbot6d.cell import Cell, Plan, Segment
from magbot6d.errors import ConfigError, GuardViolation
from magbot6d.motion.guard import PlanCheck, check_plan
from magbot6d.motion.timing import MotionLimits
from magbot6d.planning.grid import Grid, Shape, Tile, magbot_shape, single_shape
from magbot6d.planning.reservations import FOREVER, Reservations
from magbot6d.planning.sipp import Route, Searcher
from magbot6d.planning.tasks import DropMagBot, MoveMagBot, MoveMover, PickUpMagBot, PlatformMotion, Task, Transport
from magbot6d.planning.timeline import Piece, Timelines

MOVE_ASIDE_ROUNDS = 6
"""Rounds of moving idle agents out of a blocked route before a task is refused."""
ASIDE_TARGETS = 8
"""Parking spots tried per agent asked to move aside (nearest first)."""
ASIDE_DEPTH = 2
"""How deep an agent asked to move aside may itself ask others to (bounded: no livelock)."""
BATCH_ORDERS = 16
"""Orders of priorities tried for tasks that arrive together (:meth:`CellPlanner.submit_many`)."""
PARKED_COST = 4
"""Cost of a tile held by a parked agent on the corridor that moving aside clears (free tiles cost 1)."""


@dataclass
class Agent:
    """Something that moves over the tiles as one body: a free mover, or a MagBot with its two movers."""

    name: str
    shape: Shape
    movers: tuple[int, ...]
    anchor: Tile
    free: int
    """The tick from which it stands idle at ``anchor`` (after all it was given)."""
    magbot: int | None = None
    docked: bool = False
    """A MagBot left at a station: a static obstacle until it is picked up."""
    carriage: int | None = None
    """A MagBot's row in the plan's ``magbots`` (its mover pair): a new one where other movers pick it up."""


@dataclass(frozen=True)
class TaskOutcome:
    """What became of one task: done (with its start and end, s) or refused (with the reason)."""

    index: int
    task: Task
    done: bool
    reason: str
    agent: str | None
    arrival: float
    start: float
    end: float
    plan_ms: float
    """Wall time spent planning it, ms."""
    alone: float
    """Its duration in an empty cell from the same start (s): the fastest it could be done."""
    plan_cpu_ms: float = math.nan
    """CPU time spent planning it, ms (steadier than the wall time on a busy machine)."""

    def to_json(self) -> dict[str, object]:
        return {
            "index": self.index,
            "task": self.task.describe(),
            "done": self.done,
            "reason": self.reason,
            "agent": self.agent,
            "arrival_s": self.arrival,
            "start_s": self.start if self.done else None,
            "end_s": self.end if self.done else None,
            "plan_ms": self.plan_ms,
            "plan_cpu_ms": self.plan_cpu_ms,
        }


class Refused(Exception):
    """A task that cannot be planned; the message is the reason."""


@dataclass(frozen=True)
class Snapshot:
    """What planning a task may change, to put back when it is refused (pieces, phases and pairs are only ever
    appended, so their counts are enough)."""

    table: dict[Tile, list[tuple[int, int, str]]]
    pieces: tuple[int, ...]
    phases: int
    uncoupled: tuple[tuple[tuple[int, int], ...], ...]
    agents: tuple[tuple[Agent, dict[str, object]], ...]
    carriages: int


@dataclass
class CellPlanner:
    """Plans tasks for a cell as they arrive (see the module docstring).

    Args:
        cell: the plant, K movers, the MagBots' mover pairs.
        movers_at: the start tile of every mover that carries no MagBot (index -> tile).
        magbots_at: the anchor (left) tile of every MagBot.
        period: seconds per tick (the plan's sample period).
        sequential: the baseline: every task starts only after all earlier ones ended.
    """

    cell: Cell
    movers_at: dict[int, Tile]
    magbots_at: dict[int, Tile]
    period: float = 0.001
    sequential: bool = False
    limits: MotionLimits = field(init=False)
    grid: Grid = field(init=False)
    agents: list[Agent] = field(init=False)
    table: Reservations = field(init=False)
    timelines: Timelines = field(init=False)
    outcomes: list[TaskOutcome] = field(init=False)
    early: Callable[[Agent, set[Tile], int], bool] | None = field(default=None, init=False)
    """Asked before an idle agent parked on tiles another agent needs is moved aside: plan the agent's next
    task now instead, if that takes it off them; True if it did (:class:`~magbot6d.planning.online.TaskQueue`)."""

    def __post_init__(self) -> None:
        plant = self.cell.plant
        self.limits = MotionLimits.from_plant(plant)
        self.grid = Grid(plant)
        self.search = Searcher(self.grid, self.limits, self.period)
        self.table = Reservations()
        self.outcomes = []
        self._now = 0
        self._planning: set[str] = set()  # agents whose plan is being made now: never moved aside meanwhile
        agents: list[Agent] = []
        for m, pair in enumerate(self.cell.magbots):
            if m not in self.magbots_at:
                raise ConfigError(f"MagBot {m + 1} has no start tile")
            agents.append(Agent(f"MagBot {m + 1}", magbot_shape(plant), pair, self.magbots_at[m], 0, m, carriage=m))
        for k in range(self.cell.movers):
            if self.cell.magbot_of(k) is None:
                if k not in self.movers_at:
                    raise ConfigError(f"mover{k + 1} has no start tile")
                agents.append(Agent(f"mover{k + 1}", single_shape(), (k,), self.movers_at[k], 0))
        start = np.zeros((self.cell.movers, 3))
        held: dict[Tile, str] = {}
        for agent in agents:
            if not self.grid.fits(agent.anchor, agent.shape):
                raise ConfigError(
                    f"{agent.name} starts at tile {list(agent.anchor)}, which is off the tiles or over a hole "
                    f"(a MagBot also needs the tile to its right); the plant has {plant.tiles.columns} x "
                    f"{plant.tiles.rows} tiles"
                )
            for tile in self.grid.covered(agent.anchor, agent.shape):
                if tile in held:
                    raise ConfigError(f"{agent.name} and {held[tile]} both start on tile {list(tile)}")
                held[tile] = agent.name
                self.table.reserve(tile, 0, FOREVER, agent.name)
            start[list(agent.movers)] = self.grid.mover_poses(agent.anchor, agent.shape)
        self.agents = agents
        self.timelines = Timelines(start, uncoupled=[[] for _ in self.cell.magbots])
        self.carriages: list[tuple[int, int]] = list(self.cell.magbots)
        """The plan's ``magbots``: each MagBot's pair, and a new pair for each pick-up by other movers."""
        self.carriage_ids: list[int] = list(range(self.cell.magbot_count))

    def snapshot(self) -> Snapshot:
        return Snapshot(
            {tile: list(entries) for tile, entries in self.table.table.items()},
            tuple(len(p) for p in self.timelines.pieces),
            len(self.timelines.phases),
            tuple(tuple(r) for r in self.timelines.uncoupled),
            tuple((a, dict(vars(a))) for a in self.agents),
            len(self.carriages),
        )

    def restore(self, snap: Snapshot) -> None:
        """Put the plan back as it was at ``snap`` (the agents keep their identity)."""
        self.table.table = {tile: list(entries) for tile, entries in snap.table.items()}
        for pieces, n in zip(self.timelines.pieces, snap.pieces, strict=True):
            del pieces[n:]
        del self.timelines.phases[snap.phases :]
        self.timelines.uncoupled = [list(r) for r in snap.uncoupled]
        self.agents = [a for a, _ in snap.agents]
        for a, fields in snap.agents:
            vars(a).update(fields)
        del self.carriages[snap.carriages :]
        del self.carriage_ids[snap.carriages :]

    # ------------------------------------------------------------------ queries
    def agent(self, name: str) -> Agent:
        for a in self.agents:
            if a.name == name:
                return a
        raise KeyError(name)  # pragma: no cover - internal

    def parked_on(self, tile: Tile) -> Agent | None:
        """The agent whose final parking holds ``tile``, if any."""
        for a in self.agents:
            if tile in self.grid.covered(a.anchor, a.shape):
                return a
        return None

    @property
    def end_tick(self) -> int:
        return max(max(a.free for a in self.agents), self.timelines.end())

    # ------------------------------------------------------------------ tasks
    def submit(self, task: Task, now: float = 0.0, *, keep_planning: bool = False) -> TaskOutcome:
        """Plan ``task`` arriving at ``now`` s from the current state; it is done or refused with the reason."""
        t_arrive = max(self._now, math.ceil(now / self.period - 1e-9))
        self._now = t_arrive
        self.table.forget_before(t_arrive)
        began, began_cpu = time.perf_counter(), time.process_time()
        index = len(self.outcomes)
        before = self.snapshot()
        try:
            if not keep_planning:
                self._planning = set()
            agent, start, end, alone = self._plan(task, t_arrive, index)
            outcome = TaskOutcome(
                index, task, True, "", agent.name, t_arrive * self.period, start * self.period,
                end * self.period, (time.perf_counter() - began) * 1e3, alone * self.period,
                (time.process_time() - began_cpu) * 1e3,
            )  # fmt: skip
        except Refused as exc:
            self.restore(before)  # a refused task leaves the plan as it was (moves aside included)
            outcome = TaskOutcome(
                index, task, False, str(exc), None, t_arrive * self.period, math.nan, math.nan,
                (time.perf_counter() - began) * 1e3, math.nan, (time.process_time() - began_cpu) * 1e3,
            )  # fmt: skip
        self.outcomes.append(outcome)
        return outcome

    def submit_nested(self, task: Task, now: int) -> TaskOutcome:
        """Plan ``task`` at tick ``now`` while another task is being planned (its agent stays where it is)."""
        planning = self._planning
        self._planning = set(planning)
        try:
            return self.submit(task, now * self.period, keep_planning=True)
        finally:
            self._planning = planning

    def submit_many(self, tasks: list[Task], now: float = 0.0) -> list[TaskOutcome]:
        """Plan tasks that arrive together (outcomes in the given order) in the order of priorities that finishes
        them soonest: first an order that lets them pass (an agent standing on another's way goes first, one
        whose goal is on another's way goes after it: priority inheritance on the cheapest corridors; otherwise,
        and to break cycles, the longest first), then :data:`BATCH_ORDERS` - 1 random orders (seeded), each
        planned from the same state; the one with the fewest refusals and the earliest end is kept (random
        restarts of prioritised planning, after Bennewitz et al. 2002), then hill climbing on the priorities from
        it (:mod:`magbot6d.planning.batch`)."""
        orders = [self._batch_order(tasks)]
        rng = random.Random(len(tasks))
        for _ in range(BATCH_ORDERS - 1 if len(tasks) > 1 else 0):
            orders.append(rng.sample(orders[0], len(orders[0])))
        from magbot6d.planning.batch import best_order

        planned = {i: self.submit(tasks[i], now) for i in best_order(self, tasks, now, orders)}
        return [planned[i] for i in range(len(tasks))]

    def _batch_order(self, tasks: list[Task]) -> list[int]:
        ways: dict[int, tuple[set[Tile], set[Tile], set[Tile]]] = {}  # task -> (its way, start tiles, goal tiles)
        for i, task in enumerate(tasks):
            if isinstance(task, MoveMover | MoveMagBot):
                name = f"mover{task.mover + 1}" if isinstance(task, MoveMover) else f"MagBot {task.magbot + 1}"
                agent = next((a for a in self.agents if a.name == name), None)
                if agent is not None and self.grid.fits(task.tile, agent.shape):
                    way = self._corridor(agent, agent.anchor, task.tile, set()) or set()
                    ways[i] = (way, set(self.grid.covered(agent.anchor, agent.shape)),
                               set(self.grid.covered(task.tile, agent.shape)))  # fmt: skip
        before: dict[int, set[int]] = {i: set() for i in range(len(tasks))}  # i must wait for these
        for a, (way_a, _, _) in ways.items():
            for b, (_, start_b, goal_b) in ways.items():
                if a != b and start_b & way_a:
                    before[a].add(b)  # b stands on a's way: b first
                if a != b and goal_b & way_a:
                    before[b].add(a)  # b parks on a's way: a first
        order: list[int] = []
        left = set(range(len(tasks)))
        while left:
            ready = [i for i in left if not before[i] & left] or list(left)  # a cycle: the longest goes first
            pick = max(ready, key=lambda i: (self.estimate(tasks[i]), -i))
            order.append(pick)
            left.remove(pick)
        return order

    def estimate(self, task: Task) -> int:
        """Ticks the task takes in an empty cell from its agent's current spot (transports: from the source;
        platform motions: 0, not known before they are built)."""
        if isinstance(task, MoveMover | MoveMagBot):
            name = f"mover{task.mover + 1}" if isinstance(task, MoveMover) else f"MagBot {task.magbot + 1}"
            try:
                return self.search.heuristic(self.agent(name).anchor, task.tile)
            except KeyError:
                return 0
        if isinstance(task, Transport):
            return self.search.heuristic(task.source, task.target)
        return 0

    def _start_tick(self, agent: Agent, now: int) -> int:
        if self.sequential:
            return max(now, self.end_tick)
        return max(now, agent.free)

    def _plan(self, task: Task, now: int, index: int) -> tuple[Agent, int, int, int]:
        if isinstance(task, MoveMover):
            agent = self._mover_agent(task.mover)
            return self._legs(agent, [(task.tile, 0)], now, index, "move")
        if isinstance(task, MoveMagBot):
            agent = self._magbot_agent(task.magbot, riding=True)
            return self._legs(agent, [(task.tile, 0)], now, index, "move")
        if isinstance(task, Transport):
            dwell = max(1, round(task.dwell / self.period))
            free = [a for a in self.agents if a.magbot is None]  # a docked MagBot's movers too
            if not free:
                raise Refused("no free mover in the cell to carry the product")
            ranked = sorted(free, key=lambda a: self._start_tick(a, now) + self.search.heuristic(a.anchor, task.source))
            last = ""
            for agent in ranked[:3]:
                try:
                    return self._legs(agent, [(task.source, dwell), (task.target, dwell)], now, index, "transport")
                except Refused as exc:
                    last = str(exc)
            raise Refused(last)
        if isinstance(task, PlatformMotion):
            from magbot6d.planning.platform import plan_platform_motion

            agent = self._magbot_agent(task.magbot, riding=True)
            return plan_platform_motion(self, agent, task, now, index)
        if isinstance(task, DropMagBot):
            from magbot6d.planning.docking import plan_drop

            return plan_drop(self, self._magbot_agent(task.magbot, riding=True), task, now, index)
        if isinstance(task, PickUpMagBot):
            from magbot6d.planning.docking import plan_pick_up

            return plan_pick_up(self, self._magbot_agent(task.magbot), task, now, index)
        raise Refused(f"unknown task {task!r}")  # pragma: no cover

    def _mover_agent(self, mover: int) -> Agent:
        if not 0 <= mover < self.cell.movers:
            raise Refused(f"there is no mover{mover + 1} (the cell has {self.cell.movers})")
        for agent in self.agents:
            if agent.name == f"mover{mover + 1}":
                return agent
        carrier = next(a.name for a in self.agents if mover in a.movers)
        raise Refused(f"mover{mover + 1} carries {carrier}; give the MagBot a task instead")

    def _magbot_agent(self, magbot: int, *, riding: bool = False) -> Agent:
        if not 0 <= magbot < self.cell.magbot_count:
            raise Refused(f"there is no MagBot {magbot + 1} (the cell has {self.cell.magbot_count})")
        agent = self.agent(f"MagBot {magbot + 1}")
        if riding and agent.docked:
            raise Refused(f"MagBot {magbot + 1} is left at a station; pick it up first")
        return agent

    # ------------------------------------------------------------------ routes
    def _legs(
        self, agent: Agent, legs: list[tuple[Tile, int]], now: int, index: int, kind: str, depth: int = 0
    ) -> tuple[Agent, int, int, int]:
        """Route ``agent`` through the goals of ``legs`` (tile, ticks to stay; the last one parks), commit."""
        self._planning.add(agent.name)
        for goal, _ in legs:
            if not self.grid.fits(goal, agent.shape):
                raise Refused(f"tile {list(goal)} is off the tiles or over a hole for {agent.name}")
        stuck: set[str] = set()  # agents that could not move aside: routes around them next round
        for _ in range(MOVE_ASIDE_ROUNDS + 1):
            t = self._start_tick(agent, now)
            routes: list[tuple[Route, int]] = []
            anchor, blocked = agent.anchor, None
            for i, (goal, stay) in enumerate(legs):
                need = FOREVER if i == len(legs) - 1 else stay
                route = self._route(agent, anchor, t, goal, need)
                if route is None:
                    blocked = (anchor, goal)
                    break
                routes.append((route, stay))
                anchor, t = goal, route.arrive + stay
            if blocked is None:
                start = routes[0][0].start_tick
                alone = self._alone(agent, legs)
                end = self._commit(agent, routes, index, kind)
                return agent, start, end, alone
            if not self._move_aside(agent, *blocked, now, stuck, depth):
                break
        where = blocked or (agent.anchor, legs[-1][0])
        raise Refused(
            f"no collision-free route for {agent.name} from tile {list(where[0])} to {list(where[1])}: "
            "held by agents that cannot move aside (a MagBot left at a station, or no free parking)"
        )

    def _route(self, agent: Agent, start: Tile, t0: int, goal: Tile, need: int) -> Route | None:
        return self.search.route(self.table, agent.name, agent.shape, start, t0, goal, need=need)

    def _alone(self, agent: Agent, legs: list[tuple[Tile, int]]) -> int:
        ticks, here = 0, agent.anchor
        for goal, stay in legs:
            ticks += self.search.heuristic(here, goal) + stay
            here = goal
        return ticks - legs[-1][1]

    def _commit(self, agent: Agent, routes: list[tuple[Route, int]], index: int, kind: str) -> int:
        """Reserve the routes' tiles, add the movers' pieces, park the agent at the last goal; its end tick."""
        grid = self.grid
        first = routes[0][0]
        self.table.release(agent.name, grid.covered(agent.anchor, agent.shape), first.start_tick)
        sit_from, here = first.start_tick, first.start
        for route, _ in routes:
            for run in route.runs:
                for tile in grid.covered(here, agent.shape):
                    self.table.reserve(tile, sit_from, run.depart + 1, agent.name)
                for tile, lo, hi in self.search.windows(agent.shape, run.start, run.direction, run.profile.hops):
                    self.table.reserve(tile, run.depart + lo, run.depart + hi, agent.name)
                direction = np.array([run.direction[0], run.direction[1], 0.0])
                base = grid.mover_poses(run.start, agent.shape)
                p = run.profile
                for j, mover in enumerate(agent.movers):
                    self.timelines.add(
                        mover,
                        Piece(
                            run.depart,
                            base[j][None] + p.s[:, None] * direction[None],
                            p.v[:, None] * direction[None],
                            p.a[:, None] * direction[None],
                        ),
                    )
                sit_from, here = run.arrive, run.end
        last = routes[-1][0]
        end = last.arrive
        for tile in grid.covered(here, agent.shape):
            self.table.reserve(tile, sit_from, FOREVER, agent.name)
        agent.anchor, agent.free = here, max(end, first.start_tick)
        self.timelines.phases.append(
            Segment(f"task {index + 1}: {kind} {agent.name}", first.start_tick, agent.free + 1)
        )
        return agent.free

    def _move_aside(self, agent: Agent, start: Tile, goal: Tile, now: int, stuck: set[str], depth: int) -> bool:
        """Move the agents parked on the corridor from ``start`` to ``goal`` to the nearest free spots off it
        (once they are idle); True if any moved. Those that cannot move join ``stuck``."""
        corridor = self._corridor(agent, start, goal, stuck)
        if corridor is None:
            return False
        return self.clear(agent, corridor, now, stuck, depth)

    def clear(
        self,
        agent: Agent,
        tiles: set[Tile],
        now: int,
        stuck: set[str],
        depth: int = 0,
        exclude: frozenset[str] = frozenset(),
    ) -> bool:
        """Move every other agent (not in ``exclude``) parked on ``tiles`` to the nearest free spot off them (once
        it is idle); True if any moved. Those that cannot move (a docked MagBot) join ``stuck``."""
        moved = False
        for other in list(self.agents):
            if other is agent or other.name in exclude or not set(self.grid.covered(other.anchor, other.shape)) & tiles:
                continue
            if other.docked or other.name in self._planning:  # it cannot move, or its plan is being made
                stuck.add(other.name)
                continue
            if self.early is not None and self.early(other, tiles, now):  # its own next task takes it away
                moved = True
                continue
            taken = {t for a in self.agents for t in self.grid.covered(a.anchor, a.shape)}
            spots = [
                a for a in self._by_distance(other.shape, other.anchor)
                if not set(self.grid.covered(a, other.shape)) & (tiles | taken)
            ]  # fmt: skip
            for spot in spots[:ASIDE_TARGETS]:
                route = self._route(other, other.anchor, self._start_tick(other, now), spot, FOREVER)
                if route is not None:
                    self._commit(other, [(route, 0)], len(self.outcomes), "move aside")
                    moved = True
                    break
            else:
                if depth < ASIDE_DEPTH and spots:  # it is hemmed in: move others aside for it, once
                    try:
                        self._legs(other, [(spots[0], 0)], now, len(self.outcomes), "move aside", depth + 1)
                        moved = True
                        continue
                    except Refused:
                        pass
                stuck.add(other.name)
        return moved

    def _by_distance(self, shape: Shape, start: Tile) -> list[Tile]:
        """Anchors for ``shape`` in breadth-first order from ``start`` over the tiles (no agents)."""
        seen, order, queue = {start}, [], deque([start])
        while queue:
            a = queue.popleft()
            order.append(a)
            for dc, dr in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                b = (a[0] + dc, a[1] + dr)
                if b not in seen and self.grid.fits(b, shape):
                    seen.add(b)
                    queue.append(b)
        return order[1:]

    def _corridor(self, agent: Agent, start: Tile, goal: Tile, stuck: set[str]) -> set[Tile] | None:
        """The tiles covered along the cheapest path on the grid from ``start`` to ``goal``, where a tile that
        another agent is parked on costs :data:`PARKED_COST` steps (a path through free tiles is preferred, one
        through parked agents moves them aside; one through a MagBot costs twice that, one through an agent in
        ``stuck`` is not taken); None if there is no such path."""
        shape = agent.shape
        parked: dict[Tile, int] = {}
        for other in self.agents:
            if other is not agent:
                weight = -1 if other.name in stuck or other.docked else PARKED_COST * len(other.shape.tiles)
                parked.update({t: weight for t in self.grid.covered(other.anchor, other.shape)})
        cost: dict[Tile, int] = {start: 0}
        prev: dict[Tile, Tile | None] = {start: None}
        heap = [(0, start)]
        while heap:
            c, a = heapq.heappop(heap)
            if c > cost[a]:
                continue
            if a == goal:
                out: set[Tile] = set()
                node: Tile | None = a
                while node is not None:
                    out.update(self.grid.covered(node, shape))
                    node = prev[node]
                return out
            for dc, dr in ((1, 0), (-1, 0), (0, 1), (0, -1)):
                b = (a[0] + dc, a[1] + dr)
                if not self.grid.fits(b, shape):
                    continue
                weights = [parked.get(t, 1) for t in self.grid.covered(b, shape)]
                if min(weights) < 0:
                    continue
                step = max(weights)
                if c + step < cost.get(b, 1 << 30):
                    cost[b], prev[b] = c + step, a
                    heapq.heappush(heap, (c + step, b))
        return None

    # ------------------------------------------------------------------ the plan
    def plan(self, name: str = "cell", *, guard: bool = True) -> tuple[Plan, PlanCheck | None]:
        """The whole schedule as one plan (every mover at rest at the end), checked by the one guard on every
        sample (GuardViolation before it is returned, never a colliding plan)."""
        repaired = len(self.carriages) > self.cell.magbot_count
        ids = tuple(self.carriage_ids) if repaired else None
        plan = self.timelines.lower(self.cell.plant, tuple(self.carriages), self.period, name, self.end_tick + 1, ids)
        if not guard:
            return plan, None
        return plan, check_plan(plan, self.plan_cell)

    @property
    def plan_cell(self) -> Cell:
        """The cell the plan is checked against: with every pair a MagBot rides on in it."""
        if len(self.carriages) == self.cell.magbot_count:
            return self.cell
        return self.cell.with_magbots(tuple(self.carriages), tuple(self.carriage_ids))


def guard_verdict(plan: Plan, cell: Cell) -> tuple[PlanCheck | None, GuardViolation | None]:
    """The guard's verdict on a plan: its summary, or the violation it found."""
    try:
        return check_plan(plan, cell), None
    except GuardViolation as exc:
        return None, exc
