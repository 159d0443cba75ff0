"""Commanding and reading the free movers of a simulation (:mod:`magbot6d.sim.free_movers` builds them).

A free mover gets its setpoints like a MagBot's mover (:mod:`magbot6d.sim.setpoints`): the mocap pose, the
velocity input and the feed-forward ``Kffa a + Kffv v`` in its setpoint frame, the z input its own weight.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.rotations import matrix_to_euler, quat_to_matrix
from magbot6d.sim.base import FloatArray, SimulationBase
from magbot6d.sim.free_movers import FreeMover, FreeMoverIndex

__all__ = ["FreeMovers"]


class FreeMovers(SimulationBase):
    """Commanding and reading the free movers of a :class:`~magbot6d.sim.Simulation` (``free_movers``)."""

    free_movers: tuple[FreeMover, ...]
    _free: list[FreeMoverIndex]
    _free_setpoints: FloatArray
    """(F, 3) free movers' setpoints x, y, gamma (gamma unwrapped), m and rad."""

    @property
    def free_count(self) -> int:
        """F, the number of free movers."""
        return len(self._free)

    def set_free_mover_target(
        self,
        mover: int,
        pose: ArrayLike,
        velocity: ArrayLike | None = None,
        acceleration: ArrayLike | None = None,
        wrench: ArrayLike | None = None,
    ) -> None:
        """Command free mover ``mover``: pose (x, y, gamma), optional velocity (3,) (x, y, gamma) and acceleration
        (3,) or (6,) (all six axes: z, alpha, beta reach their ``Kffa``), optional extra feed-forward wrench (6,).

        Raises OutOfWorkspace for non-finite values or a mover off the tiles.
        """
        self._check_free(mover)
        p = np.asarray(pose, dtype=float).reshape(-1)
        if p.shape != (3,) or not np.isfinite(p).all():
            raise OutOfWorkspace("free mover target", f"free mover {mover}: a target is (x, y, gamma), finite")
        if not (0.0 <= p[0] <= self._width and 0.0 <= p[1] <= self._depth):
            raise OutOfWorkspace(
                "free mover tile bounds",
                f"free mover {mover}: centre ({p[0] * 1e3:.1f}, {p[1] * 1e3:.1f}) mm is off the "
                f"{self._width * 1e3:.0f} x {self._depth * 1e3:.0f} mm tile layout",
            )
        v = np.zeros(3) if velocity is None else np.asarray(velocity, dtype=float).reshape(3)
        a6 = np.zeros(6)
        if acceleration is not None:
            acc = np.asarray(acceleration, dtype=float).reshape(-1)
            if acc.shape == (3,):
                a6[[0, 1, 5]] = acc
            elif acc.shape == (6,):
                a6[:] = acc
            else:
                raise OutOfWorkspace("free mover acceleration", "an acceleration is (3,) or (6,)")
        w = None if wrench is None else np.asarray(wrench, dtype=float).reshape(6)
        if not (np.isfinite(v).all() and np.isfinite(a6).all() and (w is None or np.isfinite(w).all())):
            raise OutOfWorkspace("free mover rates", f"free mover {mover}: rates and wrench must be finite")
        self._write_free(mover, p, v, a6, w)

    def _write_free(
        self, j: int, pose: FloatArray, vel: FloatArray, acc6: FloatArray, wrench: FloatArray | None
    ) -> None:
        """Mocap pose and PID inputs of one free mover (as ``Setpoints._write_setpoints`` does for a MagBot's)."""
        d = self.data
        ctrl = d.ctrl
        index = self._free[j]
        x, y, g = float(pose[0]), float(pose[1]), float(pose[2])
        self._free_setpoints[j] = (x, y, g)
        mid = index.mover.mocap
        d.mocap_pos[mid] = (x, y, self._z_centre)
        d.mocap_quat[mid] = (math.cos(0.5 * g), 0.0, 0.0, math.sin(0.5 * g))
        c, s = math.cos(g), math.sin(g)
        vx, vy, vg = float(vel[0]), float(vel[1]), float(vel[2])
        ax, ay, ag = float(acc6[0]), float(acc6[1]), float(acc6[5])
        vfx, vfy = c * vx + s * vy, c * vy - s * vx
        afx, afy = c * ax + s * ay, c * ay - s * ax
        gains = index.gains
        cx, cy, cz, ca, cb, cg = (int(a) for a in index.mover.ctrl)
        ctrl[cx + 1], ctrl[cx + 2] = vfx, gains.x.kffa * afx + gains.x.kffv * vfx
        ctrl[cy + 1], ctrl[cy + 2] = vfy, gains.y.kffa * afy + gains.y.kffv * vfy
        ctrl[cg + 1], ctrl[cg + 2] = vg, gains.gamma.kffa * ag + gains.gamma.kffv * vg
        ctrl[cz + 2] = self.index.mover_weight_ff + gains.z.kffa * float(acc6[2])
        ctrl[ca + 2] = gains.alpha.kffa * float(acc6[3])
        ctrl[cb + 2] = gains.beta.kffa * float(acc6[4])
        if wrench is not None:
            for adr, value in zip((cx, cy, cz, ca, cb, cg), wrench, strict=True):
                ctrl[adr + 2] += float(value)

    def free_mover_poses(self) -> FloatArray:
        """(F, 6) free mover poses as :meth:`~magbot6d.sim.Simulation.mover_poses` gives a MagBot's."""
        out = np.empty((self.free_count, 6))
        q = self.data.qpos
        for j, index in enumerate(self._free):
            adr = index.mover.qpos
            out[j, 0], out[j, 1] = q[adr], q[adr + 1]
            out[j, 2] = q[adr + 2] - self._half_height
            out[j, 3:] = matrix_to_euler(quat_to_matrix(q[adr + 3 : adr + 7]), float(self._free_setpoints[j, 2]))
        return out

    def free_mover_wrenches(self) -> FloatArray:
        """(F, 6) the free movers' controller outputs in their setpoint frames (N, Nm), as ``mover_wrenches``."""
        d = self.data
        out = np.empty((self.free_count, 6))
        for j, index in enumerate(self._free):
            out[j] = d.actuator_force[index.mover.actuators]
            for k, axis in enumerate(("alpha", "beta")):
                dof = index.mover.node_dofs.get(axis, -1)
                if dof >= 0:
                    out[j, 3 + k] -= d.qfrc_spring[dof]
        return out

    def product_positions(self) -> FloatArray:
        """(F, 3) each free mover's product centre (world, m); NaN rows for movers without one."""
        out = np.full((self.free_count, 3), math.nan)
        q = self.data.qpos
        for j, index in enumerate(self._free):
            if index.product_qpos >= 0:
                out[j] = q[index.product_qpos : index.product_qpos + 3]
        return out

    def product_offsets(self) -> FloatArray:
        """(F, 3) each product's centre relative to its mover's top centre, world axes, m (0, 0, h/2 where it
        rests as placed; NaN rows without a product): how far a product slid or fell."""
        out = self.product_positions()
        q = self.data.qpos
        for j, index in enumerate(self._free):
            adr = index.mover.qpos
            out[j] -= (q[adr], q[adr + 1], q[adr + 2] + self._half_height)
        return out

    # ------------------------------------------------------------------ reset (called by Simulation.reset)
    def _place_free(self, poses: FloatArray | None) -> None:
        """Free movers at ``poses`` (F, 3) (None: their start poses), products on top, z integrators preloaded."""
        d, m = self.data, self.model
        for j, index in enumerate(self._free):
            x, y, g = self.free_movers[j].pose if poses is None else (float(v) for v in poses[j])
            if not (math.isfinite(x) and math.isfinite(y) and 0.0 <= x <= self._width and 0.0 <= y <= self._depth):
                raise OutOfWorkspace("free mover start", f"free mover {j} starts at ({x}, {y}) m, off the tiles")
            self._write_free(j, np.array([x, y, g]), np.zeros(3), np.zeros(6), None)
            adr = index.mover.qpos
            quat = (math.cos(0.5 * g), 0.0, 0.0, math.sin(0.5 * g))
            d.qpos[adr : adr + 3] = (x, y, self._z_centre)
            d.qpos[adr + 3 : adr + 7] = quat
            if index.product_qpos >= 0:
                top = self._z_centre + self._half_height
                p = index.product_qpos
                d.qpos[p : p + 3] = (x, y, top + 0.5 * index.product_height)
                d.qpos[p + 3 : p + 7] = quat
            act = int(m.actuator_actadr[index.mover.actuators[2]])
            d.act[act] = index.product_mass * 9.80665 / index.gains.z.ki

    def _check_free(self, mover: int) -> None:
        if isinstance(mover, bool) or not isinstance(mover, int | np.integer) or not 0 <= int(mover) < self.free_count:
            raise ConfigError(f"free mover must be an index 0..{self.free_count - 1}, got {mover!r}")
