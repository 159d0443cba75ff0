"""Limit checks of platform and mover poses on a plant: scalar checks that raise, batched masks and guards.

:func:`check_pose` (platform pose -> mover poses) and :func:`check_mover_poses` (the forward counterpart) apply
the mechanism's limits (:mod:`magbot6d.kinematics`) and, with a plant, the plant's: tile bounds and holes, the
mover-yaw rule (:mod:`magbot6d.footprints`) and clearance between movers. :func:`workspace_mask` and
:func:`check_pose_batch` do the same over (N, 6) arrays for trajectory guards. Every violation raises
:class:`~magbot6d.errors.OutOfWorkspace` with the limit's name, the value and bound in SI units, and a message
in mm and degrees that says how to get back inside. NaN and inf raise. No function modifies its input.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import OutOfWorkspace
from magbot6d.footprints import (
    _EPS,
    _bounds_excess,
    _corners,
    _hole_penetration,
    _Layout,
    _layout,
    _on_rotation_spot,
    _pair_penetration,
    _yaw_ok,
    footprint_distance,
)
from magbot6d.geometry import MoverSpec, Plant, PlatformGeometry
from magbot6d.kinematics import Kinematics, MoverPose, PlatformPose
from magbot6d.limits import _TOLERANCE, DEFAULT_GEOMETRY, _as_pose_array
from magbot6d.rotations import wrap_angle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "BatchOutOfWorkspace",
    "check_clearance",
    "check_mover_on_tiles",
    "check_mover_poses",
    "check_movers_on_plant",
    "check_pose",
    "check_pose_batch",
    "movers_on_tiles_mask",
    "workspace_mask",
]

_MM = 1e3
_DEG = 180.0 / math.pi


class BatchOutOfWorkspace(OutOfWorkspace):
    """The pose at ``index`` of a batch is the first one outside the workspace; ``cause`` is its error.

    ``limit``, ``value``, ``bound`` and ``hint`` are those of ``cause``, so a caller that handles a plain
    :class:`OutOfWorkspace` keeps working; a trajectory guard turns ``index`` into a time.
    """

    def __init__(self, index: int, cause: OutOfWorkspace) -> None:
        self.index = index
        self.cause = cause
        super().__init__(cause.limit, f"pose {index}: {cause}", value=cause.value, bound=cause.bound)
        self.hint = cause.hint


@lru_cache(maxsize=32)
def _kinematics(geometry: PlatformGeometry) -> Kinematics:
    return Kinematics(geometry)


def _geometry(plant: Plant | None) -> PlatformGeometry:
    return DEFAULT_GEOMETRY if plant is None else plant.platform


# ---------------------------------------------------------------------------------------------- scalar checks
def _finite_mover(name: str, mover: Sequence[float]) -> tuple[float, float, float]:
    try:
        x, y, g = (float(v) for v in mover)
    except (TypeError, ValueError) as exc:
        raise OutOfWorkspace(f"{name} pose", f"{name} pose must be 3 numbers (x, y, gamma): {exc}") from None
    for axis, value in (("x", x), ("y", y), ("gamma", g)):
        if not math.isfinite(value):
            raise OutOfWorkspace(f"{name} {axis}", f"{name} {axis} is {value}; give a finite number")
    return x, y, g


def _check_one_mover(name: str, mover: tuple[float, float, float], plant: Plant) -> None:
    spec, lay = plant.mover, _layout(plant.tiles)
    x, y, g = (np.array([v]) for v in mover)
    excess = _bounds_excess(x, y, g, spec, lay)[0]
    if np.any(excess > _EPS):
        corners = _corners(x, y, g, spec)[0]
        side = int(np.argmax(excess))
        # The corner furthest across the crossed edge.
        axis, sign = (0, -1.0) if side == 0 else (0, 1.0) if side == 1 else (1, -1.0) if side == 2 else (1, 1.0)
        corner = corners[int(np.argmax(sign * corners[:, axis]))]
        over = [float(e) if e > _EPS else 0.0 for e in excess]
        shift_x, shift_y = over[0] - over[1], over[2] - over[3]
        moves = []
        if shift_x:
            moves.append(f"{'+' if shift_x > 0 else '-'}x by {abs(shift_x) * _MM:.1f} mm")
        if shift_y:
            moves.append(f"{'+' if shift_y > 0 else '-'}y by {abs(shift_y) * _MM:.1f} mm")
        bound = (0.0, lay.width, 0.0, lay.depth)[side]
        raise OutOfWorkspace(
            f"{name} tile bounds",
            f"{name} tile bounds: footprint corner at ({corner[0] * _MM:.1f}, {corner[1] * _MM:.1f}) mm is off "
            f"the tiles (layout spans x 0-{lay.width * _MM:.1f} mm, y 0-{lay.depth * _MM:.1f} mm)",
            value=float(corner[axis]),
            bound=bound,
            hint=f"move the platform {' and '.join(moves)}",
        )
    depth = _hole_penetration(x, y, g, spec, lay)[0]
    if depth.size and np.any(depth > _EPS):
        h = int(np.argmax(depth))
        col, row = lay.hole_cells[h]
        x0, y0 = lay.holes[h]
        raise OutOfWorkspace(
            f"{name} tile hole",
            f"{name} tile hole: footprint at ({mover[0] * _MM:.1f}, {mover[1] * _MM:.1f}) mm reaches "
            f"{depth[h] * _MM:.1f} mm into the missing tile (column {col}, row {row}) spanning x "
            f"{x0 * _MM:.0f}-{(x0 + lay.tile) * _MM:.0f} mm, y {y0 * _MM:.0f}-{(y0 + lay.tile) * _MM:.0f} mm",
            value=float(depth[h]),
            bound=0.0,
            hint=f"move the platform at least {depth[h] * _MM:.1f} mm away from that cell",
        )
    if not _yaw_ok(x, y, g, spec, lay)[0]:
        wrapped = wrap_angle(mover[2])
        cx, cy, dist = plant.tiles.nearest_rotation_spot(mover[0], mover[1])
        raise OutOfWorkspace(
            f"{name} yaw",
            f"{name} yaw = {wrapped * _DEG:.2f} deg exceeds +-{spec.yaw_max_anywhere * _DEG:.1f} deg away from a "
            f"full-rotation spot (nearest tile centre ({cx * _MM:.1f}, {cy * _MM:.1f}) mm is "
            f"{dist * _MM:.1f} mm away, tolerance {plant.tiles.rotation_tolerance * _MM:.1f} mm)",
            value=wrapped,
            bound=math.copysign(spec.yaw_max_anywhere, wrapped),
            hint="reduce the tilt or platform gamma, or place the mover on a tile centre "
            "(e.g. the 45 deg diagonal between two tile centres)",
        )


def check_mover_on_tiles(name: str, mover: Sequence[float], plant: Plant) -> None:
    """Raise :class:`OutOfWorkspace` (limit ``"<name> tile bounds"``, ``"... tile hole"`` or ``"... yaw"``) unless
    one mover's footprint at (x, y, gamma) lies on the tiles and its yaw is allowed there."""
    _check_one_mover(name, _finite_mover(name, mover), plant)


def movers_on_tiles_mask(movers: ArrayLike, plant: Plant) -> BoolArray:
    """(N,) True where a mover at each (N, 3) x, y, gamma passes :func:`check_mover_on_tiles` (vectorised)."""
    flat = np.asarray(movers, dtype=float).reshape(-1, 3)
    spec, lay = plant.mover, _layout(plant.tiles)
    x, y, g = flat[:, 0], flat[:, 1], flat[:, 2]
    ok = np.isfinite(flat).all(axis=1) & (_bounds_excess(x, y, g, spec, lay) <= _EPS).all(axis=1)
    if lay.holes.shape[0]:
        ok &= (_hole_penetration(x, y, g, spec, lay) <= _EPS).all(axis=1)
    ok &= _yaw_ok(x, y, g, spec, lay)
    return np.asarray(ok, dtype=bool)


def _mover_fits(mover: tuple[float, float, float], spec: MoverSpec, lay: _Layout) -> bool:
    """Plain-float version of the tests in :func:`_check_one_mover`; True means the mover passes them all."""
    x, y, g = mover
    c, s = math.cos(g), math.sin(g)
    ac, as_ = abs(c), abs(s)
    hx, hy = 0.5 * spec.size_x, 0.5 * spec.size_y
    ex, ey = ac * hx + as_ * hy, as_ * hx + ac * hy
    if ex - x > _EPS or x + ex - lay.width > _EPS or ey - y > _EPS or y + ey - lay.depth > _EPS:
        return False
    if lay.hole_cells:
        ht = 0.5 * lay.tile
        hole_r = ht * (ac + as_)
        for x0, y0 in lay.holes.tolist():
            dx, dy = x - (x0 + ht), y - (y0 + ht)
            depth = min(
                ex + ht - abs(dx),
                ey + ht - abs(dy),
                hx + hole_r - abs(c * dx + s * dy),
                hy + hole_r - abs(-s * dx + c * dy),
            )
            if depth > _EPS:
                return False
    if abs(wrap_angle(g)) <= spec.yaw_max_anywhere + _TOLERANCE:
        return True
    return bool(_on_rotation_spot(np.array([x]), np.array([y]), lay)[0])


def check_movers_on_plant(mover1: Sequence[float], mover2: Sequence[float], plant: Plant) -> None:
    """Raise :class:`OutOfWorkspace` unless both mover footprints lie on tiles and both yaws are allowed.

    Mover poses are (x, y, gamma) in m and rad (e.g. :class:`~magbot6d.kinematics.MoverPose`).
    """
    lay = _layout(plant.tiles)
    for name, mover in (("mover1", mover1), ("mover2", mover2)):
        values = _finite_mover(name, mover)
        if not _mover_fits(values, plant.mover, lay):
            _check_one_mover(name, values, plant)


def check_clearance(movers: Sequence[Sequence[Sequence[float]]], plant: Plant) -> None:
    """Raise unless movers of different MagBots keep ``plant.mover_clearance`` and no two movers overlap.

    ``movers[i]`` holds the mover poses (x, y, gamma) of MagBot ``i`` (usually two).
    """
    flat: list[tuple[int, int, tuple[float, float, float]]] = []
    for bot, group in enumerate(movers):
        for j, mover in enumerate(group):
            flat.append((bot, j, _finite_mover(f"MagBot {bot} mover{j + 1}", mover)))
    spec = plant.mover
    reach = 2.0 * spec.half_diagonal
    for i, (bot_a, ja, a) in enumerate(flat):
        for bot_b, jb, b in flat[i + 1 :]:
            need = 0.0 if bot_a == bot_b else plant.mover_clearance
            centre_gap = math.hypot(b[0] - a[0], b[1] - a[1])
            if centre_gap > reach + need + _EPS:
                continue
            gap = footprint_distance(a, b, spec)
            label_a, label_b = f"MagBot {bot_a} mover{ja + 1}", f"MagBot {bot_b} mover{jb + 1}"
            if bot_a == bot_b and gap < -_EPS:
                raise OutOfWorkspace(
                    "mover overlap",
                    f"mover overlap: {label_a} and {label_b} footprints overlap by {-gap * _MM:.1f} mm",
                    value=gap,
                    bound=0.0,
                    hint="increase the mover distance (lower the platform z)",
                )
            if bot_a != bot_b and gap < need - _EPS:
                raise OutOfWorkspace(
                    "mover clearance",
                    f"mover clearance: {label_a} at ({a[0] * _MM:.1f}, {a[1] * _MM:.1f}) mm and {label_b} at "
                    f"({b[0] * _MM:.1f}, {b[1] * _MM:.1f}) mm are {gap * _MM:.1f} mm apart, below the clearance "
                    f"{need * _MM:.1f} mm",
                    value=gap,
                    bound=need,
                    hint=f"move the MagBots at least {(need - gap) * _MM:.1f} mm further apart",
                )


def check_pose(pose: Sequence[float], plant: Plant | None = None) -> tuple[MoverPose, MoverPose]:
    """Mover poses for a platform pose (m, rad) after checking every limit; raises :class:`OutOfWorkspace`.

    Without a plant only the mechanism's limits apply (z, tilts, gamma, mover distance). With a plant also
    its tile bounds, the rotation rule and the clearance of this MagBot's own two movers.
    """
    mover1, mover2 = _kinematics(_geometry(plant)).inverse(pose)
    if plant is not None:
        check_movers_on_plant(mover1, mover2, plant)
        check_clearance([[mover1, mover2]], plant)
    return mover1, mover2


def check_mover_poses(
    mover1: Sequence[float],
    mover2: Sequence[float],
    plant: Plant | None = None,
    flight_height: float | None = None,
) -> PlatformPose:
    """Platform pose for two mover poses (m, rad) after checking every limit; raises :class:`OutOfWorkspace`.

    The forward counterpart of :func:`check_pose`: the mechanism's limits always, and with a plant also the
    mover flight-height range, tile bounds, the rotation rule and the clearance of the two movers.
    """
    geometry = _geometry(plant)
    if flight_height is not None and plant is not None:
        spec = plant.mover
        value = float(flight_height)
        if not spec.flight_height_min - _TOLERANCE <= value <= spec.flight_height_max + _TOLERANCE:
            bound = spec.flight_height_min if not value > spec.flight_height_min else spec.flight_height_max
            raise OutOfWorkspace(
                "mover flight height",
                f"mover flight height = {value * _MM:.3f} mm is outside the mover's range "
                f"{spec.flight_height_min * _MM:.1f}-{spec.flight_height_max * _MM:.1f} mm",
                value=value,
                bound=bound,
                hint=f"fly the movers at {spec.flight_height_min * _MM:.1f}-{spec.flight_height_max * _MM:.1f} mm",
            )
    pose = _kinematics(geometry).forward(mover1, mover2, flight_height)
    if plant is not None:
        check_movers_on_plant(mover1, mover2, plant)
        check_clearance([[mover1, mover2]], plant)
    return pose


# ---------------------------------------------------------------------------------------------- batched checks
def _mechanism_mask(p: FloatArray, g: PlatformGeometry) -> BoolArray:
    """The same conditions as :meth:`Kinematics.inverse_batch` checks, as a mask."""
    return np.asarray(
        np.isfinite(p).all(axis=1)
        & (p[:, 2] >= g.z_min - _TOLERANCE)
        & (p[:, 2] <= g.z_max + _TOLERANCE)
        & (np.abs(p[:, 3]) <= g.alpha_max + _TOLERANCE)
        & (np.abs(p[:, 4]) <= g.beta_max + _TOLERANCE)
        & (np.abs(p[:, 5]) <= g.gamma_max + _TOLERANCE),
        dtype=bool,
    )


def _plant_mask(movers: FloatArray, plant: Plant) -> BoolArray:
    """(N,) True where both movers of each (N, 2, 3) entry pass tile bounds, holes, yaw and overlap."""
    n = movers.shape[0]
    spec, lay = plant.mover, _layout(plant.tiles)
    flat = movers.reshape(2 * n, 3)
    x, y, g = flat[:, 0], flat[:, 1], flat[:, 2]
    ok = (_bounds_excess(x, y, g, spec, lay) <= _EPS).all(axis=1)
    if lay.holes.shape[0]:
        ok &= (_hole_penetration(x, y, g, spec, lay) <= _EPS).all(axis=1)
    ok &= _yaw_ok(x, y, g, spec, lay)
    ok2: BoolArray = np.asarray(ok.reshape(n, 2).all(axis=1), dtype=bool)
    # The two movers of one MagBot overlap only if their centres are closer than two half diagonals.
    near = np.hypot(movers[:, 1, 0] - movers[:, 0, 0], movers[:, 1, 1] - movers[:, 0, 1]) <= 2 * spec.half_diagonal
    if np.any(near):
        idx = np.nonzero(near)[0]
        ok2[idx] &= _pair_penetration(movers[idx, 0], movers[idx, 1], spec) <= _EPS
    return ok2


def workspace_mask(poses: ArrayLike, plant: Plant | None = None) -> BoolArray:
    """(N,) True for each platform pose (rows of an (N, 6) array, m and rad) that :func:`check_pose` accepts."""
    p = _as_pose_array(poses)
    geometry = _geometry(plant)
    ok = _mechanism_mask(p, geometry)
    if plant is None or not ok.any():
        return ok
    idx = np.nonzero(ok)[0]
    movers = _kinematics(geometry).inverse_batch(p[idx])
    ok[idx] = _plant_mask(movers, plant)
    return ok


def check_pose_batch(poses: ArrayLike, plant: Plant | None = None) -> FloatArray:
    """(N, 2, 3) mover poses for (N, 6) platform poses after checking every limit of every pose.

    Raises :class:`BatchOutOfWorkspace` (an :class:`OutOfWorkspace`) for the first offending pose; its
    ``index`` attribute is that pose's row. The input is never modified.
    """
    p = _as_pose_array(poses)
    geometry = _geometry(plant)
    kin = _kinematics(geometry)
    ok = _mechanism_mask(p, geometry)
    first_bad = p.shape[0] if ok.all() else int(np.argmin(ok))
    movers = kin.inverse_batch(p[:first_bad])
    if plant is not None and first_bad:
        plant_ok = _plant_mask(movers, plant)
        if not plant_ok.all():
            first_bad = int(np.argmin(plant_ok))
    if first_bad == p.shape[0]:
        return movers
    row = tuple(float(v) for v in p[first_bad])
    try:
        check_pose(row, plant)
    except OutOfWorkspace as exc:
        raise BatchOutOfWorkspace(first_bad, exc) from None
    # Only a pose on a bound to within round-off can pass one path and fail the other.
    raise BatchOutOfWorkspace(  # pragma: no cover
        first_bad, OutOfWorkspace("workspace", "the pose lies on a workspace bound to within round-off")
    )
