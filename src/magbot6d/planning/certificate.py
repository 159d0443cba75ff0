"""Is the lower bound of a batch of moves attainable? A certificate: a conflict-free schedule that attains it.

For moves that arrive together (one :class:`~magbot6d.planning.tasks.MoveMover` or
:class:`~magbot6d.planning.tasks.MoveMagBot` per agent) the issue's lower bound ``L`` is the longest move alone
(its fastest route in an empty cell). ``L`` is attainable where all the moves can run at once without conflicts so
that the last one ends at ``L`` (here: within :data:`TOLERANCE` of it). This module decides that without the
planner's priorities or its safe-interval search: it searches a family of schedules exhaustively. In the family
each agent takes one of its fastest routes (one straight run along each axis, x first or y first, the only routes
that take exactly the time alone), starts after a delay and may wait at the corner, the two delays within its slack
``L - alone`` (on a grid of :data:`DELAY_STEPS` values each); two agents conflict where they hold a tile at once in
the planner's tile model (:mod:`magbot6d.planning.grid`: the start tiles until the departure, each run's tile
windows, the corner while waiting, the goal for good). Backtracking with forward checking over the agents (fewest
choices first) either finds a schedule -- which is then built as one plan and checked by the one guard on every
sample (:func:`magbot6d.motion.guard.check_plan`): the certificate that the bound is attained -- or exhausts the
family ("not in the family": the bound may still be attainable by routes outside it, a detour within an agent's
slack, or delays off the grid; nothing is claimed), or runs out of its node budget ("unknown"). Before the search,
a proof of the contrary is tried (:func:`_proof`): an agent with too little slack for anything but its fastest
routes, each of them blocked by another agent whatever the others do ("unattainable").
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from magbot6d.cell import Cell
from magbot6d.errors import GuardViolation
from magbot6d.motion.guard import check_plan
from magbot6d.planning.grid import DIRECTIONS, Tile
from magbot6d.planning.planner import Agent, CellPlanner
from magbot6d.planning.reservations import FOREVER
from magbot6d.planning.sipp import Route, Run
from magbot6d.planning.tasks import MoveMagBot, MoveMover, Task

DELAY_STEPS = 9
"""Values on the grid of each delay (start, corner), 0 to the agent's slack."""
NODE_BUDGET = 200_000
"""Backtracking nodes before the search gives up ("unknown")."""
TOLERANCE = 0.02
"""How far above the bound a certificate may end (a share of it): schedules on whole ticks, where a move must
often leave a tick after the one it would cross, attain the bound only up to a tick or two."""

Hold = tuple[Tile, int, int]


@dataclass(frozen=True)
class Option:
    """One schedule of one agent: its runs (departure, start anchor, direction, hops) and the tiles it holds."""

    runs: tuple[tuple[int, Tile, Tile, int], ...]
    holds: dict[Tile, tuple[tuple[int, int], ...]]
    end: int


@dataclass(frozen=True)
class Verdict:
    """``status``: "attained" (a schedule found and passed by the guard), "unattainable" (proved, ``reason``),
    "not in the family" or "unknown"."""

    status: str
    bound_ticks: int
    makespan_ticks: int | None
    """The certificate plan's end (ticks), where attained."""
    nodes: int
    reason: str = ""
    departures: dict[str, int] = field(default_factory=dict)
    """Each moving agent's first departure in the certificate (ticks), where attained."""

    @property
    def attained(self) -> bool:
        return self.status == "attained"


def _options(planner: CellPlanner, agent: Agent, goal: Tile, target: int) -> list[Option]:
    search, grid = planner.search, planner.grid
    start = agent.anchor
    dc, dr = goal[0] - start[0], goal[1] - start[1]
    legs_x = (((1 if dc > 0 else -1), 0), abs(dc))
    legs_y = ((0, (1 if dr > 0 else -1)), abs(dr))
    shapes = [[leg for leg in order if leg[1] > 0] for order in ((legs_x, legs_y), (legs_y, legs_x))]
    if dc == 0 or dr == 0:
        shapes = shapes[:1]
    alone = search.heuristic(start, goal)
    slack = target - alone
    if slack < 0:  # pragma: no cover - the target is at least the longest move
        return []
    step = max(1, math.ceil(slack / (DELAY_STEPS - 1))) if slack > 0 else 1
    delays = sorted({min(slack, k * step) for k in range(DELAY_STEPS)})
    out: list[Option] = []
    for legs in shapes:
        if not legs:  # already at the goal: it holds its tiles for good
            out.append(Option((), {t: ((0, FOREVER),) for t in grid.covered(start, agent.shape)}, 0))
            continue
        for d0 in delays:
            for d1 in delays if len(legs) > 1 else [0]:
                if d0 + d1 > slack:
                    continue
                holds: dict[Tile, list[tuple[int, int]]] = {}
                runs: list[tuple[int, Tile, Tile, int]] = []
                here, sit_from, t = start, 0, d0
                for i, (direction, hops) in enumerate(legs):
                    depart = t if i == 0 else t + d1
                    for tile in grid.covered(here, agent.shape):
                        holds.setdefault(tile, []).append((sit_from, depart + 1))
                    for tile, lo, hi in search.windows(agent.shape, here, direction, hops):
                        holds.setdefault(tile, []).append((depart + lo, depart + hi))
                    runs.append((depart, here, direction, hops))
                    here = (here[0] + direction[0] * hops, here[1] + direction[1] * hops)
                    sit_from = t = depart + search.ticks(hops)
                for tile in grid.covered(here, agent.shape):
                    holds.setdefault(tile, []).append((sit_from, FOREVER))
                out.append(Option(tuple(runs), {k: tuple(v) for k, v in holds.items()}, t))
    return out


def _conflict(a: Option, b: Option) -> bool:
    small, large = (a, b) if len(a.holds) <= len(b.holds) else (b, a)
    for tile, ivs in small.holds.items():
        other = large.holds.get(tile)
        if other is None:
            continue
        for lo, hi in ivs:
            for lo2, hi2 in other:
                if lo < hi2 and lo2 < hi:
                    return True
    return False


def _detour_cost(planner: CellPlanner) -> int | None:
    """Ticks any route other than the fastest ones takes at least over them: min over ``a, b >= 1`` of
    ``t(a) + t(b) - t(a + b)`` (such a route splits an axis into two or more runs, or runs out and back; with run
    times subadditive and growing that costs at least this); None where the run times are not so."""
    t = planner.search.ticks
    n = len(planner.search.profiles)
    if any(t(a) + t(b) < t(a + b) for a in range(1, n) for b in range(1, n - a + 1)):
        return None  # pragma: no cover - time-optimal runs are subadditive
    if any(t(a + 1) < t(a) for a in range(1, n)):
        return None  # pragma: no cover
    return min((t(a) + t(b) - t(a + b) for a in range(1, n) for b in range(1, n - a + 1)), default=None)


def _proof(planner: CellPlanner, agents: list[Agent], goals: dict[str, Tile], target: int) -> str | None:
    """A reason why no schedule of the moves ends by ``target`` ticks, or None (none found: nothing claimed).

    An agent X whose slack ``s`` is below :func:`_detour_cost` must take one of its fastest routes, delayed by at
    most ``s`` in all; such a route is impossible where another agent Y still stands on a tile of it when X would
    get there (X enters at ``lo + s`` at the latest, Y leaves its start no sooner than its quickest first run lets
    it) or where Y already parks on a tile of it when X would leave it (X leaves at ``hi`` at the earliest, Y holds
    its goal from no later than its final run into it, started in time to end by ``target``). All routes of X
    impossible: the bound is not attainable."""
    search, grid = planner.search, planner.grid
    detour = _detour_cost(planner)
    if detour is None:
        return None  # pragma: no cover
    moving = {a.name for a in agents if a.anchor != goals[a.name]}
    leaves: dict[tuple[str, Tile], int] = {}  # (Y, one of its start tiles) -> the earliest tick it can leave it
    parks: dict[tuple[str, Tile], int] = {}  # (Y, one of its goal tiles) -> the latest tick it holds it from
    for y in planner.agents:
        start_tiles = grid.covered(y.anchor, y.shape)
        goal = goals.get(y.name, y.anchor)
        for tile in start_tiles:
            leaves[(y.name, tile)] = FOREVER if y.name not in moving else min(
                (hi for d in DIRECTIONS for h in range(1, len(search.profiles) + 1)
                 if grid.fits((y.anchor[0] + d[0] * h, y.anchor[1] + d[1] * h), y.shape)
                 for t, _, hi in search.windows(y.shape, y.anchor, d, h) if t == tile),
                default=FOREVER,
            )  # fmt: skip
        for tile in grid.covered(goal, y.shape):
            if y.name not in moving:
                parks[(y.name, tile)] = 0
                continue
            latest = -1
            for d in DIRECTIONS:
                for h in range(1, len(search.profiles) + 1):
                    before = (goal[0] - d[0] * h, goal[1] - d[1] * h)
                    if not grid.fits(before, y.shape):
                        break
                    for t, lo, _ in search.windows(y.shape, before, d, h):
                        if t == tile:
                            latest = max(latest, target - search.ticks(h) + lo)
            parks[(y.name, tile)] = latest
    for x in agents:
        if x.name not in moving:
            continue
        slack = target - search.heuristic(x.anchor, goals[x.name])
        if slack >= detour:
            continue
        reasons = []
        for option in _options(planner, x, goals[x.name], search.heuristic(x.anchor, goals[x.name])):
            why = None
            for (other, tile), leave in leaves.items():
                if other != x.name and tile in option.holds and min(lo for lo, _ in option.holds[tile]) + slack < leave:
                    why = f"{other} still stands on tile {list(tile)}"
                    break
            for (other, tile), park in parks.items():
                leave_x = max((hi for _, hi in option.holds.get(tile, ()) if hi < FOREVER), default=-1)
                if why is None and other != x.name and leave_x > park:
                    why = f"{other} already parks on tile {list(tile)}"
            if why is None:
                break
            reasons.append(why)
        else:
            return f"{x.name} (slack {slack} ticks) cannot take any of its fastest routes: " + "; ".join(reasons)
    return None


def certify(
    cell: Cell,
    movers_at: dict[int, Tile],
    magbots_at: dict[int, Tile],
    tasks: Sequence[Task],
    *,
    period: float = 0.01,
    node_budget: int = NODE_BUDGET,
    tolerance: float = TOLERANCE,
    prove: bool = True,
) -> Verdict:
    """Search the family (module docstring) for a schedule of ``tasks`` (moves, at most one per agent, all at
    time 0 from the given start tiles) that ends with the longest of them alone (within ``tolerance`` of it); build
    it and run the guard. ``prove``: try the proof of the contrary first (:func:`_proof`)."""
    planner = CellPlanner(cell, movers_at, magbots_at, period=period)
    goals: dict[str, Tile] = {}
    for task in tasks:
        if isinstance(task, MoveMover):
            goals[f"mover{task.mover + 1}"] = task.tile
        elif isinstance(task, MoveMagBot):
            goals[f"MagBot {task.magbot + 1}"] = task.tile
        else:
            return Verdict("unknown", 0, None, 0, f"not a move: {task.describe()}")
    agents = [a for a in planner.agents if a.name in goals]
    bound = max((planner.search.heuristic(a.anchor, goals[a.name]) for a in agents), default=0)
    target = bound + math.floor(tolerance * bound)
    proof = _proof(planner, agents, goals, target) if prove else None
    if proof is not None:
        return Verdict("unattainable", bound, None, 0, proof)
    domains: list[list[Option]] = [_options(planner, a, goals[a.name], target) for a in agents]
    # the agents that never stand on a tile another one holds in some choice need no search
    tiles_of = [set().union(*(o.holds for o in d)) for d in domains]
    # agents idle and parked for good where no move is given: their tiles, held from 0 on
    idle = {t for a in planner.agents if a.name not in goals for t in planner.grid.covered(a.anchor, a.shape)}
    domains = [[o for o in d if not set(o.holds) & idle] for d in domains]
    n = len(agents)
    near = [[j for j in range(n) if j != i and tiles_of[i] & tiles_of[j]] for i in range(n)]
    chosen: dict[int, Option] = {}
    nodes = 0

    def solve(live: dict[int, list[Option]]) -> bool:
        nonlocal nodes
        left = [i for i in range(n) if i not in chosen]
        if not left:
            return True
        i = min(left, key=lambda k: (len(live[k]), -len(near[k])))
        for option in live[i]:
            nodes += 1
            if nodes > node_budget:
                return False
            pruned = dict(live)
            ok = True
            for j in near[i]:
                if j in chosen:
                    continue
                pruned[j] = [o for o in live[j] if not _conflict(option, o)]
                if not pruned[j]:
                    ok = False
                    break
            if not ok:
                continue
            chosen[i] = option
            if solve(pruned):
                return True
            del chosen[i]
            if nodes > node_budget:
                return False
        return False

    if any(not d for d in domains) or not solve(dict(enumerate(domains))):
        status = "unknown" if nodes > node_budget else "not in the family"
        return Verdict(status, bound, None, nodes)
    for i, agent in enumerate(agents):
        option = chosen[i]
        if not option.runs:
            continue
        runs = tuple(Run(dep, s, d, planner.search.profiles[h]) for dep, s, d, h in option.runs)
        route = Route(agent.anchor, 0, runs, goals[agent.name], option.end, 0)
        planner._commit(agent, [(route, 0)], i, "certificate")  # the schedule as found, no search
    plan, _ = planner.plan("certificate", guard=False)
    try:
        check_plan(plan, planner.plan_cell)
    except GuardViolation as exc:  # the tile model holds more than the bodies need: this must not happen
        return Verdict("unknown", bound, None, nodes, f"the guard refused the certificate: {exc}")
    departures = {a.name: chosen[i].runs[0][0] for i, a in enumerate(agents) if chosen[i].runs}
    return Verdict("attained", bound, planner.end_tick, nodes, departures=departures)
