"""Drop-off and pick-up by feel: the planned manoeuvres with a force-guarded insertion (:mod:`.insertion`).

:func:`guarded_drop_off` and :func:`guarded_pick_up` return the manoeuvre's plan up to the contact phase (which
begins as a hold) and the :class:`~magbot6d.motion.chunks.PlanPolicy` that, run in the one loop
(:func:`magbot6d.motion.run.run_plan` with ``policy=``), feels the station, slides in and replaces the rest of the
plan with the remaining phases planned for the station as felt (or backs out: :class:`~.insertion.Outcome`).

Drop-off: the platform goes straight towards the believed stop; across the insertion it gives way to the prong
tips' chamfers (lateral admittance), near the stop it searches slowly; a fork that meets its stop first becomes
the pivot (the platform turns about it until the other fork meets its stop too). Pick-up: each mover slides its
rail inward on its own, giving way across the rail and in yaw to the groove's lead-in and walls, until it feels
its end stop.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from magbot6d.cell.plan import Plan
from magbot6d.cell.station import DOCK, DockGeometry, Station
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.docking import (
    DockingParameters,
    MoverPlan,
    Phase,
    as_plan,
    dock_pose,
    dwell,
    mover_phase,
    platform_phase,
    pre_dock_pose,
    retreat_movers,
    slid_out_movers,
)
from magbot6d.motion.insertion import (
    GuardedInsertion,
    InsertionParameters,
    Outcome,
    fk_pose,
    movers_chunk,
    platform_chunk,
    rot,
    station_from_pose,
)
from magbot6d.motion.trajectory import DEFAULT_PERIOD

LEAD_IN_START = 0.060
"""Drop-off: distance before the believed stop from which the prong tips may meet the saddles' cheeks, m (the
saddle's front meets the prong tip 55 mm before the hold pose; 3 mm misplacement and a margin)."""
LEAD_IN_END = 0.043
"""Drop-off: past this (before the stop) every cheek rides on its prong's side, m."""
DROP_SEARCH_FROM = LEAD_IN_START + 0.003
"""Drop-off: the approach runs at travel speed to this far before the believed stop, where the guarded phase
starts, m (3 mm before the tips' zone, which already begins before any contact the targets' misplacements allow:
the first lateral contact measured at a corner of the box came 6-10 mm into it; 10 mm before the zone cost 0.06 s
of slow travel)."""
DOCKING = DockingParameters()
"""The manoeuvres' default distances and speeds."""
INSERTION = InsertionParameters(
    chunk=0.005, lookahead=0.005, tip_speed=0.045, seek_speed=0.02, press_damping=750.0, press_turn_damping=750.0
)
"""The guarded insertion's speeds, forces and gains for a simulation, which executes what is queued when it is read:
decisions every 5 ms with 5 ms queued (7.5 ms latency, half the 15 ms the defaults are rated for: what runs into a
contact before a decision acts is halved, and the seat is verified over 8 decisions instead of 4 in the same 40 ms),
and with that 45 mm/s over the prong tips (30 mm/s at 15 ms). A faster search (20-25 mm/s) with this latency was
measured and broke the force limit where the second fork meets its stop (docs/docking.md)."""
MACHINE_INSERTION = replace(
    InsertionParameters().for_host(chunk=0.01, lookahead=0.03), press_damping=3500.0, press_turn_damping=8000.0
)
"""The same for a machine over ADS (the PLC emulator too): a decision every 10 ms with 30 ms of setpoints queued
(the host's decision, the write and the PLC's cycle must all fit in that), so slower in contact; and the press on
the stops regulated more slowly. With the rated 1500 N s/m the two forks' forces went round a limit cycle on the
stops (0 to 7 N, about 3 Hz, first in turn about the platform's yaw, then, with the turn slowed alone, together)
until the timeout: 35 ms queued-plus-chunk latency and the tracker's lag are too slow for that loop. 3500 N s/m
(the rated one over the latencies' ratio) for the mean force and 8000 N s/m for the difference seat it (measured on
the emulator's simulated plant in simulated time, one setpoint per poll: docs/docking.md)."""
RELEASE_DWELL_MIN = 0.02
"""Drop-off by feel: the shortest release dwell, s, where the movers measured both pins let go long enough before
(:meth:`GuardedDropOff._release_dwell`)."""
PROBE_AT = 0.012
"""Station calibration: the probe across happens this far before the believed stop, m (the saddles well over the
prongs for 3 mm of misplacement, the counter pins not yet near)."""


def _mover_plan(name: str, phases: list[Phase], period: float, settle: float = 0.0) -> MoverPlan:
    """A manoeuvre piece; with ``settle`` > 0 ending in the caller's settle dwell (``settle_after``)."""
    if settle > 0.0:
        last = phases[-1]
        end = np.array(last.movers.position[-1])
        phases = [*phases, Phase("settle_after", dwell(end, settle, period), last.coupled)]
    return MoverPlan(name, phases, period)


class GuardedDropOff(GuardedInsertion):
    """The drop-off's contact phase (module docstring); dofs: the platform's world x, y, yaw."""

    def __init__(
        self,
        believed: Station,
        plant: Plant,
        parameters: InsertionParameters,
        docking: DockingParameters,
        period: float,
        start_row: int,
        start_pose: ArrayLike,
        geometry: DockGeometry = DOCK,
    ) -> None:
        pose = np.asarray(start_pose, dtype=float)
        super().__init__(believed, plant, 3, parameters, period, start_row, pose[[0, 1, 5]], geometry)
        self.docking = docking
        self.lever = 0.5 * plant.platform.mover_distance(believed.z_hold)
        self._felt = np.zeros(2, dtype=bool)
        self.probe = False
        """Probe across too (station calibration): before the stops, feel both prongs' sides with the saddles'
        cheeks and take the middle as the station's x (the drop-off alone knows x only within the cheeks' play)."""
        self._probe_stage = "plus"
        self._probe_hits: list[float] = []
        self.probed_centre: float | None = None
        """The probed middle across the station (station frame, m from the believed hold point), or None."""

    def _lead_in_zones(self) -> tuple[tuple[float, float, float], ...]:
        return ((LEAD_IN_END, LEAD_IN_START, self.p.tip_speed),)

    def _lower(self, piece: tuple[np.ndarray, np.ndarray, np.ndarray], name: str) -> Plan:
        from magbot6d.motion.guard import trajectory_plan

        traj = platform_chunk(piece, self.believed, self.period)
        _, _, movers = trajectory_plan(traj, self.plant)
        phase = Phase(name, movers, True, np.array(traj.pose))
        return as_plan(_mover_plan("drop_off", [phase], self.period), self.plant)

    def _decide(self, force: np.ndarray, torque: np.ndarray, actual: np.ndarray, here: np.ndarray) -> np.ndarray | None:
        del torque
        p = self.p
        r = rot(self.believed.yaw)
        local = force @ r  # (2, 2): each mover's (across, along) controller force in the believed station frame
        togo = float((r.T @ (np.array([self.believed.x, self.believed.y]) - here[:2]))[1])
        if togo < -p.search_beyond:
            self.outcome = Outcome(
                "out_of_reach",
                f"no stop felt {p.search_beyond * 1e3:.1f} mm beyond the believed one: the station is out of reach",
            )
            return None
        zones = (("tips_zone", LEAD_IN_START), ("past_tips", LEAD_IN_END), ("search_zone", p.search_before))
        for event, before in zones:
            if togo <= before:
                self._note(event, self._elapsed)
        lateral = float(local[:, 0].sum())
        along = local[:, 1]
        if self.probe and self._probe_stage != "done" and togo <= PROBE_AT:
            return self._probe_step(lateral, actual, r)
        speeds = self._along(np.array([togo, togo]), along, np.array([lateral, lateral]), self._felt, self.released)
        pressing = bool(self._felt.all()) and bool((np.abs(along - p.press_force) < p.press_tolerance).all())
        if self._count_seated(pressing, abs(lateral) < p.aligned_force):
            self.outcome = Outcome("seated", "both forks' stops felt")
            return None
        v_lat = float(np.clip(-self._noise(lateral) / p.lateral_damping, -p.max_lateral_speed, p.max_lateral_speed))
        v_along = 0.5 * float(speeds[0] + speeds[1])
        turn = 0.5 * float(speeds[1] - speeds[0])
        if self._felt.all():  # on both stops: the forks' force difference by its own (slower) regulation
            turn *= p.press_damping / p.press_turn_damping
        omega = turn / self.lever  # mover 2 sits at +x of the station frame
        v = r @ np.array([v_lat, v_along])
        return np.array([v[0], v[1], omega])

    def _probe_step(self, lateral: float, actual: np.ndarray, r: np.ndarray) -> np.ndarray:
        """One chunk of the probe across: to one side until a cheek presses its prong, to the other, to the middle."""
        p = self.p
        offset = float((r.T @ (fk_pose(actual, self.plant)[:2] - np.array([self.believed.x, self.believed.y])))[0])
        v_lat = 0.0
        if self._probe_stage in ("plus", "minus"):
            sign = 1.0 if self._probe_stage == "plus" else -1.0
            if sign * lateral > p.contact_force:
                self._probe_hits.append(offset)
                self._probe_stage = "minus" if self._probe_stage == "plus" else "centre"
                if self._probe_stage == "centre":
                    self.probed_centre = 0.5 * (self._probe_hits[0] + self._probe_hits[1])
            else:
                v_lat = sign * p.search_speed
        if self._probe_stage == "centre":
            assert self.probed_centre is not None
            error = self.probed_centre - offset
            if abs(error) < 2e-5:
                self._probe_stage = "done"
            else:
                v_lat = float(np.clip(error / 0.05, -p.search_speed, p.search_speed))
        v = r @ np.array([v_lat, 0.0])
        return np.array([v[0], v[1], 0.0])

    def _finish(self, sent: int) -> Plan:
        """Release, slide out and retreat, planned for the station as felt (the actual movers' FK)."""
        movers = self._recent_actual.mean(axis=0)
        d, g = self.docking, self.geometry
        pose = fk_pose(movers, self.plant)
        # pressing on the stops takes up the dovetail's play across the rails: the MagBot sits that much behind
        pose[:2] -= g.side_clearance * rot(float(pose[5]))[:, 1]
        if self.probed_centre is not None:  # across: the probed middle of the prongs, not where the cheeks sit
            r = rot(self.believed.yaw)
            local = r.T @ (pose[:2] - np.array([self.believed.x, self.believed.y]))
            local[0] = self.probed_centre
            pose[:2] = np.array([self.believed.x, self.believed.y]) + r @ local
        felt = station_from_pose(pose, self.believed.z_hold)
        assert self.outcome is not None
        self.outcome.station = felt
        stop = self._at_rest_piece(sent)
        lead = self._lower(stop, "insert")
        assert lead.platform is not None
        pressed = np.asarray(lead.platform[-1, 0], dtype=float)
        fine = d.limits(self.plant, True)
        # off the stops to where the planned insertion ends (insert_short before them): no press while sliding out
        back = platform_phase("insert", pressed, dock_pose(felt, d), self.plant, fine, self.period)
        held = np.array(back.movers.position[-1])
        release = Phase("release", dwell(held, self._release_dwell(len(back.movers.position)), self.period), False)
        out = g.engagement_length + d.slide_margin
        axis = rot(felt.yaw)[:, 0]
        slid = held.copy()
        slid[0, :2] -= out * axis
        slid[1, :2] += out * axis
        away = slid.copy()
        away[:, :2] -= d.retreat_distance * rot(felt.yaw)[:, 1]
        travel = d.limits(self.plant, False)
        rest = _mover_plan(
            "drop_off",
            [
                back,
                release,
                mover_phase("slide_out", held, slid, fine, self.period),
                mover_phase("retreat", slid, away, travel, self.period),
            ],
            self.period,
            self.settle_after,
        )
        return _join(lead, as_plan(rest, self.plant))

    def _release_dwell(self, back_rows: int) -> float:
        """The release dwell left, s: the planned manoeuvre waits :attr:`DockingParameters.release_dwell` at the hold
        pose for the pins to let go and the MagBot to settle on the prongs; here both movers measured the MagBot's
        weight leave them (:attr:`released_at`) while they searched and pressed, so only what is left of that wait
        (after the back-off off the stops, ``back_rows``) remains, at least :data:`RELEASE_DWELL_MIN`. Without that
        measurement (a backend whose z forces do not show it), the whole dwell."""
        full = self.docking.release_dwell
        if self.released_at is None:
            return full
        waited = self._elapsed - self.released_at + (back_rows + len(self._piece[0])) * self.period
        return max(RELEASE_DWELL_MIN, full - waited)

    def _back_out(self, sent: int) -> Plan:
        stop = self._at_rest_piece(sent)
        lead = self._lower(stop, "insert")
        here = np.asarray(lead.platform[-1, 0], dtype=float) if lead.platform is not None else None
        assert here is not None
        out = pre_dock_pose(self.believed, self.docking)
        back = platform_phase("back_out", here, out, self.plant, self.docking.limits(self.plant, True), self.period)
        return _join(lead, as_plan(_mover_plan("drop_off", [back], self.period, self.settle_after), self.plant))


class GuardedPickUp(GuardedInsertion):
    """The pick-up's contact phase (module docstring); dofs: each mover's world x, y, gamma."""

    def __init__(
        self,
        believed: Station,
        plant: Plant,
        parameters: InsertionParameters,
        docking: DockingParameters,
        period: float,
        start_row: int,
        start_movers: ArrayLike,
        end_pose: ArrayLike | None,
        geometry: DockGeometry = DOCK,
    ) -> None:
        start = np.asarray(start_movers, dtype=float).reshape(2, 3)
        super().__init__(believed, plant, 6, parameters, period, start_row, start.ravel(), geometry)
        self.docking, self.end_pose = docking, end_pose
        self.seat = start.copy()  # where each rail is believed seated (computed below)
        from magbot6d.motion.docking import hold_movers

        self.seat = hold_movers(plant, believed, docking)
        self._stopped = np.zeros(2, dtype=bool)

    def _lead_in_zones(self) -> tuple[tuple[float, float, float], ...]:
        mouth = self.geometry.engagement_length + 0.001  # where the rail's end meets the groove's mouth
        return ((mouth - self.p.mouth_margin, mouth + self.p.mouth_margin, self.p.mouth_speed),)

    def _lower(self, piece: tuple[np.ndarray, np.ndarray, np.ndarray], name: str) -> Plan:
        phase = Phase(name, movers_chunk(piece), False)
        return as_plan(_mover_plan("pick_up", [phase], self.period), self.plant)

    def _decide(self, force: np.ndarray, torque: np.ndarray, actual: np.ndarray, here: np.ndarray) -> np.ndarray | None:
        del actual
        p = self.p
        r = rot(self.believed.yaw)
        local = force @ r  # (2, 2): (along station x, along station y) per mover
        here = here.reshape(2, 3)
        inward = np.array([1.0, -1.0])  # mover 1 slides +x, mover 2 -x (station frame)
        togo = np.array([inward[i] * float((r.T @ (self.seat[i, :2] - here[i, :2]))[0]) for i in range(2)])
        along = inward * local[:, 0]  # the controller pushes inward against a stop
        lateral = local[:, 1]
        if (togo < -p.search_beyond).any():
            self.outcome = Outcome(
                "out_of_reach",
                f"no end stop felt {p.search_beyond * 1e3:.1f} mm beyond the believed one: the station (the docked "
                "MagBot) is out of reach",
            )
            return None
        speeds = self._along(togo, along, lateral, self._stopped)
        pressing = bool(self._stopped.all()) and bool((np.abs(along - p.press_force) < p.press_tolerance).all())
        if self._count_seated(pressing, bool((np.abs(lateral) < p.aligned_force).all())):
            self.outcome = Outcome("seated", "both rails' end stops felt")
            return None
        target = np.zeros(6)
        give = self._noise(lateral)
        twist = self._noise(torque / 0.05) * 0.05  # deadband on the torque as a force at 50 mm
        for i in range(2):
            v_lat = float(np.clip(-give[i] / p.lateral_damping, -p.max_lateral_speed, p.max_lateral_speed))
            v = r @ np.array([inward[i] * speeds[i], v_lat])
            omega = float(np.clip(-twist[i] / p.yaw_damping, -p.max_yaw_rate, p.max_yaw_rate))
            target[3 * i : 3 * i + 3] = (v[0], v[1], omega)
        return target

    def _finish(self, sent: int) -> Plan:
        """Seat, extract the platform out of the forks of the station as felt, clear to the end pose."""
        movers = self._recent_actual.mean(axis=0)
        d, g = self.docking, self.geometry
        r = rot(self.believed.yaw)
        seated = movers.copy()  # pressing on the end stops: the seat is the stop clearance outward
        seated[0, :2] -= g.stop_clearance * r[:, 0]
        seated[1, :2] += g.stop_clearance * r[:, 0]
        assert self.outcome is not None
        self.outcome.station = station_from_pose(fk_pose(seated, self.plant), self.believed.z_hold)
        felt = self.outcome.station
        stop = self._at_rest_piece(sent)
        lead = self._lower(stop, "insert")
        pressed = np.asarray(lead.position[-1, :2][:, [0, 1, 5]], dtype=float)
        fine, travel = d.limits(self.plant, True), d.limits(self.plant, False)
        back = mover_phase("insert", pressed, seated, fine, self.period)
        held = seated
        here = fk_pose(held, self.plant)
        pre = here.copy()
        pre[:2] -= d.approach_distance * rot(felt.yaw)[:, 1]
        phases = [
            back,
            Phase("seat", dwell(held, d.seat_dwell, self.period), False),
            platform_phase("extract", here, pre, self.plant, fine, self.period),
        ]
        if self.end_pose is not None:
            phases.append(platform_phase("clear", pre, self.end_pose, self.plant, travel, self.period))
        return _join(lead, as_plan(_mover_plan("pick_up", phases, self.period, self.settle_after), self.plant))

    def _back_out(self, sent: int) -> Plan:
        stop = self._at_rest_piece(sent)
        lead = self._lower(stop, "insert")
        held = np.asarray(lead.position[-1, :2][:, [0, 1, 5]], dtype=float)
        back = slid_out_movers(self.plant, self.believed, self.geometry, self.docking)
        away = retreat_movers(self.plant, self.believed, self.geometry, self.docking)
        fine, travel = self.docking.limits(self.plant, True), self.docking.limits(self.plant, False)
        rest = _mover_plan(
            "pick_up",
            [
                mover_phase("back_out", held, back, fine, self.period),
                mover_phase("retreat", back, away, travel, self.period),
            ],
            self.period,
            self.settle_after,
        )
        return _join(lead, as_plan(rest, self.plant))


def _join(first: Plan, second: Plan) -> Plan:
    """``second`` after ``first`` (both lowered manoeuvre pieces of one MagBot)."""
    from magbot6d.motion.chunks import splice

    return splice(first, len(first), second)


def guarded_drop_off(
    start_pose: ArrayLike,
    believed: Station,
    plant: Plant = LAB_PLANT,
    *,
    geometry: DockGeometry = DOCK,
    parameters: DockingParameters = DOCKING,
    insertion: InsertionParameters = INSERTION,
    period: float = DEFAULT_PERIOD,
    settle_rows: int = 0,
    probe: bool = False,
) -> tuple[MoverPlan, GuardedDropOff]:
    """The drop-off up to its guarded insertion (approach, the fast part of the insert, a hold) and its policy.

    ``settle_rows``: rows the caller puts before the plan (a settle dwell), so the policy knows where its phase
    starts in the plan that runs. ``probe``: feel across as well (:attr:`GuardedDropOff.probe`).
    """
    p = parameters
    fine, travel = p.limits(plant, True), p.limits(plant, False)
    pre = pre_dock_pose(believed, p)
    search = np.array(believed.hold_pose)
    search[:2] += rot(believed.yaw) @ np.array([0.0, -DROP_SEARCH_FROM])
    plan = MoverPlan("drop_off", period=period)
    del fine, pre  # straight to the guarded phase's start: no stop at the pre-dock pose, no slow insertion to it
    plan.add(platform_phase("approach", start_pose, search, plant, travel, period))
    policy = GuardedDropOff(believed, plant, insertion, p, period, settle_rows + len(plan), search, geometry)
    policy.probe = probe
    hold = policy._piece
    traj = platform_chunk(hold, believed, period)
    from magbot6d.motion.guard import trajectory_plan

    _, _, movers = trajectory_plan(traj, plant)
    plan.add(Phase("insert", movers, True, np.array(traj.pose)))
    return plan, policy


def guarded_pick_up(
    start_movers: ArrayLike,
    believed: Station,
    plant: Plant = LAB_PLANT,
    *,
    end_pose: ArrayLike | None = None,
    geometry: DockGeometry = DOCK,
    parameters: DockingParameters = DOCKING,
    insertion: InsertionParameters = INSERTION,
    period: float = DEFAULT_PERIOD,
    settle_rows: int = 0,
) -> tuple[MoverPlan, GuardedPickUp]:
    """The pick-up up to its guarded insertion (approach, under the forks, a hold) and its policy."""
    p = parameters
    travel = p.limits(plant, False)
    plan = MoverPlan("pick_up", period=period)
    start = np.asarray(start_movers, dtype=float).reshape(2, 3)
    back = retreat_movers(plant, believed, geometry, p)
    if not np.allclose(start, back, atol=1e-9):
        plan.add(mover_phase("approach", start, back, travel, period))
    slid = slid_out_movers(plant, believed, geometry, p)
    plan.add(mover_phase("under_forks", back, slid, travel, period))
    policy = GuardedPickUp(believed, plant, insertion, p, period, settle_rows + len(plan), slid, end_pose, geometry)
    plan.add(Phase("insert", movers_chunk(policy._piece), False))
    return plan, policy


__all__ = [
    "INSERTION",
    "MACHINE_INSERTION",
    "GuardedDropOff",
    "GuardedPickUp",
    "guarded_drop_off",
    "guarded_pick_up",
]
