"""The shipped Structured Text executed (magbot6d.plc.interpreter over blark's parse tree), cycle by cycle, against
stubs of the TF5430 movers that behave as Beckhoff documents them (magbot6d.backends.plc_runtime).

Each test pins one class of issue 18 on the code that goes to the machine: the driver's replies are read, a
setpoint goes out in every cycle of external setpoint generation and the stop in the cycle of the last one, the
sequence check survives the UDINT wrap, the movers' Update() follows the state machine, the PLC checks the
setpoints itself, the force pointer is checked, the IMU counts new samples only. Simulated time: no sleeping.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("blark")

from magbot6d.backends import ads_config as contract
from magbot6d.backends.plc_runtime import PLANAR_STATES, StHarness, ramp_move

U32 = 1 << 32


@pytest.fixture
def plc() -> StHarness:
    h = StHarness()
    h.cycle(3)
    return h


def motion(h: StHarness, speed: float = 200.0, cruise: int = 20, brake: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """Both movers in x at ``speed`` mm/s (20 cycles up, ``cruise`` at speed, then 20 down to rest if ``brake``)."""
    start = h.actual()
    velocity = np.zeros((2, 6))
    velocity[:, 0] = speed
    pos, vel = ramp_move(start, velocity, 20 + cruise)
    if brake:
        down = np.linspace(speed, 0.0, 21)[1:]
        vel2 = np.zeros((20, 2, 6))
        vel2[:, :, 0] = down[:, None]
        pos2 = pos[-1][None] + np.cumsum(vel2 * 1e-3, axis=0)
        pos, vel = np.concatenate([pos, pos2]), np.concatenate([vel, vel2])
    return pos, vel


def assert_every_cycle_had_a_setpoint(h: StHarness) -> None:
    """TF5430: while external setpoint generation runs, one setpoint per mover per controller cycle, and the stop
    in the cycle of the last one; a mover left without one brakes on its own (the stub records it)."""
    assert h.driver.brakes == [], h.driver.brakes
    for m in h.driver.movers:
        cycles = [s.controller_cycle for s in m.setpoints]
        assert len(cycles) == len(set(cycles)), f"mover {m.index}: two setpoints in one cycle"
        for start, stop in zip(m.starts, m.stops, strict=False):
            expected = set(range(start, stop + 1))
            got = {c for c in cycles if start <= c <= stop}
            assert got == expected, f"mover {m.index}: cycles without a setpoint {sorted(expected - got)[:5]}"


# ---------------------------------------------------------------------------------------------- class 2
def test_a_motion_ending_at_rest_stops_in_the_cycle_of_its_last_setpoint(plc: StHarness) -> None:
    pos, vel = motion(plc)
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    plc.run_until(lambda: plc.state == contract.STATE_IDLE and plc.status["nreadcount"] == len(pos), 400)
    plc.cycle(5)
    assert plc.fault == 0
    for m in plc.driver.movers:
        assert len(m.starts) == 1 and len(m.stops) == 1
        assert m.setpoints[-1].controller_cycle == m.stops[0]  # the stop rides with the last setpoint
        np.testing.assert_allclose(m.setpoints[-1].position, pos[-1][m.index - 1])
    assert_every_cycle_had_a_setpoint(plc)


def test_a_stop_request_from_rest_sends_a_hold_setpoint_with_the_stop(plc: StHarness) -> None:
    """A zero-length ramp used to stop in a cycle without a setpoint."""
    pos = np.repeat(plc.actual()[None], 200, axis=0)  # at rest, long enough to still stream when stopped
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos)
    plc.cycle(20)
    assert plc.state == contract.STATE_STREAMING
    plc.set("nCommand", contract.CMD_STOP)
    plc.cycle(3)
    assert plc.state == contract.STATE_SAFE_STOP and plc.fault & contract.FAULT_STOP_REQUEST
    assert_every_cycle_had_a_setpoint(plc)


def test_a_reset_while_streaming_brakes_both_movers_together_first(plc: StHarness) -> None:
    pos, vel = motion(plc, speed=200.0, cruise=100, brake=False)
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    plc.cycle(40)
    plc.set("nCommand", contract.CMD_RESET)
    plc.run_until(lambda: plc.state == contract.STATE_IDLE, 300)
    assert_every_cycle_had_a_setpoint(plc)
    # the ramp: one time law for both movers down to rest, its last sample with the stop
    m1, m2 = plc.driver.movers
    assert m1.stops == m2.stops
    last = [s for s in m1.setpoints if s.controller_cycle <= m1.stops[0]][-1]
    assert last.controller_cycle == m1.stops[0] and np.allclose(last.velocity, 0.0)
    v1 = np.array([s.velocity[0] for s in m1.setpoints])
    v2 = np.array([s.velocity[0] for s in m2.setpoints])
    np.testing.assert_allclose(v1, v2)
    assert plc.fault == 0 and plc.status["nreadcount"] == plc.gvl["nWriteCount"]


def test_an_underrun_ramps_down_with_setpoints_then_stops(plc: StHarness) -> None:
    pos, vel = motion(plc, speed=200.0, cruise=20, brake=False)  # ends at 200 mm/s: the ring runs dry moving
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    plc.run_until(lambda: plc.state == contract.STATE_SAFE_STOP, 400)
    assert plc.fault & contract.FAULT_UNDERRUN
    assert_every_cycle_had_a_setpoint(plc)
    m = plc.driver.movers[0]
    ramp = [s for s in m.setpoints if s.controller_cycle > m.setpoints[len(pos)].controller_cycle - 1]
    # 200 mm/s at 5000 mm/s^2: 40 cycles, ending at rest
    assert len(ramp) >= 40 and ramp[-1].velocity[0] == pytest.approx(0.0, abs=1e-9)


# ---------------------------------------------------------------------------------------------- class 1
def test_a_mover_that_is_not_enabled_is_never_started(plc: StHarness) -> None:
    plc.driver.movers[1].state = PLANAR_STATES["Disabled"]
    for mover in plc.mover_objects():
        mover.Update()
    pos, vel = motion(plc)
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    plc.cycle(10)
    assert plc.state == contract.STATE_SAFE_STOP and plc.fault & contract.FAULT_DRIVER
    assert all(m.starts == [] for m in plc.driver.movers)  # no mover alone drags the linkage
    assert all(m.setpoints == [] for m in plc.driver.movers)
    assert plc.program.program("MAIN")["fbStream"]["nDriverMover"] == 2


def test_a_rejected_start_never_enters_streaming(plc: StHarness) -> None:
    """Mover 2's driver refuses the start (another command still active): mover 1 started, mover 2 not."""
    plc.driver.movers[1].reject_start = True
    pos, vel = motion(plc)
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    states = []
    for _ in range(10):
        plc.cycle()
        states.append(plc.state)
    assert contract.STATE_STREAMING not in states
    assert plc.state == contract.STATE_SAFE_STOP and plc.fault & contract.FAULT_DRIVER
    fb = plc.program.program("MAIN")["fbStream"]
    assert fb["nDriverMover"] == 2 and fb["nDriverErrorId"] != 0
    m1, m2 = plc.driver.movers
    assert m2.rejected and not m2.starts
    assert m1.starts and m1.stops  # the accepted mover was held, then handed back in a setpoint's cycle
    assert all(np.allclose(s.velocity, 0.0) for s in m1.setpoints)  # ... and never moved
    assert plc.status["nreadcount"] == plc.gvl["nWriteCount"]  # no ring setpoint was executed
    assert_every_cycle_had_a_setpoint(plc)


def test_an_aborted_stream_is_a_driver_fault_with_a_coupled_stop(plc: StHarness) -> None:
    pos, vel = motion(plc, speed=200.0, cruise=100, brake=False)
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    plc.cycle(30)
    plc.driver.abort(2)  # the controller ends mover 2's external setpoint generation
    plc.run_until(lambda: plc.state == contract.STATE_SAFE_STOP, 200)
    assert plc.fault & contract.FAULT_DRIVER
    assert plc.program.program("MAIN")["fbStream"]["nDriverMover"] == 2
    m1 = plc.driver.movers[0]
    assert m1.setpoints[-1].controller_cycle == m1.stops[-1]  # mover 1 ramped down and stopped cleanly


def test_the_feedbacks_are_updated_every_cycle(plc: StHarness) -> None:
    fb = plc.program.program("MAIN")["fbStream"]
    before = [f.updates for f in fb["aStartFeedback"].data]
    plc.cycle(4)
    assert [f.updates for f in fb["aStartFeedback"].data] == [b + 4 for b in before]


# ---------------------------------------------------------------------------------------------- class 4
def test_commands_leave_in_the_cycle_that_gives_them(plc: StHarness) -> None:
    """MAIN calls the movers' Update() after the state machine: no setpoint reaches the driver a cycle late."""
    pos, vel = motion(plc)
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    plc.run_until(lambda: plc.state == contract.STATE_IDLE and plc.status["nreadcount"] == len(pos), 400)
    for m in plc.driver.movers:
        assert {s.controller_cycle - s.plc_cycle for s in m.setpoints} == {0}


# ---------------------------------------------------------------------------------------------- class 3
def test_the_sequence_check_survives_the_udint_wrap(plc: StHarness) -> None:
    """On x64 the intermediate nReadCount + 1 is 64-bit: compared directly it is 2^32, never nSeq = 0."""
    plc.preset_counters(U32 - 5)
    pos, vel = motion(plc, cruise=10)
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    plc.run_until(lambda: plc.state == contract.STATE_IDLE and plc.gvl["stStatus"]["nReadCount"] < 100, 400)
    assert plc.fault == 0
    assert plc.status["nreadcount"] == (U32 - 5 + len(pos)) % U32
    log = plc.gvl["aStateLog"].data
    seqs = [int(log[(U32 - 5 + k) % 1024]["nSeq"]) for k in range(len(pos))]
    assert seqs == [(U32 - 5 + k + 1) % U32 for k in range(len(pos))]


def test_the_ramp_length_is_guarded_against_non_finite_velocities(plc: StHarness) -> None:
    """LREAL_TO_UDINT of NaN is undefined in TwinCAT (the interpreter raises): the ramp planner never sees one,
    since the setpoint check refuses non-finite setpoints before they are sent."""
    pos, vel = motion(plc, cruise=200, brake=False)
    vel[30, 0, 0] = math.nan
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel)
    plc.run_until(lambda: plc.state == contract.STATE_SAFE_STOP, 300)  # raises StUndefined on the old code
    assert plc.fault & contract.FAULT_SETPOINT


# ---------------------------------------------------------------------------------------------- class 5
@pytest.mark.parametrize(
    ("what", "row", "change"),
    [
        ("NaN position", 30, lambda p, v: p.__setitem__((30, 1, 1), math.nan)),
        ("infinite acceleration", 30, None),
        ("a 10 mm step", 30, lambda p, v: p.__setitem__((slice(30, None), 0, 0), p[30:, 0, 0] + 10.0)),
        ("a start 20 mm from the actual pose", 0, lambda p, v: p.__setitem__((slice(None), 1, 1), p[:, 1, 1] + 20.0)),
        ("a speed beyond the movers' limit", 30, lambda p, v: v.__setitem__((30, 0, 0), 5000.0)),
    ],
)
def test_the_plc_refuses_a_bad_setpoint_and_stops_from_the_last_good_one(
    plc: StHarness, what: str, row: int, change: object
) -> None:
    pos, vel = motion(plc, cruise=200, brake=False)
    acc = np.zeros_like(pos)
    if change is None:
        acc[row, 0, 2] = math.inf
    else:
        change(pos, vel)  # type: ignore[operator]
    plc.set("nCommand", contract.CMD_STREAM)
    plc.write(pos, vel, acc)
    plc.run_until(lambda: plc.state == contract.STATE_SAFE_STOP, 300)
    assert plc.fault & contract.FAULT_SETPOINT, what
    assert plc.status["nlogcount"] == row  # the bad one and everything after it never executed
    for m in plc.driver.movers:
        sent = np.array([s.position + s.velocity + s.acceleration for s in m.setpoints])
        assert np.isfinite(sent).all()
        steps = np.abs(np.diff(np.array([s.position for s in m.setpoints]), axis=0))
        assert steps[:, :3].max() <= 2000.0 * 1e-3 * 1.5 + 1e-9
    assert_every_cycle_had_a_setpoint(plc)


# ---------------------------------------------------------------------------------------------- class 6
def test_a_null_force_pointer_means_no_wrench_not_a_crash(plc: StHarness) -> None:
    plc.cycle(30)  # PRG_MagBotXpu has initialised the environment (its own task)
    assert plc.status["nfeatures"] & contract.FEATURE_WRENCH
    plc.xpu.forces_valid = False
    plc.cycle(3)  # the old MAIN dereferenced the pointer (the interpreter raises StUndefined)
    assert not plc.status["nfeatures"] & contract.FEATURE_WRENCH


def test_the_xplanar_environment_is_initialised_outside_the_motion_task(plc: StHarness) -> None:
    plc.cycle(40)
    calls = [task for env in plc.environments for task in env.init_calls]
    assert calls and "main" not in calls


# ---------------------------------------------------------------------------------------------- class 7
def test_the_imu_sample_count_moves_only_with_a_new_sample(plc: StHarness) -> None:
    main = plc.program.program("MAIN")
    main["bImuOk"] = True
    main["fImuAlpha"] = 1.5
    plc.cycle(2)
    first = int(plc.gvl["stImu"]["nSamples"])
    plc.cycle(10)  # the IMU delivers nothing new (its counter stands still)
    assert int(plc.gvl["stImu"]["nSamples"]) == first
    main["nImuCounter"] = 7
    main["fImuAlpha"] = 1.6
    plc.cycle(1)
    assert int(plc.gvl["stImu"]["nSamples"]) == first + 1
    assert plc.gvl["stImu"]["aTilt"].data[0] == 1.6 and plc.gvl["stImu"]["nValid"] == 1
