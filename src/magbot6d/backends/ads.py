"""The Backend protocol over ADS: a TwinCAT PLC that feeds two XPlanar movers with external setpoints.

The PLC side is ``plc/`` (contract: ``plc/CONTRACT.md``). Python keeps a ring buffer of setpoints in the PLC
filled ahead; the PLC consumes one per cycle, calls the XPlanar driver's external setpoint and logs the executed
cycle into a state log ring that :meth:`AdsBackend.read_states` drains, so no cycle is lost.

Counters, not indices: Python owns ``nWriteCount`` (setpoints written in total), the PLC owns
``stStatus.read_count`` (consumed) and ``stStatus.log_count`` (logged); slots are ``count MOD size``; all three
are UDINT and wrap at 2^32 (Python unwraps them). Each setpoint carries its running number (``seq``), so the PLC
rejects a slot that was not (completely) written and Python spots a gap in the log.

Safety, in order of the data flow:

* every block is checked before anything is written: finite, within the movers' flight height, tilt and tile
  area, a mechanically valid mover pair (forward kinematics), velocities and accelerations within the
  :class:`MoverSpec` limits, and no step between consecutive setpoints - nor from the actual pose to the first
  setpoint when the queue is empty - beyond what those limits allow in one cycle;
* a watchdog: no fresh PLC state (the cycle counter, or while setpoints are queued the consumption) within
  ``watchdog_ms`` -> stop streaming, request the PLC's safe stop, raise :class:`BackendError`;
* ADS errors (timeouts, lost route) are reported as lost connections; a safe stop of the PLC (underrun, lost
  heartbeat, bad sequence) is reported with its cause;
* after any such error the backend is latched: it writes nothing more except the safe-stop request;
* Ctrl-C inside a call, or any exception leaving a ``with AdsBackend(...)`` block, requests the safe stop;
* a heartbeat counter is written at most every ``heartbeat_period_ms`` from the caller's own calls (no thread:
  a hung Python loop must let the PLC's heartbeat watchdog fire).
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import sys
import time
from collections import deque
from dataclasses import dataclass
from types import TracebackType
from typing import Any

import numpy as np

try:
    import pyads
    from pyads import constants
    from pyads.structs import SAdsSumRequest, SAdsSymbolEntry
except ImportError as _exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        f"the ADS backend needs pyads ({_exc}); install it with: pip install 'magbot6d[hardware]'"
    ) from None

from magbot6d.backends.ads_config import (
    CMD_RESET,
    CMD_STOP,
    CMD_STREAM,
    FEATURE_WRENCH,
    FLAG_DETACHED,
    FLAG_REST,
    IMU_DTYPE,
    IMU_SIZE,
    PLC_CONTRACT_VERSION,
    PLC_TO_SI,
    SETPOINT_DTYPE,
    SETPOINT_SIZE,
    SI_TO_PLC,
    STATE_DTYPE,
    STATE_IDLE,
    STATE_NAMES,
    STATE_SAFE_STOP,
    STATE_SIZE,
    STATE_STARTING,
    STATE_STOPPING,
    STATE_STREAMING,
    STATUS_DTYPE,
    STATUS_SIZE,
    AdsConfig,
    check_net_id,
    describe_faults,
)
from magbot6d.backends.base import BackendState, FloatArray, SetpointBlock
from magbot6d.cell.capabilities import TiltReading
from magbot6d.errors import BackendError, ConfigError, GuardViolation, OutOfWorkspace
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics

_U32 = 1 << 32
_TIMEOUT_CODES = {0x745, 0x746, 0x747, 0x748, 0x749, 6, 7, 0x18, 0x19}
"""ADS error codes that mean no answer or no route (client timeout, port not open, target not found ...)."""


@dataclass(frozen=True)
class BufferStatus:
    """The streaming state as the PLC reports it (:meth:`AdsBackend.buffer_status`)."""

    plc_state: str
    """IDLE, STREAMING or SAFE_STOP."""
    faults: str
    """Latched PLC faults in words ("no fault" if none)."""
    fault_bits: int
    plc_fill: int
    """Setpoints in the PLC ring, not yet executed."""
    plc_free: int
    """Free slots in the PLC ring."""
    host_queued: int
    """Setpoints accepted by the backend, waiting for room in the ring."""
    executed: int
    """Setpoints executed since streaming was last armed (opening, or the first write after a stop)."""
    underruns: int
    """Underruns the PLC counted since it started."""
    cycle: int
    """PLC cycle counter."""
    heartbeat: int
    """Last heartbeat the PLC saw."""


@dataclass(frozen=True)
class ImuReading:
    """The newest sample of the optional PLC IMU symbol (``[ads.symbols] imu``), SI."""

    time: float
    """PLC time of the sample, s."""
    tilt: FloatArray
    """(2,) platform alpha, beta, rad, as the IMU reads them (its mounting offset included)."""
    samples: int
    """Running sample count (a reading whose count did not advance is stale)."""


@dataclass(frozen=True)
class ResolvedSymbol:
    """A PLC symbol as the PLC reports it."""

    key: str
    name: str
    index_group: int
    index_offset: int
    size: int
    type_name: str


def ads_error_text(exc: BaseException) -> str:
    """A short text for a pyads error."""
    return str(exc).removeprefix("ADSError: ").strip()


def is_no_answer(exc: BaseException) -> bool:
    """Whether a pyads error means the PLC did not answer (timeout, no route, port closed)."""
    code = getattr(exc, "err_code", None)
    return code in _TIMEOUT_CODES


ADSIGRP_SYM_VERSION = 0xF008
"""ADS index group of the PLC's symbol version (offset 0, 1 byte): +1 with every download of a new program.
An online change does not change it, but increments ``TwinCAT_SystemInfoVarList._AppInfo.OnlineChangeCnt``;
Beckhoff's ADS maintainers recommend watching both and resolving symbols again when either changes."""

ADSERR_SYMBOL_NOT_FOUND = 0x710
"""TwinCAT's ADS error code for an unknown symbol name."""


def is_symbol_not_found(exc: BaseException) -> bool:
    """Whether a pyads error says the PLC has no symbol of that name."""
    return getattr(exc, "err_code", None) == ADSERR_SYMBOL_NOT_FOUND


def resolve_symbol(conn: pyads.Connection, key: str, name: str) -> ResolvedSymbol:
    """Symbol info of ``name`` (ADSIGRP_SYM_INFOBYNAMEEX); raises pyads.ADSError as pyads does."""
    entry = conn.read_write(
        constants.ADSIGRP_SYM_INFOBYNAMEEX, 0, SAdsSymbolEntry, name, constants.PLCTYPE_STRING, return_ctypes=True
    )
    return ResolvedSymbol(key, entry.name, int(entry.iGroup), int(entry.iOffs), int(entry.size), entry.symbol_type)


def symbol_problem(config: AdsConfig, key: str, symbol: ResolvedSymbol) -> str | None:
    """What is wrong with a resolved symbol against the contract, in words (None if nothing)."""
    name, size, type_name = {**config.expected_symbols(), **config.optional_symbols()}[key]
    if symbol.size != size:
        hint = {
            "setpoints": f" (buffer_size = {config.buffer_size} setpoints of {SETPOINT_SIZE} bytes; set "
            "[ads] buffer_size to the PLC's GVL_MagBot.cBufferSize)",
            "state_log": f" (log_size = {config.log_size} entries of {STATE_SIZE} bytes; set [ads] log_size to "
            "the PLC's GVL_MagBot.cLogSize)",
        }.get(key, "")
        return (
            f"PLC symbol {name} ([ads.symbols] {key}) has {symbol.size} bytes, the contract needs {size}"
            f"{hint}; PLC type {symbol.type_name!r}, expected {type_name!r}"
        )
    if not _same_type(symbol.type_name, type_name):
        return f"PLC symbol {name} ([ads.symbols] {key}) has type {symbol.type_name!r}, expected {type_name!r}"
    return None


def _same_type(actual: str, expected: str) -> bool:
    """Type names equal up to spaces, case and a namespace prefix; arrays compare their element type only
    (the size check already fixes the element count, and TwinCAT may report bounds as written or resolved)."""

    def norm(text: str) -> str:
        return " ".join(text.split()).lower()

    a, e = norm(actual), norm(expected)
    if e.startswith("array"):
        return a.startswith("array") and a.rsplit(" of ", 1)[-1].split(".")[-1] == e.rsplit(" of ", 1)[-1]
    return a == e or a.split(".")[-1] == e


class AdsBackend:
    """A real MagBot: two XPlanar movers fed by a TwinCAT PLC over ADS (see the module docstring).

    Args:
        plc: AMS net id of the PLC (None: ``config.ams_net_id``).
        ip: its IP address, optionally ``ip:port`` (None: ``config.ip``, else the net id's first four parts).
        plant: the plant (mover limits for the step check, geometry for the mechanism check).
        config: the ``[ads]`` table (:func:`magbot6d.backends.ads_config.load_ads_config`).

    Opening connects, checks the symbol map and the PLC program's contract version, acknowledges a latched safe
    stop of an earlier session (reset; the PLC drops its buffer) and arms streaming.
    """

    def __init__(
        self,
        plc: str | None = None,
        ip: str | None = None,
        *,
        plant: Plant = LAB_PLANT,
        config: AdsConfig | None = None,
    ) -> None:
        self.config = config or AdsConfig()
        net_id = plc if plc is not None else self.config.ams_net_id
        if net_id is None:
            raise ConfigError("no PLC given: pass --plc AMS_NET_ID or set [ads] ams_net_id in the plant TOML")
        self.net_id = check_net_id(net_id, "--plc")
        self.ip = ip if ip is not None else self.config.ip
        self.plant = plant
        self._kin = Kinematics(plant.platform)
        self._dt = self.config.cycle_period
        self._conn = pyads.Connection(self.net_id, self.config.port, self.ip)
        self._where = f"PLC {self.net_id} port {self.config.port}" + (f" at {self.ip}" if self.ip else "")
        self._fault: str | None = None
        self._closed = False
        self._queue: deque[np.ndarray] = deque()
        self._queued = 0
        self._tail: np.void | None = None  # last setpoint accepted (PLC units)
        self._write_count = 0
        self._read_count = 0
        self._log_count = 0
        self._log_read = 0
        self._cycle = 0
        self._t_progress = time.monotonic()
        self._heartbeat = 0
        self._t_heartbeat = 0.0
        self._status: np.void | None = None
        self._armed = False
        self._last_seq: int | None = None
        self._executed0 = 0
        self._sym: dict[str, ResolvedSymbol] = {}
        self._program_id: tuple[int, int] | None = None  # (online change count, symbol version) at resolution
        self._dynamics: Any = None  # MagBotDynamics, built on the first prepared block
        self._force_limits: FloatArray | None = None
        self.fault_states: list[BackendState] = []
        """States drained in the call that raised (post-mortem)."""
        self.underruns = 0
        """Underruns the PLC counted (stStatus.underruns) at the last poll."""
        try:
            self._open()
        except BaseException:
            self._close_connection()
            raise

    # ------------------------------------------------------------------ protocol properties
    @property
    def cycle_period(self) -> float:
        return self._dt

    @property
    def measures_platform(self) -> bool:
        return False

    @property
    def faulted(self) -> str | None:
        """Why the backend latched (None while healthy)."""
        return self._fault

    @property
    def symbols(self) -> dict[str, ResolvedSymbol]:
        """The resolved symbol map."""
        return dict(self._sym)

    # ------------------------------------------------------------------ connecting
    def _open(self) -> None:
        cfg = self.config
        try:
            if cfg.local_net_id is not None and sys.platform.startswith("linux"):
                pyads.set_local_address(cfg.local_net_id)
            self._conn.open()
            self._conn.set_timeout(cfg.timeout_ms)
            ads_state, _device_state = self._conn.read_state()
        except pyads.ADSError as exc:
            raise BackendError(
                f"no answer from {self._where}: {ads_error_text(exc)}; check that the PLC is on, the net id and "
                "IP are right and that an AMS route to this computer exists (run `magbot6d doctor --backend ads`)"
            ) from None
        if ads_state != constants.ADSSTATE_RUN:
            raise BackendError(
                f"{self._where} is in ADS state {ads_state}, not RUN ({constants.ADSSTATE_RUN}); "
                "activate the configuration and start the PLC program"
            )
        self._resolve_symbols()
        self._program_id = self._read_program_id()
        self._arm()

    def _resolve_symbols(self) -> None:
        """Look every contract symbol up (index group, offset, size, type), check it and the contract version."""
        cfg = self.config
        resolved: dict[str, ResolvedSymbol] = {}
        for key, (name, _size, _type) in cfg.expected_symbols().items():
            try:
                symbol = resolve_symbol(self._conn, key, name)
            except pyads.ADSError as exc:
                if is_symbol_not_found(exc):
                    raise BackendError(
                        f"PLC symbol {name!r} not found on {self._where}; fix [ads.symbols] {key} in the plant "
                        f"TOML (or download the magbot6d PLC project from plc/)"
                    ) from None
                raise BackendError(
                    f"cannot look up PLC symbol {name!r} ([ads.symbols] {key}): {ads_error_text(exc)}"
                ) from None
            problem = symbol_problem(cfg, key, symbol)
            if problem:
                raise BackendError(problem)
            resolved[key] = symbol
        # the PLC's symbol version: +1 with every download of a program (ADSIGRP_SYM_VERSION, 1 byte)
        resolved["symbol_version"] = ResolvedSymbol(
            "symbol_version", "<ADS symbol version>", ADSIGRP_SYM_VERSION, 0, 1, "USINT"
        )
        self._sym = resolved  # the optional IMU symbol is looked up again on its next use
        version = self._read_u32("version")
        if version != PLC_CONTRACT_VERSION:
            raise BackendError(
                f"the PLC program speaks contract version {version}, this magbot6d speaks "
                f"{PLC_CONTRACT_VERSION}; download the PLC project shipped with this magbot6d (plc/)"
            )

    def _read_program_id(self) -> tuple[int, int]:
        """(online change count, symbol version): what changes when the PLC program is changed or replaced."""
        raw = self._sum_read([("online_change", 0, 4), ("symbol_version", 0, 1)], "reading the program's counters")
        return int.from_bytes(raw[:4], "little"), int(raw[4])

    def _program_changed(self, now: tuple[int, int]) -> None:
        """The PLC program changed since the symbols were resolved (online change or download): the offsets may
        point elsewhere now. Look the symbols up again; while a motion is queued or streaming, latch (the safe stop
        goes to the re-resolved command symbol), else carry on with the new offsets."""
        before = self._program_id or (-1, -1)
        what = (
            f"online change count {before[0]} -> {now[0]}"
            if now[0] != before[0]
            else f"symbol version {before[1]} -> {now[1]}"
        )
        busy = bool(self._queued) or self._write_count != self._read_count
        try:
            self._resolve_symbols()
        except BackendError as exc:
            # the old offsets are not to be trusted: the stop goes to nCommand looked up again, or nowhere
            self._sym.pop("command", None)
            with contextlib.suppress(pyads.ADSError, RuntimeError):
                command = resolve_symbol(self._conn, "command", self.config.symbols.command)
                if symbol_problem(self.config, "command", command) is None:
                    self._sym["command"] = command
            self._program_id = now
            raise self._latch(f"the PLC program changed ({what}) and no longer fits this backend: {exc}") from None
        self._program_id = now
        if busy:
            raise self._latch(
                f"the PLC program changed while a motion was streaming ({what}): the backend's symbol offsets were "
                "stale, so nothing more was written except the safe stop (to the command symbol looked up again); "
                "open a new backend"
            )

    def _arm(self) -> None:
        """Reset the PLC (drop its buffer, acknowledge a latched safe stop) and allow streaming.

        A PLC that is streaming someone else's motion is not reset: wait until that ends (at rest, or by the PLC's
        heartbeat watchdog if its client died), else refuse.
        """
        deadline = time.monotonic() + self.config.ready_timeout_ms * 1e-3
        while (state := int(self._read_status_raw()["state"])) in (STATE_STREAMING, STATE_STOPPING, STATE_STARTING):
            if time.monotonic() > deadline:
                if state == STATE_STOPPING:
                    raise BackendError(f"{self._where} is still braking after a safe stop; try again")
                raise BackendError(
                    f"{self._where} is streaming a motion from another client; stop that client first (this "
                    "backend resets the PLC's buffer when it opens)"
                )
            time.sleep(0.005)
        base = self._read_u32("write_count")
        cycle0 = int(self._read_status_raw()["cycle"])
        self._write_u32("command", CMD_RESET)
        deadline = time.monotonic() + self.config.ready_timeout_ms * 1e-3
        while True:
            st = self._read_status_raw()
            # the cycle must move twice: once to be sure a whole cycle ran after the reset was written
            ran = (int(st["cycle"]) - cycle0) % _U32 >= 2
            if ran and int(st["state"]) == STATE_IDLE and int(st["read_count"]) == base and int(st["fault"]) == 0:
                break
            if time.monotonic() > deadline:
                raise BackendError(
                    f"{self._where} did not acknowledge the reset within {self.config.ready_timeout_ms:.0f} ms "
                    f"(state {STATE_NAMES.get(int(st['state']), st['state'])}, cycle {int(st['cycle'])}); "
                    "is the PLC task running and MAIN calling FB_MagBotStream?"
                )
            time.sleep(0.002)
        self._write_count = self._read_count = base
        self._executed0 = base
        self._last_seq = None
        self._log_count = self._log_read = int(st["log_count"])
        self._cycle = int(st["cycle"])
        self._status = st
        self._t_progress = time.monotonic()
        self._write_u32("command", CMD_STREAM)
        self._armed = True

    # ------------------------------------------------------------------ raw ADS access
    def _ads(self, what: str, fn: Any, *args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except pyads.ADSError as exc:
            if is_no_answer(exc):
                raise self._latch(
                    f"lost the ADS connection to {self._where} while {what}: {ads_error_text(exc)}; "
                    "the PLC's heartbeat watchdog stops the movers"
                ) from None
            raise self._latch(f"ADS error while {what}: {ads_error_text(exc)}") from None
        except RuntimeError as exc:
            raise self._latch(f"bad ADS answer while {what}: {exc}") from None

    def _read_bytes(self, key: str, offset: int, size: int) -> bytes:
        s = self._sym[key]
        data = self._ads(
            f"reading {s.name}",
            self._conn.read,
            s.index_group,
            s.index_offset + offset,
            ctypes.c_ubyte * size,
            return_ctypes=True,
        )
        return bytes(data)

    def read_imu(self) -> ImuReading:
        """The platform tilt from the PLC's IMU symbol (``[ads.symbols] imu``, ST_MagBotImu).

        The symbol is optional in the contract: it is looked up on the first call. Raises ConfigError when the
        PLC has no such symbol or its layout is wrong, BackendError when the IMU reports itself invalid.
        """
        return self._guarded("reading the IMU", self._read_imu)

    def read_tilt(self) -> TiltReading:
        """:class:`~magbot6d.cell.capabilities.TiltSensor`: the newest sample of the PLC's IMU (:meth:`read_imu`)."""
        reading = self.read_imu()
        return TiltReading(reading.time, reading.tilt, reading.samples)

    def _read_imu(self) -> ImuReading:
        self._check_usable()
        if "imu" not in self._sym:
            name, _size, _type = self.config.optional_symbols()["imu"]
            try:
                symbol = resolve_symbol(self._conn, "imu", name)
            except pyads.ADSError as exc:
                if is_symbol_not_found(exc):
                    raise ConfigError(
                        f"the PLC has no IMU symbol {name!r} ([ads.symbols] imu): wire the platform IMU to the PLC "
                        "and copy its tilt into GVL_MagBot.stImu (plc/CONTRACT.md, 'IMU'), set [ads.symbols] imu to "
                        "where it is, or type the readings in (experiment gear-calibration --imu prompt)"
                    ) from None
                raise self._latch(f"cannot look up PLC symbol {name!r}: {ads_error_text(exc)}") from None
            problem = symbol_problem(self.config, "imu", symbol)
            if problem:
                raise ConfigError(problem)
            self._sym["imu"] = symbol
        raw = np.frombuffer(self._read_bytes("imu", 0, IMU_SIZE), IMU_DTYPE, 1)[0]
        if int(raw["valid"]) != 1:
            raise BackendError(
                f"the PLC's IMU ({self._sym['imu'].name}) reports itself invalid (valid = {int(raw['valid'])}); "
                "check its wiring and EtherCAT state"
            )
        return ImuReading(float(raw["time"]), np.radians(np.asarray(raw["tilt"], float)), int(raw["samples"]))

    def _read_u32(self, key: str) -> int:
        s = self._sym[key]
        return int(
            self._ads(f"reading {s.name}", self._conn.read, s.index_group, s.index_offset, constants.PLCTYPE_UDINT)
        )

    def _write_u32(self, key: str, value: int) -> None:
        s = self._sym[key]
        self._ads(
            f"writing {s.name}", self._conn.write, s.index_group, s.index_offset, value % _U32, constants.PLCTYPE_UDINT
        )

    def _sum_read(self, parts: list[tuple[str, int, int]], what: str) -> bytes:
        """Read (key, byte offset, size) ranges in one request; returns their bytes concatenated."""
        if len(parts) == 1:
            key, offset, size = parts[0]
            return self._read_bytes(key, offset, size)
        requests = (SAdsSumRequest * len(parts))()
        for i, (key, offset, size) in enumerate(parts):
            s = self._sym[key]
            requests[i].iGroup, requests[i].iOffset, requests[i].size = s.index_group, s.index_offset + offset, size
        raw = self._sum_request(constants.ADSIGRP_SUMUP_READ, requests, [key for key, _, _ in parts], what)
        return raw[4 * len(parts) :]

    def _sum_write(self, parts: list[tuple[str, int, bytes]], what: str) -> None:
        """Write (key, byte offset, data) ranges in one request, in order."""
        header = bytearray()
        body = bytearray()
        for key, offset, data in parts:
            s = self._sym[key]
            header += np.array([s.index_group, s.index_offset + offset, len(data)], "<u4").tobytes()
            body += data
        buffer = header + body
        self._sum_request(constants.ADSIGRP_SUMUP_WRITE, buffer, [key for key, _, _ in parts], what)

    def _sum_request(self, group: int, payload: Any, keys: list[str], what: str) -> bytes:
        """One ADS sum request over the symbols ``keys``; raises (latched) on the first part's error.

        Returns the raw reply: one u4 error code per part, then the data (for reads).
        """
        raw = bytes(
            self._ads(
                what,
                self._conn.read_write,
                group,
                len(keys),
                None,
                payload,
                None,
                check_length=False,
            )
        )
        errors = np.frombuffer(raw, "<u4", len(keys))
        if errors.any():
            bad = int(np.argmax(errors != 0))
            raise self._latch(f"ADS error 0x{int(errors[bad]):x} while {what} ({self._sym[keys[bad]].name})")
        return raw

    def _read_status_raw(self) -> np.void:
        """The PLC's status, read together with the program's counters (one request); a changed program is
        handled (:meth:`_program_changed`) before anything else is read or written, and before an error of the
        status read itself is taken for more than a stale offset."""
        parts = (("online_change", 4), ("symbol_version", 1), ("status", STATUS_SIZE))
        requests = (SAdsSumRequest * len(parts))()
        for i, (key, size) in enumerate(parts):
            sym = self._sym[key]
            requests[i].iGroup, requests[i].iOffset, requests[i].size = sym.index_group, sym.index_offset, size
        raw = bytes(
            self._ads(
                "reading the status",
                self._conn.read_write,
                constants.ADSIGRP_SUMUP_READ,
                len(parts),
                None,
                requests,
                None,
                check_length=False,
            )
        )
        errors = np.frombuffer(raw, "<u4", len(parts))
        data = raw[4 * len(parts) :]
        if not errors[0] and not errors[1]:
            now = (int.from_bytes(data[:4], "little"), int(data[4]))
            if now != self._program_id:
                self._program_changed(now)
                return self._read_status_raw()  # with the offsets looked up again
        if errors.any():
            bad = int(np.argmax(errors != 0))
            raise self._latch(
                f"ADS error 0x{int(errors[bad]):x} while reading the status ({self._sym[parts[bad][0]].name})"
            )
        return np.frombuffer(data[5 : 5 + STATUS_SIZE], STATUS_DTYPE, 1)[0]

    # ------------------------------------------------------------------ faults
    def _latch(self, message: str) -> BackendError:
        """Latch a fault: drop the queue, request the safe stop (best effort) and return the error to raise."""
        if self._fault is None:
            self._fault = message
            self._queue.clear()
            self._queued = 0
            self._request_safe_stop()
        return BackendError(message)

    def _request_safe_stop(self) -> None:
        if "command" not in self._sym or self._closed:
            return
        if self._program_id is not None:
            # an online change may have moved nCommand: write the stop where it is now
            with contextlib.suppress(pyads.ADSError, RuntimeError, BackendError):
                if self._read_program_id_quietly() != self._program_id:
                    self._sym["command"] = resolve_symbol(self._conn, "command", self.config.symbols.command)
        s = self._sym["command"]
        # If the connection is gone, the PLC's own heartbeat watchdog stops the movers.
        with contextlib.suppress(pyads.ADSError, RuntimeError):
            self._conn.write(s.index_group, s.index_offset, CMD_STOP, constants.PLCTYPE_UDINT)
        self._armed = False

    def _read_program_id_quietly(self) -> tuple[int, int]:
        """:meth:`_read_program_id` without latching on an ADS error (for the safe-stop path)."""
        requests = (SAdsSumRequest * 2)()
        for i, (key, size) in enumerate((("online_change", 4), ("symbol_version", 1))):
            sym = self._sym[key]
            requests[i].iGroup, requests[i].iOffset, requests[i].size = sym.index_group, sym.index_offset, size
        raw = bytes(self._conn.read_write(constants.ADSIGRP_SUMUP_READ, 2, None, requests, None, check_length=False))
        return int.from_bytes(raw[8:12], "little"), int(raw[12])

    def _check_usable(self) -> None:
        if self._closed:
            raise BackendError("the ADS backend is closed; open a new one")
        if self._fault is not None:
            raise BackendError(
                f"the ADS backend stopped after an error and writes nothing more: {self._fault}; "
                "close it, fix the cause and open a new one"
            )

    # ------------------------------------------------------------------ polling
    def _poll(self) -> np.void:
        """Read the status, run the watchdog, raise on a PLC safe stop; update the counters."""
        st = self._read_status_raw()
        now = time.monotonic()
        cycle = int(st["cycle"])
        read_delta = (int(st["read_count"]) - self._read_count) % _U32
        log_delta = (int(st["log_count"]) - self._log_count) % _U32
        plc_fill = self._write_count - self._read_count
        if read_delta > plc_fill:
            raise self._latch(
                f"the PLC reports {read_delta} more setpoints consumed than were queued "
                f"({plc_fill}); another client is writing to it?"
            )
        fresh = cycle != self._cycle and (plc_fill == 0 or read_delta > 0)
        self._cycle = cycle
        self._read_count += read_delta
        self._log_count += log_delta
        self._status = st
        self.underruns = int(st["underruns"])
        if fresh:
            self._t_progress = now
        elif now - self._t_progress > self.config.watchdog_ms * 1e-3:
            what = "its cycle counter stopped" if plc_fill == 0 else f"it consumed none of {plc_fill} setpoints"
            raise self._latch(
                f"watchdog: no fresh state from {self._where} for {(now - self._t_progress) * 1e3:.0f} ms "
                f"({what}; limit [ads] watchdog_ms = {self.config.watchdog_ms:.0f}); streaming stopped and the "
                "safe stop requested"
            )
        if int(st["state"]) in (STATE_SAFE_STOP, STATE_STOPPING) and self._armed:
            faults = int(st["fault"])
            raise self._latch(
                f"the PLC stopped safely: {describe_faults(faults)} (fault bits 0x{faults:x}, "
                f"underruns {self.underruns}, at setpoint #{self._read_count})"
            )
        return st

    def _heartbeat_part(self, force: bool = False) -> list[tuple[str, int, bytes]]:
        now = time.monotonic()
        if not force and now - self._t_heartbeat < self.config.heartbeat_period_ms * 1e-3:
            return []
        self._t_heartbeat = now
        self._heartbeat = (self._heartbeat + 1) % _U32
        return [("heartbeat", 0, np.uint32(self._heartbeat).tobytes())]

    def _pump(self) -> None:
        """Move queued setpoints into the PLC ring as far as it has room; write the heartbeat if due."""
        n = self.config.buffer_size
        free = n - (self._write_count - self._read_count)
        beat = self._heartbeat_part()
        per_request = self.config.setpoints_per_request
        if free == n and self._queued > 0:
            # an empty ring gets setpoints: the watchdog's time for their consumption starts now (the PLC first
            # starts external setpoint generation on every mover, which takes it a few cycles: STARTING)
            self._t_progress = time.monotonic()
        while free > 0 and self._queued > 0:
            take = min(free, per_request, self._queued)
            records = self._take(take)
            parts: list[tuple[str, int, bytes]] = []
            slot = self._write_count % n
            first = min(take, n - slot)
            parts.append(("setpoints", slot * SETPOINT_SIZE, records[:first].tobytes()))
            if first < take:
                parts.append(("setpoints", 0, records[first:].tobytes()))
            self._write_count += take
            parts.append(("write_count", 0, np.uint32(self._write_count % _U32).tobytes()))
            self._sum_write(parts + beat, "writing setpoints")
            beat = []
            free -= take
        if beat:
            self._sum_write(beat, "writing the heartbeat")

    def _take(self, count: int) -> np.ndarray:
        out = np.empty(count, SETPOINT_DTYPE)
        filled = 0
        while filled < count:
            head = self._queue[0]
            k = min(count - filled, len(head))
            out[filled : filled + k] = head[:k]
            if k == len(head):
                self._queue.popleft()
            else:
                self._queue[0] = head[k:]
            filled += k
        self._queued -= count
        return out

    def _guarded(self, what: str, fn: Any, *args: Any) -> Any:
        """Run a public operation; Ctrl-C requests the safe stop before it propagates."""
        try:
            return fn(*args)
        except KeyboardInterrupt:
            self._interrupt()
            raise

    def _interrupt(self) -> None:
        self._queue.clear()
        self._queued = 0
        self._request_safe_stop()

    # ------------------------------------------------------------------ the Backend protocol
    def current_state(self) -> BackendState:
        return self._guarded("reading the state", self._current_state)

    def _current_state(self) -> BackendState:
        self._check_usable()
        st = self._poll()
        self._pump()
        return self._state_from(st["time"], st["act"], st["set"], st["wrench"], int(st["features"]))

    def _state_from(self, t: Any, act: Any, sp: Any, wrench: Any, features: int) -> BackendState:
        return BackendState(
            time=float(t),
            mover_pose=np.asarray(act, float) * PLC_TO_SI,
            mover_setpoint=np.asarray(sp, float) * PLC_TO_SI,
            mover_wrench=np.array(wrench, float) if features & FEATURE_WRENCH else None,
        )

    def write_setpoints(self, block: SetpointBlock) -> None:
        self._guarded("writing setpoints", self._write_setpoints, block)

    def _write_setpoints(self, block: SetpointBlock) -> None:
        self._check_usable()
        if len(block) == 0:
            return
        if block.wrench_feedforward is not None and not self.config.wrench_feedforward:
            raise BackendError(
                "the XPlanar driver takes no wrench: a block with wrench_feedforward was refused, nothing was sent; "
                "leave it out, or set [ads] wrench_feedforward = true to feed it through the acceleration setpoints"
            )
        records = self.pack(block)
        st = self._poll()
        if not self._armed:
            self._arm()
            st = self._status if self._status is not None else st
        empty = self._queued == 0 and self._write_count == self._read_count
        previous = self._tail if not empty else None
        actual = None if not empty else np.asarray(st["act"], float)
        self.check_records(records, previous=previous, actual=actual)  # the planned motion, before any encoding
        planned_tail = records[-1].copy()  # the next chunk's steps are checked against the plan, not the encoding
        if block.wrench_feedforward is not None:
            records["acc"] = self._encode(block, block.wrench_feedforward) * SI_TO_PLC
        seq0 = self._write_count + self._queued
        records["seq"] = (np.arange(seq0 + 1, seq0 + 1 + len(records)) % _U32).astype("<u4")
        self._queue.append(records)
        self._queued += len(records)
        self._tail = planned_tail
        self._pump()

    def buffer_status(self) -> BufferStatus:
        """Fill level and state of the PLC ring (reads the PLC, moves queued setpoints on)."""
        status: BufferStatus = self._guarded("reading the buffer status", self._buffer_status)
        return status

    def _buffer_status(self) -> BufferStatus:
        self._check_usable()
        st = self._poll()
        self._pump()
        fill = self._write_count - self._read_count
        faults = int(st["fault"])
        return BufferStatus(
            plc_state=STATE_NAMES.get(int(st["state"]), str(int(st["state"]))),
            faults=describe_faults(faults),
            fault_bits=faults,
            plc_fill=fill,
            plc_free=self.config.buffer_size - fill,
            host_queued=self._queued,
            executed=self._read_count - self._executed0,
            underruns=int(st["underruns"]),
            cycle=int(st["cycle"]),
            heartbeat=int(st["heartbeat_echo"]),
        )

    def pending(self) -> int:
        return int(self._guarded("reading the fill level", self._pending))

    def _pending(self) -> int:
        self._check_usable()
        self._poll()
        self._pump()
        return self._queued + (self._write_count - self._read_count)

    def read_states(self) -> list[BackendState]:
        return list(self._guarded("reading states", self._read_states))

    def _read_states(self) -> list[BackendState]:
        self._check_usable()
        try:
            st = self._poll()
        except BackendError:
            self.fault_states = self._drain_quietly()
            raise
        del st
        states = self._drain()
        self._pump()
        return states

    def _drain_quietly(self) -> list[BackendState]:
        try:
            return self._drain()
        except BackendError:
            return []

    def _drain(self) -> list[BackendState]:
        m = self.config.log_size
        new = self._log_count - self._log_read
        if new <= 0:
            return []
        if new > m:
            lost = new - m
            self._log_read = self._log_count
            raise self._latch(
                f"the PLC state log overflowed: {lost} cycles lost; call read_states at least every "
                f"{m * self._dt:.3f} s or enlarge the log ([ads] log_size, GVL_MagBot.cLogSize)"
            )
        raw = bytearray()
        start = self._log_read
        per_request = self.config.states_per_request
        while start < self._log_count:
            take = min(per_request, self._log_count - start)
            slot = start % m
            first = min(take, m - slot)
            parts = [("state_log", slot * STATE_SIZE, first * STATE_SIZE)]
            if first < take:
                parts.append(("state_log", 0, (take - first) * STATE_SIZE))
            raw += self._sum_read(parts, "reading the state log")
            start += take
        entries = np.frombuffer(bytes(raw), STATE_DTYPE)
        first_seq = int(entries["seq"][0]) if self._last_seq is None else (self._last_seq + 1) % _U32
        expected = (np.arange(len(entries)) + first_seq) % _U32
        if not np.array_equal(entries["seq"].astype(np.int64), expected):
            bad = int(np.argmax(entries["seq"].astype(np.int64) != expected))
            raise self._latch(f"the PLC state log has a gap at entry {bad} (setpoint #{int(entries['seq'][bad])})")
        self._log_read = self._log_count
        self._last_seq = int(entries["seq"][-1])
        features = int(self._status["features"]) if self._status is not None else 0
        act = entries["act"] * PLC_TO_SI
        sp = entries["set"] * PLC_TO_SI
        wrench = entries["wrench"] if features & FEATURE_WRENCH else None
        return [
            BackendState(
                time=float(entries["time"][i]),
                mover_pose=act[i],
                mover_setpoint=sp[i],
                mover_wrench=None if wrench is None else np.array(wrench[i]),
            )
            for i in range(len(entries))
        ]

    def stop(self) -> None:
        """Drop the queue and request the PLC's safe stop (the driver brakes the movers); never raises."""
        self._interrupt()
        self._tail = None

    def close(self) -> None:
        if self._closed:
            return
        if self._fault is None and (self._queued or self._write_count != self._read_count):
            self._interrupt()
        self._close_connection()

    def _close_connection(self) -> None:
        self._closed = True
        with contextlib.suppress(pyads.ADSError, RuntimeError, OSError):
            self._conn.close()

    def __enter__(self) -> AdsBackend:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        if exc_type is not None:
            self.stop()
        self.close()

    # ------------------------------------------------------------------ packing and checks
    def prepare(self, block: SetpointBlock) -> SetpointBlock:
        """A whole motion before it is streamed (:func:`magbot6d.motion.run.stream` calls it once): with
        ``[ads] wrench_feedforward``, fill ``wrench_feedforward`` with the MagBot's dynamic load on the rows with the
        MagBot on (:func:`magbot6d.motion.feedforward.dynamic_load`, the simulation's model of this plant), which
        :meth:`write_setpoints` then sends through the acceleration setpoints. Otherwise, or when the block carries
        a wrench already, the block as it is. Callers of :meth:`write_setpoints` who stream by hand call it first.
        """
        if not self.config.wrench_feedforward or block.wrench_feedforward is not None or len(block) == 0:
            return block
        if not block.is_coupled().any():
            return block
        if self._dynamics is None:
            try:
                from magbot6d.sim.dynamics import MagBotDynamics
            except ImportError as exc:  # pragma: no cover - depends on the installed extras
                raise ConfigError(
                    f"[ads] wrench_feedforward needs the MagBot model (MuJoCo): pip install 'magbot6d[sim]' ({exc})"
                ) from None
            self._dynamics = MagBotDynamics.from_plant(self.plant)
        from dataclasses import replace

        from magbot6d.motion.feedforward import dynamic_load

        assert self.config.drive_kffa is not None  # AdsConfig refuses wrench_feedforward without it
        return replace(block, wrench_feedforward=dynamic_load(block, self._dynamics, self.config.drive_kffa))

    def _encode(self, block: SetpointBlock, wrench: FloatArray) -> FloatArray:
        """The acceleration setpoints that carry ``wrench`` (SI); BackendError if the wrench is more than the
        movers' controllers can apply (then no feed-forward is sensible and nothing is sent)."""
        from magbot6d.control.gains import force_limits
        from magbot6d.motion.feedforward import wrench_as_acceleration

        assert self.config.drive_kffa is not None
        if self._force_limits is None:
            limits = force_limits(self.plant)
            self._force_limits = np.array([limits[a] for a in ("x", "y", "z", "alpha", "beta", "gamma")])
        excess = np.abs(wrench) / self._force_limits[None, None, :]
        if (excess > 1.0).any():
            i, j, k = (int(v) for v in np.argwhere(excess > 1.0)[0])
            raise BackendError(
                f"setpoint {i} (t = {float(block.time[i]):.4f} s) refused, nothing was sent: the feed-forward wrench "
                f"on mover{j + 1} axis {'xyzabc'[k]} is {abs(float(wrench[i, j, k])):.3g} N or Nm, beyond the "
                f"controller's {float(self._force_limits[k]):.3g}; slow the motion down"
            )
        return wrench_as_acceleration(block, wrench, self.config.drive_kffa)

    def pack(self, block: SetpointBlock) -> np.ndarray:
        """Setpoint records in PLC units (mm, deg), seq not yet set."""
        records = np.zeros(len(block), SETPOINT_DTYPE)
        records["time"] = block.time
        records["pos"] = block.position * SI_TO_PLC
        records["vel"] = block.velocity * SI_TO_PLC
        records["acc"] = block.acceleration * SI_TO_PLC
        at_rest = np.all(np.abs(records["vel"]) <= self.config.rest_velocity_mm_s, axis=(1, 2))
        detached = ~block.is_coupled()
        records["flags"] = (np.where(at_rest, FLAG_REST, 0) | np.where(detached, FLAG_DETACHED, 0)).astype("<u4")
        return records

    def check_records(
        self, records: np.ndarray, *, previous: np.void | None = None, actual: FloatArray | None = None
    ) -> None:
        """Raise BackendError if the setpoints break a mover limit (see the module docstring); PLC units in."""
        check_setpoints(records, self.plant, self.config, self._kin, previous=previous, actual=actual)


def check_setpoints(
    records: np.ndarray,
    plant: Plant,
    config: AdsConfig,
    kin: Kinematics | None = None,
    *,
    previous: np.void | None = None,
    actual: FloatArray | None = None,
) -> None:
    """The one guard (:func:`magbot6d.motion.guard.check_plan`) on packed records (PLC units: mm, deg), as
    :class:`AdsBackend` runs it on every chunk before it is queued: every row, joined to the ``previous`` record
    queued, and the first row against the movers' ``actual`` pose when the ring is empty. Rows flagged
    :data:`FLAG_DETACHED` are movers without the MagBot (docking): checked as movers alone, not as a MagBot pose.

    Raises BackendError naming the row (``setpoint i``), its time and the guard's message; nothing is sent.
    """
    from magbot6d.cell.plan import Plan
    from magbot6d.motion.guard import check_plan

    del kin  # the guard builds its own kinematics of the plant
    if len(records) == 0:
        return
    pos = np.asarray(records["pos"], float) * PLC_TO_SI
    vel = np.asarray(records["vel"], float) * PLC_TO_SI
    acc = np.asarray(records["acc"], float) * PLC_TO_SI
    # the PLC executes one record per cycle whatever time it carries: the guard checks that timing
    t = np.asarray(float(records["time"][0]) + config.cycle_period * np.arange(len(records)), dtype=np.float64)
    coupled = ((records["flags"] & FLAG_DETACHED) == 0).reshape(-1, 1)

    def fail(message: str, when: float | None) -> BackendError:
        index = 0 if when is None else round((when - float(t[0])) / config.cycle_period)
        index = min(max(index, 0), len(t) - 1)
        return BackendError(
            f"setpoint {index} (t = {float(records['time'][index]):.4f} s) refused, nothing was sent: {message}"
        )

    try:
        plan = Plan(t, pos, vel, acc, np.array([[0, 1]]), coupled, name="ADS chunk")
        prev = None
        if previous is not None:
            prev = tuple(np.asarray(previous[key], float) * PLC_TO_SI for key in ("pos", "vel", "acc"))
        check_plan(
            plan,
            plant,
            previous=prev,  # type: ignore[arg-type]
            period=config.cycle_period,
            start_actual=None if actual is None else np.asarray(actual, float) * PLC_TO_SI,
            start_tolerance=config.start_tolerance_mm * 1e-3 + plant.mover.velocity_max * config.cycle_period,
            start_yaw_tolerance=math.radians(config.start_tolerance_deg)
            + plant.mover.yaw_velocity_max * config.cycle_period,
        )
    except GuardViolation as exc:
        raise fail(str(exc.cause), exc.time) from None
    except (OutOfWorkspace, ConfigError) as exc:
        raise fail(str(exc), None) from None


def open_ads_backend(
    plc: str | None = None, ip: str | None = None, plant: Plant | None = None, plant_path: str | None = None
) -> AdsBackend:
    """The CLI's ``--backend ads --plc AMS_NET_ID [--ip ADDRESS] [--plant FILE]``: config from the plant TOML."""
    from magbot6d.backends.ads_config import load_ads_config

    return AdsBackend(plc, ip, plant=plant or LAB_PLANT, config=load_ads_config(plant_path))
