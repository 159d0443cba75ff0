"""Blocks of several simulations stepped at once: their MuJoCo rollouts on threads (the GIL released in C).

A vectorised environment (:class:`magbot6d.envs.vector.ReachVectorEnv`) has one
:class:`~magbot6d.backends.sim.SimBackend` per sub-environment, each with its own simulation. :func:`run_blocks`
prepares every backend's block for a whole-block rollout (:meth:`SimBackend.start_block`, Python), steps all of them
in MuJoCo on ``threads`` threads at once (:meth:`magbot6d.sim.rollout.StartedBlock.step`: each simulation's own
model and data, so the physics, warm start included, is exactly that of stepping it alone), then reads every one
back (:meth:`SimBackend.finish_block`). A block that needs Python (a row not clearly inside, a rollout that warned)
comes back as None: its caller runs it the usual way, which replays it row by row and reports where it failed.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

from magbot6d.backends.sim import SimBackend
from magbot6d.cell.backend import SetpointBlock, StateBlock
from magbot6d.sim.rollout import StartedBlock

__all__ = ["run_blocks"]


def _step_all(started: Sequence[StartedBlock]) -> None:
    for block in started:
        block.step()


def run_blocks(
    backends: Sequence[SimBackend],
    blocks: Sequence[SetpointBlock],
    pool: ThreadPoolExecutor | None = None,
    threads: int = 1,
) -> list[StateBlock | None]:
    """Run ``blocks[i]`` on ``backends[i]`` (nothing queued in them), the MuJoCo parts of all at once on ``threads``
    threads of ``pool`` (None: one after the other here); each block's states, or None where it must run the usual
    way."""
    started = [backend.start_block(block) for backend, block in zip(backends, blocks, strict=True)]
    jobs = [s for s in started if s is not None]
    workers = 1 if pool is None else max(1, int(threads))
    if pool is None or workers < 2 or len(jobs) < 2:
        _step_all(jobs)
    else:  # one contiguous share per thread: a task per thread, not per block
        shares = [jobs[k::workers] for k in range(min(workers, len(jobs)))]
        list(pool.map(_step_all, shares))
    return [
        None if s is None else backend.finish_block(block, s)
        for backend, block, s in zip(backends, blocks, started, strict=True)
    ]
