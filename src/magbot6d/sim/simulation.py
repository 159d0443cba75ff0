"""The Simulation: MagBots on XPlanar movers in MuJoCo, driven by setpoints like the real PLC drives them.

Python writes setpoints only (mocap poses and the PID actuators' velocity and feed-forward inputs); every
controller runs inside MuJoCo at the physics timestep. Readings are taken from ``qpos``/``qvel``, which after
``mj_step`` belong to ``sim.time`` (body frames in ``data.xpos`` lag one step; docs/simulation.md, timing).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any, cast

import mujoco
import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.control.gains import AXES, AxisGains, parameter_set
from magbot6d.errors import ConfigError, OutOfWorkspace, SimulationError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics, PlatformPose
from magbot6d.rotations import matrix_to_euler, quat_to_matrix, unwrap_near, wrap_angle
from magbot6d.sim.scene import (
    Payload,
    SceneOptions,
    build_scene,
    check_filter_resolved,
    magbot_joint_positions,
)

FloatArray = NDArray[np.float64]
Vector = Sequence[float] | NDArray[np.floating[Any]]
"""Anything indexable as floats: a tuple, a list, a NumPy vector."""

DEFAULT_Z = 0.24
"""Platform height of the default reset pose, m."""
SETTLE_TIME = 0.5
"""Time the controllers get to take up the load after a reset, s (about 4 integral times of the slowest axis)."""
SETTLE_HANDOVERS = 2
"""Integrator handovers during the settle time (each splits it)."""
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


class Simulation:
    """One plant with ``magbots`` MagBots, each on two controlled movers.

    Args:
        plant: the machine (default: the lab's 4 x 3 tiles).
        magbots: number of MagBots (use a larger ``plant.tiles`` for more than one).
        param_set: alpha/beta control parameter set 0, 1 or 2 (paper Sec. VII-C).
        timestep: physics timestep = controller period, s (250 us - 2 ms).
        payloads: boxes fixed on the platforms.
        seed: seed of the random generator behind ``perturbation`` (same seed, same run).
        perturbation: standard deviation of a random mover velocity kick after each reset, m/s (default 0).
        table_height: table under the tiles, m (visual; the tile surface stays at z = 0).
        settle_time: time given to the controllers after a reset, s.
        scene_edit: optional function that edits the MjSpec before it is compiled.
    """

    def __init__(
        self,
        plant: Plant = LAB_PLANT,
        magbots: int = 1,
        param_set: int = 1,
        timestep: float = 0.001,
        payloads: Sequence[Payload] = (),
        seed: int = 0,
        *,
        perturbation: float = 0.0,
        table_height: float = 0.0,
        settle_time: float = SETTLE_TIME,
        scene_edit: Callable[[mujoco.MjSpec], None] | None = None,
    ) -> None:
        if not (math.isfinite(perturbation) and perturbation >= 0.0):
            raise ConfigError(f"perturbation must be >= 0 m/s, got {perturbation!r}")
        if not (math.isfinite(settle_time) and settle_time >= 0.0):
            raise ConfigError(f"settle_time must be >= 0 s, got {settle_time!r}")
        options = SceneOptions(timestep=timestep, param_set=param_set, table_height=table_height)
        self.model, self.index = build_scene(plant, magbots, payloads, options, scene_edit)
        self.data = mujoco.MjData(self.model)
        self.plant = plant
        self.magbots = magbots
        self.seed = seed
        self.perturbation = perturbation
        self.settle_time = settle_time
        self._rng = np.random.default_rng(seed)
        self._kin = Kinematics(plant.platform)
        self._param_set = param_set
        self._half_height = 0.5 * plant.mover.height
        self._z_centre = plant.platform.flight_height + self._half_height
        self._setpoints = np.zeros((magbots, 2, 3))
        self._set_velocity = np.zeros((magbots, 2, 3))
        self._gamma_set = [[0.0, 0.0] for _ in range(magbots)]
        self._d_min = plant.platform.mover_distance_min
        self._d_max = plant.platform.mover_distance_max
        self._yaw_offset_max = (
            plant.platform.alpha_max / plant.platform.gear_ratio_alpha,
            plant.platform.beta_max / plant.platform.gear_ratio_beta,
        )
        self._width, self._depth = plant.tiles.width, plant.tiles.depth
        self._prepare_indices()
        self._warnings = self.data.warning.number
        self.reset()

    # ------------------------------------------------------------------ construction helpers
    def _prepare_indices(self) -> None:
        idx = self.index
        m = self.model
        self._mocap = [[mv.mocap for mv in mb.movers] for mb in idx.magbots]
        # ctrl addresses (pos, vel, ff = adr, adr+1, adr+2) of x, y, z, gamma per mover.
        self._ctrl_x = [[int(mv.ctrl[0]) for mv in mb.movers] for mb in idx.magbots]
        self._ctrl_y = [[int(mv.ctrl[1]) for mv in mb.movers] for mb in idx.magbots]
        self._ctrl_z = [[int(mv.ctrl[2]) for mv in mb.movers] for mb in idx.magbots]
        self._ctrl_g = [[int(mv.ctrl[5]) for mv in mb.movers] for mb in idx.magbots]
        self._ctrl_a = [[int(mv.ctrl[3]) for mv in mb.movers] for mb in idx.magbots]
        self._ctrl_b = [[int(mv.ctrl[4]) for mv in mb.movers] for mb in idx.magbots]
        self._kff = [
            [(g.x.kffa, g.x.kffv, g.y.kffa, g.y.kffv, g.gamma.kffa, g.gamma.kffv) for g in pair] for pair in idx.gains
        ]
        # Kffa of z, alpha, beta: their acceleration setpoints are 0 in every MagBot motion, but a driver that is
        # sent one feeds Kffa a forward like on any axis (the acceleration-encoded wrench feed-forward uses it).
        self._kff_zab = [[(g.z.kffa, g.alpha.kffa, g.beta.kffa) for g in pair] for pair in idx.gains]
        self._mover_qpos = [[mv.qpos for mv in mb.movers] for mb in idx.magbots]
        self._mover_dof = [[mv.dof for mv in mb.movers] for mb in idx.magbots]
        # Guard: mover centre positions (all movers) against their setpoint positions.
        self._guard_qpos = np.array(
            [mv.qpos + k for mb in idx.magbots for mv in mb.movers for k in range(3)], dtype=np.intp
        )
        self._guard_quat = np.array(
            [mv.qpos + 3 + k for mb in idx.magbots for mv in mb.movers for k in range(4)], dtype=np.intp
        )
        scale = np.zeros(m.nactuator)
        for mb in idx.magbots:
            for mv in mb.movers:
                scale[mv.actuators[:3]] = 1.0 / DIVERGENCE_LIMIT
                scale[mv.actuators[3:]] = 1.0 / DIVERGENCE_ANGLE
        self._guard_scale = scale
        self._guard_buffer = np.empty(m.nactuator)
        self._guard_mocap = np.array([mv.mocap for mb in idx.magbots for mv in mb.movers], dtype=np.intp)
        self._node_dofs = [
            [[mv.node_dofs.get(axis, -1) for axis in ("alpha", "beta")] for mv in mb.movers] for mb in idx.magbots
        ]
        self._pid_actuators = [np.stack([mv.actuators for mv in mb.movers]) for mb in idx.magbots]
        self._pid_all = [int(a) for mb in idx.magbots for mv in mb.movers for a in mv.actuators]
        self._platform_body = [mb.platform_body for mb in idx.magbots]
        self._body_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) or f"body{i}" for i in range(m.nbody)]

    # ------------------------------------------------------------------ properties
    @property
    def time(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics timestep = controller period, s."""
        return float(self.model.opt.timestep)

    @property
    def param_set(self) -> int:
        """Active alpha/beta parameter set."""
        return self._param_set

    # ------------------------------------------------------------------ reset
    def default_poses(self) -> list[PlatformPose]:
        """Default reset pose of each MagBot: a grid over the layout, z = 0.24 m, level, gamma 0."""
        n = self.magbots
        cols = math.ceil(math.sqrt(n))
        rows = math.ceil(n / cols)
        poses = []
        for b in range(n):
            c, r = b % cols, b // cols
            poses.append(
                PlatformPose(self._width * (c + 0.5) / cols, self._depth * (r + 0.5) / rows, DEFAULT_Z, 0.0, 0.0, 0.0)
            )
        return poses

    def reset(self, platform_pose: ArrayLike | Sequence[ArrayLike] | None = None) -> None:
        """Place every MagBot at a pose (movers at its IK, mechanism assembled), let the controllers settle.

        ``platform_pose``: one pose (for MagBot 0; others keep their defaults), one pose per MagBot, or None.
        Time restarts at 0 after settling.
        """
        poses: list[PlatformPose] = self.default_poses()
        if platform_pose is not None:
            arr = np.asarray(platform_pose, dtype=float)
            if arr.ndim == 1:
                poses[0] = PlatformPose(*(float(v) for v in arr)) if arr.shape == (6,) else _bad_pose(arr)
            elif arr.ndim == 2 and arr.shape == (self.magbots, 6):
                poses = [PlatformPose(*(float(v) for v in row)) for row in arr]
            else:
                raise OutOfWorkspace(
                    "pose", f"reset takes one pose (6,) or one per MagBot ({self.magbots}, 6), got shape {arr.shape}"
                )
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        for b, pose in enumerate(poses):
            mover1, mover2 = self._kin.inverse(pose)
            self._check_movers(b, mover1, mover2)
            self._write_setpoints(b, mover1, mover2, None, None)
            for i, mover in enumerate((mover1, mover2)):
                adr = self._mover_qpos[b][i]
                d.qpos[adr : adr + 3] = (mover.x, mover.y, self._z_centre)
                d.qpos[adr + 3 : adr + 7] = (math.cos(0.5 * mover.gamma), 0.0, 0.0, math.sin(0.5 * mover.gamma))
            joints = magbot_joint_positions(self.plant, pose, (mover1.gamma, mover2.gamma), self.index.options.shapes)
            for name, adr in self.index.magbots[b].qpos.items():
                value = joints[name]
                if isinstance(value, list):
                    d.qpos[adr : adr + len(value)] = value
                else:
                    d.qpos[adr] = value
            self._preload(b)
        mujoco.mj_forward(m, d)
        self._reset_warnings()
        self._settle()
        d.time = 0.0
        if self.perturbation > 0.0:
            for b in range(self.magbots):
                for i in range(2):
                    dof = self._mover_dof[b][i]
                    d.qvel[dof : dof + 3] += self._rng.normal(0.0, self.perturbation, 3)
        mujoco.mj_forward(m, d)

    def _settle(self) -> None:
        """Let the controllers take up the load, handing the proportional share over to the integrators.

        The handover (integral += Kp e / Ki, so the output is unchanged and the error then decays on the fast
        loop) only shortens the start-up; the settled state is the controllers' own equilibrium.
        """
        steps = round(self.settle_time / self.timestep)
        if steps == 0:
            return
        phases = SETTLE_HANDOVERS + 1
        m, d = self.model, self.data
        for phase in range(phases):
            self._step_guarded(max(1, steps // phases))
            if phase == phases - 1:
                break
            mujoco.mj_forward(m, d)
            for pid in self._pid_all:
                adr = int(m.actuator_actadr[pid])
                ki = m.actuator_gainprm[pid, 0]
                if ki > 0.0:
                    d.act[adr] += -m.actuator_biasprm[pid, 1] * (-d.actuator_length[pid]) / ki

    def _preload(self, b: int) -> None:
        """Start the z integrators at each mover's share of the MagBot's (and payloads') weight."""
        idx = self.index.magbots[b]
        share = 0.5 * idx.mass * 9.80665
        for i, mover in enumerate(idx.movers):
            act = int(self.model.actuator_actadr[mover.actuators[2]])
            ki = self.index.gains[b][i].z.ki
            self.data.act[act] = share / ki

    # ------------------------------------------------------------------ setpoints
    def set_mover_targets(
        self,
        magbot: int,
        mover1: Vector,
        mover2: Vector,
        velocity: ArrayLike | None = None,
        acceleration: ArrayLike | None = None,
        *,
        coupled: bool = True,
        wrench: ArrayLike | None = None,
    ) -> None:
        """Command both movers of one MagBot: poses (x, y, gamma) in m and rad, optional (2, 3) rates.

        ``acceleration`` may also be (2, 6) (all six mover axes): the z, alpha and beta accelerations then feed
        their controllers' ``Kffa a`` too, as the XPlanar driver does with a six-axis acceleration setpoint.

        ``wrench``: optional (2, 6) extra feed-forward per mover (Fx, Fy, Fz, Tx, Ty, Tz in its setpoint frame,
        N and Nm), added to the six controllers' feed-forward inputs on top of ``Kffa a`` and the z weight
        feed-forward (the MagBot's load, :mod:`magbot6d.motion.feedforward`); None: none.

        Gamma is taken as given (continuous; no wrapping). Raises :class:`OutOfWorkspace` for non-finite values,
        movers off the tiles, or a mover distance / yaw offset the mechanism cannot follow. ``coupled=False``
        skips the mechanism's distance and yaw-offset checks (movers detached from their MagBot, e.g. after a
        drop-off at a docking station); finiteness and tile bounds are still checked.
        """
        try:
            x1, y1, g1 = (float(v) for v in mover1)
            x2, y2, g2 = (float(v) for v in mover2)
        except (TypeError, ValueError) as exc:
            raise OutOfWorkspace("mover target", f"mover targets are (x, y, gamma) triples: {exc}") from None
        self._check_magbot(magbot)
        self._check_movers(magbot, (x1, y1, g1), (x2, y2, g2), coupled=coupled)
        rates = [0.0] * 12
        if velocity is not None:
            rates[0:6] = _rates(velocity, "velocity").ravel()
        other_acc: FloatArray | None = None
        if acceleration is not None:
            acc_arr = np.asarray(acceleration, dtype=float)
            if acc_arr.shape == (2, 6):
                if not np.isfinite(acc_arr).all():
                    raise OutOfWorkspace("mover acceleration", "mover accelerations must be finite")
                other_acc = acc_arr[:, 2:5]
                acc_arr = acc_arr[:, [0, 1, 5]]
            rates[6:12] = _rates(acc_arr, "acceleration").ravel()
        extra = None
        if wrench is not None:
            extra = np.asarray(wrench, dtype=float)
            if extra.shape != (2, 6) or not np.isfinite(extra).all():
                raise OutOfWorkspace("mover wrench", "the wrench feed-forward must be a finite (2, 6) array")
        self._write_setpoints(magbot, (x1, y1, g1), (x2, y2, g2), rates, rates, extra, other_acc)

    def set_platform_target(
        self,
        pose: Vector,
        velocity: Vector | None = None,
        acceleration: Vector | None = None,
        magbot: int = 0,
    ) -> None:
        """Command a platform pose through the IK; velocity/acceleration (6,) give the movers' feed-forward."""
        self._check_magbot(magbot)
        mover1, mover2 = self._kin.inverse(cast(Sequence[float], pose))
        # The IK output satisfies the mechanism's limits; only the tile bounds remain to check.
        w, dp = self._width, self._depth
        if not (0.0 <= mover1[0] <= w and 0.0 <= mover1[1] <= dp and 0.0 <= mover2[0] <= w and 0.0 <= mover2[1] <= dp):
            self._check_movers(magbot, mover1, mover2)
        rates = None
        if velocity is not None or acceleration is not None:
            rates = self._mover_rates(pose, velocity, acceleration)
        self._write_setpoints(magbot, mover1, mover2, rates, rates)

    def _mover_rates(self, pose: Vector, velocity: Vector | None, acceleration: Vector | None) -> tuple[float, ...]:
        """Mover (x, y, gamma) velocities and accelerations for platform rates (None: zero), checked here.

        :meth:`Kinematics.mover_rates` (the chain rule of the IK, the scalar twin of ``mover_rates_batch``).
        Returns (v1x, v1y, v1g, v2x, v2y, v2g, a1x, a1y, a1g, a2x, a2y, a2g).
        """
        try:
            vx, vy, vz, va, vb, vg = (0.0,) * 6 if velocity is None else (float(v) for v in velocity)
            ax, ay, az, aa, ab, ag = (0.0,) * 6 if acceleration is None else (float(v) for v in acceleration)
        except (TypeError, ValueError) as exc:
            raise OutOfWorkspace("platform rates", f"platform velocity/acceleration are 6 numbers: {exc}") from None
        if not all(math.isfinite(v) for v in (vx, vy, vz, va, vb, vg, ax, ay, az, aa, ab, ag)):
            raise OutOfWorkspace("platform rates", "platform velocity and acceleration must be finite")
        return self._kin.mover_rates(cast(Sequence[float], pose), (vx, vy, vz, va, vb, vg), (ax, ay, az, aa, ab, ag))

    def _write_setpoints(
        self,
        b: int,
        mover1: Sequence[float],
        mover2: Sequence[float],
        vel: Sequence[float] | None,
        acc: Sequence[float] | None,
        wrench: FloatArray | None = None,
        zab_acc: FloatArray | None = None,
    ) -> None:
        """Write mocap poses and PID inputs; ``vel``/``acc`` are flat: velocities at 0..5, accelerations at 6..11
        (mover 1 x, y, gamma, then mover 2), or None; ``wrench`` (2, 6) extra feed-forward, or None;
        ``zab_acc`` (2, 3) z, alpha, beta acceleration setpoints (Kffa feed-forward only), or None."""
        d = self.data
        ctrl = d.ctrl
        sp = self._setpoints[b]
        zc = self._z_centre
        weight = self.index.mover_weight_ff
        for i, target in enumerate((mover1, mover2)):
            x, y, g = target[0], target[1], target[2]
            sp[i, 0], sp[i, 1], sp[i, 2] = x, y, g
            self._gamma_set[b][i] = g
            sv = self._set_velocity[b, i]
            mid = self._mocap[b][i]
            c, s = math.cos(g), math.sin(g)
            d.mocap_pos[mid] = (x, y, zc)
            d.mocap_quat[mid] = (math.cos(0.5 * g), 0.0, 0.0, math.sin(0.5 * g))
            if vel is None:
                vx = vy = vg = 0.0
            else:
                vx, vy, vg = vel[3 * i], vel[3 * i + 1], vel[3 * i + 2]
            sv[0], sv[1], sv[2] = vx, vy, vg
            if acc is None:
                ax = ay = ag = 0.0
            else:
                ax, ay, ag = acc[6 + 3 * i], acc[7 + 3 * i], acc[8 + 3 * i]
            # Rates into the setpoint frame (yaw only: mover alpha/beta setpoints are 0).
            vfx, vfy = c * vx + s * vy, c * vy - s * vx
            afx, afy = c * ax + s * ay, c * ay - s * ax
            kxa, kxv, kya, kyv, kga, kgv = self._kff[b][i]
            a = self._ctrl_x[b][i]
            ctrl[a + 1] = vfx
            ctrl[a + 2] = kxa * afx + kxv * vfx
            a = self._ctrl_y[b][i]
            ctrl[a + 1] = vfy
            ctrl[a + 2] = kya * afy + kyv * vfy
            a = self._ctrl_g[b][i]
            ctrl[a + 1] = vg
            ctrl[a + 2] = kga * ag + kgv * vg
            ctrl[self._ctrl_z[b][i] + 2] = weight
            if wrench is None:
                ctrl[self._ctrl_a[b][i] + 2] = 0.0
                ctrl[self._ctrl_b[b][i] + 2] = 0.0
            else:
                w = wrench[i]
                ctrl[self._ctrl_x[b][i] + 2] += w[0]
                ctrl[self._ctrl_y[b][i] + 2] += w[1]
                ctrl[self._ctrl_z[b][i] + 2] += w[2]
                ctrl[self._ctrl_a[b][i] + 2] = w[3]
                ctrl[self._ctrl_b[b][i] + 2] = w[4]
                ctrl[a + 2] += w[5]
            if zab_acc is not None:
                kza, kaa, kba = self._kff_zab[b][i]
                ctrl[self._ctrl_z[b][i] + 2] += kza * zab_acc[i, 0]
                ctrl[self._ctrl_a[b][i] + 2] += kaa * zab_acc[i, 1]
                ctrl[self._ctrl_b[b][i] + 2] += kba * zab_acc[i, 2]

    def hand_over_feedforward(self, magbot: int, wrench: ArrayLike) -> None:
        """Bumpless start of a feed-forward: take ``wrench`` (2, 6; N, Nm, setpoint frames) off the integrators.

        Call it once when a constant-in-time feed-forward ``wrench`` starts to be applied (and with its negative
        when it stops): each axis' integral moves by -wrench / Ki, so the controller output is unchanged in that
        instant, and the integrators keep only what the feed-forward does not model.
        """
        self._check_magbot(magbot)
        w = np.asarray(wrench, dtype=float)
        if w.shape != (2, 6) or not np.isfinite(w).all():
            raise OutOfWorkspace("mover wrench", "the handed-over wrench must be a finite (2, 6) array")
        m, d = self.model, self.data
        for i in range(2):
            for k, act_id in enumerate(self._pid_actuators[magbot][i]):
                ki = float(m.actuator_gainprm[act_id, 0])
                if ki > 0.0 and w[i, k] != 0.0:
                    adr = int(m.actuator_actadr[act_id])
                    d.act[adr] -= w[i, k] / ki

    def _check_magbot(self, magbot: int) -> None:
        if isinstance(magbot, bool) or not isinstance(magbot, int) or not 0 <= magbot < self.magbots:
            raise ConfigError(f"magbot must be an index 0..{self.magbots - 1}, got {magbot!r}")

    def _check_movers(self, b: int, mover1: Sequence[float], mover2: Sequence[float], *, coupled: bool = True) -> None:
        x1, y1, g1 = mover1[0], mover1[1], mover1[2]
        x2, y2, g2 = mover2[0], mover2[1], mover2[2]
        ok = all(math.isfinite(v) for v in (x1, y1, g1, x2, y2, g2))
        if not ok:
            raise OutOfWorkspace(
                "mover target", f"MagBot {b}: mover targets must be finite, got {tuple(mover1)} and {tuple(mover2)}"
            )
        for name, x, y in (("mover1", x1, y1), ("mover2", x2, y2)):
            if not (0.0 <= x <= self._width and 0.0 <= y <= self._depth):
                raise OutOfWorkspace(
                    f"{name} tile bounds",
                    f"MagBot {b}: {name} centre ({x * 1e3:.1f}, {y * 1e3:.1f}) mm is off the "
                    f"{self._width * 1e3:.0f} x {self._depth * 1e3:.0f} mm tile layout",
                    hint="move the platform target inside the layout",
                )
        if not coupled:
            return
        dx, dy = x2 - x1, y2 - y1
        distance = math.hypot(dx, dy)
        if not (self._d_min - 1e-9 <= distance <= self._d_max + 1e-9):
            raise OutOfWorkspace(
                "mover distance",
                f"MagBot {b}: movers {distance * 1e3:.2f} mm apart; the mechanism needs "
                f"{self._d_min * 1e3:.1f}-{self._d_max * 1e3:.1f} mm",
                value=distance,
                hint="command platform poses through set_platform_target",
            )
        heading = math.atan2(dy, dx)
        for k, g in enumerate((g1, g2)):
            offset = abs(wrap_angle(g - heading))
            if offset > self._yaw_offset_max[k] + 1e-9:
                raise OutOfWorkspace(
                    f"mover{k + 1} yaw offset",
                    f"MagBot {b}: mover{k + 1} yaw is {math.degrees(offset):.1f} deg from the platform heading; "
                    f"the tilt range allows {math.degrees(self._yaw_offset_max[k]):.1f} deg",
                    value=offset,
                    bound=self._yaw_offset_max[k],
                )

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
            b, i = divmod(worst, 2)
            body = self.index.magbots[b].movers[i].body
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
        for b, mb in enumerate(self.index.magbots):
            for i, mover in enumerate(mb.movers):
                for axis in ("alpha", "beta"):
                    old = self.mover_params(axis, b, i)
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
        )

    def set_state(self, state: SimState) -> None:
        """Restore a snapshot taken with :meth:`get_state` on this simulation."""
        if not isinstance(state, SimState):
            raise ConfigError(f"set_state takes a SimState from get_state, got {type(state).__name__}")
        m, d = self.model, self.data
        if (
            state.physics.shape != (mujoco.mj_stateSize(m, _STATE_SPEC),)
            or state.setpoints.shape != self._setpoints.shape
        ):
            raise ConfigError("this state belongs to a different scene (sizes differ)")
        if state.param_set != self._param_set:
            self.set_param_set(state.param_set)
        mujoco.mj_setState(m, d, state.physics, _STATE_SPEC)
        d.eq_active[:] = state.eq_active
        self._setpoints[:] = state.setpoints
        self._set_velocity[:] = state.set_velocity
        for b in range(self.magbots):
            for i in range(2):
                self._gamma_set[b][i] = float(state.setpoints[b, i, 2])
        self._reset_warnings()
        mujoco.mj_forward(m, d)

    def __getstate__(self) -> dict[str, Any]:
        raise TypeError("Simulation holds MuJoCo objects; save get_state() instead of pickling the simulation")


def _rates(value: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2, 3) or not np.isfinite(arr).all():
        raise OutOfWorkspace(f"mover {name}", f"mover {name} must be a finite (2, 3) array (x, y, gamma per mover)")
    return arr


def _bad_pose(arr: FloatArray) -> PlatformPose:
    raise OutOfWorkspace("pose", f"a platform pose has 6 values (x, y, z, alpha, beta, gamma), got {arr.shape}")
