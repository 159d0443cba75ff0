"""Docking verdicts: what a machine can judge from its record, and the simulation's ground truth beside it.

**Machine verdicts** (every backend, from the :class:`~magbot6d.cell.record.Record` of a manoeuvre with its settle
dwells, :func:`with_settle`):

* **jam**: the plant stopped (a backend fault: a machine's driver error or watchdog, the simulation's
  following-error guard), or in a contact phase (:data:`CONTACT_PHASES`) a mover fell behind its setpoint by more
  than :attr:`SuccessCriteria.jam_following_error`;
* **load transfer** (where the backend reports the controllers' wrenches): each mover's mean controller z force at
  rest over the last :data:`LOAD_WINDOW_S` of the dwells before and after the manoeuvre must drop by the MagBot's
  weight share (:func:`weight_share`) after a drop-off and rise by it after a pick-up, within
  :data:`LOAD_SHARE_TOLERANCE`; less is a **miss** (the movers cannot tell a MagBot that fell from one never taken
  up, so a machine verdict names no ``fall``);
* without wrenches: the operator's answer (``ask``, the CLI's ``--confirm``) or no verdict (``success`` None).

**Ground truth** (a simulation, :class:`~magbot6d.cell.capabilities.DockingTruth` and
:class:`~magbot6d.cell.capabilities.PlatformTruth`): the spring pins, the station's contact forces and the
platform's true pose, with the thresholds of :class:`SuccessCriteria` (see :mod:`magbot6d.experiments.docking`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.capabilities import DockingTrace
from magbot6d.cell.plan import Segment
from magbot6d.cell.record import Record
from magbot6d.cell.station import Station
from magbot6d.control.gains import STANDARD_GRAVITY
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.docking import MoverPlan, Phase, dwell

FloatArray = NDArray[np.float64]
Ask = Callable[[str], bool]
"""Asks the operator a yes/no question about the machine, returns the answer."""

FAILURES = ("jam", "miss", "fall")
"""Named failure classes."""

CONTACT_PHASES = ("insert", "release", "slide_out", "under_forks", "seat", "extract")
"""Phases in which the movers or the MagBot touch the station (jam detection looks at these)."""

LOAD_SHARE_TOLERANCE = 0.3
"""A mover's z force must change by at least (1 - this) of the MagBot's weight share. Why 30 %: the share is the
plant's MagBot mass (the paper's 1.09 kg) split equally, but a real MagBot's centre of mass sits where its links,
docking parts and tool put it (20 mm off centre over the 315 mm mover distance moves ~6 % of the weight from one
mover to the other) and the 1.09 kg may not be the MagBot on the machine; 30 % of the 5.3 N share is 1.6 N, far
above the scatter of a 200 ms mean of the z force at rest, and far from the zero change of a MagBot still carried."""
SETTLE_S = 0.3
"""Dwell before and after each manoeuvre, s (the movers at rest, so the z force is the static load)."""
LOAD_WINDOW_S = 0.2
"""The last part of each dwell whose z force is averaged, s (the first 0.1 s lets the stop ring down)."""

VERDICT_TRUTH = "simulation_truth"
VERDICT_LOAD = "load_transfer"
VERDICT_OPERATOR = "operator"
VERDICT_NONE = "none"
VERDICT_FOLLOWING = "following_error"
VERDICT_FAULT = "backend_fault"

QUESTIONS = {
    "drop_off": "Is the MagBot resting on the forks?",
    "pick_up": "Is the MagBot back on the movers, off the forks?",
}
"""What the operator is asked after each manoeuvre where the backend reports no wrenches."""


@dataclass(frozen=True, slots=True)
class SuccessCriteria:
    """Thresholds of success and of the failure classes (m, rad, N, m/s)."""

    rest_position: float = 0.0015
    """Docked platform position within this of the true hold pose (it sinks ~0.45 mm onto the prongs)."""
    rest_angle: float = math.radians(0.5)
    rest_speed: float = 0.001
    """Largest platform speed of a MagBot at rest, m/s."""
    free_shift: float = 0.0003
    """Largest MagBot displacement while the movers move alone after the drop-off."""
    follow_position: float = 0.001
    """Pick-up test move: platform vs FK of the movers, position norm."""
    follow_angle: float = math.radians(0.3)
    jam_force: float = 80.0
    """Largest normal force between station and MagBot/movers in the contact phases, held for
    ``jam_force_duration`` (the few-ms impact when a released MagBot drops onto the prongs is not a jam)."""
    jam_force_duration: float = 0.03
    jam_following_error: float = 0.0015
    """Largest mover following error in the contact phases (~0.7 mm at 1 m/s travel, less at 0.15 m/s)."""
    fall_drop: float = 0.005
    """Platform this far below the hold height: the MagBot fell off the forks."""
    fall_tilt: float = math.radians(3.0)


CRITERIA = SuccessCriteria()


class VerdictJson(TypedDict):
    """:meth:`Verdict.to_json`."""

    success: bool | None
    failure: str | None
    detail: str
    verdict_source: str


class LoadTransfer(TypedDict):
    """:func:`load_verdict`'s measurements: each mover's mean controller z force at rest before and after, the
    change, and the change as a fraction of the MagBot's weight share (N; mover 1, mover 2)."""

    z_force_before_N: list[float]
    z_force_after_N: list[float]
    z_force_change_N: list[float]
    load_transfer_fraction: list[float]


class FollowingMeasures(TypedDict):
    """What every machine verdict of a completed manoeuvre measures (N, mm)."""

    expected_share_N: float
    max_contact_following_error_mm: float
    max_following_error_mm: float


@dataclass(frozen=True)
class Verdict:
    """One judgement of a manoeuvre: success (None: not verified), the failure class, why, and from what."""

    success: bool | None
    failure: str | None
    detail: str
    source: str
    metrics: Mapping[str, object] = field(default_factory=dict)
    """What the verdict was made from (JSON: numbers, lists of numbers, words)."""

    def to_json(self) -> VerdictJson:
        return {"success": self.success, "failure": self.failure, "detail": self.detail, "verdict_source": self.source}


def weight_share(plant: Plant = LAB_PLANT) -> float:
    """The MagBot's weight carried by each mover, N: half of ``plant.platform.mass`` times g."""
    return 0.5 * plant.platform.mass * STANDARD_GRAVITY


def with_settle(plan: MoverPlan, seconds: float = SETTLE_S) -> MoverPlan:
    """``plan`` with a dwell ``settle_before`` at its start and ``settle_after`` at its end (``plan`` unchanged)."""
    if not (math.isfinite(seconds) and seconds >= LOAD_WINDOW_S):
        raise ConfigError(f"the settle dwell must be at least {LOAD_WINDOW_S} s (the load window), got {seconds!r}")
    first, last = plan.phases[0], plan.phases[-1]
    before = Phase("settle_before", dwell(plan.start, seconds, plan.period), first.coupled)
    after = Phase("settle_after", dwell(plan.end, seconds, plan.period), last.coupled)
    return MoverPlan(plan.name, [before, *plan.phases, after], plan.period)


def phase_following_error(record: Record) -> dict[str, float]:
    """Largest x-y following error of either mover per phase name of ``record``, m."""
    error = record.following_error().max(axis=1)
    out: dict[str, float] = {}
    for seg in record.plan.phases:
        part = error[seg.start : seg.stop]
        out[seg.name] = max(out.get(seg.name, 0.0), float(part.max()) if part.size else 0.0)
    return out


def contact_following_error(phase_errors: Mapping[str, float]) -> float:
    """The largest of ``phase_errors`` (phase name -> m) over :data:`CONTACT_PHASES`, m."""
    return max((phase_errors.get(p, 0.0) for p in CONTACT_PHASES), default=0.0)


def following_jam(phase: str, error: float, criteria: SuccessCriteria = CRITERIA) -> str | None:
    """Why a mover following error of ``error`` (m) in ``phase`` is a jam, or None."""
    if error > criteria.jam_following_error:
        return (
            f"mover following error {error * 1e3:.2f} mm in {phase} (limit {criteria.jam_following_error * 1e3:.2f} mm)"
        )
    return None


def rest_z_force(record: Record, phase: str, window: float = LOAD_WINDOW_S) -> FloatArray | None:
    """(2,) mean controller z force of each mover over the last ``window`` s of ``phase``, N (None: no wrenches)."""
    if record.wrench is None:
        return None
    try:
        rows = record.plan.phase(phase)
    except ConfigError:
        return None
    z = record.wrench[rows, :2, 2]
    z = z[-max(1, round(window / (record.plan.period or 0.001))) :]
    if z.size == 0 or not np.isfinite(z).all():
        return None
    return np.asarray(z.mean(axis=0), dtype=float)


def load_verdict(
    kind: str, before: FloatArray, after: FloatArray, share: float, tolerance: float = LOAD_SHARE_TOLERANCE
) -> tuple[bool, str, LoadTransfer]:
    """Did the load move as ``kind`` (``drop_off``: off the movers, ``pick_up``: onto them) should? Returns
    (success, detail, metrics)."""
    change = np.asarray(before - after if kind == "drop_off" else after - before, dtype=float)
    fraction = change / share
    ok = bool((fraction >= 1.0 - tolerance).all())
    verb = "dropped" if kind == "drop_off" else "rose"
    changes = ", ".join(f"{v:.2f}" for v in change)
    need = f"expected {share:.2f} N each, at least {(1.0 - tolerance) * share:.2f} N"
    if ok:
        where = "the MagBot rests on the station" if kind == "drop_off" else "the movers carry the MagBot"
        detail = f"z force {verb} by {changes} N ({need}): {where}"
        if (fraction > 1.0 + tolerance).any():
            detail += f"; more than {1.0 + tolerance:.1f} x the share: check the plant's MagBot mass"
    else:
        short = ", ".join(str(i + 1) for i in range(2) if fraction[i] < 1.0 - tolerance)
        what = "the movers still carry the MagBot" if kind == "drop_off" else "the movers did not take the MagBot up"
        detail = f"{what}: z force {verb} by {changes} N ({need}; short on mover {short})"
    metrics: LoadTransfer = {
        "z_force_before_N": before.tolist(),
        "z_force_after_N": after.tolist(),
        "z_force_change_N": change.tolist(),
        "load_transfer_fraction": fraction.tolist(),
    }
    return ok, detail, metrics


def machine_verdict(
    kind: str,
    record: Record | None,
    stopped: str | None,
    *,
    plant: Plant = LAB_PLANT,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
) -> Verdict:
    """The verdict a machine can make of a drop-off or pick-up (module docstring) from its ``record`` (None when
    the plant stopped: ``stopped`` says why)."""
    share = weight_share(plant)
    if record is None or stopped is not None:
        return Verdict(False, "jam", f"the machine stopped: {stopped}", VERDICT_FAULT, {"expected_share_N": share})
    errors = phase_following_error(record)
    measured: FollowingMeasures = {
        "expected_share_N": share,
        "max_contact_following_error_mm": contact_following_error(errors) * 1e3,
        "max_following_error_mm": max(errors.values(), default=0.0) * 1e3,
    }
    for phase in CONTACT_PHASES:
        jam = following_jam(phase, errors.get(phase, 0.0), criteria)
        if jam:
            return Verdict(False, "jam", jam, VERDICT_FOLLOWING, measured)
    before, after = rest_z_force(record, "settle_before"), rest_z_force(record, "settle_after")
    if before is not None and after is not None:
        ok, detail, load = load_verdict(kind, before, after, share)
        return Verdict(ok, None if ok else "miss", detail, VERDICT_LOAD, {**measured, **load})
    if ask is None:
        return Verdict(None, None, "not verified: the backend reports no controller wrenches", VERDICT_NONE, measured)
    question = QUESTIONS[kind]
    if ask(question):
        return Verdict(True, None, f"operator: yes to {question!r}", VERDICT_OPERATOR, measured)
    return Verdict(False, "miss", f"operator: no to {question!r}", VERDICT_OPERATOR, measured)


# ---------------------------------------------------------------------------------------------- ground truth


def sustained_station_force(
    trace: DockingTrace, record_phases: Sequence[Segment], criteria: SuccessCriteria = CRITERIA
) -> dict[str, float]:
    """Largest station contact force held for ``jam_force_duration`` per phase name, N (a jam pushes on; the drop
    onto the prongs when the pins let go is a few-millisecond impact): the rolling minimum over the duration."""
    force = trace.station_force
    out: dict[str, float] = {}
    if force.size == 0:
        return out
    step = int(np.median(np.diff(trace.cycle))) if trace.cycle.size > 1 else 1
    period = float(np.median(np.diff(trace.time))) / max(step, 1) if trace.time.size > 1 else 0.001
    width = max(1, round(criteria.jam_force_duration / (max(step, 1) * period)))
    held = np.array([force[max(0, k - width + 1) : k + 1].min() if k + 1 >= width else 0.0 for k in range(force.size)])
    for seg in record_phases:
        rows = (trace.cycle >= seg.start) & (trace.cycle < seg.stop)
        if rows.any():
            out[seg.name] = max(out.get(seg.name, 0.0), float(held[rows].max()))
    return out


def station_force_jam(sustained: Mapping[str, float], criteria: SuccessCriteria = CRITERIA) -> str | None:
    """Why the station contact forces per phase (:func:`sustained_station_force`) are a jam, or None."""
    for phase in CONTACT_PHASES:
        force = sustained.get(phase, 0.0)
        if force > criteria.jam_force:
            return (
                f"station contact force {force:.0f} N held for {criteria.jam_force_duration * 1e3:.0f} ms in {phase} "
                f"(limit {criteria.jam_force:.0f} N)"
            )
    return None


def fell(pose: FloatArray, station: Station, criteria: SuccessCriteria = CRITERIA) -> str | None:
    """Why the platform pose ``pose`` means the MagBot fell off the forks (below them, or tipped), or None."""
    if pose[2] < station.z_hold - criteria.fall_drop:
        return f"platform {(station.z_hold - pose[2]) * 1e3:.1f} mm below the hold height"
    tilt = max(abs(pose[3]), abs(pose[4]))
    if tilt > criteria.fall_tilt:
        return f"platform tipped {math.degrees(tilt):.1f} deg"
    return None


def agreement(truth: Verdict | None, machine: Verdict) -> bool | None:
    """Whether the machine's verdict says the same as the truth (success or not); None where one has none."""
    if truth is None or truth.success is None or machine.success is None:
        return None
    return bool(truth.success) == bool(machine.success)
