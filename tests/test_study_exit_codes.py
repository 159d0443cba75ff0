"""Exit codes that mean something: a study a machine fault stopped exits 2 with the reason; one that ran to its end
exits 0 (measured failures included). And AdsLib's info lines stay off stderr."""

from __future__ import annotations

import json
import subprocess
import sys
from contextlib import closing
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d.cli import app

pytest.importorskip("pyads")

from magbot6d.backends.plc_driver import EchoModel
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses
from magbot6d.experiments.application import cycle_trajectory
from magbot6d.geometry import LAB_PLANT

runner = CliRunner()


class FailsOnceMoving(EchoModel):
    """Ideal movers whose plant fails (a simulated mover torn off) as soon as the movers have moved 1 mm."""

    def __init__(self) -> None:
        self.start: np.ndarray | None = None

    def execute(self, position, velocity, acceleration, period):  # type: ignore[no-untyped-def]
        if self.start is None:
            self.start = np.array(position, float)
        if np.abs(np.asarray(position)[:, :2] - self.start[:, :2]).max() > 1e-3:
            raise RuntimeError("mover1 left its setpoint by 50 mm")
        return super().execute(position, velocity, acceleration, period)


def test_application_stopped_by_a_plant_failure_exits_2_naming_it(tmp_path: Path) -> None:
    home = cycle_trajectory(LAB_PLANT).start_pose
    # the PLC stepped by the client's reads (no wall clock: the plant failure, not a host stall, stops the study)
    emulator = PlcEmulator(initial_pose=mover_poses(home), model=FailsOnceMoving(), lifetime_s=30.0)
    with closing(emulator.start("reads", cycles_per_read=4)):
        args = ["experiment", "application", "--backend", "ads", "--plc", emulator.net_id, "--ip", emulator.address]
        result = runner.invoke(app, [*args, "--trials", "2", "--out", str(tmp_path), "--json"])
    assert result.exit_code == 2, result.output
    data = json.loads(result.stdout)  # what ran is still reported, as strict JSON (no NaN)
    assert data["stopped"] and data["cycle_time_s"]["median"] is None
    assert "could not complete" in result.stderr and "stopped in cycle 1" in result.stderr
    assert (tmp_path / "report.md").is_file()


@pytest.mark.slow
def test_application_that_ran_to_its_end_exits_0(tmp_path: Path) -> None:
    home = cycle_trajectory(LAB_PLANT).start_pose
    with PlcEmulator(initial_pose=mover_poses(home), lifetime_s=30.0) as emulator:
        args = ["experiment", "application", "--backend", "ads", "--plc", emulator.net_id, "--ip", emulator.address]
        result = runner.invoke(app, [*args, "--trials", "1", "--out", str(tmp_path)])
    assert result.exit_code == 0, result.output
    assert "success not verified (1 of 1)" in result.stdout and "could not complete" not in result.output


def test_adslib_info_lines_are_switched_off() -> None:
    from magbot6d.backends.ads_symbols import ADSLIB_LOG_LEVEL, quiet_adslib_info

    assert quiet_adslib_info() is (sys.platform.startswith("linux"))
    assert ADSLIB_LOG_LEVEL == 2  # warnings and errors still print


@pytest.mark.slow
def test_an_ads_command_leaves_stderr_empty(tmp_path: Path) -> None:
    with PlcEmulator(initial_pose=mover_poses((0.48, 0.36, 0.24, 0.0, 0.0, 0.0)), lifetime_s=30.0) as emulator:
        done = subprocess.run(
            [
                sys.executable,
                "-c",
                "from magbot6d.cli import main; main()",
                "doctor",
                "--backend",
                "ads",
                "--plc",
                emulator.net_id,
                "--ip",
                emulator.address,
            ],
            capture_output=True,
            text=True,
            timeout=60,
            cwd=tmp_path,
        )
    assert done.returncode in (0, 1), done.stdout + done.stderr  # 1: a check failed (a busy host can stall the task)
    assert "PLC" in done.stdout and "symbol setpoints" in done.stdout
    assert "connection closed by remote" not in done.stderr and done.stderr == ""


@pytest.mark.slow
def test_reconfiguration_stopped_by_a_plant_failure_exits_2(tmp_path: Path) -> None:
    from magbot6d.experiments.docking import start_pose
    from magbot6d.motion.docking import DEFAULT_STATION

    begin = start_pose(DEFAULT_STATION)
    with PlcEmulator(initial_pose=mover_poses(begin), model=FailsOnceMoving(), lifetime_s=30.0) as emulator:
        args = ["experiment", "reconfiguration", "--backend", "ads", "--plc", emulator.net_id, "--ip", emulator.address]
        result = runner.invoke(app, [*args, "--out", str(tmp_path)])
    assert result.exit_code == 2, result.output
    assert "could not complete" in result.stderr and "drop-off stopped" in result.stderr
    assert "drop-off" in result.stdout  # what ran is still printed
