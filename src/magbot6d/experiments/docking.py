"""Docking study: drop-offs and pick-ups (paper: 10/10 each), then success against station misplacement.

One implementation on every backend. A trial's protocol is plans (:func:`magbot6d.motion.docking.drop_off`,
:func:`~magbot6d.motion.docking.pick_up`, each with settle dwells, :func:`~magbot6d.experiments.docking_verdicts.
with_settle`) run through the one execution loop (:func:`magbot6d.motion.run.run_plan`); holds and test moves are
plans too. Each manoeuvre gets

* the **machine verdict** (every backend, from the record: a plant stop or a contact-phase following error is a
  jam, the load transfer in the controllers' z forces says whether the MagBot changed hands, else the operator
  or no verdict; :mod:`magbot6d.experiments.docking_verdicts`), and
* where the backend offers :class:`~magbot6d.cell.capabilities.DockingTruth` and
  :class:`~magbot6d.cell.capabilities.PlatformTruth` (the simulation), the **ground truth** beside it, which is
  then the trial's result, with whether the two agree:

  - **drop-off** succeeds when both pins are out, the MagBot rests on the forks (platform pose within tolerance
    of the *true* station's hold pose, speed ~ 0) and a move of the movers alone leaves it where it is;
  - **pick-up** succeeds when both pins are in and the platform follows the movers through a test move (platform
    pose vs forward kinematics of the actual movers within tolerance).

Failures are named: ``jam`` (the plant stopped, or contact forces / mover following errors during the contact
phases beyond the limits), ``miss`` (a pin did not release or did not snap in, the forks did not take the MagBot,
or it ended off the hold pose), ``fall`` (the MagBot dropped below the forks or tipped).

Where a trial runs is a :class:`DockingCell`: :class:`SimulatedCell` builds a fresh simulation per trial with the
station where it *truly* stands (placement noise, the robustness sweep: the planner keeps believing the nominal
pose); :class:`MachineCell` is one machine with the station where it is mounted (trials back to back, stopped at
the first failure: the MagBot's state is then unknown; no sweep). Pick-up trials of the sweep start from a MagBot
that a drop-off planned with the true pose left in the station.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import DockingTruth, PlatformTruth, require
from magbot6d.cell.record import Record
from magbot6d.cell.station import DEFAULT_STATION, Station
from magbot6d.errors import ConfigError
from magbot6d.experiments.docking_cells import DockingCell, MachineCell, SimulatedCell, cell_is_fresh
from magbot6d.experiments.docking_results import (
    Agreement,
    DockingJson,
    Failures,
    Rate,
    SweepRow,
    sweep_row_json,
)
from magbot6d.experiments.docking_trials import (
    LOOKAHEAD,
    TEST_ACCELERATION,
    TEST_MOVE,
    TEST_SPEED,
    Progress,
    Trial,
    check_backend_accepts,
    drop_off_trial,
    has_truth,
    hold,
    movers_now,
    pick_up_trial,
    run_manoeuvre,
)
from magbot6d.experiments.docking_trials import _offset as _offset
from magbot6d.experiments.docking_verdicts import (
    CONTACT_PHASES,
    CRITERIA,
    FAILURES,
    LOAD_SHARE_TOLERANCE,
    LOAD_WINDOW_S,
    SETTLE_S,
    VERDICT_LOAD,
    VERDICT_NONE,
    VERDICT_OPERATOR,
    VERDICT_TRUTH,
    Ask,
    SuccessCriteria,
    fell,
    weight_share,
    with_settle,
)
from magbot6d.experiments.parallel import Execution
from magbot6d.geometry import LAB_PLANT, Plant

__all__ = [
    "CONTACT_PHASES",
    "FAILURES",
    "LOOKAHEAD",
    "SWEEP_OFFSETS",
    "TEST_ACCELERATION",
    "TEST_MOVE",
    "TEST_SPEED",
    "DockingCell",
    "DockingResult",
    "MachineCell",
    "SimulatedCell",
    "SuccessCriteria",
    "Trial",
    "check_backend_accepts",
    "cycle",
    "drop_off_trial",
    "fell",
    "has_truth",
    "hold",
    "movers_now",
    "pick_up_trial",
    "run_docking",
    "run_manoeuvre",
    "start_pose",
    "station_mm_deg",
]


def station_mm_deg(station: Station) -> dict[str, float]:
    """``station`` for reports: x, y in mm, yaw in deg."""
    return {"x_mm": station.x * 1e3, "y_mm": station.y * 1e3, "yaw_deg": math.degrees(station.yaw)}


def start_pose(station: Station, rng: np.random.Generator | None = None) -> np.ndarray:
    """Where a drop-off starts: 100 mm before the pre-dock pose (+-5 mm, +-1 deg with ``rng``)."""
    from magbot6d.motion.docking import pre_dock_pose

    pose = pre_dock_pose(station)
    c, s = math.cos(station.yaw), math.sin(station.yaw)
    pose[0] += 0.1 * s
    pose[1] -= 0.1 * c
    if rng is not None:
        pose[0] += rng.uniform(-0.005, 0.005)
        pose[1] += rng.uniform(-0.005, 0.005)
        pose[5] += math.radians(rng.uniform(-1.0, 1.0))
    return pose


# ---------------------------------------------------------------------------------------------- the study
def cycle(
    believed: Station,
    true: Station,
    *,
    cell: DockingCell | None = None,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    informed_drop_off: bool = False,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
    records: list[tuple[str, Record]] | None = None,
    start: np.ndarray | None = None,
    insertion: str = "planned",
) -> tuple[Trial, Trial | None]:
    """A drop-off and, unless it failed, a pick-up ending where the drop-off began, on a trial of ``cell``
    (default a fresh simulation).

    ``informed_drop_off``: plan the drop-off for the true station (to test a pick-up under misplacement).
    ``insertion``: ``planned`` or ``guarded`` (:data:`~magbot6d.experiments.docking_trials.INSERTIONS`; an
    informed drop-off is always planned).
    ``start``: where the drop-off begins (default :func:`start_pose` perturbed by the seed's generator).
    """
    cell = SimulatedCell(plant) if cell is None else cell
    rng = np.random.default_rng(seed)
    begin = start_pose(believed, rng) if start is None else np.asarray(start, dtype=float)
    backend = cell.open(true, begin, seed)
    try:
        if cell.fresh:
            require(backend, "the simulated docking study", DockingTruth, PlatformTruth)
        drop = drop_off_trial(
            backend,
            true if informed_drop_off else believed,
            begin,
            true=true,
            plant=plant,
            criteria=criteria,
            ask=ask,
            records=records,
            insertion="planned" if informed_drop_off else insertion,
            parameters=cell.insertion_parameters,
        )
        if informed_drop_off and drop.offset is not None:
            drop.offset = _offset(true, believed)
        if drop.success is False:
            return drop, None
        felt = drop.felt_station
        pick = pick_up_trial(  # after a drop-off by feel, for the station as the movers felt it
            backend,
            believed if felt is None else felt,
            true=true,
            end_pose=begin,
            plant=plant,
            criteria=criteria,
            ask=ask,
            records=records,
            insertion=insertion,
            parameters=cell.insertion_parameters if felt is None else cell.insertion_parameters.for_felt_station(),
        )
        return drop, pick
    finally:
        cell.done(backend)


def rate(trials: Sequence[Trial]) -> Rate:
    """Success count (None while a trial is unverified), trials, failures per class and the unverified count."""

    def failed(name: str) -> int:
        return sum(1 for t in trials if t.failure == name)

    failures: Failures = {"jam": failed("jam"), "miss": failed("miss"), "fall": failed("fall")}
    unverified = sum(1 for t in trials if t.success is None)
    success = None if unverified else sum(1 for t in trials if t.success)
    return {"success": success, "trials": len(trials), "failures": failures, "unverified": unverified}


def agreement_counts(trials: Sequence[Trial]) -> Agreement:
    """How often the machine verdict agreed with the truth: ``compared`` trials, ``agree`` of them."""
    compared = [t.agree for t in trials if t.agree is not None]
    return {"compared": len(compared), "agree": sum(1 for a in compared if a)}


SWEEP_OFFSETS: dict[str, tuple[float, ...]] = {
    "x": (-0.003, -0.002, -0.001, -0.0005, 0.0, 0.0005, 0.001, 0.002, 0.003),
    "y": (-0.003, -0.002, -0.001, -0.0005, 0.0, 0.0005, 0.001, 0.002, 0.003),
    "yaw": tuple(math.radians(v) for v in (-1.0, -0.5, -0.25, -0.1, 0.0, 0.1, 0.25, 0.5, 1.0)),
}
"""Station misplacements of the sweep (m, m, rad)."""

STATION_ERROR_PLANNED_ON_A_MACHINE = (
    "--station-error on a machine plans for a station that far from where it is mounted, which position-controlled "
    "manoeuvres would ram: add --insertion guarded (docking by feel), or drop --station-error"
)


SWEEP_ON_A_MACHINE = (
    "--sweep-trials > 0 needs the station moved by known offsets between trials, which on a machine a person has "
    "to do: drop --sweep-trials (no sweep on --backend ads) and run once per placement with --station "
    "X_MM,Y_MM,YAW_DEG instead"
)


@dataclass
class DockingResult:
    """The docking study's result (:meth:`to_json`: the metrics, today's keys)."""

    plant: str
    station: Station
    seed: int
    drops: list[Trial]
    picks: list[Trial]
    sweep: list[SweepRow]
    criteria: SuccessCriteria
    backend: str
    truth: bool
    """Whether the ground truth was known (a simulation)."""
    verdict_source: str
    """Where the trials' ``success`` comes from (``simulation_truth`` or the machine's source)."""
    machine_verdict_source: str
    placement_noise: tuple[float, float] | None
    trials_requested: int
    stopped: str | None = None
    wall_time_s: float = 0.0
    records: list[tuple[str, Record]] = field(default_factory=list)
    """The first trial's records (drop-off, pick-up) for the report's load plot."""
    expected_share: float = 0.0
    """The MagBot's weight share per mover, N (:func:`~magbot6d.experiments.docking_verdicts.weight_share`)."""
    station_error: tuple[float, float, float] | None = None
    """The true station's offset from ``station`` in every trial (m, m, rad; ``--station-error``), or None."""
    insertion: str = "planned"
    """How the trials inserted: ``planned`` or ``guarded``."""
    believed: Station | None = None
    """Where the plans believed the station (None: ``station``; a machine run with a station error)."""

    def to_json(self) -> DockingJson:
        from magbot6d.experiments.docking_report import sweep_summary

        share = self.expected_share
        noise = self.placement_noise
        out: DockingJson = {
            "experiment": "docking",
            "plant": self.plant,
            "station": station_mm_deg(self.station),
            "station_believed": station_mm_deg(self.station if self.believed is None else self.believed),
            "seed": self.seed,
            "placement_noise": None if noise is None else {"xy_mm": noise[0] * 1e3, "yaw_deg": math.degrees(noise[1])},
            "backend": self.backend,
            "verdict_source": self.verdict_source,
            "machine_verdict_source": self.machine_verdict_source,
            "trials_requested": self.trials_requested,
            "insertion": self.insertion,
            "station_error": None
            if self.station_error is None
            else {
                "dx_mm": self.station_error[0] * 1e3,
                "dy_mm": self.station_error[1] * 1e3,
                "dyaw_deg": math.degrees(self.station_error[2]),
            },
            "drop_off": {
                **rate(self.drops),
                "peak_contact_force_N": [t.peak_contact_force for t in self.drops],
                "runs": [t.to_json() for t in self.drops],
            },
            "pick_up": {
                **rate(self.picks),
                "peak_contact_force_N": [t.peak_contact_force for t in self.picks],
                "runs": [t.to_json() for t in self.picks],
            },
            "agreement": {
                "drop_off": agreement_counts(
                    self.drops + [t for r in self.sweep for t in r["_trials"] if t.kind == "drop_off"]
                ),
                "pick_up": agreement_counts(
                    self.picks + [t for r in self.sweep for t in r["_trials"] if t.kind == "pick_up"]
                ),
            }
            if self.truth
            else None,
            "paper": {"drop_off": {"success": 10, "trials": 10}, "pick_up": {"success": 10, "trials": 10}},
            "sweep": [sweep_row_json(r) for r in self.sweep],
            "sweep_summary": sweep_summary(self.sweep),
            "criteria": {
                **{k: float(v) for k, v in asdict(self.criteria).items()},
                "load_share_tolerance": LOAD_SHARE_TOLERANCE,
                "expected_share_N": share,
                "settle_s": SETTLE_S,
                "load_window_s": LOAD_WINDOW_S,
            },
            "expected_share_N": share,
            "stopped": self.stopped,
            "wall_time_s": self.wall_time_s,
        }
        if not self.truth:
            from magbot6d.experiments.machine import PLATFORM_SOURCE

            out["platform_source"] = PLATFORM_SOURCE
            out["not_measured"] = list(NOT_MEASURED)
        return out


NOT_MEASURED = (
    "no platform pose (no motion capture): where the MagBot is comes from the movers' forward kinematics only",
    "no spring-pin, fork or station contact sensing: a jam shows only as a mover following error or a machine stop",
    "no product or workpiece sensing: their fate is the operator's word (--confirm) or unknown",
)
"""What a machine run cannot measure (in every machine report)."""


def machine_source(backend: Backend, ask: Ask | None) -> str:
    """Where the machine verdicts come from on ``backend``: its z forces, the operator, or nothing."""
    if backend.current_state().mover_wrench is not None:
        return VERDICT_LOAD
    return VERDICT_OPERATOR if ask is not None else VERDICT_NONE


def _label(trial: Trial | None) -> str:
    if trial is None:
        return "-"
    if trial.success is None:
        return "not verified"
    return "ok" if trial.success else f"{trial.failure} ({trial.detail})"


def run_docking(
    trials: int = 10,
    *,
    cell: DockingCell | None = None,
    plant: Plant = LAB_PLANT,
    station: Station = DEFAULT_STATION,
    seed: int = 0,
    placement_noise: tuple[float, float] = (0.0001, math.radians(0.02)),
    sweep: Mapping[str, Sequence[float]] | None = None,
    sweep_trials: int = 1,
    criteria: SuccessCriteria = CRITERIA,
    ask: Ask | None = None,
    progress: Progress | None = None,
    backend_name: str = "sim",
    execution: Execution | None = None,
    station_error: tuple[float, float, float] | None = None,
    insertion: str = "planned",
) -> DockingResult:
    """The docking study on ``cell`` (default a fresh simulation per trial; module docstring). No files written.

    On a fresh cell each trial's station is misplaced by ``placement_noise`` (one standard deviation: m, rad) and
    ``sweep`` (default :data:`SWEEP_OFFSETS`) runs; on one machine (:class:`MachineCell`) the station is where it
    is, the trials run back to back from :func:`start_pose` and the first failure stops them; a sweep is refused.
    Fresh trials without an operator run on ``execution``'s workers (default: local processes, one per core;
    :mod:`magbot6d.experiments.docking_sweep`), with the same results on any number of them.

    ``station_error`` (dx, dy in m, world; dyaw in rad): every trial's *true* station stands that far from where the
    plans believe it; no sweep runs. On a fresh cell the plans believe ``station`` and the simulated station is
    built that far off (placement noise on top); on a machine the station stands where it is mounted (``station``)
    and the plans believe it ``-station_error`` from there (guarded insertion only: the planned manoeuvres would ram
    it), which tries docking by feel against a known misplacement without moving the station.
    ``insertion``: ``planned`` (position-controlled) or ``guarded`` (by feel, the movers' controller forces).
    """
    if trials < 1:
        raise ConfigError(f"trials must be at least 1, got {trials}")
    if station_error is not None and not cell_is_fresh(cell) and insertion != "guarded":
        raise ConfigError(STATION_ERROR_PLANNED_ON_A_MACHINE)
    if station_error is not None and sweep:
        raise ConfigError("--station-error runs the trials at one misplacement, without a sweep; drop --sweep-trials")
    error = (0.0, 0.0, 0.0) if station_error is None else tuple(float(v) for v in station_error)
    cell = SimulatedCell(plant) if cell is None else cell
    offsets: Mapping[str, Sequence[float]] = (SWEEP_OFFSETS if sweep is None else sweep) if cell.fresh else {}
    if station_error is not None:
        offsets = {}
    if not cell.fresh and sweep:
        raise ConfigError(SWEEP_ON_A_MACHINE)
    rng = np.random.default_rng(seed)
    requested = trials
    started = time.perf_counter()
    drops: list[Trial] = []
    picks: list[Trial] = []
    records: list[tuple[str, Record]] = []
    stopped: str | None = None
    source = VERDICT_NONE
    mounted = station
    if not cell.fresh and station_error is not None:  # the station stands where it is; the plans believe it off
        station = mounted.offset(-error[0], -error[1], -error[2])
    begin = None if cell.fresh else start_pose(station)
    if not cell.fresh:
        assert isinstance(cell, MachineCell) and begin is not None
        from magbot6d.motion.docking import drop_off, pick_up

        backend = cell.backend
        source = machine_source(backend, ask)
        drop_plan = drop_off(begin, station, plant, period=backend.cycle_period)
        pick_plan = pick_up(drop_plan.end, station, plant, end_pose=begin, period=backend.cycle_period)
        if insertion == "planned":  # a guarded insertion's rest is planned online, each piece guarded before it is sent
            check_backend_accepts([with_settle(p) for p in (drop_plan, pick_plan)], backend, plant)
    sweep_rows: list[SweepRow] = []
    if cell.fresh and ask is None:  # fresh simulations: independent tasks on the workers; else below, in-process
        from magbot6d.experiments.docking_sweep import run_fresh_trials

        fresh = run_fresh_trials(
            cell,
            trials,
            station,
            plant,
            seed,
            placement_noise,
            offsets,
            sweep_trials,
            criteria,
            execution,
            progress,
            error=(error[0], error[1], error[2]),
            insertion=insertion,
        )
        drops, picks, records, sweep_rows = fresh.drops, fresh.picks, fresh.records, fresh.sweep_rows
        trials, offsets = 0, {}  # done: the loops below run only for a machine or with an operator
    for k in range(trials):
        if cell.fresh:
            noise = rng.normal(0.0, 1.0, 3)
            true = station.offset(
                error[0] + noise[0] * placement_noise[0],
                error[1] + noise[1] * placement_noise[0],
                error[2] + noise[2] * placement_noise[1],
            )
        else:
            true = mounted
        first = records if k == 0 else None
        drop, pick = cycle(
            station,
            true,
            cell=cell,
            plant=plant,
            seed=seed * 1000 + k,
            criteria=criteria,
            ask=ask,
            records=first,
            start=begin,
            insertion=insertion,
        )
        drops.append(drop)
        if pick is None and cell.fresh:  # the drop-off failed: pick up from a MagBot docked by an informed drop-off
            _, pick = cycle(
                station,
                true,
                cell=cell,
                plant=plant,
                seed=seed * 1000 + k,
                informed_drop_off=True,
                insertion=insertion,
            )
        if pick is not None:
            picks.append(pick)
        if progress:
            progress(f"trial {k + 1}/{trials}: drop-off {_label(drop)}, pick-up {_label(pick)}")
        failed = drop if drop.success is False else pick if pick is not None and pick.success is False else None
        if failed is not None and not cell.fresh:
            if k + 1 < trials:
                stopped = (
                    f"stopped after trial {k + 1}: the {failed.kind.replace('_', '-')} failed ({failed.failure}); the "
                    "MagBot's state is unknown, look at the machine before running again"
                )
            break
    for axis, values in offsets.items():
        for value in values:
            for j in range(max(1, sweep_trials)):
                kwargs = {"dx": 0.0, "dy": 0.0, "dyaw": 0.0}
                kwargs["dx" if axis == "x" else "dy" if axis == "y" else "dyaw"] = float(value)
                true = station.offset(**kwargs)
                s = seed * 1000 + 500 + j
                drop, _ = cycle(station, true, cell=cell, plant=plant, seed=s, criteria=criteria, insertion=insertion)
                _, pick = cycle(
                    station,
                    true,
                    cell=cell,
                    plant=plant,
                    seed=s,
                    informed_drop_off=True,
                    criteria=criteria,
                    insertion=insertion,
                )
                row: SweepRow = {
                    "axis": axis,
                    "offset": float(value),
                    "offset_display": float(math.degrees(value) if axis == "yaw" else value * 1e3),
                    "unit": "deg" if axis == "yaw" else "mm",
                    "drop_off": drop.to_json(),
                    "pick_up": pick.to_json() if pick is not None else None,
                    "_trials": [drop] + ([pick] if pick is not None else []),
                }
                sweep_rows.append(row)
                if progress:
                    progress(
                        f"sweep {axis} {row['offset_display']:+.2f} {row['unit']}: drop-off {_label(drop)}, "
                        f"pick-up {_label(pick)}"
                    )
    every = drops + picks + [t for r in sweep_rows for t in r["_trials"]]
    truth = any(t.truth is not None for t in every)
    if cell.fresh:
        sources = [t.machine.source for t in every if t.machine is not None]
        source = next((s for s in sources if s in (VERDICT_LOAD, VERDICT_OPERATOR)), VERDICT_NONE)
    return DockingResult(
        plant=plant.name,
        station=mounted,
        seed=seed,
        drops=drops,
        picks=picks,
        sweep=sweep_rows,
        criteria=criteria,
        backend=backend_name,
        truth=truth,
        verdict_source=VERDICT_TRUTH if truth else source,
        machine_verdict_source=source,
        placement_noise=placement_noise if cell.fresh else None,
        trials_requested=requested,
        stopped=stopped,
        wall_time_s=time.perf_counter() - started,
        records=records,
        expected_share=weight_share(plant),
        station_error=None if station_error is None else (error[0], error[1], error[2]),
        insertion=insertion,
        believed=station,
    )
