"""Clearance between the bodies of a cell, sample by sample: movers apart, MagBots' footprints kept free.

Part of the one guard (:func:`magbot6d.motion.guard.check_plan`). For every row of a plan:

* two movers of one MagBot must not overlap (they are joined by its links, so no clearance is asked of them);
* any other two movers keep ``Plant.mover_clearance`` between their footprints;
* while a MagBot rides on its movers, its footprint (the convex hull of its movers' footprints,
  :mod:`magbot6d.cell.footprints`) keeps that clearance from every other mover and from every other riding
  MagBot's footprint.

A broad phase on bounding circles leaves only the rows where two bodies come near for the exact polygon test, so
ten movers over a minute at 1 kHz are checked in a fraction of a second. The smallest clearance between two
different bodies, where it occurs and between which, is reported for the check's summary.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.footprints import RECTANGLE_SEGMENTS, hull_segments, polygon_gap, rectangle_corners
from magbot6d.geometry import Plant

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

_EPS = 1e-9
"""Slack on footprint tests, m (as :mod:`magbot6d.workspace`)."""


@dataclass(frozen=True)
class ClearanceFinding:
    """The first row where two bodies come too close (or the closest approach, for the summary)."""

    row: int
    gap: float
    """Signed gap, m (negative: overlap depth)."""
    need: float
    """The gap they must keep, m."""
    first: str
    second: str
    movers: tuple[int, ...]
    """The movers involved (0-based)."""


@dataclass(frozen=True)
class ClearanceResult:
    violation: ClearanceFinding | None
    closest: ClearanceFinding | None
    """The smallest gap between two different bodies over the whole plan (None: the cell has one body)."""


def _label(k: int) -> str:
    return f"mover{k + 1}"


class _Bodies:
    """Footprint polygons and bounding circles of a plan's movers and MagBots (computed once, lazily per body)."""

    def __init__(self, xyg: FloatArray, magbots: IntArray, plant: Plant) -> None:
        self.xyg = xyg  # (N, K, 3)
        self.magbots = magbots
        self.spec = plant.mover
        self.radius = plant.mover.half_diagonal
        self._corners: dict[int, FloatArray] = {}

    def corners(self, k: int) -> FloatArray:
        if k not in self._corners:
            m = self.xyg[:, k]
            self._corners[k] = rectangle_corners(m[:, 0], m[:, 1], m[:, 2], self.spec)
        return self._corners[k]

    def hull_points(self, m: int, rows: IntArray) -> FloatArray:
        a, b = self.magbots[m]
        return np.concatenate([self.corners(int(a))[rows], self.corners(int(b))[rows]], axis=1)

    def magbot_circle(self, m: int) -> tuple[FloatArray, FloatArray]:
        """Centre (N, 2) and radius (N,) of a circle around MagBot m's footprint."""
        a, b = self.magbots[m]
        pa, pb = self.xyg[:, a, :2], self.xyg[:, b, :2]
        centre = 0.5 * (pa + pb)
        return centre, 0.5 * np.hypot(*(pb - pa).T) + self.radius


def _rows_to_test(lower: FloatArray, need: float, mask: BoolArray | None) -> IntArray:
    """Rows (where ``mask`` holds) whose lower bound on the gap is within ``need``: they need the exact test."""
    valid = np.ones(lower.shape[0], dtype=bool) if mask is None else mask
    if not valid.any():
        return np.zeros(0, dtype=np.intp)
    return np.nonzero(valid & (lower <= need + _EPS))[0]


def check_clearance(xyg: FloatArray, magbots: IntArray, coupled: BoolArray, plant: Plant) -> ClearanceResult:
    """Clearance over every row of (N, K, 3) mover x, y, gamma with (M, 2) MagBot pairs coupled (N, M).

    Returns the earliest violation (or None) and the closest approach of two different bodies.
    """
    n, k = xyg.shape[0], xyg.shape[1]
    bodies = _Bodies(xyg, magbots, plant)
    clearance = plant.mover_clearance
    own_pair = {tuple(sorted((int(a), int(b)))) for a, b in magbots}
    violation: ClearanceFinding | None = None
    closest: ClearanceFinding | None = None

    def consider(
        row_gaps: FloatArray,
        rows: IntArray,
        need: float,
        first: str,
        second: str,
        movers: tuple[int, ...],
        distinct: bool,
    ) -> None:
        nonlocal violation, closest
        if rows.size == 0:
            return
        bad = row_gaps < need - _EPS
        if bad.any():
            i = int(np.argmax(bad))
            row = int(rows[i])
            if violation is None or row < violation.row:
                violation = ClearanceFinding(row, float(row_gaps[i]), need, first, second, movers)
        if distinct:
            i = int(np.argmin(row_gaps))
            if closest is None or row_gaps[i] < closest.gap:
                closest = ClearanceFinding(int(rows[i]), float(row_gaps[i]), need, first, second, movers)

    def exact(
        lower: FloatArray,
        need: float,
        gap_of: object,
        mask: BoolArray | None,
        first: str,
        second: str,
        movers: tuple[int, ...],
        distinct: bool,
    ) -> None:
        rows = _rows_to_test(lower, need, mask)
        if distinct:
            # the closest approach: the exact gap where the lower bound is smallest, then every row that could beat it
            valid = np.ones(n, dtype=bool) if mask is None else mask
            if valid.any():
                r0 = int(np.argmin(np.where(valid, lower, np.inf)))
                g0 = float(gap_of(np.array([r0]))[0])  # type: ignore[operator]
                rows = np.union1d(rows, np.nonzero(valid & (lower <= g0 + _EPS))[0])
        if rows.size:
            consider(gap_of(rows), rows, need, first, second, movers, distinct)  # type: ignore[operator]

    # movers against movers
    for a in range(k):
        for b in range(a + 1, k):
            same = (a, b) in own_pair
            need = 0.0 if same else clearance
            centre = np.hypot(xyg[:, b, 0] - xyg[:, a, 0], xyg[:, b, 1] - xyg[:, a, 1])
            lower = centre - 2.0 * bodies.radius

            def gap_ab(rows: IntArray, a: int = a, b: int = b) -> FloatArray:
                return polygon_gap(
                    bodies.corners(a)[rows], RECTANGLE_SEGMENTS, bodies.corners(b)[rows], RECTANGLE_SEGMENTS
                )

            exact(lower, need, gap_ab, None, _label(a), _label(b), (a, b), not same)
    # riding MagBots against the other movers and against each other
    hull = hull_segments()
    m_count = magbots.shape[0]
    for m in range(m_count):
        riding = coupled[:, m]
        if not riding.any():
            continue
        centre_m, radius_m = bodies.magbot_circle(m)
        pair = (int(magbots[m, 0]), int(magbots[m, 1]))
        for j in range(k):
            if j in pair:
                continue
            lower = np.hypot(*(xyg[:, j, :2] - centre_m).T) - radius_m - bodies.radius

            def gap_mj(rows: IntArray, m: int = m, j: int = j) -> FloatArray:
                return polygon_gap(bodies.hull_points(m, rows), hull, bodies.corners(j)[rows], RECTANGLE_SEGMENTS)

            exact(lower, clearance, gap_mj, riding, f"MagBot {m}", _label(j), (*pair, j), True)
        for m2 in range(m + 1, m_count):
            both = riding & coupled[:, m2]
            if not both.any():
                continue
            centre_2, radius_2 = bodies.magbot_circle(m2)
            lower = np.hypot(*(centre_2 - centre_m).T) - radius_m - radius_2

            def gap_mm(rows: IntArray, m: int = m, m2: int = m2) -> FloatArray:
                return polygon_gap(bodies.hull_points(m, rows), hull, bodies.hull_points(m2, rows), hull)

            pair2 = (int(magbots[m2, 0]), int(magbots[m2, 1]))
            exact(lower, clearance, gap_mm, both, f"MagBot {m}", f"MagBot {m2}", (*pair, *pair2), True)
    return ClearanceResult(violation, closest)
