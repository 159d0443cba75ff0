"""``experiment gear-calibration``: the paper's IMU calibration of s_a, s_b, one study on every backend.

Paper: an IMU at the platform centre; each mover turned on its own in 10 deg steps over 0-130 deg; a line
through (mover rotation, tilt) per axis. Here (the same code on ``--backend sim`` and ``--backend ads``):

* **protocol** (plans): the platform goes to the full-rotation spot (:func:`~magbot6d.motion.motions.tilt_spot`,
  both movers on tile centres) by a guarded transfer; mover 1 alone is turned over the span while mover 2 holds,
  then back to level; then mover 2 likewise. The 130 deg span is centred on the platform's heading (-65 .. +65
  deg: from 0 to +130 deg beta would need 17 deg of tilt, past the mechanism's 14 deg), approached from
  ``approach_deg`` below so any play is taken up in the sweep's direction. Every turn is a mover plan (the turn,
  then a dwell) run through the one execution loop (:func:`magbot6d.motion.run.run_plan`: guarded before it
  moves); at the end the platform returns to the pose it started from.
* **sensors**: the mover rotation of a reading is the turned mover's *measured* yaw (mean over the dwell's second
  half) relative to its level pose; the tilt comes from the backend's
  :class:`~magbot6d.cell.capabilities.TiltSensor` (the simulation's simulated IMU, the PLC's IMU symbol, or an
  operator typing it, :class:`~magbot6d.experiments.gear_calibration.OperatorTilt`), the mean of
  :data:`~magbot6d.experiments.gear_calibration.IMU_SAMPLES` fresh samples read with the machine at rest.
* **analysis**: the fit of ``calibrate gear-ratio`` (:mod:`magbot6d.experiments.gear_calibration`) per axis,
  compared with the plant file's ratios; where the backend knows the platform's true pose
  (:class:`~magbot6d.cell.capabilities.PlatformTruth`, a simulation) also with the simulated transmission's ratios
  (the plant's) and a fit through the true tilt (what the IMU's noise and offset cost).
* **results** (:class:`GearCalibration`, ``to_json()``) and one **report**.

If the sweep ends early (a stale or invalid IMU, the operator's input, Ctrl-C at a prompt, a plan refused before
it moved) the movers are turned back to level at the tilt spot before the error propagates, unless the backend
latched a fault or the error stopped a turn under way (:func:`may_drive_after`): then the machine is not driven
again. A failed levelling is attached to the original error as a note.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Protocol, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.cell.backend import Backend
from magbot6d.cell.capabilities import PlatformTruth, TiltSensor, require
from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.experiments.gear_calibration import (
    IMU_SAMPLES,
    MOVER_SOURCE_NOTE,
    GearCalibration,
    GearFit,
    GearSetup,
    GearStep,
    OperatorTilt,
    RatioResult,
    StepAware,
    average_tilt,
    fit_readings,
    write_calibration_csv,
)
from magbot6d.files import save_figure
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.backends.sim import SimBackend
    from magbot6d.cell.plan import Plan
    from magbot6d.cell.record import Record

FloatArray = NDArray[np.float64]

SPAN_DEG = 130.0
"""Mover rotation span, deg (paper: 0-130 deg)."""
STEP_DEG = 10.0
"""Rotation step, deg (paper: 10 deg)."""
QUICK_STEP_DEG = 26.0
"""``quick``: six readings per axis over the same span (a smoke test, not a calibration)."""
APPROACH_DEG = 20.0
"""Pre-travel before the first reading, deg: the mover reaches the sweep's start from below, so any play in
the transmission is taken up in the sweep's direction (without it, the first readings after the reversal
cross the dead-band and bias the slope; see docs/experiments.md)."""
DWELL_S = 0.5
"""Dwell after each turn before the tilt is read, s (the dwell's second half gives the measured mover yaw)."""
TURN_YAW_SPEED = math.radians(180.0)
"""Yaw rate limit of the turning mover, rad/s (half the lab mover's 360 deg/s: the tilt chain is driven)."""
TURN_YAW_ACCELERATION = math.radians(720.0)
"""Yaw acceleration limit of the turning mover, rad/s^2."""
LOOKAHEAD = 500
"""Setpoints kept queued ahead of the plant: 0.5 s at 1 ms (docs/hardware.md)."""
IMU_NOISE_DEG = 0.05
"""Simulated IMU: standard deviation of one *reading* (the mean of :data:`IMU_SAMPLES` samples), deg (assumed: a
MEMS IMU averaged over a short window); one sample's is ``IMU_NOISE_DEG * sqrt(IMU_SAMPLES)``."""
IMU_OFFSET_DEG = (0.12, -0.08)
"""Simulated IMU: mounting offsets of its alpha and beta readings, deg (assumed)."""
IMU_SOURCES = ("plc", "prompt")
"""``--imu`` on a machine: the PLC's IMU symbol, or a person typing the readings."""


class GearBackend(Backend, TiltSensor, Protocol):
    """What the study needs: a backend that is also a tilt sensor."""


# ---------------------------------------------------------------------------------------------- protocol
def sweep_offsets(
    plant: Plant = LAB_PLANT,
    span_deg: float = SPAN_DEG,
    step_deg: float = STEP_DEG,
    approach_deg: float = APPROACH_DEG,
) -> FloatArray:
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
        tilt = (0.5 * math.radians(span_deg) + math.radians(approach_deg)) * ratio
        if tilt > limit + 1e-9:
            raise ConfigError(
                f"a {span_deg:g} deg span tilts {axis} by {math.degrees(tilt):.1f} deg (with the {approach_deg:g} "
                f"deg approach), past the {math.degrees(limit):.1f} deg limit; use a smaller --span"
            )
    return np.arange(-0.5 * span_deg, 0.5 * span_deg + 1e-9, step_deg)


def turn_plan(name: str, start: FloatArray, end: FloatArray, dwell_s: float, plant: Plant, period: float) -> Plan:
    """Movers from ``start`` to ``end`` ((2, 3) x, y, gamma; the platform rides on them), then a dwell (phases
    ``turn`` and ``dwell``)."""
    from magbot6d.motion.docking import MoverPlan, Phase, as_plan, dwell, mover_move
    from magbot6d.motion.timing import MotionLimits

    spec = plant.mover
    limits = MotionLimits.from_plant(
        plant,
        yaw_velocity=min(TURN_YAW_SPEED, spec.yaw_velocity_max),
        yaw_acceleration=min(TURN_YAW_ACCELERATION, spec.yaw_acceleration_max),
    )
    plan = MoverPlan(name, period=period)
    plan.add(Phase("turn", mover_move(start, end, limits, period), True))
    if dwell_s > 0.0:
        plan.add(Phase("dwell", dwell(end, dwell_s, period), True))
    return as_plan(plan, plant)


def go_to(backend: Backend, pose: ArrayLike, plant: Plant, name: str) -> None:
    """The platform to ``pose`` by a guarded transfer from where it is commanded now (one cycle held there)."""
    from magbot6d.motion.run import run, with_approach
    from magbot6d.motion.trajectory import PlatformTrajectory

    period = backend.cycle_period
    trajectory = with_approach(PlatformTrajectory.dwell(pose, period, period, name), backend, plant)
    run(trajectory, backend, plant=plant, lookahead=LOOKAHEAD)


def may_drive_after(exc: BaseException, backend: object, turning: bool) -> bool:
    """Whether the study may drive ``backend`` again (to level the platform) after ``exc`` ended its sweep.

    Not when the backend has latched a fault (``faulted``: it writes nothing more), and not when ``exc`` stopped
    a turn under way (``turning``: a machine stop or Ctrl-C leaves the movers where they stopped; a person looks
    before the machine moves again). A plan refused before it moved (ConfigError, GuardViolation) does not count
    as a turn under way; errors between turns (a stale or invalid IMU, the operator's input, Ctrl-C at a prompt)
    leave the machine at rest and usable.
    """
    if getattr(backend, "faulted", None) is not None:
        return False
    return not turning or isinstance(exc, ConfigError | OutOfWorkspace)


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


# ---------------------------------------------------------------------------------------------- the study
def simulated_backend(plant: Plant = LAB_PLANT, *, seed: int = 0, hardware_like: bool = False) -> SimBackend:
    """The simulation backend the study runs on with ``--backend sim``: parameter set 1, reset at the tilt spot,
    the drives' own feed-forward only (as ``[ads] wrench_feedforward`` is off by default), its simulated IMU with
    :data:`IMU_OFFSET_DEG` and :data:`IMU_NOISE_DEG` per reading (seeded); ``hardware_like``: with the identified
    play of the hardware-like profile."""
    from magbot6d.backends.sim import SimBackend
    from magbot6d.motion.motions import tilt_spot

    x, y, z, gamma = tilt_spot(plant)
    if hardware_like:
        from magbot6d.experiments.hardware_like import IDENTIFIED, hardware_like_simulation

        simulation = hardware_like_simulation(IDENTIFIED, plant, param_set=1, seed=seed)
    else:
        from magbot6d.sim import Simulation

        simulation = Simulation(plant, param_set=1, seed=seed)
    simulation.reset((x, y, z, 0.0, 0.0, gamma))
    return SimBackend(
        simulation,
        wrench_feedforward=False,  # quasi-static: the drives' integrators hold the load, as with [ads]'s default
        imu_offset=(math.radians(IMU_OFFSET_DEG[0]), math.radians(IMU_OFFSET_DEG[1])),
        imu_noise=math.radians(IMU_NOISE_DEG) * math.sqrt(IMU_SAMPLES),
        imu_seed=seed,
    )


def run_gear_calibration(
    out_dir: Path,
    backend: Backend | None = None,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    hardware_like: bool = False,
    span_deg: float = SPAN_DEG,
    step_deg: float = STEP_DEG,
    approach_deg: float = APPROACH_DEG,
    dwell_s: float = DWELL_S,
    quick: bool = False,
    imu: str | None = None,
    imu_samples: int | None = None,
    progress: bool = True,
    backend_name: str | None = None,
    plant_path: str | None = None,
) -> GearCalibration:
    """The IMU gear calibration on ``backend``; writes ``gear_readings.csv``, ``gear_fit.png``, ``report.md``,
    ``metrics.json``.

    Args:
        backend: a backend with a :class:`~magbot6d.cell.capabilities.TiltSensor` (refused, naming it, before
            anything moves, otherwise); None: :func:`simulated_backend` of ``plant`` (``seed``,
            ``hardware_like``), closed at the end.
        imu: a label for where the tilt comes from (the report's and JSON's ``imu``); default ``prompt`` for an
            :class:`~magbot6d.experiments.gear_calibration.OperatorTilt`, ``sim`` for a simulation, ``plc`` for a
            PLC's IMU (a backend with ``read_imu``), else ``custom``.
        imu_samples: fresh samples averaged per reading; default 1 for a person, else
            :data:`~magbot6d.experiments.gear_calibration.IMU_SAMPLES`.
        quick: :data:`QUICK_STEP_DEG` steps.

    Raises ConfigError before anything moves for bad options, a span past the tilt limits, a backend without a
    tilt sensor, or a sensor that cannot be read (a PLC without an IMU symbol).
    """
    if quick:
        step_deg = QUICK_STEP_DEG
    offsets = sweep_offsets(plant, span_deg, step_deg, approach_deg)  # options checked before anything opens
    if not (math.isfinite(dwell_s) and dwell_s >= 0.0):
        raise ConfigError(f"the dwell must be >= 0 s, got {dwell_s!r}")
    if backend is None:
        owned = simulated_backend(plant, seed=seed, hardware_like=hardware_like)
        try:
            return run_gear_calibration(
                out_dir,
                owned,
                plant=plant,
                seed=seed,
                hardware_like=hardware_like,
                span_deg=span_deg,
                step_deg=step_deg,
                approach_deg=approach_deg,
                dwell_s=dwell_s,
                quick=quick,
                imu=imu,
                imu_samples=imu_samples,
                progress=progress,
                backend_name=backend_name or "sim",
                plant_path=plant_path,
            )
        finally:
            owned.close()
    started = time.perf_counter()
    require(backend, "the gear calibration", TiltSensor)  # refused, naming the capability, before anything moves
    backend = cast(GearBackend, backend)
    person = isinstance(backend, OperatorTilt)
    truth = isinstance(backend, PlatformTruth)
    source = imu or ("prompt" if person else "sim" if truth else "plc" if hasattr(backend, "read_imu") else "custom")
    samples = imu_samples if imu_samples is not None else (1 if person else IMU_SAMPLES)
    if not person:
        backend.read_tilt()  # no IMU symbol, a wrong layout or an invalid IMU: refused before anything moves
    from magbot6d.experiments.runner import ProgressBars, write_json
    from magbot6d.motion.motions import tilt_spot
    from magbot6d.motion.run import APPROACH_TOLERANCE, platform_pose_now

    start_pose = platform_pose_now(backend, plant)
    x, y, z, gamma = tilt_spot(plant)
    spot = (x, y, z, 0.0, 0.0, gamma)
    out_dir.mkdir(parents=True, exist_ok=True)
    bars = ProgressBars(enabled=progress and not person)  # live bars would garble the prompts
    task = bars.add(f"{backend_name or type(backend).__name__}: turning movers ({source} IMU)", 2 * len(offsets))
    with bars:
        steps = _sweep(
            backend, plant, spot, offsets, approach_deg, dwell_s, samples, truth, lambda n: bars.update(task, n)
        )
        go_to(backend, start_pose, plant, "start pose")
        returned = bool(np.allclose(platform_pose_now(backend, plant), start_pose, rtol=0.0, atol=APPROACH_TOLERANCE))

    csv_path = write_calibration_csv(out_dir / "gear_readings.csv", [(s.axis, s.mover_deg, s.tilt_deg) for s in steps])
    fits = fit_readings([(s.axis, s.mover_deg, s.tilt_deg) for s in steps])
    true_fits = fit_readings([(s.axis, s.mover_deg, s.true_tilt_deg or 0.0) for s in steps]) if truth else None
    g = plant.platform
    ratios = {
        axis: RatioResult(
            fits[axis],
            configured,
            configured if truth else None,
            None if true_fits is None else true_fits[axis],
        )
        for axis, configured in (("alpha", g.gear_ratio_alpha), ("beta", g.gear_ratio_beta))
    }
    setup = GearSetup(
        span_deg=span_deg,
        step_deg=step_deg,
        approach_deg=approach_deg,
        dwell_s=dwell_s,
        imu_samples=samples if not person else None,
        spot=tuple(float(v) for v in spot),
        start=tuple(float(v) for v in start_pose),
        turn_yaw_speed_deg_s=math.degrees(min(TURN_YAW_SPEED, plant.mover.yaw_velocity_max)),
        quick=quick,
        readings_csv=csv_path.name,
        seed=seed,
        hardware_like=hardware_like,
        imu_noise_deg=IMU_NOISE_DEG if source == "sim" else None,
        imu_offset_deg=IMU_OFFSET_DEG if source == "sim" else None,
    )
    result = GearCalibration(
        ratios["alpha"],
        ratios["beta"],
        backend_name or ("sim" if truth else "ads"),
        source,
        tuple(steps),
        csv_path,
        returned,
        setup,
        plant.name,
        plant_path,
    )
    plot_fit(out_dir / "gear_fit.png", result.readings, fits)
    write_report(out_dir, result)
    result = replace(result, runtime_s=time.perf_counter() - started)
    write_json(out_dir / "metrics.json", result.to_json())
    return result


def _sweep(
    backend: GearBackend,
    plant: Plant,
    spot: Sequence[float],
    offsets: FloatArray,
    approach_deg: float,
    dwell_s: float,
    samples: int,
    truth: bool,
    progress: Callable[[int], None],
) -> list[GearStep]:
    """The readings: to the tilt spot, each mover turned alone through ``offsets``, back to level."""
    from magbot6d.motion.run import run_plan

    period = backend.cycle_period
    go_to(backend, spot, plant, "tilt spot")
    state = backend.current_state()
    held = state.mover_setpoint if state.mover_setpoint is not None else state.mover_pose
    home = np.asarray(held, dtype=float)[:, [0, 1, 5]]
    current = home.copy()
    turning = False
    steps: list[GearStep] = []

    def go(name: str, target: FloatArray, dwell_time: float) -> Record:
        nonlocal current, turning
        plan = turn_plan(name, current, target, dwell_time, plant, period)
        turning = True
        record = run_plan(plan, backend, plant, lookahead=LOOKAHEAD)
        turning = False
        current = target
        return record

    try:
        for axis, mover in (("alpha", 0), ("beta", 1)):
            if approach_deg > 0.0:
                before = home.copy()
                before[mover, 2] += math.radians(float(offsets[0]) - approach_deg)
                go(f"{axis} approach", before, 0.0)
            for theta in offsets:
                target = home.copy()
                target[mover, 2] += math.radians(float(theta))
                record = go(f"{axis} {theta:+.1f} deg", target, dwell_s)
                rows = record.plan.phase("dwell") if dwell_s > 0.0 else slice(len(record) - 1, len(record))
                tail = record.actual_position[rows][:, mover, 5]
                tail = tail[len(tail) // 2 :]
                mover_deg = math.degrees(_wrap(float(np.mean(tail)) - float(home[mover, 2])))
                if isinstance(backend, StepAware):
                    backend.announce_step(axis, float(theta))
                tilt = average_tilt(backend, samples)[0]
                true_tilt = (
                    np.degrees(backend.platform_truth()[3:5]) if truth and isinstance(backend, PlatformTruth) else None
                )
                steps.append(
                    GearStep(
                        axis,
                        float(theta),
                        mover_deg,
                        math.degrees(float(tilt[0])),
                        math.degrees(float(tilt[1])),
                        None if true_tilt is None else float(true_tilt[0]),
                        None if true_tilt is None else float(true_tilt[1]),
                    )
                )
                progress(len(steps))
            go(f"{axis} level", home, 0.0)
    except BaseException as exc:
        # The operator, the IMU or a plan gave up mid-sweep (ConfigError, BackendError, Ctrl-C at a prompt):
        # level the platform where the machine may still be driven, then report the original error.
        if not np.allclose(current, home) and may_drive_after(exc, backend, turning):
            try:
                go("level", home, 0.0)
            except BaseException as failed:
                exc.add_note(
                    f"the movers were not turned back to level ({type(failed).__name__}: {failed}): the platform "
                    "may be left tilted at the tilt spot; look at the machine before moving it"
                )
        raise
    return steps


# ---------------------------------------------------------------------------------------------- report
def plot_fit(path: Path, readings: list[tuple[str, float, float]], fits: dict[str, GearFit]) -> Path:
    """Readings and fitted lines per axis, PNG."""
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
        ax.set_xlabel(f"mover {1 if axis == 'alpha' else 2} rotation, measured [deg]")
        ax.set_ylabel(f"platform {axis} [deg]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small")
    save_figure(fig, path, dpi=90)
    return path


def fit_rows(result: GearCalibration) -> list[list[str]]:
    """Report rows of s_a and s_b: ratio, fit, 95 % CI, the reference (true or plant file), difference, R²,
    intercept, reference in the CI."""
    rows = []
    for key, r in (("s_a", result.s_a), ("s_b", result.s_b)):
        m = r.to_json()
        reference, percent, inside = (
            ("true", "error_percent", "true_in_ci95")
            if r.true is not None
            else (
                "plant",
                "difference_percent",
                "plant_in_ci95",
            )
        )
        ci = r.fit.ratio_ci95
        rows.append(
            [
                key,
                f"{r.fit.ratio:.5f}",
                f"[{ci[0]:.5f}, {ci[1]:.5f}]",
                f"{m[reference]:.5f}",
                f"{m[percent]:+.2f} %",
                f"{r.fit.r_squared:.6f}",
                f"{r.fit.intercept_deg:.3f}",
                "yes" if m[inside] else "no",
            ]
        )
    return rows


def write_report(out_dir: Path, result: GearCalibration) -> Path:
    """``report.md``: setup, fit (against the true ratios in a simulation, the plant file's on a machine), how to
    store the ratios, what the study does not measure."""
    from magbot6d.report import markdown_table, write_markdown

    s = result.setup
    simulated = result.s_a.true is not None
    source = {
        "sim": f"the simulated IMU (the platform's true tilt, noise {s.imu_noise_deg} deg per reading, mounting "
        f"offsets {list(s.imu_offset_deg or ())} deg), mean of {s.imu_samples} samples per reading",
        "plc": f"the PLC's IMU symbol, mean of {s.imu_samples} fresh samples per reading",
        "prompt": "typed in by the operator from the IMU's display",
    }.get(result.imu, f"{result.imu} ({s.imu_samples} samples per reading)")
    warnings = [
        f"{key}: the slope is positive: the IMU axis or the mover numbering is reversed"
        for key, r in (("s_a", result.s_a), ("s_b", result.s_b))
        if r.fit.sign_flipped
    ]
    spot = [round(v, 2) for v in s.to_json()["spot_mm_deg"]]  # type: ignore[attr-defined]
    start = [round(v, 2) for v in s.to_json()["start_mm_deg"]]  # type: ignore[attr-defined]
    sections = [
        (
            "Setup",
            f"Backend `{result.backend}`. The platform went to the full-rotation spot {spot} (mm, deg) by a guarded "
            f"transfer; each mover was turned alone over {s.span_deg:g} deg in {s.step_deg:g} deg steps centred on "
            f"the heading (start approached from {s.approach_deg:g} deg below), at most {s.turn_yaw_speed_deg_s:g} "
            f"deg/s, the other mover held; after each turn a {s.dwell_s:g} s dwell, then the tilt was read: {source}. "
            f"{MOVER_SOURCE_NOTE[0].upper() + MOVER_SOURCE_NOTE[1:]}. At the end the movers turned back to level and "
            "the platform "
            + ("returned to" if result.returned_to_start else "did not come back to")
            + f" its start pose {start}."
            + (f" Hardware-like profile: {'yes' if s.hardware_like else 'no'}." if simulated else "")
            + (" Quick protocol (a smoke test)." if s.quick else ""),
        ),
        (
            "Fit (as `calibrate gear-ratio`)",
            markdown_table(
                [
                    "ratio",
                    "fit",
                    "95 % CI",
                    "true (plant)" if simulated else "plant file",
                    "error" if simulated else "difference",
                    "R²",
                    "intercept [deg]",
                    "true in CI" if simulated else "plant in CI",
                ],
                fit_rows(result),
            )
            + ("\n\n" + "\n".join(f"- {w}" for w in warnings) if warnings else ""),
        ),
    ]
    if result.s_a.true_tilt_fit is not None and result.s_b.true_tilt_fit is not None:
        sections.append(
            (
                "Ground truth (simulation)",
                "The same fit through the platform's true tilt at each reading (no IMU noise or offset): "
                + ", ".join(
                    f"{key} {r.true_tilt_fit.ratio:.5f}"
                    for key, r in (("s_a", result.s_a), ("s_b", result.s_b))
                    if r.true_tilt_fit is not None
                )
                + ". Where these differ from the true ratios, the mechanism (its play) is the cause, not the IMU.",
            )
        )
    sections += [
        (
            "Storing the ratios",
            f"`{result.store_command}` writes s_a, s_b into the plant TOML's [platform] table "
            f"(config.update_gear_ratios, comments kept). Readings: `{s.readings_csv}`.",
        ),
        (
            "What this does not measure",
            "The IMU reads the platform, so the fit includes the tilt chain's play and compliance as they show at "
            "standstill after an approach from one side; the simulated study found that play makes this procedure "
            "under-read the ratio (docs/experiments.md, Gear calibration). The mover angle is the XPlanar's own "
            "feedback, not an independent measurement.",
        ),
        ("Readings", "![gear fit](gear_fit.png)"),
    ]
    return write_markdown(out_dir / "report.md", "magbot6d experiment gear-calibration", sections)
