"""Docking stations as cell data: where a MagBot is held and the assumed dimensions of the dovetail and forks.

Plain frozen dataclasses, free of MuJoCo and of motion planning: the simulation builds a station from them
(:mod:`magbot6d.sim.docking`), the docking manoeuvres plan against them (:mod:`magbot6d.motion.docking`), and a
:class:`magbot6d.cell.Cell` lists them. SI units (m, rad); docs/docking.md explains each dimension.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class DockGeometry:
    """Assumed dimensions of the dovetail, the saddles and the station, m (our numbers; docs/docking.md).

    Heights are in the rail frame: z = 0 is the mover's top face (12 mm mover + 1 mm flight above the tiles).
    """

    rail_length: float = 0.110
    """Length of the mover's dovetail rail along the rail axis."""
    stem_width: float = 0.010
    """Width of the rail's stem (narrow part of the T), along y."""
    stem_height: float = 0.004
    flange_width: float = 0.020
    """Width of the rail's flange (wide top of the T)."""
    flange_height: float = 0.004
    side_clearance: float = 0.0003
    """Dovetail play across the rail, each side."""
    vertical_clearance: float = 0.0008
    """Dovetail play above and below the flange."""
    groove_overhang: float = 0.005
    """How far the groove extends beyond the rail's outer end when seated (open end)."""
    stop_clearance: float = 0.0003
    """Gap between the rail's inner end and the groove's end stop when seated (the pin's hole sets the seat)."""
    mouth_length: float = 0.005
    """Length of the lead-in chamfer at the groove's open end."""
    mouth_angle: float = math.radians(30.0)
    """Flare of the lead-in: it catches a rail up to mouth_length tan(angle) = 2.9 mm off the groove's axis."""
    component_width: float = 0.032
    """Width of the MagBot's docking component across the rail."""
    roof_thickness: float = 0.003
    lip_bottom: float = 0.001
    """Height of the docking component's underside above the mover top when seated."""
    stop_length: float = 0.005
    prong_offset: float = 0.043
    """|x| of each prong from the rail origin (two prongs per fork, one each side of the base housing)."""
    prong_width: float = 0.016
    prong_thickness: float = 0.006
    prong_gap: float = 0.001
    """Prong underside above the docking component's roof when seated."""
    saddle_side_clearance: float = 0.001
    """Play between a prong and the saddle's cheeks, each side."""
    saddle_top_clearance: float = 0.0002
    """Gap between prong top and saddle roof while the MagBot is carried (it sinks this much when released)."""
    saddle_length: float = 0.040
    """Saddle length along the approach direction."""
    cheek_thickness: float = 0.0025
    saddle_roof_thickness: float = 0.0035
    prong_tip: float = 0.035
    """Prong tip distance in front of the rail origin at the hold position (-y in the station frame)."""
    prong_root: float = 0.100
    """Prong root (beam) distance behind the rail origin (+y); beyond a seated mover's half width."""
    beam_depth: float = 0.015
    stop_depth: float = 0.008
    dovetail_friction: float = 0.2
    """PETG on PETG, dry (assumed)."""
    prong_friction: float = 0.3
    """PETG on the forks' stainless steel plates (assumed)."""
    contact_timeconst: float = 0.002
    """solref time constant of every docking contact, s (stiff: 2 ms steps at 1 ms)."""

    def __post_init__(self) -> None:
        for name in self.__dataclass_fields__:
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"DockGeometry.{name} must be a finite length >= 0, got {value!r}")

    # Derived levels (rail frame)
    @property
    def flange_top(self) -> float:
        return self.stem_height + self.flange_height

    @property
    def component_top(self) -> float:
        """Top of the docking component's dovetail roof."""
        return self.flange_top + self.vertical_clearance + self.roof_thickness

    @property
    def prong_bottom(self) -> float:
        return self.component_top + self.prong_gap

    @property
    def prong_top(self) -> float:
        return self.prong_bottom + self.prong_thickness

    @property
    def saddle_roof_bottom(self) -> float:
        return self.prong_top + self.saddle_top_clearance

    @property
    def groove_inner(self) -> float:
        """Inner (end stop) face of the groove along the inward rail axis."""
        return 0.5 * self.rail_length + self.stop_clearance

    @property
    def groove_outer(self) -> float:
        """Outer (open) end of the groove along the inward rail axis (negative)."""
        return -(0.5 * self.rail_length + self.groove_overhang)

    @property
    def engagement_length(self) -> float:
        """Rail travel from the seat to fully out of the groove."""
        return 0.5 * self.rail_length - self.groove_outer


DOCK = DockGeometry()
"""The default docking geometry."""


@dataclass(frozen=True, slots=True)
class Station:
    """A docking station: where the MagBot is held, m and rad.

    The platform is held at ``(x, y, z_hold, 0, 0, yaw)``; the forks point along ``-y`` of the station frame
    (the MagBot is driven in along ``+y``).
    """

    x: float
    y: float
    yaw: float = 0.0
    z_hold: float = 0.27
    """Platform height at which the MagBot is held, m (mover distance 315 mm: room to slide the movers out)."""

    def __post_init__(self) -> None:
        for name in ("x", "y", "yaw", "z_hold"):
            if not math.isfinite(getattr(self, name)):
                raise ConfigError(f"Station.{name} must be finite, got {getattr(self, name)!r}")

    @property
    def hold_pose(self) -> tuple[float, float, float, float, float, float]:
        """Platform pose held by the station (x, y, z, alpha, beta, gamma)."""
        return (self.x, self.y, self.z_hold, 0.0, 0.0, self.yaw)

    def offset(self, dx: float = 0.0, dy: float = 0.0, dyaw: float = 0.0) -> Station:
        """The same station moved by (dx, dy) in the world frame and turned by ``dyaw``."""
        return Station(self.x + dx, self.y + dy, self.yaw + dyaw, self.z_hold)

    def rotation(self) -> FloatArray:
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])

    def to_world(self, local: Sequence[float]) -> FloatArray:
        """World point of a station-frame point (x, y, z)."""
        return np.array([self.x, self.y, 0.0]) + self.rotation() @ np.asarray(local, dtype=float)

    def to_local(self, world: Sequence[float]) -> FloatArray:
        """Station-frame point of a world point."""
        return self.rotation().T @ (np.asarray(world, dtype=float) - np.array([self.x, self.y, 0.0]))


DEFAULT_STATION = Station(0.48, 0.60, 0.0, 0.27)
"""The lab plant's station: centred in x near the far (+y) tile edge, forks reaching back over the tiles."""


def rail_offsets(plant: Plant, station: Station) -> tuple[float, float]:
    """Station-frame x of the two rail origins at the hold pose (mover 1 at -d/2, mover 2 at +d/2)."""
    half = 0.5 * plant.platform.mover_distance(station.z_hold)
    return (-half, half)


def seat_height(plant: Plant) -> float:
    """World z of the rail frame's origin (mover top face at flight height)."""
    return plant.platform.flight_height + plant.mover.height
