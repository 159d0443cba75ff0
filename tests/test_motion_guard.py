"""Guard: each violation kind raises GuardViolation with the first offending time, limit and value."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d.errors import GuardViolation
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.guard import check_trajectory
from magbot6d.motion.motions import circle_sine_z, tilt_cos_sin
from magbot6d.motion.timing import point_to_point
from magbot6d.motion.trajectory import PlatformTrajectory, concatenate

BASE = np.array([0.48, 0.36, 0.24, 0.0, 0.0, 0.0])


def _ramp(axis: int, rate: float, duration: float = 1.0, base: np.ndarray = BASE) -> PlatformTrajectory:
    """Constant-rate motion of one axis (no acceleration), sampled at 1 ms."""

    def f(t: np.ndarray):
        pose = np.repeat(base[None], t.shape[0], axis=0)
        pose[:, axis] += rate * t
        vel = np.zeros_like(pose)
        vel[:, axis] = rate
        return pose, vel, np.zeros_like(pose)

    return PlatformTrajectory.from_function(f, duration)


def test_valid_motions_pass() -> None:
    movers = check_trajectory(circle_sine_z(), LAB_PLANT)
    assert movers.position.shape[1:] == (2, 3)
    check_trajectory(tilt_cos_sin(), LAB_PLANT)


def test_z_limit_gives_first_time() -> None:
    traj = _ramp(2, 0.05)  # z from 240 mm up at 50 mm/s: crosses 280 mm at t = 0.8 s
    with pytest.raises(GuardViolation) as info:
        check_trajectory(traj, LAB_PLANT)
    err = info.value
    first = float(traj.time[np.argmax(traj.pose[:, 2] > LAB_PLANT.platform.z_max + 1e-12)])
    assert err.time == pytest.approx(first)
    assert err.time == pytest.approx(0.801, abs=1.5e-3)
    assert err.limit == "platform z" and err.bound == pytest.approx(0.280)
    assert err.value > 0.280


def test_tile_bounds() -> None:
    traj = _ramp(0, 0.4)  # x from 480 mm at 0.4 m/s: mover 2's footprint leaves the tiles
    with pytest.raises(GuardViolation) as info:
        check_trajectory(traj, LAB_PLANT)
    assert "tile" in info.value.limit or "bound" in info.value.limit
    half = 0.5 * LAB_PLANT.platform.mover_distance(0.24)
    x_out = LAB_PLANT.tiles.width - 0.5 * LAB_PLANT.mover.size_x - half  # platform x where mover 2 touches
    assert info.value.time == pytest.approx((x_out - 0.48) / 0.4, abs=2e-3)


def test_tilt_away_from_rotation_spot() -> None:
    traj = _ramp(3, math.radians(5.0))  # alpha at the plant centre: mover 1 yaw passes 10 deg at alpha 1.19 deg
    with pytest.raises(GuardViolation) as info:
        check_trajectory(traj, LAB_PLANT)
    alpha_limit = LAB_PLANT.platform.gear_ratio_alpha * LAB_PLANT.mover.yaw_max_anywhere
    assert info.value.time == pytest.approx(alpha_limit / math.radians(5.0), abs=2e-3)
    assert "yaw" in str(info.value) or "rotation" in str(info.value)


def test_mover_velocity_limit() -> None:
    traj = _ramp(0, 3.0, duration=0.01)
    with pytest.raises(GuardViolation) as info:
        check_trajectory(traj, LAB_PLANT)
    assert info.value.limit == "mover1 velocity"
    assert info.value.time == 0.0 and info.value.value == pytest.approx(3.0) and info.value.bound == 2.0


def test_mover_acceleration_limit() -> None:
    def f(t: np.ndarray):
        pose = np.repeat(BASE[None], t.shape[0], axis=0)
        acc = np.where(t >= 0.05, 12.0, 0.0)  # acceleration step to 12 m/s^2 at 50 ms (a step, too)
        pose[:, 1] += 0.5 * acc * (t - 0.05) ** 2
        vel, a = np.zeros_like(pose), np.zeros_like(pose)
        vel[:, 1] = acc * (t - 0.05)
        a[:, 1] = acc
        return pose, vel, a

    traj = PlatformTrajectory.from_function(f, 0.1)
    with pytest.raises(GuardViolation) as info:
        check_trajectory(traj, LAB_PLANT)
    assert info.value.limit.endswith("acceleration") and info.value.time == pytest.approx(0.05)


def test_setpoint_jump_between_pieces() -> None:
    a = point_to_point(BASE, BASE + np.array([0.02, 0, 0, 0, 0, 0]))
    b = PlatformTrajectory.dwell(BASE + np.array([0.03, 0, 0, 0, 0, 0]), 0.1)  # 10 mm away from a's end
    traj = concatenate([a, b])
    with pytest.raises(GuardViolation) as info:
        check_trajectory(traj, LAB_PLANT)
    assert "position step" in info.value.limit
    assert info.value.time == pytest.approx(traj.time[len(a)])
    assert info.value.value == pytest.approx(0.01)


def test_start_must_match_current_state() -> None:
    traj = point_to_point(BASE, BASE + np.array([0.05, 0, 0, 0, 0, 0]))
    movers = traj.movers(LAB_PLANT).position[0]
    check_trajectory(traj, LAB_PLANT, start=movers)
    off = movers.copy()
    off[1, 0] += 0.004
    with pytest.raises(GuardViolation) as info:
        check_trajectory(traj, LAB_PLANT, start=off)
    assert info.value.limit == "mover2 start" and info.value.value == pytest.approx(0.004)
    assert info.value.time == 0.0


def test_clearance_to_another_magbot() -> None:
    # MagBot A moves up in y towards MagBot B parked above it; their movers meet.
    a = _ramp(1, 0.2, duration=2.0, base=np.array([0.48, 0.12, 0.24, 0.0, 0.0, 0.0]))
    from magbot6d.geometry import Plant, TileLayout

    plant = Plant(tiles=TileLayout(columns=4, rows=4))
    b_movers = np.array(a.movers(plant).position[0])
    b_movers[:, 1] = 0.60
    with pytest.raises(GuardViolation) as info:
        check_trajectory(a, plant, other_magbots=[b_movers])
    gap_needed = plant.mover.size_y + plant.mover_clearance  # facing edges parallel (yaw 0)
    assert info.value.time == pytest.approx((0.60 - gap_needed - 0.12) / 0.2, abs=2e-3)
    assert "clearance" in info.value.limit


def test_start_checks_the_actual_movers_too() -> None:
    from magbot6d.backends.base import BackendState

    traj = point_to_point(BASE, BASE + np.array([0.05, 0, 0, 0, 0, 0]))
    setpoint = np.zeros((2, 6))
    setpoint[:, [0, 1, 5]] = traj.movers(LAB_PLANT).position[0]
    actual = setpoint.copy()
    check_trajectory(traj, LAB_PLANT, start=BackendState(0.0, actual, setpoint))
    actual[0, 1] -= 0.003  # mover 1 is 3 mm off its setpoint (e.g. pushed or landed)
    with pytest.raises(GuardViolation) as info:
        check_trajectory(traj, LAB_PLANT, start=BackendState(0.0, actual, setpoint))
    assert info.value.limit == "mover1 actual start" and info.value.value == pytest.approx(0.003)
