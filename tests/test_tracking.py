"""Tracking metrics against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d.backends.replay import KinematicBackend
from magbot6d.errors import ConfigError
from magbot6d.experiments.tracking import pose_errors, record_errors, tracking_errors
from magbot6d.motion.run import run
from magbot6d.motion.timing import through_poses


def test_hand_computed_values() -> None:
    set_pose = np.zeros((4, 6))
    actual = np.zeros((4, 6))
    actual[:, 0] = [0.001, -0.001, 0.003, -0.003]  # |e| = 1, 1, 3, 3 mm: mean 2, std 1
    actual[:, 1] = [0.0, 0.0, 0.0, 0.004]  # 0, 0, 0, 4 mm: mean 1, std sqrt(3)
    actual[:, 2] = [0.0, 0.0, 0.0, 0.003]  # with y: norm of row 4 is 3-4-5 with x: (3, 4, 3) ...
    actual[:, 5] = np.radians([1.0, -2.0, 0.0, 1.0])  # mean 1 deg, std sqrt(0.5)
    m = tracking_errors(set_pose, actual)
    assert m["x_mm"]["mae"] == pytest.approx(2.0) and m["x_mm"]["std"] == pytest.approx(1.0)
    assert m["y_mm"]["mae"] == pytest.approx(1.0) and m["y_mm"]["std"] == pytest.approx(math.sqrt(3.0))
    assert m["gamma_deg"]["mae"] == pytest.approx(1.0) and m["gamma_deg"]["std"] == pytest.approx(math.sqrt(0.5))
    assert m["alpha_deg"]["mae"] == 0.0 and m["x_mm"]["max"] == pytest.approx(3.0)
    norms = np.array([1.0, 1.0, 3.0, math.sqrt(9 + 16 + 9)])
    assert m["position_norm_mm"]["mae"] == pytest.approx(norms.mean())
    assert m["position_norm_mm"]["std"] == pytest.approx(norms.std())
    assert m["rotation_norm_deg"]["mae"] == pytest.approx(1.0)


def test_angles_are_wrapped() -> None:
    set_pose = np.zeros((2, 6))
    set_pose[:, 5] = math.radians(179.5)
    actual = set_pose.copy()
    actual[:, 5] = [math.radians(-179.5), math.radians(179.5 + 360.0)]
    e = pose_errors(set_pose, actual)
    assert e[:, 5] == pytest.approx([1.0, 0.0], abs=1e-9)


def test_shapes_and_nan_raise() -> None:
    with pytest.raises(ConfigError):
        tracking_errors(np.zeros((3, 6)), np.zeros((2, 6)))
    with pytest.raises(ConfigError):
        tracking_errors(np.zeros((1, 6)), np.full((1, 6), np.nan))


def test_record_errors_by_segment() -> None:
    poses = [(0.42, 0.36, 0.24, 0, 0, 0), (0.52, 0.36, 0.24, 0, 0, 0)]
    traj = through_poses(poses, dwell=0.05, name="wp")
    record = run(traj, KinematicBackend(initial_pose=poses[0], lag=1))
    moving = record_errors(record, "wp[0]")
    resting = record_errors(record, "wp[0] dwell")
    # One cycle of lag: each error is the step the setpoint made in that cycle, so over the monotonic 100 mm move
    # the errors add up to the move's length and the mean is 100 mm / samples.
    rows = record.segment("wp[0]")
    assert moving["x_mm"]["mae"] == pytest.approx(100.0 / (rows.stop - rows.start), rel=1e-6)
    assert resting["x_mm"]["mae"] == pytest.approx(0.0, abs=1e-9)
    assert record_errors(record, "wp*")["x_mm"]["mae"] == pytest.approx(record_errors(record)["x_mm"]["mae"])
    with pytest.raises(ConfigError):
        record_errors(record, "nope")


# ---------------------------------------------------------------------------------------------- in simulation
@pytest.mark.parametrize(
    ("name", "options"),
    [("circle_sine_z", {"turns": 1.0}), ("helix", {"turns": 1.5}), ("tilt_cos_sin", {"turns": 0.75})],
)
def test_multi_axis_tracking_in_simulation(name: str, options: dict[str, float]) -> None:
    """A looser bound than the benchmark's 0.05 mm / 0.05 deg, on shortened motions."""
    pytest.importorskip("mujoco")
    pytest.importorskip("magbot6d.sim")
    from magbot6d.experiments.tracking import TRACKING_AXES, run_simulated
    from magbot6d.motion.motions import multi_axis_motion

    record = run_simulated(multi_axis_motion(name, **options))  # type: ignore[arg-type]
    metrics = record_errors(record, name)
    for key in TRACKING_AXES:
        assert metrics[key]["mae"] <= 0.2, (key, metrics[key])


@pytest.mark.parametrize("axis", ["x", "z", "gamma"])
def test_single_axis_sweeps_in_simulation(axis: str) -> None:
    """Shortened sweeps (one position, one repeat) at the paper's 0.5 m/s and 20 deg/s, loose bound."""
    pytest.importorskip("mujoco")
    pytest.importorskip("magbot6d.sim")
    from magbot6d.experiments.tracking import run_simulated
    from magbot6d.motion.motions import single_axis_sweep

    key = {"x": "x_mm", "z": "z_mm", "gamma": "gamma_deg"}[axis]
    record = run_simulated(single_axis_sweep(axis, count=1, repeats=1))
    assert record_errors(record, "sweep *")[key]["mae"] <= 0.2
