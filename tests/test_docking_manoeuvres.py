"""Drop-off and pick-up: planned and guarded, measured success, named failures, the experiment and its command."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d import GuardViolation, OutOfWorkspace
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.docking import check_plan, drop_off, mover_move, pick_up, retreat_movers
from magbot6d.motion.timing import MotionLimits
from magbot6d.sim.docking import DEFAULT_STATION, Station


def test_plans_respect_the_mover_limits_and_are_continuous() -> None:
    start = np.array(DEFAULT_STATION.hold_pose) + np.array([0.0, -0.2, 0.0, 0.0, 0.0, 0.0])
    plan = drop_off(start, DEFAULT_STATION, LAB_PLANT)
    assert [p.name for p in plan.phases] == ["approach", "insert", "release", "slide_out", "retreat"]
    limits = MotionLimits.from_plant(LAB_PLANT)
    for phase in plan.phases:
        vel = phase.movers.velocity
        assert np.hypot(vel[:, :, 0], vel[:, :, 1]).max() <= limits.velocity + 1e-9
    positions = plan.positions()
    assert np.abs(np.diff(positions, axis=0)).max() < limits.velocity * plan.period + 1e-9
    back = pick_up(plan.end, DEFAULT_STATION, LAB_PLANT)
    assert [p.name for p in back.phases] == ["under_forks", "insert", "seat", "extract"]
    np.testing.assert_allclose(back.start, retreat_movers(LAB_PLANT, DEFAULT_STATION))


def test_mover_move_is_rest_to_rest_and_time_optimal_in_speed() -> None:
    start = np.array([[0.2, 0.3, 0.0], [0.6, 0.3, 0.0]])
    end = start + np.array([[-0.3, 0.0, 0.0], [0.0, 0.1, 0.1]])
    limits = MotionLimits.from_plant(LAB_PLANT, velocity=1.0, acceleration=5.0)
    pos, vel, acc = mover_move(start, end, limits)
    np.testing.assert_allclose(pos[0], start)
    np.testing.assert_allclose(pos[-1], end)
    assert np.abs(vel[[0, -1]]).max() == 0.0 and np.abs(acc[[0, -1]]).max() == 0.0
    speed = np.hypot(vel[:, :, 0], vel[:, :, 1]).max()
    assert speed == pytest.approx(1.0, rel=1e-3)  # the longer move reaches the limit
    assert np.hypot(acc[:, :, 0], acc[:, :, 1]).max() <= 5.0 + 1e-6


def test_guard_rejects_a_station_off_the_tiles() -> None:
    far = Station(0.12, 0.60, 0.0, 0.27)  # movers would slide out beyond the tile edge
    start = np.array(far.hold_pose) + np.array([0.2, -0.2, 0.0, 0.0, 0.0, 0.0])
    with pytest.raises((GuardViolation, OutOfWorkspace)):
        drop_off(start, far, LAB_PLANT)
    plan = drop_off(np.array(DEFAULT_STATION.hold_pose) - [0, 0.2, 0, 0, 0, 0], DEFAULT_STATION, LAB_PLANT)
    plan.phases[3].movers.position[10, 0, 0] += 0.01  # a jump in the middle
    with pytest.raises(GuardViolation):
        check_plan(plan, LAB_PLANT)


def test_drop_off_and_pick_up_succeed_measured() -> None:
    from magbot6d.experiments.docking import cycle

    drop, pick = cycle(DEFAULT_STATION, DEFAULT_STATION, seed=3)
    assert drop.success, drop.detail
    assert pick is not None and pick.success, pick.detail
    # the machine's verdicts (load transfer in the simulated controllers' z forces) agree with the truth
    for trial in (drop, pick):
        assert trial.verdict_source == "simulation_truth"
        assert trial.machine is not None and trial.machine.source == "load_transfer" and trial.agree is True
    assert drop.metrics["rest_position_error_mm"] < 1.5
    assert drop.metrics["rest_speed_mm_s"] < 1.0
    assert drop.metrics["free_move_shift_mm"] < 0.3
    assert pick.metrics["follow_position_error_mm"] < 1.0


def test_misplaced_station_fails_and_is_named() -> None:
    from magbot6d.experiments.docking import cycle

    drop, pick = cycle(DEFAULT_STATION, DEFAULT_STATION.offset(dx=0.003), seed=1)
    assert not drop.success and drop.failure in ("jam", "miss", "fall")
    assert pick is None
    drop, _ = cycle(DEFAULT_STATION, DEFAULT_STATION.offset(dyaw=math.radians(-1.0)), seed=1)
    assert not drop.success and drop.failure == "miss"  # one fork's counter pin never reached its spring pin


def test_experiment_command_prints_one_json_object(tmp_path) -> None:
    from magbot6d.cli import app

    result = CliRunner().invoke(
        app,
        ["experiment", "docking", "--trials", "1", "--sweep-trials", "0", "--quiet", "--json", "--out", str(tmp_path)],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    for kind in ("drop_off", "pick_up"):
        assert data[kind]["trials"] == 1 and data[kind]["success"] == 1
    assert (tmp_path / "report.md").exists() and (tmp_path / "metrics.json").exists()
    assert (tmp_path / "sweep.png").exists()


def test_reconfiguration_story_command(tmp_path) -> None:
    from magbot6d.cli import app

    result = CliRunner().invoke(app, ["experiment", "reconfiguration", "--json", "--out", str(tmp_path), "--seed", "2"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["success"] is True
    assert data["drop_off"]["success"] == 1 and data["pick_up"]["success"] == 1
    assert data["transport"]["success"] and data["transport"]["docked_magbot_max_shift_mm"] < 0.3
    assert (tmp_path / "story.png").exists() and (tmp_path / "report.md").exists()


def test_failure_classes_of_the_pose_checks() -> None:
    from magbot6d.experiments.docking import SuccessCriteria, fell

    hold = np.array(DEFAULT_STATION.hold_pose)
    criteria = SuccessCriteria()
    assert fell(hold - np.array([0, 0, 0.0006, 0, 0, 0]), DEFAULT_STATION, criteria) is None  # resting on the prongs
    assert "below" in (fell(hold - np.array([0, 0, 0.02, 0, 0, 0]), DEFAULT_STATION, criteria) or "")
    assert "tipped" in (fell(hold + np.array([0, 0, 0, math.radians(5), 0, 0]), DEFAULT_STATION, criteria) or "")


@pytest.mark.slow
def test_ten_drop_offs_and_ten_pick_ups_like_the_paper() -> None:
    from magbot6d.experiments.docking import run_docking

    metrics = run_docking(10, seed=0, sweep={}).to_json()
    assert metrics["drop_off"]["success"] == 10 and metrics["drop_off"]["trials"] == 10
    assert metrics["pick_up"]["success"] == 10 and metrics["pick_up"]["trials"] == 10


def test_run_plan_streams_a_drop_off_on_a_backend_and_records_every_phase() -> None:
    from magbot6d.backends.replay import KinematicBackend
    from magbot6d.motion.docking import plan_setpoints, run_plan

    start = np.array(DEFAULT_STATION.hold_pose) + np.array([0.0, -0.15, 0.0, 0.0, 0.0, 0.0])
    plan = drop_off(start, DEFAULT_STATION, LAB_PLANT)
    backend = KinematicBackend(LAB_PLANT, initial_pose=start)
    record = run_plan(plan, backend, plant=LAB_PLANT)
    planned = plan_setpoints(plan, LAB_PLANT)
    assert len(record) == len(plan)
    assert np.allclose(record.mover_set, planned.position, atol=1e-12)
    assert [name for name, _ in record.phases] == [p.name for p in plan.phases]
    assert record.phase("retreat").stop == len(plan)
    assert set(record.phase_following_error()) == {p.name for p in plan.phases}
    assert np.allclose(record.mover_set[:, :, 2], LAB_PLANT.platform.flight_height)
    with pytest.raises(GuardViolation, match="start"):  # the movers are now where the drop-off ended
        run_plan(plan, backend, plant=LAB_PLANT)
