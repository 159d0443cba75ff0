"""Physical parts of the MagBot and scene that the paper does not publish: shapes, mass shares, payloads.

The paper gives the MagBot's total mass (1.09 kg) and its kinematic dimensions (:class:`PlatformGeometry`);
how the mass is spread over the printed parts is not published. The shares below are assumed (a plausible
split for a 3D-printed part set) and are scaled so that the parts always sum to ``PlatformGeometry.mass``.
Sizes only shape inertia and pictures; none of them enters the kinematics.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant

MASS_SHARES: dict[str, float] = {
    "base": 0.15,  # per side: bearing housing, bevel gear, belt pulleys
    "rail": 0.05,  # per side: dovetail rail component on the mover bearing
    "link": 0.04,  # per link, four links
    "top": 0.20,  # top member with the belt drives
    "gimbal": 0.04,  # centre ball joint
    "platform": 0.25,  # platform plate
    "rack": 0.02,  # per toothed rack, two racks
}
"""Assumed mass of each part in kg for the paper's 1.09 kg MagBot (sums to 1.09 with the part counts)."""

PART_COUNTS: dict[str, int] = {"base": 2, "rail": 2, "link": 4, "top": 1, "gimbal": 1, "platform": 1, "rack": 2}
"""How many of each part one MagBot has."""


def part_masses(total_mass: float) -> dict[str, float]:
    """Mass of each single part, kg, scaled so that all parts sum to ``total_mass``."""
    nominal = sum(MASS_SHARES[name] * PART_COUNTS[name] for name in MASS_SHARES)
    return {name: MASS_SHARES[name] * total_mass / nominal for name in MASS_SHARES}


@dataclass(frozen=True, slots=True)
class PartShapes:
    """Sizes of the primitive geoms, m (assumed; visual and inertial only)."""

    base_size: tuple[float, float] = (0.05, 0.09)
    """Base housing footprint (along the platform x, y)."""
    rail_size: tuple[float, float, float] = (0.12, 0.03, 0.008)
    """Dovetail rail box (full lengths)."""
    link_radius: float = 0.006
    """Radius of the link capsules."""
    link_spacing_y: float = 0.025
    """|y| of the two links of one side (the links sit side by side; their hinge axes are parallel to y)."""
    top_thickness: float = 0.012
    """Thickness of the top member bar."""
    top_width: float = 0.08
    """Width of the top member bar along y."""
    platform_size: tuple[float, float, float] = (0.20, 0.20, 0.008)
    """Platform plate (full lengths); its top face is the platform reference height."""
    gimbal_radius: float = 0.012
    """Radius of the centre ball joint sphere."""
    rack_lever: float = 0.05
    """Horizontal distance of each rack's ball joint from the centre ball joint (sets the rack travel only)."""
    rack_size: tuple[float, float, float] = (0.012, 0.012, 0.05)
    """Rack bar (full lengths)."""
    rack_depth: float = 0.035
    """Depth of the rack centre below the platform top surface."""
    tile_thickness: float = 0.02
    """Drawn thickness of a tile (the tile surface is z = 0)."""
    node_mass: float = 1e-6
    """Mass of a derivative-filter node body, kg (numerically massless, see scene docs)."""
    node_armature: float = 1e-7
    """Armature of a derivative-filter node joint, kg m^2."""


SHAPES = PartShapes()
"""The default part shapes."""


@dataclass(frozen=True, slots=True)
class Payload:
    """A rigid box fixed on a platform."""

    mass: float
    """Mass, kg."""
    position: tuple[float, float] = (0.0, 0.0)
    """Centre of its footprint in the platform frame (x along mover 1 -> mover 2), m."""
    magbot: int = 0
    """Index of the MagBot that carries it."""
    size: tuple[float, float, float] = (0.05, 0.05, 0.05)
    """Edge lengths, m; it sits on the platform's top surface."""

    def __post_init__(self) -> None:
        if not (isinstance(self.mass, int | float) and math.isfinite(self.mass) and self.mass > 0.0):
            raise ConfigError(f"Payload.mass must be a positive number of kg, got {self.mass!r}")
        if len(self.position) != 2 or not all(math.isfinite(v) for v in self.position):
            raise ConfigError(f"Payload.position is (x, y) in m on the platform, got {self.position!r}")
        if len(self.size) != 3 or not all(math.isfinite(v) and v > 0.0 for v in self.size):
            raise ConfigError(f"Payload.size is three positive lengths in m, got {self.size!r}")
        if isinstance(self.magbot, bool) or not isinstance(self.magbot, int) or self.magbot < 0:
            raise ConfigError(f"Payload.magbot must be a MagBot index >= 0, got {self.magbot!r}")


def carried_load(plant: Plant, payloads: Sequence[Payload] = ()) -> tuple[float, float]:
    """Design mass (kg) and yaw inertia (kg m^2) each mover's controller is built for: mover + half the MagBot."""
    del payloads  # the default controller is designed for the empty MagBot; payloads are a disturbance
    from magbot6d.control.gains import box_inertia, mover_yaw_inertia

    rail = part_masses(plant.platform.mass)["rail"]
    mass = plant.mover.mass + 0.5 * plant.platform.mass
    yaw = mover_yaw_inertia(plant.mover) + box_inertia(rail, SHAPES.rail_size[0], SHAPES.rail_size[1])
    return mass, yaw
