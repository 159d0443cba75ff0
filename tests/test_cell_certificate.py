"""Whether a batch's lower bound is attainable, decided apart from the planner (a search over schedules of fastest
routes, the one guard on the schedule found), and the planner measured against it."""

from __future__ import annotations

import pytest

from magbot6d.cell import Cell
from magbot6d.geometry import Plant, TileLayout
from magbot6d.planning import CellPlanner, MoveMover
from magbot6d.planning.bench import random_batch, run_stream
from magbot6d.planning.certificate import TOLERANCE, certify

PERIOD = 0.01


def _cell(columns: int, rows: int, movers: int) -> Cell:
    plant = Plant(tiles=TileLayout(columns, rows), name=f"{columns} x {rows}")
    return Cell(plant, movers, (), name=plant.name)


def test_moves_in_their_own_rows_are_certified_and_the_planner_attains_the_bound() -> None:
    cell = _cell(4, 3, 3)
    starts = {0: (0, 0), 1: (3, 1), 2: (0, 2)}
    tasks = [MoveMover(0, (3, 0)), MoveMover(1, (0, 1)), MoveMover(2, (2, 2))]
    verdict = certify(cell, starts, {}, tasks, period=PERIOD)
    assert verdict.attained, verdict
    assert verdict.makespan_ticks is not None
    assert verdict.makespan_ticks <= verdict.bound_ticks * (1 + TOLERANCE) + 1
    planner = CellPlanner(cell, starts, {}, period=PERIOD)
    outcomes = planner.submit_many(tasks)
    assert all(o.done for o in outcomes)
    planner.plan()  # the guard on every sample
    assert planner.end_tick <= verdict.bound_ticks + 2


def test_a_swap_on_one_row_is_proved_unattainable() -> None:
    # mover1 must pass the tile mover2 stands on, mover2 must go where mover1 stands: no schedule exists at all
    cell = _cell(3, 1, 2)
    verdict = certify(cell, {0: (0, 0), 1: (1, 0)}, {}, [MoveMover(0, (2, 0)), MoveMover(1, (0, 0))], period=PERIOD)
    assert verdict.status == "unattainable" and verdict.makespan_ticks is None
    assert "mover1" in verdict.reason and "mover2 still stands on tile [1, 0]" in verdict.reason
    without_proof = certify(cell, {0: (0, 0), 1: (1, 0)}, {}, [MoveMover(0, (2, 0)), MoveMover(1, (0, 0))],
                            period=PERIOD, prove=False)  # fmt: skip
    assert without_proof.status == "not in the family"  # the exhaustive search agrees


def test_a_crossing_that_needs_a_wait_is_certified_with_the_wait() -> None:
    # mover2 crosses mover1's row; both fastest, at once, they would meet at tile (2, 1): one of them must wait, and
    # the longer move (6 tiles against 2) leaves slack enough for the shorter one to wait or go first
    cell = _cell(7, 3, 2)
    tasks = [MoveMover(0, (6, 1)), MoveMover(1, (2, 2))]
    verdict = certify(cell, {0: (0, 1), 1: (2, 0)}, {}, tasks, period=PERIOD)
    assert verdict.attained, verdict
    assert verdict.departures["mover1"] == 0 and verdict.departures["mover2"] > 0  # the shorter move waits


@pytest.mark.parametrize(
    ("size", "seeds", "proofs"), [((4, 0, 4, 3), range(100, 106), 1), ((6, 1, 8, 6), range(100, 101), 0)]
)
def test_certified_batches_pass_the_guard_and_the_planner_is_within_1_5x(
    size: tuple[int, int, int, int], seeds: range, proofs: int
) -> None:
    certified = proved = 0
    for seed in seeds:
        cell, movers_at, magbots_at, batch = random_batch(*size, seed)
        verdict = certify(cell, movers_at, magbots_at, batch, period=PERIOD, node_budget=5000)
        assert "guard" not in verdict.reason  # the tile model is conservative: the guard never refuses a schedule
        if verdict.status == "unattainable":  # then no planner can end by the bound: this one does not either
            planner = CellPlanner(cell, movers_at, magbots_at, period=PERIOD)
            ends = [o.end for o in planner.submit_many(batch)]
            assert max(ends) > (verdict.bound_ticks + TOLERANCE * verdict.bound_ticks) * PERIOD, verdict.reason
            proved += 1
        if not verdict.attained:
            continue
        certified += 1
        one = run_stream(*size, size[0] - size[1], seed, arrival_gap=0.0, sequential=False, platform_share=0.0)
        assert one.violation is None
        assert one.makespan <= 1.5 * one.lower_bound, (seed, one.makespan, one.lower_bound)
        assert one.lower_bound == pytest.approx(verdict.bound_ticks * PERIOD)  # the same bound, found apart
    assert certified >= 1 and proved >= proofs
