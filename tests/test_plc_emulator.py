"""The emulated PLC follows TF5430 where it used to mask defects, and the backend survives an online change.

* The emulator's Python state machine against the shipped ST executed (magbot6d.backends.plc_runtime): the same
  setpoints give the same executed setpoints, states and faults.
* The emulated driver: a start is refused while a mover is not enabled; a cycle without a setpoint during external
  setpoint generation is a brake on the movers' own, recorded and reported as a driver fault.
* Online change: the emulator moves the variables and counts OnlineChangeCnt up, as TwinCAT does; the backend
  notices before it writes (streaming: latch, the stop to nCommand where it is now; idle: carry on).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pyads")

from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.ads_config import (
    CMD_RESET,
    CMD_STOP,
    CMD_STREAM,
    FAULT_DRIVER,
    FAULT_SETPOINT,
    FAULT_STOP_REQUEST,
    SETPOINT_DTYPE,
    SETPOINT_SIZE,
    STATE_IDLE,
    STATE_SAFE_STOP,
    STATE_STARTING,
    STATE_STOPPING,
    STATE_STREAMING,
    AdsConfig,
)
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses, smooth_move_block
from magbot6d.errors import BackendError

START = np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])
DELTA = np.array([0.03, -0.02, 0.015, math.radians(0.5), math.radians(-0.5), math.radians(3.0)])


@pytest.fixture
def emulators() -> Iterator[list[PlcEmulator]]:
    started: list[PlcEmulator] = []
    yield started
    for emulator in started:
        emulator.close()


def running(emulators: list[PlcEmulator], clock: str = "wall", **kwargs: object) -> PlcEmulator:
    kwargs.setdefault("initial_pose", mover_poses(START))
    kwargs.setdefault("lifetime_s", 30.0)
    if clock == "reads":  # the heartbeat timeout counts the client's reads (a lost heartbeat: test_ads_backend.py)
        kwargs.setdefault("heartbeat_timeout_s", 30.0)
    emulator = PlcEmulator(**kwargs).start(clock)  # type: ignore[arg-type]
    emulators.append(emulator)
    return emulator


def st_client(emulator: PlcEmulator) -> AdsConfig:
    """The client's contract for an interpreted-ST PLC stepped by reads: every ADS read waits for a cycle of the
    interpreter, so the request timeout (not under test here) gets room for a loaded host."""
    return replace(emulator.config, timeout_ms=5000)


def ticked(emulator: PlcEmulator) -> int:
    """The PLC state after one more cycle run by hand (an emulator stepped by reads runs none on its own)."""
    emulator.tick()
    return emulator.state


def until(condition: Callable[[], bool], timeout: float = 3.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.005)
    return condition()


# ---------------------------------------------------------------------------------------------- no ADS: direct cycles
def offline(**kwargs: object) -> PlcEmulator:
    """An emulator whose cycles the test runs itself (no thread, no server traffic)."""
    kwargs.setdefault("initial_pose", mover_poses(START))
    emulator = PlcEmulator(**kwargs)  # type: ignore[arg-type]
    emulator.server.server.close()
    return emulator


def queue(emulator: PlcEmulator, pos: np.ndarray, vel: np.ndarray, acc: np.ndarray | None = None) -> None:
    """Python's write, straight into the emulated memory: the slots, then nWriteCount."""
    n = emulator.config.buffer_size
    count = emulator.read_u32("write_count")
    records = np.zeros(len(pos), SETPOINT_DTYPE)
    records["time"] = np.arange(len(pos)) * 1e-3
    records["pos"], records["vel"] = pos, vel
    records["acc"] = 0.0 if acc is None else acc
    records["seq"] = (np.arange(count + 1, count + 1 + len(pos)) % (1 << 32)).astype("<u4")
    records["flags"] = np.all(np.abs(vel) <= 0.01, axis=(1, 2)).astype("<u4")
    base = emulator._sym["setpoints"].offset
    for k, record in enumerate(records):
        slot = (count + k) % n
        emulator.memory.image[base + slot * SETPOINT_SIZE : base + (slot + 1) * SETPOINT_SIZE] = record.tobytes()
    emulator._write_u32("write_count", count + len(pos))


def cycles(emulator: PlcEmulator, count: int) -> list[int]:
    states = []
    for _ in range(count):
        with emulator.memory.lock:
            emulator._cycle()
            emulator._write_status()
        states.append(emulator.state)
    return states


def x_motion(start: np.ndarray, speed: float, cruise: int, brake: bool = True) -> tuple[np.ndarray, np.ndarray]:
    from magbot6d.backends.plc_runtime import ramp_move

    velocity = np.zeros((2, 6))
    velocity[:, 0] = speed
    pos, vel = ramp_move(start, velocity, 20 + cruise)
    if brake:
        vel2 = np.zeros((20, 2, 6))
        vel2[:, :, 0] = np.linspace(speed, 0.0, 21)[1:, None]
        pos2 = pos[-1][None] + np.cumsum(vel2 * 1e-3, axis=0)
        pos, vel = np.concatenate([pos, pos2]), np.concatenate([vel, vel2])
    return pos, vel


@pytest.mark.parametrize("scenario", ["to rest", "stop request", "underrun", "reset while streaming", "bad setpoint"])
def test_the_emulator_state_machine_equals_the_executed_st(scenario: str) -> None:
    """The same setpoints through the emulator's Python twin and through the shipped ST (executed): the same
    setpoints reach the movers, in the same cycles relative to the start, and the same states and faults."""
    pytest.importorskip("blark")
    from magbot6d.backends.plc_runtime import StHarness

    emulator = offline()
    st = StHarness(initial=np.asarray(emulator.status["act"], float))
    cycles(emulator, 3)
    st.cycle(3)
    start = np.asarray(emulator.status["act"], float)
    pos, vel = x_motion(start, 300.0, 60 if scenario == "to rest" else 90, brake=scenario == "to rest")
    if scenario == "bad setpoint":
        pos[50:, 0, 0] += 8.0
    emulator._write_u32("command", CMD_STREAM)
    st.set("nCommand", CMD_STREAM)
    queue(emulator, pos, vel)
    st.write(pos, vel)
    trace_emu, trace_st = [], []
    for k in range(190):
        if k == 60 and scenario in ("stop request", "reset while streaming"):
            command = CMD_STOP if scenario == "stop request" else CMD_RESET
            emulator._write_u32("command", command)
            st.set("nCommand", command)
        trace_emu += cycles(emulator, 1)
        st.cycle()
        trace_st.append(st.state)
    emu_sent = np.array([r[0] for ramp in emulator.stop_ramps for r in ramp])
    assert trace_emu == trace_st
    assert emulator.fault == st.fault
    assert emulator.brakes == [] and st.driver.brakes == []
    executed = np.array([r["pos"] for r in emulator.executed])
    st_log = int(st.gvl["stStatus"]["nLogCount"])
    assert len(executed) == st_log
    m1 = st.driver.movers[0]
    st_sent = np.array([s.position for s in m1.setpoints])
    # every ring setpoint the ST sent, after its hold setpoints, equals the emulator's executed ones, then the ramps
    holds = len(st_sent) - st_log - len(emu_sent)
    assert holds == 2  # the start's cycle and the one until the movers report external setpoint generation
    np.testing.assert_allclose(st_sent[holds : holds + st_log], executed[:, 0], atol=1e-9)
    if len(emu_sent):
        np.testing.assert_allclose(st_sent[holds + st_log :], emu_sent[:, 0], atol=1e-9)


def test_a_start_is_refused_while_a_mover_is_not_enabled() -> None:
    emulator = offline()
    emulator.mover_enabled[1] = False
    pos, vel = x_motion(np.asarray(emulator.status["act"], float), 100.0, 10)
    emulator._write_u32("command", CMD_STREAM)
    queue(emulator, pos, vel)
    states = cycles(emulator, 5)
    assert STATE_STREAMING not in states and STATE_STARTING not in states
    assert emulator.state == STATE_SAFE_STOP and emulator.fault & FAULT_DRIVER
    assert emulator.executed == []


def test_a_rejected_start_is_a_driver_fault_without_a_setpoint_executed() -> None:
    emulator = offline()
    emulator.reject_start = True
    pos, vel = x_motion(np.asarray(emulator.status["act"], float), 100.0, 10)
    emulator._write_u32("command", CMD_STREAM)
    queue(emulator, pos, vel)
    states = cycles(emulator, 5)
    assert STATE_STREAMING not in states
    assert emulator.fault & FAULT_DRIVER and emulator.executed == [] and emulator.brakes == []


def test_a_cycle_without_a_setpoint_is_a_brake_and_reported() -> None:
    """The emulated driver: left without a setpoint while external setpoint generation runs, the movers brake on
    their own; recorded, and the next stream is refused as a driver fault until a reset."""
    emulator = offline()
    start = np.asarray(emulator.status["act"], float)
    pos, vel = x_motion(start, 100.0, 100, brake=False)
    pos[:, 1, 0] = start[1, 0] + (pos[:, 0, 0] - start[0, 0]) * 3.0  # mover 2 three times as fast as mover 1
    vel[:, 1, 0] = 3.0 * vel[:, 0, 0]
    emulator._write_u32("command", CMD_STREAM)
    queue(emulator, pos, vel)
    cycles(emulator, 40)
    assert emulator.state == STATE_STREAMING
    emulator._hold = lambda: None  # type: ignore[method-assign]  # a twin that forgets its setpoint...
    emulator._stream_step = lambda fill: None  # type: ignore[method-assign]
    cycles(emulator, 1)
    assert len(emulator.brakes) == 1 and emulator.driver_error
    _, _, (t1, t2) = emulator.brakes[0]
    assert t2 == pytest.approx(3.0 * t1) and t1 == pytest.approx(0.1 / 10.0)  # each at 10 m/s^2: its own time
    distance0 = float(emulator.status["act"][1, 0] - emulator.status["act"][0, 0])
    del emulator._hold, emulator._stream_step
    cycles(emulator, 40)
    assert emulator.fault & FAULT_DRIVER
    # braking on their own, the movers drift apart (the linkage would be stressed): mover 2 brakes 3x as long
    distance1 = float(emulator.status["act"][1, 0] - emulator.status["act"][0, 0])
    assert distance1 - distance0 > 0.5


def test_the_emulator_refuses_a_non_finite_setpoint() -> None:
    emulator = offline()
    pos, vel = x_motion(np.asarray(emulator.status["act"], float), 100.0, 100, brake=False)
    vel[30, 1, 5] = math.inf
    emulator._write_u32("command", CMD_STREAM)
    queue(emulator, pos, vel)
    cycles(emulator, 60)
    assert emulator.fault & FAULT_SETPOINT and len(emulator.executed) == 30
    sent = np.array([r[1] for ramp in emulator.stop_ramps for r in ramp])
    assert np.isfinite(sent).all()


# ---------------------------------------------------------------------------------------------- online change
def test_an_online_change_while_streaming_latches_before_anything_is_written_to_the_old_offsets(
    emulators: list[PlcEmulator],
) -> None:
    emulator = running(emulators)
    with AdsBackend(emulator.net_id, emulator.address, config=emulator.config) as backend:
        plan = smooth_move_block(START, DELTA, 2.0)
        backend.write_setpoints(plan.slice(0, 300))
        assert until(lambda: emulator.state == STATE_STREAMING)
        old_command = emulator._sym["command"].offset
        since = time.monotonic()
        emulator.online_change()
        with pytest.raises(BackendError, match="PLC program changed while a motion was streaming"):
            backend.write_setpoints(plan.slice(300, 600))
        writes = emulator.writes_since(since)
        # the only write after the change: the stop, into nCommand where it is now (not into whatever sits at its
        # old offset)
        assert writes and {name for _, name, _ in writes} == {"GVL_MagBot.nCommand"}
        assert emulator._sym["command"].offset != old_command
        assert until(lambda: emulator.state in (STATE_STOPPING, STATE_SAFE_STOP))
        assert until(lambda: emulator.state == STATE_SAFE_STOP) and emulator.fault & FAULT_STOP_REQUEST
        assert "changed" in (backend.faulted or "")


def test_an_online_change_while_idle_is_followed_by_looking_the_symbols_up_again(emulators: list[PlcEmulator]) -> None:
    emulator = running(emulators)
    with AdsBackend(emulator.net_id, emulator.address, config=emulator.config) as backend:
        emulator.online_change(shift=128)
        plan = smooth_move_block(START, DELTA, 0.3)
        backend.write_setpoints(plan)
        states = []
        assert until(lambda: states.extend(backend.read_states()) or len(states) == len(plan))
        assert until(lambda: emulator.state == STATE_IDLE) and len(emulator.executed) == len(plan)
        assert emulator.fault == 0 and backend.faulted is None
        assert backend.symbols["setpoints"].index_offset == emulator._sym["setpoints"].offset


def test_a_new_download_is_noticed_by_its_symbol_version(emulators: list[PlcEmulator]) -> None:
    emulator = running(emulators)
    with AdsBackend(emulator.net_id, emulator.address, config=emulator.config) as backend:
        plan = smooth_move_block(START, DELTA, 2.0)
        backend.write_setpoints(plan.slice(0, 300))
        assert until(lambda: emulator.state == STATE_STREAMING)
        emulator.download()
        with pytest.raises(BackendError, match=r"symbol version 1 -> 2"):
            backend.write_setpoints(plan.slice(300, 600))


def test_a_backend_opened_on_a_plc_with_a_disabled_mover_reports_the_driver(emulators: list[PlcEmulator]) -> None:
    emulator = running(emulators)
    emulator.mover_enabled[0] = False
    with AdsBackend(emulator.net_id, emulator.address, config=AdsConfig()) as backend:
        with pytest.raises(BackendError, match="mover was not enabled"):
            backend.write_setpoints(smooth_move_block(START, DELTA, 0.5))
            for _ in range(100):
                backend.pending()
                time.sleep(0.005)
        assert emulator.executed == []


# ------------------------------------------------------------------------------------------ the executed ST over ADS
def test_a_motion_over_ads_on_the_executed_st(emulators: list[PlcEmulator]) -> None:
    """PlcEmulator(engine="st"): the shipped Structured Text is the emulated PLC's program (slower than real
    time). A motion through AdsBackend and real ADS comes back as planned, and the stub driver saw a setpoint in
    every cycle of external setpoint generation and the stop with the last one."""
    pytest.importorskip("blark")
    # The interpreted ST is slower than real time: its PLC task steps once per ADS read of the client (no wall
    # clock; the watchdog and the heartbeat are tested on the Python twin in real time, test_ads_backend.py).
    # Each read waits for an interpreted cycle, a few ms, far more on a loaded host: the ADS timeout gets room.
    emulator = running(emulators, clock="reads", engine="st")
    with AdsBackend(emulator.net_id, emulator.address, config=st_client(emulator)) as backend:
        # before its first setpoint the PLC reports the movers' own pose as commanded (not zeros): a client plans
        # its first move, and run_plan checks a plan's start, against it
        fresh = backend.current_state()
        np.testing.assert_allclose(fresh.mover_setpoint, mover_poses(START), atol=1e-9)
        plan = smooth_move_block(START, 0.1 * DELTA, 0.1)
        backend.write_setpoints(plan)
        states: list[object] = []
        assert until(lambda: states.extend(backend.read_states()) or len(states) == len(plan), timeout=30.0)
        recorded = np.array([s.mover_setpoint for s in states])  # type: ignore[attr-defined]
        np.testing.assert_allclose(recorded, plan.position, atol=1e-12)
        assert until(lambda: ticked(emulator) == STATE_IDLE, timeout=5.0) and emulator.fault == 0
    driver = emulator._engine.harness.driver
    assert driver.brakes == []
    for m in driver.movers:
        assert len(m.starts) == 1 and m.stops == [m.setpoints[-1].controller_cycle]


def test_a_stop_over_ads_on_the_executed_st_ramps_with_setpoints(emulators: list[PlcEmulator]) -> None:
    pytest.importorskip("blark")
    emulator = running(emulators, clock="reads", engine="st")  # stepped by the client's reads, as above
    with AdsBackend(emulator.net_id, emulator.address, config=st_client(emulator)) as backend:
        plan = smooth_move_block(START, DELTA, 1.0)
        backend.write_setpoints(plan)
        assert until(lambda: backend.read_states() is not None and len(emulator.executed) > 150, timeout=30.0)
        backend.stop()
        assert until(lambda: ticked(emulator) == STATE_SAFE_STOP, timeout=10.0)
        assert emulator.fault & FAULT_STOP_REQUEST
    driver = emulator._engine.harness.driver
    assert driver.brakes == []
    m1, m2 = driver.movers
    assert m1.stops == m2.stops == [m1.setpoints[-1].controller_cycle]
    assert np.allclose(m1.setpoints[-1].velocity, 0.0) and np.allclose(m2.setpoints[-1].velocity, 0.0)
