"""The space-time reservation table: for every tile, the tick intervals in which an agent holds it.

An interval is ``[lo, hi)`` in ticks with its owner; ``hi`` may be :data:`FOREVER` (an agent parked there, or a
MagBot left at a station). An agent plans against every interval but its own (prioritised planning: who planned
first keeps its plan). Intervals that end before the planner's present are dropped (:meth:`forget_before`):
nothing is ever planned into the past.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field

from magbot6d.planning.grid import Tile

FOREVER = 1 << 60
"""An interval's end for a hold without end (ticks)."""


@dataclass
class Reservations:
    """tile -> list of [lo, hi, owner] (unsorted; short after :meth:`forget_before`)."""

    table: dict[Tile, list[tuple[int, int, str]]] = field(default_factory=dict)

    def reserve(self, tile: Tile, lo: int, hi: int, owner: str) -> None:
        if hi > lo:
            self.table.setdefault(tile, []).append((lo, hi, owner))

    def release(self, owner: str, tiles: Iterable[Tile], after: int) -> None:
        """End ``owner``'s holds of ``tiles`` at tick ``after`` (its park ends where a new plan takes over)."""
        for tile in tiles:
            kept = []
            for lo, hi, who in self.table.get(tile, []):
                if who == owner and hi > after:
                    if lo < after:
                        kept.append((lo, after, who))
                else:
                    kept.append((lo, hi, who))
            self.table[tile] = kept

    def conflict_end(self, tile: Tile, lo: int, hi: int, owner: str | frozenset[str]) -> int | None:
        """The latest end of another owner's intervals overlapping ``[lo, hi)`` on ``tile``, or None (``owner``:
        one name, or a set of names planned together, as two movers picking up their MagBot)."""
        end: int | None = None
        for a, b, who in self.table.get(tile, ()):
            if a < hi and lo < b and (who != owner if isinstance(owner, str) else who not in owner):
                end = b if end is None else max(end, b)
        return end

    def free_until(self, tiles: Iterable[Tile], t: int, owner: str | frozenset[str]) -> int:
        """The first tick after ``t`` at which another owner holds one of ``tiles`` (FOREVER: none)."""
        end = FOREVER
        for tile in tiles:
            for a, _, who in self.table.get(tile, ()):
                if (who != owner if isinstance(owner, str) else who not in owner) and t < a < end:
                    end = a
        return end

    def holders(self, tile: Tile, lo: int, hi: int) -> set[str]:
        return {who for a, b, who in self.table.get(tile, ()) if a < hi and lo < b}

    def forget_before(self, tick: int) -> None:
        for tile, entries in self.table.items():
            self.table[tile] = [e for e in entries if e[1] > tick]


def earliest_start(
    table: Reservations, windows: list[tuple[Tile, int, int]], t_min: int, t_max: int, owner: str | frozenset[str]
) -> int | None:
    """The first tick ``t`` in ``[t_min, t_max]`` at which every ``(tile, lo, hi)`` window, shifted by ``t``, is
    free of other owners; None if there is none (a hold without end in the way, or past ``t_max``)."""
    t = t_min
    while t <= t_max:
        moved = False
        for tile, lo, hi in windows:
            end = table.conflict_end(tile, t + lo, t + hi, owner)
            if end is not None:
                if end >= FOREVER:
                    return None
                t = max(t, end - lo)
                moved = True
                if t > t_max:
                    return None
        if not moved:
            return t
    return None
