"""Commanding a simulation: mover and platform targets, their rates and feed-forward, and their checks.

Python writes setpoints only (mocap poses and the PID actuators' velocity and feed-forward inputs), as the
real PLC drives the movers; every controller runs inside MuJoCo. Targets are checked before they are written:
finite values, movers on the tile layout and, for coupled movers, a mover distance and yaw offsets the
mechanism can follow (:class:`~magbot6d.errors.OutOfWorkspace` otherwise).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, cast

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import OutOfWorkspace
from magbot6d.rotations import wrap_angle
from magbot6d.sim.base import FloatArray, SimulationBase

__all__ = ["Setpoints", "Vector"]

Vector = Sequence[float] | NDArray[np.floating[Any]]
"""Anything indexable as floats: a tuple, a list, a NumPy vector."""


class Setpoints(SimulationBase):
    """The commanding part of :class:`~magbot6d.sim.Simulation`."""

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


def _rates(value: ArrayLike, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (2, 3) or not np.isfinite(arr).all():
        raise OutOfWorkspace(f"mover {name}", f"mover {name} must be a finite (2, 3) array (x, y, gamma per mover)")
    return arr
