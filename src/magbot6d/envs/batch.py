"""One control period of several environments' adapters at once, through the one guard and execution loop.

:func:`advance_all` is :meth:`magbot6d.envs.base.SimAdapter.advance` for N adapters (one, for a plain environment;
N, for :class:`magbot6d.envs.vector.ReachVectorEnv`), in three passes:

1. per adapter, the period's setpoint rows (:class:`~magbot6d.envs.setpoints.SetpointFilter`, the workspace test
   of all of them in one call: :func:`~magbot6d.envs.setpoints.rows_many`) as one chunk;
2. the one guard on every chunk before any of them moves (:func:`magbot6d.motion.execution.check_chunks`: a quick
   sufficient test vectorised over all the chunks, the full checks of :meth:`PlanExecution.check` wherever it is not
   sure): a refused chunk ends its own environment's episode (``Failure("guard", ...)``) and nothing of it moves;
3. the physics of all passed chunks at once (:func:`magbot6d.backends.sim_batch.run_blocks`: whole-block rollouts
   of the simulation backends, their MuJoCo parts on threads), each recorded by its own
   :class:`~magbot6d.motion.execution.PlanExecution`; a chunk that needs Python runs through the usual loop
   (:func:`magbot6d.motion.execution.stream`), which reports where it failed.

Each adapter's simulation is its own (its own model, data and warm start), so an environment steps exactly as it
would alone, whatever else is in the batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import TYPE_CHECKING

from magbot6d.backends.sim import SimBackend
from magbot6d.backends.sim_batch import run_blocks
from magbot6d.cell.backend import BackendState, SetpointBlock
from magbot6d.cell.plan import Plan
from magbot6d.envs.failure import Failure
from magbot6d.envs.setpoints import rows_many
from magbot6d.errors import BackendError, OutOfWorkspace
from magbot6d.motion.execution import check_chunks, stream

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.envs.base import SimAdapter

__all__ = ["advance_all"]


def advance_all(
    adapters: Sequence[SimAdapter],
    poses: Sequence[Sequence[Sequence[float]]],
    pool: ThreadPoolExecutor | None = None,
    threads: int = 1,
) -> list[Failure | None]:
    """One control period of every adapter towards its requested ``poses`` (one per MagBot); per adapter, the
    failure that ends its episode (the guard refused its rows, a pose outside the mechanism, the simulation
    diverged) or None. ``pool``: ``threads`` threads for the physics (None: here, one after the other)."""
    n = len(adapters)
    failures: list[Failure | None] = [None] * n
    plans: list[Plan | None] = [None] * n
    if n == 1:  # one environment: its own filter's rows
        try:
            plans[0] = adapters[0].rows(poses[0])
        except OutOfWorkspace as exc:
            failures[0] = Failure("out_of_workspace", str(exc))
    else:
        for i, rows in enumerate(rows_many([a.filter for a in adapters], poses)):
            if isinstance(rows, OutOfWorkspace):
                failures[i] = Failure("out_of_workspace", str(rows))
            else:
                plans[i] = adapters[i].chunk(rows)
    ready = [i for i in range(n) if plans[i] is not None]
    chunks = [plan for plan in plans if plan is not None]
    verdicts = check_chunks([adapters[i].execution for i in ready], chunks)
    moving: list[tuple[int, Plan]] = []
    for i, plan, verdict in zip(ready, chunks, verdicts, strict=True):
        if verdict is None:
            moving.append((i, plan))
        else:
            failures[i] = Failure("guard", str(verdict))
    blocks = [plan.to_block() for _, plan in moving]
    fast = [i for i, (k, _) in enumerate(moving) if isinstance(adapters[k].backend, SimBackend)]
    states: list[Sequence[BackendState] | None] = [None] * len(moving)
    if fast:
        backends = [adapters[moving[j][0]].backend for j in fast]
        ran = run_blocks([b for b in backends if isinstance(b, SimBackend)], [blocks[j] for j in fast], pool, threads)
        for j, result in zip(fast, ran, strict=True):
            states[j] = result
    for (i, plan), block, done in zip(moving, blocks, states, strict=True):
        adapter = adapters[i]
        try:
            adapter.execution.ran(plan, _run(adapter, block) if done is None else done)
            adapter.filter.commit()
        except OutOfWorkspace as exc:
            failures[i] = Failure("out_of_workspace", str(exc))
        except BackendError as exc:
            failures[i] = Failure("simulation_error", str(exc))
    for adapter, requested in zip(adapters, poses, strict=True):
        adapter.requested(requested)
    return failures


def _run(adapter: SimAdapter, block: SetpointBlock) -> Sequence[BackendState]:
    """A checked chunk's block through the usual loop (the backend is stopped on a failure)."""
    ex = adapter.execution
    return stream(block, adapter.backend, lookahead=ex.lookahead, stall_timeout=ex.stall_timeout)
