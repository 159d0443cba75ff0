"""``experiment accuracy``: the paper's positioning-accuracy table, ideal and hardware-like simulation.

Protocol (paper, "Single-Axis Positioning Accuracy" and "Multi-Axis Positioning Accuracy"): each platform axis
moved min -> max -> min at mover set velocities of 0.5 m/s and 20 deg/s, the others fixed
(:func:`~magbot6d.motion.motions.single_axis_sweep`), and the three multi-axis motions
(:data:`~magbot6d.motion.motions.MULTI_AXIS_MOTIONS`). Figure: mean absolute error +- std of set minus actual
platform pose on the swept axis (single-axis) or of the 3D position / angle error norm (multi-axis,
:data:`~magbot6d.experiments.demo.HEADLINE`), :mod:`magbot6d.experiments.tracking`.

Two plants run the protocol: the ideal simulation and the hardware-like profile
(:mod:`magbot6d.experiments.hardware_like`). The profile's free parameters are identified by
:func:`identify_profile` from the paper's six *single-axis* MAE figures only (least squares on log ratios, on a
shortened protocol); the multi-axis rows are the test it was not fitted on.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from magbot6d.backends.base import Backend
from magbot6d.errors import ConfigError
from magbot6d.experiments.accuracy_arms import Arm, RowProgress, machine_arm, run_arms, simulated_arm, simulated_arms
from magbot6d.experiments.accuracy_results import (
    AccuracyHead,
    AccuracyMetrics,
    AccuracyRow,
    AccuracyRun,
    AccuracySimulation,
    IdentificationJson,
    Ordering,
    RowMetrics,
    figure,
    ratio,
)
from magbot6d.experiments.hardware_like import (
    FIT_PARAMETERS,
    IDENTIFIED,
    HardwareLikeProfile,
)
from magbot6d.experiments.parallel import Execution
from magbot6d.experiments.tracking import (
    PAPER_MULTI_AXIS,
    PAPER_SINGLE_AXIS,
    TRACKING_AXES,
    ErrorFigure,
    record_errors,
)
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import AXES
from magbot6d.motion.run import RunRecord
from magbot6d.motion.trajectory import PlatformTrajectory

AXIS_KEY = dict(zip(AXES, TRACKING_AXES, strict=True))
"""Metric key of each axis (``"x" -> "x_mm"``)."""

MULTI_HEADLINE = {"circle_sine_z": "position_norm_mm", "helix": "position_norm_mm", "tilt_cos_sin": "rotation_norm_deg"}
"""The one figure per multi-axis motion compared with the paper's."""

ROW_TITLES = {
    "x": "x",
    "y": "y",
    "z": "z",
    "alpha": "α",
    "beta": "β",
    "gamma": "γ",
    "circle_sine_z": "x,y-Circle + Sine in z",
    "helix": "Helix",
    "tilt_cos_sin": "Cosine in α + Sine in β",
}

FIT_UNITS = (1e-3, 1e-3, 1e-3, math.pi / 180.0)
"""SI per readable unit of each fitted parameter (ms, mm, mm, deg)."""
FIT_START = (1.0, 0.05, 0.15, 0.6)
"""Start of the identification, readable units (lag ms, noise mm, z noise mm, play deg per belt)."""
FIT_UPPER = (10.0, 1.0, 1.0, 3.0)
"""Upper bounds of the identification, readable units."""


@dataclass(frozen=True)
class Protocol:
    """The trajectories of one accuracy run: the single-axis sweeps and the multi-axis motions by name."""

    single: dict[str, PlatformTrajectory]
    multi: dict[str, PlatformTrajectory]

    def all(self) -> dict[str, PlatformTrajectory]:
        """Every trajectory by row name."""
        return {**self.single, **self.multi}

    def only(self, rows: tuple[str, ...]) -> Protocol:
        """The protocol cut to ``rows``; ConfigError naming any row it does not have."""
        unknown = sorted(set(rows) - set(self.all()))
        if unknown:
            raise ConfigError(f"no accuracy row {', '.join(unknown)}; the protocol has {', '.join(self.all())}")
        return Protocol(
            {n: t for n, t in self.single.items() if n in rows}, {n: t for n, t in self.multi.items() if n in rows}
        )

    @property
    def cycles(self) -> int:
        """Total setpoints (for progress bars)."""
        return sum(len(t) for t in self.all().values())


def accuracy_protocol(
    plant: Plant = LAB_PLANT,
    *,
    count: int | None = 1,
    repeats: int = 2,
    turns: float = 2.0,
    tilt_margin: float | None = None,
    multi: bool = True,
    axes: tuple[str, ...] = AXES,
) -> Protocol:
    """The single-axis sweeps (``count`` base poses, ``repeats`` min-max-min each; None: the library's
    representative set) and, if ``multi``, the three multi-axis motions with ``turns`` turns each."""
    from magbot6d.motion.motions import MULTI_AXIS_MOTIONS, multi_axis_motion, single_axis_sweep

    single = {}
    for axis in axes:
        margin = tilt_margin if axis in ("alpha", "beta") else None
        single[axis] = single_axis_sweep(axis, plant, count=count, repeats=repeats, margin=margin)
    motions = {name: multi_axis_motion(name, plant, turns=turns) for name in MULTI_AXIS_MOTIONS} if multi else {}
    return Protocol(single, motions)


def row_metrics(name: str, record: RunRecord) -> RowMetrics:
    """The figure of one protocol row: the swept axis (single-axis) or the headline norm (multi-axis)."""
    if name in AXIS_KEY:
        metrics = record_errors(record, "sweep *")
        key = AXIS_KEY[name]
    else:
        metrics = record_errors(record, name)
        key = MULTI_HEADLINE[name]
    unit = key.rsplit("_", 1)[1]
    return {"mae": metrics[key]["mae"], "std": metrics[key]["std"], "unit": unit, "axes": metrics}


def paper_row(name: str) -> ErrorFigure:
    """The paper's hardware figure of a row."""
    if name in AXIS_KEY:
        mae, std = PAPER_SINGLE_AXIS[AXIS_KEY[name]]
        return {"mae": mae, "std": std, "unit": AXIS_KEY[name].rsplit("_", 1)[1]}
    mae, std, unit = PAPER_MULTI_AXIS[name]
    return {"mae": mae, "std": std, "unit": unit}


def evaluate(
    protocol: Protocol,
    arm: Arm,
    *,
    plant: Plant = LAB_PLANT,
    progress: RowProgress | None = None,
    keep: dict[str, RunRecord] | None = None,
    execution: Execution | None = None,
) -> dict[str, RowMetrics]:
    """Run every row of ``protocol`` on ``arm`` (a simulation arm's rows on ``execution``'s workers when given);
    returns ``{row: {"mae", "std", "unit", "axes"}}``."""
    records = run_arms((arm,), protocol.all(), plant=plant, progress=progress, execution=execution)[arm.label]
    if keep is not None:
        keep.update(records)
    return {name: row_metrics(name, record) for name, record in records.items()}


# ---------------------------------------------------------------------------------------------- identification
@dataclass(frozen=True)
class Identification:
    """Result of :func:`identify_profile`."""

    profile: HardwareLikeProfile
    single_axis: dict[str, dict[str, float]]
    """Per axis: ``fit`` (simulated MAE at the optimum, shortened protocol), ``paper``, ``ratio``."""
    cost: float
    """Sum of squared log ratios at the optimum."""
    evaluations: int
    seconds: float

    def to_dict(self) -> IdentificationJson:
        return {
            "parameters": {
                name: value / unit
                for name, value, unit in zip(FIT_PARAMETERS, self.profile.parameters(), FIT_UNITS, strict=True)
            },
            "parameter_units": dict(zip(FIT_PARAMETERS, ("ms", "mm", "mm", "deg per belt"), strict=True)),
            "single_axis": self.single_axis,
            "cost": self.cost,
            "evaluations": self.evaluations,
            "seconds": self.seconds,
        }


def identify_profile(
    plant: Plant = LAB_PLANT,
    *,
    seed: int = 0,
    start: tuple[float, ...] = FIT_START,
    max_evaluations: int = 30,
    play_iterations: int = 4,
    base: HardwareLikeProfile = IDENTIFIED,
    progress: Callable[[int, float], None] | None = None,
    execution: Execution | None = None,
) -> Identification:
    """Least-squares fit of the :data:`FIT_PARAMETERS` to the paper's six single-axis MAE figures.

    Residuals: ``log(simulated MAE / paper MAE)`` per axis (every axis weighs the same, whatever its unit), on a
    shortened protocol (one base pose, one min-max-min per axis, full range) with common random numbers (the
    same seed for every evaluation, so the objective is smooth in the parameters). Four parameters, six
    figures, in two decoupled blocks (the play moves only alpha and beta; lag and noise move the others):

    * lag, x-y noise, flight-height noise against x, y, z, gamma: ``scipy.optimize.least_squares``;
    * play per belt against alpha and beta: Gauss-Newton steps under MAE proportional to play
      (``play *= exp(-mean log ratio)``), ``play_iterations`` of them.

    The final table is a joint evaluation of all six axes at the optimum. ``progress(evaluations, cost)``
    after each evaluation. ``execution``: the workers an evaluation's rows run on (None: this process); the fit
    is the same on any.
    """
    from scipy.optimize import least_squares

    started = time.perf_counter()
    count = [0]
    paper = {a: PAPER_SINGLE_AXIS[AXIS_KEY[a]][0] for a in AXES}

    def simulate(profile: HardwareLikeProfile, axes: tuple[str, ...]) -> dict[str, float]:
        protocol = accuracy_protocol(plant, count=1, repeats=1, multi=False, axes=axes)
        arm = simulated_arm("fit", profile, plant=plant, seed=seed)
        rows = evaluate(protocol, arm, plant=plant, execution=execution)
        count[0] += 1
        return {a: float(rows[a]["mae"]) for a in axes}

    def log_ratios(values: dict[str, float]) -> np.ndarray:
        return np.array([math.log(max(values[a], 1e-9) / paper[a]) for a in values])

    def profile_of(readable: tuple[float, ...] | np.ndarray) -> HardwareLikeProfile:
        return base.with_parameters([float(v) * u for v, u in zip(readable, FIT_UNITS, strict=True)])

    # Block 1: lag and noise against the translational axes and gamma (no play: it moves only the tilts).
    motion_axes = ("x", "y", "z", "gamma")

    def residuals(three: np.ndarray) -> np.ndarray:
        value = log_ratios(simulate(profile_of((*three, 0.0)), motion_axes))
        if progress is not None:
            progress(count[0], float(value @ value))
        return value

    first = least_squares(
        residuals,
        np.array(start[:3], dtype=float),
        bounds=(np.zeros(3), np.array(FIT_UPPER[:3])),
        x_scale=np.array(start[:3], dtype=float),
        diff_step=0.05,
        max_nfev=max_evaluations,
        xtol=1e-3,
        ftol=1e-4,
    )
    lag, noise, z_noise = (float(v) for v in first.x)
    # Block 2: play per belt against alpha and beta.
    play = float(start[3])
    tilt_axes = ("alpha", "beta")
    for _ in range(play_iterations):
        value = log_ratios(simulate(profile_of((lag, noise, z_noise, play)), tilt_axes))
        if progress is not None:
            progress(count[0], float(value @ value))
        play = min(FIT_UPPER[3], play * math.exp(-float(np.mean(value))))
    best = (lag, noise, z_noise, play)
    profile = profile_of(best)
    fitted = simulate(profile, AXES)
    ratios = log_ratios(fitted)
    table = {a: {"fit": fitted[a], "paper": paper[a], "ratio": fitted[a] / paper[a]} for a in AXES}
    return Identification(profile, table, float(ratios @ ratios), count[0], time.perf_counter() - started)


# ---------------------------------------------------------------------------------------------- the experiment
ORDERINGS = {
    "y_worse_than_x": ("y", "x"),
    "alpha_worse_than_beta": ("alpha", "beta"),
    "helix_worse_than_circle": ("helix", "circle_sine_z"),
}
"""The orderings the paper explains: (worse row, better row)."""
ORDERING_MARGIN = 1.05
"""A row counts as worse than another when its MAE is at least this factor larger (5 %: no ties by noise)."""


def orderings(rows: dict[str, ErrorFigure]) -> dict[str, Ordering]:
    """The paper's orderings in a result: ``{name: {"ratio": worse / better MAE, "holds": ratio >= margin}}``."""
    out: dict[str, Ordering] = {}
    for name, (worse, better) in ORDERINGS.items():
        if worse in rows and better in rows and rows[better]["mae"] > 0.0:
            ratio = float(rows[worse]["mae"] / rows[better]["mae"])
            out[name] = {"ratio": ratio, "holds": ratio >= ORDERING_MARGIN}
    return out


def quick_protocol(plant: Plant = LAB_PLANT, *, real_time: bool = False) -> Protocol:
    """The smoke-test protocol: x, y and alpha sweeps at reduced range and half-turn motions (seconds of
    simulation); on a real-time backend (a machine, where a motion takes as long as it moves) the x sweep and
    0.1-turn motions."""
    if real_time:
        return accuracy_protocol(plant, count=1, repeats=1, turns=0.1, axes=("x",))
    return accuracy_protocol(plant, count=1, repeats=1, turns=0.5, axes=("x", "y", "alpha"), tilt_margin=TILT_MARGIN)


TILT_MARGIN = math.radians(11.0)
"""Margin to the tilt limits of the quick protocol's alpha sweep (the reduced range)."""


def run_accuracy(
    out_dir: Path,
    backend: Backend | None = None,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    profile: HardwareLikeProfile = IDENTIFIED,
    identify: bool = False,
    quick: bool = False,
    progress: bool = True,
    backend_name: str = "sim",
    rows: tuple[str, ...] | None = None,
    execution: Execution | None = None,
) -> AccuracyMetrics:
    """The accuracy study on ``backend``; writes each row's records, ``report.md``, plots and ``metrics.json``.

    ``backend`` None: the simulation's two arms side by side, the ideal plant and the hardware-like ``profile``
    (:func:`~magbot6d.experiments.accuracy_arms.simulated_arms`); a backend: the machine behind it
    (:func:`~magbot6d.experiments.accuracy_arms.machine_arm`). Protocol, execution, analysis and report are the
    same for both. ``identify``: re-identify the hardware-like parameters first (minutes; simulation only).
    ``quick``: :func:`quick_protocol`. ``rows``: only these rows of the protocol (None: all). ``execution``: the
    workers the simulation's rows (and the identification's) run on, each row an independent task (None: row
    after row in this process); the figures are the same on any number of workers. A machine's rows always run
    here, one after another.

    Returns ``{"rows": {ROW: {ARM: {"mae", "std", "unit"}, "paper", "ARM_over_paper"}}, "orderings": {"paper",
    ARM...}, "arms", "records", "platform_source", ...}`` with ARM ``ideal`` and ``hardware_like`` (simulation;
    plus ``multi_axis_prediction``, ``profile``, ``identification``) or ``machine``.
    """
    from magbot6d.experiments.accuracy_report import write_report
    from magbot6d.experiments.machine import PLATFORM_SOURCE, PLATFORM_SOURCE_NOTE
    from magbot6d.experiments.runner import ProgressBars, write_json

    if backend is not None and identify:
        raise ConfigError("--identify fits the hardware-like simulation; it does not apply to --backend ads")
    started = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    identification: Identification | None = None
    if identify:
        bars = ProgressBars(enabled=progress)
        task = bars.add("identify (single-axis, 4 parameters)", 40)
        with bars:
            identification = identify_profile(
                plant,
                seed=seed,
                base=profile,
                progress=lambda n, cost: bars.update(task, n),
                execution=execution,
            )
        profile = identification.profile
    arms: tuple[Arm, ...] = (
        simulated_arms(plant, profile=profile, seed=seed) if backend is None else (machine_arm(backend, backend_name),)
    )
    real_time = any(arm.real_time for arm in arms)
    protocol = quick_protocol(plant, real_time=real_time) if quick else accuracy_protocol(plant)
    if rows is not None:
        protocol = protocol.only(rows)
    bars = ProgressBars(enabled=progress)
    records: dict[str, dict[str, RunRecord]] = {}
    if execution is not None and backend is None:  # the rows as tasks on the workers: one bar counts them
        every = bars.add(f"accuracy rows on {execution.describe()}", len(arms) * len(protocol.all()))
        with bars:
            records = run_arms(
                arms, protocol.all(), plant=plant, execution=execution, done=lambda n, _total: bars.update(every, n)
            )
    else:  # row after row here: one bar per row, counting its setpoints
        bar = {
            (a.label, n): bars.add(f"{a.label}: {ROW_TITLES[n]}", len(t))
            for a in arms
            for n, t in protocol.all().items()
        }
        with bars:
            for arm in arms:

                def report(name: str, done: int, total: int, _label: str = arm.label) -> None:
                    bars.update(bar[(_label, name)], done)

                records[arm.label] = run_arms((arm,), protocol.all(), plant=plant, progress=report)[arm.label]
    results = {label: {n: row_metrics(n, r) for n, r in arm_records.items()} for label, arm_records in records.items()}
    table: dict[str, AccuracyRow] = {}
    for name in protocol.all():
        row: AccuracyRow = {arm.label: _brief(results[arm.label][name]) for arm in arms}
        paper = row["paper"] = paper_row(name)
        for arm in arms:
            if arm.kind != "model":  # the ideal plant is the floor, not a figure to compare with the hardware
                row[f"{arm.label}_over_paper"] = figure(row, arm.label)["mae"] / paper["mae"]
        table[name] = row
    paths = {}
    for arm in arms:
        for name, record in records[arm.label].items():
            folder = name if len(arms) == 1 else f"{arm.label}/{name}"
            # a machine's rows as CSV too: motion capture is merged into them (`magbot6d analyze accuracy`)
            files = record.save_files(out_dir / folder, csv=arm.kind == "measurement")
            paths[folder] = files.get("record", files["record_npz"])
    if backend is None:
        source, note = "simulation", "platform pose from the simulation (the platform body's true pose)"
    elif all(r.measures_platform for r in records["machine"].values()):
        source, note = "measured", "platform pose measured by the backend"
    else:
        source, note = PLATFORM_SOURCE, PLATFORM_SOURCE_NOTE
    head: AccuracyHead = {
        "rows": table,
        "orderings": {
            "paper": orderings({n: figure(r, "paper") for n, r in table.items()}),
            **{a.label: orderings({n: figure(r, a.label) for n, r in table.items()}) for a in arms},
        },
        "arms": {a.label: {"title": a.title, "kind": a.kind, "setup": a.setup} for a in arms},
    }
    simulation: AccuracySimulation = {}
    predictions = [a.label for a in arms if a.kind == "prediction"]
    if predictions:
        label = predictions[0]
        simulation["multi_axis_prediction"] = {
            n: {
                "predicted": figure(table[n], label)["mae"],
                "measured": figure(table[n], "paper")["mae"],
                "ratio": ratio(table[n], f"{label}_over_paper"),
                "unit": figure(table[n], "paper")["unit"],
            }
            for n in protocol.multi
        }
    if backend is None:
        simulation["profile"] = profile.to_dict()
        simulation["identification"] = identification.to_dict() if identification is not None else None
    run: AccuracyRun = {
        "backend": backend_name,
        "platform_source": source,
        "platform_source_note": note,
        "records": paths,
        "plant": plant.name,
        "seed": seed,
        "param_set": 1 if backend is None else None,
        "quick": quick,
    }
    metrics: AccuracyMetrics = {**head, **simulation, **run}
    write_report(out_dir, metrics, records, protocol, arms)
    metrics["runtime_s"] = time.perf_counter() - started
    write_json(out_dir / "metrics.json", metrics)
    return metrics


def _brief(row: RowMetrics) -> ErrorFigure:
    return {"mae": row["mae"], "std": row["std"], "unit": row["unit"]}
