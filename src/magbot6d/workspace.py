"""Workspace of a MagBot on a plant: limit checks, mover footprints on the tiles, clearance, reachability.

The kinematics (:mod:`magbot6d.kinematics`) only knows the mechanism's own limits (platform z, tilts, gamma,
mover distance). This module adds the plant's limits:

* **tile bounds**: each mover's footprint (a ``MoverSpec.size_x`` x ``size_y`` rectangle turned by the mover's
  yaw) lies fully on tiles. The test is exact: the footprint lies inside the layout's bounding box and its
  interior meets no hole cell (separating-axis test between the rotated rectangle and each hole square).
* **mover yaw**: ``|wrap(gamma)| <= MoverSpec.yaw_max_anywhere`` unless
  :meth:`~magbot6d.geometry.TileLayout.allows_full_rotation` holds at the mover centre.
* **clearance**: movers of different MagBots keep ``Plant.mover_clearance`` between their footprints; the two
  movers of one MagBot must not overlap.

Every violation raises :class:`~magbot6d.errors.OutOfWorkspace` with the limit's name, the value and bound in
SI units, and a message in mm and degrees that says how to get back inside. NaN and inf raise. No function
modifies its input. The batched functions are vectorised (numpy over all poses) for trajectory guards.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import OutOfWorkspace
from magbot6d.geometry import MoverSpec, Plant, PlatformGeometry, TileLayout
from magbot6d.kinematics import (
    _TOLERANCE,
    DEFAULT_GEOMETRY,
    Kinematics,
    MoverPose,
    PlatformPose,
    _as_pose_array,
)
from magbot6d.rotations import wrap_angle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = [
    "BatchOutOfWorkspace",
    "ReachableMap",
    "check_clearance",
    "check_mover_on_tiles",
    "check_mover_poses",
    "check_movers_on_plant",
    "check_pose",
    "check_pose_batch",
    "clip_to_workspace",
    "footprint_corners",
    "footprint_distance",
    "full_rotation_poses",
    "movers_on_tiles_mask",
    "reachable_xy_map",
    "workspace_mask",
    "workspace_summary",
]

_EPS = 1e-9
"""Slack on footprint tests, m: a footprint that touches a tile edge or hole edge within 1 nm is accepted."""

_MM = 1e3
_AXES = ("x", "y", "z", "alpha", "beta", "gamma")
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


@dataclass(frozen=True, slots=True)
class _Layout:
    """A tile layout unpacked into arrays for vectorised tests."""

    width: float
    depth: float
    tile: float
    holes: FloatArray
    """(H, 2) lower-left corners of the hole cells, m."""
    hole_cells: tuple[tuple[int, int], ...]
    has_tile: BoolArray
    """(columns, rows) True where a tile is."""
    centres: FloatArray
    """(T, 2) tile centres, m."""
    tolerance: float


@lru_cache(maxsize=32)
def _layout(tiles: TileLayout) -> _Layout:
    cells = tuple(sorted(tiles.holes))
    holes = np.array([[c * tiles.tile_size, r * tiles.tile_size] for c, r in cells], dtype=float).reshape(-1, 2)
    has_tile = np.ones((tiles.columns, tiles.rows), dtype=bool)
    for c, r in cells:
        has_tile[c, r] = False
    centres = np.array([tiles.tile_centre(c, r) for c, r in tiles.tiles()], dtype=float).reshape(-1, 2)
    return _Layout(tiles.width, tiles.depth, tiles.tile_size, holes, cells, has_tile, centres,
                   tiles.rotation_tolerance)  # fmt: skip


# ---------------------------------------------------------------------------------------------- footprints
def footprint_corners(mover: Sequence[float], spec: MoverSpec | None = None) -> FloatArray:
    """(4, 2) corners of a mover's footprint at (x, y, gamma), counter-clockwise, m."""
    spec = MoverSpec() if spec is None else spec
    x, y, g = (float(v) for v in mover)
    return _corners(np.array([x]), np.array([y]), np.array([g]), spec)[0]


def _corners(x: FloatArray, y: FloatArray, g: FloatArray, spec: MoverSpec) -> FloatArray:
    """(M, 4, 2) footprint corners for M movers."""
    c, s = np.cos(g), np.sin(g)
    hx, hy = 0.5 * spec.size_x, 0.5 * spec.size_y
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    out = np.empty((x.shape[0], 4, 2))
    out[:, :, 0] = x[:, None] + c[:, None] * local[:, 0] - s[:, None] * local[:, 1]
    out[:, :, 1] = y[:, None] + s[:, None] * local[:, 0] + c[:, None] * local[:, 1]
    return out


def _extents(g: FloatArray, spec: MoverSpec) -> tuple[FloatArray, FloatArray]:
    """Half extents of turned footprints along the world x and y axes."""
    ac, as_ = np.abs(np.cos(g)), np.abs(np.sin(g))
    hx, hy = 0.5 * spec.size_x, 0.5 * spec.size_y
    return ac * hx + as_ * hy, as_ * hx + ac * hy


def _bounds_excess(x: FloatArray, y: FloatArray, g: FloatArray, spec: MoverSpec, lay: _Layout) -> FloatArray:
    """(M, 4) distance by which each footprint crosses the left, right, bottom and top edge (<= 0: inside)."""
    ex, ey = _extents(g, spec)
    return np.stack([ex - x, x + ex - lay.width, ey - y, y + ey - lay.depth], axis=1)


def _hole_penetration(x: FloatArray, y: FloatArray, g: FloatArray, spec: MoverSpec, lay: _Layout) -> FloatArray:
    """(M, H) overlap depth of each footprint with each hole cell on the separating axes (<= 0: apart)."""
    if lay.holes.shape[0] == 0:
        return np.zeros((x.shape[0], 0))
    ht = 0.5 * lay.tile
    hcx = lay.holes[:, 0] + ht  # (H,)
    hcy = lay.holes[:, 1] + ht
    ex, ey = _extents(g, spec)
    dx = x[:, None] - hcx[None, :]
    dy = y[:, None] - hcy[None, :]
    # World axes: footprint half extent + hole half size - centre distance.
    ox = ex[:, None] + ht - np.abs(dx)
    oy = ey[:, None] + ht - np.abs(dy)
    # Footprint axes u = (cos g, sin g), v = (-sin g, cos g): the hole square projects to ht (|c| + |s|).
    c, s = np.cos(g)[:, None], np.sin(g)[:, None]
    hole_r = ht * (np.abs(c) + np.abs(s))
    ou = 0.5 * spec.size_x + hole_r - np.abs(c * dx + s * dy)
    ov = 0.5 * spec.size_y + hole_r - np.abs(-s * dx + c * dy)
    return np.asarray(np.minimum(np.minimum(ox, oy), np.minimum(ou, ov)), dtype=float)


def _on_rotation_spot(x: FloatArray, y: FloatArray, lay: _Layout) -> BoolArray:
    """Whether each mover centre is within the layout's rotation tolerance of a tile centre."""
    if lay.tolerance < 0.5 * lay.tile:
        # A point within tolerance < tile/2 of a centre lies in that centre's cell: test only that cell.
        col = np.floor(x / lay.tile)
        row = np.floor(y / lay.tile)
        cols, rows = lay.has_tile.shape
        inside = (col >= 0) & (col < cols) & (row >= 0) & (row < rows)
        ci = np.where(inside, col, 0).astype(np.intp)
        ri = np.where(inside, row, 0).astype(np.intp)
        tile_here = inside & lay.has_tile[ci, ri]
        dist = np.hypot(x - (ci + 0.5) * lay.tile, y - (ri + 0.5) * lay.tile)
        return np.asarray(tile_here & (dist <= lay.tolerance), dtype=bool)
    dist = np.hypot(x[:, None] - lay.centres[None, :, 0], y[:, None] - lay.centres[None, :, 1])
    return np.asarray(dist.min(axis=1) <= lay.tolerance, dtype=bool)


def _yaw_ok(x: FloatArray, y: FloatArray, g: FloatArray, spec: MoverSpec, lay: _Layout) -> BoolArray:
    wrapped = (g + np.pi) % (2.0 * np.pi) - np.pi
    small = np.abs(wrapped) <= spec.yaw_max_anywhere + _TOLERANCE
    return np.asarray(small | _on_rotation_spot(x, y, lay), dtype=bool)


def _pair_penetration(a: FloatArray, b: FloatArray, spec: MoverSpec) -> FloatArray:
    """(N,) separating-axis overlap depth of footprint pairs a[i], b[i] given as (N, 3) (<= 0: apart)."""
    hx, hy = 0.5 * spec.size_x, 0.5 * spec.size_y
    d = b[:, :2] - a[:, :2]
    depth = np.full(a.shape[0], np.inf)
    axes_a = (np.cos(a[:, 2]), np.sin(a[:, 2]))
    axes_b = (np.cos(b[:, 2]), np.sin(b[:, 2]))
    for (c0, s0), (c1, s1) in ((axes_a, axes_b), (axes_b, axes_a)):
        # Axes u = (c0, s0) and v = (-s0, c0) of one footprint; project both footprints on them.
        for nx, ny, own in ((c0, s0, hx), (-s0, c0, hy)):
            other = hx * np.abs(c1 * nx + s1 * ny) + hy * np.abs(-s1 * nx + c1 * ny)
            depth = np.minimum(depth, own + other - np.abs(d[:, 0] * nx + d[:, 1] * ny))
    return depth


def footprint_overlap(movers_a: ArrayLike, movers_b: ArrayLike, spec: MoverSpec | None = None) -> FloatArray:
    """(N,) overlap depth of two movers' footprints per row of (N, 3) x, y, gamma poses, m (0 where apart)."""
    a = np.asarray(movers_a, dtype=float).reshape(-1, 3)
    b = np.asarray(movers_b, dtype=float).reshape(-1, 3)
    return np.maximum(_pair_penetration(a, b, MoverSpec() if spec is None else spec), 0.0)


def footprint_distance(mover_a: Sequence[float], mover_b: Sequence[float], spec: MoverSpec | None = None) -> float:
    """Gap between two mover footprints, m; 0 when they touch, negative (minus the overlap depth) when they overlap."""
    spec = MoverSpec() if spec is None else spec
    a = np.array([[float(v) for v in mover_a]])
    b = np.array([[float(v) for v in mover_b]])
    depth = float(_pair_penetration(a, b, spec)[0])
    if depth > 0.0:
        return -depth
    ca = _corners(a[:, 0], a[:, 1], a[:, 2], spec)[0]
    cb = _corners(b[:, 0], b[:, 1], b[:, 2], spec)[0]
    return min(_points_to_polygon(ca, cb), _points_to_polygon(cb, ca))


def _points_to_polygon(points: FloatArray, polygon: FloatArray) -> float:
    """Smallest distance from any of ``points`` to the edges of ``polygon`` (both (K, 2))."""
    start = polygon
    edge = np.roll(polygon, -1, axis=0) - polygon
    rel = points[:, None, :] - start[None, :, :]
    t = np.clip(np.sum(rel * edge[None], axis=2) / np.sum(edge * edge, axis=1)[None], 0.0, 1.0)
    closest = start[None] + t[..., None] * edge[None]
    return float(np.min(np.hypot(*(points[:, None, :] - closest).transpose(2, 0, 1))))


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


# ---------------------------------------------------------------------------------------------- clipping
def _clip_tilt(tilt: float, gamma: float, ratio: float, tilt_max: float, yaw_max: float) -> float | None:
    """Tilt nearest ``tilt`` in [-tilt_max, tilt_max] with |wrap(gamma - tilt / ratio)| <= yaw_max, or None."""
    best: float | None = None
    turns = math.ceil((tilt_max / ratio + yaw_max + abs(gamma)) / (2.0 * math.pi)) + 1
    for k in range(-turns, turns + 1):
        # gamma - tilt / ratio in [2 pi k - yaw_max, 2 pi k + yaw_max]
        low = ratio * (gamma - 2.0 * math.pi * k - yaw_max)
        high = ratio * (gamma - 2.0 * math.pi * k + yaw_max)
        low, high = max(low, -tilt_max), min(high, tilt_max)
        if low > high:
            continue
        candidate = min(max(tilt, low), high)
        if best is None or abs(candidate - tilt) < abs(best - tilt):
            best = candidate
    return best


def clip_to_workspace(pose: Sequence[float], plant: Plant | None = None) -> tuple[PlatformPose, list[str]]:
    """The nearest feasible pose to ``pose`` (m, rad) and a list of what was clipped, in mm and degrees.

    Only on explicit request: the checking functions never clip. Clips z, alpha, beta and gamma into the
    mechanism's limits; with a plant also tilts (or, if no tilt helps, gamma) to the +-10 deg yaw rule away
    from rotation spots, and x, y so that both footprints lie inside the tile layout's bounding box. Holes in
    the layout are not clipped around: a pose whose footprint meets a hole still raises. NaN or inf raise.
    """
    try:
        values = [float(v) for v in pose]
    except (TypeError, ValueError) as exc:
        raise OutOfWorkspace("pose", f"a platform pose is 6 numbers (x, y, z, alpha, beta, gamma): {exc}") from None
    if len(values) != 6:
        raise OutOfWorkspace("pose", f"a platform pose has 6 values (x, y, z, alpha, beta, gamma), got {len(values)}")
    for name, value in zip(_AXES, values, strict=True):
        if not math.isfinite(value):
            raise OutOfWorkspace(f"platform {name}", f"platform {name} is {value}; cannot clip a non-finite value")
    geometry = _geometry(plant)
    original = tuple(values)
    x, y, z, alpha, beta, gamma = values
    reasons: dict[int, list[str]] = {}

    def note(axis: int, reason: str) -> None:
        if reason not in reasons.setdefault(axis, []):
            reasons[axis].append(reason)

    def clip(axis: int, value: float, low: float, high: float, reason: str) -> float:
        new = min(max(value, low), high)
        if new != value:
            note(axis, reason)
        return new

    z = clip(2, z, geometry.z_min, geometry.z_max, "platform z range")
    alpha = clip(3, alpha, -geometry.alpha_max, geometry.alpha_max, "platform alpha range")
    beta = clip(4, beta, -geometry.beta_max, geometry.beta_max, "platform beta range")
    gamma = clip(5, gamma, -geometry.gamma_max, geometry.gamma_max, "platform gamma range")
    if plant is not None:
        kin = _kinematics(geometry)
        spec, lay = plant.mover, _layout(plant.tiles)
        ymax = spec.yaw_max_anywhere
        for _ in range(3):
            # x, y into the bounding box of the layout.
            movers = np.array(kin.inverse((x, y, z, alpha, beta, gamma)))
            excess = _bounds_excess(movers[:, 0], movers[:, 1], movers[:, 2], spec, lay)
            too_wide_x = excess[:, 0].max() > 0 and excess[:, 1].max() > 0
            too_wide_y = excess[:, 2].max() > 0 and excess[:, 3].max() > 0
            if too_wide_x or too_wide_y:
                raise OutOfWorkspace(
                    "tile bounds", "the MagBot's footprint is wider than the tile layout; no x, y fits"
                )
            dx = max(0.0, float(excess[:, 0].max())) - max(0.0, float(excess[:, 1].max()))
            dy = max(0.0, float(excess[:, 2].max())) - max(0.0, float(excess[:, 3].max()))
            if dx:
                x += dx
                note(0, "tile bounds")
            if dy:
                y += dy
                note(1, "tile bounds")
            # Yaw rule away from rotation spots.
            movers = np.array(kin.inverse((x, y, z, alpha, beta, gamma)))
            yaw_ok = _yaw_ok(movers[:, 0], movers[:, 1], movers[:, 2], spec, lay)
            if yaw_ok.all():
                break
            s_a, s_b = geometry.gear_ratio_alpha, geometry.gear_ratio_beta
            new_alpha = alpha if yaw_ok[0] else _clip_tilt(alpha, gamma, s_a, geometry.alpha_max, ymax)
            new_beta = beta if yaw_ok[1] else _clip_tilt(beta, gamma, s_b, geometry.beta_max, ymax)
            if new_alpha is None or new_beta is None:
                # No tilt satisfies the rule at this gamma: turn gamma to the nearest heading within +-yaw_max.
                wrapped = wrap_angle(gamma)
                gamma = gamma - wrapped + min(max(wrapped, -ymax), ymax)
                note(5, f"mover yaw +-{ymax * _DEG:.0f} deg off rotation spots")
                new_alpha = _clip_tilt(alpha, gamma, s_a, geometry.alpha_max, ymax)
                new_beta = _clip_tilt(beta, gamma, s_b, geometry.beta_max, ymax)
                assert new_alpha is not None and new_beta is not None
            for axis, old, new in ((3, alpha, new_alpha), (4, beta, new_beta)):
                if new != old:
                    note(axis, f"mover yaw +-{ymax * _DEG:.0f} deg off rotation spots")
            alpha, beta = new_alpha, new_beta
    result = PlatformPose(x, y, z, alpha, beta, gamma)
    if plant is not None:
        check_pose(result, plant)
    clipped = []
    for axis in sorted(reasons):
        scale, unit = (_MM, "mm") if axis < 3 else (_DEG, "deg")
        clipped.append(
            f"{_AXES[axis]} {original[axis] * scale:.3f} -> {result[axis] * scale:.3f} {unit} "
            f"({', '.join(reasons[axis])})"
        )
    return result, clipped


# ---------------------------------------------------------------------------------------------- reachability
@dataclass(frozen=True, slots=True)
class ReachableMap:
    """Platform x-y positions reachable at one z, alpha, beta, gamma on a plant."""

    x: FloatArray
    """(NX,) grid x coordinates, m."""
    y: FloatArray
    """(NY,) grid y coordinates, m."""
    reachable: BoolArray
    """(NY, NX) True where the pose (x[j], y[i], z, alpha, beta, gamma) passes :func:`check_pose`."""
    z: float
    alpha: float
    beta: float
    gamma: float

    @property
    def fraction(self) -> float:
        """Share of grid points that are reachable."""
        return float(self.reachable.mean())


def reachable_xy_map(
    plant: Plant | None = None,
    z: float | None = None,
    gamma: float = 0.0,
    alpha: float = 0.0,
    beta: float = 0.0,
    resolution: float = 0.005,
) -> ReachableMap:
    """Grid of platform x-y positions reachable at the given z (default: lowest), tilts and gamma (m, rad)."""
    plant = Plant() if plant is None else plant
    if not (math.isfinite(resolution) and resolution > 0):
        raise OutOfWorkspace("resolution", f"resolution must be a positive number of metres, got {resolution!r}")
    z = plant.platform.z_min if z is None else z
    xs = np.arange(0.5 * resolution, plant.tiles.width, resolution)
    ys = np.arange(0.5 * resolution, plant.tiles.depth, resolution)
    gx, gy = np.meshgrid(xs, ys)
    poses = np.empty((gx.size, 6))
    poses[:, 0], poses[:, 1] = gx.ravel(), gy.ravel()
    poses[:, 2:] = (z, alpha, beta, gamma)
    mask = workspace_mask(poses, plant).reshape(gx.shape)
    return ReachableMap(xs, ys, mask, z, alpha, beta, gamma)


def full_rotation_poses(plant: Plant | None = None) -> list[PlatformPose]:
    """Platform poses (zero tilt) where both movers sit on tile centres, so that every tilt is allowed.

    One pose per ordered pair of tile centres whose distance lies in the mechanism's mover-distance range and
    where the pose passes every check; gamma is the direction from mover 1 to mover 2 in (-pi, pi], z follows
    from the distance. On the lab plant these are the 45 deg diagonals (d_m = 339.4 mm, z = 263.5 mm).
    """
    plant = Plant() if plant is None else plant
    g = plant.platform
    centres = [plant.tiles.tile_centre(c, r) for c, r in plant.tiles.tiles()]
    kin = _kinematics(g)
    out: list[PlatformPose] = []
    for a in centres:
        for b in centres:
            d = math.hypot(b[0] - a[0], b[1] - a[1])
            if not g.mover_distance_min - _TOLERANCE <= d <= g.mover_distance_max + _TOLERANCE:
                continue
            heading = math.atan2(b[1] - a[1], b[0] - a[0])
            platform = kin.forward((a[0], a[1], heading), (b[0], b[1], heading))
            if workspace_mask(np.array([platform]), plant)[0]:
                out.append(platform)
    return out


def workspace_summary(plant: Plant | None = None, resolution: float = 0.005) -> dict[str, float | int | str]:
    """Key figures of a MagBot's workspace on a plant, in mm and degrees (for reports and the CLI)."""
    plant = Plant() if plant is None else plant
    g = plant.platform
    spots = full_rotation_poses(plant)
    low = reachable_xy_map(plant, z=g.z_min, resolution=resolution)
    high = reachable_xy_map(plant, z=g.z_max, resolution=resolution)
    return {
        "plant": plant.name,
        "tiles": f"{plant.tiles.columns} x {plant.tiles.rows} ({len(plant.tiles.holes)} holes)",
        "z_min_mm": g.z_min * _MM,
        "z_max_mm": g.z_max * _MM,
        "mover_distance_min_mm": g.mover_distance_min * _MM,
        "mover_distance_max_mm": g.mover_distance_max * _MM,
        "alpha_max_deg": g.alpha_max * _DEG,
        "beta_max_deg": g.beta_max * _DEG,
        "gamma_max_deg": g.gamma_max * _DEG,
        "mover1_yaw_at_alpha_max_deg": -g.alpha_max / g.gear_ratio_alpha * _DEG,
        "mover2_yaw_at_beta_max_deg": -g.beta_max / g.gear_ratio_beta * _DEG,
        "tilt_without_rotation_spot_alpha_deg": g.gear_ratio_alpha * plant.mover.yaw_max_anywhere * _DEG,
        "tilt_without_rotation_spot_beta_deg": g.gear_ratio_beta * plant.mover.yaw_max_anywhere * _DEG,
        "reachable_xy_area_at_z_min_m2": float(low.reachable.sum()) * resolution**2,
        "reachable_xy_area_at_z_max_m2": float(high.reachable.sum()) * resolution**2,
        "full_rotation_poses": len(spots),
        "full_rotation_z_mm": spots[0].z * _MM if spots else math.nan,
    }
