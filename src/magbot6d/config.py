"""Plant descriptions in TOML: load them into :class:`~magbot6d.geometry.Plant`, save them, patch gear ratios.

A plant file is written in the user's units, and every key carries its unit as a suffix: ``_mm`` for lengths,
``_deg`` for angles, ``_kg`` for masses, ``_mm_s``/``_mm_s2``/``_mm_s3`` for x-y speed, acceleration and jerk,
``_deg_s``/``_deg_s2``/``_deg_s3`` for the yaw rates. Gear ratios are dimensionless (platform deg per mover
deg, see docs/conventions.md), tile counts are integers. Tables::

    [plant]     name, mover_clearance_mm
    [platform]  link_length_mm, base_offset_x_mm, ..., gear_ratio_alpha, gear_ratio_beta, z_min_mm, ...
    [mover]     name, size_x_mm, size_y_mm, ..., yaw_max_anywhere_deg, velocity_max_mm_s, ...
    [tiles]     columns, rows, tile_size_mm, holes = [[column, row], ...], rotation_tolerance_mm

Missing tables and keys take the defaults of the dataclasses (the paper's lab, ``magbot6d/data/lab.toml``).
Unknown tables or keys, a key without its unit suffix, a wrong type or a bad value raise
:class:`~magbot6d.errors.ConfigError` naming the file, the table and the key. Unit conversions are
decimal-exact (``69.3`` mm is exactly the float ``0.0693`` m), so the bundled file equals the defaults.
"""

from __future__ import annotations

import difflib
import math
import os
import re
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, fields
from decimal import Decimal
from importlib import resources
from pathlib import Path
from typing import TYPE_CHECKING, Any

import tomli_w

from magbot6d.errors import ConfigError
from magbot6d.files import atomic_write_text, read_text_file
from magbot6d.geometry import MoverSpec, Plant, PlatformGeometry, TileLayout

if TYPE_CHECKING:
    from magbot6d.cell.station import Station

__all__ = ["bundled_plants", "load_plant", "plant_from_dict", "plant_to_dict", "save_plant", "update_gear_ratios"]

HEADER = (
    "# magbot6d plant description.\n"
    "# Units are part of every key: _mm (millimetres), _deg (degrees), _kg, _mm_s (mm/s), _mm_s2 (mm/s^2),\n"
    "# _mm_s3 (mm/s^3), _deg_s (deg/s), _deg_s2, _deg_s3. Gear ratios are platform deg per mover deg.\n"
    "# Missing keys take the defaults of the paper's lab (magbot6d.geometry).\n"
)


# ---------------------------------------------------------------------------------------------- unit handling
def _scale_decimal(value: float, factor: Decimal) -> float:
    """``value * factor`` rounded once from the decimal value (so 69.3 mm -> 0.0693 m exactly)."""
    return float(Decimal(repr(float(value))) * factor)


def _mm_to_m(v: float) -> float:
    return _scale_decimal(v, Decimal("0.001"))


def _m_to_mm(v: float) -> float:
    return _scale_decimal(v, Decimal(1000))


def _same(v: float) -> float:
    return float(v)


@dataclass(frozen=True, slots=True)
class _Unit:
    suffix: str
    to_si: Callable[[float], float]
    from_si: Callable[[float], float]
    label: str


_MM = _Unit("_mm", _mm_to_m, _m_to_mm, "mm")
_DEG = _Unit("_deg", math.radians, math.degrees, "deg")
_KG = _Unit("_kg", _same, _same, "kg")
_MM_S = _Unit("_mm_s", _mm_to_m, _m_to_mm, "mm/s")
_MM_S2 = _Unit("_mm_s2", _mm_to_m, _m_to_mm, "mm/s^2")
_MM_S3 = _Unit("_mm_s3", _mm_to_m, _m_to_mm, "mm/s^3")
_DEG_S = _Unit("_deg_s", math.radians, math.degrees, "deg/s")
_DEG_S2 = _Unit("_deg_s2", math.radians, math.degrees, "deg/s^2")
_DEG_S3 = _Unit("_deg_s3", math.radians, math.degrees, "deg/s^3")
_RATIO = _Unit("", _same, _same, "platform deg per mover deg")

_ALL_SUFFIXES = sorted(
    {u.suffix for u in (_MM, _DEG, _KG, _MM_S, _MM_S2, _MM_S3, _DEG_S, _DEG_S2, _DEG_S3)}
    | {"_m", "_cm", "_rad", "_m_s", "_m_s2", "_m_s3", "_rad_s", "_rad_s2", "_rad_s3", "_g"},
    key=len,
    reverse=True,
)

_INT = "int"
_STR = "str"
_HOLES = "holes"

# Per table: dataclass field name -> unit (or a marker for non-numeric fields).
_SCHEMA: dict[str, dict[str, _Unit | str]] = {
    "plant": {"name": _STR, "mover_clearance": _MM},
    "platform": {
        "link_length": _MM,
        "base_offset_x": _MM,
        "top_offset_x": _MM,
        "base_height": _MM,
        "top_height": _MM,
        "gear_ratio_alpha": _RATIO,
        "gear_ratio_beta": _RATIO,
        "z_min": _MM,
        "z_max": _MM,
        "alpha_max": _DEG,
        "beta_max": _DEG,
        "gamma_max": _DEG,
        "flight_height": _MM,
        "mass": _KG,
        "parallelogram_offset": _MM,
    },
    "mover": {
        "name": _STR,
        "size_x": _MM,
        "size_y": _MM,
        "height": _MM,
        "mass": _KG,
        "flight_height_min": _MM,
        "flight_height_max": _MM,
        "tilt_max": _DEG,
        "yaw_max_anywhere": _DEG,
        "payload_max": _KG,
        "payload_max_at_top": _KG,
        "velocity_max": _MM_S,
        "acceleration_max": _MM_S2,
        "jerk_max": _MM_S3,
        "yaw_velocity_max": _DEG_S,
        "yaw_acceleration_max": _DEG_S2,
        "yaw_jerk_max": _DEG_S3,
    },
    "tiles": {
        "columns": _INT,
        "rows": _INT,
        "tile_size": _MM,
        "holes": _HOLES,
        "rotation_tolerance": _MM,
    },
}


def _key(field_name: str, unit: _Unit | str) -> str:
    return field_name + unit.suffix if isinstance(unit, _Unit) else field_name


def _check_schema_matches_dataclasses() -> None:
    for table, cls in (("platform", PlatformGeometry), ("mover", MoverSpec), ("tiles", TileLayout)):
        assert set(_SCHEMA[table]) == {f.name for f in fields(cls)}, table
    assert set(_SCHEMA["plant"]) == {f.name for f in fields(Plant)} - {"platform", "mover", "tiles"}


_check_schema_matches_dataclasses()


# ---------------------------------------------------------------------------------------------- parsing
class _Where:
    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, message: str, table: str | None = None, key: str | None = None) -> ConfigError:
        place = self.source
        if table is not None:
            place += f": [{table}]"
        if key is not None:
            place += f" {key}"
        return ConfigError(f"{place}: {message}")


def _unknown_key_message(key: str, table: str) -> str:
    schema = _SCHEMA[table]
    known = [_key(name, unit) for name, unit in schema.items()]
    # A known quantity without its unit, or with another unit.
    base = key
    for suffix in _ALL_SUFFIXES:
        if key.endswith(suffix) and key[: -len(suffix)] in schema:
            base = key[: -len(suffix)]
            break
    unit = schema.get(base)
    if isinstance(unit, _Unit) and unit.suffix:
        expected = _key(base, unit)
        if base == key:
            return (
                f"missing unit suffix: write {expected} (values in {unit.label}); every quantity in a plant file "
                "names its unit"
            )
        return f"wrong unit: this file takes {base} in {unit.label}, write {expected}"
    close = difflib.get_close_matches(key, known, n=1, cutoff=0.6)
    hint = f"; did you mean {close[0]}?" if close else ""
    return f"unknown key{hint} (known keys: {', '.join(known)})"


def _number(where: _Where, table: str, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise where.error(f"must be a number, got {type(value).__name__} {value!r}", table, key)
    if not math.isfinite(value):
        raise where.error(f"must be finite, got {value!r}", table, key)
    return float(value)


def _parse_table(where: _Where, table: str, raw: Any) -> dict[str, Any]:
    if not isinstance(raw, Mapping):
        raise where.error(f"must be a table ([{table}]), got {type(raw).__name__}", table)
    schema = _SCHEMA[table]
    by_key = {_key(name, unit): (name, unit) for name, unit in schema.items()}
    out: dict[str, Any] = {}
    for key, value in raw.items():
        if key not in by_key:
            raise where.error(_unknown_key_message(key, table), table, key)
        name, unit = by_key[key]
        if unit == _STR:
            if not isinstance(value, str):
                raise where.error(f"must be a string, got {type(value).__name__} {value!r}", table, key)
            out[name] = value
        elif unit == _INT:
            if isinstance(value, bool) or not isinstance(value, int):
                raise where.error(f"must be an integer, got {type(value).__name__} {value!r}", table, key)
            if value < 1:
                raise where.error(f"must be at least 1, got {value}", table, key)
            out[name] = value
        elif unit == _HOLES:
            out[name] = _parse_holes(where, table, key, value)
        else:
            assert isinstance(unit, _Unit)
            number = _number(where, table, key, value)
            out[name] = unit.to_si(number)
    return out


def _parse_holes(where: _Where, table: str, key: str, value: Any) -> frozenset[tuple[int, int]]:
    if not isinstance(value, list):
        raise where.error(f"must be a list of [column, row] pairs, got {type(value).__name__}", table, key)
    cells: set[tuple[int, int]] = set()
    for item in value:
        if (
            not isinstance(item, list)
            or len(item) != 2
            or any(isinstance(v, bool) or not isinstance(v, int) for v in item)
        ):
            raise where.error(f"each hole is [column, row] with two integers, got {item!r}", table, key)
        cells.add((item[0], item[1]))
    return frozenset(cells)


_EXTRA_TABLES = ("ads", "station")
"""Tables a plant file may hold besides the plant itself: ``[ads]`` (see :mod:`magbot6d.backends.ads_config`)."""


def plant_from_dict(data: Mapping[str, Any], source: str = "<plant>") -> Plant:
    """Build a :class:`Plant` from parsed TOML (user units); ``source`` names the file in error messages."""
    where = _Where(source)
    for table in data:
        if table in _EXTRA_TABLES:
            continue
        if table not in _SCHEMA:
            close = difflib.get_close_matches(table, list(_SCHEMA), n=1, cutoff=0.6)
            hint = f"; did you mean [{close[0]}]?" if close else ""
            raise where.error(f"unknown table [{table}]{hint} (known tables: {', '.join(_SCHEMA)})")
    if "ads" in data:
        # The real machine's connection settings; validated here so a bad key fails at load time, read by the
        # ADS backend itself (which needs no pyads for this).
        from magbot6d.backends.ads_config import ads_config_from_dict

        ads_config_from_dict(data["ads"], f"{source}: [ads]")
    if "station" in data:  # the docking station's pose (magbot6d.station_file), validated here, read by the studies
        station_from_table(data["station"], source)
    parsed = {table: _parse_table(where, table, data.get(table, {})) for table in _SCHEMA}
    parts: dict[str, Any] = {}
    for table, cls in (("platform", PlatformGeometry), ("mover", MoverSpec), ("tiles", TileLayout)):
        try:
            parts[table] = cls(**parsed[table])
        except ConfigError as exc:
            raise where.error(_in_user_units(str(exc)), table) from None
    try:
        return Plant(platform=parts["platform"], mover=parts["mover"], tiles=parts["tiles"], **parsed["plant"])
    except ConfigError as exc:
        raise where.error(_in_user_units(str(exc)), "plant") from None


def _in_user_units(message: str) -> str:
    """Point dataclass messages (SI field names, metres) at the file's keys and millimetres."""
    message = re.sub(
        r"(?<![\w.])(-?\d+(?:\.\d+)?(?:e-?\d+)?) m\b",
        lambda match: f"{_m_to_mm(float(match.group(1))):g} mm",
        message,
    )
    for schema in _SCHEMA.values():
        for name, unit in schema.items():
            key = _key(name, unit)
            if key != name:
                message = re.sub(rf"\b(\w+)\.{name}\b", rf"\1.{name} (key {key})", message)
    return message


def bundled_plants() -> list[str]:
    """Names of the plant descriptions shipped with magbot6d (usable as ``load_plant(name)``)."""
    data = resources.files("magbot6d") / "data"
    return sorted(p.name.removesuffix(".toml") for p in data.iterdir() if p.name.endswith(".toml"))


def _resolve(path_or_name: str | os.PathLike[str]) -> tuple[str, str]:
    """(source label, TOML text) for a file path or a bundled name."""
    text_path = os.fspath(path_or_name)
    path = Path(text_path)
    if path.is_dir():
        raise ConfigError(f"plant file {text_path} is a directory; give a .toml file (or 'lab')")
    if path.is_file():
        return str(path), read_text_file(path, "plant file")
    if os.sep not in text_path and "/" not in text_path and not text_path.endswith(".toml"):
        resource = resources.files("magbot6d") / "data" / f"{text_path}.toml"
        if resource.is_file():
            return f"bundled plant {text_path!r}", resource.read_text(encoding="utf-8")
        raise ConfigError(
            f"no plant file {text_path!r} and no bundled plant of that name; bundled plants: "
            f"{', '.join(bundled_plants())}"
        )
    raise ConfigError(f"plant file {text_path} not found")


def load_plant(path_or_name: str | os.PathLike[str] = "lab") -> Plant:
    """Load a plant description: a TOML file path, or a bundled name such as ``"lab"`` (the paper's lab)."""
    source, text = _resolve(path_or_name)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    return plant_from_dict(data, source)


# ---------------------------------------------------------------------------------------------- writing
def plant_to_dict(plant: Plant) -> dict[str, dict[str, Any]]:
    """The plant in user units, as :func:`plant_from_dict` reads it."""
    objects: dict[str, Any] = {"plant": plant, "platform": plant.platform, "mover": plant.mover, "tiles": plant.tiles}
    out: dict[str, dict[str, Any]] = {}
    for table in ("plant", "platform", "mover", "tiles"):
        obj = objects[table]
        entries: dict[str, Any] = {}
        for name, unit in _SCHEMA[table].items():
            value = getattr(obj, name)
            if unit == _HOLES:
                entries[_key(name, unit)] = [list(cell) for cell in sorted(value)]
            elif isinstance(unit, _Unit):
                entries[_key(name, unit)] = unit.from_si(value)
            else:
                entries[_key(name, unit)] = value
        out[table] = entries
    return out


def save_plant(plant: Plant, path: str | os.PathLike[str]) -> Path:
    """Write ``plant`` as a TOML plant description (user units, with a header that states them)."""
    target = Path(path)
    text = HEADER + "\n" + tomli_w.dumps(plant_to_dict(plant))
    atomic_write_text(target, text)
    return target


def update_gear_ratios(path: str | os.PathLike[str], s_a: float | None = None, s_b: float | None = None) -> Plant:
    """Set ``gear_ratio_alpha`` (s_a) and/or ``gear_ratio_beta`` (s_b) in a plant file in place.

    The file is edited as a TOML document (tomlkit), so everything else stays as the user wrote it: comments,
    order, other keys, text inside multi-line strings, CRLF line endings. The ratios are platform rad per mover rad
    (the same number as platform deg per mover deg). The updated text is validated before it replaces the file;
    the write is atomic, goes through a symbolic link to the file it names and keeps the file's mode and owner.
    Returns the plant as loaded from the updated file.
    """
    import tomlkit
    from tomlkit.exceptions import TOMLKitError

    target = Path(path)
    updates: dict[str, float] = {}
    for key, value in (("gear_ratio_alpha", s_a), ("gear_ratio_beta", s_b)):
        if value is None:
            continue
        if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
            raise ConfigError(f"{target}: [platform] {key}: must be a positive finite number, got {value!r}")
        updates[key] = float(value)
    if target.is_dir():
        raise ConfigError(f"plant file {target} is a directory; give the .toml file to write the ratios into")
    if not target.is_file():
        raise ConfigError(f"plant file {target} not found")
    raw = target.read_bytes()
    try:
        original = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"plant file {target} is not UTF-8 text (byte {exc.start}: {exc.reason})") from None
    plant_from_dict(_parse_toml(original, str(target)), str(target))  # refuse to edit a file that is wrong already
    if not updates:
        return load_plant(target)
    try:
        document = tomlkit.parse(original)
    except TOMLKitError as exc:  # pragma: no cover - tomllib accepted it above
        raise ConfigError(f"{target}: not valid TOML: {exc}") from None
    platform = document.get("platform")
    if platform is None:
        platform = tomlkit.table()
        document.add("platform", platform)
    for key, value in updates.items():
        platform[key] = value
    text = tomlkit.dumps(document)
    if "\r\n" in original and "\n" not in original.replace("\r\n", ""):  # added lines take the file's ending
        text = re.sub(r"(?<!\r)\n", "\r\n", text)
    plant = plant_from_dict(_parse_toml(text, str(target)), str(target))
    atomic_write_text(target, text, newline="")
    return plant


# ---------------------------------------------------------------------------------------------- [station]
STATION_KEYS = ("x_mm", "y_mm", "yaw_deg", "z_hold_mm")
"""The keys of ``[station]`` (``z_hold_mm`` optional)."""


def station_from_table(raw: Any, source: str = "<plant>") -> Station:
    """The :class:`~magbot6d.cell.station.Station` of a parsed ``[station]`` table (user units: the docking
    station's hold point, :mod:`magbot6d.station_file`); ConfigError naming the bad key."""
    from magbot6d.cell.station import DEFAULT_STATION, Station

    if not isinstance(raw, Mapping):
        raise ConfigError(f"{source}: [station] must be a table with x_mm, y_mm, yaw_deg")
    unknown = [k for k in raw if k not in STATION_KEYS]
    if unknown:
        raise ConfigError(
            f"{source}: [station] has unknown key(s) {', '.join(unknown)}; keys: {', '.join(STATION_KEYS)}"
        )
    values: dict[str, float] = {}
    for key in STATION_KEYS:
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


def _parse_toml(text: str, source: str) -> dict[str, Any]:
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
