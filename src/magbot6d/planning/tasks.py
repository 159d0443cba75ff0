"""The tasks a cell is given (SI inside; scenario files use mm and degrees, :mod:`magbot6d.planning.scenario`).

* :class:`MoveMover` -- a free mover to a tile;
* :class:`MoveMagBot` -- a MagBot (in transport, along x over two tiles) to an anchor tile (its left tile);
* :class:`Transport` -- a product from one station tile to another, by whichever free mover gets it there first
  (it waits ``dwell`` at each for loading and unloading);
* :class:`PlatformMotion` -- a MagBot performs one of the paper's motions (``circle_sine_z``, ``helix``) centred
  on it, or moves its platform to a pose relative to its transport pose and back, where it stands (or first at
  ``tile``);
* :class:`DropMagBot`, :class:`PickUpMagBot` -- leave a MagBot at a docking station and pick it up again.
"""

from __future__ import annotations

from dataclasses import dataclass

from magbot6d.planning.grid import Tile


@dataclass(frozen=True)
class MoveMover:
    mover: int
    tile: Tile

    def describe(self) -> str:
        return f"move mover{self.mover + 1} to tile {list(self.tile)}"


@dataclass(frozen=True)
class MoveMagBot:
    magbot: int
    tile: Tile

    def describe(self) -> str:
        return f"move MagBot {self.magbot + 1} to tiles {list(self.tile)}+[1, 0]"


@dataclass(frozen=True)
class Transport:
    product: str
    source: Tile
    target: Tile
    dwell: float = 0.5

    def describe(self) -> str:
        return f"transport {self.product} from tile {list(self.source)} to {list(self.target)}"


@dataclass(frozen=True)
class PlatformMotion:
    magbot: int
    motion: str | None = None
    """One of :data:`PLATFORM_MOTIONS`, or None for ``pose``."""
    pose: tuple[float, float, float, float, float, float] | None = None
    """Platform pose offset from the transport pose (dx, dy, z, alpha, beta, gamma: z absolute), m and rad."""
    tile: Tile | None = None
    hold: float = 0.5

    def describe(self) -> str:
        what = self.motion if self.motion is not None else "a platform pose"
        return f"MagBot {self.magbot + 1}: {what}"


@dataclass(frozen=True)
class DropMagBot:
    """Leave a MagBot at a docking station whose hold pose is over ``station`` and the tile to its right; it
    arrives from the row in front (-y) and its movers go free there, at the tiles left and right of the
    station's (docs/cell.md)."""

    magbot: int
    station: Tile

    def describe(self) -> str:
        return f"drop MagBot {self.magbot + 1} at the station on tile {list(self.station)}"


@dataclass(frozen=True)
class PickUpMagBot:
    """Pick a docked MagBot up again with two free movers: ``movers`` (0-based indices, the first becomes the
    paper's mover 1), or None for the two that get there first (docs/cell.md)."""

    magbot: int
    movers: tuple[int, int] | None = None

    def describe(self) -> str:
        return f"pick up MagBot {self.magbot + 1}"


Task = MoveMover | MoveMagBot | Transport | PlatformMotion | DropMagBot | PickUpMagBot

PLATFORM_MOTIONS = ("circle_sine_z", "helix")
"""The paper's motions a MagBot can perform in a cell (tilt_cos_sin needs full-rotation spots: not yet)."""
