"""A whole cell in simulation: K movers, MagBots on pairs of them, free movers carrying products (issue 13)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from magbot6d.backends.factory import open_backend
from magbot6d.backends.sim import SimBackend
from magbot6d.backends.sim_cell import CellSimBackend
from magbot6d.cell import Cell
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.cell_moves import magbot_move, mover_line, side_by_side
from magbot6d.motion.run import run_plan
from magbot6d.sim.free_movers import Product

START = (0.36, 0.36, 0.24, 0.0, 0.0, 0.0)
END = (0.36, 0.38, 0.25, 0.0, 0.0, 0.0)


def four_mover_plan():
    """One MagBot (movers 0, 1) moving up and sideways while free movers 2 and 3 carry products past it."""
    return side_by_side(
        [
            magbot_move(START, END, LAB_PLANT),
            mover_line((0.84, 0.12), (0.84, 0.22), LAB_PLANT),
            mover_line((0.84, 0.60), (0.84, 0.50), LAB_PLANT),
        ],
        [(0, 1)],
        hold=0.05,
    )


@pytest.fixture(scope="module")
def four_movers():
    plan = four_mover_plan()
    cell = Cell(plant=LAB_PLANT, movers=4, magbots=((0, 1),))
    backend = open_backend(
        "sim", cell=cell, start_movers=plan.position[0], products={2: Product(), 3: Product(mass=0.5)}
    )
    record = run_plan(plan, backend, cell)
    offsets = backend.product_offsets()
    backend.close()
    return plan, record, offsets


def test_four_mover_cell_runs_a_guarded_plan_with_free_movers_following(four_movers) -> None:
    plan, record, offsets = four_movers
    assert isinstance(record.actual_position, np.ndarray)
    assert record.actual_position.shape == (len(plan), 4, 6)
    assert record.wrench is not None and record.wrench.shape == (len(plan), 4, 6)
    error = record.following_error()
    # The free movers follow their lines (0.5 m/s, 3 m/s^2) within a tenth of a millimetre all the way ...
    assert error[:, 2:].max() < 1e-4
    # ... and really moved: 100 mm in y each, ending within 0.05 mm of their targets.
    assert np.allclose(record.actual_position[-1, 2, :2], (0.84, 0.22), atol=5e-5)
    assert np.allclose(record.actual_position[-1, 3, :2], (0.84, 0.50), atol=5e-5)
    # The products ride on their movers (placed at the top centre, half their height above it) without sliding.
    assert np.abs(offsets[:, :2]).max() < 1e-4
    assert np.allclose(offsets[:, 2], 0.03, atol=5e-4)
    # The controllers carry each product's weight on top of the mover's own (no gravity compensation trick):
    # 0.3 and 0.5 kg, seen in the z force the integrators hold at the end.
    fz = record.wrench[-1, 2:, 2] - LAB_PLANT.mover.mass * 9.80665
    assert np.allclose(fz, (0.3 * 9.80665, 0.5 * 9.80665), rtol=0.02)


def test_magbot_in_a_cell_moves_as_it_does_alone(four_movers) -> None:
    """The MagBot's own figures are those of the one-MagBot simulation: the free movers do not disturb it."""
    plan, record, _ = four_movers
    alone = open_backend("sim", start_pose=START)
    assert isinstance(alone, SimBackend)
    single = plan.position[:, :2]
    from magbot6d.cell.plan import Plan

    own = Plan(plan.time, single, plan.velocity[:, :2], plan.acceleration[:, :2], plan.magbots, plan.coupled)
    reference = run_plan(own, alone)
    alone.close()
    diff = np.abs(record.actual_position[:, :2, :2] - reference.actual_position[:, :, :2]).max()
    assert diff < 1e-6  # m: the same MagBot motion to well under a micrometre
    assert record.platform_actual is not None and reference.platform_actual is not None
    assert np.abs(record.platform_actual[:, 0, :3] - reference.platform_actual[:, 0, :3]).max() < 1e-6


def test_two_magbots_on_four_movers_follow_their_plans() -> None:
    plant = replace(LAB_PLANT, tiles=replace(LAB_PLANT.tiles, columns=6, rows=4))
    moves = [
        ((0.36, 0.30, 0.24, 0.0, 0.0, 0.0), (0.38, 0.30, 0.25, 0.0, 0.0, 0.0)),
        ((1.08, 0.66, 0.24, 0.0, 0.0, 0.0), (1.06, 0.65, 0.23, 0.0, 0.0, 0.0)),
    ]
    plan = side_by_side([magbot_move(a, b, plant) for a, b in moves], [(0, 1), (2, 3)])
    cell = Cell(plant=plant, movers=4, magbots=((0, 1), (2, 3)))
    backend = open_backend("sim", cell=cell, start_movers=plan.position[0])
    assert isinstance(backend, CellSimBackend)
    record = run_plan(plan, backend, cell)
    backend.close()
    assert record.actual_position.shape == (len(plan), 4, 6)
    assert record.following_error().max() < 1e-4
    assert record.platform_actual is not None and record.platform_actual.shape == (len(plan), 2, 6)
    for m, (_, end) in enumerate(moves):
        assert np.allclose(record.platform_actual[-1, m, :3], end[:3], atol=1e-4)


def test_open_backend_refuses_bad_cells() -> None:
    cell = Cell(plant=LAB_PLANT, movers=3, magbots=((0, 1),))
    with pytest.raises(ConfigError, match="start poses"):
        open_backend("sim", cell=cell)
    with pytest.raises(ConfigError, match=r"\(3, 6\) or \(3, 3\)"):
        open_backend("sim", cell=cell, start_movers=np.zeros((2, 3)))
    start = np.array([[0.16, 0.36, 0.0], [0.56, 0.36, 0.0], [0.84, 0.6, 0.0]])
    with pytest.raises(ConfigError, match="only free movers carry products"):
        open_backend("sim", cell=cell, start_movers=start, products={0: Product()})
    bad = start.copy()
    bad[1, 0] = 0.9  # 740 mm apart: no MagBot pose
    with pytest.raises(ConfigError, match="MagBot 0 on movers 0 and 1"):
        open_backend("sim", cell=cell, start_movers=bad)


def test_default_cell_opens_the_single_magbot_backend() -> None:
    backend = open_backend("sim", cell=Cell.single(), start_pose=START)
    assert isinstance(backend, SimBackend)
    backend.close()


def test_free_movers_are_in_the_snapshots_and_the_divergence_guard() -> None:
    from magbot6d.errors import SimulationError
    from magbot6d.sim import Simulation
    from magbot6d.sim.free_movers import FreeMover

    sim = Simulation(LAB_PLANT, free_movers=[FreeMover((0.84, 0.36, 0.0), Product())], settle_time=0.1)
    sim.reset(START)
    sim.set_free_mover_target(0, (0.84, 0.37, 0.0), (0.1, 0.0, 0.0))
    state = sim.get_state()
    sim.step(50)
    after = (sim.free_mover_poses().copy(), sim.product_positions().copy())
    sim.set_state(state)
    sim.step(50)
    assert np.array_equal(sim.free_mover_poses(), after[0]) and np.array_equal(sim.product_positions(), after[1])
    sim.set_free_mover_target(0, (0.60, 0.36, 0.0))  # a 240 mm jump of the setpoint: the mover cannot follow
    with pytest.raises(SimulationError, match="free0/mover"):
        sim.step(20)
