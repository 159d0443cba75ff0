"""The online cell planner against an independent validator: the one guard on every sample of every plan, and the
math of the runs (a route in an empty cell takes exactly the time of its ruckig runs)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from magbot6d.cell import Cell
from magbot6d.geometry import Plant, TileLayout
from magbot6d.motion.guard import check_plan
from magbot6d.motion.timing import MotionLimits
from magbot6d.planning import CellPlanner, MoveMagBot, MoveMover, PlatformMotion
from magbot6d.planning.bench import run_stream
from magbot6d.planning.profiles import run_profile

PERIOD = 0.01
PLANT = Plant(tiles=TileLayout(6, 4), name="6 x 4")


def _planner(plant: Plant = PLANT) -> CellPlanner:
    cell = Cell(plant, 5, ((0, 1),), name=plant.name)
    return CellPlanner(cell, {2: (0, 0), 3: (5, 3), 4: (5, 0)}, {0: (2, 1)}, period=PERIOD)


def test_a_run_is_ruckig_time_optimal_within_the_mover_limits() -> None:
    limits = MotionLimits.from_plant(PLANT)
    run = run_profile(3, 0.24, limits, PERIOD)
    assert run.s[0] == 0.0 and run.s[-1] == pytest.approx(0.72) and run.v[-1] == 0.0
    assert np.abs(run.v).max() <= limits.velocity * (1 + 1e-6)
    assert np.abs(run.a).max() <= limits.acceleration * (1 + 1e-6)
    assert np.all(np.diff(run.s) >= -1e-12)  # monotone: the tile windows hold
    # every sample lies inside the tiles its window names (centre within one tile of tile i)
    for i, (lo, hi) in enumerate(run.windows):
        outside = np.ones(run.s.shape[0], bool)
        outside[lo:hi] = False
        assert np.all(np.abs(run.s[outside] / 0.24 - i) >= 1 - 1e-9)


def test_a_route_in_an_empty_cell_takes_its_runs_time_and_passes_the_guard() -> None:
    planner = _planner()
    outcome = planner.submit(MoveMover(2, (3, 2)))
    limits = MotionLimits.from_plant(PLANT)
    expected = (run_profile(3, 0.24, limits, PERIOD).ticks + run_profile(2, 0.24, limits, PERIOD).ticks) * PERIOD
    assert outcome.done and outcome.end - outcome.start == pytest.approx(expected)
    plan, _ = planner.plan()
    check_plan(plan, planner.cell)  # the independent validator, again
    assert plan.position[-1, 2, :2] == pytest.approx(planner.grid.centre((3, 2)))


def test_movers_crossing_and_a_magbot_are_planned_collision_free() -> None:
    planner = _planner()
    tasks = [MoveMover(2, (5, 2)), MoveMover(3, (0, 2)), MoveMover(4, (0, 3)), MoveMagBot(0, (2, 2))]
    outcomes = planner.submit_many(tasks)
    assert all(o.done for o in outcomes), [o.reason for o in outcomes]
    plan, check = planner.plan()
    assert check is not None and check.min_clearance is not None and check.min_clearance >= 0.025 - 1e-9
    check_plan(plan, planner.cell)
    assert plan.position[-1, 0, 0] == pytest.approx(planner.grid.centre((2, 2))[0] - 0.03)


def test_a_task_arriving_later_leaves_what_was_planned_before_unchanged() -> None:
    planner = _planner()
    planner.submit(MoveMover(2, (5, 1)))
    before, _ = planner.plan()
    outcome = planner.submit(MoveMover(3, (0, 1)), now=0.5)  # arrives while mover3 is on its way
    after, _ = planner.plan()
    arrival = round(0.5 / PERIOD)
    assert outcome.done and outcome.start >= 0.5
    np.testing.assert_array_equal(after.position[:arrival], before.position[:arrival])


def test_an_infeasible_task_is_refused_with_the_reason_and_the_plan_stays_valid() -> None:
    plant = Plant(tiles=TileLayout(4, 1), name="one row")
    cell = Cell(plant, 2, (), name="one row")
    planner = CellPlanner(cell, {0: (0, 0), 1: (3, 0)}, {}, period=PERIOD)
    outcome = planner.submit(MoveMover(0, (3, 0)))  # mover2 stands there and has nowhere to go
    assert not outcome.done and "no collision-free route" in outcome.reason
    assert not planner.submit(MoveMover(0, (9, 0))).done
    plan, _ = planner.plan()
    check_plan(plan, cell)


def test_platform_motions_pass_the_guard_or_are_refused_with_its_reason() -> None:
    planner = _planner()
    done = planner.submit(PlatformMotion(0, None, (0.01, 0.0, 0.25, 0.01, -0.01, 0.0), hold=0.1))
    refused = planner.submit(PlatformMotion(0, None, (0.0, 0.0, 0.30, 0.0, 0.0, 0.0)))
    assert done.done, done.reason
    assert not refused.done and "platform z" in refused.reason
    plan, _ = planner.plan()
    check_plan(plan, planner.cell)


def test_a_random_online_stream_is_done_without_a_collision() -> None:
    result = run_stream(6, 1, 5, 4, 25, seed=4, period=PERIOD, platform_share=0.0)
    measures = result.to_json()
    assert result.violation is None and measures["collisions"] == 0
    assert measures["tasks_done"] == measures["tasks"] == 25
    assert measures["throughput_vs_sequential"] > 1.0
    assert measures["makespan_vs_lower_bound"] >= 1.0  # a lower bound is never beaten
    # the tighter bound: the busiest agent's tasks alone, each its own duration in an empty cell, back to back
    per_agent: dict[str, float] = {}
    for o in result.outcomes:
        per_agent[o.agent or ""] = per_agent.get(o.agent or "", 0.0) + o.alone
    assert measures["lower_bound_busiest_agent_s"] == pytest.approx(max(per_agent.values()))
    assert measures["lower_bound_s"] == pytest.approx(max(o.alone for o in result.outcomes))
    assert 1.0 <= measures["makespan_vs_busiest_agent"] <= measures["makespan_vs_lower_bound"]
    check_plan(result.plan, result.cell)


def test_a_magbot_is_dropped_at_a_station_and_picked_up_by_its_movers() -> None:
    from magbot6d.planning import DropMagBot, PickUpMagBot

    cell = Cell(PLANT, 4, ((0, 1),), name=PLANT.name)
    planner = CellPlanner(cell, {2: (0, 0), 3: (5, 3)}, {0: (2, 0)}, period=PERIOD)
    drop = planner.submit(DropMagBot(0, (2, 2)))
    blocked = planner.submit(MoveMover(2, (2, 2)))  # the docked MagBot holds the station's tiles
    free = planner.submit(MoveMover(0, (0, 3)))  # its movers are free movers now
    pick = planner.submit(PickUpMagBot(0, movers=(0, 1)))
    assert drop.done and free.done and pick.done, (drop.reason, free.reason, pick.reason)
    assert not blocked.done
    plan, _ = planner.plan()
    check_plan(plan, cell)
    rows = np.nonzero(~plan.coupled[:, 0])[0]
    assert rows.size and round(drop.end / PERIOD) >= rows[0] and rows[-1] < round(pick.end / PERIOD)
    assert plan.coupled[-1, 0] and planner.agent("MagBot 1").anchor == (2, 1)


def test_a_dropped_magbot_is_picked_up_by_two_other_free_movers(tmp_path: Path) -> None:
    from magbot6d.cell import Plan
    from magbot6d.errors import ConfigError, GuardViolation
    from magbot6d.planning import DropMagBot, PickUpMagBot

    cell = Cell(PLANT, 4, ((0, 1),), name=PLANT.name)
    planner = CellPlanner(cell, {2: (0, 0), 3: (5, 3)}, {0: (2, 0)}, period=PERIOD)
    drop = planner.submit(DropMagBot(0, (2, 2)))
    away = [planner.submit(MoveMover(0, (0, 3))), planner.submit(MoveMover(1, (5, 0)))]  # its own movers leave
    pick = planner.submit(PickUpMagBot(0))  # the two free movers that get there first: movers 3 and 4
    assert drop.done and pick.done and all(o.done for o in away), (drop.reason, pick.reason)
    after = planner.submit(MoveMagBot(0, (0, 2)))  # it rides on them now
    assert after.done, after.reason
    plan, check = planner.plan()
    assert check is not None
    np.testing.assert_array_equal(plan.magbots, [[0, 1], [2, 3]])
    np.testing.assert_array_equal(plan.ids, [0, 0])
    seated = int(np.argmax(plan.coupled[:, 1]))
    # the old pair rides until the drop, the new one from the pick-up on: never both, never neither past it
    assert plan.coupled[0, 0] and not plan.coupled[seated:, 0].any() and plan.coupled[seated:, 1].all()
    assert not plan.coupled[:seated, 1].any() and seated < round(pick.end / PERIOD)
    # the independent check: the plan file round trip and the one guard on every sample of it, with its pairs
    path = plan.save(tmp_path / "plan.npz")
    again = Plan.load(path)
    assert again.repaired
    check_plan(again, Cell.for_plan(again, PLANT))
    assert planner.agent("MagBot 1").movers == (2, 3)
    assert "carries MagBot 1" in planner.submit(MoveMover(2, (1, 1))).reason
    # a plan in which the MagBot rode both pairs at once, or the old pair got close to its movers, is refused
    both = plan.coupled.copy()
    both[seated:, 0] = True
    with pytest.raises(ConfigError, match="coupled at once"):
        Plan(plan.time, plan.position, plan.velocity, plan.acceleration, plan.magbots, both, magbot_ids=plan.ids)
    close = plan.position.copy()
    close[:seated, 3, :2] = close[:seated, 2, :2] + [0.158, 0.0]  # movers 3 and 4 3 mm apart before they ride
    bad = Plan(plan.time, close, plan.velocity, plan.acceleration, plan.magbots, plan.coupled, magbot_ids=plan.ids)
    with pytest.raises(GuardViolation, match="clearance"):
        check_plan(bad, Cell.for_plan(bad, PLANT))
