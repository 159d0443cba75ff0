"""Draw a :class:`~magbot6d.view.scene.CellScene` in viser: one scene frame per body, its geoms as children.

Each body becomes a viser frame node; its geoms hang below it at their place in the body (MuJoCo's
``geom_pos``/``geom_quat``), so a state update only moves the body frames that moved. Boxes and spheres are
viser's own primitives; capsules and cylinders are trimesh meshes of MuJoCo's sizes (half-length ``size[1]``,
radius ``size[0]``, axis z); mesh geoms send the compiled mesh.
"""

from __future__ import annotations

from collections.abc import Iterable

import mujoco
import numpy as np
import viser
from numpy.typing import NDArray

from magbot6d.view.scene import Body, CellScene, Geom

FloatArray = NDArray[np.float64]

WARNING_RGB = (230, 40, 40)
"""Colour of a MagBot whose pose is outside its workspace."""
GHOST_RGB = (90, 200, 255)
"""Colour of the set-pose ghost."""

_MOVED = 1e-7
"""A body frame is re-sent when it moved more than this (m, or quaternion components)."""


def _rgb(rgba: tuple[float, float, float, float]) -> tuple[int, int, int]:
    return (round(255 * rgba[0]), round(255 * rgba[1]), round(255 * rgba[2]))


class SceneDrawing:
    """The bodies of ``scene`` under ``root`` in ``server``'s scene.

    Args:
        ghost: draw only the moving bodies, translucent, in one colour (the set pose beside the actual one).
    """

    def __init__(self, server: viser.ViserServer, scene: CellScene, root: str, *, ghost: bool = False) -> None:
        import trimesh

        self._server = server
        self._trimesh = trimesh
        self.scene = scene
        self.ghost = ghost
        self.frames: dict[int, viser.FrameHandle] = {}
        self._geoms: dict[str, list[viser.SceneNodeHandle]] = {}
        self._colours: dict[int, tuple[int, int, int]] = {}
        self._sent_pos: dict[int, FloatArray] = {}
        self._sent_quat: dict[int, FloatArray] = {}
        for body in scene.bodies:
            if ghost and not body.moving:
                continue
            self._add_body(root, body)

    def _add_body(self, root: str, body: Body) -> None:
        frame = self._server.scene.add_frame(f"{root}/{body.owner}/b{body.body_id}", show_axes=False)
        self.frames[body.body_id] = frame
        for geom in body.geoms:
            handle = self._add_geom(f"{root}/{body.owner}/b{body.body_id}/g{geom.geom_id}", geom)
            if handle is not None:
                self._geoms.setdefault(body.owner, []).append(handle)
                self._colours[id(handle)] = _rgb(geom.rgba)

    def _add_geom(self, name: str, geom: Geom) -> viser.SceneNodeHandle | None:
        scene = self._server.scene
        colour = GHOST_RGB if self.ghost else _rgb(geom.rgba)
        opacity = 0.35 if self.ghost else (None if geom.rgba[3] >= 1.0 else geom.rgba[3])
        common = {"position": geom.position, "wxyz": geom.wxyz, "opacity": opacity}
        shadow = {"cast_shadow": not self.ghost, "receive_shadow": not self.ghost}
        sx, sy, sz = geom.size
        kind = geom.kind
        if kind == mujoco.mjtGeom.mjGEOM_BOX:
            return scene.add_box(name, color=colour, dimensions=(2 * sx, 2 * sy, 2 * sz), **common, **shadow)
        if kind == mujoco.mjtGeom.mjGEOM_SPHERE:
            return scene.add_icosphere(name, radius=sx, color=colour, subdivisions=2, **common, **shadow)
        if kind == mujoco.mjtGeom.mjGEOM_ELLIPSOID:
            return scene.add_icosphere(name, radius=1.0, color=colour, scale=(sx, sy, sz), **common, **shadow)
        if kind in (mujoco.mjtGeom.mjGEOM_CAPSULE, mujoco.mjtGeom.mjGEOM_CYLINDER):
            creation = self._trimesh.creation
            if kind == mujoco.mjtGeom.mjGEOM_CAPSULE:
                mesh = creation.capsule(height=2 * sy, radius=sx, count=[12, 12])
            else:
                mesh = creation.cylinder(radius=sx, height=2 * sy, sections=16)
            return scene.add_mesh_simple(
                name, np.asarray(mesh.vertices), np.asarray(mesh.faces), color=colour, **common, **shadow
            )
        if kind == mujoco.mjtGeom.mjGEOM_MESH and geom.mesh is not None:
            vertices, faces = geom.mesh
            return scene.add_mesh_simple(name, vertices, faces, color=colour, flat_shading=True, **common, **shadow)
        return None  # planes, height fields: not part of the cell's bodies

    def update(self, xpos: FloatArray, xquat: FloatArray) -> int:
        """Move the body frames to the bodies' world poses; returns how many frames were sent."""
        sent = 0
        for body_id, frame in self.frames.items():
            pos, quat = xpos[body_id], xquat[body_id]
            last_pos, last_quat = self._sent_pos.get(body_id), self._sent_quat.get(body_id)
            if (
                last_pos is not None
                and last_quat is not None
                and np.abs(pos - last_pos).max() < _MOVED
                and np.abs(quat - last_quat).max() < _MOVED
            ):
                continue
            frame.position = pos
            frame.wxyz = quat
            self._sent_pos[body_id] = pos.copy()
            self._sent_quat[body_id] = quat.copy()
            sent += 1
        return sent

    def body_pose(self, body_id: int) -> tuple[FloatArray, FloatArray]:
        """The pose last sent to the browser for a body: position (3,) and quaternion (4,)."""
        frame = self.frames[body_id]
        return np.asarray(frame.position, dtype=float), np.asarray(frame.wxyz, dtype=float)

    def tint(self, owners: Iterable[str], colour: tuple[int, int, int] | None) -> None:
        """Paint every geom of ``owners`` in ``colour``, or back in its own colour (None)."""
        for owner in owners:
            for handle in self._geoms.get(owner, []):
                own = GHOST_RGB if self.ghost else self._colours[id(handle)]
                target = own if colour is None else colour
                if tuple(getattr(handle, "color", target)) != target:
                    handle.color = target  # type: ignore[attr-defined]

    def set_visible(self, visible: bool) -> None:
        for frame in self.frames.values():
            frame.visible = visible
