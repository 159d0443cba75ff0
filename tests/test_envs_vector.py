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
    and the next-step autoreset included (time limit of 8 steps); 4 sub-environments, so that the batch's vectorised
    quick guard test decides their chunks."""
    kwargs = {"time_limit": 0.08, "workspace_mode": "clip"}
    vec = ReachVectorEnv(4, threads=2, **kwargs)
    singles = [PlatformReachEnv(**kwargs) for _ in range(4)]
    obs, _ = vec.reset(seed=7)
    for i, env in enumerate(singles):
        o, _ = env.reset(seed=7 + i)
        assert np.abs(obs[i] - o).max() <= 1e-12
    rng = np.random.default_rng(0)
    ended = np.zeros(4, dtype=bool)
    resets = 0
    for step in range(STEPS):
        actions = rng.uniform(-1.0, 1.0, (4, 6)).astype(np.float32)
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
    assert resets == 8  # every sub-environment ran two episodes to their time limit and was reset
    vec.close()
    assert vec.observation_space.shape == (4, *singles[0].observation_space.shape)


def test_a_guard_refusal_in_one_sub_environment_ends_only_its_episode() -> None:
    """The batch's one guard pass refuses the chunk of sub-environment 1 (its rows jump 5 mm): its episode ends with
    termination "guard", nothing of it moved (its simulation's state is as before the step), and the others step
    exactly as alone (4 sub-environments: the vectorised quick test decides the others)."""
    from magbot6d.cell.plan import Plan

    kwargs = {"time_limit": 0.5, "workspace_mode": "clip"}
    vec = ReachVectorEnv(4, threads=2, **kwargs)
    singles = [PlatformReachEnv(**kwargs) for _ in range(4)]
    vec.reset(seed=3)
    for i, env in enumerate(singles):
        env.reset(seed=3 + i)
    rng = np.random.default_rng(1)
    for _ in range(3):  # past the first chunk (checked against where the plant is)
        actions = rng.uniform(-1.0, 1.0, (4, 6)).astype(np.float32)
        vec.step(actions)
        for i, env in enumerate(singles):
            env.step(actions[i])
    bad = vec.envs[1].adapter
    chunk = bad.chunk

    def jumping(rows: object) -> Plan:
        plan = chunk(rows)  # type: ignore[arg-type]
        position = np.array(plan.position)
        position[:, 0, 0] += 0.005
        return Plan(plan.time, position, plan.velocity, plan.acceleration, plan.magbots, plan.coupled)

    bad.chunk = jumping  # type: ignore[method-assign]
    before = bad.sim.get_state()
    executed = bad.execution.executed
    actions = rng.uniform(-1.0, 1.0, (4, 6)).astype(np.float32)
    obs, reward, term, trunc, infos = vec.step(actions)
    assert term.tolist() == [False, True, False, False] and not trunc.any()
    assert infos["termination"][1] == "guard" and "step" in infos["termination_detail"][1]
    after = bad.sim.get_state()
    assert np.array_equal(after.physics, before.physics) and np.array_equal(after.setpoints, before.setpoints)
    assert bad.execution.executed == executed  # nothing of the refused chunk ran or was recorded
    for i in (0, 2, 3):
        o, r, te, tr, _ = singles[i].step(actions[i])
        assert np.abs(obs[i] - o).max() <= 1e-12 and abs(reward[i] - r) <= 1e-12 and not (te or tr)
    vec.close()
