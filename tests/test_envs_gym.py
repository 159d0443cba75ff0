"""Gymnasium environments: registration, conformance (check_env), determinism, pickling, rendering, vectors."""

from __future__ import annotations

import functools
import itertools
import os
import pickle
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import magbot6d.envs  # registers the ids
from magbot6d.envs import REACH_ID, TRANSPORT_ID, PayloadTransportEnv, PlatformReachEnv
from magbot6d.errors import SimulationError

IDS = [REACH_ID, TRANSPORT_ID]


def _actions(n: int, seed: int = 7, scale: float = 0.5) -> list[np.ndarray]:
    rng = np.random.default_rng(seed)
    return [(scale * rng.uniform(-1.0, 1.0, 6)).astype(np.float32) for _ in range(n)]


def _rollout(env: gym.Env[Any, Any], actions: list[np.ndarray]) -> list[tuple[np.ndarray, float, bool, bool]]:
    out = []
    for a in actions:
        obs, reward, terminated, truncated, _ = env.step(a)
        out.append((obs, reward, terminated, truncated))
        if terminated or truncated:
            break
    return out


@functools.cache
def gl_unavailable() -> str:
    """Why no offscreen OpenGL context can be made here ("" if one can); probed once per session.

    Without MUJOCO_GL=egl/osmesa MuJoCo falls back to GLFW, which needs a display (and aborts the process
    on a second failed attempt), so that case is not even tried.
    """
    backend = os.environ.get("MUJOCO_GL", "glfw").lower()
    if backend not in ("egl", "osmesa") and not os.environ.get("DISPLAY"):
        return f"MUJOCO_GL={backend!r} and no DISPLAY: run with MUJOCO_GL=egl for headless rendering"
    env = PlatformReachEnv(render_mode="rgb_array", width=32, height=24)
    try:
        env.reset(seed=0)
        env.render()
    except SimulationError as exc:
        return f"no OpenGL context for offscreen rendering: {exc}"
    finally:
        env.close()
    return ""


def _render_or_skip(env: gym.Env[Any, Any]) -> np.ndarray:
    if gl_unavailable():
        pytest.skip(gl_unavailable())
    image = env.render()
    assert isinstance(image, np.ndarray)
    return image


def test_ids_are_registered_and_make_works() -> None:
    assert magbot6d.envs.REACH_ID in gym.registry and TRANSPORT_ID in gym.registry
    env = gym.make(REACH_ID)
    assert isinstance(env.unwrapped, PlatformReachEnv)
    assert env.spec is not None and env.spec.id == REACH_ID
    env = gym.make(TRANSPORT_ID, time_limit=1.0)
    assert isinstance(env.unwrapped, PayloadTransportEnv)
    assert env.unwrapped.max_steps == 100


@pytest.mark.parametrize("env_id", IDS)
def test_check_env_passes_without_warnings(env_id: str) -> None:
    skip_render = bool(gl_unavailable())
    env = gym.make(env_id, width=64, height=48)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env.unwrapped, skip_render_check=skip_render)
    assert [str(w.message) for w in caught] == []


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_and_layout(env_id: str) -> None:
    env = gym.make(env_id).unwrapped
    assert isinstance(env, PlatformReachEnv | PayloadTransportEnv)
    assert env.action_space.shape == (6,) and env.action_space.dtype == np.float32
    assert np.all(env.action_space.low == -1.0) and np.all(env.action_space.high == 1.0)
    assert env.observation_space.dtype == np.float64
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(np.isfinite(env.observation_space.high))
    # The named slices tile the observation without gaps or overlaps.
    covered = sorted((s.start, s.stop) for s in env.observation_layout.values())
    assert covered[0][0] == 0 and covered[-1][1] == env.observation_space.shape[0]
    assert all(a[1] == b[0] for a, b in itertools.pairwise(covered))
    obs, info = env.reset(seed=0)
    assert obs in env.observation_space
    assert {"reward_terms", "is_success", "termination", "termination_detail", "time"} <= set(info)
    layout = env.observation_layout
    np.testing.assert_allclose(obs[layout["platform_pose"]], obs[layout["platform_command"]], atol=2e-4)


@pytest.mark.parametrize("env_id", IDS)
def test_same_seed_same_actions_same_observations(env_id: str) -> None:
    actions = _actions(40)
    runs = []
    for _ in range(2):
        env = gym.make(env_id)
        first, _ = env.reset(seed=42)
        runs.append((first, _rollout(env, actions)))
    (first_a, steps_a), (first_b, steps_b) = runs
    assert np.array_equal(first_a, first_b)
    assert len(steps_a) == len(steps_b)
    for (oa, ra, ta, ua), (ob, rb, tb, ub) in zip(steps_a, steps_b, strict=True):
        assert np.array_equal(oa, ob) and ra == rb and ta == tb and ua == ub
    env = gym.make(env_id)
    other, _ = env.reset(seed=43)
    assert not np.array_equal(other, first_a)  # the seed draws the task


@pytest.mark.parametrize("env_id", IDS)
def test_pickle_round_trip_continues_identically(env_id: str) -> None:
    env = gym.make(env_id).unwrapped
    env.reset(seed=3)
    _rollout(env, _actions(15, seed=1))
    copy = pickle.loads(pickle.dumps(env))
    actions = _actions(25, seed=2)
    original = _rollout(env, actions)
    restored = _rollout(copy, actions)
    assert len(original) == len(restored)
    for (oa, ra, ta, ua), (ob, rb, tb, ub) in zip(original, restored, strict=True):
        assert np.array_equal(oa, ob) and ra == rb and ta == tb and ua == ub
    # The random generator travels too: the next reset draws the same task.
    assert np.array_equal(env.reset()[0], copy.reset()[0])


@pytest.mark.parametrize("env_id", IDS)
def test_rgb_array_rendering(env_id: str) -> None:
    env = gym.make(env_id, render_mode="rgb_array", width=96, height=72)
    env.reset(seed=0)
    image = _render_or_skip(env)
    assert image.shape == (72, 96, 3) and image.dtype == np.uint8
    assert image.std() > 5.0
    env.step(env.action_space.sample())
    assert _render_or_skip(env).shape == (72, 96, 3)
    env.close()
    env.close()  # closing twice is allowed
    plain = gym.make(env_id)
    plain.reset(seed=0)
    assert plain.render() is None  # no render mode: nothing drawn


def test_sync_vector_env() -> None:
    envs = gym.vector.SyncVectorEnv([lambda: gym.make(REACH_ID, time_limit=0.1) for _ in range(2)])
    obs, infos = envs.reset(seed=[1, 2])
    assert obs.shape == (2, 60) and not np.array_equal(obs[0], obs[1])
    for _ in range(12):  # crosses the 10-step time limit: autoreset
        obs, rewards, _terminated, _truncated, infos = envs.step(envs.action_space.sample())
        assert obs.shape == (2, 60) and rewards.shape == (2,)
    assert "reward_terms" in infos
    envs.close()


def test_async_vector_env() -> None:
    envs = gym.vector.AsyncVectorEnv([lambda: gym.make(REACH_ID, time_limit=0.1) for _ in range(2)])
    try:
        obs, _ = envs.reset(seed=[1, 2])
        assert obs.shape == (2, 60)
        for _ in range(3):
            obs, rewards, _, _, _ = envs.step(envs.action_space.sample())
        assert np.isfinite(obs).all() and rewards.shape == (2,)
    finally:
        envs.close()
