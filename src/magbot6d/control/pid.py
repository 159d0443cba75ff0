"""A discrete PIDT1 axis controller in the Beckhoff form, as a plain reference implementation.

The simulation runs the same law inside MuJoCo (actuators and a filter node, see :mod:`magbot6d.sim.scene`);
this class is the readable statement of it, used by tests to check the MuJoCo realisation and available to
backends that need the controller outside MuJoCo. Backward-Euler discretisation at period ``dt``.
"""

from __future__ import annotations

import math

from magbot6d.control.gains import AxisGains
from magbot6d.errors import ConfigError


class PidT1:
    """u = Kp (e + I/Tn + D) + Kffv v_set + Kffa a_set, limited; D = Tv s / (1 + T1 s) e."""

    __slots__ = ("_d", "_dt", "_e_prev", "_i", "gains")

    def __init__(self, gains: AxisGains, dt: float) -> None:
        if not (dt > 0.0 and math.isfinite(dt)):
            raise ConfigError(f"controller period must be a positive number of seconds, got {dt!r}")
        self.gains = gains
        self._dt = dt
        self.reset()

    def reset(self, integral: float = 0.0) -> None:
        """Clear the state; ``integral`` presets the integral of the error (m s or rad s)."""
        self._i = integral
        self._d = 0.0
        self._e_prev: float | None = None

    def update(self, error: float, v_set: float = 0.0, a_set: float = 0.0) -> float:
        """One controller period: output force or torque for position error ``error``."""
        g, dt = self.gains, self._dt
        self._i += error * dt
        de = 0.0 if self._e_prev is None else (error - self._e_prev) / dt
        self._e_prev = error
        # Backward Euler of T1 d' + d = Tv e'.
        self._d = (g.t1 * self._d + dt * g.tv * de) / (g.t1 + dt)
        u = g.kp * (error + self._i / g.tn + self._d) + g.kffv * v_set + g.kffa * a_set
        return max(-g.force_limit, min(g.force_limit, u))
