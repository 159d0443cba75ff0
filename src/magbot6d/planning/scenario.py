"""Scenario files (TOML, mm and degrees): a cell, where everything starts, and the tasks that arrive.

docs/cell.md describes the format; in short::

    name = "two products"
    plant = "lab"                 # a plant file (relative to this file) or a bundled plant name
    [tiles]                       # optional: another tile layout for that plant
    columns = 6
    rows = 4
    holes = [[2, 1]]
    [[mover]]                     # mover1, mover2, ... in order
    tile = [0, 0]                 # or x_mm, y_mm at a tile centre; MagBot movers take their MagBot's tiles
    [[magbot]]
    movers = [1, 2]               # the paper's mover 1 (alpha) and mover 2 (beta)
    tile = [2, 1]                 # its left tile; it rides over this one and the next along x
    [[station]]
    name = "in"
    tile = [0, 3]
    [[product]]
    name = "P1"
    station = "in"
    [[task]]
    at_s = 0.0                    # when it arrives (default 0)
    kind = "transport"            # move | move_magbot | transport | platform | drop | pick_up
    product = "P1"
    to = "out"

Every error names the file, the entry and the key, and says what is allowed.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from magbot6d.cell import Cell, Plan
from magbot6d.config import load_plant
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant, TileLayout
from magbot6d.motion.guard import PlanCheck
from magbot6d.planning.grid import Grid, Tile
from magbot6d.planning.planner import CellPlanner
from magbot6d.planning.tasks import (
    PLATFORM_MOTIONS,
    DropMagBot,
    MoveMagBot,
    MoveMover,
    PickUpMagBot,
    PlatformMotion,
    Task,
    Transport,
)

_TOP = {"name", "plant", "period_ms", "tiles", "mover", "magbot", "station", "product", "task"}
_KINDS = ("move", "move_magbot", "transport", "platform", "drop", "pick_up")
_TASK_KEYS = {
    "move": {"at_s", "kind", "mover", "tile"},
    "move_magbot": {"at_s", "kind", "magbot", "tile"},
    "transport": {"at_s", "kind", "product", "to", "dwell_s"},
    "platform": {"at_s", "kind", "magbot", "motion", "pose", "tile", "hold_s"},
    "drop": {"at_s", "kind", "magbot", "station"},
    "pick_up": {"at_s", "kind", "magbot", "movers"},
}
_POSE_KEYS = ("dx_mm", "dy_mm", "z_mm", "alpha_deg", "beta_deg", "gamma_deg")


@dataclass(frozen=True)
class TransportSpec:
    """A transport as the file gives it: the product and the station it goes to (its source is where it is)."""

    product: str
    to: str
    dwell: float


@dataclass
class Scenario:
    name: str
    cell: Cell
    movers_at: dict[int, Tile]
    magbots_at: dict[int, Tile]
    stations: dict[str, Tile]
    products: dict[str, str]
    tasks: list[tuple[float, Task | TransportSpec]] = field(default_factory=list)
    period: float = 0.001


class _Where:
    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, where: str, message: str) -> ConfigError:
        return ConfigError(f"{self.source}: {where}: {message}")


def _keys(w: _Where, where: str, table: Any, allowed: set[str], required: set[str]) -> Mapping[str, Any]:
    if not isinstance(table, Mapping):
        raise w.error(where, "must be a table")
    for key in table:
        if key not in allowed:
            raise w.error(where, f"unknown key {key!r} (allowed: {', '.join(sorted(allowed))})")
    for key in sorted(required - set(table)):
        raise w.error(where, f"needs the key {key!r}")
    return table


def _int(w: _Where, where: str, key: str, value: Any, lo: int, hi: int) -> int:
    if not isinstance(value, int) or isinstance(value, bool) or not lo <= value <= hi:
        raise w.error(where, f"{key} must be a whole number from {lo} to {hi}, got {value!r}")
    return value


def _number(w: _Where, where: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise w.error(where, f"{key} must be a finite number, got {value!r}")
    return float(value)


def _tile(w: _Where, where: str, value: Any, grid: Grid) -> Tile:
    if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) for v in value)):
        raise w.error(where, f"tile must be [column, row] (whole numbers, from 0), got {value!r}")
    tile = (value[0], value[1])
    if not grid.has(tile):
        t = grid.plant.tiles
        raise w.error(where, f"tile {value} is not on the {t.columns} x {t.rows} tiles (or is a hole)")
    return tile


def _plant(w: _Where, data: Mapping[str, Any], base: Path) -> Plant:
    name = data.get("plant", "lab")
    if not isinstance(name, str):
        raise w.error("plant", f"must be a plant file or bundled name, got {name!r}")
    candidate = base / name
    plant = load_plant(candidate if candidate.is_file() else name)
    if "tiles" in data:
        tiles = _keys(w, "[tiles]", data["tiles"], {"columns", "rows", "holes"}, set())
        columns = _int(w, "[tiles]", "columns", tiles.get("columns", plant.tiles.columns), 1, 64)
        rows = _int(w, "[tiles]", "rows", tiles.get("rows", plant.tiles.rows), 1, 64)
        holes = tiles.get("holes", [])
        if not (isinstance(holes, list) and all(isinstance(h, list) and len(h) == 2 for h in holes)):
            raise w.error("[tiles]", f"holes must be a list of [column, row], got {holes!r}")
        try:
            layout = replace(plant.tiles, columns=columns, rows=rows, holes=frozenset((h[0], h[1]) for h in holes))
            layout = TileLayout(layout.columns, layout.rows, layout.tile_size, layout.holes, layout.rotation_tolerance)
        except ConfigError as exc:
            raise w.error("[tiles]", str(exc)) from None
        plant = replace(plant, tiles=layout, name=f"{plant.name} {columns} x {rows}")
    return plant


def scenario_from_dict(data: Mapping[str, Any], source: str = "<scenario>", base: Path = Path()) -> Scenario:
    """A scenario from parsed TOML (see the module docstring)."""
    w = _Where(source)
    for key in data:
        if key not in _TOP:
            raise w.error("top level", f"unknown key or table {key!r} (allowed: {', '.join(sorted(_TOP))})")
    plant = _plant(w, data, base)
    grid = Grid(plant)
    name = str(data.get("name", Path(source).stem))
    period_ms = _number(w, "top level", "period_ms", data.get("period_ms", 1.0))
    if not 0.1 <= period_ms <= 100.0:
        raise w.error("top level", f"period_ms must be within 0.1-100 ms, got {period_ms!r}")
    movers = data.get("mover", [])
    if not isinstance(movers, list) or not movers:
        raise w.error("[[mover]]", "a scenario needs at least one [[mover]] entry")
    k = len(movers)
    pairs: list[tuple[int, int]] = []
    magbots_at: dict[int, Tile] = {}
    for m, entry in enumerate(data.get("magbot", [])):
        where = f"[[magbot]] {m + 1}"
        entry = _keys(w, where, entry, {"movers", "tile"}, {"movers", "tile"})
        pair = entry["movers"]
        if not (isinstance(pair, list) and len(pair) == 2):
            raise w.error(where, f"movers must be two mover numbers [first, second], got {pair!r}")
        a, b = (_int(w, where, "movers", v, 1, k) - 1 for v in pair)
        pairs.append((a, b))
        magbots_at[m] = _tile(w, where, entry["tile"], grid)
    try:
        cell = Cell(plant, k, tuple(pairs), name=name)
    except ConfigError as exc:
        raise w.error("[[magbot]]", str(exc)) from None
    movers_at: dict[int, Tile] = {}
    for j, entry in enumerate(movers):
        where = f"[[mover]] {j + 1} (mover{j + 1})"
        entry = _keys(w, where, entry, {"tile", "x_mm", "y_mm"}, set())
        if cell.magbot_of(j) is not None:
            if entry:
                raise w.error(where, "carries a MagBot: it starts where its MagBot's tile puts it; leave it empty")
            continue
        if "tile" in entry:
            movers_at[j] = _tile(w, where, entry["tile"], grid)
        elif "x_mm" in entry and "y_mm" in entry:
            x, y = (_number(w, where, key, entry[key]) / 1e3 for key in ("x_mm", "y_mm"))
            tile = grid.tile_at(x, y)
            if tile is None:
                raise w.error(
                    where, f"({x * 1e3:g}, {y * 1e3:g}) mm is not a tile centre; movers start on tile centres"
                )
            movers_at[j] = tile
        else:
            raise w.error(where, "needs tile = [column, row] (or x_mm and y_mm of a tile centre)")
    stations: dict[str, Tile] = {}
    for i, entry in enumerate(data.get("station", [])):
        where = f"[[station]] {i + 1}"
        entry = _keys(w, where, entry, {"name", "tile"}, {"name", "tile"})
        stations[str(entry["name"])] = _tile(w, where, entry["tile"], grid)
    products: dict[str, str] = {}
    for i, entry in enumerate(data.get("product", [])):
        where = f"[[product]] {i + 1}"
        entry = _keys(w, where, entry, {"name", "station"}, {"name", "station"})
        if entry["station"] not in stations:
            raise w.error(where, f"station {entry['station']!r} is not a [[station]] (have: {sorted(stations)})")
        products[str(entry["name"])] = str(entry["station"])
    scenario = Scenario(name, cell, movers_at, magbots_at, stations, products, period=period_ms / 1e3)
    for i, entry in enumerate(data.get("task", [])):
        scenario.tasks.append(_task(w, f"[[task]] {i + 1}", entry, scenario, grid))
    return scenario


def _task(w: _Where, where: str, entry: Any, sc: Scenario, grid: Grid) -> tuple[float, Task | TransportSpec]:
    if not isinstance(entry, Mapping) or entry.get("kind") not in _KINDS:
        got = entry.get("kind") if isinstance(entry, Mapping) else entry
        raise w.error(where, f"kind must be one of {', '.join(_KINDS)}, got {got!r}")
    kind = str(entry["kind"])
    required = {"move": {"mover", "tile"}, "move_magbot": {"magbot", "tile"}, "transport": {"product", "to"},
                "drop": {"magbot", "station"}}  # fmt: skip
    entry = _keys(w, where, entry, _TASK_KEYS[kind], {"kind", *required.get(kind, {"magbot"})})
    at = _number(w, where, "at_s", entry.get("at_s", 0.0))
    if at < 0:
        raise w.error(where, f"at_s must be >= 0 s, got {at}")
    k, m = sc.cell.movers, sc.cell.magbot_count
    if kind == "move":
        return at, MoveMover(_int(w, where, "mover", entry["mover"], 1, k) - 1, _tile(w, where, entry["tile"], grid))
    if kind == "move_magbot":
        if m == 0:
            raise w.error(where, "the scenario has no [[magbot]]")
        return at, MoveMagBot(_int(w, where, "magbot", entry["magbot"], 1, m) - 1, _tile(w, where, entry["tile"], grid))
    if kind == "transport":
        if entry["product"] not in sc.products:
            raise w.error(where, f"product {entry['product']!r} is not a [[product]] (have: {sorted(sc.products)})")
        if entry["to"] not in sc.stations:
            raise w.error(where, f"station {entry['to']!r} is not a [[station]] (have: {sorted(sc.stations)})")
        dwell = _number(w, where, "dwell_s", entry.get("dwell_s", 0.5))
        if not 0.0 <= dwell <= 60.0:
            raise w.error(where, f"dwell_s must be within 0-60 s, got {dwell}")
        return at, TransportSpec(str(entry["product"]), str(entry["to"]), dwell)
    if m == 0:
        raise w.error(where, "the scenario has no [[magbot]]")
    magbot = _int(w, where, "magbot", entry["magbot"], 1, m) - 1
    if kind == "drop":
        if entry["station"] not in sc.stations:
            raise w.error(where, f"station {entry['station']!r} is not a [[station]] (have: {sorted(sc.stations)})")
        return at, DropMagBot(magbot, sc.stations[str(entry["station"])])
    if kind == "pick_up":
        if "movers" not in entry:
            return at, PickUpMagBot(magbot)  # the two free movers that get there first
        pair = entry["movers"]
        if not isinstance(pair, list) or len(pair) != 2:
            raise w.error(where, f"movers must be two mover numbers [first, second], got {pair!r}")
        first, second = (_int(w, where, "movers", v, 1, k) - 1 for v in pair)
        if first == second:
            raise w.error(where, f"movers must be two different movers, got {pair!r}")
        return at, PickUpMagBot(magbot, (first, second))
    motion, pose = entry.get("motion"), entry.get("pose")
    if (motion is None) == (pose is None):
        raise w.error(where, f"give either motion (one of {', '.join(PLATFORM_MOTIONS)}) or pose = {{...}}")
    if motion == "tilt_cos_sin":
        raise w.error(
            where,
            "tilt_cos_sin is not planned in a cell: it runs at a full-rotation spot (both movers on tile centres "
            "on a diagonal, the platform turned by 45 deg), and turning a MagBot there from its transport pose "
            "needs a manoeuvre that is not made yet (docs/cell.md); use circle_sine_z, helix or a pose",
        )
    if motion is not None and motion not in PLATFORM_MOTIONS:
        raise w.error(where, f"motion must be one of {', '.join(PLATFORM_MOTIONS)}, got {motion!r}")
    values = None
    if pose is not None:
        pose = _keys(w, where + " pose", pose, set(_POSE_KEYS), {"z_mm"})
        raw = [_number(w, where + " pose", key, pose.get(key, 0.0)) for key in _POSE_KEYS]
        values = (raw[0] / 1e3, raw[1] / 1e3, raw[2] / 1e3, *(math.radians(v) for v in raw[3:]))
    tile = _tile(w, where, entry["tile"], grid) if "tile" in entry else None
    hold = _number(w, where, "hold_s", entry.get("hold_s", 0.5))
    return at, PlatformMotion(magbot, None if motion is None else str(motion), values, tile, hold)  # type: ignore[arg-type]


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario file; ConfigError (naming the file, entry and key) for anything wrong in it."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"scenario file {path} not found")
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    return scenario_from_dict(data, str(path), path.parent)


def resolve(spec: Task | TransportSpec, sc: Scenario) -> Task:
    """A task as the planner takes it; a transport starts where its product is now (and moves it there)."""
    if not isinstance(spec, TransportSpec):
        return spec
    source = sc.stations[sc.products[spec.product]]
    return Transport(spec.product, source, sc.stations[spec.to], spec.dwell)


def plan_scenario(
    sc: Scenario, period: float | None = None, *, guard: bool = True
) -> tuple[CellPlanner, Plan, PlanCheck | None]:
    """Plan the scenario's tasks online in arrival order (a product moves when its transport is done); the
    whole plan, checked by the one guard (GuardViolation: never returned unchecked)."""
    planner = CellPlanner(sc.cell, sc.movers_at, sc.magbots_at, period=sc.period if period is None else period)
    products = dict(sc.products)
    current = Scenario(sc.name, sc.cell, sc.movers_at, sc.magbots_at, sc.stations, products, [], sc.period)
    for at, spec in sorted(sc.tasks, key=lambda item: item[0]):
        outcome = planner.submit(resolve(spec, current), at)
        if outcome.done and isinstance(spec, TransportSpec):
            products[spec.product] = spec.to
    plan, check = planner.plan(sc.name, guard=guard)
    return planner, plan, check
