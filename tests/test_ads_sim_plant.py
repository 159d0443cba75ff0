"""The machine path against physics: AdsBackend -> real ADS on 127.0.0.1 -> the emulated PLC -> the MuJoCo plant
(:class:`magbot6d.backends.sim_plant.SimulatedPlant`), compared with the simulation backend, plus the
``magbot6d plc-emulator`` command that serves it to users."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from collections.abc import Iterator
from contextlib import closing
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pyads")
pytest.importorskip("mujoco")

from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.ads_config import AdsConfig
from magbot6d.backends.plc_emulator import PlcEmulator
from magbot6d.backends.sim import SimBackend
from magbot6d.backends.sim_plant import SimulatedPlant
from magbot6d.motion.motions import single_axis_sweep
from magbot6d.motion.run import RunRecord, run
from magbot6d.motion.timing import MotionLimits
from magbot6d.motion.trajectory import PlatformTrajectory
from magbot6d.sim import Simulation


@pytest.fixture(scope="module")
def y_sweep() -> PlatformTrajectory:
    """A 100 mm y move at the paper's single-axis limits (0.5 m/s, mover acceleration 10 m/s^2), rest to rest."""
    from magbot6d.geometry import LAB_PLANT
    from magbot6d.motion.motions import transfer

    start = single_axis_sweep("y", count=1, repeats=1, limits=MotionLimits.paper_single_axis()).start_pose
    end = np.array(start) + np.array([0.0, 0.1, 0.0, 0.0, 0.0, 0.0])
    return transfer(start, end, LAB_PLANT, limits=MotionLimits.paper_single_axis(), name="y move")


SETTLE_STEPS = 3000
"""Steps that bring a freshly reset simulation to rest (its integrators take the MagBot's weight), so that the
emulated PLC holding it a little longer before streaming changes nothing measurable."""


def _settled(trajectory: PlatformTrajectory) -> Simulation:
    simulation = Simulation(timestep=trajectory.period)
    simulation.reset(trajectory.start_pose)
    simulation.step(SETTLE_STEPS)
    return simulation


def _on_ads(
    trajectory: PlatformTrajectory, config: AdsConfig | None = None, **plant_options: object
) -> tuple[RunRecord, SimulatedPlant]:
    simulation = _settled(trajectory)
    plant = SimulatedPlant(simulation, **plant_options)  # type: ignore[arg-type]
    config = config or AdsConfig()
    # the PLC stepped by the client's reads: real ADS, the MuJoCo plant one step a cycle, no wall clock (a
    # stalled host changes nothing; the plc-emulator command below serves it in real time)
    emulator = PlcEmulator(config, model=plant, initial_pose=plant.initial_mover_poses(), lifetime_s=60.0)
    with (
        closing(emulator.start("reads", cycles_per_read=4)),
        AdsBackend(emulator.net_id, emulator.address, config=config) as backend,
    ):
        record = run(trajectory, backend, lookahead=500)
    return record, plant


def _drive_kffa(simulation: Simulation) -> tuple[float, ...]:
    g = simulation.index.gains[0][0]
    return (g.x.kffa, g.y.kffa, g.z.kffa, g.alpha.kffa, g.beta.kffa, g.gamma.kffa)


def test_the_ads_path_on_the_simulated_plant_equals_the_simulation_backend(y_sweep: PlatformTrajectory) -> None:
    """Same physics, same pairing of setpoint and state: through ADS and the PLC's ring the movers move exactly as
    the simulation backend moves them (its drives' own feed-forward, as the XPlanar gets over ADS)."""
    machine, _ = _on_ads(y_sweep)
    simulation = _settled(y_sweep)
    backend = SimBackend(simulation, wrench_feedforward=False)
    try:
        direct = run(y_sweep, backend)
    finally:
        backend.close()
    np.testing.assert_allclose(machine.mover_set, direct.mover_set, rtol=0, atol=1e-12)
    # Equal up to what the PLC's extra idle cycles before streaming leave of the settling (0.1 um, 0.1 urad).
    np.testing.assert_allclose(machine.mover_actual, direct.mover_actual, rtol=0, atol=1e-7)
    np.testing.assert_allclose(machine.mover_wrench, direct.mover_wrench, rtol=0, atol=1e-3)
    assert np.abs(machine.mover_actual[:, :, 1] - machine.mover_set[:, :, 1]).max() > 1e-5  # it is physics


def test_acceleration_encoded_feedforward_over_ads_steadies_the_platform(y_sweep: PlatformTrajectory) -> None:
    """[ads] wrench_feedforward on the simulated plant: the platform's roll under the y acceleration (the truth the
    machine does not report, logged by the plant) drops by far, with the same positions sent."""
    _, plain = _on_ads(y_sweep, log_platform=True)
    kffa = _drive_kffa(plain.simulation)
    config = replace(AdsConfig(), wrench_feedforward=True, drive_kffa=kffa)
    _, fed = _on_ads(y_sweep, config, log_platform=True)
    roll_plain = np.abs(np.array(plain.platform_log)[:, 3]).mean()
    roll_fed = np.abs(np.array(fed.platform_log)[:, 3]).mean()
    assert math.degrees(roll_plain) > 0.05
    assert roll_plain >= 5.0 * roll_fed, (math.degrees(roll_plain), math.degrees(roll_fed))


@pytest.mark.slow  # a long study in real time (20 s here); the emulator smoke tests of the gear study stay fast
def test_gear_calibration_over_ads_recovers_the_simulated_ratios(tmp_path: Path) -> None:
    """The study with the PLC's IMU on the simulated plant (the same code as on --backend sim): the fit against
    the measured mover yaw finds the simulated transmission's s_a, s_b (the plant's)."""
    from magbot6d.experiments.gear_experiment import run_gear_calibration
    from magbot6d.geometry import LAB_PLANT

    simulation = Simulation()
    plant = SimulatedPlant(simulation, imu_offset=(math.radians(0.1), math.radians(-0.05)), imu_noise=1e-4)
    with (
        PlcEmulator(model=plant, imu=True, initial_pose=plant.initial_mover_poses(), lifetime_s=90.0) as emulator,
        AdsBackend(emulator.net_id, emulator.address) as backend,
    ):
        metrics = run_gear_calibration(tmp_path, backend, quick=True, progress=False).to_json()
    assert metrics["imu"] == "plc" and metrics["mover_source"] == "measured"
    platform = LAB_PLANT.platform
    for key, true in (("s_a", platform.gear_ratio_alpha), ("s_b", platform.gear_ratio_beta)):
        fit = metrics[key]["fit"]
        assert abs(fit - true) <= 0.01 * true, (key, fit, true)
        assert metrics[key]["r_squared"] > 0.999


@pytest.fixture
def served() -> Iterator[dict[str, str]]:
    process = subprocess.Popen(
        [sys.executable, "-c", "from magbot6d.cli import main; main()", "plc-emulator", "--json", "--seconds", "30"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert process.stdout is not None
        line = process.stdout.readline()
        assert line, process.stderr.read() if process.stderr else "no output"
        yield json.loads(line)
    finally:
        process.terminate()
        process.wait(timeout=10)


def test_the_plc_emulator_command_serves_a_simulated_machine(served: dict[str, str]) -> None:
    from typer.testing import CliRunner

    from magbot6d.cli import app

    assert served["model"] == "sim" and served["imu"] is True
    deadline = time.monotonic() + 10.0
    report: dict[str, object] = {}
    while time.monotonic() < deadline:  # the first answer may need the server's thread to be up
        result = CliRunner().invoke(app, ["doctor", *served["connect"].split(), "--json"])
        report = json.loads(result.stdout.strip().splitlines()[-1])
        if report.get("ok"):
            break
        time.sleep(0.5)
    assert report.get("ok"), report
    names = {c["name"]: c for c in report["checks"]}  # type: ignore[attr-defined]
    assert names["symbol imu (optional)"]["ok"] and names["controller wrenches"]["detail"].startswith("exposed")


def test_plc_emulator_options_are_checked() -> None:
    from typer.testing import CliRunner

    from magbot6d.cli import app

    for args, words in (
        (["--model", "real"], "choose one of sim, echo"),
        (["--model", "echo", "--station", "480,600,0"], "--station needs --model sim"),
        (["--pose", "1,2,3"], "six finite numbers"),
        (["--seconds", "0"], "--seconds must be > 0"),
    ):
        result = CliRunner().invoke(app, ["plc-emulator", *args])
        assert result.exit_code == 2, (args, result.output)
        assert words in " ".join(result.output.split()), (args, result.output)
