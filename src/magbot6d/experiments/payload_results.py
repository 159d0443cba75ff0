"""The payload study's typed results: one hold, how the study ran, and what it found (each with ``to_json``, the
``metrics.json`` objects)."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from magbot6d.experiments.payload_analysis import WrenchSample, by_component, load_path_of, pca_grid
from magbot6d.experiments.payload_protocol import ESTIMATE_NOTE, TRAIN_RANGE

FloatArray = NDArray[np.float64]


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

    def to_json(self) -> dict[str, Any]:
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

    def to_json(self) -> dict[str, Any]:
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
    pca: dict[str, Any]
    estimate: dict[str, dict[str, float]] | None
    estimator_test: list[dict[str, Any]]
    setup: PayloadSetup
    backend: str
    plant: str
    runtime_s: float = 0.0

    @property
    def explained_variance(self) -> list[float]:
        return list(self.pca["explained_variance_ratio"])

    def load_path(self) -> dict[str, float]:
        """From the grid samples less the empty-platform baseline (the payload's own share)."""
        base = self.baseline.sample.mean
        return load_path_of([replace(h.sample, mean=h.sample.mean - base) for h in self.grid.values()])

    def to_json(self) -> dict[str, Any]:
        baseline = self.baseline.to_json()
        baseline["delta_f"] = by_component(self.baseline.sample.delta)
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
