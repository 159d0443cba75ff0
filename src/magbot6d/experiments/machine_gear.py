"""``experiment gear-calibration --backend ads``: the paper's IMU calibration of s_a, s_b on a real machine.

The protocol is the simulated study's (:mod:`magbot6d.experiments.gear_experiment`): the platform goes to the
full-rotation spot (:func:`~magbot6d.motion.motions.tilt_spot`, both movers on tile centres) by a guarded
transfer; then mover 1 alone is turned over the span (centred on the heading, approached from
``approach_deg`` below so play is taken up in the sweep's direction) in ``step_deg`` steps while mover 2 holds,
then mover 2 alone likewise. Each step is a guarded mover plan (:func:`~magbot6d.motion.docking.run_plan`: the
turn, then a dwell); when it has run the machine holds still and the platform tilt is read:

* ``imu="plc"``: the PLC's IMU symbol (:meth:`~magbot6d.backends.ads.AdsBackend.read_imu`), the mean of
  :data:`IMU_SAMPLES` fresh samples (the sample counter must advance; a counter that stands still for
  :data:`IMU_STALE_S` is refused as a stale IMU);
* ``imu="prompt"``: the operator reads the IMU and types "alpha beta" in degrees.

The mover rotation of a reading is the turned mover's *measured* yaw (the XPlanar's feedback, mean over the
second half of the dwell) relative to its level pose. The readings go into ``gear_readings.csv`` (the format
``calibrate gear-ratio`` reads) and through the same fit; the fitted s_a, s_b are compared with the plant
file's values (there is no "true" ratio on a machine). At the end the movers turn back to level and the
platform returns to the pose the study started from (guarded; ``returned_to_start`` says whether the commanded
pose is that pose afterwards).

If the sweep ends early (a stale or invalid IMU, the operator's input, Ctrl-C at a prompt, a plan refused before
it moved) the movers are turned back to level at the tilt spot before the error propagates, unless the backend
latched a fault or the error stopped a turn under way (:func:`may_drive_after`): then the machine is not driven
again. A failed levelling is attached to the original error as a note.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any, TextIO

import numpy as np
from numpy.typing import NDArray

from magbot6d.backends.base import Backend
from magbot6d.errors import BackendError, ConfigError, OutOfWorkspace
from magbot6d.experiments.gear_experiment import APPROACH_DEG, SPAN_DEG, STEP_DEG, sweep_offsets
from magbot6d.geometry import LAB_PLANT, Plant

FloatArray = NDArray[np.float64]

TiltReader = Callable[[str, float], FloatArray]
"""Reads the platform tilt for a step: ``(axis, mover_deg) -> (2,)`` platform alpha, beta in rad."""

IMU_SOURCES = ("plc", "prompt")
IMU_SAMPLES = 50
"""Fresh PLC IMU samples averaged per reading (50 ms at a 1 ms PLC cycle)."""
IMU_STALE_S = 0.5
"""A PLC IMU whose sample counter does not advance for this long is refused as stale, s."""
DWELL_S = 0.5
"""Dwell after each turn before the tilt is read, s (the dwell's second half gives the measured mover yaw)."""
QUICK_STEP_DEG = 26.0
"""``quick``: six readings per axis over the same span (a smoke test, not a calibration)."""
TURN_YAW_SPEED = math.radians(180.0)
"""Yaw rate limit of the turning mover, rad/s (half the lab mover's 360 deg/s: the tilt chain is driven)."""
TURN_YAW_ACCELERATION = math.radians(720.0)
"""Yaw acceleration limit of the turning mover, rad/s^2."""
PROMPT_ATTEMPTS = 3
"""Tries per reading before a prompt gives up on unreadable input."""
TILT_LIMIT_DEG = 90.0
"""|typed tilt| above this is refused (the mechanism tilts 14 deg; 90+ is a typo or another unit)."""

NOBODY_TO_TYPE = (
    "no tilt reading (end of input): --imu prompt needs a person at the machine who reads the IMU and types "
    "'alpha beta' in degrees after each step; run it in a terminal, or read the PLC's IMU with --imu plc"
)


# ---------------------------------------------------------------------------------------------- tilt sources
def average_imu(
    backend: Any, samples: int = IMU_SAMPLES, stale_s: float = IMU_STALE_S
) -> tuple[FloatArray, FloatArray, int]:
    """Mean and standard deviation (rad, (2,) each) of ``samples`` fresh PLC IMU samples, and how many.

    A sample is fresh when its counter differs from the previous one's. Raises BackendError if the counter
    stands still for ``stale_s`` (the IMU or its PLC task is not updating), ConfigError if the backend has no
    IMU (see :meth:`~magbot6d.backends.ads.AdsBackend.read_imu`).
    """
    read = imu_reader(backend)
    if samples < 1:
        raise ConfigError(f"average at least one IMU sample, got {samples}")
    last = read()
    tilts: list[FloatArray] = []
    fresh_at = time.monotonic()
    while len(tilts) < samples:
        time.sleep(0.0005)
        reading = read()
        now = time.monotonic()
        if reading.samples != last.samples:
            tilts.append(np.asarray(reading.tilt, dtype=float))
            last = reading
            fresh_at = now
        elif now - fresh_at > stale_s:
            raise BackendError(
                f"the PLC's IMU is stale: its sample counter stayed at {reading.samples} for {stale_s:g} s; check "
                "that the IMU task runs and copies fresh readings into the IMU symbol (plc/CONTRACT.md, 'IMU'), "
                "or type the readings in (--imu prompt)"
            )
    arr = np.array(tilts)
    return arr.mean(axis=0), arr.std(axis=0), len(tilts)


def imu_reader(backend: Any) -> Callable[[], Any]:
    """The backend's ``read_imu`` (ConfigError if it has none: only the ADS backend reads a PLC IMU)."""
    read = getattr(backend, "read_imu", None)
    if read is None:
        raise ConfigError(
            f"the {type(backend).__name__} has no IMU to read (--imu plc reads the PLC's IMU symbol over ADS); "
            "use --backend ads, or type the readings in (--imu prompt)"
        )
    return read


def plc_tilt(backend: Any, samples: int = IMU_SAMPLES, stale_s: float = IMU_STALE_S) -> TiltReader:
    """A :data:`TiltReader` averaging ``samples`` fresh PLC IMU samples per reading (:func:`average_imu`)."""

    def read(axis: str, mover_deg: float) -> FloatArray:
        return average_imu(backend, samples, stale_s)[0]

    return read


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


def prompt_tilt(
    reader: TextIO | None = None, writer: TextIO | None = None, attempts: int = PROMPT_ATTEMPTS
) -> TiltReader:
    """A :data:`TiltReader` that asks the operator (``writer``, default stderr) and reads ``reader`` (stdin).

    Unreadable input is explained and asked again, ``attempts`` times in all, then ConfigError; the end of the
    input is a ConfigError at once (:data:`NOBODY_TO_TYPE`).
    """
    from magbot6d.experiments.machine import ask_operator

    def read(axis: str, mover_deg: float) -> FloatArray:
        src = sys.stdin if reader is None else reader
        dst = sys.stderr if writer is None else writer
        mover = 1 if axis == "alpha" else 2
        question = (
            f"mover {mover} turned to {mover_deg:+.1f} deg ({axis}): type the IMU's platform alpha and beta in "
            "degrees, e.g. '-1.25 0.10', then Enter: "
        )
        problem = ""
        for _ in range(attempts):
            line = ask_operator(question, src, dst, NOBODY_TO_TYPE)  # the end of the input raises at once
            try:
                alpha, beta = parse_tilt(line)
            except ConfigError as exc:
                problem = str(exc)
                dst.write(f"not used: {problem}\n")
                continue
            return np.radians([alpha, beta])
        raise ConfigError(
            f"no usable tilt reading for mover {mover} at {mover_deg:+.1f} deg after {attempts} tries: {problem}"
        )

    return read


# ---------------------------------------------------------------------------------------------- the study
def _turn_plan(name: str, start: FloatArray, end: FloatArray, dwell_s: float, plant: Plant, period: float) -> Any:
    """Movers from ``start`` to ``end`` ((2, 3) x, y, gamma; the platform rides on them), then a dwell."""
    from magbot6d.motion.docking import MoverPlan, Phase, dwell, mover_move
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
    return plan


def may_drive_after(exc: BaseException, backend: Any, turning: bool) -> bool:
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


def run_machine_gear_calibration(
    out_dir: Path,
    backend: Backend,
    *,
    imu: str | TiltReader = "plc",
    plant: Plant = LAB_PLANT,
    span_deg: float = SPAN_DEG,
    step_deg: float = STEP_DEG,
    approach_deg: float = APPROACH_DEG,
    dwell_s: float = DWELL_S,
    quick: bool = False,
    progress: bool = True,
    backend_name: str = "ads",
    plant_path: str | None = None,
) -> dict[str, Any]:
    """The IMU gear calibration on ``backend``; writes ``gear_readings.csv``, ``gear_fit.png``, ``report.md``,
    ``metrics.json``; returns the metrics.

    ``imu``: ``"plc"`` (the PLC's IMU symbol), ``"prompt"`` (the operator types the readings on stdin) or a
    :data:`TiltReader`. ``quick``: :data:`QUICK_STEP_DEG` steps. Raises ConfigError before anything moves for
    bad options, a span past the tilt limits, or (``"plc"``) a PLC without an IMU.
    """
    from magbot6d.experiments.gear_calibration import write_calibration_csv
    from magbot6d.experiments.gear_experiment import fit_metrics, fit_readings, plot_fit
    from magbot6d.experiments.machine import LOOKAHEAD, START_TOLERANCE, go_to, platform_pose_now
    from magbot6d.experiments.runner import ProgressBars, write_json
    from magbot6d.motion.docking import run_plan
    from magbot6d.motion.motions import tilt_spot

    started = time.perf_counter()
    if quick:
        step_deg = QUICK_STEP_DEG
    offsets = sweep_offsets(plant, span_deg, step_deg, approach_deg)
    if not (math.isfinite(dwell_s) and dwell_s >= 0.0):
        raise ConfigError(f"the dwell must be >= 0 s, got {dwell_s!r}")
    if isinstance(imu, str):
        if imu not in IMU_SOURCES:
            raise ConfigError(f"--imu must be one of {', '.join(IMU_SOURCES)}, got {imu!r}")
        source = imu
        if imu == "plc":
            imu_reader(backend)()  # no IMU symbol, a wrong layout or an invalid IMU: refused before anything moves
            read_tilt = plc_tilt(backend)
        else:
            read_tilt = prompt_tilt()
    else:
        source, read_tilt = "custom", imu
    period = backend.cycle_period
    start_pose = platform_pose_now(backend, plant)
    x, y, z, gamma = tilt_spot(plant)
    spot = (x, y, z, 0.0, 0.0, gamma)
    out_dir.mkdir(parents=True, exist_ok=True)

    bars = ProgressBars(enabled=progress and source != "prompt")  # live bars would garble the prompts
    task = bars.add(f"{backend_name}: turning movers ({source} IMU)", 2 * len(offsets))
    readings: list[tuple[str, float, float]] = []
    steps: list[dict[str, Any]] = []
    with bars:
        go_to(backend, spot, plant, "tilt spot")
        state = backend.current_state()
        held = state.mover_setpoint if state.mover_setpoint is not None else state.mover_pose
        home = np.asarray(held, dtype=float)[:, [0, 1, 5]]
        current = home.copy()
        turning = False

        def go(name: str, target: FloatArray, dwell_time: float) -> Any:
            nonlocal current, turning
            plan = _turn_plan(name, current, target, dwell_time, plant, period)
            turning = True
            record = run_plan(plan, backend, plant=plant, lookahead=LOOKAHEAD)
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
                    rows = record.phase("dwell") if dwell_s > 0.0 else slice(len(record) - 1, len(record))
                    tail = record.mover_actual[rows][:, mover, 5]
                    tail = tail[len(tail) // 2 :]
                    mover_deg = math.degrees(_wrap(float(np.mean(tail)) - float(home[mover, 2])))
                    tilt = np.asarray(read_tilt(axis, float(theta)), dtype=float).reshape(2)
                    tilt_deg = math.degrees(float(tilt[0 if axis == "alpha" else 1]))
                    readings.append((axis, mover_deg, tilt_deg))
                    steps.append(
                        {
                            "axis": axis,
                            "set_deg": float(theta),
                            "mover_deg": mover_deg,
                            "alpha_deg": math.degrees(float(tilt[0])),
                            "beta_deg": math.degrees(float(tilt[1])),
                        }
                    )
                    bars.update(task, len(steps))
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
        go_to(backend, start_pose, plant, "start pose")
        returned = bool(np.allclose(platform_pose_now(backend, plant), start_pose, rtol=0.0, atol=START_TOLERANCE))

    csv_path = write_calibration_csv(out_dir / "gear_readings.csv", readings)
    fits = fit_readings(readings)
    configured = {"alpha": plant.platform.gear_ratio_alpha, "beta": plant.platform.gear_ratio_beta}
    metrics: dict[str, Any] = {}
    for key, axis in (("s_a", "alpha"), ("s_b", "beta")):
        fit = fits[axis]
        metrics[key] = {
            **fit_metrics(fit),
            "plant": configured[axis],
            "difference_percent": 100.0 * (fit.ratio - configured[axis]) / configured[axis],
            "plant_in_ci95": fit.ratio_ci95[0] <= configured[axis] <= fit.ratio_ci95[1],
        }
    plant_arg = plant_path if plant_path is not None else "PLANT.toml"
    metrics.update(
        {
            "backend": backend_name,
            "imu": source,
            "steps": steps,
            "readings_csv": str(csv_path),
            "mover_source": "measured",
            "mover_source_note": "mover rotation from the XPlanar's measured yaw (mean over the dwell's second "
            "half) relative to the level pose at the tilt spot",
            "store": {
                "command": f"magbot6d calibrate gear-ratio {csv_path} --plant {plant_arg} --write",
                "note": "writes s_a, s_b into the plant TOML's [platform] table (config.update_gear_ratios, "
                "comments kept); the next runs' IK and guard use them",
            },
            "returned_to_start": returned,
            "setup": {
                "span_deg": span_deg,
                "step_deg": step_deg,
                "approach_deg": approach_deg,
                "dwell_s": dwell_s,
                "imu_samples": IMU_SAMPLES if source == "plc" else None,
                "spot_mm_deg": [x * 1e3, y * 1e3, z * 1e3, 0.0, 0.0, math.degrees(gamma)],
                "start_mm_deg": [float(v) * 1e3 for v in start_pose[:3]]
                + [math.degrees(float(v)) for v in start_pose[3:]],
                "turn_yaw_speed_deg_s": math.degrees(min(TURN_YAW_SPEED, plant.mover.yaw_velocity_max)),
                "quick": quick,
                "readings_csv": csv_path.name,
            },
            "plant": plant.name,
        }
    )
    plot_fit(out_dir / "gear_fit.png", readings, fits)
    _report(out_dir, metrics)
    metrics["runtime_s"] = time.perf_counter() - started
    write_json(out_dir / "metrics.json", metrics)
    return metrics


def _report(out_dir: Path, metrics: dict[str, Any]) -> None:
    from magbot6d.experiments.gear_experiment import fit_table
    from magbot6d.report import markdown_table, write_markdown

    rows = [
        [*row, "yes" if metrics[key]["plant_in_ci95"] else "no"]
        for key, row in zip(("s_a", "s_b"), fit_table(metrics, "plant", "difference_percent"), strict=True)
    ]
    s = metrics["setup"]
    source = {
        "plc": f"the PLC's IMU symbol, mean of {s['imu_samples']} fresh samples per reading",
        "prompt": "typed in by the operator from the IMU's display",
        "custom": "a caller-supplied tilt reader",
    }[metrics["imu"]]
    warnings = [
        f"{key}: the slope is positive: the IMU axis or the mover numbering is reversed"
        for key in ("s_a", "s_b")
        if metrics[key]["sign_flipped"]
    ]
    write_markdown(
        out_dir / "report.md",
        "magbot6d experiment gear-calibration (machine)",
        [
            (
                "Setup",
                f"Backend `{metrics['backend']}`. The platform went to the full-rotation spot "
                f"{[round(v, 2) for v in s['spot_mm_deg']]} (mm, deg) by a guarded transfer; each mover was turned "
                f"alone over {s['span_deg']:g} deg in {s['step_deg']:g} deg steps centred on the heading (start "
                f"approached from {s['approach_deg']:g} deg below), at most {s['turn_yaw_speed_deg_s']:g} deg/s, "
                f"the other mover held; after each turn a {s['dwell_s']:g} s dwell, then the tilt was read: "
                f"{source}. {metrics['mover_source_note'][0].upper() + metrics['mover_source_note'][1:]}. At the end "
                "the movers turned back to level and the platform "
                + ("returned to" if metrics["returned_to_start"] else "did not come back to")
                + f" its start pose {[round(v, 2) for v in s['start_mm_deg']]}."
                + (" Quick protocol (a smoke test)." if s["quick"] else ""),
            ),
            (
                "Fit (as `calibrate gear-ratio`)",
                markdown_table(
                    ["ratio", "fit", "95 % CI", "plant file", "difference", "R²", "intercept [deg]", "plant in CI"],
                    rows,
                )
                + ("\n\n" + "\n".join(f"- {w}" for w in warnings) if warnings else ""),
            ),
            (
                "Storing the ratios",
                f"`{metrics['store']['command']}` {metrics['store']['note']}. Readings: `{s['readings_csv']}`.",
            ),
            (
                "What this does not measure",
                "The IMU reads the platform, so the fit includes the tilt chain's play and compliance as they show "
                "at standstill after an approach from one side; the simulated study found that play makes this "
                "procedure under-read the ratio (docs/experiments.md, Gear calibration). Whether this machine does "
                "is not known from one sweep direction.",
            ),
            ("Readings", "![gear fit](gear_fit.png)"),
        ],
    )
