"""The paper's motions and single-axis protocol: shapes, ranges, limits, guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d.geometry import LAB_PLANT
from magbot6d.kinematics import AXES
from magbot6d.motion.guard import check_trajectory
from magbot6d.motion.motions import (
    MULTI_AXIS_MOTIONS,
    axis_range,
    multi_axis_motion,
    single_axis_sweep,
    sweep_plan,
    sweep_segments,
    tilt_spot,
)
from magbot6d.motion.timing import MotionLimits, mover_peaks


def test_tilt_spot_is_the_45_degree_diagonal() -> None:
    x, y, z, gamma = tilt_spot(LAB_PLANT)
    assert (x, y) == pytest.approx((0.48, 0.24)) and gamma == pytest.approx(math.pi / 4)
    assert LAB_PLANT.platform.mover_distance(z) == pytest.approx(0.240 * math.sqrt(2))
    assert z == pytest.approx(0.2635, abs=1e-4)


@pytest.mark.parametrize("name", MULTI_AXIS_MOTIONS)
def test_multi_axis_motions_are_safe_and_start_at_rest(name: str) -> None:
    traj = multi_axis_motion(name)
    check_trajectory(traj, LAB_PLANT)
    assert np.allclose(traj.velocity[[0, -1]], 0.0) and np.allclose(traj.acceleration[[0, -1]], 0.0)
    assert 2.0 < traj.duration < 25.0
    peaks = mover_peaks(traj)
    assert not peaks.violations(MotionLimits.from_plant(LAB_PLANT))


def test_circle_default_is_the_benchmark_form() -> None:
    traj = multi_axis_motion("circle_sine_z")
    mid = len(traj) // 2  # on the plateau the phase advances at 1 rad/s
    x, y, _z = traj.pose[mid, :3]
    assert math.hypot(x - 0.48, y - 0.36) == pytest.approx(0.08)
    assert traj.pose[:, 2].min() == pytest.approx(0.21, abs=1e-5) and traj.pose[:, 2].max() == pytest.approx(0.27)
    speed = math.hypot(*traj.velocity[mid, :2])
    assert speed == pytest.approx(0.08, rel=1e-3)


def test_axis_range_at_the_centre() -> None:
    lo, hi = axis_range((0.48, 0.36, 0.24, 0, 0, 0), "z", LAB_PLANT)
    assert (lo, hi) == pytest.approx((0.205, 0.280))
    lo, hi = axis_range((0.48, 0.36, 0.24, 0, 0, 0), "gamma", LAB_PLANT)
    assert hi == pytest.approx(math.radians(10.0), abs=1e-4) and lo == pytest.approx(-hi)


@pytest.mark.parametrize("axis", AXES)
def test_single_axis_sweep(axis: str) -> None:
    plan = sweep_plan(axis, LAB_PLANT, count=2 if axis not in ("alpha", "beta") else 1)
    traj = single_axis_sweep(axis, LAB_PLANT, count=len(plan.bases), repeats=2)
    i = AXES.index(axis)
    check_trajectory(traj, LAB_PLANT)
    sweeps = sweep_segments(traj)
    assert len(sweeps) == len(plan.bases)
    for seg, base, (lo, hi) in zip(sweeps, plan.bases, plan.ranges, strict=True):
        values = traj.pose[seg.start : seg.stop, i]
        assert values.min() == pytest.approx(lo) and values.max() == pytest.approx(hi)
        others = np.delete(traj.pose[seg.start : seg.stop], i, axis=1)
        assert np.allclose(others, np.delete(np.array(base), i))  # the other axes stay put
        # min -> max -> min twice: two maxima reached
        assert int(np.sum(np.isclose(values, hi) & ~np.isclose(np.roll(values, 1), hi))) == 2
    peaks = mover_peaks(traj)
    limits = MotionLimits.paper_single_axis()
    assert not [v for v in peaks.violations(limits) if not v.endswith("jerk")]
    assert max(peaks.velocity / limits.velocity, peaks.yaw_velocity / limits.yaw_velocity) == pytest.approx(1.0)


def test_sweep_between_tilt_spots_uses_a_yaw_free_transfer() -> None:
    traj = single_axis_sweep("alpha", LAB_PLANT, count=2, repeats=1)
    check_trajectory(traj, LAB_PLANT)  # a straight move between the spots would break the +-10 deg yaw rule
    transfer = traj.segment("transfer 1")
    movers = traj.movers(LAB_PLANT).position[transfer]
    assert np.abs(movers[:, :, 2]).min() < 1e-9  # passes through zero mover yaw
    bases = sweep_plan("alpha", LAB_PLANT, count=2).bases
    assert bases[0][:2] != bases[1][:2] and bases[0][5] != bases[1][5]  # differs in x-y and gamma


def test_transfer_is_direct_when_it_can_be() -> None:
    from magbot6d.motion.motions import transfer
    from magbot6d.motion.timing import point_to_point

    a, b = (0.40, 0.30, 0.24, 0, 0, 0), (0.55, 0.40, 0.25, 0, 0, 0.1)
    assert len(transfer(a, b)) == len(point_to_point(a, b))
