"""The modelled XPlanar mover controller: parameter sets, gains derived from intent, a reference PIDT1."""

from magbot6d.control.gains import (
    AXES,
    PARAMETER_SETS,
    STANDARD_GRAVITY,
    AxisGains,
    DesignIntent,
    MoverGains,
    default_intent,
    design_axis,
    force_limits,
    mover_gains,
    mover_tilt_inertia,
    mover_yaw_inertia,
    parameter_set,
)
from magbot6d.control.pid import PidT1

__all__ = [
    "AXES",
    "PARAMETER_SETS",
    "STANDARD_GRAVITY",
    "AxisGains",
    "DesignIntent",
    "MoverGains",
    "PidT1",
    "default_intent",
    "design_axis",
    "force_limits",
    "mover_gains",
    "mover_tilt_inertia",
    "mover_yaw_inertia",
    "parameter_set",
]
