"""Oscillation features and the torque-only detector: synthetic signals and simulated runs."""

from __future__ import annotations

import numpy as np
import pytest

from magbot6d.errors import ConfigError
from magbot6d.experiments.oscillation import OscillationDetector, features

PERIOD = 0.001


def _signals(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    t = np.arange(2000) * PERIOD
    quiet = rng.normal(0.0, 0.005, t.size) + 0.3  # noise on an offset
    ringing = quiet + 0.4 * np.sin(2 * np.pi * 6.0 * t)
    return quiet, ringing


def test_features_find_the_ring() -> None:
    quiet, ringing = _signals()
    f = features(ringing, PERIOD)
    assert f.dominant_hz == pytest.approx(6.0, abs=1.0)
    assert f.band_rms == pytest.approx(0.4 / np.sqrt(2), rel=0.1)
    assert f.prominence > 100
    q = features(quiet, PERIOD)
    assert q.band_rms < 0.005
    assert q.prominence < f.prominence


def test_growth_rate_sign() -> None:
    t = np.arange(3000) * PERIOD
    growing = np.exp(1.5 * t) * np.sin(2 * np.pi * 8.0 * t) * 1e-4
    decaying = np.exp(-1.5 * t) * np.sin(2 * np.pi * 8.0 * t)
    assert features(growing, PERIOD).growth_per_s == pytest.approx(1.5, abs=0.4)
    assert features(decaying, PERIOD).growth_per_s < -1.0
    det = OscillationDetector()
    assert det.is_unstable(growing, PERIOD) and not det.is_oscillating(growing, PERIOD)


def test_detector_fit_and_errors() -> None:
    quiet, ringing = _signals(1)
    det = OscillationDetector.fit([quiet], [ringing], PERIOD)
    assert features(quiet, PERIOD).band_rms < det.threshold < features(ringing, PERIOD).band_rms
    assert det.is_oscillating(ringing, PERIOD) and not det.is_oscillating(quiet, PERIOD)
    with pytest.raises(ConfigError, match="overlap"):
        OscillationDetector.fit([ringing], [quiet], PERIOD)
    with pytest.raises(ConfigError, match="at least one"):
        OscillationDetector.fit([], [ringing], PERIOD)
    with pytest.raises(ConfigError, match="16 samples"):
        features(np.zeros(5), PERIOD)
    with pytest.raises(ConfigError, match="NaN"):
        features(np.full(100, np.nan), PERIOD)
    with pytest.raises(ConfigError, match="threshold"):
        OscillationDetector(threshold=0.0)


def test_detector_on_simulated_stable_and_oscillating_runs() -> None:
    pytest.importorskip("mujoco")
    from magbot6d.experiments.control_params import TORQUE_NOISE_NM, hold_run, simulated_plant

    backend = simulated_plant(seed=5)
    ringing = hold_run(backend, 0, 1.0, duration=2.0, seed=5, torque_noise=TORQUE_NOISE_NM)
    still = hold_run(backend, 2, 1.0, duration=2.0, seed=5, torque_noise=TORQUE_NOISE_NM)
    backend.close()
    assert ringing.platform_alpha is not None and still.platform_alpha is not None
    det = OscillationDetector()  # the default threshold, not learnt on these runs
    window = ringing.time >= 1.0
    assert det.is_oscillating(ringing.torque[window], ringing.period)
    assert not det.is_oscillating(still.torque[window], still.period)
    assert np.degrees(np.std(ringing.platform_alpha[window])) > 0.1
    assert np.degrees(np.std(still.platform_alpha[window])) < 0.01


def test_silent_signal_has_no_dominant_frequency() -> None:
    import math

    from magbot6d.experiments.oscillation import features

    f = features([0.0] * 2000, 0.001)
    assert math.isnan(f.dominant_hz) and f.band_rms == 0.0
