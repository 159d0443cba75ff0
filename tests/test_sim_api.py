"""The Simulation API: state, determinism, guards, bad inputs, rates, parameter sets."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from magbot6d import ConfigError, Kinematics, OutOfWorkspace, Plant, SimulationError, TileLayout
from magbot6d.sim import Payload, SimState, Simulation, SimulationFailure


@pytest.fixture(scope="module")
def sim() -> Simulation:
    return Simulation()


def _drive(sim: Simulation, steps: int, t0: float = 0.0) -> np.ndarray:
    out = np.empty((steps, sim.model.nq))
    for k in range(steps):
        t = t0 + (k + 1) * sim.timestep
        pose = (0.48 + 0.03 * math.sin(2 * t), 0.36, 0.24 + 0.01 * math.sin(3 * t), 0.05 * math.sin(t), 0.0, 0.0)
        vel = (0.06 * math.cos(2 * t), 0.0, 0.03 * math.cos(3 * t), 0.05 * math.cos(t), 0.0, 0.0)
        sim.set_platform_target(pose, vel)
        sim.step()
        out[k] = sim.data.qpos
    return out


def test_state_restore_continues_bit_identically(sim: Simulation) -> None:
    sim.reset()
    _drive(sim, 100)
    state = sim.get_state()
    assert isinstance(state, SimState)
    first = _drive(sim, 150, t0=0.1)
    sim.reset((0.5, 0.3, 0.25, 0.1, 0.0, 0.0))  # go somewhere else entirely
    sim.set_param_set(0)
    sim.set_state(state)
    assert sim.param_set == 1
    second = _drive(sim, 150, t0=0.1)
    assert np.array_equal(first, second)


def test_same_seed_same_run_other_seed_other_run() -> None:
    runs = []
    for seed in (7, 7, 8):
        s = Simulation(seed=seed, perturbation=0.002)
        runs.append(_drive(s, 100))
    assert np.array_equal(runs[0], runs[1])
    assert not np.array_equal(runs[0], runs[2])


def test_default_run_is_deterministic_without_seed_effect() -> None:
    a, b = Simulation(seed=1), Simulation(seed=2)
    assert np.array_equal(_drive(a, 50), _drive(b, 50))


def test_unknown_param_set_raises() -> None:
    with pytest.raises(ConfigError, match="parameter set"):
        Simulation(param_set=3)


def test_set_param_set_changes_gains_bumplessly(sim: Simulation) -> None:
    sim.reset()
    before = sim.mover_wrenches()
    sim.set_param_set(2)
    try:
        assert sim.mover_params("alpha").kp == 22.0
        assert sim.mover_params("x").kp > 1e4  # N/m, designed axis untouched
        sim.step()
        assert np.abs(sim.mover_wrenches() - before).max() < 0.05
        with pytest.raises(ConfigError):
            sim.set_param_set(5)
    finally:
        sim.set_param_set(1)


@pytest.mark.parametrize(
    "pose",
    [
        (float("nan"), 0.36, 0.24, 0.0, 0.0, 0.0),
        (0.48, 0.36, 0.30, 0.0, 0.0, 0.0),
        (0.48, 0.36, 0.24, math.radians(15), 0.0, 0.0),
        (0.05, 0.36, 0.24, 0.0, 0.0, 0.0),
    ],
)
def test_bad_platform_target_raises_out_of_workspace(sim: Simulation, pose: tuple[float, ...]) -> None:
    with pytest.raises(OutOfWorkspace):
        sim.set_platform_target(pose)


def test_bad_mover_targets_raise(sim: Simulation) -> None:
    sim.reset()
    m1, m2 = sim.mover_poses()[:, [0, 1, 5]]
    with pytest.raises(OutOfWorkspace, match="finite"):
        sim.set_mover_targets(0, (math.nan, 0.3, 0.0), m2)
    with pytest.raises(OutOfWorkspace, match="apart"):
        sim.set_mover_targets(0, m1, (m1[0] + 0.1, m1[1], 0.0))
    with pytest.raises(OutOfWorkspace, match="heading"):
        sim.set_mover_targets(0, m1, (m2[0], m2[1], 2.5))
    with pytest.raises(OutOfWorkspace, match="velocity"):
        sim.set_mover_targets(0, m1, m2, velocity=np.zeros(3))
    with pytest.raises(ConfigError, match="magbot"):
        sim.set_mover_targets(1, m1, m2)
    with pytest.raises(OutOfWorkspace):
        sim.set_platform_target((0.48, 0.36, 0.24, 0.0, 0.0, 0.0), velocity=(math.inf,) * 6)


def test_mover_targets_move_the_platform(sim: Simulation) -> None:
    sim.reset()
    m1, m2 = sim.mover_poses()[:, [0, 1, 5]]
    shift = np.array([0.01, 0.0, 0.0])
    sim.set_mover_targets(0, m1 + shift, m2 + shift)
    sim.step(300)
    assert sim.platform_pose().x == pytest.approx(0.49, abs=1e-5)


def test_unstable_gain_raises_with_time_and_body(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)  # MuJoCo logs its warnings to MUJOCO_LOG.TXT in the working directory
    s = Simulation()
    actuator = s.index.magbots[0].movers[0].actuators[0]
    s.model.actuator_biasprm[actuator, 1] = -1e8  # Kp = 1e8 N/m explicit at 1 ms: diverges
    s.model.actuator_forcerange[actuator] = (-1e12, 1e12)
    with pytest.raises(SimulationError, match=r"t = 0\.\d+ s, body 'magbot0/mover1/mover'") as failure:
        s.step(500)
    assert isinstance(failure.value, SimulationFailure)
    assert failure.value.body == "magbot0/mover1/mover" and 0.0 < failure.value.time < 0.5


def test_nan_control_raises_simulation_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(tmp_path)
    s = Simulation()
    s.data.ctrl[:] = math.nan
    with pytest.raises(SimulationError, match="BADCTRL"):
        s.step()


def test_scalar_mover_rates_equal_kinematics_batch(sim: Simulation) -> None:
    rng = np.random.default_rng(3)
    kin = Kinematics()
    for _ in range(20):
        pose = np.array([0.48, 0.36, rng.uniform(0.21, 0.275), *rng.uniform(-0.2, 0.2, 2), rng.uniform(-3, 3)])
        vel, acc = rng.normal(size=6), rng.normal(size=6)
        flat = sim._mover_rates(pose, vel, acc)
        v, a = kin.mover_rates_batch(pose[None], vel[None], acc[None])
        assert np.allclose(flat[:6], v[0].ravel(), rtol=1e-12, atol=1e-12)
        assert np.allclose(flat[6:], a[0].ravel(), rtol=1e-12, atol=1e-12)


def test_readings_have_documented_shapes(sim: Simulation) -> None:
    sim.reset()
    assert sim.mover_poses().shape == (2, 6)
    assert sim.mover_velocities().shape == (2, 6)
    assert sim.mover_wrenches().shape == (2, 6)
    assert sim.mover_poses()[:, 2] == pytest.approx([0.001, 0.001], abs=2e-6)
    log = sim.record_wrenches(5)
    assert log.shape == (5, 1, 2, 6)
    assert sim.time == pytest.approx(5 * sim.timestep)


def test_two_magbots_on_a_larger_layout() -> None:
    plant = Plant(tiles=TileLayout(columns=8, rows=4))
    s = Simulation(plant=plant, magbots=2, payloads=(Payload(0.5, magbot=1),))
    poses = s.default_poses()
    assert poses[0].x != poses[1].x
    for b in range(2):
        assert np.array(s.platform_pose(b))[:3] == pytest.approx(np.array(poses[b])[:3], abs=2e-5)
    fz = [s.mover_wrenches(b)[:, 2].sum() for b in range(2)]
    assert fz[1] - fz[0] == pytest.approx(0.5 * 9.80665, rel=1e-3)
    with pytest.raises(ConfigError):
        Simulation(payloads=(Payload(0.5, magbot=1),))


def test_quarter_millisecond_control_period() -> None:
    s = Simulation(timestep=0.00025)
    s.step(400)
    assert s.platform_pose().z == pytest.approx(0.24, abs=2e-5)
    with pytest.raises(ConfigError, match="timestep"):
        Simulation(timestep=0.01)
    # Set 0's 1 ms derivative filter is not resolved by a 2 ms step.
    with pytest.raises(ConfigError, match="T1"):
        Simulation(timestep=0.002, param_set=0)
    slow = Simulation(timestep=0.002, param_set=1, settle_time=0.0)
    with pytest.raises(ConfigError, match="T1"):
        slow.set_param_set(0)


def test_simulation_cannot_be_pickled(sim: Simulation) -> None:
    import pickle

    with pytest.raises(TypeError, match="get_state"):
        pickle.dumps(sim)


def test_mover_velocities_follow_the_feed_forward(sim: Simulation) -> None:
    from magbot6d.sim.render import circle_motion

    sim.reset(circle_motion(0.0)[0])
    while sim.time < 0.5:
        sim.set_platform_target(*circle_motion(sim.time))
        sim.step()
    pose, vel, acc = circle_motion(sim.time)
    expected = np.array(sim._mover_rates(pose, vel, acc)[:6]).reshape(2, 3)
    measured = sim.mover_velocities()
    assert measured[:, :2] == pytest.approx(expected[:, :2], abs=1e-3)  # m/s
    assert measured[:, 5] == pytest.approx(expected[:, 2], abs=1e-3)  # rad/s (level movers: yaw rate)


def test_reading_the_platform_does_not_change_the_run() -> None:
    a, b = Simulation(), Simulation()
    for _ in range(50):
        for s in (a, b):
            s.set_platform_target((0.482, 0.36, 0.242, 0.01, 0.0, 0.0))
            s.step()
        a.platform_pose()
    assert np.array_equal(a.data.qpos, b.data.qpos)
