"""KinematicBackend: the ideal plant used to test everything above the Backend protocol."""

from __future__ import annotations

import numpy as np
import pytest

from magbot6d.backends.base import Backend
from magbot6d.backends.replay import KinematicBackend
from magbot6d.errors import BackendError
from magbot6d.motion.timing import point_to_point

START = (0.42, 0.36, 0.24, 0.0, 0.0, 0.0)
END = (0.52, 0.36, 0.24, 0.0, 0.0, 0.0)


def test_is_a_backend() -> None:
    assert isinstance(KinematicBackend(), Backend)


def test_executes_queue_in_order() -> None:
    block = point_to_point(START, END).to_setpoints()
    backend = KinematicBackend(initial_pose=START)
    backend.write_setpoints(block.slice(0, 10))
    backend.write_setpoints(block.slice(10, 25))
    assert backend.pending() == 25
    states = backend.read_states()
    assert len(states) == 25 and backend.pending() == 0
    assert np.allclose([s.time for s in states], block.time[:25])
    assert np.allclose([s.mover_setpoint for s in states], block.position[:25])
    assert np.allclose([s.mover_pose for s in states], block.position[:25])
    assert np.allclose(states[-1].platform_pose, block.platform[24], atol=1e-12)


def test_lag_and_noise_are_deterministic() -> None:
    block = point_to_point(START, END).to_setpoints()
    runs = []
    for _ in range(2):
        backend = KinematicBackend(initial_pose=START, lag=3, noise=1e-5, seed=7)
        backend.write_setpoints(block)
        runs.append(np.array([s.mover_pose for s in backend.read_states()]))
    assert np.array_equal(runs[0], runs[1])
    assert np.allclose(runs[0][10, :, 0], block.position[7, :, 0], atol=1e-4)
    assert not np.allclose(runs[0][10, :, 0], block.position[7, :, 0], atol=1e-9)


def test_stop_and_close() -> None:
    backend = KinematicBackend(initial_pose=START)
    backend.write_setpoints(point_to_point(START, END).to_setpoints())
    backend.stop()
    assert backend.pending() == 0 and backend.read_states() == []
    backend.close()
    backend.close()
    with pytest.raises(BackendError):
        backend.write_setpoints(point_to_point(START, END).to_setpoints())


def test_drives_every_mover_of_a_cell() -> None:
    """K = 4 (one MagBot and two free movers): the record carries all four movers and the MagBot's FK pose."""
    from magbot6d.cell import Cell
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.kinematics import Kinematics
    from magbot6d.motion.cell_moves import magbot_move, mover_line, side_by_side
    from magbot6d.motion.run import run_plan

    start, end = (0.36, 0.36, 0.24, 0.0, 0.0, 0.0), (0.36, 0.38, 0.25, 0.0, 0.0, 0.0)
    plan = side_by_side(
        [
            magbot_move(start, end, LAB_PLANT),
            mover_line((0.84, 0.12), (0.84, 0.22), LAB_PLANT),
            mover_line((0.84, 0.60), (0.84, 0.50), LAB_PLANT),
        ],
        [(0, 1)],
        hold=0.01,
    )
    cell = Cell(plant=LAB_PLANT, movers=4, magbots=((0, 1),))
    backend = KinematicBackend(cell=cell, initial_movers=plan.position[0], lag=2)
    record = run_plan(plan, backend, cell)
    assert record.actual_position.shape == (len(plan), 4, 6)
    np.testing.assert_allclose(record.actual_position[2:], plan.position[:-2], atol=1e-15)  # two cycles late
    assert record.platform_actual is not None and record.platform_actual.shape == (len(plan), 1, 6)
    kin = Kinematics(LAB_PLANT.platform)
    last = record.actual_position[-1]
    np.testing.assert_allclose(record.platform_actual[-1, 0], kin.forward(last[0, [0, 1, 5]], last[1, [0, 1, 5]]))
    with pytest.raises(BackendError, match="a block of 2 movers for a plant of 4"):
        backend.write_setpoints(point_to_point(START, END).to_setpoints())
    free = KinematicBackend(cell=Cell(plant=LAB_PLANT, movers=3, magbots=()), initial_movers=np.zeros((3, 3)) + 0.12)
    assert free.current_state().platform_pose is None and free.current_state().mover_pose.shape == (3, 6)
