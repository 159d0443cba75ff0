"""Why an environment's episode ends early: a reason and the library's message (nothing here raises mid-episode)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True, slots=True)
class Failure:
    """Why an episode ends early: ``reason`` is a short key, ``detail`` the library's message."""

    reason: str
    """``"out_of_workspace"``, ``"collision"``, ``"guard"`` (the one guard refused the step's setpoint rows; nothing
    of them moved), ``"simulation_error"``, ``"payload_dropped"``, ..."""
    detail: str
    magbot: int | None = None
    """The MagBot concerned, where one is."""
