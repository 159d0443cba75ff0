"""Small MjSpec helpers shared by the scene builders: geom and joint kinds, contact bits, pose algebra."""

from __future__ import annotations

import math

import mujoco
import numpy as np

BOX = mujoco.mjtGeom.mjGEOM_BOX
CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER
HINGE = mujoco.mjtJoint.mjJNT_HINGE
SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
SITE = mujoco.mjtObj.mjOBJ_SITE
PID_INPUTS = int(mujoco.mjtCtrlInput.mjINPUT_POS | mujoco.mjtCtrlInput.mjINPUT_VEL | mujoco.mjtCtrlInput.mjINPUT_FF)

# Contact bits: tiles collide with movers and MagBot parts; movers with tiles and each other; MagBot parts
# (and payloads) with tiles only, so the mechanism never fights its own geometry or the mover it sits on.
TILE_BITS = (1, 3)
MOVER_BITS = (1, 1)
PART_BITS = (2, 0)

ROTATION_AXES = {"alpha": 0, "beta": 1, "gamma": 2}
"""Index of each rotation axis."""


def rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def mat_to_quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).ravel())
    return quat


def relative_pose(
    parent: tuple[np.ndarray, np.ndarray], child: tuple[np.ndarray, np.ndarray]
) -> dict[str, list[float]]:
    """Body pos/quat of ``child`` in ``parent``'s frame, both given as (position, rotation) in one frame."""
    p_pos, p_rot = parent
    c_pos, c_rot = child
    return {
        "pos": list(p_rot.T @ (c_pos - p_pos)),
        "quat": list(mat_to_quat(p_rot.T @ c_rot)),
    }


def set_contact(geom: mujoco.MjsGeom, bits: tuple[int, int]) -> None:
    geom.contype, geom.conaffinity = bits


def hinge_axis(axis: str) -> list[float]:
    return [1.0 if i == ROTATION_AXES[axis] else 0.0 for i in range(3)]
