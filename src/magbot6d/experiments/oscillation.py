"""Oscillation metrics and a detector that needs the controller's torques only.

The paper observed that the platform's oscillation under the XPlanar default gains shows "equally in the
torques the controller applies to mover 1's alpha axis, so it can be detected from controller data alone".
This module turns a torque trace (the driver's scope data on hardware, ``Simulation.mover_wrenches`` in the
simulation) into two features and a decision:

* ``band_rms``: RMS of the torque band-passed to ``band`` (default 2-40 Hz: above the slow load changes of a
  motion, below the 250 us controller's numerical noise), Nm;
* ``prominence``: the band's spectral peak over its median power (Welch PSD); a ringing axis has one sharp
  peak, broadband noise has none.

* ``growth_per_s``: the growth rate of the band-passed envelope; a ring that is still small but grows is an
  unstable loop.

Decision: oscillating if ``band_rms >= threshold`` and ``prominence >= min_prominence``; *unstable* (reported
separately) if the envelope grows faster than ``min_growth`` 1/s above a ``floor``. The threshold is
learnt with :meth:`OscillationDetector.fit` from labelled runs (the geometric mean of the quietest oscillating
and the loudest stable run, on a log scale) or taken as :data:`DEFAULT_THRESHOLD_NM`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import ConfigError

FloatArray = NDArray[np.float64]

DEFAULT_BAND_HZ = (2.0, 40.0)
"""Pass band of the oscillation features, Hz."""
DEFAULT_THRESHOLD_NM = 0.02
"""Default band-RMS threshold, Nm: 1 % of the axis' 2.33 Nm limit. The simulated runs of
``experiment control-params`` lie two orders of magnitude either side (stable: ~1e-4 Nm, ringing: ~0.5 Nm)."""
DEFAULT_MIN_PROMINENCE = 5.0
"""Smallest spectral peak-over-median ratio that counts as a distinct oscillation."""


@dataclass(frozen=True)
class OscillationFeatures:
    """Features of one signal (see the module docstring)."""

    band_rms: float
    """RMS of the band-passed signal, in the signal's unit."""
    dominant_hz: float
    """Frequency of the largest spectral peak inside the band, Hz."""
    prominence: float
    """Peak power over median power inside the band."""
    growth_per_s: float
    """Growth rate of the band-passed signal's envelope, 1/s (> 0: the oscillation grows)."""


def _check_signal(signal: ArrayLike, period: float) -> FloatArray:
    x = np.asarray(signal, dtype=float)
    if x.ndim != 1 or x.size < 16:
        raise ConfigError(f"an oscillation signal is a 1-D trace of at least 16 samples, got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ConfigError("the signal holds NaN or inf")
    if not (math.isfinite(period) and period > 0.0):
        raise ConfigError(f"sample period must be > 0 s, got {period!r}")
    return x


def features(signal: ArrayLike, period: float, band: tuple[float, float] = DEFAULT_BAND_HZ) -> OscillationFeatures:
    """Band RMS, dominant frequency and spectral prominence of ``signal`` sampled every ``period`` s."""
    from scipy import signal as sps

    x = _check_signal(signal, period)
    fs = 1.0 / period
    low, high = band
    high = min(high, 0.45 * fs)
    if not 0.0 < low < high:
        raise ConfigError(f"band {band} Hz does not fit a {fs:.0f} Hz sampled signal")
    x = sps.detrend(x)
    sos = sps.butter(4, [low, high], btype="bandpass", fs=fs, output="sos")
    padlen = min(x.size - 1, 3 * (2 * len(sos) + 1))
    filtered = sps.sosfiltfilt(sos, x, padlen=padlen)
    band_rms = float(np.sqrt(np.mean(filtered**2)))
    nper = min(x.size, max(16, round(2.0 * fs / low)))
    freqs, power = sps.welch(x, fs=fs, nperseg=nper)
    inside = (freqs >= low) & (freqs <= high)
    growth = _growth_rate(filtered, period)
    if not inside.any():
        return OscillationFeatures(band_rms, math.nan, 0.0, growth)
    p, f = power[inside], freqs[inside]
    if not p.max() > 0.0:
        # A silent signal has no dominant frequency (argmax would report the band's lower edge).
        return OscillationFeatures(band_rms, math.nan, 0.0, growth)
    k = int(np.argmax(p))
    median = float(np.median(p))
    prominence = float(p[k] / median) if median > 0.0 else math.inf
    return OscillationFeatures(band_rms, float(f[k]), prominence, growth)


def _growth_rate(filtered: FloatArray, period: float, chunks: int = 4) -> float:
    """Slope of log(RMS) over ``chunks`` equal parts of the signal, 1/s (0 for a silent signal)."""
    parts = np.array_split(filtered, chunks)
    rms = np.array([math.sqrt(float(np.mean(p**2))) for p in parts])
    if (rms <= 0.0).any():
        return 0.0
    centres = np.array([(i + 0.5) * filtered.size / chunks * period for i in range(chunks)])
    return float(np.polyfit(centres, np.log(rms), 1)[0])


@dataclass(frozen=True)
class OscillationDetector:
    """Decides from a torque trace alone whether an axis oscillates."""

    threshold: float = DEFAULT_THRESHOLD_NM
    """Band-RMS threshold, Nm."""
    min_prominence: float = DEFAULT_MIN_PROMINENCE
    band: tuple[float, float] = DEFAULT_BAND_HZ
    min_growth: float = 0.5
    """Envelope growth rate above which a ring counts as unstable, 1/s."""
    floor: float = 1e-6
    """Band RMS below which growth is not judged (numerical noise), Nm."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.threshold) and self.threshold > 0.0):
            raise ConfigError(f"threshold must be > 0 Nm, got {self.threshold!r}")

    def features(self, torque: ArrayLike, period: float) -> OscillationFeatures:
        return features(torque, period, self.band)

    def is_oscillating(self, torque: ArrayLike, period: float) -> bool:
        """True if the band RMS reaches the threshold and the spectrum has a distinct peak."""
        f = self.features(torque, period)
        return f.band_rms >= self.threshold and f.prominence >= self.min_prominence

    def is_unstable(self, torque: ArrayLike, period: float) -> bool:
        """True if a distinct ring (above ``floor``) grows faster than ``min_growth``."""
        f = self.features(torque, period)
        return f.band_rms >= self.floor and f.growth_per_s >= self.min_growth and f.prominence >= self.min_prominence

    @classmethod
    def fit(
        cls,
        stable: Sequence[ArrayLike],
        oscillating: Sequence[ArrayLike],
        period: float,
        *,
        band: tuple[float, float] = DEFAULT_BAND_HZ,
        min_prominence: float = DEFAULT_MIN_PROMINENCE,
    ) -> OscillationDetector:
        """Learn the threshold from labelled torque traces: the log-midpoint between the two classes.

        Raises if the classes overlap (no threshold separates them).
        """
        if not stable or not oscillating:
            raise ConfigError("fit needs at least one stable and one oscillating trace")
        quiet = max(features(t, period, band).band_rms for t in stable)
        loud = min(features(t, period, band).band_rms for t in oscillating)
        if not loud > quiet:
            raise ConfigError(
                f"the classes overlap: loudest stable run {quiet:.3g} Nm >= quietest oscillating run {loud:.3g} Nm"
            )
        return cls(threshold=math.sqrt(max(quiet, 1e-12) * loud), min_prominence=min_prominence, band=band)
