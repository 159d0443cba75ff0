"""Gear-ratio calibration: fit platform tilt against mover rotation, as the paper did.

The paper placed an IMU at the platform centre, turned each mover on its own from 0 to 130 deg in 10 deg steps,
and fitted a line to the recorded tilt (paper Sec. VII). The slope is the gear ratio in platform degrees per
mover degree. With magbot6d's convention ``alpha_p = s_a * (gamma_p - gamma_m1)``, turning mover 1 by +theta
tilts the platform by -s_a * theta, so the measured slope is negative and ``s = -slope``; a positive slope means
the IMU's axis (or the mover numbering) is flipped, and the fit says so instead of silently taking abs().

CSV format (one row per reading; header required; extra columns ignored):

    axis,mover_deg,tilt_deg
    alpha,0,0.02
    alpha,10,-1.17
    ...
    beta,0,-0.01
    ...

``axis`` is ``alpha`` (mover 1 turned, platform alpha read) or ``beta`` (mover 2 turned, platform beta read);
``mover_deg`` is the mover's rotation relative to the platform's heading, deg; ``tilt_deg`` the IMU reading, deg.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from magbot6d.errors import ConfigError

REQUIRED_COLUMNS = ("axis", "mover_deg", "tilt_deg")
AXES = ("alpha", "beta")


@dataclass(frozen=True)
class GearFit:
    """Linear fit of platform tilt (deg) against mover rotation (deg) for one axis.

    Attributes:
        axis: ``alpha`` or ``beta``.
        ratio: the gear ratio s = -slope, platform deg per mover deg.
        ratio_ci95: (low, high) 95 % confidence interval of the ratio (Student t on the slope's standard error).
        intercept_deg: the fitted tilt at zero mover rotation (IMU mounting offset), deg.
        r_squared: coefficient of determination of the line.
        residual_std_deg: standard deviation of the residuals, deg.
        samples: number of readings used.
        sign_flipped: True if the slope came out positive (sensor axis or mover numbering reversed).
    """

    axis: str
    ratio: float
    ratio_ci95: tuple[float, float]
    intercept_deg: float
    r_squared: float
    residual_std_deg: float
    samples: int
    sign_flipped: bool

    def to_dict(self) -> dict[str, object]:
        """JSON-ready view."""
        out = asdict(self)
        out["ratio_ci95"] = list(self.ratio_ci95)
        return out


def fit_gear_ratio(mover_deg: Sequence[float], tilt_deg: Sequence[float], axis: str = "alpha") -> GearFit:
    """Least-squares line through (mover rotation, tilt) readings; see the module docstring for the sign."""
    x = np.asarray(mover_deg, dtype=float)
    y = np.asarray(tilt_deg, dtype=float)
    if axis not in AXES:
        raise ConfigError(f"axis must be one of {AXES}, got {axis!r}")
    if x.shape != y.shape or x.ndim != 1:
        raise ConfigError(f"{axis}: mover and tilt readings must be two equal-length lists, got {x.shape}, {y.shape}")
    if x.size < 3:
        raise ConfigError(f"{axis}: a fit with a confidence interval needs at least 3 readings, got {x.size}")
    if not (np.isfinite(x).all() and np.isfinite(y).all()):
        raise ConfigError(f"{axis}: readings hold NaN or inf")
    if np.ptp(x) == 0.0:
        raise ConfigError(
            f"{axis}: every reading has the same mover rotation; turn the mover in steps (e.g. 0-130 deg)"
        )
    result = stats.linregress(x, y)
    slope = float(result.slope)
    t_crit = float(stats.t.ppf(0.975, x.size - 2))
    half_width = t_crit * float(result.stderr)
    ratio = -slope
    residuals = y - (result.intercept + slope * x)
    return GearFit(
        axis=axis,
        ratio=ratio,
        ratio_ci95=(ratio - half_width, ratio + half_width),
        intercept_deg=float(result.intercept),
        r_squared=float(result.rvalue) ** 2,
        residual_std_deg=float(np.std(residuals, ddof=2)) if x.size > 2 else math.nan,
        samples=int(x.size),
        sign_flipped=slope > 0.0,
    )


def read_calibration_csv(path: Path) -> dict[str, tuple[list[float], list[float]]]:
    """Readings per axis from a calibration CSV (format in the module docstring); clear errors when malformed."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"{path}: no such calibration file")
    readings: dict[str, tuple[list[float], list[float]]] = {}
    with path.open(newline="") as handle:
        reader = csv.DictReader(handle)
        header = [name.strip() for name in (reader.fieldnames or [])]
        missing = [name for name in REQUIRED_COLUMNS if name not in header]
        if missing:
            raise ConfigError(
                f"{path}: missing column(s) {', '.join(missing)}; the header must hold {', '.join(REQUIRED_COLUMNS)}"
                f" (found {', '.join(header) or 'no header'})"
            )
        for line, raw in enumerate(reader, start=2):
            row = {(k or "").strip(): (v or "").strip() for k, v in raw.items()}
            if not any(row.values()):
                continue
            axis = row["axis"].lower()
            if axis not in AXES:
                raise ConfigError(f"{path}:{line}: axis {row['axis']!r} is not one of {', '.join(AXES)}")
            try:
                mover, tilt = float(row["mover_deg"]), float(row["tilt_deg"])
            except ValueError:
                raise ConfigError(
                    f"{path}:{line}: mover_deg and tilt_deg must be numbers in degrees, got "
                    f"{row['mover_deg']!r}, {row['tilt_deg']!r}"
                ) from None
            if not (math.isfinite(mover) and math.isfinite(tilt)):
                raise ConfigError(f"{path}:{line}: readings must be finite")
            xs, ys = readings.setdefault(axis, ([], []))
            xs.append(mover)
            ys.append(tilt)
    if not readings:
        raise ConfigError(f"{path}: no readings (the file has a header but no data rows)")
    return readings


def write_calibration_csv(path: Path, rows: Iterable[tuple[str, float, float]]) -> Path:
    """Write (axis, mover_deg, tilt_deg) rows in the format :func:`read_calibration_csv` reads."""
    path = Path(path)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(REQUIRED_COLUMNS)
        for axis, mover, tilt in rows:
            writer.writerow([axis, f"{mover:.6f}", f"{tilt:.6f}"])
    return path


def fit_calibration_file(path: Path) -> dict[str, GearFit]:
    """Fit every axis present in a calibration CSV."""
    return {axis: fit_gear_ratio(xs, ys, axis) for axis, (xs, ys) in read_calibration_csv(path).items()}
