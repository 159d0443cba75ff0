"""Online multi-agent planning for a whole cell: many movers and MagBots on one tile layout (docs/cell.md).

MuJoCo-free. The layers, bottom up:

* :mod:`~magbot6d.planning.grid` -- the tiles as a roadmap, agents' shapes on it, the tiles a footprint holds;
* :mod:`~magbot6d.planning.profiles` -- straight runs over whole tiles timed by ruckig to the mover limits, and
  the tick windows in which a run holds each tile;
* :mod:`~magbot6d.planning.reservations` -- the space-time reservation table (tile -> held tick intervals);
* :mod:`~magbot6d.planning.sipp` -- safe-interval path planning of one agent against the table;
* :mod:`~magbot6d.planning.planner` -- the online planner: tasks from the current state, prioritised in arrival
  order, idle agents moved aside, infeasible tasks refused with the reason, every emitted plan checked by the
  one guard (:func:`magbot6d.motion.guard.check_plan`);
* :mod:`~magbot6d.planning.platform`, :mod:`~magbot6d.planning.docking` -- a MagBot's platform motions, its
  drop-off at a station and pick-up;
* :mod:`~magbot6d.planning.scenario` -- scenario files (TOML); :mod:`~magbot6d.planning.bench` -- random
  streams of tasks and their measures; :mod:`~magbot6d.planning.certificate` -- whether a batch's lower bound is
  attainable, decided apart from the planner.
"""

from magbot6d.planning.planner import CellPlanner, TaskOutcome
from magbot6d.planning.tasks import DropMagBot, MoveMagBot, MoveMover, PickUpMagBot, PlatformMotion, Task, Transport

__all__ = [
    "CellPlanner",
    "DropMagBot",
    "MoveMagBot",
    "MoveMover",
    "PickUpMagBot",
    "PlatformMotion",
    "Task",
    "TaskOutcome",
    "Transport",
]
