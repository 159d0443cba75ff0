"""Tracking accuracy in simulation: the paper's multi-axis motions and single-axis sweeps, closed loop.

Each motion is timed to the movers' limits, run on a fresh MuJoCo simulation through ``SimBackend`` (XPlanar-like
PID with velocity and acceleration feed-forward, plus the MagBot's inverse-dynamics wrench feed-forward of
``magbot6d.motion.feedforward`` unless ``--no-wrench-feedforward``; alpha/beta parameter set 1, 1 ms cycle) and
evaluated as in the paper: mean absolute error +- standard deviation of set minus actual platform pose (mm,
deg). Target (issue 4): <= 0.05 mm and <= 0.05 deg on every axis.

Also a study of what costs accuracy in the simulated plant: platform y error against the lateral acceleration
(perpendicular to the mover line), for the y sweep and the helix, with and without the wrench feed-forward.

    python benchmarks/bench_tracking.py            # tables
    python benchmarks/bench_tracking.py --json     # one JSON object on stdout
    python benchmarks/bench_tracking.py --quick    # fewer sweep positions, no study
    python benchmarks/bench_tracking.py --paper    # the paper's full single-axis protocol (minutes)
    python benchmarks/bench_tracking.py --no-wrench-feedforward   # the drives' own feed-forward only
    python benchmarks/bench_tracking.py --no-study # the motions and sweeps only
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from typing import Any

import numpy as np

from magbot6d.experiments.tracking import TRACKING_AXES, record_errors
from magbot6d.kinematics import AXES
from magbot6d.motion.motions import (
    MULTI_AXIS_MOTIONS,
    PAPER_SWEEP_COUNTS,
    helix,
    multi_axis_motion,
    single_axis_sweep,
)
from magbot6d.motion.run import RunRecord, run
from magbot6d.motion.timing import MotionLimits, mover_peaks
from magbot6d.motion.trajectory import PlatformTrajectory

TARGET = {"mm": 0.05, "deg": 0.05}
KEY = dict(zip(AXES, TRACKING_AXES, strict=True))
WRENCH_FF = True
"""Whether the runs feed the MagBot's inverse dynamics forward (``--no-wrench-feedforward`` clears it)."""


def run_simulated(trajectory: PlatformTrajectory, wrench_feedforward: bool | None = None) -> RunRecord:
    """``magbot6d.experiments.tracking.run_simulated`` with the wrench feed-forward switch."""
    from magbot6d.backends.sim import SimBackend
    from magbot6d.sim import Simulation

    simulation = Simulation(param_set=1, timestep=trajectory.period)
    simulation.reset(trajectory.start_pose)
    flag = WRENCH_FF if wrench_feedforward is None else wrench_feedforward
    backend = SimBackend(simulation, cycle_period=trajectory.period, wrench_feedforward=flag)
    try:
        return run(trajectory, backend)
    finally:
        backend.close()


def _passes(metrics: dict[str, dict[str, float]], keys: tuple[str, ...] = TRACKING_AXES) -> bool:
    return all(metrics[k]["mae"] <= TARGET[k.rsplit("_", 1)[1]] for k in keys)


def multi_axis() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for name in MULTI_AXIS_MOTIONS:
        traj = multi_axis_motion(name)
        started = time.perf_counter()
        record = run_simulated(traj)
        metrics = record_errors(record, name)
        out[name] = {
            "metrics": metrics,
            "duration_s": traj.duration,
            "wall_s": time.perf_counter() - started,
            "peak_mover_acceleration_m_s2": mover_peaks(traj).acceleration,
            "pass": _passes(metrics),
        }
    return out


def single_axis(quick: bool, paper: bool = False) -> dict[str, Any]:
    out: dict[str, Any] = {}
    limits = MotionLimits.paper_single_axis()
    for axis in AXES:
        count = PAPER_SWEEP_COUNTS[axis] if paper else (1 if quick else None)
        repeats = 10 if paper else (1 if quick else 2)
        traj = single_axis_sweep(axis, count=count, repeats=repeats, limits=limits)
        started = time.perf_counter()
        record = run_simulated(traj)
        metrics = record_errors(record, "sweep *")
        out[axis] = {
            "swept": metrics[KEY[axis]],
            "metrics": metrics,
            "duration_s": traj.duration,
            "wall_s": time.perf_counter() - started,
            "positions": sum(1 for s in traj.segments if s.name.startswith("sweep ")),
            "repeats": repeats,
            "pass_swept_axis": _passes(metrics, (KEY[axis],)),
            "pass_all_axes": _passes(metrics),
        }
    return out


def lateral_study() -> dict[str, Any]:
    """Platform y error against lateral acceleration (mover line along x), wrench feed-forward on and off."""
    sweeps = []
    for acc in (0.25, 0.5, 1.0, 2.0, 5.0, 10.0):
        limits = MotionLimits.from_plant(velocity=0.5, yaw_velocity=math.radians(20), acceleration=acc)
        traj = single_axis_sweep("y", count=1, repeats=1, limits=limits)
        for ff in (False, True):
            m = record_errors(run_simulated(traj, ff), "sweep *")
            sweeps.append({"acceleration_m_s2": acc, "wrench_ff": ff, "y_mm": m["y_mm"], "alpha_deg": m["alpha_deg"]})
    helices = []
    for speed in (0.15, 0.25, 0.35, 0.6, 1.0):
        traj = helix(speed=speed)
        for ff in (False, True):
            m = record_errors(run_simulated(traj, ff), "helix")
            helices.append(
                {
                    "speed": speed,
                    "wrench_ff": ff,
                    "peak_platform_lateral_acceleration_m_s2": float(np.abs(traj.acceleration[:, 1]).max()),
                    "y_mm": m["y_mm"],
                    "alpha_deg": m["alpha_deg"],
                    "worst_mm": max(m[k]["mae"] for k in ("x_mm", "y_mm", "z_mm")),
                    "worst_deg": max(m[k]["mae"] for k in ("alpha_deg", "beta_deg", "gamma_deg")),
                }
            )
    return {"y_sweep": sweeps, "helix": helices}


def _print(result: dict[str, Any]) -> None:
    def cell(m: dict[str, float]) -> str:
        return f"{m['mae']:.4f} ± {m['std']:.4f}"

    print("Multi-axis motions (mean abs. error ± std; x, y, z, norm in mm; alpha, beta, gamma in deg)")
    print(
        f"{'motion':<15}{'sim s':>7}  "
        + "  ".join(f"{k.split('_')[0]:>17}" for k in TRACKING_AXES)
        + f"  {'3D norm mm':>17}  pass"
    )
    for name, r in result["multi_axis"].items():
        m = r["metrics"]
        print(
            f"{name:<15}{r['duration_s']:>7.1f}  "
            + "  ".join(f"{cell(m[k]):>17}" for k in TRACKING_AXES)
            + f"  {cell(m['position_norm_mm']):>17}  {'yes' if r['pass'] else 'NO'}"
        )
    print("\nSingle-axis sweeps (paper protocol: 0.5 m/s, 20 deg/s; error of the swept axis, and the worst other)")
    print(f"{'axis':<7}{'positions':>10}{'sim s':>8}  {'swept axis':>22}  {'worst other axis':>30}  pass")
    for axis, r in result["single_axis"].items():
        unit = KEY[axis].rsplit("_", 1)[1]
        others = [k for k in TRACKING_AXES if k != KEY[axis]]
        worst = max(others, key=lambda k: r["metrics"][k]["mae"] / TARGET[k.rsplit("_", 1)[1]])
        print(
            f"{axis:<7}{r['positions']:>10}{r['duration_s']:>8.1f}  {cell(r['swept']) + ' ' + unit:>22}  "
            f"{worst + ' ' + cell(r['metrics'][worst]):>30}  "
            f"{'yes' if r['pass_swept_axis'] else 'NO'}{'' if r['pass_all_axes'] else ' (not all axes)'}"
        )
    study = result.get("lateral_study")
    if study:
        print("\nWhat costs accuracy: platform y error vs lateral acceleration (mover line along x)")
        for row in study["y_sweep"]:
            print(
                f"  y sweep, mover acceleration limit {row['acceleration_m_s2']:>5.2f} m/s^2, wrench ff "
                f"{'on ' if row['wrench_ff'] else 'off'}: y {cell(row['y_mm'])} mm, alpha {cell(row['alpha_deg'])} deg"
            )
        for row in study["helix"]:
            print(
                f"  helix speed {row['speed']:.2f} (peak lateral {row['peak_platform_lateral_acceleration_m_s2']:.2f}"
                f" m/s^2), wrench ff {'on ' if row['wrench_ff'] else 'off'}: y {cell(row['y_mm'])} mm, "
                f"alpha {cell(row['alpha_deg'])} deg; worst axis {row['worst_mm']:.4f} mm, {row['worst_deg']:.4f} deg"
            )
    print(
        f"\ntarget: <= {TARGET['mm']} mm and <= {TARGET['deg']} deg mean absolute error; wrench feed-forward "
        f"{'on' if result['wrench_feedforward'] else 'off'}; runtime {result['runtime_s']:.1f} s"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--quick", action="store_true", help="one position per sweep, one repeat, no study")
    parser.add_argument(
        "--paper", action="store_true", help="the paper's sweep counts and 10 repeats (about 3100 s simulated)"
    )
    parser.add_argument(
        "--no-study", action="store_true", help="skip the lateral-acceleration study (it runs both feed-forwards)"
    )
    parser.add_argument(
        "--no-wrench-feedforward",
        action="store_true",
        help="the drives' own feed-forward only (no MagBot inverse dynamics); the study runs both anyway",
    )
    args = parser.parse_args(argv)
    global WRENCH_FF
    WRENCH_FF = not args.no_wrench_feedforward
    started = time.perf_counter()
    result: dict[str, Any] = {
        "target": TARGET,
        "wrench_feedforward": WRENCH_FF,
        "multi_axis": multi_axis(),
        "single_axis": single_axis(args.quick, args.paper),
    }
    if not (args.quick or args.no_study):
        result["lateral_study"] = lateral_study()
    result["runtime_s"] = time.perf_counter() - started
    if args.json:
        json.dump(result, sys.stdout)
        sys.stdout.write("\n")
    else:
        _print(result)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
