"""Docking manoeuvres: drop a MagBot off at a station and pick it up again, as planned, guarded mover plans.

A manoeuvre is a :class:`MoverPlan`: named phases of mover setpoints (x, y, gamma per mover, with exact
velocity and acceleration feed-forward) at the control period. Phases in which the MagBot rides on the movers
are platform point-to-point moves (ruckig, :func:`magbot6d.motion.timing.point_to_point`) sent through the
IK; phases in which the movers act alone (sliding out of the dovetail, moving away, coming back) are
straight-line mover moves timed by ruckig on their own path parameter (:func:`mover_move`). Every plan is
checked by :func:`check_plan` (the one guard) before anything moves, and runs on any backend through the one
execution loop (:func:`as_plan` lowers it to the cell's :class:`~magbot6d.cell.plan.Plan`;
:func:`magbot6d.motion.run.run_plan`, or :func:`run_plan` here for the manoeuvre's :class:`PlanRecord` view).
Holds are plans too (:func:`dwell`): nothing else steps a plant.

Drop-off (station frame: the forks point along -y, the MagBot enters along +y):

1. ``approach``: platform to the pre-dock pose, ``approach_distance`` in front of the hold pose;
2. ``insert``: platform straight into the forks to the hold pose (the saddles slide over the prongs; at the
   end stop the counter pins push the spring pins back);
3. ``release``: dwell while the pins let go and the MagBot settles on the prongs;
4. ``slide_out``: each mover slides outward along its rail axis until its rail is clear of the groove;
5. ``retreat``: both movers back out along -y from under the forks.

Pick-up is the reverse: ``approach`` (movers to their pre-insertion spots beside the docked MagBot),
``insert`` (rails slide inward to the end stops: peg in hole), ``seat`` (dwell), ``extract`` (platform
out of the forks along -y; the pins snap in as the counter pins withdraw), ``clear`` (to the post-dock pose).

:class:`Station` and :class:`DockGeometry` (the assumed dimensions) live here, free of MuJoCo, so plans can be
made for a real machine; :mod:`magbot6d.sim.docking` builds them in MuJoCo and re-exports them. Nothing here
needs MuJoCo: the simulation is one backend among others (:mod:`magbot6d.backends.sim_scenes`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.cell.backend import Backend, SetpointBlock
from magbot6d.cell.plan import Plan, Segment
from magbot6d.cell.record import Record
from magbot6d.cell.station import (  # re-exported: stations are cell data since the cell redesign
    DEFAULT_STATION as DEFAULT_STATION,
)
from magbot6d.cell.station import DOCK as DOCK
from magbot6d.cell.station import DockGeometry as DockGeometry
from magbot6d.cell.station import Station as Station
from magbot6d.cell.station import rail_offsets as rail_offsets
from magbot6d.cell.station import seat_height as seat_height
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics
from magbot6d.motion.timing import MotionLimits, point_to_point, sample_unit_profile, unit_profile
from magbot6d.motion.trajectory import DEFAULT_PERIOD, MoverTrajectory, PlatformTrajectory

FloatArray = NDArray[np.float64]


@dataclass
class Phase:
    """One named phase of a plan: mover setpoints (N, 2, 3) and whether the MagBot rides on the movers."""

    name: str
    movers: MoverTrajectory
    coupled: bool
    """True while the plan expects the MagBot latched on the movers (for the guard and the report)."""
    platform: FloatArray | None = None
    """(N, 6) platform set poses of a coupled phase (None for mover-only phases)."""

    def __len__(self) -> int:
        return int(self.movers.position.shape[0])


@dataclass
class MoverPlan:
    """A manoeuvre: phases executed back to back at ``period``."""

    name: str
    phases: list[Phase] = field(default_factory=list)
    period: float = DEFAULT_PERIOD

    def __len__(self) -> int:
        return sum(len(p) for p in self.phases)

    @property
    def duration(self) -> float:
        return len(self) * self.period

    @property
    def start(self) -> FloatArray:
        return np.array(self.phases[0].movers.position[0])

    @property
    def end(self) -> FloatArray:
        return np.array(self.phases[-1].movers.position[-1])

    def add(self, phase: Phase) -> MoverPlan:
        self.phases.append(phase)
        return self

    def extend(self, other: MoverPlan) -> MoverPlan:
        self.phases.extend(other.phases)
        return self

    def positions(self) -> FloatArray:
        return np.concatenate([p.movers.position for p in self.phases])


# ---------------------------------------------------------------------------------------------- timing


def mover_move(
    start: ArrayLike,
    end: ArrayLike,
    limits: MotionLimits,
    period: float = DEFAULT_PERIOD,
) -> MoverTrajectory:
    """Both movers rest to rest on straight lines from ``start`` to ``end`` ((2, 3): x, y, gamma), synchronised.

    One path parameter s in [0, 1] (ruckig, jerk-limited, time-optimal) drives both movers; the map is linear,
    so its bounds follow exactly from the largest mover displacement and the mover limits.
    """
    a = np.asarray(start, dtype=float).reshape(2, 3)
    b = np.asarray(end, dtype=float).reshape(2, 3)
    delta = b - a
    xy = float(np.max(np.hypot(delta[:, 0], delta[:, 1])))
    yaw = float(np.max(np.abs(delta[:, 2])))
    if xy < 1e-12 and yaw < 1e-12:
        z = np.zeros((1, 2, 3))
        return MoverTrajectory(a[None].copy(), z, z.copy())
    bounds = []
    for dist, v, acc, j in (
        (xy, limits.velocity, limits.acceleration, limits.jerk),
        (yaw, limits.yaw_velocity, limits.yaw_acceleration, limits.yaw_jerk),
    ):
        if dist > 1e-12:
            bounds.append((v / dist, acc / dist, j / dist))
    vs, acs, js = (min(bd[k] for bd in bounds) for k in range(3))
    _, profile = unit_profile(vs, acs, js, period, "ruckig could not plan a mover move")
    _, s, ds, dds = sample_unit_profile(profile, period)
    pos = a[None] + s[:, None, None] * delta[None]
    vel = ds[:, None, None] * delta[None]
    acc = dds[:, None, None] * delta[None]
    return MoverTrajectory(pos, vel, acc)


def dwell(movers: ArrayLike, duration: float, period: float = DEFAULT_PERIOD) -> MoverTrajectory:
    """Movers standing still at ``movers`` (2, 3) for ``duration`` seconds."""
    n = max(1, round(duration / period))
    pos = np.repeat(np.asarray(movers, dtype=float).reshape(1, 2, 3), n, axis=0)
    return MoverTrajectory(pos, np.zeros_like(pos), np.zeros_like(pos))


def platform_phase(
    name: str,
    start: ArrayLike,
    end: ArrayLike,
    plant: Plant,
    limits: MotionLimits,
    period: float = DEFAULT_PERIOD,
) -> Phase:
    """A coupled phase: platform point-to-point from ``start`` to ``end`` through the IK."""
    from magbot6d.motion.guard import check_trajectory

    traj: PlatformTrajectory = point_to_point(start, end, plant, limits=limits, period=period, name=name)
    movers = check_trajectory(traj, plant, limits=limits)
    return Phase(name, movers, True, np.array(traj.pose))


def mover_phase(name: str, start: ArrayLike, end: ArrayLike, limits: MotionLimits, period: float) -> Phase:
    return Phase(name, mover_move(start, end, limits, period), False)


# ---------------------------------------------------------------------------------------------- plans


@dataclass(frozen=True, slots=True)
class DockingParameters:
    """Distances and speeds of the docking manoeuvres (m, s)."""

    insert_short: float = 0.0004
    """The insertion ends this far short of the station's stop (the counter pin releases within 1 mm), so a
    station slightly closer than believed is not rammed by the position-controlled movers."""
    approach_distance: float = 0.08
    """Pre-dock pose in front of the hold pose, along -y of the station (prong tips clear by 25 mm)."""
    slide_margin: float = 0.012
    """Extra slide beyond the groove's length when the movers slide out."""
    retreat_distance: float = 0.13
    """How far the movers back out along -y after sliding out (a mover's half width past the prong tips)."""
    release_dwell: float = 0.25
    """Dwell at the hold pose while the pins let go and the MagBot settles on the prongs."""
    seat_dwell: float = 0.15
    """Dwell at the end stops during a pick-up."""
    insert_speed: float = 0.15
    """Mover speed limit while inserting into the forks or sliding along the rails, m/s."""
    insert_acceleration: float = 1.0
    """Mover acceleration limit while inserting or sliding, m/s^2."""
    travel_speed: float = 1.0
    """Mover speed limit on the approach and retreat, m/s (the movers may do 2)."""
    travel_acceleration: float = 5.0
    """Mover acceleration limit on the approach and retreat, m/s^2 (the movers may do 10)."""

    def limits(self, plant: Plant, fine: bool) -> MotionLimits:
        if fine:
            return MotionLimits.from_plant(plant, velocity=self.insert_speed, acceleration=self.insert_acceleration)
        return MotionLimits.from_plant(plant, velocity=self.travel_speed, acceleration=self.travel_acceleration)


def _station_vector(station: Station, dx: float, dy: float) -> FloatArray:
    c, s = math.cos(station.yaw), math.sin(station.yaw)
    return np.array([c * dx - s * dy, s * dx + c * dy])


def pre_dock_pose(station: Station, parameters: DockingParameters = DockingParameters()) -> FloatArray:
    """Platform pose ``approach_distance`` in front of the station's hold pose."""
    pose = np.array(station.hold_pose)
    pose[:2] += _station_vector(station, 0.0, -parameters.approach_distance)
    return pose


def dock_pose(station: Station, parameters: DockingParameters = DockingParameters()) -> FloatArray:
    """Platform pose where the insertion ends: the hold pose, ``insert_short`` before the stop."""
    pose = np.array(station.hold_pose)
    pose[:2] += _station_vector(station, 0.0, -parameters.insert_short)
    return pose


def hold_movers(plant: Plant, station: Station, parameters: DockingParameters = DockingParameters()) -> FloatArray:
    """(2, 3) mover poses of the docked pose (IK of :func:`dock_pose`)."""
    kin = Kinematics(plant.platform)
    m1, m2 = kin.inverse(tuple(float(v) for v in dock_pose(station, parameters)))
    return np.array([[m1.x, m1.y, m1.gamma], [m2.x, m2.y, m2.gamma]])


def slid_out_movers(
    plant: Plant, station: Station, geometry: DockGeometry = DOCK, parameters: DockingParameters = DockingParameters()
) -> FloatArray:
    """(2, 3) mover poses with both rails clear of their grooves, at the hold line (under the forks)."""
    movers = hold_movers(plant, station, parameters)
    out = geometry.engagement_length + parameters.slide_margin
    movers[0, :2] += _station_vector(station, -out, 0.0)
    movers[1, :2] += _station_vector(station, out, 0.0)
    return movers


def retreat_movers(
    plant: Plant, station: Station, geometry: DockGeometry = DOCK, parameters: DockingParameters = DockingParameters()
) -> FloatArray:
    """(2, 3) mover poses after backing out from under the forks: where a pick-up starts."""
    movers = slid_out_movers(plant, station, geometry, parameters)
    back = _station_vector(station, 0.0, -parameters.retreat_distance)
    movers[:, :2] += back
    return movers


def drop_off(
    start_pose: ArrayLike,
    station: Station,
    plant: Plant = LAB_PLANT,
    *,
    geometry: DockGeometry = DOCK,
    parameters: DockingParameters = DockingParameters(),
    period: float = DEFAULT_PERIOD,
) -> MoverPlan:
    """Plan a drop-off at ``station`` (the pose the planner believes) from platform pose ``start_pose``."""
    p = parameters
    fine, travel = p.limits(plant, True), p.limits(plant, False)
    pre = pre_dock_pose(station, p)
    hold = dock_pose(station, p)
    plan = MoverPlan("drop_off", period=period)
    if not np.allclose(np.asarray(start_pose, dtype=float), pre, atol=1e-9):
        plan.add(platform_phase("approach", start_pose, pre, plant, travel, period))
    plan.add(platform_phase("insert", pre, hold, plant, fine, period))
    held = hold_movers(plant, station, p)
    plan.add(Phase("release", dwell(held, p.release_dwell, period), False))
    slid = slid_out_movers(plant, station, geometry, p)
    plan.add(mover_phase("slide_out", held, slid, fine, period))
    plan.add(mover_phase("retreat", slid, retreat_movers(plant, station, geometry, p), travel, period))
    check_plan(plan, plant)
    return plan


def pick_up(
    start_movers: ArrayLike,
    station: Station,
    plant: Plant = LAB_PLANT,
    *,
    end_pose: ArrayLike | None = None,
    geometry: DockGeometry = DOCK,
    parameters: DockingParameters = DockingParameters(),
    period: float = DEFAULT_PERIOD,
) -> MoverPlan:
    """Plan a pick-up at ``station`` with the movers starting at ``start_movers`` (2, 3).

    The plan ends at ``end_pose`` (default: the pre-dock pose) with the MagBot on the movers.
    """
    p = parameters
    fine, travel = p.limits(plant, True), p.limits(plant, False)
    plan = MoverPlan("pick_up", period=period)
    start = np.asarray(start_movers, dtype=float).reshape(2, 3)
    back = retreat_movers(plant, station, geometry, p)
    if not np.allclose(start, back, atol=1e-9):
        plan.add(mover_phase("approach", start, back, travel, period))
    slid = slid_out_movers(plant, station, geometry, p)
    plan.add(mover_phase("under_forks", back, slid, travel, period))
    held = hold_movers(plant, station, p)
    plan.add(mover_phase("insert", slid, held, fine, period))
    plan.add(Phase("seat", dwell(held, p.seat_dwell, period), False))
    hold = dock_pose(station, p)
    pre = pre_dock_pose(station, p)
    plan.add(platform_phase("extract", hold, pre, plant, fine, period))
    if end_pose is not None and not np.allclose(np.asarray(end_pose, dtype=float), pre, atol=1e-9):
        plan.add(platform_phase("clear", pre, end_pose, plant, travel, period))
    check_plan(plan, plant)
    return plan


def movers_only(
    start_movers: ArrayLike, waypoints: Sequence[ArrayLike], plant: Plant = LAB_PLANT, *, limits: MotionLimits
) -> MoverPlan:
    """Movers alone through ``waypoints`` ((2, 3) each), rest to rest (a transport task without the MagBot)."""
    plan = MoverPlan("movers_only")
    current = np.asarray(start_movers, dtype=float).reshape(2, 3)
    for k, target in enumerate(waypoints):
        target = np.asarray(target, dtype=float).reshape(2, 3)
        plan.add(mover_phase(f"move{k}", current, target, limits, plan.period))
        current = target
    check_plan(plan, plant)
    return plan


# ---------------------------------------------------------------------------------------------- guard


def as_plan(plan: MoverPlan, plant: Plant = LAB_PLANT, t0: float = 0.0) -> Plan:
    """The manoeuvre as the one plan type: two movers, one MagBot coupled in the phases that carry it, the phases
    named; platform set poses (NaN where the MagBot is not carried) where the coupled phases have them."""
    block = plan_setpoints(plan, plant, t0)
    phases: list[Segment] = []
    k = 0
    for phase in plan.phases:
        phases.append(Segment(phase.name, k, k + len(phase)))
        k += len(phase)
    platform = None
    if any(p.coupled and p.platform is not None for p in plan.phases):
        rows = [
            np.asarray(p.platform, dtype=float)
            if p.coupled and p.platform is not None
            else np.full((len(p), 6), np.nan)
            for p in plan.phases
        ]
        platform = np.concatenate(rows).reshape(-1, 1, 6)
    coupled = np.asarray(block.is_coupled(), dtype=bool).reshape(-1, 1)
    return Plan(
        block.time,
        block.position,
        block.velocity,
        block.acceleration,
        np.array([[0, 1]]),
        coupled,
        platform,
        tuple(phases),
        plan.name,
    )


def check_plan(plan: MoverPlan, plant: Plant = LAB_PLANT, *, limits: MotionLimits | None = None) -> None:
    """Raise :class:`GuardViolation` for the first sample of ``plan`` that breaks a limit: the one guard
    (:func:`magbot6d.motion.guard.check_plan`) on every sample of the manoeuvre (mover limits with jerk, setpoint
    steps and so continuity between phases, every footprint on the tiles, the two movers apart, the MagBot pose
    where it is carried)."""
    from magbot6d.motion.guard import check_plan as guard

    guard(as_plan(plan, plant), plant, limits=limits)


# ---------------------------------------------------------------------------------------------- on a backend


@dataclass(frozen=True)
class PlanRecord:
    """What a :class:`MoverPlan` did on a backend, one row per executed cycle (SI: m, rad, N, Nm)."""

    name: str
    time: FloatArray
    """(N,) planned time of each executed setpoint, s."""
    mover_set: FloatArray
    """(N, 2, 6) the setpoints the backend executed."""
    mover_actual: FloatArray
    """(N, 2, 6) the actual mover poses it reported."""
    mover_wrench: FloatArray | None
    """(N, 2, 6) the controllers' forces and torques, or None where the backend does not expose them."""
    phases: tuple[tuple[str, slice], ...]
    """Each phase's rows, in plan order."""
    period: float = DEFAULT_PERIOD
    """Seconds per row (the plan's and the backend's cycle)."""

    @classmethod
    def from_record(cls, record: Record) -> PlanRecord:
        """The manoeuvre's view of the cell's :class:`~magbot6d.cell.record.Record` (phases as slices)."""
        plan = record.plan
        return cls(
            name=plan.name,
            time=np.array(plan.time),
            mover_set=np.array(plan.position),
            mover_actual=np.array(record.actual_position),
            mover_wrench=None if record.wrench is None else np.array(record.wrench),
            phases=tuple((seg.name, slice(seg.start, seg.stop)) for seg in plan.phases),
            period=plan.period or DEFAULT_PERIOD,
        )

    def __len__(self) -> int:
        return int(self.time.shape[0])

    def phase(self, name: str) -> slice:
        """Rows of the first phase called ``name``; ConfigError if the plan has none."""
        for phase_name, rows in self.phases:
            if phase_name == name:
                return rows
        raise ConfigError(f"plan {self.name!r} has no phase {name!r}; phases: {[n for n, _ in self.phases]}")

    def following_error(self) -> FloatArray:
        """(N,) the larger x-y distance of the two movers from their executed setpoints, m."""
        diff = self.mover_actual[:, :, :2] - self.mover_set[:, :, :2]
        return np.asarray(np.max(np.hypot(diff[..., 0], diff[..., 1]), axis=1))

    def phase_following_error(self) -> dict[str, float]:
        """Largest following error per phase name, m."""
        error = self.following_error()
        out: dict[str, float] = {}
        for name, rows in self.phases:
            part = error[rows]
            out[name] = max(out.get(name, 0.0), float(part.max()) if part.size else 0.0)
        return out


def plan_setpoints(plan: MoverPlan, plant: Plant = LAB_PLANT, t0: float = 0.0) -> SetpointBlock:
    """The whole plan as six-axis mover setpoints (z = flight height, alpha = beta = 0), one row per period;
    :attr:`~magbot6d.backends.base.SetpointBlock.coupled` marks the rows of the phases with the MagBot on."""
    from magbot6d.motion.trajectory import mover_setpoints

    position = np.concatenate([p.movers.position for p in plan.phases])
    velocity = np.concatenate([p.movers.velocity for p in plan.phases])
    acceleration = np.concatenate([p.movers.acceleration for p in plan.phases])
    time = t0 + plan.period * np.arange(position.shape[0])
    block = mover_setpoints(MoverTrajectory(position, velocity, acceleration), time, plant)
    coupled = np.concatenate([np.full(len(p), p.coupled, dtype=bool) for p in plan.phases])
    return replace(block, coupled=coupled)


def run_plan(
    plan: MoverPlan,
    backend: Backend,
    *,
    plant: Plant = LAB_PLANT,
    limits: MotionLimits | None = None,
    lookahead: int = 100,
    progress: Callable[[int, int], None] | None = None,
    stall_timeout: float = 5.0,
) -> PlanRecord:
    """Run ``plan`` on ``backend`` (simulation or real machine) and record every executed cycle.

    The manoeuvre goes through the one execution loop (:func:`magbot6d.motion.run.run_plan`): before anything is
    sent the one guard checks every sample and the start against the backend's state. A backend error stops the
    backend and propagates.

    Raises:
        ConfigError: the plan's period differs from the backend's cycle.
        GuardViolation: before anything moves, for the first offending sample.
        BackendError: the backend refused setpoints or stopped executing them.
    """
    from magbot6d.motion.run import run_plan as execute

    period = backend.cycle_period
    if abs(plan.period - period) > 1e-9 * period:
        raise ConfigError(
            f"plan {plan.name!r} is sampled every {plan.period * 1e3:.4g} ms but the backend runs a "
            f"{period * 1e3:.4g} ms cycle; plan it with period={period}"
        )
    record = execute(
        as_plan(plan, plant),
        backend,
        plant,
        limits=limits,
        lookahead=lookahead,
        progress=progress,
        stall_timeout=stall_timeout,
    )
    return PlanRecord.from_record(record)
