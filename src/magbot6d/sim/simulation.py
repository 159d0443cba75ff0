"""The Simulation: MagBots on XPlanar movers in MuJoCo, driven by setpoints like the real PLC drives them.

Python writes setpoints only (mocap poses and the PID actuators' velocity and feed-forward inputs); every
controller runs inside MuJoCo at the physics timestep. Readings are taken from ``qpos``/``qvel``, which after
``mj_step`` belong to ``sim.time`` (body frames in ``data.xpos`` lag one step; docs/simulation.md, timing).

This module builds a simulation (scene, cached addresses) and resets it (movers at the IK, mechanism assembled,
controllers settled). :class:`Simulation` composes its parts, each in its own module on
:mod:`magbot6d.sim.base`: :mod:`magbot6d.sim.setpoints` (targets), :mod:`magbot6d.sim.stepping` (steps and the
divergence guard) and :mod:`magbot6d.sim.readouts` (readings, parameter sets, state snapshots). Every name
imported from here before the split still is.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import mujoco
import numpy as np
from numpy.typing import ArrayLike

from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics, PlatformPose
from magbot6d.sim.base import FloatArray as FloatArray
from magbot6d.sim.free_commands import FreeMovers
from magbot6d.sim.free_movers import FreeMover
from magbot6d.sim.readouts import Readouts
from magbot6d.sim.readouts import SimState as SimState
from magbot6d.sim.scene import (
    Payload,
    SceneOptions,
    build_scene,
    magbot_joint_positions,
)
from magbot6d.sim.setpoints import Setpoints
from magbot6d.sim.setpoints import Vector as Vector
from magbot6d.sim.setpoints import _rates as _rates
from magbot6d.sim.stepping import _STATE_SPEC as _STATE_SPEC
from magbot6d.sim.stepping import DIVERGENCE_ANGLE as DIVERGENCE_ANGLE
from magbot6d.sim.stepping import DIVERGENCE_LIMIT as DIVERGENCE_LIMIT
from magbot6d.sim.stepping import SimulationFailure as SimulationFailure

DEFAULT_Z = 0.24
"""Platform height of the default reset pose, m."""
SETTLE_TIME = 0.5
"""Time the controllers get to take up the load after a reset, s (about 4 integral times of the slowest axis)."""
SETTLE_HANDOVERS = 2
"""Integrator handovers during the settle time (each splits it)."""


class Simulation(Readouts, Setpoints, FreeMovers):
    """One plant with ``magbots`` MagBots, each on two controlled movers, and optionally free movers.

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
        free_movers: movers without a MagBot, each with its start pose and optionally a product on it
            (:mod:`magbot6d.sim.free_movers`); with some, ``magbots`` may be 0.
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
        free_movers: Sequence[FreeMover] = (),
    ) -> None:
        if not (math.isfinite(perturbation) and perturbation >= 0.0):
            raise ConfigError(f"perturbation must be >= 0 m/s, got {perturbation!r}")
        if not (math.isfinite(settle_time) and settle_time >= 0.0):
            raise ConfigError(f"settle_time must be >= 0 s, got {settle_time!r}")
        options = SceneOptions(timestep=timestep, param_set=param_set, table_height=table_height)
        self.free_movers = tuple(free_movers)
        self.model, self.index = build_scene(plant, magbots, payloads, options, scene_edit, self.free_movers)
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
        self._free = list(self.index.free_movers)
        self._free_setpoints = np.zeros((len(self._free), 3))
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
        # Guard: mover centre positions (all movers: the MagBots' pairs, then the free ones) against their setpoints.
        guarded = [mv for mb in idx.magbots for mv in mb.movers] + [free.mover for free in idx.free_movers]
        self._guard_qpos = np.array([mv.qpos + k for mv in guarded for k in range(3)], dtype=np.intp)
        self._guard_quat = np.array([mv.qpos + 3 + k for mv in guarded for k in range(4)], dtype=np.intp)
        scale = np.zeros(m.nactuator)
        for mv in guarded:
            scale[mv.actuators[:3]] = 1.0 / DIVERGENCE_LIMIT
            scale[mv.actuators[3:]] = 1.0 / DIVERGENCE_ANGLE
        self._guard_scale = scale
        self._guard_buffer = np.empty(m.nactuator)
        self._guard_mocap = np.array([mv.mocap for mv in guarded], dtype=np.intp)
        self._guard_bodies = [mv.body for mv in guarded]
        self._node_dofs = [
            [[mv.node_dofs.get(axis, -1) for axis in ("alpha", "beta")] for mv in mb.movers] for mb in idx.magbots
        ]
        self._pid_actuators = [np.stack([mv.actuators for mv in mb.movers]) for mb in idx.magbots]
        self._pid_all = [int(a) for mv in guarded for a in mv.actuators]
        self._platform_body = [mb.platform_body for mb in idx.magbots]
        self._body_names = [mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, i) or f"body{i}" for i in range(m.nbody)]

    # ------------------------------------------------------------------ reset
    def default_poses(self) -> list[PlatformPose]:
        """Default reset pose of each MagBot: a grid over the layout, z = 0.24 m, level, gamma 0."""
        n = self.magbots
        if n == 0:
            return []
        cols = math.ceil(math.sqrt(n))
        rows = math.ceil(n / cols)
        poses = []
        for b in range(n):
            c, r = b % cols, b // cols
            poses.append(
                PlatformPose(self._width * (c + 0.5) / cols, self._depth * (r + 0.5) / rows, DEFAULT_Z, 0.0, 0.0, 0.0)
            )
        return poses

    def reset(
        self, platform_pose: ArrayLike | Sequence[ArrayLike] | None = None, free_poses: ArrayLike | None = None
    ) -> None:
        """Place every MagBot at a pose (movers at its IK, mechanism assembled), let the controllers settle.

        ``platform_pose``: one pose (for MagBot 0; others keep their defaults), one pose per MagBot, or None.
        ``free_poses``: (F, 3) x, y, gamma of the free movers (their products on top), or None: their start poses.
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
        self._place_free(None if free_poses is None else np.asarray(free_poses, dtype=float).reshape(-1, 3))
        mujoco.mj_forward(m, d)
        self._reset_warnings()
        self._settle()
        d.time = 0.0
        if self.perturbation > 0.0:
            for b in range(self.magbots):
                for i in range(2):
                    dof = self._mover_dof[b][i]
                    d.qvel[dof : dof + 3] += self._rng.normal(0.0, self.perturbation, 3)
            for free in self._free:
                dof = free.mover.dof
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

    def __getstate__(self) -> dict[str, Any]:
        raise TypeError("Simulation holds MuJoCo objects; save get_state() instead of pickling the simulation")


def _bad_pose(arr: FloatArray) -> PlatformPose:
    raise OutOfWorkspace("pose", f"a platform pose has 6 values (x, y, z, alpha, beta, gamma), got {arr.shape}")
