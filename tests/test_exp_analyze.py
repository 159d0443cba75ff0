"""analyze accuracy: the CSV format, RunRecord CSVs, and clear errors on malformed logs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d.cli import app
from magbot6d.errors import ConfigError
from magbot6d.experiments.analyze import accuracy_table, read_accuracy_log

runner = CliRunner()
HEADER = "time_s,x_set_mm,x_meas_mm,z_set_mm,z_meas_mm,gamma_set_deg,gamma_meas_deg,segment\n"


def _log(tmp_path: Path, body: str, header: str = HEADER, name: str = "log.csv") -> Path:
    path = tmp_path / name
    path.write_text("# VICON export\n" + header + body)
    return path


def test_table_from_a_small_log(tmp_path: Path) -> None:
    body = "0.0,480,480.5,240,240.2,0,0.03,a\n\n0.1,481,480.0,240,239.6,1,0.99,a\n0.2,482,482.0,240,240.0,2,2.0,b\n"
    result = accuracy_table(_log(tmp_path, body))
    assert result["axes"] == ["x", "z", "gamma"] and result["rows"] == 3
    x = result["overall"]["x_mm"]
    assert x["mae"] == pytest.approx(0.5) and x["max"] == pytest.approx(1.0)
    assert result["overall"]["gamma_deg"]["mae"] == pytest.approx((0.03 + 0.01) / 3)
    assert "position_norm_mm" not in result["overall"]
    assert result["segments"]["b"]["x_mm"]["mae"] == pytest.approx(0.0)
    assert result["segments"]["a"]["samples"]["count"] == 2


def test_run_record_csv_is_a_valid_log(tmp_path: Path) -> None:
    pytest.importorskip("mujoco")
    from magbot6d.experiments.tracking import record_errors, run_simulated
    from magbot6d.motion.motions import single_axis_sweep

    record = run_simulated(single_axis_sweep("gamma", count=1, repeats=1))
    path = record.save(tmp_path / "run.csv")
    result = accuracy_table(path)
    assert result["axes"] == ["x", "y", "z", "alpha", "beta", "gamma"]
    expected = record_errors(record)
    for key in ("x_mm", "gamma_deg", "position_norm_mm", "rotation_norm_deg"):
        assert result["overall"][key]["mae"] == pytest.approx(expected[key]["mae"], rel=1e-6, abs=1e-9)
    assert any(label.startswith("sweep gamma") for label in result["segments"])


@pytest.mark.parametrize(
    ("header", "body", "message"),
    [
        ("time_s,x_set_m,x_meas_m\n", "0,0.48,0.48\n", "in 'm'; this format wants x in mm"),
        ("time_s,x_set_mm\n", "0,480\n", "x_meas_mm' is missing"),
        ("time_s,foo\n", "0,1\n", "no set/measured column pair"),
        (HEADER, "", "no data rows"),
        (HEADER, "0,480,,240,240,0,0,a\n", ":3: x_meas_mm is empty"),
        (HEADER, "0,480,abc,240,240,0,0,a\n", "'abc' is not a number"),
        (HEADER, "0,480,480,0.24,0.24,0,0,a\n", "look like metres"),
        ("time_s,alpha_set_rad,alpha_meas_rad\n", "0,0,0\n", "wants alpha in deg"),
    ],
)
def test_malformed_logs(tmp_path: Path, header: str, body: str, message: str) -> None:
    with pytest.raises(ConfigError, match=message.replace("(", r"\(").replace("'", "'")):
        read_accuracy_log(_log(tmp_path, body, header))


def test_empty_and_missing_files(tmp_path: Path) -> None:
    empty = tmp_path / "empty.csv"
    empty.write_text("# only a comment\n\n")
    with pytest.raises(ConfigError, match="empty"):
        read_accuracy_log(empty)
    with pytest.raises(ConfigError, match="no such"):
        read_accuracy_log(tmp_path / "nope.csv")


def test_cli_analyze_accuracy(tmp_path: Path) -> None:
    path = _log(tmp_path, "0,480,480.5,240,240.2,0,0.03,a\n0.1,481,480.0,240,239.6,1,0.99,a\n")
    result = runner.invoke(app, ["analyze", "accuracy", str(path), "--json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert np.isclose(data["overall"]["x_mm"]["mae"], 0.75)
    table = runner.invoke(app, ["analyze", "accuracy", str(path)])
    assert table.exit_code == 0 and "0.446" in table.stdout
    bad = _log(tmp_path, "0,480\n", "time_s,x_set_mm\n", "bad.csv")
    result = runner.invoke(app, ["analyze", "accuracy", str(bad)])
    assert result.exit_code == 2 and "missing" in result.output and "Traceback" not in result.output
