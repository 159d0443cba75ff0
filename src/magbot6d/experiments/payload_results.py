"""The payload study's typed results: one hold, how the study ran, and what it found (each with ``to_json``, the
``metrics.json`` objects)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TypedDict

import numpy as np
from numpy.typing import NDArray

from magbot6d.experiments.payload_analysis import (
    ErrorSummary,
    LoadPath,
    PcaGrid,
    PcaOfDeltas,
    WrenchSample,
    by_component,
    load_path_of,
    pca_grid,
)
from magbot6d.experiments.payload_protocol import ESTIMATE_NOTE, TRAIN_RANGE

FloatArray = NDArray[np.float64]

Wrench = dict[str, float]
"""One mover's wrench by the names of :data:`~magbot6d.experiments.payload_protocol.WRENCH_COMPONENTS` (N, Nm)."""


class HoldJson(TypedDict):
    """:meth:`Hold.to_json`: one hold's mean wrenches and their spread (N, Nm)."""

    position_mm: list[float] | None
    """Where the payload stood on the platform (None: the empty platform)."""
    mass_kg: float
    mover_1: Wrench
    mover_2: Wrench
    std_mover_1: Wrench
    std_mover_2: Wrench
    cycles: int
    record: str | None


class BaselineJson(HoldJson):
    """The empty platform's hold, with its own Eq. 8 difference."""

    delta_f: Wrench


class PayloadSetupJson(TypedDict):
    """:meth:`PayloadSetup.to_json` (mm, deg, kg, s)."""

    pose_mm_deg: list[float]
    param_set: int | None
    param_set_note: str
    payload_kg: float
    payload_note: str
    grid_spacing_mm: float
    fit_runs: int
    fit_position_range_mm: float
    fit_mass_range_kg: list[float]
    test_masses_kg: list[float]
    scope_noise: list[float] | None
    seed: int
    hold_s: float
    settle_s: float
    placements: list[str]


class PayloadEstimate(TypedDict):
    """The estimator's errors on the test placements."""

    position_error_mm: ErrorSummary
    mass_error_g: ErrorSummary


class EstimatorTest(TypedDict):
    """One test placement and what the estimator made of it."""

    label: str
    mass_g: float
    position_mm: list[float]
    estimate_mass_g: float
    estimate_position_mm: list[float]
    position_error_mm: float
    mass_error_g: float


class PayloadJson(TypedDict):
    """:meth:`PayloadResult.to_json`: ``experiment payload``'s ``metrics.json`` and ``--json`` object."""

    pca_explained_variance: list[float]
    estimate: PayloadEstimate | None
    estimate_note: str | None
    importance: dict[str, float]
    load_path: LoadPath
    load_path_note: str
    delta_f: dict[str, Wrench]
    pca_projection: dict[str, list[float]]
    pca_grid: PcaGrid
    estimator_test: list[EstimatorTest]
    samples: dict[str, HoldJson]
    baseline: BaselineJson
    backend: str
    setup: PayloadSetupJson
    plant: str
    runtime_s: float


@dataclass(frozen=True)
class Hold:
    """One placement and the hold after it."""

    label: str
    sample: WrenchSample
    std: FloatArray
    """(2, 6) standard deviation of the wrenches within the averaged window."""
    cycles: int
    record: str | None = None
    """The hold's record file (``holds/<label>.npz``; the grid and the baseline), or None."""

    def to_json(self) -> HoldJson:
        s = self.sample
        return {
            "position_mm": None if s.mass == 0.0 else [s.position[0] * 1e3, s.position[1] * 1e3],
            "mass_kg": s.mass,
            "mover_1": by_component(s.mean[0]),
            "mover_2": by_component(s.mean[1]),
            "std_mover_1": by_component(self.std[0]),
            "std_mover_2": by_component(self.std[1]),
            "cycles": self.cycles,
            "record": self.record,
        }


@dataclass(frozen=True)
class PayloadSetup:
    """How the study ran (``to_json``: ``metrics["setup"]``)."""

    pose: tuple[float, ...]
    param_set: int | None
    payload_kg: float
    grid_spacing: float
    fit_runs: int
    test_masses: tuple[float, ...]
    scope_noise: tuple[float, ...] | None
    seed: int
    hold_s: float
    settle_s: float
    placements: tuple[str, ...]

    def to_json(self) -> PayloadSetupJson:
        half, (m_lo, m_hi) = TRAIN_RANGE
        return {
            "pose_mm_deg": [v * 1e3 for v in self.pose[:3]] + [math.degrees(v) for v in self.pose[3:]],
            "param_set": self.param_set,
            "param_set_note": (
                f"switched to set {self.param_set} by the study (the paper's)"
                if self.param_set is not None
                else "configured in the XPlanar driver on the machine (the paper used set 2)"
            ),
            "payload_kg": self.payload_kg,
            "payload_note": "placed by the study, which the simulation weighs exactly"
            if self.scope_noise is not None
            else "the mass the user states (--mass); the machine does not weigh it",
            "grid_spacing_mm": self.grid_spacing * 1e3,
            "fit_runs": self.fit_runs,
            "fit_position_range_mm": half * 1e3,
            "fit_mass_range_kg": [m_lo, m_hi],
            "test_masses_kg": list(self.test_masses),
            "scope_noise": None if self.scope_noise is None else list(self.scope_noise),
            "seed": self.seed,
            "hold_s": self.hold_s,
            "settle_s": self.settle_s,
            "placements": list(self.placements),
        }


@dataclass(frozen=True)
class PayloadResult:
    """What ``experiment payload`` found (``to_json``: the ``metrics.json`` object)."""

    grid: dict[str, Hold]
    baseline: Hold
    pca: PcaOfDeltas
    estimate: PayloadEstimate | None
    estimator_test: list[EstimatorTest]
    setup: PayloadSetup
    backend: str
    plant: str
    runtime_s: float = 0.0

    @property
    def explained_variance(self) -> list[float]:
        return list(self.pca["explained_variance_ratio"])

    def load_path(self) -> LoadPath:
        """From the grid samples less the empty-platform baseline (the payload's own share)."""
        base = self.baseline.sample.mean
        return load_path_of([replace(h.sample, mean=h.sample.mean - base) for h in self.grid.values()])

    def to_json(self) -> PayloadJson:
        baseline: BaselineJson = {**self.baseline.to_json(), "delta_f": by_component(self.baseline.sample.delta)}
        return {
            "pca_explained_variance": self.explained_variance,
            "estimate": self.estimate,
            "estimate_note": None if self.estimate is not None else ESTIMATE_NOTE,
            "importance": dict(self.pca["importance"]),
            "load_path": self.load_path(),
            "load_path_note": "from the grid samples less the empty-platform baseline (the payload's own share)",
            "delta_f": {label: by_component(h.sample.delta) for label, h in self.grid.items()},
            "pca_projection": {
                label: [float(v) for v in p] for label, p in zip(self.grid, self.pca["projected"], strict=True)
            },
            "pca_grid": pca_grid(self.pca["projected"], [h.sample.position for h in self.grid.values()]),
            "estimator_test": list(self.estimator_test),
            "samples": {label: h.to_json() for label, h in self.grid.items()},
            "baseline": baseline,
            "backend": self.backend,
            "setup": self.setup.to_json(),
            "plant": self.plant,
            "runtime_s": self.runtime_s,
        }
