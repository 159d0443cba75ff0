"""Gear-ratio calibration: the readings (CSV, IMU, typed), the fit of platform tilt against mover rotation as the
paper did, and the study's typed results (:class:`GearCalibration`, made by
:mod:`magbot6d.experiments.gear_experiment`).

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

The tilt itself comes from a :class:`~magbot6d.cell.capabilities.TiltSensor`: the simulation backend's simulated
IMU, the PLC's IMU symbol on a machine (both averaged over :data:`IMU_SAMPLES` fresh samples per reading,
:func:`average_tilt`), or an operator who reads the IMU and types it in (:class:`OperatorTilt`, which adds the
capability to any backend).
"""

from __future__ import annotations

import csv
import math
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, TextIO, runtime_checkable

import numpy as np
from numpy.typing import NDArray
from scipy import stats

from magbot6d.cell.backend import BackendWrapper
from magbot6d.cell.capabilities import TiltReading, TiltSensor
from magbot6d.csv_table import read_csv_table
from magbot6d.errors import ConfigError
from magbot6d.files import atomic_write_text_stream

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell.backend import Backend

FloatArray = NDArray[np.float64]

REQUIRED_COLUMNS = ("axis", "mover_deg", "tilt_deg")
AXES = ("alpha", "beta")

IMU_SAMPLES = 50
"""Fresh IMU samples averaged per reading (50 ms at a 1 ms PLC cycle)."""
IMU_STALE_S = 0.5
"""An IMU whose sample counter does not advance for this long is refused as stale, s."""
PROMPT_ATTEMPTS = 3
"""Tries per typed reading before the prompt gives up on unreadable input."""
TILT_LIMIT_DEG = 90.0
"""|typed tilt| above this is refused (the mechanism tilts 14 deg; 90+ is a typo or another unit)."""
NOBODY_TO_TYPE = (
    "no tilt reading (end of input): --imu prompt needs a person at the machine who reads the IMU and types "
    "'alpha beta' in degrees after each step; run it in a terminal, or read the PLC's IMU with --imu plc"
)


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
    if np.ptp(y) == 0.0:
        raise ConfigError(
            f"{axis}: the tilt reads {y[0]:g} deg at every mover rotation, so no gear ratio follows (it would be 0, "
            "its R² undefined); check that the IMU is on the platform and that this mover turns the gear"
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
    table = read_csv_table(path, "calibration file")
    path, header = table.path, table.header
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise ConfigError(
            f"{path}: missing column(s) {', '.join(missing)}; the header must hold {', '.join(REQUIRED_COLUMNS)}"
            f" (found {', '.join(header) or 'no header'})"
        )
    readings: dict[str, tuple[list[float], list[float]]] = {}
    for line, cells in zip(table.lines, table.rows, strict=True):
        row = dict(zip(header, cells, strict=True))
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

    def write(handle: TextIO) -> None:
        writer = csv.writer(handle)
        writer.writerow(REQUIRED_COLUMNS)
        for axis, mover, tilt in rows:
            writer.writerow([axis, f"{mover:.6f}", f"{tilt:.6f}"])

    return atomic_write_text_stream(path, write)


def fit_calibration_file(path: Path) -> dict[str, GearFit]:
    """Fit every axis present in a calibration CSV."""
    return {axis: fit_gear_ratio(xs, ys, axis) for axis, (xs, ys) in read_calibration_csv(path).items()}


def fit_readings(readings: Sequence[tuple[str, float, float]]) -> dict[str, GearFit]:
    """The :func:`fit_gear_ratio` line of each axis (alpha, beta) through (axis, mover_deg, tilt_deg) readings."""
    fits: dict[str, GearFit] = {}
    for axis in AXES:
        xs = [m for a, m, _ in readings if a == axis]
        ys = [t for a, _, t in readings if a == axis]
        fits[axis] = fit_gear_ratio(xs, ys, axis)
    return fits


# ---------------------------------------------------------------------------------------------- tilt readings
def average_tilt(
    sensor: TiltSensor, samples: int = IMU_SAMPLES, stale_s: float = IMU_STALE_S
) -> tuple[FloatArray, FloatArray, int]:
    """Mean and standard deviation (rad, (2,) each) of ``samples`` fresh tilt samples of ``sensor``, and how many.

    A sample is fresh when its counter differs from the previous one's (the first read only gives the counter
    to compare with). Raises BackendError if the counter stands still for ``stale_s`` (the IMU or its PLC task
    is not updating). ``samples == 1`` takes one reading as it comes (a person typing it in).
    """
    from magbot6d.errors import BackendError

    if samples < 1:
        raise ConfigError(f"average at least one IMU sample, got {samples}")
    if samples == 1:
        return np.asarray(sensor.read_tilt().tilt, dtype=float).reshape(2), np.zeros(2), 1
    last = sensor.read_tilt()
    tilts: list[FloatArray] = []
    fresh_at = time.monotonic()
    while len(tilts) < samples:
        time.sleep(0.0005)
        reading = sensor.read_tilt()
        now = time.monotonic()
        if reading.samples != last.samples:
            tilts.append(np.asarray(reading.tilt, dtype=float).reshape(2))
            last = reading
            fresh_at = now
        elif now - fresh_at > stale_s:
            raise BackendError(
                f"the IMU is stale: its sample counter stayed at {reading.samples} for {stale_s:g} s; check that the "
                "IMU task runs and copies fresh readings into the PLC's IMU symbol (docs/hardware.md, the [ads.symbols]"
                " imu symbol), or type the readings in (--imu prompt)"
            )
    arr = np.array(tilts)
    return arr.mean(axis=0), arr.std(axis=0), len(tilts)


def parse_tilt(text: str) -> tuple[float, float]:
    """``"alpha beta"`` (deg; blanks or a comma between) as two floats; ConfigError saying what is wrong."""
    parts = text.replace(",", " ").split()
    if len(parts) != 2:
        raise ConfigError(f"type two numbers, platform alpha and beta in degrees (e.g. '-1.25 0.10'), got {text!r}")
    try:
        alpha, beta = float(parts[0]), float(parts[1])
    except ValueError:
        raise ConfigError(f"{text!r} is not two numbers; type platform alpha and beta in degrees") from None
    for name, value in (("alpha", alpha), ("beta", beta)):
        if not (math.isfinite(value) and abs(value) <= TILT_LIMIT_DEG):
            raise ConfigError(
                f"{name} {value!r} deg is not a tilt reading (finite, within +-{TILT_LIMIT_DEG:g} deg); type degrees"
            )
    return alpha, beta


@runtime_checkable
class StepAware(Protocol):
    """A tilt sensor that is told which step it reads (so a person can be asked about the right one)."""

    def announce_step(self, axis: str, mover_deg: float) -> None:
        """The next reading is of ``axis`` with its mover turned to ``mover_deg`` (set angle, deg)."""
        ...


class OperatorTilt(BackendWrapper):
    """``backend`` plus a :class:`~magbot6d.cell.capabilities.TiltSensor` that is a person: after each step the
    operator reads the IMU and types "alpha beta" in degrees (``--imu prompt``).

    Every other attribute is the wrapped backend's (it drives the machine). Unreadable input is explained on
    ``writer`` (default stderr) and asked again, ``attempts`` times in all, then ConfigError; the end of ``reader``
    (default stdin) is a ConfigError at once (:data:`NOBODY_TO_TYPE`).
    """

    def __init__(
        self,
        backend: Backend,
        reader: TextIO | None = None,
        writer: TextIO | None = None,
        attempts: int = PROMPT_ATTEMPTS,
    ) -> None:
        super().__init__(backend)
        self._reader = reader
        self._writer = writer
        self._attempts = int(attempts)
        self._step: tuple[str, float] = ("alpha", 0.0)
        self._count = 0

    # the person (the Backend protocol is the wrapped backend's: BackendWrapper)
    def announce_step(self, axis: str, mover_deg: float) -> None:
        self._step = (axis, float(mover_deg))

    def read_tilt(self) -> TiltReading:
        src = sys.stdin if self._reader is None else self._reader
        dst = sys.stderr if self._writer is None else self._writer
        axis, mover_deg = self._step
        mover = 1 if axis == "alpha" else 2
        question = (
            f"mover {mover} turned to {mover_deg:+.1f} deg ({axis}): type the IMU's platform alpha and beta in "
            "degrees, e.g. '-1.25 0.10', then Enter: "
        )
        problem = ""
        for _ in range(self._attempts):
            dst.write(question)
            dst.flush()
            line = src.readline()
            if not line:  # the end of the input: no one is there to answer
                dst.write("\n")
                raise ConfigError(NOBODY_TO_TYPE)
            try:
                alpha, beta = parse_tilt(line.strip())
            except ConfigError as exc:
                problem = str(exc)
                dst.write(f"not used: {problem}\n")
                continue
            self._count += 1
            return TiltReading(time.monotonic(), np.radians([alpha, beta]), self._count)
        raise ConfigError(
            f"no usable tilt reading for mover {mover} at {mover_deg:+.1f} deg after {self._attempts} tries: {problem}"
        )


# ---------------------------------------------------------------------------------------------- results
@dataclass(frozen=True)
class GearStep:
    """One reading: the set and measured rotation of the turned mover and the tilt read, deg."""

    axis: str
    set_deg: float
    mover_deg: float
    """Measured yaw of the turned mover relative to its level pose (mean over the dwell's second half)."""
    alpha_deg: float
    beta_deg: float
    true_alpha_deg: float | None = None
    """The platform's true alpha at the reading (a simulation), else None."""
    true_beta_deg: float | None = None

    @property
    def tilt_deg(self) -> float:
        """The tilt of this step's axis as read."""
        return self.alpha_deg if self.axis == "alpha" else self.beta_deg

    @property
    def true_tilt_deg(self) -> float | None:
        return self.true_alpha_deg if self.axis == "alpha" else self.true_beta_deg


def fit_metrics(fit: GearFit) -> dict[str, object]:
    """What the study reports of one fit (ratio, CI, R², intercept, readings)."""
    return {
        "fit": fit.ratio,
        "ci95": list(fit.ratio_ci95),
        "r_squared": fit.r_squared,
        "intercept_deg": fit.intercept_deg,
        "residual_std_deg": fit.residual_std_deg,
        "sign_flipped": fit.sign_flipped,
        "samples": fit.samples,
    }


@dataclass(frozen=True)
class RatioResult:
    """The fitted ratio of one axis against the plant file's (and, in a simulation, the true one)."""

    fit: GearFit
    plant: float
    """The plant file's ratio."""
    true: float | None = None
    """The simulated transmission's ratio (the plant's), where the backend is a simulation; else None."""
    true_tilt_fit: GearFit | None = None
    """The same fit through the platform's *true* tilt (no IMU noise or offset), where known."""

    @staticmethod
    def _percent(fit: GearFit, reference: float) -> float:
        return 100.0 * (fit.ratio - reference) / reference

    @staticmethod
    def _inside(fit: GearFit, reference: float) -> bool:
        return bool(fit.ratio_ci95[0] <= reference <= fit.ratio_ci95[1])

    def to_json(self) -> dict[str, object]:
        out = {
            **fit_metrics(self.fit),
            "plant": self.plant,
            "difference_percent": self._percent(self.fit, self.plant),
            "plant_in_ci95": self._inside(self.fit, self.plant),
        }
        if self.true is not None:
            out |= {
                "true": self.true,
                "error_percent": self._percent(self.fit, self.true),
                "true_in_ci95": self._inside(self.fit, self.true),
            }
        if self.true_tilt_fit is not None:
            out["true_tilt_fit"] = fit_metrics(self.true_tilt_fit)
        return out


@dataclass(frozen=True)
class GearSetup:
    """How the study ran (SI inside; the JSON view in mm and deg)."""

    span_deg: float
    step_deg: float
    approach_deg: float
    dwell_s: float
    imu_samples: int | None
    spot: tuple[float, ...]
    start: tuple[float, ...]
    turn_yaw_speed_deg_s: float
    quick: bool
    readings_csv: str
    seed: int | None = None
    hardware_like: bool = False
    imu_noise_deg: float | None = None
    """The simulated IMU's noise per reading (None on a machine)."""
    imu_offset_deg: tuple[float, float] | None = None
    """The simulated IMU's mounting offsets (None on a machine)."""

    def to_json(self) -> dict[str, object]:
        def mm_deg(pose: tuple[float, ...]) -> list[float]:
            return [v * 1e3 for v in pose[:3]] + [math.degrees(v) for v in pose[3:]]

        return {
            "span_deg": self.span_deg,
            "step_deg": self.step_deg,
            "approach_deg": self.approach_deg,
            "dwell_s": self.dwell_s,
            "imu_samples": self.imu_samples,
            "spot_mm_deg": mm_deg(self.spot),
            "start_mm_deg": mm_deg(self.start),
            "turn_yaw_speed_deg_s": self.turn_yaw_speed_deg_s,
            "quick": self.quick,
            "readings_csv": self.readings_csv,
            "seed": self.seed,
            "hardware_like": self.hardware_like,
            "imu_noise_deg": self.imu_noise_deg,
            "imu_offset_deg": None if self.imu_offset_deg is None else list(self.imu_offset_deg),
        }


MOVER_SOURCE_NOTE = (
    "mover rotation from the movers' measured yaw (the XPlanar's feedback; mean over the dwell's second half) "
    "relative to the level pose at the tilt spot"
)


@dataclass(frozen=True)
class GearCalibration:
    """The study's result (``metrics.json`` is :meth:`to_json`)."""

    s_a: RatioResult
    s_b: RatioResult
    backend: str
    imu: str
    """Where the tilt came from: ``sim`` (the simulated IMU), ``plc``, ``prompt`` or ``custom``."""
    steps: tuple[GearStep, ...]
    readings_csv: Path
    returned_to_start: bool
    setup: GearSetup
    plant: str
    plant_path: str | None = None
    runtime_s: float = math.nan

    @property
    def readings(self) -> list[tuple[str, float, float]]:
        """(axis, measured mover_deg, tilt_deg) per step: what the fit and ``gear_readings.csv`` hold."""
        return [(s.axis, s.mover_deg, s.tilt_deg) for s in self.steps]

    @property
    def store_command(self) -> str:
        plant_arg = self.plant_path if self.plant_path is not None else "PLANT.toml"
        return f"magbot6d calibrate gear-ratio {self.readings_csv} --plant {plant_arg} --write"

    def to_json(self) -> dict[str, object]:
        return {
            "s_a": self.s_a.to_json(),
            "s_b": self.s_b.to_json(),
            "backend": self.backend,
            "imu": self.imu,
            "steps": [
                {k: v for k, v in vars(s).items() if v is not None or not k.startswith("true")} for s in self.steps
            ],
            "readings_csv": str(self.readings_csv),
            "mover_source": "measured",
            "mover_source_note": MOVER_SOURCE_NOTE,
            "store": {
                "command": self.store_command,
                "note": "writes s_a, s_b into the plant TOML's [platform] table (config.update_gear_ratios, "
                "comments kept); the next runs' IK and guard use them",
            },
            "returned_to_start": self.returned_to_start,
            "setup": self.setup.to_json(),
            "plant": self.plant,
            "runtime_s": self.runtime_s,
        }
