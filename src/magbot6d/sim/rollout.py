"""Whole setpoint blocks executed inside MuJoCo: ``mujoco.rollout`` instead of one Python call per physics step.

The movers' controllers already run inside MuJoCo (native PID actuators and filter nodes,
:mod:`magbot6d.sim.mover`); per step Python only writes the setpoint: the mocap pose and the PID actuators'
velocity and feed-forward inputs (:meth:`magbot6d.sim.setpoints.Setpoints._write_setpoints`). Those inputs
depend on the block's setpoints alone, never on the simulated state, so a block's inputs for every physics step
are computed up front here, with the same arithmetic in the same order, and the block runs in one
``mujoco.rollout`` call (control inputs: ``ctrl``, ``mocap_pos``, ``mocap_quat``, ``eq_active``; initial state:
the simulation's own, warm start included). The physics is the same model stepped by the same ``mj_step``.

What a cycle records is read from sensors of a *recording model*: the simulation's own spec compiled once more
with sensors added (sensors are outputs only; they feed nothing back): the PID actuators' lengths (the
divergence guard's following errors) and forces (the controllers' wrench), and the platform body's frame (the
platform truth). MuJoCo computes sensors in the forward pass at the start of each step, i.e. at the instant the
Python loop reads them. The filter nodes' spring torques come from the pre-step joint angles.

After the rollout the simulation's ``MjData`` is set to the rollout's final integration state (warm start,
controls, mocap included), so stepping on in Python continues exactly where the block ended; quantities MuJoCo
derives inside a step (``actuator_force``, body frames) are those of the block's start until the next step, so the
caller runs a block's last cycle in Python (:class:`magbot6d.backends.sim.SimBackend` does). A MuJoCo warning or a
following error beyond the divergence limits is not reported from here: the caller replays the block in Python
from its start, which raises the usual :class:`~magbot6d.sim.stepping.SimulationFailure` at the first failing
instant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import cast

import mujoco
import mujoco.rollout
import numpy as np

from magbot6d.errors import SimulationError
from magbot6d.rotations import matrix_to_euler, unwrap_near
from magbot6d.sim.base import FloatArray, SimulationBase
from magbot6d.sim.rollout_inputs import CONTROL_SPEC, BlockInputs, MagBotInputs, substep_setpoints
from magbot6d.sim.stepping import _STATE_SPEC, Stepping

__all__ = ["CONTROL_SPEC", "BlockInputs", "BlockOutputs", "BlockRollout", "StartedBlock"]

_FULL = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


@dataclass(frozen=True, eq=False)
class StartedBlock:
    """A block :meth:`BlockRollout.begin` prepared: its MuJoCo inputs and the arrays its rollout fills."""

    rollout: BlockRollout
    inputs: BlockInputs
    tail: bool
    """Whether the block's last cycle is left to :meth:`BlockRollout.end` (stepped on the simulation's own data)."""
    setpoints: FloatArray
    """(N * steps, 2, 3) the setpoint of every physics step."""
    velocities: FloatArray | None
    control: FloatArray
    """(N * steps, ncontrol) the MuJoCo inputs of every physics step."""
    warmstart: FloatArray
    state: FloatArray
    """(1, nstep, nstate) the rollout's states, filled by :meth:`step`."""
    sensors: FloatArray

    def step(self) -> None:
        """Roll the block out in MuJoCo from the simulation's state at :meth:`BlockRollout.begin`."""
        r = self.rollout
        nstep = self.state.shape[1]
        r._pool.rollout(
            [r.model],
            [r.data],
            r._state0.reshape(1, -1),
            np.ascontiguousarray(self.control[:nstep]).reshape(1, nstep, -1),
            control_spec=CONTROL_SPEC,
            initial_warmstart=self.warmstart,
            skip_checks=True,
            nstep=nstep,
            state=self.state,
            sensordata=self.sensors,
        )


@dataclass(frozen=True)
class BlockOutputs:
    """What each cycle of a block recorded (at its start, before its setpoint acted), or a failure.

    Attributes:
        mover_pose: (N, 2, 6) mover poses (as :meth:`Readouts.mover_poses`).
        platform_pose: (N, 6) platform poses (as :meth:`Readouts.platform_pose`).
        mover_wrench: (N, 2, 6) the controllers' wrench in the cycle's first physics step.
        failed: True when MuJoCo warned or a mover left the divergence limits: nothing of the block counts,
            the simulation is back at the block's start (replay it in Python for the report).
    """

    mover_pose: FloatArray
    platform_pose: FloatArray
    mover_wrench: FloatArray
    failed: bool = False


_FAILED = BlockOutputs(np.empty((0, 2, 6)), np.empty((0, 6)), np.empty((0, 2, 6)), failed=True)


class BlockRollout:
    """Run blocks of one MagBot's mover setpoints on a :class:`~magbot6d.sim.Simulation` with ``mujoco.rollout``.

    Args:
        simulation: the simulation (its model, data and setpoint caches are used and updated).
        magbot: the MagBot whose movers the blocks command.
    """

    def __init__(self, simulation: SimulationBase, magbot: int = 0) -> None:
        sim = self._sim = simulation
        sim._check_magbot(magbot)
        self._b = b = magbot
        m = sim.model
        spec = sim.index.spec.copy()
        pid = [int(a) for a in np.asarray(sim._pid_actuators[b]).ravel()]
        guarded = [int(a) for a in np.flatnonzero(sim._guard_scale)]
        act = mujoco.mjtObj.mjOBJ_ACTUATOR
        for a in guarded:
            spec.add_sensor(type=mujoco.mjtSensor.mjSENS_ACTUATORPOS, objtype=act, objname=mujoco.mj_id2name(m, act, a))
        for a in pid:
            spec.add_sensor(type=mujoco.mjtSensor.mjSENS_ACTUATORFRC, objtype=act, objname=mujoco.mj_id2name(m, act, a))
        platform = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, sim._platform_body[b])
        body = mujoco.mjtObj.mjOBJ_XBODY
        spec.add_sensor(type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=body, objname=platform)
        spec.add_sensor(type=mujoco.mjtSensor.mjSENS_FRAMEQUAT, objtype=body, objname=platform)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._n_guard = len(guarded)
        self._guarded = np.array(guarded, dtype=int)
        self._pid = np.array(pid, dtype=int)
        self._platform = int(sim._platform_body[b])
        self._guard_scale = np.asarray(sim._guard_scale)[guarded]
        self._n_pid = len(pid)
        self._inputs = MagBotInputs(sim, b)
        self._ncontrol = self._inputs.ncontrol
        self._own_columns = self._inputs.columns
        # Filter nodes: (mover, wrench column, qpos address, joint id) of each node spring.
        self._nodes: list[tuple[int, int, int, int]] = []
        for i in range(2):
            for k, dof in enumerate(sim._node_dofs[b][i]):
                if dof >= 0:
                    joint = int(m.dof_jntid[dof])
                    self._nodes.append((i, 3 + k, int(m.jnt_qposadr[joint]), joint))
        self._mover_qpos = [sim._mover_qpos[b][i] for i in range(2)]
        self._mover_position = np.array([adr + k for adr in self._mover_qpos for k in range(3)], dtype=int)
        self._mover_quat = np.array([adr + k for adr in self._mover_qpos for k in range(3, 7)], dtype=int)
        self._qpos0 = 1  # qpos starts after time in a FULLPHYSICS state vector
        self._state0 = np.empty(mujoco.mj_stateSize(m, _FULL))
        self._integration = np.empty(mujoco.mj_stateSize(m, _STATE_SPEC))
        self._start = np.empty_like(self._integration)
        # One rollout object for every block (no thread pool: the calling thread steps), called without the
        # wrapper's per-call shape inference (the arrays are made here with exactly the shapes it needs).
        self._pool = mujoco.rollout.Rollout(nthread=0)
        self._nstate = mujoco.mj_stateSize(m, _FULL)

    # ------------------------------------------------------------------ one block
    def run(self, inputs: BlockInputs, tail: bool = False) -> BlockOutputs:
        """Execute ``inputs`` (checked by the caller: finite, on the tiles, within the mechanism) in one rollout.

        ``tail``: the block's last cycle runs on the simulation's own ``MjData`` (``mj_step`` from the rollout's
        end), so that what MuJoCo derives inside a step (actuator forces, body frames) is what the Python loop
        leaves after that cycle; its outputs are read from that data. False: every cycle in the rollout (what a
        step derives stays stale: the caller steps on in Python)."""
        started = self.begin(inputs, tail)
        started.step()
        return self.end(started)

    def begin(self, inputs: BlockInputs, tail: bool = False) -> StartedBlock:
        """:meth:`run`'s first part: the block's MuJoCo inputs and its start. :meth:`StartedBlock.step` then rolls it
        out (MuJoCo's C, the GIL released: the blocks of several simulations may step at once on threads,
        :mod:`magbot6d.backends.sim_batch`), and :meth:`end` reads it and continues the simulation from there."""
        sim = self._sim
        steps = int(inputs.steps)
        n = inputs.position.shape[0]
        sp, sv = substep_setpoints(inputs, sim.timestep)
        control = self._inputs.controls(inputs, sp, sv)
        d0 = sim.data
        mujoco.mj_getState(sim.model, d0, self._state0, _FULL)
        mujoco.mj_getState(sim.model, d0, self._start, _STATE_SPEC)
        self._sync_parameters()
        nstep = (n - 1 if tail else n) * steps  # physics steps inside the rollout
        return StartedBlock(
            self, inputs, tail, sp, sv, control, np.array(d0.qacc_warmstart, dtype=float).reshape(1, -1),
            np.empty((1, nstep, self._nstate)), np.empty((1, nstep, self.model.nsensordata)),
        )  # fmt: skip

    def end(self, started: StartedBlock) -> BlockOutputs:
        """:meth:`run`'s last part, after ``started`` (:meth:`begin`) stepped: its outputs, or its failure."""
        sim, b, m = self._sim, self._b, self.model
        inputs, tail, control = started.inputs, started.tail, started.control
        sp, sv = started.setpoints, started.velocities
        steps = int(inputs.steps)
        n = inputs.position.shape[0]
        state0, start, d0 = self._state0, self._start, sim.data
        inner = n - 1 if tail else n  # cycles inside the rollout
        state, sensors = started.state[0], started.sensors[0]
        if self.data.warning.number.any() or not self._guard_ok(sensors):
            return _FAILED
        # The state each cycle starts from: the initial one, then the state after each cycle's last step.
        qpos = np.empty((n, m.nq))
        q0 = self._qpos0
        qpos[0] = state0[q0 : q0 + m.nq]
        qpos[1:] = state[steps - 1 :: steps, q0 : q0 + m.nq][: n - 1]
        # Continue the simulation where the rollout ended: its integration state.
        final = self._integration
        mujoco.mj_getState(m, self.data, final, _STATE_SPEC)
        mujoco.mj_setState(sim.model, d0, final, _STATE_SPEC)
        last = sp[steps - 1 :: steps]  # each cycle's last (extrapolated) setpoint
        tail_platform = None
        if tail:
            stepped = self._step_tail(control[inner * steps :], last[-2])
            if stepped is None:  # the simulation is back at the block's start
                mujoco.mj_setState(sim.model, d0, start, _STATE_SPEC)
                d0.warning.number[:] = 0
                return _FAILED
            last_row, tail_platform = stepped
            first = np.concatenate([sensors[::steps], last_row[None]])
        else:
            first = sensors[::steps]  # every cycle's first physics step
        # Setpoints at the start of each cycle: the previous cycle's last (extrapolated) setpoint.
        reference = np.empty((n, 2, 3))
        reference[0] = sim._setpoints[b]
        reference[1:] = last[:-1]
        movers, platform = self._poses(qpos, first, reference)
        if tail_platform is not None:  # the last cycle's platform as the Python loop reads it (its frame)
            platform[-1] = tail_platform
        wrench = self._wrenches(first, qpos)
        # The setpoint caches, as set_mover_targets leaves them after the block's last physics step.
        end = last[-1]
        sim._setpoints[b] = end
        for i in range(2):
            sim._gamma_set[b][i] = float(end[i, 2])
        sim._set_velocity[b] = 0.0 if sv is None else sv[-1]
        return BlockOutputs(movers, platform, wrench)

    def _platform_reading(self, setpoints: FloatArray) -> FloatArray:
        """(6,) the platform pose from the simulation's body frame (computed by the step that just ran, at its
        start), gamma unwrapped as :meth:`~magbot6d.sim.Simulation.platform_pose` does for the (2, 3) mover
        ``setpoints`` of that instant: the same numbers the Python loop records."""
        d0, body = self._sim.data, self._platform
        heading = math.atan2(setpoints[1, 1] - setpoints[0, 1], setpoints[1, 0] - setpoints[0, 0])
        alpha, beta, gamma = matrix_to_euler(d0.xmat[body].reshape(3, 3), unwrap_near(heading, setpoints[0, 2]))
        x, y, z = (float(v) for v in d0.xpos[body])
        return np.array([x, y, z, alpha, beta, gamma])

    def _guard_ok(self, sensors: FloatArray) -> bool:
        """Every following error of the (nstep, nsensordata) sensors within the divergence limits (NaN fails)."""
        guard = np.abs(sensors[:, : self._n_guard])
        guard *= self._guard_scale
        return bool(guard.max() < 1.0)

    def _step_tail(self, control: FloatArray, setpoints: FloatArray) -> tuple[FloatArray, FloatArray] | None:
        """Step the simulation through the (steps, ncontrol) inputs of one cycle with its own
        :meth:`~magbot6d.sim.Simulation.step` (and its divergence guard). Returns the cycle's first step as one
        sensor row of the recording model (following errors, PID forces, platform frame) and the platform pose as
        the Python loop reads it then (:meth:`_platform_reading`, ``setpoints`` the (2, 3) mover setpoints of that
        instant), or None where a step failed (SimulationError)."""
        sim = self._sim
        d0, m0 = sim.data, sim.model
        row = np.empty(self.model.nsensordata)
        platform = np.empty(6)
        g, p = self._n_guard, self._n_pid
        stepping = cast(Stepping, sim)
        for k in range(control.shape[0]):
            mujoco.mj_setState(m0, d0, control[k], CONTROL_SPEC)
            try:
                stepping.step(1)  # mj_step and the simulation's own divergence guard
            except SimulationError:
                return None
            if k == 0:  # what the step computed at its start, where the rollout's sensors read it
                row[:g] = d0.actuator_length[self._guarded]
                row[g : g + p] = d0.actuator_force[self._pid]
                row[g + p : g + p + 3] = d0.xpos[self._platform]
                row[g + p + 3 : g + p + 7] = d0.xquat[self._platform]
                platform = self._platform_reading(setpoints)
        return row, platform

    def _rollout(self, state0: FloatArray, control: FloatArray, warmstart: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(nstep, nstate) states and (nstep, nsensordata) sensors of one rollout from ``state0`` (model parameters
        synchronised first)."""
        self._sync_parameters()
        m = self.model
        nstep = control.shape[0]
        state = np.empty((1, nstep, self._nstate))
        sensors = np.empty((1, nstep, m.nsensordata))
        self._pool.rollout(
            [m],
            [self.data],
            state0.reshape(1, -1),
            control.reshape(1, nstep, -1),
            control_spec=CONTROL_SPEC,
            initial_warmstart=np.array(warmstart, dtype=float).reshape(1, -1),
            skip_checks=True,
            nstep=nstep,
            state=state,
            sensordata=sensors,
        )
        return state[0], sensors[0]

    def run_controls(self, control: FloatArray) -> bool:
        """Step the simulation through (nstep, ncontrol) inputs of :data:`CONTROL_SPEC`, one row per physics step.

        True: done, the simulation continues from the end (its setpoint caches are the caller's; what MuJoCo
        derives inside a step, e.g. ``actuator_force``, is stale until the next step: read ``qpos``/``qvel``).
        False: MuJoCo warned or a mover left the divergence limits; the simulation is unchanged (replay it in
        Python to report).
        Releases the GIL while MuJoCo steps, so several simulations run at once on threads
        (:class:`magbot6d.sim.batch.SimulationBatch`).
        """
        sim, m = self._sim, self.model
        state0 = np.empty(self._nstate)
        mujoco.mj_getState(sim.model, sim.data, state0, _FULL)
        data = self.data
        control = np.ascontiguousarray(control, dtype=float)
        if control.ndim != 2 or control.shape[1] != self._ncontrol:
            raise ValueError(f"control must be (nstep, {self._ncontrol}), got {control.shape}")
        _, sensors = self._rollout(state0, control, sim.data.qacc_warmstart)
        guard = np.abs(sensors[:, : self._n_guard]) * self._guard_scale
        if bool(np.asarray(data.warning.number).any()) or not bool(np.all(guard < 1.0)):
            return False
        final = np.empty(mujoco.mj_stateSize(m, _STATE_SPEC))
        mujoco.mj_getState(m, data, final, _STATE_SPEC)
        mujoco.mj_setState(sim.model, sim.data, final, _STATE_SPEC)
        return True

    def controls(self, inputs: BlockInputs, base: FloatArray | None = None) -> FloatArray:
        """(N * steps, ncontrol) the :data:`CONTROL_SPEC` inputs of every physics step of ``inputs`` for this
        MagBot (for :meth:`run_controls`): its movers' inputs as ``set_mover_targets`` writes them, every other
        input as the simulation holds it now, or, given ``base`` (another MagBot's :meth:`controls` of the same
        steps), as ``base`` has it: several MagBots of one simulation in one rollout."""
        sp, sv = substep_setpoints(inputs, self._sim.timestep)
        return self._inputs.controls(inputs, sp, sv, None if base is None else np.array(base, dtype=float))

    # ------------------------------------------------------------------ inputs
    def _sync_parameters(self) -> None:
        """Copy what a simulation edits in its model after compiling (the alpha/beta parameter sets)."""
        src, dst = self._sim.model, self.model
        dst.actuator_gainprm[:] = src.actuator_gainprm
        dst.actuator_biasprm[:] = src.actuator_biasprm
        dst.jnt_stiffness[:] = src.jnt_stiffness

    # ------------------------------------------------------------------ readings
    def _poses(self, qpos: FloatArray, sensors: FloatArray, reference: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(N, 2, 6) mover poses (as :meth:`Readouts.mover_poses`) and (N, 6) platform poses (as
        :meth:`Readouts.platform_pose`) from the (N, nq) joint positions and (N, nsensordata) sensors at each cycle's
        start, gamma unwrapped nearest the (N, 2, 3) mover setpoints of that instant; all rotations in one pass."""
        n = qpos.shape[0]
        half = self._sim._half_height
        start = self._n_guard + self._n_pid
        heading = np.arctan2(reference[:, 1, 1] - reference[:, 0, 1], reference[:, 1, 0] - reference[:, 0, 0])
        g1 = reference[:, 0, 2]
        quats = np.empty((3, n, 4))
        references = np.empty((3, n))
        movers = np.empty((n, 2, 6))
        movers[:, :, :3] = qpos[:, self._mover_position].reshape(n, 2, 3)
        movers[:, :, 2] -= half
        quats[:2] = np.swapaxes(qpos[:, self._mover_quat].reshape(n, 2, 4), 0, 1)
        references[:2] = reference[:, :, 2].T
        quats[2] = sensors[:, start + 3 : start + 7]
        references[2] = heading + 2.0 * np.pi * np.rint((g1 - heading) / (2.0 * np.pi))
        euler = _quat_euler(quats.reshape(3 * n, 4), references.reshape(3 * n)).reshape(3, n, 3)
        movers[:, 0, 3:] = euler[0]
        movers[:, 1, 3:] = euler[1]
        platform = np.empty((n, 6))
        platform[:, :3] = sensors[:, start : start + 3]
        platform[:, 3:] = euler[2]
        return movers, platform

    def _wrenches(self, sensors: FloatArray, qpos: FloatArray) -> FloatArray:
        m = self._sim.model
        force = sensors[:, self._n_guard : self._n_guard + self._n_pid].reshape(-1, 2, 6).copy()
        for i, column, adr, joint in self._nodes:
            spring = -float(m.jnt_stiffness[joint]) * (qpos[:, adr] - float(m.qpos_spring[adr]))
            force[:, i, column] -= spring
        return force


def _quat_euler(quat: FloatArray, gamma_reference: FloatArray) -> FloatArray:
    """(N, 3) alpha, beta, gamma of (N, 4) quaternions (w, x, y, z), gamma unwrapped nearest the references
    (:func:`magbot6d.rotations.quat_to_euler`, vectorised)."""
    q = quat / np.sqrt(np.add.reduce(quat * quat, axis=1, keepdims=True))  # np.linalg.norm's arithmetic
    w, x, y, z = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    r20 = 2 * (x * z - w * y)
    r21 = 2 * (y * z + w * x)
    r22 = 1 - 2 * (x * x + y * y)
    r10 = 2 * (x * y + w * z)
    r00 = 1 - 2 * (y * y + z * z)
    out = np.empty((q.shape[0], 3))
    out[:, 1] = np.arcsin(np.minimum(np.maximum(-r20, -1.0), 1.0))  # np.clip's values, without its overhead
    out[:, 0] = np.arctan2(r21, r22)
    gamma = np.arctan2(r10, r00)
    out[:, 2] = gamma + 2.0 * np.pi * np.rint((gamma_reference - gamma) / (2.0 * np.pi))
    return out
