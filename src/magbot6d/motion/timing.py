"""Timing to the movers' limits: time laws for paths, checked on the sampled mover trajectories.

What counts are the *movers'* limits (:class:`MotionLimits`, from :class:`~magbot6d.geometry.MoverSpec`): x-y
speed, acceleration and jerk as vector norms per mover, and yaw rate, acceleration and jerk per mover. The
platform's own rates follow through the kinematics, which are nonlinear in z and gamma.

Two time laws:

* **Periodic and other analytic paths** (:func:`time_path`): ``s(t) = sigma(r t)`` where ``sigma`` is a fixed
  unit-rate law (smooth ramp in, constant rate 1, smooth ramp out; the ramps are quintic "smootherstep"
  velocity profiles, so acceleration and jerk are continuous and the motion starts and ends at rest). Under a
  pure time scaling every mover velocity scales with ``r``, acceleration with ``r^2`` and jerk with ``r^3``, so
  the fastest admissible rate follows exactly from the peaks of the unit-rate motion.
* **Point-to-point moves** (:func:`point_to_point`): ruckig's jerk-limited, time-optimal profile on the path
  parameter of a straight line in pose space. Its limits on ``s`` are derived from the mover Jacobian along the
  line (path-wide maxima), so they are exact, and the move truly time-optimal, whenever the map from ``s`` to the
  movers is linear (translations in x, y, rotations in alpha, beta); with z or gamma in the move they are
  conservative.

Either way the result is verified on the sampled mover trajectory (:func:`mover_peaks`) before it is returned.
Jerk is verified by differencing the sampled mover accelerations; feed-forward never uses finite differences.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, fields, replace
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.paths import LinePath, Path
from magbot6d.motion.trajectory import (
    DEFAULT_PERIOD,
    PlatformTrajectory,
    Segment,
    _kinematics,
    concatenate,
    sample_times,
)

FloatArray = NDArray[np.float64]

_CHECK_SLACK = 1e-6
"""Relative slack when comparing sampled peaks against limits (float round-off only)."""


@dataclass(frozen=True)
class MotionLimits:
    """Limits every mover must respect along a motion (SI). Build with :meth:`from_plant`.

    Attributes:
        velocity: largest x-y speed of a mover, m/s.
        acceleration: largest x-y acceleration norm, m/s^2.
        jerk: largest x-y jerk norm, m/s^3.
        yaw_velocity: largest |yaw rate|, rad/s.
        yaw_acceleration: largest |yaw acceleration|, rad/s^2.
        yaw_jerk: largest |yaw jerk|, rad/s^3.
    """

    velocity: float
    acceleration: float
    jerk: float
    yaw_velocity: float
    yaw_acceleration: float
    yaw_jerk: float

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"MotionLimits.{f.name} must be a positive finite number, got {value!r}")

    @classmethod
    def from_plant(
        cls,
        plant: Plant = LAB_PLANT,
        *,
        velocity: float | None = None,
        acceleration: float | None = None,
        jerk: float | None = None,
        yaw_velocity: float | None = None,
        yaw_acceleration: float | None = None,
        yaw_jerk: float | None = None,
    ) -> MotionLimits:
        """The plant's mover limits, optionally lowered; a value above the mover's own limit raises."""
        spec = plant.mover
        own = cls(
            spec.velocity_max,
            spec.acceleration_max,
            spec.jerk_max,
            spec.yaw_velocity_max,
            spec.yaw_acceleration_max,
            spec.yaw_jerk_max,
        )
        asked = {
            "velocity": velocity,
            "acceleration": acceleration,
            "jerk": jerk,
            "yaw_velocity": yaw_velocity,
            "yaw_acceleration": yaw_acceleration,
            "yaw_jerk": yaw_jerk,
        }
        changes = {}
        for name, value in asked.items():
            if value is None:
                continue
            limit = getattr(own, name)
            if not value <= limit * (1.0 + 1e-12):
                raise ConfigError(
                    f"requested {name} limit {value!r} exceeds the mover's own limit {limit:g} (SI units); "
                    "lower it or change the plant's MoverSpec"
                )
            changes[name] = float(value)
        return replace(own, **changes)

    @classmethod
    def paper_single_axis(cls, plant: Plant = LAB_PLANT) -> MotionLimits:
        """The paper's single-axis runs: mover set velocity 0.5 m/s and 20 deg/s."""
        return cls.from_plant(plant, velocity=0.5, yaw_velocity=math.radians(20.0))

    def scaled(self, factor: float) -> MotionLimits:
        """Every limit times ``factor`` (0 < factor <= 1), e.g. to keep a margin."""
        if not 0.0 < factor <= 1.0:
            raise ConfigError(f"scale factor must be in (0, 1], got {factor!r}")
        return MotionLimits(*(getattr(self, f.name) * factor for f in fields(self)))


class MoverPeaks(NamedTuple):
    """Peaks over both movers of a sampled motion (SI); the same fields as :class:`MotionLimits`."""

    velocity: float
    acceleration: float
    jerk: float
    yaw_velocity: float
    yaw_acceleration: float
    yaw_jerk: float

    def ratios(self, limits: MotionLimits) -> dict[str, float]:
        """Each peak divided by its limit (1.0 = at the limit)."""
        return {name: getattr(self, name) / getattr(limits, name) for name in self._fields}

    def violations(self, limits: MotionLimits) -> list[str]:
        """Names of the limits the peaks exceed (with round-off slack)."""
        return [name for name, ratio in self.ratios(limits).items() if ratio > 1.0 + _CHECK_SLACK]


def mover_kinematic_signals(trajectory: PlatformTrajectory, plant: Plant = LAB_PLANT) -> dict[str, FloatArray]:
    """Per-sample mover signals, each (N, 2): x-y speed, acceleration and jerk norms; |yaw rate, acc, jerk|.

    Velocity and acceleration come from the exact kinematic rates; jerk from differencing the sampled
    accelerations at the trajectory's period (a verification signal only).
    """
    movers = trajectory.movers(plant.platform)
    vel, acc = movers.velocity, movers.acceleration
    jerk = np.gradient(acc, trajectory.period, axis=0) if len(trajectory) > 2 else np.zeros_like(acc)
    return {
        "velocity": np.hypot(vel[:, :, 0], vel[:, :, 1]),
        "acceleration": np.hypot(acc[:, :, 0], acc[:, :, 1]),
        "jerk": np.hypot(jerk[:, :, 0], jerk[:, :, 1]),
        "yaw_velocity": np.abs(vel[:, :, 2]),
        "yaw_acceleration": np.abs(acc[:, :, 2]),
        "yaw_jerk": np.abs(jerk[:, :, 2]),
    }


def mover_peaks(trajectory: PlatformTrajectory, plant: Plant = LAB_PLANT) -> MoverPeaks:
    """Peak mover speed, acceleration, jerk (x-y norms) and yaw rates over a sampled trajectory."""
    signals = mover_kinematic_signals(trajectory, plant)
    return MoverPeaks(*(float(np.max(signals[name])) for name in MoverPeaks._fields))


# ---------------------------------------------------------------------------------------------- time law
@dataclass(frozen=True)
class SmoothRateLaw:
    """Unit-rate time law over a path of ``length``: smooth ramp to rate 1, hold, smooth ramp to rest.

    The ramps are quintic smootherstep profiles of ds/dtau over ``2 * ramp`` units of time each, covering
    ``ramp`` path units each; ``ramp`` is cut to ``length / 2`` for short paths.
    """

    length: float
    ramp: float

    @property
    def ramp_length(self) -> float:
        """Path units covered by each ramp."""
        return min(self.ramp, 0.5 * self.length)

    @property
    def duration(self) -> float:
        """Unit-rate duration tau_end = length + 2 * ramp_length."""
        return self.length + 2.0 * self.ramp_length

    def evaluate(self, tau: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
        """sigma, dsigma/dtau, d2sigma/dtau2 at unit-rate times ``tau`` in [0, duration]."""
        big_l = self.ramp_length
        if big_l <= 0.0:
            z = np.zeros_like(tau)
            return z, z, z
        big_t = 2.0 * big_l
        end = self.duration
        tau = np.clip(tau, 0.0, end)
        sigma = np.empty_like(tau)
        rate = np.empty_like(tau)
        accel = np.empty_like(tau)
        up = tau < big_t
        down = tau > end - big_t
        flat = ~(up | down)

        def ramp(t: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
            u = t / big_t
            s_int = big_t * u**4 * (u * (u - 3.0) + 2.5)
            s = u**3 * (u * (6.0 * u - 15.0) + 10.0)
            ds = 30.0 * u**2 * (u - 1.0) ** 2 / big_t
            return s_int, s, ds

        sigma[up], rate[up], accel[up] = ramp(tau[up])
        sigma[flat], rate[flat], accel[flat] = big_l + (tau[flat] - big_t), 1.0, 0.0
        s_int, s, ds = ramp(end - tau[down])
        sigma[down], rate[down], accel[down] = self.length - s_int, s, -ds
        return sigma, rate, accel


def _timed(path: Path, sigma: FloatArray, rate: FloatArray, accel: FloatArray) -> tuple[FloatArray, ...]:
    p, dp, ddp = path.evaluate(sigma)
    vel = dp * rate[:, None]
    acc = ddp * (rate**2)[:, None] + dp * accel[:, None]
    return p, vel, acc


def _unit_rate_peaks(path: Path, law: SmoothRateLaw, plant: Plant, samples: int = 20001) -> MoverPeaks:
    tau = np.linspace(0.0, law.duration, samples)
    sigma, rate, accel = law.evaluate(tau)
    p, v, a = _timed(path, sigma, rate, accel)
    traj = PlatformTrajectory(tau, p, v, a, path.name)
    return mover_peaks(traj, plant)


def max_rate(path: Path, plant: Plant = LAB_PLANT, limits: MotionLimits | None = None, ramp: float = math.pi) -> float:
    """The largest rate r (path units per second) at which :func:`time_path` keeps every mover limit."""
    limits = MotionLimits.from_plant(plant) if limits is None else limits
    law = SmoothRateLaw(path.length, ramp)
    peaks = _unit_rate_peaks(path, law, plant)
    rate = math.inf
    for name, power in (
        ("velocity", 1),
        ("acceleration", 2),
        ("jerk", 3),
        ("yaw_velocity", 1),
        ("yaw_acceleration", 2),
        ("yaw_jerk", 3),
    ):
        peak = getattr(peaks, name)
        if peak > 0.0:
            rate = min(rate, (getattr(limits, name) / peak) ** (1.0 / power))
    if not math.isfinite(rate):
        raise ConfigError(f"path {path.name!r} does not move the movers; nothing to time")
    return rate


def time_path(
    path: Path,
    plant: Plant = LAB_PLANT,
    *,
    rate: float | None = None,
    limits: MotionLimits | None = None,
    ramp: float = math.pi,
    margin: float = 0.97,
    period: float = DEFAULT_PERIOD,
    name: str | None = None,
) -> PlatformTrajectory:
    """Time ``path`` with a smooth-rate law (see the module docstring) and sample it every ``period``.

    Args:
        path: the geometric path.
        plant: whose movers' limits count (and whose geometry gives the IK).
        rate: the plateau rate in path units per second (for the phase paths: the angular frequency in rad/s);
            None picks ``margin`` times the fastest admissible rate. A rate above the admissible one raises.
        limits: the limits to respect; default: the plant's mover limits.
        ramp: path units covered by each of the ramps in and out.
        margin: share of the fastest rate used when ``rate`` is None.
        period: sample period, s.
        name: trajectory name; default the path's name.

    The plateau rate is lowered by less than one period's worth so that the motion ends exactly on a sample.
    The result is checked on its sampled mover trajectory; a violation raises :class:`ConfigError`.
    """
    limits = MotionLimits.from_plant(plant) if limits is None else limits
    fastest = max_rate(path, plant, limits, ramp)
    if rate is None:
        rate = margin * fastest
    elif not (math.isfinite(rate) and rate > 0.0):
        raise ConfigError(f"rate must be a positive number of path units per second, got {rate!r}")
    elif rate > fastest * (1.0 + 1e-9):
        raise ConfigError(
            f"path {path.name!r} at rate {rate:.4g}/s exceeds the mover limits; the fastest admissible rate is "
            f"{fastest:.4g}/s (period of one turn {2 * math.pi / fastest:.3f} s for phase paths)"
        )
    law = SmoothRateLaw(path.length, ramp)
    count = max(1, math.ceil(law.duration / (rate * period) - 1e-9))
    rate = law.duration / (count * period)
    t = sample_times(count, period)
    sigma, srate, saccel = law.evaluate(t * rate)
    pose, vel, acc = _timed(path, sigma, srate * rate, saccel * rate * rate)
    label = name or path.name
    traj = PlatformTrajectory(t, pose, vel, acc, label, (Segment(label, 0, count + 1),))
    _verify(traj, plant, limits)
    return traj


def _verify(traj: PlatformTrajectory, plant: Plant, limits: MotionLimits) -> MoverPeaks:
    peaks = mover_peaks(traj, plant)
    # Jerk from differences of sampled accelerations carries a discretisation error; allow 2 %.
    bad = [n for n in peaks.violations(limits) if not (n.endswith("jerk") and peaks.ratios(limits)[n] < 1.02)]
    if bad:
        ratios = peaks.ratios(limits)
        detail = ", ".join(f"{n} at {ratios[n]:.3f} x its limit" for n in bad)
        raise ConfigError(f"timed trajectory {traj.name!r} breaks mover limits: {detail}")
    return peaks


# ---------------------------------------------------------------------------------------------- point to point
def _line_bounds(path: LinePath, plant: Plant, limits: MotionLimits, samples: int = 401) -> tuple[float, float, float]:
    """Limits on ds/dt, d2s/dt2, d3s/dt3 that keep every mover limit along the line (see module docstring)."""
    s = np.linspace(0.0, 1.0, samples)
    p, dp, _ = path.evaluate(s)
    kin = _kinematics(plant.platform)
    v1, a2 = kin.mover_rates_batch(p, dp, np.zeros_like(p))  # mover rates at ds/dt = 1, d2s/dt2 = 0
    a3 = np.gradient(a2, s, axis=0)  # d(a2)/ds, for the jerk bound only

    def norms(x: FloatArray) -> tuple[float, float]:
        return float(np.max(np.hypot(x[:, :, 0], x[:, :, 1]))), float(np.max(np.abs(x[:, :, 2])))

    (vx, vg), (ax, ag), (jx, jg) = norms(v1), norms(a2), norms(a3)
    groups = [
        (vx, ax, jx, limits.velocity, limits.acceleration, limits.jerk),
        (vg, ag, jg, limits.yaw_velocity, limits.yaw_acceleration, limits.yaw_jerk),
    ]
    groups = [g for g in groups if g[0] > 1e-12]
    if not groups:
        return math.inf, math.inf, math.inf
    vs = min(vl / v for v, _, _, vl, _, _ in groups)
    for _v, a, _, _, al, _ in groups:
        if a > 0.0 and a * vs * vs > 0.5 * al:
            vs = min(vs, math.sqrt(0.5 * al / a))
    while True:
        acc_s = min((al - a * vs * vs) / v for v, a, _, _, al, _ in groups)
        if all(jl - j * vs**3 - 3.0 * a * vs * acc_s >= 0.5 * jl for _v, a, j, _, _, jl in groups):
            break
        vs *= 0.9
        if vs < 1e-9:  # pragma: no cover - only for degenerate inputs
            raise ConfigError("cannot find admissible limits for this point-to-point move")
    jerk_s = min((jl - j * vs**3 - 3.0 * a * vs * acc_s) / v for v, a, j, _, _, jl in groups)
    return vs, acc_s, jerk_s


def unit_profile(
    max_velocity: float, max_acceleration: float, max_jerk: float, period: float, failure: str
) -> tuple[Any, Any]:
    """ruckig's jerk-limited, time-optimal rest-to-rest profile of one parameter from 0 to 1: (result, profile).

    Raises ConfigError(``failure``) when ruckig cannot plan it.
    """
    import ruckig

    otg = ruckig.Ruckig(1, period)
    inp = ruckig.InputParameter(1)
    inp.current_position, inp.current_velocity, inp.current_acceleration = [0.0], [0.0], [0.0]
    inp.target_position, inp.target_velocity, inp.target_acceleration = [1.0], [0.0], [0.0]
    profile = ruckig.Trajectory(1)
    for nudge in range(6):
        # ruckig (0.19) fails on a few exactly degenerate limit combinations (a profile on the boundary
        # between its cases); limits lower by a few parts in 1e7 avoid them.
        inp.max_velocity = [max_velocity * (1.0 - 1e-7 * nudge)]
        inp.max_acceleration = [max_acceleration * (1.0 - 2e-7 * nudge)]
        inp.max_jerk = [max_jerk * (1.0 - 3e-7 * nudge)]
        try:
            result = otg.calculate(inp, profile)
            break
        except ruckig.RuckigError:
            if nudge == 5:
                raise ConfigError(failure) from None
    return result, profile


def sample_unit_profile(profile: Any, period: float) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """Sample times and s, ds/dt, d2s/dt2 of a :func:`unit_profile`, every ``period``.

    Samples run to the first period at or after the profile's end (at rest there, s = 1): time-optimal.
    """
    count = max(1, math.ceil(profile.duration / period - 1e-9))
    t = sample_times(count, period)
    s = np.empty(count + 1)
    ds = np.empty(count + 1)
    dds = np.empty(count + 1)
    for i, ti in enumerate(t):
        pos, vel, acc = profile.at_time(min(float(ti), profile.duration))
        s[i], ds[i], dds[i] = pos[0], vel[0], acc[0]
    s[-1], ds[-1], dds[-1] = 1.0, 0.0, 0.0
    return t, s, ds, dds


def point_to_point(
    start: ArrayLike,
    end: ArrayLike,
    plant: Plant = LAB_PLANT,
    *,
    limits: MotionLimits | None = None,
    period: float = DEFAULT_PERIOD,
    name: str = "point_to_point",
) -> PlatformTrajectory:
    """Rest-to-rest move from platform pose ``start`` to ``end`` (m, rad), jerk-limited and time-optimal (ruckig).

    The platform follows the straight line in pose space; ruckig times its parameter under bounds that keep
    both movers within ``limits`` (default: the plant's mover limits). Verified on the sampled movers.
    """
    import ruckig

    limits = MotionLimits.from_plant(plant) if limits is None else limits
    path = LinePath(tuple(np.asarray(start, dtype=float).tolist()), tuple(np.asarray(end, dtype=float).tolist()), name)
    if np.allclose(path.start, path.end, rtol=0.0, atol=1e-12):
        return PlatformTrajectory.dwell(path.start, 0.0, period, name)
    vs, acc_s, jerk_s = _line_bounds(path, plant, limits)
    if not math.isfinite(vs):
        # Only the platform's z-free, mover-free axes move (cannot happen: every axis moves a mover).
        raise ConfigError("this move does not move the movers; nothing to time")  # pragma: no cover
    scale = 1.0
    for _ in range(20):
        result, profile = unit_profile(
            vs * scale, acc_s * scale, jerk_s * scale, period, f"ruckig could not plan the move {name!r}"
        )
        if result not in (ruckig.Result.Working, ruckig.Result.Finished):
            raise ConfigError(f"ruckig could not plan the move {name!r}: {result}")
        t, s, ds, dds = sample_unit_profile(profile, period)
        pose, v, a = _timed(path, s, ds, dds)
        traj = PlatformTrajectory(t, pose, v, a, name, (Segment(name, 0, len(t)),))
        try:
            _verify(traj, plant, limits)
        except ConfigError:
            scale *= 0.97
            continue
        return traj
    raise ConfigError(f"could not time the move {name!r} within the mover limits")  # pragma: no cover


def through_poses(
    poses: Sequence[Sequence[float]],
    plant: Plant = LAB_PLANT,
    *,
    limits: MotionLimits | None = None,
    dwell: float = 0.0,
    period: float = DEFAULT_PERIOD,
    name: str = "waypoints",
) -> PlatformTrajectory:
    """Rest-to-rest point-to-point moves through ``poses`` in order, with ``dwell`` seconds at each."""
    if len(poses) < 2:
        raise ConfigError("through_poses needs at least two poses")
    parts: list[PlatformTrajectory] = []
    for i, (a, b) in enumerate(itertools.pairwise(poses)):
        parts.append(point_to_point(a, b, plant, limits=limits, period=period, name=f"{name}[{i}]"))
        if dwell > 0.0:
            parts.append(PlatformTrajectory.dwell(b, _whole(dwell, period), period, f"{name}[{i}] dwell"))
    return concatenate(parts, name=name)


def _whole(duration: float, period: float) -> float:
    return round(duration / period) * period
