"""Mover footprints on the tiles: the tile layout as arrays, footprint corners, tile-edge and hole penetration,
the mover-yaw rule, and the overlap and gap of two footprints.

A footprint is a ``MoverSpec.size_x`` x ``size_y`` rectangle turned by the mover's yaw. It lies on the tiles
when it lies inside the layout's bounding box and its interior meets no hole cell (separating-axis test between
the rotated rectangle and each hole square). A mover may turn more than ``MoverSpec.yaw_max_anywhere`` only on
a full-rotation spot (:meth:`~magbot6d.geometry.TileLayout.allows_full_rotation`). Everything is vectorised
(numpy over all movers) and geometric only: the checks that raise live in :mod:`magbot6d.pose_checks`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.geometry import MoverSpec, TileLayout
from magbot6d.limits import _TOLERANCE

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["footprint_corners", "footprint_distance", "footprint_overlap"]

_EPS = 1e-9
"""Slack on footprint tests, m: a footprint that touches a tile edge or hole edge within 1 nm is accepted."""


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
    if small.all():  # the common case: no mover needs a rotation spot (the spot test is most of the cost)
        return np.asarray(small, dtype=bool)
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
