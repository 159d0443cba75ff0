"""02: the circle-plus-sine-z motion, timed to the movers' limits, guarded, run closed loop in simulation.

Run: ``python examples/02_simulate_circle.py`` (needs the ``sim`` extra). SI units in the code, mm and degrees in
the printout. Writes ``circle.csv`` (one row per 1 ms cycle, set and actual values) next to where you run it.
"""

from __future__ import annotations

from magbot6d.backends.sim import SimBackend
from magbot6d.experiments.tracking import format_accuracy, record_errors
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.guard import check_trajectory
from magbot6d.motion.motions import circle_sine_z
from magbot6d.motion.run import run
from magbot6d.motion.timing import MotionLimits, mover_peaks
from magbot6d.sim import Simulation


def main() -> None:
    # x = 480 + 80 cos t, y = 360 + 80 sin t, z = 240 + 30 sin 3.5t (mm), one turn, ramped in and out.
    trajectory = circle_sine_z(LAB_PLANT, turns=1.0, omega=1.0)
    peaks = mover_peaks(trajectory, LAB_PLANT)
    limits = MotionLimits.from_plant(LAB_PLANT)
    print(f"{trajectory.name}: {trajectory.duration:.2f} s, {len(trajectory)} setpoints at 1 ms")
    print(
        f"peak mover speed {peaks.velocity * 1e3:.0f} mm/s (limit {limits.velocity * 1e3:.0f}), "
        f"acceleration {peaks.acceleration:.2f} m/s^2 (limit {limits.acceleration:.0f})"
    )

    # The guard checks every sample (workspace, tiles, rotation spots, limits) before anything moves.
    check_trajectory(trajectory, LAB_PLANT)

    simulation = Simulation(LAB_PLANT, param_set=1)
    simulation.reset(trajectory.start_pose)
    backend = SimBackend(simulation)
    try:
        record = run(trajectory, backend, plant=LAB_PLANT)
    finally:
        backend.close()

    metrics = record_errors(record, trajectory.name)
    print("tracking (mean abs. error +- std):", format_accuracy(metrics))
    print(
        f"3D position error: {metrics['position_norm_mm']['mae']:.4f} +- {metrics['position_norm_mm']['std']:.4f} mm"
        " (paper, hardware: 0.643 +- 0.270 mm)"
    )
    path = record.save("circle.csv")
    print(f"wrote {path} ({len(record)} rows)")


if __name__ == "__main__":
    main()
