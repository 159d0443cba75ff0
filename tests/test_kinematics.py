"""Kinematics checked against math: round trips, finite differences, scalar == batched, limits, known values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from magbot6d import (
    Kinematics,
    MoverPose,
    OutOfWorkspace,
    PlatformGeometry,
    PlatformPose,
    forward_kinematics,
    forward_kinematics_batch,
    inverse_kinematics,
    inverse_kinematics_batch,
    jacobian,
)
from magbot6d.kinematics import check_platform_limits

G = PlatformGeometry()
DEG = math.pi / 180.0

xs = st.floats(-2.0, 2.0)
zs = st.floats(G.z_min, G.z_max)
tilts = st.floats(-G.alpha_max, G.alpha_max)
tilts_b = st.floats(-G.beta_max, G.beta_max)
gammas = st.floats(-G.gamma_max, G.gamma_max)
poses = st.tuples(xs, xs, zs, tilts, tilts_b, gammas)


def _pose_close(a: tuple[float, ...], b: tuple[float, ...], tol: float = 1e-9) -> None:
    assert np.allclose(np.asarray(a), np.asarray(b), rtol=0.0, atol=tol), (a, b)


# ---------------------------------------------------------------------------------------------- round trips
@settings(max_examples=400, deadline=None)
@given(poses)
def test_fk_of_ik_is_identity(pose: tuple[float, ...]) -> None:
    mover1, mover2 = inverse_kinematics(pose)
    _pose_close(forward_kinematics(mover1, mover2), pose)


def test_fk_of_ik_at_the_workspace_corners() -> None:
    for z in (G.z_min, G.z_max):
        for a in (-G.alpha_max, 0.0, G.alpha_max):
            for b in (-G.beta_max, G.beta_max):
                for g in (-G.gamma_max, -math.pi, 0.0, math.pi, G.gamma_max):
                    pose = (0.48, 0.36, z, a, b, g)
                    _pose_close(forward_kinematics(*inverse_kinematics(pose)), pose)


@settings(max_examples=100, deadline=None)
@given(st.lists(poses, min_size=1, max_size=64))
def test_batched_round_trip_and_batched_equals_scalar(pose_list: list[tuple[float, ...]]) -> None:
    p = np.array(pose_list)
    movers = inverse_kinematics_batch(p)
    assert movers.shape == (len(pose_list), 2, 3)
    scalar = np.array([inverse_kinematics(q) for q in pose_list])
    assert np.allclose(movers, scalar, rtol=0.0, atol=1e-12)
    back = forward_kinematics_batch(movers)
    assert np.allclose(back, p, rtol=0.0, atol=1e-9)
    scalar_back = np.array([forward_kinematics(m1, m2) for m1, m2 in movers])
    assert np.allclose(back, scalar_back, rtol=0.0, atol=1e-12)


def test_batched_equals_scalar_on_many_random_poses() -> None:
    rng = np.random.default_rng(7)
    n = 50_000  # several blocks of the batched path
    p = np.column_stack(
        [
            rng.uniform(-1, 2, n),
            rng.uniform(-1, 2, n),
            rng.uniform(G.z_min, G.z_max, n),
            rng.uniform(-G.alpha_max, G.alpha_max, n),
            rng.uniform(-G.beta_max, G.beta_max, n),
            rng.uniform(-G.gamma_max, G.gamma_max, n),
        ]
    )
    movers = inverse_kinematics_batch(p)
    idx = rng.choice(n, 2000, replace=False)
    scalar = np.array([inverse_kinematics(p[i]) for i in idx])
    assert np.abs(movers[idx] - scalar).max() <= 1e-12
    back = forward_kinematics_batch(movers)
    assert np.abs(back - p).max() <= 1e-9
    scalar_back = np.array([forward_kinematics(*movers[i]) for i in idx])
    assert np.abs(back[idx] - scalar_back).max() <= 1e-12


@st.composite
def mover_pairs(draw: st.DrawFn) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    x1, y1 = draw(xs), draw(xs)
    distance = draw(st.floats(G.mover_distance_min, G.mover_distance_max))
    gamma = draw(gammas)
    heading = math.remainder(gamma, 2 * math.pi)
    offset1 = draw(st.floats(-G.alpha_max / G.gear_ratio_alpha, G.alpha_max / G.gear_ratio_alpha))
    offset2 = draw(st.floats(-G.beta_max / G.gear_ratio_beta, G.beta_max / G.gear_ratio_beta))
    mover1 = (x1, y1, gamma - offset1)
    mover2 = (x1 + distance * math.cos(heading), y1 + distance * math.sin(heading), gamma - offset2)
    return mover1, mover2


@settings(max_examples=300, deadline=None)
@given(mover_pairs())
def test_ik_of_fk_is_identity(pair: tuple[tuple[float, float, float], tuple[float, float, float]]) -> None:
    mover1, mover2 = pair
    pose = forward_kinematics(mover1, mover2)
    again1, again2 = inverse_kinematics(pose)
    _pose_close(again1, mover1)
    _pose_close(again2, mover2)
    batch = inverse_kinematics_batch(forward_kinematics_batch(np.array([pair])))
    assert np.allclose(batch[0], np.array(pair), rtol=0.0, atol=1e-9)


# ---------------------------------------------------------------------------------------------- known values
def test_known_values_from_the_paper() -> None:
    assert G.mover_distance(0.205) * 1e3 == pytest.approx(454.2, abs=0.05)
    assert G.mover_distance(0.280) * 1e3 == pytest.approx(258.8, abs=0.05)
    assert G.mover_distance_max == pytest.approx(G.mover_distance(G.z_min))
    assert G.mover_distance_min == pytest.approx(G.mover_distance(G.z_max))
    mover1, mover2 = inverse_kinematics((0.48, 0.36, 0.205, 14 * DEG, 0.0, 0.0))
    assert math.degrees(mover1.gamma) == pytest.approx(-117.6, abs=0.05)
    assert mover2.gamma == 0.0
    _, mover2 = inverse_kinematics((0.48, 0.36, 0.205, 0.0, 14 * DEG, 0.0))
    assert math.degrees(mover2.gamma) == pytest.approx(-106.9, abs=0.05)


def test_paper_set_pose() -> None:
    mover1, mover2 = inverse_kinematics((0.48, 0.36, 0.205, 0.0, 0.0, 0.0))
    half = G.mover_distance(0.205) / 2
    assert mover1 == MoverPose(pytest.approx(0.48 - half), 0.36, 0.0)
    assert mover2 == MoverPose(pytest.approx(0.48 + half), 0.36, 0.0)
    assert isinstance(forward_kinematics(mover1, mover2), PlatformPose)


def test_gamma_turns_both_movers_and_cancels_the_tilt() -> None:
    gamma = 30 * DEG
    mover1, mover2 = inverse_kinematics((0.5, 0.4, 0.25, 0.0, 0.0, gamma))
    assert mover1.gamma == gamma and mover2.gamma == gamma
    assert math.atan2(mover2.y - mover1.y, mover2.x - mover1.x) == pytest.approx(gamma)


def test_gear_ratio_convention() -> None:
    """SPEC section 2: alpha_p = s_a (gamma_p - gamma_m1), i.e. gamma_m1 = gamma_p - alpha_p / s_a."""
    alpha, gamma = 5 * DEG, 20 * DEG
    mover1, _ = inverse_kinematics((0.5, 0.4, 0.25, alpha, 0.0, gamma))
    assert G.gear_ratio_alpha * (gamma - mover1.gamma) == pytest.approx(alpha)


# ---------------------------------------------------------------------------------------------- derivatives
inner_poses = st.tuples(
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
    st.floats(G.z_min + 1e-3, G.z_max - 1e-3),
    st.floats(-G.alpha_max + 1e-3, G.alpha_max - 1e-3),
    st.floats(-G.beta_max + 1e-3, G.beta_max - 1e-3),
    st.floats(-G.gamma_max + 1e-3, G.gamma_max - 1e-3),
)


@settings(max_examples=150, deadline=None)
@given(inner_poses)
def test_jacobian_matches_central_differences(pose: tuple[float, ...]) -> None:
    jac = jacobian(pose)
    h = 1e-6
    numeric = np.empty((6, 6))
    for j in range(6):
        plus, minus = list(pose), list(pose)
        plus[j] += h
        minus[j] -= h
        numeric[:, j] = (np.ravel(inverse_kinematics(plus)) - np.ravel(inverse_kinematics(minus))) / (2 * h)
    assert np.allclose(jac, numeric, rtol=1e-6, atol=1e-7)


def _path(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A smooth analytic platform path and its exact first and second time derivatives."""
    w = np.array([1.3, 0.7, 2.1, 1.7, 2.9, 0.45])
    amp = np.array([0.1, 0.08, 0.03, 12 * DEG, 12 * DEG, 300 * DEG])
    mid = np.array([0.48, 0.36, 0.2425, 0.0, 0.0, 0.0])
    phase = np.array([0.0, 0.3, 0.5, 0.1, 0.9, 0.2])
    arg = w * t[:, None] + phase
    pos = mid + amp * np.sin(arg)
    vel = amp * w * np.cos(arg)
    acc = -amp * w**2 * np.sin(arg)
    return pos, vel, acc


def test_mover_rates_match_finite_differences_of_ik() -> None:
    kin = Kinematics()
    t = np.linspace(0.0, 6.0, 301)
    h = 1e-4
    pos, vel, acc = _path(t)
    mover_vel, mover_acc = kin.mover_rates_batch(pos, vel, acc)
    ahead = inverse_kinematics_batch(_path(t + h)[0])
    behind = inverse_kinematics_batch(_path(t - h)[0])
    here = inverse_kinematics_batch(pos)
    fd_vel = (ahead - behind) / (2 * h)
    fd_acc = (ahead - 2 * here + behind) / h**2
    assert np.allclose(mover_vel, fd_vel, rtol=1e-6, atol=1e-7)
    assert np.allclose(mover_acc, fd_acc, rtol=1e-4, atol=1e-4)


def test_mover_rates_agree_with_the_jacobian() -> None:
    kin = Kinematics()
    pos, vel, acc = _path(np.linspace(0.0, 3.0, 20))
    mover_vel, _ = kin.mover_rates_batch(pos, vel, acc)
    for p, v, mv in zip(pos, vel, mover_vel, strict=True):
        assert np.allclose(jacobian(p) @ v, mv.ravel(), rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("flight_height", [None, 0.0015])
def test_scalar_mover_rates_equal_the_batch(flight_height: float | None) -> None:
    kin = Kinematics()
    rng = np.random.default_rng(7)
    n = 200
    z_top = G.z_max if flight_height is None else G.z_max - 1e-3
    poses = np.column_stack(
        [
            rng.uniform(0.0, 1.0, (n, 2)),
            rng.uniform(G.z_min, z_top, n),
            rng.uniform(-G.alpha_max, G.alpha_max, n),
            rng.uniform(-G.beta_max, G.beta_max, n),
            rng.uniform(-G.gamma_max, G.gamma_max, n),
        ]
    )
    vel, acc = rng.normal(size=(n, 6)), rng.normal(size=(n, 6))
    batch_vel, batch_acc = kin.mover_rates_batch(poses, vel, acc, flight_height)
    for k in range(n):
        rates = kin.mover_rates(list(poses[k]), tuple(vel[k]), acc[k], flight_height)
        assert len(rates) == 12 and all(type(r) is float for r in rates)
        assert np.allclose(rates[:6], batch_vel[k].ravel(), rtol=1e-12, atol=1e-12)
        assert np.allclose(rates[6:], batch_acc[k].ravel(), rtol=1e-12, atol=1e-12)


def test_scalar_mover_rates_check_the_pose_and_the_rates() -> None:
    kin = Kinematics()
    zero = (0.0,) * 6
    with pytest.raises(OutOfWorkspace, match="platform z"):
        kin.mover_rates((0.48, 0.36, 0.30, 0.0, 0.0, 0.0), zero, zero)
    with pytest.raises(OutOfWorkspace, match="platform alpha"):
        kin.mover_rates((0.48, 0.36, 0.25, math.nan, 0.0, 0.0), zero, zero)
    with pytest.raises(OutOfWorkspace, match="6 numbers: not enough values"):
        kin.mover_rates((0.48, 0.36, 0.25, 0.0, 0.0, 0.0), (0.0,) * 5, zero)
    with pytest.raises(OutOfWorkspace, match="6 numbers"):
        kin.mover_rates((0.48, 0.36, 0.25, 0.0, 0.0, 0.0), zero, ("a",) * 6)  # type: ignore[arg-type]
    with pytest.raises(OutOfWorkspace, match="link rise"):
        kin.mover_rates((0.48, 0.36, 0.28, 0.0, 0.0, 0.0), zero, zero, flight_height=0.4)
    with pytest.raises(OutOfWorkspace, match="below the tiles"):  # a mover never flies below the tiles
        kin.mover_rates((0.48, 0.36, 0.28, 0.0, 0.0, 0.0), zero, zero, flight_height=-0.2)


# ---------------------------------------------------------------------------------------------- limits
@pytest.mark.parametrize(
    ("index", "value", "limit", "bound"),
    [
        (2, 0.2049, "platform z", G.z_min),
        (2, 0.2801, "platform z", G.z_max),
        (3, 14.01 * DEG, "platform alpha", G.alpha_max),
        (3, -14.01 * DEG, "platform alpha", -G.alpha_max),
        (4, 14.01 * DEG, "platform beta", G.beta_max),
        (4, -14.01 * DEG, "platform beta", -G.beta_max),
        (5, 360.01 * DEG, "platform gamma", G.gamma_max),
        (5, -360.01 * DEG, "platform gamma", -G.gamma_max),
    ],
)
def test_each_limit_raises_its_own_error(index: int, value: float, limit: str, bound: float) -> None:
    pose = [0.48, 0.36, 0.25, 0.0, 0.0, 0.0]
    pose[index] = value
    with pytest.raises(OutOfWorkspace) as info:
        inverse_kinematics(pose)
    assert info.value.limit == limit
    assert info.value.value == pytest.approx(value)
    assert info.value.bound == pytest.approx(bound)
    assert info.value.hint and info.value.hint in str(info.value)
    unit = "mm" if index < 3 else "deg"
    assert unit in str(info.value)
    batch = np.tile([0.48, 0.36, 0.25, 0.0, 0.0, 0.0], (5, 1))
    batch[3] = pose
    with pytest.raises(OutOfWorkspace, match="pose 3") as info_batch:
        inverse_kinematics_batch(batch)
    assert info_batch.value.limit == limit


def test_limits_are_inclusive() -> None:
    for pose in [(0.0, 0.0, G.z_min, G.alpha_max, -G.beta_max, G.gamma_max), (0, 0, G.z_max, 0, 0, -G.gamma_max)]:
        inverse_kinematics(pose)
        inverse_kinematics_batch([pose])


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("index", range(6))
def test_nan_and_inf_raise(bad: float, index: int) -> None:
    pose = [0.48, 0.36, 0.25, 0.0, 0.0, 0.0]
    pose[index] = bad
    with pytest.raises(OutOfWorkspace):
        inverse_kinematics(pose)
    with pytest.raises(OutOfWorkspace):
        inverse_kinematics_batch([pose])
    with pytest.raises(OutOfWorkspace):
        check_platform_limits(pose)
    movers = [list(m) for m in inverse_kinematics((0.48, 0.36, 0.25, 0.0, 0.0, 0.0))]
    movers[index // 3][index % 3] = bad
    with pytest.raises(OutOfWorkspace):
        forward_kinematics(*movers)
    with pytest.raises(OutOfWorkspace, match="pose 0"):
        forward_kinematics_batch([movers])


def test_mover_distance_limits_in_fk() -> None:
    for distance in (G.mover_distance_min - 1e-4, G.mover_distance_max + 1e-4):
        with pytest.raises(OutOfWorkspace) as info:
            forward_kinematics((0.0, 0.0, 0.0), (distance, 0.0, 0.0))
        assert info.value.limit == "mover distance"
        with pytest.raises(OutOfWorkspace, match="pose 1"):
            forward_kinematics_batch([[(0, 0, 0), (0.3, 0, 0)], [(0, 0, 0), (distance, 0, 0)]])


def test_fk_rejects_tilts_beyond_the_limit() -> None:
    d = G.mover_distance(0.25)
    with pytest.raises(OutOfWorkspace) as info:
        forward_kinematics((0.0, 0.0, -130 * DEG), (d, 0.0, 0.0))
    assert info.value.limit == "platform alpha"


def test_bad_shapes_and_types_raise_out_of_workspace() -> None:
    with pytest.raises(OutOfWorkspace):
        inverse_kinematics((0.1, 0.2, 0.25))
    with pytest.raises(OutOfWorkspace):
        inverse_kinematics(("a", 0, 0.25, 0, 0, 0))  # type: ignore[arg-type]
    with pytest.raises(OutOfWorkspace):
        inverse_kinematics_batch(np.zeros((3, 5)))
    with pytest.raises(OutOfWorkspace):
        forward_kinematics_batch(np.zeros((3, 6)))
    with pytest.raises(OutOfWorkspace):
        forward_kinematics((0, 0), (0.3, 0, 0))  # type: ignore[arg-type]


def test_flight_height_override() -> None:
    pose = (0.48, 0.36, 0.25, 0.0, 0.0, 0.0)
    mover1, mover2 = inverse_kinematics(pose, flight_height=0.003)
    back = forward_kinematics(mover1, mover2, flight_height=0.003)
    _pose_close(back, pose)
    batch = inverse_kinematics_batch([pose], flight_height=0.003)
    assert np.allclose(batch[0], np.array([mover1, mover2]), atol=1e-12)
    # At 5 mm flight height, z = 205 mm would push the movers beyond the mechanism's largest distance.
    with pytest.raises(OutOfWorkspace) as info:
        inverse_kinematics((0.48, 0.36, 0.205, 0, 0, 0), flight_height=0.005)
    assert info.value.limit == "mover distance"
    with pytest.raises(OutOfWorkspace):
        inverse_kinematics_batch([(0.48, 0.36, 0.205, 0, 0, 0)], flight_height=0.005)
    for bad in (math.nan, math.inf):
        with pytest.raises(OutOfWorkspace, match="flight height"):
            inverse_kinematics(pose, flight_height=bad)
        with pytest.raises(OutOfWorkspace, match="flight height"):
            forward_kinematics(mover1, mover2, flight_height=bad)


def test_input_is_never_modified() -> None:
    pose_list = [0.48, 0.36, 0.25, 0.1, -0.1, 1.0]
    pose_array = np.array(pose_list)
    poses = np.tile(pose_array, (10, 1))
    poses_copy = poses.copy()
    inverse_kinematics(pose_list)
    inverse_kinematics(pose_array)
    movers = inverse_kinematics_batch(poses)
    assert pose_list == [0.48, 0.36, 0.25, 0.1, -0.1, 1.0]
    assert np.array_equal(pose_array, poses_copy[0])
    assert np.array_equal(poses, poses_copy)
    movers_copy = movers.copy()
    forward_kinematics_batch(movers)
    forward_kinematics(list(movers[0, 0]), movers[0, 1])
    assert np.array_equal(movers, movers_copy)
    Kinematics().mover_rates_batch(poses, poses * 0.1, poses * 0.01)
    assert np.array_equal(poses, poses_copy)
    jacobian(pose_array)
    assert np.array_equal(pose_array, poses_copy[0])


def test_batched_results_are_fresh_arrays() -> None:
    poses = np.tile([0.48, 0.36, 0.25, 0.0, 0.0, 0.0], (4, 1))
    movers = inverse_kinematics_batch(poses)
    assert not np.shares_memory(movers, poses)
    back = forward_kinematics_batch(movers)
    assert not np.shares_memory(back, movers)
    assert inverse_kinematics_batch(np.empty((0, 6))).shape == (0, 2, 3)
    assert forward_kinematics_batch(np.empty((0, 2, 3))).shape == (0, 6)


def test_custom_geometry() -> None:
    geometry = PlatformGeometry(link_length=0.2, gear_ratio_alpha=0.2, z_max=0.3)
    pose = (0.5, 0.5, 0.29, 0.1, 0.05, 0.3)
    movers = inverse_kinematics(pose, geometry)
    _pose_close(forward_kinematics(*movers, geometry=geometry), pose)
    assert np.allclose(inverse_kinematics_batch([pose], geometry)[0], np.array(movers), atol=1e-12)
    with pytest.raises(OutOfWorkspace):
        inverse_kinematics(pose)  # z = 290 mm is above the paper geometry's 280 mm


def test_measurement_tolerance_accepts_noise_at_the_bounds_and_no_more() -> None:
    from magbot6d.kinematics import MEASUREMENT_TOLERANCE, Kinematics

    exact = Kinematics()
    measured = Kinematics(tolerance=MEASUREMENT_TOLERANCE)
    m1, m2 = exact.inverse((0.48, 0.36, 0.280, 0.0, 0.0, 0.0))
    # 2 um of sensor noise pulls the movers closer than the mechanism's minimum distance.
    noisy1 = (m1.x + 2e-6, m1.y, m1.gamma)
    with pytest.raises(OutOfWorkspace, match="mover distance"):
        exact.forward(noisy1, m2)
    assert measured.forward(noisy1, m2).z == pytest.approx(0.280, abs=1e-4)
    far1 = (m1.x + 1e-3, m1.y, m1.gamma)
    with pytest.raises(OutOfWorkspace, match="mover distance"):
        measured.forward(far1, m2)
    with pytest.raises(OutOfWorkspace, match="tolerance"):
        Kinematics(tolerance=-1.0)
