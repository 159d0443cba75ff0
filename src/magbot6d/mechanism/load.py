"""The MagBot's load on its two movers from its rigid bodies alone: no MuJoCo, every knot of a plan at once in NumPy.

The MagBot's configuration is a function of the mover poses m = (x1, y1, g1, x2, y2, g2) (forward kinematics,
then the joint map :func:`~magbot6d.mechanism.bodies.joint_positions_batch`), and so is every body's pose
(:class:`~magbot6d.mechanism.chain.Chain`, the same bodies and parts the simulation's scene is built from).

1. Kinematics along the plan: each body's centre-of-mass Jacobian J_b and angular Jacobian W_b with respect to m
   (central differences of the pose map, step 1e-5), and its acceleration for zero mover acceleration
   (second differences along the planned rates): a_b = J_b mdd + a0_b, alpha_b = W_b mdd + alpha0_b,
   w_b = W_b md.
2. d'Alembert: each body needs the force m_b (a_b - g) at its centre of mass and the moment
   I_b alpha_b + w_b x I_b w_b (world frame).
3. Virtual work on the mechanism with its rails free: it moves in 10 ways (base translation and rotation, the
   two parallelograms, the two mover bearings, each bearing turning its rack and tilt axis with it); along each
   the work of the movers' wrenches on the rails equals that of the d'Alembert forces, ``E w = tau``
   (10 equations, hinge and slide screws of the tree, exact). The 12 wrench components are two more than the
   equations: the mechanism is statically indeterminate in the couples about the horizontal axes (roll and
   pitch), which both rails carry through one rigid chain. Of all solutions the one with the least compliance
   energy of the movers' axes, sum w^2 / Kp, is taken (closed form: w = K E^T (E K E^T)^-1 tau, K = diag(Kp)):
   two movers with equal tilt controllers share the indeterminate couples equally.

This is the rule of the simulation's MuJoCo inverse dynamics (:class:`magbot6d.sim.dynamics.MagBotDynamics`, its
constraint forces split by the same least compliance), which ``tests/test_load_model.py`` checks it against.
The wrench is the one each mover applies to the MagBot: world force rotated into the mover's setpoint frame,
torque about the mover's centre (its top face carries the rail) in the mover frame.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence

import numpy as np
from numpy.typing import NDArray

from magbot6d.control.gains import AXES, STANDARD_GRAVITY, MoverGains, mover_gains
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics
from magbot6d.mechanism.bodies import Configuration, joint_positions_batch, magbot_bodies
from magbot6d.mechanism.chain import Chain, Frames, cross3, matmul3, matvec3, rotation_log
from magbot6d.mechanism.knots import KnotLoadModel
from magbot6d.mechanism.parts import SHAPES, PartShapes, Payload, carried_load

FloatArray = NDArray[np.float64]

_H = 1e-5
"""Central-difference step of the pose map, m and rad."""
_SECOND = 2e-4
"""Step of the second differences along the planned rates, as a distance in the mover coordinates."""
_COUPLED = 10
"""Ways the MagBot moves with its rails free (its generalised coordinates u)."""


def default_gains(plant: Plant, param_set: int = 1) -> tuple[MoverGains, MoverGains]:
    """The simulated drives' controllers: built for the mover plus half the MagBot (``carried_load``)."""
    gains = mover_gains(plant, param_set, *carried_load(plant))
    return gains, gains


@functools.lru_cache(maxsize=32)
def _chain(plant: Plant, payloads: tuple[Payload, ...], shapes: PartShapes) -> Chain:
    """The MagBot's bodies as a :class:`Chain`, built once per description (the models only read it): a sweep
    builds a load model per simulation, each the same chain."""
    return Chain(magbot_bodies(plant, shapes, payloads))


class MagBotLoad(KnotLoadModel):
    """The load model of one MagBot (see the module docstring); a :class:`~magbot6d.motion.feedforward.LoadModel`.

    Args:
        plant: the plant.
        payloads: boxes on its platform (each :class:`~magbot6d.mechanism.parts.Payload`'s ``magbot`` is ignored).
        gains: the two movers' controllers (their Kp weigh the indeterminate split, their Kffa what
            :meth:`feedforward` subtracts); None: the simulated drives' for ``param_set``.
        param_set: alpha/beta parameter set of the default gains.
        shapes: the parts' shapes.
    """

    def __init__(
        self,
        plant: Plant = LAB_PLANT,
        payloads: Sequence[Payload] = (),
        gains: tuple[MoverGains, MoverGains] | None = None,
        *,
        param_set: int = 1,
        shapes: PartShapes = SHAPES,
    ) -> None:
        gains = default_gains(plant, param_set) if gains is None else gains
        super().__init__(plant, gains)
        self.chain = _chain(plant, tuple(payloads), shapes)
        self._shapes = shapes
        # At a pose on the mechanism's bound (z = z_min, the mover distance at its maximum) a difference step
        # reaches just beyond it, where the FK clamps the links level: the knots themselves are checked with a
        # tolerance that lets that step through instead of refusing a pose the guard accepted.
        self._kin = Kinematics(plant.platform, tolerance=10.0 * _H)
        self._stiffness = np.array([g.axis(ax).kp for g in gains for ax in AXES])
        self._rail_drop = np.array([0.0, 0.0, 0.5 * plant.mover.height])  # rail site (mover top) -> mover centre
        self._gravity = np.array([0.0, 0.0, -STANDARD_GRAVITY])
        ratio_a, ratio_b = plant.platform.gear_ratio_alpha, plant.platform.gear_ratio_beta
        lever = shapes.rack_lever
        # How each generalised coordinate u6..u9 turns the tree's joints (u0..u5: the free base).
        self._coupling: dict[str, tuple[int, float]] = {
            "link1a": (6, 1.0),
            "link1b": (6, 1.0),
            "top": (6, -1.0),
            "link2a": (7, 1.0),
            "link2b": (7, 1.0),
            "base2": (7, -1.0),
            "theta1": (8, 1.0),
            "rack1": (8, -ratio_a * lever),
            "alpha": (8, -ratio_a),
            "theta2": (9, 1.0),
            "rack2": (9, -ratio_b * lever),
            "beta": (9, -ratio_b),
        }
        self._rails = [self.chain.names.index("rail1"), self.chain.names.index("rail2")]
        self._hinges = [name for name in self._coupling if self.chain.joint_kind[name] == "hinge"]
        self._slides = [name for name in self._coupling if self.chain.joint_kind[name] == "slide"]
        self._body_gains = self._screw_gains(range(len(self.chain.bodies)))
        self._steps = np.concatenate([_H * np.eye(6), -_H * np.eye(6)])
        self._along = np.array([0.0, 1.0, -1.0, 2.0, -2.0])
        self._rail_gains = self._screw_gains(self._rails)

    @property
    def mass(self) -> float:
        """The MagBot's mass with its payloads, kg."""
        return float(self.chain.mass.sum())

    # ------------------------------------------------------------------ poses
    def _configuration(self, movers: FloatArray) -> tuple[Configuration, FloatArray]:
        """The MagBot's joints for (N, 6) mover poses (no limit check: the knots are checked by the caller), and
        its generalised coordinates u (N, 10): base position, base rotation (yaw only: the base stays level),
        the side-1 and side-2 link hinges, the two bearings."""
        pose = self._kin.forward_batch(movers.reshape(-1, 2, 3), check=False)
        config = joint_positions_batch(self.plant, pose, movers[:, [2, 5]], self._shapes)
        zero = np.zeros(movers.shape[0])
        j = config.joints
        u = np.column_stack(
            [config.base_position, zero, zero, config.base_yaw, j["link1a"], j["link2a"], j["theta1"], j["theta2"]]
        )
        return config, u

    def _screw_gains(self, bodies: Sequence[int]) -> tuple[FloatArray, FloatArray]:
        """(P, J, 10) how much each hinge (and each slide) turns (moves) each of ``bodies`` per unit of each u."""
        out = []
        for names in (self._hinges, self._slides):
            gains = np.zeros((len(bodies), len(names), _COUPLED))
            for p, body in enumerate(bodies):
                for j, name in enumerate(names):
                    if name in self.chain.joint_path[body]:
                        column, gain = self._coupling[name]
                        gains[p, j, column] = gain
            out.append(gains)
        return out[0], out[1]

    def _twists(
        self, frames: Frames, points: FloatArray, gains: tuple[FloatArray, FloatArray]
    ) -> tuple[FloatArray, FloatArray]:
        """Velocity (K, P, 3, 10) and angular velocity (K, P, 3, 10) of ``points`` (K, P, 3) fixed on the bodies
        ``gains`` (:meth:`_screw_gains`) belong to, per unit rate of each generalised coordinate u: the free
        base's six rigid motions, then the hinge (axis a through anchor o: a, a x (p - o)) and slide screws."""
        hinge_gain, slide_gain = gains
        axes = np.stack([frames.joint_axis[name] for name in self._hinges], axis=1)  # (K, J, 3)
        anchors = np.stack([frames.joint_anchor[name] for name in self._hinges], axis=1)
        moment = cross3(axes[:, None], points[:, :, None] - anchors[:, None])  # (K, P, J, 3)
        lin = np.swapaxes(moment, -1, -2) @ hinge_gain[None]
        ang = np.swapaxes(axes, 1, 2)[:, None] @ hinge_gain[None]
        slides = np.stack([frames.joint_axis[name] for name in self._slides], axis=1)
        lin += np.swapaxes(slides, 1, 2)[:, None] @ slide_gain[None]
        arm = points - frames.origin[:, 0][:, None]
        for axis in range(3):
            lin[:, :, axis, axis] += 1.0
            ang[:, :, axis, 3 + axis] += 1.0
        # Rotations about the world axes through the base's origin: e_i x arm.
        lin[:, :, 1, 3] -= arm[..., 2]
        lin[:, :, 2, 3] += arm[..., 1]
        lin[:, :, 0, 4] += arm[..., 2]
        lin[:, :, 2, 4] -= arm[..., 0]
        lin[:, :, 0, 5] -= arm[..., 1]
        lin[:, :, 1, 5] += arm[..., 0]
        return lin, ang

    # ------------------------------------------------------------------ knots
    def knots(self, movers: FloatArray, velocity: FloatArray) -> tuple[FloatArray, FloatArray]:
        m0 = np.asarray(movers, dtype=float).reshape(-1, 6)
        v = np.asarray(velocity, dtype=float).reshape(-1, 6)
        count = m0.shape[0]
        self._kin.forward_batch(m0.reshape(-1, 2, 3))  # the knots themselves must lie in the workspace
        # du/dm by central differences of the (cheap, scalar) joint map.
        # Evaluation points per knot: m +- h e_k (12: du/dm by central differences of the joint map), then m and
        # m +- eps v, m +- 2 eps v (5: body poses for second differences along the rates, Richardson-extrapolated).
        speed = np.linalg.norm(v, axis=1)
        moving = speed > 1e-9
        eps = np.where(moving, _SECOND / np.where(moving, speed, 1.0), 0.0)
        points = np.empty((count, 17, 6))
        points[:, :12] = m0[:, None, :] + self._steps[None]
        points[:, 12:] = m0[:, None, :] + self._along[None, :, None] * (eps[:, None] * v)[:, None, :]
        config, u = self._configuration(points.reshape(-1, 6))
        u = u.reshape(count, 17, _COUPLED)
        du = np.swapaxes((u[:, :6] - u[:, 6:12]) / (2.0 * _H), 1, 2)  # (K, 10, 6)
        keep = (np.arange(count)[:, None] * 17 + np.arange(12, 17)[None]).ravel()
        frames = self.chain.frames(
            config.base_position[keep], config.base_yaw[keep], {k: j[keep] for k, j in config.joints.items()}
        )
        nb = len(self.chain.bodies)
        com = frames.com.reshape(count, 5, nb, 3)
        rot = frames.rotation.reshape(count, 5, nb, 3, 3)
        c0, r0 = com[:, 0], rot[:, 0]
        back = np.swapaxes(r0, -1, -2)
        turns = rotation_log(matmul3(rot[:, 1:], back[:, None]))  # (K, 4, B, 3)
        inv_eps2 = np.where(moving, 1.0 / np.where(moving, eps, 1.0) ** 2, 0.0)[:, None, None]
        near = (com[:, 1] - 2.0 * c0 + com[:, 2]) * inv_eps2
        far = (com[:, 3] - 2.0 * c0 + com[:, 4]) * (0.25 * inv_eps2)
        acc0 = (4.0 * near - far) / 3.0
        near_w = (turns[:, 0] + turns[:, 1]) * inv_eps2
        far_w = (turns[:, 2] + turns[:, 3]) * (0.25 * inv_eps2)
        alpha0 = (4.0 * near_w - far_w) / 3.0
        centre = _at(frames, 0, count)
        lin, ang = self._twists(centre, c0, self._body_gains)  # (K, B, 3, 10)
        jac = lin @ du[:, None]  # (K, B, 3, 6)
        jac_w = ang @ du[:, None]
        omega = (jac_w @ v[:, None, :, None])[..., 0]
        inertia = matmul3(matmul3(r0, self.chain.local_inertia[None]), back)  # world frame, about the COM
        mass = self.chain.mass[None, :, None]
        force_a = mass[..., None] * jac
        force_0 = mass * (acc0 - self._gravity)
        moment_a = inertia @ jac_w
        moment_0 = matvec3(inertia, alpha0) + cross3(omega, matvec3(inertia, omega))
        # Generalised d'Alembert forces along u: tau = sum_b lin_b^T F_b + ang_b^T M_b.
        lin_t = np.swapaxes(lin.reshape(count, nb * 3, _COUPLED), 1, 2)
        ang_t = np.swapaxes(ang.reshape(count, nb * 3, _COUPLED), 1, 2)
        tau_a = lin_t @ force_a.reshape(count, nb * 3, 6) + ang_t @ moment_a.reshape(count, nb * 3, 6)
        tau_0 = (lin_t @ force_0.reshape(count, nb * 3, 1) + ang_t @ moment_0.reshape(count, nb * 3, 1))[..., 0]
        # The movers' wrenches (world force, torque about the mover centre in the mover frame) do work on the rails.
        rail_points = centre.origin[:, self._rails] - self._rail_drop
        r_lin, r_ang = self._twists(centre, rail_points, self._rail_gains)
        yaw = m0[:, [2, 5]]
        cos, sin = np.cos(yaw), np.sin(yaw)
        work = np.empty((count, _COUPLED, 12))
        for i in range(2):
            work[:, :, 6 * i : 6 * i + 3] = np.swapaxes(r_lin[:, i], 1, 2)
            wx, wy, wz = r_ang[:, i, 0], r_ang[:, i, 1], r_ang[:, i, 2]  # (K, 10) world angular rates
            c, s = cos[:, i, None], sin[:, i, None]
            work[:, :, 6 * i + 3] = c * wx + s * wy  # into the mover frame (yaw only)
            work[:, :, 6 * i + 4] = c * wy - s * wx
            work[:, :, 6 * i + 5] = wz
        # Least compliance energy under E w = tau: w = K E^T (E K E^T)^-1 tau.
        stiff = self._stiffness
        weighted = work * stiff[None, None]
        gram = weighted @ np.swapaxes(work, 1, 2)
        solved = np.linalg.solve(gram, np.concatenate([tau_a, tau_0[..., None]], axis=2))  # (K, 10, 7)
        wrench = np.swapaxes(weighted, 1, 2) @ solved  # (K, 12, 7)
        wrench = wrench.reshape(count, 2, 6, 7)
        fx, fy = wrench[:, :, 0].copy(), wrench[:, :, 1].copy()
        c, s = cos[..., None], sin[..., None]
        wrench[:, :, 0] = c * fx + s * fy  # world force into the setpoint frame
        wrench[:, :, 1] = c * fy - s * fx
        return np.ascontiguousarray(wrench[..., :6]), np.ascontiguousarray(wrench[..., 6])


def _at(frames: Frames, index: int, count: int) -> Frames:
    """The frames of evaluation point ``index`` of each of ``count`` knots (the same number of points each)."""

    def pick(a: FloatArray) -> FloatArray:
        return a.reshape((count, -1, *a.shape[1:]))[:, index]

    return Frames(
        pick(frames.rotation),
        pick(frames.origin),
        pick(frames.com),
        {k: pick(v) for k, v in frames.joint_axis.items()},
        {k: pick(v) for k, v in frames.joint_anchor.items()},
    )
