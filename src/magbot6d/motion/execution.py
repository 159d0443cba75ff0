"""The one execution loop, resumable: plan rows + Backend -> the states of the executed cycles -> Record.

A :class:`PlanExecution` is a plant being driven: :meth:`~PlanExecution.send` takes the next chunk of plan rows, checks
it with the one guard (:func:`magbot6d.motion.guard.check_plan`; the first chunk against where the plant is, every
later one joined to the last row sent), streams it into the backend ``lookahead`` setpoints ahead and returns when
all of it ran; :meth:`~PlanExecution.record` is the :class:`~magbot6d.cell.record.Record` of every executed row. A
whole plan is one chunk (:func:`magbot6d.motion.run.run_plan`); a closed-loop client sends its rows as they are
decided (the learning environments do: each step's rows are one chunk; docs/rl.md).

:func:`stream` is the loop's inner part: the setpoints of one block into a backend, the states out, the backend
stopped on any error or Ctrl-C.
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable, Sequence

import numpy as np

from magbot6d.cell.backend import Backend, BackendState, SetpointBlock, StateBlock, block_reader
from magbot6d.cell.model import Cell
from magbot6d.cell.plan import Plan, Segment
from magbot6d.cell.record import Record
from magbot6d.errors import BackendError, ConfigError, GuardViolation
from magbot6d.motion.coupling import COUPLING_TOLERANCE
from magbot6d.motion.guard import _ABS_SLACK, LIMIT_SLACK, STEP_SLACK, check_plan
from magbot6d.motion.guard_quick import pass_quickly_batch
from magbot6d.motion.timing import MotionLimits

ProgressCallback = Callable[[int, int], None]
"""Called as ``progress(cycles_done, cycles_total)`` while a chunk executes."""


class PlanExecution:
    """Drive ``backend`` chunk by chunk through the one guard and record every executed cycle.

    Args:
        backend: the plant (a simulation, a kinematic test plant or a real machine).
        cell: the cell the rows are checked against (its mover count must be the backend's).
        limits: mover limits for the guard; default the plant's.
        guard: False only for a caller that checked the rows itself (with more than a chunk knows).
        lookahead: setpoints kept queued in the backend ahead of execution.
        stall_timeout: seconds without a new executed cycle after which the run is stopped as failed.
        keep: keep the executed rows for :meth:`record` (False: a client that only needs the states per chunk).
    """

    def __init__(
        self,
        backend: Backend,
        cell: Cell,
        *,
        limits: MotionLimits | None = None,
        guard: bool = True,
        lookahead: int = 100,
        stall_timeout: float = 5.0,
        keep: bool = True,
    ) -> None:
        if lookahead < 1:
            raise ConfigError(f"lookahead must be at least 1 setpoint, got {lookahead}")
        self.backend = backend
        self.cell = cell
        self.limits = MotionLimits.from_plant(cell.plant) if limits is None and guard else limits
        self.guard = bool(guard)
        self.lookahead = int(lookahead)
        self.stall_timeout = float(stall_timeout)
        self.keep = bool(keep)
        self._chunks: list[Plan] = []
        self._states: list[Sequence[BackendState]] = []  # per chunk: a StateBlock, or a list where read per cycle
        self._executed = 0
        self._last: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._width: int | None = None

    @property
    def executed(self) -> int:
        """Rows executed (and kept) so far."""
        return self._executed

    def restart(self) -> None:
        """Forget what ran: the next chunk is checked against where the plant is again (a new episode)."""
        self._chunks, self._states, self._last, self._executed = [], [], None, 0

    def send(self, chunk: Plan, *, progress: ProgressCallback | None = None) -> Sequence[BackendState]:
        """Check ``chunk``, run it and return the state of each of its executed cycles (a
        :class:`~magbot6d.cell.backend.StateBlock` where the backend hands its states back as arrays).

        Raises:
            GuardViolation: before any of the chunk moves, for its first offending row.
            BackendError: the backend refused setpoints or stopped executing them; the backend is stopped.
        """
        self.check(chunk)
        states = stream(
            chunk.to_block(), self.backend, lookahead=self.lookahead, progress=progress,
            stall_timeout=self.stall_timeout,
        )  # fmt: skip
        self.ran(chunk, states)
        return states

    @property
    def previous(self) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(position, velocity, acceleration), each (K, 6), of the last row sent; None: the next chunk is checked
        against where the plant is (the first one, or after :meth:`restart`)."""
        return self._last

    def check(self, chunk: Plan) -> None:
        """:meth:`send`'s check: ``chunk`` fits the backend and passes the one guard (the first chunk from where the
        plant is, every later one joined to the last row sent). A caller that runs several executions' chunks at
        once (:mod:`magbot6d.envs.batch`) calls it, or checks the chunk as exactly, before it moves.

        Raises:
            GuardViolation: for the chunk's first offending row.
        """
        backend = self.backend
        period = backend.cycle_period
        if len(chunk) > 1 and abs(chunk.period - period) > 1e-9 * period:
            raise ConfigError(
                f"plan {chunk.name!r} is sampled every {chunk.period * 1e3:.4g} ms but the backend runs a "
                f"{period * 1e3:.4g} ms cycle; resample it at {period * 1e3:.4g} ms"
            )
        if self._width is None:
            self._width = int(np.asarray(backend.current_state().mover_pose).shape[0])
        if self._width != chunk.mover_count:
            raise ConfigError(
                f"plan {chunk.name!r} drives {chunk.mover_count} movers but this backend drives {self._width}; "
                "make the plan for the backend's movers"
            )
        if self.guard:
            if self._last is None:
                check_plan(chunk, self.cell, limits=self.limits, start=backend.current_state(), period=period)
            else:
                check_plan(chunk, self.cell, limits=self.limits, previous=self._last, period=period)

    def ran(self, chunk: Plan, states: Sequence[BackendState]) -> None:
        """:meth:`send`'s bookkeeping after ``chunk`` (checked by :meth:`check`) ran with ``states``."""
        self._last = (chunk.position[-1], chunk.velocity[-1], chunk.acceleration[-1])
        if self.keep:
            self._chunks.append(chunk)
            self._states.append(states)
            self._executed += len(states)

    def record(self, metadata: dict[str, str] | None = None) -> Record:
        """The record of every row executed since the start (or :meth:`restart`)."""
        if not self._chunks:
            raise ConfigError("nothing was executed yet, so there is nothing to record")
        plan = self._chunks[0] if len(self._chunks) == 1 else _joined(self._chunks)
        info = {
            "backend": type(self.backend).__name__,
            "plant": self.cell.plant.name,
            "cycle_period_s": repr(self.backend.cycle_period),
            "lookahead": str(self.lookahead),
            **(metadata or {}),
        }
        parts = [part for part in self._states if len(part)]
        states: Sequence[BackendState]
        if parts and all(isinstance(part, StateBlock) for part in parts):
            states = StateBlock.concatenate([part for part in parts if isinstance(part, StateBlock)])
        else:
            states = [state for part in parts for state in part]
        return Record.from_states(plan, states, info)


BATCH_QUICK_MIN = 4
"""Fewer chunks than this take the guard's own per-chunk quick test (its plain-float arithmetic is faster than the
vectorised test's fixed cost of some seventy NumPy calls on a chunk or two)."""


def check_chunks(executions: Sequence[PlanExecution], chunks: Sequence[Plan]) -> list[GuardViolation | None]:
    """The one guard on one chunk of each of several executions (a vectorised environment's step), before any of
    them moves: a quick sufficient test over all the chunks at once (vectorised:
    :func:`magbot6d.motion.guard_quick.pass_quickly_batch`), and :meth:`PlanExecution.check` (the full checks,
    which decide and name the first violation) for every chunk it is not sure of, and for a first chunk (checked
    against where its plant is). Per execution: None (its chunk may run) or the guard's refusal (nothing of it may
    move). Raises what :meth:`PlanExecution.check` raises besides a refusal (ConfigError: a chunk that does not fit
    its backend)."""
    quick = np.zeros(len(chunks), dtype=bool)
    candidates = [
        i
        for i, (ex, chunk) in enumerate(zip(executions, chunks, strict=True))
        if ex.guard and ex.previous is not None and _quick_shape(ex, chunk, executions[0])
    ]
    if len(candidates) >= BATCH_QUICK_MIN:
        first = executions[candidates[0]]
        period = min(chunks[i].period for i in candidates)  # the shortest: the strictest step bounds
        lengths = {len(chunks[i]) for i in candidates}
        if len(lengths) == 1 and len(chunks[candidates[0]]) > 1:
            previous = np.array([[np.asarray(a) for a in executions[i].previous or ()] for i in candidates])
            assert first.limits is not None
            quick[candidates] = pass_quickly_batch(
                np.array([chunks[i].position for i in candidates]),
                np.array([chunks[i].velocity for i in candidates]),
                np.array([chunks[i].acceleration for i in candidates]),
                previous,
                first.cell.plant,
                first.limits,
                period,
                limit_slack=LIMIT_SLACK,
                step_slack=STEP_SLACK,
                abs_slack=_ABS_SLACK,
                coupling_tolerance=COUPLING_TOLERANCE,
            )
    out: list[GuardViolation | None] = []
    for i, (ex, chunk) in enumerate(zip(executions, chunks, strict=True)):
        if quick[i]:
            out.append(None)
            continue
        try:
            ex.check(chunk)
        except GuardViolation as exc:
            out.append(exc)
        else:
            out.append(None)
    return out


def _quick_shape(ex: PlanExecution, chunk: Plan, reference: PlanExecution) -> bool:
    """Whether ``chunk`` of ``ex`` is one the batched quick test may pass: one MagBot on movers 0 and 1 riding in
    every row, no platform column, the cell's own MagBot, the plant, limits and cycle of the first execution, rows
    spaced by the backend's cycle."""
    period = ex.backend.cycle_period
    return (
        chunk.mover_count == 2
        and chunk.platform is None
        and chunk.magbots.shape == (1, 2)
        and tuple(chunk.magbots[0]) == (0, 1)
        and tuple(ex.cell.magbots) == ((0, 1),)
        and ex.cell.movers == 2
        and not chunk.repaired
        and bool(chunk.coupled.all())
        and ex.cell.plant is reference.cell.plant
        and ex.limits == reference.limits
        and period == reference.backend.cycle_period
        and (len(chunk) < 2 or abs(chunk.period - period) <= 1e-9 * period)
    )


def _joined(chunks: list[Plan]) -> Plan:
    """The chunks as one plan (their phases shifted to their rows)."""
    phases: list[Segment] = []
    offset = 0
    for chunk in chunks:
        phases += [Segment(s.name, s.start + offset, s.stop + offset) for s in chunk.phases]
        offset += len(chunk)
    platform = None
    if all(c.platform is not None for c in chunks):
        platform = np.concatenate([c.platform for c in chunks if c.platform is not None])
    first = chunks[0]
    return Plan(
        np.concatenate([c.time for c in chunks]),
        np.concatenate([c.position for c in chunks]),
        np.concatenate([c.velocity for c in chunks]),
        np.concatenate([c.acceleration for c in chunks]),
        first.magbots,
        np.concatenate([c.coupled for c in chunks]),
        platform,
        tuple(phases),
        first.name,
    )


def stream(
    block: SetpointBlock,
    backend: Backend,
    *,
    lookahead: int = 100,
    progress: ProgressCallback | None = None,
    stall_timeout: float = 5.0,
) -> Sequence[BackendState]:
    """Stream ``block`` into ``backend``, ``lookahead`` setpoints ahead; the state of every executed cycle, as one
    :class:`~magbot6d.cell.backend.StateBlock` where the backend hands its cycles back in blocks
    (:func:`~magbot6d.cell.backend.block_reader`: nothing is then built per cycle), else a list.

    The inner part of :class:`PlanExecution`; it checks nothing itself (guard the setpoints first). A backend with a
    ``prepare(block)`` method gets the whole block once before streaming
    (:meth:`magbot6d.backends.ads.AdsBackend.prepare`). On any error or Ctrl-C the backend is stopped before the
    exception propagates.

    Raises:
        BackendError: the backend refused setpoints, or executed none for ``stall_timeout`` s.
    """
    if lookahead < 1:
        raise ConfigError(f"lookahead must be at least 1 setpoint, got {lookahead}")
    prepare = getattr(backend, "prepare", None)
    if prepare is not None:  # once per motion, not per chunk (e.g. the ADS backend's encoded feed-forward)
        block = prepare(block)
    period = backend.cycle_period
    total = len(block)
    read_blocks = block_reader(backend)
    states: list[BackendState] = []
    blocks: list[StateBlock] = []
    done = 0
    sent = 0
    last_progress = _time.monotonic()
    try:
        while done < total:
            room = lookahead - backend.pending()
            if room > 0 and sent < total:
                count = min(room, total - sent)
                backend.write_setpoints(block if count == total else block.slice(sent, sent + count))
                sent += count
            if read_blocks is not None:
                new_blocks = [b for b in read_blocks() if len(b)]
                blocks += new_blocks
                new = sum(len(b) for b in new_blocks)
            else:
                new_states = backend.read_states()
                states += new_states
                new = len(new_states)
            if new:
                done += new
                last_progress = _time.monotonic()
                if progress is not None:
                    progress(min(done, total), total)
            elif _time.monotonic() - last_progress > stall_timeout:
                raise BackendError(
                    f"the backend executed no setpoint for {stall_timeout:.1f} s ({done} of {total} done); run stopped"
                )
            else:
                _time.sleep(min(period, 0.001))
    except BaseException:
        backend.stop()
        raise
    if read_blocks is not None and blocks:
        return StateBlock.concatenate(blocks)[:total]
    return states[:total]
