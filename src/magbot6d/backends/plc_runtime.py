"""The shipped PLC program run cycle by cycle against stubs of the Beckhoff interfaces, in simulated time.

The stubs behave as Beckhoff documents TF5430 (Tc3_Mc3PlanarMotion) and TF5890 (Tc3_XPlanarUtility); where the
documentation at hand says nothing, the choice is stated (and listed in ``plc/CONTRACT.md``):

* A command method of ``MC_PlanarMover`` (``StartExternalSetpointGeneration``, ``SetExternalSetpoint``,
  ``StopExternalSetpointGeneration``) is latched in the mover object; ``Update()`` hands what was latched to the
  motion controller and reads the mover's state (``MCTOPLC``) back. The controller runs after the PLC cycle. So
  a command leaves in the cycle of the ``Update()`` that follows it: calling ``Update()`` before the state machine
  delays every command by a cycle (the order Beckhoff's example avoids).
* ``StartExternalSetpointGeneration`` is rejected (the feedback's ``Error``, ``ErrorId``) when the mover is not
  ``Enabled``, has an error, or already runs a command; accepted, the mover's ``CommandMode`` becomes
  ``ExternalSetpointGeneration`` (105) and the feedback is ``Busy``.
* While external setpoint generation runs, every controller cycle needs a setpoint (TF5430: "must be called each
  PLC cycle"), and ``StopExternalSetpointGeneration`` must come in the cycle of the last one. A cycle without a
  setpoint makes the mover brake on its own at maximum dynamics: recorded in :attr:`XPlanarDriver.brakes`, the
  mover leaves external setpoint generation and reports an error (``MCTOPLC.STD.ErrorCode``).
* A feedback's outputs change only when the feedback is updated (``Update()``, or calling it).
* The movers follow their setpoints ideally (the actual pose is the last setpoint received).
* ``TcIoMover(i).ScopeAdr.GetOutputForce()`` returns a pointer to the controller's output force or 0 (no scope
  data): :attr:`XpuStub.forces_valid`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from magbot6d.plc import st_sources, st_sources_for_movers
from magbot6d.plc.interpreter import Elementary, Pointer, StProgram, StructType, StructValue, to_plain

COMMAND_MODE_IDLE = 0
"""MCTOPLC.STD.CommandMode with no command (stub value)."""
COMMAND_MODE_EXTERNAL = 105
"""MCTOPLC.STD.CommandMode during external setpoint generation (GVL_MagBot.cCommandModeExternal)."""
PLANAR_STATES = {"Disabled": 0, "Enabling": 1, "Enabled": 2, "Disabling": 3, "Resetting": 4, "ErrorPending": 5}
PLANAR_STATES["Error"] = 6
"""The Planar objects' states (TF5430 state diagram); the numbers are the stub's own."""
ERROR_START_REJECTED = 0x4E01
"""The stub's ErrorId of a rejected StartExternalSetpointGeneration."""
ERROR_BRAKED = 0x4E02
"""The stub's MCTOPLC.STD.ErrorCode after a cycle without a setpoint (the mover braked on its own)."""

_AXES = ("x", "y", "z", "a", "b", "c")
_MOVER_VECTOR = StructType("MoverVector", [(a, Elementary("LREAL")) for a in _AXES])


def mover_vector(values: Any = (0.0,) * 6) -> StructValue:
    """A MoverVector value (x, y, z, a, b, c)."""
    return StructValue(_MOVER_VECTOR, {a: float(v) for a, v in zip(_AXES, values, strict=True)})


def vector_values(v: StructValue) -> tuple[float, ...]:
    return tuple(float(v.values[a]) for a in _AXES)


class Feedback:
    """MC_PlanarFeedback: the command's state as the controller sets it; outputs only change on ``Update()``."""

    def __init__(self) -> None:
        self.Busy = False
        self.Done = False
        self.Error = False
        self.Aborted = False
        self.ErrorId = 0
        self._state = {"Busy": False, "Done": False, "Error": False, "Aborted": False, "ErrorId": 0}
        self.updates = 0

    def _set(self, **state: Any) -> None:
        self._state.update(state)

    def Update(self) -> None:  # noqa: N802 - the Beckhoff name
        self.updates += 1
        for key, value in self._state.items():
            setattr(self, key, value)

    def __call__(self) -> None:
        self.Update()


@dataclass
class SetpointRecord:
    """One setpoint as the controller received it."""

    controller_cycle: int
    plc_cycle: int
    """The PLC cycle whose program called SetExternalSetpoint."""
    position: tuple[float, ...]
    velocity: tuple[float, ...]
    acceleration: tuple[float, ...]


@dataclass
class MoverModel:
    """The controller side of one mover."""

    index: int
    state: int = PLANAR_STATES["Enabled"]
    error_code: int = 0
    command_mode: int = COMMAND_MODE_IDLE
    external: bool = False
    position: tuple[float, ...] = (0.0,) * 6
    reject_start: bool = False
    start_feedback: Feedback | None = None
    inbox: list[tuple[Any, ...]] = field(default_factory=list)
    setpoints: list[SetpointRecord] = field(default_factory=list)
    starts: list[int] = field(default_factory=list)
    stops: list[int] = field(default_factory=list)
    rejected: list[int] = field(default_factory=list)
    ignored: int = 0


class Mover:
    """MC_PlanarMover as the PLC sees it (``MCTOPLC``, the command methods, ``Update``)."""

    def __init__(self, driver: XPlanarDriver) -> None:
        self._driver = driver
        self._model = driver.add(self)
        self._outbox: list[tuple[Any, ...]] = []
        self.MCTOPLC = SimpleNamespace(
            STD=SimpleNamespace(State=self._model.state, CommandMode=COMMAND_MODE_IDLE, ErrorCode=0),
            ACT=SimpleNamespace(ActPos=mover_vector(self._model.position), ActVelo=mover_vector()),
        )

    @property
    def model(self) -> MoverModel:
        return self._model

    def StartExternalSetpointGeneration(self, feedback: Feedback, options: Any) -> None:  # noqa: N802
        self._outbox.append(("start", feedback, self._driver.plc_cycle))

    def SetExternalSetpoint(self, pos: StructValue, vel: StructValue, acc: StructValue) -> None:  # noqa: N802
        self._outbox.append(("set", vector_values(pos), vector_values(vel), vector_values(acc), self._driver.plc_cycle))

    def StopExternalSetpointGeneration(self, feedback: Feedback) -> None:  # noqa: N802
        self._outbox.append(("stop", feedback, self._driver.plc_cycle))

    def Update(self) -> None:  # noqa: N802
        self._model.inbox.extend(self._outbox)
        self._outbox = []
        m = self._model
        self.MCTOPLC.STD.State = m.state
        self.MCTOPLC.STD.CommandMode = m.command_mode
        self.MCTOPLC.STD.ErrorCode = m.error_code
        self.MCTOPLC.ACT.ActPos = mover_vector(m.position)


class XPlanarDriver:
    """The motion controller side of all movers: one :meth:`cycle` after each PLC cycle."""

    def __init__(self) -> None:
        self.movers: list[MoverModel] = []
        self.plc_cycle = 0
        self.controller_cycle = 0
        self.brakes: list[tuple[int, int, str]] = []
        """(controller cycle, mover index, why) of every cycle a mover braked on its own."""

    def add(self, mover: Mover) -> MoverModel:
        model = MoverModel(len(self.movers) + 1)
        self.movers.append(model)
        return model

    def cycle(self) -> None:
        self.controller_cycle += 1
        now = self.controller_cycle
        for m in self.movers:
            got_setpoint = False
            inbox, m.inbox = m.inbox, []
            for message in inbox:
                kind = message[0]
                if kind == "start":
                    feedback = message[1]
                    if m.state != PLANAR_STATES["Enabled"] or m.error_code or m.external or m.reject_start:
                        feedback._set(Error=True, ErrorId=ERROR_START_REJECTED, Busy=False)
                        m.rejected.append(now)
                    else:
                        m.external = True
                        m.command_mode = COMMAND_MODE_EXTERNAL
                        m.start_feedback = feedback
                        feedback._set(Busy=True, Done=False, Error=False, Aborted=False, ErrorId=0)
                        m.starts.append(now)
                elif kind == "set":
                    if m.external:
                        got_setpoint = True
                        m.position = message[1]
                        m.setpoints.append(SetpointRecord(now, message[4], message[1], message[2], message[3]))
                    else:
                        m.ignored += 1
                elif kind == "stop":
                    feedback = message[1]
                    if not m.external:
                        feedback._set(Error=True, ErrorId=ERROR_START_REJECTED)
                        continue
                    if not got_setpoint:
                        self.brakes.append((now, m.index, "StopExternalSetpointGeneration without a setpoint"))
                    m.external = False
                    m.command_mode = COMMAND_MODE_IDLE
                    m.stops.append(now)
                    if m.start_feedback is not None:
                        m.start_feedback._set(Busy=False, Done=True)
                    feedback._set(Done=True)
            if m.external and not got_setpoint:
                self.brakes.append((now, m.index, "a cycle without a setpoint"))
                m.external = False
                m.command_mode = COMMAND_MODE_IDLE
                m.error_code = ERROR_BRAKED
                if m.start_feedback is not None:
                    m.start_feedback._set(Busy=False, Aborted=True, ErrorId=ERROR_BRAKED)

    def abort(self, index: int) -> None:
        """The controller aborts mover ``index``'s external setpoint generation (another command took over)."""
        m = self.movers[index - 1]
        m.external = False
        m.command_mode = COMMAND_MODE_IDLE
        if m.start_feedback is not None:
            m.start_feedback._set(Busy=False, Aborted=True, ErrorId=ERROR_START_REJECTED)


class ScopeStub:
    """``TcIoMover(i).ScopeAdr``: the controller's output force through a pointer (0 without scope data)."""

    def __init__(self, xpu: XpuStub, index: int) -> None:
        self._xpu = xpu
        self._index = index
        self._cell = StructValue(StructType("<force>", [("v", _MOVER_VECTOR)]), {"v": mover_vector()})

    def GetOutputForce(self) -> Any:  # noqa: N802
        if not self._xpu.forces_valid:
            return 0
        self._cell.values["v"] = mover_vector(self._xpu.forces.get(self._index, (0.0,) * 6))
        return Pointer(self._cell, "v")


class XpuStub:
    """I_TcIoXPlanarProcessingUnit of TF5890: ``TcIoMover(i).ScopeAdr.GetOutputForce()``."""

    def __init__(self) -> None:
        self.forces_valid = True
        self.forces: dict[int, tuple[float, ...]] = {}
        self._movers: dict[int, SimpleNamespace] = {}

    def TcIoMover(self, index: int) -> SimpleNamespace:  # noqa: N802
        if index not in self._movers:
            self._movers[index] = SimpleNamespace(ScopeAdr=ScopeStub(self, index))
        return self._movers[index]


class EnvironmentStub:
    """FB_TcIoXPlanarEnvironment of TF5890: ``Init(TRUE)`` is done after a few calls, then ``XpuTcIo(1)``."""

    def __init__(self, harness: StHarness) -> None:
        self._harness = harness
        self.init_calls: list[str] = []

    def Init(self, execute: bool) -> bool:  # noqa: N802
        self.init_calls.append(self._harness.running)
        return len(self.init_calls) >= 3

    def XpuTcIo(self, index: int) -> Any:  # noqa: N802
        return self._harness.xpu if index == 1 else 0


class StHarness:
    """The PLC program of ``plc/`` with its tasks: ``MAIN`` every cycle (the 1 ms motion task) and, if present,
    ``PRG_MagBotXpu`` every ``xpu_every`` cycles (its own slower task); the controller after each cycle.

    Args:
        plc: the folder with the ``.st`` sources (default: the repository's ``plc/``).
        initial: (movers, 6) initial mover poses, mm and deg.
        movers: run the program configured for this many movers per ring row
            (:func:`magbot6d.plc.st_sources_for_movers`); None: the sources as they are.
    """

    def __init__(
        self, plc: str | Path | None = None, *, initial: Any = None, xpu_every: int = 10, movers: int | None = None
    ) -> None:
        self.driver = XPlanarDriver()
        self.xpu = XpuStub()
        self.environments: list[EnvironmentStub] = []
        self.running = ""
        self.xpu_every = xpu_every
        self.cycles = 0

        def environment() -> EnvironmentStub:
            env = EnvironmentStub(self)
            self.environments.append(env)
            return env

        self.program = StProgram(
            st_sources(plc) if movers is None else st_sources_for_movers(movers, plc),
            natives={
                "MC_PlanarMover": lambda: Mover(self.driver),
                "MC_PlanarFeedback": Feedback,
                "ST_ExternalSetpointGenerationOptions": SimpleNamespace,
                "FB_TcIoXPlanarEnvironment": environment,
                "I_TcIoXPlanarProcessingUnit": None,
            },
            native_structs={"MoverVector": [(a, "LREAL") for a in _AXES]},
            constants={"MC_PLANAR_STATE": PLANAR_STATES},
        )
        self.gvl = self.program.gvl("GVL_MagBot")
        self.tasks = [name for name in ("prg_magbotxpu",) if name in self.program.instances]
        pose = np.zeros((len(self.driver.movers), 6)) if initial is None else np.asarray(initial, float)
        if initial is None and len(self.driver.movers) == 2:
            pose[0, :3] = (330.0, 360.0, 1.0)
            pose[1, :3] = (630.0, 360.0, 1.0)
        for m, p in zip(self.driver.movers, pose, strict=True):
            m.position = tuple(float(v) for v in p)
        for mover in self.mover_objects():
            mover.Update()  # the state the first cycle reads

    # ------------------------------------------------------------------ running
    def mover_objects(self) -> list[Mover]:
        return [m for m in _walk(self.program.program("MAIN").vars) if isinstance(m, Mover)]

    def cycle(self, count: int = 1) -> None:
        for _ in range(count):
            self.cycles += 1
            self.driver.plc_cycle = self.cycles
            for task in self.tasks:
                if self.cycles % self.xpu_every == 1:
                    self.running = task
                    self.program.run(task)
            self.running = "main"
            self.program.run("MAIN")
            self.running = ""
            self.driver.cycle()

    def run_until(self, predicate: Any, limit: int = 5000) -> int:
        for k in range(limit):
            if predicate():
                return k
            self.cycle()
        raise AssertionError(f"condition not reached within {limit} cycles")

    # ------------------------------------------------------------------ the contract's variables
    def set(self, name: str, value: int) -> None:
        self.gvl[name] = value

    @property
    def status(self) -> dict[str, Any]:
        return dict(to_plain(self.gvl["stStatus"]))

    @property
    def state(self) -> int:
        return int(self.gvl["stStatus"]["nState"])

    @property
    def fault(self) -> int:
        return int(self.gvl["stStatus"]["nFault"])

    def preset_counters(self, value: int) -> None:
        """Write, read and log counters at ``value`` (the UDINT wrap)."""
        self.gvl["nWriteCount"] = value
        self.gvl["stStatus"]["nReadCount"] = value
        self.gvl["stStatus"]["nLogCount"] = value

    def write(
        self,
        pos: Any,
        vel: Any | None = None,
        acc: Any | None = None,
        flags: Any = None,
        t0: float = 0.0,
        seq: Any = None,
    ) -> None:
        """Queue setpoints as Python does: the slots, then nWriteCount. ``pos`` (n, movers, 6) mm/deg."""
        pos = np.asarray(pos, float)
        n = len(pos)
        vel = np.zeros_like(pos) if vel is None else np.asarray(vel, float)
        acc = np.zeros_like(pos) if acc is None else np.asarray(acc, float)
        size = int(self.gvl["cBufferSize"])
        count = int(self.gvl["nWriteCount"])
        ring = self.gvl["aSetpoints"]
        for k in range(n):
            slot = (count + k) % size
            sp = ring.data[slot]
            sp.values["ftime"] = float(t0 + k * 1e-3)
            sp.values["apos"].data[:] = [float(v) for v in pos[k].ravel()]
            sp.values["avel"].data[:] = [float(v) for v in vel[k].ravel()]
            sp.values["aacc"].data[:] = [float(v) for v in acc[k].ravel()]
            sp.values["nseq"] = int((count + k + 1) % (1 << 32) if seq is None else seq[k])
            rest = bool(np.all(np.abs(vel[k]) <= 0.01))
            sp.values["nflags"] = int(flags[k]) if flags is not None else (1 if rest else 0)
        self.gvl["nWriteCount"] = (count + n) % (1 << 32)

    def actual(self) -> np.ndarray:
        return np.array([m.position for m in self.driver.movers])


def _walk(value: Any) -> Any:
    if isinstance(value, StructValue):
        for v in value.values.values():
            yield from _walk(v)
    elif hasattr(value, "data") and isinstance(getattr(value, "data", None), list):
        for v in value.data:
            yield from _walk(v)
    else:
        yield value


def ramp_move(start: Any, velocity: Any, cycles: int, accel_cycles: int = 20) -> tuple[np.ndarray, np.ndarray]:
    """A test motion: from ``start`` ((movers, 6) mm/deg) up to ``velocity`` (mm/s, deg/s per axis) over
    ``accel_cycles`` cycles, then constant for the rest of ``cycles``. Returns pos, vel (cycles, movers, 6)."""
    start = np.asarray(start, float)
    velocity = np.asarray(velocity, float)
    dt = 1e-3
    k = np.arange(1, cycles + 1, dtype=float)
    scale = np.minimum(k / accel_cycles, 1.0)
    vel = scale[:, None, None] * velocity[None]
    pos = start[None] + np.cumsum(vel * dt, axis=0)
    return pos, vel


# ---------------------------------------------------------------------------------------------- the emulator's engine
def _snake(name: str) -> str:
    import re

    bare = name[1:] if len(name) > 1 and name[0] in "afnbs" and name[1].isupper() else name
    return re.sub(r"(?<!^)(?=[A-Z])", "_", bare).lower()


def to_record(value: StructValue, dtype: np.dtype) -> np.void:
    """An ST struct value as a record of the contract's numpy dtype (fields matched by name: aPos -> pos)."""
    record = np.zeros(1, dtype)[0]
    for name, _t in value.type.fields:
        plain = to_plain(value.values[name.lower()])
        record[_snake(name)] = np.asarray(plain).reshape(np.shape(record[_snake(name)]))
    return record


def from_record(value: StructValue, record: np.void) -> None:
    """Fill an ST struct value from a record of the contract's dtype."""
    for name, _t in value.type.fields:
        field = np.asarray(record[_snake(name)])
        current = value.values[name.lower()]
        if hasattr(current, "data"):
            current.data[:] = [float(v) if field.dtype.kind == "f" else int(v) for v in field.ravel()]
        else:
            value.values[name.lower()] = float(field) if field.dtype.kind == "f" else int(field)


class StEngine:
    """The shipped ST as the emulated PLC's program (``PlcEmulator(engine="st")``): each cycle the contract's
    variables go from the emulator's process image into the ST's GVL, ``MAIN`` runs (with its tasks), the stub
    controller hands the setpoints it received to the emulator's plant model, and the status, the new log entries
    and the IMU go back into the image. It runs as fast as the interpreter allows (a few ms a cycle), not in real
    time: the functional path of the code that goes to the machine, over real ADS."""

    def __init__(self, emulator: Any, plc: str | Path | None = None) -> None:
        self.emulator = emulator
        movers = int(emulator.config.movers)
        self.harness = StHarness(
            plc, initial=np.asarray(emulator.status["act"], float), movers=None if movers == 2 else movers
        )
        self._layout = emulator.config.layout
        self._imu_counter = 0
        gvl = self.harness.gvl
        gvl["nContractVersion"] = emulator.read_u32("version") if "version" in emulator._sym else 0
        emulator._write_u32("movers", int(gvl["nMovers"]))  # the program's own count, as a PLC serves it

    def cycle(self) -> None:
        from magbot6d.backends.ads_config import PLC_TO_SI, SI_TO_PLC

        layout = self._layout
        setpoint_size, state_size, status_size = layout.setpoint_size, layout.state_size, layout.status_size

        emu, h, gvl = self.emulator, self.harness, self.harness.gvl
        image, sym = emu.memory.image, emu._sym
        for key, name in (("write_count", "nWriteCount"), ("heartbeat", "nHeartbeat"), ("command", "nCommand")):
            gvl[name] = emu._read_u32(key)
        status = gvl["stStatus"]
        read_count = int(status["nReadCount"])
        size = int(gvl["cBufferSize"])
        slot = read_count % size
        base = sym["setpoints"].offset + slot * setpoint_size
        record = np.frombuffer(image, layout.setpoint, 1, base)[0].copy()
        from_record(gvl["aSetpoints"].data[slot], record)
        if "imu" in sym:
            tilt = emu.model.imu()
            main = h.program.program("MAIN")
            main["bImuOk"] = tilt is not None
            if tilt is not None:
                self._imu_counter = (self._imu_counter + 1) % (1 << 16)
                main["nImuCounter"] = self._imu_counter
                main["fImuAlpha"], main["fImuBeta"] = (float(v) for v in np.degrees(np.asarray(tilt, float)))
        log_before = int(status["nLogCount"])
        h.cycle()
        # the stub controller's setpoints of this cycle drive the plant model (holding where none came)
        received = [
            m.setpoints[-1] if m.setpoints and m.setpoints[-1].controller_cycle == h.driver.controller_cycle else None
            for m in h.driver.movers
        ]
        pos = np.array([r.position if r else m.position for r, m in zip(received, h.driver.movers, strict=True)])
        vel = np.array([r.velocity if r else (0.0,) * 6 for r in received])
        acc = np.array([r.acceleration if r else (0.0,) * 6 for r in received])
        if emu.model_error is None:
            try:
                act, wrench = emu.model.execute(pos * PLC_TO_SI, vel * PLC_TO_SI, acc * PLC_TO_SI, emu.cycle_period)
            except Exception as exc:  # a failed plant: a driver error, as on the machine
                emu.model_error = f"{type(exc).__name__}: {exc}"
                for m in h.driver.movers:
                    m.error_code = 0x4E03
            else:
                for m, a in zip(h.driver.movers, np.asarray(act, float) * SI_TO_PLC, strict=True):
                    m.position = tuple(float(v) for v in a)
                h.xpu.forces_valid = bool(emu.wrench and wrench is not None)
                if wrench is not None:
                    h.xpu.forces = {i + 1: tuple(float(v) for v in w) for i, w in enumerate(np.asarray(wrench))}
        if int(status["nReadCount"]) != read_count and len(emu.executed) < emu.max_executed:
            emu.executed.append(record)
        # back into the image: the status, the new log entries, the IMU
        emu.status = to_record(status, layout.status)
        base = sym["status"].offset
        image[base : base + status_size] = emu.status.tobytes()
        log_size = int(gvl["cLogSize"])
        log = gvl["aStateLog"].data
        for k in range(log_before, log_before + (int(status["nLogCount"]) - log_before) % (1 << 32)):
            entry = to_record(log[k % log_size], layout.state)
            base = sym["state_log"].offset + (k % log_size) * state_size
            image[base : base + state_size] = entry.tobytes()
        if "imu" in sym:
            from magbot6d.backends.ads_config import IMU_DTYPE, IMU_SIZE

            base = sym["imu"].offset
            image[base : base + IMU_SIZE] = to_record(gvl["stImu"], IMU_DTYPE).tobytes()
