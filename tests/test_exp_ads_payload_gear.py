"""``experiment payload`` and ``experiment gear-calibration`` on ``--backend ads``, against the PLC emulator
(pyads' AdsTestServer on 127.0.0.1, real ADS, 1 ms cycles in real time) with toy plant models.

The models (documented on each class) only need to be physically plausible: the studies must read from the
machine what the model puts there, and find the model's numbers, not the plant file's.
"""

from __future__ import annotations

import io
import json
import math
import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d.cli import app
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT

pytest.importorskip("pyads")

from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.ads_config import PLC_TO_SI
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses

runner = CliRunner()
START = np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])
"""Where the ``make_emulator`` fixture (tests/conftest.py) starts the machine."""
G = 9.80665

MakeEmulator = Callable[..., PlcEmulator]


def machine(emulator: PlcEmulator) -> list[str]:
    return ["--backend", "ads", "--plc", emulator.net_id, "--ip", emulator.address]


class PayloadStatics:
    """Toy statics of the MagBot carrying a payload, per 1 ms cycle (SI; the movers follow their setpoints).

    * Each mover carries its own weight and half the platform's: ``W0`` on z.
    * A payload ``m`` at ``(px, py)`` on the platform (x from mover 1 to mover 2, y to its left) splits its
      weight between the movers by the lever rule over the mover distance d: ``Fz1 = m g (1/2 - px/d)``,
      ``Fz2 = m g (1/2 + px/d)`` (the paper's finding that z dominates Δ_F; not the ideal-parallelogram split of
      the simulation).
    * Its moment about the platform's x axis, ``m g py``, is held by the alpha tilt chain, which mover 1 drives:
      by virtual work mover 1's yaw torque is ``Tz1 = s_a m g py``; the moment about y, ``-m g px``, by the beta
      chain and mover 2: ``Tz2 = -s_b m g px``.
    * The controllers take a new load up with a first-order lag of ``tau`` (a study must leave out the start of
      each hold), and every component gets white scope noise (seeded).
    """

    w0 = G * (1.26 + 0.545)
    noise = np.array([0.02, 0.02, 0.02, 0.002, 0.002, 0.002])
    tau = 0.02

    def __init__(self, seed: int = 0) -> None:
        self.payload: tuple[float, tuple[float, float]] | None = None
        self.rng = np.random.default_rng(seed)
        self.s_a = LAB_PLANT.platform.gear_ratio_alpha
        self.s_b = LAB_PLANT.platform.gear_ratio_beta
        self.placed: list[str] = []
        self.load = np.zeros((2, 6))

    def place(self, label: str, mass: float, position: tuple[float, float] | None) -> None:
        self.payload = None if position is None else (mass, position)
        self.placed.append(label)

    def execute(
        self, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, period: float
    ) -> tuple[np.ndarray, np.ndarray | None]:
        target = np.zeros((2, 6))
        if self.payload is not None:
            m, (px, py) = self.payload
            d = math.hypot(position[1, 0] - position[0, 0], position[1, 1] - position[0, 1])
            target[0, 2] = m * G * (0.5 - px / d)
            target[1, 2] = m * G * (0.5 + px / d)
            target[0, 5] = self.s_a * m * G * py
            target[1, 5] = -self.s_b * m * G * px
        self.load += (target - self.load) * (period / self.tau)
        wrench = self.load + self.rng.normal(0.0, 1.0, (2, 6)) * self.noise
        wrench[:, 2] += self.w0
        return np.array(position, dtype=float), wrench

    def imu(self) -> np.ndarray | None:
        return None


class TiltedImu:
    """The movers follow their setpoints; an IMU on the platform reads the tilt the movers' yaw sets through
    this machine's *own* gear ratios, 3 % off the plant file's (what a calibration is for), plus a mounting
    offset and white noise: ``alpha = s_a (heading - gamma_m1) + offset_a``, ``beta = s_b (heading - gamma_m2) +
    offset_b``, heading = direction from mover 1 to mover 2 (SPEC.md section 2)."""

    s_a = 1.03 * LAB_PLANT.platform.gear_ratio_alpha
    s_b = 0.97 * LAB_PLANT.platform.gear_ratio_beta
    offset = np.radians([0.15, -0.1])
    noise = math.radians(0.02)

    def __init__(self, seed: int = 1) -> None:
        self.rng = np.random.default_rng(seed)
        self.movers = np.zeros((2, 6))

    def execute(
        self, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, period: float
    ) -> tuple[np.ndarray, np.ndarray | None]:
        self.movers = np.array(position, dtype=float)
        wrench = np.zeros((2, 6))
        wrench[:, 2] = PayloadStatics.w0
        return self.movers, wrench

    def tilt(self, movers: np.ndarray) -> np.ndarray:
        heading = math.atan2(movers[1, 1] - movers[0, 1], movers[1, 0] - movers[0, 0])
        return np.array([self.s_a * (heading - movers[0, 5]), self.s_b * (heading - movers[1, 5])]) + self.offset

    def imu(self) -> np.ndarray | None:
        return self.tilt(self.movers) + self.rng.normal(0.0, self.noise, 2)


def last_json(output: str) -> dict:
    lines = output.strip().splitlines()
    assert len(lines) == 1, output  # --json: one object on stdout, nothing else
    return json.loads(lines[0])


# ---------------------------------------------------------------------------------------------- payload
def by_hand(model: PayloadStatics) -> Callable[[float, tuple[float, float] | None], None]:
    """The person who places the payload: the model carries what they put on (labelled as the grid labels it)."""
    from magbot6d.experiments.payload import BASELINE

    def place(mass: float, position: tuple[float, float] | None) -> None:
        label = BASELINE if position is None else "x{}y{}".format(*("-0+"[int(np.sign(v)) + 1] for v in position))
        model.place(label, mass, position)

    return place


def test_payload_on_the_machine_shows_the_grid(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    from magbot6d.experiments.payload import BASELINE, ManualPlacement, run_payload

    model = PayloadStatics()
    emulator = make_emulator(clock="reads", model=model, wrench=True)
    mass = 0.5
    with AdsBackend(emulator.net_id, emulator.address) as backend:
        placement = ManualPlacement(backend, by_hand(model))
        result = run_payload(tmp_path, placement, mass=mass, hold=0.3, settle=0.15, progress=False, backend_name="ads")
    metrics = result.to_json()
    assert model.placed[0] == BASELINE and len(model.placed) == 10
    assert model.placed[1:] == list(metrics["samples"])  # the grid, in the order it was asked for
    assert metrics["estimate"] is None and "dozens" in metrics["estimate_note"]
    assert metrics["estimator_test"] == [] and metrics["setup"]["scope_noise"] is None  # measured: no noise added
    assert metrics["setup"]["param_set"] is None  # configured in the driver
    assert metrics["backend"] == "ads" and set(metrics["samples"]) == set(metrics["delta_f"])
    assert len(metrics["samples"]) == 9 and metrics["baseline"]["position_mm"] is None
    # the baseline carries no payload: each mover W0 on z
    assert metrics["baseline"]["mover_1"]["Fz"] == pytest.approx(PayloadStatics.w0, abs=0.01)
    # Eq. 8's Fz difference is the lever rule: -2 m g px / d (d: the mover distance at the set pose)
    d = LAB_PLANT.platform.mover_distance(0.205)
    for label, sample in metrics["samples"].items():
        px = sample["position_mm"][0] * 1e-3
        assert metrics["delta_f"][label]["Fz"] == pytest.approx(-2 * mass * G * px / d, abs=0.01), label
    # PC1 orders the nine positions along x (Fz dominates), and the projection is the grid up to an affine map
    grid = metrics["pca_grid"]
    assert abs(grid["correlation"]["pc1"]["x"]) > 0.999
    assert grid["affine_r_squared"]["x"] > 0.999 and grid["affine_r_squared"]["y"] > 0.99
    pc1 = {label: p[0] for label, p in metrics["pca_projection"].items()}
    sign = math.copysign(1.0, grid["correlation"]["pc1"]["x"])
    for y in "+0-":
        assert sign * pc1[f"x-y{y}"] < sign * pc1[f"x0y{y}"] < sign * pc1[f"x+y{y}"]
    assert max(metrics["importance"], key=metrics["importance"].get) == "Fz"
    assert metrics["pca_explained_variance"][0] > 0.99
    # the payload's share of the summed yaw torques comes back through the model's gear ratios
    assert metrics["load_path"]["max_abs_delta_fz_n"] == pytest.approx(2 * mass * G * 0.06 / d, abs=0.01)
    assert (tmp_path / "holds" / f"{BASELINE}.npz").is_file() and (tmp_path / "holds" / "x+y-.npz").is_file()
    assert (tmp_path / "payload_pca.png").is_file() and "estimator" in (tmp_path / "report.md").read_text()
    saved = json.loads((tmp_path / "metrics.json").read_text())
    assert saved["pca_explained_variance"] == pytest.approx(metrics["pca_explained_variance"])
    assert emulator.executed, "the machine moved"


def test_payload_cli_prompts_a_person_and_prints_one_json(
    make_emulator: MakeEmulator, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from magbot6d.commands import experiments
    from magbot6d.experiments import payload

    model = PayloadStatics()
    emulator = make_emulator(clock="reads", model=model, wrench=True)
    original = payload.placement_prompt
    hand = by_hand(model)

    def prompt(reader: object = None, writer: object = None) -> Callable[..., None]:
        ask = original()  # reads the CliRunner's stdin, writes the prompt on stderr

        def place(mass: float, position: tuple[float, float] | None) -> None:
            ask(mass, position)
            hand(mass, position)  # the person put it there and pressed Enter

        return place

    monkeypatch.setattr(experiments, "_interactive", lambda: True)
    monkeypatch.setattr(payload, "placement_prompt", prompt)
    args = ["experiment", "payload", *machine(emulator), "--mass", "0.8", "--grid-spacing", "50"]
    args += ["--hold", "0.25", "--settle", "0.15", "--json", "--no-progress", "--out", str(tmp_path)]
    result = runner.invoke(app, args, input="\n" * 10)
    assert result.exit_code == 0, result.output
    data = last_json(result.stdout)
    assert data["setup"]["payload_kg"] == 0.8 and data["setup"]["grid_spacing_mm"] == 50.0
    assert data["samples"]["x+y+"]["position_mm"] == [50.0, 50.0]
    assert "place the 0.8 kg payload at (-50, +50) mm from the platform centre" in result.output
    assert "take every payload off the platform" in result.output
    assert len(model.placed) == 10 and model.placed[1] == "x-y+"


def test_payload_without_wrenches_refuses_before_moving(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    from magbot6d.experiments.payload import ManualPlacement, run_payload

    emulator = make_emulator(clock="reads", wrench=False)
    placed: list[object] = []
    with AdsBackend(emulator.net_id, emulator.address) as backend:
        with pytest.raises(ConfigError, match=r"no controller wrenches.*payload needs both movers"):
            run_payload(tmp_path, ManualPlacement(backend, lambda m, pos: placed.append(pos)), progress=False)
        # and without anyone to place it, the study names the capability it lacks
        with pytest.raises(ConfigError, match="experiment payload needs PayloadPlacement, which the AdsBackend"):
            run_payload(tmp_path, backend, progress=False)
    assert placed == [] and emulator.executed == []


def test_payload_cli_refuses_without_a_person(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(clock="reads", model=PayloadStatics())
    result = runner.invoke(app, ["experiment", "payload", *machine(emulator), "--out", str(tmp_path)])
    assert result.exit_code == 2
    assert "a person must place the payload" in " ".join(result.output.split())
    assert emulator.executed == []


def test_payload_prompt_end_of_input_is_a_clear_error() -> None:
    from magbot6d.experiments.payload import NOBODY_TO_PLACE, placement_prompt

    asked = io.StringIO()
    place = placement_prompt(io.StringIO("\n"), asked)
    place(0.5, (-0.06, 0.06))
    assert "place the 0.5 kg payload at (-60, +60) mm from the platform centre, then press Enter" in asked.getvalue()
    with pytest.raises(ConfigError) as caught:
        place(0.5, (0.0, 0.06))
    assert str(caught.value) == NOBODY_TO_PLACE and "terminal" in NOBODY_TO_PLACE


@pytest.mark.parametrize(
    ("args", "words"),
    [
        (["--mass", "0"], "Invalid value for '--mass': Input should be greater than or equal to 0.001"),
        (["--hold", "1", "--settle", "1"], "settle must be in [0, hold)"),
        (["--quick"], "do not apply to --backend ads"),
        (["--train", "40"], "--train applies to the simulation (--backend sim) only"),
        (["--quick", "--train", "10"], "--train, --quick apply to the simulation (--backend sim) only"),
    ],
)
def test_payload_machine_options_are_checked(
    args: list[str], words: str, tmp_path: Path, monkeypatch: pytest.MonkeyPatch, make_emulator: MakeEmulator
) -> None:
    from magbot6d.commands import experiments

    monkeypatch.setattr(experiments, "_interactive", lambda: True)
    emulator = make_emulator(clock="reads", model=PayloadStatics())
    result = runner.invoke(app, ["experiment", "payload", *machine(emulator), *args, "--out", str(tmp_path)], input="")
    assert result.exit_code == 2 and words in result.output, result.output
    assert emulator.executed == []


def test_machine_options_are_refused_on_the_simulation(tmp_path: Path) -> None:
    result = runner.invoke(app, ["experiment", "payload", "--mass", "1", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--mass applies to a real machine" in result.output
    result = runner.invoke(app, ["experiment", "gear-calibration", "--imu", "prompt", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--imu applies to a real machine" in result.output
    # --quick and --dwell run on every backend (one study); where the tilt comes from is the machine's choice
    result = runner.invoke(app, ["experiment", "gear-calibration", "--imu", "plc", "--quick", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--imu applies to a real machine" in result.output
    assert "--quick" not in result.output


def test_simulation_options_are_refused_on_the_machine(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(clock="reads", model=TiltedImu(), imu=True)
    result = runner.invoke(app, gear_args(emulator, tmp_path, "--hardware-like"))
    assert result.exit_code == 2
    assert "--hardware-like applies to the simulation (--backend sim) only" in " ".join(result.output.split())
    assert emulator.executed == []


# ---------------------------------------------------------------------------------------------- gear calibration
def gear_args(emulator: PlcEmulator, tmp_path: Path, *extra: str) -> list[str]:
    options = ["--quick", "--dwell", "0.05", *extra, "--json", "--no-progress", "--out", str(tmp_path)]
    return ["experiment", "gear-calibration", *machine(emulator), *options]


def check_recovered(data: dict, rel: float) -> None:
    for key, true in (("s_a", TiltedImu.s_a), ("s_b", TiltedImu.s_b)):
        fit = data[key]
        assert fit["fit"] == pytest.approx(true, rel=rel), key
        assert fit["plant"] == pytest.approx(true / (1.03 if key == "s_a" else 0.97))
        assert fit["plant_in_ci95"] is False  # the machine's ratios are 3 % off the plant file's: the fit says so
        assert abs(fit["difference_percent"]) == pytest.approx(3.0, abs=0.3)
        assert fit["samples"] == 6


def test_gear_calibration_reads_the_plc_imu(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    model = TiltedImu()
    emulator = make_emulator(clock="reads", model=model, imu=True)
    result = runner.invoke(app, gear_args(emulator, tmp_path, "--imu", "plc"))
    assert result.exit_code == 0, result.output
    data = last_json(result.stdout)
    check_recovered(data, rel=0.005)
    assert data["imu"] == "plc" and data["backend"] == "ads" and data["returned_to_start"] is True
    assert data["s_a"]["intercept_deg"] == pytest.approx(0.15, abs=0.02)
    assert "calibrate gear-ratio" in data["store"]["command"] and "--write" in data["store"]["command"]
    # back at the start pose, level
    with emulator.memory.lock:
        final = np.asarray(emulator.status["set"], float) * 1e-3
    assert np.allclose(final[:, :2], mover_poses(START)[:, :2], atol=1e-6)
    # the readings file is what `calibrate gear-ratio` reads, and gives the same fit
    fitted = runner.invoke(app, ["calibrate", "gear-ratio", data["readings_csv"], "--json"])
    assert fitted.exit_code == 0, fitted.output
    assert json.loads(fitted.stdout)["fits"]["alpha"]["ratio"] == pytest.approx(data["s_a"]["fit"])
    assert (tmp_path / "gear_fit.png").is_file() and "calibrate gear-ratio" in (tmp_path / "report.md").read_text()


def test_gear_calibration_with_typed_readings(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    from magbot6d.experiments.gear_experiment import QUICK_STEP_DEG, sweep_offsets

    model = TiltedImu()
    emulator = make_emulator(clock="reads", model=model, imu=False)  # no IMU on the PLC: a person reads it
    offset = np.degrees(TiltedImu.offset)
    lines = ["one two"]  # not numbers: explained and asked again
    for axis, ratio in (("alpha", TiltedImu.s_a), ("beta", TiltedImu.s_b)):
        for theta in sweep_offsets(LAB_PLANT, step_deg=QUICK_STEP_DEG):
            tilt = offset.copy()
            tilt[0 if axis == "alpha" else 1] += -ratio * theta
            lines.append(f"{tilt[0]:.4f} {tilt[1]:.4f}")
    result = runner.invoke(app, gear_args(emulator, tmp_path, "--imu", "prompt"), input="\n".join(lines) + "\n")
    assert result.exit_code == 0, result.output
    data = last_json(result.stdout)
    check_recovered(data, rel=0.002)
    assert data["imu"] == "prompt"
    assert "type the IMU's platform alpha and beta in degrees" in result.output
    assert "not used" in result.output and "not two numbers" in result.output


def test_gear_calibration_without_a_plc_imu_says_so_before_moving(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(clock="reads", model=TiltedImu(), imu=False)
    result = runner.invoke(app, gear_args(emulator, tmp_path))  # --imu plc is the default
    assert result.exit_code == 2
    assert "no IMU symbol" in result.output and "--imu prompt" in result.output
    assert emulator.executed == []


def test_gear_prompt_end_of_input_levels_the_platform(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(clock="reads", model=TiltedImu(), imu=False)
    result = runner.invoke(app, gear_args(emulator, tmp_path, "--imu", "prompt"), input="0.1 0.2\n")
    assert result.exit_code == 2
    assert "needs a person at the machine" in " ".join(result.output.split())
    with emulator.memory.lock:
        final = np.asarray(emulator.status["set"], float)
    start = emulator.executed[0]["pos"]
    spot_gamma = final[0, 5]
    assert final[1, 5] == pytest.approx(spot_gamma, abs=1e-6)  # both movers back at the heading: level
    assert not np.allclose(final, start)  # still at the tilt spot (the study stopped; the person takes over)


class FailingImu(TiltedImu):
    """:class:`TiltedImu` whose IMU reports itself invalid (valid = 0 in the PLC's IMU symbol) once ``invalid``."""

    invalid = False

    def imu(self) -> np.ndarray | None:
        return None if self.invalid else super().imu()


def spot_movers() -> np.ndarray:
    """The movers at the tilt spot, level (the pose the study turns them from and back to), SI."""
    from magbot6d.motion.motions import tilt_spot

    x, y, z, gamma = tilt_spot(LAB_PLANT)
    return mover_poses(np.array([x, y, z, 0.0, 0.0, gamma]))


def set_movers(emulator: PlcEmulator) -> np.ndarray:
    """The movers' executed setpoint now, SI."""
    with emulator.memory.lock:
        return np.asarray(emulator.status["set"], float) * PLC_TO_SI


def test_an_invalid_imu_mid_sweep_levels_the_movers_and_reports(
    make_emulator: MakeEmulator, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """After two readings the PLC's IMU reports itself invalid (the emulator's IMU symbol, valid = 0): the study's
    BackendError propagates and the movers are back at level first (a stale IMU, Ctrl-C at a reading, a latched
    backend and a failed levelling: the same study in simulated time, tests/test_exp_gear.py)."""
    from magbot6d.errors import BackendError
    from magbot6d.experiments import gear_experiment

    model = FailingImu()
    emulator = make_emulator(clock="reads", model=model, imu=True)
    real_average = gear_experiment.average_tilt
    averaged: list[int] = []
    with AdsBackend(emulator.net_id, emulator.address) as backend:

        def average(sensor: object, samples: int = 50, stale_s: float = 0.5) -> object:
            if len(averaged) == 2:
                model.invalid = True
            averaged.append(samples)
            return real_average(sensor, samples, stale_s)  # type: ignore[arg-type]

        monkeypatch.setattr(gear_experiment, "average_tilt", average)
        with pytest.raises(BackendError, match="reports itself invalid"):
            gear_experiment.run_gear_calibration(tmp_path, backend, quick=True, dwell_s=0.05, progress=False)
        assert backend.faulted is None  # not latched: the study could drive it back
    assert len(averaged) == 3
    executed = np.array([r["pos"] for r in emulator.executed], float) * PLC_TO_SI
    level = spot_movers()
    # mover 1 was turned away from level (the sweep ran) ...
    assert np.max(np.abs(executed[:, 0, 5] - level[0, 5])) > math.radians(10.0)
    # ... and both movers end level at the tilt spot: yaw and position back at the level pose
    final = set_movers(emulator)
    assert final[:, 5] == pytest.approx(level[:, 5], abs=1e-6)
    assert final[:, :2] == pytest.approx(level[:, :2], abs=1e-6)
    assert not (tmp_path / "metrics.json").exists()


def test_tilt_prompt_validates_and_gives_up() -> None:
    from magbot6d.backends.replay import KinematicBackend
    from magbot6d.experiments.gear_calibration import OperatorTilt, parse_tilt

    assert parse_tilt("-1.25, 0.1") == (-1.25, 0.1)
    for bad, words in (("1", "two numbers"), ("a b", "not two numbers"), ("200 0", "within"), ("nan 0", "finite")):
        with pytest.raises(ConfigError, match=words):
            parse_tilt(bad)
    asked = io.StringIO()
    sensor = OperatorTilt(KinematicBackend(), io.StringIO("x\n1\n1 2 3\n"), asked)
    sensor.announce_step("alpha", 10.0)
    with pytest.raises(ConfigError, match=r"no usable tilt reading for mover 1 at \+10\.0 deg after 3 tries"):
        sensor.read_tilt()
    assert asked.getvalue().count("not used") == 3


def test_a_stale_plc_imu_is_refused(make_emulator: MakeEmulator) -> None:
    from magbot6d.errors import BackendError
    from magbot6d.experiments.gear_calibration import average_tilt

    emulator = make_emulator(clock="reads", model=TiltedImu(), imu=True)
    with AdsBackend(emulator.net_id, emulator.address) as backend:
        mean, std, n = average_tilt(backend, samples=20)
        assert n == 20 and np.all(std > 0.0)  # twenty fresh, noisy samples
        assert mean == pytest.approx(TiltedImu().tilt(mover_poses(START)), abs=math.radians(0.02))
        emulator.freeze()  # the PLC task stops: ADS still answers, the sample counter stands still
        t0 = time.monotonic()
        with pytest.raises(BackendError, match="IMU is stale"):
            average_tilt(backend, samples=5, stale_s=0.2)
        assert time.monotonic() - t0 < 1.0
        emulator.resume()


# ---------------------------------------------------------------------------------------------- experiment all
def test_experiment_all_skips_the_payload_and_runs_the_gear_calibration(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import subprocess

    from magbot6d.commands import experiments
    from magbot6d.experiments.runner import MACHINE_STUDIES, ads_refusal, check_backend

    assert {"payload", "gear-calibration"} <= set(MACHINE_STUDIES)
    assert ads_refusal("payload") is None and ads_refusal("gear-calibration") is None
    assert check_backend("ads", "payload") == "ads"
    calls: list[list[str]] = []
    lock = threading.Lock()

    def fake_run(cmd: list[str], stdout: object, text: bool, check: bool) -> subprocess.CompletedProcess[str]:
        with lock:
            calls.append(cmd)
        name = cmd[cmd.index("experiment") + 1]
        return subprocess.CompletedProcess(cmd, 0, stdout=json.dumps({"study": name}) + "\n")

    monkeypatch.setattr(experiments, "_studies", lambda: ["payload", "gear-calibration"])
    monkeypatch.setattr(experiments.subprocess, "run", fake_run)
    args = ["experiment", "all", "--backend", "ads", "--plc", "5.1.2.3.1.1", "--json", "--out", str(tmp_path)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    summary = last_json(result.stdout)
    assert set(summary["studies"]) == {"gear-calibration"} and set(summary["skipped"]) == {"payload"}
    assert "needs a person at the machine" in summary["skipped"]["payload"]
    assert "magbot6d experiment payload --backend ads" in summary["skipped"]["payload"]
    assert len(calls) == 1 and "--imu" not in calls[0]  # the default, --imu plc: no person needed
