"""Clipping to the workspace and reachability: the nearest feasible pose, reachable x-y maps, full-rotation
poses and the workspace's key figures.

Built on the checks of :mod:`magbot6d.pose_checks` (every pose returned here passes them) and the footprint
geometry of :mod:`magbot6d.footprints`. Units are SI (m, rad); the reasons and summaries are in mm and degrees.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import OutOfWorkspace
from magbot6d.footprints import _bounds_excess, _layout, _yaw_ok
from magbot6d.geometry import Plant
from magbot6d.kinematics import PlatformPose
from magbot6d.limits import _TOLERANCE
from magbot6d.pose_checks import _DEG, _MM, _geometry, _kinematics, check_pose, workspace_mask
from magbot6d.rotations import wrap_angle

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]

__all__ = ["ReachableMap", "clip_to_workspace", "full_rotation_poses", "reachable_xy_map", "workspace_summary"]

_AXES = ("x", "y", "z", "alpha", "beta", "gamma")


# ---------------------------------------------------------------------------------------------- clipping
def _clip_tilt(tilt: float, gamma: float, ratio: float, tilt_max: float, yaw_max: float) -> float | None:
    """Tilt nearest ``tilt`` in [-tilt_max, tilt_max] with |wrap(gamma - tilt / ratio)| <= yaw_max, or None."""
    best: float | None = None
    turns = math.ceil((tilt_max / ratio + yaw_max + abs(gamma)) / (2.0 * math.pi)) + 1
    for k in range(-turns, turns + 1):
        # gamma - tilt / ratio in [2 pi k - yaw_max, 2 pi k + yaw_max]
        low = ratio * (gamma - 2.0 * math.pi * k - yaw_max)
        high = ratio * (gamma - 2.0 * math.pi * k + yaw_max)
        low, high = max(low, -tilt_max), min(high, tilt_max)
        if low > high:
            continue
        candidate = min(max(tilt, low), high)
        if best is None or abs(candidate - tilt) < abs(best - tilt):
            best = candidate
    return best


def clip_to_workspace(pose: Sequence[float], plant: Plant | None = None) -> tuple[PlatformPose, list[str]]:
    """The nearest feasible pose to ``pose`` (m, rad) and a list of what was clipped, in mm and degrees.

    Only on explicit request: the checking functions never clip. Clips z, alpha, beta and gamma into the
    mechanism's limits; with a plant also tilts (or, if no tilt helps, gamma) to the +-10 deg yaw rule away
    from rotation spots, and x, y so that both footprints lie inside the tile layout's bounding box. Holes in
    the layout are not clipped around: a pose whose footprint meets a hole still raises. NaN or inf raise.
    """
    try:
        values = [float(v) for v in pose]
    except (TypeError, ValueError) as exc:
        raise OutOfWorkspace("pose", f"a platform pose is 6 numbers (x, y, z, alpha, beta, gamma): {exc}") from None
    if len(values) != 6:
        raise OutOfWorkspace("pose", f"a platform pose has 6 values (x, y, z, alpha, beta, gamma), got {len(values)}")
    for name, value in zip(_AXES, values, strict=True):
        if not math.isfinite(value):
            raise OutOfWorkspace(f"platform {name}", f"platform {name} is {value}; cannot clip a non-finite value")
    geometry = _geometry(plant)
    original = tuple(values)
    x, y, z, alpha, beta, gamma = values
    reasons: dict[int, list[str]] = {}

    def note(axis: int, reason: str) -> None:
        if reason not in reasons.setdefault(axis, []):
            reasons[axis].append(reason)

    def clip(axis: int, value: float, low: float, high: float, reason: str) -> float:
        new = min(max(value, low), high)
        if new != value:
            note(axis, reason)
        return new

    z = clip(2, z, geometry.z_min, geometry.z_max, "platform z range")
    alpha = clip(3, alpha, -geometry.alpha_max, geometry.alpha_max, "platform alpha range")
    beta = clip(4, beta, -geometry.beta_max, geometry.beta_max, "platform beta range")
    gamma = clip(5, gamma, -geometry.gamma_max, geometry.gamma_max, "platform gamma range")
    if plant is not None:
        kin = _kinematics(geometry)
        spec, lay = plant.mover, _layout(plant.tiles)
        ymax = spec.yaw_max_anywhere
        for _ in range(3):
            # x, y into the bounding box of the layout.
            movers = np.array(kin.inverse((x, y, z, alpha, beta, gamma)))
            excess = _bounds_excess(movers[:, 0], movers[:, 1], movers[:, 2], spec, lay)
            too_wide_x = excess[:, 0].max() > 0 and excess[:, 1].max() > 0
            too_wide_y = excess[:, 2].max() > 0 and excess[:, 3].max() > 0
            if too_wide_x or too_wide_y:
                raise OutOfWorkspace(
                    "tile bounds", "the MagBot's footprint is wider than the tile layout; no x, y fits"
                )
            dx = max(0.0, float(excess[:, 0].max())) - max(0.0, float(excess[:, 1].max()))
            dy = max(0.0, float(excess[:, 2].max())) - max(0.0, float(excess[:, 3].max()))
            if dx:
                x += dx
                note(0, "tile bounds")
            if dy:
                y += dy
                note(1, "tile bounds")
            # Yaw rule away from rotation spots.
            movers = np.array(kin.inverse((x, y, z, alpha, beta, gamma)))
            yaw_ok = _yaw_ok(movers[:, 0], movers[:, 1], movers[:, 2], spec, lay)
            if yaw_ok.all():
                break
            s_a, s_b = geometry.gear_ratio_alpha, geometry.gear_ratio_beta
            new_alpha = alpha if yaw_ok[0] else _clip_tilt(alpha, gamma, s_a, geometry.alpha_max, ymax)
            new_beta = beta if yaw_ok[1] else _clip_tilt(beta, gamma, s_b, geometry.beta_max, ymax)
            if new_alpha is None or new_beta is None:
                # No tilt satisfies the rule at this gamma: turn gamma to the nearest heading within +-yaw_max.
                wrapped = wrap_angle(gamma)
                gamma = gamma - wrapped + min(max(wrapped, -ymax), ymax)
                note(5, f"mover yaw +-{ymax * _DEG:.0f} deg off rotation spots")
                new_alpha = _clip_tilt(alpha, gamma, s_a, geometry.alpha_max, ymax)
                new_beta = _clip_tilt(beta, gamma, s_b, geometry.beta_max, ymax)
                assert new_alpha is not None and new_beta is not None
            for axis, old, new in ((3, alpha, new_alpha), (4, beta, new_beta)):
                if new != old:
                    note(axis, f"mover yaw +-{ymax * _DEG:.0f} deg off rotation spots")
            alpha, beta = new_alpha, new_beta
    result = PlatformPose(x, y, z, alpha, beta, gamma)
    if plant is not None:
        check_pose(result, plant)
    clipped = []
    for axis in sorted(reasons):
        scale, unit = (_MM, "mm") if axis < 3 else (_DEG, "deg")
        clipped.append(
            f"{_AXES[axis]} {original[axis] * scale:.3f} -> {result[axis] * scale:.3f} {unit} "
            f"({', '.join(reasons[axis])})"
        )
    return result, clipped


# ---------------------------------------------------------------------------------------------- reachability
@dataclass(frozen=True, slots=True)
class ReachableMap:
    """Platform x-y positions reachable at one z, alpha, beta, gamma on a plant."""

    x: FloatArray
    """(NX,) grid x coordinates, m."""
    y: FloatArray
    """(NY,) grid y coordinates, m."""
    reachable: BoolArray
    """(NY, NX) True where the pose (x[j], y[i], z, alpha, beta, gamma) passes :func:`check_pose`."""
    z: float
    alpha: float
    beta: float
    gamma: float

    @property
    def fraction(self) -> float:
        """Share of grid points that are reachable."""
        return float(self.reachable.mean())


def reachable_xy_map(
    plant: Plant | None = None,
    z: float | None = None,
    gamma: float = 0.0,
    alpha: float = 0.0,
    beta: float = 0.0,
    resolution: float = 0.005,
) -> ReachableMap:
    """Grid of platform x-y positions reachable at the given z (default: lowest), tilts and gamma (m, rad)."""
    plant = Plant() if plant is None else plant
    if not (math.isfinite(resolution) and resolution > 0):
        raise OutOfWorkspace("resolution", f"resolution must be a positive number of metres, got {resolution!r}")
    z = plant.platform.z_min if z is None else z
    xs = np.arange(0.5 * resolution, plant.tiles.width, resolution)
    ys = np.arange(0.5 * resolution, plant.tiles.depth, resolution)
    gx, gy = np.meshgrid(xs, ys)
    poses = np.empty((gx.size, 6))
    poses[:, 0], poses[:, 1] = gx.ravel(), gy.ravel()
    poses[:, 2:] = (z, alpha, beta, gamma)
    mask = workspace_mask(poses, plant).reshape(gx.shape)
    return ReachableMap(xs, ys, mask, z, alpha, beta, gamma)


def full_rotation_poses(plant: Plant | None = None) -> list[PlatformPose]:
    """Platform poses (zero tilt) where both movers sit on tile centres, so that every tilt is allowed.

    One pose per ordered pair of tile centres whose distance lies in the mechanism's mover-distance range and
    where the pose passes every check; gamma is the direction from mover 1 to mover 2 in (-pi, pi], z follows
    from the distance. On the lab plant these are the 45 deg diagonals (d_m = 339.4 mm, z = 263.5 mm).
    """
    plant = Plant() if plant is None else plant
    g = plant.platform
    centres = [plant.tiles.tile_centre(c, r) for c, r in plant.tiles.tiles()]
    kin = _kinematics(g)
    out: list[PlatformPose] = []
    for a in centres:
        for b in centres:
            d = math.hypot(b[0] - a[0], b[1] - a[1])
            if not g.mover_distance_min - _TOLERANCE <= d <= g.mover_distance_max + _TOLERANCE:
                continue
            heading = math.atan2(b[1] - a[1], b[0] - a[0])
            platform = kin.forward((a[0], a[1], heading), (b[0], b[1], heading))
            if workspace_mask(np.array([platform]), plant)[0]:
                out.append(platform)
    return out


def workspace_summary(plant: Plant | None = None, resolution: float = 0.005) -> dict[str, float | int | str]:
    """Key figures of a MagBot's workspace on a plant, in mm and degrees (for reports and the CLI)."""
    plant = Plant() if plant is None else plant
    g = plant.platform
    spots = full_rotation_poses(plant)
    low = reachable_xy_map(plant, z=g.z_min, resolution=resolution)
    high = reachable_xy_map(plant, z=g.z_max, resolution=resolution)
    return {
        "plant": plant.name,
        "tiles": f"{plant.tiles.columns} x {plant.tiles.rows} ({len(plant.tiles.holes)} holes)",
        "z_min_mm": g.z_min * _MM,
        "z_max_mm": g.z_max * _MM,
        "mover_distance_min_mm": g.mover_distance_min * _MM,
        "mover_distance_max_mm": g.mover_distance_max * _MM,
        "alpha_max_deg": g.alpha_max * _DEG,
        "beta_max_deg": g.beta_max * _DEG,
        "gamma_max_deg": g.gamma_max * _DEG,
        "mover1_yaw_at_alpha_max_deg": -g.alpha_max / g.gear_ratio_alpha * _DEG,
        "mover2_yaw_at_beta_max_deg": -g.beta_max / g.gear_ratio_beta * _DEG,
        "tilt_without_rotation_spot_alpha_deg": g.gear_ratio_alpha * plant.mover.yaw_max_anywhere * _DEG,
        "tilt_without_rotation_spot_beta_deg": g.gear_ratio_beta * plant.mover.yaw_max_anywhere * _DEG,
        "reachable_xy_area_at_z_min_m2": float(low.reachable.sum()) * resolution**2,
        "reachable_xy_area_at_z_max_m2": float(high.reachable.sum()) * resolution**2,
        "full_rotation_poses": len(spots),
        "full_rotation_z_mm": spots[0].z * _MM if spots else math.nan,
    }
