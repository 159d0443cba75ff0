"""Workspace checks: tile bounds, holes, the rotation rule, clearance, the batched guard, clipping, reachability."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from magbot6d import MoverSpec, OutOfWorkspace, Plant, PlatformGeometry, TileLayout, inverse_kinematics
from magbot6d.footprints import _EPS
from magbot6d.workspace import (
    BatchOutOfWorkspace,
    check_clearance,
    check_mover_poses,
    check_movers_on_plant,
    check_pose,
    check_pose_batch,
    clip_to_workspace,
    footprint_distance,
    full_rotation_poses,
    reachable_xy_map,
    workspace_mask,
    workspace_summary,
)

DEG = math.pi / 180.0
LAB = Plant()
HOLED = Plant(tiles=TileLayout(columns=5, rows=4, holes=frozenset({(2, 1), (0, 3)})), name="holed")
SET_POSE = (0.48, 0.36, 0.205, 0.0, 0.0, 0.0)


def _raises(limit: str, func, *args) -> OutOfWorkspace:  # type: ignore[no-untyped-def]
    with pytest.raises(OutOfWorkspace) as info:
        func(*args)
    assert info.value.limit == limit, str(info.value)
    return info.value


# ---------------------------------------------------------------------------------------------- single poses
def test_set_pose_passes_on_the_lab() -> None:
    movers = check_pose(SET_POSE, LAB)
    assert movers == inverse_kinematics(SET_POSE)
    assert check_pose(SET_POSE) == movers


def test_tile_bounds_error_names_the_corner_and_the_fix() -> None:
    pose = (0.10, 0.36, 0.205, 0.0, 0.0, 0.0)
    error = _raises("mover1 tile bounds", check_pose, pose, LAB)
    message = str(error)
    assert "footprint corner at (" in message and "mm is off the tiles" in message
    assert "move the platform +x by" in message
    assert error.bound == 0.0 and error.value is not None and error.value < 0.0
    # The suggested shift is exactly enough.
    shift = error.bound - error.value
    check_pose((pose[0] + shift + 1e-6, *pose[1:]), LAB)
    _raises("mover2 tile bounds", check_pose, (0.86, 0.36, 0.205, 0.0, 0.0, 0.0), LAB)
    error = _raises("mover1 tile bounds", check_pose, (0.48, 0.05, 0.205, 0.0, 0.0, 0.0), LAB)
    assert "+y" in str(error)
    _raises("mover1 tile bounds", check_pose, (0.48, 0.70, 0.205, 0.0, 0.0, 0.0), LAB)


def test_the_footprint_test_is_exact_for_turned_movers() -> None:
    # Centred 80 mm from both edges: fits at yaw 0 (half side 77.5 mm), not at 45 deg (half diagonal 109.6 mm).
    check_movers_on_plant((0.08, 0.08, 0.0), (0.5, 0.08, 0.0), LAB)
    _raises("mover1 tile bounds", check_movers_on_plant, (0.08, 0.08, 10 * DEG), (0.5, 0.08, 0.0), LAB)
    # Touching the edge exactly is on the tiles.
    check_movers_on_plant((0.0775, 0.0775, 0.0), (0.5, 0.0775, 0.0), LAB)


def test_holes_are_respected() -> None:
    centre_of_hole = HOLED.tiles.tile_centre(2, 1)
    error = _raises("mover1 tile hole", check_movers_on_plant, (*centre_of_hole, 0.0), (0.12, 0.12, 0.0), HOLED)
    assert "column 2, row 1" in str(error)
    # A mover next to the hole, touching its edge, is fine; 1 mm further in is not.
    x_edge = 2 * 0.24 - 0.0775
    check_movers_on_plant((x_edge, 0.36, 0.0), (0.12, 0.12, 0.0), HOLED)
    _raises("mover1 tile hole", check_movers_on_plant, (x_edge + 0.001, 0.36, 0.0), (0.12, 0.12, 0.0), HOLED)
    # Diagonal approach: a turned footprint meets the hole's corner before its bounding box would say so.
    corner = (2 * 0.24, 0.24)  # lower-left corner of the hole (2, 1)
    d = 0.0775 / math.sqrt(2)  # the 45 deg footprint's edge faces the corner at half a side (77.5 mm)
    free = dataclasses_replace_yaw(HOLED)
    check_movers_on_plant((corner[0] - d - 0.001, corner[1] - d - 0.001, 45 * DEG), (0.12, 0.12, 0), free)
    assert corner[0] - d + 0.5 * math.hypot(0.155, 0.155) > corner[0]  # its bounding box does overlap the hole
    _raises(
        "mover1 tile hole",
        check_movers_on_plant,
        (corner[0] - d + 0.001, corner[1] - d + 0.001, 45 * DEG),
        (0.12, 0.12, 0),
        free,
    )


def _brute_force_off_tiles(mover: tuple[float, float, float], spec: MoverSpec, tiles: TileLayout) -> bool:
    """Sample the footprint densely: True if some sample point lies off the tiles."""
    x, y, g = mover
    u = np.linspace(-0.5, 0.5, 41)
    # Points exactly on a boundary belong to either neighbour: the check accepts a footprint up to its tolerance
    # (_EPS, 1 nm) past a tile edge, so the samples sit 2 nm inside the footprint's edges (an edge on x = 0 with
    # a yaw of 1e-38 rad rounds to -1e-17 m).
    inset = 2.0 * _EPS
    a, b = np.meshgrid(u * (spec.size_x - 2.0 * inset), u * (spec.size_y - 2.0 * inset))
    px = x + math.cos(g) * a - math.sin(g) * b
    py = y + math.sin(g) * a + math.cos(g) * b
    col = np.floor(px / tiles.tile_size).astype(int)
    row = np.floor(py / tiles.tile_size).astype(int)
    on = np.array([tiles.has_tile(c, r) for c, r in zip(col.ravel(), row.ravel(), strict=True)])
    return not bool(on.all())


@settings(max_examples=300, deadline=None)
@given(st.floats(0.0, 1.2), st.floats(0.0, 0.96), st.floats(-math.pi, math.pi))
def test_footprint_test_agrees_with_sampling(x: float, y: float, g: float) -> None:
    mover = (x, y, g)
    spec, tiles = HOLED.mover, HOLED.tiles
    try:
        check_movers_on_plant(mover, (0.12, 0.12, 0.0), dataclasses_replace_yaw(HOLED))
        accepted = True
    except OutOfWorkspace:
        accepted = False
    if accepted:
        assert not _brute_force_off_tiles(mover, spec, tiles)
    elif _margin(mover, spec, tiles) > 0.005:
        # Clearly off (by more than the sampling pitch): sampling must see it too.
        assert _brute_force_off_tiles(mover, spec, tiles)


def dataclasses_replace_yaw(plant: Plant) -> Plant:
    """The same plant with the yaw rule switched off (any yaw allowed), to test the footprint alone."""
    import dataclasses

    return dataclasses.replace(plant, mover=dataclasses.replace(plant.mover, yaw_max_anywhere=4.0))


def _margin(mover: tuple[float, float, float], spec: MoverSpec, tiles: TileLayout) -> float:
    """How far the footprint reaches off the tiles (past the layout's edge or into a hole), m."""
    from magbot6d import workspace as ws

    lay = ws._layout(tiles)
    x, y, g = (np.array([v]) for v in mover)
    excess = float(ws._bounds_excess(x, y, g, spec, lay).max())
    depth = ws._hole_penetration(x, y, g, spec, lay)
    return max(excess, float(depth.max()) if depth.size else -math.inf)


def test_rotation_rule() -> None:
    error = _raises("mover1 yaw", check_pose, (0.48, 0.36, 0.205, -10 * DEG, 0.0, 0.0), LAB)
    assert "deg" in str(error) and "tile centre" in str(error)
    assert error.bound == pytest.approx(10 * DEG)
    _raises("mover2 yaw", check_pose, (0.48, 0.36, 0.205, 0.0, 5 * DEG, 0.0), LAB)
    _raises("mover1 yaw", check_pose, (0.48, 0.36, 0.205, 0.0, 0.0, 20 * DEG), LAB)
    # Small tilts (mover yaw within +-10 deg) are fine anywhere.
    check_pose((0.48, 0.36, 0.205, 1.1 * DEG, -1.2 * DEG, 0.0), LAB)
    # Without a plant only the mechanism counts.
    check_pose((0.48, 0.36, 0.205, -10 * DEG, 0.0, 0.0))


def test_full_tilts_and_rotation_on_the_diagonal_spots() -> None:
    spots = full_rotation_poses(LAB)
    assert len(spots) == 24  # 6 tile corners x 2 diagonals x 2 orders of the movers
    for spot in spots:
        assert spot.z * 1e3 == pytest.approx(263.49, abs=0.01)
        assert math.degrees(spot.gamma) % 90 == pytest.approx(45.0)
        for a in (-14 * DEG, 14 * DEG):
            for b in (-14 * DEG, 14 * DEG):
                check_pose((spot.x, spot.y, spot.z, a, b, spot.gamma), LAB)
                turned = spot.gamma - math.copysign(2 * math.pi, spot.gamma)  # the same heading, one turn on
                check_pose((spot.x, spot.y, spot.z, a, b, turned), LAB)
    m1, m2 = inverse_kinematics(spots[0])
    assert math.hypot(m2.x - m1.x, m2.y - m1.y) == pytest.approx(0.24 * math.sqrt(2))


def test_mover_overlap_and_clearance() -> None:
    big = Plant(mover=MoverSpec(size_x=0.3, size_y=0.3), tiles=TileLayout(columns=8, rows=8))
    error = _raises("mover overlap", check_pose, (0.96, 0.96, 0.28, 0.0, 0.0, 0.0), big)
    assert "overlap by" in str(error)
    with pytest.raises(BatchOutOfWorkspace) as info:
        check_pose_batch([(0.96, 0.96, 0.205, 0, 0, 0), (0.96, 0.96, 0.28, 0, 0, 0)], big)
    assert info.value.index == 1 and info.value.limit == "mover overlap"
    bot_a = [(0.2, 0.2, 0.0), (0.5, 0.2, 0.0)]
    bot_b = [(0.2, 0.2 + 0.155 + 0.006, 0.0), (0.5, 0.2 + 0.155 + 0.006, 0.0)]
    check_clearance([bot_a, bot_b], LAB)
    bot_c = [(0.2, 0.2 + 0.155 + 0.004, 0.0), (0.5, 0.2 + 0.155 + 0.004, 0.0)]
    error = _raises("mover clearance", check_clearance, [bot_a, bot_c], LAB)
    assert "4.0 mm apart" in str(error) and "5.0 mm" in str(error)
    assert error.value == pytest.approx(0.004)
    # Movers of one MagBot may come closer than the clearance, as long as they do not overlap.
    check_clearance([[(0.2, 0.2, 0.0), (0.2 + 0.155 + 0.001, 0.2, 0.0)]], LAB)


def test_footprint_distance() -> None:
    spec = MoverSpec()
    assert footprint_distance((0, 0, 0), (0.2, 0, 0), spec) == pytest.approx(0.2 - 0.155)
    turned = footprint_distance((0, 0, 0), (0.2, 0, math.pi / 4), spec)
    assert turned == pytest.approx(0.2 - 0.0775 - 0.0775 * math.sqrt(2))
    assert footprint_distance((0, 0, 0), (0.1, 0.0, 0.0), spec) == pytest.approx(-0.055)
    corner_gap = footprint_distance((0, 0, 0), (0.2, 0.2, 0), spec)
    assert corner_gap == pytest.approx(math.hypot(0.045, 0.045))


def test_check_mover_poses() -> None:
    m1, m2 = inverse_kinematics(SET_POSE)
    pose = check_mover_poses(m1, m2, LAB)
    assert pose == pytest.approx(SET_POSE, abs=1e-12)
    _raises("mover flight height", check_mover_poses, m1, m2, LAB, 0.006)
    _raises("mover1 tile bounds", check_mover_poses, (0.05, 0.36, 0.0), (0.5, 0.36, 0.0), LAB)
    _raises("mover distance", check_mover_poses, (0.3, 0.36, 0.0), (0.5, 0.36, 0.0), LAB)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_input_raises(bad: float) -> None:
    for i in range(6):
        pose = list(SET_POSE)
        pose[i] = bad
        with pytest.raises(OutOfWorkspace):
            check_pose(pose, LAB)
        with pytest.raises(BatchOutOfWorkspace) as info:
            check_pose_batch([SET_POSE, pose], LAB)
        assert info.value.index == 1
        assert not workspace_mask([pose], LAB)[0]
        with pytest.raises(OutOfWorkspace):
            clip_to_workspace(pose, LAB)
    with pytest.raises(OutOfWorkspace):
        check_movers_on_plant((bad, 0.3, 0.0), (0.5, 0.3, 0.0), LAB)
    with pytest.raises(OutOfWorkspace):
        check_clearance([[(0.2, 0.2, bad)]], LAB)


# ---------------------------------------------------------------------------------------------- batches
plant_poses = st.tuples(
    st.floats(0.0, 0.96),
    st.floats(0.0, 0.72),
    st.floats(0.195, 0.29),
    st.floats(-16 * DEG, 16 * DEG),
    st.floats(-16 * DEG, 16 * DEG),
    st.floats(-370 * DEG, 370 * DEG),
)


def _accepts(pose: tuple[float, ...], plant: Plant | None) -> bool:
    try:
        check_pose(pose, plant)
    except OutOfWorkspace:
        return False
    return True


@settings(max_examples=60, deadline=None)
@given(st.lists(plant_poses, min_size=1, max_size=40), st.sampled_from([None, LAB, HOLED]))
def test_batch_agrees_with_the_scalar_check(pose_list: list[tuple[float, ...]], plant: Plant | None) -> None:
    expected = np.array([_accepts(p, plant) for p in pose_list])
    assert np.array_equal(workspace_mask(np.array(pose_list), plant), expected)
    if expected.all():
        movers = check_pose_batch(pose_list, plant)
        assert np.allclose(movers, np.array([check_pose(p, plant) for p in pose_list]), atol=1e-12)
    else:
        with pytest.raises(BatchOutOfWorkspace) as info:
            check_pose_batch(pose_list, plant)
        first = int(np.argmin(expected))
        assert info.value.index == first
        assert f"pose {first}:" in str(info.value)
        with pytest.raises(OutOfWorkspace) as scalar:
            check_pose(pose_list[first], plant)
        assert info.value.limit == scalar.value.limit
        assert info.value.cause.limit == scalar.value.limit


@settings(max_examples=30, deadline=None)
@given(st.lists(plant_poses, min_size=1, max_size=30))
def test_mask_agrees_near_rotation_spots(pose_list: list[tuple[float, ...]]) -> None:
    spot = full_rotation_poses(LAB)[3]
    rng = np.random.default_rng(len(pose_list))
    poses = np.array(pose_list)
    poses[:, :3] = (spot.x, spot.y, spot.z)
    poses[:, 5] = spot.gamma
    poses[:, :2] += rng.normal(0.0, 0.0015, (len(pose_list), 2))  # straddles the 2 mm tolerance
    expected = np.array([_accepts(tuple(p), LAB) for p in poses])
    assert np.array_equal(workspace_mask(poses, LAB), expected)


def test_first_offending_index_and_the_error_type() -> None:
    poses = np.tile(SET_POSE, (1000, 1))
    poses[:, 0] += np.linspace(0, 0.002, 1000)
    poses[700, 0] = 0.05  # off the tiles
    poses[800, 2] = 0.3  # above z_max
    with pytest.raises(BatchOutOfWorkspace) as info:
        check_pose_batch(poses, LAB)
    assert info.value.index == 700 and info.value.limit == "mover1 tile bounds"
    assert isinstance(info.value, OutOfWorkspace) and "pose 700" in str(info.value)
    with pytest.raises(BatchOutOfWorkspace) as info:
        check_pose_batch(poses[750:], LAB)
    assert info.value.index == 50 and info.value.limit == "platform z"
    assert check_pose_batch(poses[:700], LAB).shape == (700, 2, 3)
    assert check_pose_batch(np.empty((0, 6)), LAB).shape == (0, 2, 3)


def test_inputs_are_never_modified() -> None:
    pose_list = [0.48, 0.36, 0.205, 0.0, 0.0, 0.0]
    poses = np.tile(pose_list, (50, 1))
    poses[10, 3] = 0.5
    copy = poses.copy()
    check_pose(pose_list, LAB)
    with pytest.raises(OutOfWorkspace):
        check_pose_batch(poses, LAB)
    workspace_mask(poses, LAB)
    clip_to_workspace(poses[10], LAB)
    clip_to_workspace(pose_list, LAB)
    assert pose_list == [0.48, 0.36, 0.205, 0.0, 0.0, 0.0]
    assert np.array_equal(poses, copy)
    movers = [[0.2, 0.36, 0.0], [0.6, 0.36, 0.0]]
    check_movers_on_plant(*movers, LAB)
    check_clearance([movers], LAB)
    assert movers == [[0.2, 0.36, 0.0], [0.6, 0.36, 0.0]]


def test_batch_is_fast() -> None:
    rng = np.random.default_rng(1)
    n = 100_000
    poses = np.column_stack(
        [
            rng.uniform(0.40, 0.56, n),
            rng.uniform(0.30, 0.42, n),
            rng.uniform(0.205, 0.28, n),
            rng.uniform(-0.5 * DEG, 0.5 * DEG, n),
            rng.uniform(-0.5 * DEG, 0.5 * DEG, n),
            rng.uniform(-3 * DEG, 3 * DEG, n),
        ]
    )
    check_pose_batch(poses[:100], LAB)
    best = math.inf
    for _ in range(3):
        start = time.perf_counter()
        check_pose_batch(poses, LAB)
        best = min(best, time.perf_counter() - start)
    assert n / best >= 1e5, f"{n / best:.0f} poses/s"


# ---------------------------------------------------------------------------------------------- clipping
def test_clipping_reports_what_it_changed() -> None:
    pose, clipped = clip_to_workspace((0.05, 0.36, 0.30, 30 * DEG, 0.0, 0.0))
    assert pose == pytest.approx((0.05, 0.36, 0.28, 14 * DEG, 0.0, 0.0))
    assert [c.split()[0] for c in clipped] == ["z", "alpha"]
    assert "300.000 -> 280.000 mm" in clipped[0]
    pose, clipped = clip_to_workspace((0.05, 0.36, 0.30, 30 * DEG, 0.0, 0.0), LAB)
    check_pose(pose, LAB)
    assert {c.split()[0] for c in clipped} == {"x", "z", "alpha"}
    assert any("tile bounds" in c for c in clipped)
    assert any("mover yaw" in c for c in clipped)


def test_clipping_a_feasible_pose_changes_nothing() -> None:
    pose, clipped = clip_to_workspace(SET_POSE, LAB)
    assert tuple(pose) == SET_POSE and clipped == []


@settings(max_examples=150, deadline=None)
@given(
    st.tuples(
        st.floats(-0.5, 1.5),
        st.floats(-0.5, 1.2),
        st.floats(0.1, 0.4),
        st.floats(-0.5, 0.5),
        st.floats(-0.5, 0.5),
        st.floats(-8.0, 8.0),
    )
)
def test_clipped_poses_are_feasible(pose: tuple[float, ...]) -> None:
    clipped_pose, report = clip_to_workspace(pose, LAB)
    check_pose(clipped_pose, LAB)
    changed = {
        axis for axis, a, b in zip(["x", "y", "z", "alpha", "beta", "gamma"], pose, clipped_pose, strict=True) if a != b
    }
    assert changed == {line.split()[0] for line in report}
    if _accepts(pose, LAB):
        assert report == []


# ---------------------------------------------------------------------------------------------- reachability
def test_reachable_map_matches_check_pose() -> None:
    rmap = reachable_xy_map(LAB, z=0.205, resolution=0.02)
    assert rmap.reachable.shape == (rmap.y.size, rmap.x.size)
    assert 0.0 < rmap.fraction < 1.0
    for i in range(0, rmap.y.size, 3):
        for j in range(0, rmap.x.size, 3):
            pose = (rmap.x[j], rmap.y[i], 0.205, 0.0, 0.0, 0.0)
            assert rmap.reachable[i, j] == _accepts(pose, LAB)
    # At z = 205 mm the movers are 454 mm apart: x is reachable between about 304 and 656 mm.
    row = rmap.reachable[rmap.y.size // 2]
    reach = rmap.x[row]
    half = PlatformGeometry().mover_distance(0.205) / 2 + 0.0775
    assert reach.min() >= half - 1e-9 and reach.max() <= 0.96 - half + 1e-9


def test_workspace_summary() -> None:
    summary = workspace_summary(LAB, resolution=0.01)
    assert summary["mover_distance_max_mm"] == pytest.approx(454.2, abs=0.05)
    assert summary["mover_distance_min_mm"] == pytest.approx(258.8, abs=0.05)
    assert summary["mover1_yaw_at_alpha_max_deg"] == pytest.approx(-117.6, abs=0.05)
    assert summary["full_rotation_poses"] == 24
