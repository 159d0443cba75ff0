"""Draw a :class:`~magbot6d.view.scene.CellScene` in viser.

Every geom is drawn as an instance of a few *batched* meshes, one per shape: a unit box and a unit sphere scaled
per instance to MuJoCo's sizes, and one exact low-poly mesh per capsule/cylinder size
(:mod:`magbot6d.view.shapes`; MuJoCo's radius ``size[0]`` and half-length ``size[1]``, axis z; scaling would
squash their caps). The static bodies (tiles, stations) are their own batches, drawn once. A state update sends
one array of positions and one of orientations per moving batch (the geoms' world poses from
``mj_kinematics``), instead of a message per body: 16 movers and 2 MagBots are 3 moving batches, and the browser
draws the whole cell in a handful of draw calls. Mesh geoms (none in today's scenes) are drawn one by one at their
pose when the drawing is made.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Final

import mujoco
import numpy as np
import viser
from numpy.typing import NDArray

from magbot6d.view import shapes
from magbot6d.view.scene import CellScene, Geom

FloatArray = NDArray[np.float64]

WARNING_RGB = (230, 40, 40)
"""Colour of a MagBot whose pose is outside its workspace."""
GHOST_RGB = (90, 200, 255)
"""Colour of the set-pose ghost."""
GHOST_OPACITY = 0.35
MATERIAL: Final = "toon5"
"""viser's toon material (three.js ``MeshToonMaterial``: diffuse light in 5 steps) instead of its physically based
``standard``: in software WebGL (a browser without a GPU) it costs about a fifth less CPU a frame, and every batch
shares one shader program (flat shading, which the boxes had, is a program of its own in three.js; the boxes' own
vertices on each face give them flat normals instead). On these flat-coloured parts the two look alike
(docs/view.md)."""


def _rgb(rgba: tuple[float, float, float, float]) -> tuple[int, int, int]:
    return (round(255 * rgba[0]), round(255 * rgba[1]), round(255 * rgba[2]))


@dataclass
class _Batch:
    """One batched mesh: the geoms it draws (model ids), their owners and own colours."""

    handle: viser.BatchedMeshHandle
    geom_ids: NDArray[np.intp]
    owners: tuple[str, ...]
    colours: NDArray[np.uint8]
    """(N, 3) each instance's own colour."""


def _unit_mesh(kind: int, geom: Geom) -> tuple[np.ndarray, np.ndarray, bool]:
    """(vertices, faces, scaled) of the mesh drawing ``geom``: unit shapes are scaled per instance."""
    if kind == mujoco.mjtGeom.mjGEOM_BOX:
        return (*shapes.box(), True)  # half-sizes 1: scaled by MuJoCo's size
    if kind in (mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
        return (*shapes.sphere(), True)
    radius, half = geom.size[0], geom.size[1]
    if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
        return (*shapes.capsule(radius, half), False)
    return (*shapes.cylinder(radius, half), False)


def quat_multiply(a: FloatArray, b: FloatArray) -> FloatArray:
    """Hamilton products of (N, 4) quaternions (w, x, y, z), row by row."""
    aw, ax, ay, az = a[:, 0], a[:, 1], a[:, 2], a[:, 3]
    bw, bx, by, bz = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
    return np.stack(
        [
            aw * bw - ax * bx - ay * by - az * bz,
            aw * bx + ax * bw + ay * bz - az * by,
            aw * by - ax * bz + ay * bw + az * bx,
            aw * bz + ax * by - ay * bx + az * bw,
        ],
        axis=1,
    )


def _shape_key(geom: Geom) -> tuple[object, ...] | None:
    kind = geom.kind
    if kind in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_SPHERE, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
        return (kind,)
    if kind in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
        return (kind, round(geom.size[0], 9), round(geom.size[1], 9))
    return None  # mesh geoms are drawn one by one (none move in the cell's scenes today)


def _scales(kind: int, geom: Geom) -> tuple[float, float, float]:
    if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
        return (geom.size[0],) * 3
    if kind in (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_ELLIPSOID):
        return geom.size
    return (1.0, 1.0, 1.0)


class SceneDrawing:
    """The geoms of ``scene`` under ``root`` in ``server``'s scene.

    Args:
        ghost: draw only the moving geoms, translucent, in one colour (the set pose beside the actual one).
    """

    def __init__(self, server: viser.ViserServer, scene: CellScene, root: str, *, ghost: bool = False) -> None:
        self._server = server
        self.scene = scene
        self.ghost = ghost
        self.batches: list[_Batch] = []
        self._visible = True
        self._tinted: dict[str, tuple[int, int, int] | None] = {}
        groups: dict[tuple[object, ...], list[tuple[Geom, str]]] = {}
        fixed: dict[tuple[object, ...], list[tuple[Geom, str]]] = {}
        mujoco.mj_kinematics(scene.model, scene.data)
        for body in scene.bodies:
            for geom in body.geoms:
                key = _shape_key(geom)
                if key is not None and (body.moving or not ghost):
                    (groups if body.moving else fixed).setdefault(key, []).append((geom, body.owner))
                elif not ghost:
                    self._add_static(f"{root}/{body.owner}/g{geom.geom_id}", geom)
        xpos, xquat = self._geom_poses()
        for n, members in enumerate(groups.values()):
            self.batches.append(self._add_batch(f"{root}/batch{n}", members, xpos, xquat))
        # the tiles and stations: batched too (one draw call per shape), drawn once and never updated
        self.fixed = [
            self._add_batch(f"{root}/fixed{n}", members, xpos, xquat) for n, members in enumerate(fixed.values())
        ]

    # ------------------------------------------------------------------ building
    def _geom_poses(self) -> tuple[FloatArray, FloatArray]:
        # a geom's world orientation: its body's (mj_kinematics) times its own in the body (the compiled model's)
        model, data = self.scene.model, self.scene.data
        quat = quat_multiply(np.asarray(data.xquat)[model.geom_bodyid], np.asarray(model.geom_quat))
        return np.asarray(data.geom_xpos, dtype=float), quat

    def _add_batch(self, name: str, members: list[tuple[Geom, str]], xpos: FloatArray, xquat: FloatArray) -> _Batch:
        first = members[0][0]
        vertices, faces, scaled = _unit_mesh(first.kind, first)
        ids = np.array([g.geom_id for g, _ in members], dtype=np.intp)
        colours = np.array([GHOST_RGB if self.ghost else _rgb(g.rgba) for g, _ in members], dtype=np.uint8)
        scales = np.array([_scales(g.kind, g) for g, _ in members], dtype=float) if scaled else None
        handle = self._server.scene.add_batched_meshes_simple(
            name,
            vertices,
            faces,
            batched_wxyzs=xquat[ids],
            batched_positions=xpos[ids],
            batched_scales=scales,
            batched_colors=colours,
            opacity=GHOST_OPACITY if self.ghost else None,
            material=MATERIAL,
            cast_shadow=False,
            receive_shadow=False,
            lod="off",
        )
        return _Batch(handle, ids, tuple(o for _, o in members), colours)

    def _add_static(self, name: str, geom: Geom) -> None:
        """A geom drawn once at its world pose now (the tiles, a station's parts; a moving mesh geom, none today)."""
        scene = self._server.scene
        colour = _rgb(geom.rgba)
        opacity = None if geom.rgba[3] >= 1.0 else geom.rgba[3]
        xpos, xquat = self._geom_poses()
        position, quat = xpos[geom.geom_id], xquat[geom.geom_id]
        sx, sy, sz = geom.size
        if geom.kind == mujoco.mjtGeom.mjGEOM_BOX:
            scene.add_box(
                name,
                color=colour,
                dimensions=(2 * sx, 2 * sy, 2 * sz),
                opacity=opacity,
                material=MATERIAL,
                position=position,
                wxyz=quat,
            )
        elif geom.kind == mujoco.mjtGeom.mjGEOM_MESH and geom.mesh is not None:
            scene.add_mesh_simple(
                name,
                geom.mesh[0],
                geom.mesh[1],
                color=colour,
                opacity=opacity,
                material=MATERIAL,
                position=position,
                wxyz=quat,
            )
        else:
            vertices, faces, scaled = _unit_mesh(geom.kind, geom)
            if scaled:
                vertices = vertices * np.asarray(_scales(geom.kind, geom))
            scene.add_mesh_simple(
                name, vertices, faces, color=colour, opacity=opacity, material=MATERIAL, position=position, wxyz=quat
            )

    # ------------------------------------------------------------------ updating
    def update(self) -> None:
        """Send the geoms' world poses as the scene's data holds them now (after :meth:`CellScene.pose`)."""
        xpos, xquat = self._geom_poses()
        for batch in self.batches:
            batch.handle.batched_positions = xpos[batch.geom_ids].astype(np.float32)
            batch.handle.batched_wxyzs = xquat[batch.geom_ids].astype(np.float32)

    def geom_pose(self, geom_id: int) -> tuple[FloatArray, FloatArray]:
        """The pose last sent to the browser for a moving geom: position (3,) and quaternion (4,)."""
        for batch in self.batches:
            hits = np.nonzero(batch.geom_ids == geom_id)[0]
            if hits.size:
                i = int(hits[0])
                return (
                    np.asarray(batch.handle.batched_positions[i], dtype=float),
                    np.asarray(batch.handle.batched_wxyzs[i], dtype=float),
                )
        raise KeyError(f"geom {geom_id} is not a moving geom of this drawing")

    def tint(self, owners: Iterable[str], colour: tuple[int, int, int] | None) -> None:
        """Paint every geom of ``owners`` in ``colour``, or back in its own colour (None); sends only changes."""
        wanted = {o: colour for o in owners if self._tinted.get(o) != colour}
        if not wanted:
            return
        self._tinted.update(wanted)
        self.paint(lambda owner, _geom: self._tinted.get(owner))

    def paint(self, colour_of: Callable[[str, int], tuple[int, int, int] | None]) -> None:
        """Colour each instance by ``colour_of(owner, geom_id)`` (None: its own colour)."""
        for batch in self.batches:
            colours = batch.colours.copy()
            for i, (owner, gid) in enumerate(zip(batch.owners, batch.geom_ids, strict=True)):
                c = colour_of(owner, int(gid))
                if c is not None:
                    colours[i] = c
            if not np.array_equal(colours, np.asarray(batch.handle.batched_colors).reshape(colours.shape)):
                batch.handle.batched_colors = colours

    @property
    def visible(self) -> bool:
        return self._visible

    def set_visible(self, visible: bool) -> None:
        if visible == self._visible:
            return
        self._visible = visible
        for batch in self.batches:
            batch.handle.visible = visible
