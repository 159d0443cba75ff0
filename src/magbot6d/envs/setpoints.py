"""From requested platform poses to mover setpoints the one guard passes: a jerk-limited filter per MagBot.

An environment's action asks for a platform pose at the end of the control period (the requested pose of
:meth:`magbot6d.envs.base.SimAdapter.request`). The movers cannot jump there: the guard
(:func:`magbot6d.motion.guard.check_plan`) refuses any 1 ms row whose mover velocity, acceleration or jerk exceeds
the plant's limits. So the movers *follow* the requested pose: at every control period, ruckig (online trajectory
generation, the library made for this) computes the time-optimal, jerk-limited trajectory of the six mover axes of
each MagBot (x, y, yaw of both movers) from where their setpoints are now (position, velocity, acceleration)
to the requested pose's mover poses and velocities (inverse kinematics and its chain rule); the first control
period of that trajectory is sampled at the physics rate and becomes the period's setpoint rows. The next period
starts again from where these rows end, so the setpoints are one continuous jerk-limited signal.

The limits are the movers' own (:class:`~magbot6d.motion.timing.MotionLimits` of the plant, the guard's), the
x-y ones divided by sqrt(2) per axis so that the x-y norms stay within the limits, all scaled by
:data:`LIMIT_MARGIN`: so every row is within the guard's velocity, acceleration and jerk limits by construction.
Filtering in mover space (not platform space) matters near the top of the z range, where the mover distance
changes many times faster than z: a platform-space limit safe there would make the whole workspace slow.

The filter decides timing only; where the rows go (tiles, mechanism limits, clearance) the environment checks on
the requested pose, and the guard checks on every row.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise

import numpy as np
from numpy.typing import NDArray
from ruckig import ControlInterface, InputParameter, Result, Ruckig, Synchronization, Trajectory

from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.geometry import Plant
from magbot6d.kinematics import Kinematics
from magbot6d.motion.timing import MotionLimits
from magbot6d.workspace import movers_on_tiles_mask

FloatArray = NDArray[np.float64]

LIMIT_MARGIN = 0.98
"""Fraction of the movers' limits the filter uses (ruckig's profiles touch their limits; 2 % keeps round-off clear
of the guard's bounds)."""
BRAKE_SAMPLES = 8
"""Evenly spaced instants of a braking trajectory checked (besides those where an axis turns, and the rest)."""
DISTANCE_MARGIN = 2e-4
"""The filter keeps its predicted mover distances this far inside the mechanism's range, m (the guard checks the
range itself on every row; the margin covers the distance between the instants the filter checks)."""
_XYG = [0, 1, 5]
_ZERO = (0.0,) * 6


@dataclass(frozen=True)
class PeriodRows:
    """The setpoint rows of one control period for all movers of the environment (SI, ``(n, 2M, 6)`` each)."""

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    braked: tuple[bool, ...]
    """Per MagBot: its movers brake to rest this period instead of following (they could not stop inside)."""


class SetpointFilter:
    """Jerk-limited mover setpoints following each MagBot's requested platform pose (see the module docstring).

    Args:
        plant: the machine (its mover limits and platform geometry).
        magbots: number of MagBots (movers ``2b``, ``2b + 1`` carry MagBot ``b``).
        period: control period, s (one call of :meth:`rows`).
        timestep: seconds per setpoint row (the physics step, the plant's cycle).
        limits: mover limits; default the plant's (those the guard checks).
    """

    def __init__(
        self,
        plant: Plant,
        magbots: int,
        period: float,
        timestep: float,
        limits: MotionLimits | None = None,
    ) -> None:
        self.limits = MotionLimits.from_plant(plant) if limits is None else limits
        self.magbots = int(magbots)
        self.rows_per_period = round(period / timestep)
        if self.rows_per_period < 1:
            raise ConfigError(f"control period {period!r} s is shorter than one setpoint row of {timestep!r} s")
        self.timestep = float(timestep)
        self._kin = Kinematics(plant.platform)
        self._flight = plant.platform.flight_height
        lim = self.limits
        xy = LIMIT_MARGIN / math.sqrt(2.0)
        yaw = LIMIT_MARGIN
        self._max_velocity = [lim.velocity * xy, lim.velocity * xy, lim.yaw_velocity * yaw] * 2
        self._max_acceleration = [lim.acceleration * xy, lim.acceleration * xy, lim.yaw_acceleration * yaw] * 2
        self._max_jerk = [lim.jerk * xy, lim.jerk * xy, lim.yaw_jerk * yaw] * 2
        self._plant = plant
        geometry = plant.platform
        self._gears = np.array([geometry.gear_ratio_alpha, geometry.gear_ratio_beta])
        self._tilt_max = np.array([geometry.alpha_max, geometry.beta_max])
        self._otg = Ruckig(6)
        self._inputs = [self._input(ControlInterface.Position) for _ in range(self.magbots)]
        self._brakes = [self._braking() for _ in range(self.magbots)]
        self._stop = self._braking()
        self._trajectory = Trajectory(6)
        self._times = [k * self.timestep for k in range(1, self.rows_per_period + 1)]
        # The state of every mover axis at the start of the next period: (M, 3, 6) position, velocity, acceleration.
        self._state = np.zeros((self.magbots, 3, 6))
        self._next = np.zeros((self.magbots, 3, 6))
        self._out = np.empty((self.magbots, self.rows_per_period + 1, 3, 6))
        self._six = np.zeros((3, self.rows_per_period, 2 * self.magbots, 6))
        self._six[0][:, :, 2] = self._flight

    def _input(self, interface: ControlInterface) -> InputParameter:
        inp = InputParameter(6)
        inp.control_interface = interface
        inp.synchronization = Synchronization.No  # each axis on its own: a slow yaw must not hold x-y back
        inp.max_velocity = self._max_velocity
        inp.max_acceleration = self._max_acceleration
        inp.max_jerk = self._max_jerk
        inp.target_velocity = list(_ZERO)
        inp.target_acceleration = list(_ZERO)
        return inp

    def _braking(self) -> InputParameter:
        """Ruckig's input for braking to rest (velocity interface, target velocity and acceleration zero)."""
        return self._input(ControlInterface.Velocity)

    def reset(self, poses: Sequence[Sequence[float]]) -> None:
        """At rest at platform ``poses`` (one per MagBot): the setpoints the simulation was settled at."""
        self._state[:] = 0.0
        for b, pose in enumerate(poses):
            m1, m2 = self._kin.inverse(pose)
            self._state[b, 0] = (*m1, *m2)
        self._next[:] = self._state

    @property
    def movers(self) -> FloatArray:
        """(M, 3, 6) the mover axes' (x1, y1, yaw1, x2, y2, yaw2) position, velocity and acceleration now."""
        return self._state.copy()

    def rows(self, requested: Sequence[Sequence[float]]) -> PeriodRows:
        """The rows of the next period towards the ``requested`` platform poses (one per MagBot).

        Row 0 is the setpoint now; the state the last row leads to is kept for :meth:`commit` (call it once the
        rows ran). A MagBot whose movers could not stop inside the workspace from where these rows end (the
        configuration where braking at the limits from there comes to rest fails
        the plant's checks, or the rows themselves do) brakes instead: its rows slow its
        setpoints to rest at the limits, which the previous period's check showed to end inside. Raises
        :class:`~magbot6d.errors.OutOfWorkspace` for a requested pose outside the mechanism.
        """
        out = rows_many([self], [requested])[0]
        if isinstance(out, OutOfWorkspace):
            raise out
        return out

    def _period_rows(self, braked: Sequence[bool]) -> PeriodRows:
        """The rows of ``self._out`` (the period of every MagBot, followed or braked) as (n, 2M, 6) setpoints."""
        n = self.rows_per_period
        out = self._out
        self._next[:] = out[:, n]
        six = self._six
        for b in range(self.magbots):
            for q in range(3):
                six[q][:, 2 * b : 2 * b + 2, _XYG] = out[b, :n, q].reshape(n, 2, 3)
        return PeriodRows(six[0].copy(), six[1].copy(), six[2].copy(), tuple(braked))

    def _follow(self, b: int, requested: Sequence[float]) -> None:
        """``self._out[b]``: the period of MagBot ``b``'s trajectory to rest at the requested pose (ruckig)."""
        inp = self._inputs[b]
        state = self._state[b]
        inp.current_position = state[0].tolist()
        inp.current_velocity = state[1].tolist()
        inp.current_acceleration = state[2].tolist()
        m1, m2 = self._kin.inverse(requested)
        inp.target_position = [*m1, *m2]
        self._calculate(b, inp)

    def _brake(self, b: int) -> None:
        """``self._out[b]``: the period of MagBot ``b``'s movers braking to rest at the limits (ruckig, velocity)."""
        inp = self._brakes[b]
        state = self._state[b]
        inp.current_position = state[0].tolist()
        inp.current_velocity = state[1].tolist()
        inp.current_acceleration = state[2].tolist()
        self._calculate(b, inp)

    def _calculate(self, b: int, inp: InputParameter) -> None:
        result = self._otg.calculate(inp, self._trajectory)
        if result not in (Result.Working, Result.Finished):
            raise ConfigError(f"ruckig could not time the setpoints of MagBot {b} ({result})")
        at = self._trajectory.at_time
        out = self._out[b]
        out[0] = self._state[b]
        out[1:] = [at(t) for t in self._times]

    def _stop_configs(self, b: int) -> FloatArray | None:
        """The mover configurations that decide whether MagBot ``b``'s movers along ``self._out[b]`` stay inside the
        workspace and can brake to rest inside from where it ends: every row, the configuration at its end, and the
        braking trajectory from there at the instants each axis turns (ruckig's position extrema) and at rest; they
        must all pass :meth:`_valid` (the same masks the guard uses: tiles and the rotation rule, the mechanism's
        mover distance and limits). None: ruckig found no braking trajectory (not inside)."""
        inp = self._stop
        end = self._out[b, -1]
        inp.current_position = end[0].tolist()
        inp.current_velocity = end[1].tolist()
        inp.current_acceleration = end[2].tolist()
        traj = self._trajectory
        if self._otg.calculate(inp, traj) not in (Result.Working, Result.Finished):
            return None
        duration = traj.duration
        times = {duration * k / BRAKE_SAMPLES for k in range(1, BRAKE_SAMPLES + 1)}
        for bound in traj.position_extrema:
            times.update((bound.t_min, bound.t_max))
        at = traj.at_time
        return np.concatenate([self._out[b, :, 0], np.array([at(t)[0] for t in times])])

    def _valid(self, configs: FloatArray) -> NDArray[np.bool_]:
        """(N,) whether each (x1, y1, yaw1, x2, y2, yaw2) mover configuration is a valid MagBot pose on the plant:
        both movers on the tiles (bounds, holes, the rotation rule), their distance within the mechanism's range
        (less :data:`DISTANCE_MARGIN`; the z range is this range) and the tilts their yaw offsets make within the
        mechanism's (the inverse of the kinematics' mover yaw = gamma - tilt / gear ratio)."""
        n = configs.shape[0]
        ok = movers_on_tiles_mask(configs.reshape(2 * n, 3), self._plant).reshape(n, 2).all(axis=1)
        g = self._plant.platform
        dx, dy = configs[:, 3] - configs[:, 0], configs[:, 4] - configs[:, 1]
        distance = np.hypot(dx, dy)
        ok &= distance >= g.mover_distance_min + DISTANCE_MARGIN
        ok &= distance <= g.mover_distance_max - DISTANCE_MARGIN
        heading = np.arctan2(dy, dx)
        offsets = (heading[:, None] - configs[:, [2, 5]] + np.pi) % (2.0 * np.pi) - np.pi
        ok &= (np.abs(offsets) * self._gears <= self._tilt_max).all(axis=1)
        return ok

    def commit(self) -> None:
        """The rows of the last :meth:`rows` ran: the next period starts where they end."""
        self._state[:] = self._next

    def get_state(self) -> FloatArray:
        """A copy of the filter's state (for pickling)."""
        return self._state.copy()

    def set_state(self, state: FloatArray) -> None:
        self._state[:] = state
        self._next[:] = state


def rows_many(
    filters: Sequence[SetpointFilter], requested: Sequence[Sequence[Sequence[float]]]
) -> list[PeriodRows | OutOfWorkspace]:
    """:meth:`SetpointFilter.rows` of several filters (a vectorised environment's sub-environments), with the
    workspace test of every MagBot's configurations in one :meth:`SetpointFilter._valid` call where the filters
    share a plant: per filter, its rows, or the :class:`~magbot6d.errors.OutOfWorkspace` a requested pose outside
    the mechanism raised (that filter is then unchanged)."""
    out: list[PeriodRows | OutOfWorkspace] = []
    pending: list[tuple[int, int, FloatArray | None]] = []  # (filter, MagBot, configurations to test)
    for i, (f, poses) in enumerate(zip(filters, requested, strict=True)):
        try:
            for b in range(f.magbots):
                f._follow(b, poses[b])
                pending.append((i, b, f._stop_configs(b)))
        except OutOfWorkspace as exc:
            pending = [p for p in pending if p[0] != i]
            out.append(exc)
            continue
        out.append(PeriodRows(np.empty(0), np.empty(0), np.empty(0), ()))  # a placeholder, replaced below
    tested = [c for _, _, c in pending if c is not None]
    same = all(f._plant is filters[0]._plant for f in filters)
    if same and tested:
        flags = filters[0]._valid(np.concatenate(tested))
        sizes = np.cumsum([0] + [c.shape[0] for c in tested])
        inside = iter(bool(flags[a:z].all()) for a, z in pairwise(sizes))
        verdicts = [False if c is None else next(inside) for _, _, c in pending]
    else:
        verdicts = [c is not None and bool(filters[i]._valid(c).all()) for i, _, c in pending]
    braked: dict[int, list[bool]] = {}
    for (i, b, _), ok in zip(pending, verdicts, strict=True):
        if not ok:
            filters[i]._brake(b)
        braked.setdefault(i, []).append(not ok)
    for i, f in enumerate(filters):
        if not isinstance(out[i], OutOfWorkspace):
            out[i] = f._period_rows(braked.get(i, []))
    return out
