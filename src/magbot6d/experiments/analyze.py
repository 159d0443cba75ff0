"""``analyze accuracy LOG.csv``: the paper's accuracy table from a user's own set and measured platform poses.

CSV format (the platform columns of :data:`magbot6d.motion.run.CSV_COLUMNS`, so a RunRecord CSV works as is):

* a header row; lines starting with ``#`` are comments (anywhere);
* ``time_s`` (optional): sample time, s;
* per evaluated axis, a pair ``<axis>_set_<unit>`` and ``<axis>_meas_<unit>``: the set pose (e.g. from
  TwinCAT) and the measured pose (e.g. VICON), with ``<axis>`` one of x, y, z (unit ``mm``) or alpha, beta,
  gamma (unit ``deg``). At least one pair; all six give the full table. Euler angles as in
  :mod:`magbot6d.rotations` (R = Rz(gamma) Ry(beta) Rx(alpha));
* ``segment`` (optional): a label per row (e.g. ``sweep x 0``); the table is then also given per label;
* other columns are ignored.

Every row must hold a number in every evaluated column; blank lines are skipped; the general rules of
:mod:`magbot6d.csv_table` apply (no duplicated column, no row longer than the header, increasing ``time_s``).
Errors name the file, line and column, and say what to change (missing pair, wrong unit such as ``x_set_m``,
empty or non-numeric cells, a file without data rows).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import NotRequired, TypedDict, final

import numpy as np

from magbot6d.csv_table import read_csv_table
from magbot6d.errors import ConfigError
from magbot6d.experiments.tracking import ErrorStats, tracking_errors
from magbot6d.kinematics import AXES
from magbot6d.limits import POSITION_LIMIT

UNITS = {"x": "mm", "y": "mm", "z": "mm", "alpha": "deg", "beta": "deg", "gamma": "deg"}
"""The unit each axis' columns must be in."""
_SCALE = {"mm": 1e-3, "deg": math.pi / 180.0}
_BOUNDS = {"mm": POSITION_LIMIT * 1e3, "deg": 36000.0}
"""Largest |value| a log may hold: positions within +-100 m (limits.POSITION_LIMIT), angles within 100 turns."""
_COLUMN_RE = re.compile(r"^(x|y|z|alpha|beta|gamma)_(set|meas)_([A-Za-z]+)$")


@dataclass(frozen=True)
class AccuracyLog:
    """A parsed log (:func:`read_accuracy_log`): set and measured poses as (N, 6) SI arrays, NaN for axes not in
    the file."""

    axes: list[str]
    """The evaluated axes, in pose order (those with a set and a meas column)."""
    set: np.ndarray
    meas: np.ndarray
    segments: list[str]
    """One label per row ("" where none), empty when the file has no ``segment`` column."""
    rows: int


@final
class SampleCount(TypedDict):
    """How many rows a group of the table pools."""

    count: int


AccuracyGroup = dict[str, ErrorStats | SampleCount]
"""One group of :func:`accuracy_table`: ``{AXIS_KEY: ErrorStats, [norms], "samples": SampleCount}``."""


class AccuracyTable(TypedDict):
    """What :func:`accuracy_table` returns and ``analyze accuracy --json`` prints (mm, deg)."""

    file: str
    axes: list[str]
    rows: int
    overall: AccuracyGroup
    segments: NotRequired[dict[str, AccuracyGroup]]
    """Per ``segment`` label, when the log has that column."""


def read_accuracy_log(path: Path) -> AccuracyLog:
    """Parse a log (format in the module docstring)."""
    table = read_csv_table(path, "log file")
    path, header_line, header = table.path, table.header_line, table.header
    columns: dict[tuple[str, str], int] = {}
    for j, name in enumerate(header):
        match = _COLUMN_RE.match(name)
        if not match:
            continue
        axis, kind, unit = match.groups()
        if unit != UNITS[axis]:
            raise ConfigError(
                f"{path}:{header_line}: column {name!r} is in {unit!r}; this format wants {axis} in "
                f"{UNITS[axis]} (column {axis}_{kind}_{UNITS[axis]}): convert the values and rename the column"
            )
        columns[(axis, kind)] = j
    axes = [a for a in AXES if (a, "set") in columns and (a, "meas") in columns]
    for axis in AXES:
        has_set, has_meas = (axis, "set") in columns, (axis, "meas") in columns
        if has_set != has_meas:
            missing = f"{axis}_{'meas' if has_set else 'set'}_{UNITS[axis]}"
            raise ConfigError(
                f"{path}:{header_line}: column {missing!r} is missing (each axis needs a set and a meas column)"
            )
    if not axes:
        expected = ", ".join(f"{a}_set_{UNITS[a]}/{a}_meas_{UNITS[a]}" for a in AXES)
        raise ConfigError(
            f"{path}:{header_line}: no set/measured column pair found; the header needs at least one of {expected} "
            f"(found: {', '.join(header) or 'nothing'})"
        )
    segment_col = header.index("segment") if "segment" in header else None
    rows, lines = table.rows, table.lines
    if not rows:
        raise ConfigError(f"{path}: the header has no data rows below it")
    n = len(rows)
    set_pose = np.full((n, 6), math.nan)
    meas = np.full((n, 6), math.nan)
    segments: list[str] = []
    for r, (line, row) in enumerate(zip(lines, rows, strict=True)):
        for axis in axes:
            for kind, target in (("set", set_pose), ("meas", meas)):
                j = columns[(axis, kind)]
                name = header[j]
                cell = row[j]
                if cell == "":
                    raise ConfigError(
                        f"{path}:{line}: {name} is empty; every row needs a value in every set/meas column "
                        "(drop rows without a motion-capture sample)"
                    )
                try:
                    value = float(cell)
                except ValueError:
                    raise ConfigError(f"{path}:{line}: {name} = {cell!r} is not a number") from None
                if not math.isfinite(value):
                    raise ConfigError(f"{path}:{line}: {name} = {cell!r} is not finite")
                bound = _BOUNDS[UNITS[axis]]
                if abs(value) > bound:
                    raise ConfigError(
                        f"{path}:{line}: {name} = {cell} is beyond +-{bound:g} {UNITS[axis]}, no pose of a MagBot; "
                        "check the column's unit and the value"
                    )
                target[r, AXES.index(axis)] = value * _SCALE[UNITS[axis]]
        if segment_col is not None:
            segments.append(row[segment_col])
    if "z" in axes and np.nanmax(np.abs(set_pose[:, 2])) < 1e-3 * 5.0:
        raise ConfigError(
            f"{path}: z_set_mm never exceeds 5 mm, but a MagBot platform stands 205-280 mm high: the values look "
            "like metres; multiply them by 1000"
        )
    return AccuracyLog(axes=axes, set=set_pose, meas=meas, segments=segments, rows=n)


def accuracy_table(path: Path) -> AccuracyTable:
    """The accuracy of a log: ``{"overall": {AXIS_KEY: {"mae", "std", "max"}}, "segments": {...}, ...}``."""
    log = read_accuracy_log(path)
    axes = log.axes
    keys = {a: f"{a}_{UNITS[a]}" for a in axes}

    def table(index: np.ndarray) -> AccuracyGroup:
        s, m = log.set[index].copy(), log.meas[index].copy()
        missing = np.isnan(s)
        s[missing] = 0.0
        m[missing] = 0.0
        full = tracking_errors(s, m)
        out: AccuracyGroup = {keys[a]: full[keys[a]] for a in axes}
        if all(a in axes for a in ("x", "y", "z")):
            out["position_norm_mm"] = full["position_norm_mm"]
        if all(a in axes for a in ("alpha", "beta", "gamma")):
            out["rotation_norm_deg"] = full["rotation_norm_deg"]
        out["samples"] = {"count": len(index)}
        return out

    result: AccuracyTable = {
        "file": str(path),
        "axes": axes,
        "rows": log.rows,
        "overall": table(np.arange(log.rows)),
    }
    if log.segments:
        labels = list(dict.fromkeys(label for label in log.segments if label))
        labels_arr = np.array(log.segments)
        result["segments"] = {label: table(np.nonzero(labels_arr == label)[0]) for label in labels}
    return result
