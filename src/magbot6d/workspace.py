"""Workspace of a MagBot on a plant: limit checks, mover footprints on the tiles, clearance, reachability.

The kinematics (:mod:`magbot6d.kinematics`) only knows the mechanism's own limits (platform z, tilts, gamma,
mover distance). This module adds the plant's limits:

* **tile bounds**: each mover's footprint (a ``MoverSpec.size_x`` x ``size_y`` rectangle turned by the mover's
  yaw) lies fully on tiles. The test is exact: the footprint lies inside the layout's bounding box and its
  interior meets no hole cell (separating-axis test between the rotated rectangle and each hole square).
* **mover yaw**: ``|wrap(gamma)| <= MoverSpec.yaw_max_anywhere`` unless
  :meth:`~magbot6d.geometry.TileLayout.allows_full_rotation` holds at the mover centre.
* **clearance**: movers of different MagBots keep ``Plant.mover_clearance`` between their footprints; the two
  movers of one MagBot must not overlap.

Every violation raises :class:`~magbot6d.errors.OutOfWorkspace` with the limit's name, the value and bound in
SI units, and a message in mm and degrees that says how to get back inside. NaN and inf raise. No function
modifies its input. The batched functions are vectorised (numpy over all poses) for trajectory guards.

This module is the public face of the workspace; every name stays importable from here. The concepts live in
:mod:`magbot6d.footprints` (footprint geometry on the tiles), :mod:`magbot6d.pose_checks` (the scalar and
batched limit checks) and :mod:`magbot6d.reach` (clipping and reachability), which depend on each other in
that order, all on :mod:`magbot6d.kinematics`.
"""

from __future__ import annotations

from magbot6d.footprints import _EPS as _EPS
from magbot6d.footprints import BoolArray as BoolArray
from magbot6d.footprints import FloatArray as FloatArray
from magbot6d.footprints import _bounds_excess as _bounds_excess
from magbot6d.footprints import _corners as _corners
from magbot6d.footprints import _extents as _extents
from magbot6d.footprints import _hole_penetration as _hole_penetration
from magbot6d.footprints import _Layout as _Layout
from magbot6d.footprints import _layout as _layout
from magbot6d.footprints import _on_rotation_spot as _on_rotation_spot
from magbot6d.footprints import _pair_penetration as _pair_penetration
from magbot6d.footprints import _points_to_polygon as _points_to_polygon
from magbot6d.footprints import _yaw_ok as _yaw_ok
from magbot6d.footprints import footprint_corners as footprint_corners
from magbot6d.footprints import footprint_distance as footprint_distance
from magbot6d.footprints import footprint_overlap as footprint_overlap
from magbot6d.kinematics import _TOLERANCE as _TOLERANCE
from magbot6d.kinematics import DEFAULT_GEOMETRY as DEFAULT_GEOMETRY
from magbot6d.kinematics import Kinematics as Kinematics
from magbot6d.kinematics import MoverPose as MoverPose
from magbot6d.kinematics import PlatformPose as PlatformPose
from magbot6d.kinematics import _as_pose_array as _as_pose_array
from magbot6d.pose_checks import _DEG as _DEG
from magbot6d.pose_checks import _MM as _MM
from magbot6d.pose_checks import BatchOutOfWorkspace as BatchOutOfWorkspace
from magbot6d.pose_checks import _check_one_mover as _check_one_mover
from magbot6d.pose_checks import _finite_mover as _finite_mover
from magbot6d.pose_checks import _geometry as _geometry
from magbot6d.pose_checks import _kinematics as _kinematics
from magbot6d.pose_checks import _mechanism_mask as _mechanism_mask
from magbot6d.pose_checks import _mover_fits as _mover_fits
from magbot6d.pose_checks import _plant_mask as _plant_mask
from magbot6d.pose_checks import check_clearance as check_clearance
from magbot6d.pose_checks import check_mover_on_tiles as check_mover_on_tiles
from magbot6d.pose_checks import check_mover_poses as check_mover_poses
from magbot6d.pose_checks import check_movers_on_plant as check_movers_on_plant
from magbot6d.pose_checks import check_pose as check_pose
from magbot6d.pose_checks import check_pose_batch as check_pose_batch
from magbot6d.pose_checks import movers_on_tiles_mask as movers_on_tiles_mask
from magbot6d.pose_checks import workspace_mask as workspace_mask
from magbot6d.reach import _AXES as _AXES
from magbot6d.reach import ReachableMap as ReachableMap
from magbot6d.reach import _clip_tilt as _clip_tilt
from magbot6d.reach import clip_to_workspace as clip_to_workspace
from magbot6d.reach import full_rotation_poses as full_rotation_poses
from magbot6d.reach import reachable_xy_map as reachable_xy_map
from magbot6d.reach import workspace_summary as workspace_summary

__all__ = [
    "BatchOutOfWorkspace",
    "ReachableMap",
    "check_clearance",
    "check_mover_on_tiles",
    "check_mover_poses",
    "check_movers_on_plant",
    "check_pose",
    "check_pose_batch",
    "clip_to_workspace",
    "footprint_corners",
    "footprint_distance",
    "full_rotation_poses",
    "movers_on_tiles_mask",
    "reachable_xy_map",
    "workspace_mask",
    "workspace_summary",
]
