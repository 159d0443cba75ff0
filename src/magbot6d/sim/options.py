"""What a scene is built from besides the plant: payloads and numerical options."""

from __future__ import annotations

from dataclasses import dataclass, field

from magbot6d.mechanism.parts import PartShapes, Payload

__all__ = ["TIMESTEP_MAX", "TIMESTEP_MIN", "Payload", "SceneOptions"]

TIMESTEP_MIN = 1e-5
"""Smallest accepted physics timestep, s."""
TIMESTEP_MAX = 0.002
"""Largest accepted physics timestep, s (the controllers are designed for the driver's 250 us - 1 ms)."""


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
