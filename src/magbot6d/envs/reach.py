"""PlatformReach: bring the platform to a target pose (or track a target moving on a circle).

The task is one class with parameters (dm_control's habit): :class:`ReachTask` draws targets inside the
workspace and scores a measured platform pose against them; :class:`PlatformReachEnv` puts it on the shared
single-MagBot environment, and the PettingZoo environment gives one task to each MagBot.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from magbot6d.envs.base import (
    BODY_HALF_WIDTH,
    COMMON_OBS,
    CONTROL_PERIOD,
    PHYSICS_TIMESTEP,
    Failure,
    RateLimits,
    SimAdapter,
    body_gap,
    pose_difference,
    pose_error,
)
from magbot6d.envs.single import MagBotEnv
from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.workspace import check_clearance, check_pose

FloatArray = NDArray[np.float64]

REACH_OBS = 18
"""Length of the reach block: target pose, target velocity, target - platform."""
SAMPLE_TRIES = 2000
"""Rejection-sampling attempts before a target range is declared empty."""


@dataclass(frozen=True, slots=True)
class TargetRange:
    """Where targets are drawn (uniformly, then rejected unless :func:`~magbot6d.workspace.check_pose` passes)."""

    xy_half_span: tuple[float, float] | None = None
    """Half widths (m) of the x-y box around the home pose; None: the whole tile layout."""
    z: tuple[float, float] = (0.210, 0.275)
    """Platform z range, m (the workspace is 0.205-0.280 m)."""
    tilt: float = math.radians(1.0)
    """Largest |alpha| and |beta|, rad (off rotation spots the +-10 deg mover-yaw rule allows about 1.2 deg)."""
    gamma: float = math.radians(8.0)
    """Largest |gamma|, rad."""
    min_distance: float = 0.05
    """Smallest distance of a target from the start position, m."""

    def __post_init__(self) -> None:
        if self.xy_half_span is not None and (
            len(self.xy_half_span) != 2 or not all(math.isfinite(v) and v >= 0.0 for v in self.xy_half_span)
        ):
            raise ConfigError(f"TargetRange.xy_half_span is two half widths >= 0 m or None, got {self.xy_half_span!r}")
        if len(self.z) != 2 or not self.z[0] <= self.z[1]:
            raise ConfigError(f"TargetRange.z is (low, high) in m, got {self.z!r}")
        for name in ("tilt", "gamma", "min_distance"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"TargetRange.{name} must be >= 0, got {value!r}")


@dataclass(frozen=True, slots=True)
class ReachReward:
    """Weights and scales of the reach reward (every term is reported in ``info["reward_terms"]``).

    reward = position + orientation + action + success + workspace + failure, with
    position = w_p (1 - tanh(e_p / s_p)), orientation = w_o (1 - tanh(e_o / s_o)), action = -w_a mean(a^2),
    success = bonus while e_p and e_o are within the tolerances, workspace = -clip_penalty on a clipped
    request, failure = -failure_penalty on the step that ends the episode early.
    """

    position_weight: float = 1.0
    position_scale: float = 0.15
    """m: the position term is w_p on target, 0.93 w_p at 1 cm, 0.24 w_p at 15 cm (tanh shaping)."""
    orientation_weight: float = 0.5
    orientation_scale: float = 0.05
    """rad."""
    action_weight: float = 0.05
    success_bonus: float = 0.5
    position_tolerance: float = 0.005
    """m."""
    orientation_tolerance: float = math.radians(1.0)
    """rad."""
    clip_penalty: float = 0.1
    failure_penalty: float = 10.0


class ReachTask:
    """Targets for one MagBot and the reward of reaching them.

    ``track_speed`` > 0 makes the target move on a circle (radius drawn from ``track_radius``) at that speed,
    centred on a drawn target; every point of the circle is inside the workspace.
    """

    def __init__(
        self,
        plant: Plant,
        targets: TargetRange,
        reward: ReachReward,
        track_speed: float = 0.0,
        track_radius: tuple[float, float] = (0.03, 0.08),
    ) -> None:
        if not isinstance(targets, TargetRange):
            raise ConfigError(f"targets must be a TargetRange, got {type(targets).__name__}")
        if not isinstance(reward, ReachReward):
            raise ConfigError(f"reward must be a ReachReward, got {type(reward).__name__}")
        if not (math.isfinite(track_speed) and track_speed >= 0.0):
            raise ConfigError(f"track_speed must be >= 0 m/s, got {track_speed!r}")
        if not (len(track_radius) == 2 and 0.0 < track_radius[0] <= track_radius[1]):
            raise ConfigError(f"track_radius is (low, high) > 0 in m, got {track_radius!r}")
        self.plant = plant
        self.targets = targets
        self.weights = reward
        self.track_speed = float(track_speed)
        self.track_radius = (float(track_radius[0]), float(track_radius[1]))
        self.centre = [0.0] * 6
        self.radius = 0.0
        self.phase = 0.0
        self.omega = 0.0
        self.target = [0.0] * 6
        self.target_velocity = [0.0] * 6

    # ------------------------------------------------------------------ targets
    def draw_pose(
        self,
        rng: np.random.Generator,
        home: Sequence[float],
        start: Sequence[float],
        avoid: Sequence[Sequence[float]] = (),
    ) -> list[float]:
        """A pose in the range, inside the workspace, ``min_distance`` from ``start``, clear of ``avoid``.

        ``avoid`` holds platform poses of other MagBots the target must keep clear of (movers and bodies).
        """
        r = self.targets
        w, d = self.plant.tiles.width, self.plant.tiles.depth
        if r.xy_half_span is None:
            xlo, xhi, ylo, yhi = 0.0, w, 0.0, d
        else:
            xlo, xhi = home[0] - r.xy_half_span[0], home[0] + r.xy_half_span[0]
            ylo, yhi = home[1] - r.xy_half_span[1], home[1] + r.xy_half_span[1]
        for _ in range(SAMPLE_TRIES):
            u = rng.uniform(-1.0, 1.0, 6)
            pose = [
                xlo + 0.5 * (u[0] + 1.0) * (xhi - xlo),
                ylo + 0.5 * (u[1] + 1.0) * (yhi - ylo),
                r.z[0] + 0.5 * (u[2] + 1.0) * (r.z[1] - r.z[0]),
                r.tilt * u[3],
                r.tilt * u[4],
                r.gamma * u[5],
            ]
            if math.dist(pose[:3], start[:3]) < r.min_distance:
                continue
            if self._valid(pose, avoid):
                return pose
        raise ConfigError(
            f"no target inside the workspace in {SAMPLE_TRIES} draws from {r}; widen the range or lower min_distance"
        )

    def _valid(self, pose: Sequence[float], avoid: Sequence[Sequence[float]]) -> bool:
        try:
            movers = check_pose(pose, self.plant)
            if avoid:
                check_clearance([movers, *(check_pose(p, self.plant) for p in avoid)], self.plant)
        except OutOfWorkspace:
            return False
        need = self.plant.mover_clearance
        return all(body_gap(pose, other, self.plant, BODY_HALF_WIDTH) >= need for other in avoid)

    def sample(
        self,
        rng: np.random.Generator,
        home: Sequence[float],
        start: Sequence[float],
        avoid: Sequence[Sequence[float]] = (),
    ) -> None:
        """Draw the episode's target (and, when tracking, its circle); ``avoid`` as in :meth:`draw_pose`."""
        if self.track_speed <= 0.0:
            self.centre = self.draw_pose(rng, home, start, avoid)
            self.radius = self.omega = self.phase = 0.0
            self.update(0.0)
            return
        for _ in range(SAMPLE_TRIES // 10):
            centre = self.draw_pose(rng, home, start, avoid)
            radius = float(rng.uniform(*self.track_radius))
            phase = float(rng.uniform(-math.pi, math.pi))
            circle = [
                [centre[0] + radius * math.cos(a), centre[1] + radius * math.sin(a), *centre[2:]]
                for a in np.linspace(0.0, 2.0 * math.pi, 24, endpoint=False)
            ]
            if all(self._valid(p, avoid) for p in circle):
                direction = 1.0 if rng.uniform() < 0.5 else -1.0
                self.centre, self.radius, self.phase = centre, radius, phase
                self.omega = direction * self.track_speed / radius
                self.update(0.0)
                return
        raise ConfigError("no tracking circle fits the workspace; lower track_radius or widen the target range")

    def set_target(self, pose: Sequence[float]) -> None:
        """A fixed target (``reset(options={"target": pose})``); raises unless it is inside the workspace."""
        values = [float(v) for v in pose]
        if len(values) != 6:
            raise ConfigError(f"a target is a platform pose of 6 values, got {len(values)}")
        try:
            check_pose(values, self.plant)
        except OutOfWorkspace as exc:
            raise ConfigError(f"target outside the workspace: {exc}") from None
        self.centre, self.radius, self.omega, self.phase = values, 0.0, 0.0, 0.0
        self.update(0.0)

    def update(self, t: float) -> None:
        """Target pose and velocity at time ``t`` (s since the reset)."""
        c = self.centre
        if self.omega == 0.0:
            self.target[:] = c
            self.target_velocity[:] = (0.0,) * 6
            return
        a = self.phase + self.omega * t
        ca, sa = math.cos(a), math.sin(a)
        self.target[:] = [c[0] + self.radius * ca, c[1] + self.radius * sa, *c[2:]]
        v = self.radius * self.omega
        self.target_velocity[:] = [-v * sa, v * ca, 0.0, 0.0, 0.0, 0.0]

    # ------------------------------------------------------------------ observation and reward
    def observe(self, platform: Sequence[float], out: FloatArray) -> None:
        """Reach block: target pose (6), target velocity (6), target - platform (6, gamma wrapped)."""
        out[0:6] = self.target
        out[6:12] = self.target_velocity
        pose_difference(self.target, platform, out[12:18])

    def reward(
        self, platform: Sequence[float], action: FloatArray, failure: Failure | None, clipped: bool
    ) -> tuple[float, dict[str, float], bool, dict[str, float]]:
        """(reward, terms, success, errors) for the measured platform pose after a step."""
        w = self.weights
        e_p, e_o = pose_error(self.target, platform)
        success = e_p <= w.position_tolerance and e_o <= w.orientation_tolerance
        terms = {
            "position": w.position_weight * (1.0 - math.tanh(e_p / w.position_scale)),
            "orientation": w.orientation_weight * (1.0 - math.tanh(e_o / w.orientation_scale)),
            "action": -w.action_weight * float(np.mean(np.square(action))),
            "success": w.success_bonus if success else 0.0,
            "workspace": -w.clip_penalty if clipped else 0.0,
            "failure": -w.failure_penalty if failure is not None else 0.0,
        }
        return sum(terms.values()), terms, success, {"position_error": e_p, "orientation_error": e_o}


class PlatformReachEnv(MagBotEnv):
    """Reach (or track) a platform pose with one MagBot on the lab plant.

    Action: Box(-1, 1, (6,), float32), the platform-pose increment per step as a fraction of ``rate_limits``
    (x, y, z, alpha, beta, gamma; default +-4 mm, +-2 mm, +-0.1 deg, +-0.3 deg per 10 ms step), reached
    within ``rate_limits.ramp_time`` (the requested velocity changes by at most a quarter of the rate per step); the
    movers follow the requested pose with jerk-limited setpoints within their limits, every row checked by the one
    guard (:mod:`magbot6d.envs.setpoints`).

    Observation: Box of 60 float64 (SI, world frame), ``observation_layout`` names the slices:
    platform pose (0:6, measured), platform command (6:12, the requested pose), command velocity (12:18, of
    the requested pose's change per period), mover poses (18:30, two rows x, y, z, alpha, beta, gamma), mover
    velocities (30:42, linear and angular), target pose (42:48), target velocity (48:54, zero unless
    tracking), target - platform (54:60, gamma wrapped).

    Reward: :class:`ReachReward` (terms in ``info["reward_terms"]``). ``info["is_success"]`` while within the
    tolerances. Termination and truncation: see :class:`~magbot6d.envs.single.MagBotEnv`.

    Reset options: ``{"target": pose}`` fixes the target, ``{"start": pose}`` settles at a start pose
    (about 50 ms instead of restoring the settled home state).
    """

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        plant: Plant = LAB_PLANT,
        home: Sequence[float] | None = None,
        param_set: int = 1,
        control_period: float = CONTROL_PERIOD,
        timestep: float = PHYSICS_TIMESTEP,
        time_limit: float = 5.0,
        rate_limits: RateLimits | None = None,
        workspace_mode: str = "terminate",
        targets: TargetRange | None = None,
        reward: ReachReward | None = None,
        track_speed: float = 0.0,
        track_radius: tuple[float, float] = (0.03, 0.08),
        random_start: bool = False,
        reset_noise: float = 0.002,
        terminate_on_success: bool = False,
        width: int = 480,
        height: int = 360,
    ) -> None:
        adapter = SimAdapter(
            plant,
            1,
            None if home is None else [home],
            param_set,
            control_period,
            timestep,
            rate_limits,
            workspace_mode,
        )
        self.task = ReachTask(plant, targets or TargetRange(), reward or ReachReward(), track_speed, track_radius)
        self.random_start = bool(random_start)
        low, high = _reach_bounds(plant)
        super().__init__(
            adapter,
            REACH_OBS,
            low,
            high,
            time_limit=time_limit,
            reset_noise=reset_noise,
            terminate_on_success=terminate_on_success,
            render_mode=render_mode,
            width=width,
            height=height,
        )
        self.observation_layout.update(
            {"target_pose": slice(42, 48), "target_velocity": slice(48, 54), "target_error": slice(54, 60)}
        )

    def _start_pose(self, options: dict[str, Any]) -> list[float] | None:
        start = super()._start_pose(options)
        if start is None and self.random_start:
            home = self.adapter.home[0]
            start = self.task.draw_pose(self.np_random, home, [math.inf] * 3)
        return start

    def _sample_task(self, options: dict[str, Any]) -> None:
        if options.get("target") is not None:
            self.task.set_target(options["target"])
        else:
            self.task.sample(self.np_random, self.adapter.home[0], self.adapter.command[0])

    def _task_observation(self, out: FloatArray) -> None:
        self.task.update(self.adapter.time)
        self.task.observe(self.platform, out[COMMON_OBS : COMMON_OBS + REACH_OBS])

    def _reward(
        self, action: FloatArray, failure: Failure | None, clipped: bool
    ) -> tuple[float, dict[str, float], bool, dict[str, float]]:
        return self.task.reward(self.platform, action, failure, clipped)


def _reach_bounds(plant: Plant) -> tuple[FloatArray, FloatArray]:
    """Bounds of the reach block (target pose, target velocity, target - platform)."""
    w, d = plant.tiles.width, plant.tiles.depth
    turn = plant.platform.gamma_max + 2.0 * math.pi
    pose_low = [-0.5, -0.5, -0.5, -math.pi, -math.pi, -turn]
    pose_high = [w + 0.5, d + 0.5, 1.0, math.pi, math.pi, turn]
    vel = [20.0, 20.0, 20.0, 200.0, 200.0, 200.0]
    span = max(w, d) + 1.0
    diff = [span, span, 1.5, 2.0 * math.pi, 2.0 * math.pi, math.pi]
    low = pose_low + [-v for v in vel] + [-v for v in diff]
    high = pose_high + vel + diff
    return np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)
