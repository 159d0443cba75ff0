"""A whole cell over ADS (issue 13): the backend checks the PLC's number of movers at connect, and a 4-mover cell
(one MagBot, two free movers carrying products) runs a guarded plan on the PLC emulator with the simulated cell."""

from __future__ import annotations

import numpy as np
import pytest

from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.ads_config import AdsConfig
from magbot6d.backends.doctor import doctor
from magbot6d.backends.factory import open_backend
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses
from magbot6d.backends.sim_plant import SimulatedCellPlant, open_cell_emulator
from magbot6d.cell import Cell
from magbot6d.errors import BackendError
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.cell_moves import magbot_move, mover_line, side_by_side
from magbot6d.motion.run import run_plan
from magbot6d.sim.free_movers import Product

START = (0.36, 0.36, 0.24, 0.0, 0.0, 0.0)
END = (0.36, 0.38, 0.25, 0.0, 0.0, 0.0)
FOUR = np.array(
    [
        [0.16, 0.36, 0.001, 0.0, 0.0, 0.0],
        [0.56, 0.36, 0.001, 0.0, 0.0, 0.0],
        [0.84, 0.12, 0.001, 0.0, 0.0, 0.0],
        [0.84, 0.60, 0.001, 0.0, 0.0, 0.0],
    ]
)


def test_the_backend_refuses_a_plc_that_drives_another_number_of_movers() -> None:
    with PlcEmulator(AdsConfig(movers=4), initial_pose=FOUR, lifetime_s=20.0) as four:
        with pytest.raises(BackendError, match=r"drives 4 movers per cycle .* this cell has 2"):
            AdsBackend(four.net_id, four.address, config=AdsConfig(timeout_ms=2000))
        report = doctor(four.net_id, four.address)
        checks = {c["name"]: c for c in report["checks"]}
        assert checks["movers"]["ok"] is False and "4 movers per ring row" in checks["movers"]["detail"]
        report = doctor(four.net_id, four.address, config=AdsConfig(movers=4))
        assert report["ok"], report
    cell = Cell(plant=LAB_PLANT, movers=4, magbots=((0, 1),))
    with (
        PlcEmulator(initial_pose=mover_poses(START), lifetime_s=20.0) as two,
        pytest.raises(BackendError, match=r"drives 2 movers per cycle .* this cell has 4"),
    ):
        open_backend("ads", cell=cell, plc=two.net_id, ip=two.address)


def test_a_four_mover_cell_runs_on_the_plc_emulator_with_the_simulated_cell(monkeypatch: pytest.MonkeyPatch) -> None:
    plan = side_by_side(
        [
            magbot_move(START, END, LAB_PLANT),
            mover_line((0.84, 0.12), (0.84, 0.22), LAB_PLANT),
            mover_line((0.84, 0.60), (0.84, 0.50), LAB_PLANT),
        ],
        [(0, 1)],
        hold=0.05,
    )
    cell = Cell(plant=LAB_PLANT, movers=4, magbots=((0, 1),))
    # open_cell_emulator's emulator with its PLC stepped by the client's reads (the run's logic over real ADS, no
    # wall clock: a stalled host cannot stop it)
    config = AdsConfig(movers=4, timeout_ms=2000)
    products = {2: Product(), 3: Product(mass=0.5)}
    wall_start = PlcEmulator.start
    monkeypatch.setattr(PlcEmulator, "start", lambda self: wall_start(self, "reads", cycles_per_read=4))
    emulator = open_cell_emulator(cell, plan.position[0], products, lifetime_s=30.0, config=config)
    assert emulator._thread is None  # no PLC task on the wall clock
    try:
        with AdsBackend(emulator.net_id, emulator.address, config=config, cell=cell) as backend:
            record = run_plan(plan, backend, cell, lookahead=500)
    finally:
        emulator.close()
    assert isinstance(emulator.model, SimulatedCellPlant)
    simulation = emulator.model.simulation
    assert record.actual_position.shape == (len(plan), 4, 6)
    assert record.wrench is not None and record.wrench.shape == (len(plan), 4, 6)
    # what the PLC executed is the plan, row for row, for all four movers
    np.testing.assert_allclose(record.plan.position, plan.position, atol=1e-9)
    error = record.following_error()
    assert error.max() < 2e-4  # m; the free movers within a tenth of a millimetre
    assert error[:, 2:].max() < 1e-4
    assert np.allclose(record.actual_position[-1, 2:, :2], [(0.84, 0.22), (0.84, 0.50)], atol=5e-5)
    offsets = simulation.product_offsets()
    assert np.abs(offsets[:, :2]).max() < 1e-4  # the products rode along
    assert emulator.brakes == []
