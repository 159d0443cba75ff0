"""PlatformReach: action scaling and interpolation, rewards, termination/truncation rules, tracking, options."""

from __future__ import annotations

import math

import numpy as np
import pytest

from magbot6d.envs import PlatformReachEnv, RateLimits, ReachReward, TargetRange
from magbot6d.envs.base import pose_error
from magbot6d.errors import ConfigError, SimulationError
from magbot6d.workspace import check_pose

UP = np.array([0, 0, 1, 0, 0, 0], dtype=np.float32)
HOLD = np.zeros(6, dtype=np.float32)


def _p_action(env: PlatformReachEnv, obs: np.ndarray, gain: float = 0.1) -> np.ndarray:
    """A proportional controller on the target error, in action units (gain per step: 10 rad/s at 0.1;
    much higher gains fight the movers' own loops and end in a simulation failure)."""
    error = obs[env.observation_layout["target_error"]]
    return np.clip(gain * error / np.array(env.adapter.increment), -1.0, 1.0).astype(np.float32)


def test_action_is_a_scaled_increment_over_one_control_period() -> None:
    env = PlatformReachEnv(reset_noise=0.0, rate_limits=RateLimits(ramp_time=0.0))
    obs, _ = env.reset(seed=0)
    command = obs[env.observation_layout["platform_command"]].copy()
    action = np.array([0.5, -1.0, 0.25, 0.0, 0.0, 1.0], dtype=np.float32)
    obs, _, _, _, info = env.step(action)
    limits = RateLimits()
    velocity = np.array([0.5 * limits.linear_xy, -limits.linear_xy, 0.25 * limits.linear_z, 0.0, 0.0, limits.yaw])
    expected = command + 0.010 * velocity
    np.testing.assert_allclose(obs[env.observation_layout["platform_command"]], expected, atol=1e-12)
    np.testing.assert_allclose(obs[env.observation_layout["command_velocity"]], velocity, atol=1e-12)
    assert info["time"] == pytest.approx(0.010)
    assert env.adapter.substeps == 10 and env.dt == 0.010
    # Out-of-range actions are clipped to +-1, NaN counts as 0.
    obs, *_ = env.step(np.array([5.0, math.nan, 0, 0, 0, 0], dtype=np.float32))
    assert obs[env.observation_layout["platform_command"]][0] == pytest.approx(expected[0] + 0.004)
    assert obs[env.observation_layout["platform_command"]][1] == pytest.approx(expected[1])


def test_commanded_velocity_ramps_at_the_acceleration_limit() -> None:
    env = PlatformReachEnv(reset_noise=0.0)  # default ramp_time 0.04 s: 10 m/s^2 in x-y
    env.reset(seed=0)
    full_x = np.array([1, 0, 0, 0, 0, -1], dtype=np.float32)
    speeds = []
    for _ in range(6):
        obs, *_ = env.step(full_x)
        speeds.append(obs[env.observation_layout["command_velocity"]][[0, 5]])
    np.testing.assert_allclose([v[0] for v in speeds], [0.1, 0.2, 0.3, 0.4, 0.4, 0.4], atol=1e-12)
    yaw = RateLimits().yaw
    np.testing.assert_allclose([v[1] for v in speeds], [-yaw * k / 4 for k in (1, 2, 3, 4, 4, 4)], atol=1e-12)
    obs, *_ = env.step(-full_x)  # reversing also ramps
    assert obs[env.observation_layout["command_velocity"]][0] == pytest.approx(0.3)
    # A bang-bang x command at 8 Hz stays a continuous motion the movers can follow (no divergence).
    for k in range(120):
        _, _, terminated, _, info = env.step(full_x if (k // 6) % 2 else -full_x)
        assert not terminated, info["termination_detail"]


def test_platform_follows_the_ramped_setpoint() -> None:
    env = PlatformReachEnv(reset_noise=0.0, time_limit=2.0)
    obs, _ = env.reset(seed=0)
    for _ in range(50):  # 0.2 m/s in x for 0.5 s
        obs, *_ = env.step(np.array([0.5, 0, 0, 0, 0, 0], dtype=np.float32))
    for _ in range(30):
        obs, *_ = env.step(HOLD)
    pose = obs[env.observation_layout["platform_pose"]]
    command = obs[env.observation_layout["platform_command"]]
    assert command[0] - 0.48 == pytest.approx(0.1, abs=1e-9)
    np.testing.assert_allclose(pose[:3], command[:3], atol=2e-4)  # settled within 0.2 mm


def test_reward_terms_sum_to_the_reward_and_success_on_target() -> None:
    env = PlatformReachEnv(reset_noise=0.0, time_limit=4.0)
    target = (0.52, 0.40, 0.25, 0.0, 0.0, math.radians(3.0))
    obs, info = env.reset(seed=0, options={"target": target})
    assert not info["is_success"]
    np.testing.assert_allclose(obs[env.observation_layout["target_pose"]], target)
    rewards = []
    for _ in range(300):
        obs, reward, terminated, _truncated, info = env.step(_p_action(env, obs))
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
        assert not terminated
        rewards.append(reward)
    assert info["is_success"]
    assert info["position_error"] < 0.005 and info["orientation_error"] < math.radians(1.0)
    assert info["reward_terms"]["success"] == ReachReward().success_bonus
    assert rewards[-1] > rewards[0]


def test_workspace_violation_terminates_without_executing_the_command() -> None:
    env = PlatformReachEnv(reset_noise=0.0, time_limit=10.0)
    obs, _ = env.reset(seed=0)
    z_max = env.adapter.plant.platform.z_max
    for _ in range(200):
        obs, _reward, terminated, truncated, info = env.step(UP)
        if terminated:
            break
    assert terminated and not truncated
    assert info["termination"] == "out_of_workspace"
    assert "platform z" in info["termination_detail"]
    assert info["reward_terms"]["failure"] == -ReachReward().failure_penalty
    command = obs[env.observation_layout["platform_command"]]
    assert command[2] <= z_max  # the violating request was not executed
    check_pose(command, env.adapter.plant)
    # Stepping on after the end: no exception, reward 0, still terminated.
    again = env.step(UP)
    assert again[2] and again[1] == 0.0 and again[4]["termination"] == "episode_over"
    obs, _ = env.reset()
    assert obs[env.observation_layout["platform_command"]][2] == pytest.approx(0.24)


def test_clip_mode_keeps_the_request_inside() -> None:
    env = PlatformReachEnv(reset_noise=0.0, workspace_mode="clip", time_limit=10.0)
    env.reset(seed=0)
    clipped = 0
    for _ in range(300):
        obs, _, terminated, _, info = env.step(UP)
        assert not terminated
        clipped += info["clipped"]
    assert clipped > 100
    assert info["reward_terms"]["workspace"] == -ReachReward().clip_penalty
    assert obs[env.observation_layout["platform_command"]][2] == pytest.approx(env.adapter.plant.platform.z_max)


def test_time_limit_truncates() -> None:
    env = PlatformReachEnv(time_limit=0.05)
    env.reset(seed=0)
    ends = [env.step(HOLD)[2:4] for _ in range(5)]
    assert ends[:4] == [(False, False)] * 4 and ends[4] == (False, True)


def test_simulation_failure_terminates_with_a_finite_observation() -> None:
    env = PlatformReachEnv()
    obs, _ = env.reset(seed=0)

    def broken(n: int = 1) -> None:
        env.adapter.sim.data.qpos[:] = math.nan
        raise SimulationError("simulation failed at t = 0.001 s: test")

    env.adapter.sim.step = broken  # type: ignore[method-assign]  # the plant fails inside the execution loop
    env.adapter.backend._use_rollout = False  # (the rows run from Python, where the broken step is)
    obs, _, terminated, truncated, info = env.step(HOLD)
    assert terminated and not truncated and info["termination"] == "simulation_error"
    assert np.isfinite(obs).all() and obs in env.observation_space


def test_a_real_divergence_is_caught_not_raised() -> None:
    # Yank the mover setpoints far away behind the adapter's back: the guard trips inside advance().
    env = PlatformReachEnv()
    env.reset(seed=0)
    env.adapter.sim.data.qvel[env.adapter._lin] += 40.0
    _, _, terminated, _, info = env.step(HOLD)
    assert terminated and info["termination"] == "simulation_error"
    assert "simulation failed" in info["termination_detail"]


def test_targets_are_inside_the_workspace_and_far_enough() -> None:
    env = PlatformReachEnv()
    plant = env.adapter.plant
    for seed in range(20):
        obs, _ = env.reset(seed=seed)
        target = obs[env.observation_layout["target_pose"]]
        check_pose(target, plant)
        assert math.dist(target[:3], (0.48, 0.36, 0.24)) >= TargetRange().min_distance
        assert 0.210 <= target[2] <= 0.275


def test_tracking_target_moves_on_a_circle_inside_the_workspace() -> None:
    env = PlatformReachEnv(track_speed=0.1, time_limit=1.0)
    obs, _ = env.reset(seed=5)
    task = env.task
    assert task.track_radius[0] <= task.radius <= task.track_radius[1]
    velocity = obs[env.observation_layout["target_velocity"]]
    assert np.hypot(velocity[0], velocity[1]) == pytest.approx(0.1)
    first = obs[env.observation_layout["target_pose"]].copy()
    for _ in range(10):
        obs, *_ = env.step(HOLD)
    moved = obs[env.observation_layout["target_pose"]]
    assert np.hypot(*(moved[:2] - first[:2])) == pytest.approx(0.1 * 0.1, rel=0.02)  # 0.1 s at 0.1 m/s
    assert np.hypot(*(moved[:2] - np.array(task.centre[:2]))) == pytest.approx(task.radius)
    for angle in np.linspace(0.0, 2.0 * math.pi, 7):
        check_pose([task.centre[0] + task.radius * math.cos(angle), task.centre[1] + task.radius * math.sin(angle),
                    *task.centre[2:]], env.adapter.plant)  # fmt: skip


def test_start_option_and_random_start_settle_elsewhere() -> None:
    env = PlatformReachEnv(reset_noise=0.0)
    start = (0.42, 0.33, 0.23, 0.0, 0.0, 0.05)
    obs, _ = env.reset(seed=0, options={"start": start})
    np.testing.assert_allclose(obs[env.observation_layout["platform_pose"]], start, atol=3e-4)
    env = PlatformReachEnv(random_start=True)
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    pose = env.observation_layout["platform_pose"]
    assert not np.allclose(a[pose], b[pose], atol=1e-3)
    with pytest.raises(ConfigError, match="outside the workspace"):
        env.reset(options={"start": (0.48, 0.36, 0.30, 0.0, 0.0, 0.0)})
    with pytest.raises(ConfigError, match="outside the workspace"):
        env.reset(options={"target": (0.48, 0.36, 0.30, 0.0, 0.0, 0.0)})


def test_bad_configuration_raises_config_error() -> None:
    with pytest.raises(ConfigError, match="whole number"):
        PlatformReachEnv(control_period=0.0105)
    with pytest.raises(ConfigError, match="workspace_mode"):
        PlatformReachEnv(workspace_mode="ignore")
    with pytest.raises(ConfigError, match="render_mode"):
        PlatformReachEnv(render_mode="human")
    with pytest.raises(ConfigError, match="RateLimits"):
        RateLimits(linear_xy=-1.0)
    with pytest.raises(ConfigError, match="no target"):
        PlatformReachEnv(targets=TargetRange(z=(0.29, 0.30))).reset(seed=0)


def test_pose_error_is_geodesic() -> None:
    e_p, e_o = pose_error((0, 0, 0, 0, 0, 0.1), (0.003, 0.004, 0, 0, 0, 0.1 + 2.0 * math.pi))
    assert e_p == pytest.approx(0.005) and e_o == pytest.approx(0.0, abs=1e-7)
    assert pose_error((0, 0, 0, 0.02, 0, 0), (0, 0, 0, 0, 0, 0))[1] == pytest.approx(0.02)
