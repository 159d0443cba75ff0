"""The simulated cell's rows run inside MuJoCo (:class:`magbot6d.sim.cell_rollout.CellRollout`) give the records the
Python loop gives, sample by sample: two MagBots and a free mover carrying a product, in one plan.

Mover poses, wrenches, the products' offsets and the final setpoints agree bit for bit; the platform poses to 1e-12
rad (measured: ~2e-17; the rollout reads the platform's rotation from its body quaternion, the Python loop from its
matrix, as :mod:`magbot6d.sim.rollout` does for one MagBot)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("mujoco")

from magbot6d.backends.sim_cell import open_cell_sim
from magbot6d.cell import Cell
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.cell_moves import magbot_move, mover_line, side_by_side
from magbot6d.motion.run import run_plan
from magbot6d.sim.cell_rollout import CellRollout
from magbot6d.sim.free_movers import Product

PLANT = replace(LAB_PLANT, tiles=replace(LAB_PLANT.tiles, columns=6, rows=4))


def _records(rollout: bool, monkeypatch: pytest.MonkeyPatch, rows: list[int]):
    plan = side_by_side(
        [
            magbot_move((0.36, 0.30, 0.24, 0.0, 0.0, 0.0), (0.37, 0.31, 0.25, 0.0, 0.0, 0.05), PLANT),
            magbot_move((1.08, 0.66, 0.24, 0.0, 0.0, 0.0), (1.07, 0.65, 0.23, 0.02, 0.0, 0.0), PLANT),
            mover_line((0.84, 0.12), (0.80, 0.20), PLANT),
        ],
        [(0, 1), (2, 3)],
        hold=0.02,
    )
    cell = Cell(plant=PLANT, movers=5, magbots=((0, 1), (2, 3)))
    backend = open_cell_sim(cell, plan.position[0], {4: Product(mass=0.5)}, rollout=rollout)
    run = CellRollout.run

    def counted(self, magbots, free):  # type: ignore[no-untyped-def]
        out = run(self, magbots, free)
        rows.append(0 if out is None else out.platforms.shape[0])
        return out

    monkeypatch.setattr(CellRollout, "run", counted)
    record = run_plan(plan, backend, cell)
    monkeypatch.undo()
    offsets = backend.product_offsets()
    final = backend.current_state()
    backend.close()
    return plan, record, offsets, final


def test_the_cell_rollout_records_what_the_python_loop_records(monkeypatch: pytest.MonkeyPatch) -> None:
    in_c: list[int] = []
    plan, fast, fast_offsets, fast_end = _records(True, monkeypatch, in_c)
    in_python: list[int] = []
    _, slow, slow_offsets, slow_end = _records(False, monkeypatch, in_python)
    assert in_python == [] and in_c and min(in_c) > 0  # every block's rows but its last ran in C
    assert sum(in_c) > 0.9 * len(plan)
    assert fast.actual_position.shape == (len(plan), 5, 6)
    assert fast.following_error().max() < 1e-4  # a real motion, followed
    np.testing.assert_array_equal(fast.actual_position, slow.actual_position)
    assert fast.wrench is not None and slow.wrench is not None
    np.testing.assert_array_equal(fast.wrench, slow.wrench)
    assert fast.platform_actual is not None and slow.platform_actual is not None
    np.testing.assert_allclose(fast.platform_actual, slow.platform_actual, rtol=0.0, atol=1e-12)
    np.testing.assert_array_equal(fast_offsets, slow_offsets)
    for name in ("mover_pose", "mover_setpoint", "mover_wrench", "platform_pose"):
        np.testing.assert_array_equal(getattr(fast_end, name), getattr(slow_end, name), err_msg=name)


@pytest.mark.slow
def test_a_drop_off_runs_partly_in_c_with_the_records_and_latch_events_of_the_python_loop(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The drop-off of tests/test_sim_cell_docking.py (two free movers held): the rows far from the station and
    from the rails run in C, the latch state machine decides the rest from Python; same records, same events."""
    from magbot6d.cell.station import DEFAULT_STATION
    from test_sim_cell_docking import _four_mover_drop_off

    runs = []
    for rollout in (True, False):
        rows: list[int] = []
        run = CellRollout.run

        def counted(self, magbots, free, rows=rows, run=run):  # type: ignore[no-untyped-def]
            out = run(self, magbots, free)
            rows.append(0 if out is None else out.platforms.shape[0])
            return out

        monkeypatch.setattr(CellRollout, "run", counted)
        _, four = _four_mover_drop_off()
        cell = Cell(plant=LAB_PLANT, movers=4, magbots=((0, 1),), stations=(DEFAULT_STATION,))
        backend = open_cell_sim(cell, four.position[0], rollout=rollout)
        record = run_plan(four, backend, cell)
        monkeypatch.undo()
        events = [event for latches in backend._latches for event in latches.events]
        runs.append((record, events, backend.current_state(), sum(rows), len(four)))
        backend.close()
    (fast, fast_events, fast_end, in_c, n), (slow, slow_events, slow_end, in_python, _) = runs
    assert in_python == 0 and 0.1 * n < in_c < 0.9 * n  # both paths ran
    assert [e.event for e in fast_events] == ["released", "released", "disengaged", "disengaged"]
    assert fast_events == slow_events
    np.testing.assert_array_equal(fast.actual_position, slow.actual_position)
    assert fast.wrench is not None and slow.wrench is not None
    np.testing.assert_array_equal(fast.wrench, slow.wrench)
    assert fast.platform_actual is not None and slow.platform_actual is not None
    np.testing.assert_allclose(fast.platform_actual, slow.platform_actual, rtol=0.0, atol=1e-12)
    for name in ("mover_pose", "mover_setpoint", "mover_wrench", "platform_pose"):
        np.testing.assert_array_equal(getattr(fast_end, name), getattr(slow_end, name), err_msg=name)
