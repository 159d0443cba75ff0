"""Footprints on the tiles as convex polygons, and the signed gap between them, vectorised over samples.

A mover's footprint is its turned rectangle (:class:`~magbot6d.geometry.MoverSpec` size, yaw gamma). A MagBot's
footprint, while it rides on its movers, is the convex hull of its two movers' footprints: its links and
platform stand above the space between them.

The gap between two convex polygons given as point sets is exact without building the hulls:

* they are apart iff some axis separates their projections; the normals of all segments between the points
  include the hull edges' normals, so testing them all finds a separating axis whenever there is one (and an
  extra axis never separates sets that touch);
* apart, their distance is the smallest distance from a vertex of one to a segment of the other: the closest
  pair of two disjoint convex polygons is a vertex and an edge, and every extra segment lies inside the hull, so
  it is never closer than the hull's boundary.

Overlapping, the gap is minus the smallest overlap of the projections over the tested axes (a penetration
depth, reported for the message; the sign is what the guard decides on).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from magbot6d.footprints import _corners
from magbot6d.geometry import MoverSpec

FloatArray = NDArray[np.float64]
IntArray = NDArray[np.intp]

RECTANGLE_SEGMENTS: IntArray = np.array([[0, 1], [1, 2], [2, 3], [3, 0]], dtype=np.intp)
"""Edges of a footprint's four corners (counter-clockwise)."""

_CHUNK = 4096
"""Samples per vectorised block (bounds the temporary arrays to a few MB)."""


@lru_cache(maxsize=1)
def hull_segments() -> IntArray:
    """Segments of a MagBot footprint's eight points (corners 0-3 of one mover, 4-7 of the other): both
    rectangles' edges and every bridge between them, a superset of the hull's edges."""
    bridges = [[i, 4 + j] for i in range(4) for j in range(4)]
    return np.array([*RECTANGLE_SEGMENTS.tolist(), *(RECTANGLE_SEGMENTS + 4).tolist(), *bridges], dtype=np.intp)


def rectangle_corners(x: FloatArray, y: FloatArray, gamma: FloatArray, spec: MoverSpec) -> FloatArray:
    """(N, 4, 2) corners of N mover footprints at (x, y, gamma), counter-clockwise, m (the tile checks' own)."""
    return _corners(x, y, gamma, spec)


def _separation(p: FloatArray, q: FloatArray, starts: FloatArray, edges: FloatArray) -> FloatArray:
    """(N,) the largest gap between the projections of p (N, P, 2) and q (N, Q, 2) on the normals of the given
    segments (N, S, 2): > 0 means some axis separates them."""
    normal = np.stack([-edges[..., 1], edges[..., 0]], axis=-1)
    length = np.linalg.norm(normal, axis=-1, keepdims=True)
    normal = normal / np.where(length > 1e-15, length, 1.0)
    proj_p = np.einsum("npd,nsd->nps", p, normal)
    proj_q = np.einsum("nqd,nsd->nqs", q, normal)
    gap = np.maximum(proj_q.min(axis=1) - proj_p.max(axis=1), proj_p.min(axis=1) - proj_q.max(axis=1))
    gap = np.where(length[..., 0] > 1e-15, gap, -np.inf)  # a degenerate segment has no normal
    return np.asarray(gap.max(axis=1), dtype=float)


def _vertex_segment_distance(points: FloatArray, starts: FloatArray, edges: FloatArray) -> FloatArray:
    """(N,) smallest distance from points (N, P, 2) to segments start + t edge (N, S, 2), t in [0, 1]."""
    rel = points[:, :, None, :] - starts[:, None, :, :]
    sq = np.sum(edges * edges, axis=-1)[:, None, :]
    t = np.clip(np.sum(rel * edges[:, None, :, :], axis=-1) / np.where(sq > 0.0, sq, 1.0), 0.0, 1.0)
    closest = rel - t[..., None] * edges[:, None, :, :]
    return np.asarray(np.sqrt(np.min(np.sum(closest * closest, axis=-1), axis=(1, 2))), dtype=float)


def polygon_gap(p: FloatArray, seg_p: IntArray, q: FloatArray, seg_q: IntArray) -> FloatArray:
    """(N,) signed gap between convex polygons with points p (N, P, 2) and q (N, Q, 2), m: the distance where
    they are apart, minus a penetration depth where they overlap (see the module docstring)."""
    n = p.shape[0]
    out = np.empty(n)
    for lo in range(0, n, _CHUNK):
        hi = min(lo + _CHUNK, n)
        pp, qq = p[lo:hi], q[lo:hi]
        sp, ep = pp[:, seg_p[:, 0]], pp[:, seg_p[:, 1]] - pp[:, seg_p[:, 0]]
        sq, eq = qq[:, seg_q[:, 0]], qq[:, seg_q[:, 1]] - qq[:, seg_q[:, 0]]
        sep = np.maximum(_separation(pp, qq, sp, ep), _separation(pp, qq, sq, eq))
        gap = sep.copy()
        apart = sep > 0.0
        if apart.any():
            i = np.nonzero(apart)[0]
            gap[i] = np.minimum(
                _vertex_segment_distance(pp[i], sq[i], eq[i]), _vertex_segment_distance(qq[i], sp[i], ep[i])
            )
        out[lo:hi] = gap
    return out
