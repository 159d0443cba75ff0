"""The one place where the Euler-angle convention of magbot6d is fixed.

A platform orientation (alpha, beta, gamma) means rotations about the x, y and z axes (paper, Section III)
composed as

    R = Rz(gamma) @ Ry(beta) @ Rx(alpha)

i.e. extrinsic x-y-z (first alpha about the world x axis, then beta about world y, then gamma about world z),
equivalently intrinsic z-y'-x''. Gamma is the platform's heading; alpha and beta are tilts about the axes of the
yawed frame. Quaternions follow MuJoCo: (w, x, y, z).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def euler_to_matrix(alpha: float, beta: float, gamma: float) -> FloatArray:
    """Rotation matrix Rz(gamma) Ry(beta) Rx(alpha)."""
    ca, sa = math.cos(alpha), math.sin(alpha)
    cb, sb = math.cos(beta), math.sin(beta)
    cg, sg = math.cos(gamma), math.sin(gamma)
    return np.array(
        [
            [cg * cb, cg * sb * sa - sg * ca, cg * sb * ca + sg * sa],
            [sg * cb, sg * sb * sa + cg * ca, sg * sb * ca - cg * sa],
            [-sb, cb * sa, cb * ca],
        ]
    )


def matrix_to_euler(rotation: FloatArray, gamma_reference: float = 0.0) -> tuple[float, float, float]:
    """Inverse of :func:`euler_to_matrix` for |beta| < 90 deg; gamma is unwrapped nearest ``gamma_reference``."""
    r = np.asarray(rotation, dtype=float)
    beta = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    alpha = math.atan2(r[2, 1], r[2, 2])
    gamma = math.atan2(r[1, 0], r[0, 0])
    gamma = unwrap_near(gamma, gamma_reference)
    return alpha, beta, gamma


def unwrap_near(angle: float, reference: float) -> float:
    """``angle`` plus the multiple of 2 pi that brings it nearest to ``reference``."""
    return angle + 2.0 * math.pi * round((reference - angle) / (2.0 * math.pi))


def wrap_angle(angle: float) -> float:
    """``angle`` wrapped into [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def euler_to_quat(alpha: float, beta: float, gamma: float) -> FloatArray:
    """Quaternion (w, x, y, z) of Rz(gamma) Ry(beta) Rx(alpha)."""
    ca, sa = math.cos(alpha / 2), math.sin(alpha / 2)
    cb, sb = math.cos(beta / 2), math.sin(beta / 2)
    cg, sg = math.cos(gamma / 2), math.sin(gamma / 2)
    return np.array(
        [
            cg * cb * ca + sg * sb * sa,
            cg * cb * sa - sg * sb * ca,
            cg * sb * ca + sg * cb * sa,
            sg * cb * ca - cg * sb * sa,
        ]
    )


def quat_to_matrix(quat: FloatArray) -> FloatArray:
    """Rotation matrix of a unit quaternion (w, x, y, z)."""
    w, x, y, z = (float(v) for v in np.asarray(quat, dtype=float) / np.linalg.norm(quat))
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


def quat_to_euler(quat: FloatArray, gamma_reference: float = 0.0) -> tuple[float, float, float]:
    """(alpha, beta, gamma) of a quaternion (w, x, y, z), gamma unwrapped nearest ``gamma_reference``."""
    return matrix_to_euler(quat_to_matrix(quat), gamma_reference)
