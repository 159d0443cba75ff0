"""The MagBot's inverse dynamics from the simulation's own MuJoCo model: the reference the feed-forward's NumPy load
model is validated against, and its fallback for a scene whose MagBot differs from the description.

The backends' feed-forward uses :func:`load_model`: the MuJoCo-free :class:`magbot6d.mechanism.load.MagBotLoad`
(the same rule, every knot of a block at once, no MuJoCo), which agrees with :class:`MagBotDynamics` to ~1e-12 on
the acceleration terms and ~1e-8 N on the velocity terms (``tests/test_load_model.py``).

The movers' controllers feed forward their own (and a lumped share of the MagBot's) mass times the planned
acceleration on x, y, gamma, and their own weight on z. What they do not know is how the MagBot loads them: its
weight, and above all the roll moment of its inertia about the mover line (its centre of mass sits ~250 mm
above the movers), which the alpha/beta tilt controllers (set 1: Kp 25 Nm/rad) otherwise carry only after
building up a tilt error that the mechanism turns into platform error (docs/motion.md, "Wrench feed-forward").

Model (exact rigid-body inverse dynamics of the MuJoCo scene, per knot of the plan):

1. The MagBot's configuration is a function of the two mover poses, ``q = Q(m)``, m = (x1, y1, g1, x2, y2, g2)
   (forward kinematics, then the scene's own joint map :func:`magbot_joint_positions`). Its joint velocity and
   acceleration on the plan follow from the mover rates by central differences of ``Q`` (exact kinematics,
   consistent with the closed chain): ``qd = Q_m md``, ``qdd = Q_m mdd + Q_mm[md, md]`` (the second differences
   at two steps, Richardson-extrapolated).
2. On a scratch ``MjData`` of the same model: ``M``, the bias forces (gravity, Coriolis) and the Jacobian of
   the MagBot's equality constraints (loop closures, rack couplings and the two rail welds) at ``q``.
3. The MagBot's own joints are unactuated, so ``M qdd + c - passive = J^T lambda`` on its dofs; ``lambda`` is the
   least-squares, least-norm solution. The rail welds' rows of ``-J^T lambda`` on each mover's dofs are the
   wrench the controller has to apply against the MagBot (world force, torque about the mover centre).
   The mechanism is statically indeterminate in the couples about the horizontal axes (both rails take them
   through one rigid chain); of all solutions the one with the least compliance energy of the movers' wrenches
   (sum w^2 / Kp) is taken, which splits them equally between two movers with equal tilt controllers.

Everything is linear in the mover accelerations: at each knot (every ``knot_spacing`` s, default 20 ms) the map
``w = A mdd + b`` is computed, A and b are interpolated linearly between knots and applied to every row's
planned acceleration (:class:`~magbot6d.mechanism.knots.KnotLoadModel`), so the cost is ~1 ms per knot and a
matrix product per row.

The controllers already feed forward ``Kffa a_set`` with Kffa = the mover's mass plus half the MagBot's
(``carried_load``) on x, y and the carried yaw inertia on gamma; that MagBot share is subtracted
(:meth:`~magbot6d.mechanism.knots.KnotLoadModel.feedforward`), so nothing is counted twice. z's constant
feed-forward is the mover's own weight, so the MagBot's weight share stays in the wrench.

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

from magbot6d.control.gains import AXES
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics
from magbot6d.mechanism.knots import KNOT_SPACING as KNOT_SPACING
from magbot6d.mechanism.knots import KnotLoadModel

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.sim import Simulation
    from magbot6d.sim.scene import Payload, SceneIndex

FloatArray = NDArray[np.float64]

_H = 1e-5
"""Central-difference step of the configuration map, m and rad."""
_SECOND = 2e-4
"""Step of the second differences along the planned rates, as a distance in the mover coordinates."""


class MagBotDynamics(KnotLoadModel):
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
        super().__init__(index.plant, index.gains[magbot])
        self.model = model
        self.data = mujoco.MjData(model)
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
        self._mfull = np.zeros((model.nv, model.nv))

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

    # ------------------------------------------------------------------ knots
    def knots(self, movers: FloatArray, velocity: FloatArray) -> tuple[FloatArray, FloatArray]:
        pos = np.asarray(movers, dtype=float)
        vel = np.asarray(velocity, dtype=float)
        pairs = [self.knot(pos[k], vel[k]) for k in range(pos.shape[0])]
        return np.array([a for a, _b in pairs]).reshape(-1, 2, 6, 6), np.array([b for _a, b in pairs]).reshape(-1, 2, 6)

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
            # Second differences along the rates at eps and 2 eps, Richardson-extrapolated (error O(eps^4)).
            for scale, weight in ((1.0, 4.0 / 3.0), (2.0, -1.0 / 3.0)):
                eps = scale * _SECOND / speed
                self._configuration(m0 + eps * v, qp)
                self._configuration(m0 - eps * v, qm)
                qdd_v += weight * (self._difference(q0, qp, eps * eps) - self._difference(qm, q0, eps * eps))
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


def load_model(simulation: Simulation, magbot: int = 0) -> KnotLoadModel:
    """The feed-forward's load model of MagBot ``magbot`` of a simulation.

    The MuJoCo-free :class:`~magbot6d.mechanism.load.MagBotLoad` (same numbers, every knot at once), built from
    the description the scene was built from, once the compiled model is checked to hold exactly those bodies
    (names, frames, masses, centres of mass, inertias) and gravity; where it does not (a scene whose MagBot was
    edited), this model of the compiled scene itself.
    """
    from magbot6d.mechanism.load import MagBotLoad

    index = simulation.index
    if not 0 <= magbot < len(index.magbots):
        raise ConfigError(f"magbot must be an index 0..{len(index.magbots) - 1}, got {magbot!r}")
    payloads = [load for load in index.payloads if load.magbot == magbot]
    fast = MagBotLoad(index.plant, payloads, index.gains[magbot], shapes=index.options.shapes)
    if _matches(simulation.model, index, magbot, fast):
        return fast
    return MagBotDynamics(simulation.model, index, magbot)


def _matches(model: mujoco.MjModel, index: SceneIndex, magbot: int, fast: KnotLoadModel) -> bool:
    """Whether the compiled MagBot ``magbot`` is the mechanism ``fast`` describes (to round-off)."""
    from magbot6d.control.gains import STANDARD_GRAVITY
    from magbot6d.mechanism.load import MagBotLoad

    assert isinstance(fast, MagBotLoad)
    chain = fast.chain
    prefix = f"magbot{magbot}/"
    ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, prefix + name) for name in chain.names]
    if min(ids) < 0 or sorted(ids) != sorted(index.magbots[magbot].bodies):
        return False
    if not np.allclose(model.opt.gravity, [0.0, 0.0, -STANDARD_GRAVITY], rtol=0.0, atol=1e-12):
        return False
    # Every body at once (the same tests as one body after the other: tree, frames, masses, centres, inertias).
    idx = np.array(ids)
    parents = np.array([0 if p < 0 else ids[p] for p in chain.parent])
    if not np.array_equal(model.body_parentid[idx], parents):
        return False
    placed = [(k, body.pos) for k, body in enumerate(chain.bodies) if body.parent is not None and body.pos is not None]
    if placed and not np.all(
        np.isclose(model.body_pos[idx[[k for k, _ in placed]]], np.array([pos for _, pos in placed]), atol=1e-12)
    ):
        return False
    masses = chain.mass
    if not np.all(np.abs(model.body_mass[idx] - masses) <= 1e-12 * np.maximum(1.0, masses)):
        return False
    if not np.all(np.isclose(model.body_ipos[idx], chain.local_com, rtol=0.0, atol=1e-12)):
        return False
    rot = np.zeros(9)
    inertia = np.empty((len(ids), 3, 3))
    for k, i in enumerate(ids):
        mujoco.mju_quat2Mat(rot, model.body_iquat[i])
        r = rot.reshape(3, 3)
        inertia[k] = r @ np.diag(model.body_inertia[i]) @ r.T
    return bool(np.all(np.isclose(inertia, chain.local_inertia, rtol=1e-9, atol=1e-15)))
