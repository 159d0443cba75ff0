"""Force-guarded docking insertion: feel the station with the movers' own controller forces and slide in.

The planned manoeuvres (:mod:`magbot6d.motion.docking`) are position-controlled: a station a millimetre off jams
or is missed. Here the contact phase is decided online, chunk by chunk, by a :class:`~magbot6d.motion.chunks.
PlanPolicy` in the one execution loop (:func:`magbot6d.motion.run.run_plan` with ``policy=``), from what a machine
measures itself: the controllers' forces and torques of the two movers (the PLC's wrench, ``BackendState.
mover_wrench``; no station sensor, no simulation truth). Every chunk the policy

1. takes the mean controller force of each mover over the chunk minus its mean over the hold that starts the
   guarded phase (so weight and static link forces drop out) as the contact force it feels (the movers are
   stiff position servos: what the station pushes on them, they push back);
2. sets a velocity for each guarded axis, an admittance: along the insertion a scheduled speed minus
   force / damping (so it presses on a stop with ``damping x search speed``, :attr:`InsertionParameters.
   press_force`), across it and in yaw force / damping and torque / damping (it gives way to the lead-ins and to
   a stop felt on one side first), and slows the insertion while the lateral force is high;
3. sends the next chunk of setpoints from a jerk-limited velocity tracker (ruckig's velocity interface), each
   piece ending in a stop and a hold, so a host that stops deciding leaves the movers at rest; the one guard
   checks every piece before it is sent.

It ends in one of three outcomes (:attr:`GuardedInsertion.outcome`): ``seated`` (pressing on the stop(s) with the
press force, lateral force and torque small, for a few chunks): the station's pose is then estimated from the
movers' actual poses and the rest of the manoeuvre is planned for it; ``out_of_reach`` (the search went
:attr:`InsertionParameters.search_beyond` past the believed stop without feeling it); ``force_limit`` (a mover's
contact force exceeded :attr:`InsertionParameters.force_limit`). The last two back out to the start of the
guarded phase; the trial's verdict is then a miss or a jam, never a success.

The force limit (:data:`CONTACT_FORCE_LIMIT`, the rails and forks are PETG) is derived where it is defined; the
insertion stops well below it (:attr:`InsertionParameters.force_limit`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.plan import Plan
from magbot6d.cell.record import Record
from magbot6d.cell.station import DOCK, DockGeometry, Station
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.kinematics import Kinematics
from magbot6d.motion.trajectory import MoverTrajectory, PlatformTrajectory

FloatArray = NDArray[np.float64]

CONTACT_FORCE_LIMIT = 40.0
"""The contact force between station and MagBot or movers that docking must not exceed, N (sustained: held for
30 ms; a few-millisecond impact, the released MagBot dropping 0.2 mm onto the prongs, loads the parts less than
its peak says). Why 40 N: the weakest part a misplaced insertion loads is a saddle cheek of PETG, 2.5 mm thick,
40 mm long and 6.5 mm high (the prong's height in the saddle), pushed at its free edge by the prong: a cantilever
with bending stress 6 F h / (L t^2) = 62 kPa per N, so 40 N gives 2.5 MPa there and 40 N spread over the 20 mm x
2.5 mm of a dovetail lip's root about 5 MPa; FDM-printed PETG holds about 25 MPa across its layers (half its
50 MPa bulk yield), and creep under a repeated load about half of that: a factor of at least 2.5 left for stress
concentrations at the roots, print defects and impacts."""


FELT_MARGIN = 0.002
"""How far from where a drop-off by feel left it a pick-up looks for the MagBot's stops and groove mouths, m: the
drop-off felt the stops within 0.05 mm along and 0.02 deg (docs/docking.md), the released MagBot then settles
into the saddles' 1 mm cheek play and creeps by micrometres per second on the prongs; twice that play."""


@dataclass(frozen=True, slots=True)
class InsertionParameters:
    """Speeds, forces and gains of the force-guarded insertion (m, s, N, rad).

    The defaults are for a host that decides every 10 ms with 10 ms of setpoints queued (the simulation, which
    executes what is queued when it is read). What limits the speeds in contact is how long the movers keep going
    into a stop or a lead-in before a decision has turned them: the decision latency (:attr:`latency`) plus the
    jerk-limited tracker's reversal (about 20 ms at these speeds), which the movers' position servos turn into force.
    The speeds and gains hold up to :attr:`rated_latency`; :meth:`for_host` gives the same insertion for a slower
    host (a PLC over a network): contact speeds slower and admittances stiffer by the latencies' ratio, so that what
    runs in before a decision acts, and the admittance loop's gain, stay what they are at the rated latency.
    """

    chunk: float = 0.01
    """Seconds between two decisions."""
    lookahead: float = 0.01
    """Setpoints kept queued ahead of the plant while the insertion decides, s (what a decision comes after)."""
    baseline: float = 0.06
    """Hold at the start of the guarded phase over which the forces at rest are taken as the zero, s."""
    travel_speed: float = 0.25
    """Insertion speed away from the lead-ins and the stop, m/s (the planned insertion's)."""
    tip_speed: float = 0.03
    """Drop-off: insertion speed where the prong tips' chamfers may meet the saddles, m/s: a saddle cheek that meets
    a chamfer must take up the lateral speed at once (45 deg: as fast as the insertion), and what the chamfer pushes
    the platform across before the tracker has the lateral speed (its jerk limit: about 20 ms) the servos resist."""
    mouth_speed: float = 0.02
    """Pick-up: rail speed where the grooves' mouths may be met, m/s (the mouth's 30 deg flare pushes harder)."""
    search_speed: float = 0.01
    """Insertion speed near the believed stop, m/s (what runs into a stop before the jerk-limited tracker has reversed,
    about 20 ms, is what the servo turns into force: 20 mm/s gave 15-20 N on a mover that turns the MagBot about the
    other fork's stop, and a force-limit stop at a corner of the targets' box)."""
    seek_speed: float = 0.0133
    """Drop-off: insertion speed in the search until this mover's spring pin has let go (its z force dropped by
    :attr:`release_drop`), m/s. The station's counter pin pushes the pin out 0.3-1 mm before the stop, and the
    MagBot then rests on the prongs (its saddle roofs are 0.2 mm above them, the dovetail has 0.8 mm of play), so
    the mover's z force drops by the MagBot's weight share (5.3 N) within a cycle: from there on the mover slows to
    :attr:`search_speed`, which is what meets the stop. The default equals :attr:`search_speed` (no two-speed
    search); :data:`~magbot6d.motion.guarded_docking.INSERTION` sets its own."""
    release_before: float = 0.0015
    """Drop-off, a two-speed search: the seek speed is reached this far before the search zone (:attr:`search_before`)
    already, m: a spring pin lets go up to 1 mm before its stop (the counter pin's travel), and the stops come no
    closer than the search zone's margin allows (0.75 mm into it), so a pin that lets go before the zone does so at
    the seek speed and the mover still slows in time."""
    release_drop: float = 3.5
    """A mover's z force this far below its rest value (the baseline hold), for :attr:`release_time`, means its
    spring pin let go, N (two thirds of the MagBot's 5.3 N weight share, which leaves within a cycle and stays off;
    the z force at rest scatters by hundredths of a newton in the simulation and by 0.3 N per cycle on the emulator,
    a chunk's mean far less; a prong edge bumping a saddle while the platform brakes gave transients of 2.9 N over
    10 ms)."""
    release_time: float = 0.01
    """How long a mover's z force must stay :attr:`release_drop` low to count as its pin let go, s."""
    search_before: float = 0.0065
    """The search (slow, pressing) begins this far before the believed stop, m: the targets' 3 mm, plus 1 deg of
    yaw over half the mover distance (2.75 mm: one fork's stop is that much closer), plus a margin."""
    search_beyond: float = 0.0065
    """No stop felt this far beyond the believed one: the station is out of reach, m."""
    mouth_margin: float = 0.004
    """Pick-up: the groove mouths may be met this much before or after where the believed station has them, m (the
    targets' 3 mm and a margin)."""
    press_force: float = 3.0
    """The force each mover holds on its stop once it felt it, N (force regulation: speed = (this - force) /
    ``press_damping``)."""
    contact_force: float = 2.5
    """A mover's force along the insertion beyond this, in the search, is its stop, N."""
    press_damping: float = 1500.0
    """Along the insertion, on a stop: N s/m."""
    press_turn_damping: float = 1500.0
    """Drop-off, both stops felt: the difference of the two forks' forces regulated with this, N s/m (the platform
    turns at (difference / this) / mover distance)."""
    press_tolerance: float = 1.5
    """Seated: each mover's force along the insertion within this of ``press_force``, N."""
    deadband: float = 0.8
    """Lateral forces and torque / lever below this are noise (no lateral give), N."""
    lateral_damping: float = 250.0
    """Across the insertion: speed = force / this, N s/m."""
    yaw_damping: float = 12.0
    """Yaw: rate = torque / this, N m s/rad."""
    slow_force: float = 8.0
    """Lateral force at which the insertion has slowed to a stop, N (it waits for the lateral give)."""
    aligned_force: float = 2.5
    """Largest lateral force (and torque / lever) of a seated insertion, N."""
    seated_time: float = 0.04
    """How long in a row the insertion presses on the stop(s), aligned, before it counts as seated, s."""
    force_limit: float = CONTACT_FORCE_LIMIT * 0.6
    """Largest contact force a mover may feel, N: beyond it the insertion stops and backs out (below the parts'
    limit: what the station loads is the movers' force plus the MagBot's inertia)."""
    max_lateral_speed: float = 0.04
    max_yaw_rate: float = math.radians(6.0)
    acceleration: float = 2.0
    """The velocity tracker's acceleration limit, m/s^2 (and rad/s^2 x 10): the controllers feel what they accelerate
    beyond their own feed-forward (about 2 kg per mover with the MagBot on, 4 N at this), which is not contact."""
    jerk: float = 120.0
    """The velocity tracker's jerk limit per axis, m/s^3 (the movers' is 200 on the x-y resultant, and the platform's
    yaw adds to each mover's)."""
    hold: float = 0.02
    """Hold at the end of every piece (what the movers do if no decision follows), s."""
    timeout: float = 4.0
    """Longest guarded phase, s: no seat by then (the lateral give never settled) stops it and backs out."""
    rated_latency: float = 0.015
    """The longest decision latency these speeds and gains are made for, s (the defaults' own: tuned on the
    simulation with 10 ms decisions and 10 ms queued)."""

    def for_felt_station(self, margin: float = FELT_MARGIN) -> InsertionParameters:
        """The same insertion for a station just felt (a pick-up after a drop-off by feel, planned for the station as
        the movers felt it): the stops and the groove mouths are then where the drop-off left the MagBot, within
        ``margin`` (m), instead of anywhere in the targets' +-3 mm / +-1 deg, so the slow search and lead-in zones
        shrink to that (and a stop not found within it is out of reach: a miss, as before)."""
        if not (margin > 0.0 and math.isfinite(margin)):
            raise ConfigError(f"margin must be positive metres, got {margin!r}")
        from dataclasses import replace

        return replace(
            self,
            search_before=min(self.search_before, margin),
            search_beyond=min(self.search_beyond, margin),
            mouth_margin=min(self.mouth_margin, margin),
        )

    @property
    def latency(self) -> float:
        """What a contact runs in before a decision acts on it, s: the queued setpoints plus half a chunk (the
        forces a decision sees are a chunk's mean)."""
        return self.lookahead + 0.5 * self.chunk

    def for_host(self, chunk: float, lookahead: float) -> InsertionParameters:
        """The same insertion for a host that decides every ``chunk`` s with ``lookahead`` s queued (class
        docstring): beyond :attr:`rated_latency`, contact speeds and the lateral and yaw admittances scaled by the
        latencies' ratio, the timeout in proportion. The press regulation on a stop keeps its damping here (a host
        that needs it slower says so: :data:`~magbot6d.motion.guarded_docking.MACHINE_INSERTION`). The rated latency
        stays the same."""
        if not (chunk > 0.0 and lookahead > 0.0 and math.isfinite(chunk + lookahead)):
            raise ConfigError(f"chunk and lookahead must be positive seconds, got {chunk!r} and {lookahead!r}")
        from dataclasses import replace

        slower = replace(self, chunk=chunk, lookahead=lookahead)
        k = min(1.0, self.rated_latency / slower.latency)
        return replace(
            slower,
            tip_speed=self.tip_speed * k,
            mouth_speed=self.mouth_speed * k,
            search_speed=self.search_speed * k,
            seek_speed=self.seek_speed * k,
            lateral_damping=self.lateral_damping / k,
            yaw_damping=self.yaw_damping / k,
            max_lateral_speed=self.max_lateral_speed * k,
            max_yaw_rate=self.max_yaw_rate * k,
            seated_time=max(self.seated_time, 4.0 * chunk),
            timeout=self.timeout / k,
        )


class VelocityTracker:
    """Jerk-limited tracking of target velocities (ruckig's velocity interface), one row per period."""

    def __init__(self, dofs: int, period: float, acceleration: FloatArray, jerk: FloatArray) -> None:
        import ruckig

        self._ruckig = ruckig
        self.dofs, self.period = dofs, period
        self._acc, self._jerk = list(map(float, acceleration)), list(map(float, jerk))

    def run(
        self, state: tuple[FloatArray, FloatArray, FloatArray], target: FloatArray, rows: int
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``rows`` rows from ``state`` (position, velocity, acceleration) towards velocity ``target``."""
        rk = self._ruckig
        otg = rk.Ruckig(self.dofs, self.period)
        inp = rk.InputParameter(self.dofs)
        out = rk.OutputParameter(self.dofs)
        inp.control_interface = rk.ControlInterface.Velocity
        inp.current_position, inp.current_velocity, inp.current_acceleration = (list(map(float, s)) for s in state)
        inp.target_velocity = list(map(float, target))
        inp.target_acceleration = [0.0] * self.dofs
        inp.max_acceleration, inp.max_jerk = self._acc, self._jerk
        p, v, a = (np.empty((rows, self.dofs)) for _ in range(3))
        for k in range(rows):
            otg.update(inp, out)
            p[k], v[k], a[k] = out.new_position, out.new_velocity, out.new_acceleration
            out.pass_to_input(inp)
        return p, v, a

    def stop(self, state: tuple[FloatArray, FloatArray, FloatArray], hold: int) -> tuple[FloatArray, ...]:
        """From ``state`` to rest (target velocity 0), then ``hold`` rows at rest."""
        rows = 0
        p, v, a = (np.asarray(s, dtype=float)[None] for s in state)
        pieces = []
        while rows < 5000 and (np.abs(v[-1]).max() > 1e-9 or np.abs(a[-1]).max() > 1e-9):
            chunk = self.run((p[-1], v[-1], a[-1]), np.zeros(self.dofs), 20)
            pieces.append(chunk)
            p, v, a = chunk
            rows += 20
        end = p[-1].copy()
        rest = (np.repeat(end[None], hold, axis=0), np.zeros((hold, self.dofs)), np.zeros((hold, self.dofs)))
        pieces.append(rest)
        return tuple(np.concatenate([piece[i] for piece in pieces]) for i in range(3))


def rot(yaw: float) -> FloatArray:
    """The 2-D rotation by ``yaw``: columns are the station frame's x and y axes in the world."""
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def chunk_lift(record: Record, rows: slice) -> FloatArray:
    """Mean controller z force (2,) of each mover over ``rows``, N (what it carries of the MagBot, and more)."""
    assert record.wrench is not None
    return np.asarray(record.wrench[rows, :2, 2].mean(axis=0), dtype=float)


def chunk_forces(record: Record, rows: slice) -> tuple[FloatArray, FloatArray]:
    """Mean controller force (2, 2: world x, y per mover) and yaw torque (2,) of each mover over ``rows``."""
    assert record.wrench is not None
    w = record.wrench[rows, :2]
    yaw = record.plan.position[rows, :2, 5]
    fx, fy = w[..., 0], w[..., 1]
    c, s = np.cos(yaw), np.sin(yaw)
    world = np.stack([c * fx - s * fy, s * fx + c * fy], axis=-1)  # the wrench is in each mover's setpoint frame
    return world.mean(axis=0), w[..., 5].mean(axis=0)


@dataclass
class Outcome:
    """How a guarded insertion ended."""

    kind: str
    """``seated``, ``out_of_reach`` or ``force_limit``."""
    detail: str
    station: Station | None = None
    """The station as felt (seated only)."""
    peak_force: float = 0.0
    """The largest contact force a mover felt, N (controller force minus its rest value)."""
    guarded_s: float = 0.0
    """How long the guarded phase ran until its outcome, s."""


class GuardedInsertion:
    """The shared part of the drop-off and pick-up policies: baseline, chunks, pieces, outcome."""

    phase_name = "insert"

    def __init__(
        self,
        believed: Station,
        plant: Plant,
        dofs: int,
        parameters: InsertionParameters,
        period: float,
        start_row: int,
        start: FloatArray,
        geometry: DockGeometry = DOCK,
    ) -> None:
        self.believed, self.plant, self.p, self.period, self.geometry = believed, plant, parameters, period, geometry
        self.start_row = start_row
        self.chunk_rows = max(1, round(parameters.chunk / period))
        self.lookahead_rows = max(1, round(parameters.lookahead / period))
        self.seated_chunks = max(1, math.ceil(parameters.seated_time / (self.chunk_rows * period) - 1e-9))
        self.baseline_rows = max(self.chunk_rows, round(parameters.baseline / period))
        acc = np.full(dofs, parameters.acceleration)
        jerk = np.full(dofs, parameters.jerk)
        self._tracker = VelocityTracker(dofs, period, acc, jerk)
        self.start = np.asarray(start, dtype=float)
        # the first piece: the baseline hold, then long enough at rest that a decision falls into it
        hold = max(1, round(parameters.hold / period)) + self.baseline_rows + 2 * self.chunk_rows
        self._piece = (np.repeat(self.start[None], hold, 0), np.zeros((hold, dofs)), np.zeros((hold, dofs)))
        self._piece_base = start_row
        self._zero: tuple[FloatArray, FloatArray] | None = None
        self._zero_lift = np.zeros(2)
        self._lift = np.zeros(2)
        self._low = np.zeros(2, dtype=int)
        self.release_chunks = max(1, math.ceil(parameters.release_time / (self.chunk_rows * period) - 1e-9))
        self.released = np.zeros(2, dtype=bool)
        """Whether each mover's z force dropped by :attr:`InsertionParameters.release_drop` below its rest value (its
        spring pin let go: the MagBot's weight share left it)."""
        self.released_at: float | None = None
        """When both movers had let go of the MagBot's weight, s into the guarded phase (None: not both yet)."""
        self._seated = 0
        self._elapsed = 0.0
        self.outcome: Outcome | None = None
        self._peak = 0.0
        self._recent_actual = np.zeros((1, 2, 3))
        self.trace: list[tuple[float, FloatArray, FloatArray, FloatArray, FloatArray | None]] = []
        """Per decision: time into the guarded phase, commanded pose, felt forces, torques, target velocity."""
        self.settle_after = 0.0
        """A dwell the manoeuvre's caller wants at the end of the plan (its settle), s: the replacement keeps it."""
        self.events: dict[str, float] = {}
        """When (s into the guarded phase, at the decision) each step of the insertion first happened: ``moving``
        (the baseline taken, the first piece sent), ``lateral_contact`` (a lateral force beyond the deadband),
        ``first_stop`` and ``both_stops`` (a mover felt its stop), ``pressing`` (both press with the press force,
        aligned: the seat verification begins), the outcome's kind, and for a drop-off where the platform was
        commanded into the tips' zone (``tips_zone``), past it (``past_tips``) and into the search (``search_zone``).
        For the time breakdown (``benchmarks/bench_docking_phases.py``); decisions do not read it."""

    @property
    def done(self) -> bool:
        """Whether the insertion has its outcome (the loop then asks no more)."""
        return self.outcome is not None

    @property
    def decisions_from(self) -> int:
        """The first plan row a decision may change (the guarded phase's start): before it the loop may queue more."""
        return self.start_row

    @property
    def history_rows(self) -> int:
        """Executed rows the loop must show this policy each time (the baseline hold and a chunk's margin)."""
        return self.baseline_rows + 3 * self.chunk_rows

    @property
    def peak_force(self) -> float:
        """The largest contact force a mover felt so far, N."""
        return self._peak

    # the pieces
    def _state_at(self, row: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        i = min(max(row - self._piece_base, 0), len(self._piece[0]) - 1)
        return self._piece[0][i], self._piece[1][i], self._piece[2][i]

    def _next_piece(self, sent: int, target: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        state = self._state_at(sent - 1)
        # moving for a chunk past what is queued: while decisions come, the plant never reaches the stop at its end
        go = self._tracker.run(state, target, self.chunk_rows + self.lookahead_rows)
        tail = self._tracker.stop((go[0][-1], go[1][-1], go[2][-1]), max(1, round(self.p.hold / self.period)))
        piece = tuple(np.concatenate([go[i], tail[i]]) for i in range(3))
        self._piece, self._piece_base = piece, sent  # type: ignore[assignment]
        return piece  # type: ignore[return-value]

    def _at_rest_piece(self, sent: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        state = self._state_at(sent - 1)
        tail = self._tracker.stop(state, max(1, round(self.p.hold / self.period)))
        self._piece, self._piece_base = tail, sent  # type: ignore[assignment]
        return tail  # type: ignore[return-value]

    # to be given by the manoeuvre
    def _lower(self, piece: tuple[FloatArray, FloatArray, FloatArray], name: str) -> Plan:
        raise NotImplementedError

    def _decide(self, force: FloatArray, torque: FloatArray, actual: FloatArray, here: FloatArray) -> FloatArray | None:
        raise NotImplementedError

    def _finish(self, sent: int) -> Plan:
        raise NotImplementedError

    def _back_out(self, sent: int) -> Plan:
        raise NotImplementedError

    # the policy
    def __call__(self, recent: Record, first: int, plan: Plan, sent: int) -> Plan | None:
        del plan
        n = first + len(recent)
        if self.outcome is not None or n < self.start_row + self.baseline_rows or recent.wrench is None:
            return None
        if self._zero is None:
            lo = self.start_row - first
            if lo < 0:
                raise ValueError("the loop's history does not reach back to the start of the guarded phase")
            self._zero = chunk_forces(recent, slice(lo, lo + self.baseline_rows))
            self._zero_lift = chunk_lift(recent, slice(lo, lo + self.baseline_rows))
        m = len(recent)
        force, torque = chunk_forces(recent, slice(m - self.chunk_rows, m))
        force, torque = force - self._zero[0], torque - self._zero[1]
        self._lift = chunk_lift(recent, slice(m - self.chunk_rows, m)) - self._zero_lift
        self._peak = max(self._peak, float(np.max(np.hypot(force[:, 0], force[:, 1]))))
        elapsed = (n - self.start_row) * self.period
        self._elapsed = elapsed
        if self._peak > self.p.force_limit:
            self.outcome = Outcome(
                "force_limit",
                f"a mover felt {self._peak:.1f} N of contact force (limit {self.p.force_limit:.1f} N): stopped and "
                "backed out",
                peak_force=self._peak,
                guarded_s=elapsed,
            )
            return self._back_out(sent)
        if elapsed > self.p.timeout:
            self.outcome = Outcome(
                "timeout",
                f"not seated after {self.p.timeout:.1f} s of guarded insertion (the contact never settled): backed out",
                peak_force=self._peak,
                guarded_s=elapsed,
            )
            return self._back_out(sent)
        actual = np.asarray(recent.actual_position[m - 1, :2][:, [0, 1, 5]], dtype=float)
        self._recent_actual = np.asarray(recent.actual_position[m - self.chunk_rows : m, :2][:, :, [0, 1, 5]])
        here = self._state_at(sent - 1)[0]
        target = self._decide(force, torque, actual, here)
        self._note("moving", elapsed)
        if self._seated > 0:
            self._note("pressing", elapsed)
        self.trace.append(
            (elapsed, here.copy(), force.copy(), torque.copy(), None if target is None else target.copy())
        )
        if self.outcome is not None:
            self.outcome.peak_force, self.outcome.guarded_s = self._peak, elapsed
            self._note(self.outcome.kind, elapsed)
            return self._finish(sent) if self.outcome.kind == "seated" else self._back_out(sent)
        if target is None:
            return None
        return self._lower(self._next_piece(sent, target), self.phase_name)

    def _note(self, event: str, elapsed: float) -> None:
        self.events.setdefault(event, elapsed)

    def _schedule(self, togo: float, lateral_force: float, released: bool | None = None) -> float:
        """The insertion speed ``togo`` before the believed stop: slow in the lead-in zones and the search, braking
        towards them in time (at a fraction of the tracker's acceleration), and slowed further by lateral force.
        ``released`` (a two-speed search): True, the mover's spring pin let go (its stop is near: the search speed,
        wherever it is); False, not yet (the seek speed, from :attr:`InsertionParameters.release_before` before the
        search zone); None, no pin to feel (the search speed in the search zone)."""
        p = self.p
        search = max(p.search_speed, p.seek_speed) if released is False else p.search_speed
        brake = 0.4 * p.acceleration
        speed = p.travel_speed
        for near, far, slow in self._lead_in_zones():
            if near <= togo <= far:
                speed = min(speed, slow)
            elif togo > far:
                speed = min(speed, slow + math.sqrt(2.0 * brake * (togo - far)))
        zone = p.search_before + (p.release_before if search > p.search_speed else 0.0)
        if togo <= zone or released is True:
            speed = min(speed, search)
        else:
            speed = min(speed, search + math.sqrt(2.0 * brake * (togo - zone)))
        return speed * float(np.clip(1.0 - lateral_force / p.slow_force, 0.0, 1.0))

    def _lead_in_zones(self) -> tuple[tuple[float, float, float], ...]:
        """(nearest, farthest distance before the believed stop, speed) of each zone where a lead-in may be met."""
        return ()

    def _along(
        self,
        togo: FloatArray,
        along: FloatArray,
        lateral: FloatArray,
        felt: NDArray[np.bool_],
        released: NDArray[np.bool_] | None = None,
    ) -> FloatArray:
        """Each mover's speed along the insertion: scheduled until it felt its stop (``felt`` is updated), then
        regulating its force on the stop to :attr:`InsertionParameters.press_force`. ``released``: per mover, whether
        its pin let go (updated here from the z forces; None: no pins to feel, a one-speed search: a pick-up)."""
        p = self.p
        felt |= (togo <= p.search_before) & (along > p.contact_force)
        if released is not None:  # a pin lets go only near its stop: a z force transient farther out is not one
            near = togo <= p.search_before + p.release_before
            self._low = np.where(near & (self._lift < -p.release_drop), self._low + 1, 0)
            released |= self._low >= self.release_chunks
            if released.any():
                self._note("pin_released", self._elapsed)
            if released.all() and self.released_at is None:
                self.released_at = self._elapsed
                self._note("both_released", self._elapsed)
        if felt.any():
            self._note("first_stop", self._elapsed)
        if felt.all():
            self._note("both_stops", self._elapsed)
        if (np.abs(lateral) > p.deadband).any():
            self._note("lateral_contact", self._elapsed)
        out = np.empty(2)
        for i in range(2):
            if felt[i]:
                out[i] = (p.press_force - along[i]) / p.press_damping
            else:
                let_go = None if released is None else bool(released[i])
                out[i] = self._schedule(float(togo[i]), abs(float(lateral[i])), let_go)
        return np.clip(out, -p.search_speed, p.travel_speed)

    def _noise(self, value: FloatArray | float) -> FloatArray:
        """``value`` with the deadband taken off (0 inside it)."""
        v = np.asarray(value, dtype=float)
        return np.sign(v) * np.maximum(np.abs(v) - self.p.deadband, 0.0)

    def _count_seated(self, pressing: bool, aligned: bool) -> bool:
        self._seated = self._seated + 1 if pressing and aligned else 0
        return self._seated >= self.seated_chunks


def station_from_pose(pose: FloatArray, z_hold: float) -> Station:
    """The station whose hold pose is the platform pose ``pose`` (x, y, yaw; the hold height as given)."""
    return Station(float(pose[0]), float(pose[1]), float(pose[5]), z_hold)


def platform_chunk(
    piece: tuple[FloatArray, FloatArray, FloatArray], station: Station, period: float
) -> PlatformTrajectory:
    """A platform trajectory from (x, y, yaw) rows at the hold height, level."""
    p, v, a = piece
    n = p.shape[0]
    pose, vel, acc = np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
    pose[:, [0, 1, 5]], vel[:, [0, 1, 5]], acc[:, [0, 1, 5]] = p, v, a
    pose[:, 2] = station.z_hold
    return PlatformTrajectory(np.asarray(period * np.arange(n), dtype=float), pose, vel, acc, "insert")


def movers_chunk(piece: tuple[FloatArray, FloatArray, FloatArray]) -> MoverTrajectory:
    """A two-mover trajectory from (x1, y1, g1, x2, y2, g2) rows."""
    p, v, a = piece
    n = p.shape[0]
    return MoverTrajectory(p.reshape(n, 2, 3), v.reshape(n, 2, 3), a.reshape(n, 2, 3))


def fk_pose(movers: FloatArray, plant: Plant) -> FloatArray:
    """Platform pose of (2, 3) mover poses (x, y, gamma)."""
    kin = Kinematics(plant.platform)
    return np.array(tuple(kin.forward(tuple(movers[0]), tuple(movers[1]))), dtype=float)


__all__ = [
    "CONTACT_FORCE_LIMIT",
    "FELT_MARGIN",
    "GuardedInsertion",
    "InsertionParameters",
    "Outcome",
    "VelocityTracker",
    "chunk_forces",
    "fk_pose",
    "movers_chunk",
    "platform_chunk",
    "rot",
    "station_from_pose",
]
