"""SimBackend over the MuJoCo Simulation: setpoint pairing, feed-forward, wrenches, clean stops."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")
sim_module = pytest.importorskip("magbot6d.sim")

from magbot6d.backends.base import Backend  # noqa: E402
from magbot6d.backends.sim import SimBackend  # noqa: E402
from magbot6d.errors import ConfigError  # noqa: E402
from magbot6d.motion.motions import circle_sine_z  # noqa: E402
from magbot6d.motion.run import run  # noqa: E402
from magbot6d.motion.timing import MotionLimits, point_to_point  # noqa: E402
from magbot6d.motion.trajectory import PlatformTrajectory  # noqa: E402

START = (0.40, 0.36, 0.24, 0.0, 0.0, 0.0)
END = (0.56, 0.36, 0.24, 0.0, 0.0, 0.0)


def _backend(pose=START, **kw) -> SimBackend:  # type: ignore[no-untyped-def]
    sim = sim_module.Simulation()
    sim.reset(pose)
    return SimBackend(sim, **kw)


def test_is_a_backend_and_holds_still() -> None:
    backend = _backend()
    assert isinstance(backend, Backend) and backend.measures_platform
    state = backend.current_state()
    assert np.allclose(state.mover_setpoint[:, [0, 1, 5]], np.array(state.mover_pose)[:, [0, 1, 5]], atol=1e-5)
    record = run(PlatformTrajectory.dwell(START, 0.2), backend)
    assert np.array_equal(record.time, np.arange(201) * 0.001)
    err = np.abs(record.platform_actual - record.platform_set)
    assert err[:, :3].max() < 5e-6  # m
    assert np.isfinite(record.mover_wrench).all()
    # The controllers carry the weight: total lift about (2 movers + MagBot) g.
    lift = record.mover_wrench[:, :, 2].sum(axis=1).mean()
    assert lift == pytest.approx((2 * 1.26 + 1.09) * 9.80665, rel=0.1)


def test_actual_and_set_belong_to_the_same_instant() -> None:
    """At 0.5 m/s a one-cycle mismatch would show as 0.5 mm of false error; the real lag is far below."""
    traj = point_to_point(START, END, limits=MotionLimits.paper_single_axis())
    record = run(traj, _backend())
    mover_err = np.abs(record.mover_actual[:, :, 0] - record.mover_set[:, :, 0])
    assert mover_err.max() < 0.1e-3  # measured about 0.046 mm; the shifted pairing gives 0.55 mm
    assert np.array_equal(record.mover_set, traj.to_setpoints().position)


def test_feed_forward_matters() -> None:
    traj = circle_sine_z(turns=0.5)
    with_ff = run(traj, _backend(traj.start_pose))
    without = run(traj, _backend(traj.start_pose, feed_forward=False))
    e_ff = np.abs(with_ff.mover_actual - with_ff.mover_set)[:, :, :2].mean()
    e_no = np.abs(without.mover_actual - without.mover_set)[:, :, :2].mean()
    assert e_no > 10 * e_ff


def test_cycle_must_be_whole_steps_and_several_steps_work() -> None:
    sim = sim_module.Simulation(timestep=0.0005)
    sim.reset(START)
    with pytest.raises(ConfigError):
        SimBackend(sim, cycle_period=0.00075)
    backend = SimBackend(sim, cycle_period=0.001)
    traj = point_to_point(START, END, limits=MotionLimits.paper_single_axis())
    record = run(traj, backend)
    assert np.abs(record.mover_actual[:, :, 0] - record.mover_set[:, :, 0]).max() < 0.1e-3


def test_stop_holds_and_close_is_idempotent() -> None:
    backend = _backend()
    backend.write_setpoints(point_to_point(START, END).to_setpoints())
    backend.stop()
    assert backend.pending() == 0 and backend.read_states() == []
    backend.close()
    backend.close()
