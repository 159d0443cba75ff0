"""Reading a simulation and restoring it: mover and platform readings, control parameter sets, state snapshots.

Readings are taken from ``qpos``/``qvel``, which after ``mj_step`` belong to ``sim.time`` (body frames in
``data.xpos`` lag one step; docs/simulation.md, timing). A :class:`SimState` from :meth:`Readouts.get_state`
continues the simulation bit for bit, the active alpha/beta parameter set included.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from magbot6d.control.gains import AXES, AxisGains, parameter_set
from magbot6d.errors import ConfigError
from magbot6d.kinematics import PlatformPose
from magbot6d.rotations import matrix_to_euler, quat_to_matrix, unwrap_near
from magbot6d.sim.base import FloatArray
from magbot6d.sim.scene import check_filter_resolved
from magbot6d.sim.stepping import _STATE_SPEC, Stepping

__all__ = ["Readouts", "SimState"]


@dataclass(frozen=True)
class SimState:
    """Everything needed to continue a simulation bit for bit: MuJoCo's integration state and the setpoints."""

    physics: FloatArray
    """``mj_getState(..., mjSTATE_INTEGRATION)``: time, qpos, qvel, act, mocap, ctrl, warm start, ..."""
    setpoints: FloatArray
    """Mover setpoints (magbots, 2, 3): x, y, gamma (gamma unwrapped), m and rad."""
    set_velocity: FloatArray
    """Commanded mover velocities (magbots, 2, 3), world frame, m/s and rad/s."""
    param_set: int
    """Active alpha/beta parameter set."""
    eq_active: FloatArray
    """Active flags of all equality constraints (docking latches)."""
    free_setpoints: FloatArray = field(default_factory=lambda: np.zeros((0, 3)))
    """Free movers' setpoints (F, 3): x, y, gamma (gamma unwrapped), m and rad."""


class Readouts(Stepping):
    """The reading, parameter-set and snapshot part of :class:`~magbot6d.sim.Simulation`."""

    # ------------------------------------------------------------------ readings
    def mover_poses(self, magbot: int = 0) -> FloatArray:
        """(2, 6) mover poses: x, y (centre), z (bottom face above the tiles = flight height), alpha, beta,
        gamma (world, Rz Ry Rx; gamma unwrapped next to the setpoint), m and rad."""
        self._check_magbot(magbot)
        out = np.empty((2, 6))
        q = self.data.qpos
        for i in range(2):
            adr = self._mover_qpos[magbot][i]
            out[i, 0], out[i, 1] = q[adr], q[adr + 1]
            out[i, 2] = q[adr + 2] - self._half_height
            alpha, beta, gamma = matrix_to_euler(quat_to_matrix(q[adr + 3 : adr + 7]), self._gamma_set[magbot][i])
            out[i, 3], out[i, 4], out[i, 5] = alpha, beta, gamma
        return out

    def mover_velocities(self, magbot: int = 0) -> FloatArray:
        """(2, 6) mover velocities: linear (m/s) and angular (rad/s), both in the world frame."""
        self._check_magbot(magbot)
        out = np.empty((2, 6))
        d = self.data
        for i in range(2):
            adr = self._mover_qpos[magbot][i]
            dof = self._mover_dof[magbot][i]
            out[i, :3] = d.qvel[dof : dof + 3]
            rotation = quat_to_matrix(d.qpos[adr + 3 : adr + 7])
            out[i, 3:] = rotation @ d.qvel[dof + 3 : dof + 6]
        return out

    def mover_wrenches(self, magbot: int = 0) -> FloatArray:
        """(2, 6) controller outputs (Fx, Fy, Fz, Tx, Ty, Tz) in each mover's setpoint frame, N and Nm.

        The wrench applied during the last step: PID actuator forces plus the filtered derivative the node
        springs put on the mover.
        """
        self._check_magbot(magbot)
        d = self.data
        out = np.array(d.actuator_force[self._pid_actuators[magbot]], dtype=float)
        for i in range(2):
            for k, dof in enumerate(self._node_dofs[magbot][i]):
                if dof >= 0:
                    out[i, 3 + k] -= d.qfrc_spring[dof]
        return out

    def record_wrenches(self, n: int) -> FloatArray:
        """Step ``n`` times and return every step's wrenches, shape (n, magbots, 2, 6)."""
        out = np.empty((n, self.magbots, 2, 6))
        for k in range(n):
            self.step()
            for b in range(self.magbots):
                out[k, b] = self.mover_wrenches(b)
        return out

    def platform_pose(self, magbot: int = 0) -> PlatformPose:
        """Simulated platform pose (x, y, z, alpha, beta, gamma) at the centre ball joint, top-surface level."""
        self._check_magbot(magbot)
        m, d = self.model, self.data
        mujoco.mj_kinematics(m, d)
        body = self._platform_body[magbot]
        x, y, z = (float(v) for v in d.xpos[body])
        reference = self._platform_reference(magbot)
        alpha, beta, gamma = matrix_to_euler(d.xmat[body].reshape(3, 3), reference)
        return PlatformPose(x, y, z, alpha, beta, gamma)

    def _platform_reference(self, b: int) -> float:
        """A gamma within half a turn of the platform's: its heading unwrapped next to mover 1's set yaw."""
        s = self._setpoints[b]
        heading = math.atan2(s[1, 1] - s[0, 1], s[1, 0] - s[0, 0])
        return unwrap_near(heading, s[0, 2])

    @property
    def param_set(self) -> int:
        """Active alpha/beta parameter set."""
        return self._param_set

    # ------------------------------------------------------------------ gains
    def mover_params(self, axis: str, magbot: int = 0, mover: int = 0) -> AxisGains:
        """Gains of one mover axis under the active parameter set."""
        self._check_magbot(magbot)
        if mover not in (0, 1):
            raise ConfigError(f"mover is 0 or 1, got {mover!r}")
        gains = self.index.gains[magbot][mover]
        if axis in ("alpha", "beta"):
            base = gains.axis(axis)
            return replace(parameter_set(self._param_set), kffa=base.kffa, force_limit=base.force_limit)
        return gains.axis(axis)

    def set_param_set(self, param_set: int) -> None:
        """Switch the alpha/beta axes of every mover to parameter set 0, 1 or 2 (bumpless: integral force kept)."""
        new = parameter_set(param_set)
        check_filter_resolved(new.t1, self.timestep, param_set)
        m, d = self.model, self.data
        gains_of = self.index.gains
        drives = [(mv, gains_of[b][i]) for b, mb in enumerate(self.index.magbots) for i, mv in enumerate(mb.movers)]
        drives += [(free.mover, free.gains) for free in self.index.free_movers]
        for mover, gains in drives:
            for axis in ("alpha", "beta"):
                base = gains.axis(axis)
                old = replace(parameter_set(self._param_set), kffa=base.kffa, force_limit=base.force_limit)
                act_id = int(mover.actuators[AXES.index(axis)])
                adr = int(m.actuator_actadr[act_id])
                d.act[adr] *= old.ki / new.ki
                m.actuator_gainprm[act_id, 0] = new.ki
                m.actuator_biasprm[act_id, 1] = -new.kp
                if axis in mover.node_joints:
                    m.actuator_biasprm[act_id, 2] = 0.0
                    if new.t1 <= 0.0:
                        raise ConfigError("parameter sets with T1 = 0 need a scene built without filter nodes")
                    m.jnt_stiffness[mover.node_joints[axis]] = new.kd / new.t1
                    m.actuator_biasprm[mover.node_actuators[axis], 2] = -new.kd
                else:
                    m.actuator_biasprm[act_id, 2] = -new.kd
        self._param_set = param_set

    # ------------------------------------------------------------------ state
    def get_state(self) -> SimState:
        """A snapshot from which :meth:`set_state` continues bit for bit."""
        m, d = self.model, self.data
        physics = np.empty(mujoco.mj_stateSize(m, _STATE_SPEC))
        mujoco.mj_getState(m, d, physics, _STATE_SPEC)
        return SimState(
            physics=physics,
            setpoints=self._setpoints.copy(),
            set_velocity=self._set_velocity.copy(),
            param_set=self._param_set,
            eq_active=np.array(d.eq_active, dtype=float),
            free_setpoints=np.array(self._free_setpoints),
        )

    def set_state(self, state: SimState) -> None:
        """Restore a snapshot taken with :meth:`get_state` on this simulation."""
        if not isinstance(state, SimState):
            raise ConfigError(f"set_state takes a SimState from get_state, got {type(state).__name__}")
        m, d = self.model, self.data
        if (
            state.physics.shape != (mujoco.mj_stateSize(m, _STATE_SPEC),)
            or state.setpoints.shape != self._setpoints.shape
            or state.free_setpoints.shape != self._free_setpoints.shape
        ):
            raise ConfigError("this state belongs to a different scene (sizes differ)")
        if state.param_set != self._param_set:
            self.set_param_set(state.param_set)
        mujoco.mj_setState(m, d, state.physics, _STATE_SPEC)
        d.eq_active[:] = state.eq_active
        self._setpoints[:] = state.setpoints
        self._set_velocity[:] = state.set_velocity
        self._free_setpoints[:] = state.free_setpoints
        for b in range(self.magbots):
            for i in range(2):
                self._gamma_set[b][i] = float(state.setpoints[b, i, 2])
        self._reset_warnings()
        mujoco.mj_forward(m, d)
