"""The simulation backend of a whole cell: K movers, M MagBots on pairs of them, free movers with products.

:class:`CellSimBackend` runs the :class:`~magbot6d.cell.backend.Backend` protocol on one
:class:`~magbot6d.sim.Simulation` of a :class:`~magbot6d.cell.Cell`: every MagBot is built and driven exactly as
the single-MagBot :class:`~magbot6d.backends.sim.SimBackend` builds and drives its one (the modelled XPlanar
controllers, the MagBot's wrench feed-forward from the simulation's own model while its rails are latched, no
gravity compensation), and the movers that carry no MagBot are free movers of the same scene
(:mod:`magbot6d.sim.free_movers`), optionally with a product resting on them; contacts are on between movers,
products and tiles.

Column k of a block is mover k of the cell: the columns of MagBot m's pair go to the simulation's MagBot m, the
others to its free movers in increasing mover order.

**A MagBot picked up by other movers** (a cell with ``magbot_ids``, :attr:`~magbot6d.cell.Cell.repaired`: a plan in
which a MagBot left at a station rides on another pair from the pick-up on) is built on its first pair, as above;
each later pair gets a *carriage* (:func:`magbot6d.sim.carriage.add_carriage`): a dovetail rail on each of its
movers and two spring-pin welds from the MagBot's rails to their tops, inactive. The pins are the same state
machine for every pair (:class:`~magbot6d.sim.docking.Latches`): the station's counter pins push the old pair's
out, and the new pair's snap in once its movers are seated in the rails and the MagBot leaves the forks; nothing is
teleported, the weld that holds the MagBot is whichever the physics latched. MuJoCo's equality constraints switched
through ``data.eq_active`` are how the one-MagBot docking scene already models the pin, so a cell of fixed pairs
builds exactly the scene it built before. The simulation's free movers that pick a MagBot up keep their bare-mover
controllers (its weight is a disturbance their integrators take up, as a product's is; a cell with stations feeds no
MagBot inverse dynamics forward anyway, below). The rows of a block's coupling are the cell's pairs; the
simulation's MagBot on its own movers follows its first pair's row, and every pair's row reports the pose of the
MagBot it names. Per cycle (one setpoint, ``round(cycle_period / timestep)``
physics steps) the state is read before the setpoint is applied, as :mod:`magbot6d.backends.sim` explains.

The default cell (:meth:`~magbot6d.cell.Cell.single`) keeps using :class:`~magbot6d.backends.sim.SimBackend`
(:func:`magbot6d.backends.factory.open_backend`), so every figure of the single-MagBot studies stays as it is.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.backends.sim_queue import SimulationQueue, WrenchHandover
from magbot6d.cell.backend import BackendState, SetpointBlock
from magbot6d.cell.model import Cell
from magbot6d.errors import BackendError, ConfigError, OutOfWorkspace

if TYPE_CHECKING:  # pragma: no cover
    import mujoco

    from magbot6d.cell.backend import StateBlock
    from magbot6d.mechanism.knots import KnotLoadModel
    from magbot6d.sim import Simulation
    from magbot6d.sim.cell_rollout import CellRollout
    from magbot6d.sim.docking import Latches
    from magbot6d.sim.free_movers import Product

FloatArray = NDArray[np.float64]
_XYG = [0, 1, 5]


def cell_start_poses(cell: Cell, start: ArrayLike) -> FloatArray:
    """(K, 6) mover start poses from ``start`` ((K, 6) or (K, 3) x, y, gamma; m, rad), checked for the cell."""
    arr = np.asarray(start, dtype=float)
    k = cell.movers
    if arr.ndim != 2 or arr.shape[0] != k or arr.shape[1] not in (3, 6):
        raise ConfigError(f"a cell of {k} movers needs ({k}, 6) or ({k}, 3) start poses, got shape {arr.shape}")
    if not np.isfinite(arr).all():
        raise ConfigError("mover start poses must be finite")
    if arr.shape[1] == 6:
        return np.array(arr)
    six = np.zeros((k, 6))
    six[:, _XYG] = arr
    six[:, 2] = cell.plant.platform.flight_height
    return six


def cell_simulation(
    cell: Cell,
    start: ArrayLike,
    products: Mapping[int, Product] | None = None,
    *,
    param_set: int = 1,
    seed: int = 0,
    timestep: float = 0.001,
    perturbation: float = 0.0,
) -> Simulation:
    """A simulation of ``cell`` with its movers at ``start`` (the MagBots at their movers' forward kinematics) and
    ``products`` (mover index -> product) on free movers; reset and settled.

    The cell's stations stand in the scene as in the one-MagBot docking scene (:mod:`magbot6d.sim.docking`: the
    forks, and the dovetail rails and docking components on every MagBot); :class:`CellSimBackend` runs their
    latches."""
    from magbot6d.kinematics import Kinematics
    from magbot6d.sim import Simulation
    from magbot6d.sim.free_movers import FreeMover

    poses = cell_start_poses(cell, start)
    home = cell.home_cell()  # a MagBot picked up by other movers is built on its first pair (carriages below)
    free = free_mover_indices(home)
    products = dict(products or {})
    for k in products:
        if k not in free:
            raise ConfigError(
                f"a product is on mover {k}, but only free movers carry products (free: {list(free) or 'none'})"
            )
    kin = Kinematics(cell.plant.platform)
    platforms = []
    for m, (a, b) in enumerate(home.magbots):
        try:
            platforms.append(tuple(kin.forward(poses[a, _XYG].tolist(), poses[b, _XYG].tolist())))
        except OutOfWorkspace as exc:
            raise ConfigError(f"MagBot {m} on movers {a} and {b} does not start in a MagBot pose: {exc}") from None
    edit = None
    if cell.stations:
        from magbot6d.sim.docking import docking_scene_edit

        if not cell.magbot_count:
            raise ConfigError("a cell with stations needs a MagBot to dock; add one or drop the stations")
        edit = docking_scene_edit(
            cell.plant, cell.stations, magbots=range(home.magbot_count), extra=_carriages_edit(cell)
        )
    elif cell.repaired:
        raise ConfigError(
            "a MagBot that other movers pick up is left at a docking station first, but the cell has no station: "
            "give the stations the plan leaves its MagBots at (`magbot6d run --plan PLAN.npz --station X,Y[,YAW]`, "
            "as `magbot6d cell plan` lists them)"
        )
    sim = Simulation(
        cell.plant,
        home.magbot_count,
        param_set,
        timestep,
        seed=seed,
        perturbation=perturbation,
        scene_edit=edit,
        free_movers=[FreeMover(tuple(poses[k, _XYG]), products.get(k)) for k in free],
    )
    if platforms:
        sim.reset(platforms[0] if len(platforms) == 1 else platforms)
    return sim


def free_mover_indices(cell: Cell) -> tuple[int, ...]:
    """The cell's movers that carry no MagBot at the start, in increasing order (the simulation's free movers 0,
    1, ...); in a cell whose MagBot other movers pick up later (:attr:`~magbot6d.cell.Cell.repaired`), those
    movers are free movers of the simulation until then."""
    riding = {k for pair in cell.home_cell().magbots for k in pair}
    return tuple(k for k in range(cell.movers) if k not in riding)


def mover_prefix(cell: Cell, mover: int) -> str:
    """The scene prefix of the cell's mover ``mover`` in :func:`cell_simulation` (``magbot{m}/mover{i}/`` for a
    MagBot's own movers, ``free{j}/`` for the others)."""
    for m, pair in enumerate(cell.home_cell().magbots):
        if mover in pair:
            return f"magbot{m}/mover{pair.index(mover) + 1}/"
    return f"free{free_mover_indices(cell).index(mover)}/"


def carriages(cell: Cell) -> dict[tuple[int, tuple[int, int]], str]:
    """(physical MagBot, pair) -> scene name of the carriage, for every pair of ``cell.magbots`` that picks up a
    MagBot built on another pair (:func:`magbot6d.sim.carriage.add_carriage`)."""
    rows, home = cell.row_magbots(), cell.home_cell().magbots
    out: dict[tuple[int, tuple[int, int]], str] = {}
    for r, (p, pair) in enumerate(zip(rows, cell.magbots, strict=True)):
        if pair != home[p] and (p, pair) not in out:
            out[(p, pair)] = f"magbot{p}/carry{r}"
    return out


def _carriages_edit(cell: Cell) -> Callable[[mujoco.MjSpec], None] | None:
    """The scene edit that adds the carriages of :func:`carriages` (None: the cell has none)."""
    wanted = carriages(cell)
    if not wanted:
        return None

    def edit(spec: mujoco.MjSpec) -> None:
        from magbot6d.sim.carriage import add_carriage

        for (p, (a, b)), name in wanted.items():
            add_carriage(spec, cell.plant, p, (mover_prefix(cell, a), mover_prefix(cell, b)), name)

    return edit


class CellSimBackend(SimulationQueue):
    """Run queued setpoints of all K movers of ``cell`` on ``simulation`` (built by :func:`cell_simulation`).

    Args:
        simulation: the simulation of the cell (its MagBots in the cell's order, one free mover per free mover).
        cell: the cell.
        cycle_period: seconds per setpoint; a whole number of physics steps.
        wrench_feedforward: feed each latched MagBot's inverse dynamics forward (as ``SimBackend``); blocks that
            carry their own ``wrench_feedforward`` use theirs.
        rollout: run a block's rows inside MuJoCo, all movers in one ``mujoco.rollout``
            (:class:`~magbot6d.sim.cell_rollout.CellRollout`; same records), where no latch can decide between steps:
            in a cell without stations; False: every physics step from Python.

    A cell with stations (:func:`cell_simulation` builds them into the scene) has every MagBot's spring pins as
    :class:`~magbot6d.sim.docking.Latches`, stepped after every physics step, as
    :class:`~magbot6d.backends.sim_scenes.DockingSimBackend` does for the one-MagBot scene; :meth:`latched` reads
    them (:class:`~magbot6d.cell.capabilities.DockingTruth`).
    """

    _stopped = "the simulated cell stopped"

    def __init__(
        self,
        simulation: Simulation,
        cell: Cell,
        *,
        cycle_period: float = 0.001,
        wrench_feedforward: bool = True,
        rollout: bool = True,
    ) -> None:
        self._cell = cell
        self._use_rollout = bool(rollout)
        self._cell_rollout: CellRollout | None = None
        home = cell.home_cell()
        self._pairs = [tuple(p) for p in home.magbots]  # the simulation's MagBots on the movers they start on
        self._rows = cell.row_magbots()  # the simulation's MagBot of each pair of the cell (the plan's rows)
        self._home_rows = cell.home_rows()  # each simulation MagBot's own pair's row
        self._free = list(free_mover_indices(cell))
        if simulation.magbots != home.magbot_count or simulation.free_count != len(self._free):
            raise ConfigError(
                f"the simulation has {simulation.magbots} MagBots and {simulation.free_count} free movers, the cell "
                f"{home.magbot_count} and {len(self._free)}; build it with cell_simulation(cell, ...)"
            )
        self._start_queue(simulation, cycle_period)
        self._wrench_ff = bool(wrench_feedforward)
        self._dynamics: dict[int, KnotLoadModel] = {}
        self._handovers = [WrenchHandover(simulation, m) for m in range(home.magbot_count)]
        self._latches: list[Latches] = []  # the spring pins of each simulation MagBot on each pair that carries it
        self._carriers: list[tuple[int, int]] = []  # the cell's movers whose tops latch each of them
        self._row_latches: list[Latches] = []  # the pins of each pair of the cell (rows of one pair share them)
        if cell.stations:
            from magbot6d.sim.docking import Latches

            stations = list(cell.stations)
            self._latches = [Latches(simulation, stations, magbot=m) for m in range(home.magbot_count)]
            self._carriers = [(a, b) for a, b in self._pairs]
            shared = {(m, self._pairs[m]): self._latches[m] for m in range(home.magbot_count)}
            for (m, (a, b)), name in carriages(cell).items():
                carriers = (mover_prefix(cell, a), mover_prefix(cell, b))
                shared[(m, (a, b))] = Latches(
                    simulation, stations, magbot=m, carriers=carriers, welds=(f"{name}_1", f"{name}_2")
                )
                self._latches.append(shared[(m, (a, b))])
                self._carriers.append((a, b))
            self._row_latches = [shared[(m, cell.magbots[r])] for r, m in enumerate(self._rows)]
            for latches in self._latches:
                latches.reset_states()
        self._last_setpoint = self._setpoint_now()
        self._last_coupled = np.ones(cell.magbot_count, dtype=bool)

    # ------------------------------------------------------------------ protocol
    @property
    def measures_platform(self) -> bool:
        return self._cell.magbot_count > 0

    @property
    def cell(self) -> Cell:
        return self._cell

    def platform_truth(self, magbot: int = 0) -> FloatArray:
        """(6,) MagBot ``magbot``'s simulated platform pose now (:class:`~magbot6d.cell.capabilities.PlatformTruth`)."""
        if not (isinstance(magbot, int) and 0 <= magbot < self._cell.magbot_count):
            raise ConfigError(f"this cell has MagBots 0..{self._cell.magbot_count - 1}, not {magbot!r}")
        return np.array(tuple(self._sim.platform_pose(self._rows[magbot])), dtype=float)

    def latched(self, magbot: int = 0) -> tuple[bool, bool]:
        """Whether MagBot ``magbot``'s two spring pins hold it on its movers
        (:class:`~magbot6d.cell.capabilities.DockingTruth`; a cell without stations: always latched)."""
        if not (isinstance(magbot, int) and 0 <= magbot < self._cell.magbot_count):
            raise ConfigError(f"this cell has MagBots 0..{self._cell.magbot_count - 1}, not {magbot!r}")
        if not self._row_latches:
            return (True, True)
        return self._row_latches[magbot].latched

    def product_offsets(self) -> FloatArray:
        """(F, 3) each free mover's product relative to its mover's top centre, m (NaN rows without a product)."""
        return self._sim.product_offsets()

    def current_state(self) -> BackendState:
        poses, wrenches, platforms = self._read()
        return BackendState(self._time, poses, self._last_setpoint.copy(), wrenches, platforms)

    # ------------------------------------------------------------------ the queue's hooks
    def _check_block(self, block: SetpointBlock) -> None:
        if block.mover_count != self._cell.movers:
            raise BackendError(f"a block of {block.mover_count} movers for a cell of {self._cell.movers}")

    def _prepare(self, block: SetpointBlock) -> SetpointBlock:
        if self._wrench_ff and block.wrench_feedforward is None and self._cell.magbot_count:
            return replace(block, wrench_feedforward=self._model_feedforward(block))
        return block

    def _coupling(self, block: SetpointBlock) -> NDArray[np.bool_]:
        return block.coupled_magbots(self._cell.magbot_count)

    def _read_actual(self) -> tuple[FloatArray, FloatArray | None]:
        poses, _, platforms = self._read()
        return poses, platforms

    def _executed(self, block: SetpointBlock, i: int, coupled: NDArray[np.bool_]) -> None:
        super()._executed(block, i, coupled)
        self._last_coupled = np.array(coupled)

    def _resynced(self) -> None:
        for handover in self._handovers:
            handover.last = None
        self._last_coupled = np.ones(self._cell.magbot_count, dtype=bool)

    def _hold(self) -> None:
        sim, sp = self._sim, self._last_setpoint
        for m, (a, b) in enumerate(self._pairs):
            self._handovers[m].switch(None)
            own = bool(self._last_coupled[self._home_rows[m]])
            sim.set_mover_targets(m, sp[a, _XYG].tolist(), sp[b, _XYG].tolist(), coupled=own)
        for j, k in enumerate(self._free):
            sim.set_free_mover_target(j, sp[k, _XYG])

    # ------------------------------------------------------------------ helpers
    def _read(self) -> tuple[FloatArray, FloatArray, FloatArray | None]:
        sim, k = self._sim, self._cell.movers
        poses, wrenches = np.empty((k, 6)), np.empty((k, 6))
        platforms = np.empty((self._cell.magbot_count, 6))
        for m, pair in enumerate(self._pairs):
            poses[list(pair)] = sim.mover_poses(m)
            wrenches[list(pair)] = sim.mover_wrenches(m)
            platforms[[r for r, p in enumerate(self._rows) if p == m]] = tuple(sim.platform_pose(m))
        if self._free:
            poses[self._free] = sim.free_mover_poses()
            wrenches[self._free] = sim.free_mover_wrenches()
        return poses, wrenches, platforms if self._pairs else None

    def _latched(self, m: int) -> bool:
        w1, w2 = self._sim.index.magbots[m].welds
        active = self._sim.data.eq_active
        return bool(active[w1] and active[w2])

    def _model_feedforward(self, block: SetpointBlock) -> FloatArray:
        """(N, K, 6): each latched MagBot's inverse dynamics on its pair's columns, zero elsewhere."""
        from magbot6d.sim.dynamics import load_model

        out = np.zeros_like(block.position)
        coupled = block.coupled_magbots(self._cell.magbot_count)
        for m, (a, b) in enumerate(self._pairs):
            if not self._latched(m):
                continue
            if m not in self._dynamics:
                self._dynamics[m] = load_model(self._sim, m)
            cols = [a, b]
            pair = SetpointBlock(
                block.time,
                block.position[:, cols],
                block.velocity[:, cols],
                block.acceleration[:, cols],
                coupled=np.array(coupled[:, self._home_rows[m]]),
            )
            out[:, cols] = self._dynamics[m].feedforward(pair)
        return out

    def _execute(self, block: SetpointBlock, i: int, coupled: NDArray[np.bool_]) -> FloatArray:
        sim = self._sim
        pos, vel, acc6 = block.position[i], block.velocity[i], block.acceleration[i]
        ff = block.wrench_feedforward
        extras: list[FloatArray | None] = []
        for m, (a, b) in enumerate(self._pairs):
            extra = None
            if ff is not None and self._latched(m):
                extra = np.array(ff[i][[a, b]])
            self._handovers[m].switch(extra)
            extras.append(extra)
        free_ff = None if ff is None else ff[i][self._free]
        wrench = np.empty((self._cell.movers, 6))
        for step in range(self._steps):
            dt = step * self._timestep  # within a cycle: the setpoint extrapolated along its own rates
            p = pos[:, _XYG] + vel[:, _XYG] * dt + 0.5 * acc6[:, _XYG] * dt * dt
            v = vel[:, _XYG] + acc6[:, _XYG] * dt
            for m, (a, b) in enumerate(self._pairs):
                sim.set_mover_targets(
                    m, p[a], p[b], v[[a, b]], acc6[[a, b]], wrench=extras[m], coupled=bool(coupled[self._home_rows[m]])
                )
            for j, k in enumerate(self._free):
                sim.set_free_mover_target(j, p[k], v[k], acc6[k], None if free_ff is None else free_ff[j])
            sim.step(1)
            for latches in self._latches:
                latches.update()
            if step == 0:
                for m, pair in enumerate(self._pairs):
                    wrench[list(pair)] = sim.mover_wrenches(m)
                if self._free:
                    wrench[self._free] = sim.free_mover_wrenches()
        return wrench

    def _run_in_c(self, block: SetpointBlock) -> StateBlock | None:
        """The leading rows of ``block`` that need no Python between steps in one rollout of every mover, but its
        last row (stepped in Python, so what MuJoCo derives inside a step is fresh after the block); their states.
        In a cell with stations, only the rows in which no spring pin can change state
        (:func:`~magbot6d.backends.sim_cell_latches.rows_without_latch_decisions`)."""
        if not self._use_rollout:
            return None
        from magbot6d.backends.sim_rollout import MIN_ROWS, block_inputs, free_rows_for_rollout, rows_for_rollout
        from magbot6d.cell.backend import StateBlock
        from magbot6d.sim.cell_rollout import CellRollout
        from magbot6d.sim.rollout_inputs import BlockInputs

        sim, steps, ff = self._sim, self._steps, block.wrench_feedforward
        coupled = block.coupled_magbots(self._cell.magbot_count)
        blocks = [self._pair_block(block, m, coupled) for m in range(len(self._pairs))]
        rows = min([len(block) - 1, *(rows_for_rollout(sim, own, True, steps, True) for own in blocks)])
        if self._free:
            rows = min(rows, free_rows_for_rollout(sim, block, self._free, steps))
        if self._latches and rows >= MIN_ROWS:
            from magbot6d.backends.sim_cell_latches import rows_without_latch_decisions

            rows = min(rows, rows_without_latch_decisions(self._latches, self._carriers, block.position[:rows]))
        if rows < MIN_ROWS:
            return None
        magbots = []
        for m, own in enumerate(blocks):
            extra = own.wrench_feedforward[:rows] if own.wrench_feedforward is not None and self._latched(m) else None
            self._handovers[m].switch(None if extra is None else extra[0])  # as the first row would
            magbots.append(block_inputs(own, rows, extra, True, steps, True))
        free = [
            BlockInputs(
                np.ascontiguousarray(block.position[:rows, [k]][:, :, _XYG]),
                np.ascontiguousarray(block.velocity[:rows, [k]][:, :, _XYG]),
                np.ascontiguousarray(block.acceleration[:rows, [k]]),
                None if ff is None else np.ascontiguousarray(ff[:rows, [k]]),
                steps,
                True,
            )
            for k in self._free
        ]
        if self._cell_rollout is None:
            self._cell_rollout = CellRollout(sim)
        out = self._cell_rollout.run(magbots, free)
        if out is None:
            return None  # the Python loop replays the rows and reports where they failed
        for m, inputs in enumerate(magbots):
            if inputs.wrench is not None:
                self._handovers[m].last = np.array(inputs.wrench[-1])
        k = self._cell.movers
        poses, wrenches = np.empty((rows, k, 6)), np.empty((rows, k, 6))
        platforms = np.empty((rows, self._cell.magbot_count, 6))
        for m, pair in enumerate(self._pairs):
            poses[:, list(pair)] = out.magbot_movers[:, m]
            wrenches[:, list(pair)] = out.magbot_wrenches[:, m]
            platforms[:, [r for r, p in enumerate(self._rows) if p == m]] = out.platforms[:, m, None]
        if self._free:
            poses[:, self._free] = out.free_movers
            wrenches[:, self._free] = out.free_wrenches
        setpoints = np.array(block.position[:rows])
        self._last_setpoint = np.array(setpoints[rows - 1])
        self._last_coupled = np.array(self._coupling(block)[rows - 1])
        self._time = float(block.time[rows - 1])
        self._pending -= rows
        return StateBlock(np.array(block.time[:rows]), poses, setpoints, wrenches, platforms if self._pairs else None)

    def _pair_block(self, block: SetpointBlock, m: int, coupled: NDArray[np.bool_]) -> SetpointBlock:
        """The columns of simulation MagBot ``m``'s own pair, with its coupling."""
        cols = list(self._pairs[m])
        ff = block.wrench_feedforward
        return SetpointBlock(
            block.time,
            block.position[:, cols],
            block.velocity[:, cols],
            block.acceleration[:, cols],
            wrench_feedforward=None if ff is None else ff[:, cols],
            coupled=np.array(coupled[:, self._home_rows[m]]),
        )

    def _setpoint_now(self) -> FloatArray:
        sim = self._sim
        six = np.zeros((self._cell.movers, 6))
        state = sim.get_state()
        for m, (a, b) in enumerate(self._pairs):
            six[a, _XYG], six[b, _XYG] = state.setpoints[m, 0], state.setpoints[m, 1]
        for j, k in enumerate(self._free):
            six[k, _XYG] = state.free_setpoints[j]
        six[:, 2] = sim.plant.platform.flight_height
        return six


def open_cell_sim(
    cell: Cell,
    start: ArrayLike,
    products: Mapping[int, Product] | None = None,
    *,
    cycle_period: float = 0.001,
    seed: int = 0,
    param_set: int = 1,
    perturbation: float = 0.0,
    wrench_feedforward: bool = True,
    rollout: bool = True,
) -> CellSimBackend:
    """A :class:`CellSimBackend` of a fresh simulation of ``cell`` (:func:`cell_simulation`).

    In a cell with stations the drives get their own feed-forward only, as in the one-MagBot docking scene: a
    MagBot's inverse dynamics would be handed back to the integrators when its pins let go, which kicks the rails
    in the station."""
    sim = cell_simulation(
        cell, start, products, param_set=param_set, seed=seed, timestep=cycle_period, perturbation=perturbation
    )
    feed = wrench_feedforward and not cell.stations
    return CellSimBackend(sim, cell, cycle_period=cycle_period, wrench_feedforward=feed, rollout=rollout)
