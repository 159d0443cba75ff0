"""``magbot6d plc-emulator --scenario``: the emulated PLC of a whole cell (K = 4 movers per ring row), rehearsed
with ``magbot6d cell run --backend ads`` as a user would, in two processes over ADS."""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytest.importorskip("pyads")

FOUR_MOVERS = """
name = "four"
plant = "lab"
period_ms = 1

[[mover]]
[[mover]]
[[mover]]
tile = [3, 0]
[[mover]]
tile = [3, 2]

[[magbot]]
movers = [1, 2]
tile = [0, 0]

[[task]]
kind = "move"
mover = 3
tile = [3, 1]
"""


@pytest.fixture
def scenario(tmp_path: Path) -> Path:
    path = tmp_path / "four.toml"
    path.write_text(FOUR_MOVERS)
    return path


def _serve(scenario: Path, model: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [sys.executable, "-c", "from magbot6d.cli import main; main()", "plc-emulator", "--scenario", str(scenario),
         "--model", model, "--json", "--seconds", "40"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )  # fmt: skip


@pytest.mark.parametrize("model", [pytest.param("sim", marks=pytest.mark.slow), "echo"])  # sim: 10 s real time
def test_a_four_mover_scenario_runs_on_its_emulated_plc(scenario: Path, tmp_path: Path, model: str) -> None:
    from typer.testing import CliRunner

    from magbot6d.cell.record import Record
    from magbot6d.cli import app

    process = _serve(scenario, model)
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        assert line, process.stderr.read() if process.stderr else "no output"
        served = json.loads(line)
        assert served["movers"] == 4 and served["model"] == model and served["imu"] is False
        result = None
        for _ in range(3):  # the first answer may need the server's thread to be up
            args = ["cell", "run", str(scenario), *served["connect"].split(), "--out", str(tmp_path / "run"), "--json"]
            result = CliRunner().invoke(app, args)
            if result.exit_code == 0:
                break
            time.sleep(0.5)
        assert result is not None and result.exit_code == 0, result.output
    finally:
        process.terminate()
        process.wait(timeout=10)
    summary = json.loads(result.stdout.strip().splitlines()[-1])
    assert summary["backend"] == "ads" and summary["tasks_done"] == 1
    record = Record.load(tmp_path / "run" / "record.npz")
    assert record.actual_position.shape[1:] == (4, 6)
    # mover 3 went one tile up (y + 240 mm), the others held; the simulated movers follow within a fraction of a mm
    assert abs(record.actual_position[-1, 2, 1] - record.actual_position[0, 2, 1] - 0.24) < 2e-4
    bound = 1e-9 if model == "echo" else 5e-4
    assert summary["max_following_error_mm"] * 1e-3 < bound


def test_scenario_options_are_checked(scenario: Path) -> None:
    from typer.testing import CliRunner

    from magbot6d.cli import app

    result = CliRunner().invoke(app, ["plc-emulator", "--scenario", str(scenario), "--pose", "480,360,240,0,0,0"])
    assert result.exit_code == 2 and "drop --pose and --station" in " ".join(result.output.split()), result.output
