"""Several MagBots on one tile layout as a PettingZoo parallel environment: each MagBot an agent.

Every agent reaches its own target (:class:`~magbot6d.envs.reach.ReachTask`, drawn near its home pose and
clear of the other agents' targets). Each step the requested poses of all agents are checked together with
:func:`magbot6d.workspace.check_clearance` (the footprints of all movers, ``Plant.mover_clearance`` between
MagBots) before any physics runs. Make it PettingZoo's way::

    from magbot6d.envs import parallel_env
    env = parallel_env(magbots=2)
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray
from pettingzoo import ParallelEnv

from magbot6d.envs.base import (
    COMMON_OBS,
    CONTROL_PERIOD,
    PHYSICS_TIMESTEP,
    Failure,
    RateLimits,
    RenderedEnv,
    SimAdapter,
    check_episode_settings,
    common_bounds,
    common_layout,
    step_info,
)
from magbot6d.envs.reach import REACH_OBS, ReachReward, ReachTask, TargetRange, _reach_bounds
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant, TileLayout

FloatArray = NDArray[np.float64]
ActionArray = NDArray[np.float32]


def default_plant(magbots: int) -> Plant:
    """A layout with room for ``magbots`` MagBots: 3 tiles per MagBot along x, 4 rows (2 MagBots: 6 x 4)."""
    return Plant(tiles=TileLayout(columns=3 * magbots, rows=4), name=f"multi{magbots}")


class MultiReachParallelEnv(RenderedEnv, ParallelEnv[str, FloatArray, ActionArray]):
    """``magbots`` MagBots, agents ``magbot_0`` ... ``magbot_{n-1}``, each reaching its own target.

    Per agent: action Box(-1, 1, (6,), float32) as in :class:`~magbot6d.envs.reach.PlatformReachEnv`;
    observation Box of 60 + 6 (n - 1) float64: the agent's reach observation (same layout as PlatformReach),
    then for every other agent in order the measured (x, y, gamma) of its two movers.

    Rewards: each agent's :class:`~magbot6d.envs.reach.ReachReward`. Ending:

    - an agent whose requested pose leaves the workspace is terminated (its MagBot then holds its pose,
      the others go on);
    - requested poses that violate the clearance between any movers stop the plant: every agent is
      terminated, the agents involved get ``failure_penalty`` (``info["termination"] == "collision"``);
    - a simulation failure terminates every agent (``"simulation_error"``);
    - ``time_limit`` truncates every agent.

    Agents missing from the actions dict hold their pose.
    """

    metadata: dict[str, Any] = {  # noqa: RUF012
        "name": "magbot6d_multi_reach_v0",
        "render_modes": ["rgb_array"],
        "render_fps": 100,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        magbots: int = 2,
        render_mode: str | None = None,
        *,
        plant: Plant | None = None,
        homes: Sequence[Sequence[float]] | None = None,
        param_set: int = 1,
        control_period: float = CONTROL_PERIOD,
        timestep: float = PHYSICS_TIMESTEP,
        time_limit: float = 5.0,
        rate_limits: RateLimits | None = None,
        workspace_mode: str = "terminate",
        targets: TargetRange | None = None,
        reward: ReachReward | None = None,
        reset_noise: float = 0.002,
        width: int = 480,
        height: int = 360,
    ) -> None:
        if isinstance(magbots, bool) or not isinstance(magbots, int) or magbots < 1:
            raise ConfigError(f"magbots must be an integer >= 1, got {magbots!r}")
        check_episode_settings(render_mode, self.metadata["render_modes"], time_limit, reset_noise)
        plant = plant or default_plant(magbots)
        self.adapter = SimAdapter(
            plant, magbots, homes, param_set, control_period, timestep, rate_limits, workspace_mode
        )
        if magbots > 1:
            failure = self.adapter.check_clearance(self.adapter.home)
            if failure is not None:
                raise ConfigError(f"the home poses collide: {failure.detail}")
        self.plant = plant
        self.magbots = magbots
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.time_limit = float(time_limit)
        self.max_steps = max(1, round(self.time_limit / self.adapter.control_period))
        self.reset_noise = float(reset_noise)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.adapter.control_period)}
        target_range = targets or TargetRange(xy_half_span=(0.12, 0.12))
        weights = reward or ReachReward()
        self.possible_agents = [f"magbot_{i}" for i in range(magbots)]
        self.agents: list[str] = []
        self.tasks = [ReachTask(plant, target_range, weights) for _ in range(magbots)]
        size = COMMON_OBS + REACH_OBS + 6 * (magbots - 1)
        low_c, high_c = common_bounds(plant)
        low_r, high_r = _reach_bounds(plant)
        turn = plant.platform.gamma_max + plant.platform.mover_yaw_offset_max + 2.0 * math.pi
        other_low = [-0.5, -0.5, -turn] * 2 * (magbots - 1)
        other_high = [plant.tiles.width + 0.5, plant.tiles.depth + 0.5, turn] * 2 * (magbots - 1)
        self._low = np.concatenate([low_c, low_r, np.array(other_low)])
        self._high = np.concatenate([high_c, high_r, np.array(other_high)])
        self._observation_spaces = {
            a: gym.spaces.Box(self._low, self._high, dtype=np.float64) for a in self.possible_agents
        }
        self._action_spaces = {a: gym.spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32) for a in self.possible_agents}
        self.observation_layout: dict[str, slice] = common_layout()
        self.observation_layout.update(
            {
                "target_pose": slice(42, 48),
                "target_velocity": slice(48, 54),
                "target_error": slice(54, 60),
                "other_movers": slice(60, size),
            }
        )
        self._obs = np.zeros((magbots, size))
        self._last_obs = self._obs.copy()
        self._platform = [list(p) for p in self.adapter.home]
        self._steps = 0
        self._rng = np.random.default_rng()
        self._renderer: Any = None

    # ------------------------------------------------------------------ spaces
    def observation_space(self, agent: str) -> gym.spaces.Box:
        return self._observation_spaces[agent]

    def action_space(self, agent: str) -> gym.spaces.Box:
        return self._action_spaces[agent]

    # ------------------------------------------------------------------ API
    def reset(
        self, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, FloatArray], dict[str, dict[str, Any]]]:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
            for i, agent in enumerate(self.possible_agents):
                self._action_spaces[agent].seed(seed + 1 + i)
        options = dict(options or {})
        adapter = self.adapter
        adapter.reset(options.get("start"))
        adapter.kick_movers(self._rng, self.reset_noise)
        self.agents = list(self.possible_agents)
        self._steps = 0
        fixed = options.get("targets")
        chosen: list[list[float]] = []
        for b, task in enumerate(self.tasks):
            if fixed is not None:
                task.set_target(fixed[b])
            else:
                task.sample(self._rng, adapter.home[b], adapter.command[b], avoid=chosen)
            chosen.append(list(task.target))
        self._observe()
        infos = {}
        for b, agent in enumerate(self.possible_agents):
            _, terms, success, extra = self.tasks[b].reward(self._platform[b], np.zeros(6), None, False)
            infos[agent] = step_info(terms, success, None, False, adapter.time, extra)
        return {a: self._obs[b].copy() for b, a in enumerate(self.possible_agents)}, infos

    def step(
        self, actions: dict[str, ActionArray]
    ) -> tuple[
        dict[str, FloatArray],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        adapter = self.adapter
        live = [self.possible_agents.index(a) for a in self.agents]
        poses = [list(c) for c in adapter.command]
        failures: dict[int, Failure] = {}
        clipped: dict[int, bool] = {}
        zero = np.zeros(6)
        acts: dict[int, FloatArray] = {}
        for b in live:
            raw = actions.get(self.possible_agents[b])
            act = zero if raw is None else np.asarray(raw, dtype=np.float64).reshape(6)
            act = np.where(np.isfinite(act), np.clip(act, -1.0, 1.0), 0.0)
            acts[b] = act
            pose, failure, was_clipped = adapter.request(b, act)
            poses[b] = pose
            clipped[b] = was_clipped
            if failure is not None:
                failures[b] = failure
        stop: Failure | None = None
        if self.magbots > 1:
            stop = adapter.check_clearance(poses)
            if stop is not None:
                for b in self._involved(poses):
                    failures[b] = Failure("collision", stop.detail, b)
        if stop is None:
            stop = adapter.advance(poses)
            if stop is not None:
                for b in live:
                    failures.setdefault(b, stop)
        self._steps += 1
        self._observe()
        obs, rewards, terminations, truncations, infos = {}, {}, {}, {}, {}
        for b in live:
            agent = self.possible_agents[b]
            failure = failures.get(b)
            reward, terms, success, extra = self.tasks[b].reward(self._platform[b], acts[b], failure, clipped[b])
            ended_by = failure if failure is not None else stop
            obs[agent] = self._obs[b].copy()
            rewards[agent] = float(reward)
            terminations[agent] = ended_by is not None
            truncations[agent] = ended_by is None and self._steps >= self.max_steps
            infos[agent] = step_info(terms, success, ended_by, clipped[b], adapter.time, extra)
        self.agents = [a for a in self.agents if not (terminations[a] or truncations[a])]
        return obs, rewards, terminations, truncations, infos

    def _involved(self, poses: Sequence[Sequence[float]]) -> list[int]:
        """The MagBots in a clearance violation (pairwise checks)."""
        involved: set[int] = set()
        for i in range(self.magbots):
            for j in range(i + 1, self.magbots):
                if self.adapter.check_clearance([poses[i], poses[j]]) is not None:
                    involved.update((i, j))
        return sorted(involved)

    def _observe(self) -> None:
        adapter = self.adapter
        movers = []
        for b in range(self.magbots):
            out = self._obs[b]
            try:
                pose = adapter.read_common(b, out)
                self._platform[b] = list(pose)
                task = self.tasks[b]
                task.update(adapter.time)
                task.observe(pose, out[COMMON_OBS : COMMON_OBS + REACH_OBS])
            except (ValueError, ArithmeticError):
                out[:] = math.nan
            movers.append([v for m in adapter.mover_xy_gamma(b) for v in m])
        for b in range(self.magbots):
            out = self._obs[b]
            k = COMMON_OBS + REACH_OBS
            for other in range(self.magbots):
                if other != b:
                    out[k : k + 6] = movers[other]
                    k += 6
            if np.isfinite(out).all():
                np.clip(out, self._low, self._high, out=out)
                self._last_obs[b] = out
            else:  # a failed simulation: keep the last finite observation
                out[:] = self._last_obs[b]


def parallel_env(magbots: int = 2, render_mode: str | None = None, **kwargs: Any) -> MultiReachParallelEnv:
    """The multi-MagBot reach environment (PettingZoo's ``parallel_env`` convention); see
    :class:`MultiReachParallelEnv` for the keyword arguments."""
    return MultiReachParallelEnv(magbots, render_mode, **kwargs)
