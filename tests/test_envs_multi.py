"""PettingZoo parallel environment: API test, clearance between all movers, per-agent ends, determinism, pickling."""

from __future__ import annotations

import pickle

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test

from magbot6d.envs import MultiReachParallelEnv, parallel_env
from magbot6d.envs.multi import default_plant
from magbot6d.errors import ConfigError
from magbot6d.workspace import check_clearance, check_pose
from test_envs_gym import gl_unavailable

TOWARDS = {
    "magbot_0": np.array([1, 0, 0, 0, 0, 0], dtype=np.float32),
    "magbot_1": np.array([-1, 0, 0, 0, 0, 0], dtype=np.float32),
}


def _random_actions(env: MultiReachParallelEnv, n: int, seed: int = 0) -> list[dict[str, np.ndarray]]:
    rng = np.random.default_rng(seed)
    return [{a: (0.5 * rng.uniform(-1, 1, 6)).astype(np.float32) for a in env.possible_agents} for _ in range(n)]


def test_parallel_api_test_passes() -> None:
    env = parallel_env(time_limit=0.5)
    parallel_api_test(env, num_cycles=60)
    assert env.possible_agents == ["magbot_0", "magbot_1"]
    assert env.plant.tiles.columns == 6 and env.plant.tiles.rows == 4


def test_spaces_and_observations() -> None:
    env = parallel_env(magbots=2)
    obs, infos = env.reset(seed=0)
    assert set(obs) == set(infos) == {"magbot_0", "magbot_1"}
    for agent in env.possible_agents:
        assert env.observation_space(agent).shape == (66,)
        assert env.action_space(agent).shape == (6,)
        assert obs[agent] in env.observation_space(agent)
    layout = env.observation_layout
    # Each agent sees the other's movers.
    movers_1 = obs["magbot_1"][layout["mover_poses"]].reshape(2, 6)[:, [0, 1, 5]].ravel()
    np.testing.assert_allclose(obs["magbot_0"][layout["other_movers"]], movers_1)
    # Targets are inside the workspace and clear of each other.
    targets = [obs[a][layout["target_pose"]] for a in env.possible_agents]
    check_clearance([check_pose(t, env.plant) for t in targets], env.plant)


def test_requests_that_violate_clearance_stop_every_agent() -> None:
    env = parallel_env(reset_noise=0.0)
    env.reset(seed=0)
    for _ in range(100):
        _obs, _rewards, terminations, truncations, infos = env.step(TOWARDS)
        if any(terminations.values()):
            break
    assert all(terminations.values()) and not any(truncations.values())
    assert {infos[a]["termination"] for a in env.possible_agents} == {"collision"}
    assert "mover clearance" in infos["magbot_0"]["termination_detail"]
    assert all(infos[a]["reward_terms"]["failure"] < 0 for a in env.possible_agents)
    assert env.agents == []
    # The colliding request was not executed: the executed commands keep the clearance.
    check_clearance([check_pose(c, env.plant) for c in env.adapter.command], env.plant)


def test_one_agent_out_of_workspace_ends_only_that_agent() -> None:
    env = parallel_env(reset_noise=0.0, time_limit=2.0)
    env.reset(seed=0)
    up = np.array([0, 0, 1, 0, 0, 0], dtype=np.float32)
    hold = np.zeros(6, dtype=np.float32)
    for _ in range(100):
        _, rewards, terminations, _, infos = env.step({"magbot_0": up, "magbot_1": hold})
        if terminations["magbot_0"]:
            break
    assert terminations == {"magbot_0": True, "magbot_1": False}
    assert infos["magbot_0"]["termination"] == "out_of_workspace"
    assert infos["magbot_1"]["termination"] == ""
    assert env.agents == ["magbot_1"]
    z_before = env.adapter.command[0][2]
    obs, rewards, terminations, _, _ = env.step({"magbot_1": hold})
    assert set(obs) == set(rewards) == set(terminations) == {"magbot_1"}
    assert env.adapter.command[0][2] == z_before  # the ended MagBot holds its pose


def test_same_seed_same_actions_same_observations_and_pickling() -> None:
    actions = _random_actions(parallel_env(), 30)
    runs = []
    for _ in range(2):
        env = parallel_env()
        first, _ = env.reset(seed=11)
        runs.append([first] + [env.step(a)[0] for a in actions[:15]])
    for a, b in zip(*runs, strict=True):
        assert all(np.array_equal(a[k], b[k]) for k in a)
    copy = pickle.loads(pickle.dumps(env))
    for step in actions[15:]:
        out_a, out_b = env.step(step), copy.step(step)
        for agent in env.possible_agents:
            assert np.array_equal(out_a[0][agent], out_b[0][agent])
            assert out_a[1][agent] == out_b[1][agent]


def test_three_magbots_and_bad_homes() -> None:
    env = parallel_env(magbots=3, time_limit=0.05)
    obs, _ = env.reset(seed=0)
    assert env.plant.tiles.columns == 9 and obs["magbot_2"].shape == (60 + 12,)
    for _ in range(5):
        obs, *_ = env.step({a: env.action_space(a).sample() for a in env.agents})
    assert env.agents == []
    with pytest.raises(ConfigError, match="collide"):
        MultiReachParallelEnv(
            2, plant=default_plant(2), homes=[(0.48, 0.48, 0.24, 0, 0, 0), (0.70, 0.48, 0.24, 0, 0, 0)]
        )


def test_rgb_array_rendering_of_the_whole_layout() -> None:
    if gl_unavailable():
        pytest.skip(gl_unavailable())
    env = parallel_env(render_mode="rgb_array", width=96, height=64)
    env.reset(seed=0)
    image = env.render()
    assert image is not None and image.shape == (64, 96, 3) and image.std() > 5.0
    env.close()
    env.close()
