"""The docking study's JSON results (``metrics.json`` and ``experiment docking --json``), as typed dicts.

One drop-off's or pick-up's JSON (:class:`TrialJson`, also inside the reconfiguration study's and the station
calibration's), the per-manoeuvre rates, the sweep's rows and summary, and the whole result
(:class:`DockingJson`). A trial's ``metrics`` hold only what its verdicts measured, so every key of
:class:`TrialMetrics` is optional.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, NotRequired, TypedDict, TypeGuard

from magbot6d.experiments.docking_verdicts import VerdictJson

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.experiments.docking_trials import Trial


class TrialMetrics(TypedDict, total=False):
    """What a trial's verdicts measured (N, mm, deg, s): the machine's (following errors, the z forces), a
    guarded insertion's (what it felt) and, in a simulation, the truth's (station forces, rest, test move)."""

    expected_share_N: float
    max_contact_following_error_mm: float
    max_following_error_mm: float
    z_force_before_N: list[float]
    z_force_after_N: list[float]
    z_force_change_N: list[float]
    load_transfer_fraction: list[float]
    manoeuvre_s: float | None
    planned_manoeuvre_s: float
    insertion_added_s: float | None
    insertion: str
    felt_peak_force_N: float
    guarded_s: float | None
    insertion_events_s: dict[str, float]
    felt_station_mm_deg: list[float] | None
    """x, y (mm), yaw (deg), hold height (mm) of the station as felt; None where the insertion did not seat."""
    max_station_force_N: float
    max_sustained_station_force_N: float
    rest_position_error_mm: float
    rest_angle_error_deg: float
    rest_speed_mm_s: float
    free_move_shift_mm: float
    rest_z_below_hold_mm: float
    follow_position_error_mm: float
    follow_angle_error_deg: float


class TrialJson(TypedDict):
    """:meth:`~magbot6d.experiments.docking_trials.Trial.to_json`: one drop-off or pick-up."""

    kind: str
    success: bool | None
    failure: str | None
    detail: str
    duration_s: float
    executed_s: float
    metrics: TrialMetrics
    peak_contact_force_N: float | None
    sustained_contact_force_N: float | None
    offset_mm_deg: list[float] | None
    verdict_source: str
    machine: VerdictJson | None
    truth: VerdictJson | None
    agree: bool | None


class CountedTrialJson(TrialJson):
    """A study's one drop-off or pick-up (:func:`counted`): the trial with its count (``trials``: 1)."""

    trials: int


class NoTrialJson(TypedDict):
    """A step that did not run (``success`` 0 of ``trials`` 0)."""

    success: int
    trials: int


def counted(trial: TrialJson) -> CountedTrialJson:
    """``trial``'s JSON led by its success and its count (one trial), as a one-trial study reports it."""
    return {"success": trial["success"], "trials": 1, **trial}


def trial_ran(step: CountedTrialJson | NoTrialJson) -> TypeGuard[CountedTrialJson]:
    """Whether ``step`` is a trial that ran (not :class:`NoTrialJson`)."""
    return "kind" in step


class Failures(TypedDict):
    """Failed trials per class."""

    jam: int
    miss: int
    fall: int


class Rate(TypedDict):
    """:func:`~magbot6d.experiments.docking.rate`: successes (None while a trial is unverified) of trials."""

    success: int | None
    trials: int
    failures: Failures
    unverified: int


class ManoeuvreJson(Rate):
    """A manoeuvre's trials: the rate, each trial's peak station force (N) and the trials."""

    peak_contact_force_N: list[float | None]
    runs: list[TrialJson]


class SweepRowJson(TypedDict):
    """One misplacement of the sweep: the station's offset on one axis (m or rad; shown in mm or deg)."""

    axis: str
    offset: float
    offset_display: float
    unit: str
    drop_off: TrialJson
    pick_up: TrialJson | None


class SweepRow(SweepRowJson):
    """A sweep row as the study keeps it: with its trials (``_trials``), which the JSON leaves out."""

    _trials: list[Trial]


class SweepEntry(TypedDict):
    """:func:`~magbot6d.experiments.docking_report.sweep_summary`: [successes, trials] at one offset."""

    offset: float
    unit: str
    drop_off: list[int]
    pick_up: list[int]


class Agreement(TypedDict):
    """How often the machine verdict agreed with the truth: ``compared`` trials, ``agree`` of them."""

    compared: int
    agree: int


class Agreements(TypedDict):
    drop_off: Agreement
    pick_up: Agreement


class PaperRate(TypedDict):
    success: int
    trials: int


class PaperRates(TypedDict):
    drop_off: PaperRate
    pick_up: PaperRate


class PlacementNoise(TypedDict):
    """One standard deviation of the station's placement per trial."""

    xy_mm: float
    yaw_deg: float


class StationErrorJson(TypedDict):
    """Where the true station stands from the one given (``--station-error``)."""

    dx_mm: float
    dy_mm: float
    dyaw_deg: float


class DockingJson(TypedDict):
    """:meth:`~magbot6d.experiments.docking.DockingResult.to_json`: ``experiment docking``'s ``metrics.json``
    and ``--json``."""

    experiment: str
    plant: str
    station: dict[str, float]
    station_believed: dict[str, float]
    seed: int
    placement_noise: PlacementNoise | None
    backend: str
    verdict_source: str
    machine_verdict_source: str
    trials_requested: int
    insertion: str
    station_error: StationErrorJson | None
    drop_off: ManoeuvreJson
    pick_up: ManoeuvreJson
    agreement: Agreements | None
    paper: PaperRates
    sweep: list[SweepRowJson]
    sweep_summary: dict[str, list[SweepEntry]]
    criteria: dict[str, float]
    """The success criteria (SI: m, rad, N, s) with the load-transfer verdict's."""
    expected_share_N: float
    stopped: str | None
    wall_time_s: float
    platform_source: NotRequired[str]
    not_measured: NotRequired[list[str]]


def sweep_row_json(row: SweepRow) -> SweepRowJson:
    """``row`` without its trials (its JSON, the keys in order)."""
    return {
        "axis": row["axis"],
        "offset": row["offset"],
        "offset_display": row["offset_display"],
        "unit": row["unit"],
        "drop_off": row["drop_off"],
        "pick_up": row["pick_up"],
    }
