"""The MagBot's inverse dynamics from the simulation's own MuJoCo model (the simulation backend's feed-forward).

The movers' controllers feed forward their own (and a lumped share of the MagBot's) mass times the planned
acceleration on x, y, gamma, and their own weight on z. What they do not know is how the MagBot loads them: its
weight, and above all the roll moment of its inertia about the mover line (its centre of mass sits ~250 mm
above the movers), which the alpha/beta tilt controllers (set 1: Kp 25 Nm/rad) otherwise carry only after
building up a tilt error that the mechanism turns into platform error (docs/motion.md, "Wrench feed-forward").

Model (exact rigid-body inverse dynamics of the MuJoCo scene, per knot of the plan):

1. The MagBot's configuration is a function of the two mover poses, ``q = Q(m)``, m = (x1, y1, g1, x2, y2, g2)
   (forward kinematics, then the scene's own joint map :func:`magbot_joint_positions`). Its joint velocity and
   acceleration on the plan follow from the mover rates by central differences of ``Q`` (exact kinematics,
   consistent with the closed chain): ``qd = Q_m md``, ``qdd = Q_m mdd + Q_mm[md, md]``.
2. On a scratch ``MjData`` of the same model: ``M``, the bias forces (gravity, Coriolis) and the Jacobian of
   the MagBot's equality constraints (loop closures, rack couplings and the two rail welds) at ``q``.
3. The MagBot's own joints are unactuated, so ``M qdd + c - passive = J^T lambda`` on its dofs; ``lambda`` is the
   least-squares, least-norm solution. The rail welds' rows of ``-J^T lambda`` on each mover's dofs are the
   wrench the controller has to apply against the MagBot (world force, torque about the mover centre).
   The mechanism is statically indeterminate in roll about the mover line (both rails take it through one
   rigid chain); the least-norm solution splits it equally between the two rails, as two movers with equal
   tilt controllers do.

Everything is linear in the mover accelerations: at each knot (every ``knot_spacing`` s, default 20 ms) the map
``w = A mdd + b`` is computed, A and b are interpolated linearly between knots and applied to every row's
planned acceleration, so the cost is ~1 ms per knot and a matrix product per row.

The controllers already feed forward ``Kffa a_set`` with Kffa = the mover's mass plus half the MagBot's
(``scene.carried_load``) on x, y and the carried yaw inertia on gamma; that MagBot share is subtracted here
(:meth:`MagBotDynamics.feedforward`), so nothing is counted twice. z's constant feed-forward is the mover's own
weight, so the MagBot's weight share stays in the wrench.

The MuJoCo-free parts (what a drive's feed-forward already covers, encoding a wrench in the acceleration
setpoints) are in :mod:`magbot6d.motion.feedforward`; a model of this class is what they take as ``dynamics``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING, cast

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.control.gains import AXES, drive_own_inertia
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell.backend import SetpointBlock
    from magbot6d.sim import Simulation
    from magbot6d.sim.scene import Payload, SceneIndex

FloatArray = NDArray[np.float64]

KNOT_SPACING = 0.02
"""Default spacing of the exact inverse-dynamics evaluations, s (A and b are interpolated between them)."""
_H = 1e-5
"""Central-difference step of the configuration map, m and rad."""


class MagBotDynamics:
    """Inverse dynamics of one MagBot of a compiled scene (see the module docstring for the model).

    Args:
        model: the compiled scene (the simulation's own model: payloads and docking stations included).
        index: its :class:`~magbot6d.sim.scene.SceneIndex`.
        magbot: which MagBot.
    """

    def __init__(self, model: mujoco.MjModel, index: SceneIndex, magbot: int = 0) -> None:
        if not 0 <= magbot < len(index.magbots):
            raise ConfigError(f"magbot must be an index 0..{len(index.magbots) - 1}, got {magbot!r}")
        from magbot6d.sim.scene import magbot_joint_positions

        self._joint_map = magbot_joint_positions
        self.model = model
        self.data = mujoco.MjData(model)
        self.plant: Plant = index.plant
        self._shapes = index.options.shapes
        # The central differences step the movers by _H: at a pose on the mechanism's bound (z = z_min, the mover
        # distance at its maximum) a step reaches just beyond it, where the FK clamps the links level. The
        # tolerance lets that step through instead of refusing a pose the guard accepted.
        self._kin = Kinematics(self.plant.platform, tolerance=10.0 * _H)
        mb = index.magbots[magbot]
        self._qpos_adr = dict(mb.qpos)
        self._mover_qpos = [mv.qpos for mv in mb.movers]
        self._mover_dofs = [np.arange(mv.dof, mv.dof + 6) for mv in mb.movers]
        bodies = set(mb.bodies)
        self._mb_dofs = np.array([k for k in range(model.nv) if int(model.dof_bodyid[k]) in bodies], dtype=np.intp)
        self._eqs = np.array(sorted(set(mb.equalities) | set(mb.welds)), dtype=np.intp)
        self._welds = mb.welds
        # Compliance weights of the movers' six axes (both movers): 1 / sqrt(Kp).
        self._compliance = np.array([1.0 / math.sqrt(g.axis(ax).kp) for g in index.gains[magbot] for ax in AXES])
        self._z_centre = self.plant.platform.flight_height + 0.5 * self.plant.mover.height
        self.data.eq_active[:] = model.eq_active0
        mujoco.mj_forward(model, self.data)
        self._q0 = self.data.qpos.copy()
        # The MagBot share of the controllers' own acceleration feed-forward (x, y, gamma), kg and kg m^2.
        own = drive_own_inertia(self.plant)[[0, 1, 5]]
        self._shared = np.array([[g.x.kffa, g.y.kffa, g.gamma.kffa] for g in index.gains[magbot]]) - own[None]
        self._mfull = np.zeros((model.nv, model.nv))
        self._held: tuple[float, FloatArray, FloatArray] | None = None
        self._dq = np.zeros(model.nv)

    @classmethod
    def from_simulation(cls, simulation: Simulation, magbot: int = 0) -> MagBotDynamics:
        """The dynamics of MagBot ``magbot`` of a simulation (its model, a scratch MjData)."""
        return cls(simulation.model, simulation.index, magbot)

    @classmethod
    def from_plant(
        cls, plant: Plant = LAB_PLANT, payloads: Sequence[Payload] = (), timestep: float = 0.001
    ) -> MagBotDynamics:
        """Build a one-MagBot scene of ``plant`` (with ``payloads``) just for the model."""
        from magbot6d.sim.scene import SceneOptions, build_scene

        model, index = build_scene(plant, 1, payloads, SceneOptions(timestep=timestep))
        return cls(model, index, 0)

    # ------------------------------------------------------------------ configuration map
    def _configuration(self, m: Sequence[float] | FloatArray, out: FloatArray) -> None:
        """Full qpos (this MagBot and its movers) for mover poses m = (x1, y1, g1, x2, y2, g2)."""
        x1, y1, g1, x2, y2, g2 = (float(v) for v in m)
        pose = self._kin.forward((x1, y1, g1), (x2, y2, g2))
        joints = self._joint_map(self.plant, tuple(pose), (g1, g2), self._shapes)
        for name, adr in self._qpos_adr.items():
            value = joints[name]
            if isinstance(value, list):
                out[adr : adr + len(value)] = value
            else:
                out[adr] = float(cast(float, value))
        for adr, (x, y, g) in zip(self._mover_qpos, ((x1, y1, g1), (x2, y2, g2)), strict=True):
            out[adr : adr + 7] = (x, y, self._z_centre, math.cos(0.5 * g), 0.0, 0.0, math.sin(0.5 * g))

    def _difference(self, qa: FloatArray, qb: FloatArray, scale: float) -> FloatArray:
        """(qb - qa) / scale in velocity space."""
        out = np.empty(self.model.nv)
        mujoco.mj_differentiatePos(self.model, out, scale, qa, qb)
        return out

    # ------------------------------------------------------------------ one knot
    def knot(self, movers: FloatArray, velocity: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The linear map of one planned state: ``load = A @ mdd + b``.

        ``movers``, ``velocity``: (2, 3) mover (x, y, gamma) poses and world rates. Returns A (2, 6, 6) and
        b (2, 6): the wrench (Fx, Fy, Fz, Tx, Ty, Tz; setpoint frame, about the mover centre) each mover must
        apply against the MagBot, per unit of the six mover accelerations (x1, y1, g1, x2, y2, g2), and for zero
        acceleration (gravity and velocity terms).
        """
        model, d = self.model, self.data
        m0 = np.asarray(movers, dtype=float).reshape(6)
        v = np.asarray(velocity, dtype=float).reshape(6)
        q0 = self._q0.copy()
        self._configuration(m0, q0)
        qp, qm = self._q0.copy(), self._q0.copy()
        jac = np.empty((model.nv, 6))
        for k in range(6):
            step = np.zeros(6)
            step[k] = _H
            self._configuration(m0 + step, qp)
            self._configuration(m0 - step, qm)
            jac[:, k] = self._difference(qm, qp, 2.0 * _H)
        qvel = jac @ v
        speed = float(np.linalg.norm(v))
        qdd_v = np.zeros(model.nv)
        if speed > 1e-9:
            eps = 1e-4 / speed
            self._configuration(m0 + eps * v, qp)
            self._configuration(m0 - eps * v, qm)
            qdd_v = self._difference(q0, qp, eps * eps) - self._difference(qm, q0, eps * eps)
        d.qpos[:] = q0
        d.qvel[:] = 0.0
        d.qvel[self._mb_dofs] = qvel[self._mb_dofs]
        mujoco.mj_fwdPosition(model, d)
        mujoco.mj_fwdVelocity(model, d)
        mujoco.mj_fullM(model, d, self._mfull)
        rows = np.flatnonzero((d.efc_type == int(mujoco.mjtConstraint.mjCNSTR_EQUALITY)) & np.isin(d.efc_id, self._eqs))
        if mujoco.mj_isSparse(model):
            dense = np.zeros((d.nefc, model.nv))
            mujoco.mju_sparse2dense(dense, d.efc_J, d.efc_J_rownnz, d.efc_J_rowadr, d.efc_J_colind)
            jrows = dense[rows]
        else:
            jrows = d.efc_J.reshape(d.nefc, model.nv)[rows]
        mb = self._mb_dofs
        # Any lambda with J_MB^T lambda = tau holds the MagBot; the mechanism is statically indeterminate, so
        # among them take the one whose wrench on the two movers has the least compliance energy
        # (sum w^2 / Kp over the movers' axes): two movers with equal controllers deflect alike.
        jt = jrows[:, mb].T  # (nMB, rows)
        u, sv, vt = np.linalg.svd(jt)
        rank = int((sv > 1e-10 * sv[0]).sum())
        particular = (vt[:rank].T / sv[:rank]) @ u[:, :rank].T  # pseudo-inverse (rows, nMB)
        null = vt[rank:].T  # (rows, k): self-stress states
        mover_rows = np.vstack([-jrows[:, self._mover_dofs[i]].T for i in range(2)])  # (12, rows)
        weighted = self._compliance[:, None] * mover_rows
        if null.shape[1]:
            project = np.eye(len(rows)) - null @ np.linalg.pinv(weighted @ null, rcond=1e-10) @ weighted
            particular = project @ particular
        mass = self._mfull[np.ix_(mb, mb)]
        tau_b = mass @ qdd_v[mb] + d.qfrc_bias[mb] - d.qfrc_passive[mb]
        tau_a = mass @ jac[mb]  # (nMB, 6)
        a_out = np.empty((2, 6, 6))
        b_out = np.empty((2, 6))
        for i in range(2):
            weld = mover_rows[6 * i : 6 * i + 6] @ particular  # (6, nMB): generalised force on mover i
            g = m0[3 * i + 2]
            c, s = math.cos(g), math.sin(g)
            rot = np.eye(6)
            rot[0, :2] = (c, s)
            rot[1, :2] = (-s, c)
            weld = rot @ weld  # world force into the setpoint frame; the torque is already in the mover frame
            a_out[i] = weld @ tau_a
            b_out[i] = weld @ tau_b
        return a_out, b_out

    # ------------------------------------------------------------------ whole plans
    def mover_loads(
        self,
        position: FloatArray,
        velocity: FloatArray,
        acceleration: FloatArray,
        knot_spacing: float = KNOT_SPACING,
        period: float = 0.001,
    ) -> FloatArray:
        """(N, 2, 6) wrench each mover must apply against the MagBot along a plan of (N, 2, 3) mover
        (x, y, gamma) poses, rates and accelerations (world frame) sampled every ``period`` s."""
        pos = np.asarray(position, dtype=float)
        vel = np.asarray(velocity, dtype=float)
        acc = np.asarray(acceleration, dtype=float)
        n = pos.shape[0]
        if pos.shape != (n, 2, 3) or vel.shape != (n, 2, 3) or acc.shape != (n, 2, 3):
            raise ConfigError(f"mover plans are (N, 2, 3) arrays, got {pos.shape}, {vel.shape}, {acc.shape}")
        if n == 0:
            return np.zeros((0, 2, 6))
        stride = max(1, round(knot_spacing / period)) if period > 0 else 1
        knots = np.unique(np.append(np.arange(0, n, stride), n - 1))
        a_k = np.empty((len(knots), 2, 6, 6))
        b_k = np.empty((len(knots), 2, 6))
        for j, row in enumerate(knots):
            a_k[j], b_k[j] = self.knot(pos[row], vel[row])
        rows = np.arange(n, dtype=float)
        if len(knots) == 1:
            a_rows = np.broadcast_to(a_k[0], (n, 2, 6, 6))
            b_rows = np.broadcast_to(b_k[0], (n, 2, 6))
        else:
            seg = np.clip(np.searchsorted(knots, rows, side="right") - 1, 0, len(knots) - 2)
            w = ((rows - knots[seg]) / (knots[seg + 1] - knots[seg]))[:, None, None]
            b_rows = (1.0 - w) * b_k[seg] + w * b_k[seg + 1]
            w4 = w[..., None]
            a_rows = (1.0 - w4) * a_k[seg] + w4 * a_k[seg + 1]
        out: FloatArray = b_rows + np.einsum("nijk,nk->nij", a_rows, acc.reshape(n, 6))
        return out

    def _single_row(
        self, time: float, position: FloatArray, velocity: FloatArray, acceleration: FloatArray, spacing: float
    ) -> FloatArray:
        """One-row blocks (a backend fed cycle by cycle): hold the last knot's A and b for ``spacing`` seconds
        of plan time (zero-order hold instead of interpolation), a new knot after that or if time went back."""
        held = self._held
        if held is None or not (0.0 <= time - held[0] < spacing):
            a_k, b_k = self.knot(position, velocity)
            held = self._held = (time, a_k, b_k)
        _t, a_k, b_k = held
        out: FloatArray = (b_k + a_k @ np.asarray(acceleration, dtype=float).reshape(6))[None]
        return out

    def feedforward(
        self, block: SetpointBlock, knot_spacing: float = KNOT_SPACING, covered: FloatArray | None = None
    ) -> FloatArray:
        """(N, 2, 6) wrench feed-forward for a setpoint block: the MagBot's load on each mover minus the share
        of it the controllers' own ``Kffa a_set`` already feeds forward (x, y, gamma).

        ``covered``: (2, 3) that share per mover, Kffa minus the mover's own inertia on x, y, gamma (kg, kg,
        kg m^2); None: the simulated drives' (the scene's ``carried_load``).
        """
        period = _period(block)
        idx = [0, 1, 5]
        pos = block.position[:, :, idx]
        vel = block.velocity[:, :, idx]
        acc = block.acceleration[:, :, idx]
        if len(block) == 1:
            load = self._single_row(float(block.time[0]), pos[0], vel[0], acc[0], knot_spacing)
        else:
            load = self.mover_loads(pos, vel, acc, knot_spacing, period)
        share = self._shared if covered is None else np.asarray(covered, dtype=float).reshape(2, 3)
        afx, afy = _to_setpoint_frame(pos[:, :, 2], acc[:, :, 0], acc[:, :, 1])
        load[:, :, 0] -= share[None, :, 0] * afx
        load[:, :, 1] -= share[None, :, 1] * afy
        load[:, :, 5] -= share[None, :, 2] * acc[:, :, 2]
        return load

    def static_loads(self, block: SetpointBlock, knot_spacing: float = KNOT_SPACING) -> FloatArray:
        """(N, 2, 6) the MagBot's load on each mover standing still at each row's configuration (weight, the links'
        push, the roll moment of its weight): :meth:`mover_loads` at zero rates."""
        pos = block.position[:, :, [0, 1, 5]]
        zero = np.zeros_like(pos)
        return self.mover_loads(pos, zero, zero, knot_spacing, _period(block))


def _period(block: SetpointBlock) -> float:
    """Seconds per row of ``block`` (its time step; 1 ms for a one-row block)."""
    period = float(block.time[1] - block.time[0]) if len(block) > 1 else 0.001
    return period if period > 0 else 0.001


def _to_setpoint_frame(gamma: FloatArray, ax: FloatArray, ay: FloatArray) -> tuple[FloatArray, FloatArray]:
    """World x, y components into each mover's setpoint frame (rotated by its yaw ``gamma``)."""
    c, s = np.cos(gamma), np.sin(gamma)
    return c * ax + s * ay, c * ay - s * ax
