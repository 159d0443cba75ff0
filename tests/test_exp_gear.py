"""Gear calibration: one study on every backend. The simulated IMU experiment recovers the plant's ratios; on a
kinematic machine (simulated time) with an IMU that reads through ratios 3 % off the plant file's the fit finds
the machine's; the sweep's safety behaviour (level before an error propagates, unless latched or mid-turn); the
CLI fits and writes TOML."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d.backends.replay import KinematicBackend
from magbot6d.cell.capabilities import TiltReading
from magbot6d.cli import app
from magbot6d.errors import BackendError, ConfigError
from magbot6d.experiments import gear_experiment
from magbot6d.experiments.gear_calibration import write_calibration_csv
from magbot6d.experiments.gear_experiment import QUICK_STEP_DEG, run_gear_calibration, sweep_offsets
from magbot6d.geometry import LAB_PLANT

runner = CliRunner()
LAB = Path(__file__).resolve().parents[1] / "src" / "magbot6d" / "data" / "lab.toml"
START = (0.48, 0.36, 0.240, 0.0, 0.0, 0.0)

SIM_KEYS = {"fit", "ci95", "r_squared", "intercept_deg", "residual_std_deg", "sign_flipped", "samples"}
"""What every gear study reported of a fit before the two were one (and still does)."""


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
    result = run_gear_calibration(tmp_path, quick=True, dwell_s=0.2, progress=False)  # quick: 6 readings per axis
    metrics = result.to_json()
    for key in ("s_a", "s_b"):
        m = metrics[key]
        assert isinstance(m, dict) and set(m) >= SIM_KEYS | {"true", "error_percent", "true_in_ci95", "plant"}
        assert m["fit"] == pytest.approx(m["true"], rel=0.01)
        assert m["r_squared"] > 0.999
        assert m["samples"] == 6
        # the ground truth: through the platform's true tilt the fit is the transmission's ratio (no IMU noise)
        assert m["true_tilt_fit"]["fit"] == pytest.approx(m["true"], rel=1e-3)
    assert metrics["s_a"]["true"] == pytest.approx(0.119) and metrics["s_b"]["true"] == pytest.approx(0.131)
    assert metrics["imu"] == "sim" and metrics["backend"] == "sim" and metrics["mover_source"] == "measured"
    assert metrics["returned_to_start"] is True
    setup = metrics["setup"]
    assert isinstance(setup, dict)
    assert setup["imu_noise_deg"] == 0.05 and setup["imu_offset_deg"] == [0.12, -0.08] and setup["seed"] == 0
    # the measured mover yaw at rest is the set one to far better than the IMU's noise
    for step in result.steps:
        assert step.mover_deg == pytest.approx(step.set_deg, abs=1e-3)
    # The readings file is what `calibrate gear-ratio` reads.
    fitted = runner.invoke(app, ["calibrate", "gear-ratio", str(tmp_path / "gear_readings.csv"), "--json"])
    assert json.loads(fitted.stdout)["fits"]["alpha"]["ratio"] == pytest.approx(result.s_a.fit.ratio)
    assert (tmp_path / "gear_fit.png").exists() and "Ground truth" in (tmp_path / "report.md").read_text()
    assert json.loads((tmp_path / "metrics.json").read_text())["s_b"]["fit"] == pytest.approx(result.s_b.fit.ratio)


def test_the_simulated_imu_reads_the_true_tilt_with_offset_and_seeded_noise() -> None:
    pytest.importorskip("mujoco")
    from magbot6d.backends.sim import SimBackend
    from magbot6d.cell.capabilities import TiltSensor
    from magbot6d.sim import Simulation

    pose = (0.48, 0.36, 0.25, math.radians(3.0), math.radians(-2.0), 0.3)

    def sensor(noise: float, seed: int = 0) -> SimBackend:
        simulation = Simulation()
        simulation.reset(pose)
        return SimBackend(simulation, imu_offset=(0.01, -0.02), imu_noise=noise, imu_seed=seed)

    exact = sensor(0.0)
    assert isinstance(exact, TiltSensor)
    truth = exact.platform_truth()[3:5]
    offset = np.array([0.01, -0.02])
    first, second = exact.read_tilt(), exact.read_tilt()
    assert first.tilt == pytest.approx(truth + offset, abs=1e-12) and second.samples == first.samples + 1
    noisy = sensor(1e-3)
    samples = np.array([noisy.read_tilt().tilt for _ in range(400)])
    assert samples.mean(axis=0) == pytest.approx(truth + offset, abs=4 * 1e-3 / math.sqrt(400))
    assert samples.std(axis=0) == pytest.approx([1e-3, 1e-3], rel=0.15)
    again = sensor(1e-3)
    assert np.array_equal(np.array([again.read_tilt().tilt for _ in range(400)]), samples)  # seeded
    with pytest.raises(ConfigError, match="imu_noise"):
        sensor(-1.0)


# ---------------------------------------------------------------------------------------------- simulated time
class TiltedMachine(KinematicBackend):
    """A kinematic machine (simulated time: its movers follow the setpoints exactly) with an IMU that reads the tilt
    the movers' yaw sets through this machine's *own* gear ratios, 3 % off the plant file's, plus a mounting offset
    and white noise (``alpha = s_a (heading - gamma_m1) + offset_a``, heading from mover 1 to mover 2)."""

    s_a = 1.03 * LAB_PLANT.platform.gear_ratio_alpha
    s_b = 0.97 * LAB_PLANT.platform.gear_ratio_beta
    offset = np.radians([0.15, -0.1])
    noise = math.radians(0.02)

    def __init__(self) -> None:
        super().__init__(initial_pose=START)
        self.imu_rng = np.random.default_rng(1)
        self.count = 0
        self.frozen_after: int | None = None
        self.fail: BaseException | None = None
        self.reads: list[np.ndarray] = []
        """The movers' setpoint at each read."""

    def read_tilt(self) -> TiltReading:
        movers = self.current_state().mover_setpoint
        self.reads.append(movers.copy())
        if self.fail is not None:
            raise self.fail
        if self.frozen_after is None or self.count < self.frozen_after:
            self.count += 1
        heading = math.atan2(movers[1, 1] - movers[0, 1], movers[1, 0] - movers[0, 0])
        tilt = np.array([self.s_a * (heading - movers[0, 5]), self.s_b * (heading - movers[1, 5])]) + self.offset
        return TiltReading(0.0, tilt + self.imu_rng.normal(0.0, self.noise, 2), self.count)


def spot_movers() -> np.ndarray:
    """The movers at the tilt spot, level (the pose the study turns them from and back to), (2, 6) SI."""
    from magbot6d.kinematics import Kinematics
    from magbot6d.motion.motions import tilt_spot

    x, y, z, gamma = tilt_spot(LAB_PLANT)
    m1, m2 = Kinematics(LAB_PLANT.platform).inverse((x, y, z, 0.0, 0.0, gamma))
    return np.array([m1, m2])  # x, y, gamma


def test_a_machine_with_its_own_ratios_is_calibrated_against_the_measured_yaw(tmp_path: Path) -> None:
    machine = TiltedMachine()
    result = run_gear_calibration(tmp_path, machine, quick=True, dwell_s=0.05, progress=False)
    data = result.to_json()
    for key, true in (("s_a", TiltedMachine.s_a), ("s_b", TiltedMachine.s_b)):
        fit = data[key]
        assert isinstance(fit, dict) and set(fit) >= SIM_KEYS and "true" not in fit  # no truth on a machine
        assert fit["fit"] == pytest.approx(true, rel=0.005), key
        assert fit["plant"] == pytest.approx(true / (1.03 if key == "s_a" else 0.97))
        assert fit["plant_in_ci95"] is False  # the machine's ratios are 3 % off the plant file's: the fit says so
        assert abs(fit["difference_percent"]) == pytest.approx(3.0, abs=0.3)
        assert fit["samples"] == 6
    assert data["s_a"]["intercept_deg"] == pytest.approx(0.15, abs=0.02)  # type: ignore[index]
    assert data["imu"] == "custom" and data["returned_to_start"] is True
    assert data["setup"]["imu_samples"] == 50 and data["setup"]["imu_noise_deg"] is None  # type: ignore[index]
    assert "calibrate gear-ratio" in data["store"]["command"]  # type: ignore[index]
    # the movers stood at the set angle of each step when the tilt was read, and are back at the start
    assert len(machine.reads) == 12 * 51 + 1  # one probe before anything moved, 51 reads per reading
    from magbot6d.kinematics import Kinematics

    final = machine.current_state().mover_setpoint
    assert final[:, [0, 1, 5]] == pytest.approx(np.array(Kinematics(LAB_PLANT.platform).inverse(START)), abs=1e-9)


def test_a_backend_without_a_tilt_sensor_is_refused_before_anything_moves(tmp_path: Path) -> None:
    machine = KinematicBackend(initial_pose=START)
    with pytest.raises(ConfigError, match="the gear calibration needs TiltSensor, which the KinematicBackend"):
        run_gear_calibration(tmp_path, machine, quick=True, progress=False)  # type: ignore[arg-type]
    assert machine.executed == 0


def test_a_stale_imu_mid_sweep_levels_the_movers_and_reports(tmp_path: Path) -> None:
    """After two readings the IMU's sample counter stands still: the study's BackendError propagates and the
    movers are back at level at the tilt spot first; no metrics."""
    machine = TiltedMachine()
    machine.frozen_after = 1 + 2 * 51 + 1  # the probe and two readings, then one more sample
    with pytest.raises(BackendError, match="IMU is stale"):
        run_gear_calibration(tmp_path, machine, quick=True, dwell_s=0.05, progress=False)
    level = spot_movers()
    turned = [r for r in machine.reads if abs(r[0, 5] - level[0, 2]) > math.radians(10.0)]
    assert turned  # mover 1 was turned away from level (the sweep ran) ...
    final = machine.current_state().mover_setpoint
    assert final[:, [0, 1, 5]] == pytest.approx(level, abs=1e-9)  # ... and both movers end level at the spot
    assert not (tmp_path / "metrics.json").exists()


def test_ctrl_c_at_a_reading_levels_the_movers(tmp_path: Path) -> None:
    machine = TiltedMachine()
    original = machine.read_tilt
    calls: list[int] = []

    def read() -> TiltReading:
        calls.append(1)
        if len(calls) == 1 + 51 + 1:  # the operator presses Ctrl-C at the second reading
            raise KeyboardInterrupt
        return original()

    machine.read_tilt = read  # type: ignore[method-assign]
    with pytest.raises(KeyboardInterrupt):
        run_gear_calibration(tmp_path, machine, quick=True, dwell_s=0.05, progress=False)
    assert abs(machine.reads[-1][0, 5] - spot_movers()[0, 2]) > math.radians(10.0)  # it was turned at the reading
    assert machine.current_state().mover_setpoint[:, 5] == pytest.approx(spot_movers()[:, 2], abs=1e-9)


class LatchingMachine(TiltedMachine):
    """A machine that latches a fault (``faulted``) at the first reading, and whose IMU read fails with it."""

    faulted: str | None = None
    executed_at_fault = -1

    def read_tilt(self) -> TiltReading:
        if self.reads:  # after the probe before anything moved: at the first reading
            self.faulted = "lost the PLC"
            self.executed_at_fault = self.executed
            raise BackendError("lost the PLC")
        return super().read_tilt()


def test_a_latched_backend_is_not_driven_to_level(tmp_path: Path) -> None:
    machine = LatchingMachine()
    with pytest.raises(BackendError, match="lost the PLC"):
        run_gear_calibration(tmp_path, machine, quick=True, dwell_s=0.05, progress=False)
    assert machine.executed == machine.executed_at_fault > 0  # nothing more was driven after the fault
    # left where the first reading was taken: mover 1 turned, not driven back
    assert abs(machine.current_state().mover_setpoint[0, 5] - spot_movers()[0, 2]) > math.radians(10.0)


def test_a_failed_levelling_is_noted_on_the_original_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    machine = TiltedMachine()
    real_plan = gear_experiment.turn_plan

    def plan(name: str, *args: object) -> object:
        if name == "level":
            raise ConfigError("no levelling plan today")
        return real_plan(name, *args)  # type: ignore[arg-type]

    monkeypatch.setattr(gear_experiment, "turn_plan", plan)
    machine.reads.clear()
    probe = machine.read_tilt  # the probe before anything moves reads fine; the first reading fails

    def read() -> TiltReading:
        if machine.reads:
            raise BackendError("the IMU fell off")
        return probe()

    machine.read_tilt = read  # type: ignore[method-assign]
    with pytest.raises(BackendError, match="the IMU fell off") as caught:
        run_gear_calibration(tmp_path, machine, quick=True, dwell_s=0.05, progress=False)
    notes = " ".join(getattr(caught.value, "__notes__", []))
    assert "not turned back to level" in notes and "no levelling plan today" in notes


def test_the_typed_readings_protocol_asks_for_each_step(tmp_path: Path) -> None:
    """``--imu prompt`` in simulated time: a person types one reading per step (nothing averaged)."""
    import io

    from magbot6d.experiments.gear_calibration import OperatorTilt

    offset = np.degrees(TiltedMachine.offset)
    lines = []
    for axis, ratio in (("alpha", TiltedMachine.s_a), ("beta", TiltedMachine.s_b)):
        for theta in sweep_offsets(LAB_PLANT, step_deg=QUICK_STEP_DEG):
            tilt = offset.copy()
            tilt[0 if axis == "alpha" else 1] += -ratio * theta
            lines.append(f"{tilt[0]:.4f} {tilt[1]:.4f}")
    asked = io.StringIO()
    machine = OperatorTilt(KinematicBackend(initial_pose=START), io.StringIO("\n".join(lines) + "\n"), asked)
    result = run_gear_calibration(tmp_path, machine, quick=True, dwell_s=0.05, progress=False)
    assert result.imu == "prompt" and result.setup.imu_samples is None
    assert result.s_a.fit.ratio == pytest.approx(TiltedMachine.s_a, rel=0.002)
    assert result.s_b.fit.ratio == pytest.approx(TiltedMachine.s_b, rel=0.002)
    assert asked.getvalue().count("type the IMU's platform alpha and beta in degrees") == 12
    assert "mover 2 turned to +65.0 deg (beta)" in asked.getvalue()
