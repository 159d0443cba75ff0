"""The application study's JSON results (``metrics.json`` and ``experiment application --json``), as typed dicts
(:mod:`magbot6d.experiments.application` builds them)."""

from __future__ import annotations

from typing import TypedDict


class ApplicationTrialJson(TypedDict):
    """:meth:`~magbot6d.experiments.application.ApplicationTrial.to_json` (mm, deg, s)."""

    success: bool | None
    detail: str
    cycle_time_s: float | None
    product_final_mm: list[float] | None
    product_offset_mm_deg: list[float] | None
    max_tracking_error_mm: float | None
    delivered_at_s: float | None
    executed_cycles: int | None
    wall_cycle_s: float | None
    verdict_source: str


class CycleTimes(TypedDict):
    """Cycle times over the trials, s (NaN, written as null, where no cycle completed)."""

    median: float
    max: float
    min: float


class PaperApplication(TypedDict):
    """The paper's figures of the application."""

    success: int
    trials: int
    cycle_time_s: float
    throughput_per_min: int


class CycleLimits(TypedDict):
    """The movers' limits the cycle was planned with (m/s, m/s^2)."""

    loaded_acceleration_m_s2: float
    empty_acceleration_m_s2: float
    velocity_m_s: float


class CycleSummary(TypedDict):
    """:func:`~magbot6d.experiments.application.cycle_summary`."""

    cycle_time_s: CycleTimes
    throughput_per_min: float
    paper: PaperApplication
    segments_s: dict[str, float]
    limits: CycleLimits


class WallCycle(TypedDict):
    """The host's clock around each cycle, s."""

    median: float
    max: float


class ApplicationHead(TypedDict):
    """Which study ran where, and how many trials succeeded (None: not verified)."""

    experiment: str
    plant: str
    seed: int
    backend: str
    verdict_source: str
    success: int | None
    trials: int
    trials_requested: int
    unverified: int


class ApplicationTail(TypedDict):
    """What the cycle time is, each trial, and how the study ended."""

    planned_cycle_s: float
    cycle_time_source: str
    cycle_time_note: str
    wall_cycle_s: WallCycle | None
    runs: list[ApplicationTrialJson]
    stopped: str | None
    wall_time_s: float


class MachineOnly(TypedDict, total=False):
    """What a machine's result adds: where the platform pose came from and what it cannot measure."""

    platform_source: str
    not_measured: list[str]


class ApplicationJson(ApplicationHead, CycleSummary, ApplicationTail, MachineOnly):
    """:meth:`~magbot6d.experiments.application.ApplicationResult.to_json`: ``experiment application``'s
    ``metrics.json`` and ``--json``, in this key order."""
