"""The control-params study's typed results: the paper's verdicts and everything the study found (each with
``to_json``, the ``metrics.json`` objects)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypedDict

from magbot6d.experiments.control_params_metrics import RunMetrics, RunMetricsJson, TrainingRun, TrainingRunJson
from magbot6d.experiments.oscillation import OscillationDetector


class FindingsJson(TypedDict):
    """:meth:`Findings.to_json`."""

    set0_no_payload_unstable_at: list[str]
    set0_oscillates: bool
    set2_stable: bool
    set1_no_payload_stable: bool
    torque_detector_agrees_with_platform: bool


class Agreement(TypedDict):
    """How often the torque-only verdict agrees with the platform's."""

    runs: int
    agree: int
    fraction: float


class DetectorJson(TypedDict):
    """The torque detector the verdicts came from, and where its threshold came from."""

    threshold_nm: float
    band_hz: list[float]
    min_prominence: float
    threshold_source: str
    training_runs: list[TrainingRunJson]


class ControlParamsJson(TypedDict):
    """:meth:`ControlParamsResult.to_json`: ``experiment control-params``' ``metrics.json`` and ``--json``."""

    sets: dict[str, RunMetricsJson]
    reproduces_paper: bool | None
    extra: dict[str, RunMetricsJson]
    findings: FindingsJson | None
    agreement: Agreement | None
    detector: DetectorJson
    backend: str
    platform_alpha: str | None
    platform_alpha_note: str
    param_set_note: str
    pose_mm_deg: list[float]
    duration_s: float
    settle_s: float
    seed: int
    plant: str
    records: dict[str, str]
    record: str | None
    runtime_s: float


@dataclass(frozen=True)
class Findings:
    """The paper's verdicts, from the ground truth of its runs (the simulation)."""

    set0_no_payload_unstable_at: list[str]
    set0_oscillates: bool
    set2_stable: bool
    set1_no_payload_stable: bool
    torque_detector_agrees_with_platform: bool

    def to_json(self) -> FindingsJson:
        return {
            "set0_no_payload_unstable_at": list(self.set0_no_payload_unstable_at),
            "set0_oscillates": self.set0_oscillates,
            "set2_stable": self.set2_stable,
            "set1_no_payload_stable": self.set1_no_payload_stable,
            "torque_detector_agrees_with_platform": self.torque_detector_agrees_with_platform,
        }


@dataclass(frozen=True)
class ControlParamsResult:
    """What ``experiment control-params`` found (``to_json``: the ``metrics.json`` object)."""

    sets: dict[str, RunMetrics]
    extra: dict[str, RunMetrics]
    reproduces_paper: bool | None
    """None where the paper's runs could not be made (a machine: no set switching, no payload placement)."""
    findings: Findings | None
    detector: OscillationDetector
    threshold_source: str
    training_runs: list[TrainingRun]
    backend: str
    param_set_note: str
    pose: tuple[float, ...]
    duration_s: float
    settle_s: float
    seed: int
    plant: str
    records: dict[str, str]
    runtime_s: float = 0.0

    @property
    def runs(self) -> dict[str, RunMetrics]:
        return {**self.sets, **self.extra}

    @property
    def agreement(self) -> Agreement | None:
        """How often the torque-only verdict agrees with the platform's, over the runs whose platform is known."""
        known = [m.agrees for m in self.runs.values() if m.agrees is not None]
        if not known:
            return None
        return {"runs": len(known), "agree": sum(known), "fraction": sum(known) / len(known)}

    @property
    def measures_platform(self) -> bool:
        return any(m.alpha_rms_deg is not None for m in self.runs.values())

    def to_json(self) -> ControlParamsJson:
        pose = self.pose
        return {
            "sets": {k: v.to_json() for k, v in self.sets.items()},
            "reproduces_paper": self.reproduces_paper,
            "extra": {k: v.to_json() for k, v in self.extra.items()},
            "findings": None if self.findings is None else self.findings.to_json(),
            "agreement": self.agreement,
            "detector": {
                "threshold_nm": self.detector.threshold,
                "band_hz": list(self.detector.band),
                "min_prominence": self.detector.min_prominence,
                "threshold_source": self.threshold_source,
                "training_runs": [r.to_json() for r in self.training_runs],
            },
            "backend": self.backend,
            "platform_alpha": "simulation truth" if self.measures_platform else None,
            "platform_alpha_note": (
                "platform alpha from the simulation's true platform pose, beside the torque-only verdict"
                if self.measures_platform
                else "no platform alpha trace: the backend does not measure the platform (no motion capture); "
                "the verdict comes from mover 1's alpha torque alone"
            ),
            "param_set_note": self.param_set_note,
            "pose_mm_deg": [v * 1e3 for v in pose[:3]] + [math.degrees(v) for v in pose[3:]],
            "duration_s": self.duration_s,
            "settle_s": self.settle_s,
            "seed": self.seed,
            "plant": self.plant,
            "records": dict(self.records),
            "record": next(iter(self.records.values())) if len(self.records) == 1 else None,
            "runtime_s": self.runtime_s,
        }
