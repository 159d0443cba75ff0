"""A whole cell's setpoint block inside MuJoCo: every MagBot and free mover of a simulation in one ``mujoco.rollout``.

The cell's twin of :class:`magbot6d.sim.rollout.BlockRollout` (which runs one MagBot's block): the inputs of every
physics step come from :mod:`magbot6d.sim.rollout_inputs` (each MagBot's and each free mover's columns written into
one control array), and what a cycle records is read from sensors of a recording model, the simulation's spec with
sensors added for every MagBot (PID forces, platform frame) and every free mover (PID forces). The simulation's
``MjData`` continues from the rollout's final integration state; what MuJoCo derives inside a step (actuator forces,
body frames) is then that of an earlier step until the next one, so the caller steps a block's last cycle in Python
(:class:`magbot6d.backends.sim_cell.CellSimBackend` does). A MuJoCo warning or a following error beyond the
divergence limits leaves the simulation where it was: the caller replays the rows in Python, which reports them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import mujoco.rollout
import numpy as np

from magbot6d.sim.base import FloatArray
from magbot6d.sim.rollout import _quat_euler
from magbot6d.sim.rollout_inputs import CONTROL_SPEC, BlockInputs, FreeMoverInputs, MagBotInputs, substep_setpoints
from magbot6d.sim.stepping import _STATE_SPEC

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.sim.simulation import Simulation

__all__ = ["CellOutputs", "CellRollout"]

_FULL = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)


@dataclass(frozen=True)
class CellOutputs:
    """What each cycle recorded at its start, before its setpoint acted.

    Attributes:
        magbot_movers: (N, M, 2, 6) each MagBot's mover poses (as ``mover_poses``).
        magbot_wrenches: (N, M, 2, 6) their controllers' wrench in the cycle's first physics step.
        platforms: (N, M, 6) each MagBot's platform pose (as ``platform_pose``).
        free_movers: (N, F, 6) the free movers' poses (as ``free_mover_poses``).
        free_wrenches: (N, F, 6) their controllers' wrench (as ``free_mover_wrenches``).
    """

    magbot_movers: FloatArray
    magbot_wrenches: FloatArray
    platforms: FloatArray
    free_movers: FloatArray
    free_wrenches: FloatArray


class CellRollout:
    """Run blocks of every MagBot's and free mover's setpoints of ``simulation`` in one rollout each."""

    def __init__(self, simulation: Simulation) -> None:
        sim = self._sim = simulation
        m = sim.model
        spec = sim.index.spec.copy()
        act, body = mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_XBODY
        guarded = [int(a) for a in np.flatnonzero(sim._guard_scale)]
        forces = [int(a) for b in range(sim.magbots) for a in np.asarray(sim._pid_actuators[b]).ravel()]
        forces += [int(a) for index in sim._free for a in np.asarray(index.mover.actuators).ravel()]
        for a in guarded:
            spec.add_sensor(type=mujoco.mjtSensor.mjSENS_ACTUATORPOS, objtype=act, objname=mujoco.mj_id2name(m, act, a))
        for a in forces:
            spec.add_sensor(type=mujoco.mjtSensor.mjSENS_ACTUATORFRC, objtype=act, objname=mujoco.mj_id2name(m, act, a))
        for b in range(sim.magbots):
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, sim._platform_body[b])
            spec.add_sensor(type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=body, objname=name)
            spec.add_sensor(type=mujoco.mjtSensor.mjSENS_FRAMEQUAT, objtype=body, objname=name)
        self.model = spec.compile()
        self.data = mujoco.MjData(self.model)
        self._n_guard = len(guarded)
        self._guard_scale = np.asarray(sim._guard_scale)[guarded]
        self._force0 = len(guarded)
        self._frame0 = len(guarded) + len(forces)
        self._magbots = [MagBotInputs(sim, b) for b in range(sim.magbots)]
        self._free = [FreeMoverInputs(sim, j) for j in range(sim.free_count)]
        # Every mover's qpos address (MagBots' pairs first, then the free movers) and its filter-node springs
        # (mover, wrench column, qpos address, joint).
        self._qpos = [sim._mover_qpos[b][i] for b in range(sim.magbots) for i in range(2)]
        self._qpos += [index.mover.qpos for index in sim._free]
        self._nodes: list[tuple[int, int, int, int]] = []
        for k, dofs in enumerate([sim._node_dofs[b][i] for b in range(sim.magbots) for i in range(2)]):
            self._add_nodes(k, dofs)
        for j, index in enumerate(sim._free):
            self._add_nodes(2 * sim.magbots + j, [index.mover.node_dofs.get(axis, -1) for axis in ("alpha", "beta")])
        self._pool = mujoco.rollout.Rollout(nthread=0)

    def _add_nodes(self, mover: int, dofs: list[int]) -> None:
        m = self._sim.model
        for k, dof in enumerate(dofs):
            if dof >= 0:
                joint = int(m.dof_jntid[dof])
                self._nodes.append((mover, 3 + k, int(m.jnt_qposadr[joint]), joint))

    def run(self, magbots: list[BlockInputs], free: list[BlockInputs]) -> CellOutputs | None:
        """Execute each MagBot's and free mover's ``inputs`` (N cycles each; checked by the caller: finite, on the
        tiles, within the mechanism) in one rollout from the simulation's state; None: MuJoCo warned or a mover
        left the divergence limits, the simulation is unchanged."""
        sim, m = self._sim, self.model
        steps = int((magbots or free)[0].steps)
        subs = [substep_setpoints(inputs, sim.timestep) for inputs in (*magbots, *free)]
        control: FloatArray | None = None
        writers: list[MagBotInputs | FreeMoverInputs] = [*self._magbots, *self._free]
        for writer, inputs, (sp, sv) in zip(writers, (*magbots, *free), subs, strict=True):
            control = writer.controls(inputs, sp, sv, control)
        assert control is not None
        nstep = control.shape[0]
        state0 = np.empty(mujoco.mj_stateSize(sim.model, _FULL))
        mujoco.mj_getState(sim.model, sim.data, state0, _FULL)
        self._sync_parameters()
        state = np.empty((1, nstep, state0.size))
        sensors = np.empty((1, nstep, m.nsensordata))
        self._pool.rollout(
            [m], [self.data], state0.reshape(1, -1), control.reshape(1, nstep, -1), control_spec=CONTROL_SPEC,
            initial_warmstart=np.array(sim.data.qacc_warmstart, dtype=float).reshape(1, -1), skip_checks=True,
            nstep=nstep, state=state, sensordata=sensors,
        )  # fmt: skip
        guard = np.abs(sensors[0, :, : self._n_guard]) * self._guard_scale
        if self.data.warning.number.any() or not bool(np.all(guard < 1.0)):
            return None
        n = nstep // steps
        qpos = np.empty((n, sim.model.nq))
        qpos[0] = state0[1 : 1 + m.nq]  # qpos follows time in a FULLPHYSICS state
        qpos[1:] = state[0, steps - 1 :: steps, 1 : 1 + m.nq][: n - 1]
        first = sensors[0, ::steps]  # every cycle's first physics step
        # Each cycle's setpoint references (the previous cycle's last setpoint), then the simulation's caches.
        lasts = [sp[steps - 1 :: steps] for sp, _ in subs]
        previous = [sim._setpoints[b] for b in range(sim.magbots)]
        previous += [sim._free_setpoints[j][None] for j in range(len(free))]
        references = np.concatenate(
            [np.concatenate([before[None], last[:-1]]) for before, last in zip(previous, lasts, strict=True)], axis=1
        )  # (N, movers, 3)
        outputs = self._outputs(qpos, first, references)
        final = np.empty(mujoco.mj_stateSize(m, _STATE_SPEC))
        mujoco.mj_getState(m, self.data, final, _STATE_SPEC)
        mujoco.mj_setState(sim.model, sim.data, final, _STATE_SPEC)
        for b, ((_, sv), last) in enumerate(zip(subs[: len(magbots)], lasts, strict=False)):
            sim._setpoints[b] = last[-1]
            for i in range(2):
                sim._gamma_set[b][i] = float(last[-1][i, 2])
            sim._set_velocity[b] = 0.0 if sv is None else sv[-1]
        for j, last in enumerate(lasts[len(magbots) :]):
            sim._free_setpoints[j] = last[-1][0]
        return outputs

    def _outputs(self, qpos: FloatArray, sensors: FloatArray, references: FloatArray) -> CellOutputs:
        sim = self._sim
        n, movers, mb = qpos.shape[0], len(self._qpos), sim.magbots
        adr = np.array(self._qpos, dtype=int)
        poses = np.empty((n, movers, 6))
        poses[:, :, :3] = qpos[:, adr[:, None] + np.arange(3)]
        poses[:, :, 2] -= sim._half_height
        quats = [np.swapaxes(qpos[:, adr[:, None] + np.arange(3, 7)], 0, 1)]  # (movers, N, 4)
        refs = [references[:, :, 2].T]
        platforms = np.empty((n, mb, 6))
        if mb:
            pairs = references[:, : 2 * mb].reshape(n, mb, 2, 3)
            heading = np.arctan2(pairs[:, :, 1, 1] - pairs[:, :, 0, 1], pairs[:, :, 1, 0] - pairs[:, :, 0, 0])
            g1 = pairs[:, :, 0, 2]
            frames = sensors[:, self._frame0 :].reshape(n, mb, 7)
            platforms[:, :, :3] = frames[:, :, :3]
            quats.append(np.swapaxes(frames[:, :, 3:], 0, 1))
            refs.append((heading + 2.0 * np.pi * np.rint((g1 - heading) / (2.0 * np.pi))).T)
        euler = _quat_euler(np.concatenate(quats).reshape(-1, 4), np.concatenate(refs).reshape(-1))
        euler = np.swapaxes(euler.reshape(movers + mb, n, 3), 0, 1)
        poses[:, :, 3:] = euler[:, :movers]
        platforms[:, :, 3:] = euler[:, movers:]
        m = sim.model
        wrench = sensors[:, self._force0 : self._frame0].reshape(n, movers, 6).copy()
        for mover, column, qadr, joint in self._nodes:
            spring = -float(m.jnt_stiffness[joint]) * (qpos[:, qadr] - float(m.qpos_spring[qadr]))
            wrench[:, mover, column] -= spring
        pairs_end = 2 * mb
        return CellOutputs(
            poses[:, :pairs_end].reshape(n, mb, 2, 6),
            wrench[:, :pairs_end].reshape(n, mb, 2, 6),
            platforms,
            poses[:, pairs_end:],
            wrench[:, pairs_end:],
        )

    def _sync_parameters(self) -> None:
        """Copy what a simulation edits in its model after compiling (the alpha/beta parameter sets)."""
        src, dst = self._sim.model, self.model
        dst.actuator_gainprm[:] = src.actuator_gainprm
        dst.actuator_biasprm[:] = src.actuator_biasprm
        dst.jnt_stiffness[:] = src.jnt_stiffness
