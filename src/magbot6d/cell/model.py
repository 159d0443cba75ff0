"""The cell: one plant with K movers, M MagBots (each riding on a pair of those movers) and docking stations.

The cell is what a plan is made for and checked against (:func:`magbot6d.motion.guard.check_plan`): the tiles and
the mover specification come from the :class:`~magbot6d.geometry.Plant`; the cell adds how many movers fly over
them, which pairs carry a MagBot, and where stations stand. Movers are numbered ``0 .. K-1`` (the CLI and reports
call them mover1 .. moverK); MagBots ``0 .. M-1``.

A MagBot's footprint on the tiles is the convex hull of its two movers' footprints: its links and platform stand
above the space between the movers, so while it rides on them no other mover may enter that hull
(:mod:`magbot6d.cell.footprints`).

The default cell of the paper's lab is :meth:`Cell.single`: two movers carrying one MagBot.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.station import Station
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell.plan import Plan

IntArray = NDArray[np.intp]


@dataclass(frozen=True)
class Cell:
    """A plant with ``movers`` movers, the MagBots riding on pairs of them, and stations.

    Attributes:
        plant: the tiles, the mover specification and the MagBot geometry (every MagBot of a cell is built alike).
        movers: K, the number of movers on the tiles.
        magbots: for each MagBot the (first, second) mover indices it rides on: the first mover is the paper's
            mover 1 (its yaw drives alpha), the second mover 2 (beta).
        stations: docking stations on the tiles.
        name: a label for reports.
        magbot_ids: which physical MagBot each pair of ``magbots`` is, or empty (each its own): a MagBot that
            other movers pick up is a second pair with its id (a plan's ``magbot_ids``, docs/files.md); then a
            mover may be in several pairs (the guard checks that it carries one MagBot at a time).
    """

    plant: Plant = LAB_PLANT
    movers: int = 2
    magbots: tuple[tuple[int, int], ...] = ((0, 1),)
    stations: tuple[Station, ...] = field(default_factory=tuple)
    name: str = "lab"
    magbot_ids: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if not (isinstance(self.movers, int) and self.movers >= 1):
            raise ConfigError(f"a cell needs at least one mover, got movers = {self.movers!r}")
        seen: dict[int, int] = {}
        for m, pair in enumerate(self.magbots):
            if len(pair) != 2:
                raise ConfigError(f"MagBot {m} must name two movers, got {pair!r}")
            for k in pair:
                if not (isinstance(k, int | np.integer) and 0 <= int(k) < self.movers):
                    raise ConfigError(
                        f"MagBot {m} rides on mover index {k!r}, but the cell has movers 0..{self.movers - 1}"
                    )
                if int(k) in seen and not self.magbot_ids:
                    raise ConfigError(
                        f"mover {k} carries MagBot {seen[int(k)]} and MagBot {m}; a mover carries at most one MagBot"
                    )
                seen[int(k)] = m
        object.__setattr__(self, "magbots", tuple((int(a), int(b)) for a, b in self.magbots))
        if self.magbot_ids and len(self.magbot_ids) != len(self.magbots):
            raise ConfigError(f"a cell's magbot_ids {self.magbot_ids!r} must name one MagBot per pair {self.magbots!r}")
        object.__setattr__(self, "magbot_ids", tuple(int(i) for i in self.magbot_ids))

    @classmethod
    def single(cls, plant: Plant = LAB_PLANT) -> Cell:
        """The paper's set-up: two movers carrying one MagBot on ``plant``."""
        return cls(plant=plant, movers=2, magbots=((0, 1),), name=plant.name)

    @classmethod
    def for_plan(cls, plan: Plan, plant: Plant = LAB_PLANT) -> Cell:
        """The cell a plan describes (its movers, its MagBots) on ``plant``: a plan file is all the CLI knows."""
        pairs = tuple((int(a), int(b)) for a, b in plan.magbots)
        ids = () if plan.magbot_ids is None else tuple(int(i) for i in plan.magbot_ids)
        return cls(plant=plant, movers=plan.mover_count, magbots=pairs, name=plant.name, magbot_ids=ids)

    @property
    def magbot_count(self) -> int:
        """M, the number of MagBots."""
        return len(self.magbots)

    @property
    def repaired(self) -> bool:
        """Whether a MagBot rides on more than one pair in this cell (``magbot_ids`` names one MagBot twice)."""
        return len(set(self.magbot_ids)) < len(self.magbot_ids)

    def row_magbots(self) -> tuple[int, ...]:
        """For each pair of :attr:`magbots`, the physical MagBot it carries: 0, 1, ... in the order of the pairs'
        first appearance (each its own where the cell names no ``magbot_ids``)."""
        if not self.magbot_ids:
            return tuple(range(self.magbot_count))
        first: dict[int, int] = {}
        for i in self.magbot_ids:
            first.setdefault(i, len(first))
        return tuple(first[i] for i in self.magbot_ids)

    def home_rows(self) -> tuple[int, ...]:
        """For each physical MagBot (:meth:`row_magbots`), its first pair's index in :attr:`magbots`: the pair it
        stands on at the start (a backend builds it there; a later pair picks it up)."""
        rows = self.row_magbots()
        return tuple(rows.index(p) for p in range(len(set(rows))))

    def home_cell(self) -> Cell:
        """This cell with each physical MagBot on its first pair only: what a backend builds at the start."""
        pairs = tuple(self.magbots[r] for r in self.home_rows())
        return Cell(self.plant, self.movers, pairs, self.stations, self.name)

    def magbot_array(self) -> IntArray:
        """(M, 2) mover indices of the MagBots."""
        return np.array(self.magbots, dtype=np.intp).reshape(-1, 2)

    def magbot_of(self, mover: int) -> int | None:
        """The MagBot that rides on ``mover``, or None for a free mover."""
        for m, pair in enumerate(self.magbots):
            if mover in pair:
                return m
        return None

    def with_magbots(
        self, magbots: NDArray[np.integer] | tuple[tuple[int, int], ...], ids: tuple[int, ...] = ()
    ) -> Cell:
        """This cell with another pairing (e.g. the one a plan file names, and its ``magbot_ids``)."""
        pairs = tuple((int(a), int(b)) for a, b in np.asarray(magbots).reshape(-1, 2))
        return Cell(self.plant, self.movers, pairs, self.stations, self.name, tuple(ids))
