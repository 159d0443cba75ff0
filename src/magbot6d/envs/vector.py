"""A vectorised PlatformReach: ``num_envs`` reach environments stepped together (``gymnasium.vector.VectorEnv``).

Each sub-environment is a :class:`~magbot6d.envs.reach.PlatformReachEnv` and behaves exactly like one on its own
(the same observations, rewards and infos for the same seeds and actions). What is batched is the physics: per
step each sub-environment's setpoint ramp (ten 1 ms setpoints of its 10 ms control period) is computed as MuJoCo
inputs, then all sub-environments' physics runs at once, in C on threads
(:class:`magbot6d.sim.batch.SimulationBatch`: one ``mujoco.rollout`` per sub-environment, the GIL released).
A sub-environment whose physics failed (divergence, a MuJoCo warning) is stepped again in Python from where it
was, which reports the failure as the single environment would.

Autoreset: ``NEXT_STEP`` (Gymnasium's default): the step after an episode ended resets that sub-environment
(reward 0, not terminated or truncated) and returns its first observation.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from magbot6d.envs.base import Failure, SimAdapter
from magbot6d.envs.reach import PlatformReachEnv
from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.sim.rollout import CONTROL_SPEC

FloatArray = NDArray[np.float64]

__all__ = ["ReachVectorEnv"]


class ReachVectorEnv(VectorEnv[Any, Any, Any]):
    """``num_envs`` :class:`PlatformReachEnv` with their physics stepped together.

    Args:
        num_envs: sub-environments.
        threads: threads stepping the physics (default: one per core, at most ``num_envs``).
        **kwargs: :class:`PlatformReachEnv` arguments (the same for every sub-environment).
    """

    def __init__(self, num_envs: int = 8, threads: int | None = None, **kwargs: Any) -> None:
        if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
            raise ConfigError(f"num_envs must be an integer >= 1, got {num_envs!r}")
        if kwargs.get("render_mode") is not None:
            raise ConfigError("ReachVectorEnv does not render; render one PlatformReachEnv instead")
        from magbot6d.sim.batch import SimulationBatch

        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}
        self.envs = [PlatformReachEnv(**kwargs) for _ in range(num_envs)]
        self._obs_shape: tuple[int, ...] = tuple(self.envs[0].observation_space.shape or ())
        self.num_envs = num_envs
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)
        self._sims = [env.adapter.sim for env in self.envs]
        self._batch = SimulationBatch(self._sims, threads)
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        seeds = _seeds(seed, self.num_envs)
        obs = np.empty((self.num_envs, *self._obs_shape))
        infos: dict[str, Any] = {}
        for i, env in enumerate(self.envs):
            obs[i], info = env.reset(seed=seeds[i], options=options)
            infos = self._add_info(infos, info, i)
        self._needs_reset[:] = False
        return obs, infos

    def step(self, actions: Any) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        n = self.num_envs
        acts = np.asarray(actions, dtype=np.float64).reshape(n, 6)
        obs = np.empty((n, *self._obs_shape))
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: dict[str, Any] = {}
        pending: list[tuple[int, FloatArray, list[float], bool, Failure | None, list[list[float]]]] = []
        controls: list[FloatArray | None] = [None] * n
        for i, env in enumerate(self.envs):
            if self._needs_reset[i]:
                obs[i], info = env.reset()
                infos = self._add_info(infos, info, i)
                self._needs_reset[i] = False
                continue
            if env.adapter.sim is not self._sims[i]:  # the adapter rebuilt its simulation (unpickled)
                self._sims[i] = env.adapter.sim
                self._batch.refresh(i, env.adapter.sim)
            act = np.where(np.isfinite(acts[i]), np.clip(acts[i], -1.0, 1.0), 0.0)
            pose, failure, clipped = env.adapter.request(0, act)
            velocity: list[list[float]] = []
            if failure is None:
                controls[i], failure, velocity = _ramp(env.adapter, [pose])
            pending.append((i, act, pose, clipped, failure, velocity))
        ok = self._batch.step(controls)
        for i, act, pose, clipped, failure, velocity in pending:
            env = self.envs[i]
            adapter = env.adapter
            if controls[i] is not None and not ok[i]:
                failure = adapter.advance([pose])  # replayed in Python: the failure as one environment reports it
            elif controls[i] is not None or velocity:
                adapter.command[0] = list(pose)
                adapter.velocity[0] = velocity[0]
            obs[i], rewards[i], terminated[i], truncated[i], info = _finish(env, act, failure, clipped)
            infos = self._add_info(infos, info, i)
            self._needs_reset[i] = terminated[i] or truncated[i]
        return obs, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        self._batch.close()
        for env in self.envs:
            env.close()


def _seeds(seed: int | list[int | None] | None, n: int) -> list[int | None]:
    if seed is None:
        return [None] * n
    if isinstance(seed, int):
        return [seed + i for i in range(n)]
    if len(seed) != n:
        raise ConfigError(f"reset(seed=...) takes one seed or {n}, got {len(seed)}")
    return list(seed)


def _ramp(adapter: SimAdapter, poses: list[list[float]]) -> tuple[FloatArray | None, Failure | None, list[list[float]]]:
    """The MuJoCo inputs of :meth:`SimAdapter.advance`'s setpoint ramp, one row per physics step, without stepping.

    The setpoints are written through ``Simulation.set_platform_target`` as there (same checks, same arithmetic)
    and each step's inputs read back; an intermediate setpoint outside the workspace ends the ramp there, as it
    ends the Python loop (the steps before it still run). Returns (inputs, failure, ramp velocity per MagBot).
    """
    sim = adapter.sim
    magbots = adapter.magbots
    vel = [[0.0] * 6 for _ in range(magbots)]
    start = [list(adapter.command[b]) for b in range(magbots)]
    inv = 1.0 / adapter.control_period
    for b in range(magbots):
        old, new = adapter.command[b], poses[b]
        for k in range(6):
            vel[b][k] = (new[k] - old[k]) * inv
    period = adapter.control_period
    control = np.empty((adapter.substeps, mujoco.mj_stateSize(sim.model, CONTROL_SPEC)))
    failure = None
    done = 0
    try:
        for frac in [k / adapter.substeps for k in range(adapter.substeps)]:
            t = frac * period
            for b in range(magbots):
                s, v = start[b], vel[b]
                sim.set_platform_target(
                    (s[0] + v[0] * t, s[1] + v[1] * t, s[2] + v[2] * t, s[3] + v[3] * t, s[4] + v[4] * t,
                     s[5] + v[5] * t),
                    v,
                    None,
                    b,
                )  # fmt: skip
            mujoco.mj_getState(sim.model, sim.data, control[done], CONTROL_SPEC)
            done += 1
    except OutOfWorkspace as exc:
        failure = Failure("out_of_workspace", f"intermediate setpoint: {exc}")
    return (control[:done] if done else None), failure, vel


def _finish(
    env: PlatformReachEnv, act: FloatArray, failure: Failure | None, clipped: bool
) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
    """The rest of :meth:`MagBotEnv.step` after the physics: observation, reward, episode end, info."""
    env._steps += 1
    env._observe()
    if failure is None:
        failure = env._task_failure()
    reward, terms, success, extra = env._reward(act, failure, clipped)
    terminated = failure is not None or (env.terminate_on_success and success)
    truncated = not terminated and env._steps >= env.max_steps
    env._done = terminated or truncated
    return env._obs.copy(), float(reward), terminated, truncated, env._info(terms, success, failure, clipped, extra)
