"""Part of the one guard (:func:`magbot6d.motion.guard.check_plan`): a quick *sufficient* test for a short chunk of
one MagBot, so that a closed-loop client sending 10 rows at a time (a learning environment) does not pay the
guard's fixed cost of some two hundred numpy calls per chunk.

:func:`passes_quickly` returns True only where every check of the guard passes, for every row and every mover;
where it returns False the guard runs its full checks, which decide and name the first violation. So no check is
skipped or loosened: each one here is the guard's own test or a stricter one.

- **every mover**: its footprint's extents inside the tile layout and its yaw within the rotation rule's
  +-10 deg (a mover beyond it on a rotation spot, or a layout with holes, goes to the full checks); flat at the
  flight height (so within the flight range and tilt); the velocity and acceleration limits and the steps between
  rows (position, velocity, acceleration against the velocity, acceleration and jerk limits) with the guard's
  bounds;
- **the MagBot**: its movers flat at the flight height, their distance inside the mechanism's range by 1 nm (the
  z range is this range), the tilts their yaw offsets make and the platform gamma inside the mechanism's limits by
  1 nrad (the forward kinematics' own formulas: tilt = gear ratio x wrapped yaw offset from the movers' heading);
- **the pair**: the two movers' centres at least a footprint's circumscribed diameter apart, so their footprints
  cannot overlap (the guard's exact test asks only that they do not).

Every comparison is the guard's, made stricter by :data:`_INSIDE`. It applies to a plan of two movers, the one
MagBot on them riding in every row, without a platform column and without a start check; anything else goes to
the full checks at once.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.plan import Plan
from magbot6d.geometry import Plant
from magbot6d.motion.timing import MotionLimits

FloatArray = NDArray[np.float64]

QUICK_ROWS = 64
"""Plans up to this many rows are tried here first (the full checks are as fast per row on longer ones)."""
_INSIDE = 1e-9
"""How far inside every bound the quick test asks a row to be: m or rad on positions and angles, relative on rates
and steps (the guard's own tolerances are 1e-12 and 1e-9 absolute: this keeps round-off clear of them)."""


def passes_quickly(
    plan: Plan,
    plant: Plant,
    limits: MotionLimits,
    previous: tuple[FloatArray, FloatArray, FloatArray] | None,
    period: float,
    *,
    limit_slack: float,
    step_slack: float,
    abs_slack: float,
    coupling_tolerance: float,
) -> bool:
    """True if ``plan`` certainly passes every check of the guard (see the module docstring); False: not known.

    On plain floats (a 10-row chunk is a few hundred numbers: Python arithmetic on them costs less than the numpy
    calls the full checks make); every comparison is the guard's, made stricter by :data:`_INSIDE` (relative on the
    rates and steps) so that a last-bit difference between this arithmetic and numpy's cannot pass a row the full
    checks would refuse.
    """
    n = len(plan)
    if n == 0 or n > QUICK_ROWS or plan.mover_count != 2 or plan.platform is not None or period <= 0.0:
        return False
    if plan.magbots.shape != (1, 2) or tuple(plan.magbots[0]) != (0, 1) or not plan.coupled.all():
        return False
    if plant.tiles.holes:
        return False
    spec, geometry = plant.mover, plant.platform
    rows: list[list[list[list[float]]]] = [plan.position.tolist(), plan.velocity.tolist(), plan.acceleration.tolist()]
    if previous is not None:
        rows = [[p.tolist(), *r] for p, r in zip(previous, rows, strict=True)]
    pos, vel, acc = rows
    first = 0 if previous is None else 1
    hx, hy = 0.5 * spec.size_x, 0.5 * spec.size_y
    width, depth = plant.tiles.width - _INSIDE, plant.tiles.depth - _INSIDE
    yaw_max = spec.yaw_max_anywhere - _INSIDE
    fh, tol = geometry.flight_height, coupling_tolerance - _INSIDE
    d_lo, d_hi = geometry.mover_distance_min + _INSIDE, geometry.mover_distance_max - _INSIDE
    apart = math.hypot(spec.size_x, spec.size_y) + _INSIDE
    tilt = (geometry.alpha_max - _INSIDE, geometry.beta_max - _INSIDE)
    gears = (geometry.gear_ratio_alpha, geometry.gear_ratio_beta)
    g_max = geometry.gamma_max - _INSIDE
    strict = 1.0 - _INSIDE
    up = (1.0 + limit_slack) * strict
    v_max, a_max = limits.velocity * up + abs_slack, limits.acceleration * up + abs_slack
    w_max, wa_max = limits.yaw_velocity * up + abs_slack, limits.yaw_acceleration * up + abs_slack
    two_pi = 2.0 * math.pi
    for i in range(first, len(pos)):
        row, rate, accel = pos[i], vel[i], acc[i]
        for (x, y, z, a, b, g), (vx, vy, _, _, _, vg), (ax, ay, _, _, _, ag) in zip(row, rate, accel, strict=True):
            # tiles (the footprint's extents inside the layout), the rotation rule without its spots
            wrapped = (g + math.pi) % two_pi - math.pi
            c, s = abs(math.cos(g)), abs(math.sin(g))
            ex, ey = c * hx + s * hy, s * hx + c * hy
            if not (ex + _INSIDE <= x <= width - ex and ey + _INSIDE <= y <= depth - ey and abs(wrapped) <= yaw_max):
                return False
            # flat at the flight height (inside the mover's flight range and tilt: checked as well)
            if not (abs(z - fh) <= tol and abs(a) <= tol and abs(b) <= tol):
                return False
            if not spec.flight_height_min <= z <= spec.flight_height_max or tol > spec.tilt_max:
                return False  # (flat within tol is within the mover's tilt range only while tol is below it)
            if math.hypot(vx, vy) > v_max or math.hypot(ax, ay) > a_max or abs(vg) > w_max or abs(ag) > wa_max:
                return False
        (x1, y1, _, _, _, g1), (x2, y2, _, _, _, g2) = row
        dx, dy = x2 - x1, y2 - y1
        distance = math.hypot(dx, dy)
        if not (d_lo <= distance <= d_hi and distance >= apart):
            return False
        heading = math.atan2(dy, dx)
        gamma = heading + round((g1 - heading) / two_pi) * two_pi  # the forward kinematics' platform gamma
        if abs(gamma) > g_max:
            return False
        for yaw, gear, bound in ((g1, gears[0], tilt[0]), (g2, gears[1], tilt[1])):
            if abs((gamma - yaw + math.pi) % two_pi - math.pi) * gear > bound:
                return False
    if len(pos) < 2:
        return True
    slack = (1.0 + step_slack) * strict
    xy = [r * period * slack + abs_slack for r in (limits.velocity, limits.acceleration, limits.jerk)]
    yw = [r * period * slack + abs_slack for r in (limits.yaw_velocity, limits.yaw_acceleration, limits.yaw_jerk)]
    for q, signal in enumerate(rows):
        for i in range(1, len(signal)):
            for now, before in zip(signal[i], signal[i - 1], strict=True):
                if math.hypot(now[0] - before[0], now[1] - before[1]) > xy[q] or abs(now[5] - before[5]) > yw[q]:
                    return False
                if q == 0 and (
                    abs(now[2] - before[2]) > xy[0] or max(abs(now[3] - before[3]), abs(now[4] - before[4])) > yw[0]
                ):
                    return False
    return True


def steps_pass(
    pos: FloatArray,
    vel: FloatArray,
    acc: FloatArray,
    limits: MotionLimits,
    period: float,
    step_slack: float,
    abs_slack: float,
) -> bool:
    """True when every step check of the guard passes: the same values against the same bounds (the same
    arithmetic, so exactly the same verdict), with the three signals in one array."""
    delta = np.diff(np.stack((pos, vel, acc)), axis=1)
    slack = 1.0 + step_slack
    xy = np.array([limits.velocity, limits.acceleration, limits.jerk]) * period * slack + abs_slack
    yaw = np.array([limits.yaw_velocity, limits.yaw_acceleration, limits.yaw_jerk]) * period * slack + abs_slack
    if (np.hypot(delta[..., 0], delta[..., 1]) > xy[:, None, None]).any():
        return False
    if (np.abs(delta[..., 5]) > yaw[:, None, None]).any():
        return False
    step = delta[0]
    return not ((np.abs(step[..., 2]) > xy[0]).any() or (np.abs(step[..., 3:5]) > yaw[0]).any())


def pass_quickly_batch(
    position: FloatArray,
    velocity: FloatArray,
    acceleration: FloatArray,
    previous: FloatArray,
    plant: Plant,
    limits: MotionLimits,
    period: float,
    *,
    limit_slack: float,
    step_slack: float,
    abs_slack: float,
    coupling_tolerance: float,
) -> NDArray[np.bool_]:
    """(E,) :func:`passes_quickly` for E chunks at once, vectorised over all their rows (a vectorised environment's
    step): ``position``, ``velocity``, ``acceleration`` (E, n, 2, 6), the rows of each chunk of one MagBot on movers
    0 and 1 riding in every row; ``previous`` (E, 3, 2, 6), the position, velocity and acceleration of the row
    sent before each. The same comparisons with the same bounds made stricter by :data:`_INSIDE` (so that NumPy's
    last bits cannot pass what the guard refuses); True only where every check of the guard passes; False: not
    known (the full checks decide)."""
    e, n = position.shape[0], position.shape[1]
    if e == 0 or n == 0 or n > QUICK_ROWS or position.shape[2:] != (2, 6) or period <= 0.0 or plant.tiles.holes:
        return np.zeros(e, dtype=bool)
    spec, geometry = plant.mover, plant.platform
    tol = coupling_tolerance - _INSIDE
    if tol > spec.tilt_max or not spec.flight_height_min <= geometry.flight_height <= spec.flight_height_max:
        return np.zeros(e, dtype=bool)
    pos, vel, acc = position, velocity, acceleration
    hx, hy = 0.5 * spec.size_x, 0.5 * spec.size_y
    x, y, z, g = pos[..., 0], pos[..., 1], pos[..., 2], pos[..., 5]
    c, s = np.abs(np.cos(g)), np.abs(np.sin(g))
    ex, ey = c * hx + s * hy, s * hx + c * hy
    two_pi = 2.0 * np.pi
    ok = (ex + _INSIDE <= x) & (x <= plant.tiles.width - _INSIDE - ex)
    ok &= (ey + _INSIDE <= y) & (y <= plant.tiles.depth - _INSIDE - ey)
    ok &= np.abs((g + np.pi) % two_pi - np.pi) <= spec.yaw_max_anywhere - _INSIDE
    # flat at the flight height (within the mover's flight range and tilt: checked above for the flight height)
    ok &= np.abs(z - geometry.flight_height) <= tol
    ok &= (np.abs(pos[..., 3]) <= tol) & (np.abs(pos[..., 4]) <= tol)
    ok &= (spec.flight_height_min <= z) & (z <= spec.flight_height_max)
    up = (1.0 + limit_slack) * (1.0 - _INSIDE)
    ok &= np.hypot(vel[..., 0], vel[..., 1]) <= limits.velocity * up + abs_slack
    ok &= np.hypot(acc[..., 0], acc[..., 1]) <= limits.acceleration * up + abs_slack
    ok &= np.abs(vel[..., 5]) <= limits.yaw_velocity * up + abs_slack
    ok &= np.abs(acc[..., 5]) <= limits.yaw_acceleration * up + abs_slack
    good = ok.all(axis=(1, 2))
    # the MagBot: its movers' distance, the platform gamma and the tilts of the yaw offsets
    dx, dy = x[..., 1] - x[..., 0], y[..., 1] - y[..., 0]
    distance = np.hypot(dx, dy)
    mech = (distance >= geometry.mover_distance_min + _INSIDE) & (distance <= geometry.mover_distance_max - _INSIDE)
    mech &= distance >= math.hypot(spec.size_x, spec.size_y) + _INSIDE
    heading = np.arctan2(dy, dx)
    gamma = heading + np.round((g[..., 0] - heading) / two_pi) * two_pi
    mech &= np.abs(gamma) <= geometry.gamma_max - _INSIDE
    for k, (gear, bound) in enumerate(
        ((geometry.gear_ratio_alpha, geometry.alpha_max), (geometry.gear_ratio_beta, geometry.beta_max))
    ):
        mech &= np.abs((gamma - g[..., k] + np.pi) % two_pi - np.pi) * gear <= bound - _INSIDE
    good &= mech.all(axis=1)
    # the steps between rows, the row before each chunk included
    signals = np.empty((3, e, n + 1, 2, 6))
    signals[:, :, 0] = np.moveaxis(previous, 1, 0)
    signals[0, :, 1:], signals[1, :, 1:], signals[2, :, 1:] = pos, vel, acc
    delta = np.diff(signals, axis=2)
    slack = (1.0 + step_slack) * (1.0 - _INSIDE)
    rates = np.array(
        [
            [limits.velocity, limits.acceleration, limits.jerk],
            [limits.yaw_velocity, limits.yaw_acceleration, limits.yaw_jerk],
        ]
    )
    bounds = rates * period * slack + abs_slack
    xy, yaw = bounds[0][:, None, None, None], bounds[1][:, None, None, None]
    steps = (np.hypot(delta[..., 0], delta[..., 1]) <= xy) & (np.abs(delta[..., 5]) <= yaw)
    good &= steps.all(axis=(0, 2, 3))
    first = delta[0]
    flat = (np.abs(first[..., 2]) <= bounds[0, 0]) & (np.abs(first[..., 3:5]).max(axis=-1) <= bounds[1, 0])
    good &= flat.all(axis=(1, 2))
    return np.asarray(good, dtype=bool)


def passes_quickly_cell(
    plan: Plan,
    plant: Plant,
    limits: MotionLimits,
    previous: tuple[FloatArray, FloatArray, FloatArray] | None,
    period: float,
    *,
    limit_slack: float,
    step_slack: float,
    abs_slack: float,
    coupling_tolerance: float,
) -> bool:
    """:func:`passes_quickly` for a short chunk of M >= 2 MagBots, MagBot ``b`` on movers ``2b``, ``2b + 1`` riding in
    every row (a multi-MagBot environment's step): True only where every check of the guard passes.

    Each MagBot's movers take the one-MagBot checks (:func:`pass_quickly_batch`, which also keeps its own two movers
    from overlapping); between MagBots, the **clearance** by capsules: every footprint of a MagBot's movers, and so
    the hull of them that the guard checks as the riding MagBot's footprint, lies within ``r`` (half a footprint's
    diagonal) of the segment between its mover centres, so two MagBots whose segments are at least
    ``2 r + Plant.mover_clearance`` apart (by :data:`_INSIDE` more) keep the clearance between all their bodies:
    movers, footprints, both ways.
    """
    n, k = len(plan), plan.mover_count
    m = k // 2
    if m < 2 or k != 2 * m or n == 0 or n > QUICK_ROWS or plan.platform is not None or period <= 0.0:
        return False
    if plan.magbots.shape != (m, 2) or (plan.magbots != np.arange(k).reshape(m, 2)).any() or not plan.coupled.all():
        return False
    if plant.tiles.holes:
        return False

    def per_magbot(rows: FloatArray) -> FloatArray:  # (n, K, 6) -> (M, n, 2, 6)
        return np.ascontiguousarray(rows.reshape(rows.shape[0], m, 2, 6).transpose(1, 0, 2, 3))

    before = (
        np.stack(previous)
        if previous is not None
        else np.stack((plan.position[0], plan.velocity[0], plan.acceleration[0]))  # no step into the first row
    )
    ok = pass_quickly_batch(
        per_magbot(plan.position), per_magbot(plan.velocity), per_magbot(plan.acceleration),
        per_magbot(before), plant, limits, period,
        limit_slack=limit_slack, step_slack=step_slack, abs_slack=abs_slack, coupling_tolerance=coupling_tolerance,
    )  # fmt: skip
    if not ok.all():
        return False
    centres = plan.position[:, :, :2].reshape(n, m, 2, 2)
    need = math.hypot(plant.mover.size_x, plant.mover.size_y) + plant.mover_clearance + _INSIDE
    for a in range(m):
        for b in range(a + 1, m):
            if not bool((_segment_distance(centres[:, a], centres[:, b]) >= need).all()):
                return False
    return True


def _segment_distance(p: FloatArray, q: FloatArray) -> FloatArray:
    """(n,) distance between the segments p[i, 0]-p[i, 1] and q[i, 0]-q[i, 1] ((n, 2, 2) end points): 0 where they
    cross, else the smallest of the four end-point-to-segment distances (the exact distance of two segments that do
    not cross; collinear ones included)."""

    def cross(o: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
        return np.asarray((a[:, 0] - o[:, 0]) * (b[:, 1] - o[:, 1]) - (a[:, 1] - o[:, 1]) * (b[:, 0] - o[:, 0]))

    def to_segment(x: FloatArray, a: FloatArray, b: FloatArray) -> FloatArray:
        d = b - a
        length2 = (d * d).sum(axis=1)
        t = np.clip(((x - a) * d).sum(axis=1) / np.where(length2 > 0.0, length2, 1.0), 0.0, 1.0)
        return np.asarray(np.hypot(*(a + t[:, None] * d - x).T))

    p0, p1, q0, q1 = p[:, 0], p[:, 1], q[:, 0], q[:, 1]
    # a proper crossing (each segment's ends strictly on both sides of the other's line); where an end lies on the
    # other segment (touching, collinear overlap, or a crossing within round-off of an end) that end's distance is 0
    meet = (cross(p0, p1, q0) * cross(p0, p1, q1) < 0.0) & (cross(q0, q1, p0) * cross(q0, q1, p1) < 0.0)
    gap = np.minimum(
        np.minimum(to_segment(p0, q0, q1), to_segment(p1, q0, q1)),
        np.minimum(to_segment(q0, p0, p1), to_segment(q1, p0, p1)),
    )
    return np.asarray(np.where(meet, 0.0, gap))
