"""Reading the CSV files a user gives (calibration readings, accuracy logs, run records): one reader, one set of
rules, errors that name the file, the line and the column.

The rules (docs/files.md): UTF-8 text (a byte-order mark is allowed), one header row, lines starting with ``#``
and blank lines skipped anywhere; every column name at most once; no row longer than the header (a shorter row
leaves the missing cells empty); a ``time_s`` column, where a file has one, holds finite numbers that increase
from row to row.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

from magbot6d.errors import ConfigError

__all__ = ["CsvTable", "read_csv_table"]


@dataclass(frozen=True)
class CsvTable:
    """A CSV file's header (names stripped) and data rows (cells stripped, padded to the header's length)."""

    path: Path
    header: list[str]
    header_line: int
    rows: list[list[str]]
    lines: list[int]
    """The file's line number of each data row (for messages)."""
    comments: list[str]
    """The comment lines (``#`` ...) in file order, without their line break."""

    def column(self, name: str) -> int:
        """Index of the column called ``name`` (ConfigError if there is none)."""
        if name not in self.header:
            raise ConfigError(f"{self.path}:{self.header_line}: no column {name!r} (found {', '.join(self.header)})")
        return self.header.index(name)

    def numbers(self, name: str, *, allow_empty: bool = False) -> list[float]:
        """The column ``name`` as floats; a cell that is not a finite number raises naming the line."""
        j = self.column(name)
        values: list[float] = []
        for line, row in zip(self.lines, self.rows, strict=True):
            cell = row[j]
            if cell == "" and allow_empty:
                values.append(math.nan)
                continue
            try:
                value = float(cell)
            except ValueError:
                raise ConfigError(f"{self.path}:{line}: {name} = {cell!r} is not a number") from None
            if not math.isfinite(value):
                raise ConfigError(f"{self.path}:{line}: {name} = {cell!r} is not finite")
            values.append(value)
        return values


def read_csv_table(path: str | Path, what: str = "CSV file") -> CsvTable:
    """Read and check a user's CSV file (rules in the module docstring); ConfigError says what to change."""
    path = Path(path)
    if path.is_dir():
        raise ConfigError(f"{what} {path} is a directory; give a .csv file")
    if not path.is_file():
        raise ConfigError(f"{path}: no such {what}")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"{what} {path} is not UTF-8 text (byte {exc.start}: {exc.reason}); save it as UTF-8 CSV"
        ) from None
    numbered: list[tuple[int, str]] = []
    comments: list[str] = []
    for i, text_line in enumerate(text.splitlines(keepends=True), start=1):
        if text_line.lstrip().startswith("#"):
            comments.append(text_line.rstrip("\r\n"))
        elif text_line.strip():
            numbered.append((i, text_line))
    if not numbered:
        raise ConfigError(f"{path}: the file is empty (no header, no data)")
    try:
        parsed = list(csv.reader(line for _, line in numbered))
    except csv.Error as exc:
        raise ConfigError(f"{path}: not a CSV file ({exc})") from None
    header_line = numbered[0][0]
    header = [name.strip() for name in parsed[0]]
    seen: dict[str, int] = {}
    for j, name in enumerate(header):
        if name == "":
            raise ConfigError(f"{path}:{header_line}: column {j + 1} of the header has no name")
        if name in seen:
            raise ConfigError(
                f"{path}:{header_line}: column {name!r} appears twice (columns {seen[name] + 1} and {j + 1}); "
                "keep one of them"
            )
        seen[name] = j
    rows: list[list[str]] = []
    lines: list[int] = []
    for (line, _), cells in zip(numbered[1:], parsed[1:], strict=True):
        if len(cells) > len(header):
            raise ConfigError(
                f"{path}:{line}: {len(cells)} cells but the header names {len(header)} columns; remove the extra "
                "cells (a comma too many?) or name the column in the header"
            )
        stripped = [cell.strip() for cell in cells]
        rows.append(stripped + [""] * (len(header) - len(stripped)))
        lines.append(line)
    table = CsvTable(path, header, header_line, rows, lines, comments)
    if "time_s" in header:
        _check_time(table)
    return table


def _check_time(table: CsvTable) -> None:
    times = table.numbers("time_s")
    for k in range(1, len(times)):
        if not times[k] > times[k - 1]:
            raise ConfigError(
                f"{table.path}:{table.lines[k]}: time_s = {times[k]:g} s does not increase (the row before: "
                f"{times[k - 1]:g} s); sort the rows by time and drop duplicated samples"
            )
