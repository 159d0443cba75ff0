"""A MagBot load model evaluated at knots of a plan and interpolated between them (what every load model shares).

A model gives, at a knot (a planned mover state), the linear map ``load = A mdd + b`` of the six mover
accelerations mdd = (x1, y1, g1, x2, y2, g2) to the wrench each mover must apply against the MagBot. Here, for
a whole setpoint block: knots every ``knot_spacing`` s, A and b interpolated linearly between them and applied to
every row's planned acceleration; a one-row block (a backend fed cycle by cycle) holds the last knot's A and b
for ``knot_spacing`` s of plan time (zero-order hold). The share of the load that the drives' own ``Kffa a_set``
already feeds forward is subtracted (:meth:`KnotLoadModel.feedforward`), so nothing is counted twice.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from magbot6d.control.gains import MoverGains, drive_own_inertia
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell.backend import SetpointBlock

FloatArray = NDArray[np.float64]

KNOT_SPACING = 0.02
"""Default spacing of the exact evaluations, s (A and b are interpolated between them)."""


class KnotLoadModel:
    """Base of the MagBot load models: subclasses implement :meth:`knots`; this class does the plans.

    Args:
        plant: the plant the MagBot belongs to.
        gains: the (mover 1, mover 2) controllers; their Kffa minus the mover's own inertia on x, y, gamma is the
            share of the load :meth:`feedforward` leaves to the drives.
    """

    def __init__(self, plant: Plant, gains: tuple[MoverGains, MoverGains]) -> None:
        self.plant = plant
        own = drive_own_inertia(plant)[[0, 1, 5]]
        self._shared = np.array([[g.x.kffa, g.y.kffa, g.gamma.kffa] for g in gains]) - own[None]
        self._held: tuple[float, FloatArray, FloatArray] | None = None

    def knots(self, movers: FloatArray, velocity: FloatArray) -> tuple[FloatArray, FloatArray]:
        """The linear maps of K planned states: ``load = A @ mdd + b``.

        ``movers``, ``velocity``: (K, 2, 3) mover (x, y, gamma) poses and world rates. Returns A (K, 2, 6, 6) and
        b (K, 2, 6): the wrench (Fx, Fy, Fz, Tx, Ty, Tz; setpoint frame, about the mover centre) each mover must
        apply against the MagBot, per unit of the six mover accelerations (x1, y1, g1, x2, y2, g2), and for zero
        acceleration (gravity and velocity terms).
        """
        raise NotImplementedError

    def knot(self, movers: FloatArray, velocity: FloatArray) -> tuple[FloatArray, FloatArray]:
        """:meth:`knots` of one state: (2, 3) poses and rates -> A (2, 6, 6), b (2, 6)."""
        a, b = self.knots(np.asarray(movers, dtype=float)[None], np.asarray(velocity, dtype=float)[None])
        return a[0], b[0]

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
        a_k, b_k = self.knots(pos[knots], vel[knots])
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
        kg m^2); None: the model's controllers' (the simulated drives', built for ``carried_load``).
        """
        period = block_period(block)
        idx = [0, 1, 5]
        pos = block.position[:, :, idx]
        vel = block.velocity[:, :, idx]
        acc = block.acceleration[:, :, idx]
        if len(block) == 1:
            load = self._single_row(float(block.time[0]), pos[0], vel[0], acc[0], knot_spacing)
        else:
            load = self.mover_loads(pos, vel, acc, knot_spacing, period)
        share = self._shared if covered is None else np.asarray(covered, dtype=float).reshape(2, 3)
        afx, afy = to_setpoint_frame(pos[:, :, 2], acc[:, :, 0], acc[:, :, 1])
        load[:, :, 0] -= share[None, :, 0] * afx
        load[:, :, 1] -= share[None, :, 1] * afy
        load[:, :, 5] -= share[None, :, 2] * acc[:, :, 2]
        return load

    def static_loads(self, block: SetpointBlock, knot_spacing: float = KNOT_SPACING) -> FloatArray:
        """(N, 2, 6) the MagBot's load on each mover standing still at each row's configuration (weight, the links'
        push, the roll moment of its weight): :meth:`mover_loads` at zero rates."""
        pos = block.position[:, :, [0, 1, 5]]
        zero = np.zeros_like(pos)
        return self.mover_loads(pos, zero, zero, knot_spacing, block_period(block))


def block_period(block: SetpointBlock) -> float:
    """Seconds per row of ``block`` (its time step; 1 ms for a one-row block)."""
    period = float(block.time[1] - block.time[0]) if len(block) > 1 else 0.001
    return period if period > 0 else 0.001


def to_setpoint_frame(gamma: FloatArray, ax: FloatArray, ay: FloatArray) -> tuple[FloatArray, FloatArray]:
    """World x, y components into each mover's setpoint frame (rotated by its yaw ``gamma``)."""
    c, s = np.cos(gamma), np.sin(gamma)
    return c * ax + s * ay, c * ay - s * ax
