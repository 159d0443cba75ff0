"""The wrench feed-forward's load model: the MuJoCo-free NumPy model against the simulation's MuJoCo model.

For each of the paper's motions (x and y sweeps at one base pose, circle + sine z, helix, tilt cos/sin), empty and
with a 0.3 kg payload, at every 20 ms knot: the largest difference of A (the load per unit mover acceleration) and
of b (gravity and velocity terms, N or Nm) between ``magbot6d.mechanism.load.MagBotLoad`` and
``magbot6d.sim.dynamics.MagBotDynamics``, and of the fed-forward wrench of the whole motion. Then the cost: the
feed-forward of a 100-row block (what the simulation backend computes per queued block) and of a whole 18.85 s
motion, medians, both models in turn in one process.

    python benchmarks/bench_load_model.py            # table
    python benchmarks/bench_load_model.py --json     # one JSON object on stdout
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import sys
import time

import numpy as np


def agreement() -> dict[str, dict[str, float]]:
    """Largest differences per motion and payload (see the module docstring)."""
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.mechanism.load import MagBotLoad
    from magbot6d.motion.motions import multi_axis_motion, single_axis_sweep
    from magbot6d.motion.timing import MotionLimits
    from magbot6d.sim.dynamics import MagBotDynamics
    from magbot6d.sim.scene import Payload

    limits = MotionLimits.paper_single_axis()
    motions = [single_axis_sweep(axis, count=1, repeats=1, limits=limits) for axis in ("x", "y")]
    motions += [multi_axis_motion(name) for name in ("circle_sine_z", "helix", "tilt_cos_sin")]
    out: dict[str, dict[str, float]] = {}
    for tag, payloads in (("empty", ()), ("payload", (Payload(0.3, (0.02, -0.015), size=(0.04, 0.05, 0.06)),))):
        reference = MagBotDynamics.from_plant(LAB_PLANT, payloads)
        model = MagBotLoad(LAB_PLANT, payloads)
        for motion in motions:
            print(f"agreement: {tag} {motion.name}", file=sys.stderr)
            block = motion.to_setpoints()
            rows = np.arange(0, len(block), 20)
            pos, vel = block.position[rows][:, :, [0, 1, 5]], block.velocity[rows][:, :, [0, 1, 5]]
            a_ref, b_ref = reference.knots(pos, vel)
            a_new, b_new = model.knots(pos, vel)
            ff_ref, ff_new = reference.feedforward(block), model.feedforward(block)
            out[f"{tag}/{motion.name}"] = {
                "knots": len(rows),
                "a_max_abs_diff": float(np.abs(a_new - a_ref).max()),
                "a_max_abs": float(np.abs(a_ref).max()),
                "b_max_abs_diff": float(np.abs(b_new - b_ref).max()),
                "b_max_abs": float(np.abs(b_ref).max()),
                "feedforward_max_abs_diff": float(np.abs(ff_new - ff_ref).max()),
                "feedforward_max_abs": float(np.abs(ff_ref).max()),
            }
    return out


def cost(repeats: int) -> dict[str, dict[str, float]]:
    """Median wall time of ``feedforward`` on 100-row blocks and on a whole motion, ms, both models in turn."""
    from magbot6d.mechanism.load import MagBotLoad
    from magbot6d.motion.motions import circle_sine_z
    from magbot6d.sim.dynamics import MagBotDynamics

    full = circle_sine_z().to_setpoints()
    models = {"numpy": MagBotLoad(), "mujoco": MagBotDynamics.from_plant()}
    times: dict[str, dict[str, list[float]]] = {name: {"block_100_rows": [], "motion": []} for name in models}
    for i in range(repeats):
        block = full.slice(500 + 137 * i, 600 + 137 * i)
        for name, model in models.items():
            t = time.perf_counter()
            model.feedforward(block)
            times[name]["block_100_rows"].append(time.perf_counter() - t)
    for _ in range(max(1, repeats // 5)):
        for name, model in models.items():
            t = time.perf_counter()
            model.feedforward(full)
            times[name]["motion"].append(time.perf_counter() - t)
    return {
        name: {key: round(1e3 * statistics.median(values), 3) for key, values in entry.items()}
        | {"motion_rows": len(full)}
        for name, entry in times.items()
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--json", action="store_true", help="print one JSON object and nothing else")
    parser.add_argument("--repeats", type=int, default=15, help="timed 100-row blocks per model (default 15)")
    args = parser.parse_args()
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    agree = agreement()
    timing = cost(args.repeats)
    worst = {
        key: max(entry[key] for entry in agree.values())
        for key in ("a_max_abs_diff", "b_max_abs_diff", "feedforward_max_abs_diff")
    }
    report = {
        "agreement": agree,
        "worst": worst,
        "cost_ms": timing,
        "speedup_block_100_rows": round(timing["mujoco"]["block_100_rows"] / timing["numpy"]["block_100_rows"], 2),
        "speedup_motion": round(timing["mujoco"]["motion"] / timing["numpy"]["motion"], 2),
        "units": {"a": "N or Nm per m/s^2 or rad/s^2", "b": "N or Nm", "feedforward": "N or Nm", "cost_ms": "ms"},
        "load_average_1min": round(os.getloadavg()[0], 2),
    }
    if args.json:
        print(json.dumps(report))
        return
    print(f"{'motion':<28} {'knots':>6} {'|dA| max':>10} {'|dB| max N':>11} {'|dff| max N':>12}")
    for name, entry in agree.items():
        print(
            f"{name:<28} {entry['knots']:>6.0f} {entry['a_max_abs_diff']:>10.1e} {entry['b_max_abs_diff']:>11.1e} "
            f"{entry['feedforward_max_abs_diff']:>12.1e}"
        )
    for name, entry in timing.items():
        print(
            f"{name:>6}: {entry['block_100_rows']:.2f} ms per 100-row block, {entry['motion']:.1f} ms for the "
            f"{entry['motion_rows']:.0f}-row motion"
        )
    print(f"load average (1 min) {report['load_average_1min']}")


if __name__ == "__main__":
    main()
