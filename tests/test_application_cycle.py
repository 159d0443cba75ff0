"""Application example: rack, product, container; one cycle delivers the product, measured from its pose."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d import ConfigError
from magbot6d.experiments.application import CyclePlan, cycle_poses, cycle_trajectory, run_application
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.timing import MotionLimits, mover_peaks
from magbot6d.sim.application import LAYOUT, ApplicationLayout


def test_layout_is_checked() -> None:
    with pytest.raises(ConfigError):
        ApplicationLayout(tine_x=(0.05, 0.07))  # tines would hit the rack ledges
    with pytest.raises(ConfigError):
        ApplicationLayout(floor_top=0.27, wall_top=0.26)
    assert LAYOUT.inside_container(np.array([LAYOUT.container_x, LAYOUT.product_y, LAYOUT.floor_top + 0.015]))
    assert not LAYOUT.inside_container(LAYOUT.product_home)


def test_cycle_is_within_the_mover_limits_and_the_target_time() -> None:
    trajectory = cycle_trajectory(LAB_PLANT)
    peaks = mover_peaks(trajectory, LAB_PLANT)
    assert not peaks.violations(MotionLimits.from_plant(LAB_PLANT))
    assert peaks.velocity <= 2.0 + 1e-9 and peaks.acceleration <= 10.0 + 1e-6
    assert trajectory.duration <= 4.3
    poses = cycle_poses()
    # Heights: tines under the product while inserting, product above the walls while carried.
    assert poses["inserted"][2] + LAYOUT.tine_thickness < LAYOUT.rack_top
    assert poses["over_container"][2] + LAYOUT.tine_thickness > LAYOUT.wall_top
    assert poses["lowered"][2] + LAYOUT.tine_thickness < LAYOUT.floor_top


def test_trials_deliver_the_product_and_report_json(tmp_path) -> None:
    from magbot6d.cli import app

    result = CliRunner().invoke(
        app, ["experiment", "application", "--trials", "2", "--seed", "4", "--quiet", "--json", "--out", str(tmp_path)]
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["success"] == 2 and data["trials"] == 2
    assert data["cycle_time_s"]["median"] <= 4.3 and data["cycle_time_s"]["max"] <= 4.3
    assert data["throughput_per_min"] == pytest.approx(60.0 / data["cycle_time_s"]["median"])
    # home to home: the executed setpoints times the cycle, first to last, i.e. the planned cycle (one study, one
    # definition on every backend)
    assert data["cycle_time_s"]["median"] == pytest.approx(cycle_trajectory(LAB_PLANT).duration, abs=1e-9)
    assert data["verdict_source"] == "simulation_truth"
    assert data["cycle_time_source"] == "executed setpoints x PLC cycle"
    for run in data["runs"]:
        assert LAYOUT.inside_container(np.array(run["product_final_mm"]) / 1e3)
    assert (tmp_path / "report.md").exists() and (tmp_path / "cycle.png").exists()


def test_a_too_low_carry_height_is_detected_as_a_failure() -> None:
    metrics = run_application(1, plan=replace(CyclePlan(), carry_z=0.245), placement_noise=(0.0, 0.0)).to_json()
    assert metrics["success"] == 0
    detail = metrics["runs"][0]["detail"]
    assert "container" in detail or "rack" in detail  # named: what the MagBot or product hit


def test_placement_noise_is_seeded() -> None:
    a = run_application(1, seed=7, placement_noise=(0.002, math.radians(2.0))).to_json()
    b = run_application(1, seed=7, placement_noise=(0.002, math.radians(2.0))).to_json()
    assert a["runs"][0]["product_offset_mm_deg"] == b["runs"][0]["product_offset_mm_deg"]
    assert a["runs"][0]["product_final_mm"] == b["runs"][0]["product_final_mm"]


@pytest.mark.slow
def test_ten_cycles_like_the_paper() -> None:
    metrics = run_application(10, seed=0).to_json()
    assert metrics["success"] == 10
    assert metrics["cycle_time_s"]["max"] <= 3.5  # the stretch target
