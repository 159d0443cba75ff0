"""Timing: sampled mover trajectories respect the limits; point-to-point moves reach them (time-optimal)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.paths import CircleSineZPath, HelixPath, TiltPath
from magbot6d.motion.timing import (
    MotionLimits,
    max_rate,
    mover_kinematic_signals,
    point_to_point,
    through_poses,
    time_path,
)

LIMITS = MotionLimits.from_plant(LAB_PLANT)
TILT = TiltPath((0.48, 0.24, 0.26349010432184095, math.pi / 4), math.radians(14), math.radians(14))


def _sampled_peaks(traj) -> dict[str, float]:  # type: ignore[no-untyped-def]
    """Independent check: mover rates by finite differences of the sampled IK positions."""
    pos = traj.movers(LAB_PLANT).position
    dt = traj.period
    vel = np.gradient(pos, dt, axis=0)
    acc = np.gradient(vel, dt, axis=0)
    return {
        "velocity": float(np.max(np.hypot(vel[..., 0], vel[..., 1]))),
        "acceleration": float(np.max(np.hypot(acc[..., 0], acc[..., 1]))),
        "yaw_velocity": float(np.max(np.abs(vel[..., 2]))),
        "yaw_acceleration": float(np.max(np.abs(acc[..., 2]))),
    }


def _assert_within(traj, limits: MotionLimits, slack: float = 1e-6) -> dict[str, float]:  # type: ignore[no-untyped-def]
    sig = mover_kinematic_signals(traj, LAB_PLANT)
    ratios = {name: float(np.max(sig[name])) / getattr(limits, name) for name in sig}
    for name, ratio in ratios.items():
        allowed = 1.02 if name.endswith("jerk") else 1.0 + slack
        assert ratio <= allowed, f"{traj.name}: {name} at {ratio:.4f} of its limit"
    fd = _sampled_peaks(traj)
    for name, value in fd.items():
        assert value <= getattr(limits, name) * 1.01, f"{traj.name}: finite-difference {name} {value}"
    return ratios


@pytest.mark.parametrize("path", [CircleSineZPath(), HelixPath(), TILT], ids=lambda p: p.name)
def test_fastest_time_law_reaches_but_keeps_limits(path) -> None:  # type: ignore[no-untyped-def]
    traj = time_path(path, LAB_PLANT, margin=1.0)
    ratios = _assert_within(traj, LIMITS)
    assert max(ratios.values()) > 0.97, ratios  # the binding limit is (nearly) reached
    assert np.allclose(traj.velocity[[0, -1]], 0.0) and np.allclose(traj.acceleration[[0, -1]], 0.0)
    assert np.allclose(traj.pose[-1], path.evaluate([path.length])[0][0])


def test_rate_scaling_is_exact() -> None:
    """Velocities scale with the rate, accelerations with its square (pure time scaling)."""
    path = CircleSineZPath()
    slow = time_path(path, rate=0.5)
    fast = time_path(path, rate=1.0)
    s = mover_kinematic_signals(slow)
    f = mover_kinematic_signals(fast)
    assert np.max(f["velocity"]) / np.max(s["velocity"]) == pytest.approx(2.0, rel=2e-3)
    assert np.max(f["acceleration"]) / np.max(s["acceleration"]) == pytest.approx(4.0, rel=5e-3)


def test_too_fast_rate_raises_with_the_fastest() -> None:
    fastest = max_rate(HelixPath())
    with pytest.raises(ConfigError, match="fastest admissible"):
        time_path(HelixPath(), rate=1.1 * fastest)


def test_user_limits_are_lower_only() -> None:
    lim = MotionLimits.paper_single_axis()
    assert lim.velocity == 0.5 and lim.yaw_velocity == pytest.approx(math.radians(20))
    with pytest.raises(ConfigError):
        MotionLimits.from_plant(LAB_PLANT, velocity=3.0)


def test_point_to_point_x_is_time_optimal() -> None:
    start = (0.40, 0.36, 0.24, 0.0, 0.0, 0.0)
    end = (0.60, 0.36, 0.24, 0.0, 0.0, 0.0)
    traj = point_to_point(start, end)
    ratios = _assert_within(traj, LIMITS)
    # A translation maps linearly onto the movers: ruckig's profile is at its limits there.
    assert ratios["acceleration"] == pytest.approx(1.0, abs=1e-6)
    assert ratios["jerk"] == pytest.approx(1.0, abs=1e-3)
    assert np.allclose(traj.pose[0], start) and np.allclose(traj.pose[-1], end)
    assert np.allclose(traj.velocity[[0, -1]], 0.0)
    # A long move reaches the speed limit too.
    long = point_to_point(start, (0.48, 0.10, 0.24, 0, 0, 0), limits=MotionLimits.paper_single_axis())
    assert _assert_within(long, MotionLimits.paper_single_axis())["velocity"] == pytest.approx(1.0, abs=1e-6)


def test_point_to_point_yaw_axis_reaches_yaw_limit() -> None:
    lim = MotionLimits.paper_single_axis()
    start = (0.48, 0.24, 0.26349010432184095, -0.2, 0.0, math.pi / 4)
    end = (0.48, 0.24, 0.26349010432184095, 0.2, 0.0, math.pi / 4)
    traj = point_to_point(start, end, limits=lim)
    ratios = _assert_within(traj, lim)
    assert ratios["yaw_velocity"] == pytest.approx(1.0, abs=1e-6)


def test_point_to_point_mixed_move_keeps_limits() -> None:
    traj = point_to_point((0.40, 0.30, 0.21, 0.0, 0.0, -0.1), (0.55, 0.42, 0.275, 0.0, 0.0, 0.15))
    ratios = _assert_within(traj, LIMITS)
    assert max(ratios.values()) > 0.3


def test_through_poses_joins_at_rest() -> None:
    poses = [(0.40, 0.30, 0.24, 0, 0, 0), (0.50, 0.30, 0.24, 0, 0, 0), (0.50, 0.40, 0.25, 0, 0, 0)]
    traj = through_poses(poses, dwell=0.05)
    _assert_within(traj, LIMITS)
    assert np.allclose(traj.pose[-1], poses[-1])
    assert len(traj.segments) == 4
