"""`magbot6d doctor --backend ads` against the emulated PLC, a silent one, and nothing at all."""

from __future__ import annotations

import socket
import time
from collections.abc import Iterator

import numpy as np
import pytest
from typer.testing import CliRunner

from magbot6d.cli import app

pytest.importorskip("pyads")

from magbot6d.backends.ads import AdsBackend
from magbot6d.backends.ads_config import AdsConfig, AdsSymbols
from magbot6d.backends.doctor import doctor
from magbot6d.backends.plc_emulator import PlcEmulator, mover_poses, smooth_move_block
from magbot6d.errors import BackendError
from test_study_exit_codes import FailsOnceMoving

runner = CliRunner()


@pytest.fixture
def emulator() -> Iterator[PlcEmulator]:
    emu = PlcEmulator(lifetime_s=30.0).start()
    yield emu
    emu.close()


def test_a_good_plc_passes(emulator: PlcEmulator) -> None:
    report = doctor(emulator.net_id, emulator.address)
    assert report["ok"], report["summary"]
    names = [c["name"] for c in report["checks"]]
    assert {"connection", "PLC running", "program version", "PLC task cycling", "symbol setpoints"} <= set(names)
    assert report["summary"].startswith(f"PLC {emulator.net_id}")
    assert report["problems"] == []


def test_optional_imu_and_wrenches_are_reported() -> None:
    with PlcEmulator(lifetime_s=30.0, wrench=False) as bare:
        report = doctor(bare.net_id, bare.address)
        assert report["ok"], report["summary"]  # absent optional parts are not problems
        checks = {c["name"]: c["detail"] for c in report["checks"]}
        assert "absent" in checks["symbol imu (optional)"] and "--imu prompt" in checks["symbol imu (optional)"]
        assert checks["controller wrenches"].startswith("not exposed")
    with PlcEmulator(lifetime_s=30.0, imu=True) as full:
        report = doctor(full.net_id, full.address)
        checks = {c["name"]: c["detail"] for c in report["checks"]}
        assert "ST_MagBotImu, 32 bytes" in checks["symbol imu (optional)"]
        assert checks["controller wrenches"].startswith("exposed")
    with PlcEmulator(lifetime_s=30.0, imu=True, symbol_overrides={"imu": (16, "ARRAY [1..2] OF LREAL")}) as wrong:
        report = doctor(wrong.net_id, wrong.address)
        assert not report["ok"] and "symbol imu (optional)" in report["problems"][0]


def test_wrong_symbols_and_sizes_are_named(emulator: PlcEmulator) -> None:
    config = AdsConfig(buffer_size=512, symbols=AdsSymbols(heartbeat="GVL_MagBot.nHeartBeatt"))
    report = doctor(emulator.net_id, emulator.address, config=config)
    assert not report["ok"]
    text = " ".join(report["problems"])
    assert "'GVL_MagBot.nHeartBeatt' does not exist" in text and "[ads.symbols] heartbeat" in text
    assert "set [ads] buffer_size" in text
    assert len(report["problems"]) == 2


def test_version_mismatch_and_stopped_task() -> None:
    from magbot6d.backends.ads_config import PLC_CONTRACT_VERSION

    with PlcEmulator(version=PLC_CONTRACT_VERSION + 1, lifetime_s=30.0) as emu:
        emu.freeze()
        report = doctor(emu.net_id, emu.address)
    text = " ".join(report["problems"])
    assert f"contract v{PLC_CONTRACT_VERSION + 1}" in text and f"needs v{PLC_CONTRACT_VERSION}" in text
    assert "cycle counter did not move" in text


def test_a_silent_plc_gives_up_within_the_timeout(emulator: PlcEmulator) -> None:
    emulator.mute()
    t0 = time.monotonic()
    report = doctor(emulator.net_id, emulator.address, timeout_s=2.0)
    assert time.monotonic() - t0 < 2.5
    assert not report["ok"]
    assert "nothing answers" in " ".join(report["problems"]) or "gave up" in " ".join(report["problems"])


def test_nothing_listening() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    t0 = time.monotonic()
    report = doctor("127.8.8.8.1.1", f"127.0.0.1:{port}", timeout_s=2.0)
    assert time.monotonic() - t0 < 2.5
    assert not report["ok"] and "connection" in report["problems"][0]


def test_configuration_problems_come_first() -> None:
    report = doctor(None)
    assert not report["ok"] and "pass --plc" in report["problems"][0]
    report = doctor("1.2.3")
    assert "not an AMS net id" in report["problems"][0]


def _stream_a_move(emu: PlcEmulator) -> str | None:
    """A 20 mm x move through the ADS backend; the error it ended with, or None."""
    start = np.array([0.48, 0.36, 0.240, 0.0, 0.0, 0.0])
    block = smooth_move_block(start, np.array([0.02, 0, 0, 0, 0, 0]), 0.2, 0.001)
    try:
        with AdsBackend(emu.net_id, emu.address) as backend:
            backend.write_setpoints(block)
            done, deadline = 0, time.monotonic() + 5.0
            while done < len(block) and time.monotonic() < deadline:
                done += len(backend.read_states())
    except BackendError as exc:
        return str(exc)
    return None


def test_a_failed_plant_is_not_ready_but_a_stop_python_asked_for_is() -> None:
    """The contract has no live driver-error field: the fault the PLC latched when the driver stopped the stream is
    what says the machine is not ready (it said "ready to stream" on an emulator whose plant had failed)."""
    start = mover_poses((0.48, 0.36, 0.240, 0.0, 0.0, 0.0))
    with PlcEmulator(initial_pose=start, model=FailsOnceMoving(), lifetime_s=30.0) as emu:
        assert "XPlanar driver reported an error" in (_stream_a_move(emu) or "")
        result = runner.invoke(app, ["doctor", "--plc", emu.net_id, "--ip", emu.address])
        assert result.exit_code == 1, result.output
        assert "1 problem(s)" in result.stdout and "FAIL  stream state: state SAFE_STOP" in result.stdout
        assert "on the emulator the simulated plant failed: restart it" in result.stdout
        assert _stream_a_move(emu) is not None  # and it is right: the next motion stops at its start again
        assert not doctor(emu.net_id, emu.address)["ok"]
    with PlcEmulator(initial_pose=start, lifetime_s=30.0) as emu:
        with AdsBackend(emu.net_id, emu.address) as backend:
            backend.stop()  # a safe stop Python asked for: acknowledged by the next open
        report = doctor(emu.net_id, emu.address)
        assert emu.fault != 0 and report["ok"], report["summary"]
        assert "the next backend open acknowledges it" in report["summary"]
