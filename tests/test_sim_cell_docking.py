"""A docking station in a K-mover cell's scene: the MagBot of a four-mover cell is dropped off at the cell's station
(the station model of the one-MagBot docking scene) while the two free movers hold, and rests on the forks as it
does in the one-MagBot scene."""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("mujoco")

from magbot6d.backends.sim_cell import CellSimBackend, open_cell_sim
from magbot6d.backends.sim_scenes import docking_backend
from magbot6d.cell import Cell
from magbot6d.cell.plan import Plan
from magbot6d.cell.record import Record
from magbot6d.cell.station import DEFAULT_STATION
from magbot6d.experiments.docking import start_pose
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.docking import as_plan, drop_off
from magbot6d.motion.run import run_plan

FREE = np.array([[0.12, 0.12, LAB_PLANT.platform.flight_height, 0, 0, 0], [0.84, 0.12, 0.001, 0, 0, 0]])


def _four_mover_drop_off() -> tuple[Plan, Plan]:
    """(the one-MagBot drop-off, the same with two free movers held at ``FREE`` as movers 2 and 3)."""
    two = as_plan(drop_off(start_pose(DEFAULT_STATION), DEFAULT_STATION, LAB_PLANT), LAB_PLANT)
    n = len(two)
    held = np.repeat(FREE[None], n, axis=0)
    still = np.zeros_like(held)
    four = Plan(
        two.time,
        np.concatenate([two.position, held], axis=1),
        np.concatenate([two.velocity, still], axis=1),
        np.concatenate([two.acceleration, still], axis=1),
        two.magbots,
        two.coupled,
        two.platform,
        two.phases,
        "drop-off in a cell",
    )
    return two, four


def _run_in_the_cell() -> tuple[Plan, Record, CellSimBackend]:
    two, four = _four_mover_drop_off()
    cell = Cell(plant=LAB_PLANT, movers=4, magbots=((0, 1),), stations=(DEFAULT_STATION,))
    backend = open_cell_sim(cell, four.position[0])
    assert backend.latched(0) == (True, True)
    return two, run_plan(four, backend, cell), backend  # the one guard checks every row of all four movers first


def test_a_magbot_is_dropped_off_at_a_station_of_a_four_mover_cell() -> None:
    two, record, backend = _run_in_the_cell()
    assert backend.latched(0) == (False, False)  # the counter pins pushed the spring pins out
    rest = backend.platform_truth(0)
    hold = np.array(DEFAULT_STATION.hold_pose)
    assert 0.0 < hold[2] - rest[2] < 0.001  # resting on the prongs, sunk by the saddle clearance and no more
    assert np.linalg.norm(rest[:2] - hold[:2]) < 0.0015
    # the MagBot's movers left it behind; the free movers held where they were
    retreat = record.actual_position[-1, :2, :2]
    assert np.linalg.norm(retreat - two.position[-1, :, :2], axis=1).max() < 5e-4
    assert np.abs(record.actual_position[:, 2:, :2] - FREE[:, :2]).max() < 1e-4


@pytest.mark.slow  # two drop-offs, 6 s
def test_the_cell_station_is_the_one_magbot_scene_station() -> None:
    """The same plan in the one-MagBot docking scene leaves the MagBot at the same rest pose (measured: equal to
    the last bit; the free movers touch nothing)."""
    two, _, backend = _run_in_the_cell()
    single = docking_backend(DEFAULT_STATION, start_pose(DEFAULT_STATION))
    run_plan(two, single, LAB_PLANT)
    assert single.latched() == (False, False)
    assert np.abs(single.platform_truth() - backend.platform_truth(0)).max() < 1e-9
