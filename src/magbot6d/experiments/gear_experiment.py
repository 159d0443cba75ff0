"""``experiment gear-calibration``: the paper's IMU calibration of s_a, s_b, done in the simulation.

Paper: an IMU at the platform centre; each mover turned on its own in 10 deg steps over 0-130 deg; a line
through (mover rotation, tilt) per axis. Here the platform stands at a full-rotation spot
(:func:`~magbot6d.motion.motions.tilt_spot`, where both movers sit on tile centres), one mover is turned while
the other and the platform's x, y, z, gamma are held, and the platform's tilt is read with an IMU-like noise
(a mounting offset plus white noise per reading). The 130 deg span is centred on the platform's heading
(-65 .. +65 deg): from 0 to +130 deg beta would need 17 deg of tilt, past the mechanism's 14 deg. The
readings go through :mod:`magbot6d.experiments.gear_calibration` (the same fit as ``calibrate gear-ratio``),
and the fitted ratios are compared with the plant's (the simulated transmission's) s_a and s_b.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from magbot6d.errors import ConfigError
from magbot6d.experiments.gear_calibration import GearFit, fit_gear_ratio, write_calibration_csv
from magbot6d.geometry import LAB_PLANT, Plant

SPAN_DEG = 130.0
"""Mover rotation span, deg (paper: 0-130 deg)."""
STEP_DEG = 10.0
"""Rotation step, deg (paper: 10 deg)."""
IMU_NOISE_DEG = 0.05
"""Standard deviation of one IMU tilt reading, deg (assumed: a MEMS IMU averaged over a short window)."""
APPROACH_DEG = 20.0
"""Pre-travel before the first reading, deg: the mover reaches the sweep's start from below, so any play in
the transmission is taken up in the sweep's direction (without it, the first readings after the reversal
cross the dead-band and bias the slope; see docs/experiments.md)."""
IMU_OFFSET_DEG = (0.12, -0.08)
"""Mounting offsets of the IMU's alpha and beta readings, deg (assumed)."""


def _ramp(sim: Any, start: Sequence[Sequence[float]], end: Sequence[Sequence[float]], seconds: float) -> None:
    steps = max(1, round(seconds / sim.timestep))
    a = np.array(start, dtype=float)
    b = np.array(end, dtype=float)
    for k in range(1, steps + 1):
        s = k / steps
        s = s * s * (3.0 - 2.0 * s)  # smoothstep: no jumps in the setpoint
        p = a + (b - a) * s
        sim.set_mover_targets(0, p[0], p[1])
        sim.step()


def sweep_offsets(
    plant: Plant = LAB_PLANT,
    span_deg: float = SPAN_DEG,
    step_deg: float = STEP_DEG,
    approach_deg: float = APPROACH_DEG,
) -> np.ndarray:
    """Mover rotations of the readings, deg, centred on the heading (-span/2 .. +span/2 in ``step_deg``).

    Raises ConfigError for a step outside (0, span], a negative approach, or a span that (with the approach
    below its start) would tilt the platform past its alpha or beta limit.
    """
    if not (math.isfinite(span_deg) and math.isfinite(step_deg) and 0.0 < step_deg <= span_deg):
        raise ConfigError(f"step {step_deg} deg must be in (0, span {span_deg} deg]")
    if not (math.isfinite(approach_deg) and approach_deg >= 0.0):
        raise ConfigError(f"the approach must be >= 0 deg, got {approach_deg!r}")
    g = plant.platform
    for axis, limit, ratio in (("alpha", g.alpha_max, g.gear_ratio_alpha), ("beta", g.beta_max, g.gear_ratio_beta)):
        if (0.5 * math.radians(span_deg) + math.radians(approach_deg)) * ratio > limit + 1e-9:
            raise ConfigError(
                f"a {span_deg:g} deg span tilts {axis} by "
                f"{math.degrees((0.5 * math.radians(span_deg) + math.radians(approach_deg)) * ratio):.1f} deg "
                f"(with the {approach_deg:g} deg approach), "
                f"past the {math.degrees(limit):.1f} deg limit; use a smaller --span"
            )
    return np.arange(-0.5 * span_deg, 0.5 * span_deg + 1e-9, step_deg)


def fit_readings(readings: Sequence[tuple[str, float, float]]) -> dict[str, GearFit]:
    """The :func:`fit_gear_ratio` line of each axis (alpha, beta) through (axis, mover_deg, tilt_deg) readings."""
    fits: dict[str, GearFit] = {}
    for axis in ("alpha", "beta"):
        xs = [m for a, m, _ in readings if a == axis]
        ys = [t for a, _, t in readings if a == axis]
        fits[axis] = fit_gear_ratio(xs, ys, axis)
    return fits


def fit_metrics(fit: GearFit) -> dict[str, Any]:
    """What every gear study reports of one fit (ratio, CI, R², intercept, readings)."""
    return {
        "fit": fit.ratio,
        "ci95": list(fit.ratio_ci95),
        "r_squared": fit.r_squared,
        "intercept_deg": fit.intercept_deg,
        "residual_std_deg": fit.residual_std_deg,
        "sign_flipped": fit.sign_flipped,
        "samples": fit.samples,
    }


def collect_readings(
    plant: Plant = LAB_PLANT,
    *,
    seed: int = 0,
    span_deg: float = SPAN_DEG,
    step_deg: float = STEP_DEG,
    imu_noise_deg: float = IMU_NOISE_DEG,
    move_s: float = 0.4,
    hold_s: float = 0.4,
    hardware_like: bool = False,
    approach_deg: float = APPROACH_DEG,
    progress: Any = None,
) -> list[tuple[str, float, float]]:
    """(axis, mover_deg, tilt_deg) readings, mover 1 turned for alpha, mover 2 for beta."""
    from magbot6d.experiments.hardware_like import IDENTIFIED, hardware_like_simulation
    from magbot6d.motion.motions import tilt_spot
    from magbot6d.sim import Simulation

    offsets = sweep_offsets(plant, span_deg, step_deg, approach_deg)
    rng = np.random.default_rng(seed)
    x, y, z, gamma = tilt_spot(plant)
    pose = (x, y, z, 0.0, 0.0, gamma)
    if hardware_like:
        sim = hardware_like_simulation(IDENTIFIED, plant, param_set=1, seed=seed)
    else:
        sim = Simulation(plant, param_set=1, seed=seed)
    sim.reset(pose)
    sim.set_platform_target(pose)
    home = tuple(tuple(float(v) for v in row) for row in np.asarray(sim.get_state().setpoints)[0])
    readings: list[tuple[str, float, float]] = []
    total = 2 * len(offsets)
    done = 0
    for axis, mover, offset_deg in (("alpha", 0, IMU_OFFSET_DEG[0]), ("beta", 1, IMU_OFFSET_DEG[1])):
        current: Sequence[Sequence[float]] = home
        if approach_deg > 0.0:
            before = [list(home[0]), list(home[1])]
            before[mover][2] = home[mover][2] + math.radians(float(offsets[0]) - approach_deg)
            _ramp(sim, current, before, 2.0 * move_s)
            current = before
        for theta in offsets:
            target = [list(home[0]), list(home[1])]
            target[mover][2] = home[mover][2] + math.radians(float(theta))
            goal = (tuple(target[0]), tuple(target[1]))
            _ramp(sim, current, goal, move_s)
            current = goal
            n = max(1, round(hold_s / sim.timestep))
            tilt = []
            for k in range(n):
                sim.step()
                if k >= n // 2:
                    p = sim.platform_pose()
                    tilt.append(p.alpha if axis == "alpha" else p.beta)
            reading = math.degrees(float(np.mean(tilt))) + offset_deg + float(rng.normal(0.0, imu_noise_deg))
            readings.append((axis, float(theta), reading))
            done += 1
            if progress is not None:
                progress(done, total)
        _ramp(sim, current, home, move_s)
    return readings


def run_gear_calibration(
    out_dir: Path,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    hardware_like: bool = False,
    approach_deg: float = APPROACH_DEG,
    progress: bool = True,
) -> dict[str, Any]:
    """Collect readings, fit, write ``gear_readings.csv``, ``gear_fit.png``, ``report.md``, ``metrics.json``."""
    from magbot6d.experiments.runner import ProgressBars, write_json

    started = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    bars = ProgressBars(enabled=progress)
    task = bars.add("turning movers (IMU readings)", 1)
    with bars:
        readings = collect_readings(
            plant,
            seed=seed,
            hardware_like=hardware_like,
            approach_deg=approach_deg,
            progress=lambda d, t: bars.update(task, d, t),
        )
    csv_path = write_calibration_csv(out_dir / "gear_readings.csv", readings)
    fits = fit_readings(readings)
    true = {"alpha": plant.platform.gear_ratio_alpha, "beta": plant.platform.gear_ratio_beta}
    metrics: dict[str, Any] = {}
    for key, axis in (("s_a", "alpha"), ("s_b", "beta")):
        fit = fits[axis]
        metrics[key] = {
            **fit_metrics(fit),
            "true": true[axis],
            "error_percent": 100.0 * (fit.ratio - true[axis]) / true[axis],
            "true_in_ci95": fit.ratio_ci95[0] <= true[axis] <= fit.ratio_ci95[1],
        }
    metrics["setup"] = {
        "span_deg": SPAN_DEG,
        "step_deg": STEP_DEG,
        "imu_noise_deg": IMU_NOISE_DEG,
        "imu_offset_deg": list(IMU_OFFSET_DEG),
        "hardware_like": hardware_like,
        "approach_deg": approach_deg,
        "seed": seed,
        "readings_csv": csv_path.name,
    }
    metrics["plant"] = plant.name
    _plot(out_dir / "gear_fit.png", readings, fits)
    _report(out_dir, metrics)
    metrics["runtime_s"] = time.perf_counter() - started
    write_json(out_dir / "metrics.json", metrics)
    return metrics


def plot_fit(path: Path, readings: list[tuple[str, float, float]], fits: dict[str, GearFit]) -> Path:
    """Readings and fitted lines per axis, PNG."""
    return _plot(path, readings, fits)


def _plot(path: Path, readings: list[tuple[str, float, float]], fits: dict[str, GearFit]) -> Path:
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(9.0, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, len(fits), squeeze=False)[0]
    for ax, (axis, fit) in zip(axes, fits.items(), strict=True):
        xs = np.array([m for a, m, _ in readings if a == axis])
        ys = np.array([t for a, _, t in readings if a == axis])
        ax.plot(xs, ys, "o", ms=4, label="readings")
        line = np.linspace(xs.min(), xs.max(), 2)
        ax.plot(line, fit.intercept_deg - fit.ratio * line, "-", label=f"fit: s = {fit.ratio:.4f}")
        ax.set_xlabel(f"mover {1 if axis == 'alpha' else 2} rotation [deg]")
        ax.set_ylabel(f"platform {axis} [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    fig.savefig(path, dpi=90)
    return path


def fit_table(metrics: dict[str, Any], reference: str, percent: str) -> list[list[str]]:
    """Report rows of s_a and s_b: ratio, fit, 95 % CI, ``metrics[key][reference]``, ``[percent]`` %, R², intercept."""
    rows = []
    for key in ("s_a", "s_b"):
        m = metrics[key]
        rows.append(
            [
                key,
                f"{m['fit']:.5f}",
                f"[{m['ci95'][0]:.5f}, {m['ci95'][1]:.5f}]",
                f"{m[reference]:.5f}",
                f"{m[percent]:+.2f} %",
                f"{m['r_squared']:.6f}",
                f"{m['intercept_deg']:.3f}",
            ]
        )
    return rows


def _report(out_dir: Path, metrics: dict[str, Any]) -> None:
    from magbot6d.report import markdown_table, write_markdown

    rows = fit_table(metrics, "true", "error_percent")
    s = metrics["setup"]
    write_markdown(
        out_dir / "report.md",
        "magbot6d experiment gear-calibration",
        [
            (
                "Setup",
                f"Each mover turned alone over {s['span_deg']:g} deg in {s['step_deg']:g} deg steps (centred on the "
                f"platform heading), platform tilt read by a simulated IMU (noise {s['imu_noise_deg']} deg, mounting "
                f"offsets {s['imu_offset_deg']} deg), start approached from {s['approach_deg']:g} deg below, line "
                "fitted as `calibrate gear-ratio` does. Hardware-like "
                f"profile: {'yes' if s['hardware_like'] else 'no'}. Readings: `{s['readings_csv']}`.",
            ),
            (
                "Fit",
                markdown_table(["ratio", "fit", "95 % CI", "true (plant)", "error", "R²", "intercept [deg]"], rows),
            ),
            ("Readings", "![gear fit](gear_fit.png)"),
        ],
    )
