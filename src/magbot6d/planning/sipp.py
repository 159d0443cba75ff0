"""Safe-interval path planning (SIPP, Phillips and Likhachev 2011) of one agent on the tile grid.

A state is (anchor tile, safe interval): the agent stands at the anchor, whose tiles no other agent holds from
its arrival until the interval's end. An action is "wait as long as needed, then run straight by ``hops`` tiles"
(:mod:`magbot6d.planning.profiles`): the earliest departure at which every tile window of the run is free
(:func:`~magbot6d.planning.reservations.earliest_start`) gives the arrival, and the arrival tile's safe interval
the successor. A* orders states by arrival plus the time of the fastest route in an empty cell (one run along
each axis: a route with more stops is never faster, since splitting a rest-to-rest run only adds time), so the
first goal state popped arrives earliest among the routes the actions can express. The goal state's interval
must last ``need`` ticks (:data:`~magbot6d.planning.reservations.FOREVER` to park there).
"""

from __future__ import annotations

import heapq
from dataclasses import dataclass

import numpy as np

from magbot6d.motion.timing import MotionLimits
from magbot6d.planning.grid import DIRECTIONS, Grid, Shape, Tile
from magbot6d.planning.profiles import RunProfile, run_profile
from magbot6d.planning.reservations import FOREVER, Reservations, earliest_start

LATER_INTERVALS = 2
"""How many later safe intervals of an arrival tile an action also tries (after the earliest)."""


@dataclass(frozen=True)
class Run:
    """One straight run of a route: departure tick, start anchor, direction and profile."""

    depart: int
    start: Tile
    direction: Tile
    profile: RunProfile

    @property
    def arrive(self) -> int:
        return self.depart + self.profile.ticks

    @property
    def end(self) -> Tile:
        return (
            self.start[0] + self.direction[0] * self.profile.hops,
            self.start[1] + self.direction[1] * self.profile.hops,
        )


@dataclass(frozen=True)
class Route:
    start: Tile
    start_tick: int
    runs: tuple[Run, ...]
    goal: Tile
    arrive: int
    expansions: int


HOLD_MARGIN = 0.010
"""How far beyond its footprint a moving body holds tiles, m: two bodies on disjoint tiles are then at least
twice this apart while they move (the plant needs 5 mm; the rest is room for following errors)."""


def run_windows(
    grid: Grid, shape: Shape, run_start: Tile, direction: Tile, profile: RunProfile
) -> list[tuple[Tile, int, int]]:
    """(tile, lo, hi) windows, relative to the departure, in which the run holds each tile: from the sample
    before the body's footprint, grown by :data:`HOLD_MARGIN`, first reaches the tile's square to the sample
    after it last does (the body stays inside its lanes across the run, :mod:`magbot6d.planning.grid`)."""
    tile = grid.tile
    half = 0.5 * max(grid.plant.mover.size_x, grid.plant.mover.size_y) + HOLD_MARGIN
    along = [dx * direction[0] + dy * direction[1] for dx, dy in shape.mover_offsets]
    front, back = max(along) + half, min(along) - half  # the body's extent along the run from the anchor centre
    cells = {
        (run_start[0] + dc + direction[0] * k, run_start[1] + dr + direction[1] * k)
        for dc, dr in shape.tiles
        for k in range(profile.hops + 1)
    }
    x = profile.s  # distance along the run at each sample, m
    last = x.shape[0]
    out = []
    for cell in sorted(cells):
        c = (cell[0] - run_start[0]) * direction[0] + (cell[1] - run_start[1]) * direction[1]
        # the grown body reaches the tile (its square spans c -+ 1/2 tiles along the run) while
        # (c - 1/2) T - front < x < (c + 1/2) T - back
        inside = np.nonzero((x > (c - 0.5) * tile - front) & (x < (c + 0.5) * tile - back))[0]
        if inside.size == 0:  # pragma: no cover - every cell of the run is passed
            continue
        lo = max(0, int(inside[0]) - 1)
        hi = last if int(inside[-1]) >= last - 2 else int(inside[-1]) + 2
        out.append((cell, lo, hi))
    return out


class Searcher:
    """SIPP for one agent shape on one grid with fixed limits and period (profiles cached)."""

    def __init__(self, grid: Grid, limits: MotionLimits, period: float) -> None:
        self.grid = grid
        self.limits = limits
        self.period = period
        span = max(grid.plant.tiles.columns, grid.plant.tiles.rows)
        self.profiles = {n: run_profile(n, grid.tile, limits, period) for n in range(1, span)}
        self._windows: dict[tuple[Tile, Tile, int, Shape], list[tuple[Tile, int, int]]] = {}

    def ticks(self, hops: int) -> int:
        return 0 if hops == 0 else self.profiles[hops].ticks

    def heuristic(self, a: Tile, b: Tile) -> int:
        return self.ticks(abs(a[0] - b[0])) + self.ticks(abs(a[1] - b[1]))

    def windows(self, shape: Shape, start: Tile, direction: Tile, hops: int) -> list[tuple[Tile, int, int]]:
        key = (start, direction, hops, shape)
        found = self._windows.get(key)
        if found is None:
            found = run_windows(self.grid, shape, start, direction, self.profiles[hops])
            self._windows[key] = found
        return found

    def route(
        self,
        table: Reservations,
        owner: str,
        shape: Shape,
        start: Tile,
        t0: int,
        goal: Tile,
        *,
        need: int = FOREVER,
        max_expansions: int = 4000,
    ) -> Route | None:
        """The earliest-arriving route from ``start`` (standing there from ``t0``) to ``goal``, staying there for
        ``need`` ticks; None when there is none within ``max_expansions`` states."""
        grid = self.grid
        if not grid.fits(goal, shape):
            return None
        start_tiles = grid.covered(start, shape)
        first_end = table.free_until(start_tiles, t0, owner)
        if table.conflict_end(start_tiles[0], t0, t0 + 1, owner) is not None:
            return None
        best: dict[tuple[Tile, int], int] = {(start, first_end): t0}
        parent: dict[tuple[Tile, int], tuple[tuple[Tile, int], Run] | None] = {(start, first_end): None}
        heap = [(t0 + self.heuristic(start, goal), -t0, start, first_end)]
        expansions = 0
        while heap and expansions < max_expansions:
            _, neg_g, anchor, end = heapq.heappop(heap)
            g = -neg_g
            if best.get((anchor, end), FOREVER) < g:
                continue
            expansions += 1
            if anchor == goal and (end >= FOREVER if need >= FOREVER else end - g > need):
                runs: list[Run] = []
                key: tuple[Tile, int] = (anchor, end)
                while (link := parent[key]) is not None:
                    key, run = link
                    runs.append(run)
                return Route(start, t0, tuple(reversed(runs)), goal, g, expansions)
            for direction in DIRECTIONS:
                for hops in range(1, len(self.profiles) + 1):
                    target = (anchor[0] + direction[0] * hops, anchor[1] + direction[1] * hops)
                    if not grid.fits(target, shape):
                        break
                    windows = self.windows(shape, anchor, direction, hops)
                    profile = self.profiles[hops]
                    # waiting at the anchor stays inside its safe interval; the run's own windows are checked
                    latest = end if end < FOREVER else FOREVER - 1
                    t_min = g
                    target_tiles = grid.covered(target, shape)
                    for _ in range(1 + LATER_INTERVALS):
                        dep = earliest_start(table, windows, t_min, latest, owner)
                        if dep is None:
                            break
                        arrive = dep + profile.ticks
                        new_end = table.free_until(target_tiles, arrive, owner)
                        key2 = (target, new_end)
                        if arrive < best.get(key2, FOREVER):
                            best[key2] = arrive
                            parent[key2] = ((anchor, end), Run(dep, anchor, direction, profile))
                            heapq.heappush(heap, (arrive + self.heuristic(target, goal), -arrive, target, new_end))
                        if new_end >= FOREVER:
                            break
                        blocked = [table.conflict_end(t, new_end, new_end + 1, owner) for t in target_tiles]
                        later = max((b for b in blocked if b is not None), default=None)
                        if later is None or later >= FOREVER:
                            break
                        t_min = later - max(lo for t, lo, _ in windows if t in target_tiles)
        return None
