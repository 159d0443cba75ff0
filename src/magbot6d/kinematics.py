"""Inverse and forward kinematics of the 6D-Platform MagBot, and their Jacobian.

Conventions (SI): a platform pose is (x, y, z, alpha, beta, gamma) in m and rad, z is the height of the platform
centre's top surface above the tiles, angles as in :mod:`magbot6d.rotations`. A mover pose is (x, y, gamma) of
the mover centre; the movers fly at ``geometry.flight_height`` with zero alpha/beta. Mover 1 drives alpha.

Inverse kinematics, paper Eq. 1-7 with the gear ratios as fitted (platform rad per mover rad, SPEC.md section 2):

    d_m      = 2 (x_b + x_t + sqrt(k^2 - (z - z_m - z_b - z_t)^2))
    mover1   = (x - d_m/2 cos gamma, y - d_m/2 sin gamma, gamma - alpha / s_a)
    mover2   = (x + d_m/2 cos gamma, y + d_m/2 sin gamma, gamma - beta / s_b)

Forward kinematics is its closed-form inverse on the upper branch of the trapezoid. Two paths give identical
numbers: scalar functions on plain floats for control loops, and ``*_batch`` functions on (N, 6) arrays.
Both only check the mechanism's own limits (z, tilts, gamma, mover distance); the plant's limits (tiles,
rotation spots, clearance) live in :mod:`magbot6d.workspace`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import OutOfWorkspace
from magbot6d.geometry import PlatformGeometry

FloatArray = NDArray[np.float64]

_TOLERANCE = 1e-12
"""Slack on limit checks so that a pose exactly on a bound, after float round-off, is accepted."""

AXES = ("x", "y", "z", "alpha", "beta", "gamma")


class PlatformPose(NamedTuple):
    """Platform pose: position in m, Euler angles (about x, y, z) in rad."""

    x: float
    y: float
    z: float
    alpha: float
    beta: float
    gamma: float


class MoverPose(NamedTuple):
    """Planar mover pose: centre position in m and yaw in rad."""

    x: float
    y: float
    gamma: float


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


def check_platform_limits(pose: Sequence[float], geometry: PlatformGeometry = DEFAULT_GEOMETRY) -> None:
    """Raise :class:`OutOfWorkspace` if ``pose`` breaks a limit of the mechanism itself; NaN/inf raise too."""
    if len(pose) != 6:
        raise OutOfWorkspace(
            "pose", f"a platform pose has 6 values (x, y, z, alpha, beta, gamma), got {len(pose)}"
        )
    for name, value in zip(AXES, pose, strict=True):
        if not math.isfinite(value):
            raise OutOfWorkspace(f"platform {name}", f"platform {name} is {value}; give a finite number")
    _x, _y, z, alpha, beta, gamma = pose
    g = geometry
    if not g.z_min - _TOLERANCE <= z <= g.z_max + _TOLERANCE:
        raise _limit_error(
            "platform z", z, g.z_min, g.z_max, "m",
            f"keep z within {g.z_min * 1e3:.1f}-{g.z_max * 1e3:.1f} mm",
        )
    if abs(alpha) > g.alpha_max + _TOLERANCE:
        raise _limit_error(
            "platform alpha", alpha, -g.alpha_max, g.alpha_max, "rad", "reduce the tilt about x"
        )
    if abs(beta) > g.beta_max + _TOLERANCE:
        raise _limit_error("platform beta", beta, -g.beta_max, g.beta_max, "rad", "reduce the tilt about y")
    if abs(gamma) > g.gamma_max + _TOLERANCE:
        raise _limit_error(
            "platform gamma", gamma, -g.gamma_max, g.gamma_max, "rad", "unwind gamma towards 0"
        )


class Kinematics:
    """Kinematics of one platform geometry, with its constants unpacked for speed.

    The module-level functions use one instance for the paper's geometry; make your own for another.
    """

    __slots__ = (
        "_alpha_max", "_beta_max", "_c", "_d_max", "_d_min", "_gamma_max", "_k2", "_offset", "_s_a", "_s_b",
        "_z_max", "_z_min", "geometry",
    )

    def __init__(self, geometry: PlatformGeometry = DEFAULT_GEOMETRY) -> None:
        self.geometry = geometry
        self._k2 = geometry.link_length**2
        self._offset = geometry.base_offset_x + geometry.top_offset_x
        self._c = geometry.base_height + geometry.top_height
        self._s_a = geometry.gear_ratio_alpha
        self._s_b = geometry.gear_ratio_beta
        self._z_min, self._z_max = geometry.z_min, geometry.z_max
        self._alpha_max, self._beta_max, self._gamma_max = geometry.alpha_max, geometry.beta_max, geometry.gamma_max
        self._d_min, self._d_max = geometry.mover_distance_min, geometry.mover_distance_max

    # ------------------------------------------------------------------ scalar path
    def inverse(self, pose: Sequence[float], flight_height: float | None = None) -> tuple[MoverPose, MoverPose]:
        """Mover poses for a platform pose; raises :class:`OutOfWorkspace` outside the mechanism's limits."""
        try:
            x, y, z, alpha, beta, gamma = pose
            # Comparisons with NaN are False, so these chained checks also reject NaN and inf.
            in_limits = (
                self._z_min - _TOLERANCE <= z <= self._z_max + _TOLERANCE
                and -self._alpha_max - _TOLERANCE <= alpha <= self._alpha_max + _TOLERANCE
                and -self._beta_max - _TOLERANCE <= beta <= self._beta_max + _TOLERANCE
                and -self._gamma_max - _TOLERANCE <= gamma <= self._gamma_max + _TOLERANCE
                and -math.inf < x < math.inf
                and -math.inf < y < math.inf
            )
        except (TypeError, ValueError):
            in_limits = False
        if not in_limits:
            check_platform_limits(_as_floats(pose), self.geometry)
        z_m = self.geometry.flight_height if flight_height is None else flight_height
        rise = z - z_m - self._c
        run_sq = self._k2 - rise * rise
        if run_sq < 0.0:
            raise OutOfWorkspace(
                "link rise", f"z = {z * 1e3:.3f} mm at flight height {z_m * 1e3:.3f} mm needs a link rise of "
                f"{rise * 1e3:.2f} mm, longer than the link", value=rise, hint="lower z or raise the movers",
            )
        half = self._offset + math.sqrt(run_sq)
        c, s = math.cos(gamma), math.sin(gamma)
        return (
            MoverPose(x - half * c, y - half * s, gamma - alpha / self._s_a),
            MoverPose(x + half * c, y + half * s, gamma - beta / self._s_b),
        )

    def forward(
        self, mover1: Sequence[float], mover2: Sequence[float], flight_height: float | None = None
    ) -> PlatformPose:
        """Platform pose for two mover poses (x, y, gamma); raises outside the mechanism's limits.

        The platform's gamma is recovered including whole turns: it is the direction from mover 1 to mover 2,
        unwrapped next to mover 1's yaw (the two differ by at most alpha_max / s_a < 180 deg).
        """
        try:
            x1, y1, g1 = (float(v) for v in mover1)
            x2, y2, g2 = (float(v) for v in mover2)
        except (TypeError, ValueError) as exc:
            raise OutOfWorkspace("mover pose", f"mover poses are (x, y, gamma) triples of numbers: {exc}") from None
        for name, value in (("mover1 x", x1), ("mover1 y", y1), ("mover1 gamma", g1),
                            ("mover2 x", x2), ("mover2 y", y2), ("mover2 gamma", g2)):
            if not math.isfinite(value):
                raise OutOfWorkspace(name, f"{name} is {value}; give a finite number")
        z_m = self.geometry.flight_height if flight_height is None else flight_height
        if not math.isfinite(z_m):
            raise OutOfWorkspace("flight height", f"flight height is {z_m}; give a finite number")
        dx, dy = x2 - x1, y2 - y1
        distance = math.hypot(dx, dy)
        if not self._d_min - _TOLERANCE <= distance <= self._d_max + _TOLERANCE:
            raise _limit_error(
                "mover distance", distance, self._d_min, self._d_max, "m",
                f"keep the movers {self._d_min * 1e3:.1f}-{self._d_max * 1e3:.1f} mm apart",
            )
        run = 0.5 * distance - self._offset
        z = z_m + self._c + math.sqrt(max(self._k2 - run * run, 0.0))
        heading = math.atan2(dy, dx)
        gamma = heading + 2.0 * math.pi * round((g1 - heading) / (2.0 * math.pi))
        # Mover 1's offset is bounded by alpha_max / s_a < pi; choose the turn that makes it smallest.
        alpha = self._s_a * _wrap(gamma - g1)
        beta = self._s_b * _wrap(gamma - g2)
        pose = PlatformPose(0.5 * (x1 + x2), 0.5 * (y1 + y2), z, alpha, beta, gamma)
        check_platform_limits(pose, self.geometry)
        return pose

    # ------------------------------------------------------------------ batched path
    def inverse_batch(self, poses: ArrayLike, flight_height: float | None = None) -> FloatArray:
        """(N, 6) platform poses -> (N, 2, 3) mover poses (x, y, gamma); the input is never modified."""
        p = _as_pose_array(poses)
        self._check_batch(p)
        z_m = self.geometry.flight_height if flight_height is None else flight_height
        x, y, z, alpha, beta, gamma = p.T
        rise = z - (z_m + self._c)
        run_sq = self._k2 - rise * rise
        if np.any(run_sq < 0.0):
            index = int(np.argmax(run_sq < 0.0))
            raise OutOfWorkspace("link rise", f"pose {index}: the link is too short for z at this flight height")
        half = self._offset + np.sqrt(run_sq)
        hc, hs = half * np.cos(gamma), half * np.sin(gamma)
        out = np.empty((p.shape[0], 2, 3))
        out[:, 0, 0] = x - hc
        out[:, 0, 1] = y - hs
        out[:, 0, 2] = gamma - alpha / self._s_a
        out[:, 1, 0] = x + hc
        out[:, 1, 1] = y + hs
        out[:, 1, 2] = gamma - beta / self._s_b
        return out

    def forward_batch(self, movers: ArrayLike, flight_height: float | None = None) -> FloatArray:
        """(N, 2, 3) mover poses -> (N, 6) platform poses; inverse of :meth:`inverse_batch`."""
        m = np.asarray(movers, dtype=float)
        if m.ndim != 3 or m.shape[1:] != (2, 3):
            raise OutOfWorkspace("mover poses", f"mover poses must have shape (N, 2, 3), got {m.shape}")
        if not np.all(np.isfinite(m)):
            index = int(np.argmax(~np.all(np.isfinite(m), axis=(1, 2))))
            raise OutOfWorkspace("mover pose", f"mover pose {index} holds NaN or inf; give finite numbers")
        z_m = self.geometry.flight_height if flight_height is None else flight_height
        x1, y1, g1 = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
        x2, y2, g2 = m[:, 1, 0], m[:, 1, 1], m[:, 1, 2]
        dx, dy = x2 - x1, y2 - y1
        distance = np.hypot(dx, dy)
        bad = (distance < self._d_min - _TOLERANCE) | (distance > self._d_max + _TOLERANCE)
        if np.any(bad):
            index = int(np.argmax(bad))
            raise _limit_error(
                f"mover distance (pose {index})", float(distance[index]), self._d_min, self._d_max, "m",
                f"keep the movers {self._d_min * 1e3:.1f}-{self._d_max * 1e3:.1f} mm apart",
            )
        run = 0.5 * distance - self._offset
        out = np.empty((m.shape[0], 6))
        out[:, 0] = 0.5 * (x1 + x2)
        out[:, 1] = 0.5 * (y1 + y2)
        out[:, 2] = z_m + self._c + np.sqrt(np.maximum(self._k2 - run * run, 0.0))
        heading = np.arctan2(dy, dx)
        gamma = heading + 2.0 * np.pi * np.round((g1 - heading) / (2.0 * np.pi))
        alpha = self._s_a * _wrap_array(gamma - g1)
        out[:, 3] = alpha
        out[:, 4] = self._s_b * _wrap_array(gamma - g2)
        out[:, 5] = gamma
        self._check_batch(out)
        return out

    def _check_batch(self, p: FloatArray) -> None:
        ok = (
            np.isfinite(p).all(axis=1)
            & (p[:, 2] >= self._z_min - _TOLERANCE) & (p[:, 2] <= self._z_max + _TOLERANCE)
            & (np.abs(p[:, 3]) <= self._alpha_max + _TOLERANCE)
            & (np.abs(p[:, 4]) <= self._beta_max + _TOLERANCE)
            & (np.abs(p[:, 5]) <= self._gamma_max + _TOLERANCE)
        )
        if not ok.all():
            index = int(np.argmin(ok))
            try:
                check_platform_limits(tuple(float(v) for v in p[index]), self.geometry)
            except OutOfWorkspace as exc:
                raise OutOfWorkspace(exc.limit, f"pose {index}: {exc}", value=exc.value, bound=exc.bound) from None

    # ------------------------------------------------------------------ differential kinematics
    def jacobian(self, pose: Sequence[float], flight_height: float | None = None) -> FloatArray:
        """6 x 6 matrix J with (x1', y1', g1', x2', y2', g2') = J (x', y', z', alpha', beta', gamma')."""
        check_platform_limits(_as_floats(pose), self.geometry)
        _x, _y, z, _a, _b, gamma = (float(v) for v in pose)
        half, dhalf, _ = self._half_distance(z, flight_height)
        c, s = math.cos(gamma), math.sin(gamma)
        jac = np.zeros((6, 6))
        jac[0, 0] = jac[1, 1] = jac[3, 0] = jac[4, 1] = 1.0
        jac[0, 2], jac[0, 5] = -dhalf * c, half * s
        jac[1, 2], jac[1, 5] = -dhalf * s, -half * c
        jac[2, 3], jac[2, 5] = -1.0 / self._s_a, 1.0
        jac[3, 2], jac[3, 5] = dhalf * c, -half * s
        jac[4, 2], jac[4, 5] = dhalf * s, half * c
        jac[5, 4], jac[5, 5] = -1.0 / self._s_b, 1.0
        return jac

    def mover_rates_batch(
        self, poses: ArrayLike, velocities: ArrayLike, accelerations: ArrayLike, flight_height: float | None = None
    ) -> tuple[FloatArray, FloatArray]:
        """Mover velocities and accelerations, each (N, 2, 3), for platform poses and their time derivatives.

        Exact chain rule (no finite differences), so feed-forward signals carry no numerical lag.
        """
        p = _as_pose_array(poses)
        v = np.asarray(velocities, dtype=float).reshape(p.shape)
        a = np.asarray(accelerations, dtype=float).reshape(p.shape)
        self._check_batch(p)
        half, dh, ddh = self._half_distance(p[:, 2], flight_height)
        g, vz, vg, az, ag = p[:, 5], v[:, 2], v[:, 5], a[:, 2], a[:, 5]
        c, s = np.cos(g), np.sin(g)
        # Radial offset r = half * (cos g, sin g) of mover 2 from the midpoint (mover 1 is at -r).
        rv_x = dh * vz * c - half * s * vg
        rv_y = dh * vz * s + half * c * vg
        radial_acc = ddh * vz**2 + dh * az - half * vg**2
        tangential_acc = 2.0 * dh * vz * vg + half * ag
        ra_x = radial_acc * c - tangential_acc * s
        ra_y = radial_acc * s + tangential_acc * c
        vel = np.empty((p.shape[0], 2, 3))
        acc = np.empty((p.shape[0], 2, 3))
        vel[:, 0, 0], vel[:, 0, 1] = v[:, 0] - rv_x, v[:, 1] - rv_y
        vel[:, 1, 0], vel[:, 1, 1] = v[:, 0] + rv_x, v[:, 1] + rv_y
        vel[:, 0, 2] = vg - v[:, 3] / self._s_a
        vel[:, 1, 2] = vg - v[:, 4] / self._s_b
        acc[:, 0, 0], acc[:, 0, 1] = a[:, 0] - ra_x, a[:, 1] - ra_y
        acc[:, 1, 0], acc[:, 1, 1] = a[:, 0] + ra_x, a[:, 1] + ra_y
        acc[:, 0, 2] = ag - a[:, 3] / self._s_a
        acc[:, 1, 2] = ag - a[:, 4] / self._s_b
        return vel, acc

    def _half_distance(self, z: FloatArray | float, flight_height: float | None):  # type: ignore[no-untyped-def]
        """Half mover distance h(z) and its first two derivatives with respect to z."""
        z_m = self.geometry.flight_height if flight_height is None else flight_height
        rise = np.asarray(z, dtype=float) - z_m - self._c
        run = np.sqrt(self._k2 - rise * rise)
        half = self._offset + run
        dhalf = -rise / run
        ddhalf = -self._k2 / run**3
        if np.ndim(z) == 0:
            return float(half), float(dhalf), float(ddhalf)
        return half, dhalf, ddhalf


def _wrap(angle: float) -> float:
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def _wrap_array(angle: FloatArray) -> FloatArray:
    return np.asarray((angle + np.pi) % (2.0 * np.pi) - np.pi, dtype=float)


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


_DEFAULT = Kinematics()


def inverse_kinematics(
    pose: Sequence[float], geometry: PlatformGeometry | None = None, flight_height: float | None = None
) -> tuple[MoverPose, MoverPose]:
    """Mover 1 and mover 2 poses (x, y, gamma) for a platform pose (x, y, z, alpha, beta, gamma), SI units."""
    kin = _DEFAULT if geometry is None or geometry is DEFAULT_GEOMETRY else Kinematics(geometry)
    return kin.inverse(pose, flight_height)


def forward_kinematics(
    mover1: Sequence[float],
    mover2: Sequence[float],
    geometry: PlatformGeometry | None = None,
    flight_height: float | None = None,
) -> PlatformPose:
    """Platform pose for mover poses (x, y, gamma), SI units; the inverse of :func:`inverse_kinematics`."""
    kin = _DEFAULT if geometry is None or geometry is DEFAULT_GEOMETRY else Kinematics(geometry)
    return kin.forward(mover1, mover2, flight_height)


def inverse_kinematics_batch(
    poses: ArrayLike, geometry: PlatformGeometry | None = None, flight_height: float | None = None
) -> FloatArray:
    """(N, 6) platform poses -> (N, 2, 3) mover poses."""
    kin = _DEFAULT if geometry is None or geometry is DEFAULT_GEOMETRY else Kinematics(geometry)
    return kin.inverse_batch(poses, flight_height)


def forward_kinematics_batch(
    movers: ArrayLike, geometry: PlatformGeometry | None = None, flight_height: float | None = None
) -> FloatArray:
    """(N, 2, 3) mover poses -> (N, 6) platform poses."""
    kin = _DEFAULT if geometry is None or geometry is DEFAULT_GEOMETRY else Kinematics(geometry)
    return kin.forward_batch(movers, flight_height)


def jacobian(
    pose: Sequence[float], geometry: PlatformGeometry | None = None, flight_height: float | None = None
) -> FloatArray:
    """Analytic 6 x 6 Jacobian from platform velocity to the movers' (x, y, gamma) velocities."""
    kin = _DEFAULT if geometry is None or geometry is DEFAULT_GEOMETRY else Kinematics(geometry)
    return kin.jacobian(pose, flight_height)
