"""The queue and execution loop both simulation backends share (one MagBot, or a whole cell of K movers).

:class:`SimulationQueue` keeps the queued setpoint blocks and runs them in :meth:`~SimulationQueue.read_states`:
per row the state is read *before* the row's setpoint is applied (the pairing :mod:`magbot6d.backends.sim`
explains), the row is executed, and the state of that cycle is recorded. What differs between the single-MagBot
:class:`~magbot6d.backends.sim.SimBackend` and the cell's :class:`~magbot6d.backends.sim_cell.CellSimBackend`
(which movers a row drives, how the rows that need no Python run inside MuJoCo) are the hooks a subclass
implements; the loop, its error handling and the bumpless wrench feed-forward switch (:class:`WrenchHandover`)
exist once.
"""

from __future__ import annotations

from collections import deque
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.backend import BackendState, SetpointBlock, StateBlock
from magbot6d.errors import BackendError, ConfigError, SimulationError

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.sim import Simulation

FloatArray = NDArray[np.float64]
BoolArray = NDArray[np.bool_]


def physics_steps_per_cycle(cycle_period: float, timestep: float) -> int:
    """Physics steps in one PLC cycle; ConfigError unless the cycle is a whole number of timesteps."""
    steps = round(cycle_period / timestep)
    if steps < 1 or abs(steps * timestep - cycle_period) > 1e-9 * max(cycle_period, 1e-3):
        raise ConfigError(
            f"cycle period {cycle_period * 1e3:.4g} ms is not a whole number of simulation timesteps "
            f"({timestep * 1e3:.4g} ms)"
        )
    return int(steps)


class WrenchHandover:
    """The wrench feed-forward of one MagBot of a simulation, switched on and off bumplessly.

    When a feed-forward starts, the controllers' integrators give up what it now supplies
    (:meth:`magbot6d.sim.Simulation.hand_over_feedforward`), and take it back when it stops, so the output is
    unchanged in that instant.
    """

    def __init__(self, simulation: Simulation, magbot: int) -> None:
        self.simulation = simulation
        self.magbot = int(magbot)
        self.last: FloatArray | None = None
        """The (2, 6) feed-forward applied now, or None."""

    def switch(self, wrench: FloatArray | None) -> None:
        """Hand over to ``wrench`` (a (2, 6) feed-forward) or, with None, back to the integrators, where the
        presence of a feed-forward changes; then ``wrench`` is the one applied."""
        last = self.last
        if (wrench is None) != (last is None):
            if wrench is not None:
                self.simulation.hand_over_feedforward(self.magbot, wrench)
            else:
                assert last is not None
                self.simulation.hand_over_feedforward(self.magbot, -last)
        self.last = None if wrench is None else np.array(wrench)


class SimulationQueue:
    """Queued setpoint blocks and the one loop that executes them on a simulation, cycle by cycle.

    A subclass calls :meth:`_start_queue` in its constructor and implements :meth:`_coupling`,
    :meth:`_read_actual`, :meth:`_execute` and :meth:`_hold`; optionally :meth:`_prepare` (a feed-forward added
    when a block is queued) and :meth:`_run_in_c` (leading rows run inside MuJoCo).
    """

    _name = "the simulation backend"
    """For messages: what the subclass is."""
    _stopped = "the simulated plant stopped"
    """How a failure of the physics is reported (as a machine that stops executing: BackendError)."""

    def _start_queue(self, simulation: Simulation, cycle_period: float) -> None:
        self._sim = simulation
        self._timestep = float(getattr(simulation, "timestep", simulation.model.opt.timestep))
        self._steps = physics_steps_per_cycle(cycle_period, self._timestep)
        self._period = float(cycle_period)
        self._queue: deque[SetpointBlock] = deque()
        self._pending = 0
        self._closed = False
        self._time = 0.0

    # ------------------------------------------------------------------ protocol
    @property
    def cycle_period(self) -> float:
        return self._period

    @property
    def simulation(self) -> Simulation:
        """The simulation driven."""
        return self._sim

    def write_setpoints(self, block: SetpointBlock) -> None:
        if self._closed:
            raise BackendError(f"{type(self).__name__} is closed; create a new one")
        self._check_block(block)
        if len(block):
            self._queue.append(self._prepare(block))
            self._pending += len(block)

    def pending(self) -> int:
        return self._pending

    def read_states(self) -> list[BackendState]:
        return [state for part in self._run_queue() for state in part]

    def read_state_blocks(self) -> list[StateBlock]:
        """:meth:`read_states` as :class:`~magbot6d.cell.backend.StateBlock` arrays (the rows run inside MuJoCo
        are never made into one state each; :class:`~magbot6d.cell.backend.StateBlockReader`)."""
        return [part if isinstance(part, StateBlock) else StateBlock.from_states(part) for part in self._run_queue()]

    def _run_queue(self) -> list[Sequence[BackendState]]:
        """Execute the queue: per block, the leading rows run inside MuJoCo (a StateBlock) and then the rows run
        from Python (a list of their states)."""
        parts: list[Sequence[BackendState]] = []
        try:
            while self._queue:
                block = self._queue[0]
                coupling = self._coupling(block)
                fast = self._run_in_c(block)
                if fast is not None:
                    parts.append(fast)
                states: list[BackendState] = []
                for i in range(0 if fast is None else len(fast), len(block)):
                    movers, platform = self._read_actual()
                    wrench = self._execute(block, i, coupling[i])
                    self._executed(block, i, coupling[i])
                    states.append(BackendState(self._time, movers, self._last_setpoint.copy(), wrench, platform))
                    self._pending -= 1
                if states:
                    parts.append(states)
                self._queue.popleft()
        except SimulationError as exc:
            self.stop()
            raise BackendError(f"{self._stopped}: {exc}") from exc
        except BaseException:
            self.stop()
            raise
        return parts

    def stop(self) -> None:
        """Drop the queue and hold the movers where they are commanded now (zero feed-forward)."""
        self._queue.clear()
        self._pending = 0
        if not self._closed:
            self._hold()

    def close(self) -> None:
        if not self._closed:
            self.stop()
            self._closed = True

    def resync(self) -> None:
        """After the simulation was reset or its state restored behind this backend (an environment's reset): the
        queue is empty, the executed setpoint is the simulation's own, no wrench feed-forward is applied, and the
        clock is the simulation's."""
        self._queue.clear()
        self._pending = 0
        self._last_setpoint = self._setpoint_now()
        self._time = float(self._sim.time)
        self._resynced()

    # ------------------------------------------------------------------ hooks
    _last_setpoint: FloatArray
    """(K, 6) the setpoint executed last (a subclass sets it before the first row runs)."""

    def _check_block(self, block: SetpointBlock) -> None:
        """Refuse a block this backend cannot run (BackendError)."""

    def _prepare(self, block: SetpointBlock) -> SetpointBlock:
        """The block as queued (e.g. with the model's wrench feed-forward)."""
        return block

    def _coupling(self, block: SetpointBlock) -> BoolArray:
        """(N, M) whether each of the driven MagBots rides on its movers in each row."""
        raise NotImplementedError

    def _run_in_c(self, block: SetpointBlock) -> StateBlock | None:
        """Run the leading rows of ``block`` that need no Python between steps; their states (None: none ran)."""
        return None

    def _read_actual(self) -> tuple[FloatArray, FloatArray | None]:
        """(K, 6) the movers' actual poses and (M, 6) the platforms' (or None) now, before the row is applied."""
        raise NotImplementedError

    def _execute(self, block: SetpointBlock, i: int, coupled: BoolArray) -> FloatArray:
        """Apply row ``i`` and run its physics steps; the controllers' (K, 6) wrench of the cycle."""
        raise NotImplementedError

    def _executed(self, block: SetpointBlock, i: int, coupled: BoolArray) -> None:
        """Row ``i`` ran: it is the executed setpoint now."""
        self._last_setpoint = np.array(block.position[i])
        self._time = float(block.time[i])

    def _hold(self) -> None:
        """Hold every mover at the last executed setpoint with zero feed-forward."""
        raise NotImplementedError

    def _setpoint_now(self) -> FloatArray:
        """(K, 6) the simulation's current mover setpoints."""
        raise NotImplementedError

    def _resynced(self) -> None:
        """:meth:`resync`'s part of the subclass (its per-MagBot state)."""
