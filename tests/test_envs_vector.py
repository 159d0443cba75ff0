"""The vectorised reach environment: each sub-environment steps exactly like one PlatformReachEnv on its own."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")
pytest.importorskip("gymnasium")

from magbot6d.envs.reach import PlatformReachEnv
from magbot6d.envs.vector import ReachVectorEnv

STEPS = 19


def test_vector_env_matches_single_envs_step_by_step() -> None:
    """Same seeds, same actions: observations and rewards equal to 1e-12 (measured: bit for bit), episode ends
    and the next-step autoreset included (time limit of 8 steps)."""
    kwargs = {"time_limit": 0.08, "workspace_mode": "clip"}
    vec = ReachVectorEnv(3, threads=2, **kwargs)
    singles = [PlatformReachEnv(**kwargs) for _ in range(3)]
    obs, _ = vec.reset(seed=7)
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=7 + i)
        assert np.abs(obs[i] - o).max() <= 1e-12
    rng = np.random.default_rng(0)
    ended = np.zeros(3, dtype=bool)
    resets = 0
    for step in range(STEPS):
        actions = rng.uniform(-1.0, 1.0, (3, 6)).astype(np.float32)
        obs, reward, term, trunc, _ = vec.step(actions)
        for i, env in enumerate(singles):
            if ended[i]:
                o, _ = env.reset()
                r, te, tr = 0.0, False, False
            else:
                o, r, te, tr, _info = env.step(actions[i])
            assert np.abs(obs[i] - o).max() <= 1e-12 and abs(reward[i] - r) <= 1e-12, (step, i)
            assert (term[i], trunc[i]) == (te, tr)
            ended[i] = te or tr
        resets += int(ended.sum())
    assert resets == 6  # every sub-environment ran two episodes to their time limit and was reset
    vec.close()
    assert vec.observation_space.shape == (3, *singles[0].observation_space.shape)
