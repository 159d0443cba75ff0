"""The ADS transport under :class:`~magbot6d.backends.ads.AdsBackend`: the connection to the PLC and raw access.

Opening (connect, ADS state RUN, resolve and check the contract symbols and the contract version, the reset
handshake that arms streaming), reads and writes of the resolved symbols (single and ADS sum requests; the status
read notices an online change or a new download and resolves the symbols again; the optional IMU symbol) and the
fault latch (drop the queue, request the PLC's safe stop, write nothing more; Ctrl-C requests the stop too).
Streaming itself - the ring buffer, the watchdog, the state log - is :class:`~magbot6d.backends.ads.AdsBackend`,
which sets up the streaming state declared on :class:`AdsTransport`.
"""

from __future__ import annotations

import contextlib
import ctypes
import sys
import time
from collections import deque
from typing import Any

import numpy as np

try:
    import pyads
    from pyads import constants
    from pyads.structs import SAdsSumRequest
except ImportError as _exc:  # pragma: no cover - depends on the installation
    raise ImportError(
        f"the ADS backend needs pyads ({_exc}); install it with: pip install 'magbot6d[hardware]'"
    ) from None

from magbot6d.backends.ads_config import (
    CMD_RESET,
    CMD_STOP,
    CMD_STREAM,
    IMU_DTYPE,
    IMU_SIZE,
    PLC_CONTRACT_VERSION,
    STATE_IDLE,
    STATE_NAMES,
    STATE_STARTING,
    STATE_STOPPING,
    STATE_STREAMING,
    AdsConfig,
    check_net_id,
)
from magbot6d.backends.ads_symbols import (
    ADSIGRP_SYM_VERSION,
    ImuReading,
    ResolvedSymbol,
    ads_error_text,
    is_no_answer,
    is_symbol_not_found,
    resolve_symbol,
    symbol_problem,
)
from magbot6d.cell.capabilities import TiltReading
from magbot6d.errors import BackendError, ConfigError

_U32 = 1 << 32
"""The PLC's counters are UDINT: they wrap at 2^32."""


class AdsTransport:
    """The connection to a TwinCAT PLC speaking the magbot6d contract, and raw access to its symbols.

    Constructing connects nothing: :meth:`_open` does (the subclass calls it once its streaming state is set).
    After a latched fault (:meth:`_latch`) only the safe-stop request is written.
    """

    # streaming state: set up by AdsBackend, armed by the reset handshake (_arm), dropped by the fault latch
    _queue: deque[np.ndarray]
    """Setpoint records accepted, not yet written to the ring (PLC units)."""
    _queued: int
    _write_count: int
    _read_count: int
    _log_count: int
    _log_read: int
    _executed0: int
    _last_seq: int | None
    _cycle: int
    _status: np.void | None
    _t_progress: float
    _armed: bool

    def __init__(self, plc: str | None, ip: str | None, config: AdsConfig | None) -> None:
        self.config = config or AdsConfig()
        net_id = plc if plc is not None else self.config.ams_net_id
        if net_id is None:
            raise ConfigError("no PLC given: pass --plc AMS_NET_ID or set [ads] ams_net_id in the plant TOML")
        self.net_id = check_net_id(net_id, "--plc")
        self.ip = ip if ip is not None else self.config.ip
        self._conn = pyads.Connection(self.net_id, self.config.port, self.ip)
        self._where = f"PLC {self.net_id} port {self.config.port}" + (f" at {self.ip}" if self.ip else "")
        self._fault: str | None = None
        self._closed = False
        self._sym: dict[str, ResolvedSymbol] = {}
        self._program_id: tuple[int, int] | None = None  # (online change count, symbol version) at resolution

    # ------------------------------------------------------------------ properties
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
        self._connect()
        self._arm()

    def _connect(self) -> None:
        """Connect, check the PLC runs, resolve the symbols and read the program's counters: reads only (a
        read-only client such as the viewer's mirror stops here; :meth:`_open` then arms streaming)."""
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

    def _resolve_symbols(self) -> None:
        """Look every contract symbol up (index group, offset, size, type), check it, the contract version and the
        PLC's number of movers (before the sizes that depend on it)."""
        cfg = self.config
        resolved: dict[str, ResolvedSymbol] = {}
        self._sym = resolved  # filled as the symbols resolve: the version and the movers are read on the way
        expected = cfg.expected_symbols()
        for key in ("version", "movers", *(k for k in expected if k not in ("version", "movers"))):
            name = expected[key][0]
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
            if key == "version":
                version = self._read_u32("version")
                if version != PLC_CONTRACT_VERSION:
                    raise BackendError(
                        f"the PLC program speaks contract version {version}, this magbot6d speaks "
                        f"{PLC_CONTRACT_VERSION}; download the PLC project shipped with this magbot6d (plc/)"
                    )
            elif key == "movers":
                movers = self._read_u32("movers")
                if movers != cfg.movers:
                    raise BackendError(
                        f"the PLC program drives {movers} movers per cycle (GVL_MagBot.cMovers), this cell has "
                        f"{cfg.movers}; set cMovers to {cfg.movers} in plc/GVL_MagBot.st (and MAIN.aXpuMover) and "
                        f"download it, or open the backend for a cell of {movers} movers ([ads] movers)"
                    )
        # the PLC's symbol version: +1 with every download of a program (ADSIGRP_SYM_VERSION, 1 byte)
        resolved["symbol_version"] = ResolvedSymbol(
            "symbol_version", "<ADS symbol version>", ADSIGRP_SYM_VERSION, 0, 1, "USINT"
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

    def _close_connection(self) -> None:
        self._closed = True
        with contextlib.suppress(pyads.ADSError, RuntimeError, OSError):
            self._conn.close()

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
        parts = (("online_change", 4), ("symbol_version", 1), ("status", self.config.layout.status_size))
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
        layout = self.config.layout
        return np.frombuffer(data[5 : 5 + layout.status_size], layout.status, 1)[0]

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
