"""A vectorised PlatformReach: ``num_envs`` reach environments stepped together (``gymnasium.vector.VectorEnv``).

Each sub-environment is a :class:`~magbot6d.envs.reach.PlatformReachEnv` and behaves exactly like one on its own
(the same observations, rewards and infos for the same seeds and actions): its step's setpoint rows are one chunk
of its own :class:`magbot6d.motion.execution.PlanExecution` on its own simulation backend. A step of the vector env
is :func:`magbot6d.envs.batch.advance_all` over the sub-environments: one guard pass over all their chunks
(vectorised, the full checks wherever the quick test is not sure; a refused chunk ends only its own episode, with
``info["termination"] == "guard"``, and nothing of it moves), then the physics of every passed chunk at once,
each a whole-block ``mujoco.rollout`` of its own simulation, on ``threads`` threads (the GIL released in C). The
Python parts (actions, setpoint filter, observations, rewards) run one sub-environment after the other.

Autoreset: ``NEXT_STEP`` (Gymnasium's default): the step after an episode ended resets that sub-environment
(reward 0, not terminated or truncated) and returns its first observation.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space
from numpy.typing import NDArray

from magbot6d.envs.base import Failure
from magbot6d.envs.batch import advance_all
from magbot6d.envs.reach import PlatformReachEnv
from magbot6d.errors import ConfigError

FloatArray = NDArray[np.float64]

__all__ = ["ReachVectorEnv"]


def _check_arguments(num_envs: object, kwargs: dict[str, Any]) -> None:
    """The arguments every device's vector env refuses: a bad count, a render mode."""
    if isinstance(num_envs, bool) or not isinstance(num_envs, int) or num_envs < 1:
        raise ConfigError(f"num_envs must be an integer >= 1, got {num_envs!r}")
    if kwargs.get("render_mode") is not None:
        raise ConfigError("ReachVectorEnv does not render; render one PlatformReachEnv instead")


class ReachVectorEnv(VectorEnv[Any, Any, Any]):
    """``num_envs`` :class:`PlatformReachEnv` with their physics stepped together.

    Args:
        num_envs: sub-environments.
        threads: threads stepping the sub-environments (default: one per core, at most ``num_envs``).
        device: ``"cpu"`` (MuJoCo, this module); ``"warp"`` steps the sub-environments as one MuJoCo Warp batch
            on a CUDA GPU, ``"warp-cpu"`` the same on the CPU for debugging only
            (:class:`magbot6d.envs.vector_warp.WarpReachVectorEnv`, the ``gpu`` extra).
        **kwargs: :class:`PlatformReachEnv` arguments (the same for every sub-environment).
    """

    def __new__(cls, *args: Any, device: str = "cpu", **kwargs: Any) -> ReachVectorEnv:
        if cls is ReachVectorEnv and device != "cpu":  # the GPU path: same API, its own class (then its __init__)
            from magbot6d.envs.vector_warp import WarpReachVectorEnv

            return super().__new__(WarpReachVectorEnv)
        return super().__new__(cls)

    def __init__(self, num_envs: int = 8, threads: int | None = None, *, device: str = "cpu", **kwargs: Any) -> None:
        _check_arguments(num_envs, kwargs)
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
        count = min(num_envs, cores) if threads is None else int(threads)
        if count < 1:
            raise ConfigError(f"threads must be at least 1, got {threads!r}")
        self._make_envs(num_envs, kwargs)
        self._threads = count
        self._pool = ThreadPoolExecutor(max_workers=count) if count > 1 else None
        self._needs_reset = np.zeros(num_envs, dtype=bool)

    def _make_envs(self, num_envs: int, kwargs: dict[str, Any]) -> None:
        """The sub-environments and the batched spaces (every device's)."""
        self.metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP}
        self.envs = [PlatformReachEnv(**kwargs) for _ in range(num_envs)]
        self._obs_shape: tuple[int, ...] = tuple(self.envs[0].observation_space.shape or ())
        self.num_envs = num_envs
        self.single_observation_space = self.envs[0].observation_space
        self.single_action_space = self.envs[0].action_space
        self.observation_space = batch_space(self.single_observation_space, num_envs)
        self.action_space = batch_space(self.single_action_space, num_envs)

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
        pending: list[tuple[int, FloatArray, list[float], bool, Failure | None]] = []
        for i, env in enumerate(self.envs):
            if self._needs_reset[i]:
                obs[i], info = env.reset()
                infos = self._add_info(infos, info, i)
                self._needs_reset[i] = False
                continue
            act = np.where(np.isfinite(acts[i]), np.clip(acts[i], -1.0, 1.0), 0.0)
            pose, failure, clipped = env.adapter.request(0, act)
            pending.append((i, act, pose, clipped, failure))
        moving = [i for i, _, _, _, failure in pending if failure is None]
        poses = {i: pose for i, _, pose, _, _ in pending}
        results = advance_all(
            [self.envs[i].adapter for i in moving], [[poses[i]] for i in moving], self._pool, self._threads
        )
        outcome = iter(results)
        for i, act, _, clipped, failure in pending:
            env = self.envs[i]
            if failure is None:
                failure = next(outcome)
            obs[i], rewards[i], terminated[i], truncated[i], info = _finish(env, act, failure, clipped)
            infos = self._add_info(infos, info, i)
            self._needs_reset[i] = terminated[i] or truncated[i]
        return obs, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)
            self._pool = None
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
