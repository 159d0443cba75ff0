"""Carriages: two other movers that may carry a MagBot built on its own pair (a cell whose MagBot is picked up at a
docking station by other movers, :mod:`magbot6d.backends.sim_cell`).

A carriage is the mover-side dovetail rail on each of the two movers (:func:`magbot6d.sim.docking.add_mover_rail`)
and two spring-pin welds from the MagBot's rails to their tops, built inactive; :class:`magbot6d.sim.docking.Latches`
with these movers and welds snaps them in as it does the MagBot's own (docs/cell.md).
"""

from __future__ import annotations

import mujoco

from magbot6d.cell.station import DOCK, DockGeometry
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.sim.docking import add_mover_rail


def add_carriage(
    spec: mujoco.MjSpec,
    plant: Plant,
    magbot: int,
    carriers: tuple[str, str],
    name: str,
    geometry: DockGeometry = DOCK,
) -> tuple[str, str]:
    """Let two other movers carry MagBot ``magbot``: the spring-pin welds of its rails to the movers' tops.

    ``carriers``: the scene prefixes of the movers that take its docking components 1 and 2 (e.g. ``free0/``,
    or another MagBot's ``magbot1/mover2/``). Each gets the mover's dovetail rail (:func:`add_mover_rail`) where it
    has none, and a weld ``{name}_{side}`` from the MagBot's rail site to the mover's top site, built like the
    MagBot's own latches but **inactive**: :class:`Latches` (with these tops and welds) snaps it in when the mover
    is seated in the rail out of a station, as it does the own pair's. Returns the two weld names."""
    names = []
    for side, prefix in enumerate(carriers, start=1):
        body = spec.body(f"{prefix}mover")
        if body is None:
            raise ConfigError(f"the scene has no mover {prefix!r} to carry MagBot {magbot}")
        if spec.geom(f"{prefix}dock_stem") is None:  # a free mover's first carriage (a MagBot's own has one)
            add_mover_rail(body, prefix.rstrip("/"), plant, geometry)
        own = spec.equality(f"magbot{magbot}/latch{side}")
        if own is None:
            raise ConfigError(f"the scene has no MagBot {magbot} (its latch{side} weld is missing)")
        weld = spec.add_equality(
            name=f"{name}_{side}",
            type=mujoco.mjtEq.mjEQ_WELD,
            objtype=mujoco.mjtObj.mjOBJ_SITE,
            name1=f"magbot{magbot}/rail{side}",
            name2=f"{prefix}top",
        )
        weld.solref = list(own.solref)
        weld.solimp = list(own.solimp)
        weld.active = False
        names.append(weld.name)
    return (names[0], names[1])
