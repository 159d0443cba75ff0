"""Low-poly triangle meshes of MuJoCo's primitive geoms, made with numpy (the viewer's batched meshes).

The browser draws every mover and MagBot part from these, so they are kept small: a box is 12 triangles, a
sphere 112, a capsule 128, a cylinder 32. They are made here rather than with a mesh library because the
viewer's start-up pays for every import before its first frame (trimesh alone took a third of a second).

Conventions are MuJoCo's: a box has half-sizes, a capsule and a cylinder lie along z with radius ``r`` and
half-length ``h`` of the cylindrical part; faces are counter-clockwise seen from outside.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
Faces = NDArray[np.int32]

SEGMENTS = 8
"""Around the axis of a sphere, capsule or cylinder."""
RINGS = 4
"""Latitude rings of a hemisphere (a sphere has twice as many bands)."""


def box() -> tuple[FloatArray, Faces]:
    """The box of half-sizes 1 (scale it by MuJoCo's size): 12 triangles on 24 vertices, four per face, so the
    normals the browser computes per vertex are the faces' own (flat faces, sharp edges, whatever the material)."""
    corners = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)])
    quads = ((0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3))
    vertices = corners[np.array(quads).ravel()]
    faces = [(4 * q, 4 * q + 1, 4 * q + 2) for q in range(6)] + [(4 * q, 4 * q + 2, 4 * q + 3) for q in range(6)]
    return vertices, np.array(faces, dtype=np.int32)


def _revolve(profile: FloatArray) -> tuple[FloatArray, Faces]:
    """A closed surface of revolution about z from ``profile`` (n, 2) of (radius, z), top to bottom; the first
    and last points lie on the axis (the poles)."""
    angles = np.linspace(0.0, 2.0 * np.pi, SEGMENTS, endpoint=False)
    ring = profile[1:-1]
    rings = np.stack(
        [
            np.outer(ring[:, 0], np.cos(angles)),
            np.outer(ring[:, 0], np.sin(angles)),
            np.repeat(ring[:, 1:2], SEGMENTS, axis=1),
        ],
        axis=-1,
    ).reshape(-1, 3)
    top, bottom = 0, len(rings) + 1
    vertices = np.vstack([[0.0, 0.0, profile[0, 1]], rings, [0.0, 0.0, profile[-1, 1]]])
    faces: list[tuple[int, int, int]] = []
    for j in range(SEGMENTS):
        k = (j + 1) % SEGMENTS
        faces.append((top, 1 + j, 1 + k))
        last = 1 + (len(ring) - 1) * SEGMENTS
        faces.append((bottom, last + k, last + j))
        for i in range(len(ring) - 1):
            a, b = 1 + i * SEGMENTS + j, 1 + i * SEGMENTS + k
            c, d = a + SEGMENTS, b + SEGMENTS
            faces += [(a, c, b), (b, c, d)]
    return vertices, np.array(faces, dtype=np.int32)


def _hemisphere_profile(radius: float, z0: float, upper: bool) -> FloatArray:
    """(radius, z) from the pole to the equator of a hemisphere (upper) or back (lower), poles excluded at the
    equator's end."""
    theta = np.linspace(0.0, 0.5 * np.pi, RINGS + 1)  # 0 at the pole
    points = np.stack([radius * np.sin(theta), radius * np.cos(theta)], axis=1)
    if upper:
        return points + np.array([0.0, z0])
    return (points * np.array([1.0, -1.0]) + np.array([0.0, -z0]))[::-1]


def sphere() -> tuple[FloatArray, Faces]:
    """The unit sphere (scale it by the radius, or by an ellipsoid's three sizes)."""
    upper = _hemisphere_profile(1.0, 0.0, True)
    lower = _hemisphere_profile(1.0, 0.0, False)
    return _revolve(np.vstack([upper, lower[1:]]))


def capsule(radius: float, half_length: float) -> tuple[FloatArray, Faces]:
    """A capsule along z: a cylinder of ``radius`` and ``half_length`` with a hemisphere on each end."""
    upper = _hemisphere_profile(radius, half_length, True)
    lower = _hemisphere_profile(radius, half_length, False)
    return _revolve(np.vstack([upper, lower]))


def cylinder(radius: float, half_length: float) -> tuple[FloatArray, Faces]:
    """A closed cylinder along z (the caps share their rim with the side: smooth-shaded edges are soft)."""
    h = half_length
    return _revolve(np.array([[0.0, h], [radius, h], [radius, -h], [0.0, -h]]))
