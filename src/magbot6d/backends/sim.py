"""The simulation backend: the :class:`~magbot6d.backends.base.Backend` protocol over a MuJoCo Simulation.

Each executed setpoint is one PLC cycle of ``cycle_period`` seconds, ``round(cycle_period / timestep)`` physics
steps. Per cycle, in this order:

1. the state is read *before* the cycle's setpoint is applied: ``Simulation`` reads ``qpos`` (and
   ``mj_kinematics`` for the platform), which belong to ``sim.time`` = the setpoint's planned time. That is how
   a PLC samples the actual position in the cycle it sends a setpoint, and it compares set and actual of the
   same instant (docs/conventions.md, Time: reading after ``mj_step`` and pairing it with the setpoint just applied
   would add a false error of one cycle times the speed);
2. ``set_mover_targets`` with the setpoint's x, y, gamma and its velocity and acceleration feed-forward;
3. the physics steps; with several steps per cycle the setpoint is extrapolated along its own velocity and
   acceleration inside the cycle (x + v dt + a dt^2 / 2), as a drive interpolates between PLC setpoints;
4. the controllers' wrench of the cycle (the one applied during its first physics step) is recorded.

Wrench feed-forward (default on): a block without :attr:`SetpointBlock.wrench_feedforward` gets one computed
from the MagBot's rigid bodies by :func:`magbot6d.sim.dynamics.load_model` (the MuJoCo-free
:class:`~magbot6d.mechanism.load.MagBotLoad`, checked against the simulation's model) when it is queued (only
while the MagBot's rails are latched to its movers); it goes to the six controllers' feed-forward inputs. The
first row that carries one hands it over from the integrators (bumpless, as after the reset they hold the static
load), and a row without one (or :meth:`stop`) hands it back.

Setpoint times are the trajectory's; the simulation's clock runs alongside (a reset sets it to 0).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray

from magbot6d.backends.base import BackendState, SetpointBlock
from magbot6d.backends.sim_queue import BoolArray, SimulationQueue, WrenchHandover
from magbot6d.cell.backend import StateBlock
from magbot6d.cell.capabilities import TiltReading
from magbot6d.errors import BackendError, ConfigError

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.mechanism.knots import KnotLoadModel
    from magbot6d.sim import Payload, Simulation
    from magbot6d.sim.rollout import BlockRollout, StartedBlock

FloatArray = NDArray[np.float64]


class SimBackend(SimulationQueue):
    """Run queued mover setpoints on a :class:`magbot6d.sim.Simulation` (one MagBot of it).

    Args:
        simulation: the simulation (reset it to the trajectory's start pose first).
        magbot: which MagBot of the simulation the setpoints drive.
        cycle_period: seconds per setpoint; a whole number of physics steps (default 1 ms).
        feed_forward: send the setpoints' velocity and acceleration as feed-forward (off only for studies).
        interpolate: extrapolate the setpoint inside a cycle of several physics steps.
        wrench_feedforward: feed the MagBot's inverse dynamics forward (blocks that carry their own
            ``wrench_feedforward`` use theirs); False: the drives' own feed-forward only.
        on_step: called after every physics step (e.g. a docking station's latch state machine,
            :meth:`magbot6d.sim.docking.Latches.update`), or None.
        imu_offset: mounting offsets of the simulated IMU's alpha, beta readings, rad (:meth:`read_tilt`).
        imu_noise: standard deviation of one simulated IMU sample, rad (white, seeded by ``imu_seed``).
        imu_seed: seed of the simulated IMU's noise.
        rollout: run the rows that need no Python between steps inside MuJoCo (``mujoco.rollout``; same records,
            :mod:`magbot6d.backends.sim_rollout`); False: every physics step from Python.
    """

    def __init__(
        self,
        simulation: Simulation,
        magbot: int = 0,
        *,
        cycle_period: float = 0.001,
        feed_forward: bool = True,
        interpolate: bool = True,
        wrench_feedforward: bool = True,
        on_step: Callable[[], None] | None = None,
        imu_offset: tuple[float, float] = (0.0, 0.0),
        imu_noise: float = 0.0,
        imu_seed: int = 0,
        rollout: bool = True,
    ) -> None:
        if not (np.isfinite(imu_noise) and imu_noise >= 0.0 and np.isfinite(imu_offset).all()):
            raise ConfigError(f"imu_noise must be >= 0 rad and imu_offset finite, got {imu_noise!r}, {imu_offset!r}")
        self._imu_offset = np.asarray(imu_offset, dtype=float).reshape(2)
        self._imu_noise = float(imu_noise)
        self._imu_rng = np.random.default_rng(imu_seed)
        self._imu_samples = 0
        self._start_queue(simulation, cycle_period)
        self._on_step = on_step
        self._magbot = int(magbot)
        self._feed_forward = bool(feed_forward)
        self._interpolate = bool(interpolate) and self._steps > 1
        self._wrench_ff = bool(wrench_feedforward)
        self._dynamics: KnotLoadModel | None = None
        self._handover = WrenchHandover(simulation, self._magbot)
        self._welds = simulation.index.magbots[self._magbot].welds
        self._last_setpoint = self._setpoint_now()
        self._last_coupled = True  # whether the last executed row had the MagBot on the movers
        self._use_rollout = bool(rollout)
        self._block_rollout: BlockRollout | None = None

    # ------------------------------------------------------------------ protocol
    @property
    def measures_platform(self) -> bool:
        return True

    def platform_truth(self, magbot: int = 0) -> FloatArray:
        """(6,) the simulated platform's true pose now, m and rad (:class:`~magbot6d.cell.capabilities.PlatformTruth`;
        ``magbot`` counts the MagBots this backend drives: only 0)."""
        if magbot != 0:
            raise ConfigError(f"this SimBackend drives one MagBot (0), not {magbot!r}")
        return np.array(tuple(self._sim.platform_pose(self._magbot)), dtype=float)

    def current_state(self) -> BackendState:
        return BackendState(
            self._time,
            np.array(self._sim.mover_poses(self._magbot)),
            self._last_setpoint.copy(),
            np.array(self._sim.mover_wrenches(self._magbot)),
            np.array(tuple(self._sim.platform_pose(self._magbot)), dtype=float),
        )

    def prepare(self, block: SetpointBlock) -> SetpointBlock:
        """The whole motion once before it streams (:func:`magbot6d.motion.execution.stream`): its wrench
        feed-forward in one evaluation of the load model instead of one per queued block (the knots' fixed cost
        per call is most of the feed-forward's time in 100-row blocks). Only where nothing can latch or release
        the MagBot while the motion runs (no ``on_step`` hook): the feed-forward of a block is otherwise decided
        when it is queued, as before."""
        if self._on_step is None:
            return self._prepare(block)
        return block

    # ------------------------------------------------------------------ the queue's hooks
    def _prepare(self, block: SetpointBlock) -> SetpointBlock:
        if self._wrench_ff and self._feed_forward and block.wrench_feedforward is None and self._latched():
            return replace(block, wrench_feedforward=self._model_dynamics().feedforward(block))
        return block

    def _coupling(self, block: SetpointBlock) -> BoolArray:
        if block.coupled is None:  # detached rows: the movers act alone (docking)
            return np.ones((len(block), 1), dtype=bool)
        return np.asarray(block.coupled, dtype=bool).reshape(len(block), -1)[:, :1]

    def _read_actual(self) -> tuple[FloatArray, FloatArray | None]:
        sim, b = self._sim, self._magbot
        return np.array(sim.mover_poses(b)), np.array(tuple(sim.platform_pose(b)), dtype=float)

    def _executed(self, block: SetpointBlock, i: int, coupled: BoolArray) -> None:
        super()._executed(block, i, coupled)
        self._last_coupled = bool(coupled[0])

    def _resynced(self) -> None:
        self._handover.last = None
        self._last_coupled = True

    def _hold(self) -> None:
        self._handover.switch(None)
        sp = self._last_setpoint
        self._sim.set_mover_targets(
            self._magbot, sp[0, [0, 1, 5]].tolist(), sp[1, [0, 1, 5]].tolist(), coupled=self._last_coupled
        )

    # ------------------------------------------------------------------ ControlParameterSets, PayloadPlacement
    def set_param_set(self, param_set: int) -> None:
        """:class:`~magbot6d.cell.capabilities.ControlParameterSets`: switch every mover's alpha/beta axes to
        parameter set 0, 1 or 2 (paper Sec. VII-C; bumpless, :meth:`magbot6d.sim.Simulation.set_param_set`)."""
        if self._closed:
            raise BackendError("SimBackend is closed; create a new one")
        self._sim.set_param_set(param_set)

    def place_payload(self, mass: float, position: tuple[float, float]) -> None:
        """:class:`~magbot6d.cell.capabilities.PayloadPlacement`, as a scene edit: ``mass`` kg at ``position``
        (x, y on the platform, m) on this backend's MagBot (replacing a payload put there before).

        The simulation is rebuilt with the payload (the same plant, parameter set, timestep, seed and perturbation)
        and reset at the platform pose commanded now, where the controllers settle under the new load, as after a
        person put it on; a simulation with a ``perturbation`` gives the movers its kick again. :attr:`simulation`
        is the new one from here on. Refused while setpoints are queued, and with an ``on_step`` hook (it refers to
        the old simulation); a ``scene_edit`` the simulation was built with is not carried over.
        """
        from magbot6d.sim import Payload

        self._rebuild(Payload(float(mass), (float(position[0]), float(position[1])), magbot=self._magbot))

    def remove_payload(self) -> None:
        """Take the payload off this backend's MagBot (a scene edit, as :meth:`place_payload`)."""
        self._rebuild(None)

    def _rebuild(self, payload: Payload | None) -> None:
        from magbot6d.kinematics import Kinematics
        from magbot6d.sim import Simulation

        if self._closed:
            raise BackendError("SimBackend is closed; create a new one")
        if self._pending:
            raise BackendError(f"cannot edit the scene while {self._pending} setpoints are queued; let them run first")
        if self._on_step is not None:
            raise ConfigError("a SimBackend with an on_step hook cannot rebuild its scene (the hook holds the old one)")
        old = self._sim
        kin = Kinematics(old.plant.platform)
        poses = [tuple(kin.forward(pair[0], pair[1])) for pair in np.asarray(old.get_state().setpoints)]
        payloads = [p for p in old.index.payloads if p.magbot != self._magbot]
        new = Simulation(
            old.plant,
            old.magbots,
            old.param_set,
            old.timestep,
            (*payloads, payload) if payload is not None else tuple(payloads),
            old.seed,
            perturbation=old.perturbation,
            table_height=old.index.options.table_height,
            settle_time=old.settle_time,
        )
        new.reset(poses[0] if old.magbots == 1 else poses)
        self._sim = new
        self._dynamics = None
        self._block_rollout = None
        self._handover = WrenchHandover(new, self._magbot)
        self._welds = new.index.magbots[self._magbot].welds
        self._last_setpoint = self._setpoint_now()
        self._last_coupled = True

    def read_tilt(self) -> TiltReading:
        """:class:`~magbot6d.cell.capabilities.TiltSensor`: a simulated IMU on the platform, one new sample per call:
        the true platform alpha, beta now plus the mounting offset and white noise (``imu_offset``, ``imu_noise``)."""
        pose = np.array(tuple(self._sim.platform_pose(self._magbot)), dtype=float)
        noise = self._imu_rng.normal(0.0, self._imu_noise, 2) if self._imu_noise > 0.0 else np.zeros(2)
        self._imu_samples += 1
        return TiltReading(self._time, pose[3:5] + self._imu_offset + noise, self._imu_samples)

    # ------------------------------------------------------------------ helpers
    def _latched(self) -> bool:
        active = self._sim.data.eq_active
        w1, w2 = self._welds
        return bool(active[w1] and active[w2])

    def _model_dynamics(self) -> KnotLoadModel:
        if self._dynamics is None:
            from magbot6d.sim.dynamics import load_model

            self._dynamics = load_model(self._sim, self._magbot)
        return self._dynamics

    def _execute(self, block: SetpointBlock, i: int, coupled_row: BoolArray) -> FloatArray:
        sim, b = self._sim, self._magbot
        pos = block.position[i][:, [0, 1, 5]]
        extra = None
        if block.wrench_feedforward is not None and self._feed_forward and self._latched():
            extra = block.wrench_feedforward[i]  # a MagBot let go of (docking) loads its movers no more
        self._handover.switch(extra)
        coupled = bool(coupled_row[0])  # detached rows: the movers act alone (docking)
        if not self._feed_forward:
            sim.set_mover_targets(b, pos[0], pos[1], coupled=coupled)
            self._step(self._steps)
            return np.array(sim.mover_wrenches(b))
        vel = block.velocity[i][:, [0, 1, 5]]
        fed = block.acceleration[i]  # all six axes: z, alpha, beta (0 but for encoded feed-forward) reach their Kffa
        acc = fed[:, [0, 1, 5]]
        sim.set_mover_targets(b, pos[0], pos[1], vel, fed, wrench=extra, coupled=coupled)
        self._step(1)
        wrench = np.array(sim.mover_wrenches(b))
        if self._steps > 1:
            if self._interpolate:
                for k in range(1, self._steps):
                    dt = k * self._timestep
                    p = pos + vel * dt + 0.5 * acc * dt * dt
                    sim.set_mover_targets(b, p[0], p[1], vel + acc * dt, fed, wrench=extra, coupled=coupled)
                    self._step(1)
            else:
                self._step(self._steps - 1)
        return wrench

    def _run_in_c(self, block: SetpointBlock) -> StateBlock | None:
        """Run the leading rows of ``block`` that need no Python between steps in one rollout; their states."""
        begun = self._begin_in_c(block, whole=False)
        if begun is None:
            return None
        begun.step()
        states = self._end_in_c(block, begun)
        if states is not None:
            self._pending -= len(states)
        return states

    def start_block(self, block: SetpointBlock) -> StartedBlock | None:
        """``block`` (nothing queued) ready to run wholly inside MuJoCo, its last cycle too, for a caller that steps
        several simulations' blocks at once (:func:`magbot6d.backends.sim_batch.run_blocks`): step the returned
        :class:`~magbot6d.sim.rollout.StartedBlock`, then :meth:`finish_block`. What MuJoCo derives inside a step
        (actuator forces, so :meth:`current_state`'s wrench, and body frames) is then that of an earlier step until
        the next one: for a caller that reads positions, velocities and kinematics only (the learning environments).
        None: the block needs Python (a row not clearly inside, a hook, a queue): run it the usual way."""
        if self._closed or self._pending:
            return None
        self._check_block(block)
        return self._begin_in_c(self._prepare(block), whole=True)

    def finish_block(self, block: SetpointBlock, started: StartedBlock) -> StateBlock | None:
        """The states of ``block`` after ``started`` (:meth:`start_block`) stepped; None: MuJoCo warned or the
        simulation diverged, nothing of it counts (run the block the usual way: its Python replay reports where)."""
        return self._end_in_c(block, started)  # its time, setpoints and coupling (what _prepare leaves as they are)

    def _begin_in_c(self, block: SetpointBlock, whole: bool) -> StartedBlock | None:
        """The leading rows of ``block`` that need no Python between steps prepared for one rollout (``whole``: all
        its rows, every cycle inside the rollout, or none; else a whole block's last cycle steps the simulation's
        own data, as the Python loop would); None where there are none."""
        if not self._use_rollout or self._on_step is not None:
            return None
        from magbot6d.backends.sim_rollout import block_inputs, rows_for_rollout
        from magbot6d.sim.rollout import BlockRollout

        rows = rows_for_rollout(self._sim, block, self._feed_forward, self._steps, self._interpolate)
        if rows == 0 or (whole and rows < len(block)):
            return None
        extra = None
        if block.wrench_feedforward is not None and self._feed_forward and self._latched():
            extra = block.wrench_feedforward[:rows]
        self._handover.switch(None if extra is None else extra[0])  # as the first row would; constant presence after
        if self._block_rollout is None:
            self._block_rollout = BlockRollout(self._sim, self._magbot)
        tail = not whole and rows == len(block)
        return self._block_rollout.begin(
            block_inputs(block, rows, extra, self._feed_forward, self._steps, self._interpolate), tail=tail
        )

    def _end_in_c(self, block: SetpointBlock, started: StartedBlock) -> StateBlock | None:
        assert self._block_rollout is not None
        out = self._block_rollout.end(started)
        if out.failed:
            return None  # the Python loop replays the block from its start and reports where it failed
        rows = started.inputs.position.shape[0]
        wrench = started.inputs.wrench
        if wrench is not None:
            self._handover.last = np.array(wrench[-1])
        setpoints = np.array(block.position[:rows])  # one copy for the block (the caller's may change)
        states = StateBlock(np.array(block.time[:rows]), out.mover_pose, setpoints, out.mover_wrench, out.platform_pose)
        self._last_setpoint = np.array(setpoints[rows - 1])
        self._last_coupled = block.coupled is None or bool(block.coupled[rows - 1])
        self._time = float(block.time[rows - 1])
        return states

    def _step(self, count: int) -> None:
        """``count`` physics steps, ``on_step`` after each."""
        if self._on_step is None:
            self._sim.step(count)
            return
        for _ in range(count):
            self._sim.step(1)
            self._on_step()

    def _setpoint_now(self) -> FloatArray:
        """The simulation's current mover setpoint as six axes (from its public state snapshot)."""
        sim = self._sim
        six = np.zeros((2, 6))
        six[:, [0, 1, 5]] = np.asarray(sim.get_state().setpoints)[self._magbot]
        six[:, 2] = sim.plant.platform.flight_height
        return six
