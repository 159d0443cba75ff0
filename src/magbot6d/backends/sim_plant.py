"""A simulated MagBot behind the emulated PLC: the MuJoCo plant as a :class:`~magbot6d.backends.plc_emulator.
PlantModel`, so the whole machine path (ADS, the PLC's ring buffer, the backend's checks, the machine studies) runs
against physics before anyone touches a real machine.

Each PLC cycle the PLC reports the simulated movers' actual poses at the start of the cycle (as ``Mover.Update()``
reads them before the stream FB runs), then the setpoint it executes goes to the simulated XPlanar controllers
(position, velocity and acceleration feed-forward, as ``SetExternalSetpoint`` does), the simulation steps one
cycle, and the controllers' forces and torques of that step are reported with it. That is the pairing of the
simulation backend, so a motion gives the same record through both. The optional IMU reads the
simulated platform's alpha and beta (with a mounting offset and noise, like a real one). The MagBot's mechanism
checks of :meth:`~magbot6d.sim.Simulation.set_mover_targets` are off (``coupled=False``): the physics decides, as on
the machine, and the backend's own checks are what guard the setpoints. It is made for one physics step per PLC
cycle (the CLI builds it so); with several it holds the setpoint over them, without the simulation backend's
extrapolation inside a cycle.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.backends.ads_config import AdsConfig
    from magbot6d.backends.plc_emulator import PlcEmulator
    from magbot6d.cell.model import Cell
    from magbot6d.sim import Simulation
    from magbot6d.sim.free_movers import Product

FloatArray = NDArray[np.float64]


class SimulatedPlant:
    """The movers (and MagBot) of a :class:`~magbot6d.sim.Simulation` as the emulated PLC's plant.

    Args:
        simulation: the simulation, reset to where the movers start; its timestep must divide the PLC cycle.
        magbot: which MagBot the PLC drives.
        on_step: called after every physics step (a docking station's latches), or None.
        imu_offset: mounting offset of the IMU's alpha, beta readings, rad.
        imu_noise: standard deviation of one IMU sample, rad.
        seed: seed of the IMU noise.
        log_platform: keep the simulated platform pose of every cycle in :attr:`platform_log` (the truth a
            machine does not report, for tests and rehearsals).
    """

    def __init__(
        self,
        simulation: Simulation,
        magbot: int = 0,
        *,
        on_step: Callable[[], None] | None = None,
        imu_offset: tuple[float, float] = (0.0, 0.0),
        imu_noise: float = 0.0,
        seed: int = 0,
        log_platform: bool = False,
    ) -> None:
        if not (math.isfinite(imu_noise) and imu_noise >= 0.0):
            raise ConfigError(f"imu_noise must be a non-negative number of radians, got {imu_noise!r}")
        self.simulation = simulation
        self.magbot = int(magbot)
        self._on_step = on_step
        self._offset = np.asarray(imu_offset, dtype=float).reshape(2)
        self._noise = float(imu_noise)
        self._rng = np.random.default_rng(seed)
        self._log = bool(log_platform)
        self._steps: dict[float, int] = {}
        self.platform_log: list[FloatArray] = []
        """(6,) platform pose at the start of each cycle, m and rad (with ``log_platform``)."""

    def initial_mover_poses(self) -> FloatArray:
        """(2, 6) the simulated movers' poses now (give them to the emulator as ``initial_pose``)."""
        return np.array(self.simulation.mover_poses(self.magbot))

    def execute(
        self, position: FloatArray, velocity: FloatArray, acceleration: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray | None]:
        sim = self.simulation
        steps = _steps_per_cycle(self._steps, period, sim.timestep)
        pos = np.asarray(position, dtype=float)
        vel = np.asarray(velocity, dtype=float)[:, [0, 1, 5]]
        fed = np.asarray(acceleration, dtype=float)  # all six axes: z, alpha, beta reach their Kffa too
        # What the PLC reads in this cycle is the movers' pose at its start (Mover.Update() runs before the stream
        # FB hands the new setpoint over), so the poses are taken before the step; the wrench is the one the
        # controllers apply while executing this setpoint (the simulation backend's pairing; one cycle earlier
        # than a driver's last value, which only matters below a millisecond).
        actual = np.array(sim.mover_poses(self.magbot))
        if self._log:
            self.platform_log.append(np.array(tuple(sim.platform_pose(self.magbot)), dtype=float))
        sim.set_mover_targets(self.magbot, pos[0, [0, 1, 5]], pos[1, [0, 1, 5]], vel, fed, coupled=False)
        wrench: FloatArray | None = None
        for _ in range(steps):
            sim.step(1)
            if wrench is None:
                wrench = np.array(sim.mover_wrenches(self.magbot))
            if self._on_step is not None:
                self._on_step()
        return actual, wrench

    def imu(self) -> FloatArray | None:
        pose = self.simulation.platform_pose(self.magbot)
        tilt = np.array([pose[3], pose[4]], dtype=float) + self._offset
        if self._noise > 0.0:
            tilt += self._rng.normal(0.0, self._noise, 2)
        return tilt


class SimulatedCellPlant:
    """A whole cell's simulation (:func:`magbot6d.backends.sim_cell.cell_simulation`) as the emulated PLC's plant:
    all K movers of one ring row per cycle, column k to mover k of the cell (the MagBots' pairs to the simulation's
    MagBots, the other movers to its free movers), in the pairing :class:`SimulatedPlant` uses (poses at the
    start of the cycle, the wrench of the cycle's first step, the mechanism's checks left to the physics). No IMU.

    Args:
        simulation: the cell's simulation, reset where the movers start; its timestep must divide the PLC cycle.
        cell: the cell (its movers and MagBots).
    """

    def __init__(self, simulation: Simulation, cell: Cell) -> None:
        from magbot6d.backends.sim_cell import free_mover_indices

        self.simulation = simulation
        self.cell = cell
        self._pairs = [list(pair) for pair in cell.magbots]
        self._free = list(free_mover_indices(cell))
        if simulation.magbots != len(self._pairs) or simulation.free_count != len(self._free):
            raise ConfigError("the simulation is not this cell's; build it with cell_simulation(cell, ...)")
        self._steps: dict[float, int] = {}

    def initial_mover_poses(self) -> FloatArray:
        """(K, 6) the simulated movers' poses now (give them to the emulator as ``initial_pose``)."""
        return self._read()[0]

    def _read(self) -> tuple[FloatArray, FloatArray]:
        sim, k = self.simulation, self.cell.movers
        poses, wrenches = np.empty((k, 6)), np.empty((k, 6))
        for m, pair in enumerate(self._pairs):
            poses[pair] = sim.mover_poses(m)
            wrenches[pair] = sim.mover_wrenches(m)
        if self._free:
            poses[self._free] = sim.free_mover_poses()
            wrenches[self._free] = sim.free_mover_wrenches()
        return poses, wrenches

    def execute(
        self, position: FloatArray, velocity: FloatArray, acceleration: FloatArray, period: float
    ) -> tuple[FloatArray, FloatArray | None]:
        sim = self.simulation
        steps = _steps_per_cycle(self._steps, period, sim.timestep)
        pos = np.asarray(position, dtype=float)
        vel = np.asarray(velocity, dtype=float)
        fed = np.asarray(acceleration, dtype=float)
        actual, _ = self._read()
        xyg = [0, 1, 5]
        for m, (a, b) in enumerate(self._pairs):
            sim.set_mover_targets(m, pos[a, xyg], pos[b, xyg], vel[[a, b]][:, xyg], fed[[a, b]], coupled=False)
        for j, k in enumerate(self._free):
            sim.set_free_mover_target(j, pos[k, xyg], vel[k, xyg], fed[k])
        wrench: FloatArray | None = None
        for _ in range(steps):
            sim.step(1)
            if wrench is None:
                wrench = self._read()[1]
        return actual, wrench

    def imu(self) -> FloatArray | None:
        return None


def open_cell_emulator(
    cell: Cell,
    start_movers: ArrayLike,
    products: Mapping[int, Product] | None = None,
    *,
    engine: str = "python",
    lifetime_s: float = 600.0,
    settle_s: float = 0.0,
    config: AdsConfig | None = None,
) -> PlcEmulator:
    """A started PLC emulator of a K-mover PLC program (``[ads] movers = cell.movers``) with the cell's simulation
    behind it (:class:`SimulatedCellPlant`): the machine path of a whole cell without a machine. Open the backend
    with ``open_backend("ads", cell=cell, plc=emulator.net_id, ip=emulator.address)`` (or ``AdsBackend(...,
    config=emulator.config, cell=cell)``) and close the emulator afterwards.

    Args:
        cell: the cell; its plant is simulated.
        start_movers: (K, 6) or (K, 3) mover start poses (the MagBots start at their movers' forward kinematics).
        products: mover index -> product on a free mover.
        engine: the emulated PLC program: ``"python"`` (the twin, real time) or ``"st"`` (the shipped ST
            configured for K movers, slower than real time).
        lifetime_s: the emulator stops by itself after this long.
        settle_s: simulated seconds the plant settles before the PLC starts (0: as reset).
        config: the contract served (its ``movers`` becomes the cell's); None: the defaults.
    """
    from dataclasses import replace

    from magbot6d.backends.ads_config import AdsConfig
    from magbot6d.backends.plc_emulator import PlcEmulator
    from magbot6d.backends.sim_cell import cell_simulation

    simulation = cell_simulation(cell, start_movers, products)
    if settle_s > 0.0:
        simulation.step(max(1, round(settle_s / simulation.timestep)))
    plant = SimulatedCellPlant(simulation, cell)
    emulator = PlcEmulator(
        replace(config or AdsConfig(), movers=cell.movers),
        model=plant,
        initial_pose=plant.initial_mover_poses(),
        lifetime_s=lifetime_s,
        engine=engine,
    )
    return emulator.start()


def _steps_per_cycle(cache: dict[float, int], period: float, timestep: float) -> int:
    """Simulation steps per PLC cycle of ``period`` s, checked once per cycle time (``cache``), not every cycle;
    ConfigError unless the cycle is a whole number of steps."""
    steps = cache.get(period)
    if steps is None:
        steps = round(period / timestep)
        if steps < 1 or abs(steps * timestep - period) > 1e-9:
            raise ConfigError(
                f"the PLC cycle {period * 1e3:.4g} ms is not a whole number of simulation steps "
                f"({timestep * 1e3:.4g} ms)"
            )
        cache[period] = steps
    return steps
