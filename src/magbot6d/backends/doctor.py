"""``magbot6d doctor --backend ads``: is the PLC reachable, is its symbol map right, is its program ours?

:func:`doctor` only reads (it never writes a PLC variable), gives up within ``timeout_s`` when nothing answers,
and returns a dict a CLI can print as JSON, with a plain-words ``summary``.
"""

from __future__ import annotations

import contextlib
import threading
import time
from pathlib import Path
from typing import TypedDict

import numpy as np
import pyads
from pyads import constants

from magbot6d.backends.ads import ads_error_text, is_no_answer, is_symbol_not_found, resolve_symbol, symbol_problem
from magbot6d.backends.ads_config import (
    FAULT_DRIVER,
    FEATURE_WRENCH,
    PLC_CONTRACT_VERSION,
    STATE_NAMES,
    AdsConfig,
    check_net_id,
    describe_faults,
    load_ads_config,
)
from magbot6d.errors import ConfigError

_ADS_STATES = {
    v: k.removeprefix("ADSSTATE_")
    for k, v in vars(constants).items()
    if k.startswith("ADSSTATE_") and isinstance(v, int)
}


class DoctorCheck(TypedDict):
    """One check of :func:`doctor`: what was checked, whether it passed, and what was found."""

    name: str
    ok: bool
    detail: str


class DoctorTarget(TypedDict, total=False):
    """The PLC the checks address (empty when the configuration itself failed)."""

    ams_net_id: str
    ip: str
    port: int


class Findings(TypedDict):
    """The checks made so far and the problems among them (as ``"name: detail"``)."""

    checks: list[DoctorCheck]
    problems: list[str]


class DoctorReport(Findings):
    """What :func:`doctor` returns and ``magbot6d doctor --json`` prints."""

    ok: bool
    target: DoctorTarget
    summary: str
    """The checks in plain words, one line each, under a headline."""
    elapsed_s: float


def doctor(
    plc: str | None = None,
    ip: str | None = None,
    plant: str | Path | None = None,
    *,
    config: AdsConfig | None = None,
    timeout_s: float = 3.0,
) -> DoctorReport:
    """Check the connection, the symbol map and the PLC program's contract version.

    Args:
        plc: AMS net id of the PLC (None: the plant TOML's ``[ads] ams_net_id``).
        ip: its address, optionally ``ip:port`` (None: ``[ads] ip`` or the net id's first four parts).
        plant: path of the plant TOML whose ``[ads]`` table names the symbols (None: defaults).
        config: an AdsConfig to use instead of the plant file's.
        timeout_s: give up after this long, whatever answers.

    Returns:
        the :class:`DoctorReport`: ``{"ok", "target", "checks": [{"name", "ok", "detail"}], "problems": [...],
        "summary", "elapsed_s"}``.
    """
    t0 = time.monotonic()
    report: DoctorReport = {"ok": False, "target": {}, "checks": [], "problems": [], "summary": "", "elapsed_s": 0.0}
    try:
        cfg = config or load_ads_config(plant)
        net_id = plc if plc is not None else cfg.ams_net_id
        if net_id is None:
            raise ConfigError("no PLC given: pass --plc AMS_NET_ID or set [ads] ams_net_id in the plant TOML")
        check_net_id(net_id, "--plc")
    except ConfigError as exc:
        _check(report, "configuration", False, str(exc))
        return _finish(report, t0)
    address = ip if ip is not None else cfg.ip
    report["target"] = {"ams_net_id": net_id, "ip": address or ".".join(net_id.split(".")[:4]), "port": cfg.port}
    _check(
        report,
        "configuration",
        True,
        f"contract v{PLC_CONTRACT_VERSION}, cycle {cfg.cycle_time_ms} ms, buffer {cfg.buffer_size}, log {cfg.log_size}",
    )
    found: Findings = {"checks": [], "problems": []}
    worker = threading.Thread(target=_diagnose, args=(found, cfg, net_id, address, timeout_s), daemon=True)
    worker.start()
    worker.join(max(0.1, timeout_s - (time.monotonic() - t0)))
    for item in list(found["checks"]):  # a snapshot: a late worker cannot change the report
        _check(report, item["name"], item["ok"], item["detail"])
    if worker.is_alive():
        _check(
            report,
            "answer in time",
            False,
            f"gave up after {timeout_s:.1f} s: the PLC did not answer; check power, cable, IP and AMS route",
        )
    return _finish(report, t0)


def _check(report: Findings, name: str, ok: bool, detail: str) -> None:
    report["checks"].append({"name": name, "ok": ok, "detail": detail})
    if not ok:
        report["problems"].append(f"{name}: {detail}")


def _finish(report: DoctorReport, t0: float) -> DoctorReport:
    report["elapsed_s"] = round(time.monotonic() - t0, 3)
    report["ok"] = not report["problems"] and bool(report["checks"])
    target = report["target"]
    where = f"PLC {target.get('ams_net_id', '?')} at {target.get('ip', '?')}" if target else "the PLC"
    lines = [f"{'OK' if c['ok'] else 'FAIL'}  {c['name']}: {c['detail']}" for c in report["checks"]]
    head = f"{where}: ready to stream" if report["ok"] else f"{where}: {len(report['problems'])} problem(s)"
    report["summary"] = "\n".join([head, *lines])
    return report


def _optional_symbols(report: Findings, conn: pyads.Connection, cfg: AdsConfig) -> None:
    """Symbols a PLC may leave out: absent is fine (said so), present with the wrong layout is a problem."""
    for key, (symbol_name, size, type_name) in cfg.optional_symbols().items():
        try:
            symbol = resolve_symbol(conn, key, symbol_name)
        except pyads.ADSError as exc:
            if is_symbol_not_found(exc):
                _check(
                    report,
                    f"symbol {key} (optional)",
                    True,
                    f"{symbol_name!r} absent: the PLC has no IMU; experiment gear-calibration --backend ads needs "
                    "--imu prompt (type the readings) or an IMU mapped into it (plc/CONTRACT.md)",
                )
            else:
                _check(report, f"symbol {key} (optional)", False, f"{symbol_name!r}: {ads_error_text(exc)}")
            continue
        problem = symbol_problem(cfg, key, symbol)
        _check(
            report, f"symbol {key} (optional)", problem is None, problem or f"{symbol_name} {type_name}, {size} bytes"
        )


def _stream_state(report: Findings, state: int, faults: int, underruns: int) -> None:
    """The PLC's state and latched faults. Python's own faults (a stop it asked for, an underrun, a lost heartbeat,
    a sequence, overflow or setpoint error) are acknowledged by the next backend open. A driver fault is not
    Python's: a mover reported an error (on the emulator: its simulated plant failed), and the contract has no
    live driver-error field, so this latched fault is the only sign of it before the next start; a reset
    acknowledges it but a mover still in error refuses that start. So it is a problem, not a note."""
    text = f"state {STATE_NAMES.get(state, state)}, faults: {describe_faults(faults)}, underruns {underruns}"
    if faults & FAULT_DRIVER:
        _check(
            report,
            "stream state",
            False,
            text + "; the XPlanar driver stopped the last stream: find and clear its cause first (the movers' "
            "error in TwinCAT's XPlanar diagnostics; on the emulator the simulated plant failed: restart it), or "
            "every motion stops again at its start",
        )
        return
    _check(report, "stream state", True, text + ("; the next backend open acknowledges it" if faults else ""))


def _diagnose(report: Findings, cfg: AdsConfig, net_id: str, ip: str | None, timeout_s: float) -> None:
    conn = pyads.Connection(net_id, cfg.port, ip)
    try:
        try:
            conn.open()
            conn.set_timeout(int(min(cfg.timeout_ms, max(100.0, timeout_s * 1e3 / 3))))
        except pyads.ADSError as exc:
            _check(report, "connection", False, f"cannot open an AMS route: {ads_error_text(exc)}")
            return
        try:
            ads_state, _ = conn.read_state()
        except pyads.ADSError as exc:
            why = "nothing answers" if is_no_answer(exc) else "the device refused"
            _check(
                report,
                "connection",
                False,
                f"{why} ({ads_error_text(exc)}); check that the PLC is on, the "
                "net id, the IP, and that the PLC has a route to this computer",
            )
            return
        try:
            name, version = conn.read_device_info()
            device = f"{name} {version.version}.{version.revision}.{version.build}"
        except pyads.ADSError:
            device = "device info not available"
        _check(report, "connection", True, f"answers ({device})")
        if ads_state != constants.ADSSTATE_RUN:
            _check(
                report,
                "PLC running",
                False,
                f"ADS state is {_ADS_STATES.get(ads_state, ads_state)}, not RUN; "
                "activate the configuration and start the PLC",
            )
            return
        _check(report, "PLC running", True, "ADS state RUN")
        resolved = {}
        for key, (symbol_name, size, type_name) in cfg.expected_symbols().items():
            try:
                symbol = resolve_symbol(conn, key, symbol_name)
            except pyads.ADSError as exc:
                if is_symbol_not_found(exc):
                    detail = (
                        f"{symbol_name!r} does not exist on the PLC; fix [ads.symbols] {key} in the plant "
                        "TOML or download the PLC project from plc/"
                    )
                else:
                    detail = f"{symbol_name!r}: {ads_error_text(exc)}"
                _check(report, f"symbol {key}", False, detail)
                continue
            problem = symbol_problem(cfg, key, symbol)
            _check(report, f"symbol {key}", problem is None, problem or f"{symbol_name} {type_name}, {size} bytes")
            if problem is None:
                resolved[key] = symbol
        if "version" in resolved:
            s = resolved["version"]
            version_value = int(conn.read(s.index_group, s.index_offset, constants.PLCTYPE_UDINT))
            ok = version_value == PLC_CONTRACT_VERSION
            _check(
                report,
                "program version",
                ok,
                f"contract v{version_value}"
                + ("" if ok else f", this magbot6d needs v{PLC_CONTRACT_VERSION}: download the PLC project in plc/"),
            )
        if "movers" in resolved:
            s = resolved["movers"]
            movers = int(conn.read(s.index_group, s.index_offset, constants.PLCTYPE_UDINT))
            ok = movers == cfg.movers
            _check(
                report,
                "movers",
                ok,
                f"{movers} movers per ring row (GVL_MagBot.cMovers)"
                + (
                    ""
                    if ok
                    else f"; this cell has {cfg.movers} ([ads] movers): set cMovers to {cfg.movers} in "
                    f"plc/GVL_MagBot.st (and MAIN.aXpuMover) and download it, or set [ads] movers = {movers}"
                ),
            )
        if "status" in resolved:
            s = resolved["status"]
            layout = cfg.layout

            def status() -> np.void:
                size = layout.status_size
                raw = conn.read(s.index_group, s.index_offset, pyads.PLCTYPE_BYTE * size, return_ctypes=True)
                return np.frombuffer(bytes(raw), layout.status, 1)[0]

            first = status()
            time.sleep(max(0.05, 20 * cfg.cycle_period))
            second = status()
            cycles = (int(second["cycle"]) - int(first["cycle"])) % (1 << 32)
            _check(
                report,
                "PLC task cycling",
                cycles > 0,
                f"{cycles} cycles in the sample"
                if cycles
                else "the cycle counter did not move: the task is stopped or MAIN does not call FB_MagBotStream",
            )
            _stream_state(report, int(second["state"]), int(second["fault"]), int(second["underruns"]))
            wrench = bool(int(second["features"]) & FEATURE_WRENCH)
            _check(
                report,
                "controller wrenches",
                True,
                "exposed (payload, control-params and the docking load check can run)"
                if wrench
                else "not exposed (optional; payload, control-params and the docking load check need them: "
                "docs/hardware.md, setup step 4)",
            )
        _optional_symbols(report, conn, cfg)
    except pyads.ADSError as exc:
        _check(report, "connection", False, f"lost during the checks: {ads_error_text(exc)}")
    except RuntimeError as exc:
        _check(report, "connection", False, f"bad answer: {exc}")
    finally:
        with contextlib.suppress(pyads.ADSError, RuntimeError):
            conn.close()
