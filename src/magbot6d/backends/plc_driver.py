"""The emulated XPlanar driver (TF5430) under the emulated PLC, and the plant it drives.

The driver's side of a PLC cycle: whether a start of external setpoint generation is accepted, a setpoint sent
to the plant model (:class:`PlantModel`; the default :class:`EchoModel`), the movers braking on their own after
a cycle without a setpoint, a failing plant reported as a driver error, and the IMU sample. A mixin of
:class:`magbot6d.backends.plc_emulator.PlcEmulator`, which holds the state.
"""

from __future__ import annotations

import math
from typing import Any, Protocol

import numpy as np

from magbot6d.backends.ads_config import FEATURE_WRENCH, IMU_SIZE, PLC_TO_SI, SI_TO_PLC
from magbot6d.backends.base import FloatArray
from magbot6d.backends.plc_ads_server import PlcMemory, PlcSymbol
from magbot6d.control.gains import STANDARD_GRAVITY
from magbot6d.geometry import LAB_PLANT

DRIVER_ERROR_BRAKED = 0x4E02
"""The emulated driver's error code after a cycle without a setpoint (the movers braked on their own)."""
DRIVER_ERROR_PLANT = 0x4E03
"""The emulated driver's error code when the plant model failed."""

_U32 = 1 << 32
"""UDINT values wrap modulo 2^32."""


class PlantModel(Protocol):
    """What the emulated PLC drives: the movers (and whatever rides on them), one PLC cycle per call. SI units."""

    def execute(
        self, position: FloatArray, velocity: FloatArray, acceleration: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray | None]:
        """Apply one cycle's setpoints ((K, 6) each, K the PLC's movers) for ``period`` s; return the actual mover poses
        (K, 6) and the controllers' wrenches (K, 6) (N, Nm; None where the model has none) that the PLC reads in this
        cycle (a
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
        wrench = np.zeros(np.shape(position))
        wrench[:, 2] = self.load_z
        return np.array(position, dtype=float), wrench

    def imu(self) -> FloatArray | None:
        return None


class EmulatedDriver:
    """The emulated TF5430 driver of :class:`~magbot6d.backends.plc_emulator.PlcEmulator` (a mixin: the emulator
    holds the state declared here)."""

    cycle_period: float
    memory: PlcMemory
    model: PlantModel
    model_error: str | None
    wrench: bool
    status: Any
    reject_start: bool
    mover_enabled: list[bool]
    driver_error: int
    brakes: list[tuple[int, str, tuple[float, ...]]]
    _sym: dict[str, PlcSymbol]
    _imu: Any
    _sent: bool
    _external: bool
    _last_pos: np.ndarray
    _last_vel: np.ndarray
    _braking: list[tuple[np.ndarray, np.ndarray]]
    _brake_decel: float
    _brake_decel_rot: float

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
        for j in range(len(p0)):
            t = max(
                float(np.hypot(v0[j, 0], v0[j, 1])) / self._brake_decel,
                abs(float(v0[j, 2])) / self._brake_decel,
                float(np.abs(v0[j, 3:]).max()) / self._brake_decel_rot,
            )
            times.append(t if math.isfinite(t) else 0.0)
        count = max(1, math.ceil(max(times) / self.cycle_period - 1e-9))
        samples = []
        for k in range(1, count + 1):
            pos, vel = p0.copy(), np.zeros_like(p0)
            for j, ramp in enumerate(times):
                if ramp > 0.0:
                    t = min(k * self.cycle_period, ramp)
                    pos[j] = p0[j] + v0[j] * (t - t * t / (2.0 * ramp))
                    vel[j] = v0[j] * (1.0 - t / ramp)
            samples.append((pos, vel))
        self._braking = samples
        self.brakes.append((int(self.status["cycle"]), why, tuple(times)))
        self._external = False
        self.driver_error = DRIVER_ERROR_BRAKED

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
