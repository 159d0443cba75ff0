"""Sampled platform trajectories: pose, velocity and acceleration at a fixed period, and their mover setpoints.

A :class:`PlatformTrajectory` is what every motion in :mod:`magbot6d.motion` produces and what
:func:`magbot6d.motion.run.run` streams into a :class:`~magbot6d.backends.base.Backend`. All values are SI
(s, m, rad). Velocities and accelerations are the analytic derivatives of the path (chain rule through the time
law), never finite differences, so the feed-forward the movers receive carries no numerical lag.

Named index ranges (:class:`Segment`) mark the parts of a trajectory (an approach, the motion proper, a dwell)
so that experiments can evaluate only the samples that belong to a motion.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.cell.backend import SetpointBlock
from magbot6d.cell.plan import Segment
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant, PlatformGeometry
from magbot6d.kinematics import Kinematics

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.motion.feedforward import LoadModel

FloatArray = NDArray[np.float64]

DEFAULT_PERIOD = 0.001
"""Sample period of trajectories, s (a typical TwinCAT PLC task, docs/conventions.md)."""

_PERIOD_TOLERANCE = 1e-9
"""Relative tolerance on the spacing of samples."""


class MoverTrajectory(NamedTuple):
    """Mover (x, y, gamma) positions, velocities and accelerations, each (N, 2, 3), SI units."""

    position: FloatArray
    velocity: FloatArray
    acceleration: FloatArray


def _frozen(values: ArrayLike, shape: tuple[int, ...], name: str) -> FloatArray:
    array = np.array(values, dtype=float)
    if array.shape != shape:
        raise ConfigError(f"PlatformTrajectory.{name} must have shape {shape}, got {array.shape}")
    if not np.isfinite(array).all():
        raise ConfigError(f"PlatformTrajectory.{name} holds NaN or inf; every sample must be finite")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class PlatformTrajectory:
    """A platform trajectory sampled at a fixed period.

    Attributes:
        time: (N,) sample times, s, equally spaced by :attr:`period`.
        pose: (N, 6) platform poses (x, y, z, alpha, beta, gamma), m and rad.
        velocity: (N, 6) their time derivatives, m/s and rad/s.
        acceleration: (N, 6) second derivatives, m/s^2 and rad/s^2.
        name: a label for logs and reports.
        segments: named sample ranges (e.g. ``("approach", 0, 812)``); may be empty.
    """

    time: FloatArray
    pose: FloatArray
    velocity: FloatArray
    acceleration: FloatArray
    name: str = "trajectory"
    segments: tuple[Segment, ...] = field(default=())

    def __post_init__(self) -> None:
        time = np.array(self.time, dtype=float)
        if time.ndim != 1 or time.shape[0] < 1:
            raise ConfigError(f"PlatformTrajectory.time must be a non-empty 1-D array, got shape {time.shape}")
        n = time.shape[0]
        object.__setattr__(self, "time", _frozen(time, (n,), "time"))
        for name in ("pose", "velocity", "acceleration"):
            object.__setattr__(self, name, _frozen(getattr(self, name), (n, 6), name))
        if n > 1:
            steps = np.diff(self.time)
            period = float(steps[0])
            if period <= 0.0 or np.max(np.abs(steps - period)) > _PERIOD_TOLERANCE * max(period, 1.0) * 10:
                raise ConfigError(
                    "PlatformTrajectory.time must be strictly increasing with a fixed period; "
                    f"got steps between {steps.min():.3e} s and {steps.max():.3e} s"
                )
        segments = tuple(Segment(str(s[0]), int(s[1]), int(s[2])) for s in self.segments)
        for seg in segments:
            if not 0 <= seg.start <= seg.stop <= n:
                raise ConfigError(f"segment {seg} lies outside the trajectory's {n} samples")
        object.__setattr__(self, "segments", segments)

    # ------------------------------------------------------------------ basic properties
    def __len__(self) -> int:
        return int(self.time.shape[0])

    @property
    def period(self) -> float:
        """Sample period, s (:data:`DEFAULT_PERIOD` for a single sample)."""
        if len(self) < 2:
            return DEFAULT_PERIOD
        return float((self.time[-1] - self.time[0]) / (len(self) - 1))

    @property
    def duration(self) -> float:
        """Time from the first to the last sample, s."""
        return float(self.time[-1] - self.time[0])

    @property
    def start_pose(self) -> FloatArray:
        """(6,) first pose."""
        return self.pose[0]

    @property
    def end_pose(self) -> FloatArray:
        """(6,) last pose."""
        return self.pose[-1]

    def segment(self, name: str) -> slice:
        """The sample range of the first segment called ``name``."""
        for seg in self.segments:
            if seg.name == name:
                return slice(seg.start, seg.stop)
        known = ", ".join(s.name for s in self.segments) or "none"
        raise KeyError(f"trajectory {self.name!r} has no segment {name!r} (segments: {known})")

    # ------------------------------------------------------------------ construction helpers
    @classmethod
    def from_function(
        cls,
        function: Callable[[FloatArray], tuple[ArrayLike, ArrayLike, ArrayLike]],
        duration: float,
        period: float = DEFAULT_PERIOD,
        name: str = "trajectory",
    ) -> PlatformTrajectory:
        """Sample ``function(t) -> (pose, velocity, acceleration)`` (each (N, 6)) on ``0, period, .., duration``.

        ``duration`` must be a whole number of periods (to within 1e-6 of a period).
        """
        count = _period_count(duration, period)
        time = sample_times(count, period)
        pose, velocity, acceleration = function(time)
        return cls(
            time, np.asarray(pose), np.asarray(velocity), np.asarray(acceleration), name, (Segment(name, 0, count + 1),)
        )

    @classmethod
    def dwell(
        cls, pose: ArrayLike, duration: float, period: float = DEFAULT_PERIOD, name: str = "dwell"
    ) -> PlatformTrajectory:
        """Stand still at ``pose`` for ``duration`` seconds (a whole number of periods; at least one sample)."""
        count = _period_count(duration, period)
        p = np.asarray(pose, dtype=float).reshape(1, 6)
        time = sample_times(count, period)
        zeros = np.zeros((count + 1, 6))
        return cls(time, np.repeat(p, count + 1, axis=0), zeros, zeros, name, (Segment(name, 0, count + 1),))

    def hold(self, duration: float, name: str = "dwell") -> PlatformTrajectory:
        """This trajectory followed by ``duration`` seconds at its end pose (the end must be at rest)."""
        if duration <= 0.0:
            return self
        count = _period_count(duration, self.period)
        if count == 0:
            return self
        rest = PlatformTrajectory.dwell(self.end_pose, (count - 1) * self.period, self.period, name)
        return self.then(rest)

    def then(self, *others: PlatformTrajectory, name: str | None = None) -> PlatformTrajectory:
        """This trajectory followed by ``others``, each starting one period after the previous one ends.

        Segments are kept (with shifted indices). Periods must agree; continuity of the poses is the caller's
        business and is checked by :func:`magbot6d.motion.guard.check_trajectory`.
        """
        return concatenate((self, *others), name=name or self.name)

    def shifted(self, offset: float) -> PlatformTrajectory:
        """The same trajectory with ``offset`` seconds added to every time."""
        return PlatformTrajectory(
            self.time + offset, self.pose, self.velocity, self.acceleration, self.name, self.segments
        )

    def renamed(self, name: str) -> PlatformTrajectory:
        """The same trajectory under another name (segments unchanged)."""
        return PlatformTrajectory(self.time, self.pose, self.velocity, self.acceleration, name, self.segments)

    def slice(self, start: int, stop: int) -> PlatformTrajectory:
        """Samples ``start:stop`` (segments clipped to the range)."""
        n = len(self)
        start, stop, _ = slice(start, stop).indices(n)
        segments = tuple(
            Segment(s.name, max(s.start, start) - start, min(s.stop, stop) - start)
            for s in self.segments
            if s.stop > start and s.start < stop
        )
        return PlatformTrajectory(
            self.time[start:stop],
            self.pose[start:stop],
            self.velocity[start:stop],
            self.acceleration[start:stop],
            self.name,
            segments,
        )

    # ------------------------------------------------------------------ interpolation
    def sample(self, times: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Pose, velocity and acceleration at arbitrary ``times`` inside the trajectory, each (M, 6).

        Quintic Hermite interpolation between samples from their pose, velocity and acceleration: exact for
        paths that are quintic polynomials between samples, continuous in pose, velocity and acceleration.
        """
        t = np.atleast_1d(np.asarray(times, dtype=float))
        if len(self) == 1:
            m = t.shape[0]
            return (
                np.repeat(self.pose, m, axis=0),
                np.repeat(self.velocity, m, axis=0),
                np.repeat(self.acceleration, m, axis=0),
            )
        t0, h = float(self.time[0]), self.period
        eps = 1e-9 * h
        if np.any(t < t0 - eps) or np.any(t > self.time[-1] + eps):
            raise ConfigError(
                f"sample times must lie within {t0:.6f}-{self.time[-1]:.6f} s of trajectory {self.name!r}"
            )
        k = np.clip(np.floor((t - t0) / h).astype(int), 0, len(self) - 2)
        u = np.clip((t - self.time[k]) / h, 0.0, 1.0)[:, None]
        p0, v0, a0 = self.pose[k], self.velocity[k] * h, self.acceleration[k] * h * h
        p1, v1, a1 = self.pose[k + 1], self.velocity[k + 1] * h, self.acceleration[k + 1] * h * h
        # Quintic Hermite basis on u in [0, 1] with endpoint values, slopes and curvatures.
        c0, c1, c2 = p0, v0, 0.5 * a0
        c3 = 10 * (p1 - p0) - 6 * v0 - 4 * v1 - 1.5 * a0 + 0.5 * a1
        c4 = -15 * (p1 - p0) + 8 * v0 + 7 * v1 + 1.5 * a0 - a1
        c5 = 6 * (p1 - p0) - 3 * v0 - 3 * v1 - 0.5 * a0 + 0.5 * a1
        pose = c0 + u * (c1 + u * (c2 + u * (c3 + u * (c4 + u * c5))))
        vel = c1 + u * (2 * c2 + u * (3 * c3 + u * (4 * c4 + u * 5 * c5)))
        acc = 2 * c2 + u * (6 * c3 + u * (12 * c4 + u * 20 * c5))
        return pose, vel / h, acc / (h * h)

    def resample(self, period: float) -> PlatformTrajectory:
        """The trajectory at another sample period (see :meth:`sample`); the duration is rounded down."""
        if not (math.isfinite(period) and period > 0.0):
            raise ConfigError(f"period must be a positive number of seconds, got {period!r}")
        count = math.floor(self.duration / period + 1e-6)
        time = self.time[0] + np.arange(count + 1) * period
        pose, vel, acc = self.sample(time)
        scale = (count + 1) / max(len(self), 1)
        segments = tuple(
            Segment(s.name, min(round(s.start * scale), count + 1), min(round(s.stop * scale), count + 1))
            for s in self.segments
        )
        return PlatformTrajectory(time, pose, vel, acc, self.name, segments)

    # ------------------------------------------------------------------ movers
    def movers(self, geometry: PlatformGeometry | Plant | None = None) -> MoverTrajectory:
        """Mover (x, y, gamma) positions, velocities, accelerations, each (N, 2, 3), by IK and exact rates."""
        kin = _kinematics(geometry)
        position = kin.inverse_batch(self.pose)
        velocity, acceleration = kin.mover_rates_batch(self.pose, self.velocity, self.acceleration)
        return MoverTrajectory(position, velocity, acceleration)

    def to_setpoints(self, plant: Plant | None = None, feedforward: LoadModel | None = None) -> SetpointBlock:
        """Six-axis mover setpoints: (x, y, gamma) from the IK, z = flight height, alpha = beta = 0.

        ``feedforward``: a load model (:class:`~magbot6d.mechanism.load.MagBotLoad`) fills the block's
        ``wrench_feedforward`` with the MagBot's inverse dynamics along the plan; None leaves it empty (a
        :class:`~magbot6d.backends.sim.SimBackend` then computes it itself unless told not to).
        """
        geometry = plant.platform if plant is not None else None
        block = mover_setpoints(self.movers(geometry), np.array(self.time), plant, platform=np.array(self.pose))
        if feedforward is not None:
            from magbot6d.motion.feedforward import wrench_feedforward

            block = wrench_feedforward(block, feedforward)
        return block


def mover_setpoints(
    movers: MoverTrajectory, time: ArrayLike, plant: Plant | None = None, platform: ArrayLike | None = None
) -> SetpointBlock:
    """Six-axis mover setpoints from (x, y, gamma) ones: z = the plant's flight height, alpha = beta = 0.

    ``time``: (N,) planned times; ``platform``: (N, 6) platform set poses for the logs, or None (mover-only moves).
    """
    flight = (plant.platform if plant is not None else PlatformGeometry()).flight_height
    n = movers.position.shape[0]
    out = []
    for values, z in ((movers.position, flight), (movers.velocity, 0.0), (movers.acceleration, 0.0)):
        six = np.zeros((n, 2, 6))
        six[:, :, 0:2] = values[:, :, 0:2]
        six[:, :, 2] = z
        six[:, :, 5] = values[:, :, 2]
        out.append(six)
    return SetpointBlock(
        np.asarray(time, dtype=float), out[0], out[1], out[2], None if platform is None else np.asarray(platform)
    )


def concatenate(parts: Sequence[PlatformTrajectory], name: str | None = None) -> PlatformTrajectory:
    """Join trajectories end to end; part ``i + 1`` starts one period after part ``i`` ends."""
    parts = [p for p in parts if len(p)]
    if not parts:
        raise ConfigError("concatenate needs at least one non-empty trajectory")
    sampled = [p.period for p in parts if len(p) > 1]
    period = sampled[0] if sampled else DEFAULT_PERIOD
    for other in sampled[1:]:
        if abs(other - period) > 1e-9 * period:
            raise ConfigError(f"cannot join trajectories with periods {period:.6g} s and {other:.6g} s; resample first")
    times, poses, vels, accs = [], [], [], []
    segments: list[Segment] = []
    offset_t = float(parts[0].time[0])
    offset_i = 0
    for part in parts:
        times.append(part.time - part.time[0] + offset_t)
        poses.append(part.pose)
        vels.append(part.velocity)
        accs.append(part.acceleration)
        own = part.segments or (Segment(part.name, 0, len(part)),)
        segments.extend(Segment(s.name, s.start + offset_i, s.stop + offset_i) for s in own)
        offset_t = float(times[-1][-1]) + period
        offset_i += len(part)
    return PlatformTrajectory(
        np.concatenate(times),
        np.concatenate(poses),
        np.concatenate(vels),
        np.concatenate(accs),
        name or parts[0].name,
        tuple(segments),
    )


def sample_times(count: int, period: float) -> FloatArray:
    """``count + 1`` sample times ``0, period, .., count * period``, s."""
    return np.asarray(np.arange(count + 1) * period, dtype=np.float64)


def _period_count(duration: float, period: float) -> int:
    if not (math.isfinite(period) and period > 0.0):
        raise ConfigError(f"period must be a positive number of seconds, got {period!r}")
    if not (math.isfinite(duration) and duration >= 0.0):
        raise ConfigError(f"duration must be a non-negative number of seconds, got {duration!r}")
    count = round(duration / period)
    if abs(count * period - duration) > 1e-6 * period:
        raise ConfigError(f"duration {duration} s is not a whole number of periods of {period} s")
    return int(count)


_KINEMATICS: dict[PlatformGeometry, Kinematics] = {}


def _kinematics(geometry: PlatformGeometry | Plant | None) -> Kinematics:
    if isinstance(geometry, Plant):
        geometry = geometry.platform
    geometry = PlatformGeometry() if geometry is None else geometry
    kin = _KINEMATICS.get(geometry)
    if kin is None:
        kin = _KINEMATICS[geometry] = Kinematics(geometry)
    return kin
