"""The bodies of a plan (movers, riding MagBots) and conservative lower bounds on the gap between two of them.

:mod:`magbot6d.motion.clearance` decides on exact polygon gaps (:func:`magbot6d.cell.footprints.polygon_gap`)
but runs them only where cheaper bounds cannot decide. Each bound below is at most the distance between two
bodies, so a positive bound proves that they are apart and by at least that much:

* **blocks** (every block of :data:`BLOCK` rows): the gap along x or y between the axis-aligned boxes around
  two bodies over the block (a turned footprint's extents along the world axes; a hull's: its rectangles');
* **cheap** (rows of the blocks that come near): the larger of two gaps. Bounding circles: a mover lies in the
  circle of its half diagonal around its centre, a MagBot's footprint (the hull of its two movers) in the
  circle around their midpoint of radius half their distance plus the half diagonal (loose for the long
  MagBot footprints); axis-aligned boxes, row by row (tight for bodies side by side along a world axis);
* **box** (rows the cheap bound leaves near): each body has axes (a mover its footprint's two; a MagBot the
  line through its movers and its normal, the box that holds the hull, and its movers' own). Projected on a
  unit axis, a footprint is an interval (each rectangle's centre plus or minus its half extent along the axis;
  a hull's is their union), and two bodies' intervals are never farther apart than the bodies (projection
  shortens distances). The largest such gap over both bodies' axes is the separating-axis test on the oriented
  boxes, but with the footprints' own projections, so never looser than that; it is the exact distance where
  the closest feature is an edge normal to one of the axes, and for two movers the exact separating-axis test.

A bound <= 0 proves nothing (overlapping bodies may have any penetration depth): such a row always gets the
exact test.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.footprints import RECTANGLE_SEGMENTS, hull_segments, rectangle_corners
from magbot6d.geometry import MoverSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

Box = tuple[FloatArray, FloatArray, FloatArray, FloatArray]

BLOCK = 32
"""Rows per block of the coarse bound (the axis-aligned boxes around a body over a block of rows)."""


class Movers:
    """Per-row centre, yaw (cosine, sine) and axis-aligned bounding box of every mover of a plan, each a (K, N)
    array (contiguous per mover, for the bounds' gathers)."""

    def __init__(self, xyg: FloatArray, spec: MoverSpec) -> None:
        self.xyg = xyg  # (N, K, 3), for the exact corners
        self.x = np.ascontiguousarray(xyg[:, :, 0].T)
        self.y = np.ascontiguousarray(xyg[:, :, 1].T)
        gamma = np.ascontiguousarray(xyg[:, :, 2].T)
        self.cos, self.sin = np.cos(gamma), np.sin(gamma)
        self.spec = spec
        self.hx, self.hy = 0.5 * spec.size_x, 0.5 * spec.size_y
        self.radius = spec.half_diagonal
        ac, as_ = np.abs(self.cos), np.abs(self.sin)
        ext_x, ext_y = self.hx * ac + self.hy * as_, self.hx * as_ + self.hy * ac  # half extents along x and y
        self.lo_x, self.hi_x = self.x - ext_x, self.x + ext_x
        self.lo_y, self.hi_y = self.y - ext_y, self.y + ext_y
        # the same boxes over blocks of rows
        starts = np.arange(0, self.x.shape[1], BLOCK)
        self.block_lo_x, self.block_lo_y = (np.minimum.reduceat(v, starts, axis=1) for v in (self.lo_x, self.lo_y))
        self.block_hi_x, self.block_hi_y = (np.maximum.reduceat(v, starts, axis=1) for v in (self.hi_x, self.hi_y))

    def corners(self, k: int, rows: IntArray) -> FloatArray:
        """(R, 4, 2) footprint corners of mover k at the given rows (the exact test's own polygons)."""
        m = self.xyg[rows, k]
        return rectangle_corners(m[:, 0], m[:, 1], m[:, 2], self.spec)


@dataclass(frozen=True)
class Snapshot:
    """A body's rectangles (centre x, y and yaw cosine, sine) and first axis u at some rows."""

    rects: list[tuple[FloatArray, FloatArray, FloatArray, FloatArray]]
    ux: FloatArray
    uy: FloatArray
    hx: float
    hy: float

    def axes(self) -> list[tuple[FloatArray, FloatArray]]:
        """The body's unit axes: u and u turned by +90 deg; a MagBot's also its movers' own (the normals of its
        hull's rectangle edges: where the closest feature is such an edge the bound is the exact distance)."""
        axes = [(self.ux, self.uy), (-self.uy, self.ux)]
        if len(self.rects) > 1:
            for _, _, c, s in self.rects:
                axes += [(c, s), (-s, c)]
        return axes

    def project(self, nx: FloatArray, ny: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(lo, hi) of the footprint's projection on unit axes (nx, ny), one per row: the hull's is the union
        of its rectangles' (centre plus or minus the half extents along the axis)."""
        lo = hi = None
        for x, y, c, s in self.rects:
            centre = x * nx + y * ny
            half = self.hx * np.abs(c * nx + s * ny) + self.hy * np.abs(c * ny - s * nx)
            lo = centre - half if lo is None else np.minimum(lo, centre - half)
            hi = centre + half if hi is None else np.maximum(hi, centre + half)
        assert lo is not None and hi is not None
        return lo, hi


class Body:
    """A mover, or a riding MagBot's footprint (the hull of its two movers), over every row of a plan."""

    def __init__(self, name: str, movers: tuple[int, ...], fleet: Movers) -> None:
        self.name = name
        self.movers = movers
        self.fleet = fleet

    def _box(
        self, lo_x: FloatArray, hi_x: FloatArray, lo_y: FloatArray, hi_y: FloatArray, rows: IntArray | slice
    ) -> Box:
        """The union of the movers' axis-aligned boxes (rows of the given (K, N) arrays)."""
        ks = self.movers
        if len(ks) == 1:
            return lo_x[ks[0]][rows], hi_x[ks[0]][rows], lo_y[ks[0]][rows], hi_y[ks[0]][rows]
        a, b = ks
        return (
            np.minimum(lo_x[a][rows], lo_x[b][rows]),
            np.maximum(hi_x[a][rows], hi_x[b][rows]),
            np.minimum(lo_y[a][rows], lo_y[b][rows]),
            np.maximum(hi_y[a][rows], hi_y[b][rows]),
        )

    def box(self, rows: IntArray | slice) -> Box:
        """lo x, hi x, lo y, hi y of the axis-aligned box around the footprint at the given rows."""
        f = self.fleet
        return self._box(f.lo_x, f.hi_x, f.lo_y, f.hi_y, rows)

    @cached_property
    def blocks(self) -> Box:
        """The same over each block of rows."""
        f = self.fleet
        return self._box(f.block_lo_x, f.block_hi_x, f.block_lo_y, f.block_hi_y, slice(None))

    def circle(self, rows: IntArray | slice) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Centre x, y and radius of a circle around the footprint at the given rows."""
        f = self.fleet
        if len(self.movers) == 1:
            (k,) = self.movers
            x = f.x[k][rows]
            return x, f.y[k][rows], np.full(x.shape, f.radius)
        (xa, ya), (xb, yb) = ((f.x[k][rows], f.y[k][rows]) for k in self.movers)
        return 0.5 * (xa + xb), 0.5 * (ya + yb), 0.5 * np.hypot(xb - xa, yb - ya) + f.radius

    def at(self, rows: IntArray | slice) -> Snapshot:
        """The footprint's rectangles and first axis at the given rows (gathered once for the box bound)."""
        f = self.fleet
        rects = [(f.x[k][rows], f.y[k][rows], f.cos[k][rows], f.sin[k][rows]) for k in self.movers]
        if len(rects) == 1:
            _, _, ux, uy = rects[0]
        else:
            (xa, ya, ca, sa), (xb, yb, _, _) = rects
            dx, dy = xb - xa, yb - ya
            d = np.hypot(dx, dy)
            # the mover line; where the movers coincide any axis bounds the gap, the first mover's is taken
            apart = d > 1e-12
            safe = np.where(apart, d, 1.0)
            ux, uy = np.where(apart, dx / safe, ca), np.where(apart, dy / safe, sa)
        return Snapshot(rects, ux, uy, f.hx, f.hy)

    def points(self, rows: IntArray) -> FloatArray:
        """(R, 4 or 8, 2) the exact test's points at the given rows (a MagBot: both movers' corners)."""
        return np.concatenate([self.fleet.corners(k, rows) for k in self.movers], axis=1)

    @property
    def segments(self) -> IntArray:
        return RECTANGLE_SEGMENTS if len(self.movers) == 1 else hull_segments()


def block_bound(a: Body, b: Body) -> FloatArray:
    """Lower bound on the gap between a and b on each block of rows: their boxes' over the block."""
    a_lo_x, a_hi_x, a_lo_y, a_hi_y = a.blocks
    b_lo_x, b_hi_x, b_lo_y, b_hi_y = b.blocks
    gap_x = np.maximum(b_lo_x - a_hi_x, a_lo_x - b_hi_x)
    return np.asarray(np.maximum(gap_x, np.maximum(b_lo_y - a_hi_y, a_lo_y - b_hi_y)), dtype=float)


def cheap_bound(a: Body, b: Body, rows: IntArray | slice) -> FloatArray:
    """Lower bound on the gap between a and b at the given rows: the larger of their bounding circles' and
    their axis-aligned bounding boxes' gaps."""
    (ax, ay, ar), (bx, by, br) = a.circle(rows), b.circle(rows)
    a_lo_x, a_hi_x, a_lo_y, a_hi_y = a.box(rows)
    b_lo_x, b_hi_x, b_lo_y, b_hi_y = b.box(rows)
    circles = np.hypot(bx - ax, by - ay) - (ar + br)
    gap_x = np.maximum(b_lo_x - a_hi_x, a_lo_x - b_hi_x)
    gap_y = np.maximum(b_lo_y - a_hi_y, a_lo_y - b_hi_y)
    return np.asarray(np.maximum(circles, np.maximum(gap_x, gap_y)), dtype=float)


def box_bound(a: Body, b: Body, rows: IntArray | slice) -> FloatArray:
    """Lower bound on the gap between a and b at the given rows: the separating-axis test on both bodies' axes
    (see the module docstring)."""
    sa, sb = a.at(rows), b.at(rows)
    best: FloatArray | None = None
    for p, q in ((sa, sb), (sb, sa)):
        for nx, ny in p.axes():
            (p_lo, p_hi), (q_lo, q_hi) = p.project(nx, ny), q.project(nx, ny)
            sep = np.maximum(q_lo - p_hi, p_lo - q_hi)
            best = sep if best is None else np.maximum(best, sep)
    assert best is not None
    return best
