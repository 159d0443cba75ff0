"""The [ads] table of a plant TOML and the binary layout of the PLC contract."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from magbot6d import ConfigError
from magbot6d.backends.ads_config import (
    PLC_TO_SI,
    SETPOINT_DTYPE,
    SETPOINT_SIZE,
    SI_TO_PLC,
    STATE_SIZE,
    STATUS_SIZE,
    AdsConfig,
    ads_config_from_dict,
    check_net_id,
    describe_faults,
    load_ads_config,
)


def test_layout_sizes_are_fixed() -> None:
    assert (SETPOINT_SIZE, STATE_SIZE, STATUS_SIZE) == (304, 304, 328)
    assert SETPOINT_DTYPE.fields is not None and SETPOINT_DTYPE.fields["seq"][1] == 296


def test_units_convert_both_ways() -> None:
    np.testing.assert_allclose(SI_TO_PLC * PLC_TO_SI, np.ones(6))
    assert SI_TO_PLC[0] == 1000.0 and SI_TO_PLC[5] == pytest.approx(57.29577951308232)


def test_defaults_without_a_file_or_table(tmp_path: Path) -> None:
    assert load_ads_config(None) == AdsConfig()
    assert load_ads_config("lab") == AdsConfig()
    plant = tmp_path / "plant.toml"
    plant.write_text("[platform]\n")
    assert load_ads_config(plant) == AdsConfig()


def test_a_full_table_is_read(tmp_path: Path) -> None:
    plant = tmp_path / "plant.toml"
    plant.write_text(
        '[ads]\nams_net_id = "5.80.201.232.1.1"\nip = "192.168.0.10"\nport = 852\ntimeout_ms = 250\n'
        "cycle_time_ms = 2.0\nbuffer_size = 512\nlog_size = 2048\nwatchdog_ms = 150\n"
        '[ads.symbols]\nstatus = "MAIN.fbStream.stStatus"\n'
    )
    cfg = load_ads_config(plant)
    assert cfg.ams_net_id == "5.80.201.232.1.1" and cfg.ip == "192.168.0.10" and cfg.port == 852
    assert cfg.cycle_period == pytest.approx(2e-3) and cfg.buffer_size == 512 and cfg.log_size == 2048
    assert cfg.symbols.status == "MAIN.fbStream.stStatus"
    assert cfg.symbols.setpoints == "GVL_MagBot.aSetpoints"
    assert cfg.expected_symbols()["setpoints"] == (
        "GVL_MagBot.aSetpoints",
        512 * 304,
        "ARRAY [0..511] OF ST_MagBotSetpoint",
    )


@pytest.mark.parametrize(
    ("table", "match"),
    [
        ({"buffer_sise": 10}, "unknown key 'buffer_sise'"),
        ({"buffer_size": -1}, "buffer_size must be a positive integer"),
        ({"buffer_size": 1.5}, "buffer_size must be a positive integer"),
        ({"buffer_size": 1000}, r"buffer_size = 1000 is not a power of two.*512 or 1024"),
        ({"log_size": 600}, "log_size = 600 is not a power of two"),
        ({"watchdog_ms": "fast"}, "watchdog_ms must be a positive number"),
        ({"limit_margin": 0.5}, "limit_margin must be >= 1"),
        ({"ams_net_id": "1.2.3.4"}, "not an AMS net id"),
        ({"symbols": {"stat": "x"}}, r"\[ads\].symbols: unknown key 'stat'"),
        ({"symbols": {"status": ""}}, "non-empty symbol name"),
        ({"heartbeat_period_ms": 300.0}, "heartbeat_period_ms must be below watchdog_ms"),
        ({"wrench_feedforward": True}, "wrench_feedforward = true needs drive_kffa"),
        ({"wrench_feedforward": "yes"}, "wrench_feedforward must be true or false"),
        ({"drive_kffa": [1.26, 1.26, 1.26, 0.0025, 0.0025]}, "drive_kffa must be six positive numbers"),
        ({"drive_kffa": [1.26, 1.26, 1.26, 0.0, 0.0025, 0.005]}, "drive_kffa must be six positive numbers"),
        ({"symbols": {"imu": ""}}, "non-empty symbol name"),
    ],
)
def test_bad_tables_say_what_to_fix(table: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        ads_config_from_dict(table)


def test_bad_toml_and_missing_file(tmp_path: Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("[ads\n")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load_ads_config(bad)
    with pytest.raises(ConfigError, match="not found"):
        load_ads_config(tmp_path / "none.toml")
    with pytest.raises(ConfigError, match="give its path"):
        load_ads_config(object())  # type: ignore[arg-type]


def test_net_id_and_fault_words() -> None:
    assert check_net_id("127.0.0.1.1.1") == "127.0.0.1.1.1"
    with pytest.raises(ConfigError, match="six numbers"):
        check_net_id("127.0.0.1.1.256")
    assert "underrun" in describe_faults(2) and "heartbeat" in describe_faults(6)
    assert describe_faults(0) == "no fault"
    assert "unknown fault bits 0x80" in describe_faults(0x80)


def test_wrench_feedforward_settings_are_read() -> None:
    cfg = ads_config_from_dict({"wrench_feedforward": True, "drive_kffa": [1.26, 1.26, 1.26, 0.0025, 0.0025, 0.0051]})
    assert cfg.wrench_feedforward and cfg.drive_kffa == (1.26, 1.26, 1.26, 0.0025, 0.0025, 0.0051)
    assert ads_config_from_dict({"symbols": {"imu": "MAIN.stTilt"}}).optional_symbols()["imu"][0] == "MAIN.stTilt"
