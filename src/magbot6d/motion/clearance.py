"""Clearance between the bodies of a cell, sample by sample: movers apart, MagBots' footprints kept free.

Part of the one guard (:func:`magbot6d.motion.guard.check_plan`). For every row of a plan:

* two movers of one MagBot must not overlap (they are joined by its links, so no clearance is asked of them);
  in a plan where MagBots change movers (a pick-up by other movers), only while one rides on them: in the other
  rows they are free movers and keep the clearance;
* any other two movers keep ``Plant.mover_clearance`` between their footprints;
* while a MagBot rides on its movers, its footprint (the convex hull of its movers' footprints,
  :mod:`magbot6d.cell.footprints`) keeps that clearance from every other mover and from every other riding
  MagBot's footprint.

The smallest clearance between two different bodies, where it occurs and between which, is reported for the
check's summary. Every result is the exact polygon gap's (:func:`~magbot6d.cell.footprints.polygon_gap`), but
that test runs only where a cascade of conservative lower bounds (:mod:`magbot6d.motion.clearance_bodies`)
cannot decide, so ten movers over a minute at 1 kHz are checked in well under a tenth of a second:

1. axis-aligned boxes over blocks of rows, then bounding circles and boxes row by row in the blocks that come
   near;
2. where two riding MagBots' footprints contain two other bodies (one of them, or one mover of each), those
   bodies are at least as far apart as the footprints: there they start from the MagBots' bound;
3. the oriented-box separating-axis bound where these come near: within the clearance, or for the summary
   within the smallest gap known so far (each pair's exact gap at its smallest bound, a cheap upper bound);
4. the exact test only on the rows whose bound is within the clearance (earliest row first, stopping at the
   first violation) and, for the summary, in order of increasing bound over all pairs until the next bound
   exceeds the smallest gap found. On a tie the first pair is named (mover pairs, then each riding MagBot
   against the movers and the later MagBots), for the summary then the earliest row.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.footprints import polygon_gap
from magbot6d.geometry import Plant
from magbot6d.motion.clearance_bodies import BLOCK, Body, Movers, block_bound, box_bound, cheap_bound

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]
IntArray = NDArray[np.intp]

_EPS = 1e-9
"""Slack on footprint tests, m (as :mod:`magbot6d.workspace`); also the margin between a bound and a gap."""
_VIOLATION_BLOCK = 1024
"""Candidate rows per exact block while looking for the first violation."""
_CLOSEST_BLOCK = 256
"""Candidates in the first exact block of the closest-approach search (doubling after each)."""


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


@dataclass(eq=False)
class _Pair:
    """Two bodies checked against each other on the rows of ``mask`` (None: every row)."""

    a: Body
    b: Body
    need: float
    distinct: bool
    """Two different bodies (not the two movers of one MagBot): counted for the closest approach."""
    mask: BoolArray | None
    movers: tuple[int, ...]
    parent: _Pair | None = None
    """Two riding MagBots whose footprints contain a and b (where both ride), if any."""
    rows: IntArray = field(init=False)
    """The rows whose lower bound comes within the gap that matters (the rest need no exact test) ..."""
    lower: FloatArray = field(init=False)
    """... and that bound (proving the gap where it is positive)."""

    def limit(self, best: float) -> float:
        """The largest bound that still needs the exact test: the need, or for the summary the smallest gap
        known so far (``best``), plus the slack."""
        return (max(best, self.need) if self.distinct else self.need) + _EPS

    def gaps(self, rows: IntArray) -> FloatArray:
        """The exact signed gaps at the given rows."""
        return polygon_gap(self.a.points(rows), self.a.segments, self.b.points(rows), self.b.segments)

    def finding(self, row: int, gap: float) -> ClearanceFinding:
        return ClearanceFinding(row, gap, self.need, self.a.name, self.b.name, self.movers)


def _pairs(
    fleet: Movers, magbots: IntArray, coupled: BoolArray, clearance: float, apart_when_uncoupled: bool = False
) -> list[_Pair]:
    """Every pair to check, in the order that names a finding on a tie (mover pairs, then each riding MagBot
    against the movers and the later MagBots)."""
    k = fleet.x.shape[0]
    movers = [Body(f"mover{j + 1}", (j,), fleet) for j in range(k)]
    pair_of = [(int(a), int(b)) for a, b in magbots]
    hulls = [Body(f"MagBot {m}", pair_of[m], fleet) for m in range(len(pair_of))]
    magbot_of: dict[int, int] = {}
    for m, (a, b) in enumerate(pair_of):
        magbot_of.setdefault(a, m)
        magbot_of.setdefault(b, m)
    own = {tuple(sorted(p)) for p in pair_of}
    both: dict[tuple[int, int], _Pair] = {}  # riding MagBots against each other
    for m in range(len(pair_of)):
        for m2 in range(m + 1, len(pair_of)):
            mask = coupled[:, m] & coupled[:, m2]
            if mask.any():
                both[m, m2] = _Pair(hulls[m], hulls[m2], clearance, True, mask, (*pair_of[m], *pair_of[m2]))

    def container(m: int | None, m2: int | None) -> _Pair | None:
        return None if m is None or m2 is None or m == m2 else both.get((min(m, m2), max(m, m2)))

    out: list[_Pair] = []
    for a in range(k):
        for b in range(a + 1, k):
            same = (a, b) in own
            parent = None if same else container(magbot_of.get(a), magbot_of.get(b))
            if not same:
                out.append(_Pair(movers[a], movers[b], clearance, True, None, (a, b), parent))
                continue
            # joined by a MagBot's links; in a plan where MagBots change movers, only while one rides on them
            riding = np.ones(coupled.shape[0], dtype=bool)
            if apart_when_uncoupled:
                riding[:] = False
                for m, pair in enumerate(pair_of):
                    if tuple(sorted(pair)) == (a, b):
                        riding |= coupled[:, m]
            out.append(_Pair(movers[a], movers[b], 0.0, False, None if riding.all() else riding, (a, b)))
            if not riding.all():
                out.append(_Pair(movers[a], movers[b], clearance, True, ~riding, (a, b)))
    for m, pair in enumerate(pair_of):
        riding = coupled[:, m]
        if not riding.any():
            continue
        for j in range(k):
            if j not in pair:
                parent = container(m, magbot_of.get(j))
                out.append(_Pair(hulls[m], movers[j], clearance, True, riding, (*pair, j), parent))
        out.extend(both[m, m2] for m2 in range(m + 1, len(pair_of)) if (m, m2) in both)
    return out


def _coarse(pair: _Pair, n: int) -> FloatArray:
    """The block bound of a pair that inherits none (+inf on blocks without a row to check)."""
    coarse = block_bound(pair.a, pair.b)
    if pair.mask is not None:
        coarse[~np.logical_or.reduceat(pair.mask, np.arange(0, n, BLOCK))] = np.inf
    return coarse


def _rows_of(pair: _Pair, blocks: IntArray, n: int) -> IntArray:
    """The rows to check of the given blocks."""
    rows = (blocks[:, None] * BLOCK + np.arange(BLOCK)).ravel()
    rows = rows[rows < n]
    return rows if pair.mask is None else rows[pair.mask[rows]]


def _bound_root(pair: _Pair, n: int, coarse: FloatArray, best: float) -> None:
    """Bound a pair that inherits none: the cheap bound on the rows of the blocks that come within the limit."""
    rows = _rows_of(pair, np.nonzero(coarse <= pair.limit(best))[0], n)
    _refine(pair, rows, cheap_bound(pair.a, pair.b, rows), best)


def _bound_child(pair: _Pair, n: int, best: float) -> tuple[IntArray, FloatArray]:
    """The rows (and bounds) that come within the limit: the parent's near rows where it applies (bounded
    already), the cheap bound's on the pair's other rows."""
    parent = pair.parent
    assert parent is not None
    limit = pair.limit(best)
    keep = parent.lower <= limit
    if pair.mask is not None:
        keep &= pair.mask[parent.rows]
    rows, lower = parent.rows[keep], parent.lower[keep]
    own = np.ones(n, dtype=bool) if pair.mask is None else pair.mask.copy()
    if parent.mask is not None:
        own &= ~parent.mask
        if own.any():
            others = np.nonzero(own)[0]
            bound = cheap_bound(pair.a, pair.b, others)
            near = bound <= limit
            rows, lower = np.concatenate([rows, others[near]]), np.concatenate([lower, bound[near]])
    return rows, lower


def _refine(pair: _Pair, rows: IntArray, lower: FloatArray, best: float) -> None:
    """Keep the rows whose bound comes within the limit, with the box bound too (see the module docstring)."""
    limit = pair.limit(best)
    near = lower <= limit
    rows, lower = rows[near], lower[near]
    if rows.size:
        lower = np.maximum(lower, box_bound(pair.a, pair.b, rows))
        near = lower <= limit
        rows, lower = rows[near], lower[near]
    pair.rows, pair.lower = rows, lower


def _smallest_known(pairs: list[_Pair], coarse: list[FloatArray] | None = None, n: int = 0) -> float:
    """An exact gap at least as small as the closest approach, to stop the bounds early: the smallest of each
    distinct pair's at its row of smallest bound (of its bounded rows, or with ``coarse`` block bounds, of its
    block of smallest bound)."""
    best = np.inf
    for i, pair in enumerate(pairs):
        if not pair.distinct:
            continue
        if coarse is None:
            rows, lower = pair.rows, pair.lower
        else:
            block = int(np.argmin(coarse[i]))
            rows = _rows_of(pair, np.array([block]), n) if np.isfinite(coarse[i][block]) else np.zeros(0, np.intp)
            lower = cheap_bound(pair.a, pair.b, rows)
        if lower.size:
            best = min(best, float(pair.gaps(rows[[int(np.argmin(lower))]])[0]))
    return best


def _candidates(pairs: list[_Pair], limit: float | None) -> tuple[IntArray, IntArray, FloatArray]:
    """(pair index, row, bound) of every near row whose bound is within the limit (None: its pair's need plus
    the slack); a bound <= 0, which proves nothing, as -inf."""
    index, rows, bounds = [], [], []
    for i, pair in enumerate(pairs):
        near = pair.lower <= (pair.need + _EPS if limit is None else limit)
        index.append(np.full(int(near.sum()), i, dtype=np.intp))
        rows.append(pair.rows[near])
        bounds.append(pair.lower[near])
    if not rows:
        return np.zeros(0, np.intp), np.zeros(0, np.intp), np.zeros(0)
    bound = np.concatenate(bounds)
    return np.concatenate(index), np.concatenate(rows), np.where(bound > 0.0, bound, -np.inf)


def _exact(pairs: list[_Pair], index: IntArray, rows: IntArray) -> FloatArray:
    """Exact gaps of the (pair index, row) entries, pair by pair."""
    gaps = np.empty(index.size)
    for i in np.unique(index):
        sel = np.nonzero(index == i)[0]
        gaps[sel] = pairs[int(i)].gaps(rows[sel])
    return gaps


def _first_violation(pairs: list[_Pair]) -> ClearanceFinding | None:
    """The earliest row (on a tie the first pair) whose exact gap is below its pair's need."""
    index, rows, _ = _candidates(pairs, None)
    order = np.lexsort((index, rows))
    index, rows = index[order], rows[order]
    for lo in range(0, index.size, _VIOLATION_BLOCK):
        i, r = index[lo : lo + _VIOLATION_BLOCK], rows[lo : lo + _VIOLATION_BLOCK]
        gaps = _exact(pairs, i, r)
        need = np.array([pairs[int(j)].need for j in i])
        bad = np.nonzero(gaps < need - _EPS)[0]
        if bad.size:
            first = int(bad[0])
            return pairs[int(i[first])].finding(int(r[first]), float(gaps[first]))
    return None


def _closest(pairs: list[_Pair], best: float) -> ClearanceFinding | None:
    """The smallest exact gap between two different bodies (on a tie the first pair, then the earliest row):
    candidates in order of increasing bound, until the next bound exceeds the smallest gap found."""
    distinct = [p for p in pairs if p.distinct]
    index, rows, bound = _candidates(distinct, best + _EPS)
    order = np.argsort(bound, kind="stable")
    index, rows, bound = index[order], rows[order], bound[order]
    found: tuple[float, int, int] | None = None  # (gap, pair index, row): the lexicographic minimum
    lo, size = 0, _CLOSEST_BLOCK
    while lo < index.size and bound[lo] <= (found[0] if found else best) + _EPS:
        i, r = index[lo : lo + size], rows[lo : lo + size]
        gaps = _exact(distinct, i, r)
        j = int(np.lexsort((r, i, gaps))[0])
        candidate = (float(gaps[j]), int(i[j]), int(r[j]))
        found = candidate if found is None or candidate < found else found
        lo, size = lo + size, 2 * size
    return None if found is None else distinct[found[1]].finding(found[2], found[0])


def check_clearance(
    xyg: FloatArray, magbots: IntArray, coupled: BoolArray, plant: Plant, *, apart_when_uncoupled: bool = False
) -> ClearanceResult:
    """Clearance over every row of (N, K, 3) mover x, y, gamma with (M, 2) MagBot pairs coupled (N, M).

    ``apart_when_uncoupled`` (a plan in which MagBots change movers): two movers of a pair keep the clearance in
    the rows where no MagBot rides on them (they are free movers there, e.g. before they pick one up).

    Returns the earliest violation (or None) and the closest approach of two different bodies.
    """
    n = xyg.shape[0]
    fleet = Movers(np.asarray(xyg, dtype=float), plant.mover)
    pairs = _pairs(
        fleet, np.asarray(magbots, dtype=np.intp).reshape(-1, 2), coupled, plant.mover_clearance, apart_when_uncoupled
    )
    if n == 0 or not pairs:
        return ClearanceResult(None, None)
    # bounds: the pairs that contain others (riding MagBots against each other) first, for these to inherit
    roots = [p for p in pairs if p.parent is None]
    coarse = [_coarse(p, n) for p in roots]
    best = _smallest_known(roots, coarse, n)
    for p, blocks in zip(roots, coarse, strict=True):
        _bound_root(p, n, blocks, best)
    best = min(best, _smallest_known(roots))
    for p in pairs:
        if p.parent is not None:
            _refine(p, *_bound_child(p, n, best), best)
    return ClearanceResult(_first_violation(pairs), _closest(pairs, best))
