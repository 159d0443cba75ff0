"""Physics of the simulation checked against analytic results: statics, step response, kinematics, tracking."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy import signal

from magbot6d import LAB_PLANT, PlatformGeometry, forward_kinematics
from magbot6d.control import STANDARD_GRAVITY, mover_tilt_inertia
from magbot6d.sim import Payload, SceneOptions, Simulation
from magbot6d.sim.scene import build_mover_scene

GEOMETRY = PlatformGeometry()
# FK of *measured* mover poses at the very edge of the workspace must not trip on sub-micrometre noise.
RELAXED = dataclasses.replace(
    GEOMETRY,
    z_min=GEOMETRY.z_min - 1e-4,
    z_max=GEOMETRY.z_max + 1e-4,
    alpha_max=GEOMETRY.alpha_max + 1e-4,
    beta_max=GEOMETRY.beta_max + 1e-4,
)
TILT = math.radians(14.0)


@pytest.fixture(scope="module")
def sim() -> Simulation:
    return Simulation()


@pytest.mark.parametrize("payloads", [(), (Payload(0.5, position=(0.04, -0.03)),), (Payload(2.0),)])
def test_weight_on_z_axes_equals_total_weight(payloads: tuple[Payload, ...]) -> None:
    sim = Simulation(payloads=payloads, param_set=2)
    sim.step(200)
    fz = sim.mover_wrenches()[:, 2].sum()
    payload = sum(p.mass for p in payloads)
    expected = (2 * LAB_PLANT.mover.mass + LAB_PLANT.platform.mass + payload) * STANDARD_GRAVITY
    assert fz == pytest.approx(expected, rel=2e-4)
    assert sim.model.ngravcomp == 0 and not sim.model.body_gravcomp.any()


def _tilt_step(param_set: int, timestep: float, seconds: float = 0.3) -> tuple[np.ndarray, np.ndarray]:
    """Bare mover, 1 mrad step of the alpha setpoint: (time, simulated alpha / step)."""
    model, index, _ = build_mover_scene(LAB_PLANT, param_set, SceneOptions(timestep=timestep))
    data = mujoco.MjData(model)
    zc = LAB_PLANT.platform.flight_height + 0.5 * LAB_PLANT.mover.height
    data.qpos[index.qpos : index.qpos + 7] = [0.36, 0.36, zc, 1.0, 0.0, 0.0, 0.0]
    data.mocap_pos[index.mocap] = [0.36, 0.36, zc]
    data.ctrl[index.ctrl[2] + 2] = LAB_PLANT.mover.mass * STANDARD_GRAVITY
    step = 1e-3
    data.mocap_quat[index.mocap] = [math.cos(step / 2), math.sin(step / 2), 0.0, 0.0]
    n = round(seconds / timestep)
    alpha = np.empty(n)
    for k in range(n):
        mujoco.mj_step(model, data)
        q = data.qpos[index.qpos + 3 : index.qpos + 7]
        alpha[k] = 2.0 * math.atan2(q[1], q[0]) / step
    return (np.arange(n) + 1) * timestep, alpha


def _pidt1_step(param_set: int, t: np.ndarray) -> np.ndarray:
    """Continuous model: I s^2 y = Kp (1 + 1/(Tn s)) (r - y) - Kp Tv s / (1 + T1 s) y (D on the measurement)."""
    model, _, gains = build_mover_scene(LAB_PLANT, param_set)
    del model
    a = gains.alpha
    inertia = mover_tilt_inertia(LAB_PLANT.mover)
    s = np.poly1d([1.0, 0.0])
    num = a.kp * np.poly1d([a.tn, 1.0]) * np.poly1d([a.t1, 1.0])
    den = inertia * s * s * a.tn * s * np.poly1d([a.t1, 1.0]) + num + a.kp * a.tv * a.tn * s * s
    _, y = signal.step(signal.lti(num.coeffs, den.coeffs), T=t)
    return np.asarray(y)


@pytest.mark.parametrize("param_set", [0, 1, 2])
def test_bare_mover_tilt_step_matches_pidt1_model(param_set: int) -> None:
    # At the driver's 250 us the MuJoCo realisation (PID actuator + filter node) follows the continuous PIDT1.
    t, alpha = _tilt_step(param_set, 0.00025)
    assert np.abs(alpha - _pidt1_step(param_set, t)).max() < 0.03
    # At 1 ms the one-step lag of the discrete loop shows, within 10 % of the step.
    t, alpha = _tilt_step(param_set, 0.001)
    assert np.abs(alpha - _pidt1_step(param_set, t)).max() < 0.10


def test_default_set_bare_mover_is_well_damped() -> None:
    _t, alpha = _tilt_step(0, 0.00025)
    overshoot = alpha.max() - 1.0
    assert 0.2 < overshoot < 0.4  # zeta 0.9 PD plus the integral's zero: about 30 %
    assert abs(alpha[-1] - 1.0) < 0.01


POSES = [
    (0.48, 0.36, 0.205, 0.0, 0.0, 0.0),
    (0.48, 0.36, 0.24, 0.0, 0.0, 0.0),
    (0.48, 0.36, 0.28, 0.0, 0.0, 0.0),
    (0.48, 0.36, 0.24, TILT, 0.0, 0.0),
    (0.48, 0.36, 0.24, 0.0, -TILT, 0.0),
    (0.48, 0.36, 0.205, -TILT, TILT, 0.5),
    (0.48, 0.36, 0.28, TILT, -TILT, -1.0),
    (0.50, 0.34, 0.28, -TILT, -TILT, 0.0),
    (0.48, 0.36, 0.205, TILT, TILT, math.pi),
]


@pytest.mark.parametrize("pose", POSES)
def test_static_platform_pose_matches_forward_kinematics(sim: Simulation, pose: tuple[float, ...]) -> None:
    sim.reset(pose)
    sim.step(200)
    measured = np.array(sim.platform_pose())
    movers = sim.mover_poses()
    fk = np.array(tuple(forward_kinematics(tuple(movers[0, [0, 1, 5]]), tuple(movers[1, [0, 1, 5]]), RELAXED)))
    for reference in (fk, np.array(pose)):
        assert np.abs(measured[:3] - reference[:3]).max() <= 0.02e-3
        assert np.abs(measured[3:] - reference[3:]).max() <= math.radians(0.01)


def _smooth(t: float, duration: float) -> tuple[float, float, float]:
    """0 -> 1 profile s(t) = (1 - cos(pi t / T)) / 2 and its two derivatives."""
    w = math.pi / duration
    return 0.5 * (1 - math.cos(w * t)), 0.5 * w * math.sin(w * t), 0.5 * w * w * math.cos(w * t)


def test_slow_move_is_tracked(sim: Simulation) -> None:
    start = np.array([0.40, 0.36, 0.22, 0.0, 0.0, 0.0])
    stroke = np.array([0.10, 0.05, 0.04, math.radians(8.0), math.radians(-6.0), 0.3])
    duration = 2.0
    sim.reset(start)
    worst_pos = worst_ang = 0.0
    while sim.time < duration:
        # The setpoint written before step() belongs to the instant the step starts from (sim.time).
        s, ds, dds = _smooth(sim.time, duration)
        sim.set_platform_target(start + s * stroke, ds * stroke, dds * stroke)
        sim.step()
        pose = start + _smooth(sim.time, duration)[0] * stroke
        measured = np.array(sim.platform_pose())
        worst_pos = max(worst_pos, float(np.abs(measured[:3] - pose[:3]).max()))
        worst_ang = max(worst_ang, float(np.abs(measured[3:] - pose[3:]).max()))
    assert worst_pos < 0.05e-3  # measured about 0.027 mm at 1 ms
    assert worst_ang < math.radians(0.02)


def test_circle_tracking_with_feed_forward_is_micrometres(sim: Simulation) -> None:
    from magbot6d.sim.render import circle_motion

    sim.reset(circle_motion(0.0)[0])
    errors = []
    while sim.time < 2.0:
        sim.set_platform_target(*circle_motion(sim.time))
        sim.step()
        if sim.time > 0.5:
            measured = np.array(sim.platform_pose())[:3]
            errors.append(np.linalg.norm(measured - np.array(circle_motion(sim.time)[0][:3])))
    assert np.mean(errors) < 0.02e-3


def test_platform_gamma_unwrapped_beyond_half_turn(sim: Simulation) -> None:
    pose = (0.48, 0.36, 0.24, 0.0, 0.0, 6.0)
    sim.reset(pose)
    assert sim.platform_pose().gamma == pytest.approx(6.0, abs=1e-4)
    assert sim.mover_poses()[:, 5] == pytest.approx([6.0, 6.0], abs=1e-4)


def _alpha_torque_p2p(param_set: int, payload_kg: float) -> float:
    """Peak-to-peak of mover 1's alpha torque over the last second of 3 s at rest (after a small kick)."""
    payloads = (Payload(payload_kg),) if payload_kg else ()
    s = Simulation(param_set=param_set, payloads=payloads, perturbation=0.005, seed=1)
    torque = s.record_wrenches(3000)[2000:, 0, 0, 3]
    return float(np.ptp(torque))


def test_hardware_observation_set0_rings_set2_is_quiet() -> None:
    # Not tuned for: the paper's hardware observation, emerging from the MagBot's inertia on the published
    # sets (SPEC.md section 3). Set 0 rings on mover 1's alpha torque, set 2 with 1 kg is still.
    assert _alpha_torque_p2p(0, 1.0) > 0.5
    assert _alpha_torque_p2p(2, 1.0) < 0.05


def test_full_platform_turn_is_followed_and_unwrapped(sim: Simulation) -> None:
    start = np.array([0.48, 0.36, 0.24, 0.0, 0.0, 0.0])
    duration = 3.0
    sim.reset(start)
    worst = 0.0
    while sim.time < duration:
        s, ds, dds = _smooth(sim.time, duration)
        turn = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0 * math.pi])
        sim.set_platform_target(start + s * turn, ds * turn, dds * turn)
        sim.step()
        gamma = start[5] + _smooth(sim.time, duration)[0] * 2.0 * math.pi
        worst = max(worst, abs(sim.platform_pose().gamma - gamma))
    assert sim.platform_pose().gamma == pytest.approx(2.0 * math.pi, abs=1e-3)
    assert worst < math.radians(0.05)


def test_payload_moment_flows_back_through_the_tilt_transmission() -> None:
    # An off-centre payload puts a tilt moment on the platform; by virtual work the mechanism hands
    # s * moment to the driving mover's yaw: beta = -s_b theta2 gives T_z2 = s_b m g x, alpha = -s_a theta1
    # gives T_z1 = -s_a m g y (the tilt moment about x of a weight at +y is -m g y).
    mass, offset = 0.5, 0.04
    g = LAB_PLANT.platform

    def yaw_torques(x: float, y: float) -> np.ndarray:
        s = Simulation(param_set=2, payloads=(Payload(mass, position=(x, y)),))
        s.step(300)
        return s.mover_wrenches()[:, 5]

    centre = yaw_torques(0.0, 0.0)
    along_x = yaw_torques(offset, 0.0) - centre
    along_y = yaw_torques(0.0, offset) - centre
    weight = mass * STANDARD_GRAVITY
    assert along_x[1] == pytest.approx(g.gear_ratio_beta * weight * offset, rel=0.05)
    assert abs(along_x[0]) < 0.002
    assert along_y[0] == pytest.approx(-g.gear_ratio_alpha * weight * offset, rel=0.05)
    assert abs(along_y[1]) < 0.002


def test_one_ms_setpoints_at_quarter_ms_control_with_extrapolation() -> None:
    # The driver runs 250 us, the PLC sends setpoints every 1 ms: extrapolating them with their velocity
    # (first-order hold) removes the staircase lag of a zero-order hold.
    from magbot6d.sim.render import circle_motion

    means = []
    for extrapolate in (False, True):
        s = Simulation(timestep=0.00025)
        s.reset(circle_motion(0.0)[0])
        errors = []
        while s.time < 1.0:
            s.set_platform_target(*circle_motion(s.time))
            s.step(4, extrapolate=extrapolate)
            if s.time > 0.4:
                measured = np.array(s.platform_pose())[:3]
                errors.append(np.linalg.norm(measured - np.array(circle_motion(s.time)[0][:3])))
        means.append(float(np.mean(errors)))
    assert means[1] < 0.015e-3
    assert means[1] < 0.5 * means[0]
