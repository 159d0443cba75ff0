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
from typing import Any

import numpy as np

from magbot6d.experiments.hardware_like import (
    FIT_PARAMETERS,
    IDENTIFIED,
    HardwareLikeProfile,
    run_hardware_like,
)
from magbot6d.experiments.tracking import PAPER_MULTI_AXIS, PAPER_SINGLE_AXIS, TRACKING_AXES, record_errors
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import AXES
from magbot6d.motion.run import ProgressCallback, RunRecord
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

Runner = Callable[[PlatformTrajectory, HardwareLikeProfile, int, ProgressCallback | None], RunRecord]


@dataclass(frozen=True)
class Protocol:
    """The trajectories of one accuracy run: the single-axis sweeps and the multi-axis motions by name."""

    single: dict[str, PlatformTrajectory]
    multi: dict[str, PlatformTrajectory]

    def all(self) -> dict[str, PlatformTrajectory]:
        """Every trajectory by row name."""
        return {**self.single, **self.multi}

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


def run_profile(
    trajectory: PlatformTrajectory,
    profile: HardwareLikeProfile,
    seed: int,
    progress: ProgressCallback | None,
    *,
    plant: Plant = LAB_PLANT,
) -> RunRecord:
    """One trajectory on a fresh (ideal or hardware-like) simulation, control parameter set 1 as in the paper."""
    return run_hardware_like(trajectory, profile, plant=plant, seed=seed, param_set=1, progress=progress)


def row_metrics(name: str, record: RunRecord) -> dict[str, Any]:
    """The figure of one protocol row: the swept axis (single-axis) or the headline norm (multi-axis)."""
    if name in AXIS_KEY:
        metrics = record_errors(record, "sweep *")
        key = AXIS_KEY[name]
    else:
        metrics = record_errors(record, name)
        key = MULTI_HEADLINE[name]
    unit = key.rsplit("_", 1)[1]
    return {"mae": metrics[key]["mae"], "std": metrics[key]["std"], "unit": unit, "axes": metrics}


def paper_row(name: str) -> dict[str, Any]:
    """The paper's hardware figure of a row."""
    if name in AXIS_KEY:
        mae, std = PAPER_SINGLE_AXIS[AXIS_KEY[name]]
        return {"mae": mae, "std": std, "unit": AXIS_KEY[name].rsplit("_", 1)[1]}
    mae, std, unit = PAPER_MULTI_AXIS[name]
    return {"mae": mae, "std": std, "unit": unit}


def evaluate(
    protocol: Protocol,
    profile: HardwareLikeProfile,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    progress: Callable[[str, int, int], None] | None = None,
    keep: dict[str, RunRecord] | None = None,
) -> dict[str, dict[str, Any]]:
    """Run every row of ``protocol`` on ``profile``; returns ``{row: {"mae", "std", "unit", "axes"}}``."""
    rows: dict[str, dict[str, Any]] = {}
    for name, trajectory in protocol.all().items():
        callback: ProgressCallback | None = None
        if progress is not None:

            def callback(
                done: int, total: int, _name: str = name, _report: Callable[[str, int, int], None] = progress
            ) -> None:
                _report(_name, done, total)

        record = run_profile(trajectory, profile, seed, callback, plant=plant)
        rows[name] = row_metrics(name, record)
        if keep is not None:
            keep[name] = record
    return rows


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

    def to_dict(self) -> dict[str, Any]:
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
    after each evaluation.
    """
    from scipy.optimize import least_squares

    started = time.perf_counter()
    count = [0]
    paper = {a: PAPER_SINGLE_AXIS[AXIS_KEY[a]][0] for a in AXES}

    def simulate(profile: HardwareLikeProfile, axes: tuple[str, ...]) -> dict[str, float]:
        protocol = accuracy_protocol(plant, count=1, repeats=1, multi=False, axes=axes)
        rows = evaluate(protocol, profile, plant=plant, seed=seed)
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


def orderings(rows: dict[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """The paper's orderings in a result: ``{name: {"ratio": worse / better MAE, "holds": ratio >= margin}}``."""
    out: dict[str, dict[str, Any]] = {}
    for name, (worse, better) in ORDERINGS.items():
        if worse in rows and better in rows and rows[better]["mae"] > 0.0:
            ratio = float(rows[worse]["mae"] / rows[better]["mae"])
            out[name] = {"ratio": ratio, "holds": ratio >= ORDERING_MARGIN}
    return out


def run_accuracy(
    out_dir: Path,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    profile: HardwareLikeProfile = IDENTIFIED,
    identify: bool = False,
    quick: bool = False,
    progress: bool = True,
) -> dict[str, Any]:
    """Run the accuracy study (ideal and hardware-like), write ``report.md``, plots and ``metrics.json``.

    ``identify``: re-identify the hardware-like parameters first (minutes) instead of using ``profile``.
    ``quick``: a tiny protocol (for tests): x, y, alpha sweeps at reduced range, half-turn motions.
    Returns ``{"rows": {ROW: {"ideal", "hardware_like", "paper"}}, "orderings": .., "profile": .., ...}``.
    """
    from magbot6d.experiments.runner import ProgressBars, write_json

    started = time.perf_counter()
    out_dir.mkdir(parents=True, exist_ok=True)
    identification: Identification | None = None
    if identify:
        bars = ProgressBars(enabled=progress)
        task = bars.add("identify (single-axis, 4 parameters)", 40)
        with bars:
            identification = identify_profile(
                plant, seed=seed, base=profile, progress=lambda n, cost: bars.update(task, n)
            )
        profile = identification.profile
    if quick:
        protocol = accuracy_protocol(
            plant, count=1, repeats=1, turns=0.5, axes=("x", "y", "alpha"), tilt_margin=math.radians(11.0)
        )
    else:
        protocol = accuracy_protocol(plant)
    plants = {"ideal": HardwareLikeProfile(), "hardware_like": profile}
    records: dict[str, dict[str, RunRecord]] = {k: {} for k in plants}
    results: dict[str, dict[str, dict[str, Any]]] = {}
    bars = ProgressBars(enabled=progress)
    tasks = {(p, n): bars.add(f"{p}: {ROW_TITLES[n]}", len(t)) for p in plants for n, t in protocol.all().items()}
    with bars:
        for label, prof in plants.items():

            def report(name: str, done: int, total: int, _label: str = label) -> None:
                bars.update(tasks[(_label, name)], done)

            results[label] = evaluate(protocol, prof, plant=plant, seed=seed, progress=report, keep=records[label])
    rows = {
        name: {
            "ideal": _brief(results["ideal"][name]),
            "hardware_like": _brief(results["hardware_like"][name]),
            "paper": paper_row(name),
        }
        for name in protocol.all()
    }
    for row in rows.values():
        hw, paper = row["hardware_like"], row["paper"]
        row["hardware_like_over_paper"] = hw["mae"] / paper["mae"]
    metrics: dict[str, Any] = {
        "rows": rows,
        "orderings": {
            "paper": orderings({n: r["paper"] for n, r in rows.items()}),
            "ideal": orderings({n: r["ideal"] for n, r in rows.items()}),
            "hardware_like": orderings({n: r["hardware_like"] for n, r in rows.items()}),
        },
        "multi_axis_prediction": {
            n: {
                "predicted": rows[n]["hardware_like"]["mae"],
                "measured": rows[n]["paper"]["mae"],
                "ratio": rows[n]["hardware_like_over_paper"],
                "unit": rows[n]["paper"]["unit"],
            }
            for n in protocol.multi
        },
        "profile": profile.to_dict(),
        "identification": identification.to_dict() if identification is not None else None,
        "plant": plant.name,
        "seed": seed,
        "param_set": 1,
        "quick": quick,
    }
    _write_report(out_dir, metrics, records, protocol)
    metrics["runtime_s"] = time.perf_counter() - started
    write_json(out_dir / "metrics.json", metrics)
    return metrics


def _brief(row: dict[str, Any]) -> dict[str, Any]:
    return {"mae": row["mae"], "std": row["std"], "unit": row["unit"]}


def _write_report(
    out_dir: Path, metrics: dict[str, Any], records: dict[str, dict[str, RunRecord]], protocol: Protocol
) -> None:
    from magbot6d.report import markdown_table, plot_set_vs_actual, write_markdown

    def fmt(r: dict[str, Any]) -> str:
        return f"{r['mae']:.4f} ± {r['std']:.4f} {r['unit']}"

    table = []
    for name, row in metrics["rows"].items():
        kind = "single" if name in protocol.single else "multi (not fitted)"
        table.append(
            [
                ROW_TITLES[name],
                kind,
                fmt(row["ideal"]),
                fmt(row["hardware_like"]),
                fmt(row["paper"]),
                f"{row['hardware_like_over_paper']:.2f}",
            ]
        )
    plots = []
    for label in ("ideal", "hardware_like"):
        for name, record in records[label].items():
            file = f"{label}_{name}.png"
            axes = [name] if name in AXIS_KEY else list(AXES[:3] if name != "tilt_cos_sin" else AXES[3:5])
            plot_set_vs_actual(record, out_dir / file, title=f"{ROW_TITLES[name]} ({label})", axes=axes)
            plots.append(f"![{label} {name}]({file})")
    prof = metrics["profile"]["readable"]
    order_rows = []
    for key in metrics["orderings"]["paper"]:
        cells = []
        for p in ("paper", "ideal", "hardware_like"):
            o = metrics["orderings"][p].get(key)
            cells.append("" if o is None else f"{'yes' if o['holds'] else 'no'} ({o['ratio']:.2f})")
        order_rows.append([key, *cells])
    ident = metrics["identification"]
    ident_text = (
        "Parameters as stored in `magbot6d.experiments.hardware_like.IDENTIFIED` (identified earlier with "
        "`magbot6d experiment accuracy --identify`; docs/experiments.md)."
        if ident is None
        else (
            f"Identified in this run: {ident['evaluations']} evaluations, {ident['seconds']:.0f} s, cost "
            f"{ident['cost']:.4f}.\n\n"
            + markdown_table(
                ["axis", "fit (shortened protocol)", "paper", "ratio"],
                [
                    [a, f"{v['fit']:.4f}", f"{v['paper']:.4f}", f"{v['ratio']:.2f}"]
                    for a, v in ident["single_axis"].items()
                ],
            )
        )
    )
    sections = [
        (
            "Setup",
            f"Plant `{metrics['plant']}`, control parameter set 1, seed {metrics['seed']}, 1 ms cycle; the movers get "
            "position, velocity and acceleration setpoints as from the paper's PLC (no MagBot wrench "
            "feed-forward). Single-axis "
            "rows: the swept axis' mean absolute error ± std over the sweeps (mover set velocity 0.5 m/s, "
            "20 deg/s); multi-axis rows: the 3D position error norm (circle, helix) or the angle error norm "
            "(tilt). *Ideal*: the nominal simulation. *Hardware-like*: the same with the imperfections of "
            "`magbot6d.experiments.hardware_like` (tilt play per belt stage, two belts for α and one for β, "
            "end-stop compliance, mover lag, mover position and flight-height noise).",
        ),
        (
            "Hardware-like profile",
            f"mover lag {prof['mover_lag_ms']:.3f} ms, mover x-y noise {prof['mover_noise_mm']:.4f} mm, flight-height "
            f"noise {prof['mover_z_noise_mm']:.4f} mm, play {prof['belt_play_deg']:.3f} deg per belt "
            f"(α {prof['alpha_play_deg']:.3f} deg, β {prof['beta_play_deg']:.3f} deg).\n\n" + ident_text,
        ),
        (
            "Accuracy (mean abs. error ± std)",
            markdown_table(
                ["Row", "kind", "Ideal sim", "Hardware-like sim", "Paper (hardware)", "HW-like / paper"], table
            ),
        ),
        (
            "Orderings",
            f"Holds when the worse row's MAE is at least {ORDERING_MARGIN:.2f} times the better one's (ratio in "
            "brackets).\n\n" + markdown_table(["ordering", "paper", "ideal sim", "hardware-like sim"], order_rows),
        ),
        ("Set vs actual", "\n\n".join(plots)),
    ]
    write_markdown(out_dir / "report.md", "magbot6d experiment accuracy", sections)
