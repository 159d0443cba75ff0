"""The vectorised PlatformReach on MuJoCo Warp: ``ReachVectorEnv(..., device="warp")`` (the GPU path).

The same environment as :class:`magbot6d.envs.vector.ReachVectorEnv` (the same sub-environments, observations,
rewards, infos, autoreset ``NEXT_STEP``), with the physics of all sub-environments stepped as the worlds of one
MuJoCo Warp batch (:class:`magbot6d.sim.warp_batch.WarpBatch`) instead of one ``mujoco.rollout`` each. Per step and
sub-environment, before anything moves:

1. the requested pose (workspace check or clip) and the step's setpoint rows, as on the CPU path
   (:meth:`magbot6d.envs.base.SimAdapter.request`, :meth:`~magbot6d.envs.base.SimAdapter.rows`);
2. the one guard, :func:`magbot6d.motion.guard.check_plan`, on every row, with the arguments the CPU path's
   execution loop passes (the first chunk of an episode against where the plant is, every later one joined to the
   last row sent); then the simulation's own per-row checks (tiles, mechanism). A refused chunk ends only that
   sub-environment's episode (``Failure("guard", ...)`` / ``"out_of_workspace"``) and none of it is stepped;
3. the rows' MuJoCo inputs, computed as the CPU path computes them for ``mujoco.rollout``
   (:class:`magbot6d.sim.rollout.BlockRollout`).

Then every world steps at once; a world that failed on the device (divergence, non-finite state, a PID integral
at its bound) ends its episode with ``Failure("simulation_error", ...)``. The sub-environments' simulations stay the
state's authority (what the observations read), updated from the device after each step.

Differences from the CPU path: the physics agrees at the physics level, not bit for bit (float32 on the device,
MuJoCo Warp's own solver; docs/scaling.md, "GPU path"); no :class:`~magbot6d.cell.record.Record` is kept
(``adapter.record()``: use ``device="cpu"`` to record an episode); ``threads`` does not apply.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.backends.sim import SimBackend
from magbot6d.backends.sim_rollout import block_inputs
from magbot6d.cell.plan import Plan
from magbot6d.envs.base import Failure
from magbot6d.envs.vector import ReachVectorEnv, _check_arguments, _finish
from magbot6d.errors import ConfigError, GuardViolation, OutOfWorkspace
from magbot6d.motion.guard import check_plan
from magbot6d.sim.rollout_inputs import CONTROL_SPEC, MagBotInputs, substep_setpoints
from magbot6d.sim.warp_batch import WarpBatch, warp_device

FloatArray = NDArray[np.float64]

__all__ = ["WarpReachVectorEnv"]

_Last = tuple[FloatArray, FloatArray, FloatArray]


class WarpReachVectorEnv(ReachVectorEnv):
    """``num_envs`` :class:`PlatformReachEnv` whose physics runs as one MuJoCo Warp batch.

    Made by ``ReachVectorEnv(num_envs, device="warp")`` (or ``"warp-cpu"``: Warp's CPU device, for debugging only).

    Args:
        num_envs: sub-environments (worlds).
        threads: must be None (the CPU path's thread count).
        device: ``"warp"`` (a CUDA GPU) or ``"warp-cpu"``.
        **kwargs: :class:`PlatformReachEnv` arguments (the same for every sub-environment).
    """

    def __init__(self, num_envs: int = 8, threads: int | None = None, *, device: str = "warp", **kwargs: Any) -> None:
        _check_arguments(num_envs, kwargs)
        if threads is not None:
            raise ConfigError(f"threads applies to device='cpu' only; device={device!r} steps every world at once")
        warp_device(device)  # the clear errors first, before any environment is built
        self.device = device
        self._make_envs(num_envs, kwargs)
        self._pool = None
        self._needs_reset = np.zeros(num_envs, dtype=bool)
        self._batch = WarpBatch([env.adapter.sim for env in self.envs], device)
        self._inputs = [MagBotInputs(env.adapter.sim, 0) for env in self.envs]
        self._last: list[_Last | None] = [None] * num_envs
        self._setpoint_ends: list[tuple[FloatArray, FloatArray | None]] = [(np.zeros((2, 3)), None)] * num_envs

    @property
    def device_name(self) -> str:
        """The device the worlds step on (Warp's name for it)."""
        return self._batch.device_name

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[FloatArray, dict[str, Any]]:
        out = super().reset(seed=seed, options=options)
        self._last = [None] * self.num_envs  # fresh episodes: no executed row to continue the guard from
        return out

    def step(self, actions: Any) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], NDArray[np.bool_], dict[str, Any]]:
        n = self.num_envs
        acts = np.asarray(actions, dtype=np.float64).reshape(n, 6)
        obs = np.empty((n, *self._obs_shape))
        rewards = np.zeros(n)
        terminated = np.zeros(n, dtype=bool)
        truncated = np.zeros(n, dtype=bool)
        infos: dict[str, Any] = {}
        steps = self.envs[0].adapter.substeps
        controls = np.empty((n, steps, self._batch_controls()))
        moving = np.zeros(n, dtype=bool)
        pending: list[tuple[int, FloatArray, list[float], bool, Failure | None, Plan | None]] = []
        for i, env in enumerate(self.envs):
            if self._needs_reset[i]:
                obs[i], info = env.reset()
                infos = self._add_info(infos, info, i)
                self._needs_reset[i] = False
                self._last[i] = None
                controls[i] = self._hold(i, steps)
                continue
            act = np.where(np.isfinite(acts[i]), np.clip(acts[i], -1.0, 1.0), 0.0)
            pose, failure, clipped = env.adapter.request(0, act)
            plan = None
            if failure is None:
                plan, failure = self._checked_rows(i, pose)
                if failure is not None:
                    self._requested(i, pose)  # as SimAdapter.advance: the request stands even when refused
            if plan is not None and failure is None:
                controls[i] = self._controls(i, plan)
                moving[i] = True
            else:
                controls[i] = self._hold(i, steps)
            pending.append((i, act, pose, clipped, failure, plan))
        results = self._batch.step(controls, moving.tolist()) if moving.any() else [None] * n
        for i, act, pose, clipped, failure, plan in pending:
            env = self.envs[i]
            if failure is None and plan is not None:
                reason = results[i]
                if reason is None:
                    self._executed(i, plan)
                else:
                    failure = Failure("simulation_error", reason)
                self._requested(i, pose)
            obs[i], rewards[i], terminated[i], truncated[i], info = _finish(env, act, failure, clipped)
            infos = self._add_info(infos, info, i)
            self._needs_reset[i] = terminated[i] or truncated[i]
        return obs, rewards, terminated, truncated, infos

    def close_extras(self, **kwargs: Any) -> None:
        for env in self.envs:
            env.close()

    # ------------------------------------------------------------------ one world
    def _batch_controls(self) -> int:
        return int(mujoco.mj_stateSize(self.envs[0].adapter.sim.model, CONTROL_SPEC))

    def _checked_rows(self, i: int, pose: list[float]) -> tuple[Plan | None, Failure | None]:
        """The step's setpoint rows, through the one guard and the simulation's per-row checks."""
        adapter = self.envs[i].adapter
        plan = adapter.rows([pose])
        execution = adapter.execution
        period = adapter.backend.cycle_period
        last = self._last[i]
        try:
            if last is None:
                start = adapter.backend.current_state()
                check_plan(plan, adapter.cell, limits=execution.limits, start=start, period=period)
            else:
                check_plan(plan, adapter.cell, limits=execution.limits, previous=last, period=period)
            sim = adapter.sim
            for row in plan.position[:, :, [0, 1, 5]]:
                sim._check_movers(0, row[0], row[1], coupled=True)
        except GuardViolation as exc:
            return None, Failure("guard", str(exc))
        except OutOfWorkspace as exc:
            return None, Failure("out_of_workspace", str(exc))
        return plan, None

    def _controls(self, i: int, plan: Plan) -> FloatArray:
        """(rows x steps, ncontrol) MuJoCo inputs of the rows, as the CPU path's rollout computes them."""
        backend = self.envs[i].adapter.backend
        assert isinstance(backend, SimBackend)  # one MagBot per reach environment
        block = plan.to_block()
        inputs = block_inputs(block, len(block), None, backend._feed_forward, backend._steps, backend._interpolate)
        sp, sv = substep_setpoints(inputs, self.envs[i].adapter.sim.timestep)
        self._setpoint_ends[i] = (sp[-1].copy(), None if sv is None else sv[-1].copy())
        return self._inputs[i].controls(inputs, sp, sv)

    def _hold(self, i: int, steps: int) -> FloatArray:
        """Inputs that leave a world's setpoints as they are (a world that does not move this step)."""
        sim = self.envs[i].adapter.sim
        row = np.empty(self._batch_controls())
        mujoco.mj_getState(sim.model, sim.data, row, CONTROL_SPEC)
        return np.repeat(row[None], steps, axis=0)

    def _executed(self, i: int, plan: Plan) -> None:
        """After a world ran its rows: the setpoint filter, the simulation's setpoint caches, the guard's join."""
        adapter = self.envs[i].adapter
        adapter.filter.commit()
        sim = adapter.sim
        end, velocity = self._setpoint_ends[i]
        sim._setpoints[0] = end
        for k in range(2):
            sim._gamma_set[0][k] = float(end[k, 2])
        sim._set_velocity[0] = 0.0 if velocity is None else velocity
        self._last[i] = (plan.position[-1], plan.velocity[-1], plan.acceleration[-1])
        backend = adapter.backend
        backend._last_setpoint = np.array(plan.position[-1])
        backend._time = float(plan.time[-1])

    def _requested(self, i: int, pose: list[float]) -> None:
        """The requested pose and its velocity become the sub-environment's command (as SimAdapter.advance)."""
        adapter = self.envs[i].adapter
        old = adapter.command[0]
        adapter.velocity[0] = [(new - was) * adapter._inv_period for was, new in zip(old, pose, strict=True)]
        adapter.command[0] = list(pose)
