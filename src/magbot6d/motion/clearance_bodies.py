"""The bodies of a plan (movers, riding MagBots) and conservative lower bounds on the gap between two of them.

:mod:`magbot6d.motion.clearance` decides on exact polygon gaps (:func:`magbot6d.cell.footprints.polygon_gap`)
but runs them only where cheaper bounds cannot decide. Each bound below is at most the distance between two
bodies, so a positive bound proves that they are apart and by at least that much:

* **cheap** (every row): the larger of two gaps. Bounding circles: a mover lies in the circle of its half
  diagonal around its centre, a MagBot's footprint (the hull of its two movers) in the circle around their
  midpoint of radius half their distance plus the half diagonal -- loose for the long MagBot footprints.
  Axis-aligned bounding boxes: a turned footprint's extents along the world axes (a hull's: its rectangles'),
  the gap along x or y -- tight for bodies side by side along a world axis;
* **box** (rows the cheap bound leaves near): each body has two axes (a mover its footprint's own; a MagBot the
  line through its movers and its normal, the box that holds the hull). Projected on a unit axis, a footprint
  is an interval (each rectangle's centre plus or minus its half extent along the axis; a hull's is their
  union), and two bodies' intervals are never farther apart than the bodies (projection shortens distances).
  The largest such gap over both bodies' axes is the separating-axis test on the oriented boxes, but with the
  footprints' own projections, so never looser than that; for two movers it is the exact separating-axis test
  of two rectangles.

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
        ext_x = self.hx * np.abs(self.cos) + self.hy * np.abs(self.sin)  # half extents along the world axes
        ext_y = self.hx * np.abs(self.sin) + self.hy * np.abs(self.cos)
        self.lo_x, self.hi_x = self.x - ext_x, self.x + ext_x
        self.lo_y, self.hi_y = self.y - ext_y, self.y + ext_y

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

    def axes(self) -> tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]:
        """The body's two unit axes: u and u turned by +90 deg."""
        return (self.ux, self.uy), (-self.uy, self.ux)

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


@dataclass(frozen=True)
class Frame:
    """A body's bounding circle (centre, radius), axis-aligned bounding box and first axis u, on every row."""

    cx: FloatArray
    cy: FloatArray
    r: FloatArray
    lo_x: FloatArray
    hi_x: FloatArray
    lo_y: FloatArray
    hi_y: FloatArray
    ux: FloatArray
    uy: FloatArray


class Body:
    """A mover, or a riding MagBot's footprint (the hull of its two movers), over every row of a plan."""

    def __init__(self, name: str, movers: tuple[int, ...], fleet: Movers) -> None:
        self.name = name
        self.movers = movers
        self.fleet = fleet

    @cached_property
    def frame(self) -> Frame:
        """The bounding shapes and axes on every row (computed once)."""
        f = self.fleet
        ks = list(self.movers)
        box = (f.lo_x[ks].min(axis=0), f.hi_x[ks].max(axis=0), f.lo_y[ks].min(axis=0), f.hi_y[ks].max(axis=0))
        if len(ks) == 1:
            (k,) = ks
            return Frame(f.x[k], f.y[k], np.full(f.x.shape[1], f.radius), *box, f.cos[k], f.sin[k])
        a, b = ks
        dx, dy = f.x[b] - f.x[a], f.y[b] - f.y[a]
        d = np.hypot(dx, dy)
        # the mover line; where the movers coincide any axis bounds the gap, the first mover's is taken
        apart = d > 1e-12
        safe = np.where(apart, d, 1.0)
        ux, uy = np.where(apart, dx / safe, f.cos[a]), np.where(apart, dy / safe, f.sin[a])
        return Frame(0.5 * (f.x[a] + f.x[b]), 0.5 * (f.y[a] + f.y[b]), 0.5 * d + f.radius, *box, ux, uy)

    def at(self, rows: IntArray | slice) -> Snapshot:
        """The footprint's rectangles and axes at the given rows (gathered once for the bounds)."""
        f = self.fleet
        ux, uy = self.frame.ux, self.frame.uy
        rects = [(f.x[k][rows], f.y[k][rows], f.cos[k][rows], f.sin[k][rows]) for k in self.movers]
        return Snapshot(rects, ux[rows], uy[rows], f.hx, f.hy)

    def points(self, rows: IntArray) -> FloatArray:
        """(R, 4 or 8, 2) the exact test's points at the given rows (a MagBot: both movers' corners)."""
        return np.concatenate([self.fleet.corners(k, rows) for k in self.movers], axis=1)

    @property
    def segments(self) -> IntArray:
        return RECTANGLE_SEGMENTS if len(self.movers) == 1 else hull_segments()


def cheap_bound(a: Body, b: Body, rows: IntArray | slice) -> FloatArray:
    """Lower bound on the gap between a and b at the given rows: the larger of their bounding circles' and
    their axis-aligned bounding boxes' gaps."""
    fa, fb = a.frame, b.frame
    circles = np.hypot(fb.cx[rows] - fa.cx[rows], fb.cy[rows] - fa.cy[rows]) - (fa.r[rows] + fb.r[rows])
    gap_x = np.maximum(fb.lo_x[rows] - fa.hi_x[rows], fa.lo_x[rows] - fb.hi_x[rows])
    gap_y = np.maximum(fb.lo_y[rows] - fa.hi_y[rows], fa.lo_y[rows] - fb.hi_y[rows])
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
