"""PlatformTrajectory: construction, joins, interpolation, movers and setpoints; path derivatives."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT
from magbot6d.kinematics import inverse_kinematics_batch
from magbot6d.motion.paths import CircleSineZPath, HelixPath, LinePath, TiltPath
from magbot6d.motion.trajectory import PlatformTrajectory, concatenate

BASE = np.array([0.48, 0.36, 0.24, 0.0, 0.0, 0.0])


def _line_x(duration: float = 0.5, speed: float = 0.1) -> PlatformTrajectory:
    def f(t: np.ndarray):
        pose = np.repeat(BASE[None], t.shape[0], axis=0)
        pose[:, 0] += speed * t
        vel = np.zeros_like(pose)
        vel[:, 0] = speed
        return pose, vel, np.zeros_like(pose)

    return PlatformTrajectory.from_function(f, duration, name="line")


def test_from_function_samples_at_fixed_period() -> None:
    traj = _line_x(0.5)
    assert len(traj) == 501
    assert traj.period == pytest.approx(0.001)
    assert traj.duration == pytest.approx(0.5)
    assert traj.pose[-1, 0] == pytest.approx(0.48 + 0.05)
    assert traj.segments[0] == ("line", 0, 501)
    with pytest.raises(ValueError):
        traj.pose[0, 0] = 1.0  # read-only


def test_rejects_bad_inputs() -> None:
    with pytest.raises(ConfigError):
        PlatformTrajectory(np.array([0.0, 0.001, 0.003]), np.zeros((3, 6)), np.zeros((3, 6)), np.zeros((3, 6)))
    with pytest.raises(ConfigError):
        PlatformTrajectory(np.array([0.0]), np.full((1, 6), np.nan), np.zeros((1, 6)), np.zeros((1, 6)))
    with pytest.raises(ConfigError):
        PlatformTrajectory.dwell(BASE, 0.0105)


def test_concatenate_and_hold_keep_time_and_segments() -> None:
    a = _line_x(0.2)
    b = PlatformTrajectory.dwell(a.end_pose, 0.1, name="rest")
    joined = concatenate([a, b], name="both")
    assert len(joined) == len(a) + len(b)
    assert np.allclose(np.diff(joined.time), 0.001)
    assert joined.segment("rest") == slice(len(a), len(a) + len(b))
    held = a.hold(0.05)
    assert held.duration == pytest.approx(0.25)
    assert np.allclose(held.pose[len(a) :], a.end_pose)


def test_sample_is_exact_for_quintics() -> None:
    coeffs = np.array([0.48, 0.3, -0.8, 1.1, 0.5, -0.7])

    def f(t: np.ndarray):
        p = np.polynomial.Polynomial(coeffs)
        pose = np.repeat(BASE[None], t.shape[0], axis=0)
        vel, acc = np.zeros_like(pose), np.zeros_like(pose)
        pose[:, 1], vel[:, 1], acc[:, 1] = p(t), p.deriv()(t), p.deriv(2)(t)
        return pose, vel, acc

    coarse = PlatformTrajectory.from_function(f, 1.0, period=0.1)
    t = np.linspace(0.0, 1.0, 77)
    pose, vel, acc = coarse.sample(t)
    p = np.polynomial.Polynomial(coeffs)
    assert np.allclose(pose[:, 1], p(t), atol=1e-12)
    assert np.allclose(vel[:, 1], p.deriv()(t), atol=1e-10)
    assert np.allclose(acc[:, 1], p.deriv(2)(t), atol=1e-8)
    fine = coarse.resample(0.01)
    assert len(fine) == 101 and fine.period == pytest.approx(0.01)


def test_movers_and_setpoints() -> None:
    traj = _line_x(0.1)
    movers = traj.movers(LAB_PLANT)
    assert np.allclose(movers.position, inverse_kinematics_batch(traj.pose))
    assert np.allclose(movers.velocity[:, :, 0], 0.1)
    block = traj.to_setpoints(LAB_PLANT)
    assert block.position.shape == (len(traj), 2, 6)
    assert np.allclose(block.position[:, :, 2], LAB_PLANT.platform.flight_height)
    assert np.all(block.position[:, :, 3:5] == 0.0) and np.all(block.velocity[:, :, 2:5] == 0.0)
    assert np.allclose(block.position[:, :, [0, 1, 5]], movers.position)
    assert np.allclose(block.platform, traj.pose)


@pytest.mark.parametrize(
    "path",
    [
        CircleSineZPath(),
        HelixPath(),
        TiltPath((0.48, 0.24, 0.2635, math.pi / 4)),
        LinePath((0.4, 0.3, 0.22, 0.0, 0.0, 0.0), (0.5, 0.35, 0.26, 0.0, 0.0, 0.1)),
    ],
    ids=lambda p: p.name,
)
def test_path_derivatives_match_finite_differences(path) -> None:  # type: ignore[no-untyped-def]
    s = np.linspace(0.05, path.length - 0.05, 50)
    h = 1e-6
    _p, dp, ddp = path.evaluate(s)
    p_plus, dp_plus, _ = path.evaluate(s + h)
    p_minus, dp_minus, _ = path.evaluate(s - h)
    assert np.allclose((p_plus - p_minus) / (2 * h), dp, atol=1e-7)
    assert np.allclose((dp_plus - dp_minus) / (2 * h), ddp, atol=1e-6)


def test_concatenate_rejects_mixed_periods() -> None:
    a = PlatformTrajectory.dwell(BASE, 0.01, period=0.001)
    b = PlatformTrajectory.dwell(BASE, 0.01, period=0.002)
    with pytest.raises(ConfigError, match="resample"):
        concatenate([a, b])
    single = PlatformTrajectory.dwell(BASE, 0.0)
    assert concatenate([single, b]).period == pytest.approx(0.002)
