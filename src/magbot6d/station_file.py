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
from pathlib import Path
from typing import IO

from magbot6d.cell.station import Station
from magbot6d.config import STATION_KEYS as STATION_KEYS
from magbot6d.config import station_from_table
from magbot6d.errors import ConfigError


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

    def write(handle: IO[bytes]) -> None:
        handle.write(new_text.encode("utf-8"))

    atomic_write(target, write)
    return target
