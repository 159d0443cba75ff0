"""The Euler convention, fixed once in magbot6d.rotations: R = Rz(gamma) Ry(beta) Rx(alpha)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from magbot6d.rotations import (
    euler_to_matrix,
    euler_to_quat,
    matrix_to_euler,
    quat_to_euler,
    quat_to_matrix,
    unwrap_near,
    wrap_angle,
)


def rx(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def ry(b: float) -> np.ndarray:
    c, s = math.cos(b), math.sin(b)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def rz(g: float) -> np.ndarray:
    c, s = math.cos(g), math.sin(g)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


angles = st.floats(-math.pi, math.pi)
betas = st.floats(-1.5, 1.5)  # away from the gimbal lock at +-90 deg


@settings(max_examples=200, deadline=None)
@given(angles, angles, angles)
def test_matrix_is_rz_ry_rx(alpha: float, beta: float, gamma: float) -> None:
    expected = rz(gamma) @ ry(beta) @ rx(alpha)
    assert np.allclose(euler_to_matrix(alpha, beta, gamma), expected, atol=1e-14)


@settings(max_examples=200, deadline=None)
@given(angles, angles, angles)
def test_matrix_is_a_rotation(alpha: float, beta: float, gamma: float) -> None:
    r = euler_to_matrix(alpha, beta, gamma)
    assert np.allclose(r @ r.T, np.eye(3), atol=1e-14)
    assert np.linalg.det(r) == pytest.approx(1.0)


@settings(max_examples=200, deadline=None)
@given(angles, angles, angles)
def test_quaternion_agrees_with_matrix(alpha: float, beta: float, gamma: float) -> None:
    q = euler_to_quat(alpha, beta, gamma)
    assert np.linalg.norm(q) == pytest.approx(1.0)
    assert np.allclose(quat_to_matrix(q), euler_to_matrix(alpha, beta, gamma), atol=1e-14)


@settings(max_examples=200, deadline=None)
@given(angles, betas, st.floats(-4 * math.pi, 4 * math.pi))
def test_round_trips(alpha: float, beta: float, gamma: float) -> None:
    # alpha = -pi and +pi are one rotation about x (hypothesis finds the edge): compare alpha modulo a turn
    r = euler_to_matrix(alpha, beta, gamma)
    a, b, g = matrix_to_euler(r, gamma_reference=gamma)
    assert abs(math.remainder(a - alpha, 2.0 * math.pi)) <= 1e-9
    assert (b, g) == pytest.approx((beta, gamma), abs=1e-9)
    a, b, g = quat_to_euler(euler_to_quat(alpha, beta, gamma), gamma_reference=gamma)
    assert abs(math.remainder(a - alpha, 2.0 * math.pi)) <= 1e-9
    assert (b, g) == pytest.approx((beta, gamma), abs=1e-9)


def test_elementary_rotations_turn_the_right_way() -> None:
    # alpha about x takes y towards z; beta about y takes z towards x; gamma about z takes x towards y.
    t = 0.3
    assert np.allclose(euler_to_matrix(t, 0, 0) @ [0, 1, 0], [0, math.cos(t), math.sin(t)])
    assert np.allclose(euler_to_matrix(0, t, 0) @ [0, 0, 1], [math.sin(t), 0, math.cos(t)])
    assert np.allclose(euler_to_matrix(0, 0, t) @ [1, 0, 0], [math.cos(t), math.sin(t), 0])


def test_order_matters_and_is_extrinsic_xyz() -> None:
    a, b, g = 0.4, -0.3, 1.1
    r = euler_to_matrix(a, b, g)
    assert not np.allclose(r, rx(a) @ ry(b) @ rz(g))
    # Extrinsic x-y-z: apply Rx first, then Ry, then Rz to a world vector.
    v = np.array([0.2, -0.5, 0.9])
    assert np.allclose(r @ v, rz(g) @ (ry(b) @ (rx(a) @ v)))


@settings(max_examples=200, deadline=None)
@given(st.floats(-100.0, 100.0), st.floats(-100.0, 100.0))
def test_wrap_and_unwrap(angle: float, reference: float) -> None:
    wrapped = wrap_angle(angle)
    assert -math.pi <= wrapped < math.pi
    assert math.remainder(wrapped - angle, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
    near = unwrap_near(angle, reference)
    assert abs(near - reference) <= math.pi + 1e-9
    assert math.remainder(near - angle, 2 * math.pi) == pytest.approx(0.0, abs=1e-9)
