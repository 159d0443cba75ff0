"""Online decisions in the one execution loop: a policy looks at what ran after every chunk and may replace the rest.

:func:`magbot6d.motion.run.run_plan` with ``policy=`` streams the plan as usual (``lookahead`` setpoints queued)
and, every ``chunk`` executed cycles, calls the policy with the record of what ran so far. The policy returns
None (go on) or a new plan for the rows not yet sent; that piece is checked by the one guard
(:func:`magbot6d.motion.guard.check_plan`, with the steps from the last sent row into its first) before any of it
is sent, then spliced in (:func:`splice`). What was sent is never taken back: a decision takes effect after the
setpoints already queued, so the decision latency is the lookahead (on a simulation, which executes what is
queued when it is read, exactly ``lookahead`` cycles). Force-guarded docking is one such policy
(:mod:`magbot6d.motion.insertion`).
"""

from __future__ import annotations

import time as _time
from collections.abc import Callable
from typing import Protocol

import numpy as np

from magbot6d.cell.backend import Backend, BackendState
from magbot6d.cell.model import Cell
from magbot6d.cell.plan import Plan, Segment
from magbot6d.cell.record import Record
from magbot6d.errors import BackendError, ConfigError
from magbot6d.motion.timing import MotionLimits


class PlanPolicy(Protocol):
    """Decides, between chunks of a running plan, whether the rest of it should change.

    A policy object with a ``done`` attribute that turns true is asked no more (its decisions are made); one with a
    ``decisions_from`` attribute (a plan row) changes nothing before that row, so the loop streams the rows before
    it with more queued (``lookahead_before``).
    """

    def __call__(self, recent: Record, first: int, plan: Plan, sent: int) -> Plan | None:
        """``recent``: the record of the last executed rows (up to the loop's ``history``), whose first row is row
        ``first`` of the plan; ``plan``: the plan as it stands now; ``sent``: rows already sent (fixed). Return None
        to go on, or the plan that replaces rows ``sent:`` (its first row one period after row ``sent - 1``,
        continuing it; an empty replacement is not possible: end with a hold)."""
        ...


def splice(plan: Plan, sent: int, rest: Plan) -> Plan:
    """``plan``'s first ``sent`` rows followed by ``rest`` (re-timed to follow them; its phases shifted, the phases
    of ``plan`` cut at ``sent``)."""
    if not 0 < sent <= len(plan):
        raise ConfigError(f"splice at row {sent} of a {len(plan)}-row plan: at least one row must have been sent")
    if rest.mover_count != plan.mover_count or not np.array_equal(rest.magbots, plan.magbots):
        raise ConfigError("the replacement plan must drive the same movers and MagBots as the plan it continues")
    period = plan.period or rest.period
    head = slice(0, sent)
    time = np.concatenate([plan.time[head], plan.time[sent - 1] + period * np.arange(1, len(rest) + 1)])
    platform = None
    if plan.platform is not None or rest.platform is not None:
        nan_head = np.full((sent, plan.magbot_count, 6), np.nan)
        nan_rest = np.full((len(rest), plan.magbot_count, 6), np.nan)
        platform = np.concatenate(
            [
                nan_head if plan.platform is None else plan.platform[head],
                nan_rest if rest.platform is None else rest.platform,
            ]
        )
    phases = [seg._replace(stop=min(seg.stop, sent)) for seg in plan.phases if seg.start < sent]
    phases += [Segment(seg.name, seg.start + sent, seg.stop + sent) for seg in rest.phases]
    return Plan(
        time,
        np.concatenate([plan.position[head], rest.position]),
        np.concatenate([plan.velocity[head], rest.velocity]),
        np.concatenate([plan.acceleration[head], rest.acceleration]),
        plan.magbots,
        np.concatenate([plan.coupled[head], rest.coupled]),
        platform,
        tuple(phases),
        plan.name,
        magbot_ids=plan.magbot_ids,
    )


def stream_with_policy(
    plan: Plan,
    backend: Backend,
    cell: Cell,
    policy: PlanPolicy,
    *,
    chunk: int,
    history: int = 200,
    limits: MotionLimits | None = None,
    lookahead: int = 100,
    progress: Callable[[int, int], None] | None = None,
    stall_timeout: float = 5.0,
    lookahead_before: int | None = None,
) -> tuple[Plan, list[BackendState]]:
    """Stream ``plan`` into ``backend``, asking ``policy`` every ``chunk`` executed cycles (module docstring).

    ``history``: executed rows the policy sees each time (the record of all would cost time growing with the run).
    ``lookahead_before``: setpoints kept queued before the policy's ``decisions_from`` row (default ``lookahead``;
    a machine over a network needs more queued than its decisions allow, where nothing is decided).
    Returns the plan as it finally ran (the replacements spliced in) and the state of every executed cycle. On any
    error or Ctrl-C the backend is stopped before the exception propagates.

    Raises:
        GuardViolation: a replacement breaks a limit (nothing of it was sent; the backend is stopped).
        BackendError: the backend refused setpoints, or executed none for ``stall_timeout`` s.
    """
    from magbot6d.motion.guard import check_plan

    if chunk < 1 or lookahead < 1:
        raise ConfigError(f"chunk and lookahead must be at least 1 cycle, got {chunk} and {lookahead}")
    prepare = getattr(backend, "prepare", None)
    block = plan.to_block() if prepare is None else prepare(plan.to_block())
    base = 0  # the plan row that the block's first row is (a replacement's block starts where it was spliced)
    states: list[BackendState] = []
    sent = 0
    decide_at = chunk
    last_progress = _time.monotonic()
    decisions_from = int(getattr(policy, "decisions_from", 0))
    early = lookahead if lookahead_before is None else max(lookahead, lookahead_before)
    try:
        while len(states) < len(plan):
            before = sent < decisions_from
            room = (early if before else lookahead) - backend.pending()
            if room > 0 and sent < len(plan):
                count = min(room, len(plan) - sent, decisions_from - sent if before else len(plan))
                backend.write_setpoints(block.slice(sent - base, sent - base + count))
                sent += count
            new = backend.read_states()
            if not new:
                if _time.monotonic() - last_progress > stall_timeout:
                    raise BackendError(
                        f"the backend executed no setpoint for {stall_timeout:.1f} s ({len(states)} of {len(plan)} "
                        "done); run stopped"
                    )
                _time.sleep(min(backend.cycle_period, 0.001))
                continue
            states.extend(new)
            last_progress = _time.monotonic()
            if progress is not None:
                progress(min(len(states), len(plan)), len(plan))
            if len(states) < decide_at or len(states) >= len(plan) or getattr(policy, "done", False):
                continue
            decide_at = len(states) + chunk
            first = max(0, len(states) - history)
            rest = policy(_recent(plan, states, first), first, plan, sent)
            if rest is None:
                continue
            rest = rest.shifted(float(plan.time[sent - 1] + plan.period))
            previous = (plan.position[sent - 1], plan.velocity[sent - 1], plan.acceleration[sent - 1])
            check_plan(rest, cell, limits=limits, previous=previous, period=plan.period)
            plan = splice(plan, sent, rest)
            block = rest.to_block() if prepare is None else prepare(rest.to_block())
            base = sent
    except BaseException:
        backend.stop()
        raise
    return plan, states[: len(plan)]


def _recent(plan: Plan, states: list[BackendState], first: int) -> Record:
    """The record of executed rows ``first:`` of ``plan``."""
    rows = slice(first, len(states))
    window = Plan(
        plan.time[rows],
        plan.position[rows],
        plan.velocity[rows],
        plan.acceleration[rows],
        plan.magbots,
        plan.coupled[rows],
        None if plan.platform is None else plan.platform[rows],
        (),
        plan.name,
        magbot_ids=plan.magbot_ids,
    )
    return Record.from_states(window, states[rows])
