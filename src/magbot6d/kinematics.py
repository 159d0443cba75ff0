"""Inverse and forward kinematics of the 6D-Platform MagBot, and their Jacobian.

Conventions (SI): a platform pose is (x, y, z, alpha, beta, gamma) in m and rad, z is the height of the platform
centre's top surface above the tiles, angles as in :mod:`magbot6d.rotations`. A mover pose is (x, y, gamma) of
the mover centre; the movers fly at ``geometry.flight_height`` with zero alpha/beta. Mover 1 drives alpha.

Inverse kinematics, paper Eq. 1-7 with the gear ratios as fitted (platform rad per mover rad, docs/conventions.md):

    d_m      = 2 (x_b + x_t + sqrt(k^2 - (z - z_m - z_b - z_t)^2))
    mover1   = (x - d_m/2 cos gamma, y - d_m/2 sin gamma, gamma - alpha / s_a)
    mover2   = (x + d_m/2 cos gamma, y + d_m/2 sin gamma, gamma - beta / s_b)

Forward kinematics is its closed-form inverse on the upper branch of the trapezoid. Two paths give identical
numbers: scalar functions on plain floats for control loops, and ``*_batch`` functions on (N, 6) arrays.
Both only check the mechanism's own limits (z, tilts, gamma, mover distance; the checks and the input
validation live in :mod:`magbot6d.limits`); the plant's limits (tiles, rotation spots, clearance) live in
:mod:`magbot6d.workspace`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import OutOfWorkspace
from magbot6d.geometry import PlatformGeometry
from magbot6d.limits import _TOLERANCE as _TOLERANCE
from magbot6d.limits import _TWO_PI as _TWO_PI
from magbot6d.limits import AXES as AXES
from magbot6d.limits import DEFAULT_GEOMETRY as DEFAULT_GEOMETRY
from magbot6d.limits import MEASUREMENT_TOLERANCE as MEASUREMENT_TOLERANCE
from magbot6d.limits import POSITION_LIMIT as POSITION_LIMIT
from magbot6d.limits import _as_floats as _as_floats
from magbot6d.limits import _as_pose_array as _as_pose_array
from magbot6d.limits import _finite_movers as _finite_movers
from magbot6d.limits import _flight_height as _flight_height
from magbot6d.limits import _limit_error as _limit_error
from magbot6d.limits import _link_rise_error as _link_rise_error
from magbot6d.limits import _wrap as _wrap
from magbot6d.limits import _wrap_array as _wrap_array
from magbot6d.limits import check_platform_limits as check_platform_limits

FloatArray = NDArray[np.float64]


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


class Kinematics:
    """Kinematics of one platform geometry, with its constants unpacked for speed.

    The module-level functions use one instance for the paper's geometry; make your own for another.
    ``tolerance`` is the slack on every limit check, in the limit's SI unit (m or rad): the default only
    absorbs float round-off; for *measured* mover poses, whose noise can step over a bound by micrometres at
    the edge of the workspace, use :data:`MEASUREMENT_TOLERANCE`.
    """

    __slots__ = (
        "_a_hi",
        "_alpha_max",
        "_b_hi",
        "_beta_max",
        "_c",
        "_d_hi",
        "_d_lo",
        "_d_max",
        "_d_min",
        "_g_hi",
        "_gamma_max",
        "_k2",
        "_offset",
        "_s_a",
        "_s_b",
        "_tol",
        "_z_hi",
        "_z_lo",
        "_z_m",
        "_z_max",
        "_z_min",
        "geometry",
    )

    def __init__(self, geometry: PlatformGeometry = DEFAULT_GEOMETRY, *, tolerance: float = _TOLERANCE) -> None:
        if not (math.isfinite(tolerance) and 0.0 <= tolerance <= 1e-3):
            raise OutOfWorkspace("tolerance", f"tolerance must be in [0, 1e-3] (m or rad), got {tolerance!r}")
        self.geometry = geometry
        self._tol = float(tolerance)
        self._k2 = geometry.link_length**2
        self._offset = geometry.base_offset_x + geometry.top_offset_x
        self._c = geometry.base_height + geometry.top_height
        self._s_a = geometry.gear_ratio_alpha
        self._s_b = geometry.gear_ratio_beta
        self._z_min, self._z_max = geometry.z_min, geometry.z_max
        self._z_m = geometry.flight_height
        self._alpha_max, self._beta_max, self._gamma_max = geometry.alpha_max, geometry.beta_max, geometry.gamma_max
        self._d_min, self._d_max = geometry.mover_distance_min, geometry.mover_distance_max
        # Bounds with the tolerance folded in, so the hot paths compare against one number each.
        tol = self._tol
        self._z_lo, self._z_hi = self._z_min - tol, self._z_max + tol
        self._a_hi, self._b_hi, self._g_hi = self._alpha_max + tol, self._beta_max + tol, self._gamma_max + tol
        self._d_lo, self._d_hi = self._d_min - tol, self._d_max + tol

    # ------------------------------------------------------------------ scalar path
    def inverse(self, pose: Sequence[float], flight_height: float | None = None) -> tuple[MoverPose, MoverPose]:
        """Mover poses for a platform pose; raises :class:`OutOfWorkspace` outside the mechanism's limits."""
        x, y, z, alpha, beta, gamma = self._checked_pose(pose)
        z_m = self._z_m if flight_height is None else _flight_height(flight_height)
        rise = z - z_m - self._c
        run_sq = self._k2 - rise * rise
        if not run_sq >= 0.0:
            raise _link_rise_error(z, z_m, rise)
        half = self._offset + math.sqrt(run_sq)
        if flight_height is not None and not self._d_lo <= 2.0 * half <= self._d_hi:
            raise _limit_error(
                "mover distance",
                2.0 * half,
                self._d_min,
                self._d_max,
                "m",
                f"at flight height {z_m * 1e3:.2f} mm this z needs a mover distance outside the mechanism's "
                f"{self._d_min * 1e3:.1f}-{self._d_max * 1e3:.1f} mm; change z",
            )
        c, s = math.cos(gamma), math.sin(gamma)
        return (
            MoverPose(x - half * c, y - half * s, gamma - alpha / self._s_a),
            MoverPose(x + half * c, y + half * s, gamma - beta / self._s_b),
        )

    def _checked_pose(self, pose: Sequence[float]) -> tuple[float, ...]:
        """The six values of ``pose``; raises :class:`OutOfWorkspace` outside the mechanism's limits."""
        try:
            x, y, z, alpha, beta, gamma = pose
            # Comparisons with NaN are False, so these chained checks also reject NaN and inf.
            in_limits = (
                self._z_lo <= z <= self._z_hi
                and -self._a_hi <= alpha <= self._a_hi
                and -self._b_hi <= beta <= self._b_hi
                and -self._g_hi <= gamma <= self._g_hi
                and -POSITION_LIMIT <= x <= POSITION_LIMIT
                and -POSITION_LIMIT <= y <= POSITION_LIMIT
            )
        except (TypeError, ValueError):
            in_limits = False
        if in_limits:
            return x, y, z, alpha, beta, gamma
        values = _as_floats(pose)
        check_platform_limits(values, self.geometry, self._tol)
        return values

    def forward(
        self, mover1: Sequence[float], mover2: Sequence[float], flight_height: float | None = None
    ) -> PlatformPose:
        """Platform pose for two mover poses (x, y, gamma); raises outside the mechanism's limits.

        The platform's gamma is recovered including whole turns: it is the direction from mover 1 to mover 2,
        unwrapped next to mover 1's yaw (the two differ by at most alpha_max / s_a < 180 deg).
        """
        try:
            x1, y1, g1 = mover1
            x2, y2, g2 = mover2
            # Chained comparisons are False for NaN and inf (and raise TypeError for non-numbers).
            finite = (
                -POSITION_LIMIT <= x1 <= POSITION_LIMIT
                and -POSITION_LIMIT <= y1 <= POSITION_LIMIT
                and -math.inf < g1 < math.inf
                and -POSITION_LIMIT <= x2 <= POSITION_LIMIT
                and -POSITION_LIMIT <= y2 <= POSITION_LIMIT
                and -math.inf < g2 < math.inf
            )
        except (TypeError, ValueError):
            finite = False
        if not finite:
            x1, y1, g1, x2, y2, g2 = _finite_movers(mover1, mover2)
        z_m = self._z_m if flight_height is None else _flight_height(flight_height)
        dx, dy = x2 - x1, y2 - y1
        distance = math.sqrt(dx * dx + dy * dy)  # the batched path's arithmetic, for identical numbers
        if not self._d_lo <= distance <= self._d_hi:
            raise _limit_error(
                "mover distance",
                distance,
                self._d_min,
                self._d_max,
                "m",
                f"keep the movers {self._d_min * 1e3:.1f}-{self._d_max * 1e3:.1f} mm apart",
            )
        run = 0.5 * distance - self._offset
        z = z_m + self._c + math.sqrt(max(self._k2 - run * run, 0.0))
        heading = math.atan2(dy, dx)
        gamma = heading + _TWO_PI * round((g1 - heading) / _TWO_PI)
        # Mover 1's offset is bounded by alpha_max / s_a < pi; choose the turn that makes it smallest.
        a1 = gamma - g1
        a2 = gamma - g2
        alpha = self._s_a * (a1 - _TWO_PI * math.floor((a1 + math.pi) / _TWO_PI))
        beta = self._s_b * (a2 - _TWO_PI * math.floor((a2 + math.pi) / _TWO_PI))
        pose = PlatformPose(0.5 * (x1 + x2), 0.5 * (y1 + y2), z, alpha, beta, gamma)
        if not (
            self._z_lo <= z <= self._z_hi
            and -self._a_hi <= alpha <= self._a_hi
            and -self._b_hi <= beta <= self._b_hi
            and -self._g_hi <= gamma <= self._g_hi
        ):
            check_platform_limits(pose, self.geometry, self._tol)
        return pose

    # ------------------------------------------------------------------ batched path
    def inverse_batch(self, poses: ArrayLike, flight_height: float | None = None) -> FloatArray:
        """(N, 6) platform poses -> (N, 2, 3) mover poses (x, y, gamma); the input is never modified.

        Agrees with the scalar path to a few ulp: the sine and cosine of gamma come from one ``tan(gamma / 2)``
        (half-angle substitution, vectorised by numpy), and the work runs in cache-sized blocks with reused
        buffers, which is what makes the batch fast.
        """
        p = _as_pose_array(poses)
        n = p.shape[0]
        z_m = self._z_m if flight_height is None else _flight_height(flight_height)
        zc = z_m + self._c
        out = np.empty((n, 2, 3))
        size = min(n, _BLOCK)
        buf_t, buf_t2, buf_w, buf_h = (np.empty(size) for _ in range(4))
        buf_cols = np.empty((6, size))
        for start in range(0, n, _BLOCK):
            stop = min(start + _BLOCK, n)
            k = stop - start
            cols = buf_cols[:, :k]
            np.copyto(cols, p[start:stop].T)  # contiguous rows x, y, z, alpha, beta, gamma
            if not self._rows_in_limits(cols):
                self._check_batch(p[:stop])
            x, y, z, alpha, beta, gamma = cols
            t, t2, w, half = buf_t[:k], buf_t2[:k], buf_w[:k], buf_h[:k]
            np.subtract(z, zc, out=half)
            np.multiply(half, half, out=half)
            np.subtract(self._k2, half, out=half)
            if not half.min() >= 0.0:
                index = start + int(np.argmax(~(half >= 0.0)))
                raise OutOfWorkspace("link rise", f"pose {index}: the link is too short for z at this flight height")
            np.sqrt(half, out=half)
            half += self._offset
            if flight_height is not None:
                np.multiply(half, 2.0, out=w)
                self._check_distance_batch(w, start)
            # cos g = (1 - t^2) / (1 + t^2), sin g = 2 t / (1 + t^2) with t = tan(g / 2).
            np.multiply(gamma, 0.5, out=t)
            np.tan(t, out=t)
            np.multiply(t, t, out=t2)
            np.add(t2, 1.0, out=w)
            np.divide(half, w, out=w)
            np.subtract(1.0, t2, out=t2)
            t2 *= w  # half * cos(gamma)
            t *= w
            t += t  # half * sin(gamma)
            ob = out[start:stop]
            np.subtract(x, t2, out=ob[:, 0, 0])
            np.subtract(y, t, out=ob[:, 0, 1])
            np.add(x, t2, out=ob[:, 1, 0])
            np.add(y, t, out=ob[:, 1, 1])
            np.divide(alpha, self._s_a, out=w)
            np.subtract(gamma, w, out=ob[:, 0, 2])
            np.divide(beta, self._s_b, out=w)
            np.subtract(gamma, w, out=ob[:, 1, 2])
        return out

    def forward_batch(self, movers: ArrayLike, flight_height: float | None = None, *, check: bool = True) -> FloatArray:
        """(N, 2, 3) mover poses -> (N, 6) platform poses; inverse of :meth:`inverse_batch`, input unchanged.

        ``check=False`` skips the limit checks (mover distance, platform limits) for a caller that masks them
        itself, as the plan guard does to name the first offending row; the result is then only meaningful
        where the mover distance lies in the mechanism's range.
        """
        try:
            m = np.asarray(movers, dtype=float)
        except (TypeError, ValueError) as exc:
            raise OutOfWorkspace("mover poses", f"mover poses must be numbers: {exc}") from None
        if m.ndim != 3 or m.shape[1:] != (2, 3):
            raise OutOfWorkspace("mover poses", f"mover poses must have shape (N, 2, 3), got {m.shape}")
        n = m.shape[0]
        z_m = self._z_m if flight_height is None else _flight_height(flight_height)
        zc = z_m + self._c
        flat = m.reshape(n, 6)
        out = np.empty((n, 6))
        size = min(n, _BLOCK)
        buf_dx, buf_dy, buf_d = (np.empty(size) for _ in range(3))
        buf_in, buf_out = np.empty((6, size)), np.empty((6, size))
        for start in range(0, n, _BLOCK):
            stop = min(start + _BLOCK, n)
            k = stop - start
            cols = buf_in[:, :k]
            np.copyto(cols, flat[start:stop].T)  # contiguous rows x1, y1, g1, x2, y2, g2
            if not np.isfinite(cols).all():
                index = start + int(np.argmax(~np.isfinite(cols).all(axis=0)))
                raise OutOfWorkspace("mover pose", f"mover pose {index} holds NaN or inf; give finite numbers")
            x1, y1, g1, x2, y2, g2 = cols
            res = buf_out[:, :k]
            dx, dy, d, gamma = buf_dx[:k], buf_dy[:k], buf_d[:k], res[5]
            np.subtract(x2, x1, out=dx)
            np.subtract(y2, y1, out=dy)
            np.multiply(dx, dx, out=d)
            np.multiply(dy, dy, out=gamma)
            d += gamma
            np.sqrt(d, out=d)
            if check:
                self._check_distance_batch(d, start)
            np.add(x1, x2, out=res[0])
            res[0] *= 0.5
            np.add(y1, y2, out=res[1])
            res[1] *= 0.5
            d *= 0.5
            d -= self._offset
            np.multiply(d, d, out=d)
            np.subtract(self._k2, d, out=d)
            np.maximum(d, 0.0, out=d)
            np.sqrt(d, out=d)
            np.add(d, zc, out=res[2])
            np.arctan2(dy, dx, out=gamma)
            np.subtract(g1, gamma, out=dx)
            dx /= _TWO_PI
            np.round(dx, out=dx)
            dx *= _TWO_PI
            gamma += dx
            for row, g_mover, ratio in ((3, g1, self._s_a), (4, g2, self._s_b)):
                np.subtract(gamma, g_mover, out=dx)
                np.add(dx, math.pi, out=dy)
                dy /= _TWO_PI
                np.floor(dy, out=dy)
                dy *= _TWO_PI
                dx -= dy
                np.multiply(dx, ratio, out=res[row])
            if check and not self._rows_in_limits(res):
                self._check_batch(np.concatenate([out[:start], res.T]))
            np.copyto(out[start:stop], res.T)
        return out

    def _rows_in_limits(self, cols: FloatArray) -> bool:
        """Whether every pose of a (6, N) column block passes the mechanism's limits (NaN and inf fail)."""
        if cols.shape[1] == 0:
            return True
        x, y, z, alpha, beta, gamma = cols
        # min/max propagate NaN, so every comparison below is False for NaN; x, y need only be finite.
        return bool(
            -math.inf < x.min()
            and x.max() < math.inf
            and -math.inf < y.min()
            and y.max() < math.inf
            and self._z_lo <= z.min()
            and z.max() <= self._z_hi
            and -self._a_hi <= alpha.min()
            and alpha.max() <= self._a_hi
            and -self._b_hi <= beta.min()
            and beta.max() <= self._b_hi
            and -self._g_hi <= gamma.min()
            and gamma.max() <= self._g_hi
        )

    def _check_distance_batch(self, distance: FloatArray, offset: int = 0) -> None:
        if self._d_lo <= distance.min() and distance.max() <= self._d_hi:
            return
        bad = ~((distance >= self._d_lo) & (distance <= self._d_hi))
        local = int(np.argmax(bad))
        index = offset + local
        raise _limit_error(
            f"mover distance (pose {index})",
            float(distance[local]),
            self._d_min,
            self._d_max,
            "m",
            f"keep the movers {self._d_min * 1e3:.1f}-{self._d_max * 1e3:.1f} mm apart",
        )

    def _check_batch(self, p: FloatArray) -> None:
        ok = (
            np.isfinite(p).all(axis=1)
            & (p[:, 2] >= self._z_lo)
            & (p[:, 2] <= self._z_hi)
            & (np.abs(p[:, 3]) <= self._a_hi)
            & (np.abs(p[:, 4]) <= self._b_hi)
            & (np.abs(p[:, 5]) <= self._g_hi)
        )
        if not ok.all():
            index = int(np.argmin(ok))
            try:
                check_platform_limits(tuple(float(v) for v in p[index]), self.geometry, self._tol)
            except OutOfWorkspace as exc:
                error = OutOfWorkspace(exc.limit, f"pose {index}: {exc}", value=exc.value, bound=exc.bound)
                error.hint = exc.hint
                raise error from None

    # ------------------------------------------------------------------ differential kinematics
    def jacobian(self, pose: Sequence[float], flight_height: float | None = None) -> FloatArray:
        """6 x 6 matrix J with (x1', y1', g1', x2', y2', g2') = J (x', y', z', alpha', beta', gamma')."""
        check_platform_limits(_as_floats(pose), self.geometry, self._tol)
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
        g = p[:, 5]
        rates = self._chain_rule(half, dh, ddh, np.cos(g), np.sin(g), v.T, a.T)
        n = p.shape[0]
        vel = np.empty((n, 2, 3))
        acc = np.empty((n, 2, 3))
        vel_flat, acc_flat = vel.reshape(n, 6), acc.reshape(n, 6)  # views: mover 1 x, y, gamma, then mover 2
        for k in range(6):
            vel_flat[:, k] = rates[k]
            acc_flat[:, k] = rates[6 + k]
        return vel, acc

    def mover_rates(
        self,
        pose: Sequence[float],
        velocity: Sequence[float],
        acceleration: Sequence[float],
        flight_height: float | None = None,
    ) -> tuple[float, ...]:
        """:meth:`mover_rates_batch` for one pose, on plain floats (no numpy), for per-step control loops.

        ``velocity`` and ``acceleration`` are the platform's (6,) time derivatives. Returns 12 floats: the mover
        velocities (v1x, v1y, v1g, v2x, v2y, v2g), then the accelerations in the same order, i.e.
        ``mover_rates_batch`` for one pose, flattened. The same formula as the batch (equal to ~1e-12).
        Raises :class:`OutOfWorkspace` for a pose outside the mechanism's limits.
        """
        _x, _y, z, _alpha, _beta, gamma = self._checked_pose(pose)
        try:
            vx, vy, vz, va, vb, vg = map(float, velocity)
            ax, ay, az, aa, ab, ag = map(float, acceleration)
        except (TypeError, ValueError) as exc:
            raise OutOfWorkspace("platform rates", f"platform velocity/acceleration are 6 numbers: {exc}") from None
        z, gamma = float(z), float(gamma)
        z_m = self._z_m if flight_height is None else _flight_height(flight_height)
        rise = z - z_m - self._c
        run_sq = self._k2 - rise * rise
        if not run_sq > 0.0:
            raise _link_rise_error(z, z_m, rise)
        half, dh, ddh = self._half_terms(rise, math.sqrt(run_sq))
        v, a = (vx, vy, vz, va, vb, vg), (ax, ay, az, aa, ab, ag)
        return self._chain_rule(half, dh, ddh, math.cos(gamma), math.sin(gamma), v, a)

    def _chain_rule(self, half: Any, dh: Any, ddh: Any, c: Any, s: Any, v: Any, a: Any) -> tuple[Any, ...]:
        """The mover rates of both paths (floats or arrays alike): the chain rule of the IK.

        ``half``, ``dh``, ``ddh``: half mover distance and its z derivatives; ``c``, ``s``: cos and sin of gamma;
        ``v``, ``a``: the six platform velocities and accelerations (floats or rows). Returns the 12 mover rates
        (v1x, v1y, v1g, v2x, v2y, v2g, a1x, a1y, a1g, a2x, a2y, a2g).
        """
        vx, vy, vz, va, vb, vg = v
        ax, ay, az, aa, ab, ag = a
        # Radial offset r = half * (cos g, sin g) of mover 2 from the midpoint (mover 1 is at -r).
        rv_x = dh * vz * c - half * s * vg
        rv_y = dh * vz * s + half * c * vg
        radial_acc = ddh * vz**2 + dh * az - half * vg**2
        tangential_acc = 2.0 * dh * vz * vg + half * ag
        ra_x = radial_acc * c - tangential_acc * s
        ra_y = radial_acc * s + tangential_acc * c
        return self._mover_pair(vx, vy, vg, va, vb, rv_x, rv_y) + self._mover_pair(ax, ay, ag, aa, ab, ra_x, ra_y)

    def _mover_pair(self, x: Any, y: Any, g: Any, alpha: Any, beta: Any, r_x: Any, r_y: Any) -> tuple[Any, ...]:
        """Mover 1 and mover 2 (x, y, gamma) rates from the platform's and the radial offset's (same order)."""
        return x - r_x, y - r_y, g - alpha / self._s_a, x + r_x, y + r_y, g - beta / self._s_b

    def _half_distance(self, z: FloatArray | float, flight_height: float | None) -> tuple[Any, Any, Any]:
        """Half mover distance h(z) and its first two derivatives with respect to z (floats or arrays)."""
        z_m = self._z_m if flight_height is None else _flight_height(flight_height)
        rise = np.asarray(z, dtype=float) - z_m - self._c
        half, dhalf, ddhalf = self._half_terms(rise, np.sqrt(self._k2 - rise * rise))
        if np.ndim(z) == 0:
            return float(half), float(dhalf), float(ddhalf)
        return half, dhalf, ddhalf

    def _half_terms(self, rise: Any, run: Any) -> tuple[Any, Any, Any]:
        """h = offset + run and its z derivatives from the link's rise and run (floats or arrays alike)."""
        return self._offset + run, -rise / run, -self._k2 / run**3


_BLOCK = 16384
"""Poses per block in the batched paths: small enough that every temporary stays in cache."""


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
