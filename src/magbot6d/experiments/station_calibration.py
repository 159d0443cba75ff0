"""Station calibration by light contact: where a docking station truly stands, felt by the movers themselves.

One guarded drop-off (:mod:`magbot6d.motion.guarded_docking`) with the probe across: the saddles' cheeks feel
both sides of the prongs (the middle is the station's x across), the saddles' fronts feel both forks' stops
(y along, and from the two, the yaw), all from the movers' controller forces; then a guarded pick-up planned for
the station as felt brings the MagBot back onto the movers. The result is the station's hold point as measured,
which ``magbot6d calibrate station --write`` puts into the plant file's ``[station]`` (:mod:`magbot6d.station_file`)
for the docking studies to use. The same code on every backend; the simulation adds the truth beside it (the
error of the measurement against where the simulated station was built).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import NotRequired, TypedDict

from magbot6d.cell.station import Station
from magbot6d.errors import ConfigError
from magbot6d.experiments.docking import DockingCell, SimulatedCell, start_pose, station_mm_deg
from magbot6d.experiments.docking_results import TrialJson
from magbot6d.experiments.docking_trials import Trial, drop_off_trial, has_truth, pick_up_trial
from magbot6d.geometry import LAB_PLANT, Plant


class StationError(TypedDict):
    """Measured minus true station (x, y in mm, yaw in deg)."""

    dx_mm: float
    dy_mm: float
    dyaw_deg: float


class StationCalibrationJson(TypedDict):
    """:meth:`StationCalibration.to_json`: what ``calibrate station --json`` prints."""

    experiment: str
    backend: str
    success: bool
    station_believed: dict[str, float]
    station_measured: dict[str, float] | None
    station_true: dict[str, float] | None
    error_vs_truth: StationError | None
    drop_off: TrialJson
    pick_up: TrialJson | None
    wall_time_s: float
    written: NotRequired[str | None]
    """The plant file the command wrote the station into (None: not written); set by the command."""


@dataclass
class StationCalibration:
    """What a calibration measured (SI); ``measured`` None where the insertion did not seat."""

    believed: Station
    measured: Station | None
    true: Station | None
    """Where the simulated station stood (None on a machine)."""
    drop_off: Trial
    pick_up: Trial | None
    backend: str
    wall_time_s: float

    @property
    def success(self) -> bool:
        """Whether the station was felt and the MagBot is back on the movers (as the verdicts say)."""
        return self.measured is not None and self.pick_up is not None and bool(self.pick_up.success)

    def error(self) -> StationError | None:
        """Measured minus true: x, y in mm, yaw in deg (the simulation only)."""
        if self.true is None or self.measured is None:
            return None
        return {
            "dx_mm": (self.measured.x - self.true.x) * 1e3,
            "dy_mm": (self.measured.y - self.true.y) * 1e3,
            "dyaw_deg": math.degrees(self.measured.yaw - self.true.yaw),
        }

    def to_json(self) -> StationCalibrationJson:
        return {
            "experiment": "calibrate_station",
            "backend": self.backend,
            "success": self.success,
            "station_believed": station_mm_deg(self.believed),
            "station_measured": None if self.measured is None else station_mm_deg(self.measured),
            "station_true": None if self.true is None else station_mm_deg(self.true),
            "error_vs_truth": self.error(),
            "drop_off": self.drop_off.to_json(),
            "pick_up": None if self.pick_up is None else self.pick_up.to_json(),
            "wall_time_s": self.wall_time_s,
        }


def calibrate_station(
    believed: Station,
    *,
    cell: DockingCell | None = None,
    plant: Plant = LAB_PLANT,
    true: Station | None = None,
    seed: int = 0,
    backend_name: str = "sim",
) -> StationCalibration:
    """Feel the station believed at ``believed`` (module docstring) on ``cell`` (default a fresh simulation whose
    station stands at ``true``, default ``believed``)."""
    cell = SimulatedCell(plant) if cell is None else cell
    if not cell.fresh and true is not None:
        raise ConfigError("a machine's station stands where it is mounted: no true pose to give (drop --station-error)")
    started = time.perf_counter()
    begin = start_pose(believed)
    backend = cell.open(believed if true is None else true, begin, seed)
    try:
        parameters = cell.insertion_parameters
        drop = drop_off_trial(
            backend, believed, begin, true=true, plant=plant, insertion="guarded", probe=True, parameters=parameters
        )
        felt = drop.felt_station
        pick = None
        if felt is not None and drop.success is not False:
            pick = pick_up_trial(
                backend, felt, true=true, end_pose=begin, plant=plant, insertion="guarded", parameters=parameters
            )
        known = has_truth(backend)
    finally:
        cell.done(backend)
    return StationCalibration(
        believed,
        felt,
        (believed if true is None else true) if known else None,
        drop,
        pick,
        backend_name,
        time.perf_counter() - started,
    )
