"""The one guard (``check_plan``) against an independent, slow, scalar reference validator.

The reference below checks a plan row by row with the package's scalar code (``check_movers_on_plant`` and
``check_mover_on_tiles``, scalar forward kinematics, ``check_platform_limits``) and its own pure-Python geometry
for the footprints (a monotone-chain convex hull, segment distances and edge crossings, no separating-axis
shortcut; checked against ``workspace.footprint_distance`` and dense boundary sampling below). The guard must
raise iff the reference finds a violation, in the same row, with a limit and movers the reference found in that
row; a plan that passes must report the reference's smallest clearance, where it occurs and between which.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from magbot6d.cell import BackendState, Cell, Plan
from magbot6d.cell.footprints import RECTANGLE_SEGMENTS, hull_segments, polygon_gap, rectangle_corners
from magbot6d.cell.plan import derive
from magbot6d.errors import ConfigError, GuardViolation, OutOfWorkspace
from magbot6d.geometry import MoverSpec, Plant, TileLayout
from magbot6d.kinematics import Kinematics, check_platform_limits
from magbot6d.motion.guard import LIMIT_SLACK, STEP_SLACK, PlanCheck, check_plan
from magbot6d.motion.timing import MotionLimits
from magbot6d.rotations import wrap_angle
from magbot6d.workspace import check_mover_on_tiles, check_movers_on_plant, footprint_corners, footprint_distance

DT = 0.001
EPS = 1e-9  # the guard's slack on lengths (footprints, flight height, tilt), m or rad
COUPLING_TOL = 1e-6  # movers of a riding MagBot flat at the flight height (round-off of the kinematics)
BIG = Plant(tiles=TileLayout(6, 4), name="big")  # 1.44 m x 0.96 m
Point = tuple[float, float]


# ============================================================================================== reference geometry
def _cross(o: Point, a: Point, b: Point) -> float:
    return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])


def ref_hull(points: list[Point]) -> list[Point]:
    """Convex hull, counter-clockwise, without collinear points (Andrew's monotone chain)."""
    pts = sorted(set(points))
    if len(pts) <= 2:
        return pts
    lower: list[Point] = []
    for p in pts:
        while len(lower) >= 2 and _cross(lower[-2], lower[-1], p) <= 0.0:
            lower.pop()
        lower.append(p)
    upper: list[Point] = []
    for p in reversed(pts):
        while len(upper) >= 2 and _cross(upper[-2], upper[-1], p) <= 0.0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _point_segment(p: Point, a: Point, b: Point) -> float:
    ex, ey = b[0] - a[0], b[1] - a[1]
    sq = ex * ex + ey * ey
    t = 0.0 if sq == 0.0 else max(0.0, min(1.0, ((p[0] - a[0]) * ex + (p[1] - a[1]) * ey) / sq))
    return math.hypot(p[0] - a[0] - t * ex, p[1] - a[1] - t * ey)


def _segments_cross(a: Point, b: Point, c: Point, d: Point) -> bool:
    d1, d2 = _cross(c, d, a), _cross(c, d, b)
    d3, d4 = _cross(a, b, c), _cross(a, b, d)
    return ((d1 > 0.0) != (d2 > 0.0)) and ((d3 > 0.0) != (d4 > 0.0))


def _inside(p: Point, hull: list[Point]) -> bool:
    return all(_cross(hull[i], hull[(i + 1) % len(hull)], p) >= 0.0 for i in range(len(hull)))


def _edges(hull: list[Point]) -> list[tuple[Point, Point]]:
    return [(hull[i], hull[(i + 1) % len(hull)]) for i in range(len(hull))]


def ref_depth(hp: list[Point], hq: list[Point]) -> float:
    """Penetration depth of two overlapping convex polygons: the smallest projection overlap over edge normals."""
    best = math.inf
    for a, b in _edges(hp) + _edges(hq):
        nx, ny = a[1] - b[1], b[0] - a[0]
        length = math.hypot(nx, ny)
        nx, ny = nx / length, ny / length
        pp = [x * nx + y * ny for x, y in hp]
        qq = [x * nx + y * ny for x, y in hq]
        best = min(best, max(pp) - min(qq), max(qq) - min(pp))  # the shorter way out along this axis
    return best


def ref_gap(p: list[Point], q: list[Point]) -> float:
    """Signed gap of the convex hulls of two point sets: distance apart, minus the penetration depth overlapping."""
    hp, hq = ref_hull(p), ref_hull(q)
    ep, eq = _edges(hp), _edges(hq)
    overlap = _inside(hp[0], hq) or _inside(hq[0], hp) or any(_segments_cross(*e, *f) for e in ep for f in eq)
    if overlap:
        return -ref_depth(hp, hq)
    return min(
        min(_point_segment(v, *e) for v in hp for e in eq),
        min(_point_segment(v, *e) for v in hq for e in ep),
    )


def _corners(x: float, y: float, g: float, spec: MoverSpec) -> list[Point]:
    """A footprint's corners, counter-clockwise (plain floats)."""
    c, s = math.cos(g), math.sin(g)
    hx, hy = 0.5 * spec.size_x, 0.5 * spec.size_y
    return [(x + c * u - s * v, y + s * u + c * v) for u, v in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy))]


def test_reference_corners_are_the_packages() -> None:
    spec = MoverSpec(size_x=0.1, size_y=0.2)
    np.testing.assert_allclose(_corners(0.3, 0.2, 0.7, spec), footprint_corners((0.3, 0.2, 0.7), spec), atol=1e-15)


# ============================================================================================== reference validator
@dataclass
class Ref:
    """The reference's verdict: the first row with a violation and every (limit, movers) found in it, or, for a
    plan that passes, the smallest clearance between two different bodies, its row and the gaps per row."""

    row: int | None = None
    found: set[tuple[str, tuple[int, ...]]] = field(default_factory=set)
    min_gap: float = math.inf
    min_rows: list[int] = field(default_factory=list)
    min_between: set[tuple[str, str]] = field(default_factory=set)
    gaps: dict[int, float] = field(default_factory=dict)


def reference_check(
    plan: Plan,
    cell: Cell,
    limits: MotionLimits | None = None,
    previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> Ref:
    """Check ``plan`` row by row with scalar code (the module docstring); stop after the first violating row."""
    plant = cell.plant
    spec, geo = plant.mover, plant.platform
    lim = MotionLimits.from_plant(plant) if limits is None else limits
    kin = Kinematics(geo)
    n, k = len(plan), plan.mover_count
    dt = plan.period
    pairs = [(int(a), int(b)) for a, b in plan.magbots.tolist()]
    own = {frozenset(p) for p in pairs}
    clearance = plant.mover_clearance
    pair_limit = "mover overlap" if clearance == 0.0 else "mover clearance"
    pos, vel, acc = (np.asarray(a, dtype=float).tolist() for a in (plan.position, plan.velocity, plan.acceleration))
    coupled = plan.coupled.tolist()
    targets = None if plan.platform is None else plan.platform.tolist()
    result = Ref()

    def rate(value: float, bound: float) -> bool:
        return value > bound * (1.0 + LIMIT_SLACK) + EPS

    def step(value: float, bound: float) -> bool:
        return value > bound * dt * (1.0 + STEP_SLACK) + EPS

    radius = spec.half_diagonal

    def needed(ca: tuple[float, float], ra: float, cb: tuple[float, float], rb: float, need: float) -> bool:
        """Whether the exact gap matters: the bounding circles' gap is a lower bound on it (pruning only)."""
        lower = math.hypot(cb[0] - ca[0], cb[1] - ca[1]) - ra - rb
        return lower <= need + 1e-6 or lower <= min(result.min_gap, min(gaps)[0] if gaps else math.inf) + 1e-6

    for i in range(n):
        found: set[tuple[str, tuple[int, ...]]] = set()
        gaps: list[tuple[float, str, str]] = []
        row = pos[i]
        corners = [_corners(row[j][0], row[j][1], row[j][5], spec) for j in range(k)]
        centre = [(row[j][0], row[j][1]) for j in range(k)]
        for j in range(k):
            x, y, z, a, b, g = row[j]
            name = f"mover{j + 1}"
            try:
                check_movers_on_plant((x, y, g), (x, y, g), plant)  # the scalar fast path
            except OutOfWorkspace:
                try:
                    check_mover_on_tiles(name, (x, y, g), plant)  # for the mover's own name in the limit
                except OutOfWorkspace as exc:
                    found.add((exc.limit, (j,)))
                else:
                    raise AssertionError("check_movers_on_plant and check_mover_on_tiles disagree") from None
            if not spec.flight_height_min - EPS <= z <= spec.flight_height_max + EPS:
                found.add((f"{name} flight height", (j,)))
            if max(abs(a), abs(b)) > spec.tilt_max + EPS:
                found.add((f"{name} tilt", (j,)))
            v, ac = vel[i][j], acc[i][j]
            for label, value, bound in (
                ("velocity", math.hypot(v[0], v[1]), lim.velocity),
                ("acceleration", math.hypot(ac[0], ac[1]), lim.acceleration),
                ("yaw velocity", abs(v[5]), lim.yaw_velocity),
                ("yaw acceleration", abs(ac[5]), lim.yaw_acceleration),
            ):
                if rate(value, bound):
                    found.add((f"{name} {label}", (j,)))
            before = None
            if i > 0:
                before = (pos[i - 1][j], vel[i - 1][j], acc[i - 1][j])
            elif previous is not None:
                before = tuple(np.asarray(p, dtype=float)[j].tolist() for p in previous)  # type: ignore[assignment]
            if before is not None and dt > 0.0:
                dp, dv, da = (
                    [now - then for now, then in zip(sig[i][j], prior, strict=True)]
                    for sig, prior in zip((pos, vel, acc), before, strict=True)
                )
                for label, delta, xy_bound, yaw_bound in (
                    ("position", dp, lim.velocity, lim.yaw_velocity),
                    ("velocity", dv, lim.acceleration, lim.yaw_acceleration),
                    ("acceleration", da, lim.jerk, lim.yaw_jerk),
                ):
                    if step(math.hypot(delta[0], delta[1]), xy_bound):
                        found.add((f"{name} {label} step", (j,)))
                    if step(abs(delta[5]), yaw_bound):
                        found.add((f"{name} yaw {label} step", (j,)))
                if step(abs(dp[2]), lim.velocity):
                    found.add((f"{name} z step", (j,)))
                if step(max(abs(dp[3]), abs(dp[4])), lim.yaw_velocity):
                    found.add((f"{name} tilt step", (j,)))
        # every pair of movers
        for a in range(k):
            for b in range(a + 1, k):
                if not needed(centre[a], radius, centre[b], radius, clearance):
                    continue
                gap = ref_gap(corners[a], corners[b])  # test_polygon_gap_*: equal to workspace.footprint_distance
                if frozenset((a, b)) in own:
                    if gap < -EPS:
                        found.add(("mover overlap", (a, b)))
                    continue
                if gap < clearance - EPS:
                    found.add((pair_limit, (a, b)))
                gaps.append((gap, f"mover{a + 1}", f"mover{b + 1}"))
        # riding MagBots: their hull against the other movers and the other riding MagBots
        riding = [m for m in range(len(pairs)) if coupled[i][m]]
        circle = {}
        for m in riding:
            a, b = pairs[m]
            mid = (0.5 * (centre[a][0] + centre[b][0]), 0.5 * (centre[a][1] + centre[b][1]))
            circle[m] = (mid, 0.5 * math.dist(centre[a], centre[b]) + radius)
        for m in riding:
            a, b = pairs[m]
            hull = corners[a] + corners[b]
            for j in range(k):
                if j in (a, b) or not needed(*circle[m], centre[j], radius, clearance):
                    continue
                gap = ref_gap(hull, corners[j])
                if gap < clearance - EPS:
                    found.add((pair_limit, (a, b, j)))
                gaps.append((gap, f"MagBot {m}", f"mover{j + 1}"))
            for m2 in riding:
                if m2 <= m or not needed(*circle[m], *circle[m2], clearance):
                    continue
                c, d = pairs[m2]
                gap = ref_gap(hull, corners[c] + corners[d])
                if gap < clearance - EPS:
                    found.add((pair_limit, (a, b, c, d)))
                gaps.append((gap, f"MagBot {m}", f"MagBot {m2}"))
            # a valid MagBot pose
            pa, pb = row[a], row[b]
            flat = max(abs(pa[2] - geo.flight_height), abs(pb[2] - geo.flight_height), *map(abs, pa[3:5] + pb[3:5]))
            if flat > COUPLING_TOL:
                found.add((f"MagBot {m} movers flat", (a, b)))
            distance = math.hypot(pb[0] - pa[0], pb[1] - pa[1])
            if not geo.mover_distance_min - 1e-12 <= distance <= geo.mover_distance_max + 1e-12:
                found.add(("mover distance", (a, b)))
                continue
            try:
                fk = kin.forward((pa[0], pa[1], pa[5]), (pb[0], pb[1], pb[5]))
            except OutOfWorkspace as exc:
                found.add((exc.limit, (a, b)))
                continue
            if targets is not None and all(math.isfinite(v) for v in targets[i][m]):
                target = targets[i][m]
                try:
                    check_platform_limits(target, geo)
                except OutOfWorkspace as exc:
                    found.add((exc.limit, (a, b)))
                    continue
                dev = [abs(fk[r] - target[r]) for r in range(5)] + [abs(wrap_angle(fk[5] - target[5]))]
                if max(dev) > 10 * COUPLING_TOL:
                    found.add((f"MagBot {m} platform", (a, b)))
        if found:
            result.row, result.found = i, found
            return result
        if gaps:
            g = min(gaps)[0]
            result.gaps[i] = g
            if g < result.min_gap - 1e-12:
                result.min_gap, result.min_rows, result.min_between = g, [i], set()
            elif abs(g - result.min_gap) <= 1e-12:
                result.min_rows.append(i)
            if abs(g - result.min_gap) <= 1e-12:
                result.min_between |= {(s, t) for gap, s, t in gaps if abs(gap - result.min_gap) <= 1e-12}
    return result


def assert_agree(plan: Plan, cell: Cell, **kwargs: object) -> tuple[Ref, PlanCheck | GuardViolation]:
    """The guard and the reference agree on ``plan`` (see the module docstring); returns both verdicts."""
    ref = reference_check(plan, cell, **kwargs)  # type: ignore[arg-type]
    try:
        summary = check_plan(plan, cell, **kwargs)  # type: ignore[arg-type]
    except GuardViolation as err:
        assert ref.row is not None, f"the guard refused a plan the reference passes: {err}"
        assert err.time == plan.time[ref.row], (
            f"guard names t = {err.time}, the reference row {ref.row} (t = {plan.time[ref.row]}): {err} / {ref.found}"
        )
        assert (err.limit, err.movers) in ref.found, f"{err.limit} {err.movers} not in {ref.found}: {err}"
        return ref, err
    assert ref.row is None, f"the guard passed a plan the reference refuses at row {ref.row}: {ref.found}"
    if math.isinf(ref.min_gap):
        assert summary.min_clearance is None
    else:
        assert summary.min_clearance is not None and summary.min_clearance_time is not None
        assert summary.min_clearance == pytest.approx(ref.min_gap, abs=1e-9)
        row = round((summary.min_clearance_time - plan.time[0]) / plan.period) if len(plan) > 1 else 0
        assert summary.min_clearance_time == plan.time[row]
        assert ref.gaps.get(row, math.inf) == pytest.approx(ref.min_gap, abs=1e-9)  # the smallest gap is there
        assert summary.min_clearance_between in ref.min_between
    return ref, summary


# ============================================================================================== plan building
def make_plan(
    position: np.ndarray,
    *,
    magbots: tuple[tuple[int, int], ...] = (),
    coupled: np.ndarray | None = None,
    platform: np.ndarray | None = None,
    velocity: np.ndarray | None = None,
    acceleration: np.ndarray | None = None,
    t0: float = 0.0,
) -> Plan:
    """A plan at 1 kHz; velocity and acceleration by differences unless given."""
    n = position.shape[0]
    time = t0 + DT * np.arange(n)
    vel = derive(position, time) if velocity is None else velocity
    acc = derive(vel, time) if acceleration is None else acceleration
    pairs = np.array(magbots, dtype=np.intp).reshape(-1, 2)
    if coupled is None:
        coupled = np.ones((n, pairs.shape[0]), dtype=bool)
    return Plan(time, position, vel, acc, pairs, coupled, platform)


def ik(plant: Plant, pose: np.ndarray) -> np.ndarray:
    """(N, 2, 3) mover x, y, gamma of (N, 6) platform poses by the paper's inverse kinematics, unchecked (so a
    test can build poses outside the mechanism's limits)."""
    g = plant.platform
    rise = pose[:, 2] - g.flight_height - g.base_height - g.top_height
    half = g.base_offset_x + g.top_offset_x + np.sqrt(g.link_length**2 - rise**2)
    c, s = np.cos(pose[:, 5]), np.sin(pose[:, 5])
    out = np.empty((pose.shape[0], 2, 3))
    out[:, 0] = np.stack(
        [pose[:, 0] - half * c, pose[:, 1] - half * s, pose[:, 5] - pose[:, 3] / g.gear_ratio_alpha], 1
    )
    out[:, 1] = np.stack([pose[:, 0] + half * c, pose[:, 1] + half * s, pose[:, 5] - pose[:, 4] / g.gear_ratio_beta], 1)
    return out


def put_magbot(position: np.ndarray, plant: Plant, pair: tuple[int, int], pose: np.ndarray) -> None:
    """Write the movers of a MagBot at platform poses ``pose`` (N, 6) into ``position`` columns ``pair``."""
    movers = ik(plant, pose)
    for col, j in enumerate(pair):
        position[:, j, [0, 1, 5]] = movers[:, col]
        position[:, j, 2] = plant.platform.flight_height
        position[:, j, 3:5] = 0.0


def test_reference_ik_is_the_packages() -> None:
    pose = np.array([[0.6, 0.4, 0.23, 0.01, -0.02, 0.3], [0.5, 0.5, 0.27, -0.1, 0.1, -1.0]])
    np.testing.assert_allclose(ik(BIG, pose), Kinematics(BIG.platform).inverse_batch(pose), atol=1e-12)


def still(k: int, n: int, xy: list[tuple[float, float]], z: float = 0.001) -> np.ndarray:
    """(n, k, 6) movers standing at ``xy``."""
    pos = np.zeros((n, k, 6))
    pos[:, :, 2] = z
    for j, (x, y) in enumerate(xy):
        pos[:, j, 0], pos[:, j, 1] = x, y
    return pos


# ============================================================================================== random plans
SLOTS = [(0.33, 0.34), (0.87, 0.34), (0.33, 0.62), (0.87, 0.62)]  # footprints 125 mm apart in y, 385 mm in x
PLANT_HOLES = [frozenset(), frozenset(), frozenset({(4, 3)}), frozenset({(0, 0)})]


HOT = ["clearance", "clearance", "clearance", "mover", "rates", "magbot", "steps", "all"]


@st.composite
def random_cases(draw: st.DrawFn) -> tuple[Plan, Cell]:
    """Plans of 2-4 movers on a 5 x 4 tile plant: free movers swinging about slots, up to two MagBots riding
    (for a window of rows) on platform poses, perhaps a jump in one signal. One family of limits is "hot" (its
    amplitudes straddle the limits, the others stay inside): the footprints (movers swinging into each other and
    into the MagBots), the movers' own limits (tiles, holes, yaw rule, height, tilt), the rates, the MagBots'
    poses, the steps; or all at once. About a third of the plans pass; the others fail in any row."""
    unit = st.floats(0.0, 1.0)
    hot = draw(st.sampled_from(HOT))

    def is_hot(family: str) -> bool:
        return hot in (family, "all")

    k = draw(st.sampled_from([2, 3, 4, 4]))
    n = draw(st.integers(40, 300))
    plant = Plant(
        tiles=TileLayout(5, 4, holes=draw(st.sampled_from(PLANT_HOLES)) if is_hot("mover") else frozenset()),
        mover_clearance=draw(st.sampled_from([0.0, 0.005, 0.03])),
    )

    def swing(amplitude: float) -> tuple[float, float]:
        """(amplitude, omega) of a sine within the speed and acceleration limits unless the rates are hot (per
        axis 0.6 m/s and 6.5 m/s^2, leaving 0.6 m/s for a drift)."""
        a = amplitude * draw(unit)
        w_max = 14.0 if is_hot("rates") else min(14.0, 0.6 / max(a, 1e-9), math.sqrt(6.5 / max(a, 1e-9)))
        return a, 1.0 + (w_max - 1.0) * draw(unit)

    magbot_count = draw(st.integers(0, k // 2))
    order = draw(st.permutations(list(range(k))))
    pairs = tuple((order[2 * m], order[2 * m + 1]) for m in range(magbot_count))
    t = DT * np.arange(n)
    pos = np.zeros((n, k, 6))
    coupled = np.zeros((n, magbot_count), dtype=bool)
    platform = np.full((n, magbot_count, 6), np.nan)
    with_platform = draw(st.booleans())
    corrupt = draw(st.sampled_from([None, None, 0.0002, 0.003])) if is_hot("magbot") else None
    used_slots = {0: [0, 1], 1: [2, 3]}
    free_slots = [s for s in range(4) if all(s not in used_slots[m] for m in range(magbot_count))]
    for m, pair in enumerate(pairs):
        (x0, y0), (x1, _) = SLOTS[used_slots[m][0]], SLOTS[used_slots[m][1]]
        phase = [2 * math.pi * draw(unit) for _ in range(6)]
        (ax, w), (ay, _) = swing(0.15), swing(0.15)
        tilt = 0.03 if is_hot("magbot") else 0.008
        pose = np.zeros((n, 6))
        pose[:, 0] = 0.5 * (x0 + x1) + ax * np.sin(w * t + phase[0])
        pose[:, 1] = y0 + ay * np.sin(w * t + phase[1])
        if is_hot("magbot"):  # 188-283 mm: through both ends of the mechanism's 205-280 mm
            pose[:, 2] = 0.2 + 0.071 * draw(unit) + 0.012 * draw(unit) * np.sin(w * t + phase[2])
        else:
            pose[:, 2] = 0.215 + 0.05 * draw(unit) + 0.005 * draw(unit) * np.sin(w * t + phase[2])
        pose[:, 3] = tilt * draw(unit) * np.sin(w * t + phase[3])
        pose[:, 4] = tilt * draw(unit) * np.sin(w * t + phase[4])
        pose[:, 5] = 0.06 * (draw(unit) - 0.5) + 0.05 * draw(unit) * np.sin(w * t + phase[5])
        put_magbot(pos, plant, pair, pose)
        lo = draw(st.integers(0, n - 1))
        hi = draw(st.integers(lo + 1, n))
        coupled[lo:hi, m] = True
        if with_platform:
            platform[lo:hi, m] = pose[lo:hi]
            if corrupt is not None and m == 0:
                platform[draw(st.integers(lo, hi - 1)) :, m, 0] += corrupt
            # no set pose outside the mechanism (those rows are checked by the movers alone): one would hide an
            # earlier deviation (test_coupling_deviation_hidden_by_a_later_target_out_of_limits)
            platform[(pose[:, 2] < 0.205) | (pose[:, 2] > 0.280), m] = np.nan
    free = [j for j in range(k) if all(j not in p for p in pairs)]
    for j, slot in zip(free, free_slots, strict=False):
        cx, cy = SLOTS[slot]
        if is_hot("clearance"):  # anywhere along its row: above a MagBot's movers or between them
            cx += 0.2 * (2.0 * draw(unit) - 1.0)
        phase = [2 * math.pi * draw(unit) for _ in range(6)]
        reach = 0.3 if is_hot("clearance") else 0.08
        (ax, w), (ay, _) = swing(reach), swing(reach)
        drift = 0.6 * (2.0 * draw(unit) - 1.0) if is_hot("clearance") else 0.0, 0.6 * (2.0 * draw(unit) - 1.0)
        pos[:, j, 0] = cx + drift[0] * t + ax * np.sin(w * t + phase[0])
        pos[:, j, 1] = cy + drift[1] * t * is_hot("clearance") + ay * np.sin(w * t + phase[1])
        if is_hot("mover"):
            pos[:, j, 2] = 0.003 + 0.0025 * draw(unit) * np.sin(w * t + phase[2])
            pos[:, j, 3] = 0.1 * draw(unit) * np.sin(w * t + phase[3])
            pos[:, j, 4] = 0.1 * draw(unit) * np.cos(w * t + phase[4])
            pos[:, j, 5] = draw(st.sampled_from([0.0, 0.1])) + 0.2 * draw(unit) * np.sin(w * t + phase[5])
        else:
            pos[:, j, 2] = 0.003 + 0.0015 * draw(unit) * np.sin(w * t + phase[2])
            pos[:, j, 3] = 0.07 * draw(unit) * np.sin(w * t + phase[3])
            pos[:, j, 5] = 0.15 * draw(unit) * np.sin(w * t + phase[5])
    time = t + 0.5
    vel = derive(pos, time)
    acc = derive(vel, time)
    kind = draw(st.sampled_from(["none", "position", "velocity", "acceleration"])) if is_hot("steps") else "none"
    if kind != "none":
        signal, bound = {"position": (pos, 2.0 * DT), "velocity": (vel, 10.0 * DT), "acceleration": (acc, 200 * DT)}[
            kind
        ]
        row, j, axis = draw(st.integers(1, n - 1)), draw(st.integers(0, k - 1)), draw(st.sampled_from([0, 1]))
        signal[row:, j, axis] += (0.5 + 1.5 * draw(unit)) * bound * draw(st.sampled_from([-1.0, 1.0]))
    plan = Plan(time, pos, vel, acc, np.array(pairs, dtype=np.intp).reshape(-1, 2), coupled, platform)
    return plan, Cell(plant, k, pairs, name="random")


@settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(random_cases())
def test_guard_agrees_with_the_reference_on_random_plans(case: tuple[Plan, Cell]) -> None:
    plan, cell = case
    assert_agree(plan, cell)


# ============================================================================================== (a) the case
def _corner_pass(delta: float, clearance: float = 0.005) -> tuple[Plan, Cell]:
    """4 movers, 2 s at 1 kHz: mover1 stands, mover2 slides diagonally past mover1's corner; ``delta`` > 0: their
    corners overlap by up to ``delta`` for about 2 delta / 0.5 m/s, centred between the rows at 1.000 and 1.001 s
    (2 rows); a MagBot on movers 3 and 4 rides at the far end of the plant."""
    n = 2001
    t = DT * np.arange(n)
    plant = replace(BIG, mover_clearance=clearance)
    pos = still(4, n, [(0.4, 0.3)])
    side = plant.mover.size_x
    s = 0.25 * np.sin(2.0 * (t - 1.0005))  # 0.5 m/s along each axis as they pass
    pos[:, 1, 0] = 0.4 + side - delta + s
    pos[:, 1, 1] = 0.3 + side - delta - s
    pose = np.tile([1.15, 0.6, 0.24, 0.0, 0.0, 0.0], (n, 1))
    pose[:, 1] += 0.05 * np.sin(1.5 * t)
    put_magbot(pos, plant, (2, 3), pose)
    platform = pose[:, None, :].copy()
    plan = make_plan(pos, magbots=((2, 3),), platform=platform)
    return plan, Cell(plant, 4, ((2, 3),), name="corner")


def test_corners_overlapping_for_two_ms_are_refused_at_that_time() -> None:
    plan, cell = _corner_pass(0.0006, clearance=0.0)
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell)
    err = info.value
    assert err.limit == "mover overlap" and err.movers == (0, 1)
    assert err.time == pytest.approx(1.000, abs=DT / 2)  # the first of the two overlapping rows
    assert err.value < 0.0 and err.bound == 0.0
    assert "mover1 and mover2" in str(err) and "t = 1.0000 s" in str(err)
    ref, _ = assert_agree(plan, cell)
    assert ref.row == 1000 and ref.found == {("mover overlap", (0, 1))}
    overlapping = [i for i in range(990, 1010) if footprint_distance(plan.position[i, 0, [0, 1, 5]],
                                                                     plan.position[i, 1, [0, 1, 5]]) < 0]  # fmt: skip
    assert overlapping == [1000, 1001]  # the plan is what it claims: 2 ms of overlap
    # with the plant's clearance the same pass is refused a little earlier, when the gap falls below 5 mm
    plan, cell = _corner_pass(0.0006)
    ref, err = assert_agree(plan, cell)
    assert isinstance(err, GuardViolation) and err.limit == "mover clearance" and err.movers == (0, 1)
    assert 0.98 < err.time < 1.0 and err.bound == 0.005


def test_the_same_pass_with_the_movers_apart_passes_with_the_exact_smallest_gap() -> None:
    plan, cell = _corner_pass(-0.010)
    _ref, summary = assert_agree(plan, cell)
    assert isinstance(summary, PlanCheck)
    assert summary.min_clearance_between == ("mover1", "mover2")
    # corner to corner: sqrt((10 + s)^2 + (10 - s)^2) mm, smallest at s = 0, i.e. at t = 1.0005 s between two rows
    s = 0.25 * math.sin(2.0 * 0.0005)
    assert summary.min_clearance == pytest.approx(math.hypot(0.010 + s, 0.010 - s), abs=1e-12)
    assert summary.min_clearance_time in (1.0, 1.001)
    assert (summary.rows, summary.movers, summary.magbots) == (2001, 4, 1)
    assert summary.duration == pytest.approx(2.0) and summary.derived == ()


# ============================================================================================== (b) a MagBot's hull
def _enter_between(coupled_until: float | None) -> tuple[Plan, Cell]:
    """A MagBot at z = 205 mm (movers 454 mm apart, 299 mm of free tiles between them) and a third mover that
    slides in between them from below (72 mm from either mover footprint), staying there from t = 1 s."""
    n = 1500
    t = DT * np.arange(n)
    pos = still(3, n, [(0.0, 0.0), (0.0, 0.0), (0.6, 0.13)])
    put_magbot(pos, BIG, (0, 1), np.tile([0.6, 0.55, 0.205, 0.0, 0.0, 0.0], (n, 1)))
    u = np.clip(t, 0.0, 1.0)
    pos[:, 2, 1] = 0.13 + 0.42 * (10 * u**3 - 15 * u**4 + 6 * u**5)  # smootherstep from y 130 to 550 mm
    coupled = np.ones((n, 1), dtype=bool)
    if coupled_until is not None:
        coupled[round(coupled_until / DT) :] = False
    return make_plan(pos, magbots=((0, 1),), coupled=coupled), Cell(BIG, 3, ((0, 1),))


def test_a_mover_between_the_movers_of_a_riding_magbot_is_refused() -> None:
    plan, cell = _enter_between(None)
    gaps = [footprint_distance(plan.position[-1, 2, [0, 1, 5]], plan.position[-1, j, [0, 1, 5]]) for j in (0, 1)]
    assert min(gaps) == pytest.approx(0.299 / 2 - 0.155 / 2, abs=1e-3)  # it touches neither mover
    _ref, err = assert_agree(plan, cell)
    assert isinstance(err, GuardViolation)
    assert err.limit == "mover clearance" and err.movers == (0, 1, 2) and "MagBot 0" in str(err)
    # the hull's lower edge is at 550 - 77.5 mm: the mover's upper edge comes within 5 mm of it at y = 390 mm
    y_enter = 0.55 - 0.0775 - 0.005 - 0.0775
    row = int(np.argmax(plan.position[:, 2, 1] > y_enter))
    assert err.time == pytest.approx(plan.time[row], abs=DT)


def test_a_mover_between_the_movers_of_a_magbot_that_does_not_ride_is_allowed() -> None:
    plan, cell = _enter_between(0.3)  # the MagBot stands (not carried) from t = 0.3 s, before the mover comes
    _, summary = assert_agree(plan, cell)
    assert isinstance(summary, PlanCheck)
    assert summary.min_clearance == pytest.approx(0.299 / 2 - 0.155 / 2, abs=1e-3)  # now between movers only
    # coupled again while the mover is inside: refused at that row
    coupled = np.array(plan.coupled)
    coupled[1200:] = True
    again = make_plan(np.array(plan.position), magbots=((0, 1),), coupled=coupled)
    _, err = assert_agree(again, cell)
    assert isinstance(err, GuardViolation) and err.time == pytest.approx(1.2) and err.movers == (0, 1, 2)


def test_the_cells_magbots_are_not_ignored() -> None:
    plan, cell = _enter_between(None)
    bare = Plan(
        plan.time, plan.position, plan.velocity, plan.acceleration, np.zeros((0, 2), np.intp), np.ones((len(plan), 0))
    )
    with pytest.raises((OutOfWorkspace, ConfigError)):
        check_plan(bare, cell)  # the cell says: MagBot 0 rides on movers 0 and 1


def _two_magbots(coupled_from: int) -> tuple[Plan, Cell]:
    """MagBot 0 stands steeply across (gamma 70 deg, tilted so that its movers' yaw is 0), MagBot 1 level across
    it: their footprints cross like an X while every mover stays clear of the other MagBot's footprint. MagBot 1
    rides from row ``coupled_from`` (its movers stand there before, uncoupled)."""
    n = 600
    s_a, s_b = BIG.platform.gear_ratio_alpha, BIG.platform.gear_ratio_beta
    gamma = math.radians(70.0)
    pos = still(4, n, [])
    put_magbot(pos, BIG, (0, 1), np.tile([0.6, 0.48, 0.205, gamma * s_a, gamma * s_b, gamma], (n, 1)))
    put_magbot(pos, BIG, (2, 3), np.tile([0.6, 0.48, 0.205, 0.0, 0.0, 0.0], (n, 1)))
    coupled = np.ones((n, 2), dtype=bool)
    coupled[:coupled_from, 1] = False
    return make_plan(pos, magbots=((0, 1), (2, 3)), coupled=coupled), Cell(BIG, 4, ((0, 1), (2, 3)))


def test_two_riding_magbots_footprints_crossing() -> None:
    plan, cell = _two_magbots(300)
    assert np.abs(plan.position[0, :, 5]).max() < 1e-9  # every mover at yaw 0
    ref, err = assert_agree(plan, cell)
    assert ref.row == 300 and ref.found == {("mover clearance", (0, 1, 2, 3))}  # the footprints, nothing else
    assert isinstance(err, GuardViolation) and err.limit == "mover clearance" and err.movers == (0, 1, 2, 3)
    assert err.time == pytest.approx(0.3) and err.value < 0.0
    assert "MagBot 0 and MagBot 1" in str(err)
    # MagBot 1 never riding: every mover keeps clear of MagBot 0, the plan passes
    _, summary = assert_agree(*_two_magbots(600))
    assert isinstance(summary, PlanCheck) and summary.min_clearance is not None
    assert 0.005 < summary.min_clearance < 0.02 and summary.min_clearance_between[0] == "MagBot 0"  # type: ignore[index]


def test_a_magbot_driving_into_a_standing_one() -> None:
    """MagBot 0 stands across the plant at 45 deg (movers on two tile centres, so their 45 deg yaw is allowed);
    MagBot 1 drives level towards it until they come too close."""
    n = 900
    t = DT * np.arange(n)
    g = BIG.platform
    d = 0.24 * math.sqrt(2.0)  # between the centres of tiles (1, 1) and (2, 2)
    z = math.sqrt(g.link_length**2 - (d / 2 - g.base_offset_x - g.top_offset_x) ** 2)
    z += g.flight_height + g.base_height + g.top_height
    pos = still(4, n, [])
    put_magbot(pos, BIG, (0, 1), np.tile([0.48, 0.48, z, 0.0, 0.0, math.pi / 4], (n, 1)))
    np.testing.assert_allclose(pos[0, :2, :2], [[0.36, 0.36], [0.6, 0.6]], atol=1e-9)
    pose = np.tile([1.1, 0.48, 0.205, 0.0, 0.0, 0.0], (n, 1))
    u = np.clip(t / 0.8, 0.0, 1.0)
    pose[:, 0] = 1.1 - 0.4 * (10 * u**3 - 15 * u**4 + 6 * u**5)
    put_magbot(pos, BIG, (2, 3), pose)
    plan = make_plan(pos, magbots=((0, 1), (2, 3)))
    _, err = assert_agree(plan, Cell(BIG, 4, ((0, 1), (2, 3))))
    assert isinstance(err, GuardViolation) and err.limit == "mover clearance"


# ============================================================================================== (c) every limit
def _one_mover(n: int, x: float = 0.6, y: float = 0.48) -> np.ndarray:
    return still(1, n, [(x, y)])


def _limit_case(name: str) -> tuple[Plan, Cell, str, float]:
    """A plan that breaks one limit first at a known time; (plan, cell, limit, time)."""
    n = 1000
    t = DT * np.arange(n)
    one = Cell(BIG, 1, ())
    if name == "velocity":  # speed 2.05 m/s at the peak: over the limit, each step within its 5 % slack
        t = t[:600]
        pos = _one_mover(600, 0.2)
        pos[:, 0, 0] = 0.2 + 2.05 / math.pi * (1 - np.cos(math.pi * t))
        vel = np.zeros_like(pos)
        vel[:, 0, 0] = 2.05 * np.sin(math.pi * t)  # 6.4 m/s^2 at most
        acc = np.zeros_like(pos)
        first = math.asin(2.0 * (1 + LIMIT_SLACK) / 2.05) / math.pi
        return make_plan(pos, velocity=vel, acceleration=acc), one, "mover1 velocity", first
    if name == "acceleration":
        pos = _one_mover(n)
        vel, acc = np.zeros_like(pos), np.zeros_like(pos)
        acc[:, 0, 1] = 10.3 * np.sin(math.pi * t)
        first = math.asin(10.0 * (1 + LIMIT_SLACK) / 10.3) / math.pi
        return make_plan(pos, velocity=vel, acceleration=acc), one, "mover1 acceleration", first
    if name == "jerk":  # the acceleration steps by 0.5 m/s^2 in one period: a jerk of 500 m/s^3 > 200
        pos = _one_mover(n)
        vel, acc = np.zeros_like(pos), np.zeros_like(pos)
        tau = np.clip(t - 0.4, 0.0, None)
        pos[:, 0, 0] += 0.25 * tau**2
        vel[:, 0, 0], acc[:, 0, 0] = 0.5 * tau, np.where(t >= 0.4 + DT / 2, 0.5, 0.0)
        return make_plan(pos, velocity=vel, acceleration=acc), one, "mover1 acceleration step", plan_time(0.401)
    if name == "yaw jerk":
        pos = _one_mover(n)
        vel, acc = np.zeros_like(pos), np.zeros_like(pos)
        acc[:, 0, 5] = np.where(t >= 0.2 + DT / 2, 1.0, 0.0)  # 1000 rad/s^3 > 160 pi
        return make_plan(pos, velocity=vel, acceleration=acc), one, "mover1 yaw acceleration step", plan_time(0.201)
    if name == "position step":
        pos = _one_mover(n)
        pos[700:, 0, 0] += 0.003  # 3 mm in one period (2.1 mm allowed)
        zero = np.zeros_like(pos)
        return make_plan(pos, velocity=zero, acceleration=zero), one, "mover1 position step", plan_time(0.7)
    if name == "velocity step":
        pos = _one_mover(n)
        vel, acc = np.zeros_like(pos), np.zeros_like(pos)
        vel[300:, 0, 1] = 0.02  # 20 mm/s in one period: 20 m/s^2 (10.5 allowed)
        return make_plan(pos, velocity=vel, acceleration=acc), one, "mover1 velocity step", plan_time(0.3)
    if name == "tile bounds":  # towards the left edge at up to 0.5 m/s: the footprint leaves x = 0
        pos = _one_mover(n, 0.3)
        pos[:, 0, 0] = 0.3 - 0.5 * (t - np.sin(2 * math.pi * t) / (2 * math.pi))
        first = float(t[np.argmax(pos[:, 0, 0] < 0.0775 - EPS)])
        return make_plan(pos), one, "mover1 tile bounds", first
    if name == "tile hole":
        plant = replace(BIG, tiles=TileLayout(6, 4, holes=frozenset({(3, 2)})))  # x 720-960, y 480-720 mm
        pos = _one_mover(n, 0.6, 0.3)
        pos[:, 0, 1] = 0.3 + 0.2 * t
        first = float(t[np.argmax(pos[:, 0, 1] + 0.0775 > 0.48 + EPS)])
        pos[:, 0, 0] = 0.6 + 0.05  # the footprint spans x 572.5-727.5 mm: 7.5 mm over the hole's column
        return make_plan(pos), Cell(plant, 1, ()), "mover1 tile hole", first
    if name == "yaw":  # away from a tile centre the yaw stops at 10 deg
        pos = _one_mover(n, 0.5, 0.4)
        pos[:, 0, 5] = math.radians(15.0) * t
        first = float(t[np.argmax(pos[:, 0, 5] > math.radians(10.0) + 1e-12)])
        return make_plan(pos), one, "mover1 yaw", first
    if name == "flight height":
        pos = _one_mover(n)
        pos[:, 0, 2] = 0.001 + 0.006 * t
        return make_plan(pos), one, "mover1 flight height", float(t[np.argmax(pos[:, 0, 2] > 0.005 + EPS)])
    if name == "tilt":
        pos = _one_mover(n)
        pos[:, 0, 4] = -math.radians(8.0) * t
        first = float(t[np.argmax(-pos[:, 0, 4] > math.radians(5.0) + EPS)])
        return make_plan(pos), one, "mover1 tilt", first
    if name == "mover distance":  # a riding MagBot whose movers part beyond the mechanism's 454.2 mm
        pos = still(2, n, [])
        pose = np.tile([0.6, 0.48, 0.24, 0.0, 0.0, 0.0], (n, 1))
        put_magbot(pos, BIG, (0, 1), pose)
        pos[:, 1, 0] += 0.1 * t  # mover2 drifts away in x
        d = np.hypot(*(pos[:, 1, :2] - pos[:, 0, :2]).T)
        first = float(t[np.argmax(d > BIG.platform.mover_distance_max + 1e-12)])
        return make_plan(pos, magbots=((0, 1),)), Cell(BIG, 2, ((0, 1),)), "mover distance", first
    if name == "platform tilt":  # alpha from 13 to 15 deg; mover1 stands on a tile centre, so its yaw may turn
        pos = still(2, n, [])
        pose = np.tile([0.6 + 0.2004, 0.6, 0.24, 0.0, 0.0, 0.0], (n, 1))
        pose[:, 3] = np.radians(13.0 + 2.0 * t)
        put_magbot(pos, BIG, (0, 1), pose)
        assert abs(pos[0, 0, 0] - 0.6) < 0.002 and abs(pos[0, 0, 1] - 0.6) < 0.002  # on a full-rotation spot
        first = float(t[np.argmax(pose[:, 3] > math.radians(14.0) + 1e-12)])
        return make_plan(pos, magbots=((0, 1),)), Cell(BIG, 2, ((0, 1),)), "platform alpha", first
    raise AssertionError(name)


def plan_time(t: float) -> float:
    return float(DT * round(t / DT))


LIMITS = [
    "velocity",
    "acceleration",
    "jerk",
    "yaw jerk",
    "position step",
    "velocity step",
    "tile bounds",
    "tile hole",
    "yaw",
    "flight height",
    "tilt",
    "mover distance",
    "platform tilt",
]


@pytest.mark.parametrize("name", LIMITS)
def test_every_limit_is_named_at_its_first_row(name: str) -> None:
    plan, cell, limit, first = _limit_case(name)
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell)
    err = info.value
    assert err.limit == limit, str(err)
    assert err.time == pytest.approx(first, abs=DT / 2), str(err)
    assert err.value is not None and err.bound is not None
    assert err.movers in {(0,), (0, 1)}
    assert_agree(plan, cell)
    # the plan up to the row before passes
    row = round(err.time / DT)
    if row >= 2:
        head = Plan(
            plan.time[:row], plan.position[:row], plan.velocity[:row], plan.acceleration[:row], plan.magbots,
            plan.coupled[:row], None if plan.platform is None else plan.platform[:row],
        )  # fmt: skip
        check_plan(head, cell)


def test_full_turn_on_a_tile_centre_is_allowed() -> None:
    n = 1000
    pos = _one_mover(n, 0.6, 0.36)  # tile (2, 1) centre
    pos[:, 0, 5] = 2 * math.pi * DT * np.arange(n)  # one turn per second: at the yaw-rate limit
    vel = np.zeros_like(pos)
    vel[:, 0, 5] = 2 * math.pi
    plan = make_plan(pos, velocity=vel, acceleration=np.zeros_like(pos))
    _, summary = assert_agree(plan, Cell(BIG, 1, ()))
    assert isinstance(summary, PlanCheck) and summary.min_clearance is None
    pos[:, 0, 0] += 0.0025  # 2.5 mm off the centre (tolerance 2 mm): refused at 10 deg
    with pytest.raises(GuardViolation) as info:
        check_plan(make_plan(pos, velocity=vel, acceleration=np.zeros_like(pos)), Cell(BIG, 1, ()))
    assert info.value.limit == "mover1 yaw" and info.value.time == pytest.approx(
        math.radians(10) / (2 * math.pi), abs=DT
    )


def test_riding_movers_must_fly_flat_and_match_the_platform_pose() -> None:
    n = 400
    pose = np.tile([0.6, 0.48, 0.24, 0.0, 0.0, 0.0], (n, 1))
    pos = still(2, n, [])
    put_magbot(pos, BIG, (0, 1), pose)
    cell = Cell(BIG, 2, ((0, 1),))
    flat = np.array(pos)
    flat[250:, 1, 2] = 0.002  # mover2 flies at 2 mm (a valid mover height, not the MagBot's 1 mm)
    _, err = assert_agree(make_plan(flat, magbots=((0, 1),)), cell)
    assert isinstance(err, GuardViolation) and err.limit == "MagBot 0 movers flat" and err.time == pytest.approx(0.25)
    target = np.array(pose)
    target[100:, 1] += 0.001  # the plan's platform pose 1 mm from where its movers put it
    _, err = assert_agree(make_plan(pos, magbots=((0, 1),), platform=target[:, None]), cell)
    assert isinstance(err, GuardViolation) and err.limit == "MagBot 0 platform" and err.time == pytest.approx(0.1)
    beyond = np.array(pose)
    beyond[150:, 2] = 0.300  # a set pose above the mechanism's 280 mm (the movers stay valid)
    _, err = assert_agree(make_plan(pos, magbots=((0, 1),), platform=beyond[:, None]), cell)
    assert isinstance(err, GuardViolation) and err.limit == "platform z" and err.time == pytest.approx(0.15)
    assert err.movers == (0, 1)
    # rows without a platform pose are checked by the movers alone; uncoupled rows not at all
    target[100:200] = np.nan
    coupled = np.ones((n, 1), dtype=bool)
    coupled[200:] = False
    _, summary = assert_agree(make_plan(pos, magbots=((0, 1),), coupled=coupled, platform=target[:, None]), cell)
    assert isinstance(summary, PlanCheck)


def test_coupling_deviation_hidden_by_a_later_target_out_of_limits() -> None:
    n = 100
    pose = np.tile([0.6, 0.48, 0.24, 0.0, 0.0, 0.0], (n, 1))
    pos = still(2, n, [])
    put_magbot(pos, BIG, (0, 1), pose)
    target = np.array(pose)
    target[10:, 0] += 0.001  # 1 mm off from row 10
    target[50:, 2] = 0.300  # out of the mechanism's z from row 50
    with pytest.raises(GuardViolation) as info:
        check_plan(make_plan(pos, magbots=((0, 1),), platform=target[:, None]), Cell(BIG, 2, ((0, 1),)))
    assert info.value.time == pytest.approx(0.010) and info.value.limit == "MagBot 0 platform"


def test_platform_limit_named_with_the_plants_own_geometry() -> None:
    plant = replace(BIG, platform=replace(BIG.platform, alpha_max=math.radians(10.0)))
    n = 100
    pose = np.tile([0.6 + 0.2004, 0.6, 0.24, 0.0, 0.0, 0.0], (n, 1))
    pose[20:, 3] = math.radians(12.0)
    pos = still(2, n, [])
    put_magbot(pos, plant, (0, 1), pose)
    zero = np.zeros_like(pos)
    with pytest.raises(GuardViolation) as info:
        check_plan(make_plan(pos, magbots=((0, 1),), velocity=zero, acceleration=zero), Cell(plant, 2, ((0, 1),)))
    assert info.value.time == pytest.approx(0.02)
    assert info.value.limit == "platform alpha", str(info.value)


# ============================================================================================== (d) polygon_gap
def _random_polygons(rng: np.random.Generator, n: int, hull: bool) -> tuple[np.ndarray, np.ndarray]:
    """(n, 4 or 8, 2) points: random rectangles (of random size) or MagBot hulls (two rectangles 0.26-0.45 m
    apart, turned freely), around the origin, scattered so that about half overlap a rectangle near the origin."""
    size = rng.uniform(0.05, 0.25, (n, 2))
    pts = []
    for i in range(n):
        spec = MoverSpec(size_x=float(size[i, 0]), size_y=float(size[i, 1]))
        x, y, g = rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3), rng.uniform(-math.pi, math.pi, 2)
        first = rectangle_corners(np.array([x]), np.array([y]), g[:1], spec)[0]
        if not hull:
            pts.append(first)
            continue
        d, h = rng.uniform(0.26, 0.45), rng.uniform(-math.pi, math.pi)
        second = rectangle_corners(np.array([x + d * math.cos(h)]), np.array([y + d * math.sin(h)]), g[1:], spec)[0]
        pts.append(np.concatenate([first, second]))
    return np.array(pts), size


def _boundary_samples(points: np.ndarray, per_edge: int) -> np.ndarray:
    hull = np.array(ref_hull([(float(x), float(y)) for x, y in points]))
    nxt = np.roll(hull, -1, axis=0)
    s = np.linspace(0.0, 1.0, per_edge, endpoint=False)[:, None, None]
    return (hull[None] + s * (nxt - hull)[None]).reshape(-1, 2)


def _brute_distance(p: np.ndarray, q: np.ndarray, per_edge: int = 400) -> float:
    """Smallest distance between densely sampled boundaries (vertices included) and the other's edges."""
    best = math.inf
    for a, b in ((p, q), (q, p)):
        samples = _boundary_samples(a, per_edge)
        hb = np.array(ref_hull([(float(x), float(y)) for x, y in b]))
        start, edge = hb, np.roll(hb, -1, axis=0) - hb
        rel = samples[:, None] - start[None]
        t = np.clip(np.sum(rel * edge[None], axis=2) / np.sum(edge * edge, axis=1)[None], 0.0, 1.0)
        best = min(best, float(np.sqrt(np.min(np.sum((rel - t[..., None] * edge[None]) ** 2, axis=2)))))
    return best


def _brute_overlap(p: np.ndarray, q: np.ndarray, per_edge: int = 400) -> bool:
    """Whether a densely sampled boundary point of one lies strictly inside the other's hull."""
    for a, b in ((p, q), (q, p)):
        hb = np.array(ref_hull([(float(x), float(y)) for x, y in b]))
        samples = _boundary_samples(a, per_edge)
        e = np.roll(hb, -1, axis=0) - hb
        rel = samples[:, None] - hb[None]
        cross = e[None, :, 0] * rel[..., 1] - e[None, :, 1] * rel[..., 0]
        if (cross > 1e-12).all(axis=1).any():
            return True
    return False


@pytest.mark.parametrize(("hull_p", "hull_q"), [(False, False), (True, False), (True, True)])
def test_polygon_gap_against_exact_scalar_geometry(hull_p: bool, hull_q: bool) -> None:
    rng = np.random.default_rng(7 + 2 * hull_p + hull_q)
    n = 600
    p, _ = _random_polygons(rng, n, hull_p)
    q, _ = _random_polygons(rng, n, hull_q)
    seg = hull_segments()
    gap = polygon_gap(p, seg if hull_p else RECTANGLE_SEGMENTS, q, seg if hull_q else RECTANGLE_SEGMENTS)
    ref = np.array([ref_gap([tuple(v) for v in p[i]], [tuple(v) for v in q[i]]) for i in range(n)])
    apart = ref > 0.0
    assert 0.2 < apart.mean() < 0.8  # both kinds well represented
    assert ((gap > 0.0) == apart).all(), np.nonzero((gap > 0.0) != apart)
    np.testing.assert_allclose(gap[apart], ref[apart], rtol=0.0, atol=1e-9)
    # overlapping: minus the penetration depth (the smallest projection overlap over the hull's edge normals)
    np.testing.assert_allclose(gap[~apart], ref[~apart], rtol=0.0, atol=1e-9)
    # and against dense sampling of the boundaries (independent of the vertex-edge argument for the sign)
    for i in range(0, n, 40):
        if apart[i]:
            assert _brute_distance(p[i], q[i]) == pytest.approx(gap[i], abs=1e-12)
            assert not _brute_overlap(p[i], q[i])
        elif -gap[i] > 1e-3:
            assert _brute_overlap(p[i], q[i])


def test_polygon_gap_in_blocks_is_the_gap_row_by_row() -> None:
    """More rows than one vectorised block (4096): every row's gap is the one computed alone."""
    rng = np.random.default_rng(11)
    n = 9000
    spec = MoverSpec()
    a = rectangle_corners(rng.uniform(0, 0.4, n), rng.uniform(0, 0.4, n), rng.uniform(-3, 3, n), spec)
    b = rectangle_corners(rng.uniform(0, 0.4, n), rng.uniform(0, 0.4, n), rng.uniform(-3, 3, n), spec)
    hull = np.concatenate([a, b], axis=1)
    c = rectangle_corners(rng.uniform(0, 0.6, n), rng.uniform(0, 0.6, n), rng.uniform(-3, 3, n), spec)
    whole = polygon_gap(hull, hull_segments(), c, RECTANGLE_SEGMENTS)
    for i in [0, 1, 4094, 4095, 4096, 4097, 8191, 8192, 8193, 8999, *rng.integers(0, n, 20).tolist()]:
        alone = polygon_gap(hull[i : i + 1], hull_segments(), c[i : i + 1], RECTANGLE_SEGMENTS)[0]
        assert whole[i] == alone
        assert whole[i] == pytest.approx(ref_gap([tuple(v) for v in hull[i]], [tuple(v) for v in c[i]]), abs=1e-9)


def test_polygon_gap_near_touching_and_the_lab_footprints() -> None:
    spec = MoverSpec()
    side = spec.size_x
    for gap in (1e-7, 1e-5, 0.004999, 0.0):
        a = rectangle_corners(np.array([0.3]), np.array([0.3]), np.array([0.0]), spec)
        b = rectangle_corners(np.array([0.3 + side + gap]), np.array([0.31]), np.array([0.0]), spec)
        got = float(polygon_gap(a, RECTANGLE_SEGMENTS, b, RECTANGLE_SEGMENTS)[0])
        assert got == pytest.approx(gap, abs=1e-12)
    # rectangles, turned, against workspace.footprint_distance (the scalar code of the package)
    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.uniform(0.0, 0.4, (500, 2)), rng.uniform(-math.pi, math.pi, 500)])
    other = np.column_stack([rng.uniform(0.0, 0.4, (500, 2)), rng.uniform(-math.pi, math.pi, 500)])
    ca = rectangle_corners(poses[:, 0], poses[:, 1], poses[:, 2], spec)
    cb = rectangle_corners(other[:, 0], other[:, 1], other[:, 2], spec)
    got = polygon_gap(ca, RECTANGLE_SEGMENTS, cb, RECTANGLE_SEGMENTS)
    want = np.array([footprint_distance(poses[i], other[i], spec) for i in range(500)])
    np.testing.assert_allclose(got, want, rtol=0.0, atol=1e-9)
    # a rectangle inside a MagBot hull, touching neither rectangle: overlapping the hull
    hull_pts = np.concatenate(
        [rectangle_corners(np.array([0.0, 0.45]), np.array([0.0, 0.0]), np.zeros(2), spec).reshape(8, 2)[None]]
    )
    inner = rectangle_corners(np.array([0.225]), np.array([0.0]), np.array([0.0]), spec)
    assert float(polygon_gap(hull_pts, hull_segments(), inner, RECTANGLE_SEGMENTS)[0]) == pytest.approx(-side)


# ============================================================================================== (e) joins and start
def _rest(n: int = 200) -> tuple[Plan, Cell]:
    pos = still(3, n, [(0.3, 0.3), (0.8, 0.3), (0.5, 0.7)])
    pos[:, 1, 0] += 0.1 * DT * np.arange(n)  # mover2 at 0.1 m/s
    vel = np.zeros_like(pos)
    vel[:, 1, 0] = 0.1
    return make_plan(pos, velocity=vel, acceleration=np.zeros_like(pos), t0=3.0), Cell(BIG, 3, ())


def test_previous_row_join() -> None:
    plan, cell = _rest()
    first = (np.array(plan.position[0]), np.array(plan.velocity[0]), np.array(plan.acceleration[0]))
    before = (first[0] - np.array([0.1 * DT, 0, 0, 0, 0, 0]) * np.array([[0], [1], [0]]), first[1], first[2])
    check_plan(plan, cell, previous=before)  # the stream continues smoothly
    check_plan(plan, cell, previous=first)  # or repeats the row
    jump = (before[0].copy(), before[1], before[2])
    jump[0][2, 1] -= 0.004  # mover3 was 4 mm away
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell, previous=jump)
    assert info.value.limit == "mover3 position step" and info.value.time == 3.0 and info.value.movers == (2,)
    assert_agree(plan, cell, previous=jump)
    halt = (before[0], np.zeros((3, 6)), before[2])  # mover2 was at rest: 0.1 m/s in one period = 100 m/s^2
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell, previous=halt)
    assert info.value.limit == "mover2 velocity step" and info.value.time == 3.0
    kick = (before[0], before[1], np.full((3, 6), 0.0))
    kick[2][0, 5] = 1.0  # mover1's yaw acceleration was 1 rad/s^2: a yaw jerk of 1000 rad/s^3
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell, previous=kick)
    assert info.value.limit == "mover1 yaw acceleration step" and info.value.movers == (0,)
    # a one-row chunk is checked against the previous row with the period given
    row = Plan(
        plan.time[:1], plan.position[:1], plan.velocity[:1], plan.acceleration[:1], np.zeros((0, 2)), np.ones((1, 0))
    )
    check_plan(row, cell, previous=before, period=DT)
    with pytest.raises(GuardViolation, match="position step"):
        check_plan(row, cell, previous=jump, period=DT)


def test_start_against_a_backend_state() -> None:
    plan, cell = _rest()
    first = np.array(plan.position[0])
    check_plan(plan, cell, start=BackendState(2.999, first, first))
    actual = first.copy()
    actual[1, 0] += 0.0015  # the mover is 1.5 mm from its setpoint: within max(1 mm, one period = 2 mm)
    check_plan(plan, cell, start=BackendState(2.999, actual, first))
    actual[1, 0] += 0.0015  # 3 mm: landed or pushed away
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell, start=BackendState(2.999, actual, first))
    err = info.value
    assert err.limit == "mover2 actual start" and err.movers == (1,) and err.time == 3.0
    assert err.value == pytest.approx(0.003) and err.bound == pytest.approx(max(0.001, 2.0 * DT))
    commanded = first.copy()
    commanded[2, 1] += 0.003  # the plant is commanded 3 mm from where the plan starts (one period: 2 mm)
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell, start=BackendState(2.999, commanded, commanded))
    assert info.value.limit == "mover3 start" and info.value.movers == (2,)
    assert info.value.bound == pytest.approx(2.0 * DT)
    turned = first.copy()
    turned[0, 5] += math.radians(1.0)  # 1 deg of yaw; one period at 360 deg/s allows 0.36 deg
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell, start=BackendState(2.999, turned, turned))
    assert info.value.limit == "mover1 start yaw"
    # (K, 3) commanded poses, and an explicit tolerance
    check_plan(plan, cell, start=commanded[:, [0, 1, 5]], start_tolerance=0.004)
    with pytest.raises(GuardViolation) as info:
        check_plan(plan, cell, start=commanded[:, [0, 1, 5]])
    assert info.value.limit == "mover3 start"
    with pytest.raises(OutOfWorkspace, match="mover poses of shape"):
        check_plan(plan, cell, start=np.zeros((2, 3)))


def test_wrong_mover_count_and_default_cell() -> None:
    plan, _ = _rest()
    with pytest.raises(OutOfWorkspace, match="drives 3 movers but the cell has 2"):
        check_plan(plan, Cell(BIG, 2, ((0, 1),)))
    with pytest.raises(OutOfWorkspace, match="drives 3 movers but the cell has 2"):
        check_plan(plan)  # the lab: one MagBot on two movers
