"""The MagBot's bodies as a kinematic tree in NumPy: mass properties of the primitive parts and forward kinematics
of many configurations at once (the MuJoCo conventions of :mod:`magbot6d.mechanism.bodies`, no MuJoCo).

Mass properties are those MuJoCo derives from the same geoms (uniform density, ``inertiafromgeom``): a box of
half lengths (a, b, c) has m/3 (b^2 + c^2, a^2 + c^2, a^2 + b^2), a sphere 2/5 m r^2, a capsule a cylinder plus
two hemispheres, each part's inertia moved to the body's centre of mass by the parallel-axis theorem.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from magbot6d.mechanism.bodies import Body, Geom, Joint

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class MassProperties:
    """A body's mass (kg), centre of mass (body frame, m) and inertia tensor about it (body frame, kg m^2)."""

    mass: float
    com: FloatArray
    inertia: FloatArray


def _geom_frame(geom: Geom) -> tuple[FloatArray, FloatArray]:
    """Centre and rotation (local z along a capsule's axis) of ``geom`` in its body's frame."""
    if geom.fromto is not None:
        start, stop = np.array(geom.fromto[:3]), np.array(geom.fromto[3:])
        axis = (stop - start) / np.linalg.norm(stop - start)
        return 0.5 * (start + stop), _frame_with_z(axis)
    return np.zeros(3) if geom.pos is None else np.array(geom.pos, dtype=float), np.eye(3)


def _frame_with_z(axis: FloatArray) -> FloatArray:
    """A rotation whose third column is the unit vector ``axis`` (the inertia of a capsule is symmetric about it)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(axis, x), axis])


def geom_principal_inertia(geom: Geom) -> FloatArray:
    """(3,) inertia of ``geom`` about its centre along its own axes (a capsule's third axis along ``fromto``)."""
    m = geom.mass
    if geom.kind == "box":
        a, b, c = geom.size
        return m / 3.0 * np.array([b * b + c * c, a * a + c * c, a * a + b * b])
    if geom.kind == "sphere":
        r = geom.size[0]
        return np.full(3, 0.4 * m * r * r)
    if geom.kind == "capsule":
        if geom.fromto is None:
            raise ValueError("a capsule part is given by its fromto")
        r = geom.size[0]
        height = float(np.linalg.norm(np.subtract(geom.fromto[3:], geom.fromto[:3])))
        spheres = m * 4.0 * r / (4.0 * r + 3.0 * height)  # the two hemispheres' share of the volume
        cylinder = m - spheres
        across = cylinder * (3.0 * r * r + height * height) / 12.0
        along = cylinder * r * r / 2.0
        ball = 0.4 * spheres * r * r
        # Each hemisphere's centre of mass sits 3r/8 beyond its end of the cylinder.
        across += ball + spheres * height * (3.0 * r + 2.0 * height) / 8.0
        return np.array([across, across, along + ball])
    raise ValueError(f"unknown part kind {geom.kind!r}")


def mass_properties(body: Body) -> MassProperties:
    """The body's mass properties from its parts (a body without parts: massless)."""
    total = sum(geom.mass for geom in body.geoms)
    if total <= 0.0:
        return MassProperties(0.0, np.zeros(3), np.zeros((3, 3)))
    frames = [_geom_frame(geom) for geom in body.geoms]
    com = sum(geom.mass * centre for geom, (centre, _rot) in zip(body.geoms, frames, strict=True)) / total
    inertia = np.zeros((3, 3))
    for geom, (centre, rot) in zip(body.geoms, frames, strict=True):
        arm = centre - com
        inertia += rot @ np.diag(geom_principal_inertia(geom)) @ rot.T
        inertia += geom.mass * (float(arm @ arm) * np.eye(3) - np.outer(arm, arm))
    return MassProperties(float(total), np.asarray(com, dtype=float), inertia)


def _axis_rotation(axis: FloatArray, angle: FloatArray) -> FloatArray:
    """(N, 3, 3) rotations by ``angle`` (N,) about the unit ``axis`` (Rodrigues)."""
    c, s = np.cos(angle), np.sin(angle)
    x, y, z = axis
    cross = np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])
    outer = np.outer(axis, axis)
    return c[:, None, None] * np.eye(3) + s[:, None, None] * cross + (1.0 - c)[:, None, None] * outer


@dataclass(frozen=True, slots=True)
class Frames:
    """Forward kinematics of N configurations (world frame)."""

    rotation: FloatArray
    """(N, B, 3, 3) each body's frame."""
    origin: FloatArray
    """(N, B, 3) each body frame's origin, m."""
    com: FloatArray
    """(N, B, 3) each body's centre of mass, m."""
    joint_axis: dict[str, FloatArray]
    """(N, 3) each hinge's or slide's world axis."""
    joint_anchor: dict[str, FloatArray]
    """(N, 3) each hinge's world anchor (a point on its axis), m."""


class Chain:
    """A tree of :class:`Body` (parents first, one free root) for batched kinematics.

    ``joint_path[b]``: the joints (hinges and slides) between the root and body ``b``, ``b``'s own included: a
    change of one of them moves ``b`` rigidly about (hinge) or along (slide) that joint's axis.
    """

    def __init__(self, bodies: Sequence[Body]) -> None:
        self.bodies = tuple(bodies)
        self.names = [b.name for b in self.bodies]
        index = {name: i for i, name in enumerate(self.names)}
        self.parent = [-1 if b.parent is None else index[b.parent] for b in self.bodies]
        if self.parent[0] != -1 or self.bodies[0].joint is None or self.bodies[0].joint.kind != "free":
            raise ValueError("the first body must be the tree's free root")
        if any(p >= i for i, p in enumerate(self.parent) if i):
            raise ValueError("bodies must be listed parents first")
        self.mass_properties = [mass_properties(b) for b in self.bodies]
        self.mass = np.array([mp.mass for mp in self.mass_properties])
        self.local_com = np.array([mp.com for mp in self.mass_properties])
        self.local_inertia = np.array([mp.inertia for mp in self.mass_properties])
        paths: list[tuple[str, ...]] = []
        for i, body in enumerate(self.bodies):
            above = paths[self.parent[i]] if self.parent[i] >= 0 else ()
            own = (body.joint.name,) if body.joint is not None and body.joint.kind != "free" else ()
            paths.append(above + own)
        self.joint_path = paths
        self.joint_kind = {b.joint.name: b.joint.kind for b in self.bodies if b.joint is not None}
        # Per body, as arrays once: rotation and position in the parent, joint, its axis and position.
        self._local: list[
            tuple[FloatArray | None, FloatArray | None, Joint | None, FloatArray | None, FloatArray | None]
        ]
        self._local = [
            (
                None if b.rot is None else np.asarray(b.rot, dtype=float),
                None if b.pos is None else np.array(b.pos, dtype=float),
                b.joint,
                None if b.joint is None or b.joint.kind == "free" else np.array(b.joint.axis, dtype=float),
                None if b.joint is None or b.joint.pos is None else np.array(b.joint.pos, dtype=float),
            )
            for b in self.bodies
        ]

    def frames(self, base_position: FloatArray, base_yaw: FloatArray, joints: Mapping[str, FloatArray]) -> Frames:
        """Body frames for N configurations: the root at ``base_position`` (N, 3), level with yaw ``base_yaw``
        (N,), every other joint at ``joints[name]`` (N,)."""
        n = base_position.shape[0]
        c, s = np.cos(base_yaw), np.sin(base_yaw)
        root = np.zeros((n, 3, 3))
        root[:, 0, 0], root[:, 0, 1], root[:, 1, 0], root[:, 1, 1], root[:, 2, 2] = c, -s, s, c, 1.0
        rots: list[FloatArray] = [root]
        orgs: list[FloatArray] = [np.asarray(base_position, dtype=float)]
        axes: dict[str, FloatArray] = {}
        anchors: dict[str, FloatArray] = {}
        for i in range(1, len(self.bodies)):
            parent = self.parent[i]
            local_rot, local_pos, joint, axis, jpos = self._local[i]
            parent_rot = rots[parent]
            r0 = parent_rot if local_rot is None else _times_constant(parent_rot, local_rot)
            p0 = orgs[parent] if local_pos is None else orgs[parent] + _apply_constant(parent_rot, local_pos)
            if joint is None or axis is None:
                rots.append(r0)
                orgs.append(p0)
                continue
            main = _main_axis(axis)
            axis_w = _apply_constant(r0, axis) if main is None else r0[:, :, main] * axis[main]
            axes[joint.name] = axis_w
            value = np.asarray(joints[joint.name], dtype=float)
            if joint.kind == "slide":
                rots.append(r0)
                orgs.append(p0 + axis_w * value[:, None])
                anchors[joint.name] = p0
                continue
            anchor = p0 if jpos is None else p0 + _apply_constant(r0, jpos)
            turned = _turned(r0, axis, value)
            rots.append(turned)
            orgs.append(anchor if jpos is None else anchor - _apply_constant(turned, jpos))
            anchors[joint.name] = anchor
        rot = np.stack(rots, axis=1)
        org = np.stack(orgs, axis=1)
        com = org + matvec3(rot, self.local_com[None])
        return Frames(rot, org, com, axes, anchors)


def _main_axis(axis: FloatArray) -> int | None:
    """Index of the coordinate axis ``axis`` is (+-), or None."""
    main = np.flatnonzero(np.abs(axis) == 1.0)
    return int(main[0]) if len(main) == 1 and np.count_nonzero(axis) == 1 else None


def _times_constant(rotation: FloatArray, constant: FloatArray) -> FloatArray:
    """(N, 3, 3) rotation @ (3, 3) constant, as one matrix product."""
    out: FloatArray = (rotation.reshape(-1, 3) @ constant).reshape(rotation.shape)
    return out


def _apply_constant(rotation: FloatArray, vector: FloatArray) -> FloatArray:
    """(N, 3, 3) rotation @ (3,) constant vector, as one matrix-vector product."""
    out: FloatArray = (rotation.reshape(-1, 3) @ vector).reshape(rotation.shape[:-1])
    return out


def _turned(frame: FloatArray, axis: FloatArray, angle: FloatArray) -> FloatArray:
    """(N, 3, 3) ``frame`` turned by ``angle`` (N,) about its own unit ``axis`` (frame @ Rot(axis, angle))."""
    main = _main_axis(axis)
    if main is None:
        return matmul3(frame, _axis_rotation(axis, angle))
    j = main
    a, b = (j + 1) % 3, (j + 2) % 3  # the two columns the turn mixes, in right-handed order
    c = np.cos(angle)[:, None]
    s = (np.sin(angle) * axis[j])[:, None]
    out = frame.copy()
    out[:, :, a] = c * frame[:, :, a] + s * frame[:, :, b]
    out[:, :, b] = c * frame[:, :, b] - s * frame[:, :, a]
    return out


def matmul3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Stacked 3 x 3 matrix products, broadcasting (faster than ``@`` on many small matrices)."""
    out: FloatArray = (
        a[..., :, 0:1] * b[..., 0:1, :] + a[..., :, 1:2] * b[..., 1:2, :] + a[..., :, 2:3] * b[..., 2:3, :]
    )
    return out


def matvec3(a: FloatArray, v: FloatArray) -> FloatArray:
    """Stacked 3 x 3 matrix-vector products, broadcasting."""
    out: FloatArray = a[..., 0] * v[..., 0:1] + a[..., 1] * v[..., 1:2] + a[..., 2] * v[..., 2:3]
    return out


def cross3(a: FloatArray, b: FloatArray) -> FloatArray:
    """Cross products over the last axis, broadcasting (``np.cross`` without its per-call overhead)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def rotation_log(rotation: FloatArray) -> FloatArray:
    """(..., 3) rotation vectors of (..., 3, 3) rotations (angle < pi)."""
    skew = np.stack(
        [
            rotation[..., 2, 1] - rotation[..., 1, 2],
            rotation[..., 0, 2] - rotation[..., 2, 0],
            rotation[..., 1, 0] - rotation[..., 0, 1],
        ],
        axis=-1,
    )
    sin2 = np.linalg.norm(skew, axis=-1)  # 2 sin(angle)
    cos = np.clip(0.5 * (np.trace(rotation, axis1=-2, axis2=-1) - 1.0), -1.0, 1.0)
    angle = np.arctan2(0.5 * sin2, cos)
    still = sin2 == 0.0
    scale = np.where(still, 0.5, angle / np.where(still, 1.0, sin2))
    out: FloatArray = skew * scale[..., None]
    return out
