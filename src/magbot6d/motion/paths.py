"""Geometric platform paths: pose as an analytic function of a path parameter s, with exact derivatives.

A path says *where* the platform goes; :mod:`magbot6d.motion.timing` says *when* (a time law s(t) chosen so that
both movers stay within their limits). Every path here evaluates ``p(s)``, ``dp/ds`` and ``d2p/ds2`` in closed
form for s in ``[0, length]``, so the feed-forward signals of a timed path are exact.

Poses are (x, y, z, alpha, beta, gamma) in m and rad; the default numbers are those of the paper's lab plant
(4 x 3 tiles, 960 mm x 720 mm, centre (480, 360) mm).
"""

from __future__ import annotations

import math
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import ConfigError

FloatArray = NDArray[np.float64]

PathSample = tuple[FloatArray, FloatArray, FloatArray]
"""(pose, dpose/ds, d2pose/ds2), each (N, 6)."""


class Path(ABC):
    """A platform path over s in ``[0, length]``."""

    name: str = "path"

    @property
    @abstractmethod
    def length(self) -> float:
        """End value of the path parameter (its unit is the path's own: rad of phase, or 1 for a line)."""

    @abstractmethod
    def evaluate(self, s: ArrayLike) -> PathSample:
        """Pose and its first two derivatives with respect to s, each (N, 6), for s of shape (N,)."""


def _s(s: ArrayLike) -> FloatArray:
    return np.atleast_1d(np.asarray(s, dtype=float))


def _pose(values: Sequence[float], name: str) -> FloatArray:
    p = np.asarray(values, dtype=float)
    if p.shape != (6,) or not np.isfinite(p).all():
        raise ConfigError(f"{name} must be 6 finite numbers (x, y, z, alpha, beta, gamma in m, rad), got {values!r}")
    return p


@dataclass(frozen=True)
class LinePath(Path):
    """Straight line in pose space from ``start`` to ``end``; s in [0, 1]."""

    start: tuple[float, ...]
    end: tuple[float, ...]
    name: str = "line"

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", tuple(_pose(self.start, "LinePath.start")))
        object.__setattr__(self, "end", tuple(_pose(self.end, "LinePath.end")))

    @property
    def length(self) -> float:
        return 1.0

    def evaluate(self, s: ArrayLike) -> PathSample:
        s = _s(s)
        p0, p1 = np.asarray(self.start), np.asarray(self.end)
        delta = p1 - p0
        pose = p0 + s[:, None] * delta
        return pose, np.repeat(delta[None, :], s.shape[0], axis=0), np.zeros_like(pose)


class _PhasePath(Path):
    """A path whose parameter s is a phase, rad, over ``turns`` full turns."""

    turns: float

    @property
    def length(self) -> float:
        return 2.0 * math.pi * self.turns


@dataclass(frozen=True)
class CircleSineZPath(_PhasePath):
    """Circle in x, y plus a sine in z (the paper's first multi-axis motion); s is the circle's phase, rad.

    x = cx + r cos s,  y = cy + r sin s,  z = z0 + a_z sin(k s),  alpha, beta, gamma constant.
    The defaults are the benchmark's form: x = 480 + 80 cos s, y = 360 + 80 sin s, z = 240 + 30 sin 3.5 s (mm).
    """

    centre: tuple[float, float] = (0.480, 0.360)
    radius: float = 0.080
    z_centre: float = 0.240
    z_amplitude: float = 0.030
    z_ratio: float = 3.5
    turns: float = 2.0
    gamma: float = 0.0
    name: str = "circle_sine_z"

    def evaluate(self, s: ArrayLike) -> PathSample:
        s = _s(s)
        n = s.shape[0]
        c, sn = np.cos(s), np.sin(s)
        k = self.z_ratio
        zs, zc = np.sin(k * s), np.cos(k * s)
        p, dp, ddp = np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
        p[:, 0] = self.centre[0] + self.radius * c
        p[:, 1] = self.centre[1] + self.radius * sn
        p[:, 2] = self.z_centre + self.z_amplitude * zs
        p[:, 5] = self.gamma
        dp[:, 0], dp[:, 1], dp[:, 2] = -self.radius * sn, self.radius * c, self.z_amplitude * k * zc
        ddp[:, 0], ddp[:, 1] = -self.radius * c, -self.radius * sn
        ddp[:, 2] = -self.z_amplitude * k * k * zs
        return p, dp, ddp


@dataclass(frozen=True)
class HelixPath(_PhasePath):
    """Extending-radius helix in x, y, z (the paper's second multi-axis motion); s is the phase, rad.

    r(s) = r0 + (r1 - r0) s / L,  x = cx + r cos s,  y = cy + r sin s,  z = z0 + (z1 - z0) s / L, L = 2 pi turns.
    """

    centre: tuple[float, float] = (0.480, 0.360)
    radius_start: float = 0.020
    radius_end: float = 0.120
    z_start: float = 0.215
    z_end: float = 0.265
    turns: float = 3.0
    gamma: float = 0.0
    name: str = "helix"

    def evaluate(self, s: ArrayLike) -> PathSample:
        s = _s(s)
        n = s.shape[0]
        big_l = self.length
        dr = (self.radius_end - self.radius_start) / big_l
        dz = (self.z_end - self.z_start) / big_l
        r = self.radius_start + dr * s
        c, sn = np.cos(s), np.sin(s)
        p, dp, ddp = np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
        p[:, 0] = self.centre[0] + r * c
        p[:, 1] = self.centre[1] + r * sn
        p[:, 2] = self.z_start + dz * s
        p[:, 5] = self.gamma
        dp[:, 0] = dr * c - r * sn
        dp[:, 1] = dr * sn + r * c
        dp[:, 2] = dz
        ddp[:, 0] = -2.0 * dr * sn - r * c
        ddp[:, 1] = 2.0 * dr * c - r * sn
        return p, dp, ddp


@dataclass(frozen=True)
class TiltPath(_PhasePath):
    """Cosine in alpha plus sine in beta at a fixed position (the paper's third multi-axis motion).

    alpha = A cos s, beta = B sin s; x, y, z, gamma fixed at ``position`` = (x, y, z, gamma). s is the phase, rad.
    The position must let both movers rotate fully (see :func:`magbot6d.workspace.full_rotation_poses`).
    """

    position: tuple[float, float, float, float]
    alpha_amplitude: float = math.radians(12.0)
    beta_amplitude: float = math.radians(12.0)
    turns: float = 2.0
    name: str = "tilt_cos_sin"

    def evaluate(self, s: ArrayLike) -> PathSample:
        s = _s(s)
        n = s.shape[0]
        x, y, z, gamma = self.position
        c, sn = np.cos(s), np.sin(s)
        a, b = self.alpha_amplitude, self.beta_amplitude
        p, dp, ddp = np.zeros((n, 6)), np.zeros((n, 6)), np.zeros((n, 6))
        p[:, 0], p[:, 1], p[:, 2], p[:, 5] = x, y, z, gamma
        p[:, 3], p[:, 4] = a * c, b * sn
        dp[:, 3], dp[:, 4] = -a * sn, b * c
        ddp[:, 3], ddp[:, 4] = -a * c, -b * sn
        return p, dp, ddp
