"""The single-MagBot Gymnasium environment both tasks share: reset, step, termination, rendering, pickling.

A task (reach, transport) adds its observation block, reward terms and failure checks through four hooks;
everything else, the action handling and the rules for ending an episode, lives here once.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from magbot6d.envs.base import (
    COMMON_OBS,
    Failure,
    RenderedEnv,
    SimAdapter,
    check_episode_settings,
    common_bounds,
    common_layout,
    step_info,
)
from magbot6d.kinematics import PlatformPose

FloatArray = NDArray[np.float64]
ActionArray = NDArray[np.float32]


class MagBotEnv(RenderedEnv, gym.Env[FloatArray, ActionArray]):
    """One MagBot, one agent: actions are platform-pose increments, one step is one control period.

    Subclasses set ``self.observation_layout`` (name -> slice; the common block first) and implement
    :meth:`_sample_task`, :meth:`_task_observation`, :meth:`_task_failure` and :meth:`_reward`.

    Episode end:

    - **terminated** when the requested pose leaves the workspace (``workspace_mode="terminate"``), the one
      guard refuses the step's setpoint rows (``"guard"``), the simulation fails (a mover leaves its
      following-error limit, NaN), or the task fails (payload dropped);
      ``info["termination"]`` names the reason, ``info["termination_detail"]`` carries the library's message.
      The failing command is not executed. No exception leaves :meth:`step`.
    - **truncated** after ``time_limit`` seconds.

    A step after the episode has ended returns the last observation with reward 0 and ``terminated`` True
    (``info["termination"] == "episode_over"``); call :meth:`reset`.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "render_fps": 100}  # noqa: RUF012

    def __init__(
        self,
        adapter: SimAdapter,
        task_obs: int,
        task_low: FloatArray,
        task_high: FloatArray,
        *,
        time_limit: float,
        reset_noise: float,
        terminate_on_success: bool,
        render_mode: str | None,
        width: int,
        height: int,
    ) -> None:
        check_episode_settings(render_mode, self.metadata["render_modes"], time_limit, reset_noise)
        self.adapter = adapter
        self.render_mode = render_mode
        self.width, self.height = int(width), int(height)
        self.time_limit = float(time_limit)
        self.max_steps = max(1, round(self.time_limit / adapter.control_period))
        self.reset_noise = float(reset_noise)
        self.terminate_on_success = bool(terminate_on_success)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / adapter.control_period)}
        low, high = common_bounds(adapter.plant)
        self._low = np.concatenate([low, task_low])
        self._high = np.concatenate([high, task_high])
        self.observation_space = gym.spaces.Box(self._low, self._high, dtype=np.float64)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(6,), dtype=np.float32)
        self.observation_layout: dict[str, slice] = common_layout()
        self._obs = np.zeros(COMMON_OBS + task_obs)
        self._last_obs = self._obs.copy()
        self._steps = 0
        self._done = False
        self._renderer: Any = None
        self.platform = PlatformPose(*adapter.home[0])

    @property
    def dt(self) -> float:
        """Duration of one step (the control period), s (Gymnasium MuJoCo's name for it)."""
        return self.adapter.control_period

    # ------------------------------------------------------------------ task hooks
    def _sample_task(self, options: dict[str, Any]) -> None:
        """Draw the episode's task (target, goal) with ``self.np_random``; ``options`` from :meth:`reset`."""
        raise NotImplementedError

    def _task_observation(self, out: FloatArray) -> None:
        """Fill the task block ``out[42:]`` (the common block and ``self.platform`` are already current)."""
        raise NotImplementedError

    def _task_failure(self) -> Failure | None:
        """A task-specific reason to end the episode (e.g. the payload fell), or None."""
        return None

    def _reward(
        self, action: FloatArray, failure: Failure | None, clipped: bool
    ) -> tuple[float, dict[str, float], bool, dict[str, float]]:
        """(reward, reward terms, success, extra info) of the step just taken."""
        raise NotImplementedError

    def _start_pose(self, options: dict[str, Any]) -> list[float] | None:
        """A start pose to settle at, or None for the home state (cheap)."""
        start = options.get("start")
        return None if start is None else [float(v) for v in start]

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        start = self._start_pose(options)
        self.adapter.reset(None if start is None else [start])
        self.adapter.kick_movers(self.np_random, self.reset_noise)
        self._steps = 0
        self._done = False
        self._sample_task(options)
        self._observe()
        _, terms, success, extra = self._reward(np.zeros(6), None, False)
        info = self._info(terms, success, None, False, extra)
        return self._obs.copy(), info

    def step(self, action: ActionArray) -> tuple[FloatArray, float, bool, bool, dict[str, Any]]:
        if self._done:
            info = self._info({}, False, Failure("episode_over", "the episode has ended; call reset()"), False, {})
            return self._obs.copy(), 0.0, True, False, info
        act = np.asarray(action, dtype=np.float64).reshape(6)
        act = np.where(np.isfinite(act), np.clip(act, -1.0, 1.0), 0.0)
        adapter = self.adapter
        pose, failure, clipped = adapter.request(0, act)
        if failure is None:
            failure = adapter.advance([pose])
        self._steps += 1
        self._observe()
        if failure is None:
            failure = self._task_failure()
        reward, terms, success, extra = self._reward(act, failure, clipped)
        terminated = failure is not None or (self.terminate_on_success and success)
        truncated = not terminated and self._steps >= self.max_steps
        self._done = terminated or truncated
        return (
            self._obs.copy(),
            float(reward),
            terminated,
            truncated,
            self._info(terms, success, failure, clipped, extra),
        )

    def _observe(self) -> None:
        out = self._obs
        try:
            self.platform = PlatformPose(*self.adapter.read_common(0, out))
            self._task_observation(out)
            ok = bool(np.isfinite(out).all())
        except (ValueError, ArithmeticError):
            ok = False
        if ok:
            np.clip(out, self._low, self._high, out=out)
            self._last_obs[:] = out
        else:  # a failed simulation: keep the last finite observation
            out[:] = self._last_obs

    def _info(
        self,
        terms: dict[str, float],
        success: bool,
        failure: Failure | None,
        clipped: bool,
        extra: dict[str, float],
    ) -> dict[str, Any]:
        return step_info(terms, success, failure, clipped, self.adapter.time, extra)
