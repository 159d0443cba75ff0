"""The cell: plant, movers, MagBots and stations; the one plan and record types and the backend protocol.

Nothing here imports MuJoCo or pyads: a plan for a real machine is made, stored and checked without either.

* :class:`Cell` -- K movers, M MagBots (pairs of mover indices), stations on one plant;
* :class:`Plan` -- timed setpoints (N, K, 6) with per-row coupling and named phases; NPZ file;
* :class:`Record` -- a plan as executed, with the actual poses and what else the plant reported; NPZ file;
* :mod:`~magbot6d.cell.backend` -- the Backend protocol and its setpoint blocks;
* :mod:`~magbot6d.cell.station` -- docking stations; :mod:`~magbot6d.cell.footprints` -- footprint polygons.
"""

from magbot6d.cell.backend import Backend, BackendState, SetpointBlock
from magbot6d.cell.model import Cell
from magbot6d.cell.plan import Plan, Segment
from magbot6d.cell.record import Record
from magbot6d.cell.station import DEFAULT_STATION, DockGeometry, Station

__all__ = [
    "DEFAULT_STATION",
    "Backend",
    "BackendState",
    "Cell",
    "DockGeometry",
    "Plan",
    "Record",
    "Segment",
    "SetpointBlock",
    "Station",
]
