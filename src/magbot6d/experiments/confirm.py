"""The operator at a machine (``--confirm``) and the station's place (``--station``), for the docking studies.

An operator answers y or n after each step the machine cannot judge itself (no controller wrenches; the
application's product); the studies ask only between steps, with the machine at rest.
"""

from __future__ import annotations

import math
import sys
from typing import TextIO

from magbot6d.cell.station import DEFAULT_STATION, Station
from magbot6d.errors import ConfigError
from magbot6d.experiments.docking_verdicts import Ask
from magbot6d.geometry import LAB_PLANT, Plant

NOBODY_TO_CONFIRM = (
    "--confirm needs a person at the machine who answers y or n on stdin after each step the machine cannot judge "
    "itself; run the command in a terminal at the machine, or drop --confirm (those steps are then not verified)"
)
"""Why ``--confirm`` is refused without a terminal on stdin (and what the end of the input says mid-run)."""
CONFIRM_ATTEMPTS = 3
"""Tries per question before an unreadable answer stops the study."""
STOPPED_AT_REST = (
    "the study stopped between steps with the machine at rest, the MagBot where the last step left it (possibly in "
    "the station): look at the machine before moving it"
)


def operator_confirm(
    reader: TextIO | None = None, writer: TextIO | None = None, attempts: int = CONFIRM_ATTEMPTS
) -> Ask:
    """An :data:`~magbot6d.experiments.docking_verdicts.Ask` that puts each question to the operator (``writer``,
    default stderr) and reads y or n (``reader``, default stdin; ``y``/``yes``/``n``/``no``, any case), on
    :func:`~magbot6d.experiments.machine.ask_operator`. Anything else is explained and asked again, ``attempts``
    times in all.

    Raises ConfigError at the end of the input (:data:`NOBODY_TO_CONFIRM`) or after ``attempts`` unreadable
    answers.
    """
    from magbot6d.experiments.machine import ask_operator

    def ask(question: str) -> bool:
        src = sys.stdin if reader is None else reader
        dst = sys.stderr if writer is None else writer
        nobody = f"no answer to {question!r} (end of input): {NOBODY_TO_CONFIRM}; {STOPPED_AT_REST}"
        for _ in range(attempts):
            line = ask_operator(f"{question} [y/n]: ", src, dst, nobody)
            answer = line.lower()
            if answer in ("y", "yes"):
                return True
            if answer in ("n", "no"):
                return False
            dst.write(f"not an answer: {line!r}; type y or n, then Enter\n")
        raise ConfigError(f"no y/n answer to {question!r} after {attempts} tries; {STOPPED_AT_REST}")

    return ask


def parse_station(text: str, plant: Plant = LAB_PLANT, z_hold: float = DEFAULT_STATION.z_hold) -> Station:
    """The station from ``"X_MM,Y_MM,YAW_DEG"`` (the CLI's ``--station``); ConfigError for anything else.

    The hold point must lie on the tiles; whether the manoeuvres fit around it is the plans' guard's call.
    """
    parts = [p.strip() for p in text.split(",")]
    how = "give --station X_MM,Y_MM,YAW_DEG, e.g. --station 480,600,0 (the default)"
    if len(parts) != 3:
        raise ConfigError(f"--station {text!r} has {len(parts)} value(s), not 3; {how}")
    try:
        x_mm, y_mm, yaw_deg = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--station {text!r} is not three numbers; {how}") from None
    if not all(math.isfinite(v) for v in (x_mm, y_mm, yaw_deg)):
        raise ConfigError(f"--station {text!r} must be finite numbers; {how}")
    width, depth = plant.tiles.width * 1e3, plant.tiles.depth * 1e3
    if not (0.0 < x_mm < width and 0.0 < y_mm < depth):
        raise ConfigError(
            f"--station {text!r}: the hold point ({x_mm:g}, {y_mm:g}) mm is off the tiles of plant {plant.name!r} "
            f"(0-{width:g} x 0-{depth:g} mm); give the point where the MagBot's centre is held"
        )
    return Station(x_mm * 1e-3, y_mm * 1e-3, math.radians(yaw_deg), z_hold)


def parse_station_error(text: str) -> tuple[float, float, float]:
    """The true station's offset from the believed one from ``"DX_MM,DY_MM,DYAW_DEG"`` (``--station-error``), in
    m, m, rad; ConfigError for anything else (up to :data:`STATION_ERROR_LIMIT_MM` and ``_DEG``: beyond them the
    manoeuvres' clearances, not the docking, decide)."""
    parts = [p.strip() for p in text.split(",")]
    how = "give --station-error DX_MM,DY_MM,DYAW_DEG, e.g. --station-error 2,-1.5,0.5"
    if len(parts) != 3:
        raise ConfigError(f"--station-error {text!r} has {len(parts)} value(s), not 3; {how}")
    try:
        dx, dy, dyaw = (float(p) for p in parts)
    except ValueError:
        raise ConfigError(f"--station-error {text!r} is not three numbers; {how}") from None
    if not all(math.isfinite(v) for v in (dx, dy, dyaw)):
        raise ConfigError(f"--station-error {text!r} must be finite numbers; {how}")
    if max(abs(dx), abs(dy)) > STATION_ERROR_LIMIT_MM or abs(dyaw) > STATION_ERROR_LIMIT_DEG:
        raise ConfigError(
            f"--station-error {text!r} is beyond +-{STATION_ERROR_LIMIT_MM:g} mm / +-{STATION_ERROR_LIMIT_DEG:g} deg "
            f"(the prongs' lead-in is 8 mm wide); {how}"
        )
    return dx * 1e-3, dy * 1e-3, math.radians(dyaw)


STATION_ERROR_LIMIT_MM = 20.0
"""Largest station misplacement ``--station-error`` takes in x and y, mm."""
STATION_ERROR_LIMIT_DEG = 5.0
"""Largest station misplacement ``--station-error`` takes in yaw, deg."""
