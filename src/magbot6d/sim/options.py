"""What a scene is built from besides the plant: payloads and numerical options."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from magbot6d.errors import ConfigError
from magbot6d.sim.parts import PartShapes

TIMESTEP_MIN = 1e-5
"""Smallest accepted physics timestep, s."""
TIMESTEP_MAX = 0.002
"""Largest accepted physics timestep, s (the controllers are designed for the driver's 250 us - 1 ms)."""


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


@dataclass(frozen=True, slots=True)
class SceneOptions:
    """Numerical choices of the scene (docs/simulation.md explains the equality softness)."""

    timestep: float = 0.001
    """Physics timestep = controller period, s (250 us to 2 ms, and at most the alpha/beta derivative filter T1)."""
    param_set: int = 1
    """Alpha/beta parameter set (0, 1, 2; paper Sec. VII-C)."""
    table_height: float = 0.0
    """Height of the table under the tiles, m (0: no table; the tile surface stays at z = 0)."""
    equality_timeconst_steps: float = 2.0
    """Equality solref time constant in timesteps (2 is MuJoCo's smallest safe value)."""
    equality_solimp: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)
    """Equality impedance: stiff enough that the mechanism sags ~0.001 mm (docs/simulation.md)."""
    shapes: PartShapes = field(default_factory=PartShapes)
    """Part shapes (assumed sizes)."""
