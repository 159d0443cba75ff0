"""The Backend protocol: timed mover setpoints in, measured mover states and wrenches out.

One protocol serves the simulator (:mod:`magbot6d.backends.sim`) and a real TwinCAT/XPlanar machine
(:mod:`magbot6d.backends.ads`), so every motion and experiment runs unchanged on hardware.

The contract is a setpoint queue, as on the real machine where the PLC consumes one setpoint per cycle from a
buffer that Python keeps filled ahead (Python cannot hit a 1 ms deadline every cycle):

* :meth:`Backend.write_setpoints` appends a block of setpoints, one per cycle of ``cycle_period`` seconds;
* the plant consumes them in order, one per cycle (a simulator does so when asked for states, a PLC in real time);
* :meth:`Backend.read_states` returns one :class:`BackendState` per cycle executed since the previous call.

A backend may also offer ``prepare(block) -> SetpointBlock``, which :func:`magbot6d.motion.execution.stream` calls
once on a whole motion before streaming it (the ADS backend computes its acceleration-encoded feed-forward there).

Blocks carry K movers: ``(N, K, 6)`` setpoints, one column per mover of the cell (:class:`magbot6d.cell.Cell`).
A backend drives as many movers as its states report (``len(current_state().mover_pose)``) and refuses a block of
another width.

All values are SI (m, rad, s, N, Nm). Mover poses have six axes (x, y, z, alpha, beta, gamma) as the XPlanar
driver takes them; the MagBot drives only x, y, gamma, so z is the flight height and alpha, beta are 0.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import BackendError

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class SetpointBlock:
    """Consecutive setpoints for the K movers of a cell, one row per cycle.

    Attributes:
        time: (N,) planned time of each setpoint, s, spaced by the backend's cycle period.
        position: (N, K, 6) mover pose setpoints (x, y, z, alpha, beta, gamma), m and rad.
        velocity: (N, K, 6) their time derivatives, m/s and rad/s (feed-forward).
        acceleration: (N, K, 6) second derivatives, m/s^2 and rad/s^2 (feed-forward).
        platform: (N, 6) the platform set pose each row came from (one MagBot; for logs), or None.
        wrench_feedforward: (N, K, 6) extra feed-forward wrench per mover (Fx, Fy, Fz, Tx, Ty, Tz in each
            mover's setpoint frame, N and Nm) on top of the drive's own ``Kffa a`` and weight feed-forward:
            the MagBot's load from :mod:`magbot6d.motion.feedforward`, or None (none).
        coupled: (N,) bool, whether the (one) MagBot rides on its movers in each row (False: the movers act
            alone, e.g. sliding out of its rails at a docking station, so the pair need not be a MagBot pose), or
            (N, M) bool, the same for each of a cell's M MagBots, or None (every row coupled: a platform motion).
    """

    time: FloatArray
    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    platform: FloatArray | None = None
    wrench_feedforward: FloatArray | None = None
    coupled: NDArray[np.bool_] | None = None

    def __post_init__(self) -> None:
        n = self.time.shape[0]
        shape0 = self.position.shape
        if len(shape0) != 3 or shape0[0] != n or shape0[2] != 6 or shape0[1] < 1:
            raise BackendError(f"SetpointBlock.position must have shape ({n}, K, 6) with K >= 1 movers, got {shape0}")
        k = shape0[1]
        for name in ("velocity", "acceleration"):
            shape = getattr(self, name).shape
            if shape != (n, k, 6):
                raise BackendError(f"SetpointBlock.{name} must have shape ({n}, {k}, 6), got {shape}")
        if self.platform is not None and self.platform.shape != (n, 6):
            raise BackendError(f"SetpointBlock.platform must have shape ({n}, 6), got {self.platform.shape}")
        if not (
            np.isfinite(self.position).all()
            and np.isfinite(self.velocity).all()
            and np.isfinite(self.acceleration).all()
        ):
            raise BackendError("SetpointBlock holds NaN or inf; every setpoint must be finite")
        wrench = self.wrench_feedforward
        if wrench is not None:
            if wrench.shape != (n, k, 6):
                raise BackendError(
                    f"SetpointBlock.wrench_feedforward must have shape ({n}, {k}, 6), got {wrench.shape}"
                )
            if not np.isfinite(wrench).all():
                raise BackendError("SetpointBlock.wrench_feedforward holds NaN or inf")
        coupled = self.coupled
        if coupled is not None and (coupled.ndim not in (1, 2) or coupled.shape[0] != n or coupled.dtype != np.bool_):
            raise BackendError(
                f"SetpointBlock.coupled must be a boolean array of shape ({n},) or ({n}, M), got {coupled.dtype} "
                f"{coupled.shape}"
            )

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def mover_count(self) -> int:
        """K, the number of movers (columns) of the block."""
        return int(self.position.shape[1])

    def slice(self, start: int, stop: int) -> SetpointBlock:
        """Rows ``start:stop`` as a new block (views, not copies)."""
        return SetpointBlock(
            self.time[start:stop],
            self.position[start:stop],
            self.velocity[start:stop],
            self.acceleration[start:stop],
            None if self.platform is None else self.platform[start:stop],
            None if self.wrench_feedforward is None else self.wrench_feedforward[start:stop],
            None if self.coupled is None else self.coupled[start:stop],
        )

    def is_coupled(self) -> NDArray[np.bool_]:
        """(N,) whether the MagBot rides on the movers in each row (all True when :attr:`coupled` is None; with
        (N, M) coupling, whether every MagBot does)."""
        if self.coupled is None:
            return np.ones(len(self), dtype=bool)
        if self.coupled.ndim == 2:
            return np.asarray(self.coupled.all(axis=1), dtype=bool)
        return self.coupled

    def coupled_magbots(self, magbots: int) -> NDArray[np.bool_]:
        """(N, M) whether each of ``magbots`` MagBots rides on its movers in each row (a (N,) coupling holds for
        every MagBot; None: all True)."""
        if self.coupled is None:
            return np.ones((len(self), magbots), dtype=bool)
        if self.coupled.ndim == 1:
            return np.repeat(self.coupled[:, None], magbots, axis=1)
        if self.coupled.shape[1] != magbots:
            raise BackendError(f"SetpointBlock.coupled has {self.coupled.shape[1]} MagBots, not {magbots}")
        return self.coupled


@dataclass(frozen=True)
class BackendState:
    """What the plant reports for one executed cycle.

    Attributes:
        time: time of the cycle, s (the setpoint's planned time).
        mover_pose: (K, 6) actual mover poses, m and rad.
        mover_setpoint: (K, 6) the setpoint the plant executed in this cycle (as the machine reports it).
        mover_wrench: (K, 6) forces and torques the low-level controllers applied (N, Nm), or None if the
            plant does not expose them.
        platform_pose: (6,) measured platform pose (simulation truth or motion capture), (M, 6) one per MagBot of
            a cell, or None.
    """

    time: float
    mover_pose: FloatArray
    mover_setpoint: FloatArray
    mover_wrench: FloatArray | None = None
    platform_pose: FloatArray | None = None


@runtime_checkable
class Backend(Protocol):
    """A plant that executes queued mover setpoints (see the module docstring for the contract)."""

    @property
    def cycle_period(self) -> float:
        """Seconds per setpoint (1 ms on a typical TwinCAT PLC task)."""
        ...

    @property
    def measures_platform(self) -> bool:
        """Whether :attr:`BackendState.platform_pose` is filled."""
        ...

    def current_state(self) -> BackendState:
        """The plant's latest state without executing anything (used to check a motion's start)."""
        ...

    def write_setpoints(self, block: SetpointBlock) -> None:
        """Queue ``block`` after the setpoints already queued; raises BackendError if the plant refuses."""
        ...

    def pending(self) -> int:
        """Number of queued setpoints not yet executed."""
        ...

    def read_states(self) -> list[BackendState]:
        """States of the cycles executed since the last call, oldest first (a simulator executes its queue here)."""
        ...

    def stop(self) -> None:
        """Stop safely: drop the queue and hold the movers (on hardware: request the PLC's safe stop)."""
        ...

    def close(self) -> None:
        """Release the plant (connections, viewers); idempotent."""
        ...


class BackendWrapper:
    """A backend that forwards the :class:`Backend` protocol, and every other attribute (``prepare``, ``faulted``,
    ...), to the ``backend`` it wraps; a subclass adds a capability the plant itself lacks (a person who places a
    payload or reads an IMU at a machine)."""

    def __init__(self, backend: Backend) -> None:
        self.backend = backend

    @property
    def cycle_period(self) -> float:
        return self.backend.cycle_period

    @property
    def measures_platform(self) -> bool:
        return self.backend.measures_platform

    def current_state(self) -> BackendState:
        return self.backend.current_state()

    def write_setpoints(self, block: SetpointBlock) -> None:
        self.backend.write_setpoints(block)

    def pending(self) -> int:
        return self.backend.pending()

    def read_states(self) -> list[BackendState]:
        return self.backend.read_states()

    def stop(self) -> None:
        self.backend.stop()

    def close(self) -> None:
        self.backend.close()

    def __getattr__(self, name: str) -> Any:
        if name == "backend":  # not set yet (copying, unpickling): no recursion
            raise AttributeError(name)
        return getattr(self.backend, name)
