"""Stepping a simulation and its divergence guard: physics steps, setpoint extrapolation, failure reports.

Every step is guarded: a MuJoCo warning or a mover further than :data:`DIVERGENCE_LIMIT` /
:data:`DIVERGENCE_ANGLE` from its setpoint raises :class:`SimulationFailure`, which names the first failing
instant (a failed block of steps is replayed one by one from its start) and the body.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from magbot6d.errors import ConfigError, SimulationError
from magbot6d.sim.base import SimulationBase

__all__ = ["DIVERGENCE_ANGLE", "DIVERGENCE_LIMIT", "SimulationFailure", "Stepping"]

DIVERGENCE_LIMIT = 0.05
"""Following-error limit: a mover more than this far from its setpoint (m, any axis) is an error."""
DIVERGENCE_ANGLE = math.radians(45.0)
"""Following-error limit on each rotation axis, rad."""
_STATE_SPEC = int(mujoco.mjtState.mjSTATE_INTEGRATION)


class SimulationFailure(SimulationError):
    """The simulation diverged or MuJoCo warned; ``time`` (s) and ``body`` (name) say when and where."""

    def __init__(self, message: str, time: float, body: str) -> None:
        super().__init__(message)
        self.time = time
        self.body = body


class Stepping(SimulationBase):
    """The stepping part of :class:`~magbot6d.sim.Simulation`."""

    # ------------------------------------------------------------------ stepping
    def step(self, n: int = 1, extrapolate: bool = False) -> None:
        """Advance ``n`` physics steps; raises :class:`SimulationError` (time, body) if the simulation fails.

        ``extrapolate``: between setpoint updates, advance each mover setpoint with its commanded velocity
        every step (first-order hold), as a driver interpolates a PLC's 1 ms setpoints over its 250 us cycles.
        Without it the pose setpoint is held (zero-order hold) while the velocity and feed-forward inputs stay.
        """
        if extrapolate:
            if isinstance(n, bool) or not isinstance(n, int) or n < 1:
                raise ConfigError(f"step count must be an integer >= 1, got {n!r}")
            for k in range(n):
                if k:
                    self._advance_setpoints()
                self.step()
            return
        if n == 1:
            mujoco.mj_step(self.model, self.data)
            if self._warnings.any() or not self._movers_ok():
                self._raise_failure()
            return
        if isinstance(n, bool) or not isinstance(n, int) or n < 1:
            raise ConfigError(f"step count must be an integer >= 1, got {n!r}")
        self._step_guarded(n)

    def _advance_setpoints(self) -> None:
        """Move every mover setpoint on by one timestep of its commanded velocity."""
        d = self.data
        dt = self.timestep
        for b in range(self.magbots):
            sp, sv = self._setpoints[b], self._set_velocity[b]
            for i in range(2):
                if sv[i, 0] == 0.0 and sv[i, 1] == 0.0 and sv[i, 2] == 0.0:
                    continue
                sp[i, 0] += sv[i, 0] * dt
                sp[i, 1] += sv[i, 1] * dt
                sp[i, 2] += sv[i, 2] * dt
                g = float(sp[i, 2])
                self._gamma_set[b][i] = g
                mid = self._mocap[b][i]
                d.mocap_pos[mid, 0], d.mocap_pos[mid, 1] = sp[i, 0], sp[i, 1]
                d.mocap_quat[mid] = (math.cos(0.5 * g), 0.0, 0.0, math.sin(0.5 * g))

    def _step_guarded(self, n: int) -> None:
        m, d = self.model, self.data
        start = np.empty(mujoco.mj_stateSize(m, _STATE_SPEC))
        mujoco.mj_getState(m, d, start, _STATE_SPEC)
        mujoco.mj_step(m, d, n)
        if self._warnings.any() or not self._movers_ok():
            # Replay step by step from the start to report the first failing instant.
            mujoco.mj_setState(m, d, start, _STATE_SPEC)
            self._reset_warnings()
            for _ in range(n):
                mujoco.mj_step(m, d)
                if self._warnings.any() or not self._movers_ok():
                    break
            self._raise_failure()

    def _movers_ok(self) -> bool:
        """Every controller error (actuator lengths: mover pose in its setpoint frame) within the limits.

        One vectorised test on a contiguous array; the lengths are those of the step's start, so a divergence
        is caught one step late at most. NaN fails the test.
        """
        buffer = self._guard_buffer
        np.abs(self.data.actuator_length, out=buffer)
        buffer *= self._guard_scale
        return bool(buffer.max() < 1.0)

    def _reset_warnings(self) -> None:
        self.data.warning.number[:] = 0

    def _raise_failure(self) -> None:
        m, d = self.model, self.data
        time = float(d.time)
        cause = ""
        dof = -1
        for i in range(len(self._warnings)):
            if self._warnings[i]:
                warning = mujoco.mjtWarning(i).name
                info = int(d.warning.lastinfo[i])
                cause = f"MuJoCo warning {warning} (info {info})"
                if warning in ("mjWARN_BADQACC", "mjWARN_BADQVEL", "mjWARN_BADQPOS") and 0 <= info < m.nv:
                    dof = info
                elif warning == "mjWARN_BADCTRL" and 0 <= info < m.nu:
                    actuator = int(np.searchsorted(m.actuator_ctrladr, info, side="right") - 1)
                    site = int(m.actuator_trnid[actuator, 0])
                    dof = int(m.body_dofadr[m.site_bodyid[site]])
                break
        if dof < 0:
            bad = ~np.isfinite(d.qvel) | ~np.isfinite(d.qacc)
            if bad.any():
                dof = int(np.argmax(bad))
                cause = cause or "non-finite velocity or acceleration"
            else:
                dof = int(np.argmax(np.abs(d.qvel)))
        if not cause:
            pos = d.qpos[self._guard_qpos].reshape(-1, 3)
            err = np.abs(pos - d.mocap_pos[self._guard_mocap]).max(axis=1)
            dots = np.abs((d.qpos[self._guard_quat].reshape(-1, 4) * d.mocap_quat[self._guard_mocap]).sum(axis=1))
            angle = 2.0 * np.arccos(np.clip(dots, -1.0, 1.0))
            score = np.maximum(err / DIVERGENCE_LIMIT, angle / DIVERGENCE_ANGLE)
            worst = int(np.argmax(np.where(np.isfinite(score), score, np.inf)))
            body = self._guard_bodies[worst]
            cause = (
                f"mover is {err[worst] * 1e3:.1f} mm and {math.degrees(angle[worst]):.1f} deg from its setpoint "
                f"(following-error limits {DIVERGENCE_LIMIT * 1e3:.0f} mm, {math.degrees(DIVERGENCE_ANGLE):.0f} deg): "
                "the simulation diverged or the setpoint jumped"
            )
        else:
            body = int(m.dof_bodyid[dof]) if 0 <= dof < m.nv else 0
        name = self._body_names[body]
        self._reset_warnings()
        raise SimulationFailure(
            f"simulation failed at t = {time:.4f} s, body '{name}': {cause}; lower the timestep, check the "
            "controller gains and payload, or command a continuous motion",
            time,
            name,
        )
