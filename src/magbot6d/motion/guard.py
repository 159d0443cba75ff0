"""The safety guard: every sample of a trajectory is checked before anything moves.

:func:`check_trajectory` raises :class:`~magbot6d.errors.GuardViolation` for the first offending sample, with
its time, the limit's name, the value and the bound (SI), and a message in mm/deg. Checked, in this order:

1. **workspace** of every pose (:func:`magbot6d.workspace.check_pose_batch`): the mechanism's limits (z, tilts,
   gamma, mover distance), each mover's footprint on the tiles, the +-10 deg mover yaw rule away from
   full-rotation spots (so a tilt is only accepted where the movers may turn), no overlap of the two movers;
2. **mover limits** from the exact mover velocities and accelerations (x-y norms, yaw rates);
3. **setpoint steps** between consecutive samples: no position step beyond one period at the velocity limit, no
   velocity step beyond one period at the acceleration limit, no acceleration step beyond one period at the
   jerk limit (with 5 % slack), so joined trajectories cannot jump;
4. **start**: the first setpoint matches the plant's current setpoint within one such step, and the movers'
   actual poses within :data:`ACTUAL_START_TOLERANCE` (1 mm) and :data:`ACTUAL_START_YAW_TOLERANCE` (0.5 deg);
5. **clearance** to the movers of other MagBots on the plant, sample by sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.backends.base import BackendState
from magbot6d.errors import GuardViolation, OutOfWorkspace
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.timing import MotionLimits
from magbot6d.motion.trajectory import MoverTrajectory, PlatformTrajectory
from magbot6d.rotations import wrap_angle

FloatArray = NDArray[np.float64]

LIMIT_SLACK = 1e-6
"""Relative slack on the mover velocity and acceleration limits (round-off only)."""

STEP_SLACK = 0.05
"""Relative slack on setpoint steps (a sampled smooth signal changes by up to one period times its rate)."""

_ABS_SLACK = 1e-9

ACTUAL_START_TOLERANCE = 0.001
"""Largest distance between a mover's actual position and the first setpoint at the start, m."""
ACTUAL_START_YAW_TOLERANCE = math.radians(0.5)
"""Largest difference between a mover's actual yaw and the first yaw setpoint at the start, rad."""


def check_trajectory(
    trajectory: PlatformTrajectory,
    plant: Plant = LAB_PLANT,
    other_magbots: Sequence[PlatformTrajectory | ArrayLike] = (),
    *,
    limits: MotionLimits | None = None,
    start: BackendState | ArrayLike | None = None,
    start_tolerance: float | None = None,
) -> MoverTrajectory:
    """Check every sample of ``trajectory`` on ``plant``; return its mover trajectory or raise GuardViolation.

    Args:
        trajectory: the platform trajectory to check.
        plant: the plant (tiles, movers, platform geometry).
        other_magbots: the other MagBots on the plant during this motion, each a PlatformTrajectory on the same
            time base (it holds its last pose if shorter) or mover poses, (2, 3) static or (N, 2, 3), (x, y, yaw).
        limits: mover limits; default the plant's.
        start: the plant's current state (a BackendState, whose executed setpoint or else actual mover pose is
            used, or mover poses (2, 3) / (2, 6)); None skips the start check.
        start_tolerance: largest x-y distance between the current mover positions and the first setpoint, m;
            default one period at the velocity limit (yaw: one period at the yaw-rate limit).
    """
    limits = MotionLimits.from_plant(plant) if limits is None else limits
    time = trajectory.time
    from magbot6d.workspace import BatchOutOfWorkspace, check_pose_batch

    try:
        positions = check_pose_batch(trajectory.pose, plant)
    except BatchOutOfWorkspace as exc:
        raise GuardViolation(float(time[exc.index]), exc.cause) from None
    velocity, acceleration = _rates(trajectory, plant)
    _check_rates(time, velocity, acceleration, limits)
    _check_steps(time, positions, velocity, acceleration, trajectory.period, limits)
    if start is not None:
        _check_start(time[0], positions[0], start, trajectory.period, limits, start_tolerance)
    if other_magbots:
        _check_clearance(time, positions, other_magbots, plant)
    return MoverTrajectory(positions, velocity, acceleration)


def _rates(trajectory: PlatformTrajectory, plant: Plant) -> tuple[FloatArray, FloatArray]:
    from magbot6d.motion.trajectory import _kinematics

    kin = _kinematics(plant.platform)
    return kin.mover_rates_batch(trajectory.pose, trajectory.velocity, trajectory.acceleration)


def _first(mask: ArrayLike) -> int | None:
    mask = np.asarray(mask, dtype=bool)
    if not np.any(mask):
        return None
    return int(np.argmax(mask))


def _violation(time: float, limit: str, message: str, value: float, bound: float, hint: str) -> GuardViolation:
    return GuardViolation(time, OutOfWorkspace(limit, message, value=value, bound=bound, hint=hint))


_Check = tuple[str, FloatArray, float, float, str]
"""(name, values (N, 2), bound, display scale, display unit) of one limit checked per mover and sample."""


def _earliest_excess(checks: Sequence[_Check], slack: float) -> tuple[int, str, int, float, float, float, str] | None:
    """The first sample where a check's value exceeds its bound (relative ``slack``), earliest check on a tie.

    Returns (sample index, name, mover index, value, bound, scale, unit), or None when every value is within.
    """
    worst: tuple[int, str, int, float, float, float, str] | None = None
    for name, values, bound, scale, unit in checks:
        bad = values > bound * (1.0 + slack) + _ABS_SLACK
        index = _first(bad.any(axis=1))
        if index is not None and (worst is None or index < worst[0]):
            mover = int(np.argmax(values[index]))
            worst = (index, name, mover, float(values[index, mover]), bound, scale, unit)
    return worst


def _check_rates(time: FloatArray, velocity: FloatArray, acceleration: FloatArray, limits: MotionLimits) -> None:
    checks = (
        ("velocity", np.hypot(velocity[:, :, 0], velocity[:, :, 1]), limits.velocity, 1e3, "mm/s"),
        ("acceleration", np.hypot(acceleration[:, :, 0], acceleration[:, :, 1]), limits.acceleration, 1e3, "mm/s^2"),
        ("yaw velocity", np.abs(velocity[:, :, 2]), limits.yaw_velocity, 180 / math.pi, "deg/s"),
        ("yaw acceleration", np.abs(acceleration[:, :, 2]), limits.yaw_acceleration, 180 / math.pi, "deg/s^2"),
    )
    worst = _earliest_excess(checks, LIMIT_SLACK)
    if worst is not None:
        index, name, mover, value, bound, scale, unit = worst
        raise _violation(
            float(time[index]),
            f"mover{mover + 1} {name}",
            f"mover{mover + 1} {name} {value * scale:.1f} {unit} exceeds the limit {bound * scale:.1f} {unit}",
            value,
            bound,
            "slow the motion down (lower its rate) or time it with magbot6d.motion.timing",
        )


def _check_steps(
    time: FloatArray,
    position: FloatArray,
    velocity: FloatArray,
    acceleration: FloatArray,
    period: float,
    limits: MotionLimits,
) -> None:
    if position.shape[0] < 2:
        return
    checks = []
    for label, signal, xy_rate, yaw_rate, unit_scale, units in (
        ("position", position, limits.velocity, limits.yaw_velocity, (1e3, 180 / math.pi), ("mm", "deg")),
        ("velocity", velocity, limits.acceleration, limits.yaw_acceleration, (1e3, 180 / math.pi), ("mm/s", "deg/s")),
        ("acceleration", acceleration, limits.jerk, limits.yaw_jerk, (1e3, 180 / math.pi), ("mm/s^2", "deg/s^2")),
    ):
        delta = np.diff(signal, axis=0)
        xy = np.hypot(delta[:, :, 0], delta[:, :, 1])
        yaw = np.abs(delta[:, :, 2])
        checks.append((f"{label} step", xy, xy_rate * period, unit_scale[0], units[0]))
        checks.append((f"yaw {label} step", yaw, yaw_rate * period, unit_scale[1], units[1]))
    worst = _earliest_excess(checks, STEP_SLACK)
    if worst is not None:
        index, name, mover, value, bound, scale, unit = worst
        raise _violation(
            float(time[index + 1]),
            f"mover{mover + 1} {name}",
            f"mover{mover + 1} setpoint {name} {value * scale:.3f} {unit} in one period exceeds "
            f"{bound * scale:.3f} {unit}",
            value,
            bound,
            "the trajectory jumps here; join pieces at rest at equal poses or re-time it",
        )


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
    """Raise GuardViolation unless mover setpoints ``first`` ((2, 3) x, y, gamma, or (2, 6)) start where the plant
    is: within one period's travel of where it is commanded now and near where the movers actually are (the
    start check of :func:`check_trajectory`, for mover-level plans)."""
    movers = _start_movers(np.asarray(first, dtype=float))
    _check_start(t0, movers, start, period, limits or MotionLimits.from_plant(plant), tolerance)


def _start_movers(start: BackendState | ArrayLike) -> FloatArray:
    if isinstance(start, BackendState):
        six = start.mover_setpoint if start.mover_setpoint is not None else start.mover_pose
        arr = np.asarray(six, dtype=float)
    else:
        arr = np.asarray(start, dtype=float)
    if arr.shape == (2, 6):
        return arr[:, [0, 1, 5]]
    if arr.shape == (2, 3):
        return arr
    raise OutOfWorkspace(
        "start state", f"the start state must be mover poses of shape (2, 3) or (2, 6), got {arr.shape}"
    )


def _check_start(
    t0: float,
    first: FloatArray,
    start: BackendState | ArrayLike,
    period: float,
    limits: MotionLimits,
    tolerance: float | None,
) -> None:
    xy_tol = limits.velocity * period if tolerance is None else tolerance
    yaw_tol = limits.yaw_velocity * period if tolerance is None else max(tolerance, limits.yaw_velocity * period)
    _compare_start(t0, first, _start_movers(start), xy_tol, yaw_tol, "where it is commanded now", "start")
    if isinstance(start, BackendState) and start.mover_setpoint is not None:
        # The movers themselves must also be near their setpoint (not landed, not pushed away).
        actual = np.asarray(start.mover_pose, dtype=float)[:, [0, 1, 5]]
        _compare_start(
            t0,
            first,
            actual,
            max(xy_tol, ACTUAL_START_TOLERANCE),
            max(yaw_tol, ACTUAL_START_YAW_TOLERANCE),
            "where it actually is",
            "actual start",
        )


def _compare_start(
    t0: float, first: FloatArray, movers: FloatArray, xy_tol: float, yaw_tol: float, where: str, label: str
) -> None:
    for j in range(2):
        gap = math.hypot(first[j, 0] - movers[j, 0], first[j, 1] - movers[j, 1])
        if gap > xy_tol + _ABS_SLACK:
            raise _violation(
                t0,
                f"mover{j + 1} {label}",
                f"the first setpoint of mover{j + 1} is {gap * 1e3:.3f} mm from {where} "
                f"({movers[j, 0] * 1e3:.1f}, {movers[j, 1] * 1e3:.1f}) mm; at most {xy_tol * 1e3:.3f} mm is allowed",
                gap,
                xy_tol,
                "start the trajectory at the current pose (prepend a point_to_point move)",
            )
        turn = abs(wrap_angle(float(first[j, 2] - movers[j, 2])))
        if turn > yaw_tol + _ABS_SLACK:
            raise _violation(
                t0,
                f"mover{j + 1} {label} yaw",
                f"the first yaw setpoint of mover{j + 1} is {math.degrees(turn):.3f} deg from {where}; "
                f"at most {math.degrees(yaw_tol):.3f} deg is allowed",
                turn,
                yaw_tol,
                "start the trajectory at the current pose (prepend a point_to_point move)",
            )


def _other_positions(other: PlatformTrajectory | ArrayLike, n: int, plant: Plant) -> FloatArray:
    if isinstance(other, PlatformTrajectory):
        from magbot6d.motion.trajectory import _kinematics

        movers = _kinematics(plant.platform).inverse_batch(other.pose)
    else:
        movers = np.asarray(other, dtype=float)
        if movers.shape == (2, 3):
            movers = movers[None]
        if movers.ndim != 3 or movers.shape[1:] != (2, 3):
            raise OutOfWorkspace(
                "other MagBot", f"other MagBots are trajectories or mover poses (2, 3) / (N, 2, 3), got {movers.shape}"
            )
    if movers.shape[0] >= n:
        return movers[:n]
    return np.concatenate([movers, np.repeat(movers[-1:], n - movers.shape[0], axis=0)])


def _check_clearance(
    time: FloatArray, positions: FloatArray, others: Sequence[PlatformTrajectory | ArrayLike], plant: Plant
) -> None:
    from magbot6d.workspace import check_clearance

    n = positions.shape[0]
    groups = [positions] + [_other_positions(o, n, plant) for o in others]
    reach = 2.0 * plant.mover.half_diagonal + plant.mover_clearance
    # Only samples where some movers of different MagBots come near each other need the exact test.
    near = np.zeros(n, dtype=bool)
    for a in range(len(groups)):
        for b in range(a + 1, len(groups)):
            for i in range(2):
                for j in range(2):
                    d = np.hypot(groups[a][:, i, 0] - groups[b][:, j, 0], groups[a][:, i, 1] - groups[b][:, j, 1])
                    near |= d <= reach + 1e-9
    for index in np.nonzero(near)[0]:
        try:
            check_clearance([g[index] for g in groups], plant)
        except OutOfWorkspace as exc:
            raise GuardViolation(float(time[index]), exc) from None
