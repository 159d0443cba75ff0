"""One drop-off or pick-up on any backend: the plans through the one loop, the machine verdict, and the truth.

The protocol and the verdicts are described in :mod:`magbot6d.experiments.docking`; this module holds one trial
(:func:`drop_off_trial`, :func:`pick_up_trial`) and the manoeuvre runner every docking study uses
(:func:`run_manoeuvre`: a :class:`~magbot6d.motion.docking.MoverPlan` lowered to the cell's plan and run through
:func:`magbot6d.motion.run.run_plan`; :func:`hold`: a hold is a plan too).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import cast

import numpy as np

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import DockingTruth, PlatformTruth, missing
from magbot6d.cell.record import Record
from magbot6d.cell.station import Station
from magbot6d.errors import BackendError, ConfigError
from magbot6d.experiments.docking_results import TrialJson, TrialMetrics
from magbot6d.experiments.docking_verdicts import (
    CONTACT_PHASES,
    CRITERIA,
    VERDICT_NONE,
    VERDICT_TRUTH,
    Ask,
    SuccessCriteria,
    Verdict,
    agreement,
    contact_following_error,
    fell,
    following_jam,
    machine_verdict,
    phase_following_error,
    station_force_jam,
    sustained_station_force,
    with_settle,
)
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.docking import MoverPlan, Phase, dwell
from magbot6d.motion.insertion import GuardedInsertion, InsertionParameters

INSERTIONS = ("planned", "guarded")
"""How a trial inserts: ``planned`` (position-controlled, the plans as made) or ``guarded`` (by feel,
:mod:`magbot6d.motion.guarded_docking`)."""
VERDICT_INSERTION = "guarded_insertion"

TEST_MOVE = (0.05, -0.12, -0.03, 0.0, 0.0, math.radians(8.0))
"""Pick-up test move (platform x, y, z, alpha, beta, gamma; there and back), m and rad."""
TEST_SPEED = 0.25
"""Mover speed limit of the test move, m/s: gentle, since the FK ignores the movers' own tilt, which the
MagBot's inertia causes on the soft tilt axes (parameter set 1) under acceleration: 0.5 deg at 5 m/s^2."""
TEST_ACCELERATION = 1.0
SPEED_HOLD_S = 0.1
"""Hold after the drop-off's free-mover test over which the docked MagBot's speed is measured, s."""
LOOKAHEAD = 500
"""Setpoints kept queued ahead of the plant (0.5 s at 1 ms: several hundred on a real network)."""
Progress = Callable[[str], None]


@dataclass
class Trial:
    """One drop-off or pick-up: the result (the truth where known, else the machine's verdict) and both verdicts."""

    kind: str
    success: bool | None
    """None: not verified (a machine without wrenches and without an operator to tell)."""
    failure: str | None
    detail: str
    offset: tuple[float, float, float] | None = (0.0, 0.0, 0.0)
    """True station minus believed station: dx, dy (m, world), dyaw (rad); None where unknown (a machine)."""
    duration_s: float = 0.0
    """Planned duration of the manoeuvre with its settle dwells, s."""
    metrics: TrialMetrics = field(default_factory=lambda: TrialMetrics())
    verdict_source: str = VERDICT_NONE
    """Where ``success`` comes from: ``simulation_truth``, or the machine's (``load_transfer``, ``operator``,
    ``none``, ``following_error``, ``backend_fault``)."""
    machine: Verdict | None = None
    truth: Verdict | None = None
    executed_s: float = 0.0
    """What the plant executed for this trial, its checks' test moves and holds included, s."""

    @property
    def peak_contact_force(self) -> float | None:
        """The largest contact force between the station and the MagBot or movers in this trial, N (the
        simulation's contact truth, sampled every 10 ms); None where unknown (a machine)."""
        value = self.metrics.get("max_station_force_N")
        return None if value is None else float(value)

    @property
    def sustained_contact_force(self) -> float | None:
        """The largest station contact force held for 30 ms in this trial, N (the truth); None where unknown."""
        value = self.metrics.get("max_sustained_station_force_N")
        return None if value is None else float(value)

    @property
    def felt_station(self) -> Station | None:
        """Where a guarded insertion felt the station (None: a planned insertion, or one that did not seat)."""
        felt = self.metrics.get("felt_station_mm_deg")
        if not felt:
            return None
        return Station(felt[0] * 1e-3, felt[1] * 1e-3, math.radians(felt[2]), felt[3] * 1e-3)

    @property
    def agree(self) -> bool | None:
        """Whether the machine verdict says what the truth says (None without both)."""
        return None if self.machine is None else agreement(self.truth, self.machine)

    def to_json(self) -> TrialJson:
        off = (
            None if self.offset is None else [self.offset[0] * 1e3, self.offset[1] * 1e3, math.degrees(self.offset[2])]
        )
        return {
            "kind": self.kind,
            "success": self.success,
            "failure": self.failure,
            "detail": self.detail,
            "duration_s": self.duration_s,
            "executed_s": self.executed_s,
            "metrics": self.metrics.copy(),
            "peak_contact_force_N": self.peak_contact_force,
            "sustained_contact_force_N": self.sustained_contact_force,
            "offset_mm_deg": off,
            "verdict_source": self.verdict_source,
            "machine": None if self.machine is None else self.machine.to_json(),
            "truth": None if self.truth is None else self.truth.to_json(),
            "agree": self.agree,
        }

    as_dict = to_json


def has_truth(backend: object) -> bool:
    """Whether ``backend`` offers the docking ground truth (the pins, the station forces, the platform)."""
    return not missing(backend, DockingTruth, PlatformTruth)


# ---------------------------------------------------------------------------------------------- one manoeuvre
def run_manoeuvre(
    plan: MoverPlan,
    backend: Backend,
    plant: Plant = LAB_PLANT,
    records: list[tuple[str, Record]] | None = None,
    label: str | None = None,
    policy: GuardedInsertion | None = None,
) -> tuple[Record | None, str | None]:
    """Run ``plan`` through the one execution loop; (record, None), or (None, why) where the plant stopped.

    The docking truth (where offered) is cleared first, so :meth:`DockingTruth.docking_trace` afterwards covers
    this plan's rows. ``records`` receives (``label`` or the plan's name, record). A plan the guard refuses raises
    GuardViolation before anything moves. ``policy``: a force-guarded insertion deciding the contact phase online
    (a decision per chunk, with its parameters' lookahead queued while it decides, so it acts on what the movers
    felt that long ago; the rows before its phase stream with :data:`LOOKAHEAD` queued).
    """
    from magbot6d.motion.docking import as_plan
    from magbot6d.motion.run import run_plan

    if isinstance(backend, DockingTruth):
        backend.docking_trace()
    try:
        if policy is None:
            record = run_plan(as_plan(plan, plant), backend, plant, lookahead=LOOKAHEAD)
        else:
            chunk = policy.chunk_rows
            record = run_plan(
                as_plan(plan, plant),
                backend,
                plant,
                lookahead=LOOKAHEAD,
                decision_lookahead=policy.lookahead_rows,
                policy=policy,
                chunk=chunk,
                history=policy.history_rows,
            )
    except BackendError as exc:
        return None, str(exc)
    if records is not None:
        records.append((label or plan.name, record))
    return record, None


def movers_now(backend: Backend) -> np.ndarray:
    """(2, 3) the movers' commanded x, y, gamma now."""
    return np.asarray(backend.current_state().mover_setpoint, dtype=float)[:2][:, [0, 1, 5]]


def hold(
    backend: Backend,
    seconds: float,
    coupled: bool,
    plant: Plant = LAB_PLANT,
    records: list[tuple[str, Record]] | None = None,
) -> tuple[Record | None, str | None]:
    """The movers held where they are commanded for ``seconds`` (a plan, like every motion)."""
    period = backend.cycle_period
    plan = MoverPlan("hold", [Phase("hold", dwell(movers_now(backend), seconds, period), coupled)], period)
    return run_manoeuvre(plan, backend, plant, records)


def _offset(true: Station, believed: Station) -> tuple[float, float, float]:
    return (true.x - believed.x, true.y - believed.y, true.yaw - believed.yaw)


def _trial(
    kind: str,
    plan: MoverPlan,
    machine: Verdict,
    truth: Verdict | None,
    offset: tuple[float, float, float] | None,
    metrics: TrialMetrics,
    ran: Sequence[tuple[str, Record]] = (),
    records: list[tuple[str, Record]] | None = None,
) -> Trial:
    shown = truth if truth is not None else machine
    source = VERDICT_TRUTH if truth is not None else machine.source
    if records is not None:
        records.extend(ran)
    return Trial(
        kind,
        shown.success,
        shown.failure,
        shown.detail,
        offset,
        plan.duration,
        # The verdicts' measurements (each verdict's keys are TrialMetrics' own; a Verdict keeps them untyped).
        cast(TrialMetrics, {**machine.metrics, **metrics, **(truth.metrics if truth is not None else {})}),
        source,
        machine,
        truth,
        sum(len(r) for _, r in ran) * plan.period,
    )


def _contact_truth(
    backend: Backend, record: Record | None, criteria: SuccessCriteria
) -> tuple[str | None, TrialMetrics, tuple[bool, bool]]:
    """The jam the station's forces or the contact-phase following errors show (or None), the trial's contact
    metrics, and whether a counter pin pushed each spring pin out (from the docking truth's trace of the plan)."""
    assert isinstance(backend, DockingTruth)
    trace = backend.docking_trace()
    errors = {} if record is None else phase_following_error(record)
    phases = () if record is None else record.plan.phases
    sustained = sustained_station_force(trace, phases, criteria)
    metrics: TrialMetrics = {
        "max_station_force_N": float(trace.station_force.max()) if trace.station_force.size else 0.0,
        "max_sustained_station_force_N": max(sustained.values(), default=0.0),
        "max_contact_following_error_mm": contact_following_error(errors) * 1e3,
    }
    jam = None
    for phase in CONTACT_PHASES:
        jam = station_force_jam({phase: sustained.get(phase, 0.0)}, criteria) or following_jam(
            phase, errors.get(phase, 0.0), criteria
        )
        if jam:
            break
    return jam, metrics, trace.released


def _run_and_judge(
    kind: str,
    plan: MoverPlan,
    backend: Backend,
    plant: Plant,
    criteria: SuccessCriteria,
    ask: Ask | None,
    truth_known: bool,
    policy: GuardedInsertion | None = None,
    planned_s: float | None = None,
) -> tuple[Record | None, str | None, Verdict, list[tuple[str, Record]]]:
    """Run one manoeuvre (``kind``: drop_off or pick_up) and give the machine's verdict on it; the operator is asked
    only where the backend has no truth. Returns (record, why it stopped, verdict, the records that ran).

    With a guarded insertion (``policy``) that did not seat, the verdict is its outcome (the station out of reach,
    or the force limit: never a success); a seated one adds what it felt to the verdict's metrics. ``planned_s``:
    the duration of the same manoeuvre planned position-controlled (same start, same believed station), against
    which a guarded one's time is measured (``insertion_added_s``)."""
    ran: list[tuple[str, Record]] = []
    record, stopped = run_manoeuvre(plan, backend, plant, ran, kind.replace("_", "-"), policy)
    machine = machine_verdict(kind, record, stopped, plant=plant, criteria=criteria, ask=None if truth_known else ask)
    took = None if record is None else len(record) * plan.period
    planned = plan.duration if planned_s is None else planned_s
    timing = {
        "manoeuvre_s": took,
        "planned_manoeuvre_s": planned,
        "insertion_added_s": None if took is None or policy is None else took - planned,
    }
    machine = Verdict(machine.success, machine.failure, machine.detail, machine.source, {**machine.metrics, **timing})
    if policy is not None:
        outcome = policy.outcome
        felt = None if outcome is None or outcome.station is None else outcome.station
        extra: TrialMetrics = {
            "insertion": "guarded" if outcome is None else outcome.kind,
            "felt_peak_force_N": policy.peak_force,
            "guarded_s": None if outcome is None else outcome.guarded_s,
            "insertion_events_s": dict(policy.events),
            "felt_station_mm_deg": None
            if felt is None
            else [felt.x * 1e3, felt.y * 1e3, math.degrees(felt.yaw), felt.z_hold * 1e3],
        }
        if stopped is None and outcome is not None and outcome.kind != "seated":
            failure = "jam" if outcome.kind == "force_limit" else "miss"
            machine = Verdict(False, failure, outcome.detail, VERDICT_INSERTION, {**machine.metrics, **extra})
        else:
            machine = Verdict(
                machine.success, machine.failure, machine.detail, machine.source, {**machine.metrics, **extra}
            )
    return record, stopped, machine, ran


def plan_manoeuvre(
    kind: str,
    backend: Backend,
    believed: Station,
    plant: Plant,
    insertion: str,
    *,
    start: Sequence[float] | np.ndarray | None = None,
    end_pose: Sequence[float] | np.ndarray | None = None,
    probe: bool = False,
    parameters: InsertionParameters | None = None,
) -> tuple[MoverPlan, GuardedInsertion | None]:
    """The drop-off (from platform pose ``start``) or pick-up (from where the movers are, to ``end_pose``) with its
    settle dwells, planned (no policy) or with a guarded insertion (its policy, with ``parameters``: default
    :data:`~magbot6d.motion.guarded_docking.INSERTION`, a simulation's)."""
    from magbot6d.experiments.docking_verdicts import SETTLE_S
    from magbot6d.motion.docking import drop_off, pick_up
    from magbot6d.motion.guarded_docking import INSERTION, guarded_drop_off, guarded_pick_up

    if insertion not in INSERTIONS:
        raise ConfigError(f"insertion {insertion!r} is not one of {', '.join(INSERTIONS)}")
    period = backend.cycle_period
    if insertion == "planned":
        if kind == "drop_off":
            assert start is not None
            return with_settle(drop_off(start, believed, plant, period=period)), None
        return with_settle(pick_up(movers_now(backend), believed, plant, end_pose=end_pose, period=period)), None
    settle = round(SETTLE_S / period)
    chosen = INSERTION if parameters is None else parameters
    policy: GuardedInsertion
    if kind == "drop_off":
        assert start is not None
        plan, policy = guarded_drop_off(
            start, believed, plant, period=period, settle_rows=settle, probe=probe, insertion=chosen
        )
    else:
        plan, policy = guarded_pick_up(
            movers_now(backend), believed, plant, end_pose=end_pose, period=period, settle_rows=settle, insertion=chosen
        )
    policy.settle_after = SETTLE_S
    return with_settle(plan), policy


def drop_off_trial(
    backend: Backend,
    believed: Station,
    start: Sequence[float] | np.ndarray,
    *,
    true: Station | None = None,
    plant: Plant = LAB_PLANT,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
    records: list[tuple[str, Record]] | None = None,
    insertion: str = "planned",
    probe: bool = False,
    parameters: InsertionParameters | None = None,
) -> Trial:
    """Drop the MagBot off (planned for ``believed``); the machine verdict, and the truth against ``true`` (the
    station's true pose; default ``believed``) where the backend has it. ``records`` receives every record.
    ``insertion``: one of :data:`INSERTIONS`; ``probe`` (guarded only): feel across too (station calibration);
    ``parameters``: the guarded insertion's (default a simulation's; a machine's cell gives its own)."""
    from magbot6d.motion.docking import movers_only
    from magbot6d.motion.timing import MotionLimits

    truth_known = has_truth(backend)
    true = believed if true is None else true
    offset = _offset(true, believed) if truth_known else None
    plan, policy = plan_manoeuvre(
        "drop_off", backend, believed, plant, insertion, start=start, probe=probe, parameters=parameters
    )
    planned_s = plan_manoeuvre("drop_off", backend, believed, plant, "planned", start=start)[0].duration
    record, stopped, machine, ran = _run_and_judge(
        "drop_off", plan, backend, plant, criteria, ask, truth_known, policy, planned_s
    )
    if not truth_known:
        return _trial("drop_off", plan, machine, None, offset, {}, ran, records)
    assert isinstance(backend, DockingTruth) and isinstance(backend, PlatformTruth)
    jam, metrics, released = _contact_truth(backend, record, criteria)

    def truth(success: bool, failure: str | None, detail: str) -> Trial:
        verdict = Verdict(success, failure, detail, VERDICT_TRUTH)
        return _trial("drop_off", plan, machine, verdict, offset, metrics, ran, records)

    if stopped is not None:
        if not all(released):
            missing_pin = ", ".join(str(i + 1) for i in range(2) if not released[i])
            return truth(
                False,
                "miss",
                f"the counter pin never pushed spring pin {missing_pin} back; the movers then jammed: {stopped}",
            )
        return truth(False, "jam", jam or f"simulation guard: {stopped}")
    pose = backend.platform_truth()
    why = fell(pose, true, criteria)
    if why:
        return truth(False, "fall", why)
    if any(backend.latched()):
        return truth(False, "miss", "a spring pin was never pushed back (the MagBot stayed on the movers)")
    if jam:
        return truth(False, "jam", jam)
    # Movers alone: back off further and return; the MagBot must not move.
    here = movers_now(backend)
    away = here.copy()
    away[:, 1] -= 0.08
    limits = MotionLimits.from_plant(plant, velocity=1.0, acceleration=5.0)
    test = movers_only(here, [away, here], plant, limits=limits)
    before = backend.platform_truth()
    moved, test_stop = run_manoeuvre(test, backend, plant, ran)
    shift = 0.0
    if moved is not None and moved.platform_actual is not None:
        shift = float(np.max(np.linalg.norm(moved.platform_actual[:, 0, :3] - before[:3], axis=1)))
    speed = math.inf
    if test_stop is None:
        rest = backend.platform_truth()
        test_stop = hold(backend, SPEED_HOLD_S, False, plant, ran)[1]
        speed = float(np.linalg.norm(backend.platform_truth()[:3] - rest[:3]) / SPEED_HOLD_S)
    after = backend.platform_truth()
    hold_pose = np.array(true.hold_pose)
    position_error = float(np.linalg.norm(after[:3] - hold_pose[:3]))
    angle_error = float(np.max(np.abs((after[3:] - hold_pose[3:] + math.pi) % (2 * math.pi) - math.pi)))
    metrics.update(
        {
            "rest_position_error_mm": position_error * 1e3,
            "rest_angle_error_deg": math.degrees(angle_error),
            "rest_speed_mm_s": speed * 1e3,
            "free_move_shift_mm": shift * 1e3,
            "rest_z_below_hold_mm": (hold_pose[2] - after[2]) * 1e3,
        }
    )
    if test_stop is not None:
        return truth(False, "jam", f"movers could not move away: {test_stop}")
    why = fell(after, true, criteria)
    if why:
        return truth(False, "fall", why)
    if shift > criteria.free_shift:
        return truth(False, "miss", f"the MagBot moved {shift * 1e3:.2f} mm with the movers (not free)")
    if position_error > criteria.rest_position or angle_error > criteria.rest_angle:
        return truth(
            False,
            "miss",
            f"MagBot rests {position_error * 1e3:.2f} mm / {math.degrees(angle_error):.2f} deg off the hold pose",
        )
    if speed > criteria.rest_speed:
        return truth(False, "miss", f"MagBot still moving at {speed * 1e3:.2f} mm/s")
    return truth(True, None, "resting on the forks, pins out, movers free")


def pick_up_trial(
    backend: Backend,
    believed: Station,
    *,
    true: Station | None = None,
    end_pose: Sequence[float] | np.ndarray | None = None,
    plant: Plant = LAB_PLANT,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
    records: list[tuple[str, Record]] | None = None,
    insertion: str = "planned",
    parameters: InsertionParameters | None = None,
) -> Trial:
    """Pick the docked MagBot up (planned for ``believed``, from where the movers are, ending at ``end_pose``); the
    machine verdict, and where the backend has the truth a test move that the platform must follow."""
    from magbot6d.motion.docking import platform_phase
    from magbot6d.motion.run import platform_from_movers
    from magbot6d.motion.timing import MotionLimits

    truth_known = has_truth(backend)
    true = believed if true is None else true
    offset = _offset(true, believed) if truth_known else None
    plan, policy = plan_manoeuvre(
        "pick_up", backend, believed, plant, insertion, end_pose=end_pose, parameters=parameters
    )
    planned_s = plan_manoeuvre("pick_up", backend, believed, plant, "planned", end_pose=end_pose)[0].duration
    record, stopped, machine, ran = _run_and_judge(
        "pick_up", plan, backend, plant, criteria, ask, truth_known, policy, planned_s
    )
    if not truth_known:
        return _trial("pick_up", plan, machine, None, offset, {}, ran, records)
    assert isinstance(backend, DockingTruth) and isinstance(backend, PlatformTruth)
    jam, metrics, _ = _contact_truth(backend, record, criteria)

    def truth(success: bool, failure: str | None, detail: str) -> Trial:
        verdict = Verdict(success, failure, detail, VERDICT_TRUTH)
        return _trial("pick_up", plan, machine, verdict, offset, metrics, ran, records)

    if stopped is not None:
        return truth(False, "jam", jam or f"simulation guard: {stopped}")
    pose = backend.platform_truth()
    latched = backend.latched()
    if not all(latched):
        why = fell(pose, true, criteria)
        if why and not any(latched):
            return truth(False, "miss", f"no pin snapped in ({why})")
        if why:
            return truth(False, "fall", why)
        absent = [str(i + 1) for i, on in enumerate(latched) if not on]
        return truth(False, "miss", f"spring pin(s) {', '.join(absent)} did not snap in")
    if jam:
        return truth(False, "jam", jam)
    # Test move with the MagBot on the movers: down, sideways and turned, and back.
    last = plan.phases[-2]  # the last manoeuvre phase (before settle_after)
    pre = np.array(last.platform[-1]) if last.platform is not None else pose
    target = pre + np.array(TEST_MOVE)
    limits = MotionLimits.from_plant(plant, velocity=TEST_SPEED, acceleration=TEST_ACCELERATION)
    period = backend.cycle_period
    test = MoverPlan("test_move", period=period)
    test.add(platform_phase("test_out", pre, target, plant, limits, period))
    test.add(platform_phase("test_back", target, pre, plant, limits, period))
    moved, test_stop = run_manoeuvre(test, backend, plant, ran)
    follow_p = follow_a = math.inf
    if moved is not None and moved.platform_actual is not None:
        fk = platform_from_movers(moved.actual_position[:, :2], plant)
        diff = moved.platform_actual[:, 0] - fk
        diff[:, 3:] = (diff[:, 3:] + math.pi) % (2 * math.pi) - math.pi
        position = np.linalg.norm(diff[:, :3], axis=1)
        angle = np.max(np.abs(diff[:, 3:]), axis=1)
        follow_p = float(np.nanmax(np.where(np.isfinite(position), position, math.inf)))
        follow_a = float(np.nanmax(np.where(np.isfinite(angle), angle, math.inf)))
    metrics.update({"follow_position_error_mm": follow_p * 1e3, "follow_angle_error_deg": math.degrees(follow_a)})
    if test_stop is not None:
        return truth(False, "jam", f"test move failed: {test_stop}")
    pose = backend.platform_truth()
    if fell(pose, Station(true.x, true.y, true.yaw, pre[2]), criteria) or not all(backend.latched()):
        return truth(False, "fall", "the MagBot came off the movers during the test move")
    if follow_p > criteria.follow_position or follow_a > criteria.follow_angle:
        return truth(
            False,
            "fall",
            f"platform {follow_p * 1e3:.2f} mm / {math.degrees(follow_a):.2f} deg off the movers' FK in the test move",
        )
    return truth(True, None, "latched, follows the movers")


def check_backend_accepts(plans: Sequence[MoverPlan], backend: Backend, plant: Plant = LAB_PLANT) -> None:
    """Run the backend's own setpoint check (where it has one: ``pack`` and ``check_records``, as the ADS backend)
    on the whole of every plan before anything moves; ConfigError if it would refuse one (else a refusal would
    stop the machine halfway through a manoeuvre, the MagBot released in the station)."""
    from magbot6d.motion.docking import plan_setpoints

    pack = getattr(backend, "pack", None)
    check = getattr(backend, "check_records", None)
    if pack is None or check is None:
        return
    for plan in plans:
        try:
            check(pack(plan_setpoints(plan, plant)))
        except BackendError as exc:
            raise ConfigError(
                f"the backend refuses the {plan.name} plan before anything moves ({exc}); nothing moved"
            ) from None
