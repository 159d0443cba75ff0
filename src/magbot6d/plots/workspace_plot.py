"""The workspace figure: mover distance over z, mover yaw over tilt, and x-y maps of reachable positions."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Rectangle

from magbot6d.files import save_figure
from magbot6d.geometry import Plant
from magbot6d.kinematics import Kinematics
from magbot6d.workspace import full_rotation_poses, reachable_xy_map

_MM = 1e3
_DEG = 180.0 / math.pi


def _draw_tiles(ax: Axes, plant: Plant) -> None:
    tiles = plant.tiles
    size = tiles.tile_size * _MM
    for column in range(tiles.columns):
        for row in range(tiles.rows):
            hole = not tiles.has_tile(column, row)
            ax.add_patch(
                Rectangle(
                    (column * size, row * size),
                    size,
                    size,
                    fill=hole,
                    facecolor="0.35" if hole else "none",
                    edgecolor="0.55",
                    linewidth=0.8,
                    hatch="xx" if hole else None,
                )
            )
            if not hole:
                cx, cy = tiles.tile_centre(column, row)
                ax.plot(cx * _MM, cy * _MM, "+", color="0.55", markersize=5)
    ax.set_xlim(0, tiles.width * _MM)
    ax.set_ylim(0, tiles.depth * _MM)
    ax.set_aspect("equal")
    ax.set_xlabel("platform x [mm]")
    ax.set_ylabel("platform y [mm]")


def plot_workspace(plant: Plant | None = None, path: str | os.PathLike[str] = "workspace.png", dpi: int = 120) -> Path:
    """Draw the workspace of a MagBot on ``plant`` (default: the lab) to a PNG and return its path."""
    plant = Plant() if plant is None else plant
    g = plant.platform
    kin = Kinematics(g)
    fig = Figure(figsize=(13, 9.5), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 2)

    # Mover distance over platform z.
    ax = axes[0, 0]
    z = np.linspace(g.z_min, g.z_max, 200)
    d = np.array([g.mover_distance(v) for v in z])
    ax.plot(z * _MM, d * _MM, color="C0")
    ax.set_xlabel("platform z [mm]")
    ax.set_ylabel("mover distance d_m [mm]")
    ax.set_title(f"mover distance (flight height {g.flight_height * _MM:.0f} mm)")
    for zz in (g.z_min, g.z_max):
        ax.annotate(
            f"z = {zz * _MM:.0f} mm\nd_m = {g.mover_distance(zz) * _MM:.1f} mm",
            (zz * _MM, g.mover_distance(zz) * _MM),
            textcoords="offset points",
            xytext=(8 if zz == g.z_min else -90, -30 if zz == g.z_min else 10),
            fontsize=8,
        )
    spots = full_rotation_poses(plant)
    if spots:
        zs = spots[0].z
        ax.axvline(zs * _MM, color="C3", linestyle="--", linewidth=0.8)
        ax.text(zs * _MM, float(d.max()) * _MM, " both movers on tile centres", color="C3", fontsize=8, va="top")
    ax.grid(alpha=0.3)

    # Mover yaw over platform tilt.
    ax = axes[0, 1]
    tilt = np.linspace(-max(g.alpha_max, g.beta_max), max(g.alpha_max, g.beta_max), 200)
    ax.plot(tilt * _DEG, -tilt / g.gear_ratio_alpha * _DEG, label=f"mover 1 yaw for alpha (s_a = {g.gear_ratio_alpha})")
    ax.plot(tilt * _DEG, -tilt / g.gear_ratio_beta * _DEG, label=f"mover 2 yaw for beta (s_b = {g.gear_ratio_beta})")
    ymax = plant.mover.yaw_max_anywhere * _DEG
    ax.axhspan(-ymax, ymax, color="C2", alpha=0.2, label=f"allowed away from rotation spots (+-{ymax:.0f} deg)")
    for limit in (g.alpha_max, g.beta_max):
        ax.axvline(limit * _DEG, color="0.6", linewidth=0.6)
        ax.axvline(-limit * _DEG, color="0.6", linewidth=0.6)
    ax.set_xlabel("platform tilt [deg]")
    ax.set_ylabel("mover yaw relative to platform gamma [deg]")
    ax.set_title("mover yaw needed for a tilt")
    ax.legend(fontsize=8, loc="upper right")
    ax.grid(alpha=0.3)

    # x-y maps.
    maps = [
        (axes[1, 0], 0.0, g.z_min, g.z_max),
        (axes[1, 1], math.pi / 4, spots[0].z if spots else 0.5 * (g.z_min + g.z_max), None),
    ]
    for ax, gamma, z_main, z_other in maps:
        _draw_tiles(ax, plant)
        rmap = reachable_xy_map(plant, z=z_main, gamma=gamma)
        extent = (0.0, plant.tiles.width * _MM, 0.0, plant.tiles.depth * _MM)
        ax.imshow(rmap.reachable, origin="lower", extent=extent, cmap="Greens", alpha=0.55, vmin=0, vmax=1.4)
        title = f"gamma = {gamma * _DEG:.0f} deg: reachable at z = {z_main * _MM:.1f} mm (green)"
        if z_other is not None:
            other = reachable_xy_map(plant, z=z_other, gamma=gamma)
            xs, ys = rmap.x * _MM, rmap.y * _MM
            ax.contour(xs, ys, other.reachable.astype(float), levels=[0.5], colors="C0", linewidths=1.0)
            title += f", z = {z_other * _MM:.0f} mm (blue outline)"
        here = [p for p in spots if abs(math.remainder(p.gamma - gamma, 2 * math.pi)) < 1e-9]
        if here:
            for p in here:
                m1, m2 = kin.inverse(p)
                ax.plot([m1.x * _MM, m2.x * _MM], [m1.y * _MM, m2.y * _MM], color="C3", linewidth=0.8)
            ax.plot(
                [p.x * _MM for p in here],
                [p.y * _MM for p in here],
                "o",
                color="C3",
                markersize=7,
                label="full tilt and rotation possible (movers on tile centres)",
            )
            ax.legend(fontsize=8, loc="upper right")
        else:
            ax.text(
                0.01,
                0.01,
                "no position puts both movers on tile centres: tilts limited to "
                f"+-{g.gear_ratio_alpha * ymax:.2f} / +-{g.gear_ratio_beta * ymax:.2f} deg",
                transform=ax.transAxes,
                fontsize=8,
                color="C3",
            )
        ax.set_title(title, fontsize=9)
    fig.suptitle(f"Workspace of the 6D-Platform MagBot on plant '{plant.name}'")
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    save_figure(fig, target, dpi=dpi)
    return target
