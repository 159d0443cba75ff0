"""The one guard: every sample of a plan is checked before anything moves, on every backend.

:func:`check_plan` checks a :class:`~magbot6d.cell.plan.Plan` of K movers against a :class:`~magbot6d.cell.Cell`
and raises :class:`~magbot6d.errors.GuardViolation` for the **earliest** offending row, naming its time, the
movers, the limit, the value and the bound (SI, with a message in mm/deg); else it returns a :class:`PlanCheck`
summary (with the smallest clearance between two bodies and where). Checked, on every row:

A short chunk of one MagBot, or of several each on its own pair of movers, is first tried by a quick *sufficient* test
(:mod:`magbot6d.motion.guard_quick`: the same checks or stricter ones, in few numpy calls); where it is not sure, the
checks below decide.

1. **every mover**: its footprint on the tiles (bounds and holes), the +-10 deg yaw rule away from full-rotation
   spots, its flight height and tilt within the mover's range; its x-y speed, acceleration and yaw rate and
   acceleration within the limits (round-off slack only, :data:`LIMIT_SLACK`); steps between consecutive rows
   of position, velocity and acceleration within one period at the velocity, acceleration and **jerk** limits
   (:data:`STEP_SLACK`: a sampled smooth signal changes by about one period times its rate);
2. **every pair** (:mod:`magbot6d.motion.clearance`): movers of one MagBot never overlap, all others keep
   ``Plant.mover_clearance``; a riding MagBot's footprint (the hull of its movers) stays clear of every other
   mover and riding MagBot;
3. **every coupled MagBot row**: the pair is a valid MagBot pose (mover distance and platform limits of the
   mechanism, movers flat at the platform's flight height) and, where the plan carries platform poses, the
   movers are where the platform's inverse kinematics puts them;
4. optionally the **start**: the first row matches where the plant is commanded now (within one period's travel)
   and where its movers actually are (:data:`ACTUAL_START_TOLERANCE`, :data:`ACTUAL_START_YAW_TOLERANCE`).

The simulation, the ADS backend and every command call this one function (the ADS backend on each chunk it
queues, joined to the previous chunk); :func:`check_trajectory` and :func:`check_start` are its forms for a
platform trajectory and for mover poses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.cell.backend import BackendState
from magbot6d.cell.model import Cell
from magbot6d.cell.plan import Plan
from magbot6d.errors import GuardViolation, OutOfWorkspace
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import Kinematics
from magbot6d.motion.clearance import check_clearance
from magbot6d.motion.coupling import COUPLING_TOLERANCE, Finding, check_coupled, fail
from magbot6d.motion.guard_quick import passes_quickly, passes_quickly_cell, steps_pass
from magbot6d.motion.timing import MotionLimits
from magbot6d.motion.trajectory import MoverTrajectory, PlatformTrajectory
from magbot6d.rotations import wrap_angle
from magbot6d.workspace import check_mover_on_tiles, movers_on_tiles_mask

FloatArray = NDArray[np.float64]

LIMIT_SLACK = 1e-6
"""Relative slack on the mover velocity and acceleration limits (round-off only)."""
STEP_SLACK = 0.05
"""Relative slack on setpoint steps (a sampled smooth signal changes by up to one period times its rate)."""
ACTUAL_START_TOLERANCE = 0.001
"""Largest distance between a mover's actual position and the first setpoint at the start, m."""
ACTUAL_START_YAW_TOLERANCE = math.radians(0.5)
"""Largest difference between a mover's actual yaw and the first yaw setpoint at the start, rad."""

_ABS_SLACK = 1e-9
_SHORT = 4096
"""Plans up to this many rows take the one-array path of the step checks (a copy of the three signals is cheap
there; a long plan is checked signal by signal, without it)."""
_MM, _DEG = 1e3, 180.0 / math.pi
_XYG = [0, 1, 5]


@dataclass(frozen=True)
class PlanCheck:
    """What :func:`check_plan` found in a plan that passed (SI; times in s)."""

    rows: int
    movers: int
    magbots: int
    duration: float
    period: float
    min_clearance: float | None
    """Smallest gap between two different bodies (movers, riding MagBots' footprints), m; None with one body."""
    min_clearance_time: float | None
    min_clearance_between: tuple[str, str] | None
    derived: tuple[str, ...]
    """Rates the plan file did not carry and that were derived by differences for the check."""

    def to_json(self) -> dict[str, object]:
        """The summary for ``magbot6d check --json`` (SI, times in s)."""
        return {
            "ok": True,
            "rows": self.rows,
            "movers": self.movers,
            "magbots": self.magbots,
            "duration_s": self.duration,
            "period_s": self.period,
            "min_clearance_m": self.min_clearance,
            "min_clearance_time": self.min_clearance_time,
            "min_clearance_between": list(self.min_clearance_between) if self.min_clearance_between else None,
            "derived": list(self.derived),
        }


def _first_row(bad: NDArray[np.bool_]) -> tuple[int, int] | None:
    """(row, column) of the first True of an (N, K) mask, row-major, or None."""
    if not bad.any():  # the common case, in one reduction
        return None
    rows = bad.any(axis=1)
    i = int(np.argmax(rows))
    return i, int(np.argmax(bad[i]))


# ---------------------------------------------------------------------------------------------- per mover
def _check_movers(plan: Plan, plant: Plant) -> Finding | None:
    n, k = len(plan), plan.mover_count
    pos = plan.position
    xyg = pos[:, :, _XYG].reshape(n * k, 3)
    ok = movers_on_tiles_mask(xyg, plant).reshape(n, k)
    found: list[Finding] = []
    first = _first_row(~ok)
    if first is not None:
        i, j = first
        try:
            check_mover_on_tiles(f"mover{j + 1}", xyg[i * k + j], plant)
        except OutOfWorkspace as exc:
            found.append(Finding(i, exc, (j,)))
    spec = plant.mover
    z = pos[:, :, 2]
    first = _first_row((z < spec.flight_height_min - _ABS_SLACK) | (z > spec.flight_height_max + _ABS_SLACK))
    if first is not None:
        i, j = first
        bound = spec.flight_height_min if z[i, j] < spec.flight_height_min else spec.flight_height_max
        found.append(
            fail(
                i,
                f"mover{j + 1} flight height",
                f"mover{j + 1} z = {z[i, j] * _MM:.3f} mm is outside the flight range "
                f"{spec.flight_height_min * _MM:.1f}-{spec.flight_height_max * _MM:.1f} mm",
                float(z[i, j]),
                bound,
                "fly the movers within the mover's flight range",
                (j,),
            )
        )
    tilt = np.abs(pos[:, :, 3:5]).max(axis=2)
    first = _first_row(tilt > spec.tilt_max + _ABS_SLACK)
    if first is not None:
        i, j = first
        found.append(
            fail(
                i,
                f"mover{j + 1} tilt",
                f"mover{j + 1} tilt {tilt[i, j] * _DEG:.2f} deg exceeds {spec.tilt_max * _DEG:.1f} deg",
                float(tilt[i, j]),
                spec.tilt_max,
                "keep the movers' alpha and beta small",
                (j,),
            )
        )
    return min(found, key=lambda f: f.row) if found else None


def _check_rates(plan: Plan, limits: MotionLimits) -> Finding | None:
    vel, acc = plan.velocity, plan.acceleration
    checks = (
        ("velocity", np.hypot(vel[:, :, 0], vel[:, :, 1]), limits.velocity, _MM, "mm/s"),
        ("acceleration", np.hypot(acc[:, :, 0], acc[:, :, 1]), limits.acceleration, _MM, "mm/s^2"),
        ("yaw velocity", np.abs(vel[:, :, 5]), limits.yaw_velocity, _DEG, "deg/s"),
        ("yaw acceleration", np.abs(acc[:, :, 5]), limits.yaw_acceleration, _DEG, "deg/s^2"),
    )
    best: Finding | None = None
    for name, values, bound, scale, unit in checks:
        first = _first_row(values > bound * (1.0 + LIMIT_SLACK) + _ABS_SLACK)
        if first is not None and (best is None or first[0] < best.row):
            i, j = first
            value = float(values[i, j])
            best = fail(
                i,
                f"mover{j + 1} {name}",
                f"mover{j + 1} {name} {value * scale:.1f} {unit} exceeds the limit {bound * scale:.1f} {unit}",
                value,
                bound,
                "slow the motion down (lower its rate) or time it with magbot6d.motion.timing",
                (j,),
            )
    return best


def _check_steps(
    plan: Plan, limits: MotionLimits, previous: tuple[FloatArray, FloatArray, FloatArray] | None, period: float
) -> Finding | None:
    pos, vel, acc = plan.position, plan.velocity, plan.acceleration
    offset = 0
    if previous is not None:
        pos, vel, acc = (
            np.concatenate([np.asarray(p, dtype=float)[None], a])
            for p, a in zip(previous, (pos, vel, acc), strict=True)
        )
        offset = -1
    if pos.shape[0] < 2 or period <= 0.0:
        return None
    if pos.shape[0] <= _SHORT and steps_pass(pos, vel, acc, limits, period, STEP_SLACK, _ABS_SLACK):
        return None  # the common case of a short plan in a third of the numpy calls; the loop below names offences
    best: Finding | None = None
    for label, signal, xy_rate, yaw_rate, units in (
        ("position", pos, limits.velocity, limits.yaw_velocity, ("mm", "deg")),
        ("velocity", vel, limits.acceleration, limits.yaw_acceleration, ("mm/s", "deg/s")),
        ("acceleration", acc, limits.jerk, limits.yaw_jerk, ("mm/s^2", "deg/s^2")),
    ):
        delta = np.diff(signal, axis=0)
        checks = [
            (f"{label} step", np.hypot(delta[:, :, 0], delta[:, :, 1]), xy_rate * period, _MM, units[0]),
            (f"yaw {label} step", np.abs(delta[:, :, 5]), yaw_rate * period, _DEG, units[1]),
        ]
        if label == "position":
            checks.append(("z step", np.abs(delta[:, :, 2]), xy_rate * period, _MM, units[0]))
            checks.append(("tilt step", np.abs(delta[:, :, 3:5]).max(axis=2), yaw_rate * period, _DEG, units[1]))
        for name, values, bound, scale, unit in checks:
            first = _first_row(values > bound * (1.0 + STEP_SLACK) + _ABS_SLACK)
            if first is not None and (best is None or first[0] + 1 + offset < best.row):
                i, j = first
                value = float(values[i, j])
                best = fail(
                    i + 1 + offset,
                    f"mover{j + 1} {name}",
                    f"mover{j + 1} setpoint {name} {value * scale:.3f} {unit} in one period exceeds "
                    f"{bound * scale:.3f} {unit}",
                    value,
                    bound,
                    "the plan jumps here; join pieces at rest at equal poses or re-time it",
                    (j,),
                )
    return best


# ---------------------------------------------------------------------------------------------- start
def _start_poses(start: BackendState | ArrayLike, k: int) -> tuple[FloatArray, FloatArray | None]:
    """(K, 3) commanded x, y, gamma and (K, 3) actual ones (None when only one pose set is given)."""
    if isinstance(start, BackendState):
        actual = np.asarray(start.mover_pose, dtype=float)
        commanded = np.asarray(start.mover_setpoint, dtype=float) if start.mover_setpoint is not None else actual
        return _xyg(commanded, k), _xyg(actual, k)
    return _xyg(np.asarray(start, dtype=float), k), None


def _xyg(arr: FloatArray, k: int) -> FloatArray:
    if arr.shape == (k, 6):
        return arr[:, _XYG]
    if arr.shape == (k, 3):
        return arr
    raise OutOfWorkspace(
        "start state", f"the start state must be mover poses of shape ({k}, 3) or ({k}, 6), got {arr.shape}"
    )


def _check_start(
    plan: Plan,
    start: BackendState | ArrayLike | None,
    limits: MotionLimits,
    tolerance: float | None,
    period: float,
    *,
    yaw_tolerance: float | None = None,
    actual: ArrayLike | None = None,
) -> Finding | None:
    """The first row against the plant's commanded poses (``start``: a state or poses) and actual poses (the
    state's, or ``actual`` where only those are known, as on a machine whose ring is empty)."""
    k = plan.mover_count
    first = plan.position[0][:, _XYG]
    xy_tol = limits.velocity * period if tolerance is None else tolerance
    if yaw_tolerance is not None:
        yaw_tol = yaw_tolerance
    else:
        yaw_tol = limits.yaw_velocity * period if tolerance is None else max(tolerance, limits.yaw_velocity * period)
    measured = None if actual is None else _xyg(np.asarray(actual, dtype=float), k)
    found = None
    if start is not None:
        commanded, state_actual = _start_poses(start, k)
        measured = state_actual if measured is None else measured
        found = _compare_start(first, commanded, xy_tol, yaw_tol, "its commanded pose now", "start")
    if found is None and measured is not None:
        # the movers themselves must also be near their setpoint (not landed, not pushed away)
        xy_act = max(xy_tol, ACTUAL_START_TOLERANCE) if actual is None or tolerance is None else xy_tol
        yaw_act = max(yaw_tol, ACTUAL_START_YAW_TOLERANCE) if actual is None or yaw_tolerance is None else yaw_tol
        found = _compare_start(first, measured, xy_act, yaw_act, "its actual pose", "actual start")
    return found


def _compare_start(
    first: FloatArray, movers: FloatArray, xy_tol: float, yaw_tol: float, where: str, label: str
) -> Finding | None:
    hint = "start the plan where the movers are: plan an approach from the measured pose first"
    for j in range(first.shape[0]):
        gap = math.hypot(first[j, 0] - movers[j, 0], first[j, 1] - movers[j, 1])
        if gap > xy_tol + _ABS_SLACK:
            return fail(
                0,
                f"mover{j + 1} {label}",
                f"the first setpoint of mover{j + 1} is {gap * _MM:.3f} mm from {where} "
                f"({movers[j, 0] * _MM:.1f}, {movers[j, 1] * _MM:.1f}) mm; at most {xy_tol * _MM:.3f} mm "
                "is allowed",
                gap,
                xy_tol,
                hint,
                (j,),
            )
        turn = abs(wrap_angle(float(first[j, 2] - movers[j, 2])))
        if turn > yaw_tol + _ABS_SLACK:
            return fail(
                0,
                f"mover{j + 1} {label} yaw",
                f"the first yaw setpoint of mover{j + 1} is {turn * _DEG:.3f} deg from {where}; at most "
                f"{yaw_tol * _DEG:.3f} deg is allowed",
                turn,
                yaw_tol,
                hint,
                (j,),
            )
    return None


# ---------------------------------------------------------------------------------------------- the guard
def check_plan(
    plan: Plan,
    cell: Cell | Plant | None = None,
    *,
    limits: MotionLimits | None = None,
    start: BackendState | ArrayLike | None = None,
    start_tolerance: float | None = None,
    start_yaw_tolerance: float | None = None,
    start_actual: ArrayLike | None = None,
    previous: tuple[ArrayLike, ArrayLike, ArrayLike] | None = None,
    period: float | None = None,
) -> PlanCheck:
    """Check every row of ``plan`` in ``cell`` (see the module docstring); raise GuardViolation for the first.

    Args:
        plan: the plan (K movers, M MagBots as it names them).
        cell: the cell or plant it runs on (default the lab); its mover count must equal the plan's.
        limits: mover limits; default the plant's.
        start: the plant's current state (a BackendState, or (K, 3) / (K, 6) commanded mover poses); None skips
            the start check.
        start_tolerance: largest x-y distance of the first row from the commanded start, m; default one period
            at the velocity limit (and, from the actual start, at least :data:`ACTUAL_START_TOLERANCE`).
        start_yaw_tolerance: the same for the yaw, rad; default one period at the yaw-rate limit.
        start_actual: (K, 3) / (K, 6) actual mover poses where no commanded ones are known (a machine whose
            setpoint ring is empty): the first row is compared with them within the tolerances given.
        previous: (position, velocity, acceleration), each (K, 6), of the row sent just before this plan (a
            backend checking a chunk of a longer stream): the steps into the first row are checked too.
        period: seconds per row, for a one-row plan (else the plan's own).
    """
    cell_obj = cell if isinstance(cell, Cell) else Cell.single(cell or LAB_PLANT)
    plant = cell_obj.plant
    if cell_obj.movers != plan.mover_count:
        raise OutOfWorkspace(
            "mover count",
            f"the plan drives {plan.mover_count} movers but the cell has {cell_obj.movers}",
            hint="make the plan for this cell (one column per mover), or describe the cell it was made for",
        )
    plan = _with_cell_magbots(plan, cell_obj) if isinstance(cell, Cell) else plan
    limits = MotionLimits.from_plant(plant) if limits is None else limits
    dt = plan.period if len(plan) > 1 else float(period or 0.0)
    prev = None if previous is None else tuple(np.asarray(p, dtype=float) for p in previous)
    quick = start is None and start_actual is None and not plan.repaired
    if quick and any(
        test(
            plan, plant, limits, prev, dt,  # type: ignore[arg-type]
            limit_slack=LIMIT_SLACK, step_slack=STEP_SLACK, abs_slack=_ABS_SLACK, coupling_tolerance=COUPLING_TOLERANCE,
        )
        for test in (passes_quickly, passes_quickly_cell)
    ):  # fmt: skip
        m, k = plan.magbot_count, plan.mover_count
        return PlanCheck(len(plan), k, m, plan.duration, dt, None, None, None, plan.derived)
    findings = [  # on a tie (one row breaks several limits) the first here is named: where, then how fast
        _check_movers(plan, plant),
        check_coupled(plan, plant, Kinematics(plant.platform)),
        _check_rates(plan, limits),
        _check_steps(plan, limits, prev, dt),  # type: ignore[arg-type]
    ]
    if start is not None or start_actual is not None:
        findings.append(
            _check_start(
                plan, start, limits, start_tolerance, dt, yaw_tolerance=start_yaw_tolerance, actual=start_actual
            )
        )
    xyg = plan.position[:, :, _XYG]
    clearance = check_clearance(xyg, plan.magbots, plan.coupled, plant, apart_when_uncoupled=plan.repaired)
    if clearance.violation is not None:
        v = clearance.violation
        overlap = v.need == 0.0
        limit = "mover overlap" if overlap else "mover clearance"
        message = (
            f"{limit}: {v.first} and {v.second} footprints overlap by {-v.gap * _MM:.1f} mm"
            if overlap
            else f"{limit}: {v.first} and {v.second} are {v.gap * _MM:.1f} mm apart, below the clearance "
            f"{v.need * _MM:.1f} mm"
        )
        hint = "keep the movers apart (plan them around each other)"
        findings.append(fail(v.row, limit, message, v.gap, v.need, hint, v.movers))
    real = [f for f in findings if f is not None]
    if real:
        first = min(real, key=lambda f: f.row)  # the earliest row; on a tie the order above
        row = max(first.row, 0)
        t = float(plan.time[row]) if first.row >= 0 else float(plan.time[0]) - dt
        raise GuardViolation(t, first.error, movers=first.movers)
    closest = clearance.closest
    return PlanCheck(
        rows=len(plan),
        movers=plan.mover_count,
        magbots=plan.magbot_count,
        duration=plan.duration,
        period=dt,
        min_clearance=None if closest is None else closest.gap,
        min_clearance_time=None if closest is None else float(plan.time[closest.row]),
        min_clearance_between=None if closest is None else (closest.first, closest.second),
        derived=plan.derived,
    )


def _with_cell_magbots(plan: Plan, cell: Cell) -> Plan:
    """The plan with the cell's MagBots: a plan that names none rides them all in every row (the safe reading:
    their footprints stay clear and their movers keep a MagBot pose); one that names others is refused."""
    named = {tuple(int(v) for v in pair) for pair in plan.magbots}
    cells = set(cell.magbots)
    if named == cells:
        return plan
    if named and plan.repaired:
        raise OutOfWorkspace(
            "MagBots",
            f"the plan moves MagBots onto other movers (magbots {sorted(named)}, magbot_ids "
            f"{plan.ids.tolist()}), but the cell's MagBots ride on {sorted(cells)}",
            hint="check it with the cell it was made for (its plant.toml and the plan's own pairs)",
        )
    if not named:
        magbots = np.array(cell.magbots, dtype=np.intp).reshape(-1, 2)
        coupled = np.ones((len(plan), magbots.shape[0]), dtype=bool)
        return Plan(
            plan.time,
            plan.position,
            plan.velocity,
            plan.acceleration,
            magbots,
            coupled,
            None,
            plan.phases,
            plan.name,
            plan.derived,
        )
    raise OutOfWorkspace(
        "MagBots",
        f"the plan's MagBots {sorted(named)} are not the cell's {sorted(cells)} (mover index pairs)",
        hint="make the plan for this cell, or describe the cell the plan was made for",
    )


# ---------------------------------------------------------------------------------------------- its other forms
def trajectory_plan(
    trajectory: PlatformTrajectory,
    plant: Plant,
    other_magbots: Sequence[PlatformTrajectory | ArrayLike] = (),
) -> tuple[Plan, Cell, MoverTrajectory]:
    """A platform trajectory (and the other MagBots on the plant, each a trajectory or (2, 3) / (N, 2, 3) mover
    poses held after its end) as a plan of 2 + 2 x others movers, all MagBots riding; and its own mover trajectory.

    Raises GuardViolation for the first platform pose outside the mechanism (before any inverse kinematics)."""
    from magbot6d.workspace import BatchOutOfWorkspace, check_pose_batch

    try:
        check_pose_batch(trajectory.pose, None)
    except BatchOutOfWorkspace as exc:
        raise GuardViolation(float(trajectory.time[exc.index]), exc.cause) from None
    movers = trajectory.movers(plant)
    n = len(trajectory)
    flight = plant.platform.flight_height
    groups = [(movers.position, movers.velocity, movers.acceleration, np.array(trajectory.pose))]
    for other in other_magbots:
        if isinstance(other, PlatformTrajectory):
            om = other.movers(plant)
            parts = [_hold(a, n) for a in (om.position, om.velocity, om.acceleration)]
            groups.append((parts[0], parts[1], parts[2], _hold(np.array(other.pose), n)))
        else:
            poses = np.asarray(other, dtype=float)
            poses = poses[None] if poses.shape == (2, 3) else poses
            if poses.ndim != 3 or poses.shape[1:] != (2, 3):
                raise OutOfWorkspace(
                    "other MagBot",
                    f"other MagBots are trajectories or mover poses (2, 3) / (N, 2, 3), got {poses.shape}",
                )
            pos = _hold(poses, n)
            zero = np.zeros_like(pos)
            pose = Kinematics(plant.platform).forward_batch(pos)
            groups.append((pos, zero, zero, pose))
    k = 2 * len(groups)
    six = [np.zeros((n, k, 6)) for _ in range(3)]
    for g, (p, v, a, _) in enumerate(groups):
        for arr, src in zip(six, (p, v, a), strict=True):
            arr[:, 2 * g : 2 * g + 2, [0, 1, 5]] = src
    six[0][:, :, 2] = flight
    platform = np.stack([grp[3] for grp in groups], axis=1)
    magbots = np.arange(k).reshape(-1, 2)
    plan = Plan(
        np.array(trajectory.time),
        six[0],
        six[1],
        six[2],
        magbots,
        np.ones((n, k // 2), bool),
        platform,
        trajectory.segments,
        trajectory.name,
    )
    cell = Cell(plant, k, tuple((int(a), int(b)) for a, b in magbots), name=plant.name)
    return plan, cell, movers


def _hold(values: FloatArray, n: int) -> FloatArray:
    """The first ``n`` rows of ``values``, the last one repeated where it is shorter."""
    if values.shape[0] >= n:
        return values[:n]
    return np.concatenate([values, np.repeat(values[-1:], n - values.shape[0], axis=0)])


def check_trajectory(
    trajectory: PlatformTrajectory,
    plant: Plant = LAB_PLANT,
    other_magbots: Sequence[PlatformTrajectory | ArrayLike] = (),
    *,
    limits: MotionLimits | None = None,
    start: BackendState | ArrayLike | None = None,
    start_tolerance: float | None = None,
) -> MoverTrajectory:
    """:func:`check_plan` for a platform trajectory on ``plant``; returns its mover trajectory.

    ``other_magbots``: the other MagBots on the plant during this motion (see :func:`trajectory_plan`);
    ``start``: the plant's current state for this MagBot's two movers, or None.
    """
    plan, cell, movers = trajectory_plan(trajectory, plant, other_magbots)
    if start is not None and plan.mover_count > 2:  # the other MagBots start where their poses say
        commanded, actual = _start_poses(start, 2)
        commanded = _pad_start(commanded, plan)
        start = commanded if actual is None else BackendState(0.0, _pad_start(actual, plan), commanded)
    check_plan(plan, cell, limits=limits, start=start, start_tolerance=start_tolerance, period=trajectory.period)
    return movers


def _pad_start(first_two: FloatArray, plan: Plan) -> FloatArray:
    """(K, 3) start poses: the given two movers, the other MagBots where the plan starts them."""
    out = np.array(plan.position[0][:, _XYG])
    out[:2] = first_two
    return out


def check_start(
    first: ArrayLike,
    start: BackendState | ArrayLike,
    period: float,
    plant: Plant = LAB_PLANT,
    *,
    limits: MotionLimits | None = None,
    tolerance: float | None = None,
    t0: float = 0.0,
) -> None:
    """Raise GuardViolation unless mover setpoints ``first`` ((K, 3) x, y, gamma, or (K, 6)) start where the plant
    is: within one period's travel of where it is commanded now and near where the movers actually are."""
    first_arr = np.asarray(first, dtype=float)
    k = first_arr.shape[0]
    six = np.zeros((1, k, 6))
    six[0] = first_arr if first_arr.shape == (k, 6) else 0.0
    if first_arr.shape == (k, 3):
        six[0][:, _XYG] = first_arr
    plan = Plan(
        np.array([t0]), six, np.zeros_like(six), np.zeros_like(six), np.zeros((0, 2), np.intp), np.zeros((1, 0), bool)
    )
    found = _check_start(plan, start, limits or MotionLimits.from_plant(plant), tolerance, period)
    if found is not None:
        raise GuardViolation(t0, found.error, movers=found.movers)
