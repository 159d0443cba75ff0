"""A small TwinCAT PLC emulator on top of :class:`pyads.testserver.AdsTestServer`, for tests and benchmarks.

It speaks the real AMS/ADS protocol on loopback (the client is pyads' native AdsLib, unchanged) and runs, in a
thread at the cycle rate, the same state machine as ``plc/FB_MagBotStream.st``: consume one setpoint per cycle
from the ring buffer, echo the set pose as the actual pose, log every executed cycle, watch the heartbeat, stop
safely on underrun, lost heartbeat, bad sequence number or a stop request.

Two things of the stock pyads 3.6.0 test server are replaced, because they are not what a PLC does:

* ``AdsClientConnection.run`` reads one ``recv(4096)`` per request, so any request above about 4 kB is cut and
  its remainder parsed as garbage; here the connection reassembles AMS/TCP frames by their length header.
* ``AdvancedHandler`` raises ``KeyError`` inside the server thread for an unknown symbol (the client only sees a
  timeout, and the connection thread dies) and lets a write replace a variable's whole value whatever its size;
  here the handler answers with TwinCAT's error codes (0x710 symbol not found, 0x705 invalid size, ...) and
  serves symbols as ranges of one process image, addressed by index group 0x4040 and byte offset, as TwinCAT
  does (so writing ``k`` setpoints at ``offset + slot * 304`` works as on the real PLC).

Ways to make it misbehave: :meth:`PlcEmulator.freeze` (the PLC task stops, ADS still answers) and
:meth:`PlcEmulator.mute` (ADS stops answering). Every emulator stops by itself after ``lifetime_s``.
"""

from __future__ import annotations

import contextlib
import itertools
import math
import select
import socket
import struct
import threading
import time
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Protocol

import numpy as np
from pyads import constants
from pyads.testserver import AdsTestServer, AmsPacket, AmsResponseData
from pyads.testserver.handler import AbstractHandler
from pyads.testserver.testserver import AdsClientConnection

from magbot6d.backends.ads_config import (
    CMD_RESET,
    CMD_STOP,
    CMD_STREAM,
    FAULT_DRIVER,
    FAULT_HEARTBEAT,
    FAULT_OVERFLOW,
    FAULT_SEQUENCE,
    FAULT_SETPOINT,
    FAULT_STOP_REQUEST,
    FAULT_UNDERRUN,
    FEATURE_WRENCH,
    FLAG_REST,
    IMU_DTYPE,
    IMU_SIZE,
    PLC_CONTRACT_VERSION,
    PLC_FINITE_LIMIT,
    PLC_LIMIT_MARGIN,
    PLC_MAX_RAMP_TIME,
    PLC_MAX_VELOCITY_DEG_S,
    PLC_MAX_VELOCITY_MM_S,
    PLC_START_TOLERANCE_DEG,
    PLC_START_TOLERANCE_MM,
    PLC_TO_SI,
    SETPOINT_DTYPE,
    SETPOINT_SIZE,
    SI_TO_PLC,
    STATE_DTYPE,
    STATE_IDLE,
    STATE_SAFE_STOP,
    STATE_SIZE,
    STATE_STARTING,
    STATE_STOPPING,
    STATE_STREAMING,
    STATUS_DTYPE,
    STATUS_SIZE,
    STOP_DECEL_DEG_S2,
    STOP_DECEL_MM_S2,
    AdsConfig,
)
from magbot6d.backends.base import FloatArray, SetpointBlock
from magbot6d.control.gains import STANDARD_GRAVITY
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics

INDEX_GROUP_PLC_MEMORY = 0x4040
"""TwinCAT 3 PLC memory area (what ADSIGRP_SYM_INFOBYNAMEEX reports for PLC variables)."""

ADSERR_NOERR = 0
ADSERR_DEVICE_SRVNOTSUPP = 0x701
ADSERR_DEVICE_INVALIDGRP = 0x702
ADSERR_DEVICE_INVALIDOFFSET = 0x703
ADSERR_DEVICE_INVALIDSIZE = 0x705
ADSERR_DEVICE_SYMBOLNOTFOUND = 0x710
ADSERR_DEVICE_NOTIFYHNDINVALID = 0x714

ADSIGRP_SYM_VERSION = 0xF008
"""The PLC's symbol version (1 byte), +1 with every download of a program (:meth:`PlcEmulator.download`)."""
DRIVER_ERROR_BRAKED = 0x4E02
"""The emulated driver's error code after a cycle without a setpoint (the movers braked on their own)."""
DRIVER_ERROR_PLANT = 0x4E03
"""The emulated driver's error code when the plant model failed."""

_U32 = 1 << 32
_net_ids = itertools.count(1)


class PlantModel(Protocol):
    """What the emulated PLC drives: the movers (and whatever rides on them), one PLC cycle per call. SI units."""

    def execute(
        self, position: FloatArray, velocity: FloatArray, acceleration: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray | None]:
        """Apply one cycle's setpoints ((2, 6) each) for ``period`` s; return the actual mover poses (2, 6) and the
        controllers' wrenches (2, 6) (N, Nm; None where the model has none) that the PLC reads in this cycle (a
        physical plant: its state at the start of the cycle). Called every cycle, also while the movers hold (the
        last setpoint with zero rates)."""
        ...

    def imu(self) -> FloatArray | None:
        """Platform alpha, beta (rad) as an IMU on the platform would read them, or None (no IMU)."""
        ...


class EchoModel:
    """The default plant: ideal movers that are at their setpoint in the cycle it is sent (no lag), with a constant
    load on z (each mover's weight plus half the platform's), no IMU. Physics: :mod:`magbot6d.backends.sim_plant`."""

    load_z: float = STANDARD_GRAVITY * (LAB_PLANT.mover.mass + 0.5 * LAB_PLANT.platform.mass)
    """Controller z force per mover (its own weight and half the lab MagBot's), N."""

    def execute(
        self, position: FloatArray, velocity: FloatArray, acceleration: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray | None]:
        wrench = np.zeros((2, 6))
        wrench[:, 2] = self.load_z
        return np.array(position, dtype=float), wrench

    def imu(self) -> FloatArray | None:
        return None


@dataclass
class PlcSymbol:
    """One variable of the emulated PLC: a byte range of the process image."""

    name: str
    offset: int
    size: int
    ads_type: int
    type_name: str

    def info_entry(self) -> bytes:
        """ADSIGRP_SYM_INFOBYNAMEEX answer in TwinCAT's layout (strings NUL-terminated)."""
        name, type_name, comment = self.name.encode(), self.type_name.encode(), b""
        body = name + b"\0" + type_name + b"\0" + comment + b"\0"
        length = 30 + len(body)
        return (
            struct.pack(
                "<IIIIIIHHH",
                length,
                INDEX_GROUP_PLC_MEMORY,
                self.offset,
                self.size,
                self.ads_type,
                8,
                len(name),
                len(type_name),
                len(comment),
            )
            + body
        )


class PlcMemory:
    """The process image and its symbol table; every access holds :attr:`lock`."""

    def __init__(self) -> None:
        self.image = bytearray()
        self.symbols: dict[str, PlcSymbol] = {}
        self.lock = threading.RLock()
        self.handles: dict[int, PlcSymbol] = {}
        self._next_handle = itertools.count(0x1000)
        self.writes: list[tuple[float, str, int]] = []
        """(time, symbol, size) of every write through ADS, newest last (bounded to the last 10000)."""
        self.symbol_version = 1
        """What ADSIGRP_SYM_VERSION reports."""

    def relocate(self, shift: int, keep: tuple[str, ...] = ()) -> None:
        """Move every variable but those named in ``keep`` ``shift`` bytes up, with its value (what an online change
        may do to the program's memory layout). An access at a variable's old offset now reaches another one."""
        image = bytearray(len(self.image) + shift)
        for symbol in self.symbols.values():
            data = self.image[symbol.offset : symbol.offset + symbol.size]
            if symbol.name.lower() not in keep:
                symbol.offset += shift
            image[symbol.offset : symbol.offset + symbol.size] = data
        self.image[:] = image

    def add(self, name: str, size: int, ads_type: int, type_name: str) -> PlcSymbol:
        offset = (len(self.image) + 7) // 8 * 8
        self.image.extend(bytes(offset + size - len(self.image)))
        symbol = PlcSymbol(name, offset, size, ads_type, type_name)
        self.symbols[name.lower()] = symbol  # TwinCAT symbol names are case-insensitive
        return symbol

    def find(self, name: str) -> PlcSymbol | None:
        return self.symbols.get(name.strip("\0").strip().lower())

    def symbol_at(self, offset: int) -> PlcSymbol | None:
        for symbol in self.symbols.values():
            if symbol.offset <= offset < symbol.offset + symbol.size:
                return symbol
        return None

    def handle_for(self, symbol: PlcSymbol) -> int:
        handle = next(self._next_handle)
        self.handles[handle] = symbol
        return handle

    def view(self, symbol: PlcSymbol) -> memoryview:
        return memoryview(self.image)[symbol.offset : symbol.offset + symbol.size]

    def check_range(self, index_group: int, offset: int, size: int) -> int:
        """ADS error code for an access to (index_group, offset, size); 0 if it lies inside one symbol."""
        if index_group != INDEX_GROUP_PLC_MEMORY:
            return ADSERR_DEVICE_INVALIDGRP
        symbol = self.symbol_at(offset)
        if symbol is None:
            return ADSERR_DEVICE_INVALIDOFFSET
        if offset + size > symbol.offset + symbol.size:
            return ADSERR_DEVICE_INVALIDSIZE
        return ADSERR_NOERR

    def record_write(self, offset: int, size: int) -> None:
        symbol = self.symbol_at(offset)
        self.writes.append((time.monotonic(), symbol.name if symbol else "?", size))
        if len(self.writes) > 10000:
            del self.writes[:5000]


class EmulatedPlcHandler(AbstractHandler):
    """ADS requests served from a :class:`PlcMemory`, with TwinCAT's error codes; can be muted."""

    def __init__(self, memory: PlcMemory) -> None:
        self.memory = memory
        self.muted = False
        self.requests = 0

    def handle_request(self, request: AmsPacket) -> AmsResponseData | None:
        if self.muted:
            return None
        self.requests += 1
        header = request.ams_header
        command = struct.unpack("<H", header.command_id)[0]
        state = struct.pack("<H", struct.unpack("<H", header.state_flags)[0] | 0x0001)
        with self.memory.lock:
            payload = self._dispatch(command, header.data)
        return AmsResponseData(state, b"\0\0\0\0", payload)

    def _dispatch(self, command: int, data: bytes) -> bytes:
        if command == constants.ADSCOMMAND_READDEVICEINFO:
            return struct.pack("<IBBH", 0, 3, 1, 4026) + b"magbot6d-emu".ljust(16, b"\0")
        if command == constants.ADSCOMMAND_READSTATE:
            return struct.pack("<IHH", 0, constants.ADSSTATE_RUN, 0)
        if command == constants.ADSCOMMAND_WRITECTRL:
            return struct.pack("<I", 0)
        if command == constants.ADSCOMMAND_READ:
            group, offset, size = struct.unpack_from("<III", data)
            err, value = self._read(group, offset, size)
            return struct.pack("<II", err, len(value)) + value
        if command == constants.ADSCOMMAND_WRITE:
            group, offset, size = struct.unpack_from("<III", data)
            return struct.pack("<I", self._write(group, offset, bytes(data[12 : 12 + size])))
        if command == constants.ADSCOMMAND_READWRITE:
            group, offset, read_size, write_size = struct.unpack_from("<IIII", data)
            err, value = self._read_write(group, offset, read_size, bytes(data[16 : 16 + write_size]))
            return struct.pack("<II", err, len(value)) + value
        return struct.pack("<I", ADSERR_DEVICE_SRVNOTSUPP)

    def _read(self, group: int, offset: int, size: int) -> tuple[int, bytes]:
        m = self.memory
        if group == ADSIGRP_SYM_VERSION:
            return (0, bytes([m.symbol_version & 0xFF])) if size == 1 else (ADSERR_DEVICE_INVALIDSIZE, b"")
        if group == constants.ADSIGRP_SYM_VALBYHND:
            symbol = m.handles.get(offset)
            if symbol is None:
                return ADSERR_DEVICE_NOTIFYHNDINVALID, b""
            if size > symbol.size:
                return ADSERR_DEVICE_INVALIDSIZE, b""
            group, offset = INDEX_GROUP_PLC_MEMORY, symbol.offset
        err = m.check_range(group, offset, size)
        if err:
            return err, b""
        return 0, bytes(m.image[offset : offset + size])

    def _write(self, group: int, offset: int, value: bytes) -> int:
        m = self.memory
        if group == constants.ADSIGRP_SYM_RELEASEHND:
            handle = struct.unpack("<I", value[:4])[0] if len(value) >= 4 else -1
            return 0 if m.handles.pop(handle, None) is not None else ADSERR_DEVICE_NOTIFYHNDINVALID
        if group == constants.ADSIGRP_SYM_VALBYHND:
            symbol = m.handles.get(offset)
            if symbol is None:
                return ADSERR_DEVICE_NOTIFYHNDINVALID
            if len(value) > symbol.size:
                return ADSERR_DEVICE_INVALIDSIZE
            group, offset = INDEX_GROUP_PLC_MEMORY, symbol.offset
        err = m.check_range(group, offset, len(value))
        if err:
            return err
        m.image[offset : offset + len(value)] = value
        m.record_write(offset, len(value))
        return 0

    def _read_write(self, group: int, offset: int, read_size: int, value: bytes) -> tuple[int, bytes]:
        m = self.memory
        if group in (constants.ADSIGRP_SYM_HNDBYNAME, constants.ADSIGRP_SYM_INFOBYNAMEEX):
            symbol = m.find(value.decode("windows-1252", "replace"))
            if symbol is None:
                return ADSERR_DEVICE_SYMBOLNOTFOUND, b""
            if group == constants.ADSIGRP_SYM_HNDBYNAME:
                return 0, struct.pack("<I", m.handle_for(symbol))
            return 0, symbol.info_entry()[:read_size]
        if group == constants.ADSIGRP_SUMUP_READ:
            requests = [struct.unpack_from("<III", value, 12 * i) for i in range(offset)]
            errors, blobs = [], []
            for g, o, n in requests:
                err, blob = self._read(g, o, n)
                errors.append(err)
                blobs.append(blob if not err else bytes(n))
            return 0, struct.pack(f"<{len(errors)}I", *errors) + b"".join(blobs)
        if group == constants.ADSIGRP_SUMUP_WRITE:
            requests = [struct.unpack_from("<III", value, 12 * i) for i in range(offset)]
            position = 12 * offset
            errors = []
            for g, o, n in requests:
                errors.append(self._write(g, o, value[position : position + n]))
                position += n
            return 0, struct.pack(f"<{len(errors)}I", *errors)
        return ADSERR_DEVICE_SRVNOTSUPP, b""


class _FramedConnection(AdsClientConnection):
    """One client connection that reassembles AMS/TCP frames by their length (any request size)."""

    def run(self) -> None:
        self._run = True
        buffer = bytearray()
        while self._run and self.server._run:
            try:
                ready, _, _ = select.select([self.client], [], [], 0.05)
                if not ready:
                    continue
                chunk = self.client.recv(1 << 16)
            except (OSError, ValueError):
                break
            if not chunk:
                break
            buffer += chunk
            while len(buffer) >= 6:
                length = struct.unpack_from("<I", buffer, 2)[0]
                if len(buffer) < 6 + length:
                    break
                frame = bytes(buffer[: 6 + length])
                del buffer[: 6 + length]
                if len(frame) < 38:
                    continue
                request = self.construct_request(frame)
                response = self.handler.handle_request(request)
                if isinstance(response, AmsResponseData):
                    try:
                        self.client.sendall(self.construct_response(response, request))
                    except OSError:
                        self._run = False
                        break
        self._run = False
        with contextlib.suppress(OSError):
            self.client.close()


class _FramedServer(AdsTestServer):
    """AdsTestServer whose client connections are :class:`_FramedConnection` and keep no request history."""

    def start(self) -> None:
        # Listen before the thread runs: the stock server listens inside run(), so a client that connects right
        # after start() can be refused.
        self.server.listen(5)
        super().start()

    def run(self) -> None:
        self._run = True
        while self._run:
            try:
                ready, _, _ = select.select([self.server], [], [], 0.05)
            except (OSError, ValueError):
                break
            if not ready:
                continue
            try:
                client, address = self.server.accept()
            except OSError:
                continue
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            connection = _FramedConnection(handler=self.handler, client=client, address=address, server=self)
            connection.daemon = True
            connection.start()
            self.clients.append(connection)

    clients: list[AdsClientConnection]

    def stop(self) -> None:
        self._run = False
        for client in list(self.clients):
            client._run = False
        for client in list(self.clients):
            client.join(timeout=1.0)
        self.clients = []
        self.server.close()


class PlcEmulator:
    """An emulated TwinCAT PLC running the magbot6d contract, reachable over ADS on 127.0.0.1.

    Args:
        config: the contract to serve (symbol names, buffer and log sizes, cycle time).
        initial_pose: (2, 6) initial actual mover poses, m and rad (default: movers 300 mm apart, 1 mm high).
        heartbeat_timeout_s: PLC-side heartbeat timeout while streaming (GVL_MagBot.cHeartbeatTimeout).
        version: the contract version the emulated program reports.
        wrench: whether the PLC exposes controller wrenches (what ``model`` returns; the stock model: a constant
            weight load per mover).
        model: the plant the emulated PLC drives (default :class:`EchoModel`); ``self.model`` may be changed by
            a test while the emulator runs (under ``self.memory.lock``).
        imu: serve the optional IMU symbol (``[ads.symbols] imu``, ST_MagBotImu) with ``model.imu()`` each cycle.
        engine: ``"python"`` (default): this module's twin of FB_MagBotStream, in real time; ``"st"``: the shipped
            Structured Text itself, executed by :mod:`magbot6d.plc.interpreter` against stubs of the TF5430 movers
            (needs the ``plc`` extra; a few ms a cycle, so slower than real time: for functional tests).
        lifetime_s: the emulator and its server stop by themselves after this long.
        symbol_overrides: symbol name -> (size, type name) to serve a deliberately wrong map (tests).
    """

    def __init__(
        self,
        config: AdsConfig | None = None,
        *,
        initial_pose: Any = None,
        heartbeat_timeout_s: float = 0.2,
        version: int = PLC_CONTRACT_VERSION,
        wrench: bool = True,
        lifetime_s: float = 120.0,
        symbol_overrides: dict[str, tuple[int, str]] | None = None,
        omit_symbols: tuple[str, ...] = (),
        model: PlantModel | None = None,
        imu: bool = False,
        engine: str = "python",
    ) -> None:
        self.config = config or AdsConfig()
        self.cycle_period = self.config.cycle_period
        self.heartbeat_timeout_cycles = max(1, round(heartbeat_timeout_s / self.cycle_period))
        self.lifetime_s = lifetime_s
        self.wrench = wrench
        self.memory = PlcMemory()
        self.handler = EmulatedPlcHandler(self.memory)
        overrides = symbol_overrides or {}
        self._sym = {}
        expected = self.config.expected_symbols()
        # TwinCAT's system info first: below the program's variables (online_change() moves only those)
        order = ["online_change", *(key for key in expected if key != "online_change")]
        for key in order:
            name, size, type_name = expected[key]
            size, type_name = overrides.get(key, (size, type_name))
            ads_type = constants.ADST_UINT32 if type_name == "UDINT" else constants.ADST_BIGTYPE
            if key in omit_symbols:
                continue
            self._sym[key] = self.memory.add(name, size, ads_type, type_name)
        if imu:
            name, size, type_name = self.config.optional_symbols()["imu"]
            size, type_name = overrides.get("imu", (size, type_name))
            self._sym["imu"] = self.memory.add(name, size, constants.ADST_BIGTYPE, type_name)
        self.model: PlantModel = model if model is not None else EchoModel()
        if engine not in ("python", "st"):
            raise ValueError(f"engine must be 'python' or 'st', got {engine!r}")
        self._engine: Any = None  # magbot6d.backends.plc_runtime.StEngine with engine="st" (set once the image exists)
        self.model_error: str | None = None
        """Why the plant model failed (the emulated driver error), or None."""
        self._imu = np.zeros(1, IMU_DTYPE)[0]
        self._sent = False
        n = self.config.buffer_size
        self.setpoints = np.zeros(n, SETPOINT_DTYPE)
        self._version_value = version
        self._write_u32("version", version)
        pose = np.zeros((2, 6)) if initial_pose is None else np.asarray(initial_pose, float).reshape(2, 6)
        if initial_pose is None:
            pose[0, :3] = (0.33, 0.36, 0.001)
            pose[1, :3] = (0.63, 0.36, 0.001)
        self.status = np.zeros(1, STATUS_DTYPE)[0]
        self.status["act"] = pose * SI_TO_PLC
        self.status["set"] = self.status["act"]
        self.status["features"] = FEATURE_WRENCH if wrench else 0
        self._last_heartbeat = 0
        self._heartbeat_age = 0
        self._last_flags = FLAG_REST
        self._external = False
        self._first_setpoint = False
        self._start_pending = False
        self._start_wait = 0
        self._out: tuple[Any, Any, Any] | None = None
        self._stop_after = False
        self._pending_log: np.void | None = None
        self.mover_enabled = [True, True]
        """The emulated movers' Planar state is Enabled (False: a start is refused before it is sent)."""
        self.reject_start = False
        """The emulated driver rejects StartExternalSetpointGeneration (e.g. another command still active)."""
        self.driver_error = 0
        """The emulated MCTOPLC.STD.ErrorCode (non-zero: FAULT_DRIVER while streaming; cleared by a reset)."""
        margin = PLC_LIMIT_MARGIN
        self._check_speed_xy = (PLC_MAX_VELOCITY_MM_S * margin) ** 2
        self._check_speed = np.array(
            [np.inf, np.inf, PLC_MAX_VELOCITY_MM_S * margin] + [PLC_MAX_VELOCITY_DEG_S * margin] * 3
        )
        self._check_step = (
            np.array([PLC_MAX_VELOCITY_MM_S] * 3 + [PLC_MAX_VELOCITY_DEG_S] * 3) * self.cycle_period * margin
        )
        self._check_start_step = self._check_step + np.array(
            [PLC_START_TOLERANCE_MM] * 3 + [PLC_START_TOLERANCE_DEG] * 3
        )
        self.brakes: list[tuple[int, str, tuple[float, float]]] = []
        """(PLC cycle, why, each mover's braking time in s) of every cycle in which the movers were left without a
        setpoint and braked on their own (TF5430's reaction); the emulated PLC program never does this, the list
        guards that."""
        self._braking: list[tuple[np.ndarray, np.ndarray]] = []
        self._braked_at: np.ndarray | None = None
        self._brake_decel = LAB_PLANT.mover.acceleration_max * 1e3  # mm/s^2, the movers' own maximum
        self._brake_decel_rot = math.degrees(LAB_PLANT.mover.yaw_acceleration_max)  # deg/s^2
        self._last_pos = np.array(self.status["act"], float)
        self._last_vel = np.zeros((2, 6))
        self._ramp: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.empty((0, 2, 6)),) * 3
        self._ramp_step = 0
        self.stop_ramps: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = []
        """Each safe stop's ramp: (pos, vel, acc) per cycle in PLC units (mm, deg)."""
        self.executed: list[np.void] = []
        """Every setpoint record the PLC executed (raw, PLC units), oldest first."""
        self.max_executed = 200_000
        self._frozen = False
        self._run = False
        self._thread: threading.Thread | None = None
        self.server = _FramedServer(handler=self.handler, ip_address="127.0.0.1", port=0, logging=False)
        self.port = self.server.server.getsockname()[1]
        n_id = next(_net_ids)
        self.net_id = f"127.{(n_id >> 8) & 255}.{n_id & 255}.{(self.port >> 8) & 255}.1.1"
        """A unique AMS net id for this emulator (routes are per net id in AdsLib)."""
        self.address = f"127.0.0.1:{self.port}"
        """What to give the backend as its IP address (AdsLib accepts ``ip:port``)."""
        self._write_status()
        if engine == "st":
            from magbot6d.backends.plc_runtime import StEngine

            self._engine = StEngine(self)

    # ------------------------------------------------------------------ life cycle
    def start(self) -> PlcEmulator:
        self.server.start()
        self._run = True
        self._thread = threading.Thread(target=self._loop, name="plc-emulator", daemon=True)
        self._thread.start()
        return self

    def close(self) -> None:
        self._run = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        self.server.stop()

    def __enter__(self) -> PlcEmulator:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def freeze(self) -> None:
        """The PLC task stops cycling (ADS keeps answering with stale data)."""
        self._frozen = True

    def mute(self) -> None:
        """The ADS server stops answering (requests are swallowed)."""
        self.handler.muted = True

    def resume(self) -> None:
        self._frozen = False
        self.handler.muted = False

    def online_change(self, shift: int = 64) -> None:
        """An online change: the variables move (by ``shift`` bytes) and TwinCAT's OnlineChangeCnt counts up,
        the symbol version stays as it was (as on a real PLC). A client that writes to the offsets it resolved
        before now writes to the wrong place."""
        with self.memory.lock:
            # TwinCAT's system info stays where it is (it is not a variable of the program that changed)
            self.memory.relocate(shift, keep=(self.config.symbols.online_change.lower(),))
            self._write_u32("online_change", self._read_u32("online_change") + 1)

    def download(self) -> None:
        """A new program was downloaded: the symbol version counts up."""
        with self.memory.lock:
            self.memory.symbol_version = (self.memory.symbol_version + 1) & 0xFF

    def writes_since(self, since: float) -> list[tuple[float, str, int]]:
        """(time, symbol, size) of the ADS writes after monotonic time ``since``."""
        with self.memory.lock:
            return [w for w in self.memory.writes if w[0] > since]

    def preset_counters(self, value: int) -> None:
        """Set the write, read and log counters to ``value`` (to test the UDINT wrap-around)."""
        with self.memory.lock:
            self._write_u32("write_count", value)
            self.status["read_count"] = value % _U32
            self.status["log_count"] = value % _U32
            self._write_status()

    # ------------------------------------------------------------------ inspection helpers
    def read_u32(self, key: str) -> int:
        with self.memory.lock:
            return int(struct.unpack_from("<I", self.memory.image, self._sym[key].offset)[0])

    @property
    def state(self) -> int:
        return int(self.status["state"])

    @property
    def fault(self) -> int:
        return int(self.status["fault"])

    def writes_to(self, key: str, since: float = 0.0) -> int:
        """Number of ADS writes into symbol ``key`` after monotonic time ``since``."""
        name = self._sym[key].name
        with self.memory.lock:
            return sum(1 for t, s, _ in self.memory.writes if s == name and t > since)

    # ------------------------------------------------------------------ the PLC task
    def _loop(self) -> None:
        start = time.perf_counter()
        done = 0
        while self._run:
            now = time.perf_counter() - start
            if now > self.lifetime_s:
                break
            due = int(now / self.cycle_period) - done
            if self._engine is not None and due > 0:
                due = 1  # the executed ST is slower than real time: one cycle at a time, the client in between
                done = int(now / self.cycle_period) - 1
            if due > 0:
                if not self._frozen:
                    with self.memory.lock:
                        for _ in range(due):
                            self._cycle()
                        self._write_status()
                done += due
            time.sleep(min(self.cycle_period, 0.0005))
        self._run = False
        if time.perf_counter() - start > self.lifetime_s:
            self.server.stop()

    def _read_u32(self, key: str) -> int:
        if key not in self._sym:
            return 0
        return int(struct.unpack_from("<I", self.memory.image, self._sym[key].offset)[0])

    def _write_u32(self, key: str, value: int) -> None:
        if key in self._sym:
            struct.pack_into("<I", self.memory.image, self._sym[key].offset, value % _U32)

    def _write_status(self) -> None:
        if "status" in self._sym:
            self.memory.image[self._sym["status"].offset : self._sym["status"].offset + STATUS_SIZE] = (
                self.status.tobytes()
            )

    # ------------------------------------------------------------------ the emulated driver (TF5430)
    def _start_rejected(self) -> bool:
        """What StartExternalSetpointGeneration's feedback says: rejected unless every mover is enabled,
        error-free and free of other commands (the emulator's ``mover_enabled``, ``reject_start``)."""
        return self.reject_start or not all(self.mover_enabled) or self.driver_error != 0

    def _brake(self, why: str) -> None:
        """TF5430: a cycle without a setpoint while external setpoint generation runs makes each mover brake on
        its own at maximum dynamics: here each mover from its last setpoint along its own ramp at the MoverSpec
        limits (its own ramp time, so coupled movers drift apart while they brake), driven into the plant in the
        cycles that follow. Reported: :attr:`brakes` (with each mover's braking time), and the driver's error code
        (FAULT_DRIVER)."""
        p0, v0 = self._last_pos.copy(), self._last_vel.copy()
        times = []
        for j in range(2):
            t = max(
                float(np.hypot(v0[j, 0], v0[j, 1])) / self._brake_decel,
                abs(float(v0[j, 2])) / self._brake_decel,
                float(np.abs(v0[j, 3:]).max()) / self._brake_decel_rot,
            )
            times.append(t if math.isfinite(t) else 0.0)
        count = max(1, math.ceil(max(times) / self.cycle_period - 1e-9))
        samples = []
        for k in range(1, count + 1):
            pos, vel = p0.copy(), np.zeros((2, 6))
            for j, ramp in enumerate(times):
                if ramp > 0.0:
                    t = min(k * self.cycle_period, ramp)
                    pos[j] = p0[j] + v0[j] * (t - t * t / (2.0 * ramp))
                    vel[j] = v0[j] * (1.0 - t / ramp)
            samples.append((pos, vel))
        self._braking = samples
        self.brakes.append((int(self.status["cycle"]), why, (times[0], times[1])))
        self._external = False
        self.driver_error = DRIVER_ERROR_BRAKED

    # ------------------------------------------------------------------ the stream state machine
    def _safe_stop(self, fault: int) -> None:
        """Enter the safe stop: the coordinated ramp to rest (STOPPING, at least one sample) while the movers are
        under external setpoints, then SAFE_STOP; mirrors M_SafeStop in plc/FB_MagBotStream.st."""
        st = self.status
        st["fault"] = int(st["fault"]) | fault
        if fault & FAULT_UNDERRUN:
            st["underruns"] = int(st["underruns"]) + 1
        if self._external:
            self._ramp = stop_ramp(self._last_pos, self._last_vel, self.cycle_period)
            self._ramp_step = 0
            self.stop_ramps.append([])
            st["state"] = STATE_STOPPING
            self._stop_cycle()
        else:
            st["state"] = STATE_SAFE_STOP

    def _stop_cycle(self) -> None:
        """One cycle of the stop ramp; its last sample and StopExternalSetpointGeneration share a cycle."""
        pos, vel, acc = self._ramp
        k = self._ramp_step
        if k < len(pos):
            self._out = (pos[k], vel[k], acc[k])
            self.stop_ramps[-1].append((pos[k], vel[k], acc[k]))
            self._ramp_step = k + 1
        if self._ramp_step >= len(pos):
            self._stop_after = True
            self.status["state"] = STATE_SAFE_STOP

    def _hold(self) -> None:
        self._out = (self._last_pos.copy(), np.zeros((2, 6)), np.zeros((2, 6)))

    def _send(self, pos: Any, vel: Any, acc: Any) -> None:
        """What SetExternalSetpoint does here: the plant model takes the setpoint for this cycle."""
        st = self.status
        st["set"] = pos
        self._last_pos = np.array(pos, float)
        self._last_vel = np.array(vel, float)
        self._sent = True
        self._drive(np.asarray(pos, float), np.asarray(vel, float), np.asarray(acc, float))

    def _drive(self, pos: FloatArray, vel: FloatArray, acc: FloatArray) -> None:
        """One cycle of the plant model (PLC units in and out of the status). A model that fails (a simulated
        mover torn off its setpoint) is a driver error (FAULT_DRIVER, the coordinated stop), as on the machine."""
        st = self.status
        if self.model_error is not None:
            return
        try:
            act, wrench = self.model.execute(pos * PLC_TO_SI, vel * PLC_TO_SI, acc * PLC_TO_SI, self.cycle_period)
        except Exception as exc:  # the plant failed; report it as the driver would, keep the PLC task alive
            self.model_error = f"{type(exc).__name__}: {exc}"
            self.driver_error = DRIVER_ERROR_PLANT
            return
        st["act"] = np.asarray(act, float) * SI_TO_PLC
        if self.wrench and wrench is not None:
            st["wrench"] = np.asarray(wrench, float)
            st["features"] = int(st["features"]) | FEATURE_WRENCH
        else:
            st["features"] = int(st["features"]) & ~FEATURE_WRENCH

    def _write_imu(self) -> None:
        if "imu" not in self._sym:
            return
        tilt = self.model.imu()
        imu = self._imu
        if tilt is None:
            imu["valid"] = 0
        else:
            # a new sample every cycle here (the model is sampled each cycle); nSamples counts new samples only
            imu["time"] = self.status["time"]
            imu["tilt"] = np.degrees(np.asarray(tilt, float))
            imu["samples"] = (int(imu["samples"]) + 1) % _U32
            imu["valid"] = 1
        base = self._sym["imu"].offset
        self.memory.image[base : base + IMU_SIZE] = imu.tobytes()

    def _cycle(self) -> None:
        """One PLC cycle (MAIN): the stream state machine, its setpoint and stop (M_Output), then the driver."""
        if self._engine is not None:
            self._engine.cycle()
            return
        self._sent = False
        self._out = None
        self._stop_after = False
        external_before = self._external
        self._stream_cycle()
        if self._external and self._out is None:
            self._hold()  # never a cycle without a setpoint (FB_MagBotStream's safety net)
        if self._out is not None and (self._external or external_before):
            self._send(*self._out)
            if self._pending_log is not None:
                self._log(self._pending_log)  # with the actual pose the movers reported for this cycle
        self._pending_log = None
        if self._stop_after:
            self._external = False  # StopExternalSetpointGeneration, in the cycle of the last setpoint
        if (external_before or self._external) and not self._sent:
            self._brake("a cycle without a setpoint")
        if self._sent:
            self._braked_at = None
        elif self._braking:  # the movers brake on their own (see _brake)
            pos, vel = self._braking.pop(0)
            self._braked_at = pos
            self._drive(pos, vel, np.zeros((2, 6)))
        else:  # the driver holds the movers where they are (where they braked to, after a brake)
            held = np.asarray(self.status["set"] if self._braked_at is None else self._braked_at, float)
            self._drive(held, np.zeros((2, 6)), np.zeros((2, 6)))
        self._write_imu()

    def _setpoint_ok(self, record: np.void) -> bool:
        """FB_MagBotStream.M_SetpointOk: finite, within the PLC's velocity limits, no step beyond one cycle's
        worth from the last setpoint sent (or, for a stream's first, from the actual pose)."""
        values = np.frombuffer(record.tobytes(), "<f8", 37)  # fTime, aPos, aVel, aAcc
        if not np.abs(values).max() < PLC_FINITE_LIMIT:  # NaN fails the comparison too
            return False
        pos, vel = values[1:13].reshape(2, 6), values[13:25].reshape(2, 6)
        speed = np.abs(vel)
        if (vel[:, 0] ** 2 + vel[:, 1] ** 2).max() > self._check_speed_xy or (speed > self._check_speed).any():
            return False
        if self._first_setpoint:
            return bool((np.abs(pos - np.asarray(self.status["act"], float)) <= self._check_start_step).all())
        return bool((np.abs(pos - self._last_pos) <= self._check_step).all())

    def _stream_cycle(self) -> None:
        """One PLC cycle; mirrors the body of FB_MagBotStream in plc/FB_MagBotStream.st."""
        st = self.status
        n = self.config.buffer_size
        st["cycle"] = (int(st["cycle"]) + 1) % _U32
        heartbeat = self._read_u32("heartbeat")
        if heartbeat != self._last_heartbeat:
            self._last_heartbeat = heartbeat
            self._heartbeat_age = 0
        elif self._heartbeat_age <= self.heartbeat_timeout_cycles:
            self._heartbeat_age += 1
        st["heartbeat_echo"] = heartbeat
        command = self._read_u32("command")
        write_count = self._read_u32("write_count")
        fill = (write_count - int(st["read_count"])) % _U32  # assigned to a UDINT: wraps
        state = int(st["state"])
        if state == STATE_STOPPING:
            self._stop_cycle()  # commands wait until the movers are at rest
        elif command == CMD_RESET:
            if self._external:
                self._safe_stop(FAULT_STOP_REQUEST)  # a coupled ramp first; the reset is taken at rest
            else:
                st["read_count"] = write_count
                st["fault"] = 0
                st["state"] = STATE_IDLE
                self._last_flags = FLAG_REST
                self.driver_error = 0 if self.model_error is None else self.driver_error
        elif command == CMD_STOP and state != STATE_SAFE_STOP:
            self._safe_stop(FAULT_STOP_REQUEST)
        elif state != STATE_SAFE_STOP and fill > n:
            self._safe_stop(FAULT_OVERFLOW)
        elif state == STATE_IDLE:
            if command == CMD_STREAM and fill > 0:
                if self.driver_error or not all(self.mover_enabled):
                    self._safe_stop(FAULT_DRIVER)  # a mover not enabled (or in error) is not started
                else:
                    self._external = True  # StartExternalSetpointGeneration on every mover
                    self._first_setpoint = True
                    self._last_pos = np.asarray(st["act"], float).copy()
                    self._last_vel = np.zeros((2, 6))
                    self._heartbeat_age = 0
                    self._start_pending = self._start_rejected()
                    self._start_wait = 2
                    st["state"] = STATE_STARTING
                    self._hold()
        elif state == STATE_STARTING:
            # the movers' state is read back by their Update() at the end of a cycle, before the controller has
            # taken the start: the start's reply shows in the second cycle after it (as in the executed ST)
            self._start_wait -= 1
            if self._start_wait > 0:
                self._hold()
            elif self._start_pending:  # the feedback reports the rejection
                self._safe_stop(FAULT_DRIVER)
            else:
                st["state"] = STATE_STREAMING
                self._stream_step(fill)
        elif state == STATE_STREAMING:
            self._stream_step(fill)
        if int(st["state"]) in (STATE_SAFE_STOP, STATE_STOPPING):
            st["read_count"] = write_count  # drop everything queued

    def _stream_step(self, fill: int) -> None:
        """M_StreamStep: one checked ring setpoint per cycle; the stream ends with its last setpoint at rest."""
        st = self.status
        n = self.config.buffer_size
        if self.driver_error:
            self._safe_stop(FAULT_DRIVER)
        elif self._heartbeat_age > self.heartbeat_timeout_cycles:
            self._safe_stop(FAULT_HEARTBEAT)
        elif fill > 0:
            read_count = int(st["read_count"])
            base = self._sym["setpoints"].offset + (read_count % n) * SETPOINT_SIZE
            record = np.frombuffer(self.memory.image, SETPOINT_DTYPE, 1, base)[0].copy()
            seq_expected = (read_count + 1) % _U32  # nSeqExpected := nReadCount + 1 (a UDINT)
            if int(record["seq"]) != seq_expected:
                self._safe_stop(FAULT_SEQUENCE)
            elif not self._setpoint_ok(record):
                self._safe_stop(FAULT_SETPOINT)
            else:
                self._execute(record)
                st["read_count"] = seq_expected
                if int(record["flags"]) & FLAG_REST and fill == 1:
                    self._stop_after = True  # the motion ended at rest: hand the movers back
                    st["state"] = STATE_IDLE
        elif self._last_flags & FLAG_REST:
            self._hold()
            self._stop_after = True
            st["state"] = STATE_IDLE
        else:
            self._safe_stop(FAULT_UNDERRUN)

    def _execute(self, record: np.void) -> None:
        st = self.status
        st["time"] = record["time"]
        self._out = (record["pos"], record["vel"], record["acc"])  # the record is this cycle's own copy
        self._first_setpoint = False
        self._last_flags = int(record["flags"])
        if len(self.executed) < self.max_executed:
            self.executed.append(record)
        # the log entry: the setpoint goes to the plant in M_Output, after the log (the actual pose of this cycle
        # is the one the movers reported at its start)
        self._pending_log = record

    def _log(self, record: np.void) -> None:
        st = self.status
        log_count = int(st["log_count"])
        entry = np.zeros(1, STATE_DTYPE)[0]
        entry["time"] = record["time"]
        entry["act"] = st["act"]
        entry["set"] = record["pos"]
        entry["wrench"] = st["wrench"]
        entry["cycle"] = st["cycle"]
        entry["seq"] = record["seq"]
        slot = log_count % self.config.log_size
        base = self._sym["state_log"].offset + slot * STATE_SIZE
        self.memory.image[base : base + STATE_SIZE] = entry.tobytes()
        st["log_count"] = (log_count + 1) % _U32


def stop_ramp(
    position: Any, velocity: Any, period: float, decel: float = STOP_DECEL_MM_S2, decel_rot: float = STOP_DECEL_DEG_S2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The PLC's coordinated stop from the last setpoint (PLC units), as M_PlanStop/M_StopStep in the ST.

    Both movers keep their last direction and share one ramp time T, chosen so that no axis decelerates faster
    than ``decel`` (x-y as a vector, z) or ``decel_rot`` (angles): p(t) = p0 + v0 (t - t^2 / 2T),
    v(t) = v0 (1 - t/T), t = dt, 2 dt, ..., T. Sharing T keeps the pair's relative motion a straight extrapolation,
    so the linkage is not pulled apart by two different braking profiles. A ramp has at least one sample: from
    rest (T = 0) it is one hold sample, so the stop still comes in the cycle of a setpoint. Returns
    (pos, vel, acc), each (n, 2, 6).
    """
    p0 = np.asarray(position, float).reshape(2, 6)
    v0 = np.asarray(velocity, float).reshape(2, 6)
    ramp_time = max(
        float(np.linalg.norm(v0[:, :2], axis=1).max()) / decel,
        float(np.abs(v0[:, 2]).max()) / decel,
        float(np.abs(v0[:, 3:]).max()) / decel_rot,
    )
    if not 0.0 <= ramp_time <= PLC_MAX_RAMP_TIME:  # not finite: hold where the last setpoint was
        ramp_time, v0 = 0.0, np.zeros((2, 6))
    if ramp_time <= 0.0:
        return p0[None].copy(), np.zeros((1, 2, 6)), np.zeros((1, 2, 6))
    cycles = ramp_time / period
    count = math.floor(cycles + 0.5)  # LREAL_TO_UDINT rounds; then the ceiling, as the ST does
    if count * period < ramp_time - 1e-9:
        count += 1
    count = max(1, count)
    t = np.minimum(np.arange(1, count + 1) * period, ramp_time)[:, None, None]
    pos = p0 + v0 * (t - t * t / (2.0 * ramp_time))
    vel = v0 * (1.0 - t / ramp_time)
    acc = np.repeat((-v0 / ramp_time)[None], count, axis=0)
    acc[-1] = 0.0
    return pos, vel, acc


# ---------------------------------------------------------------------------------------------- test motions
def mover_poses(platform_pose: Any, plant: Plant = LAB_PLANT) -> FloatArray:
    """(2, 6) six-axis mover poses (z = flight height, alpha = beta = 0) for one platform pose, m and rad."""
    movers = Kinematics(plant.platform).inverse_batch(np.asarray(platform_pose, float).reshape(1, 6))[0]
    out = np.zeros((2, 6))
    out[:, :2] = movers[:, :2]
    out[:, 2] = plant.platform.flight_height
    out[:, 5] = movers[:, 2]
    return out


def smooth_move_block(
    start: Any, delta: Any, duration: float, period: float = 1e-3, plant: Plant = LAB_PLANT, t0: float = 0.0
) -> SetpointBlock:
    """Mover setpoints for a platform move from ``start`` by ``delta`` (each (6,), m and rad) with a cosine
    time law (at rest at both ends), through the IK and its exact rates: what a timed trajectory gives."""
    start = np.asarray(start, float)
    delta = np.asarray(delta, float)
    n = round(duration / period) + 1
    t = np.arange(n, dtype=float) * period
    w = math.pi / duration
    s = 0.5 - 0.5 * np.cos(w * t)
    ds = 0.5 * w * np.sin(w * t)
    dds = 0.5 * w * w * np.cos(w * t)
    pose = start + s[:, None] * delta
    kin = Kinematics(plant.platform)
    movers = kin.inverse_batch(pose)
    mv, ma = kin.mover_rates_batch(pose, ds[:, None] * delta, dds[:, None] * delta)
    out = []
    for values, z in ((movers, plant.platform.flight_height), (mv, 0.0), (ma, 0.0)):
        six = np.zeros((n, 2, 6))
        six[:, :, :2] = values[:, :, :2]
        six[:, :, 2] = z
        six[:, :, 5] = values[:, :, 2]
        out.append(six)
    return SetpointBlock(t + t0, out[0], out[1], out[2], pose)
