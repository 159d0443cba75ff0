"""AdsBackend against a PLC emulator on pyads' AdsTestServer: real AMS/ADS over loopback, pyads' native AdsLib.

Every server binds a free port on 127.0.0.1 and is shut down by a finalizer; every emulator also stops by itself.
"""

from __future__ import annotations

import itertools
import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pyads")

from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.ads_config import (
    CMD_STOP,
    FAULT_HEARTBEAT,
    FAULT_STOP_REQUEST,
    FAULT_UNDERRUN,
    PLC_TO_SI,
    STATE_IDLE,
    STATE_SAFE_STOP,
    STOP_DECEL_DEG_S2,
    STOP_DECEL_MM_S2,
    AdsConfig,
    AdsSymbols,
)
from magbot6d.backends.base import Backend, BackendState, SetpointBlock
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses, smooth_move_block, stop_ramp
from magbot6d.errors import BackendError

START = np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])
DELTA = np.array([0.03, -0.02, 0.015, math.radians(0.5), math.radians(-0.5), math.radians(3.0)])

MakeEmulator = Callable[..., PlcEmulator]


@pytest.fixture
def make_emulator() -> Iterator[MakeEmulator]:
    started: list[PlcEmulator] = []

    def make(config: AdsConfig | None = None, clock: str = "wall", **kwargs: object) -> PlcEmulator:
        kwargs.setdefault("initial_pose", mover_poses(START))
        kwargs.setdefault("lifetime_s", 30.0)
        if clock == "reads":  # the heartbeat timeout counts the client's reads (the lost heartbeat: on the wall clock)
            kwargs.setdefault("heartbeat_timeout_s", 30.0)
        emulator = PlcEmulator(config, **kwargs).start(clock, cycles_per_read=4)  # type: ignore[arg-type]
        started.append(emulator)
        return emulator

    yield make
    for emulator in started:
        emulator.close()


@pytest.fixture
def backends() -> Iterator[list[AdsBackend]]:
    opened: list[AdsBackend] = []
    yield opened
    for backend in opened:
        backend.close()


def connect(emulator: PlcEmulator, backends: list[AdsBackend], config: AdsConfig | None = None) -> AdsBackend:
    backend = AdsBackend(emulator.net_id, emulator.address, config=config or emulator.config)
    backends.append(backend)
    return backend


def patient(config: AdsConfig) -> AdsConfig:
    """``config`` with room for a host stall in the client's watchdog: for the tests on the wall clock that are not
    about the watchdog (the emulated PLC shares this process with the client)."""
    return replace(config, watchdog_ms=1000.0)


def ticked(emulator: PlcEmulator, cycles: int = 10) -> int:
    """The PLC state after ``cycles`` more cycles run by hand (an emulator stepped by reads runs none on its own)."""
    emulator.tick(cycles)
    return emulator.state


def drain(backend: AdsBackend, count: int, timeout: float = 5.0) -> list[BackendState]:
    states: list[BackendState] = []
    deadline = time.monotonic() + timeout
    while len(states) < count and time.monotonic() < deadline:
        states += backend.read_states()
        time.sleep(0.005)
    return states


def until(condition: Callable[[], bool], timeout: float = 2.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return True
        time.sleep(0.005)
    return condition()


# ---------------------------------------------------------------------------------------------- streaming
def test_backend_satisfies_the_protocol(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    backend = connect(make_emulator(), backends)
    assert isinstance(backend, Backend)
    assert backend.cycle_period == pytest.approx(1e-3)
    state = backend.current_state()
    np.testing.assert_allclose(state.mover_pose, mover_poses(START), atol=1e-12)
    assert backend.pending() == 0
    assert backend.read_states() == []


def test_motion_streams_end_to_end_and_recorded_setpoints_equal_planned(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    # A ring of 256 setpoints and blocks of different sizes: the stream wraps round the ring several times and
    # the host queue holds what the ring cannot take yet.
    config = AdsConfig(buffer_size=256, log_size=512, max_request_bytes=16384)
    # the transport's real-time smoke test: a PLC on the wall clock; the heartbeat and the watchdog, tested below,
    # get room for a host stall here
    emulator = make_emulator(config, heartbeat_timeout_s=1.0)
    backend = connect(emulator, backends, patient(config))
    plan = smooth_move_block(START, DELTA, 1.2)
    n = len(plan)
    states: list[BackendState] = []
    cuts = [0, 1, 150, 600, 601, n]
    for a, b in itertools.pairwise(cuts):
        backend.write_setpoints(plan.slice(a, b))
        states += backend.read_states()
    states += drain(backend, n - len(states))
    assert len(states) == n
    np.testing.assert_array_equal([s.time for s in states], plan.time)
    recorded = np.array([s.mover_setpoint for s in states])
    np.testing.assert_allclose(recorded, plan.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(np.array([s.mover_pose for s in states]), plan.position, rtol=0, atol=1e-12)
    # What the PLC handed to the driver, in its own units: position, velocity and acceleration feed-forward.
    executed = emulator.executed
    assert len(executed) == n
    assert [int(r["seq"]) for r in executed] == list(range(1, n + 1))
    for field, planned in (("pos", plan.position), ("vel", plan.velocity), ("acc", plan.acceleration)):
        got = np.array([r[field] for r in executed]) * PLC_TO_SI
        np.testing.assert_allclose(got, planned, rtol=1e-12, atol=1e-12)
    wrench = states[0].mover_wrench
    assert wrench is not None and wrench.shape == (2, 6) and wrench[0, 2] > 0
    # it ended at rest, so the PLC went back to IDLE without a fault
    assert until(lambda: emulator.state == STATE_IDLE)
    assert emulator.fault == 0 and backend.pending() == 0


def test_motion_run_loop_drives_the_ads_backend(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    run_module = pytest.importorskip("magbot6d.motion.run")
    trajectory_module = pytest.importorskip("magbot6d.motion.trajectory")
    emulator = make_emulator(clock="reads")
    backend = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA, 0.5)
    platform = plan.platform
    assert platform is not None
    duration = 0.5
    w = math.pi / duration

    def law(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = 0.5 - 0.5 * np.cos(w * t)
        ds = 0.5 * w * np.sin(w * t)
        dds = 0.5 * w * w * np.cos(w * t)
        return START + s[:, None] * DELTA, ds[:, None] * DELTA, dds[:, None] * DELTA

    trajectory = trajectory_module.PlatformTrajectory.from_function(law, duration, 1e-3, "ads-move")
    record = run_module.run(trajectory, backend, lookahead=300)
    expected = trajectory.to_setpoints()
    got = np.array([r["pos"] for r in emulator.executed]) * PLC_TO_SI
    np.testing.assert_allclose(got, expected.position, rtol=0, atol=1e-12)
    assert len(record.time) == len(trajectory)


def test_stream_across_the_udint_wrap(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    config = AdsConfig(buffer_size=64, log_size=128)
    emulator = make_emulator(config, clock="reads")
    emulator.preset_counters(2**32 - 100)
    backend = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA * 0.2, 0.3)
    backend.write_setpoints(plan)
    states = drain(backend, len(plan))
    np.testing.assert_allclose(np.array([s.mover_setpoint for s in states]), plan.position, rtol=0, atol=1e-12)
    assert emulator.read_u32("write_count") == (2**32 - 100 + len(plan)) % 2**32
    assert emulator.fault == 0


def test_stream_across_the_udint_wrap_with_the_default_ring(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    # 2^32 is not a multiple of 1000 but is of 1024: with a power-of-two ring the slots stay contiguous at the wrap
    emulator = make_emulator(clock="reads")
    emulator.preset_counters(2**32 - 300)
    backend = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA * 0.2, 0.6)
    backend.write_setpoints(plan)
    states = drain(backend, len(plan))
    assert len(states) == len(plan)
    np.testing.assert_allclose(np.array([s.mover_setpoint for s in states]), plan.position, rtol=0, atol=1e-12)
    assert emulator.fault == 0


def test_fill_level_counts_down(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    backend = connect(make_emulator(heartbeat_timeout_s=1.0), backends, patient(AdsConfig()))
    plan = smooth_move_block(START, DELTA * 0.5, 0.4)
    backend.write_setpoints(plan)
    first = backend.pending()
    assert 0 < first <= len(plan)
    time.sleep(0.1)
    later = backend.pending()
    assert later < first
    drain(backend, len(plan))
    assert backend.pending() == 0


def test_buffer_status_and_heartbeat(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    config = AdsConfig(buffer_size=128)
    emulator = make_emulator(config)
    backend = connect(emulator, backends)
    idle = backend.buffer_status()
    assert (idle.plc_state, idle.plc_fill, idle.host_queued, idle.faults) == ("IDLE", 0, 0, "no fault")
    plan = smooth_move_block(START, DELTA * 0.5, 0.5)
    backend.write_setpoints(plan)
    assert until(lambda: backend.buffer_status().plc_state == "STREAMING")
    busy = backend.buffer_status()
    assert busy.plc_fill + busy.plc_free == 128 and busy.host_queued > 0
    assert busy.plc_fill + busy.host_queued + busy.executed == len(plan)
    beats = set()
    got = 0
    for _ in range(20):
        got += len(backend.read_states())
        beats.add(emulator.read_u32("heartbeat"))
        time.sleep(0.025)
    assert len(beats) >= 10  # written at most every 20 ms while the caller polls
    drain(backend, len(plan) - got)
    assert backend.buffer_status().executed == len(plan)


# ---------------------------------------------------------------------------------------------- safety
def test_watchdog_trips_when_the_plc_stops_cycling(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    config = AdsConfig(watchdog_ms=100.0)
    emulator = make_emulator(config)
    backend = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA, 2.0)
    backend.write_setpoints(plan.slice(0, 800))
    drain(backend, 50)
    emulator.freeze()
    t0 = time.monotonic()
    with pytest.raises(BackendError, match="watchdog"):
        for _ in range(1000):
            backend.read_states()
            time.sleep(0.005)
    assert time.monotonic() - t0 < 0.5
    # the safe stop was requested, and nothing else is written after the error
    assert emulator.read_u32("command") == CMD_STOP
    t_error = time.monotonic()
    with pytest.raises(BackendError, match="writes nothing more"):
        backend.write_setpoints(plan.slice(800, 900))
    with pytest.raises(BackendError):
        backend.read_states()
    assert emulator.writes_to("setpoints", t_error) == 0
    assert emulator.writes_to("write_count", t_error) == 0
    emulator.resume()
    assert until(lambda: emulator.state == STATE_SAFE_STOP)
    assert emulator.fault & FAULT_STOP_REQUEST


def test_connection_loss_is_detected_and_reported(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    config = AdsConfig(timeout_ms=150)
    emulator = make_emulator(config)
    backend = connect(emulator, backends)
    backend.write_setpoints(smooth_move_block(START, DELTA, 1.0).slice(0, 300))
    emulator.mute()
    t0 = time.monotonic()
    with pytest.raises(BackendError, match="lost the ADS connection"):
        for _ in range(100):
            backend.read_states()
    assert time.monotonic() - t0 < 1.0
    assert backend.faulted is not None
    # the PLC, no longer hearing the heartbeat, stops on its own
    assert until(lambda: emulator.state == STATE_SAFE_STOP)
    assert emulator.fault & FAULT_HEARTBEAT


def test_server_gone_is_reported(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    emulator = make_emulator(AdsConfig(timeout_ms=150))
    backend = connect(emulator, backends)
    emulator.close()
    with pytest.raises(BackendError, match="ADS"):
        for _ in range(20):
            backend.current_state()
            time.sleep(0.01)


def test_underrun_is_reported(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    emulator = make_emulator()
    backend = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA, 1.0)
    backend.write_setpoints(plan.slice(0, 60))  # stops mid-move: the last setpoint is not at rest
    time.sleep(0.15)
    with pytest.raises(BackendError, match="underrun"):
        backend.read_states()
    assert emulator.fault & FAULT_UNDERRUN
    assert backend.underruns == 1
    assert len(backend.fault_states) == 60


def test_lost_heartbeat_stops_the_plc(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    emulator = make_emulator(heartbeat_timeout_s=0.1)
    backend = connect(emulator, backends)
    backend.write_setpoints(smooth_move_block(START, DELTA, 1.0).slice(0, 900))
    time.sleep(0.3)  # Python "hangs": no call, so no heartbeat
    assert until(lambda: emulator.state == STATE_SAFE_STOP)
    assert emulator.fault & FAULT_HEARTBEAT
    with pytest.raises(BackendError, match="heartbeat"):
        backend.read_states()


def test_a_host_stall_slows_the_emulated_clock_instead_of_faulting(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    """A PLC task never stalls; the emulator's thread does (the GIL, a loaded machine). Held off for 0.4 s (twice
    the heartbeat timeout) it must not run the missed cycles back to back, which would fire the watchdog although
    the client was never late."""
    emulator = make_emulator(heartbeat_timeout_s=0.2)
    # the client's own watchdog (no progress for watchdog_ms) would rightly fire on a PLC held for 0.4 s: this
    # test is about the PLC's side, so the client waits longer
    backend = connect(emulator, backends, replace(emulator.config, watchdog_ms=5000.0))
    backend.write_setpoints(smooth_move_block(START, DELTA, 1.0).slice(0, 450))
    with emulator.memory.lock:  # the PLC task cannot cycle while this thread holds its memory
        time.sleep(0.4)
    backend.read_states()  # the heartbeat follows at once, as from any client call
    time.sleep(0.05)
    assert emulator.fault == 0 and emulator.stalled_cycles > 300


def test_a_step_beyond_the_mover_limits_is_refused_before_sending(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    emulator = make_emulator()
    backend = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA * 0.3, 0.3)
    position = plan.position.copy()
    position[100:, 0, 0] += 0.005  # 5 mm in one 1 ms cycle = 5 m/s
    jumpy = SetpointBlock(plan.time, position, plan.velocity, plan.acceleration)
    t0 = time.monotonic()
    with pytest.raises(BackendError, match=r"setpoint 100 .*mover1 setpoint position step"):
        backend.write_setpoints(jumpy)
    assert emulator.writes_to("setpoints", t0) == 0
    # a refused block is not a fault: a good one still streams
    backend.write_setpoints(plan)
    assert len(drain(backend, len(plan))) == len(plan)


def test_chunks_of_a_prepared_motion_are_compared_and_any_other_is_checked(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    """prepare() runs the guard on the whole motion; its next chunks are only compared with what was checked, and a
    chunk that differs from it (here: a 5 mm jump slipped in) gets the full check and is refused."""
    backend = connect(make_emulator(), backends)
    plan = backend.prepare(smooth_move_block(START, DELTA * 0.3, 0.3))
    backend.write_setpoints(plan.slice(0, 100))
    backend.write_setpoints(plan.slice(100, 150))  # the checked rows: accepted
    position = np.array(plan.position)
    position[150:, 0, 0] += 0.005
    tampered = SetpointBlock(plan.time, position, plan.velocity, plan.acceleration)
    with pytest.raises(BackendError, match=r"setpoint 0 .*position step"):
        backend.write_setpoints(tampered.slice(150, 200))
    backend.stop()
    with pytest.raises(BackendError, match="refused, nothing was sent"):  # prepare refuses a motion beyond limits
        fast = SetpointBlock(plan.time, plan.position, plan.velocity * 100.0, plan.acceleration)
        backend.prepare(fast)


def test_a_jump_between_blocks_is_refused(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    backend = connect(make_emulator(), backends)
    plan = smooth_move_block(START, DELTA, 1.0)
    backend.write_setpoints(plan.slice(0, 300))
    with pytest.raises(BackendError, match="setpoint 0"):
        backend.write_setpoints(plan.slice(400, 500))  # skips 100 setpoints
    backend.stop()


def test_first_setpoint_must_be_near_the_actual_pose(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    backend = connect(make_emulator(), backends)
    elsewhere = START + np.array([0.01, 0, 0, 0, 0, 0])
    with pytest.raises(BackendError, match="actual pose"):
        backend.write_setpoints(smooth_move_block(elsewhere, DELTA, 0.5))


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda p, v, a: v.__setitem__((slice(None), 0, 0), 3.0), "mover1 velocity 3000.0 mm/s exceeds"),
        (lambda p, v, a: a.__setitem__((slice(None), 1, 5), 1e3), "yaw acceleration"),
        (lambda p, v, a: p.__setitem__((slice(None), 0, 2), 0.02), "flight range"),
        (lambda p, v, a: p.__setitem__((slice(None), 1, 3), 0.2), "tilt"),
    ],
)
def test_limits_are_checked(
    make_emulator: MakeEmulator, backends: list[AdsBackend], edit: Callable[..., None], match: str
) -> None:
    backend = connect(make_emulator(), backends)
    dwell = smooth_move_block(START, np.zeros(6), 0.05)
    p, v, a = dwell.position.copy(), dwell.velocity.copy(), dwell.acceleration.copy()
    edit(p, v, a)
    with pytest.raises(BackendError, match=match):
        backend.write_setpoints(SetpointBlock(dwell.time, p, v, a))


def test_an_impossible_mover_pair_is_refused(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    backend = connect(
        make_emulator(initial_pose=np.array([[0.45, 0.36, 0.001, 0, 0, 0], [0.55, 0.36, 0.001, 0, 0, 0]])), backends
    )
    n = 10
    pos = np.repeat(np.array([[[0.45, 0.36, 0.001, 0, 0, 0], [0.55, 0.36, 0.001, 0, 0, 0]]]), n, axis=0)
    with pytest.raises(BackendError, match="mover distance"):
        backend.write_setpoints(SetpointBlock(np.arange(n) * 1e-3, pos, np.zeros_like(pos), np.zeros_like(pos)))


def test_stop_ramp_brakes_both_movers_together() -> None:
    p0 = np.array([[330.0, 360.0, 1.0, 0.0, 0.0, 10.0], [630.0, 360.0, 1.0, 0.0, 0.0, -4.0]])
    v0 = np.array([[600.0, -100.0, 0.0, 0.0, 0.0, 30.0], [200.0, 50.0, 0.0, 0.0, 0.0, 30.0]])
    dt = 1e-3
    pos, vel, acc = stop_ramp(p0, v0, dt)
    n = len(pos)
    ramp_time = np.linalg.norm(v0[0, :2]) / STOP_DECEL_MM_S2  # mover 1 is the fastest here
    assert n == int(np.ceil(ramp_time / dt - 1e-9))
    np.testing.assert_allclose(vel[-1], 0.0, atol=1e-12)
    # one shared time law: every axis of both movers is at the same fraction of its initial speed
    fraction = vel[:, 0, 0] / v0[0, 0]
    np.testing.assert_allclose(vel, fraction[:, None, None] * v0, atol=1e-9)
    # no axis brakes harder than the limits
    decel = np.abs(np.diff(np.concatenate([v0[None], vel]), axis=0)) / dt
    assert np.linalg.norm(decel[:, :, :2], axis=2).max() <= STOP_DECEL_MM_S2 * (1 + 1e-9)
    assert decel[:, :, 3:].max() <= STOP_DECEL_DEG_S2 * (1 + 1e-9)
    # positions continue the last setpoint smoothly and stop after v0 T / 2
    np.testing.assert_allclose(pos[0], p0 + v0 * dt * (1 - dt / (2 * ramp_time)), atol=1e-9)
    np.testing.assert_allclose(pos[-1], p0 + v0 * ramp_time / 2, atol=1e-9)
    assert np.all(acc[:-1] == acc[0]) and np.all(acc[-1] == 0)
    # from rest the ramp is one hold sample, so the stop still comes in the cycle of a setpoint (TF5430)
    hold = stop_ramp(p0, np.zeros((2, 6)), dt)
    assert [len(a) for a in hold] == [1, 1, 1]
    np.testing.assert_array_equal(hold[0][0], p0) and np.testing.assert_array_equal(hold[1][0], 0.0)


def test_a_safe_stop_at_speed_ramps_both_movers_to_rest(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    emulator = make_emulator(clock="reads")
    backend = connect(emulator, backends)
    # 190 mm in x: mover 2's footprint stays on the tiles (at 200 mm its corner crossed the far edge, which the
    # guard checked only for the centre before the one guard)
    delta = np.array([0.19, 0.05, 0.0, 0.0, 0.0, math.radians(3.0)])
    plan = smooth_move_block(START, delta, 0.5)  # peak about 0.6 m/s
    backend.write_setpoints(plan)
    drain(backend, 250)
    backend.stop()
    assert until(lambda: ticked(emulator) == STATE_SAFE_STOP)
    ramp = emulator.stop_ramps[-1]
    assert len(ramp) > 50  # about 0.1 s of braking, not a step
    last = emulator.executed[-1]
    pos = np.array([r[0] for r in ramp])
    vel = np.array([r[1] for r in ramp])
    first_step = np.linalg.norm(pos[0, :, :2] - last["pos"][:, :2], axis=1)
    assert first_step.max() <= np.linalg.norm(last["vel"][:, :2], axis=1).max() * 1e-3 * 1.01
    np.testing.assert_allclose(vel[-1], 0.0, atol=1e-9)
    distance = np.linalg.norm(pos[:, 1, :2] - pos[:, 0, :2], axis=1)
    start_distance = np.linalg.norm(last["pos"][1, :2] - last["pos"][0, :2])
    assert np.abs(distance - start_distance).max() < 0.5  # mm: the linkage is not pulled apart
    assert emulator.fault & FAULT_STOP_REQUEST


def test_exception_in_with_block_requests_safe_stop(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator()
    plan = smooth_move_block(START, DELTA, 1.0)
    with pytest.raises(KeyboardInterrupt), AdsBackend(emulator.net_id, emulator.address) as backend:
        backend.write_setpoints(plan)
        drain(backend, 20)
        raise KeyboardInterrupt
    assert emulator.read_u32("command") == CMD_STOP
    assert until(lambda: emulator.state == STATE_SAFE_STOP)
    assert emulator.fault & FAULT_STOP_REQUEST
    assert len(emulator.executed) < len(plan)


def test_ctrl_c_during_streaming_requests_safe_stop(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    emulator = make_emulator()
    backend = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA, 1.0)
    backend.write_setpoints(plan)
    # Ctrl-C is Python's KeyboardInterrupt: make sure of that here, whatever an earlier test in this worker process
    # left as the SIGINT handler. The test failed once in a full run with "did not raise"; the cause was not found
    # (a probe of the handler after every test of a later full run saw it never change), so this is a precaution.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    timer = threading.Timer(0.1, os.kill, (os.getpid(), signal.SIGINT))
    timer.start()
    try:
        with pytest.raises(KeyboardInterrupt):
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                backend.read_states()
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)
    assert emulator.read_u32("command") == CMD_STOP
    assert until(lambda: emulator.state == STATE_SAFE_STOP)
    assert len(emulator.executed) < len(plan)


def test_stop_then_stream_again(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    emulator = make_emulator(clock="reads")
    backend = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA, 1.0)
    backend.write_setpoints(plan)
    drain(backend, 100)
    backend.stop()
    assert until(lambda: ticked(emulator) == STATE_SAFE_STOP)
    assert backend.pending() == 0
    here = backend.current_state()
    # a real stop would brake; the emulator holds the last pose. Start a new motion from there.
    platform = plan.platform
    assert platform is not None
    k = int(np.argmin(np.abs(np.array(plan.position[:, 0, 0]) - here.mover_pose[0, 0])))
    restart = smooth_move_block(platform[k], -0.2 * DELTA, 0.3)
    backend.write_setpoints(restart)
    states = drain(backend, len(restart))
    assert len(states) == len(restart)
    assert until(lambda: ticked(emulator) == STATE_IDLE)


def test_state_log_overflow_is_reported(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    config = AdsConfig(buffer_size=256, log_size=64)
    emulator = make_emulator(config)
    backend = connect(emulator, backends)
    backend.write_setpoints(smooth_move_block(START, DELTA * 0.2, 0.25))
    time.sleep(0.12)
    with pytest.raises(BackendError, match="overflowed"):
        backend.read_states()


# ---------------------------------------------------------------------------------------------- symbol map
def test_wrong_symbol_name_names_the_symbol_and_the_toml_key(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator()
    config = AdsConfig(symbols=AdsSymbols(status="GVL_MagBot.stStatuss"))
    with pytest.raises(BackendError, match=r"'GVL_MagBot.stStatuss' not found.*\[ads.symbols\] status"):
        AdsBackend(emulator.net_id, emulator.address, config=config)


def test_symbol_names_are_case_insensitive_as_in_twincat(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    emulator = make_emulator()
    config = AdsConfig(symbols=AdsSymbols(status="gvl_magbot.ststatus"))
    connect(emulator, backends, config)


def test_buffer_size_mismatch_is_explained(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator()
    with pytest.raises(BackendError, match=r"buffer_size"):
        AdsBackend(emulator.net_id, emulator.address, config=AdsConfig(buffer_size=512))


def test_wrong_type_is_explained(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator(symbol_overrides={"command": (4, "DINT")})
    with pytest.raises(BackendError, match=r"nCommand.*type 'DINT'"):
        AdsBackend(emulator.net_id, emulator.address)


def test_program_version_mismatch_is_explained(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator(version=99)
    with pytest.raises(BackendError, match="contract version 99"):
        AdsBackend(emulator.net_id, emulator.address)


def test_plc_that_does_not_cycle_is_refused_at_open(make_emulator: MakeEmulator) -> None:
    emulator = make_emulator()
    emulator.freeze()
    with pytest.raises(BackendError, match="did not acknowledge the reset"):
        AdsBackend(emulator.net_id, emulator.address, config=AdsConfig(ready_timeout_ms=100.0))


def test_a_plc_streaming_for_another_client_is_not_reset(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    emulator = make_emulator()
    first = connect(emulator, backends)
    plan = smooth_move_block(START, DELTA, 1.0)
    first.write_setpoints(plan)
    assert until(lambda: emulator.state == 1)
    with pytest.raises(BackendError, match="another client"):
        AdsBackend(emulator.net_id, emulator.address, config=AdsConfig(ready_timeout_ms=50.0))
    assert len(drain(first, 100)) >= 100  # the first client's motion goes on


def test_nothing_listening_gives_up_fast() -> None:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    with pytest.raises(BackendError, match="no answer"):
        AdsBackend("127.9.9.9.1.1", f"127.0.0.1:{port}")
    assert time.monotonic() - t0 < 2.0


# ---------------------------------------------------------------------------------------------- plant model, IMU
class _LaggingModel:
    """Movers that lag their setpoints by a fixed offset and carry a load that grows with time; an IMU."""

    def __init__(self) -> None:
        self.offset = np.zeros((2, 6))
        self.offset[:, 0] = 0.0002
        self.calls = 0
        self.tilt = np.array([math.radians(1.5), math.radians(-0.75)])

    def execute(
        self, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, period: float
    ) -> tuple[np.ndarray, np.ndarray | None]:
        self.calls += 1
        wrench = np.zeros((2, 6))
        wrench[:, 2] = 20.0
        wrench[0, 3] = 0.01 * self.calls
        return position + self.offset, wrench

    def imu(self) -> np.ndarray | None:
        return self.tilt


def test_the_plant_model_drives_actual_poses_and_wrenches(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    model = _LaggingModel()
    emulator = make_emulator(model=model)
    time.sleep(0.05)  # the model runs every cycle, also while the movers hold
    assert model.calls > 10
    backend = connect(emulator, backends)
    state = backend.current_state()
    assert np.allclose(state.mover_pose - state.mover_setpoint, model.offset, atol=1e-9)
    assert state.mover_wrench is not None and np.allclose(state.mover_wrench[:, 2], 20.0)


def test_imu_reading_comes_from_the_optional_symbol(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    model = _LaggingModel()
    emulator = make_emulator(model=model, imu=True)
    backend = connect(emulator, backends)
    first = backend.read_imu()
    assert np.allclose(first.tilt, model.tilt, atol=1e-12)
    time.sleep(0.02)
    assert backend.read_imu().samples > first.samples  # a fresh sample every cycle


def test_a_plc_without_imu_says_how_to_add_one(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    from magbot6d.errors import ConfigError

    backend = connect(make_emulator(), backends)  # opening does not need the optional symbol
    with pytest.raises(ConfigError, match=r"no IMU symbol 'GVL_MagBot.stImu'.*--imu prompt"):
        backend.read_imu()
    backend.current_state()  # the backend is still usable


def test_an_imu_without_samples_is_reported_invalid(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    from magbot6d.backends.plc_emulator import EchoModel

    backend = connect(make_emulator(model=EchoModel(), imu=True), backends)  # EchoModel has no IMU
    with pytest.raises(BackendError, match="reports itself invalid"):
        backend.read_imu()


# ---------------------------------------------------------------------------------------------- feed-forward
def test_wrench_feedforward_goes_out_in_the_acceleration_setpoints(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    """[ads] wrench_feedforward: positions and velocities go out as planned, the accelerations carry the MagBot's
    dynamic load (what encode_in_acceleration computes from the plant's model); the step check sees the plan."""
    from dataclasses import replace

    from magbot6d.mechanism.load import MagBotLoad
    from magbot6d.motion.feedforward import encode_in_acceleration
    from magbot6d.motion.run import run
    from magbot6d.motion.trajectory import PlatformTrajectory

    kffa = (1.26, 1.26, 1.26, 0.0025, 0.0025, 0.0051)
    config = replace(AdsConfig(), wrench_feedforward=True, drive_kffa=kffa)
    emulator = make_emulator(config, clock="reads")
    backend = connect(emulator, backends, config)
    duration = 0.4
    w = math.pi / duration
    delta = np.array([0.0, 0.04, 0.0, 0.0, 0.0, 0.0])

    def law(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s = 0.5 - 0.5 * np.cos(w * t)
        return (
            START + s[:, None] * delta,
            (0.5 * w * np.sin(w * t))[:, None] * delta,
            (0.5 * w * w * np.cos(w * t))[:, None] * delta,
        )

    trajectory = PlatformTrajectory.from_function(law, duration, 1e-3, "ff-move")
    run(trajectory, backend, lookahead=300)
    planned = trajectory.to_setpoints()
    expected = encode_in_acceleration(planned, MagBotLoad(), kffa)
    executed = emulator.executed[-len(trajectory) :]
    got_pos = np.array([r["pos"] for r in executed]) * PLC_TO_SI
    got_acc = np.array([r["acc"] for r in executed]) * PLC_TO_SI
    np.testing.assert_allclose(got_pos, planned.position, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got_acc, expected.acceleration, rtol=1e-9, atol=1e-9)
    assert np.abs(got_acc[:, :, 3]).max() > 1.0  # the roll moment reached the tilt axes
    assert np.abs(got_acc - planned.acceleration).max() > 1.0


def test_prepare_encodes_only_the_rows_with_the_magbot_and_bounds_the_wrench(
    make_emulator: MakeEmulator, backends: list[AdsBackend]
) -> None:
    """prepare() fills the wrench once per motion, zero on detached rows (movers alone, docking); a wrench beyond
    what the controllers can apply is refused before anything is sent; a given wrench is sent, not recomputed."""
    pytest.importorskip("mujoco")
    from dataclasses import replace

    from magbot6d.experiments.docking import start_pose
    from magbot6d.motion.docking import DEFAULT_STATION, drop_off, plan_setpoints
    from magbot6d.motion.feedforward import wrench_as_acceleration

    kffa = (1.26, 1.26, 1.26, 0.0025, 0.0025, 0.0051)
    config = replace(AdsConfig(), wrench_feedforward=True, drive_kffa=kffa)
    emulator = make_emulator(config, clock="reads")
    backend = connect(emulator, backends, config)
    plan = plan_setpoints(drop_off(start_pose(DEFAULT_STATION), DEFAULT_STATION))
    prepared = backend.prepare(plan)
    assert prepared.wrench_feedforward is not None and plan.coupled is not None
    assert np.abs(prepared.wrench_feedforward[~plan.coupled]).max() == 0.0
    assert np.abs(prepared.wrench_feedforward[plan.coupled]).max() > 0.01
    assert backend.prepare(prepared) is prepared  # a block with a wrench is left as it is
    block = smooth_move_block(START, DELTA, 0.2)
    huge = np.zeros((len(block), 2, 6))
    huge[:, 0, 3] = 1e3  # 1 kNm on mover 1's alpha axis
    with pytest.raises(BackendError, match="beyond the controller's"):
        backend.write_setpoints(replace(block, wrench_feedforward=huge))
    assert emulator.executed == []
    given = np.zeros((len(block), 2, 6))
    given[:, 1, 1] = 0.5  # 0.5 N on mover 2's y, in its setpoint frame
    backend.write_setpoints(replace(block, wrench_feedforward=given))
    drain(backend, len(block))
    got_acc = np.array([r["acc"] for r in emulator.executed]) * PLC_TO_SI
    np.testing.assert_allclose(got_acc, wrench_as_acceleration(block, given, kffa), rtol=0, atol=1e-9)


def test_a_block_with_a_wrench_is_refused(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    from dataclasses import replace

    emulator = make_emulator()
    backend = connect(emulator, backends)
    block = smooth_move_block(START, DELTA, 0.05)
    with pytest.raises(BackendError, match="takes no wrench"):
        backend.write_setpoints(replace(block, wrench_feedforward=np.zeros((len(block), 2, 6))))
    assert emulator.executed == []


def test_a_failing_plant_model_is_a_driver_fault(make_emulator: MakeEmulator, backends: list[AdsBackend]) -> None:
    """A plant model that fails mid-motion (a simulated mover torn off its setpoint) stops the emulated PLC as a
    driver error does: safe stop, fault 'driver', and the backend raises."""

    class Breaks(_LaggingModel):
        def __init__(self) -> None:
            super().__init__()
            self.offset[:] = 0.0
            self.armed = False

        def execute(self, position: np.ndarray, velocity: np.ndarray, acceleration: np.ndarray, period: float):  # type: ignore[no-untyped-def]
            if self.armed and np.abs(velocity).max() > 0.0:
                raise RuntimeError("mover 1 is 50 mm from its setpoint")
            return super().execute(position, velocity, acceleration, period)

    model = Breaks()
    emulator = make_emulator(model=model, clock="reads")
    backend = connect(emulator, backends)
    model.armed = True
    with pytest.raises(BackendError, match="XPlanar driver reported an error"):
        backend.write_setpoints(smooth_move_block(START, DELTA, 0.3))
        drain(backend, 300, timeout=3.0)
        backend.current_state()
    assert emulator.model_error is not None and "50 mm" in emulator.model_error
    assert emulator.state == STATE_SAFE_STOP
