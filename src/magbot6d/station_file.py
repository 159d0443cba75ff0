"""The docking station's pose in the plant TOML: the optional ``[station]`` table, read and written in place.

``[station]`` holds where the station's hold point is (``x_mm``, ``y_mm``, ``yaw_deg``, optional ``z_hold_mm``,
default 270), as mounted or as ``magbot6d calibrate station`` measured it. :func:`load_station` reads it (None where
the file has none); :func:`write_station` sets it in a file and keeps every other line as it was (tomlkit: comments,
order, formatting), atomically, after checking that the result still loads.
"""

from __future__ import annotations

import math
import os
import tomllib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from magbot6d.cell.station import DEFAULT_STATION, Station
from magbot6d.errors import ConfigError

KEYS = ("x_mm", "y_mm", "yaw_deg", "z_hold_mm")
"""The keys of ``[station]`` (``z_hold_mm`` optional)."""


def station_from_table(raw: Any, source: str = "<plant>") -> Station:
    """The :class:`Station` of a parsed ``[station]`` table (user units); ConfigError naming the bad key."""
    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source}: [station] must be a table with x_mm, y_mm, yaw_deg")
    unknown = [k for k in raw if k not in KEYS]
    if unknown:
        raise ConfigError(f"{source}: [station] has unknown key(s) {', '.join(unknown)}; keys: {', '.join(KEYS)}")
    values: dict[str, float] = {}
    for key in KEYS:
        if key not in raw:
            if key == "z_hold_mm":
                values[key] = DEFAULT_STATION.z_hold * 1e3
                continue
            raise ConfigError(f"{source}: [station] needs {key} (the hold point: x_mm, y_mm, yaw_deg)")
        value = raw[key]
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
            raise ConfigError(f"{source}: [station] {key} must be a finite number, got {value!r}")
        values[key] = float(value)
    return Station(
        values["x_mm"] * 1e-3, values["y_mm"] * 1e-3, math.radians(values["yaw_deg"]), values["z_hold_mm"] * 1e-3
    )


def load_station(path: str | os.PathLike[str]) -> Station | None:
    """The ``[station]`` of the plant file ``path`` (None where it has none, or for a bundled plant name)."""
    target = Path(path)
    if not target.is_file():
        return None
    try:
        data = tomllib.loads(target.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{target}: not valid TOML: {exc}") from None
    return station_from_table(data["station"], str(target)) if "station" in data else None


def write_station(path: str | os.PathLike[str], station: Station, comment: str | None = None) -> Path:
    """Set ``[station]`` in the plant file ``path`` to ``station`` (mm, deg, rounded to 0.001), keeping the rest
    of the file as it was; written atomically after the result was checked to load as a plant."""
    import tomlkit

    from magbot6d.config import plant_from_dict
    from magbot6d.files import atomic_write

    target = Path(path)
    if not target.is_file():
        raise ConfigError(f"plant file {target} not found; give the plant file to write the station into (--plant)")
    text = target.read_text(encoding="utf-8")
    try:
        document = tomlkit.parse(text)
    except tomlkit.exceptions.ParseError as exc:
        raise ConfigError(f"{target}: not valid TOML: {exc}") from None
    table = document.get("station")
    if table is None:
        table = tomlkit.table()
        if comment:
            table.comment(comment)
        document.add(tomlkit.nl())
        document.add("station", table)
    elif comment:
        table.comment(comment)
    for key, value in (
        ("x_mm", station.x * 1e3),
        ("y_mm", station.y * 1e3),
        ("yaw_deg", math.degrees(station.yaw)),
        ("z_hold_mm", station.z_hold * 1e3),
    ):
        table[key] = round(value, 3)
    new_text = tomlkit.dumps(document)
    plant_from_dict(tomllib.loads(new_text), str(target))
    atomic_write(target, lambda handle: handle.write(new_text.encode("utf-8")))
    return target
