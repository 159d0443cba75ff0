"""The MuJoCo control inputs of whole setpoint blocks, computed up front (for :mod:`magbot6d.sim.rollout`).

Per physics step Python writes a mover's setpoint as its mocap pose and its PID actuators' velocity and
feed-forward inputs (:meth:`magbot6d.sim.setpoints.Setpoints._write_setpoints` for a MagBot's movers,
:meth:`magbot6d.sim.free_commands.FreeCommands.set_free_mover_target` for a free mover). Those inputs depend on the
setpoints alone, never on the simulated state, so here they are computed for every step of a block at once, with
the same arithmetic in the same order, as rows of a ``mujoco.rollout`` control vector (:data:`CONTROL_SPEC`).
:class:`MagBotInputs` is one MagBot's, :class:`FreeMoverInputs` one free mover's; several of them write their
columns into one control array (a whole cell in one rollout).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from magbot6d.sim.base import FloatArray, SimulationBase

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.sim.simulation import Simulation

__all__ = ["CONTROL_SPEC", "BlockInputs", "FreeMoverInputs", "MagBotInputs", "substep_setpoints"]

CONTROL_SPEC = int(
    mujoco.mjtState.mjSTATE_CTRL
    | mujoco.mjtState.mjSTATE_EQ_ACTIVE
    | mujoco.mjtState.mjSTATE_MOCAP_POS
    | mujoco.mjtState.mjSTATE_MOCAP_QUAT
)
"""What Python sets between steps, as MuJoCo's state bits (their order in a control vector: ctrl, eq_active,
mocap_pos, mocap_quat)."""
OWN_INPUTS = 16
"""Control inputs per mover that a block writes: mocap x, y, z, quaternion w, x, y, z, then the PID inputs x vel,
x ff, y vel, y ff, gamma vel, gamma ff, z ff, alpha ff, beta ff."""


@dataclass(frozen=True)
class BlockInputs:
    """Mover setpoints for a block of cycles (what ``set_mover_targets`` receives per cycle), for P movers (2: one
    MagBot's pair, 1: a free mover).

    Attributes:
        position: (N, P, 3) mover x, y, gamma, m and rad.
        velocity: (N, P, 3) their rates (world frame), or None (no feed-forward: zero).
        acceleration: (N, P, 6) all six axes' acceleration setpoints, or None.
        wrench: (N, P, 6) extra feed-forward per mover, or None.
        steps: physics steps per cycle.
        interpolate: extrapolate the setpoint inside a cycle along its velocity and acceleration.
    """

    position: FloatArray
    velocity: FloatArray | None
    acceleration: FloatArray | None
    wrench: FloatArray | None
    steps: int = 1
    interpolate: bool = False


def substep_setpoints(inputs: BlockInputs, timestep: float) -> tuple[FloatArray, FloatArray | None]:
    """(N * steps, P, 3) setpoints and velocities of every physics step (extrapolated inside a cycle)."""
    pos = inputs.position
    steps = int(inputs.steps)
    movers = pos.shape[1]
    if steps == 1 or not inputs.interpolate or inputs.velocity is None:
        sp = np.repeat(pos, steps, axis=0)
        vel = None if inputs.velocity is None else np.repeat(inputs.velocity, steps, axis=0)
        return sp, vel
    assert inputs.acceleration is not None
    vel0, acc = inputs.velocity, inputs.acceleration[:, :, [0, 1, 5]]
    sp = np.empty((pos.shape[0], steps, movers, 3))
    sv = np.empty_like(sp)
    sp[:, 0], sv[:, 0] = pos, vel0
    for k in range(1, steps):
        dt = k * float(timestep)
        sp[:, k] = pos + vel0 * dt + 0.5 * acc * dt * dt
        sv[:, k] = vel0 + acc * dt
    return sp.reshape(-1, movers, 3), sv.reshape(-1, movers, 3)


class _MoverColumns:
    """The control-vector columns of P movers' :data:`OWN_INPUTS` (from their mocap ids and PID ctrl addresses)."""

    def __init__(self, sim: SimulationBase, mocap: list[int], ctrl: list[dict[str, int]]) -> None:
        m = sim.model
        self._sim = sim
        mocap_pos0 = m.nu + m.neq
        mocap_quat0 = mocap_pos0 + 3 * m.nmocap
        # The velocity and feed-forward inputs of an actuator sit 1 and 2 after its address.
        columns = [
            [
                *(mocap_pos0 + 3 * mocap[i] + k for k in range(3)),
                *(mocap_quat0 + 4 * mocap[i] + k for k in range(4)),
                *(ctrl[i][axis] + k for axis in "xyg" for k in (1, 2)),
                *(ctrl[i][axis] + 2 for axis in "zab"),
            ]
            for i in range(len(mocap))
        ]
        self.columns = np.array(columns, dtype=int).ravel()
        if len(set(self.columns.tolist())) != self.columns.size:
            raise ValueError("the movers' control inputs overlap")
        self.ncontrol = mujoco.mj_stateSize(m, CONTROL_SPEC)
        self._base = np.empty(self.ncontrol)

    def base(self, total: int) -> FloatArray:
        """(total, ncontrol) every input as the simulation holds it now."""
        sim = self._sim
        mujoco.mj_getState(sim.model, sim.data, self._base, CONTROL_SPEC)
        return np.repeat(self._base[None], total, axis=0)

    def write(self, own: FloatArray, base: FloatArray | None) -> FloatArray:
        """``own`` ((total, P, OWN_INPUTS)) written into ``base`` (or the simulation's inputs now), in place."""
        total = own.shape[0]
        control = self.base(total) if base is None else base
        if control.shape != (total, self.ncontrol):
            raise ValueError(f"base must be {(total, self.ncontrol)} controls, got {control.shape}")
        control[:, self.columns] = own.reshape(total, -1)
        return control


def _own_pose(sp: FloatArray, z_centre: float) -> tuple[FloatArray, FloatArray, FloatArray]:
    """(total, P, OWN_INPUTS) inputs with the mocap pose of the (total, P, 3) setpoints filled in; cos and sin of
    gamma ((total, P) each, math.cos/sin's results)."""
    total, movers = sp.shape[0], sp.shape[1]
    gammas = np.ascontiguousarray(sp[:, :, 2].T)  # (P, total): runs of equal yaw along time
    cos_t, sin_t = _exact_cos_sin(gammas)
    cos_half, sin_half = _exact_cos_sin(0.5 * gammas)
    own = np.empty((total, movers, OWN_INPUTS))
    own[..., 0] = sp[:, :, 0]
    own[..., 1] = sp[:, :, 1]
    own[..., 2] = z_centre
    own[..., 3] = cos_half.T
    own[..., 4:6] = 0.0
    own[..., 6] = sin_half.T
    return own, cos_t.T, sin_t.T


def _repeat(values: FloatArray | None, steps: int) -> FloatArray | None:
    return None if values is None or steps == 1 else np.repeat(values, steps, axis=0)


class MagBotInputs(_MoverColumns):
    """One MagBot's movers' inputs for every physics step of a block."""

    def __init__(self, sim: SimulationBase, magbot: int) -> None:
        sim._check_magbot(magbot)
        self._b = b = magbot
        ctrl = [{axis: int(getattr(sim, f"_ctrl_{axis}")[b][i]) for axis in "xyzgab"} for i in range(2)]
        super().__init__(sim, [int(sim._mocap[b][i]) for i in range(2)], ctrl)

    def controls(
        self, inputs: BlockInputs, sp: FloatArray, sv: FloatArray | None, base: FloatArray | None = None
    ) -> FloatArray:
        """(N * steps, ncontrol) MuJoCo inputs of every physics step, as ``_write_setpoints`` writes them, for the
        block's (N * steps, 2, 3) setpoints and velocities of every step (:func:`substep_setpoints`), written into
        ``base`` (other movers' inputs of the same steps; default: the simulation's inputs now).

        Both movers at once: every input is the same arithmetic in the same order as the scalar loop's, on
        (N * steps, 2) arrays."""
        sim, b = self._sim, self._b
        steps = int(inputs.steps)
        acc = inputs.acceleration if steps == 1 else _repeat(inputs.acceleration, steps)
        wrench = inputs.wrench if steps == 1 else _repeat(inputs.wrench, steps)
        own, c, s = _own_pose(sp, sim._z_centre)
        zero = np.zeros(c.shape)
        vx, vy, vg = (zero, zero, zero) if sv is None else (sv[:, :, 0], sv[:, :, 1], sv[:, :, 2])
        ax, ay, ag = (zero, zero, zero) if acc is None else (acc[:, :, 0], acc[:, :, 1], acc[:, :, 5])
        vfx, vfy = c * vx + s * vy, c * vy - s * vx
        afx, afy = c * ax + s * ay, c * ay - s * ax
        kff = np.array(sim._kff[b], dtype=float)  # (2, 6): kxa, kxv, kya, kyv, kga, kgv per mover
        own[..., 7] = vfx
        own[..., 8] = kff[:, 0] * afx + kff[:, 1] * vfx
        own[..., 9] = vfy
        own[..., 10] = kff[:, 2] * afy + kff[:, 3] * vfy
        own[..., 11] = vg
        own[..., 12] = kff[:, 4] * ag + kff[:, 5] * vg
        own[..., 13] = sim.index.mover_weight_ff
        if wrench is None:
            own[..., 14:16] = 0.0
        else:
            own[..., 8] += wrench[:, :, 0]
            own[..., 10] += wrench[:, :, 1]
            own[..., 13] += wrench[:, :, 2]
            own[..., 14] = wrench[:, :, 3]
            own[..., 15] = wrench[:, :, 4]
            own[..., 12] += wrench[:, :, 5]
        if acc is not None:
            kzab = np.array(sim._kff_zab[b], dtype=float)  # (2, 3): z, alpha, beta Kffa per mover
            own[..., 13] += kzab[:, 0] * acc[:, :, 2]
            own[..., 14] += kzab[:, 1] * acc[:, :, 3]
            own[..., 15] += kzab[:, 2] * acc[:, :, 4]
        return self.write(own, base)


class FreeMoverInputs(_MoverColumns):
    """One free mover's inputs for every physics step of a block (as ``set_free_mover_target`` writes them)."""

    def __init__(self, sim: Simulation, mover: int) -> None:
        index = sim._free[mover]
        cx, cy, cz, ca, cb, cg = (int(a) for a in index.mover.ctrl)
        super().__init__(sim, [int(index.mover.mocap)], [{"x": cx, "y": cy, "z": cz, "a": ca, "b": cb, "g": cg}])
        self._gains = index.gains

    def controls(
        self, inputs: BlockInputs, sp: FloatArray, sv: FloatArray | None, base: FloatArray | None = None
    ) -> FloatArray:
        """As :meth:`MagBotInputs.controls`, for the (N * steps, 1, 3) setpoints of this free mover (its
        velocity and six-axis acceleration feed-forward required: the cell always sends them)."""
        if sv is None or inputs.acceleration is None:
            raise ValueError("a free mover's block needs velocity and acceleration setpoints")
        steps = int(inputs.steps)
        acc = inputs.acceleration if steps == 1 else _repeat(inputs.acceleration, steps)
        wrench = inputs.wrench if steps == 1 else _repeat(inputs.wrench, steps)
        assert acc is not None
        own, c, s = _own_pose(sp, self._sim._z_centre)
        vx, vy, vg = sv[:, :, 0], sv[:, :, 1], sv[:, :, 2]
        ax, ay, ag = acc[:, :, 0], acc[:, :, 1], acc[:, :, 5]
        vfx, vfy = c * vx + s * vy, c * vy - s * vx
        afx, afy = c * ax + s * ay, c * ay - s * ax
        g = self._gains
        own[..., 7], own[..., 8] = vfx, g.x.kffa * afx + g.x.kffv * vfx
        own[..., 9], own[..., 10] = vfy, g.y.kffa * afy + g.y.kffv * vfy
        own[..., 11], own[..., 12] = vg, g.gamma.kffa * ag + g.gamma.kffv * vg
        own[..., 13] = self._sim.index.mover_weight_ff + g.z.kffa * acc[:, :, 2]
        own[..., 14] = g.alpha.kffa * acc[:, :, 3]
        own[..., 15] = g.beta.kffa * acc[:, :, 4]
        if wrench is not None:  # in the scalar loop's order: x, y, z, alpha, beta, gamma
            for column, axis in ((8, 0), (10, 1), (13, 2), (14, 3), (15, 4), (12, 5)):
                own[..., column] += wrench[:, :, axis]
        return self.write(own, base)


def _exact_cos_sin(angles: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Cosines and sines of ``angles`` as ``math.cos``/``math.sin`` give them: the scalar loop's libm results
    exactly (NumPy's vector routines may differ in the last bit). Evaluated once per run of equal consecutive
    values (a yaw held over a block is one value), so most blocks cost a few calls instead of one per step."""
    flat = np.ascontiguousarray(angles, dtype=float).ravel()
    if flat.size == 0:
        return np.empty(angles.shape), np.empty(angles.shape)
    bits = flat.view(np.int64)  # runs of bit-identical values (0.0 and -0.0 have different sines)
    if bool((bits == bits[0]).all()):  # one value held throughout (a yaw that does not turn)
        value = float(flat[0])
        return np.full(angles.shape, math.cos(value)), np.full(angles.shape, math.sin(value))
    change = np.empty(flat.size, dtype=bool)
    change[0] = True
    np.not_equal(bits[1:], bits[:-1], out=change[1:])
    starts = np.flatnonzero(change)
    values = flat[starts].tolist()
    cos = np.fromiter(map(math.cos, values), float, len(values))
    sin = np.fromiter(map(math.sin, values), float, len(values))
    if len(values) == flat.size:
        return cos.reshape(angles.shape), sin.reshape(angles.shape)
    counts = np.diff(np.append(starts, flat.size))
    return np.repeat(cos, counts).reshape(angles.shape), np.repeat(sin, counts).reshape(angles.shape)
