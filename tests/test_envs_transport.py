"""PayloadTransport: the payload is free (contact and friction only), can be carried to a goal, and falls off."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from magbot6d.envs import FreePayload, PayloadTransportEnv
from magbot6d.envs.transport import PAYLOAD_NAME
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT

HOLD = np.zeros(6, dtype=np.float32)


def test_payload_is_a_free_body_not_part_of_the_platform() -> None:
    env = PayloadTransportEnv()
    model = env.adapter.sim.model
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, PAYLOAD_NAME)
    assert body > 0 and model.body_parentid[body] == 0  # a child of the world
    joint = model.body_jntadr[body]
    assert model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE
    assert model.body_mass[body] == pytest.approx(0.5)
    assert env.adapter.sim.index.magbots[0].payload_mass == 0.0  # not a fixed Payload


def test_payload_rests_on_the_plate_while_holding() -> None:
    env = PayloadTransportEnv(reset_noise=0.0)
    obs, _ = env.reset(seed=0)
    layout = env.observation_layout
    start = obs[layout["payload_offset"]].copy()
    assert start[2] == pytest.approx(0.025, abs=2e-4)  # centre half an edge above the plate
    for _ in range(100):
        obs, _, terminated, _, info = env.step(HOLD)
        assert not terminated
    np.testing.assert_allclose(obs[layout["payload_offset"]], start, atol=2e-4)
    assert info["slip_speed"] < 1e-3
    assert np.linalg.norm(obs[layout["payload_velocity"]]) < 1e-3


def test_a_gentle_controller_delivers_the_payload() -> None:
    env = PayloadTransportEnv(reset_noise=0.0, time_limit=6.0)
    goal = (0.56, 0.25, 0.27)
    obs, info = env.reset(seed=1, options={"goal": goal})
    layout = env.observation_layout
    np.testing.assert_allclose(obs[layout["goal"]], goal)
    assert not info["is_success"]
    scale = np.array(env.adapter.increment[:3])
    for _ in range(500):
        action = np.zeros(6, dtype=np.float32)
        action[:3] = np.clip(0.1 * obs[layout["goal_error"]] / scale, -1.0, 1.0)
        obs, reward, terminated, _truncated, info = env.step(action)
        assert not terminated, info["termination_detail"]
        assert reward == pytest.approx(sum(info["reward_terms"].values()))
    assert info["is_success"] and info["goal_distance"] < 0.01
    assert info["reward_terms"]["success"] > 0.0


def test_a_slippery_payload_is_left_behind_and_dropped() -> None:
    env = PayloadTransportEnv(payload=FreePayload(friction=0.02), reset_noise=0.0, payload_offset_noise=0.0)
    env.reset(seed=0)
    for k in range(60):  # 0.4 m/s along x: friction gives the payload only 0.2 m/s^2, the plate leaves it behind
        action = np.zeros(6, dtype=np.float32)
        action[0] = 1.0 if k < 40 else 0.0
        _, reward, terminated, truncated, info = env.step(action)
        if terminated:
            break
    assert terminated and not truncated
    assert info["termination"] == "payload_dropped"
    assert "left the 200 x 200 mm plate" in info["termination_detail"]
    assert info["reward_terms"]["failure"] < 0.0 and reward < 0.0


def test_goals_are_reachable_level_and_away_from_the_start() -> None:
    env = PayloadTransportEnv()
    for seed in range(10):
        obs, _ = env.reset(seed=seed)
        goal = obs[env.observation_layout["goal"]]
        # A level goal (gamma = 0) puts the movers at x -+ d_m / 2, and each 155 mm footprint must lie on the
        # 960 x 720 mm tiles: the platform centre keeps d_m / 2 + 77.5 mm from the x edges, 77.5 mm from the y edges.
        edge = LAB_PLANT.platform.mover_distance(goal[2] - 0.025) / 2 + 0.0775  # goal z: payload centre, 25 mm up
        assert edge - 1e-6 <= goal[0] <= 0.96 - edge + 1e-6 and 0.0775 - 1e-6 <= goal[1] <= 0.6425 + 1e-6
        assert math.dist(goal, (0.48, 0.36, 0.265)) >= 0.10
        assert 0.210 + 0.025 <= goal[2] <= 0.275 + 0.025


def test_payload_offset_noise_moves_the_payload_on_the_plate() -> None:
    env = PayloadTransportEnv(payload_offset_noise=0.02)
    a, _ = env.reset(seed=1)
    b, _ = env.reset(seed=2)
    offset = env.observation_layout["payload_offset"]
    assert not np.allclose(a[offset][:2], b[offset][:2], atol=1e-3)
    assert np.all(np.abs(a[offset][:2]) <= 0.02 + 1e-6)


def test_transport_configuration_errors() -> None:
    with pytest.raises(ConfigError, match="level"):
        PayloadTransportEnv(home=(0.48, 0.36, 0.24, 0.01, 0.0, 0.0))
    with pytest.raises(ConfigError, match="friction"):
        FreePayload(friction=0.0)
    env = PayloadTransportEnv()
    with pytest.raises(ConfigError, match="home"):
        env.reset(options={"start": (0.45, 0.36, 0.24, 0.0, 0.0, 0.0)})
