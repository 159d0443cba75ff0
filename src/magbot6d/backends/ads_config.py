"""The PLC contract seen from Python: the ``[ads]`` table of a plant TOML, and the binary layout of the PLC data.

Everything here mirrors ``plc/CONTRACT.md`` and the Structured Text in ``plc/``; a change on one side needs the
same change on the other and a new :data:`PLC_CONTRACT_VERSION`.

The ``[ads]`` table (every key optional; the defaults below match the shipped PLC project)::

    [ads]
    ams_net_id = "5.80.201.232.1.1"   # the PLC's AMS net id (the CLI's --plc overrides it)
    ip = "192.168.0.10"                # its IP address, optionally "ip:port" (the CLI's --ip overrides it)
    port = 851                         # AMS port of the PLC runtime (TwinCAT 3: 851 for PLC 1)
    local_net_id = "192.168.0.2.1.1"   # this computer's AMS net id (Linux only; the PLC needs a route to it)
    timeout_ms = 500                   # ADS request timeout
    cycle_time_ms = 1.0                # PLC task cycle = one setpoint; must equal the task's cycle time
    buffer_size = 1024                 # setpoints in the PLC ring (a power of two); = GVL_MagBot.cBufferSize
    log_size = 1024                    # states in the PLC state log (a power of two); = GVL_MagBot.cLogSize
    movers = 2                         # movers per ring row (the cell's K); = GVL_MagBot.cMovers
    max_request_bytes = 65536          # largest payload of one ADS request
    watchdog_ms = 200                  # no fresh PLC state for this long: stop, request safe stop, raise
    heartbeat_period_ms = 20           # how often Python increments the heartbeat (PLC times out at 200 ms)
    ready_timeout_ms = 1000            # how long to wait for the PLC to acknowledge a reset
    start_tolerance_mm = 1.0           # first setpoint vs actual mover pose, x/y/z
    start_tolerance_deg = 0.5          # the same for alpha/beta/gamma
    limit_margin = 1.05                # no longer used: the one guard checks every chunk (steps 5 %, limits round-off)
    rest_velocity_mm_s = 0.01          # a setpoint this slow counts as "at rest" (the buffer may run dry after it)
    wrench_feedforward = false         # feed the MagBot's dynamic load forward through the acceleration setpoints
    # drive_kffa = [1.26, 1.26, 1.26, 0.0025, 0.0025, 0.0051]  # the driver's Kffa per mover axis, needed by
                                       # wrench_feedforward: x, y, z kg; alpha, beta, gamma kg m^2 (per rad/s^2)

    [ads.symbols]
    setpoints = "GVL_MagBot.aSetpoints"        # ARRAY [0..buffer_size-1] OF ST_MagBotSetpoint, Python writes
    write_count = "GVL_MagBot.nWriteCount"     # UDINT, setpoints written in total, Python writes
    heartbeat = "GVL_MagBot.nHeartbeat"        # UDINT, Python increments
    command = "GVL_MagBot.nCommand"            # UDINT, Python writes (0 none, 1 stream, 2 stop, 3 reset)
    status = "GVL_MagBot.stStatus"             # ST_MagBotStatus, PLC writes
    state_log = "GVL_MagBot.aStateLog"         # ARRAY [0..log_size-1] OF ST_MagBotState, PLC writes
    version = "GVL_MagBot.nContractVersion"    # UDINT, the PLC program's contract version
    movers = "GVL_MagBot.nMovers"              # UDINT, the PLC program's movers per ring row (cMovers)
    online_change = "TwinCAT_SystemInfoVarList._AppInfo.OnlineChangeCnt"   # UDINT, TwinCAT's online change count
    imu = "GVL_MagBot.stImu"                   # ST_MagBotImu, optional: platform tilt from an IMU (calibration)
"""

from __future__ import annotations

import ipaddress
import math
import re
import tomllib
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from magbot6d.errors import ConfigError

PLC_CONTRACT_VERSION = 3
"""Version of the Python/PLC contract (layouts, symbols, commands); ``GVL_MagBot.nContractVersion`` must equal it.
Version 3: K movers per ring row (``GVL_MagBot.cMovers``, served as ``nMovers``)."""

# ---------------------------------------------------------------------------------------------- binary layout
# All structs hold 8-byte fields first, then an even number of 4-byte fields, so their layout is the same under
# every TwinCAT pack mode (no padding anywhere). ARRAY [1..K, 1..6] OF LREAL is row-major: mover, then axis.


def _pose(movers: int) -> tuple[str, tuple[int, int]]:
    return ("<f8", (movers, 6))


def _layout_dtypes(movers: int) -> tuple[np.dtype, np.dtype, np.dtype]:
    pose = _pose(movers)
    setpoint = np.dtype(
        [("time", "<f8"), ("pos", *pose), ("vel", *pose), ("acc", *pose), ("seq", "<u4"), ("flags", "<u4")]
    )
    state = np.dtype(
        [("time", "<f8"), ("act", *pose), ("set", *pose), ("wrench", *pose), ("cycle", "<u4"), ("seq", "<u4")]
    )
    status = np.dtype(
        [
            ("time", "<f8"),
            ("act", *pose),
            ("set", *pose),
            ("wrench", *pose),
            ("cycle", "<u4"),
            ("read_count", "<u4"),
            ("log_count", "<u4"),
            ("state", "<u4"),
            ("fault", "<u4"),
            ("underruns", "<u4"),
            ("heartbeat_echo", "<u4"),
            ("features", "<u4"),
        ]
    )
    return setpoint, state, status


MAX_MOVERS = 64
"""Most movers one PLC stream may drive (GVL_MagBot.cMovers; a Planar group has at most a few dozen)."""


@dataclass(frozen=True)
class PlcLayout:
    """The binary layout of the contract's structs for a PLC program of ``movers`` movers (GVL_MagBot.cMovers).

    Every ``[1..cMovers, 1..6]`` field is ``movers`` x 6 LREAL, row-major (mover, then axis): one ring row holds
    all movers' setpoints of one cycle.
    """

    movers: int
    setpoint: np.dtype
    """ST_MagBotSetpoint: time s; pos mm/deg; vel mm/s, deg/s; acc mm/s^2, deg/s^2; seq = running number from 1."""
    state: np.dtype
    """ST_MagBotState: one executed cycle; act/set mm/deg; wrench N, Nm; cycle = PLC cycle; seq of the setpoint."""
    status: np.dtype
    """ST_MagBotStatus: the PLC's live status, read by Python each poll."""

    @property
    def setpoint_size(self) -> int:
        return int(self.setpoint.itemsize)  # 8 + 3 * 48 K + 8 bytes

    @property
    def state_size(self) -> int:
        return int(self.state.itemsize)  # 8 + 3 * 48 K + 8 bytes

    @property
    def status_size(self) -> int:
        return int(self.status.itemsize)  # 8 + 3 * 48 K + 32 bytes


_LAYOUTS: dict[int, PlcLayout] = {}


def plc_layout(movers: int) -> PlcLayout:
    """The contract's layout for ``movers`` movers (1 .. :data:`MAX_MOVERS`)."""
    if isinstance(movers, bool) or not isinstance(movers, int | np.integer) or not 1 <= int(movers) <= MAX_MOVERS:
        raise ConfigError(f"a PLC stream drives 1..{MAX_MOVERS} movers ([ads] movers), got {movers!r}")
    k = int(movers)
    if k not in _LAYOUTS:
        _LAYOUTS[k] = PlcLayout(k, *_layout_dtypes(k))
    return _LAYOUTS[k]


PLC_MOVERS = 2
"""GVL_MagBot.cMovers as shipped: the paper's MagBot on two movers (``[ads] movers`` for another cell)."""
_DEFAULT = plc_layout(PLC_MOVERS)
SETPOINT_DTYPE = _DEFAULT.setpoint
"""ST_MagBotSetpoint of the shipped two-mover program (:func:`plc_layout` for K movers)."""
STATE_DTYPE = _DEFAULT.state
"""ST_MagBotState of the shipped two-mover program."""
STATUS_DTYPE = _DEFAULT.status
"""ST_MagBotStatus of the shipped two-mover program."""

SETPOINT_SIZE = SETPOINT_DTYPE.itemsize  # 304 bytes
STATE_SIZE = STATE_DTYPE.itemsize  # 304 bytes
STATUS_SIZE = STATUS_DTYPE.itemsize  # 328 bytes

IMU_DTYPE = np.dtype([("time", "<f8"), ("tilt", "<f8", (2,)), ("samples", "<u4"), ("valid", "<u4")])
"""ST_MagBotImu (optional symbol): time s of the newest sample; tilt = platform alpha, beta in deg from an IMU on
the platform (mounting offset not removed); samples = running count of samples; valid = 1 while the IMU is healthy."""
IMU_SIZE = IMU_DTYPE.itemsize  # 32 bytes

# Commands (GVL_MagBot.nCommand), states (stStatus.state), fault bits (stStatus.fault), flags, features.
CMD_NONE, CMD_STREAM, CMD_STOP, CMD_RESET = 0, 1, 2, 3
STATE_IDLE, STATE_STREAMING, STATE_SAFE_STOP, STATE_STOPPING, STATE_STARTING = 0, 1, 2, 3, 4
STATE_NAMES = {
    STATE_IDLE: "IDLE",
    STATE_STREAMING: "STREAMING",
    STATE_SAFE_STOP: "SAFE_STOP",
    STATE_STOPPING: "STOPPING",
    STATE_STARTING: "STARTING",
}
"""STARTING: StartExternalSetpointGeneration sent, the PLC holds the movers until every one runs it."""
STOP_DECEL_MM_S2 = 5000.0
"""Deceleration of the PLC's coordinated stop ramp, x/y/z, mm/s^2 (GVL_MagBot.cStopDecel; half the 10 m/s^2)."""
STOP_DECEL_DEG_S2 = 720.0
"""The same for the angles, deg/s^2 (GVL_MagBot.cStopDecelRot)."""
FAULT_STOP_REQUEST = 1
FAULT_UNDERRUN = 2
FAULT_HEARTBEAT = 4
FAULT_SEQUENCE = 8
FAULT_OVERFLOW = 16
FAULT_DRIVER = 32
FAULT_SETPOINT = 64
FAULT_TEXT = {
    FAULT_STOP_REQUEST: "safe stop requested by Python",
    FAULT_UNDERRUN: "setpoint buffer ran empty while the movers were moving (underrun)",
    FAULT_HEARTBEAT: "Python's heartbeat stopped (lost host or connection)",
    FAULT_SEQUENCE: "a setpoint slot held the wrong sequence number (torn or missing write)",
    FAULT_OVERFLOW: "more setpoints were announced than the buffer holds",
    FAULT_DRIVER: "the XPlanar driver reported an error, rejected or aborted a command, or a mover was not enabled",
    FAULT_SETPOINT: "the PLC's own setpoint check refused a setpoint (not finite, too fast, or a step)",
}

# The PLC's own setpoint check (FB_MagBotStream.M_SetpointOk), the last line of defence behind Python's check;
# GVL_MagBot's constants of the same meaning (tests/test_ads_plc_st.py compares them).
PLC_MAX_VELOCITY_MM_S = 2000.0
"""GVL_MagBot.cMaxVelocity: x-y speed limit of the PLC's check (x, y, z per axis for the step), mm/s."""
PLC_MAX_VELOCITY_DEG_S = 360.0
"""GVL_MagBot.cMaxVelocityRot: the same for the angles, deg/s."""
PLC_LIMIT_MARGIN = 1.5
"""GVL_MagBot.cLimitMargin: the PLC's factor on both."""
PLC_START_TOLERANCE_MM = 2.0
"""GVL_MagBot.cStartToleranceLin: first setpoint of a stream vs the actual pose, per axis, mm (plus one step)."""
PLC_START_TOLERANCE_DEG = 1.0
"""GVL_MagBot.cStartToleranceRot: the same for a, b, c, deg."""
PLC_FINITE_LIMIT = 1.0e9
"""GVL_MagBot.cFiniteLimit: a setpoint value at or beyond this (or NaN) is refused."""
PLC_MAX_RAMP_TIME = 2.0
"""GVL_MagBot.cMaxRampTime: longest stop ramp, s."""
PLC_START_TIMEOUT_CYCLES = 100
"""GVL_MagBot.cStartTimeoutCycles: cycles for every mover to run external setpoint generation."""
COMMAND_MODE_EXTERNAL = 105
"""GVL_MagBot.cCommandModeExternal: MCTOPLC.STD.CommandMode during external setpoint generation."""
FLAG_REST = 1
"""ST_MagBotSetpoint.flags bit: the movers are at rest here, so the buffer may run empty after it."""
FLAG_DETACHED = 2
"""ST_MagBotSetpoint.flags bit: the movers act without the MagBot here (docking: sliding out of its rails,
moving alone), so the pair need not be a MagBot pose; informational for the PLC (it changes nothing there)."""
FEATURE_WRENCH = 1
"""ST_MagBotStatus.features bit: the wrench fields hold the controllers' forces and torques."""


def describe_faults(bits: int) -> str:
    """Plain words for a fault bit mask."""
    words = [text for bit, text in FAULT_TEXT.items() if bits & bit]
    unknown = bits & ~sum(FAULT_TEXT)
    if unknown:
        words.append(f"unknown fault bits 0x{unknown:x}")
    return "; ".join(words) if words else "no fault"


# Axis scale SI -> PLC units: x, y, z m -> mm; alpha, beta, gamma rad -> deg.
SI_TO_PLC = np.array([1e3, 1e3, 1e3, 180.0 / math.pi, 180.0 / math.pi, 180.0 / math.pi])
PLC_TO_SI = 1.0 / SI_TO_PLC


# ---------------------------------------------------------------------------------------------- configuration
@dataclass(frozen=True, slots=True)
class AdsSymbols:
    """PLC symbol names of the contract (the ``[ads.symbols]`` table)."""

    setpoints: str = "GVL_MagBot.aSetpoints"
    """ARRAY [0..buffer_size-1] OF ST_MagBotSetpoint; Python writes slots ``count MOD buffer_size``."""
    write_count: str = "GVL_MagBot.nWriteCount"
    """UDINT: setpoints written in total (Python owns it)."""
    heartbeat: str = "GVL_MagBot.nHeartbeat"
    """UDINT: incremented by Python while it streams."""
    command: str = "GVL_MagBot.nCommand"
    """UDINT: 0 none, 1 stream, 2 safe stop, 3 reset (acknowledge and drop the buffer)."""
    status: str = "GVL_MagBot.stStatus"
    """ST_MagBotStatus, written by the PLC every cycle."""
    state_log: str = "GVL_MagBot.aStateLog"
    """ARRAY [0..log_size-1] OF ST_MagBotState, one entry per executed setpoint."""
    version: str = "GVL_MagBot.nContractVersion"
    """UDINT: the PLC program's contract version."""
    movers: str = "GVL_MagBot.nMovers"
    """UDINT: the PLC program's number of movers per ring row (GVL_MagBot.cMovers), checked against ``[ads] movers``."""
    imu: str = "GVL_MagBot.stImu"
    """ST_MagBotImu, optional: the platform tilt from an IMU wired to the PLC (gear-ratio calibration). Only looked
    up when a study asks for it; a PLC without an IMU leaves it out."""
    online_change: str = "TwinCAT_SystemInfoVarList._AppInfo.OnlineChangeCnt"
    """UDINT of TwinCAT's system info: +1 with every online change, which may move the variables without changing
    the symbol version; Python watches it (and the symbol version) before writing."""


@dataclass(frozen=True, slots=True)
class AdsConfig:
    """How to reach the PLC and how to stream to it (the ``[ads]`` table of a plant TOML)."""

    ams_net_id: str | None = None
    """AMS net id of the PLC, six dotted numbers; None: give it on the command line (--plc)."""
    ip: str | None = None
    """IP address of the PLC, optionally ``ip:port``; None: the first four parts of the net id."""
    port: int = 851
    """AMS port of the PLC runtime (TwinCAT 3 PLC 1: 851)."""
    local_net_id: str | None = None
    """AMS net id of this computer (Linux AdsLib only; the PLC needs a route to it); None: AdsLib's default."""
    timeout_ms: int = 500
    """ADS request timeout, ms."""
    cycle_time_ms: float = 1.0
    """PLC task cycle, ms; one setpoint per cycle."""
    buffer_size: int = 1024
    """Setpoint ring size (GVL_MagBot.cBufferSize); a power of two, see :func:`check_ring_size`."""
    log_size: int = 1024
    """State log size (GVL_MagBot.cLogSize); a power of two."""
    movers: int = PLC_MOVERS
    """Movers per ring row (GVL_MagBot.cMovers): the cell's K; the PLC's ``nMovers`` must equal it."""
    max_request_bytes: int = 65536
    """Largest payload of one ADS request, bytes."""
    watchdog_ms: float = 200.0
    """No fresh PLC state for this long: stop streaming, request the safe stop, raise BackendError."""
    heartbeat_period_ms: float = 20.0
    """Python writes the heartbeat at most this often (the PLC's timeout is GVL_MagBot.cHeartbeatTimeout)."""
    ready_timeout_ms: float = 1000.0
    """How long to wait for the PLC to acknowledge a reset, ms."""
    start_tolerance_mm: float = 1.0
    """Largest distance between the actual mover pose and the first setpoint (x, y, z), mm."""
    start_tolerance_deg: float = 0.5
    """The same for the angles, deg."""
    limit_margin: float = 1.05
    """Accepted for existing plant files and no longer used: the backend checks every chunk with the one guard
    (:func:`magbot6d.motion.guard.check_plan`), whose slack is the same for every backend (setpoint steps 5 %,
    rate limits round-off only)."""
    rest_velocity_mm_s: float = 0.01
    """A setpoint with every |velocity| below this (mm/s or deg/s) is 'at rest' (FLAG_REST)."""
    wrench_feedforward: bool = False
    """Feed the MagBot's dynamic load forward through the acceleration setpoints
    (:func:`magbot6d.motion.feedforward.encode_in_acceleration`): the driver takes no wrench, but feeds
    ``Kffa a_set`` forward on every axis. Platform motions only; needs :attr:`drive_kffa`. Experimental: it relies
    on the driver using the acceleration setpoint for feed-forward only, which has not been tried on a machine."""
    drive_kffa: tuple[float, ...] | None = None
    """The XPlanar driver's Kffa per mover axis as configured (x, y, z in kg; alpha, beta, gamma in kg m^2 per
    rad/s^2; multiply a per-deg/s^2 value by 180/pi), needed by :attr:`wrench_feedforward`."""
    symbols: AdsSymbols = field(default_factory=AdsSymbols)
    """PLC symbol names."""

    def __post_init__(self) -> None:
        for name in ("timeout_ms", "buffer_size", "log_size", "max_request_bytes", "port", "movers"):
            value = getattr(self, name)
            if not isinstance(value, int) or isinstance(value, bool) or value <= 0:
                raise ConfigError(f"[ads] {name} must be a positive integer, got {value!r}")
        for name in (
            "cycle_time_ms",
            "watchdog_ms",
            "heartbeat_period_ms",
            "ready_timeout_ms",
            "start_tolerance_mm",
            "start_tolerance_deg",
            "limit_margin",
            "rest_velocity_mm_s",
        ):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value <= 0:
                raise ConfigError(f"[ads] {name} must be a positive number, got {value!r}")
        check_ring_size(self.buffer_size, "buffer_size")
        check_ring_size(self.log_size, "log_size")
        if self.limit_margin < 1.0:
            raise ConfigError(f"[ads] limit_margin must be >= 1 (a factor on the limits), got {self.limit_margin}")
        size = self.layout.setpoint_size  # also checks movers
        if self.max_request_bytes < size + 64:
            raise ConfigError(f"[ads] max_request_bytes must hold one setpoint ({size} bytes) and headers")
        if not 1 <= self.port <= 65535:
            raise ConfigError(f"[ads] port must be 1-65535 (TwinCAT 3 PLC 1: 851), got {self.port}")
        if self.ip is not None:
            check_address(self.ip, "[ads] ip")
        if self.ams_net_id is not None:
            check_net_id(self.ams_net_id, "[ads] ams_net_id")
        if self.local_net_id is not None:
            check_net_id(self.local_net_id, "[ads] local_net_id")
        if self.heartbeat_period_ms >= self.watchdog_ms:
            raise ConfigError("[ads] heartbeat_period_ms must be below watchdog_ms")
        if not isinstance(self.wrench_feedforward, bool):
            raise ConfigError(f"[ads] wrench_feedforward must be true or false, got {self.wrench_feedforward!r}")
        if self.drive_kffa is not None:
            values = self.drive_kffa
            if (
                not isinstance(values, tuple | list)
                or len(values) != 6
                or not all(
                    isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) and v > 0
                    for v in values
                )
            ):
                raise ConfigError(
                    f"[ads] drive_kffa must be six positive numbers (x, y, z kg; alpha, beta, gamma kg m^2), got "
                    f"{values!r}; copy the Kffa values of the XPlanar driver's axis controllers"
                )
            object.__setattr__(self, "drive_kffa", tuple(float(v) for v in values))
        if self.wrench_feedforward and self.drive_kffa is None:
            raise ConfigError(
                "[ads] wrench_feedforward = true needs drive_kffa: the driver's Kffa per mover axis (x, y, z kg; "
                "alpha, beta, gamma kg m^2), as configured in the XPlanar driver"
            )

    @property
    def cycle_period(self) -> float:
        """Seconds per setpoint."""
        return self.cycle_time_ms * 1e-3

    @property
    def layout(self) -> PlcLayout:
        """The structs' layout for :attr:`movers` movers."""
        return plc_layout(self.movers)

    @property
    def setpoints_per_request(self) -> int:
        """Setpoints that fit in one ADS request (room left for the sum-write headers)."""
        return max(1, (self.max_request_bytes - 64) // self.layout.setpoint_size)

    @property
    def states_per_request(self) -> int:
        """Log entries that fit in one ADS read."""
        return max(1, (self.max_request_bytes - 64) // self.layout.state_size)

    def expected_symbols(self) -> dict[str, tuple[str, int, str]]:
        """TOML key -> (symbol name, size in bytes, expected PLC type name)."""
        s = self.symbols
        layout = self.layout
        return {
            "setpoints": (
                s.setpoints,
                self.buffer_size * layout.setpoint_size,
                f"ARRAY [0..{self.buffer_size - 1}] OF ST_MagBotSetpoint",
            ),
            "write_count": (s.write_count, 4, "UDINT"),
            "heartbeat": (s.heartbeat, 4, "UDINT"),
            "command": (s.command, 4, "UDINT"),
            "status": (s.status, layout.status_size, "ST_MagBotStatus"),
            "state_log": (
                s.state_log,
                self.log_size * layout.state_size,
                f"ARRAY [0..{self.log_size - 1}] OF ST_MagBotState",
            ),
            "version": (s.version, 4, "UDINT"),
            "movers": (s.movers, 4, "UDINT"),
            "online_change": (s.online_change, 4, "UDINT"),
        }

    def optional_symbols(self) -> dict[str, tuple[str, int, str]]:
        """Symbols a PLC may leave out (looked up on first use): TOML key -> (name, size, type name)."""
        return {"imu": (self.symbols.imu, IMU_SIZE, "ST_MagBotImu")}


def check_ring_size(size: int, key: str) -> int:
    """Ring sizes must be powers of two: slots are ``count MOD size`` with free-running UDINT counters, and only a
    size that divides 2^32 keeps consecutive counts in consecutive slots across the counter's wrap."""
    if size & (size - 1):
        raise ConfigError(
            f"[ads] {key} = {size} is not a power of two; the ring indexes slots by a wrapping 32-bit counter, "
            f"which only works for powers of two (e.g. {1 << (size.bit_length() - 1)} or {1 << size.bit_length()}); "
            "change the PLC's constant to match"
        )
    return size


def check_net_id(net_id: str, what: str = "AMS net id") -> str:
    """Return ``net_id`` if it is six dotted numbers 0-255, else raise ConfigError."""
    parts = net_id.split(".") if isinstance(net_id, str) else []
    if len(parts) != 6 or not all(p.isdigit() and 0 <= int(p) <= 255 for p in parts):
        raise ConfigError(
            f"{what} {net_id!r} is not an AMS net id; it has six numbers 0-255, e.g. 5.80.201.232.1.1 "
            "(TwinCAT: System > Routes > NetId Management)"
        )
    return net_id


_HOSTNAME = re.compile(
    r"^(?=.{1,253}$)[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?(\.[A-Za-z0-9]([A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*$"
)


def check_address(address: str, what: str = "--ip") -> str:
    """``address`` if it is an IPv4 address or a host name, optionally ``:port`` (1-65535); else ConfigError."""
    host, sep, port = address.strip().rpartition(":") if ":" in address else (address.strip(), "", "")
    if sep and not (port.isdigit() and 1 <= int(port) <= 65535):
        raise ConfigError(f"{what} {address!r}: the port after ':' must be 1-65535, e.g. 192.168.0.10:48898")
    try:
        ipaddress.IPv4Address(host)
        return address
    except ValueError:
        pass
    if host.replace(".", "").isdigit() or not _HOSTNAME.match(host):
        raise ConfigError(
            f"{what} {address!r} is not an IP address or host name; give e.g. 192.168.0.10 (optionally :port)"
        )
    return address


def ads_config_from_dict(table: dict[str, Any], source: str = "[ads]") -> AdsConfig:
    """Build an AdsConfig from a parsed ``[ads]`` table; unknown keys and wrong types raise ConfigError."""
    if not isinstance(table, dict):
        raise ConfigError(f"{source} must be a table, got {type(table).__name__}")
    known = {f.name for f in fields(AdsConfig)}
    values: dict[str, Any] = {}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(f"{source}: unknown key {key!r}; known keys: {', '.join(sorted(known))}")
        if key == "symbols":
            values[key] = _symbols_from_dict(value, f"{source}.symbols")
        elif key in ("ams_net_id", "ip", "local_net_id"):
            if not isinstance(value, str):
                raise ConfigError(f"{source} {key} must be a string, got {value!r}")
            values[key] = value
        else:
            values[key] = value
    try:
        return AdsConfig(**values)
    except ConfigError as exc:  # name the file: "lab.toml: [ads] port must be ..."
        file = source.removesuffix("[ads]").rstrip(": ")
        raise ConfigError(f"{file}: {exc}" if file else str(exc)) from None


def _symbols_from_dict(table: Any, source: str) -> AdsSymbols:
    if not isinstance(table, dict):
        raise ConfigError(f"{source} must be a table of symbol names")
    known = {f.name for f in fields(AdsSymbols)}
    for key, value in table.items():
        if key not in known:
            raise ConfigError(f"{source}: unknown key {key!r}; known keys: {', '.join(sorted(known))}")
        if not isinstance(value, str) or not value.strip():
            raise ConfigError(f"{source} {key} must be a non-empty symbol name, got {value!r}")
    return replace(AdsSymbols(), **table)


def load_ads_config(path: str | Path | None) -> AdsConfig:
    """The ``[ads]`` table of a plant TOML: a file path or a bundled plant name such as ``"lab"``.

    None, or a file without an ``[ads]`` table, gives the defaults.
    """
    if path is None:
        return AdsConfig()
    if not isinstance(path, str | Path):
        raise ConfigError(
            "the [ads] table is read from a plant file: give its path or a bundled plant name, "
            f"not {type(path).__name__}"
        )
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"plant file {p} is a directory; give a .toml file (or 'lab')")
    if p.is_file():
        from magbot6d.files import read_text_file

        source, text = str(p), read_text_file(p, "plant file")
    elif "/" not in str(path) and not str(path).endswith(".toml"):
        resource = resources.files("magbot6d") / "data" / f"{path}.toml"
        if not resource.is_file():
            raise ConfigError(f"no plant file {str(path)!r} and no bundled plant of that name")
        source, text = f"bundled plant {str(path)!r}", resource.read_text(encoding="utf-8")
    else:
        raise ConfigError(f"plant file {p} not found")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{source}: not valid TOML: {exc}") from None
    if "ads" not in data:
        return AdsConfig()
    return ads_config_from_dict(data["ads"], f"{source}: [ads]")
