"""The docking study's trials on fresh simulations as independent tasks for :mod:`magbot6d.experiments.parallel`.

Every trial of a fresh cell (the placement-noise trials and each misplacement of the sweep) builds its own
simulation from its own seed and station pose, so the trials run in any order, on any worker, and give the same
results. The placement noise is drawn for all trials up front, in trial order, from the study's seed: the
stations are those the serial loop drew.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from magbot6d.cell.record import Record
from magbot6d.cell.station import Station
from magbot6d.experiments.docking_cells import DockingCell
from magbot6d.experiments.docking_results import SweepRow
from magbot6d.experiments.docking_trials import Trial
from magbot6d.experiments.docking_verdicts import CRITERIA, SuccessCriteria
from magbot6d.experiments.parallel import Execution, run_tasks
from magbot6d.geometry import Plant

__all__ = ["DockingTask", "FreshTrials", "docking_task", "run_fresh_trials"]


@dataclass(frozen=True)
class DockingTask:
    """One trial: a drop-off at ``true`` planned for ``believed`` and a pick-up (see :func:`docking_task`)."""

    cell: DockingCell
    """The fresh cell (:class:`~magbot6d.experiments.docking.SimulatedCell`; it pickles)."""
    believed: Station
    true: Station
    plant: Plant
    seed: int
    criteria: SuccessCriteria
    sweep: bool
    """A sweep trial: its pick-up always starts from an informed drop-off (the misplacement's pick-up)."""
    keep_records: bool = False
    insertion: str = "planned"
    """``planned`` or ``guarded`` (:data:`~magbot6d.experiments.docking_trials.INSERTIONS`)."""


TaskResult = tuple[Trial, Trial | None, list[tuple[str, Record]]]


def docking_task(task: DockingTask) -> TaskResult:
    """Run one trial on a fresh simulation: (drop-off, pick-up or None, the records if kept)."""
    from magbot6d.experiments.docking import cycle

    records: list[tuple[str, Record]] | None = [] if task.keep_records else None

    def trial(
        criteria: SuccessCriteria = CRITERIA,
        records: list[tuple[str, Record]] | None = None,
        informed_drop_off: bool = False,
    ) -> tuple[Trial, Trial | None]:
        return cycle(
            task.believed,
            task.true,
            cell=task.cell,
            plant=task.plant,
            seed=task.seed,
            insertion=task.insertion,
            criteria=criteria,
            records=records,
            informed_drop_off=informed_drop_off,
        )

    drop, pick = trial(criteria=task.criteria, records=records)
    if task.sweep:
        _, pick = trial(informed_drop_off=True, criteria=task.criteria)
    elif pick is None:  # the drop-off failed: pick up from a MagBot docked by an informed drop-off
        _, pick = trial(informed_drop_off=True)
    return drop, pick, records or []


@dataclass
class FreshTrials:
    """The trials' results in study order."""

    drops: list[Trial]
    picks: list[Trial]
    records: list[tuple[str, Record]]
    sweep_rows: list[SweepRow]
    retried: dict[int, int]


def run_fresh_trials(
    cell: DockingCell,
    trials: int,
    station: Station,
    plant: Plant,
    seed: int,
    placement_noise: tuple[float, float],
    offsets: Mapping[str, Sequence[float]],
    sweep_trials: int,
    criteria: SuccessCriteria,
    execution: Execution | None,
    progress_lines: Callable[[str], None] | None = None,
    *,
    error: tuple[float, float, float] = (0.0, 0.0, 0.0),
    insertion: str = "planned",
) -> FreshTrials:
    """The placement-noise trials and the misplacement sweep, as one task list on ``execution``'s workers;
    ``error`` (dx, dy in m, dyaw in rad): where the true station stands from ``station`` before the noise."""
    rng = np.random.default_rng(seed)
    tasks: list[DockingTask] = []
    for k in range(trials):
        noise = rng.normal(0.0, 1.0, 3)
        true = station.offset(
            error[0] + noise[0] * placement_noise[0],
            error[1] + noise[1] * placement_noise[0],
            error[2] + noise[2] * placement_noise[1],
        )
        tasks.append(
            DockingTask(
                cell,
                station,
                true,
                plant,
                seed * 1000 + k,
                criteria,
                sweep=False,
                keep_records=k == 0,
                insertion=insertion,
            )
        )
    where: list[tuple[str, float]] = []
    for axis, values in offsets.items():
        for value in values:
            for j in range(max(1, sweep_trials)):
                kwargs = {"dx": 0.0, "dy": 0.0, "dyaw": 0.0}
                kwargs["dx" if axis == "x" else "dy" if axis == "y" else "dyaw"] = float(value)
                tasks.append(
                    DockingTask(
                        cell,
                        station,
                        station.offset(**kwargs),
                        plant,
                        seed * 1000 + 500 + j,
                        criteria,
                        sweep=True,
                        insertion=insertion,
                    )
                )
                where.append((axis, float(value)))
    done = run_tasks(docking_task, tasks, execution, label="docking trials")
    drops: list[Trial] = []
    picks: list[Trial] = []
    records: list[tuple[str, Record]] = []
    for k, (drop, pick, kept) in enumerate(done.results[:trials]):
        drops.append(drop)
        if pick is not None:
            picks.append(pick)
        records.extend(kept)
        if progress_lines:
            progress_lines(f"trial {k + 1}/{trials}: drop-off {_label(drop)}, pick-up {_label(pick)}")
    rows: list[SweepRow] = []
    for (axis, value), (drop, pick, _kept) in zip(where, done.results[trials:], strict=True):
        row: SweepRow = {
            "axis": axis,
            "offset": value,
            "offset_display": float(math.degrees(value) if axis == "yaw" else value * 1e3),
            "unit": "deg" if axis == "yaw" else "mm",
            "drop_off": drop.to_json(),
            "pick_up": pick.to_json() if pick is not None else None,
            "_trials": [drop] + ([pick] if pick is not None else []),
        }
        rows.append(row)
        if progress_lines:
            progress_lines(
                f"sweep {axis} {row['offset_display']:+.2f} {row['unit']}: drop-off {_label(drop)}, "
                f"pick-up {_label(pick)}"
            )
    if progress_lines and done.retried:
        progress_lines(f"retried after a failure: tasks {sorted(done.retried)} (their results are in)")
    return FreshTrials(drops, picks, records, rows, done.retried)


def _label(trial: Trial | None) -> str:
    from magbot6d.experiments.docking import _label as label

    return label(trial)
