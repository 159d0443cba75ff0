"""The viewer's low-poly primitives and geom orientations, checked against geometry and MuJoCo (no browser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("viser")
mujoco = pytest.importorskip("mujoco")

from magbot6d.cell import Cell  # noqa: E402
from magbot6d.geometry import LAB_PLANT  # noqa: E402
from magbot6d.view import shapes  # noqa: E402


def _closed_and_outward(vertices: np.ndarray, faces: np.ndarray, weld: bool = False) -> float:
    """Assert every edge is shared by exactly two faces in opposite directions; returns the signed volume.

    ``weld``: vertices at the same place count as one (a box has its own four on each face, for flat normals)."""
    welded = faces
    if weld:
        _, same = np.unique(vertices, axis=0, return_inverse=True)
        welded = same.ravel()[faces]
    directed = [(int(f[i]), int(f[(i + 1) % 3])) for f in welded for i in range(3)]
    assert len(set(directed)) == len(directed), "an edge is used twice in the same direction"
    assert all((b, a) in set(directed) for a, b in directed), "the surface has a hole"
    a, b, c = vertices[faces[:, 0]], vertices[faces[:, 1]], vertices[faces[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)  # > 0: faces wind outward


def test_the_box_is_the_cube_of_half_size_one() -> None:
    vertices, faces = shapes.box()
    assert len(faces) == 12
    assert _closed_and_outward(vertices, faces, weld=True) == pytest.approx(8.0)
    assert set(np.abs(vertices).ravel()) == {1.0}
    # each face's own vertices: the per-vertex normals the browser computes are the faces' normals
    for triangle in faces:
        a, b, c = vertices[triangle]
        normal = np.cross(b - a, c - a)
        assert np.count_nonzero(normal) == 1  # along an axis
        axis = int(np.flatnonzero(normal)[0])
        assert np.all(vertices[triangle, axis] == np.sign(normal[axis]))  # on the face it faces out of
    assert len(vertices) == 24


@pytest.mark.parametrize("radius, half", [(0.01, 0.05), (0.004, 0.0)])
def test_a_capsule_is_a_closed_surface_on_the_capsule(radius: float, half: float) -> None:
    vertices, faces = shapes.capsule(radius, half)
    volume = _closed_and_outward(vertices, faces)
    exact = math.pi * radius**2 * 2 * half + 4.0 / 3.0 * math.pi * radius**3
    assert 0.7 * exact < volume < exact  # inscribed: a bit less than the true capsule
    # every vertex on the capsule's surface: distance radius from the axis segment
    nearest = np.clip(vertices[:, 2], -half, half)
    distance = np.linalg.norm(vertices - np.stack([0 * nearest, 0 * nearest, nearest], axis=1), axis=1)
    np.testing.assert_allclose(distance, radius, atol=1e-12)
    assert vertices[:, 2].max() == pytest.approx(half + radius)


def test_the_sphere_and_the_cylinder_are_closed_and_on_their_surfaces() -> None:
    vertices, faces = shapes.sphere()
    assert 0.7 * 4.0 / 3.0 * math.pi < _closed_and_outward(vertices, faces) < 4.0 / 3.0 * math.pi
    np.testing.assert_allclose(np.linalg.norm(vertices, axis=1), 1.0, atol=1e-12)
    vertices, faces = shapes.cylinder(0.02, 0.03)
    assert 0.6 * math.pi * 0.02**2 * 0.06 < _closed_and_outward(vertices, faces) < math.pi * 0.02**2 * 0.06
    np.testing.assert_allclose(np.abs(vertices[:, 2]), 0.03, atol=1e-12)
    radial = np.linalg.norm(vertices[:, :2], axis=1)
    assert np.all((np.abs(radial - 0.02) < 1e-12) | (radial < 1e-12))


def test_the_drawn_geom_orientations_are_mujocos() -> None:
    from magbot6d.view.draw import quat_multiply
    from magbot6d.view.scene import CellScene

    scene = CellScene(Cell(LAB_PLANT, movers=3, magbots=((0, 1),)))
    movers = np.array(
        [[0.3, 0.3, 0.002, 0.01, -0.02, 0.4], [0.6, 0.4, 0.002, 0.0, 0.0, -0.3], [0.1, 0.6, 0.0, 0.0, 0.0, 2.0]]
    )
    scene.pose(movers, np.array([[0.45, 0.35, 0.24, 0.05, -0.04, 0.1]]))
    model, data = scene.model, scene.data
    quat = quat_multiply(np.asarray(data.xquat)[model.geom_bodyid], np.asarray(model.geom_quat))
    for g in range(model.ngeom):
        expected = np.zeros(4)
        mujoco.mju_mat2Quat(expected, data.geom_xmat[g])
        assert abs(float(np.dot(quat[g], expected))) == pytest.approx(1.0, abs=1e-9)  # q and -q: one rotation
