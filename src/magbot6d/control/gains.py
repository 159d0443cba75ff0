"""Gains of the modelled XPlanar mover controller: the published parameter sets and gains derived from intent.

Controller model (one per mover axis, SI units, see ``docs/simulation.md``)::

    u = Kp * (e + (1/Tn) * integral(e) + Tv * s / (1 + T1 s) e) + Kffv * v_set + Kffa * a_set

``e`` is the position error in the frame of the mover's setpoint (m or rad), ``u`` the force (N) or torque (Nm)
on that axis, then limited to +-``force_limit``. ``Kp`` is a stiffness in N/m or Nm/rad.

Sources: the three alpha/beta parameter sets are the paper's (Sec. VII-C). XPlanar publishes gains only for
those axes; every other axis gets the closed-loop behaviour of the published *default* tilt axis (set 0 on a
bare mover) scaled to the inertia it carries: the same natural frequency ``omega0 = sqrt(Kp0 / I_tilt)`` and
damping ``zeta0 = Kp0 Tv0 / (2 sqrt(Kp0 I_tilt))``, and the same ``Tn / Tv`` ratio. Those are derived numbers,
computed below from the published set and the mover's box inertia, never typed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, MoverSpec, Plant

FloatArray = NDArray[np.float64]

STANDARD_GRAVITY = 9.80665
"""g, m/s^2 (ISO 80000-3)."""

AXES = ("x", "y", "z", "alpha", "beta", "gamma")
"""Mover axes in the order used everywhere in the controller (translations, then rotations about x, y, z)."""


@dataclass(frozen=True, slots=True)
class AxisGains:
    """PIDT1 gains of one axis in SI units (Beckhoff form, docs/simulation.md)."""

    kp: float
    """Proportional gain (stiffness), N/m or Nm/rad."""
    tn: float
    """Integral reset time, s (``math.inf`` disables the integral)."""
    tv: float
    """Derivative time, s."""
    t1: float
    """Derivative filter time constant, s (0: unfiltered derivative)."""
    kffa: float = 0.0
    """Acceleration feed-forward, kg or kg m^2 (typically the carried mass or inertia)."""
    kffv: float = 0.0
    """Velocity feed-forward, N/(m/s) or Nm/(rad/s)."""
    force_limit: float = math.inf
    """Largest |output|, N or Nm."""

    def __post_init__(self) -> None:
        for name in ("kp", "tn"):
            value = getattr(self, name)
            if not (value > 0.0):  # also rejects NaN
                raise ConfigError(f"AxisGains.{name} must be > 0, got {value!r}")
        for name in ("tv", "t1", "kffa", "kffv"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"AxisGains.{name} must be a finite number >= 0, got {value!r}")
        if not (self.force_limit > 0.0):
            raise ConfigError(f"AxisGains.force_limit must be > 0, got {self.force_limit!r}")

    @property
    def ki(self) -> float:
        """Integral gain Kp / Tn, N/(m s) or Nm/(rad s)."""
        return self.kp / self.tn

    @property
    def kd(self) -> float:
        """Derivative gain Kp Tv, N s/m or Nm s/rad."""
        return self.kp * self.tv


PARAMETER_SETS: dict[int, AxisGains] = {
    0: AxisGains(kp=35.0, tn=0.03, tv=0.015, t1=0.001),
    1: AxisGains(kp=25.0, tn=0.12, tv=0.04, t1=0.015),
    2: AxisGains(kp=22.0, tn=0.12, tv=0.06, t1=0.01),
}
"""Mover alpha/beta parameter sets (paper Sec. VII-C; Kp read as Nm/rad): 0 XPlanar default, 1 MagBot without
payload, 2 MagBot with payload."""


def parameter_set(index: int) -> AxisGains:
    """The alpha/beta gains of parameter set ``index`` (0, 1 or 2)."""
    if isinstance(index, bool) or not isinstance(index, int) or index not in PARAMETER_SETS:
        raise ConfigError(
            f"unknown control parameter set {index!r}; choose one of {sorted(PARAMETER_SETS)} "
            "(0 XPlanar default, 1 MagBot without payload, 2 MagBot with payload)"
        )
    return PARAMETER_SETS[index]


def box_inertia(mass: float, a: float, b: float) -> float:
    """Moment of inertia of a solid box about a central axis normal to its sides ``a`` and ``b``, kg m^2."""
    return mass * (a * a + b * b) / 12.0


def mover_tilt_inertia(mover: MoverSpec) -> float:
    """Bare mover inertia about its x axis (its tilt axis), kg m^2 (solid box of MoverSpec's size and mass)."""
    return box_inertia(mover.mass, mover.size_y, mover.height)


def mover_yaw_inertia(mover: MoverSpec) -> float:
    """Bare mover inertia about its vertical axis, kg m^2 (solid box)."""
    return box_inertia(mover.mass, mover.size_x, mover.size_y)


@dataclass(frozen=True, slots=True)
class DesignIntent:
    """Closed-loop intent of an axis: natural frequency, damping ratio and integral-to-derivative time ratio."""

    omega: float
    """Natural frequency of the PD loop on the design inertia, rad/s."""
    zeta: float
    """Damping ratio of the PD loop on the design inertia."""
    tn_over_tv: float
    """Integral reset time as a multiple of the derivative time."""

    @property
    def frequency_hz(self) -> float:
        """Natural frequency in Hz."""
        return self.omega / (2.0 * math.pi)


def default_intent(mover: MoverSpec) -> DesignIntent:
    """Closed-loop behaviour of the published default tilt axis (set 0) on a bare mover: about 19 Hz, zeta 0.9."""
    base = PARAMETER_SETS[0]
    inertia = mover_tilt_inertia(mover)
    omega = math.sqrt(base.kp / inertia)
    zeta = base.kp * base.tv / (2.0 * math.sqrt(base.kp * inertia))
    return DesignIntent(omega=omega, zeta=zeta, tn_over_tv=base.tn / base.tv)


def design_axis(inertia: float, intent: DesignIntent, force_limit: float) -> AxisGains:
    """PID gains that give ``intent`` on a rigid ``inertia``: Kp = I w^2, Tv = 2 zeta / w, Tn = ratio Tv.

    No derivative filter (T1 = 0): these axes carry no published T1, and the default set's 1 ms lies at the
    sample period, where it is part of the discretisation rather than of the loop design.
    """
    if not (inertia > 0.0 and math.isfinite(inertia)):
        raise ConfigError(f"design inertia must be a positive finite number, got {inertia!r}")
    tv = 2.0 * intent.zeta / intent.omega
    return AxisGains(
        kp=inertia * intent.omega**2,
        tn=intent.tn_over_tv * tv,
        tv=tv,
        t1=0.0,
        kffa=inertia,
        force_limit=force_limit,
    )


DRIVER_DEFAULT_ACCELERATION = 20.0
"""XPlanar driver default x-y acceleration, m/s^2 (XPlanar; docs/conventions.md)."""


def force_limits(plant: Plant) -> dict[str, float]:
    """Output limits per axis, N and Nm.

    - z: lift capacity at the plant's flight height, (m_mover + payload_capacity) g (XPlanar payload curve).
    - x, y: full load (m_mover + payload_max) at the driver's default acceleration of 20 m/s^2 (assumed).
    - rotations: full load held at the footprint edge, (m_mover + payload_max) g size_x / 2 (assumed).
    """
    mover = plant.mover
    full_load = mover.mass + mover.payload_max
    lift = (mover.mass + mover.payload_capacity(plant.platform.flight_height)) * STANDARD_GRAVITY
    planar = full_load * DRIVER_DEFAULT_ACCELERATION
    torque = full_load * STANDARD_GRAVITY * 0.5 * mover.size_x
    return {"x": planar, "y": planar, "z": lift, "alpha": torque, "beta": torque, "gamma": torque}


@dataclass(frozen=True, slots=True)
class MoverGains:
    """The six axis controllers of one mover, in the order of :data:`AXES`."""

    x: AxisGains
    y: AxisGains
    z: AxisGains
    alpha: AxisGains
    beta: AxisGains
    gamma: AxisGains

    def axis(self, name: str) -> AxisGains:
        """Gains of axis ``name`` (one of :data:`AXES`)."""
        if name not in AXES:
            raise ConfigError(f"unknown mover axis {name!r}; choose one of {AXES}")
        gains: AxisGains = getattr(self, name)
        return gains

    def as_tuple(self) -> tuple[AxisGains, ...]:
        """All six axes in :data:`AXES` order."""
        return (self.x, self.y, self.z, self.alpha, self.beta, self.gamma)


def mover_gains(
    plant: Plant,
    param_set: int,
    carried_mass: float,
    carried_yaw_inertia: float,
) -> MoverGains:
    """Controller of one mover carrying ``carried_mass`` kg (mover included) and ``carried_yaw_inertia`` kg m^2.

    x, y, z and gamma are designed with :func:`default_intent` on the carried mass / yaw inertia; alpha and beta
    take parameter set ``param_set`` with Kffa set to the bare mover's tilt inertia (their setpoints stay 0).
    """
    intent = default_intent(plant.mover)
    limits = force_limits(plant)
    tilt = parameter_set(param_set)
    tilt_inertia = mover_tilt_inertia(plant.mover)
    return MoverGains(
        x=design_axis(carried_mass, intent, limits["x"]),
        y=design_axis(carried_mass, intent, limits["y"]),
        z=design_axis(carried_mass, intent, limits["z"]),
        alpha=replace(tilt, kffa=tilt_inertia, force_limit=limits["alpha"]),
        beta=replace(tilt, kffa=tilt_inertia, force_limit=limits["beta"]),
        gamma=design_axis(carried_yaw_inertia, intent, limits["gamma"]),
    )


def drive_own_inertia(plant: Plant = LAB_PLANT) -> FloatArray:
    """(6,) a bare mover's own inertia per axis (x, y, z kg; alpha, beta, gamma kg m^2): what a drive's Kffa
    feeds forward for the mover itself, so that Kffa minus this is the share of the load it already covers."""
    mover = plant.mover
    tilt = mover_tilt_inertia(mover)
    return np.array([mover.mass, mover.mass, mover.mass, tilt, tilt, mover_yaw_inertia(mover)])
