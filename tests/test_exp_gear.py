"""Gear calibration: the simulated IMU experiment recovers the plant's ratios; the CLI fits and writes TOML."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from magbot6d.cli import app
from magbot6d.experiments.gear_calibration import write_calibration_csv

runner = CliRunner()
LAB = Path(__file__).resolve().parents[1] / "src" / "magbot6d" / "data" / "lab.toml"


def _csv(tmp_path: Path, s_a: float = 0.12, s_b: float = 0.13) -> Path:
    rows = [("alpha", float(m), -s_a * m + 0.1) for m in range(0, 131, 10)]
    rows += [("beta", float(m), -s_b * m - 0.05) for m in range(0, 131, 10)]
    return write_calibration_csv(tmp_path / "imu.csv", rows)


def test_calibrate_gear_ratio_fits_and_writes(tmp_path: Path) -> None:
    data = _csv(tmp_path)
    plant = tmp_path / "plant.toml"
    shutil.copy(LAB, plant)
    result = runner.invoke(app, ["calibrate", "gear-ratio", str(data), "--json"])
    assert result.exit_code == 0, result.output
    fits = json.loads(result.stdout)["fits"]
    assert fits["alpha"]["ratio"] == pytest.approx(0.12) and fits["beta"]["ratio"] == pytest.approx(0.13)
    result = runner.invoke(app, ["calibrate", "gear-ratio", str(data), "--plant", str(plant), "--write"])
    assert result.exit_code == 0, result.output
    from magbot6d.config import load_plant

    loaded = load_plant(plant)
    assert loaded.platform.gear_ratio_alpha == pytest.approx(0.12)
    assert loaded.platform.gear_ratio_beta == pytest.approx(0.13)
    table = runner.invoke(app, ["calibrate", "gear-ratio", str(data)])
    assert table.exit_code == 0 and "s_a" in table.stdout


def test_calibrate_gear_ratio_errors(tmp_path: Path) -> None:
    data = _csv(tmp_path)
    result = runner.invoke(app, ["calibrate", "gear-ratio", str(data), "--write"])
    assert result.exit_code == 2 and "--plant" in result.output
    bad = tmp_path / "bad.csv"
    bad.write_text("axis,mover\nalpha,0\n")
    result = runner.invoke(app, ["calibrate", "gear-ratio", str(bad)])
    assert result.exit_code == 2 and "tilt_deg" in result.output


def test_simulated_calibration_recovers_the_plant_ratios(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    from magbot6d.experiments.gear_experiment import run_gear_calibration

    metrics = run_gear_calibration(tmp_path, progress=False)
    for key in ("s_a", "s_b"):
        m = metrics[key]
        assert m["fit"] == pytest.approx(m["true"], rel=0.01)
        assert m["r_squared"] > 0.999
    assert metrics["s_a"]["true"] == pytest.approx(0.119) and metrics["s_b"]["true"] == pytest.approx(0.131)
    # The readings file is what `calibrate gear-ratio` reads.
    result = runner.invoke(app, ["calibrate", "gear-ratio", str(tmp_path / "gear_readings.csv"), "--json"])
    assert json.loads(result.stdout)["fits"]["alpha"]["ratio"] == pytest.approx(metrics["s_a"]["fit"])
    assert (tmp_path / "gear_fit.png").exists() and (tmp_path / "report.md").exists()
