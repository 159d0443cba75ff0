"""Docking, reconfiguration and the application example on a real machine (``--backend ads``), measured honestly.

On the ADS backend Python sees the movers (set and actual poses) and, where the PLC exposes them, the
controllers' forces and torques. It does not see the platform, the spring pins, the station's forks, the product or
the workpiece. So a verdict comes only from what the machine reports:

* **jam**: the machine stopped (a backend fault: driver error, watchdog, refused setpoints), or in a contact phase
  (:data:`~magbot6d.experiments.docking.CONTACT_PHASES`) a mover fell behind its setpoint by more than
  :attr:`~magbot6d.experiments.docking.SuccessCriteria.jam_following_error`;
* **load transfer** (where the PLC exposes wrenches): each mover's mean controller z force at rest, over the last
  :data:`LOAD_WINDOW_S` of a dwell before and after the manoeuvre (:func:`with_settle`), must drop by the MagBot's
  weight share (:func:`weight_share`) after a drop-off and rise by it after a pick-up, within
  :data:`LOAD_SHARE_TOLERANCE`; less is a **miss**. A MagBot that fell off the movers looks like one that was never
  taken up: the movers cannot tell a fall from a miss, so a machine run reports no ``fall``;
* without wrenches there is no verdict (``success: None``, ``verdict_source: "none"``) unless an operator is asked
  (``ask``: the CLI's ``--confirm``), ``verdict_source: "operator"``.

After a failure (jam or miss) the run stops: the MagBot's state is unknown and a person has to look before the
machine moves again. The application's product never reaches the PLC: its delivery is the operator's word or none.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from magbot6d.backends.base import Backend
from magbot6d.control.gains import STANDARD_GRAVITY
from magbot6d.errors import BackendError, ConfigError
from magbot6d.experiments.docking import (
    CONTACT_PHASES,
    SuccessCriteria,
    Trial,
    _rate,
    contact_following_error,
    following_jam,
    start_pose,
    station_mm_deg,
)
from magbot6d.experiments.machine import LOOKAHEAD, go_to
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.docking import DEFAULT_STATION, MoverPlan, Phase, PlanRecord, Station, dwell

if TYPE_CHECKING:
    from magbot6d.experiments.application import CyclePlan

Ask = Callable[[str], bool]
"""Asks the operator a yes/no question about the machine, returns the answer."""
Progress = Callable[[str], None]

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

CRITERIA = SuccessCriteria()
"""The default thresholds (the simulation's; a machine run uses ``jam_following_error``)."""

VERDICT_LOAD = "load_transfer"
VERDICT_OPERATOR = "operator"
VERDICT_NONE = "none"
VERDICT_FOLLOWING = "following_error"
VERDICT_FAULT = "backend_fault"

QUESTIONS = {
    "drop_off": "Is the MagBot resting on the forks?",
    "pick_up": "Is the MagBot back on the movers, off the forks?",
}
"""What the operator is asked after each manoeuvre where the PLC exposes no wrenches."""
APPLICATION_QUESTION = "Did the product land in the container?"

NOBODY_TO_CONFIRM = (
    "--confirm needs a person at the machine who answers y or n on stdin after each step the machine cannot judge "
    "itself; run the command in a terminal at the machine, or drop --confirm (those steps are then not verified)"
)
"""Why ``--confirm`` is refused without a terminal on stdin (and what the end of the input says mid-run)."""
CONFIRM_ATTEMPTS = 3
"""Tries per question before an unreadable answer stops the study."""
STOPPED_AT_REST = (
    "the study stopped between steps with the machine at rest, the MagBot where the last step left it (possibly in "
    "the station): look at the machine before moving it"
)

CYCLE_TIME_SOURCE = "executed setpoints x PLC cycle"
"""Where a machine application cycle's ``cycle_time_s`` comes from."""
CYCLE_TIME_NOTE = (
    "the PLC executes one setpoint per task cycle and any stop (an underrun included) ends the run, so a completed "
    "cycle takes its executed setpoint count times the PLC cycle: the plan's duration, by construction "
    "(deterministic streaming), not a timing measured on the mechanism; wall_cycle_s is the host's clock around "
    "each cycle (guard, buffer fill and read-back included)"
)
"""What the machine application's cycle time is, and what ``wall_cycle_s`` is (metrics and report)."""

NOT_MEASURED = (
    "no platform pose (no motion capture): where the MagBot is comes from the movers' forward kinematics only",
    "no spring-pin, fork or station contact sensing: a jam shows only as a mover following error or a machine stop",
    "no product or workpiece sensing: their fate is the operator's word (--confirm) or unknown",
)
"""What a machine run cannot measure (in every machine report)."""


def operator_confirm(
    reader: TextIO | None = None, writer: TextIO | None = None, attempts: int = CONFIRM_ATTEMPTS
) -> Ask:
    """An :data:`Ask` that puts each question to the operator (``writer``, default stderr) and reads y or n
    (``reader``, default stdin; ``y``/``yes``/``n``/``no``, any case), on :func:`~magbot6d.experiments.machine.
    ask_operator`. Anything else is explained and asked again, ``attempts`` times in all.

    Raises ConfigError at the end of the input (:data:`NOBODY_TO_CONFIRM`) or after ``attempts`` unreadable
    answers; the studies ask only between steps, with the machine at rest.
    """
    from magbot6d.experiments.machine import ask_operator

    def ask(question: str) -> bool:
        src = sys.stdin if reader is None else reader
        dst = sys.stderr if writer is None else writer
        nobody = f"no answer to {question!r} (end of input): {NOBODY_TO_CONFIRM}; {STOPPED_AT_REST}"
        for _ in range(attempts):
            line = ask_operator(f"{question} [y/n]: ", src, dst, nobody)
            answer = line.lower()
            if answer in ("y", "yes"):
                return True
            if answer in ("n", "no"):
                return False
            dst.write(f"not an answer: {line!r}; type y or n, then Enter\n")
        raise ConfigError(f"no y/n answer to {question!r} after {attempts} tries; {STOPPED_AT_REST}")

    return ask


def weight_share(plant: Plant = LAB_PLANT) -> float:
    """The MagBot's weight carried by each mover, N: half of ``plant.platform.mass`` times g."""
    return 0.5 * plant.platform.mass * STANDARD_GRAVITY


def parse_station(text: str, plant: Plant = LAB_PLANT, z_hold: float = DEFAULT_STATION.z_hold) -> Station:
    """The station from ``"X_MM,Y_MM,YAW_DEG"`` (the CLI's ``--station``); ConfigError for anything else.

    The hold point must lie on the tiles; whether the manoeuvres fit around it is the plans' guard's call.
    """
    parts = [p.strip() for p in text.split(",")]
    how = "give --station X_MM,Y_MM,YAW_DEG, e.g. --station 480,600,0 (the default)"
    if len(parts) != 3:
        raise ConfigError(f"--station {text!r} has {len(parts)} value(s), not 3; {how}")
    try:
        x_mm, y_mm, yaw_deg = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--station {text!r} is not three numbers; {how}") from None
    if not all(math.isfinite(v) for v in (x_mm, y_mm, yaw_deg)):
        raise ConfigError(f"--station {text!r} must be finite numbers; {how}")
    width, depth = plant.tiles.width * 1e3, plant.tiles.depth * 1e3
    if not (0.0 < x_mm < width and 0.0 < y_mm < depth):
        raise ConfigError(
            f"--station {text!r}: the hold point ({x_mm:g}, {y_mm:g}) mm is off the tiles of plant {plant.name!r} "
            f"(0-{width:g} x 0-{depth:g} mm); give the point where the MagBot's centre is held"
        )
    return Station(x_mm * 1e-3, y_mm * 1e-3, math.radians(yaw_deg), z_hold)


@dataclass
class MachineTrial(Trial):
    """A drop-off or pick-up on a machine: a :class:`~magbot6d.experiments.docking.Trial` and where its verdict
    came from (``load_transfer``, ``operator``, ``none``, ``following_error``, ``backend_fault``)."""

    verdict_source: str = VERDICT_NONE

    def as_dict(self) -> dict[str, Any]:
        out = super().as_dict()
        out["offset_mm_deg"] = None  # the true station's offset from the believed one is unknown on a machine
        return out


def with_settle(plan: MoverPlan, seconds: float = SETTLE_S) -> MoverPlan:
    """``plan`` with a dwell ``settle_before`` at its start and ``settle_after`` at its end (``plan`` unchanged)."""
    if not (math.isfinite(seconds) and seconds >= LOAD_WINDOW_S):
        raise ConfigError(f"the settle dwell must be at least {LOAD_WINDOW_S} s (the load window), got {seconds!r}")
    first, last = plan.phases[0], plan.phases[-1]
    before = Phase("settle_before", dwell(plan.start, seconds, plan.period), first.coupled)
    after = Phase("settle_after", dwell(plan.end, seconds, plan.period), last.coupled)
    return MoverPlan(plan.name, [before, *plan.phases, after], plan.period)


def rest_z_force(record: PlanRecord, phase: str, window: float = LOAD_WINDOW_S) -> np.ndarray | None:
    """(2,) mean controller z force of each mover over the last ``window`` s of ``phase``, N (None: no wrenches)."""
    if record.mover_wrench is None:
        return None
    rows = record.phase(phase)
    z = record.mover_wrench[rows, :, 2]
    z = z[-max(1, round(window / record.period)) :]
    if z.size == 0 or not np.isfinite(z).all():
        return None
    return np.asarray(z.mean(axis=0))


def load_verdict(
    kind: str, before: np.ndarray, after: np.ndarray, share: float, tolerance: float = LOAD_SHARE_TOLERANCE
) -> tuple[bool, str, dict[str, Any]]:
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
    metrics = {
        "z_force_before_N": before.tolist(),
        "z_force_after_N": after.tolist(),
        "z_force_change_N": change.tolist(),
        "load_transfer_fraction": fraction.tolist(),
    }
    return ok, detail, metrics


def run_manoeuvre(
    kind: str,
    plan: MoverPlan,
    backend: Backend,
    *,
    plant: Plant = LAB_PLANT,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
    settle: float = SETTLE_S,
) -> tuple[MachineTrial, PlanRecord | None]:
    """Run a drop-off or pick-up ``plan`` (with its settle dwells) on ``backend`` and judge it (module docstring).

    Returns the trial and the record (None if the machine stopped). A plan the guard refuses raises
    GuardViolation before anything moves.
    """
    from magbot6d.motion.docking import run_plan

    plan = with_settle(plan, settle)
    share = weight_share(plant)

    def trial(success: bool | None, failure: str | None, detail: str, source: str, **extra: Any) -> MachineTrial:
        metrics = {"expected_share_N": share, **extra}
        return MachineTrial(
            kind, success, failure, detail, duration_s=plan.duration, metrics=metrics, verdict_source=source
        )

    try:
        record = run_plan(plan, backend, plant=plant, lookahead=LOOKAHEAD)
    except BackendError as exc:
        return trial(False, "jam", f"the machine stopped: {exc}", VERDICT_FAULT), None
    errors = record.phase_following_error()
    measured: dict[str, Any] = {
        "max_contact_following_error_mm": contact_following_error(errors) * 1e3,
        "max_following_error_mm": max(errors.values(), default=0.0) * 1e3,
    }
    for phase in CONTACT_PHASES:
        jam = following_jam(phase, errors.get(phase, 0.0), criteria)
        if jam:
            return trial(False, "jam", jam, VERDICT_FOLLOWING, **measured), record
    before, after = rest_z_force(record, "settle_before"), rest_z_force(record, "settle_after")
    if before is not None and after is not None:
        ok, detail, load = load_verdict(kind, before, after, share)
        return trial(ok, None if ok else "miss", detail, VERDICT_LOAD, **measured, **load), record
    if ask is None:
        detail = "not verified: the PLC exposes no controller wrenches"
        return trial(None, None, detail, VERDICT_NONE, **measured), record
    question = QUESTIONS[kind]
    if ask(question):
        return trial(True, None, f"operator: yes to {question!r}", VERDICT_OPERATOR, **measured), record
    return trial(False, "miss", f"operator: no to {question!r}", VERDICT_OPERATOR, **measured), record


def check_backend_accepts(plans: Sequence[MoverPlan], backend: Backend, plant: Plant = LAB_PLANT) -> None:
    """Run the backend's own setpoint check (where it has one: ``pack`` and ``check_records``, as the ADS backend)
    on the whole of every plan before anything moves; ConfigError if it would refuse one.

    Without this, a backend that refused part of a plan would stop the machine halfway through a manoeuvre (the
    MagBot released in the station, the movers still in its rails). The ADS backend checks the rows without the
    MagBot (``SetpointBlock.coupled`` False, ``FLAG_DETACHED``) as movers acting alone: limits, tiles, no overlap."""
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


def machine_rate(trials: Sequence[Trial]) -> dict[str, Any]:
    """Success count and failures as :func:`~magbot6d.experiments.docking._rate`; ``success`` None while any trial
    is unverified (counted in ``unverified``)."""
    rate = _rate(trials)
    unverified = sum(1 for t in trials if t.success is None)
    if unverified:
        rate["success"] = None
    rate["unverified"] = unverified
    return rate


def _label(trial: Trial | None) -> str:
    if trial is None:
        return "not run"
    if trial.success is None:
        return "not verified"
    return "ok" if trial.success else f"{trial.failure} ({trial.detail})"


def _verdict_source(backend: Backend, ask: Ask | None) -> str:
    if backend.current_state().mover_wrench is not None:
        return VERDICT_LOAD
    return VERDICT_OPERATOR if ask is not None else VERDICT_NONE


def _machine_notes(backend_name: str, source: str) -> dict[str, Any]:
    from magbot6d.experiments.machine import PLATFORM_SOURCE

    return {
        "backend": backend_name,
        "verdict_source": source,
        "platform_source": PLATFORM_SOURCE,
        "not_measured": list(NOT_MEASURED),
    }


def _criteria(criteria: SuccessCriteria, plant: Plant, settle: float) -> dict[str, float]:
    return {
        "jam_following_error": criteria.jam_following_error,
        "load_share_tolerance": LOAD_SHARE_TOLERANCE,
        "expected_share_N": weight_share(plant),
        "settle_s": settle,
        "load_window_s": LOAD_WINDOW_S,
    }


Manoeuvre = Callable[[str, MoverPlan], tuple[MachineTrial, PlanRecord | None]]
"""Runs a drop-off or pick-up plan on the machine and judges it (:func:`run_manoeuvre` with the study's options)."""


@dataclass(frozen=True)
class DockingStory:
    """A docking study planned, checked and at its start on the machine (:func:`prepare_docking`)."""

    begin: np.ndarray
    """The platform pose each drop-off starts from and each pick-up ends at (100 mm before the pre-dock pose)."""
    drop: MoverPlan
    pick: MoverPlan
    manoeuvre: Manoeuvre
    transport: tuple[MoverPlan, np.ndarray, np.ndarray] | None = None
    """With ``transport``: the movers-only plan between drop-off and pick-up, their start and far spots."""


def prepare_docking(
    backend: Backend,
    *,
    plant: Plant,
    station: Station,
    criteria: SuccessCriteria,
    ask: Ask | None,
    settle: float,
    transport: bool = False,
) -> DockingStory:
    """Plan the drop-off and the pick-up at ``station`` (with ``transport``, the movers alone out to their spots and
    back between them: :func:`~magbot6d.experiments.reconfiguration.transport_plan`), have the backend check every
    plan (:func:`check_backend_accepts`), then bring the platform to the drop-off start (guarded transfer).

    A station whose manoeuvres do not fit is refused (GuardViolation, ConfigError) before anything moves.
    """
    from functools import partial

    from magbot6d.motion.docking import drop_off, pick_up

    period = backend.cycle_period
    begin = start_pose(station)
    drop_plan = drop_off(begin, station, plant, period=period)
    movers: tuple[MoverPlan, np.ndarray, np.ndarray] | None = None
    pick_from: Any = drop_plan.end
    if transport:
        from magbot6d.experiments.reconfiguration import transport_plan

        movers = transport_plan(plant, station, drop_plan.end)
        pick_from = movers[1]
    pick_plan = pick_up(pick_from, station, plant, end_pose=begin, period=period)
    plans = [with_settle(p, settle) for p in (drop_plan, pick_plan)] + ([movers[0]] if movers else [])
    check_backend_accepts(plans, backend, plant)
    go_to(backend, begin, plant, "to the drop-off start")
    manoeuvre = partial(run_manoeuvre, backend=backend, plant=plant, criteria=criteria, ask=ask, settle=settle)
    return DockingStory(begin, drop_plan, pick_plan, manoeuvre, movers)


def run_machine_docking(
    backend: Backend,
    trials: int = 10,
    *,
    plant: Plant = LAB_PLANT,
    station: Station = DEFAULT_STATION,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
    seed: int = 0,
    settle: float = SETTLE_S,
    progress: Progress | None = None,
    backend_name: str = "ads",
) -> dict[str, Any]:
    """``trials`` drop-offs, each followed by a pick-up, at ``station`` (where it is mounted) on ``backend``.

    The platform first goes (guarded transfer) to the drop-off start, 100 mm before the pre-dock pose; each pick-up
    ends there again. Verdicts as in the module docstring; the run stops at the first failure. Returns the metrics
    with the simulation's keys (``drop_off``/``pick_up``: ``success``, ``trials``, ``failures``, ``runs``) and the
    machine's (``backend``, ``verdict_source``, ``unverified``, ``stopped``, ...); ``_records`` holds the first
    trial's :class:`PlanRecord` objects for the report (popped by :func:`write_machine_docking_report`).
    """
    if trials < 1:
        raise ConfigError(f"trials must be at least 1, got {trials}")
    started = time.perf_counter()
    source = _verdict_source(backend, ask)
    story = prepare_docking(backend, plant=plant, station=station, criteria=criteria, ask=ask, settle=settle)
    manoeuvre = story.manoeuvre
    drops: list[MachineTrial] = []
    picks: list[MachineTrial] = []
    records: list[tuple[str, PlanRecord]] = []
    stopped: str | None = None
    for k in range(trials):
        drop, record = manoeuvre("drop_off", story.drop)
        drops.append(drop)
        pick: MachineTrial | None = None
        if record is not None and k == 0:
            records.append(("drop-off", record))
        if drop.success is not False:
            pick, record = manoeuvre("pick_up", story.pick)
            picks.append(pick)
            if record is not None and k == 0:
                records.append(("pick-up", record))
        if progress:
            progress(f"trial {k + 1}/{trials}: drop-off {_label(drop)}, pick-up {_label(pick)}")
        failed = drop if drop.success is False else pick if pick is not None and pick.success is False else None
        if failed is not None:
            if k + 1 < trials:
                stopped = (
                    f"stopped after trial {k + 1}: the {failed.kind.replace('_', '-')} failed ({failed.failure}); the "
                    "MagBot's state is unknown, look at the machine before running again"
                )
            break
    return {
        "experiment": "docking",
        "plant": plant.name,
        "station": station_mm_deg(station),
        "seed": seed,
        "placement_noise": None,
        **_machine_notes(backend_name, source),
        "trials_requested": trials,
        "drop_off": {**machine_rate(drops), "runs": [t.as_dict() for t in drops]},
        "pick_up": {**machine_rate(picks), "runs": [t.as_dict() for t in picks]},
        "paper": {"drop_off": {"success": 10, "trials": 10}, "pick_up": {"success": 10, "trials": 10}},
        "sweep": [],
        "sweep_summary": {},
        "expected_share_N": weight_share(plant),
        "criteria": _criteria(criteria, plant, settle),
        "stopped": stopped,
        "wall_time_s": time.perf_counter() - started,
        "_records": records,
    }


def run_machine_application(
    backend: Backend,
    trials: int = 10,
    *,
    plant: Plant = LAB_PLANT,
    plan: CyclePlan | None = None,
    ask: Ask | None = None,
    seed: int = 0,
    progress: Progress | None = None,
    backend_name: str = "ads",
) -> dict[str, Any]:
    """``trials`` application cycles (:func:`~magbot6d.experiments.application.cycle_trajectory`) on ``backend``.

    The platform first goes (guarded transfer) to the cycle's home pose. ``cycle_time_s`` of a cycle is its
    executed setpoint count (one state in the PLC's log per executed setpoint) times the PLC cycle
    (:data:`CYCLE_TIME_SOURCE`): the PLC executes one setpoint per task cycle and any stop (an underrun included)
    ends the run, so a completed cycle takes the plan's duration by construction: deterministic streaming, not a
    measurement of the mechanism. ``wall_cycle_s`` is the host's clock around each cycle (guard, buffer fill and
    read-back included). The PLC does not see the product: success is the operator's answer (``ask``) or None. A
    machine stop ends the run: that cycle has no cycle time (``None``) and ``stopped`` says where.
    """
    from magbot6d.experiments.application import CyclePlan, cycle_summary, cycle_trajectory
    from magbot6d.experiments.machine import run_in_sequence

    if trials < 1:
        raise ConfigError(f"trials must be at least 1, got {trials}")
    started = time.perf_counter()
    plan = plan if plan is not None else CyclePlan()
    trajectory = cycle_trajectory(plant, plan=plan)
    period = backend.cycle_period
    go_to(backend, trajectory.start_pose, plant, "to the cycle's home")
    source = VERDICT_OPERATOR if ask is not None else VERDICT_NONE
    runs: list[dict[str, Any]] = []
    stopped: str | None = None
    for k in range(trials):
        name = f"cycle {k + 1}"
        begin = time.perf_counter()
        run: dict[str, Any] = {"product_final_mm": None, "product_offset_mm_deg": None, "delivered_at_s": None}
        try:
            record = run_in_sequence(backend, {name: trajectory}, plant=plant)[name]
        except BackendError as exc:
            run.update(
                success=False,
                detail=f"jam: the machine stopped: {exc}",
                cycle_time_s=None,
                max_tracking_error_mm=None,
                verdict_source=VERDICT_FAULT,
            )
            runs.append(run)
            stopped = f"stopped in cycle {k + 1}: the machine stopped ({exc})"
            break
        wall = time.perf_counter() - begin
        error = np.linalg.norm(record.platform_from_movers[:, :3] - record.platform_set[:, :3], axis=1)
        if ask is None:
            success: bool | None = None
            detail = "not verified: the PLC does not see the product"
        else:
            success = ask(APPLICATION_QUESTION)
            detail = f"operator: {'yes' if success else 'no'} to {APPLICATION_QUESTION!r}"
        executed = len(record)  # one state in the PLC's log per executed setpoint
        run.update(
            success=success,
            detail=detail,
            cycle_time_s=executed * period,
            executed_cycles=executed,
            wall_cycle_s=wall,
            max_tracking_error_mm=float(np.nanmax(error)) * 1e3 if np.isfinite(error).any() else None,
            verdict_source=source,
        )
        runs.append(run)
        if progress:
            result = "not verified" if success is None else "ok" if success else "FAIL"
            progress(f"cycle {k + 1}/{trials}: {result}, {run['cycle_time_s']:.3f} s")
    cycles = np.array([r["cycle_time_s"] for r in runs if r["cycle_time_s"] is not None], dtype=float)
    walls = [r["wall_cycle_s"] for r in runs if r.get("wall_cycle_s") is not None]
    unverified = sum(1 for r in runs if r["success"] is None)
    return {
        "experiment": "application",
        "plant": plant.name,
        "seed": seed,
        **_machine_notes(backend_name, source),
        "success": None if unverified else sum(1 for r in runs if r["success"]),
        "trials": len(runs),
        "trials_requested": trials,
        "unverified": unverified,
        **cycle_summary(cycles, trajectory, plan),
        "planned_cycle_s": trajectory.duration + period,
        "cycle_time_source": CYCLE_TIME_SOURCE,
        "cycle_time_note": CYCLE_TIME_NOTE,
        "wall_cycle_s": {"median": float(np.median(walls)), "max": float(max(walls))} if walls else None,
        "runs": runs,
        "stopped": stopped,
        "wall_time_s": time.perf_counter() - started,
        "_trajectory": trajectory,
    }


def run_transport(
    backend: Backend, plan: MoverPlan, far: np.ndarray, start: np.ndarray, plant: Plant = LAB_PLANT
) -> tuple[dict[str, Any], PlanRecord | None]:
    """The movers alone to their far spots and back (:func:`~magbot6d.experiments.reconfiguration.transport_plan`);
    success: each mover within :data:`~magbot6d.experiments.reconfiguration.SPOT_TOLERANCE` of its spots (actual
    poses at the end of the way out and back). The workpiece and the docked MagBot are not sensed.

    Returns the result and what the machine executed (the record; None if it stopped)."""
    from magbot6d.experiments.reconfiguration import SPOT_TOLERANCE
    from magbot6d.motion.docking import run_plan

    unsensed = {
        "workpiece_sensed": False,
        "workpiece_max_slip_mm": None,
        "workpiece_final_slip_mm": None,
        "docked_magbot_max_shift_mm": None,
    }
    try:
        record = run_plan(plan, backend, plant=plant, lookahead=LOOKAHEAD)
    except BackendError as exc:
        return {
            "success": False,
            "detail": f"the movers failed: the machine stopped: {exc}",
            "duration_s": plan.duration,
            **unsensed,
        }, None

    def off(phase: str, target: np.ndarray) -> float:
        actual = record.mover_actual[record.phase(phase)][-1, :, :2]
        return float(np.max(np.linalg.norm(actual - target[:, :2], axis=1)))

    spot, back = off("transport_out", far), off("transport_back", start)
    ok = spot < SPOT_TOLERANCE and back < SPOT_TOLERANCE
    if ok:
        detail = "both movers reached their spots and came back (the workpiece is not sensed)"
    else:
        detail = f"a mover missed its spot by {max(spot, back) * 1e3:.1f} mm (limit {SPOT_TOLERANCE * 1e3:.1f} mm)"
    return {
        "success": ok,
        "detail": detail,
        "duration_s": plan.duration,
        "spot_error_mm": spot * 1e3,
        "return_error_mm": back * 1e3,
        "max_following_error_mm": float(record.following_error().max()) * 1e3,
        **unsensed,
    }, record


def run_machine_reconfiguration(
    backend: Backend,
    *,
    plant: Plant = LAB_PLANT,
    station: Station = DEFAULT_STATION,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
    seed: int = 0,
    settle: float = SETTLE_S,
    progress: Progress | None = None,
    backend_name: str = "ads",
) -> dict[str, Any]:
    """The story on ``backend``: drop-off, the movers alone to their spots and back, pick-up (module docstring).

    ``success``: True when every step was measured ok, False when one failed, None when a step is unverified.
    Each step runs only if the previous one did not fail.
    """
    started = time.perf_counter()
    source = _verdict_source(backend, ask)
    story = prepare_docking(
        backend, plant=plant, station=station, criteria=criteria, ask=ask, settle=settle, transport=True
    )
    assert story.transport is not None
    carry, start, far = story.transport
    manoeuvre = story.manoeuvre
    executed = 0.0
    drop, record = manoeuvre("drop_off", story.drop)
    executed += executed_time(record)
    if progress:
        progress(f"drop-off: {_label(drop)}")
    transport: dict[str, Any] = {"success": False, "detail": "not run: the drop-off failed"}
    pick: MachineTrial | None = None
    if drop.success is not False:
        transport, moved = run_transport(backend, carry, far, start, plant)
        executed += executed_time(moved)
        if progress:
            progress(f"transport: {'ok' if transport['success'] else 'FAILED'}: {transport['detail']}")
        if transport["success"]:
            pick, record = manoeuvre("pick_up", story.pick)
            executed += executed_time(record)
            if progress:
                progress(f"pick-up: {_label(pick)}")
    steps = [drop.success, transport["success"], None if pick is None else pick.success]
    if pick is None or False in steps:
        success: bool | None = False
    else:
        success = None if None in steps else True
    return {
        "experiment": "reconfiguration",
        "plant": plant.name,
        "seed": seed,
        "station": station_mm_deg(station),
        **_machine_notes(backend_name, source),
        "success": success,
        "drop_off": {"success": _count(drop.success), "trials": 1, **drop.as_dict()},
        "transport": transport,
        "pick_up": {
            "success": 0 if pick is None else _count(pick.success),
            "trials": 0 if pick is None else 1,
            **({} if pick is None else pick.as_dict()),
        },
        "expected_share_N": weight_share(plant),
        "criteria": _criteria(criteria, plant, settle),
        "workpiece_end_slip_mm": None,
        "story_time_s": executed,
        "wall_time_s": time.perf_counter() - started,
    }


def executed_time(record: PlanRecord | None) -> float:
    """What the machine executed of a plan, s: its executed setpoints times the cycle (0 when it stopped: None)."""
    return 0.0 if record is None else len(record) * record.period


def _count(success: bool | None) -> int | None:
    return None if success is None else int(success)


# ---------------------------------------------------------------------------------------------- reports
def plot_load(records: Sequence[tuple[str, PlanRecord]], path: Path) -> Path | None:
    """Each mover's controller z force over the manoeuvres in ``records``, phases marked (None: no wrenches)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    shown = [(label, r) for label, r in records if r.mover_wrench is not None]
    if not shown:
        return None
    fig = Figure(figsize=(5.5 * len(shown), 3.4), layout="constrained")
    FigureCanvasAgg(fig)
    for ax, (label, record) in zip(fig.subplots(1, len(shown), squeeze=False)[0], shown, strict=True):
        assert record.mover_wrench is not None
        t = record.time - record.time[0]
        for i in range(2):
            ax.plot(t, record.mover_wrench[:, i, 2], lw=0.9, label=f"mover {i + 1}")
        for name, rows in record.phases:
            if rows.start < len(t):
                ax.axvline(t[rows.start], color="0.85", lw=0.6)
                ax.text(
                    t[rows.start], 0.99, name, rotation=90, va="top", fontsize=6, transform=ax.get_xaxis_transform()
                )
        ax.set_title(label)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("controller z force [N]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    return path


def _setup(metrics: dict[str, Any]) -> str:
    station = metrics.get("station")
    where = (
        f", station at ({station['x_mm']:.1f}, {station['y_mm']:.1f}) mm, {station['yaw_deg']:.2f} deg (as given)"
        if station
        else ""
    )
    source = {
        VERDICT_LOAD: "the load transfer: each mover's controller z force at rest before and after a manoeuvre",
        VERDICT_OPERATOR: "the operator's answers (--confirm)",
        VERDICT_NONE: "nothing: the success of a step is not verified (no controller wrenches, no --confirm)",
    }[metrics["verdict_source"]]
    stopped = f"\n\n**{metrics['stopped']}.**" if metrics.get("stopped") else ""
    return (
        f"Backend `{metrics['backend']}`, plant `{metrics['plant']}`{where}. Verdicts from {source}; a jam from a "
        "machine stop or a mover following error in a contact phase." + stopped
    )


def _not_measured(metrics: dict[str, Any], extra: Sequence[str] = ()) -> str:
    return "\n".join(f"- {line}" for line in [*metrics["not_measured"], *extra])


def _cell(value: Any, digits: int = 2) -> str:
    if value is None:
        return "-"
    if isinstance(value, list):
        return ", ".join(_cell(v, digits) for v in value)
    return f"{value:.{digits}f}" if math.isfinite(value) else "-"


def _result(run: dict[str, Any]) -> str:
    if run["success"] is None:
        return "not verified"
    return "ok" if run["success"] else str(run.get("failure") or "FAIL")


def _trial_rows(kind: str, runs: Sequence[dict[str, Any]], numbered: bool = True) -> list[list[Any]]:
    rows = []
    for i, t in enumerate(runs, start=1):
        m = t["metrics"]
        rows.append(
            [
                kind.replace("_", "-") + (f" {i}" if numbered else ""),
                _result(t),
                t["verdict_source"],
                _cell(m.get("max_contact_following_error_mm"), 3),
                _cell(m.get("z_force_before_N")),
                _cell(m.get("z_force_after_N")),
                _cell(m.get("z_force_change_N")),
                _cell(m.get("expected_share_N")),
                t["detail"],
            ]
        )
    return rows


TRIAL_HEADERS = (
    "manoeuvre",
    "result",
    "verdict from",
    "max following error in contact [mm]",
    "z force before [N] (m1, m2)",
    "z force after [N]",
    "change [N]",
    "expected share [N]",
    "detail",
)


def _criteria_text(metrics: dict[str, Any]) -> str:
    c = metrics["criteria"]
    return (
        f"Jam: the machine stopped, or a mover following error above {c['jam_following_error'] * 1e3:.1f} mm in a "
        f"contact phase. Load transfer: each mover's mean controller z force over the last "
        f"{c['load_window_s'] * 1e3:.0f} ms of a {c['settle_s'] * 1e3:.0f} ms dwell at rest before and after the "
        f"manoeuvre must drop (drop-off) or rise (pick-up) by at least {(1 - c['load_share_tolerance']) * 100:.0f} % "
        f"of the MagBot's weight share, {c['expected_share_N']:.2f} N per mover (half the plant's MagBot mass "
        "times g); less is a miss. The movers cannot tell a MagBot that fell from one never taken up (both: a miss)."
    )


def write_machine_docking_report(metrics: dict[str, Any], out_dir: Path) -> Path:
    """``report.md``, ``load.png`` (first trial's z forces, where the PLC exposes them) and ``metrics.json``."""
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    out_dir.mkdir(parents=True, exist_ok=True)
    plot = plot_load(metrics.pop("_records", []), out_dir / "load.png")
    write_json(out_dir / "metrics.json", metrics)
    rows = []
    for kind in ("drop_off", "pick_up"):
        r = metrics[kind]
        f = r["failures"]
        done = "-" if r["success"] is None else r["success"]
        rows.append([kind.replace("_", "-"), f"{done}/{r['trials']}", r["unverified"], f["jam"], f["miss"], "10/10"])
    trials = [row for kind in ("drop_off", "pick_up") for row in _trial_rows(kind, metrics[kind]["runs"])]
    sections = [
        ("Setup", _setup(metrics)),
        (
            "Result",
            markdown_table(["manoeuvre", "machine", "not verified", "jam", "miss", "paper (hardware)"], rows)
            + f"\n\n{metrics['trials_requested']} trial(s) requested; no station sweep on a machine (a person would "
            "have to move the station between trials).",
        ),
        ("Success criteria", _criteria_text(metrics)),
        ("Trials", markdown_table(TRIAL_HEADERS, trials)),
        ("Not measured", _not_measured(metrics)),
    ]
    if plot is not None:
        sections.append(("Load (first trial)", f"![z forces]({plot.name})"))
    return write_markdown(out_dir / "report.md", "Docking on the machine: drop-off and pick-up", sections)


def write_machine_reconfiguration_report(metrics: dict[str, Any], out_dir: Path) -> Path:
    """``report.md`` and ``metrics.json`` of :func:`run_machine_reconfiguration`."""
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    out_dir.mkdir(parents=True, exist_ok=True)
    write_json(out_dir / "metrics.json", metrics)
    tr = metrics["transport"]
    trials = _trial_rows("drop_off", [metrics["drop_off"]], numbered=False)
    if metrics["pick_up"].get("kind"):
        trials += _trial_rows("pick_up", [metrics["pick_up"]], numbered=False)
    transport = markdown_table(
        ["result", "far spot error [mm]", "return error [mm]", "max following error [mm]", "detail"],
        [
            [
                "ok" if tr["success"] else "FAIL",
                _cell(tr.get("spot_error_mm"), 3),
                _cell(tr.get("return_error_mm"), 3),
                _cell(tr.get("max_following_error_mm"), 3),
                tr["detail"],
            ]
        ],
    )
    story = {True: "success", False: "FAILED", None: "not verified"}[metrics["success"]]
    sections = [
        ("Setup", _setup(metrics)),
        ("Result", f"Whole story: **{story}**, {metrics['story_time_s']:.2f} s executed on the machine."),
        ("Drop-off and pick-up", markdown_table(TRIAL_HEADERS, trials)),
        ("Transport (movers alone)", transport),
        ("Success criteria", _criteria_text(metrics)),
        (
            "Not measured",
            _not_measured(metrics, ["whether the docked MagBot moved while the movers worked alone"]),
        ),
    ]
    return write_markdown(out_dir / "report.md", "Reconfiguration on the machine", sections)


def write_machine_application_report(metrics: dict[str, Any], out_dir: Path) -> Path:
    """``report.md``, ``cycle.png`` (the planned cycle) and ``metrics.json`` of :func:`run_machine_application`."""
    from magbot6d.experiments.application import PAPER_CYCLE_S, plot_cycle
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    out_dir.mkdir(parents=True, exist_ok=True)
    trajectory = metrics.pop("_trajectory", None)
    plot = plot_cycle(trajectory, out_dir / "cycle.png") if trajectory is not None else None
    write_json(out_dir / "metrics.json", metrics)
    c = metrics["cycle_time_s"]
    done = "not verified" if metrics["success"] is None else f"{metrics['success']}/{metrics['trials']}"
    headline = markdown_table(
        ["", "machine", "paper (hardware)"],
        [
            ["success", done, "10/10"],
            [
                "cycle time [s] (executed setpoints x PLC cycle)",
                f"{_cell(c['median'], 3)} (max {_cell(c['max'], 3)})",
                f"{PAPER_CYCLE_S}",
            ],
            ["throughput [1/min]", _cell(metrics["throughput_per_min"], 1), "~14"],
        ],
    )
    rows = [
        [
            i,
            _result(r),
            _cell(r["cycle_time_s"], 3),
            _cell(r.get("wall_cycle_s"), 3),
            _cell(r["max_tracking_error_mm"], 3),
            r["detail"],
        ]
        for i, r in enumerate(metrics["runs"], start=1)
    ]
    sections = [
        ("Setup", _setup(metrics)),
        ("Result", headline),
        (
            "Trials",
            markdown_table(
                ["#", "result", "cycle [s]", "host clock [s]", "max platform vs FK of movers [mm]", "detail"], rows
            ),
        ),
        (
            "What the cycle time is",
            f"`cycle_time_source: {metrics['cycle_time_source']}`. The PLC executes one setpoint per task cycle and "
            "any stop (an underrun included) ends the run, so a completed cycle takes its executed setpoint count "
            f"times the PLC cycle: the plan's {metrics['planned_cycle_s']:.3f} s, by construction (deterministic "
            "streaming). It is not a timing measured on the mechanism; the paper's hardware figure is shown for "
            "reference. The host clock column (`wall_cycle_s`) is the host's time around each cycle, guard, buffer "
            "fill and read-back included. The platform error is the set pose against the forward kinematics of the "
            "actual movers (mover_fk), not a platform measurement." + (f"\n\n![cycle]({plot.name})" if plot else ""),
        ),
        ("Not measured", _not_measured(metrics)),
    ]
    return write_markdown(out_dir / "report.md", "Application on the machine: rack to container", sections)
