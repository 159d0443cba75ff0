"""The emulated PLC program: the stream state machine of ``plc/FB_MagBotStream.st`` over the setpoint ring, one
cycle of MAIN at a time, its coordinated safe stop (:func:`stop_ramp`) and the state log.

Each cycle consumes one checked setpoint from the ring buffer, hands it to the driver, logs the executed cycle,
watches the heartbeat, and stops safely on underrun, lost heartbeat, bad sequence number or a stop request. A
mixin of :class:`magbot6d.backends.plc_emulator.PlcEmulator`, which holds the state.
"""

from __future__ import annotations

import math
import struct
from typing import Any

import numpy as np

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
    FLAG_REST,
    PLC_FINITE_LIMIT,
    PLC_MAX_RAMP_TIME,
    STATE_IDLE,
    STATE_SAFE_STOP,
    STATE_STARTING,
    STATE_STOPPING,
    STATE_STREAMING,
    STOP_DECEL_DEG_S2,
    STOP_DECEL_MM_S2,
    AdsConfig,
    PlcLayout,
)
from magbot6d.backends.plc_driver import _U32, EmulatedDriver


class StreamStateMachine(EmulatedDriver):
    """FB_MagBotStream and MAIN of :class:`~magbot6d.backends.plc_emulator.PlcEmulator` (a mixin: the emulator
    holds the state declared here)."""

    config: AdsConfig
    movers: int
    _layout: PlcLayout
    heartbeat_timeout_cycles: int
    executed: list[np.void]
    max_executed: int
    stop_ramps: list[list[tuple[np.ndarray, np.ndarray, np.ndarray]]]
    _engine: Any
    _out: tuple[Any, Any, Any] | None
    _stop_after: bool
    _pending_log: np.void | None
    _braked_at: np.ndarray | None
    _ramp: tuple[np.ndarray, np.ndarray, np.ndarray]
    _ramp_step: int
    _first_setpoint: bool
    _start_pending: bool
    _start_wait: int
    _last_heartbeat: int
    _heartbeat_age: int
    _last_flags: int
    _check_speed_xy: float
    _check_speed: np.ndarray
    _check_step: np.ndarray
    _check_start_step: np.ndarray

    # ------------------------------------------------------------------ the PLC's variables in the process image

    def _read_u32(self, key: str) -> int:
        if key not in self._sym:
            return 0
        return int(struct.unpack_from("<I", self.memory.image, self._sym[key].offset)[0])

    def _write_u32(self, key: str, value: int) -> None:
        if key in self._sym:
            struct.pack_into("<I", self.memory.image, self._sym[key].offset, value % _U32)

    def _write_status(self) -> None:
        if "status" in self._sym:
            base = self._sym["status"].offset
            self.memory.image[base : base + self._layout.status_size] = self.status.tobytes()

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
        zero = np.zeros((self.movers, 6))
        self._out = (self._last_pos.copy(), zero, zero.copy())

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
            self._drive(pos, vel, np.zeros((self.movers, 6)))
        else:  # the driver holds the movers where they are (where they braked to, after a brake)
            held = np.asarray(self.status["set"] if self._braked_at is None else self._braked_at, float)
            self._drive(held, np.zeros((self.movers, 6)), np.zeros((self.movers, 6)))
        self._write_imu()

    def _setpoint_ok(self, record: np.void) -> bool:
        """FB_MagBotStream.M_SetpointOk: finite, within the PLC's velocity limits, no step beyond one cycle's
        worth from the last setpoint sent (or, for a stream's first, from the actual pose)."""
        k = self.movers
        values = np.frombuffer(record.tobytes(), "<f8", 1 + 18 * k)  # fTime, aPos, aVel, aAcc: every mover's
        if not np.abs(values).max() < PLC_FINITE_LIMIT:  # NaN fails the comparison too
            return False
        pos, vel = values[1 : 1 + 6 * k].reshape(k, 6), values[1 + 6 * k : 1 + 12 * k].reshape(k, 6)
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
                    self._last_vel = np.zeros((self.movers, 6))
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
            base = self._sym["setpoints"].offset + (read_count % n) * self._layout.setpoint_size
            record = np.frombuffer(self.memory.image, self._layout.setpoint, 1, base)[0].copy()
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
        entry = np.zeros(1, self._layout.state)[0]
        entry["time"] = record["time"]
        entry["act"] = st["act"]
        entry["set"] = record["pos"]
        entry["wrench"] = st["wrench"]
        entry["cycle"] = st["cycle"]
        entry["seq"] = record["seq"]
        slot = log_count % self.config.log_size
        size = self._layout.state_size
        base = self._sym["state_log"].offset + slot * size
        self.memory.image[base : base + size] = entry.tobytes()
        st["log_count"] = (log_count + 1) % _U32


def stop_ramp(
    position: Any, velocity: Any, period: float, decel: float = STOP_DECEL_MM_S2, decel_rot: float = STOP_DECEL_DEG_S2
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The PLC's coordinated stop from the last setpoint (PLC units), as M_PlanStop/M_StopStep in the ST.

    Both movers keep their last direction and share one ramp time T, chosen so that no axis decelerates faster
    than ``decel`` (x-y as a vector, z) or ``decel_rot`` (angles): p(t) = p0 + v0 (t - t^2 / 2T),
    v(t) = v0 (1 - t/T), t = dt, 2 dt, ..., T. Sharing T keeps the pair's relative motion a straight extrapolation,
    so the linkage is not pulled apart by two different braking profiles. A ramp has at least one sample: from
    rest (T = 0) it is one hold sample, so the stop still comes in the cycle of a setpoint. Every mover of the
    stream (K of them) shares the ramp. Returns (pos, vel, acc), each (n, K, 6).
    """
    p0 = np.asarray(position, float).reshape(-1, 6)
    v0 = np.asarray(velocity, float).reshape(-1, 6)
    ramp_time = max(
        float(np.linalg.norm(v0[:, :2], axis=1).max()) / decel,
        float(np.abs(v0[:, 2]).max()) / decel,
        float(np.abs(v0[:, 3:]).max()) / decel_rot,
    )
    if not 0.0 <= ramp_time <= PLC_MAX_RAMP_TIME:  # not finite: hold where the last setpoint was
        ramp_time, v0 = 0.0, np.zeros_like(p0)
    if ramp_time <= 0.0:
        return p0[None].copy(), np.zeros((1, *p0.shape)), np.zeros((1, *p0.shape))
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
