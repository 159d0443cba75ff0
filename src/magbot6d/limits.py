"""The mechanism's own limits on a platform pose, and the validation of kinematics inputs.

What :mod:`magbot6d.kinematics` checks before and after it computes: the tolerances on the bounds, the limits
of z, the tilts and gamma (:func:`check_platform_limits`), the errors it raises for them, and the coercion of
poses, mover poses and flight heights to finite floats (NaN and inf raise :class:`OutOfWorkspace`). Units are
SI (m, rad); messages are in mm and degrees. The plant's limits (tiles, rotation spots, clearance) live in
:mod:`magbot6d.workspace`. This module does not import the kinematics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import OutOfWorkspace
from magbot6d.geometry import PlatformGeometry

__all__ = ["AXES", "DEFAULT_GEOMETRY", "MEASUREMENT_TOLERANCE", "POSITION_LIMIT", "check_platform_limits"]

FloatArray = NDArray[np.float64]

_TOLERANCE = 1e-12
"""Slack on limit checks so that a pose exactly on a bound, after float round-off, is accepted."""

POSITION_LIMIT = 100.0
"""Largest |x| and |y| of a platform or mover position, m: no tile layout is that large (the plant loader allows
at most 100 x 100 tiles), and far beyond it double precision loses the millimetres (at 1e14 m one ulp is 16 mm,
so a mover distance there is meaningless)."""

MEASUREMENT_TOLERANCE = 1e-5
"""Slack for forward kinematics of measured mover poses: 0.01 mm / 0.0006 deg (sensor noise at the bounds)."""

AXES = ("x", "y", "z", "alpha", "beta", "gamma")

DEFAULT_GEOMETRY = PlatformGeometry()


def _limit_error(name: str, value: float, low: float, high: float, unit: str, hint: str) -> OutOfWorkspace:
    scale, suffix = (1e3, "mm") if unit == "m" else (180.0 / math.pi, "deg")
    bound = high if value > high else low
    side = "above the maximum" if value > high else "below the minimum"
    return OutOfWorkspace(
        name,
        f"{name} = {value * scale:.3f} {suffix} is {side} {bound * scale:.3f} {suffix}",
        value=value,
        bound=bound,
        hint=hint,
    )


def check_platform_limits(
    pose: Sequence[float], geometry: PlatformGeometry = DEFAULT_GEOMETRY, tolerance: float = _TOLERANCE
) -> None:
    """Raise :class:`OutOfWorkspace` if ``pose`` breaks a limit of the mechanism itself; NaN/inf raise too.

    ``tolerance`` is the slack on every bound, in the bound's SI unit (m or rad).
    """
    if len(pose) != 6:
        raise OutOfWorkspace("pose", f"a platform pose has 6 values (x, y, z, alpha, beta, gamma), got {len(pose)}")
    for name, value in zip(AXES, pose, strict=True):
        if not math.isfinite(value):
            raise OutOfWorkspace(f"platform {name}", f"platform {name} is {value}; give a finite number")
    x, y, z, alpha, beta, gamma = pose
    for name, value in (("x", x), ("y", y)):
        if abs(value) > POSITION_LIMIT:
            raise _position_error(f"platform {name}", value)
    g = geometry
    if not g.z_min - tolerance <= z <= g.z_max + tolerance:
        raise _limit_error(
            "platform z",
            z,
            g.z_min,
            g.z_max,
            "m",
            f"keep z within {g.z_min * 1e3:.1f}-{g.z_max * 1e3:.1f} mm",
        )
    if abs(alpha) > g.alpha_max + tolerance:
        raise _limit_error("platform alpha", alpha, -g.alpha_max, g.alpha_max, "rad", "reduce the tilt about x")
    if abs(beta) > g.beta_max + tolerance:
        raise _limit_error("platform beta", beta, -g.beta_max, g.beta_max, "rad", "reduce the tilt about y")
    if abs(gamma) > g.gamma_max + tolerance:
        raise _limit_error("platform gamma", gamma, -g.gamma_max, g.gamma_max, "rad", "unwind gamma towards 0")


def _position_error(name: str, value: float) -> OutOfWorkspace:
    return OutOfWorkspace(
        name,
        f"{name} = {value * 1e3:.6g} mm is beyond +-{POSITION_LIMIT * 1e3:.0f} mm, larger than any tile layout",
        value=value,
        bound=math.copysign(POSITION_LIMIT, value),
        hint=f"give {name.split()[-1]} within +-{POSITION_LIMIT * 1e3:.0f} mm",
    )


_TWO_PI = 2.0 * math.pi


def _wrap(angle: float) -> float:
    """``angle`` wrapped into [-pi, pi); exact (no round-off) when it is already inside."""
    return angle - _TWO_PI * math.floor((angle + math.pi) / _TWO_PI)


def _wrap_array(angle: FloatArray) -> FloatArray:
    """Array version of :func:`_wrap`, the same arithmetic."""
    a = np.asarray(angle, dtype=float)
    return np.asarray(a - _TWO_PI * np.floor((a + np.pi) / _TWO_PI), dtype=float)


def _link_rise_error(z: float, z_m: float, rise: float) -> OutOfWorkspace:
    return OutOfWorkspace(
        "link rise",
        f"z = {z * 1e3:.3f} mm at flight height {z_m * 1e3:.3f} mm needs a link rise of "
        f"{rise * 1e3:.2f} mm, longer than the link",
        value=rise,
        hint="lower z or raise the movers",
    )


def _flight_height(value: float) -> float:
    try:
        z_m = float(value)
    except (TypeError, ValueError):
        z_m = math.nan
    if not math.isfinite(z_m):
        raise OutOfWorkspace("flight height", f"flight height is {value!r}; give a finite number of metres")
    if z_m < 0.0:
        raise OutOfWorkspace(
            "flight height",
            f"flight height = {z_m * 1e3:.3f} mm is below the tiles; a mover flies at 0 mm or above",
            value=z_m,
            bound=0.0,
            hint="give a flight height >= 0 mm (XPlanar movers: 1-5 mm)",
        )
    return z_m


def _finite_movers(mover1: Sequence[float], mover2: Sequence[float]) -> tuple[float, ...]:
    """The six mover values as floats; raises naming the first that is not a finite number."""
    try:
        x1, y1, g1 = (float(v) for v in mover1)
        x2, y2, g2 = (float(v) for v in mover2)
    except (TypeError, ValueError) as exc:
        raise OutOfWorkspace("mover pose", f"mover poses are (x, y, gamma) triples of numbers: {exc}") from None
    values = (x1, y1, g1, x2, y2, g2)
    names = ("mover1 x", "mover1 y", "mover1 gamma", "mover2 x", "mover2 y", "mover2 gamma")
    for name, value in zip(names, values, strict=True):
        if not math.isfinite(value):
            raise OutOfWorkspace(name, f"{name} is {value}; give a finite number")
        if not name.endswith("gamma") and abs(value) > POSITION_LIMIT:
            raise _position_error(name, value)
    return values


def _as_floats(pose: Sequence[float]) -> tuple[float, ...]:
    try:
        return tuple(float(v) for v in pose)
    except (TypeError, ValueError) as exc:
        raise OutOfWorkspace("pose", f"a platform pose is 6 numbers (x, y, z, alpha, beta, gamma): {exc}") from None


def _as_pose_array(poses: ArrayLike) -> FloatArray:
    try:
        p = np.asarray(poses, dtype=float)
    except (TypeError, ValueError) as exc:
        raise OutOfWorkspace("poses", f"poses must be numbers: {exc}") from None
    if p.ndim != 2 or p.shape[1] != 6:
        raise OutOfWorkspace("poses", f"poses must have shape (N, 6) (x, y, z, alpha, beta, gamma), got {p.shape}")
    return p
