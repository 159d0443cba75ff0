"""A kinematic test plant: an ideal machine whose movers follow the setpoints exactly (optionally late or noisy).

:class:`KinematicBackend` implements the :class:`~magbot6d.backends.base.Backend` protocol without physics, for
fast and deterministic tests of everything above the backend (the run loop, records, metrics, reports): the
actual mover pose of a cycle is the setpoint of ``lag`` cycles before plus optional Gaussian noise (seeded), and
the "measured" platform pose is the forward kinematics of the actual movers. No wrenches.

It drives the paper's one MagBot on two movers by default, or all K movers of a :class:`~magbot6d.cell.Cell`
(``cell=``, ``initial_movers=``): each row then carries every mover, and the platform poses are those of the
cell's M MagBots, (M, 6), from their pairs' forward kinematics. A cell whose MagBot is picked up by other movers
(a plan's ``magbot_ids``: one MagBot on several rows of ``magbots``) gives every row the pose of the one MagBot it
names: the forward kinematics of the pair that carries it in that cycle (the block's coupling), held where it was
left while no pair carries it (dropped at a station).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.backends.base import BackendState, SetpointBlock
from magbot6d.errors import BackendError, ConfigError, OutOfWorkspace
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import MEASUREMENT_TOLERANCE, Kinematics

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.cell.model import Cell

FloatArray = NDArray[np.float64]


class KinematicBackend:
    """An ideal plant: actual = setpoint (delayed by ``lag`` cycles, plus noise); platform pose by FK.

    Args:
        plant: the plant (its geometry gives the FK and the flight height).
        cycle_period: seconds per setpoint.
        initial_pose: platform pose the movers start under (m, rad); default the layout centre at z = 240 mm.
        lag: cycles by which the actual pose trails the setpoint.
        noise: standard deviation of Gaussian noise on the actual mover x, y (m).
        yaw_noise: standard deviation of noise on the actual mover yaw (rad).
        seed: seed of the noise generator (runs are deterministic for a seed).
        measures_platform: whether states carry the platform pose.
        cell: a cell of K movers and M MagBots to drive instead of the one MagBot (its plant replaces ``plant``).
        initial_movers: with ``cell``, the (K, 6) or (K, 3) (x, y, gamma) mover poses to start at (m, rad);
            ``initial_pose`` is then not used.
    """

    def __init__(
        self,
        plant: Plant = LAB_PLANT,
        *,
        cycle_period: float = 0.001,
        initial_pose: Sequence[float] | None = None,
        lag: int = 0,
        noise: float = 0.0,
        yaw_noise: float = 0.0,
        seed: int = 0,
        measures_platform: bool = True,
        cell: Cell | None = None,
        initial_movers: ArrayLike | None = None,
    ) -> None:
        if cell is not None:
            plant = cell.plant
        if not (math.isfinite(cycle_period) and cycle_period > 0.0):
            raise ConfigError(f"cycle_period must be a positive number of seconds, got {cycle_period!r}")
        if lag < 0 or noise < 0.0 or yaw_noise < 0.0:
            raise ConfigError("lag, noise and yaw_noise must be non-negative")
        self._plant = plant
        self._kin = Kinematics(plant.platform, tolerance=MEASUREMENT_TOLERANCE)  # FK of (noisy) actual poses
        self._period = float(cycle_period)
        self._lag = int(lag)
        self._noise = float(noise)
        self._yaw_noise = float(yaw_noise)
        self._rng = np.random.default_rng(seed)
        self._measures = bool(measures_platform)
        self._pairs: list[tuple[int, int]] | None = None  # None: the one MagBot, platform pose (6,)
        self._rows: tuple[int, ...] = ()  # a re-paired cell: the MagBot of each pair (else empty)
        self._held: list[FloatArray] = []  # a re-paired cell: each MagBot's pose, held while no pair carries it
        if cell is not None:
            from magbot6d.backends.sim_cell import cell_start_poses

            if initial_movers is None:
                raise ConfigError("a KinematicBackend of a cell needs initial_movers: (K, 6) or (K, 3) poses")
            self._pairs = [(int(a), int(b)) for a, b in cell.magbots]
            six = cell_start_poses(cell, initial_movers)
            if cell.repaired:
                self._rows = cell.row_magbots()
                self._held = [self._forward(six, *cell.magbots[r]) for r in cell.home_rows()]
        elif initial_movers is not None:
            raise ConfigError("initial_movers needs the cell they belong to (cell=...); give initial_pose otherwise")
        else:
            pose = (
                (0.5 * plant.tiles.width, 0.5 * plant.tiles.depth, 0.240, 0.0, 0.0, 0.0)
                if initial_pose is None
                else tuple(float(v) for v in initial_pose)
            )
            m1, m2 = self._kin.inverse(pose)
            six = np.zeros((2, 6))
            six[:, 2] = plant.platform.flight_height
            six[0, [0, 1, 5]] = m1
            six[1, [0, 1, 5]] = m2
        self._movers = six.shape[0]
        self._setpoint = six
        self._actual = six.copy()
        self._history: deque[FloatArray] = deque([six.copy() for _ in range(self._lag)], maxlen=self._lag or None)
        self._time = 0.0
        self._queue: deque[SetpointBlock] = deque()
        self._pending = 0
        self._closed = False
        self.executed = 0
        """Number of cycles executed so far."""
        self.stopped = False
        """Whether :meth:`stop` was called."""

    # ------------------------------------------------------------------ protocol
    @property
    def cycle_period(self) -> float:
        return self._period

    @property
    def measures_platform(self) -> bool:
        return self._measures

    def current_state(self) -> BackendState:
        return self._state(self._time, self._actual, self._setpoint)

    def write_setpoints(self, block: SetpointBlock) -> None:
        if self._closed:
            raise BackendError("KinematicBackend is closed; create a new one")
        if block.mover_count != self._movers:
            raise BackendError(f"a block of {block.mover_count} movers for a plant of {self._movers}")
        if len(block):
            self._queue.append(block)
            self._pending += len(block)

    def pending(self) -> int:
        return self._pending

    def read_states(self) -> list[BackendState]:
        states: list[BackendState] = []
        while self._queue:
            block = self._queue.popleft()
            coupled = block.coupled_magbots(len(self._pairs)) if self._rows and self._pairs else None
            for i in range(len(block)):
                setpoint = np.array(block.position[i])
                if self._lag:
                    delayed = self._history[0]
                    self._history.append(setpoint)
                    actual = np.array(delayed)
                else:
                    actual = setpoint.copy()
                if self._noise:
                    actual[:, 0:2] += self._rng.normal(0.0, self._noise, (self._movers, 2))
                if self._yaw_noise:
                    actual[:, 5] += self._rng.normal(0.0, self._yaw_noise, self._movers)
                self._setpoint, self._actual = setpoint, actual
                if coupled is not None:
                    self._carry(actual, coupled[i])
                self._time = float(block.time[i])
                states.append(self._state(self._time, actual, setpoint))
                self.executed += 1
        self._pending = 0
        return states

    def stop(self) -> None:
        self._queue.clear()
        self._pending = 0
        self.stopped = True

    def close(self) -> None:
        self.stop()
        self._closed = True

    # ------------------------------------------------------------------ helpers
    def _state(self, time: float, actual: FloatArray, setpoint: FloatArray) -> BackendState:
        platform: FloatArray | None = None
        if self._measures and self._pairs is None:
            platform = self._forward(actual, 0, 1)
        elif self._measures and self._rows:
            platform = np.array([self._held[p] for p in self._rows])
        elif self._measures and self._pairs:
            platform = np.array([self._forward(actual, a, b) for a, b in self._pairs])
        return BackendState(time, actual.copy(), setpoint.copy(), None, platform)

    def _carry(self, actual: FloatArray, coupled: NDArray[np.bool_]) -> None:
        """A re-paired cell: each MagBot where the pair that carries it in this cycle puts it (else where it is)."""
        assert self._pairs is not None
        for r, p in enumerate(self._rows):
            if coupled[r]:
                self._held[p] = self._forward(actual, *self._pairs[r])

    def _forward(self, actual: FloatArray, a: int, b: int) -> FloatArray:
        """(6,) the platform pose over movers ``a`` and ``b`` by forward kinematics; NaN where it fails."""
        try:
            pose = self._kin.forward(actual[a, [0, 1, 5]].tolist(), actual[b, [0, 1, 5]].tolist())
        except OutOfWorkspace:
            return np.full(6, math.nan)
        return np.array(tuple(pose), dtype=float)
