"""Reconfiguration, the whole story: drop the MagBot at the station, transport on the movers alone, pick it up.

One plant, one continuous timeline, one implementation on every backend (plans through the one execution loop):

1. **drop-off** at the station (:func:`magbot6d.experiments.docking.drop_off_trial`, judged as there);
2. **transport**: the two movers, now free, work alone: mover 2 carries a workpiece (a 0.1 kg box lying on its
   top, held by friction) to a delivery spot near the near tile edge and back, while mover 1 makes its own
   round trip on the other side. Every backend measures whether the movers reached their spots (their actual
   poses at the end of the way out and back); where the backend offers the truth (a simulation:
   :class:`~magbot6d.cell.capabilities.WorkpieceTruth`, :class:`~magbot6d.cell.capabilities.PlatformTruth`,
   :class:`~magbot6d.cell.capabilities.DockingTruth`) also that the workpiece stays on mover 2 (slip) and the
   docked MagBot does not move;
3. **pick-up** (:func:`magbot6d.experiments.docking.pick_up_trial`), with its test move where the truth is known.

Each step runs only if the previous one did not fail.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import NotRequired, TypedDict

import numpy as np

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import DockingTruth, PlatformTruth, WorkpieceTruth, missing, require
from magbot6d.cell.record import Record
from magbot6d.cell.station import DEFAULT_STATION, Station
from magbot6d.experiments.docking import (
    NOT_MEASURED,
    DockingCell,
    MachineCell,
    Progress,
    SimulatedCell,
    Trial,
    check_backend_accepts,
    drop_off_trial,
    movers_now,
    pick_up_trial,
    run_manoeuvre,
    start_pose,
    station_mm_deg,
)
from magbot6d.experiments.docking_results import CountedTrialJson, NoTrialJson, counted, trial_ran
from magbot6d.experiments.docking_verdicts import (
    CRITERIA,
    LOAD_SHARE_TOLERANCE,
    LOAD_WINDOW_S,
    SETTLE_S,
    VERDICT_LOAD,
    VERDICT_NONE,
    VERDICT_OPERATOR,
    VERDICT_TRUTH,
    Ask,
    SuccessCriteria,
    weight_share,
    with_settle,
)
from magbot6d.files import save_figure
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.docking import MoverPlan

SLIP_LIMIT = 0.003
"""Largest workpiece displacement on mover 2 during the transport, m (MuJoCo's soft friction lets a held box
creep ~1.5 mm elastically at 5 m/s^2 and spring back; a real slip would keep growing)."""
SPOT_TOLERANCE = 0.002
"""Largest distance of a mover from its far spot at the end of the transport's way out, m."""
SHIFT_LIMIT = 0.0003
"""Largest displacement of the docked MagBot while the movers work alone, m."""
TRANSPORT_LIMITS = (1.0, 5.0)
"""Mover speed (m/s) and acceleration (m/s^2) limits of the transport."""


def spots_for(plant: Plant, station: Station) -> tuple[np.ndarray, np.ndarray]:
    """(2, 3) mover poses: where the transport starts (the pick-up's start) and its far spots."""
    from magbot6d.motion.docking import retreat_movers

    start = retreat_movers(plant, station)
    far = start.copy()
    far[0, :2] = (0.20, 0.12)  # mover 1: a round trip on its own side
    far[1, :2] = (0.78, 0.12)  # mover 2: the delivery spot near the near tile edge
    return start, far


def transport_plan(plant: Plant, station: Station, here: np.ndarray) -> tuple[MoverPlan, np.ndarray, np.ndarray]:
    """The transport as a movers-only plan from mover poses ``here`` (2, 3): out to the far spots and back.

    Returns the plan (phases ``transport_out``, ``transport_back``), the start and the far spots.
    """
    from magbot6d.motion.docking import movers_only
    from magbot6d.motion.timing import MotionLimits

    start, far = spots_for(plant, station)
    velocity, acceleration = TRANSPORT_LIMITS
    limits = MotionLimits.from_plant(plant, velocity=velocity, acceleration=acceleration)
    plan = movers_only(here, [far, start], plant, limits=limits)
    plan.phases[0].name, plan.phases[1].name = "transport_out", "transport_back"
    plan.name = "transport"
    return plan, start, far


class SpotsVerdict(TypedDict):
    """The machine's verdict of the transport (its spots reached), where the truth decided."""

    success: bool
    detail: str
    verdict_source: str


class TransportJson(TypedDict):
    """:meth:`Transport.to_json` (mm, s)."""

    success: bool
    detail: str
    duration_s: float
    spot_error_mm: float | None
    return_error_mm: float | None
    max_following_error_mm: float | None
    workpiece_sensed: bool
    workpiece_max_slip_mm: float | None
    workpiece_final_slip_mm: float | None
    docked_magbot_max_shift_mm: float | None
    machine: SpotsVerdict | None
    executed_s: float
    agree: NotRequired[bool]
    """Whether the machine's verdict agrees with the truth (where the truth decided)."""


class TransportNotRun(TypedDict):
    """The transport when the drop-off failed."""

    success: bool
    detail: str


class ReconfigurationCriteria(TypedDict):
    """The machine verdicts' criteria (m, N, s)."""

    jam_following_error: float
    load_share_tolerance: float
    expected_share_N: float
    settle_s: float
    load_window_s: float


class ReconfigurationJson(TypedDict):
    """:meth:`ReconfigurationResult.to_json`: ``experiment reconfiguration``'s ``metrics.json`` and ``--json``."""

    experiment: str
    plant: str
    seed: int
    station: dict[str, float]
    backend: str
    verdict_source: str
    machine_verdict_source: str
    success: bool | None
    drop_off: CountedTrialJson
    transport: TransportJson | TransportNotRun
    pick_up: CountedTrialJson | NoTrialJson
    """The pick-up, or ``success`` 0 of ``trials`` 0 where the drop-off failed."""
    expected_share_N: float
    criteria: ReconfigurationCriteria
    workpiece_end_slip_mm: float | None
    story_time_s: float
    wall_time_s: float
    platform_source: NotRequired[str]
    not_measured: NotRequired[list[str]]


@dataclass
class Transport:
    """The transport step: the spots reached (every backend) and, where known, the workpiece and the MagBot."""

    success: bool
    detail: str
    duration_s: float
    spot_error_mm: float | None = None
    return_error_mm: float | None = None
    max_following_error_mm: float | None = None
    workpiece_sensed: bool = False
    workpiece_max_slip_mm: float | None = None
    workpiece_final_slip_mm: float | None = None
    docked_magbot_max_shift_mm: float | None = None
    machine: SpotsVerdict | None = None
    """The machine's verdict (spots reached) where the truth decided ``success``."""
    executed_s: float = 0.0

    def to_json(self) -> TransportJson:
        out: TransportJson = {
            "success": self.success,
            "detail": self.detail,
            "duration_s": self.duration_s,
            "spot_error_mm": self.spot_error_mm,
            "return_error_mm": self.return_error_mm,
            "max_following_error_mm": self.max_following_error_mm,
            "workpiece_sensed": self.workpiece_sensed,
            "workpiece_max_slip_mm": self.workpiece_max_slip_mm,
            "workpiece_final_slip_mm": self.workpiece_final_slip_mm,
            "docked_magbot_max_shift_mm": self.docked_magbot_max_shift_mm,
            "machine": self.machine,
            "executed_s": self.executed_s,
        }
        if self.machine is not None:
            out["agree"] = bool(self.machine["success"]) == bool(self.success)
        return out


def transport_trial(
    backend: Backend, station: Station, plant: Plant = LAB_PLANT, records: list[tuple[str, Record]] | None = None
) -> Transport:
    """The movers alone to their far spots and back (:func:`transport_plan`), judged as in the module docstring."""
    plan, start, far = transport_plan(plant, station, movers_now(backend))
    truth = not missing(backend, WorkpieceTruth, PlatformTruth, DockingTruth)
    before = backend.platform_truth() if isinstance(backend, PlatformTruth) else None
    if isinstance(backend, WorkpieceTruth):
        backend.workpiece_trace()
    ran: list[tuple[str, Record]] = []
    record, stopped = run_manoeuvre(plan, backend, plant, ran, "transport")
    if records is not None:
        records.extend(ran)
    if record is None:
        return Transport(False, f"the movers failed: the machine stopped: {stopped}", plan.duration)

    def off(phase: str, target: np.ndarray) -> float:
        rows = record.plan.phase(phase)
        actual = record.actual_position[rows][-1, :2, :2]
        return float(np.max(np.linalg.norm(actual - target[:, :2], axis=1)))

    spot, back = off("transport_out", far), off("transport_back", start)
    reached = spot < SPOT_TOLERANCE and back < SPOT_TOLERANCE
    detail = (
        "both movers reached their spots and came back"
        if reached
        else f"a mover missed its spot by {max(spot, back) * 1e3:.1f} mm (limit {SPOT_TOLERANCE * 1e3:.1f} mm)"
    )
    result = Transport(
        reached,
        detail + ("" if truth else " (the workpiece is not sensed)"),
        plan.duration,
        spot * 1e3,
        back * 1e3,
        float(record.following_error().max()) * 1e3,
        executed_s=len(record) * record.plan.period,
    )
    if not truth:
        return result
    assert isinstance(backend, WorkpieceTruth) and isinstance(backend, DockingTruth) and before is not None
    slips = backend.workpiece_trace()
    slip = float(np.max(np.linalg.norm(slips[:, :2], axis=1))) if slips.size else 0.0
    final = float(np.linalg.norm(backend.workpiece_slip()[:2]))
    shift = 0.0
    if record.platform_actual is not None:
        shift = float(np.max(np.linalg.norm(record.platform_actual[:, 0, :3] - before[:3], axis=1)))
    backend.docking_trace()
    machine: SpotsVerdict = {"success": reached, "detail": detail, "verdict_source": "spots"}
    if slip >= SLIP_LIMIT:
        truth_detail = f"the workpiece slipped {slip * 1e3:.1f} mm on mover 2"
    elif not reached:
        truth_detail = detail
    elif shift >= SHIFT_LIMIT:
        truth_detail = f"the docked MagBot moved {shift * 1e3:.2f} mm"
    elif any(backend.latched()):
        truth_detail = "a spring pin is in: the MagBot went with the movers"
    else:
        truth_detail = "workpiece carried there and back on mover 2, MagBot untouched in the station"
    ok = reached and slip < SLIP_LIMIT and shift < SHIFT_LIMIT and not any(backend.latched())
    result.success, result.detail, result.machine = ok, truth_detail, machine
    result.workpiece_sensed = True
    result.workpiece_max_slip_mm = slip * 1e3
    result.workpiece_final_slip_mm = final * 1e3
    result.docked_magbot_max_shift_mm = shift * 1e3
    return result


@dataclass
class ReconfigurationResult:
    """The story's result (:meth:`to_json`: today's keys)."""

    plant: str
    seed: int
    station: Station
    backend: str
    truth: bool
    verdict_source: str
    machine_verdict_source: str
    drop: Trial
    transport: Transport | None
    pick: Trial | None
    expected_share: float
    criteria: SuccessCriteria
    workpiece_end_slip_mm: float | None
    story_time_s: float
    wall_time_s: float
    records: list[tuple[str, Record]] = field(default_factory=list)

    @property
    def success(self) -> bool | None:
        steps = [self.drop.success, None if self.transport is None else self.transport.success]
        steps.append(None if self.pick is None else self.pick.success)
        if self.pick is None or False in steps:
            return False
        return None if None in steps else True

    def to_json(self) -> ReconfigurationJson:
        transport: TransportJson | TransportNotRun = (
            self.transport.to_json()
            if self.transport is not None
            else {"success": False, "detail": "not run: the drop-off failed"}
        )
        out: ReconfigurationJson = {
            "experiment": "reconfiguration",
            "plant": self.plant,
            "seed": self.seed,
            "station": station_mm_deg(self.station),
            "backend": self.backend,
            "verdict_source": self.verdict_source,
            "machine_verdict_source": self.machine_verdict_source,
            "success": self.success,
            "drop_off": counted(self.drop.to_json()),
            "transport": transport,
            "pick_up": {"success": 0, "trials": 0} if self.pick is None else counted(self.pick.to_json()),
            "expected_share_N": self.expected_share,
            "criteria": {
                "jam_following_error": self.criteria.jam_following_error,
                "load_share_tolerance": LOAD_SHARE_TOLERANCE,
                "expected_share_N": self.expected_share,
                "settle_s": SETTLE_S,
                "load_window_s": LOAD_WINDOW_S,
            },
            "workpiece_end_slip_mm": self.workpiece_end_slip_mm,
            "story_time_s": self.story_time_s,
            "wall_time_s": self.wall_time_s,
        }
        if not self.truth:
            from magbot6d.experiments.machine import PLATFORM_SOURCE

            out["platform_source"] = PLATFORM_SOURCE
            out["not_measured"] = list(NOT_MEASURED)
        return out


def run_reconfiguration(
    *,
    cell: DockingCell | None = None,
    plant: Plant = LAB_PLANT,
    station: Station = DEFAULT_STATION,
    seed: int = 0,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
    progress: Progress | None = None,
    backend_name: str = "sim",
) -> ReconfigurationResult:
    """Drop-off, transport, pick-up on one plant of ``cell`` (default a fresh simulation: the station misplaced by
    a little noise, a workpiece on mover 2). A plan the guard or the backend refuses stops the study before
    anything moves."""
    started = time.perf_counter()
    cell = SimulatedCell(plant) if cell is None else cell
    rng = np.random.default_rng(seed)
    if cell.fresh:
        noise = rng.normal(0.0, 1.0, 3)
        true = station.offset(noise[0] * 1e-4, noise[1] * 1e-4, noise[2] * math.radians(0.02))
        begin = start_pose(station, rng)
    else:
        true, begin = station, start_pose(station)
        backend = cell.backend if isinstance(cell, MachineCell) else None
        if backend is not None:
            from magbot6d.motion.docking import drop_off, pick_up

            drop_plan = drop_off(begin, station, plant, period=backend.cycle_period)
            movers, start, _ = transport_plan(plant, station, drop_plan.end)
            pick_plan = pick_up(start, station, plant, end_pose=begin, period=backend.cycle_period)
            check_backend_accepts([with_settle(drop_plan), movers, with_settle(pick_plan)], backend, plant)
    backend = cell.open(true, begin, seed, workpiece=True)
    records: list[tuple[str, Record]] = []
    try:
        truth = cell.fresh
        if truth:
            require(backend, "the simulated reconfiguration story", DockingTruth, PlatformTruth, WorkpieceTruth)
            assert isinstance(backend, WorkpieceTruth)
            backend.place_workpiece()
            from magbot6d.experiments.docking import hold

            hold(backend, 0.1, True, plant, records)
        if backend.current_state().mover_wrench is not None:
            source = VERDICT_LOAD
        else:
            source = VERDICT_OPERATOR if ask is not None else VERDICT_NONE
        drop = drop_off_trial(
            backend, station, begin, true=true, plant=plant, criteria=criteria, ask=ask, records=records
        )
        if progress:
            progress(f"drop-off: {_label(drop)}")
        transport: Transport | None = None
        pick: Trial | None = None
        if drop.success is not False:
            transport = transport_trial(backend, station, plant, records)
            if progress:
                progress(f"transport: {'ok' if transport.success else 'FAILED'}: {transport.detail}")
            if transport.success:
                pick = pick_up_trial(
                    backend,
                    station,
                    true=true,
                    end_pose=begin,
                    plant=plant,
                    criteria=criteria,
                    ask=ask,
                    records=records,
                )
                if progress:
                    progress(f"pick-up: {_label(pick)}")
        slip = None
        if isinstance(backend, WorkpieceTruth):
            slip = float(np.linalg.norm(backend.workpiece_slip()[:2]) * 1e3)
        story = sum(len(r) * r.plan.period for _, r in records)
    finally:
        cell.done(backend)
    has = drop.truth is not None
    return ReconfigurationResult(
        plant=plant.name,
        seed=seed,
        station=true if has else station,
        backend=backend_name,
        truth=has,
        verdict_source=VERDICT_TRUTH if has else source,
        machine_verdict_source=source,
        drop=drop,
        transport=transport,
        pick=pick,
        expected_share=weight_share(plant),
        criteria=criteria,
        workpiece_end_slip_mm=slip,
        story_time_s=story,
        wall_time_s=time.perf_counter() - started,
        records=records,
    )


def _label(trial: Trial | None) -> str:
    if trial is None:
        return "not run"
    if trial.success is None:
        return "not verified"
    return "ok" if trial.success else f"{trial.failure} ({trial.detail})"


# ---------------------------------------------------------------------------------------------- report
def plot_story(records: Sequence[tuple[str, Record]], path: Path, station: Station = DEFAULT_STATION) -> Path:
    """Mover paths seen from above (left) and mover x, y over the story with the MagBot carried (right)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    times, movers, carried, marks = [], [], [], []
    t0 = 0.0
    for _label, record in records:
        t = record.time - record.time[0] + t0
        times.append(t)
        movers.append(record.actual_position[:, :2])
        carried.append(record.plan.coupled[:, 0])
        for seg in record.plan.phases:
            if seg.start < len(t):
                marks.append((float(t[seg.start]), seg.name))
        t0 = float(t[-1]) + record.plan.period
    fig = Figure(figsize=(12.0, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    left, right = fig.subplots(1, 2, width_ratios=[1.0, 1.6])
    if times:
        t_all, m_all, c_all = np.concatenate(times), np.concatenate(movers), np.concatenate(carried)
        for i, colour in ((0, "tab:blue"), (1, "tab:red")):
            left.plot(m_all[:, i, 0] * 1e3, m_all[:, i, 1] * 1e3, color=colour, lw=1.0, label=f"mover {i + 1}")
            right.plot(t_all, m_all[:, i, 0] * 1e3, color=colour, lw=1.0, label=f"mover {i + 1} x")
            right.plot(t_all, m_all[:, i, 1] * 1e3, color=colour, lw=1.0, ls="--", label=f"mover {i + 1} y")
        right.fill_between(t_all, 0, 960, where=c_all, color="tab:green", alpha=0.12, label="MagBot carried (plan)")
        for t, name in marks:
            right.axvline(t, color="0.85", lw=0.6)
            right.text(t, 0.99, name, rotation=90, va="top", fontsize=6, transform=right.get_xaxis_transform())
    left.plot([station.x * 1e3], [station.y * 1e3], "k^", label="station (hold)")
    left.set_xlim(0, 960)
    left.set_ylim(0, 720)
    left.set_aspect("equal")
    left.set_xlabel("x [mm]")
    left.set_ylabel("y [mm]")
    left.grid(True, alpha=0.3)
    left.legend(fontsize="small", loc="lower center")
    right.set_xlabel("time [s]")
    right.set_ylabel("mover position [mm]")
    right.grid(True, alpha=0.3)
    right.legend(fontsize="x-small", ncol=3, loc="lower right")
    fig.suptitle("Reconfiguration: drop-off, transport on the movers alone, pick-up")
    path.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, path, dpi=90)
    return path


def write_reconfiguration_report(result: ReconfigurationResult, out_dir: Path) -> Path:
    """``report.md``, ``story.png`` and ``metrics.json`` in ``out_dir``."""
    from magbot6d.experiments.docking_report import (
        TRIAL_HEADERS,
        cell,
        criteria_text,
        not_measured,
        setup_text,
        trial_rows,
    )
    from magbot6d.experiments.runner import write_json
    from magbot6d.report import markdown_table, write_markdown

    metrics = result.to_json()
    out_dir.mkdir(parents=True, exist_ok=True)
    plot = plot_story(result.records, out_dir / "story.png", result.station)
    write_json(out_dir / "metrics.json", metrics)
    d, tr, p = metrics["drop_off"], metrics["transport"], metrics["pick_up"]
    words = {True: "ok", False: "FAIL", None: "not verified"}

    def word(step: Mapping[str, object]) -> str:
        if "failure" in step and step.get("success") == 0:
            return str(step.get("failure") or "FAIL")
        return words[None if step.get("success") is None else bool(step.get("success"))]

    pick_detail, pick_s = (p["detail"], p["duration_s"]) if trial_ran(p) else ("", 0.0)
    rows = [
        ["drop-off", word(d), d["detail"], f"{d['duration_s']:.2f}"],
        ["transport (movers alone)", word(tr), tr["detail"], f"{tr.get('duration_s', 0):.2f}"],
        ["pick-up", word(p) if p["trials"] else "not run", pick_detail, f"{pick_s:.2f}"],
    ]
    measures: list[list[str]] = []
    quantities: dict[str, object] = {**d["metrics"], **{k: v for k, v in tr.items() if k.endswith("_mm")}}
    for key, value in quantities.items():
        measures.append([key, cell(value, 4)])
    if trial_ran(p):
        for key, value in p["metrics"].items():
            measures.append([f"pick-up {key}", cell(value, 4)])
    story = {True: "success", False: "FAILED", None: "not verified"}[metrics["success"]]
    ran = "simulated" if result.truth else "executed on the machine"
    trials = trial_rows("drop_off", [d], numbered=False)
    if trial_ran(p):
        trials += trial_rows("pick_up", [p], numbered=False)
    sections = [
        ("Setup", setup_text(metrics)),
        (
            "Result",
            markdown_table(["step", "result", "detail", "planned duration [s]"], rows)
            + f"\n\nWhole story: **{story}**, {metrics['story_time_s']:.2f} s {ran} (including the checks' test "
            "moves and dwells where the truth is known).",
        ),
        ("Machine verdicts (drop-off and pick-up)", markdown_table(TRIAL_HEADERS, trials)),
        ("Machine verdict criteria", criteria_text(metrics)),
        ("Measurements", markdown_table(["quantity", "value"], measures)),
        ("Timeline", f"![story]({plot.name})"),
    ]
    if not result.truth:
        sections.append(
            ("Not measured", not_measured(metrics, ["whether the docked MagBot moved while the movers worked alone"]))
        )
    return write_markdown(out_dir / "report.md", "Reconfiguration: drop-off, transport, pick-up", sections)
