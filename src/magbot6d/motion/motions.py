"""The paper's motions, timed and ready to run: three multi-axis motions and the single-axis protocol.

Every function returns a :class:`~magbot6d.motion.trajectory.PlatformTrajectory` that starts and ends at rest,
respects the plant's mover limits (or lower ones passed as ``limits``) and carries named segments for the
samples that belong to the motion proper. Defaults follow the paper's lab plant (4 x 3 tiles, centre
(480, 360) mm); for other plants the centre and rotation spots are taken from the tile layout.

Paper, section "Experiments": single-axis runs moved each axis from its minimum to its maximum 10 times at
several positions of the others (x at 10 y-positions, y at 10 x-positions, z at 25 x-y positions, alpha and beta
at 2 positions where full mover rotation is available, gamma at 25 x-y positions), at mover set velocities of
0.5 m/s and 20 deg/s. :data:`PAPER_SWEEP_COUNTS` has those counts; the defaults here are a smaller
representative set that simulates in seconds.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.kinematics import AXES
from magbot6d.motion.paths import CircleSineZPath, HelixPath, TiltPath
from magbot6d.motion.timing import MotionLimits, point_to_point, time_path
from magbot6d.motion.trajectory import DEFAULT_PERIOD, PlatformTrajectory, Segment, concatenate

MULTI_AXIS_MOTIONS = ("circle_sine_z", "helix", "tilt_cos_sin")
"""Names of the paper's three multi-axis motions (also the keys of the demo's metrics)."""

PAPER_SWEEP_COUNTS = {"x": 10, "y": 10, "z": 25, "alpha": 2, "beta": 2, "gamma": 25}
"""Number of positions of the other axes per swept axis in the paper; it repeated each sweep 10 times."""

DEFAULT_SWEEP_COUNTS = {"x": 2, "y": 2, "z": 4, "alpha": 1, "beta": 1, "gamma": 4}
"""A representative smaller set (simulates in seconds)."""

SWEEP_Z = 0.240
"""Platform height for the x, y and gamma sweeps, m (mid-range; the paper does not state it)."""


def plant_centre(plant: Plant) -> tuple[float, float]:
    """Centre of the tile layout's bounding box, m (the lab: (0.48, 0.36))."""
    return (0.5 * plant.tiles.width, 0.5 * plant.tiles.depth)


def circle_sine_z(
    plant: Plant = LAB_PLANT,
    *,
    centre: tuple[float, float] | None = None,
    radius: float = 0.080,
    z_centre: float = 0.240,
    z_amplitude: float = 0.030,
    z_ratio: float = 3.5,
    turns: float = 2.0,
    omega: float | None = 1.0,
    limits: MotionLimits | None = None,
    period: float = DEFAULT_PERIOD,
) -> PlatformTrajectory:
    """Circle in x, y plus sine in z: x = cx + r cos wt, y = cy + r sin wt, z = z0 + a sin(k wt).

    Defaults: the benchmark's form (480 + 80 cos t, 360 + 80 sin t, 240 + 30 sin 3.5t mm, w = 1 rad/s), two
    turns with a half-turn ramp in and out. ``omega=None`` runs at 97 % of the fastest admissible rate.
    """
    path = CircleSineZPath(centre or plant_centre(plant), radius, z_centre, z_amplitude, z_ratio, turns)
    return time_path(path, plant, rate=omega, limits=limits, period=period)


def helix(
    plant: Plant = LAB_PLANT,
    *,
    centre: tuple[float, float] | None = None,
    radius_start: float = 0.020,
    radius_end: float = 0.120,
    z_start: float = 0.215,
    z_end: float = 0.265,
    turns: float = 3.0,
    omega: float | None = None,
    speed: float = 0.6,
    limits: MotionLimits | None = None,
    period: float = DEFAULT_PERIOD,
) -> PlatformTrajectory:
    """Extending-radius helix in x, y, z at high dynamics.

    The radius grows from ``radius_start`` to ``radius_end`` while z climbs from ``z_start`` to ``z_end`` over
    ``turns`` turns. With ``omega=None`` the angular rate is ``speed`` times the fastest rate the mover limits
    admit. The default 0.6 gives 5.8 rad/s, up to 0.62 m/s and 3.6 m/s^2 of platform speed and
    acceleration (3.3 m/s^2 across the mover line; 4.3 s). It tracks to 0.002 mm with the MagBot's wrench
    feed-forward (:mod:`magbot6d.motion.feedforward`, on by default in simulation), 0.53 mm without it;
    see docs/motion.md.
    """
    path = HelixPath(centre or plant_centre(plant), radius_start, radius_end, z_start, z_end, turns)
    if omega is None:
        if not 0.0 < speed <= 1.0:
            raise ConfigError(f"helix speed is a share of the fastest rate in (0, 1], got {speed!r}")
        from magbot6d.motion.timing import max_rate

        omega = speed * max_rate(path, plant, limits)
    return time_path(path, plant, rate=omega, limits=limits, period=period)


def tilt_spot(plant: Plant = LAB_PLANT, index: int = 0) -> tuple[float, float, float, float]:
    """(x, y, z, gamma) of the ``index``-th full-rotation pose nearest to the plant centre.

    Both movers sit on tile centres there, so every tilt is allowed (lab: a 45 deg diagonal, z = 263.5 mm).
    """
    from magbot6d.workspace import full_rotation_poses

    poses = full_rotation_poses(plant)
    if not poses:
        raise ConfigError(
            "this tile layout has no pose where both movers sit on tile centres; alpha/beta need full rotation"
        )
    cx, cy = plant_centre(plant)
    # Nearest the centre first; among equals prefer gamma in [0, 90) deg, then smaller |gamma|.
    poses.sort(
        key=lambda p: (
            round(math.hypot(p.x - cx, p.y - cy), 6),
            not 0.0 <= p.gamma < math.pi / 2,
            round(abs(p.gamma), 6),
        )
    )
    if not 0 <= index < len(poses):
        raise ConfigError(f"tilt spot {index} does not exist; this plant has {len(poses)}")
    p = poses[index]
    return (p.x, p.y, p.z, p.gamma)


def tilt_cos_sin(
    plant: Plant = LAB_PLANT,
    *,
    position: tuple[float, float, float, float] | None = None,
    alpha_amplitude: float = math.radians(12.0),
    beta_amplitude: float = math.radians(12.0),
    turns: float = 2.0,
    omega: float | None = 1.0,
    limits: MotionLimits | None = None,
    period: float = DEFAULT_PERIOD,
) -> PlatformTrajectory:
    """Cosine in alpha plus sine in beta at a full-rotation spot: alpha = A cos wt, beta = B sin wt.

    ``position`` is (x, y, z, gamma); default :func:`tilt_spot` (lab: (480, 240, 263.5 mm, 45 deg)).
    The amplitudes may go up to the platform's 14 deg (mover yaws of about 118 deg and 107 deg).
    """
    path = TiltPath(position or tilt_spot(plant), alpha_amplitude, beta_amplitude, turns)
    return time_path(path, plant, rate=omega, limits=limits, period=period)


def multi_axis_motion(name: str, plant: Plant = LAB_PLANT, **options: object) -> PlatformTrajectory:
    """One of :data:`MULTI_AXIS_MOTIONS` by name, with keyword options passed on."""
    builders = {"circle_sine_z": circle_sine_z, "helix": helix, "tilt_cos_sin": tilt_cos_sin}
    if name not in builders:
        raise ConfigError(f"unknown motion {name!r}; choose one of {', '.join(MULTI_AXIS_MOTIONS)}")
    return builders[name](plant, **options)  # type: ignore[operator]


# ---------------------------------------------------------------------------------------------- single axis
@dataclass(frozen=True)
class SweepPlan:
    """Where one axis is swept: the base poses (other axes) and the min/max of the axis at each."""

    axis: str
    bases: tuple[tuple[float, ...], ...]
    ranges: tuple[tuple[float, float], ...]


def axis_range(
    base: Sequence[float], axis: str, plant: Plant = LAB_PLANT, *, resolution: float | None = None
) -> tuple[float, float]:
    """Smallest and largest value of ``axis`` around ``base`` (others fixed) that pass every workspace check.

    The valid interval containing the base value, found on a grid of ``resolution`` (default 0.05 mm or
    0.005 deg) over the axis' whole span. Raises if the base pose itself is outside the workspace.
    """
    from magbot6d.workspace import workspace_mask

    i = _axis_index(axis)
    g = plant.platform
    span = {
        0: (0.0, plant.tiles.width),
        1: (0.0, plant.tiles.depth),
        2: (g.z_min, g.z_max),
        3: (-g.alpha_max, g.alpha_max),
        4: (-g.beta_max, g.beta_max),
        5: (-g.gamma_max, g.gamma_max),
    }[i]
    step = resolution or (5e-5 if i < 3 else math.radians(0.005))
    values = np.linspace(span[0], span[1], math.ceil((span[1] - span[0]) / step) + 1)
    b = np.asarray(base, dtype=float)
    values = np.sort(np.append(values, b[i]))
    poses = np.repeat(b[None, :], values.shape[0], axis=0)
    poses[:, i] = values
    ok = workspace_mask(poses, plant)
    k = int(np.searchsorted(values, b[i]))
    if not ok[k]:
        raise ConfigError(f"base pose {tuple(round(v, 6) for v in b)} is outside the workspace; cannot sweep {axis}")
    lo = k
    while lo > 0 and ok[lo - 1]:
        lo -= 1
    hi = k
    while hi < len(values) - 1 and ok[hi + 1]:
        hi += 1
    return float(values[lo]), float(values[hi])


def sweep_plan(
    axis: str, plant: Plant = LAB_PLANT, count: int | None = None, *, margin: float | None = None, z: float = SWEEP_Z
) -> SweepPlan:
    """Base poses and axis ranges for sweeping ``axis`` at ``count`` positions of the others.

    x: y-positions spread over the reachable y range (z = ``z``, no tilt, gamma 0); y: x-positions likewise;
    z and gamma: a grid of x-y positions reachable over the whole sweep; alpha and beta: the full-rotation
    spots nearest the centre. ``margin`` (default 1 mm or 0.2 deg) keeps the sweep inside the bounds.
    """
    i = _axis_index(axis)
    count = DEFAULT_SWEEP_COUNTS[AXES[i]] if count is None else count
    if count < 1:
        raise ConfigError(f"sweep count must be at least 1, got {count}")
    margin = (1e-3 if i < 3 else math.radians(0.2)) if margin is None else margin
    cx, cy = plant_centre(plant)
    g = plant.platform
    bases: list[tuple[float, ...]] = []
    if i in (0, 1):
        other = 1 - i
        centre = (cx, cy, z, 0.0, 0.0, 0.0)
        lo, hi = axis_range(centre, AXES[other], plant)
        for v in _spread(lo, hi, count):
            b = list(centre)
            b[other] = v
            bases.append(tuple(b))
    elif i in (2, 5):
        ref_z = g.z_min if i == 2 else z
        nx, ny = _grid_shape(count)
        probe_g = (0.0,) if i == 2 else (-plant.mover.yaw_max_anywhere, plant.mover.yaw_max_anywhere)
        x_lo, x_hi = -math.inf, math.inf
        for gamma in probe_g:
            lo, hi = axis_range((cx, cy, ref_z, 0.0, 0.0, gamma), "x", plant)
            x_lo, x_hi = max(x_lo, lo), min(x_hi, hi)
        y_lo, y_hi = -math.inf, math.inf
        for gamma in probe_g:
            lo, hi = axis_range((cx, cy, ref_z, 0.0, 0.0, gamma), "y", plant)
            y_lo, y_hi = max(y_lo, lo), min(y_hi, hi)
        for yv in _spread(y_lo, y_hi, ny):
            for xv in _spread(x_lo, x_hi, nx):
                bases.append((xv, yv, z, 0.0, 0.0, 0.0))
    else:
        from magbot6d.workspace import full_rotation_poses

        if not full_rotation_poses(plant):
            raise ConfigError(f"no full-rotation spot on this plant: the {AXES[i]} axis cannot be swept")
        n_spots = len(full_rotation_poses(plant))
        # Spread the chosen spots over different headings where possible.
        picks = _diverse_spots(plant, min(count, n_spots))
        bases = [(x, y, zz, 0.0, 0.0, gamma) for x, y, zz, gamma in picks]
    ranges = []
    for base in bases:
        lo, hi = axis_range(base, AXES[i], plant)
        lo, hi = lo + margin, hi - margin
        if hi <= lo:
            raise ConfigError(f"axis {AXES[i]} has no room to sweep at {base} with margin {margin}")
        ranges.append((lo, hi))
    return SweepPlan(AXES[i], tuple(bases), tuple(ranges))


def single_axis_sweep(
    axis: str,
    plant: Plant = LAB_PLANT,
    *,
    count: int | None = None,
    repeats: int = 2,
    limits: MotionLimits | None = None,
    dwell: float = 0.1,
    margin: float | None = None,
    period: float = DEFAULT_PERIOD,
) -> PlatformTrajectory:
    """The paper's single-axis protocol for one axis: min -> max -> min ``repeats`` times at each base pose.

    Each leg is a time-optimal, jerk-limited point-to-point move under ``limits`` (default: the paper's
    0.5 m/s and 20 deg/s, :meth:`MotionLimits.paper_single_axis`), with ``dwell`` seconds at each end. The
    trajectory starts at rest at the first sweep's minimum. Segments: ``"sweep <axis> <k>"`` for the sweeps
    at base ``k`` (what accuracy is measured on) and ``"transfer <k>"`` for moves between bases.
    """
    if repeats < 1:
        raise ConfigError(f"repeats must be at least 1, got {repeats}")
    plan = sweep_plan(axis, plant, count, margin=margin)
    limits = MotionLimits.paper_single_axis(plant) if limits is None else limits
    i = _axis_index(axis)
    parts: list[PlatformTrajectory] = []
    hold = round(dwell / period) * period
    previous: tuple[np.ndarray, np.ndarray] | None = None  # (last pose, its base)
    for k, (base, (lo, hi)) in enumerate(zip(plan.bases, plan.ranges, strict=True)):
        low = np.array(base)
        low[i] = lo
        high = np.array(base)
        high[i] = hi
        if previous is not None:
            parts.append(
                transfer(
                    previous[0],
                    low,
                    plant,
                    limits=limits,
                    period=period,
                    name=f"transfer {k}",
                    via=(previous[1], np.array(base)),
                )
            )
        legs: list[PlatformTrajectory] = []
        for _ in range(repeats):
            for a, b in ((low, high), (high, low)):
                legs.append(point_to_point(a, b, plant, limits=limits, period=period, name="leg"))
                if hold > 0.0:
                    legs.append(PlatformTrajectory.dwell(b, hold, period, "dwell"))
        sweep = concatenate(legs, name=f"sweep {AXES[i]} {k}")
        parts.append(
            PlatformTrajectory(
                sweep.time,
                sweep.pose,
                sweep.velocity,
                sweep.acceleration,
                sweep.name,
                (Segment(sweep.name, 0, len(sweep)),),
            )
        )
        previous = (low, np.array(base))
    return concatenate(parts, name=f"sweep_{AXES[i]}")


def yaw_free_pose(pose: ArrayLike, plant: Plant = LAB_PLANT) -> tuple[float, ...]:
    """``pose`` with the tilts that turn both mover yaws to zero: alpha = s_a gamma, beta = s_b gamma.

    With zero mover yaws the +-10 deg yaw rule holds anywhere, so a MagBot can leave a full-rotation spot at any
    heading (|gamma| up to tilt_max / s, about 107 deg on the paper's geometry). Raises if the tilt is too large.
    """
    g = plant.platform
    p = [float(v) for v in np.asarray(pose, dtype=float)]
    p[3], p[4] = g.gear_ratio_alpha * p[5], g.gear_ratio_beta * p[5]
    if abs(p[3]) > g.alpha_max or abs(p[4]) > g.beta_max:
        raise ConfigError(
            f"gamma {math.degrees(p[5]):.1f} deg needs more tilt than the platform has to zero the mover yaws"
        )
    return tuple(p)


def transfer(
    start: ArrayLike,
    end: ArrayLike,
    plant: Plant = LAB_PLANT,
    *,
    limits: MotionLimits | None = None,
    period: float = DEFAULT_PERIOD,
    name: str = "transfer",
    via: tuple[ArrayLike, ArrayLike] | None = None,
) -> PlatformTrajectory:
    """A move from ``start`` to ``end`` that stays in the workspace.

    Tries the straight point-to-point move; if it leaves the workspace (typically: mover yaws beyond +-10 deg
    away from rotation spots, as between two tilt spots), goes start -> yaw-free pose of ``via[0]`` -> yaw-free
    pose of ``via[1]`` -> end (see :func:`yaw_free_pose`); ``via`` defaults to (start, end).
    """
    from magbot6d.workspace import workspace_mask

    direct = point_to_point(start, end, plant, limits=limits, period=period, name=name)
    if workspace_mask(direct.pose, plant).all():
        return direct
    a, b = via if via is not None else (start, end)
    stops = [
        tuple(float(v) for v in np.asarray(start, dtype=float)),
        yaw_free_pose(a, plant),
        yaw_free_pose(b, plant),
        tuple(float(v) for v in np.asarray(end, dtype=float)),
    ]
    legs = [
        point_to_point(p, q, plant, limits=limits, period=period, name=name)
        for p, q in itertools.pairwise(stops)
        if not np.allclose(p, q, atol=1e-12)
    ]
    route = concatenate(legs, name=name)
    bad = ~workspace_mask(route.pose, plant)
    if bad.any():
        raise ConfigError(
            f"no safe transfer from {stops[0]} to {stops[-1]} (m, rad): "
            f"the route via yaw-free poses leaves the workspace at t = {route.time[int(np.argmax(bad))]:.3f} s"
        )
    return PlatformTrajectory(
        route.time, route.pose, route.velocity, route.acceleration, name, (Segment(name, 0, len(route)),)
    )


def sweep_segments(trajectory: PlatformTrajectory) -> list[Segment]:
    """The ``"sweep ..."`` segments of a single-axis trajectory."""
    return [s for s in trajectory.segments if s.name.startswith("sweep ")]


def _axis_index(axis: str) -> int:
    if axis not in AXES:
        raise ConfigError(f"unknown axis {axis!r}; choose one of {', '.join(AXES)}")
    return AXES.index(axis)


def _spread(lo: float, hi: float, count: int) -> list[float]:
    """``count`` values evenly inside (lo, hi), away from the ends (cell centres of ``count`` equal cells)."""
    width = hi - lo
    return [lo + width * (j + 0.5) / count for j in range(count)]


def _grid_shape(count: int) -> tuple[int, int]:
    root = math.isqrt(count)
    for nx in range(root, 0, -1):
        if count % nx == 0:
            return count // nx, nx
    return count, 1  # pragma: no cover


def _diverse_spots(plant: Plant, count: int) -> list[tuple[float, float, float, float]]:
    """``count`` full-rotation spots, nearest the centre first, each differing from the chosen ones in x-y and in
    gamma where possible (the paper measured alpha and beta at different x, y and gamma)."""
    spots = [tilt_spot(plant, j) for j in range(len(_all_spots(plant)))]
    chosen: list[tuple[float, float, float, float]] = []
    while len(chosen) < count:

        def novelty(spot: tuple[float, float, float, float]) -> int:
            new_xy = all(math.hypot(spot[0] - c[0], spot[1] - c[1]) > 1e-6 for c in chosen)
            new_gamma = all(abs(spot[3] - c[3]) > 1e-6 for c in chosen)
            return int(new_xy) + int(new_gamma)

        remaining = [s for s in spots if s not in chosen]
        best = max(remaining, key=novelty)  # max keeps the first (nearest) among equals
        chosen.append(best)
    return chosen


def _all_spots(plant: Plant) -> list[object]:
    from magbot6d.workspace import full_rotation_poses

    return list(full_rotation_poses(plant))
