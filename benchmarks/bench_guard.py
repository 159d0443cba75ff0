"""Speed of the one guard: ``check_plan`` on 10 movers (5 MagBots riding on pairs) x 60 s at 1 kHz.

Plant: 8 x 6 tiles of 240 mm (1.92 m x 1.44 m). MagBot k rides in lane y_k = 144 + 288 k mm: its platform
runs x = 960 + 500 sin(w_k t + p_k), y = y_k + 50 cos(w_k t + p_k) mm (an ellipse; circles where the lanes allow
it), z = 240 + 20 sin(1.3 w_k t) mm, alpha and beta +-0.8 deg, so the mover distance changes all along and
neighbouring MagBots' bounding circles overlap much of the time (the exact footprint test runs on those rows).
The plan passes the guard; the figures are the median wall and CPU (process) time of ``check_plan`` over
repeats (CPU time is the steadier figure on a busy machine), the throughput in rows x movers per second, and
the share of one check spent in the pair clearances (``motion.clearance.check_clearance``). Target (issue 12):
well under 1 s for the full case.

    python benchmarks/bench_guard.py            # readable lines with units
    python benchmarks/bench_guard.py --json     # one JSON object on stdout, progress on stderr
    python benchmarks/bench_guard.py --quick    # 10 s of plan, 3 repeats
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import time
from typing import Any

import numpy as np

from magbot6d.cell import Cell, Plan
from magbot6d.geometry import Plant, TileLayout
from magbot6d.motion.clearance import check_clearance
from magbot6d.motion.guard import check_plan, trajectory_plan
from magbot6d.motion.trajectory import PlatformTrajectory

PLANT = Plant(tiles=TileLayout(8, 6), name="bench 8 x 6")
MAGBOTS = 5
PERIOD = 0.001
TARGET_S = 1.0
LANE = 0.288
"""Lane pitch in y, m: 5 lanes on 1.44 m."""
X_MID, X_AMPLITUDE, Y_RADIUS = 0.96, 0.5, 0.05
Z_MEAN, Z_AMPLITUDE = 0.240, 0.020
TILT = math.radians(0.8)


def _log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def magbot_trajectory(k: int, duration: float) -> PlatformTrajectory:
    """MagBot k's platform trajectory (see the module docstring), with exact rates."""
    w = 0.6 + 0.13 * k  # rad/s: 0.3-0.4 m/s along x
    p = 1.3 * k
    y0 = 0.5 * LANE + LANE * k
    wz, wa = 1.3 * w, 0.9 * w

    def f(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, c = np.sin(w * t + p), np.cos(w * t + p)
        sz, cz = np.sin(wz * t), np.cos(wz * t)
        sa, ca = np.sin(wa * t + p), np.cos(wa * t + p)
        pose = np.zeros((t.shape[0], 6))
        vel, acc = np.zeros_like(pose), np.zeros_like(pose)
        pose[:, 0], vel[:, 0], acc[:, 0] = X_MID + X_AMPLITUDE * s, X_AMPLITUDE * w * c, -X_AMPLITUDE * w * w * s
        pose[:, 1], vel[:, 1], acc[:, 1] = y0 + Y_RADIUS * c, -Y_RADIUS * w * s, -Y_RADIUS * w * w * c
        pose[:, 2], vel[:, 2], acc[:, 2] = Z_MEAN + Z_AMPLITUDE * sz, Z_AMPLITUDE * wz * cz, -Z_AMPLITUDE * wz**2 * sz
        pose[:, 3], vel[:, 3], acc[:, 3] = TILT * sa, TILT * wa * ca, -TILT * wa * wa * sa
        pose[:, 4], vel[:, 4], acc[:, 4] = TILT * ca, -TILT * wa * sa, -TILT * wa * wa * ca
        return pose, vel, acc

    return PlatformTrajectory.from_function(f, duration, PERIOD, name=f"magbot{k}")


def build(duration: float) -> tuple[Plan, Cell]:
    """The plan of 2 x MAGBOTS movers, every MagBot riding for the whole plan, and its cell."""
    trajectories = [magbot_trajectory(k, duration) for k in range(MAGBOTS)]
    plan, cell, _ = trajectory_plan(trajectories[0], PLANT, trajectories[1:])
    return plan, cell


def run(duration: float, repeat: int) -> dict[str, Any]:
    _log(f"building a plan of {2 * MAGBOTS} movers x {duration:g} s at {1 / PERIOD:g} Hz ...")
    t0 = time.perf_counter()
    plan, cell = build(duration)
    build_s = time.perf_counter() - t0
    _log(f"  {len(plan)} rows in {build_s:.2f} s; checking it once (it must pass) ...")
    summary = check_plan(plan, cell)  # raises GuardViolation if the benchmark's own plan is not valid
    times, cpu = [], []
    for i in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        check_plan(plan, cell)
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
        _log(f"  run {i + 1}/{repeat}: {times[-1]:.3f} s wall, {cpu[-1]:.3f} s CPU")
    c0 = time.process_time()
    check_clearance(plan.position[:, :, [0, 1, 5]], plan.magbots, plan.coupled, cell.plant)
    clearance_cpu = time.process_time() - c0
    _log(f"  pair clearances alone: {clearance_cpu:.3f} s CPU")
    median = statistics.median(times)
    cpu_median = statistics.median(cpu)
    samples = len(plan) * plan.mover_count
    return {
        "rows": len(plan),
        "movers": plan.mover_count,
        "magbots": plan.magbot_count,
        "duration_s": plan.duration,
        "period_s": plan.period,
        "plant": PLANT.name,
        "repeats": repeat,
        "check_median_s": median,
        "check_min_s": min(times),
        "check_max_s": max(times),
        "check_cpu_median_s": cpu_median,
        "clearance_cpu_s": clearance_cpu,
        "clearance_share": clearance_cpu / cpu_median if cpu_median > 0.0 else None,
        "rows_movers_per_s": samples / median,
        "rows_movers_per_cpu_s": samples / cpu_median if cpu_median > 0.0 else None,
        "build_s": build_s,
        "min_clearance_m": summary.min_clearance,
        "min_clearance_time_s": summary.min_clearance_time,
        "min_clearance_between": list(summary.min_clearance_between) if summary.min_clearance_between else None,
        "target_s": TARGET_S,
        "target_met": bool(min(median, cpu_median) < TARGET_S) if duration >= 60.0 else None,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout (progress on stderr)")
    parser.add_argument("--quick", action="store_true", help="10 s of plan and 3 repeats instead of 60 s and 7")
    parser.add_argument("--duration", type=float, default=None, help="plan length, s (default 60; 10 with --quick)")
    parser.add_argument("--repeat", type=int, default=None, help="repeats; the median is reported (default 7)")
    args = parser.parse_args(argv)
    duration = args.duration if args.duration is not None else (10.0 if args.quick else 60.0)
    repeat = args.repeat if args.repeat is not None else (3 if args.quick else 7)
    results = run(duration, max(repeat, 1))
    if args.json:
        print(json.dumps(results, allow_nan=False))
        return 0
    met = results["target_met"]
    verdict = "" if met is None else ("   (meets target < 1 s)" if met else "   (MISSES target < 1 s)")
    print(f"plan                 {results['movers']} movers, {results['magbots']} MagBots, {results['rows']} rows "
          f"({results['duration_s']:g} s at {1 / results['period_s']:g} Hz) on {results['plant']}")  # fmt: skip
    print(f"check_plan           {results['check_median_s']:8.3f} s   median of {results['repeats']}{verdict}")
    print(f"                     {results['check_min_s']:8.3f} s   fastest, {results['check_max_s']:.3f} s slowest")
    print(f"CPU time             {results['check_cpu_median_s']:8.3f} s   median; pair clearances alone "
          f"{results['clearance_cpu_s']:.3f} s ({100 * (results['clearance_share'] or 0):.0f} %)")  # fmt: skip
    print(f"throughput           {results['rows_movers_per_s'] / 1e6:8.3f} million rows x movers per second (wall)")
    gap = results["min_clearance_m"]
    if gap is not None:
        between = " and ".join(results["min_clearance_between"] or [])
        print(f"smallest clearance   {gap * 1e3:8.2f} mm   at t = {results['min_clearance_time_s']:.3f} s ({between})")
    print(f"(Python {results['python']}, numpy {results['numpy']}; plan built in {results['build_s']:.2f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
