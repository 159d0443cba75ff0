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

The connection, raw ADS access and the fault latch are :mod:`magbot6d.backends.ads_transport`, symbol look-up and
ADS error classification :mod:`magbot6d.backends.ads_symbols`, the setpoint check
:mod:`magbot6d.backends.ads_guard`; their public names are importable from here too.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass, replace
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from magbot6d.backends.ads_config import (
    FEATURE_WRENCH,
    FLAG_DETACHED,
    FLAG_REST,
    PLC_TO_SI,
    SI_TO_PLC,
    STATE_NAMES,
    STATE_SAFE_STOP,
    STATE_STOPPING,
    AdsConfig,
    describe_faults,
)
from magbot6d.backends.ads_guard import check_setpoints as check_setpoints
from magbot6d.backends.ads_symbols import ADSERR_SYMBOL_NOT_FOUND as ADSERR_SYMBOL_NOT_FOUND
from magbot6d.backends.ads_symbols import ADSIGRP_SYM_VERSION as ADSIGRP_SYM_VERSION
from magbot6d.backends.ads_symbols import ImuReading as ImuReading
from magbot6d.backends.ads_symbols import ResolvedSymbol as ResolvedSymbol
from magbot6d.backends.ads_symbols import ads_error_text as ads_error_text
from magbot6d.backends.ads_symbols import is_no_answer as is_no_answer
from magbot6d.backends.ads_symbols import is_symbol_not_found as is_symbol_not_found
from magbot6d.backends.ads_symbols import resolve_symbol as resolve_symbol
from magbot6d.backends.ads_symbols import symbol_problem as symbol_problem
from magbot6d.backends.ads_transport import _U32
from magbot6d.backends.ads_transport import AdsTransport as AdsTransport
from magbot6d.backends.base import BackendState, FloatArray, SetpointBlock
from magbot6d.cell.model import Cell
from magbot6d.errors import BackendError, ConfigError
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.mechanism.load import MagBotLoad
from magbot6d.kinematics import Kinematics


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


class AdsBackend(AdsTransport):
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
        cell: Cell | None = None,
    ) -> None:
        config = config or AdsConfig()
        if cell is not None and cell.movers != config.movers:
            config = replace(config, movers=cell.movers)  # the cell's K is what the PLC must drive
        super().__init__(plc, ip, config)
        self.cell = cell if cell is not None else Cell(plant, config.movers, ((0, 1),) if config.movers >= 2 else ())
        """The cell driven: its K movers (one ring row each cycle) and the MagBots the guard checks."""
        plant = self.cell.plant if cell is not None else plant
        self._layout = self.config.layout
        self.plant = plant
        self._kin = Kinematics(plant.platform)
        self._dt = self.config.cycle_period
        self._queue = deque()
        self._queued = 0
        self._tail: np.void | None = None  # last setpoint accepted (PLC units)
        # The whole motion prepare() checked with the one guard (packed, as planned) and how far it was sent: its
        # chunks are then only compared with it, not checked again (the loop writes many small chunks a second).
        self._checked: np.ndarray | None = None
        self._checked_sent = 0
        self._write_count = 0
        self._read_count = 0
        self._log_count = 0
        self._log_read = 0
        self._cycle = 0
        self._t_progress = time.monotonic()
        self._heartbeat = 0
        self._t_heartbeat = 0.0
        self._status = None
        self._armed = False
        self._last_seq = None
        self._executed0 = 0
        self._dynamics: MagBotLoad | None = None  # built on the first prepared block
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
            parts.append(("setpoints", slot * self._layout.setpoint_size, records[:first].tobytes()))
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
        out = np.empty(count, self._layout.setpoint)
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
        if not self._continues_checked(records, empty):
            coupled = block.coupled_magbots(self.cell.magbot_count)
            self.check_records(records, previous=previous, actual=actual, coupled=coupled)  # before any encoding
        planned_tail = records[-1].copy()  # the next chunk's steps are checked against the plan, not the encoding
        if block.wrench_feedforward is not None:
            records["acc"] = self._encode(block, block.wrench_feedforward) * SI_TO_PLC
        seq0 = self._write_count + self._queued
        records["seq"] = (np.arange(seq0 + 1, seq0 + 1 + len(records)) % _U32).astype("<u4")
        self._queue.append(records)
        self._queued += len(records)
        self._tail = planned_tail
        self._advance_checked(planned_tail, len(records))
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
            size = self._layout.state_size
            parts = [("state_log", slot * size, first * size)]
            if first < take:
                parts.append(("state_log", 0, (take - first) * size))
            raw += self._sum_read(parts, "reading the state log")
            start += take
        entries = np.frombuffer(bytes(raw), self._layout.state)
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
        self._checked = None

    def close(self) -> None:
        if self._closed:
            return
        if self._fault is None and (self._queued or self._write_count != self._read_count):
            self._interrupt()
        self._close_connection()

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
        """A whole motion before it is streamed (:func:`magbot6d.motion.execution.stream` calls it once): every row goes
        through the one guard here, so :meth:`write_setpoints` checks its first chunk in full (where it joins the
        machine) and only compares the following ones with the checked rows (any other chunk is checked in full).
        With ``[ads] wrench_feedforward``, fill ``wrench_feedforward`` with the MagBot's dynamic load on the rows with
        the MagBot on (:func:`magbot6d.motion.feedforward.dynamic_load`, the simulation's model of this plant), which
        :meth:`write_setpoints` then sends through the acceleration setpoints. Otherwise, or when the block carries
        a wrench already, the block as it is. Callers of :meth:`write_setpoints` who stream by hand call it first.
        """
        self._checked = None
        if len(block) == 0:
            return block
        self._check_whole(block)
        if not self.config.wrench_feedforward or block.wrench_feedforward is not None:
            return block
        if not block.is_coupled().any():
            return block
        if self.cell.movers != 2 or self.cell.magbots != ((0, 1),):
            raise ConfigError(
                "[ads] wrench_feedforward encodes one MagBot's load on movers 0 and 1; this cell has "
                f"{self.cell.movers} movers and MagBots {list(self.cell.magbots)}: set it to false for a whole cell"
            )
        if self._dynamics is None:
            from magbot6d.mechanism.load import MagBotLoad

            self._dynamics = MagBotLoad(self.plant)  # the MagBot's rigid bodies in NumPy: no MuJoCo needed
        from magbot6d.motion.feedforward import dynamic_load

        assert self.config.drive_kffa is not None  # AdsConfig refuses wrench_feedforward without it
        return replace(block, wrench_feedforward=dynamic_load(block, self._dynamics, self.config.drive_kffa))

    def _check_whole(self, block: SetpointBlock) -> None:
        """The one guard on every row of the planned block before anything of it is sent; remembers it as checked.
        Where it joins the machine (the queued tail, or the movers' actual pose) is checked with its first chunk."""
        self._check_usable()
        records = self.pack(block)
        self.check_records(records, coupled=block.coupled_magbots(self.cell.magbot_count))
        self._checked, self._checked_sent = records, 0

    def _advance_checked(self, tail: np.void, count: int) -> None:
        """After queueing ``count`` rows ending in ``tail``: move on in the checked motion, or forget it when the
        rows were not its next ones."""
        checked, start = self._checked, self._checked_sent
        if checked is not None and start + count <= len(checked) and np.array_equal(checked[start + count - 1], tail):
            self._checked_sent = start + count
        else:
            self._checked = None

    def _continues_checked(self, records: np.ndarray, empty: bool) -> bool:
        """Whether ``records`` are the next rows of the motion :meth:`prepare` checked, exactly as checked (then
        they need no second check); its first chunk is checked again against the state at the moment of sending."""
        checked, start = self._checked, self._checked_sent
        if checked is None or start == 0 or empty or start + len(records) > len(checked):
            return False
        rows = checked[start : start + len(records)]
        same = all(np.array_equal(rows[key], records[key]) for key in ("time", "pos", "vel", "acc", "flags"))
        return bool(same)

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
        if block.mover_count != self.config.movers:
            raise BackendError(
                f"a block of {block.mover_count} movers for a PLC that drives {self.config.movers}; nothing was sent"
            )
        records = np.zeros(len(block), self._layout.setpoint)
        records["time"] = block.time
        records["pos"] = block.position * SI_TO_PLC
        records["vel"] = block.velocity * SI_TO_PLC
        records["acc"] = block.acceleration * SI_TO_PLC
        at_rest = np.all(np.abs(records["vel"]) <= self.config.rest_velocity_mm_s, axis=(1, 2))
        detached = ~block.is_coupled()
        records["flags"] = (np.where(at_rest, FLAG_REST, 0) | np.where(detached, FLAG_DETACHED, 0)).astype("<u4")
        return records

    def check_records(
        self,
        records: np.ndarray,
        *,
        previous: np.void | None = None,
        actual: FloatArray | None = None,
        coupled: NDArray[np.bool_] | None = None,
    ) -> None:
        """Raise BackendError if the setpoints break a mover limit (see the module docstring); PLC units in.
        ``coupled``: (N, M) which MagBots ride in each row (None: from the records' FLAG_DETACHED)."""
        check_setpoints(
            records,
            self.plant,
            self.config,
            self._kin,
            previous=previous,
            actual=actual,
            magbots=self.cell.magbot_array(),
            coupled=coupled,
            magbot_ids=np.array(self.cell.magbot_ids, dtype=np.intp) if self.cell.magbot_ids else None,
        )


def open_ads_backend(
    plc: str | None = None,
    ip: str | None = None,
    plant: Plant | None = None,
    plant_path: str | None = None,
    movers: int = 2,
    cell: Cell | None = None,
) -> AdsBackend:
    """The CLI's ``--backend ads --plc AMS_NET_ID [--ip ADDRESS] [--plant FILE]``: config from the plant TOML.

    ``movers``: the cell's K, which the PLC program must drive (its ``GVL_MagBot.nMovers``, checked at connect);
    ``cell``: the whole cell (its movers and MagBots for the guard; overrides ``movers`` and ``plant``)."""
    from magbot6d.backends.ads_config import load_ads_config

    config = load_ads_config(plant_path)
    if cell is None and movers != config.movers:
        config = replace(config, movers=movers)
    return AdsBackend(plc, ip, plant=plant or LAB_PLANT, config=config, cell=cell)
