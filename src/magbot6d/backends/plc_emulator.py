"""A small TwinCAT PLC emulator on top of :class:`pyads.testserver.AdsTestServer`, for tests and benchmarks.

It speaks the real AMS/ADS protocol on loopback (the client is pyads' native AdsLib, unchanged) and runs, in a
thread at the cycle rate, the same state machine as ``plc/FB_MagBotStream.st``: consume one setpoint per cycle
from the ring buffer, echo the set pose as the actual pose, log every executed cycle, watch the heartbeat, stop
safely on underrun, lost heartbeat, bad sequence number or a stop request.

Its parts, one concept a module (every name is importable from here):

* :mod:`magbot6d.backends.plc_ads_server`: the process image, TwinCAT's ADS answers and the AMS/TCP server;
* :mod:`magbot6d.backends.plc_driver`: the emulated XPlanar driver (TF5430) and the plant model it drives;
* :mod:`magbot6d.backends.plc_stream`: the PLC program, FB_MagBotStream's state machine over the ring, its stop;
* this module: :class:`PlcEmulator` (its state, life cycle, the PLC task) and the test motions.

Ways to make it misbehave: :meth:`PlcEmulator.freeze` (the PLC task stops, ADS still answers) and
:meth:`PlcEmulator.mute` (ADS stops answering). Every emulator stops by itself after ``lifetime_s``.
"""

from __future__ import annotations

import itertools
import math
import struct
import threading
import time
from types import TracebackType
from typing import Any

import numpy as np
from pyads import constants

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
from magbot6d.backends.plc_ads_server import (
    ADSERR_DEVICE_INVALIDGRP,
    ADSERR_DEVICE_INVALIDOFFSET,
    ADSERR_DEVICE_INVALIDSIZE,
    ADSERR_DEVICE_NOTIFYHNDINVALID,
    ADSERR_DEVICE_SRVNOTSUPP,
    ADSERR_DEVICE_SYMBOLNOTFOUND,
    ADSERR_NOERR,
    ADSIGRP_SYM_VERSION,
    INDEX_GROUP_PLC_MEMORY,
    EmulatedPlcHandler,
    PlcMemory,
    PlcSymbol,
    _FramedServer,
)
from magbot6d.backends.plc_driver import (
    _U32,
    DRIVER_ERROR_BRAKED,
    DRIVER_ERROR_PLANT,
    EchoModel,
    EmulatedDriver,
    PlantModel,
)
from magbot6d.backends.plc_stream import StreamStateMachine, stop_ramp
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics

__all__ = [
    "ADSERR_DEVICE_INVALIDGRP",
    "ADSERR_DEVICE_INVALIDOFFSET",
    "ADSERR_DEVICE_INVALIDSIZE",
    "ADSERR_DEVICE_NOTIFYHNDINVALID",
    "ADSERR_DEVICE_SRVNOTSUPP",
    "ADSERR_DEVICE_SYMBOLNOTFOUND",
    "ADSERR_NOERR",
    "ADSIGRP_SYM_VERSION",
    "CMD_RESET",
    "CMD_STOP",
    "CMD_STREAM",
    "DRIVER_ERROR_BRAKED",
    "DRIVER_ERROR_PLANT",
    "FAULT_DRIVER",
    "FAULT_HEARTBEAT",
    "FAULT_OVERFLOW",
    "FAULT_SEQUENCE",
    "FAULT_SETPOINT",
    "FAULT_STOP_REQUEST",
    "FAULT_UNDERRUN",
    "FEATURE_WRENCH",
    "FLAG_REST",
    "IMU_DTYPE",
    "IMU_SIZE",
    "INDEX_GROUP_PLC_MEMORY",
    "PLC_CONTRACT_VERSION",
    "PLC_FINITE_LIMIT",
    "PLC_LIMIT_MARGIN",
    "PLC_MAX_RAMP_TIME",
    "PLC_MAX_VELOCITY_DEG_S",
    "PLC_MAX_VELOCITY_MM_S",
    "PLC_START_TOLERANCE_DEG",
    "PLC_START_TOLERANCE_MM",
    "PLC_TO_SI",
    "SETPOINT_DTYPE",
    "SETPOINT_SIZE",
    "SI_TO_PLC",
    "STATE_DTYPE",
    "STATE_IDLE",
    "STATE_SAFE_STOP",
    "STATE_SIZE",
    "STATE_STARTING",
    "STATE_STOPPING",
    "STATE_STREAMING",
    "STATUS_DTYPE",
    "STATUS_SIZE",
    "STOP_DECEL_DEG_S2",
    "STOP_DECEL_MM_S2",
    "AdsConfig",
    "EchoModel",
    "EmulatedDriver",
    "EmulatedPlcHandler",
    "PlantModel",
    "PlcEmulator",
    "PlcMemory",
    "PlcSymbol",
    "StreamStateMachine",
    "mover_poses",
    "smooth_move_block",
    "stop_ramp",
]

_net_ids = itertools.count(1)
MAX_CATCH_UP_CYCLES = 20
"""The most cycles the emulated PLC task runs back to back after the host stalled it (20 ms at 1 kHz)."""


class PlcEmulator(StreamStateMachine):
    """An emulated TwinCAT PLC running the magbot6d contract, reachable over ADS on 127.0.0.1.

    Args:
        config: the contract to serve (symbol names, buffer and log sizes, cycle time).
        initial_pose: (K, 6) initial actual mover poses, m and rad (K = ``config.movers``, the PLC program's
            GVL_MagBot.cMovers; default for the paper's two: movers 300 mm apart, 1 mm high).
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
        port: int = 0,
    ) -> None:
        self.config = config or AdsConfig()
        self.cycle_period = self.config.cycle_period
        self.heartbeat_timeout_cycles = max(1, round(heartbeat_timeout_s / self.cycle_period))
        self.lifetime_s = lifetime_s
        self.stalled_cycles = 0
        """Cycles the emulated clock dropped because the host stalled the PLC task (see ``MAX_CATCH_UP_CYCLES``)."""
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
        self.movers = int(self.config.movers)
        """K, the movers the emulated program drives per ring row (GVL_MagBot.cMovers, served as nMovers)."""
        self._layout = self.config.layout
        self.setpoints = np.zeros(n, self._layout.setpoint)
        self._version_value = version
        self._write_u32("version", version)
        self._write_u32("movers", self.movers)
        k = self.movers
        if initial_pose is None and k != 2:
            raise ValueError(f"an emulator of {k} movers needs their initial_pose, ({k}, 6)")
        pose = np.zeros((2, 6)) if initial_pose is None else np.asarray(initial_pose, float).reshape(k, 6)
        if initial_pose is None:
            pose[0, :3] = (0.33, 0.36, 0.001)
            pose[1, :3] = (0.63, 0.36, 0.001)
        self.status = np.zeros(1, self._layout.status)[0]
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
        self.mover_enabled = [True] * k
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
        self.brakes: list[tuple[int, str, tuple[float, ...]]] = []
        """(PLC cycle, why, each mover's braking time in s) of every cycle in which the movers were left without a
        setpoint and braked on their own (TF5430's reaction); the emulated PLC program never does this, the list
        guards that."""
        self._braking: list[tuple[np.ndarray, np.ndarray]] = []
        self._braked_at: np.ndarray | None = None
        self._brake_decel = LAB_PLANT.mover.acceleration_max * 1e3  # mm/s^2, the movers' own maximum
        self._brake_decel_rot = math.degrees(LAB_PLANT.mover.yaw_acceleration_max)  # deg/s^2
        self._last_pos = np.array(self.status["act"], float)
        self._last_vel = np.zeros((k, 6))
        self._ramp: tuple[np.ndarray, np.ndarray, np.ndarray] = (np.empty((0, k, 6)),) * 3
        self._ramp_step = 0
        self.stop_ramps: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]] = []
        """Each safe stop's ramp: (pos, vel, acc) per cycle in PLC units (mm, deg)."""
        self.executed: list[np.void] = []
        """Every setpoint record the PLC executed (raw, PLC units), oldest first."""
        self.max_executed = 200_000
        self._frozen = False
        self._run = False
        self._thread: threading.Thread | None = None
        self.server = _FramedServer(handler=self.handler, ip_address="127.0.0.1", port=port, logging=False)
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
    def start(self, clock: str = "wall", cycles_per_read: int = 1) -> PlcEmulator:
        """Serve ADS and run the PLC task: ``clock="wall"`` (default) in a thread at the cycle rate, as a PLC;
        ``clock="reads"`` (for tests of a study's logic over ADS): no thread, ``cycles_per_read`` PLC cycles
        before each ADS read request is answered, so the emulated time advances only while the client polls and
        a stalled host can cause neither an underrun nor a lost heartbeat or watchdog (those are tested on the
        wall clock). A client that keeps more setpoints queued than its polls between two writes cost cycles
        never starves this PLC."""
        if clock not in ("wall", "reads"):
            raise ValueError(f"clock must be 'wall' or 'reads', got {clock!r}")
        if cycles_per_read < 1:
            raise ValueError(f"cycles_per_read must be at least 1, got {cycles_per_read}")
        self.server.start()
        if clock == "reads":
            self.handler.before_read = lambda: self.tick(cycles_per_read)
            return self
        self._run = True
        self._thread = threading.Thread(target=self._loop, name="plc-emulator", daemon=True)
        self._thread.start()
        return self

    def tick(self, cycles: int = 1) -> None:
        """Run ``cycles`` PLC cycles now (unless frozen): the PLC task stepped by hand, for tests."""
        if self._frozen:
            return
        with self.memory.lock:
            for _ in range(cycles):
                self._cycle()
            self._write_status()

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
            if due > MAX_CATCH_UP_CYCLES:
                # The host stalled this thread (another thread held the GIL, a loaded machine): a real PLC task
                # never stalls, so the emulated clock slows down instead of running a burst of cycles in which the
                # client had no chance to write (a false heartbeat loss or underrun that no machine would show).
                self.stalled_cycles += due - MAX_CATCH_UP_CYCLES
                done += due - MAX_CATCH_UP_CYCLES
                due = MAX_CATCH_UP_CYCLES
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
