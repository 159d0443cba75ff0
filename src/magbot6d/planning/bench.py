"""Random feasible cells and online streams of random tasks, and what the planner made of them.

``cell bench`` and ``benchmarks/bench_cell.py`` run :func:`run_stream`: a random cell (K movers, M MagBots on
C x R tiles, seeded), T random tasks arriving one after another while the cell moves (a closed
loop: a new task whenever one of the last ones is done, see :func:`run_stream`), each planned online at its
arrival; then the same tasks, in the same order, by the sequential planner (each task only after all earlier
ones ended), and the one guard on the
final plan. A random task moves a random agent to a random spot that no other agent is parked on (so it is
feasible: parked agents are moved aside where they block); with MagBots, a share of the tasks are platform
motions, at a spot away from the edges where the motion stays on the tiles.
"""

from __future__ import annotations

import math
import random
import statistics
import time
from collections.abc import Sequence
from dataclasses import dataclass

from magbot6d.cell import Cell, Plan
from magbot6d.cell.plan import nan_to_none
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant, TileLayout
from magbot6d.motion.guard import PlanCheck
from magbot6d.planning.grid import Grid, Tile, magbot_shape
from magbot6d.planning.online import TaskQueue
from magbot6d.planning.planner import Agent, CellPlanner, TaskOutcome, guard_verdict
from magbot6d.planning.tasks import MoveMagBot, MoveMover, PlatformMotion, Task

IN_FLIGHT = 2
"""Tasks per agent the closed-loop stream keeps ahead of the cell."""
PLATFORM_SHARE = 0.1
"""Share of a MagBot's random tasks that are platform motions."""


def random_cell(
    movers: int, magbots: int, columns: int, rows: int, seed: int
) -> tuple[Cell, dict[int, Tile], dict[int, Tile]]:
    """A cell of ``movers`` movers, the first ``2 magbots`` of them paired into MagBots, placed at random."""
    if movers < 1 or magbots < 0 or 2 * magbots > movers:
        raise ConfigError(f"--movers {movers} --magbots {magbots}: need at least one mover and two per MagBot")
    plant = Plant(tiles=TileLayout(columns, rows), name=f"{columns} x {rows} tiles")
    if movers - magbots > 0.75 * columns * rows:
        raise ConfigError(
            f"{movers} movers ({magbots} MagBots) on {columns} x {rows} tiles leave too little room to move; "
            f"use at most {int(0.75 * columns * rows) + magbots} movers or more tiles"
        )
    rng = random.Random(seed)
    grid = Grid(plant)
    taken: set[Tile] = set()
    magbots_at: dict[int, Tile] = {}
    shape = magbot_shape(plant)
    for m in range(magbots):
        spots = [a for a in grid.anchors(shape) if not set(grid.covered(a, shape)) & taken]
        if not spots:
            raise ConfigError(f"no room for MagBot {m + 1} on {columns} x {rows} tiles")
        a = rng.choice(spots)
        magbots_at[m] = a
        taken.update(grid.covered(a, shape))
    movers_at: dict[int, Tile] = {}
    free = [t for t in sorted(grid.tiles) if t not in taken]
    rng.shuffle(free)
    for k in range(2 * magbots, movers):
        movers_at[k] = free.pop()
    pairs = tuple((2 * m, 2 * m + 1) for m in range(magbots))
    return Cell(plant, movers, pairs, name=plant.name), movers_at, magbots_at


def random_task(
    planner: CellPlanner,
    rng: random.Random,
    agent: Agent | None = None,
    batch: Sequence[Task] = (),
    platform_share: float = PLATFORM_SHARE,
) -> Task:
    """A feasible random task for the planner's current state (see the module docstring), for ``agent`` (default
    a random one); its goal is not where another agent stands nor the goal of a task in ``batch``."""
    agent = rng.choice(planner.agents) if agent is None else agent
    grid = planner.grid
    taken = {t for a in planner.agents if a is not agent for t in grid.covered(a.anchor, a.shape)}
    for other in batch:
        if isinstance(other, MoveMover):
            taken.add(other.tile)
        elif isinstance(other, MoveMagBot):
            taken.update(grid.covered(other.tile, magbot_shape(planner.cell.plant)))
    spots = [
        a for a in grid.anchors(agent.shape) if a != agent.anchor and not set(grid.covered(a, agent.shape)) & taken
    ]
    if agent.magbot is not None and rng.random() < platform_share:
        # the paper's motions reach 420 mm along x and 200 mm along y from the MagBot's centre: away from the edge
        columns, rows = planner.cell.plant.tiles.columns, planner.cell.plant.tiles.rows
        inner = [a for a in [agent.anchor, *spots] if 1 <= a[0] <= columns - 3 and 1 <= a[1] <= rows - 2]
        if inner:
            motion = rng.choice(("circle_sine_z", "helix", None))
            pose = None if motion is not None else (0.02, -0.01, 0.25, 0.01, -0.01, 0.0)
            return PlatformMotion(agent.magbot, motion, pose, tile=rng.choice(inner))
    goal = rng.choice(spots) if spots else agent.anchor
    if agent.magbot is not None:
        return MoveMagBot(agent.magbot, goal)
    return MoveMover(agent.movers[0], goal)


def one_per_agent(planner: CellPlanner, rng: random.Random, tasks: int, platform_share: float) -> list[Task]:
    """Random tasks for ``tasks`` random agents (one each, at most all), their goals apart (:func:`random_task`)."""
    batch: list[Task] = []
    for agent in rng.sample(planner.agents, min(tasks, len(planner.agents))):
        batch.append(random_task(planner, rng, agent, batch, platform_share))
    return batch


def random_batch(
    movers: int, magbots: int, columns: int, rows: int, seed: int
) -> tuple[Cell, dict[int, Tile], dict[int, Tile], list[Task]]:
    """The cell and the one move per agent that ``run_stream(..., tasks=agents, seed, arrival_gap=0.0,
    platform_share=0.0)`` plans: for :func:`magbot6d.planning.certificate.certify` without planning it."""
    cell, movers_at, magbots_at = random_cell(movers, magbots, columns, rows, seed)
    planner = CellPlanner(cell, movers_at, magbots_at)
    batch = one_per_agent(planner, random.Random(seed + 1), len(planner.agents), 0.0)
    return cell, movers_at, magbots_at, batch


@dataclass
class StreamResult:
    """The measures of one stream (see :meth:`to_json`)."""

    cell: Cell
    outcomes: list[TaskOutcome]
    """The last attempt at each task of the stream."""
    attempts: list[TaskOutcome]
    """Every planning attempt (a deferred task is tried again), in order: the planning times."""
    sequential: list[TaskOutcome]
    plan: Plan
    check: PlanCheck | None
    violation: str | None
    makespan: float
    sequential_makespan: float
    lower_bound: float
    """The issue's lower bound: the longest single task alone (s)."""
    guard_s: float
    arrival_gap: float
    refused_first: int = 0
    """Tasks refused at their arrival (then offered once more at the end of the stream)."""
    busiest_agent: float = 0.0
    """A tighter lower bound: the busiest agent's tasks alone, back to back (s); an agent does one task at a time,
    so no plan ends before it, and where one agent has a chain of tasks it is far above the longest task."""

    def to_json(self) -> dict[str, object]:
        times = [o.plan_ms for o in self.attempts]
        cpu = [o.plan_cpu_ms for o in self.attempts]
        done = sum(o.done for o in self.outcomes)
        return {
            "movers": self.cell.movers,
            "magbots": self.cell.magbot_count,
            "tiles": [self.cell.plant.tiles.columns, self.cell.plant.tiles.rows],
            "tasks": len(self.outcomes),
            "tasks_done": done,
            "tasks_refused_at_arrival": self.refused_first,
            "tasks_refused": [o.to_json() for o in self.outcomes if not o.done][:20],
            "collisions": 0 if self.violation is None else 1,
            "guard": {"ok": self.violation is None, "violation": self.violation, "seconds": self.guard_s},
            "min_clearance_mm": None if self.check is None or self.check.min_clearance is None
            else self.check.min_clearance * 1e3,
            "plan_time_ms": {
                "median": statistics.median(times) if times else None,
                "p99": _quantile(times, 0.99),
                "max": max(times) if times else None,
            },
            "plan_cpu_ms": {"median": statistics.median(cpu) if cpu else None, "p99": _quantile(cpu, 0.99)},
            "makespan_s": self.makespan,
            "sequential_makespan_s": nan_to_none(self.sequential_makespan),
            "sequential_tasks_done": sum(o.done for o in self.sequential),
            "throughput_vs_sequential": nan_to_none(self.sequential_makespan / self.makespan)
            if self.makespan > 0 else None,
            "lower_bound_s": self.lower_bound,
            "makespan_vs_lower_bound": self.makespan / self.lower_bound if self.lower_bound > 0 else None,
            "lower_bound_busiest_agent_s": self.busiest_agent,
            "makespan_vs_busiest_agent": self.makespan / self.busiest_agent if self.busiest_agent > 0 else None,
            "arrival_gap_s": self.arrival_gap,
            "plan_rows": len(self.plan),
            "plan_period_s": self.plan.period,
        }  # fmt: skip


def _quantile(values: list[float], q: float) -> float | None:
    if not values:
        return None
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, math.ceil(q * len(ordered)) - 1)]


def run_stream(
    movers: int,
    magbots: int,
    columns: int,
    rows: int,
    tasks: int,
    seed: int,
    *,
    period: float = 0.01,
    arrival_gap: float | None = None,
    sequential: bool = True,
    platform_share: float = PLATFORM_SHARE,
    queued: bool = True,
) -> StreamResult:
    """Plan ``tasks`` random tasks online in a random cell; the sequential baseline and the guard on the plan.

    ``platform_share``: the share of a MagBot's tasks that are platform motions.
    ``queued``: a task for a busy agent waits for it and is planned when it comes free
    (:class:`~magbot6d.planning.online.TaskQueue`); False plans every task at its arrival.
    ``arrival_gap``: seconds between arrivals; the default is a closed loop: tasks arrive quickly (0.1 s over
    the number of agents apart) but never more than :data:`IN_FLIGHT` per agent ahead of the cell (task i
    arrives once task i - IN_FLIGHT x agents is done), so the makespan measures throughput and the queue stays
    short; 0 gives one task per agent all at once. The sequential baseline gets every task at time 0
    (the most favourable case for it).
    """
    cell, movers_at, magbots_at = random_cell(movers, magbots, columns, rows, seed)
    online = CellPlanner(cell, movers_at, magbots_at, period=period)
    in_flight = IN_FLIGHT * len(online.agents)
    gap = 0.1 / in_flight if arrival_gap is None else arrival_gap
    rng = random.Random(seed + 1)
    stream: list[tuple[Task, float]] = []
    if gap == 0.0:  # all at once: one task per agent at most, planned longest first
        batch = one_per_agent(online, rng, tasks, platform_share)
        stream = [(task, 0.0) for task in batch]
        online.submit_many(batch, 0.0)
    # a task refused when it was planned (no route through the cell as it was then) waits and is offered again,
    # one at each later arrival (the oldest first) and all once more at the end
    queue = TaskQueue(online) if queued else None
    outcomes: dict[int, TaskOutcome] = {}
    tickets: dict[int, int] = {}  # stream index -> its latest ticket in the queue
    retry: list[int] = []
    refused_first = 0

    def record(i: int, outcome: TaskOutcome) -> None:
        nonlocal refused_first
        outcomes[i] = outcome
        if not outcome.done:
            refused_first += i not in seen_refused
            seen_refused.add(i)
            retry.append(i)

    def offer(i: int, at: float) -> None:
        if queue is None:
            record(i, online.submit(stream[i][0], at))
        else:
            tickets[i] = queue.offer(stream[i][0], at)

    def settle() -> None:  # the outcomes of the queued tasks planned so far
        if queue is not None:
            for i, ticket in list(tickets.items()):
                if ticket in queue.results:
                    del tickets[i]
                    record(i, queue.results[ticket])

    seen_refused: set[int] = set()
    at = 0.0
    for i in range(tasks if gap > 0.0 else 0):
        at = i * gap
        if arrival_gap is None and i >= in_flight:  # closed loop: a new task when one of the last ones is done
            j = i - in_flight
            earlier = outcomes.get(j) if queue is None or j not in tickets else queue.resolve(tickets[j])
            at = max(at, earlier.end if earlier is not None and earlier.done else at)
        if queue is not None:
            queue.advance(at)
        settle()
        waiting = queue.queued if queue is not None else []
        task = random_task(online, rng, batch=waiting, platform_share=platform_share)
        stream.append((task, at))
        offer(i, at)
        if retry:
            j = retry.pop(0)
            offer(j, at)
        settle()
    if queue is not None:
        queue.finish()
    settle()
    last, retry = retry, []
    for j in last:  # the last chance, once the stream has ended
        offer(j, at)
    if queue is not None:
        queue.finish()
    settle()
    if gap == 0.0:
        outcomes = dict(enumerate(online.outcomes))
    final = [outcomes[i] for i in sorted(outcomes)]
    attempts = list(online.outcomes)
    plan, _ = online.plan(f"bench K{movers} M{magbots} {columns}x{rows} seed {seed}", guard=False)
    began = time.perf_counter()
    check, violation = guard_verdict(plan, online.plan_cell)
    guard_s = time.perf_counter() - began
    seq_outcomes: list[TaskOutcome] = []
    seq_makespan = math.nan
    if sequential:
        base = CellPlanner(cell, movers_at, magbots_at, period=period, sequential=True)
        for task, _ in stream:
            base.submit(task, 0.0)  # all known from the start: the most favourable case for the baseline
        seq_outcomes = base.outcomes
        seq_makespan = base.end_tick * period
    done = [o for o in final if o.done]
    per_agent: dict[str, float] = {}
    for o in done:
        per_agent[o.agent or ""] = per_agent.get(o.agent or "", 0.0) + o.alone
    # arrivals are not part of the bounds: in the closed loop they follow the planner's own progress
    lower = max([o.alone for o in done], default=0.0)  # the issue's: the longest single task
    busiest = max(per_agent.values(), default=0.0)  # >= lower: the agent of the longest task does it too
    return StreamResult(
        cell, final, attempts, seq_outcomes, plan, check, None if violation is None else str(violation),
        online.end_tick * period, seq_makespan, lower, guard_s, gap, refused_first, busiest,
    )  # fmt: skip
