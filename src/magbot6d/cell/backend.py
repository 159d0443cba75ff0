"""The Backend protocol: timed mover setpoints in, measured mover states and wrenches out.

One protocol serves the simulator (:mod:`magbot6d.backends.sim`) and a real TwinCAT/XPlanar machine
(:mod:`magbot6d.backends.ads`), so every motion and experiment runs unchanged on hardware.

The contract is a setpoint queue, as on the real machine where the PLC consumes one setpoint per cycle from a
buffer that Python keeps filled ahead (Python cannot hit a 1 ms deadline every cycle):

* :meth:`Backend.write_setpoints` appends a block of setpoints, one per cycle of ``cycle_period`` seconds;
* the plant consumes them in order, one per cycle (a simulator does so when asked for states, a PLC in real time);
* :meth:`Backend.read_states` returns one :class:`BackendState` per cycle executed since the previous call.

A backend may also offer ``prepare(block) -> SetpointBlock``, which :func:`magbot6d.motion.execution.stream` calls
once on a whole motion before streaming it (the ADS backend computes its acceleration-encoded feed-forward there),
and ``read_state_blocks() -> list[StateBlock]`` (:class:`StateBlockReader`): the same executed cycles as
:meth:`Backend.read_states`, as arrays, so that a loop which records them builds nothing per cycle (the simulation
backends; :func:`block_reader` says whether a backend's blocks may stand in for its ``read_states``).

Blocks carry K movers: ``(N, K, 6)`` setpoints, one column per mover of the cell (:class:`magbot6d.cell.Cell`).
A backend drives as many movers as its states report (``len(current_state().mover_pose)``) and refuses a block of
another width.

All values are SI (m, rad, s, N, Nm). Mover poses have six axes (x, y, z, alpha, beta, gamma) as the XPlanar
driver takes them; the MagBot drives only x, y, gamma, so z is the flight height and alpha, beta are 0.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, cast, overload, runtime_checkable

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


@dataclass(frozen=True, eq=False)
class StateBlock(Sequence[BackendState]):
    """The states of n consecutive executed cycles as arrays: a sequence of :class:`BackendState` whose rows are
    made (as views of these arrays) only where a caller takes one.

    Attributes:
        time: (n,) time of each cycle, s.
        mover_pose: (n, K, 6) actual mover poses, m and rad.
        mover_setpoint: (n, K, 6) the executed setpoints.
        mover_wrench: (n, K, 6) the controllers' wrenches, or None (not measured in every cycle).
        platform_pose: (n, 6) or (n, M, 6) platform poses, or None (not known in every cycle).
    """

    time: FloatArray
    mover_pose: FloatArray
    mover_setpoint: FloatArray
    mover_wrench: FloatArray | None = None
    platform_pose: FloatArray | None = None

    def __len__(self) -> int:
        return int(self.time.shape[0])

    @overload
    def __getitem__(self, index: int) -> BackendState: ...

    @overload
    def __getitem__(self, index: slice) -> StateBlock: ...

    def __getitem__(self, index: int | slice) -> BackendState | StateBlock:
        if isinstance(index, slice):
            return StateBlock(
                self.time[index],
                self.mover_pose[index],
                self.mover_setpoint[index],
                None if self.mover_wrench is None else self.mover_wrench[index],
                None if self.platform_pose is None else self.platform_pose[index],
            )
        i = range(len(self))[index]  # IndexError as a list's
        return BackendState(
            float(self.time[i]),
            self.mover_pose[i],
            self.mover_setpoint[i],
            None if self.mover_wrench is None else self.mover_wrench[i],
            None if self.platform_pose is None else self.platform_pose[i],
        )

    def __iter__(self) -> Iterator[BackendState]:
        return (self[i] for i in range(len(self)))

    @classmethod
    def from_states(cls, states: Sequence[BackendState]) -> StateBlock:
        """The block of ``states`` (at least one); a wrench or platform pose missing in any of them is None."""
        if isinstance(states, StateBlock):
            return states
        if not states:
            raise BackendError("a StateBlock needs at least one state")
        wrenches = [s.mover_wrench for s in states]
        platforms = [s.platform_pose for s in states]
        shapes = {np.shape(p) for p in platforms if p is not None}
        return cls(
            np.array([s.time for s in states], dtype=float),
            np.array([s.mover_pose for s in states], dtype=float),
            np.array([s.mover_setpoint for s in states], dtype=float),
            None if any(w is None for w in wrenches) else np.array(wrenches, dtype=float),
            None if any(p is None for p in platforms) or len(shapes) != 1 else np.array(platforms, dtype=float),
        )

    @classmethod
    def concatenate(cls, blocks: Sequence[StateBlock]) -> StateBlock:
        """``blocks`` (at least one) one after the other."""
        if len(blocks) == 1:
            return blocks[0]
        if not blocks:
            raise BackendError("StateBlock.concatenate needs at least one block")
        wrench = None
        if all(b.mover_wrench is not None for b in blocks):
            wrench = np.concatenate([b.mover_wrench for b in blocks if b.mover_wrench is not None])
        platforms = [b.platform_pose for b in blocks if b.platform_pose is not None]
        platform = None
        if len(platforms) == len(blocks) and len({p.shape[1:] for p in platforms}) == 1:
            platform = np.concatenate(platforms)
        return cls(
            np.concatenate([b.time for b in blocks]),
            np.concatenate([b.mover_pose for b in blocks]),
            np.concatenate([b.mover_setpoint for b in blocks]),
            wrench,
            platform,
        )


@runtime_checkable
class StateBlockReader(Protocol):
    """A backend that hands back its executed cycles as :class:`StateBlock` arrays (an optional capability)."""

    def read_state_blocks(self) -> list[StateBlock]:
        """What :meth:`Backend.read_states` would return, as blocks of consecutive cycles (none: an empty list)."""
        ...


def block_reader(backend: object) -> Callable[[], list[StateBlock]] | None:
    """``backend.read_state_blocks`` where it stands in for ``backend.read_states``, else None.

    Only where the class that defines ``read_state_blocks`` is also where ``read_states`` is defined or below it:
    a subclass that overrides ``read_states`` alone (a test double injecting a fault, a plant model changing the
    states) and a wrapper that forwards attributes (:class:`BackendWrapper`) keep their per-cycle path.
    """
    mro = type(backend).__mro__
    blocks = next((c for c in mro if "read_state_blocks" in vars(c)), None)
    states = next((c for c in mro if "read_states" in vars(c)), None)
    if blocks is None or states is None or not issubclass(blocks, states):
        return None
    return cast(StateBlockReader, backend).read_state_blocks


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
