"""Plan files at the command line: `magbot6d check PLAN.npz`, `magbot6d run --plan`, and motions that start
wherever the machine stands (a guarded approach from the measured pose)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d.backends.replay import KinematicBackend
from magbot6d.cell import Plan, Record
from magbot6d.cli import app
from magbot6d.geometry import LAB_PLANT, Plant, TileLayout
from magbot6d.motion.motions import multi_axis_motion
from magbot6d.motion.run import run_record, trajectory_to_plan, with_approach

runner = CliRunner()
BIG = Plant(tiles=TileLayout(columns=6, rows=4), name="big")
PERIOD = 0.001


def _big_plant_file(tmp_path: Path) -> Path:
    path = tmp_path / "big.toml"
    path.write_text('[plant]\nname = "big"\n[tiles]\ncolumns = 6\nrows = 4\n', encoding="utf-8")
    return path


def _four_movers(gap_at_closest: float) -> Plan:
    """A MagBot resting on movers 0, 1 and two free movers 2, 3 that pass each other along y in 2 s.

    Mover 2 runs along x = 1.0 m, mover 3 along x = 1.0 + 0.155 + gap m, both turned 0: their footprints come
    ``gap_at_closest`` apart (negative: overlap) only where they are level in y, a few rows in the middle."""
    n = 2001
    t = np.arange(n) * PERIOD
    s = 0.5 - 0.5 * np.cos(math.pi * t / t[-1])  # rest to rest
    ds = 0.5 * math.pi / t[-1] * np.sin(math.pi * t / t[-1])
    dds = 0.5 * (math.pi / t[-1]) ** 2 * np.cos(math.pi * t / t[-1])
    pos = np.zeros((n, 4, 6))
    vel = np.zeros_like(pos)
    acc = np.zeros_like(pos)
    pos[:, :, 2] = LAB_PLANT.platform.flight_height
    half = 0.5 * LAB_PLANT.platform.mover_distance(0.24)
    pos[:, 0, :2] = (0.40 - half, 0.40)
    pos[:, 1, :2] = (0.40 + half, 0.40)
    travel = 0.60
    # mover 2 goes up from y = 0.10 to 0.70 while mover 3 comes down from 0.70 to 0.10: level at t = 1 s
    pos[:, 2, 0] = 1.0
    pos[:, 2, 1] = 0.10 + travel * s
    vel[:, 2, 1] = travel * ds
    acc[:, 2, 1] = travel * dds
    pos[:, 3, 0] = 1.0 + LAB_PLANT.mover.size_x + gap_at_closest
    pos[:, 3, 1] = 0.70 - travel * s
    vel[:, 3, 1] = -travel * ds
    acc[:, 3, 1] = -travel * dds
    return Plan(t, pos, vel, acc, np.array([[0, 1]]), np.ones((n, 1), bool), name="crossing")


def _first_row_closer_than(plan: Plan, a: int, b: int, need: float) -> tuple[int, float]:
    """Reference, row by row with the scalar footprint distance: the first row where movers a, b are closer than
    ``need``, and the smallest gap over the plan."""
    from magbot6d.workspace import footprint_distance

    gaps = [
        footprint_distance(plan.position[i, a, [0, 1, 5]], plan.position[i, b, [0, 1, 5]], LAB_PLANT.mover)
        for i in range(len(plan))
    ]
    close = np.array(gaps) < need
    return (int(np.argmax(close)) if close.any() else -1), float(min(gaps))


def test_check_refuses_movers_that_come_too_close_and_names_the_time(tmp_path: Path) -> None:
    plant_file = _big_plant_file(tmp_path)
    plan = _four_movers(-0.0001)  # they would overlap by 0.1 mm when level: the clearance goes first
    path = plan.save(tmp_path / "clash.npz")
    result = runner.invoke(app, ["check", str(path), "--plant", str(plant_file), "--json"])
    assert result.exit_code == 2, result.output
    data = json.loads(result.stdout)
    violation = data["violation"]
    assert data["ok"] is False
    assert set(violation["movers"]) == {"mover3", "mover4"}
    assert violation["limit"] == "mover clearance" and violation["bound"] == pytest.approx(0.005)
    row, _ = _first_row_closer_than(plan, 2, 3, LAB_PLANT.mover_clearance)
    assert violation["time"] == pytest.approx(plan.time[row], abs=1e-9)
    assert "t = " in result.stderr and "mover3 and mover4" in result.stderr
    # the same plan with the movers 10 mm apart passes; its smallest clearance is that gap, when they are level
    apart_plan = _four_movers(0.010)
    apart = apart_plan.save(tmp_path / "apart.npz")
    result = runner.invoke(app, ["check", str(apart), "--plant", str(plant_file), "--json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["ok"] is True and summary["movers"] == 4
    _, smallest = _first_row_closer_than(apart_plan, 2, 3, 0.0)
    assert summary["min_clearance_m"] == pytest.approx(smallest, abs=1e-9)
    assert summary["min_clearance_m"] == pytest.approx(0.010, abs=1e-9)
    assert 0.5 < summary["min_clearance_time"] < 1.5
    assert sorted(summary["min_clearance_between"]) == ["mover3", "mover4"]
    result = runner.invoke(app, ["check", str(apart), "--plant", str(plant_file)])
    assert result.exit_code == 0 and "smallest clearance 10.00 mm between mover3 and mover4" in result.stdout


def _corner_pass(cut: float) -> Plan:
    """A MagBot resting on movers 0, 1; mover 2 standing at (1.10, 0.40) m; mover 3 running diagonally (+x, +y)
    past mover 2's upper-left corner so that their corners overlap by ``cut`` along the diagonal (negative: they
    pass that far apart): at 0.47 m/s per axis the overlap lasts about ``cut`` / 0.47 m/s."""
    n = 2001
    t = np.arange(n) * PERIOD
    s = 0.5 - 0.5 * np.cos(math.pi * t / t[-1])
    ds = 0.5 * math.pi / t[-1] * np.sin(math.pi * t / t[-1])
    dds = 0.5 * (math.pi / t[-1]) ** 2 * np.cos(math.pi * t / t[-1])
    pos = np.zeros((n, 4, 6))
    vel = np.zeros_like(pos)
    acc = np.zeros_like(pos)
    pos[:, :, 2] = LAB_PLANT.platform.flight_height
    half = 0.5 * LAB_PLANT.platform.mover_distance(0.24)
    pos[:, 0, :2] = (0.40 - half, 0.75)
    pos[:, 1, :2] = (0.40 + half, 0.75)
    pos[:, 2, :2] = (1.10, 0.40)
    size, travel = LAB_PLANT.mover.size_x, 0.60
    # relative to mover 2: dy - dx = 2 size - cut along the whole pass, crossing the corner at half way
    pos[:, 3, 0] = 1.10 - size - travel / 2 + travel * s
    pos[:, 3, 1] = 0.40 + size - cut - travel / 2 + travel * s
    vel[:, 3, 0] = vel[:, 3, 1] = travel * ds
    acc[:, 3, 0] = acc[:, 3, 1] = travel * dds
    return Plan(t, pos, vel, acc, np.array([[0, 1]]), np.ones((n, 1), bool), name="corner pass")


def test_check_refuses_an_overlap_of_only_two_rows() -> None:
    """The issue's case: two movers' corners overlap for 2 ms only (every row is checked, not every tenth)."""
    from dataclasses import replace

    from magbot6d.cell import Cell
    from magbot6d.errors import GuardViolation
    from magbot6d.motion.guard import check_plan

    touching = Cell(replace(BIG, mover_clearance=0.0), 4, ((0, 1),))
    glitch = _corner_pass(0.0008)
    overlapping = [i for i in range(len(glitch)) if _gap(glitch, i) < 0.0]
    assert 1 <= len(overlapping) <= 2  # the reference sees the corners overlap for at most 2 ms
    with pytest.raises(GuardViolation) as caught:
        check_plan(glitch, touching)
    assert caught.value.limit == "mover overlap"  # clearance 0: touching is allowed, overlapping is not
    assert caught.value.time == pytest.approx(glitch.time[overlapping[0]], abs=1e-9)
    assert caught.value.movers == (2, 3)
    apart = _corner_pass(-0.002)
    assert min(_gap(apart, i) for i in range(len(apart))) > 0.0
    summary = check_plan(apart, touching)
    assert summary.min_clearance == pytest.approx(min(_gap(apart, i) for i in range(len(apart))), abs=1e-9)


def _gap(plan: Plan, i: int) -> float:
    from magbot6d.workspace import footprint_distance

    return footprint_distance(plan.position[i, 2, [0, 1, 5]], plan.position[i, 3, [0, 1, 5]], LAB_PLANT.mover)


def test_check_reports_a_bad_file_clearly(tmp_path: Path) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    result = runner.invoke(app, ["check", str(bad)])
    assert result.exit_code == 2
    assert "not a readable .npz file" in result.output
    result = runner.invoke(app, ["check", str(tmp_path)])
    assert result.exit_code == 2 and "is a directory" in result.output


def test_run_plan_executes_a_plan_file_on_the_simulation(tmp_path: Path) -> None:
    whole = trajectory_to_plan(multi_axis_motion("tilt_cos_sin", LAB_PLANT), LAB_PLANT)
    plan = whole.rows(0, 1500)  # its first 1.5 s: a plan file need not end at rest
    path = plan.save(tmp_path / "tilt.npz")
    out = tmp_path / "out"
    result = runner.invoke(app, ["run", "--plan", str(path), "--out", str(out), "--json"])
    assert result.exit_code == 0, result.output
    metrics = json.loads(result.stdout)
    record = Record.load(out / "record.npz")
    assert len(record) == len(plan) == metrics["rows"]
    np.testing.assert_allclose(record.plan.position, plan.position, atol=1e-12)  # what ran is what was planned
    # the simulated movers follow their setpoints to a few micrometres on the ideal plant
    assert metrics["max_following_error_mm"] < 0.05
    assert record.platform_actual is not None  # the simulation knows the platform's true pose


def _movers_alone(k: int, magbots: list[list[int]] | None = None, seconds: float = 0.4) -> Plan:
    """K movers side by side on the lab, each 40 mm along y and back to rest in ``seconds``; ``magbots``: pairs
    among them that carry a MagBot (standing at its movers' forward kinematics, riding along)."""
    n = round(seconds / PERIOD) + 1
    t = np.arange(n) * PERIOD
    s = 0.5 - 0.5 * np.cos(math.pi * t / t[-1])
    ds = 0.5 * math.pi / t[-1] * np.sin(math.pi * t / t[-1])
    dds = 0.5 * (math.pi / t[-1]) ** 2 * np.cos(math.pi * t / t[-1])
    pos = np.zeros((n, k, 6))
    vel = np.zeros_like(pos)
    acc = np.zeros_like(pos)
    pos[:, :, 2] = LAB_PLANT.platform.flight_height
    pos[:, :, 0] = 0.12 + 0.24 * np.arange(k)
    pos[:, :, 1] = 0.30 + 0.04 * s[:, None]
    vel[:, :, 1] = 0.04 * ds[:, None]
    acc[:, :, 1] = 0.04 * dds[:, None]
    pairs = np.array(magbots or [], dtype=np.intp).reshape(-1, 2)
    return Plan(t, pos, vel, acc, pairs, np.ones((n, len(pairs)), bool), name=f"{k} movers")


def test_run_plan_of_movers_without_a_magbot_runs_on_the_simulation(tmp_path: Path) -> None:
    """A plan of two movers and no MagBot (``magbots`` (0, 2)) is a cell of free movers: the simulation starts them
    at the plan's first row (it was refused at t = 0 against the paper's MagBot pose)."""
    path = _movers_alone(2, seconds=0.2).save(tmp_path / "movers.npz")
    result = runner.invoke(app, ["run", "--plan", str(path), "--out", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    metrics = json.loads(result.stdout)
    record = Record.load(tmp_path / "out" / "record.npz")
    assert record.plan.magbots.shape == (0, 2) and record.plan.mover_count == 2
    assert len(record) == metrics["rows"] == 201 and metrics["approach_s"] == 0.0
    np.testing.assert_allclose(record.plan.position, np.load(path)["position"], atol=1e-12)
    # the free movers follow a 40 mm move: their actual poses end where the plan ends, within a few micrometres
    assert metrics["max_following_error_mm"] < 0.05
    np.testing.assert_allclose(record.actual_position[-1, :, :2], record.plan.position[-1, :, :2], atol=5e-5)


def test_run_plan_of_k_movers_and_a_magbot_on_other_movers_runs_on_the_simulation(tmp_path: Path) -> None:
    """Four movers, the MagBot on movers 1 and 3 (not the paper's pair), movers 0 and 2 free beyond it: the
    simulation builds that cell, the MagBot at its movers' forward kinematics."""
    plan = _movers_alone(4, [[1, 3]], seconds=0.2)
    half = 0.5 * LAB_PLANT.platform.mover_distance(0.24)
    position = plan.position.copy()
    position[:, [1, 3], 0] = 0.48 - half, 0.48 + half  # the MagBot's pair at its rest distance, y 300-340 mm
    position[:, [0, 2], 0] = 0.24, 0.72  # the free movers 250 mm further up the tiles
    position[:, [0, 2], 1] += 0.25
    plan = Plan(plan.time, position, plan.velocity, plan.acceleration, plan.magbots, plan.coupled)
    path = plan.save(tmp_path / "cell.npz")
    result = runner.invoke(app, ["run", "--plan", str(path), "--out", str(tmp_path / "out"), "--json"])
    assert result.exit_code == 0, result.output
    record = Record.load(tmp_path / "out" / "record.npz")
    assert record.plan.mover_count == 4 and record.plan.magbots.tolist() == [[1, 3]]
    assert json.loads(result.stdout)["max_following_error_mm"] < 0.05
    assert record.platform_actual is not None and np.isfinite(record.platform_actual).all()


def test_a_motion_starts_wherever_the_machine_stands() -> None:
    """The plan begins with a guarded approach from the measured pose (not a refusal at t = 0)."""
    trajectory = multi_axis_motion("helix", LAB_PLANT)
    elsewhere = (0.30, 0.30, 0.22, 0.0, 0.0, 0.0)
    backend = KinematicBackend(LAB_PLANT, initial_pose=elsewhere)
    planned = with_approach(trajectory, backend, LAB_PLANT)
    assert planned.segments[0].name == "approach" and len(planned) > len(trajectory)
    np.testing.assert_allclose(planned.pose[0], elsewhere, atol=1e-9)
    np.testing.assert_allclose(planned.pose[-len(trajectory) :], trajectory.pose, atol=1e-12)
    record = run_record(planned, backend, plant=LAB_PLANT)
    assert len(record) == len(planned)
    # already there: nothing is prepended
    here = KinematicBackend(LAB_PLANT, initial_pose=tuple(trajectory.start_pose))
    assert len(with_approach(trajectory, here, LAB_PLANT)) == len(trajectory)
