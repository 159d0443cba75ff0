"""Placing the payload by hand: a person at a prompt puts it on the platform, offered to the payload study as the
:class:`~magbot6d.cell.capabilities.PayloadPlacement` capability where the plant itself cannot (a machine)."""

from __future__ import annotations

import sys
from collections.abc import Callable
from typing import TextIO

from magbot6d.cell.backend import Backend, BackendWrapper
from magbot6d.experiments.payload_protocol import NOBODY_TO_PLACE

Place = Callable[[float, tuple[float, float] | None], None]
"""Put ``mass`` kg at ``(x, y)`` m on the platform, or (0, None) take it off; returns when it is done."""


def placement_prompt(reader: TextIO | None = None, writer: TextIO | None = None) -> Place:
    """A :data:`Place` that asks a person (``writer``, default stderr) and waits for Enter (``reader``, stdin).

    The end of the input raises ConfigError (:data:`NOBODY_TO_PLACE`).
    """
    from magbot6d.experiments.machine import ask_operator

    def place(mass: float, position: tuple[float, float] | None) -> None:
        src = sys.stdin if reader is None else reader
        dst = sys.stderr if writer is None else writer
        if position is None:
            question = (
                "take every payload off the platform (the empty platform is the baseline), then press Enter "
                "[platform frame: x from mover 1 to mover 2, y to the left of x, seen from above]: "
            )
        else:
            question = (
                f"place the {mass:g} kg payload at ({position[0] * 1e3:+.0f}, {position[1] * 1e3:+.0f}) mm from "
                "the platform centre, then press Enter: "
            )
        ask_operator(question, src, dst, NOBODY_TO_PLACE)

    return place


class ManualPlacement(BackendWrapper):
    """``backend`` with someone who places the payload (``place``): offers PayloadPlacement where the plant itself
    cannot (a machine: :func:`placement_prompt`). Everything else is the backend's."""

    def __init__(self, backend: Backend, place: Place) -> None:
        super().__init__(backend)
        self._place = place

    def place_payload(self, mass: float, position: tuple[float, float]) -> None:
        self._place(float(mass), (float(position[0]), float(position[1])))

    def remove_payload(self) -> None:
        self._place(0.0, None)
