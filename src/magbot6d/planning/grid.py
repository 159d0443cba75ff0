"""The tiles as a roadmap: one node per tile, four neighbours, and the tiles a body holds.

The planner's invariant (docs/cell.md): at every instant each agent *holds* a set of tiles, and no two agents
hold a tile at once. A single mover holds the tile under its centre, or the two tiles whose centres it moves
between; its footprint (155 mm on 240 mm tiles) then lies inside those tiles eroded by 42.5 mm. A MagBot in
transport holds two tiles side by side along x, its movers 30 mm outside the two tile centres (mover distance
300 mm), so its footprint hull lies inside them eroded by 12.5 mm. Bodies in disjoint tile sets are therefore
at least 25 mm apart, five times the plant's 5 mm clearance; the guard checks it on every sample anyway.
Irregular motions (a platform motion, a docking manoeuvre) hold every tile their sampled footprints come within
the clearance (plus a millimetre) of (:func:`tiles_touched`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import NDArray

from magbot6d.geometry import Plant

FloatArray = NDArray[np.float64]
Tile = tuple[int, int]

DIRECTIONS: tuple[Tile, ...] = ((1, 0), (-1, 0), (0, 1), (0, -1))
"""The four run directions on the grid (columns, rows)."""

MAGBOT_SPREAD = 0.030
"""How far each mover of a MagBot in transport sits outside its tile centre, m (mover distance = tile + 2 x)."""


@dataclass(frozen=True)
class Shape:
    """An agent's footprint on the grid: the tiles it holds relative to its anchor tile, and where its movers sit
    relative to the anchor tile's centre (m)."""

    tiles: tuple[Tile, ...]
    mover_offsets: tuple[tuple[float, float], ...]


def single_shape() -> Shape:
    """A free mover: one tile, its centre on the tile centre."""
    return Shape(((0, 0),), ((0.0, 0.0),))


def magbot_shape(plant: Plant) -> Shape:
    """A MagBot in transport: the anchor tile and the one to its right, movers 30 mm outside their centres."""
    tile = plant.tiles.tile_size
    return Shape(((0, 0), (1, 0)), ((-MAGBOT_SPREAD, 0.0), (tile + MAGBOT_SPREAD, 0.0)))


@dataclass(frozen=True)
class Grid:
    """The plant's tiles as a 4-connected roadmap."""

    plant: Plant

    @property
    def tile(self) -> float:
        return self.plant.tiles.tile_size

    @cached_property
    def tiles(self) -> frozenset[Tile]:
        return frozenset(self.plant.tiles.tiles())

    def has(self, tile: Tile) -> bool:
        return tile in self.tiles

    def centre(self, tile: Tile) -> tuple[float, float]:
        return ((tile[0] + 0.5) * self.tile, (tile[1] + 0.5) * self.tile)

    def tile_at(self, x: float, y: float) -> Tile | None:
        """The tile whose centre is within 1 mm of (x, y), or None."""
        c, r = round(x / self.tile - 0.5), round(y / self.tile - 0.5)
        cx, cy = self.centre((c, r))
        return (c, r) if self.has((c, r)) and abs(cx - x) <= 1e-3 and abs(cy - y) <= 1e-3 else None

    def covered(self, anchor: Tile, shape: Shape) -> tuple[Tile, ...]:
        return tuple((anchor[0] + dc, anchor[1] + dr) for dc, dr in shape.tiles)

    def fits(self, anchor: Tile, shape: Shape) -> bool:
        return all(self.has(t) for t in self.covered(anchor, shape))

    def mover_poses(self, anchor: Tile, shape: Shape) -> FloatArray:
        """(movers, 3) x, y, gamma of the agent's movers at ``anchor``."""
        cx, cy = self.centre(anchor)
        return np.array([[cx + dx, cy + dy, 0.0] for dx, dy in shape.mover_offsets])

    def anchors(self, shape: Shape) -> list[Tile]:
        return sorted(a for a in self.tiles if self.fits(a, shape))

    def tiles_touched(self, corners: FloatArray, margin: float) -> frozenset[Tile]:
        """Tiles whose square comes within ``margin`` of the bounding boxes of footprints ``corners``
        (S, P, 2) (every sample's bodies; conservative: a box contains its polygon)."""
        lo = corners.min(axis=1) - margin
        hi = corners.max(axis=1) + margin
        c0 = np.floor(lo / self.tile).astype(int)
        c1 = np.ceil(hi / self.tile).astype(int) - 1
        boxes = np.unique(np.concatenate([c0, c1], axis=1), axis=0)
        out: set[Tile] = set()
        for x0, y0, x1, y1 in boxes.tolist():
            for c in range(x0, x1 + 1):
                for r in range(y0, y1 + 1):
                    out.add((c, r))
        return frozenset(out)
