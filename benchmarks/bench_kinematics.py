"""Kinematics speed: scalar IK/FK microseconds per call and batched IK/FK poses per second.

Run alone: ``python benchmarks/bench_kinematics.py`` (readable lines with units) or ``--json`` (one JSON object
on stdout, nothing else). Figures are medians over repeats; targets (issue 2, a 2-core machine): scalar <= 3 us
per call, batched >= 20 million poses per second.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import statistics
import sys
import timeit
from collections.abc import Callable
from typing import Any

import numpy as np

from magbot6d import (
    forward_kinematics,
    forward_kinematics_batch,
    inverse_kinematics,
    inverse_kinematics_batch,
)
from magbot6d.geometry import Plant
from magbot6d.workspace import check_pose, check_pose_batch

_LAB = Plant()

SCALAR_TARGET_US = 3.0
BATCH_TARGET_POSES_PER_S = 20e6


def random_poses(n: int, seed: int = 0) -> np.ndarray:
    """(n, 6) poses spread over the whole mechanism workspace (m, rad)."""
    rng = np.random.default_rng(seed)
    return np.column_stack(
        [
            rng.uniform(0.0, 1.0, n),
            rng.uniform(0.0, 1.0, n),
            rng.uniform(0.205, 0.280, n),
            rng.uniform(-math.radians(14), math.radians(14), n),
            rng.uniform(-math.radians(14), math.radians(14), n),
            rng.uniform(-2 * math.pi, 2 * math.pi, n),
        ]
    )


def per_call_us(func: Callable[[], object], number: int, repeat: int) -> float:
    """Median time of one call over ``repeat`` runs of ``number`` calls, microseconds."""
    times = timeit.repeat(func, number=number, repeat=repeat)
    return statistics.median(times) / number * 1e6


def poses_per_second(func: Callable[[], object], n: int, repeat: int) -> float:
    """Median throughput of a batched call over ``n`` poses, poses per second."""
    func()  # warm up
    times = timeit.repeat(func, number=1, repeat=repeat)
    return n / statistics.median(times)


def run(n: int, number: int, repeat: int) -> dict[str, Any]:
    pose = (0.48, 0.36, 0.205, math.radians(0.5), math.radians(-0.5), math.radians(3.0))
    mover1, mover2 = inverse_kinematics(pose)
    poses = random_poses(n)
    movers = inverse_kinematics_batch(poses)
    lab_poses = np.tile(pose, (n, 1))
    results: dict[str, Any] = {
        "ik_scalar_us": per_call_us(lambda: inverse_kinematics(pose), number, repeat),
        "fk_scalar_us": per_call_us(lambda: forward_kinematics(mover1, mover2), number, repeat),
        "check_pose_lab_scalar_us": per_call_us(lambda: check_pose(pose, _LAB), max(number // 10, 1), repeat),
        "ik_batch_poses_per_s": poses_per_second(lambda: inverse_kinematics_batch(poses), n, repeat),
        "fk_batch_poses_per_s": poses_per_second(lambda: forward_kinematics_batch(movers), n, repeat),
        "check_pose_batch_lab_poses_per_s": poses_per_second(lambda: check_pose_batch(lab_poses, _LAB), n, repeat),
        "batch_size": n,
        "python": platform.python_version(),
        "numpy": np.__version__,
    }
    results["scalar_target_met"] = bool(
        results["ik_scalar_us"] <= SCALAR_TARGET_US and results["fk_scalar_us"] <= SCALAR_TARGET_US
    )
    results["batch_target_met"] = bool(
        min(results["ik_batch_poses_per_s"], results["fk_batch_poses_per_s"]) >= BATCH_TARGET_POSES_PER_S
    )
    return results


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    parser.add_argument("--n", type=int, default=100_000, help="poses per batched call (default 100000)")
    parser.add_argument("--number", type=int, default=20_000, help="scalar calls per repeat (default 20000)")
    parser.add_argument("--repeat", type=int, default=15, help="repeats; the median is reported (default 15)")
    args = parser.parse_args(argv)
    results = run(args.n, args.number, args.repeat)
    if args.json:
        print(json.dumps(results))
        return 0
    ok = "meets" if results["scalar_target_met"] else "MISSES"
    print(f"scalar IK                 {results['ik_scalar_us']:8.3f} us/call")
    print(f"scalar FK                 {results['fk_scalar_us']:8.3f} us/call   ({ok} target <= {SCALAR_TARGET_US} us)")
    print(f"check_pose, lab plant     {results['check_pose_lab_scalar_us']:8.3f} us/call")
    ok = "meets" if results["batch_target_met"] else "MISSES"
    print(f"batched IK ({args.n} poses) {results['ik_batch_poses_per_s'] / 1e6:8.2f} million poses/s")
    print(
        f"batched FK ({args.n} poses) {results['fk_batch_poses_per_s'] / 1e6:8.2f} million poses/s"
        f"   ({ok} target >= {BATCH_TARGET_POSES_PER_S / 1e6:.0f} million poses/s)"
    )
    print(f"check_pose_batch, lab     {results['check_pose_batch_lab_poses_per_s'] / 1e6:8.2f} million poses/s")
    print(f"(medians of {args.repeat} repeats; Python {results['python']}, numpy {results['numpy']})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
