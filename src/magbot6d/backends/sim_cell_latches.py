"""Where the simulated cell's spring pins cannot change state: the rows of a block that may run inside MuJoCo.

:class:`~magbot6d.backends.sim_cell.CellSimBackend` steps every pin's state machine
(:meth:`magbot6d.sim.docking.Latches.update`) after every physics step; it changes nothing while no pin changes
state. A pin changes state only near a station (a latched pin is pushed out when its rail reaches the station's
counter pin, within millimetres of the hold position) or near a mover top (a free pin is guided once a mover enters
its rail's groove, within a rail's length). :func:`rows_without_latch_decisions` finds the leading rows of a block
in which, judged from the block's mover setpoints with a wide margin, none of that can happen: every latched pin's
rail (riding on its mover) stays well clear of every station's hold line, every free pin's rail stays more than a
rail's length and a margin from every mover that could enter it, and no pin is guided (a guided pin decides at
every step). Those rows run without the state machine, exactly as with it; the rest run from Python.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.station import DOCK, rail_offsets

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.sim.docking import Latches

FloatArray = NDArray[np.float64]

MARGIN = 0.03
"""m between a setpoint and where a pin could change (the pins' own tolerances are 1-2 mm; following errors are
well under a millimetre, and a mover moves about one millimetre per cycle)."""
GROOVE_REACH = DOCK.rail_length + DOCK.component_width + MARGIN
"""m from a rail's origin beyond which no mover top can be in its groove."""


def rows_without_latch_decisions(
    latches: Sequence[Latches], carriers: Sequence[tuple[int, int]], position: FloatArray
) -> int:
    """How many leading rows of ``position`` ((N, K, 6) mover setpoints of a block) can run without any of
    ``latches`` changing state; ``carriers[j]`` are the cell's movers (columns) whose tops latch ``latches[j]``'s
    pins 1 and 2."""
    from magbot6d.sim.docking import PinState

    n = position.shape[0]
    xy = position[:, :, :2]
    ok = np.ones(n, dtype=bool)
    carrying = {lat.magbot: cols for lat, cols in zip(latches, carriers, strict=True) if all(lat.latched)}
    for lat, cols in zip(latches, carriers, strict=True):
        for i in range(2):
            state = lat.states[i]
            if state is PinState.LATCHED:  # its rail rides on its mover: that mover stays clear of every station
                p = xy[:, cols[i]]
                for station in lat.stations:
                    rot = station.rotation()[:2, :2]
                    local = (p - np.array([station.x, station.y])) @ rot  # rows of R^T (p - s)
                    holds = np.array(rail_offsets(lat.sim.plant, station))
                    lateral = np.abs(local[:, :1] - holds[None]).min(axis=1)
                    ok &= (local[:, 1] < -MARGIN) | (lateral > MARGIN)
            elif state is PinState.FREE:  # its rail stays away from the mover top that would enter it
                moving = carrying.get(lat.magbot)
                rail = xy[:, moving[i]] if moving is not None else lat.rail_xy(i)[None]
                ok &= np.hypot(*(xy[:, cols[i]] - rail).T) > GROOVE_REACH
            else:  # guided: it may latch or come free at any step
                return 0
    bad = np.flatnonzero(~ok)
    return int(bad[0]) if bad.size else n
