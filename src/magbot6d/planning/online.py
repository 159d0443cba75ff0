"""Tasks queued per agent and planned when their agent comes free: the online planner's order of planning.

:meth:`CellPlanner.submit <magbot6d.planning.planner.CellPlanner.submit>` plans a task the moment it arrives,
against everything planned before it. For an agent that is still busy with earlier work that commits its route
far into the future, through a cell whose later traffic is not known yet, and every task planned after it must
wait for that route (prioritised planning's priority is the planning order). A :class:`TaskQueue` instead holds
a task for a busy agent until the agent comes free and plans it then, from the cell as it is at that moment:
the planning order follows the order in which work starts (as in a time-ordered simulation of the cell), and
the reservations a new route has to respect reach only as far as the work already under way. Nothing planned is
changed: it is still prioritised planning from the current state, with the same guarantees (every agent ends its
work parked; the guard on every sample), only with the priorities of "who starts first".

A task that needs no particular agent (a transport goes to whichever free mover gets there first, a pick-up to
the two free movers that get there first) is planned at its arrival.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field, replace

from magbot6d.planning.grid import Tile
from magbot6d.planning.planner import Agent, CellPlanner, TaskOutcome
from magbot6d.planning.tasks import DropMagBot, MoveMagBot, MoveMover, PlatformMotion, Task


def agent_of(task: Task) -> str | None:
    """The name of the agent a task is for, or None where the planner picks it (a transport)."""
    if isinstance(task, MoveMover):
        return f"mover{task.mover + 1}"
    if isinstance(task, MoveMagBot | PlatformMotion | DropMagBot):
        return f"MagBot {task.magbot + 1}"
    return None  # a transport or a pick-up: the planner picks the movers


@dataclass
class TaskQueue:
    """Offer tasks as they arrive (:meth:`offer`); each is planned once its agent is free (see the module
    docstring). Times in s; :attr:`results` maps each ticket to its outcome once planned (done or refused)."""

    planner: CellPlanner
    results: dict[int, TaskOutcome] = field(default_factory=dict)
    _waiting: dict[str, deque[tuple[int, Task, float]]] = field(default_factory=dict)
    _tickets: int = 0
    _early_done: list[tuple[str, int, Task, float]] = field(default_factory=list)
    """Tasks planned early inside the task being planned: undone with it if it is refused."""

    def __post_init__(self) -> None:
        self.planner.early = self._early

    def offer(self, task: Task, at: float) -> int:
        """A ticket for ``task`` arriving at ``at`` s; planned now if its agent is free, else queued for it."""
        self.advance(at)
        ticket = self._tickets
        self._tickets += 1
        name = agent_of(task)
        agent = self._agent(name)
        if agent is None or (not self._waiting.get(agent) and self._free_at(agent) <= at + 1e-12):
            self.results[ticket] = self._submit(task, at)
        else:
            self._waiting.setdefault(agent, deque()).append((ticket, task, at))
        return ticket

    def resolve(self, ticket: int) -> TaskOutcome:
        """Plan queued work, in the order it starts, until ``ticket``'s task is planned; its outcome."""
        while ticket not in self.results:
            nxt = self._next()
            if nxt is None:  # pragma: no cover - a ticket is always queued or planned
                raise KeyError(ticket)
            self._plan_next(nxt)
        return self.results[ticket]

    def advance(self, until: float) -> None:
        """Plan every queued task whose agent comes free by ``until`` s, in the order they start."""
        while (nxt := self._next()) is not None and nxt[0] <= until + 1e-12:
            self._plan_next(nxt)

    def finish(self) -> None:
        """Plan every queued task."""
        self.advance(math.inf)

    @property
    def queued(self) -> list[Task]:
        """The tasks waiting for their agents."""
        return [task for waiting in self._waiting.values() for _, task, _ in waiting]

    def _agent(self, name: str | None) -> str | None:
        if name is None:
            return None
        try:
            return self.planner.agent(name).name
        except KeyError:
            return None  # not an agent (yet): the planner gives the reason when it is planned

    def _free_at(self, name: str) -> float:
        return self.planner.agent(name).free * self.planner.period

    def _next(self) -> tuple[float, str] | None:
        best: tuple[float, str] | None = None
        for name, waiting in self._waiting.items():
            if waiting:
                t = max(self._free_at(name), waiting[0][2])
                if best is None or t < best[0]:
                    best = (t, name)
        return best

    def _early(self, agent: Agent, tiles: set[Tile], now: int) -> bool:
        """Plan ``agent``'s next waiting move now if its goal is off ``tiles`` (instead of a move aside)."""
        waiting = self._waiting.get(agent.name)
        if not waiting:
            return False
        ticket, task, arrival = waiting[0]
        if not isinstance(task, MoveMover | MoveMagBot):
            return False
        grid = self.planner.grid
        if arrival > now * self.planner.period + 1e-12 or set(grid.covered(task.tile, agent.shape)) & tiles:
            return False
        waiting.popleft()
        mark = len(self._early_done)
        outcome = self.planner.submit_nested(task, now)
        if not outcome.done:  # it waits for its turn again (and the agent is moved aside as usual)
            self._undo_early(mark)
            waiting.appendleft((ticket, task, arrival))
            return False
        self.results[ticket] = replace(outcome, arrival=arrival)
        self._early_done.append((agent.name, ticket, task, arrival))
        return True

    def _submit(self, task: Task, at: float) -> TaskOutcome:
        """Plan one task; if it is refused, the plan goes back as it was, and so do the tasks planned early
        inside it: they wait for their agents again."""
        self._early_done.clear()
        outcome = self.planner.submit(task, at)
        if not outcome.done:
            self._undo_early(0)
        self._early_done.clear()
        return outcome

    def _undo_early(self, mark: int) -> None:
        for name, ticket, task, arrival in reversed(self._early_done[mark:]):
            del self.results[ticket]
            self._waiting.setdefault(name, deque()).appendleft((ticket, task, arrival))
        del self._early_done[mark:]

    def _plan_next(self, nxt: tuple[float, str]) -> None:
        t, name = nxt
        ticket, task, arrival = self._waiting[name].popleft()
        outcome = self._submit(task, t)
        self.results[ticket] = replace(outcome, arrival=arrival)  # when it arrived, not when it was planned
