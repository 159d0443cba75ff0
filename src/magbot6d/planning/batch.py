"""Which order of priorities to plan tasks that arrive together in (:meth:`CellPlanner.submit_many`).

Each candidate order is planned from the same state and undone; the fewest refusals and the earliest end win.
After the given orders (random restarts of prioritised planning), hill climbing on the priorities (Bennewitz et al.
2002): the task that ends last is given the first priority, kept where the batch then ends sooner; then the next
latest, up to :data:`BATCH_CLIMB` more orders.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.planning.planner import CellPlanner
    from magbot6d.planning.tasks import Task

BATCH_CLIMB = 8
"""Orders a batch's hill climbing tries after the random restarts (each: the latest-ending task first)."""


def best_order(planner: CellPlanner, tasks: list[Task], now: float, orders: list[list[int]]) -> list[int]:
    """The best of ``orders`` (indices into ``tasks``) and of the hill climbing from it; the planner is left as it
    was."""
    snap, outcomes = planner.snapshot(), len(planner.outcomes)

    def evaluate(order: list[int]) -> tuple[tuple[int, int], list[int]]:
        """(refusals, end tick) of the order, and its tasks from the latest-ending done one on."""
        done = [planner.submit(tasks[i], now) for i in order]
        score = (sum(not o.done for o in done), planner.end_tick)
        late = [i for _, i in sorted(((-o.end, i) for i, o in zip(order, done, strict=True) if o.done))]
        planner.restore(snap)
        del planner.outcomes[outcomes:]
        return score, late

    best: tuple[tuple[int, int], list[int], list[int]] | None = None
    for order in orders:
        score, late = evaluate(order)
        if best is None or score < best[0]:
            best = (score, order, late)
    assert best is not None
    # hill climbing on the priorities (Bennewitz et al. 2002): the task that ends last goes first, kept where
    # that ends the batch sooner; then the next latest
    tried = 0
    while tried < BATCH_CLIMB and len(tasks) > 1:
        improved = False
        for i in best[2][:2]:
            if tried >= BATCH_CLIMB:
                break
            order = [i] + [j for j in best[1] if j != i]
            if order == best[1]:
                continue
            tried += 1
            score, late = evaluate(order)
            if score < best[0]:
                best, improved = (score, order, late), True
                break
        if not improved:
            break
    return best[1]
