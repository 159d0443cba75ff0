"""``experiment docking | application | reconfiguration --backend ads`` against the PLC emulator (real ADS on
127.0.0.1), with a plant model in which the MagBot's weight moves between the movers and the station.

A drop-off slides the movers out of the MagBot's rails (568 mm apart, the mechanism allows 454): the plans mark
those rows as detached (``SetpointBlock.coupled``), and the ADS backend checks them as movers acting alone (every
other limit applies; the pair check stays on the coupled rows). The emulator runs in real time (a drop-off +
pick-up trial is ~7 s), so the verdict cases run the same study in simulated time on :class:`ModelBackend` (the
emulator's plant model behind the Backend protocol, no ADS, no clock) and the runs over ADS step the emulated PLC
by the client's reads (``clock="reads"``: real ADS, no wall clock); one real-time emulator run remains (the
application's cycle time, which also reports the wall time).
"""

from __future__ import annotations

import json
import time
from collections import deque
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d.cli import app

pytest.importorskip("pyads")

from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses
from magbot6d.cell.backend import BackendState, SetpointBlock
from magbot6d.control.gains import STANDARD_GRAVITY
from magbot6d.errors import BackendError
from magbot6d.experiments.docking import MachineCell, run_docking, start_pose
from magbot6d.experiments.docking_verdicts import weight_share
from magbot6d.geometry import LAB_PLANT
from magbot6d.motion.docking import DEFAULT_STATION, DOCK, Station, hold_movers

runner = CliRunner()
SHARE = weight_share(LAB_PLANT)
MOVER_WEIGHT = STANDARD_GRAVITY * LAB_PLANT.mover.mass
BEGIN = start_pose(DEFAULT_STATION)
"""Where the docking trials start: 100 mm before the pre-dock pose (the emulator starts the movers there)."""
ELSEWHERE = np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])


class DockingLoad:
    """Movers under a MagBot that can be left at a station and taken up again; actual = set (SI, every cycle).

    The MagBot is ``carried`` (each mover's controller z force is its own weight plus the MagBot's share) until
    both movers reach their hold spots at the station (the counter pins push the spring pins out: ``released``);
    each mover then sheds its share once its rail has slid out of the MagBot's groove (more than the engagement
    length outward along the station's x): ``docked``. A pick-up ``seats`` the rails when both movers are back at
    the hold spots, and the MagBot is ``carried`` again once the movers have pulled it 5 mm out of the forks
    (along the station's -y). ``releases=False``: the pins never let go (the MagBot stays on the movers);
    ``takes_up=False``: the rails never seat (the MagBot stays in the station). Gaussian noise of 0.3 N on z.
    ``lag``: actual poses trail the setpoints by this many cycles (a mover held back).
    """

    def __init__(
        self, station: Station = DEFAULT_STATION, *, releases: bool = True, takes_up: bool = True, lag: int = 0
    ) -> None:
        self.station = station
        self.hold = [station.to_local([*h, 0.0])[:2] for h in hold_movers(LAB_PLANT, station)[:, :2]]
        self.releases, self.takes_up = releases, takes_up
        self.state = "carried"
        self.loaded = np.array([True, True])
        self.rng = np.random.default_rng(0)
        self.history: deque[np.ndarray] = deque(maxlen=lag + 1)

    def execute(self, position: Any, velocity: Any, acceleration: Any, period: float) -> tuple[Any, Any]:
        local = np.array([self.station.to_local([*position[i, :2], 0.0])[:2] - self.hold[i] for i in range(2)])
        at_hold = bool((np.hypot(local[:, 0], local[:, 1]) < 0.001).all())
        if self.state == "carried" and at_hold and self.releases:
            self.state = "released"
        elif self.state == "released":
            self.loaded &= np.abs(local[:, 0]) <= DOCK.engagement_length
            if not self.loaded.any():
                self.state = "docked"
        elif self.state == "docked" and at_hold and self.takes_up:
            self.state = "seated"
        elif self.state == "seated" and (local[:, 1] < -0.005).all():
            self.state = "carried"
            self.loaded[:] = True
        wrench = np.zeros((2, 6))
        wrench[:, 2] = MOVER_WEIGHT + self.loaded * SHARE + self.rng.normal(0.0, 0.3, 2)
        self.history.append(np.array(position, dtype=float))
        return self.history[0], wrench

    def imu(self) -> None:
        return None


class ModelBackend:
    """The emulator's plant model (``execute(position, velocity, acceleration, period) -> (actual, wrench)``) behind
    the Backend protocol in simulated time: each queued setpoint is executed when states are read (``per_read``: at
    most that many per read, as a PLC executes one per cycle while the host polls); a model that raises stops the
    plant (BackendError, as a PLC's driver error does)."""

    def __init__(
        self,
        model: Any,
        initial_pose: Any = None,
        *,
        wrench: bool = True,
        period: float = 0.001,
        per_read: int | None = None,
    ) -> None:
        self.model = model
        self._per_read = per_read
        self._period = period
        self._wrench = wrench
        start = np.asarray(mover_poses(BEGIN if initial_pose is None else initial_pose), dtype=float)
        self._set = start.copy()
        self._actual = start.copy()
        self._force: np.ndarray | None = None
        self._queue: deque[tuple[float, np.ndarray, np.ndarray, np.ndarray]] = deque()
        self._time = 0.0
        self.executed = 0

    @property
    def cycle_period(self) -> float:
        return self._period

    @property
    def measures_platform(self) -> bool:
        return False

    def current_state(self) -> BackendState:
        force = None if not self._wrench or self._force is None else self._force.copy()
        if self._wrench and force is None:
            force = np.zeros((2, 6))
        return BackendState(self._time, self._actual.copy(), self._set.copy(), force, None)

    def write_setpoints(self, block: SetpointBlock) -> None:
        for i in range(len(block)):
            self._queue.append(
                (float(block.time[i]), block.position[i].copy(), block.velocity[i].copy(), block.acceleration[i])
            )

    def pending(self) -> int:
        return len(self._queue)

    def read_states(self) -> list[BackendState]:
        states = []
        while self._queue and (self._per_read is None or len(states) < self._per_read):
            t, position, velocity, acceleration = self._queue.popleft()
            try:
                actual, force = self.model.execute(position, velocity, acceleration, self._period)
            except Exception as exc:
                self.stop()
                raise BackendError(f"the PLC reports a driver error: {exc}") from exc
            self._time, self._set = t, position
            self._actual = np.asarray(actual, dtype=float)
            self._force = None if force is None else np.asarray(force, dtype=float)
            self.executed += 1
            states.append(self.current_state())
        return states

    def stop(self) -> None:
        self._queue.clear()

    def close(self) -> None:
        self.stop()


MakeEmulator = Callable[..., PlcEmulator]


@pytest.fixture
def make_emulator() -> Iterator[MakeEmulator]:
    started: list[PlcEmulator] = []

    def make(clock: str = "reads", **kwargs: Any) -> PlcEmulator:
        kwargs.setdefault("initial_pose", mover_poses(BEGIN))
        kwargs.setdefault("lifetime_s", 40.0)
        if clock == "reads":  # as conftest.make_emulator: the heartbeat timeout counts the client's reads
            kwargs.setdefault("heartbeat_timeout_s", 30.0)
        emulator = PlcEmulator(**kwargs).start(clock, cycles_per_read=4)
        started.append(emulator)
        return emulator

    yield make
    for emulator in started:
        emulator.close()


def machine(emulator: PlcEmulator) -> list[str]:
    return ["--backend", "ads", "--plc", emulator.net_id, "--ip", emulator.address]


def one_json(stdout: str) -> dict[str, Any]:
    lines = [line for line in stdout.splitlines() if line.strip()]
    assert len(lines) == 1, stdout
    data: dict[str, Any] = json.loads(lines[0])
    return data


def test_the_ads_check_takes_detached_rows_as_movers_alone(make_emulator: MakeEmulator) -> None:
    """The drop-off's detached rows pass the ADS check; the same rows marked coupled do not (no MagBot pose), and
    detached movers that overlap are refused."""
    from dataclasses import replace

    from magbot6d.errors import BackendError
    from magbot6d.motion.docking import drop_off, plan_setpoints

    emulator = make_emulator()
    backend = AdsBackend(emulator.net_id, emulator.address)
    try:
        block = plan_setpoints(drop_off(BEGIN, DEFAULT_STATION, LAB_PLANT), LAB_PLANT)
        assert block.coupled is not None and not block.coupled.all() and block.coupled.any()
        backend.check_records(backend.pack(block))  # accepted
        with pytest.raises(BackendError, match="not a valid MagBot pose"):
            backend.check_records(backend.pack(replace(block, coupled=None)))
        rows = np.nonzero(~block.coupled)[0][:1]
        clash = block.slice(int(rows[0]), int(rows[0]) + 1)
        position = np.array(clash.position)
        position[0, 1, :2] = position[0, 0, :2] + np.array([0.05, 0.0])  # mover 2 50 mm beside mover 1
        with pytest.raises(BackendError, match="footprints overlap"):
            backend.check_records(backend.pack(replace(clash, position=position)))
    finally:
        backend.close()
    assert emulator.executed == []


def test_drop_off_and_pick_up_succeed_by_load_transfer(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(model=DockingLoad())
    args = ["experiment", "docking", *machine(emulator), "--trials", "1", "--json", "--out", str(tmp_path)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = one_json(result.stdout)
    assert data["backend"] == "ads" and data["verdict_source"] == "load_transfer"
    assert data["station"] == {"x_mm": 480.0, "y_mm": 600.0, "yaw_deg": 0.0}
    assert data["sweep"] == [] and data["stopped"] is None
    for kind, sign in (("drop_off", 1.0), ("pick_up", -1.0)):
        r = data[kind]
        assert (r["success"], r["trials"], r["unverified"]) == (1, 1, 0), [run.get("detail") for run in r["runs"]]
        assert r["failures"] == {"jam": 0, "miss": 0, "fall": 0}
        m = r["runs"][0]["metrics"]
        assert r["runs"][0]["verdict_source"] == "load_transfer"
        assert m["expected_share_N"] == pytest.approx(0.5 * 1.09 * STANDARD_GRAVITY)
        assert m["z_force_change_N"] == pytest.approx([SHARE, SHARE], abs=0.15)
        before = np.array(m["z_force_before_N"])
        assert before == pytest.approx(MOVER_WEIGHT + SHARE * (sign > 0), abs=0.15)
        assert m["max_contact_following_error_mm"] < 1e-6
    report = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert "load transfer" in report and "Not measured" in report and "forward kinematics" in report
    assert json.loads((tmp_path / "metrics.json").read_text())["drop_off"]["success"] == 1
    assert (tmp_path / "load.png").is_file()


def machine_docking(backend: Any, trials: int) -> dict[str, Any]:
    return run_docking(trials, cell=MachineCell(backend), backend_name="ads").to_json()


def test_a_magbot_never_let_go_is_a_missed_drop_off_and_the_run_stops() -> None:
    metrics = machine_docking(ModelBackend(DockingLoad(releases=False)), 2)
    drop = metrics["drop_off"]
    assert (drop["success"], drop["trials"], drop["failures"]["miss"]) == (0, 1, 1)
    run = drop["runs"][0]
    assert run["failure"] == "miss" and "still carry the MagBot" in run["detail"]
    assert run["metrics"]["z_force_change_N"] == pytest.approx([0.0, 0.0], abs=0.15)
    assert metrics["pick_up"]["trials"] == 0 and "stopped after trial 1" in metrics["stopped"]


def test_a_magbot_not_taken_up_is_a_missed_pick_up() -> None:
    metrics = machine_docking(ModelBackend(DockingLoad(takes_up=False)), 1)
    assert metrics["drop_off"]["success"] == 1
    pick = metrics["pick_up"]
    assert (pick["success"], pick["failures"]["miss"]) == (0, 1)
    assert "did not take the MagBot up" in pick["runs"][0]["detail"]


def test_a_mover_held_back_in_the_forks_is_a_jam() -> None:
    # 20 cycles behind at the 0.15 m/s insertion: 3 mm following error (limit 1.5 mm)
    metrics = machine_docking(ModelBackend(DockingLoad(lag=20)), 1)
    run = metrics["drop_off"]["runs"][0]
    assert (run["failure"], run["verdict_source"]) == ("jam", "following_error")
    assert "following error" in run["detail"] and run["metrics"]["max_contact_following_error_mm"] > 2.5


def test_without_wrenches_nothing_is_verified() -> None:
    data = machine_docking(ModelBackend(DockingLoad(), wrench=False), 1)
    assert data["verdict_source"] == "none" and data["machine_verdict_source"] == "none"
    for kind in ("drop_off", "pick_up"):
        assert (data[kind]["success"], data[kind]["unverified"], data[kind]["trials"]) == (None, 1, 1)
        run = data[kind]["runs"][0]
        assert run["success"] is None and run["failure"] is None and run["verdict_source"] == "none"
        assert run["truth"] is None and run["agree"] is None


@pytest.fixture
def a_person(monkeypatch: pytest.MonkeyPatch) -> None:
    """stdin counts as a terminal (a person answers); CliRunner's input is what they type."""
    from magbot6d.commands import experiments

    monkeypatch.setattr(experiments, "_interactive", lambda: True)


def at_rest(emulator: PlcEmulator) -> None:
    """The emulated PLC executes nothing more: the machine was left at rest."""
    from magbot6d.backends.plc_emulator import STATE_STREAMING

    count = len(emulator.executed)
    if emulator._thread is None:  # clock="reads": run the PLC task 50 cycles by hand, as 50 ms of a real PLC
        emulator.tick(50)
    else:
        time.sleep(0.05)
    assert len(emulator.executed) == count and emulator.state != STATE_STREAMING


def test_without_wrenches_confirm_asks_the_operator(
    make_emulator: MakeEmulator, tmp_path: Path, a_person: None
) -> None:
    emulator = make_emulator(model=DockingLoad(), wrench=False)
    args = ["experiment", "docking", *machine(emulator), "--trials", "1", "--confirm", "--json", "--out", str(tmp_path)]
    result = runner.invoke(app, args, input="y\nn\n")
    assert result.exit_code == 0, result.output
    # the questions and answers go over stderr and stdin: stdout holds the one JSON object only
    lines = [line.strip() for line in result.stdout.splitlines() if line.strip()]
    assert len(lines) == 1
    data = one_json(lines[-1])
    assert data["verdict_source"] == "operator"
    assert "Is the MagBot resting on the forks?" in result.stderr
    drop, pick = data["drop_off"], data["pick_up"]
    assert (drop["success"], drop["runs"][0]["verdict_source"]) == (1, "operator")
    assert (pick["success"], pick["failures"]["miss"], pick["runs"][0]["failure"]) == (0, 1, "miss")


def test_confirm_without_a_terminal_is_refused_before_moving(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(model=DockingLoad(), wrench=False)
    for study, extra in (("docking", ["--trials", "1"]), ("application", ["--trials", "1"]), ("reconfiguration", [])):
        args = ["experiment", study, *machine(emulator), *extra, "--confirm", "--out", str(tmp_path)]
        result = runner.invoke(app, args, input="y\n")
        assert result.exit_code == 2, result.output
        words = " ".join(result.output.split())
        assert "stdin is not a terminal" in words and "needs a person at the machine" in words, words
    assert emulator.executed == []


def test_confirm_end_of_input_mid_run_stops_cleanly(
    make_emulator: MakeEmulator, tmp_path: Path, a_person: None
) -> None:
    """The operator's input ends after the drop-off (the MagBot now in the station): the study stops with a clear
    message, nothing more is sent, the machine is at rest."""
    emulator = make_emulator(model=DockingLoad(), wrench=False)
    args = ["experiment", "docking", *machine(emulator), "--trials", "2", "--confirm", "--out", str(tmp_path)]
    result = runner.invoke(app, args, input="maybe\n")
    assert result.exit_code == 2, result.output
    words = " ".join(result.output.split())
    assert "not an answer: 'maybe'; type y or n" in words
    assert "no answer to 'Is the MagBot resting on the forks?' (end of input)" in words
    assert "machine at rest" in words and "possibly in the station" in words
    at_rest(emulator)
    # the drop-off ran to its end (the plan ends at rest), the pick-up never started
    from magbot6d.motion.docking import drop_off

    final = np.asarray(emulator.executed[-1]["pos"], float)[:, :2] * 1e-3
    assert final == pytest.approx(drop_off(BEGIN, DEFAULT_STATION, LAB_PLANT).end[:, :2], abs=1e-6)


def test_operator_confirm_reads_y_or_n() -> None:
    import io

    from magbot6d.errors import ConfigError
    from magbot6d.experiments.confirm import operator_confirm

    asked = io.StringIO()
    ask = operator_confirm(io.StringIO("Y\nno\n?\nyes\n"), asked)
    assert ask("Q1?") is True and ask("Q2?") is False and ask("Q3?") is True
    assert asked.getvalue().count("[y/n]: ") == 4 and "not an answer: '?'" in asked.getvalue()
    with pytest.raises(ConfigError, match=r"no y/n answer to 'Q\?' after 3 tries"):
        operator_confirm(io.StringIO("a\nb\nc\n"), io.StringIO())("Q?")
    with pytest.raises(ConfigError, match=r"end of input.*needs a person"):
        operator_confirm(io.StringIO(""), io.StringIO())("Q?")


def test_sweep_and_confirm_are_refused_where_they_cannot_work(tmp_path: Path) -> None:
    ads_args = ["--backend", "ads", "--plc", "5.1.2.3.1.1", "--out", str(tmp_path)]
    result = runner.invoke(app, ["experiment", "docking", "--sweep-trials", "1", *ads_args])
    assert result.exit_code == 2
    assert "person has to do" in " ".join(result.output.split())
    result = runner.invoke(app, ["experiment", "docking", "--confirm", "--out", str(tmp_path)])
    assert result.exit_code == 2 and "--backend ads" in result.output


@pytest.mark.parametrize(
    ("station", "words"),
    [
        ("480,600", "not 3"),
        ("480,600,zero", "not three numbers"),
        ("2000,600,0", "off the tiles"),
        ("nan,1,0", "finite"),
    ],
)
def test_bad_station_is_refused(station: str, words: str, tmp_path: Path) -> None:
    for study in ("docking", "reconfiguration"):
        result = runner.invoke(app, ["experiment", study, "--station", station, "--out", str(tmp_path)])
        assert result.exit_code == 2, result.output
        assert words in " ".join(result.output.split())


def test_application_on_the_emulator_reports_the_executed_cycle_time(
    make_emulator: MakeEmulator, tmp_path: Path
) -> None:
    from magbot6d.experiments.application import cycle_trajectory

    planned = cycle_trajectory(LAB_PLANT)
    # the real-time smoke test of a study over ADS: the PLC on the wall clock (wall_cycle_s below). It shares this
    # process with the client and the study, so the ADS timeout and both watchdogs get room for a host stall (they
    # are tested in test_ads_backend.py): the lab plant with those three [ads] entries raised.
    from importlib import resources

    plant = tmp_path / "lab_patient.toml"
    lab = (resources.files("magbot6d") / "data" / "lab.toml").read_text(encoding="utf-8")
    plant.write_text(lab + "\n[ads]\ntimeout_ms = 3000\nwatchdog_ms = 2000\n", encoding="utf-8")
    emulator = make_emulator(clock="wall", initial_pose=mover_poses(ELSEWHERE), heartbeat_timeout_s=2.0)
    args = ["experiment", "application", *machine(emulator), "--plant", str(plant), "--trials", "1", "--json"]
    args += ["--out", str(tmp_path / "out")]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = one_json(result.stdout)
    assert data["backend"] == "ads" and data["verdict_source"] == "none"
    assert (data["success"], data["trials"], data["unverified"]) == (None, 1, 1)
    cycle = data["cycle_time_s"]["median"]
    assert cycle == pytest.approx(planned.duration, abs=1e-6)  # every planned setpoint executed once, home to home
    assert data["throughput_per_min"] == pytest.approx(60.0 / cycle)
    run = data["runs"][0]
    assert run["executed_cycles"] == len(planned) and run["max_tracking_error_mm"] < 1e-6
    assert run["wall_cycle_s"] >= cycle * 0.95  # the emulator runs in real time
    assert "does not see the product" in run["detail"]
    assert "product" in (tmp_path / "out" / "report.md").read_text(encoding="utf-8")
    # what the cycle time is: the executed setpoints times the PLC cycle, said so in the JSON and the report
    assert data["cycle_time_source"] == "executed setpoints x PLC cycle"
    assert run["cycle_time_s"] == pytest.approx((run["executed_cycles"] - 1) * 0.001, abs=1e-12)
    assert "by construction" in data["cycle_time_note"] and "wall_cycle_s" in data["cycle_time_note"]
    report = " ".join((tmp_path / "out" / "report.md").read_text(encoding="utf-8").split())
    assert "executed setpoints x PLC cycle" in report and "not a timing measured on the mechanism" in report


def test_application_cycle_time_counts_the_setpoints_the_plc_executed(make_emulator: MakeEmulator) -> None:
    """The executed setpoint count of a cycle is the PLC's: the emulator's own count of executed setpoints over the
    second cycle (home to home, no transfer between) equals the record's and the plan's rows."""
    from magbot6d.experiments.application import cycle_trajectory, run_application

    planned = cycle_trajectory(LAB_PLANT)
    emulator = make_emulator(initial_pose=mover_poses(planned.start_pose))
    counts: list[int] = []
    with AdsBackend(emulator.net_id, emulator.address) as backend:
        progress = lambda line: counts.append(len(emulator.executed))  # noqa: E731
        metrics = run_application(2, backend=backend, progress=progress).to_json()
    assert len(counts) == 2 and metrics["stopped"] is None
    executed = counts[1] - counts[0]
    second = metrics["runs"][1]
    assert executed == len(planned) == second["executed_cycles"]
    assert second["cycle_time_s"] == pytest.approx((executed - 1) * backend.cycle_period, abs=1e-12)


class BreaksMidCycle:
    """Ideal movers (actual = set) until ``armed`` and ``after`` more cycles: then the plant model fails, which the
    emulated PLC reports as a driver error (safe stop; the backend raises)."""

    def __init__(self, after: int) -> None:
        self.after = after
        self.armed = False

    def execute(self, position: Any, velocity: Any, acceleration: Any, period: float) -> tuple[Any, Any]:
        if self.armed:
            self.after -= 1
            if self.after < 0:
                raise RuntimeError("mover 2 torn off its setpoint")
        return np.array(position, dtype=float), None

    def imu(self) -> None:
        return None


def test_a_machine_stop_mid_cycle_gives_no_cycle_time() -> None:
    from magbot6d.experiments.application import cycle_trajectory, run_application

    planned = cycle_trajectory(LAB_PLANT)
    model = BreaksMidCycle(after=len(planned) // 2)
    backend = ModelBackend(model, planned.start_pose)

    def after_cycle(line: str) -> None:
        model.armed = True  # the second cycle breaks halfway

    metrics = run_application(3, backend=backend, progress=after_cycle).to_json()
    first, second = metrics["runs"]
    assert first["cycle_time_s"] == pytest.approx((len(planned) - 1) * 0.001, abs=1e-12)
    assert second["cycle_time_s"] is None and second["success"] is False
    assert second["verdict_source"] == "backend_fault" and "machine stopped" in second["detail"]
    assert metrics["stopped"].startswith("stopped in cycle 2") and metrics["trials"] == 2
    assert metrics["cycle_time_s"]["median"] == pytest.approx(first["cycle_time_s"])


def test_reconfiguration_on_the_emulator(make_emulator: MakeEmulator, tmp_path: Path) -> None:
    emulator = make_emulator(model=DockingLoad())
    args = ["experiment", "reconfiguration", *machine(emulator), "--json", "--out", str(tmp_path)]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    data = one_json(result.stdout)
    assert data["success"] is True and data["verdict_source"] == "load_transfer"
    assert data["drop_off"]["success"] == 1 and data["pick_up"]["success"] == 1
    transport = data["transport"]
    assert transport["success"] is True and transport["spot_error_mm"] < 1e-6
    assert transport["workpiece_sensed"] is False and transport["workpiece_max_slip_mm"] is None
    planned = data["drop_off"]["duration_s"] + transport["duration_s"] + data["pick_up"]["duration_s"]
    assert data["story_time_s"] == pytest.approx(planned, abs=1e-6)  # every setpoint executed once
    assert "workpiece" in (tmp_path / "report.md").read_text(encoding="utf-8")


class DockingLoadThatBreaks(DockingLoad):
    """:class:`DockingLoad` whose plant fails ``after`` cycles once ``armed`` (a driver error: the PLC stops)."""

    def __init__(self, after: int) -> None:
        super().__init__()
        self.after = after
        self.armed = False

    def execute(self, position: Any, velocity: Any, acceleration: Any, period: float) -> tuple[Any, Any]:
        if self.armed:
            self.after -= 1
            if self.after < 0:
                raise RuntimeError("mover 1 hit something")
        return super().execute(position, velocity, acceleration, period)


def test_a_transport_stopped_midway_adds_nothing_to_the_story_time() -> None:
    from magbot6d.experiments.reconfiguration import run_reconfiguration

    model = DockingLoadThatBreaks(after=300)

    def progress(line: str) -> None:
        if line.startswith("drop-off"):
            model.armed = True  # the transport breaks 0.3 s in

    result = run_reconfiguration(cell=MachineCell(ModelBackend(model)), progress=progress, backend_name="ads")
    metrics = result.to_json()
    transport = metrics["transport"]
    assert transport["success"] is False and "machine stopped" in transport["detail"]
    assert metrics["success"] is False and metrics["pick_up"]["trials"] == 0
    assert metrics["drop_off"]["success"] == 1
    assert metrics["story_time_s"] == pytest.approx(metrics["drop_off"]["duration_s"], abs=1e-9)


def simulated_station_plant(true: Any, begin: Any) -> tuple[Any, Any]:
    """The emulator's simulated plant (``magbot6d plc-emulator --station``: MuJoCo, the station truly at ``true``, the
    latches after every step), the MagBot at platform pose ``begin``; and its latches."""
    from magbot6d.backends.sim_plant import SimulatedPlant
    from magbot6d.sim import Simulation
    from magbot6d.sim.docking import Latches, docking_scene_edit

    sim = Simulation(LAB_PLANT, timestep=0.001, scene_edit=docking_scene_edit(LAB_PLANT, (true,)))
    latches = Latches(sim, [true])
    sim.reset(tuple(float(v) for v in begin))
    latches.reset_states()
    return SimulatedPlant(sim, on_step=latches.update), latches


@pytest.fixture(scope="module")
def machine_path_by_feel() -> tuple[dict[str, Any], Any]:
    """The machine path of ``experiment docking --backend ads --insertion guarded --station-error 1.5,-1,0.3`` in
    simulated time: the emulator's simulated plant behind the Backend protocol, executing one cycle per poll (so the
    30 ms queued are a real latency), the station where it is mounted (480, 600 mm, 0 deg), the plans believing it
    1.5 mm, -1 mm, 0.3 deg off; the insertion with the machine's parameters and only the controllers' wrenches.
    (The study's JSON, the simulated latches.)"""
    import math

    error = (0.0015, -0.001, math.radians(0.3))
    believed = DEFAULT_STATION.offset(-error[0], -error[1], -error[2])
    model, latches = simulated_station_plant(DEFAULT_STATION, start_pose(believed))
    backend = ModelBackend(model, start_pose(believed), per_read=1)
    data = run_docking(
        1, cell=MachineCell(backend), station_error=error, insertion="guarded", backend_name="ads"
    ).to_json()
    return data, latches


@pytest.mark.slow
def test_docking_by_feel_on_the_machine_path_is_never_a_false_success(
    machine_path_by_feel: tuple[dict[str, Any], Any],
) -> None:
    from magbot6d.motion.insertion import CONTACT_FORCE_LIMIT

    data, latches = machine_path_by_feel
    assert data["station"] == {"x_mm": 480.0, "y_mm": 600.0, "yaw_deg": 0.0}
    assert data["station_believed"]["x_mm"] == pytest.approx(478.5)
    runs = data["drop_off"]["runs"] + data["pick_up"]["runs"]
    assert runs and all(run["metrics"]["felt_peak_force_N"] < CONTACT_FORCE_LIMIT for run in runs)
    for run in runs:
        if run["metrics"]["insertion"] != "seated":  # backed out: a failure with the insertion's reason
            assert run["success"] is False and run["verdict_source"] == "guarded_insertion"
    drop = data["drop_off"]["runs"][0]
    # the simulated pins agree with the verdict: a drop-off that did not seat left the MagBot on the movers
    on_movers = drop["success"] is False or bool(data["pick_up"]["success"])
    assert latches.latched == ((True, True) if on_movers else (False, False))


@pytest.mark.slow
def test_docking_by_feel_on_the_machine_path_docks_a_misplaced_station(
    machine_path_by_feel: tuple[dict[str, Any], Any],
) -> None:
    from magbot6d.motion.guarded_docking import MACHINE_INSERTION

    data, latches = machine_path_by_feel
    for kind in ("drop_off", "pick_up"):
        assert data[kind]["success"] == 1, data[kind]["runs"][0]["detail"] if data[kind]["runs"] else "not run"
        run = data[kind]["runs"][0]
        assert run["verdict_source"] == "load_transfer" and run["metrics"]["insertion"] == "seated"
        assert run["metrics"]["felt_peak_force_N"] < MACHINE_INSERTION.force_limit
        felt = run["metrics"]["felt_station_mm_deg"]
        # drop-off: x only within the saddles' cheek play (the stops do not tell it), y and yaw closely; the pick-up
        # feels where the released MagBot rests, which is about 0.4 mm behind the stops on the prongs (its rest
        # pose, docs/docking.md), and x closely (its rails' end stops)
        y_tolerance = 0.3 if kind == "drop_off" else 1.0
        assert abs(felt[0] - 480.0) < 1.0 and abs(felt[1] - 600.0) < y_tolerance and abs(felt[2]) < 0.1
        if kind == "pick_up":
            assert abs(felt[0] - 480.0) < 0.3
    assert latches.latched == (True, True)  # the simulated pins: the MagBot is back on the movers
