"""The control-params study's metrics of a hold: mover 1's alpha torque and the torque-only verdict, the platform's
ground truth where known, and the torque detector's threshold learnt on labelled training runs."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TypedDict

import numpy as np

from magbot6d.cell.backend import Backend
from magbot6d.errors import ConfigError
from magbot6d.experiments.control_params_protocol import (
    PLATFORM_OSCILLATION_DEG,
    STUDY,
    TRAINING_POSITION,
    TRAINING_RUNS,
    FloatArray,
    HoldRun,
    hold_run,
)
from magbot6d.experiments.machine import hold_window
from magbot6d.experiments.oscillation import OscillationDetector, features
from magbot6d.geometry import LAB_PLANT, Plant


class RunMetricsJson(TypedDict):
    """:meth:`RunMetrics.to_json` (Nm, Hz, deg; None where the platform is not measured)."""

    param_set: int | None
    payload_kg: float | None
    alpha_rms_deg: float | None
    torque_rms_nm: float
    dominant_hz: float
    torque_band_rms_nm: float
    torque_growth_per_s: float
    torque_prominence: float
    alpha_growth_per_s: float | None
    platform_oscillates: bool | None
    torque_detector_oscillating: bool
    torque_detector_unstable: bool
    torque_agrees_with_platform: bool | None


class TrainingRunJson(TypedDict):
    """:meth:`TrainingRun.to_json`."""

    param_set: int
    payload_kg: float
    alpha_rms_deg: float
    oscillating: bool


class _PlatformTruth(TypedDict, total=False):
    """The ground-truth fields of a :class:`RunMetrics`, where the record holds the platform's pose."""

    alpha_rms_deg: float
    alpha_growth_per_s: float
    platform_oscillates: bool


@dataclass(frozen=True)
class RunMetrics:
    """Metrics of one hold after settling: the torque-only ones on every backend, the platform's where known."""

    param_set: int | None
    payload_kg: float | None
    torque_rms_nm: float
    dominant_hz: float
    torque_band_rms_nm: float
    torque_growth_per_s: float
    torque_prominence: float
    torque_detector_oscillating: bool
    torque_detector_unstable: bool
    alpha_rms_deg: float | None = None
    """Platform alpha RMS about its mean, deg (ground truth; None where the platform is not measured)."""
    alpha_growth_per_s: float | None = None
    platform_oscillates: bool | None = None
    """The ground-truth verdict: alpha RMS above :data:`PLATFORM_OSCILLATION_DEG`."""

    @property
    def agrees(self) -> bool | None:
        """Whether the torque-only verdict agrees with the platform's (None where the platform is not known)."""
        if self.platform_oscillates is None:
            return None
        return self.torque_detector_oscillating == self.platform_oscillates

    def to_json(self) -> RunMetricsJson:
        return {
            "param_set": self.param_set,
            "payload_kg": self.payload_kg,
            "alpha_rms_deg": self.alpha_rms_deg,
            "torque_rms_nm": self.torque_rms_nm,
            "dominant_hz": self.dominant_hz,
            "torque_band_rms_nm": self.torque_band_rms_nm,
            "torque_growth_per_s": self.torque_growth_per_s,
            "torque_prominence": self.torque_prominence,
            "alpha_growth_per_s": self.alpha_growth_per_s,
            "platform_oscillates": self.platform_oscillates,
            "torque_detector_oscillating": self.torque_detector_oscillating,
            "torque_detector_unstable": self.torque_detector_unstable,
            "torque_agrees_with_platform": self.agrees,
        }


def run_metrics(run: HoldRun, settle: float, detector: OscillationDetector) -> RunMetrics:
    """Metrics of a hold after ``settle`` s (see :mod:`magbot6d.experiments.control_params`)."""
    window = hold_window(run.time, settle, float(run.time[-1] - run.time[0]))
    torque = run.torque[window]
    f = features(torque, run.period, detector.band)
    truth: _PlatformTruth = {}
    if run.platform_alpha is not None:
        alpha = run.platform_alpha[window]
        alpha_rms = math.degrees(float(np.std(alpha)))
        truth = {
            "alpha_rms_deg": alpha_rms,
            "alpha_growth_per_s": features(alpha, run.period, detector.band).growth_per_s,
            "platform_oscillates": alpha_rms > PLATFORM_OSCILLATION_DEG,
        }
    return RunMetrics(
        param_set=run.param_set,
        payload_kg=run.payload_kg,
        torque_rms_nm=float(np.std(torque)),
        dominant_hz=f.dominant_hz,
        torque_band_rms_nm=f.band_rms,
        torque_growth_per_s=f.growth_per_s,
        torque_prominence=f.prominence,
        torque_detector_oscillating=detector.is_oscillating(torque, run.period),
        torque_detector_unstable=detector.is_unstable(torque, run.period),
        **truth,
    )


@dataclass(frozen=True)
class TrainingRun:
    """One labelled run the detector's threshold was learnt on."""

    param_set: int
    payload_kg: float
    alpha_rms_deg: float
    oscillating: bool

    def to_json(self) -> TrainingRunJson:
        return {
            "param_set": self.param_set,
            "payload_kg": self.payload_kg,
            "alpha_rms_deg": self.alpha_rms_deg,
            "oscillating": self.oscillating,
        }


def train_detector(
    backend: Backend,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 1,
    duration: float = 3.0,
    settle: float = 1.0,
    torque_noise: float = 0.0,
) -> tuple[OscillationDetector, list[TrainingRun]]:
    """Learn the torque threshold on :data:`TRAINING_RUNS` held on ``backend``, labelled by the platform's alpha RMS
    (the backend must switch sets, place payloads and report the platform's true pose)."""
    stable: list[FloatArray] = []
    ringing: list[FloatArray] = []
    rows: list[TrainingRun] = []
    for param_set, load in TRAINING_RUNS:
        run = hold_run(
            backend,
            param_set,
            load,
            plant=plant,
            duration=duration,
            seed=seed,
            payload_position=TRAINING_POSITION,
            torque_noise=torque_noise,
            name=f"training set {param_set}",
        )
        if run.platform_alpha is None:
            raise ConfigError(f"{STUDY}: training the detector needs the platform's true pose in the record")
        window = hold_window(run.time, settle, duration)
        alpha_rms = math.degrees(float(np.std(run.platform_alpha[window])))
        label = alpha_rms > PLATFORM_OSCILLATION_DEG
        (ringing if label else stable).append(run.torque[window])
        rows.append(TrainingRun(param_set, load, alpha_rms, label))
    if not stable or not ringing:
        return OscillationDetector(), rows  # one class only: keep the default threshold
    return OscillationDetector.fit(stable, ringing, backend.cycle_period), rows
