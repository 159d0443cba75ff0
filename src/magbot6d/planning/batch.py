"""Which order of priorities to plan tasks that arrive together in (:meth:`CellPlanner.submit_many`).

Each candidate order is planned from the same state and undone; the fewest refusals and the earliest end win. After
the given orders (random restarts of prioritised planning), a local search on the priorities guided by the
conflicts, as priority-based search branches on a conflict (Ma et al. 2019, "Searching with consistent
prioritization"): the task that ends last is late because agents planned before it hold tiles of its fastest way
(its two routes of one run per axis) while it would pass, or agents planned after it stand there until they leave;
each such blocker gives one neighbouring order, the late task moved to just before a blocker planned before it (the
blocker then waits or goes round instead) or just after one planned after it (it leaves first, the late task waits
for that instead of a detour), and one more moves it first (Bennewitz et al. 2002's hill climbing). The first
neighbour that ends the batch sooner is kept and the search goes on from it, the two latest tasks each round, up to
:data:`BATCH_CLIMB` orders.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from magbot6d.planning.tasks import MoveMagBot, MoveMover

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.planning.grid import Tile
    from magbot6d.planning.planner import CellPlanner, TaskOutcome
    from magbot6d.planning.tasks import Task

BATCH_CLIMB = 24
"""Orders the local search tries after the random restarts."""
LATE_TASKS = 2
"""The latest-ending tasks whose blockers give neighbouring orders, each round."""


def best_order(planner: CellPlanner, tasks: list[Task], now: float, orders: list[list[int]]) -> list[int]:
    """The best of ``orders`` (indices into ``tasks``) and of the local search from it; the planner is left as it
    was."""
    snap, outcomes = planner.snapshot(), len(planner.outcomes)
    ways = _fastest_ways(planner, tasks)

    def evaluate(order: list[int]) -> tuple[tuple[int, int], list[tuple[int, list[int]]]]:
        """(refusals, end tick) of the order, and its latest-ending done tasks with the tasks blocking them."""
        done = [planner.submit(tasks[i], now) for i in order]
        score = (sum(not o.done for o in done), planner.end_tick)
        late = [i for _, i in sorted((-o.end, i) for i, o in zip(order, done, strict=True) if o.done)]
        by_agent = {o.agent: i for i, o in zip(order, done, strict=True) if o.done}
        blamed = [(i, _blockers(planner, order, i, done[order.index(i)], ways, by_agent)) for i in late[:LATE_TASKS]]
        planner.restore(snap)
        del planner.outcomes[outcomes:]
        return score, blamed

    best: tuple[tuple[int, int], list[int], list[tuple[int, list[int]]]] | None = None
    for order in orders:
        score, blamed = evaluate(order)
        if best is None or score < best[0]:
            best = (score, order, blamed)
    assert best is not None
    tried, seen = 0, {tuple(o) for o in orders}
    while tried < BATCH_CLIMB and len(tasks) > 1:
        improved = False
        for candidate in _neighbours(best[1], best[2]):
            if tried >= BATCH_CLIMB:
                break
            if tuple(candidate) in seen:
                continue
            seen.add(tuple(candidate))
            tried += 1
            score, blamed = evaluate(candidate)
            if score < best[0]:
                best, improved = (score, candidate, blamed), True
                break
        if not improved:
            break
    return best[1]


def _neighbours(order: list[int], blamed: list[tuple[int, list[int]]]) -> list[list[int]]:
    """For each late task: moved to just before each blocker planned before it (the earliest first), to just after
    each one planned after it (one that stood on its way: it leaves first), then first."""
    out = []
    for late, blockers in blamed:
        rest = [j for j in order if j != late]
        for blocker in sorted(blockers, key=order.index):
            at = rest.index(blocker) + (order.index(blocker) > order.index(late))
            out.append([*rest[:at], late, *rest[at:]])
        out.append([late, *rest])
    return out


def _fastest_ways(planner: CellPlanner, tasks: list[Task]) -> dict[int, set[Tile]]:
    """Per move: the tiles its agent covers along its two fastest routes (one run per axis) from where it is."""
    grid = planner.grid
    out: dict[int, set[Tile]] = {}
    for i, task in enumerate(tasks):
        if not isinstance(task, MoveMover | MoveMagBot):
            continue
        name = f"mover{task.mover + 1}" if isinstance(task, MoveMover) else f"MagBot {task.magbot + 1}"
        agent = next((a for a in planner.agents if a.name == name), None)
        if agent is None or not grid.fits(task.tile, agent.shape):
            continue
        (c0, r0), (c1, r1) = agent.anchor, task.tile
        cols = range(min(c0, c1), max(c0, c1) + 1)
        rows = range(min(r0, r1), max(r0, r1) + 1)
        anchors = [(c, r0) for c in cols] + [(c1, r) for r in rows] + [(c0, r) for r in rows] + [(c, r1) for c in cols]
        out[i] = {t for a in anchors if grid.fits(a, agent.shape) for t in grid.covered(a, agent.shape)}
    return out


def _blockers(
    planner: CellPlanner,
    order: list[int],
    late: int,
    outcome: TaskOutcome,
    ways: dict[int, set[Tile]],
    by_agent: dict[str | None, int],
) -> list[int]:
    """Other tasks whose agents hold a tile of ``late``'s fastest way while it is under way (planned before it:
    their routes or goals; after it: their start tiles, where they stood until they left)."""
    lo, hi = round(outcome.start / planner.period), round(outcome.end / planner.period) + 1
    names: set[str] = set()
    for tile in ways.get(late, set()):
        names |= planner.table.holders(tile, lo, hi)
    return [j for name, j in by_agent.items() if name in names and j != late]
