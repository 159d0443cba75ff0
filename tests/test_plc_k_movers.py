"""The PLC contract with K movers per ring row (issue 13): the ST configured for K = 4 and its Python twin agree,
every PLC-side check covers every mover, and the ADS backend streams a 4-mover cell through the emulator."""

from __future__ import annotations

import numpy as np
import pytest

from magbot6d.backends.ads_config import (
    CMD_STOP,
    CMD_STREAM,
    FAULT_DRIVER,
    FAULT_SETPOINT,
    FAULT_STOP_REQUEST,
    STATE_SAFE_STOP,
    STATE_STREAMING,
    AdsConfig,
    plc_layout,
)
from magbot6d.backends.plc_emulator import PlcEmulator
from magbot6d.backends.plc_runtime import ramp_move

K = 4
CONFIG = AdsConfig(movers=K)
START = np.array(  # mm, deg: a MagBot's pair (movers 1, 2) and two free movers (3, 4)
    [
        [160.0, 360.0, 1.0, 0.0, 0.0, 0.0],
        [560.0, 360.0, 1.0, 0.0, 0.0, 0.0],
        [840.0, 120.0, 1.0, 0.0, 0.0, 0.0],
        [840.0, 600.0, 1.0, 0.0, 0.0, 0.0],
    ]
)


def offline() -> PlcEmulator:
    emulator = PlcEmulator(CONFIG, initial_pose=START * 1e-3 * np.array([1, 1, 1, 0, 0, 0]))
    emulator.server.server.close()
    return emulator


def queue(emulator: PlcEmulator, pos: np.ndarray, vel: np.ndarray) -> None:
    """Python's write of K-mover rows into the emulated memory: the slots, then nWriteCount."""
    layout = emulator.config.layout
    n, count = emulator.config.buffer_size, emulator.read_u32("write_count")
    records = np.zeros(len(pos), layout.setpoint)
    records["time"] = np.arange(len(pos)) * 1e-3
    records["pos"], records["vel"] = pos, vel
    records["seq"] = np.arange(count + 1, count + 1 + len(pos)).astype("<u4")
    records["flags"] = np.all(np.abs(vel) <= 0.01, axis=(1, 2)).astype("<u4")
    base, size = emulator._sym["setpoints"].offset, layout.setpoint_size
    for k, record in enumerate(records):
        slot = (count + k) % n
        emulator.memory.image[base + slot * size : base + (slot + 1) * size] = record.tobytes()
    emulator._write_u32("write_count", count + len(pos))


def cycles(emulator: PlcEmulator, count: int) -> list[int]:
    out = []
    for _ in range(count):
        with emulator.memory.lock:
            emulator._cycle()
            emulator._write_status()
        out.append(emulator.state)
    return out


def motion(cruise: int) -> tuple[np.ndarray, np.ndarray]:
    """All four movers move at once, each its own way: the pair along x, mover 3 along y, mover 4 diagonally
    (at most 150 mm/s: a stop ramp of 30 cycles)."""
    velocity = np.zeros((K, 6))
    velocity[0:2, 0] = 150.0
    velocity[2, 1] = 100.0
    velocity[3, :2] = (-75.0, -75.0)
    return ramp_move(START, velocity, 20 + cruise)


def test_the_k_mover_layout_is_the_configured_st_declarations() -> None:
    pytest.importorskip("blark")
    from magbot6d.backends.plc_runtime import StHarness
    from magbot6d.plc.st_types import type_size

    program = StHarness(initial=START, movers=K).program
    layout = plc_layout(K)
    assert int(program.gvl("GVL_MagBot")["nMovers"]) == K == int(program.gvl("GVL_MagBot")["cMovers"])
    for struct, dtype in (("st_magbotsetpoint", layout.setpoint), ("st_magbotstate", layout.state)):
        assert type_size(program.types[struct]) == dtype.itemsize  # 8 + 3 x (K x 6 x 8) + 8 bytes
    assert type_size(program.types["st_magbotstatus"]) == layout.status_size
    assert layout.setpoint_size == 8 + 3 * K * 48 + 8
    sizes = {key: size for key, (_, size, _) in CONFIG.expected_symbols().items()}
    assert sizes["setpoints"] == CONFIG.buffer_size * layout.setpoint_size
    assert sizes["movers"] == 4


@pytest.mark.parametrize(
    "scenario",
    [
        pytest.param("to rest", marks=pytest.mark.slow),
        pytest.param("stop request", marks=pytest.mark.slow),
        "bad setpoint on mover 4",  # the stream, the PLC's check on a free mover and the shared stop ramp
    ],
)
def test_the_twin_and_the_executed_st_drive_four_movers_alike(scenario: str) -> None:
    """The same 4-mover rows through the Python twin and the shipped ST configured for K = 4: the same states and
    faults, every mover sent every executed row (then the shared stop ramp), no cycle without a setpoint."""
    pytest.importorskip("blark")
    from magbot6d.backends.plc_runtime import StHarness

    emulator = offline()
    st = StHarness(initial=np.asarray(emulator.status["act"], float), movers=K)
    assert len(st.driver.movers) == K
    cycles(emulator, 3)
    st.cycle(3)
    pos, vel = motion(30)
    if scenario == "to rest":
        pos, vel = np.concatenate([pos, pos[-1:]]), np.concatenate([vel, np.zeros((1, K, 6))])
    if scenario == "bad setpoint on mover 4":
        pos[24:, 3, 1] += 8.0  # one axis of one free mover steps 8 mm: M_SetpointOk refuses it
    emulator._write_u32("command", CMD_STREAM)
    st.set("nCommand", CMD_STREAM)
    queue(emulator, pos, vel)
    st.write(pos, vel)
    trace_emu, trace_st = [], []
    for k in range(62):
        if k == 30 and scenario == "stop request":
            emulator._write_u32("command", CMD_STOP)
            st.set("nCommand", CMD_STOP)
        trace_emu += cycles(emulator, 1)
        st.cycle()
        trace_st.append(st.state)
    assert trace_emu == trace_st
    assert STATE_STREAMING in trace_st
    assert emulator.fault == st.fault
    expected_fault = {"to rest": 0, "stop request": FAULT_STOP_REQUEST, "bad setpoint on mover 4": FAULT_SETPOINT}
    assert st.fault == expected_fault[scenario]
    assert emulator.brakes == [] and st.driver.brakes == []  # never a cycle without a setpoint, for any mover
    executed = np.array([r["pos"] for r in emulator.executed])
    assert executed.shape[1:] == (K, 6)
    if scenario == "bad setpoint on mover 4":
        assert len(executed) == 24 and st.state == STATE_SAFE_STOP
    ramp = np.array([r[0] for ramp in emulator.stop_ramps for r in ramp]).reshape(-1, K, 6)
    counts = {len(m.setpoints) for m in st.driver.movers}
    assert len(counts) == 1  # every mover got a setpoint in the same cycles
    for j, mover in enumerate(st.driver.movers):
        sent = np.array([s.position for s in mover.setpoints])
        holds = len(sent) - len(executed) - len(ramp)
        assert holds == 2
        np.testing.assert_allclose(sent[holds : holds + len(executed)], executed[:, j], atol=1e-9)
        np.testing.assert_allclose(sent[holds + len(executed) :], ramp[:, j], atol=1e-9)
    if len(ramp) > 1:  # the coupled stop: one ramp time for every mover, each along its own last velocity
        final = ramp[-1] - executed[-1]
        assert np.abs(final[2, 1]) > 0.0 and np.abs(final[3, 0]) > 0.0


def test_a_disabled_third_mover_stops_the_start_on_both_sides() -> None:
    """Driver feedback per mover: mover 3 not Enabled, nothing starts (the ST names the mover)."""
    pytest.importorskip("blark")
    from magbot6d.backends.plc_runtime import PLANAR_STATES, StHarness

    st = StHarness(initial=START, movers=K)
    st.driver.movers[2].state = PLANAR_STATES["Disabled"]
    for mover in st.mover_objects():
        mover.Update()  # the PLC sees the state with the movers' next Update()
    emulator = offline()
    emulator.mover_enabled[2] = False
    pos, vel = motion(10)
    for side in ("st", "twin"):
        if side == "st":
            st.set("nCommand", CMD_STREAM)
            st.write(pos, vel)
            st.cycle(10)
            assert st.fault & FAULT_DRIVER and st.state == STATE_SAFE_STOP
            assert int(st.program.program("MAIN")["fbStream"]["nDriverMover"]) == 3
            assert all(m.starts == [] and m.setpoints == [] for m in st.driver.movers)  # no mover moves alone
        else:
            emulator._write_u32("command", CMD_STREAM)
            queue(emulator, pos, vel)
            cycles(emulator, 5)
            assert emulator.fault & FAULT_DRIVER and emulator.executed == []
