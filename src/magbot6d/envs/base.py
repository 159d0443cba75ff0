"""The adapter every environment shares: a simulated cell driven at a control period through the one execution loop.

One environment step is one control period (default 10 ms = 10 physics steps of 1 ms). An action is a
platform-pose *increment* per MagBot, as a fraction of :class:`RateLimits` x period; the change of the
requested velocity from step to step is limited (``RateLimits.ramp_time``). The requested pose (last requested
pose + increment) is checked with :func:`magbot6d.workspace.check_pose` before anything moves (terminate, or clip
back inside). The movers then follow the requested poses with jerk-limited setpoints
(:class:`magbot6d.envs.setpoints.SetpointFilter`, ruckig at the movers' limits): one setpoint row per physics
step, velocity and acceleration fed forward.

The rows of a step are one chunk of :class:`magbot6d.motion.execution.PlanExecution` on the simulation backend
(:class:`~magbot6d.backends.sim.SimBackend` for one MagBot, :class:`~magbot6d.backends.sim_cell.CellSimBackend`
for several; the drives' own feed-forward only), the loop through which every motion and study reaches a plant,
with the one guard (:func:`magbot6d.motion.guard.check_plan`) on every row: the environment steps nothing itself,
and :meth:`SimAdapter.record` is the episode's :class:`~magbot6d.cell.record.Record`.

Nothing here raises mid-episode: workspace violations, a chunk the guard refuses and simulation failures come
back as a :class:`Failure` (a reason and the library's message) for the environment to terminate with.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.backends.sim import SimBackend
from magbot6d.backends.sim_cell import CellSimBackend
from magbot6d.cell.model import Cell
from magbot6d.cell.plan import Plan
from magbot6d.cell.record import Record
from magbot6d.envs.batch import advance_all
from magbot6d.envs.failure import Failure
from magbot6d.envs.setpoints import PeriodRows, SetpointFilter
from magbot6d.errors import ConfigError, OutOfWorkspace
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.motion.execution import PlanExecution
from magbot6d.rotations import euler_to_quat, wrap_angle
from magbot6d.sim import SimState, Simulation
from magbot6d.sim.parts import SHAPES
from magbot6d.sim.simulation import SETTLE_TIME
from magbot6d.workspace import check_clearance, check_pose, clip_to_workspace

FloatArray = NDArray[np.float64]

CONTROL_PERIOD = 0.010
"""Default control period = duration of one environment step, s."""
PHYSICS_TIMESTEP = 0.001
"""Default physics timestep = mover controller period, s."""
WORKSPACE_MODES = ("terminate", "clip")
"""What a requested pose outside the workspace does: end the episode, or be clipped back inside."""

BODY_HALF_WIDTH = 0.5 * SHAPES.platform_size[1]
"""Half width of a MagBot's body for :func:`body_gap`: the platform plate, wider than links and bases, m."""
COMMON_OBS = 42
"""Length of the observation block every task starts with (see :func:`common_layout`)."""


@dataclass(frozen=True, slots=True)
class RateLimits:
    """Platform rates an action of +-1 commands (the increment per step is rate x control period)."""

    linear_xy: float = 0.4
    """Platform x and y speed at |action| = 1, m/s."""
    linear_z: float = 0.2
    """Platform z speed at |action| = 1, m/s."""
    tilt: float = math.radians(10.0)
    """Platform alpha and beta rate at |action| = 1, rad/s (10 deg/s: about 84 deg/s of mover yaw)."""
    yaw: float = math.radians(30.0)
    """Platform gamma rate at |action| = 1, rad/s."""
    ramp_time: float = 0.04
    """Shortest time from rest to full rate, s: the requested velocity changes by at most rate x period /
    ramp_time per step (0.04 s: 10 m/s^2 in x-y). 0 disables the limit: every step then requests the increment as
    it is. Either way the movers follow the requested pose within their own limits
    (:class:`~magbot6d.envs.setpoints.SetpointFilter`)."""

    def __post_init__(self) -> None:
        for name in ("linear_xy", "linear_z", "tilt", "yaw"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"RateLimits.{name} must be a positive rate (m/s or rad/s), got {value!r}")
        if not (isinstance(self.ramp_time, int | float) and math.isfinite(self.ramp_time) and self.ramp_time >= 0):
            raise ConfigError(f"RateLimits.ramp_time must be >= 0 s, got {self.ramp_time!r}")

    def rates(self) -> tuple[float, ...]:
        """Rate per axis (x, y, z, alpha, beta, gamma) at |action| = 1, m/s and rad/s."""
        return (self.linear_xy, self.linear_xy, self.linear_z, self.tilt, self.tilt, self.yaw)

    def per_step(self, period: float) -> tuple[float, ...]:
        """Largest increment per axis in one period, m and rad."""
        return tuple(r * period for r in self.rates())

    def velocity_change(self, period: float) -> tuple[float, ...]:
        """Largest change of the commanded velocity per axis from one step to the next, m/s and rad/s."""
        if self.ramp_time == 0.0:
            return (math.inf,) * 6
        return tuple(r * period / self.ramp_time for r in self.rates())


def check_episode_settings(
    render_mode: str | None, render_modes: Sequence[str], time_limit: float, reset_noise: float
) -> None:
    """Raise :class:`~magbot6d.errors.ConfigError` unless the settings every environment takes are valid."""
    if render_mode is not None and render_mode not in render_modes:
        raise ConfigError(f"render_mode must be None or one of {render_modes}, got {render_mode!r}")
    if not (isinstance(time_limit, int | float) and math.isfinite(time_limit) and time_limit > 0.0):
        raise ConfigError(f"time_limit must be a positive number of s, got {time_limit!r}")
    if not (math.isfinite(reset_noise) and reset_noise >= 0.0):
        raise ConfigError(f"reset_noise must be >= 0 m/s, got {reset_noise!r}")


def step_info(
    terms: dict[str, float], success: bool, failure: Failure | None, clipped: bool, time: float, extra: dict[str, float]
) -> dict[str, Any]:
    """The ``info`` dict of one agent after a reset or step."""
    return {
        "reward_terms": dict(terms),
        "is_success": bool(success),
        "termination": "" if failure is None else failure.reason,
        "termination_detail": "" if failure is None else failure.detail,
        "clipped": bool(clipped),
        "time": time,
        **extra,
    }


def common_layout() -> dict[str, slice]:
    """Slices of the common observation block (all SI: m, rad, m/s, rad/s; world frame)."""
    return {
        "platform_pose": slice(0, 6),
        "platform_command": slice(6, 12),
        "command_velocity": slice(12, 18),
        "mover_poses": slice(18, 30),
        "mover_velocities": slice(30, 42),
    }


def common_bounds(plant: Plant) -> tuple[FloatArray, FloatArray]:
    """Finite observation bounds of the common block (readings beyond them are saturated).

    Generous on purpose: a pose a little off the layout or a fast transient must still be representable.
    """
    w, d = plant.tiles.width, plant.tiles.depth
    turn = plant.platform.gamma_max + plant.platform.mover_yaw_offset_max + 2.0 * math.pi
    pose_low = [-0.5, -0.5, -0.5, -math.pi, -math.pi, -turn]
    pose_high = [w + 0.5, d + 0.5, 1.0, math.pi, math.pi, turn]
    vel = [20.0, 20.0, 20.0, 200.0, 200.0, 200.0]
    low = pose_low * 2 + [-v for v in vel] + pose_low * 2 + [-v for v in vel] * 2
    high = pose_high * 2 + vel + pose_high * 2 + vel * 2
    return np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)


def pose_error(target: Sequence[float], actual: Sequence[float]) -> tuple[float, float]:
    """Position error (m) and geodesic orientation error (rad) between two platform poses."""
    dx, dy, dz = target[0] - actual[0], target[1] - actual[1], target[2] - actual[2]
    q1 = euler_to_quat(target[3], target[4], target[5])
    q2 = euler_to_quat(actual[3], actual[4], actual[5])
    dot = min(1.0, abs(float(q1 @ q2)))
    return math.sqrt(dx * dx + dy * dy + dz * dz), 2.0 * math.acos(dot)


def pose_difference(target: Sequence[float], actual: Sequence[float], out: FloatArray) -> None:
    """``out[:6] = target - actual`` with the gamma difference wrapped into [-pi, pi)."""
    for k in range(5):
        out[k] = target[k] - actual[k]
    out[5] = wrap_angle(target[5] - actual[5])


def body_gap(pose_a: Sequence[float], pose_b: Sequence[float], plant: Plant, half_width: float) -> float:
    """Gap (m, negative: overlap) between the bodies of two MagBots at platform poses ``pose_a``, ``pose_b``.

    A MagBot's body (platform plate, links, bases) is taken as the rectangle from one mover centre to the
    other (length: the mover distance at the pose's z), ``half_width`` to each side of that line. Mover
    footprints are checked exactly by :func:`~magbot6d.workspace.check_clearance`; this catches what that
    cannot see: one MagBot reaching over or between the movers of another. Separating-axis distance lower
    bound (exact when the rectangles overlap or are separated along a face normal).
    """
    g = plant.platform
    rects = []
    for pose in (pose_a, pose_b):
        half = 0.5 * g.mover_distance(min(max(pose[2], g.z_min), g.z_max))
        c, s = math.cos(pose[5]), math.sin(pose[5])
        rects.append((pose[0], pose[1], c, s, half, half_width))
    best = -math.inf
    for _, _, c, s, _, _ in rects:
        for ax, ay in ((c, s), (-s, c)):
            lo_hi = []
            for x, y, rc, rs, hl, hw in rects:
                centre = ax * x + ay * y
                extent = hl * abs(ax * rc + ay * rs) + hw * abs(-ax * rs + ay * rc)
                lo_hi.append((centre - extent, centre + extent))
            (lo1, hi1), (lo2, hi2) = lo_hi
            best = max(best, lo2 - hi1, lo1 - hi2)
    return best


class SimAdapter:
    """A Simulation of ``magbots`` MagBots, a settled home state, and each step through the one execution loop.

    Args:
        plant: the machine.
        magbots: number of MagBots.
        home: one home pose per MagBot (the pose every plain reset returns to), m and rad.
        param_set: alpha/beta control parameter set (1: MagBot without payload, 2: with payload).
        control_period: duration of one environment step, s (a whole number of physics steps).
        timestep: physics timestep, s.
        rate_limits: platform rates at |action| = 1.
        workspace_mode: ``"terminate"`` or ``"clip"`` (see :data:`WORKSPACE_MODES`).
        scene_edit: optional picklable callable editing the MjSpec (e.g. adding a free payload).
        settle_time: controller settle time after a reset, s (Simulation's default if None).

    The adapter pickles as its arguments plus ``Simulation.get_state()``, so a restored copy continues bit
    for bit.
    """

    def __init__(
        self,
        plant: Plant = LAB_PLANT,
        magbots: int = 1,
        home: Sequence[Sequence[float]] | None = None,
        param_set: int = 1,
        control_period: float = CONTROL_PERIOD,
        timestep: float = PHYSICS_TIMESTEP,
        rate_limits: RateLimits | None = None,
        workspace_mode: str = "terminate",
        scene_edit: Callable[[mujoco.MjSpec], None] | None = None,
        settle_time: float | None = None,
    ) -> None:
        if not (isinstance(control_period, int | float) and math.isfinite(control_period) and control_period > 0):
            raise ConfigError(f"control_period must be a positive number of s, got {control_period!r}")
        substeps = round(control_period / timestep)
        if substeps < 1 or abs(substeps * timestep - control_period) > 1e-9:
            raise ConfigError(
                f"control_period {control_period * 1e3:g} ms must be a whole number of physics steps of "
                f"{timestep * 1e3:g} ms"
            )
        if workspace_mode not in WORKSPACE_MODES:
            raise ConfigError(f"workspace_mode must be one of {WORKSPACE_MODES}, got {workspace_mode!r}")
        if rate_limits is not None and not isinstance(rate_limits, RateLimits):
            raise ConfigError(f"rate_limits must be a RateLimits, got {type(rate_limits).__name__}")
        self._args: dict[str, Any] = {
            "plant": plant,
            "magbots": magbots,
            "home": None if home is None else [tuple(float(v) for v in p) for p in home],
            "param_set": param_set,
            "control_period": float(control_period),
            "timestep": float(timestep),
            "rate_limits": rate_limits or RateLimits(),
            "workspace_mode": workspace_mode,
            "scene_edit": scene_edit,
            "settle_time": settle_time,
        }
        self.plant = plant
        self.magbots = magbots
        self.control_period = float(control_period)
        self.substeps = substeps
        self.rate_limits = self._args["rate_limits"]
        self.increment = self.rate_limits.per_step(self.control_period)
        self.max_velocity_change = self.rate_limits.velocity_change(self.control_period)
        self.workspace_mode = workspace_mode
        self._build()
        # One row per MagBot: the requested pose (the setpoints follow it, SetpointFilter).
        self.command: list[list[float]] = [list(p) for p in self.home]
        # ... and its change over the last step per period (the requested velocity), m/s and rad/s.
        self.velocity: list[list[float]] = [[0.0] * 6 for _ in range(magbots)]

    # ------------------------------------------------------------------ construction
    def _build(self, settle: bool = True) -> None:
        a = self._args
        # Built without settling (the constructor's own reset would settle the default poses for nothing);
        # the home reset below settles once, and a restored copy overwrites the state anyway.
        sim = Simulation(a["plant"], a["magbots"], a["param_set"], a["timestep"], scene_edit=a["scene_edit"],
                         settle_time=0.0)  # fmt: skip
        sim.settle_time = SETTLE_TIME if a["settle_time"] is None else float(a["settle_time"])
        self.sim = sim
        home = a["home"]
        if home is None:
            home = [tuple(p) for p in sim.default_poses()]
        if len(home) != a["magbots"]:
            raise ConfigError(f"home needs one pose per MagBot ({a['magbots']}), got {len(home)}")
        for b, pose in enumerate(home):
            try:
                check_pose(pose, a["plant"])
            except OutOfWorkspace as exc:
                raise ConfigError(f"home pose of MagBot {b} is outside the workspace: {exc}") from None
        self.home: list[tuple[float, ...]] = [tuple(float(v) for v in p) for p in home]
        if settle:
            sim.reset(self.home if a["magbots"] > 1 else self.home[0])
            self.home_state: SimState = sim.get_state()
        self._bind()

    def _bind(self) -> None:
        """Cache what the per-step path needs (the backend and its execution loop, index arrays, buffers)."""
        sim = self.sim
        m = self.magbots
        self.cell = Cell(self.plant, 2 * m, tuple((2 * b, 2 * b + 1) for b in range(m)), name=self.plant.name)
        if m == 1:
            self.backend: SimBackend | CellSimBackend = SimBackend(
                sim, cycle_period=sim.timestep, wrench_feedforward=False
            )
        else:
            self.backend = CellSimBackend(sim, self.cell, cycle_period=sim.timestep, wrench_feedforward=False)
        self.execution = PlanExecution(self.backend, self.cell, guard=True, lookahead=self.substeps)
        self.filter = SetpointFilter(self.plant, m, self.control_period, sim.timestep)
        self._pairs = self.cell.magbot_array()
        self._coupled = np.ones((self.substeps, m), dtype=bool)
        self._row_times = np.arange(self.substeps) * sim.timestep
        self._platform_pose = sim.platform_pose
        self._mover_poses = sim.mover_poses
        model = sim.model
        self._data = sim.data
        self._model = model
        movers = [mv for mb in sim.index.magbots for mv in mb.movers]
        self._lin = np.array([mv.dof + k for mv in movers for k in range(3)], dtype=np.intp)
        self._ang = [(mv.dof + 3, mv.qpos + 3) for mv in movers]
        self._quat = np.empty(4)
        self._rot = np.empty(3)
        self._inv_period = 1.0 / self.control_period

    def _restart(self, poses: Sequence[Sequence[float]]) -> None:
        """After the simulation was reset or restored to rest at ``poses``: the backend takes its state as the
        executed one, the execution starts a new record, the setpoint filter starts at rest there."""
        self.backend.resync()
        self.execution.restart()
        self.filter.reset(poses)

    def __getstate__(self) -> dict[str, Any]:
        state = {
            k: v
            for k, v in self.__dict__.items()
            if k in ("_args", "plant", "magbots", "control_period", "substeps", "rate_limits", "increment")
            or k in ("max_velocity_change", "workspace_mode", "home", "home_state", "command", "velocity")
        }
        state["sim_state"] = self.sim.get_state()
        state["filter_state"] = self.filter.get_state()
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        sim_state = state.pop("sim_state")
        filter_state = state.pop("filter_state")
        self.__dict__.update(state)
        self._build(settle=False)
        self.sim.set_state(sim_state)
        # The copy's record starts here; its first chunk is checked against where the plant is (the guard's start).
        self.backend.resync()
        self.execution.restart()
        self.filter.set_state(filter_state)

    # ------------------------------------------------------------------ reset
    def reset(self, start: Sequence[Sequence[float]] | None = None) -> Failure | None:
        """Back to the settled home state (cheap), or settle at ``start`` poses (one per MagBot, ~50 ms)."""
        if start is None:
            self.sim.set_state(self.home_state)
            self._restart(self.home)
            self.command = [list(p) for p in self.home]
            self.velocity = [[0.0] * 6 for _ in range(self.magbots)]
            return None
        poses = [tuple(float(v) for v in p) for p in start]
        if len(poses) != self.magbots:
            raise ConfigError(f"start needs one pose per MagBot ({self.magbots}), got {len(poses)}")
        for b, pose in enumerate(poses):
            try:
                check_pose(pose, self.plant)
            except OutOfWorkspace as exc:
                raise ConfigError(f"start pose of MagBot {b} is outside the workspace: {exc}") from None
        try:
            check_clearance([check_pose(p, self.plant) for p in poses], self.plant)
        except OutOfWorkspace as exc:
            raise ConfigError(f"start poses collide: {exc}") from None
        self.sim.reset(poses if self.magbots > 1 else poses[0])
        self._restart(poses)
        self.command = [list(p) for p in poses]
        self.velocity = [[0.0] * 6 for _ in range(self.magbots)]
        return None

    def kick_movers(self, rng: np.random.Generator, std: float) -> None:
        """Random mover velocities (normal, ``std`` m/s per axis): the reset noise."""
        if std <= 0.0:
            return
        d = self._data
        d.qvel[self._lin] += rng.normal(0.0, std, self._lin.size)
        mujoco.mj_forward(self._model, d)

    # ------------------------------------------------------------------ actions
    def request(self, magbot: int, action: NDArray[np.floating[Any]]) -> tuple[list[float], Failure | None, bool]:
        """Requested pose = last requested pose + scaled action x period; checked against the workspace.

        The action (clipped to +-1) asks for a velocity of action x rate; the commanded velocity moves towards
        it by at most ``RateLimits.velocity_change`` per step. Returns (pose, failure, clipped). With
        ``workspace_mode="clip"`` an outside pose is clipped back in (``clipped`` True); a pose that cannot be
        clipped (a tile hole) is still a failure.
        """
        old = self.command[magbot]
        last = self.velocity[magbot]
        inc, dv, period = self.increment, self.max_velocity_change, self.control_period
        pose = [0.0] * 6
        for k in range(6):
            want = inc[k] * min(1.0, max(-1.0, float(action[k]))) / period
            change = min(dv[k], max(-dv[k], want - last[k]))
            pose[k] = old[k] + (last[k] + change) * period
        try:
            check_pose(pose, self.plant)
            return pose, None, False
        except OutOfWorkspace as exc:
            if self.workspace_mode == "terminate":
                return old, Failure("out_of_workspace", str(exc), magbot), False
        try:
            clipped, _ = clip_to_workspace(pose, self.plant)
        except OutOfWorkspace as exc:
            return old, Failure("out_of_workspace", str(exc), magbot), False
        return list(clipped), None, True

    def check_clearance(self, poses: Sequence[Sequence[float]]) -> Failure | None:
        """Collision checks of the requested poses: the footprints of all movers
        (:func:`magbot6d.workspace.check_clearance`), then the MagBots' bodies (:func:`body_gap`)."""
        try:
            check_clearance([check_pose(p, self.plant) for p in poses], self.plant)
        except OutOfWorkspace as exc:
            return Failure("collision", str(exc))
        need = self.plant.mover_clearance
        for i in range(len(poses)):
            for j in range(i + 1, len(poses)):
                gap = body_gap(poses[i], poses[j], self.plant, BODY_HALF_WIDTH)
                if gap < need:
                    return Failure(
                        "collision",
                        f"MagBot {i} and MagBot {j} bodies (platform and links between the movers) are "
                        f"{gap * 1e3:.1f} mm apart, below the clearance {need * 1e3:.1f} mm; keep the MagBots "
                        "from reaching over or between each other's movers",
                    )
        return None

    def advance(self, poses: Sequence[Sequence[float]]) -> Failure | None:
        """One control period towards the requested ``poses`` (one per MagBot), through the one execution loop.

        The movers follow with jerk-limited setpoints (:meth:`rows`); the rows run as one chunk of
        :class:`~magbot6d.motion.execution.PlanExecution`, the guard checking every one first. ``poses`` become the
        requested poses (their velocity: the change over the period). A failure (the guard refused the rows, the
        simulation diverged) comes back, not raised; nothing of a refused chunk moved.
        """
        return advance_all([self], [poses])[0]

    def requested(self, poses: Sequence[Sequence[float]]) -> None:
        """``poses`` (one per MagBot) are the requested poses now, their velocity the change over the period
        (after a step, whether its rows ran or not)."""
        inv = self._inv_period
        for b in range(self.magbots):
            old, new = self.command[b], poses[b]
            self.velocity[b] = [(new[k] - old[k]) * inv for k in range(6)]
            self.command[b] = list(new)

    def rows(self, poses: Sequence[Sequence[float]]) -> Plan:
        """The setpoint rows of the next control period (one per physics step, from ``sim.time`` on) as a plan:
        the movers following the requested ``poses`` (:meth:`magbot6d.envs.setpoints.SetpointFilter.rows`), every
        MagBot riding on its movers."""
        return self.chunk(self.filter.rows(poses))

    def chunk(self, rows: PeriodRows) -> Plan:
        """The setpoint rows of the next control period (:meth:`rows`) as a plan, from ``sim.time`` on."""
        time = np.asarray(self._row_times + self.time, dtype=np.float64)
        return Plan(
            time, rows.position, rows.velocity, rows.acceleration, self._pairs, self._coupled, None, (),
            "environment step",
        )  # fmt: skip

    def record(self) -> Record:
        """The :class:`~magbot6d.cell.record.Record` of the episode so far: every row executed since the reset."""
        return self.execution.record({"source": "environment"})

    # ------------------------------------------------------------------ readings
    def read_common(self, magbot: int, out: FloatArray) -> tuple[float, ...]:
        """Fill the common block (:func:`common_layout`) of MagBot ``magbot`` into ``out[:42]``.

        Returns the measured platform pose.
        """
        pose = tuple(self._platform_pose(magbot))
        out[0:6] = pose
        out[6:12] = self.command[magbot]
        out[12:18] = self.velocity[magbot]
        out[18:30] = self._mover_poses(magbot).ravel()
        d = self._data
        lin = self._lin
        rot, quat = self._rot, self._quat
        for i in range(2):
            m = 2 * magbot + i
            base = 30 + 6 * i
            out[base : base + 3] = d.qvel[lin[3 * m : 3 * m + 3]]
            dof, qadr = self._ang[m]
            quat[:] = d.qpos[qadr : qadr + 4]
            mujoco.mju_rotVecQuat(rot, d.qvel[dof : dof + 3], quat)  # body-frame angular velocity -> world
            out[base + 3 : base + 6] = rot
        return pose

    def mover_xy_gamma(self, magbot: int) -> list[list[float]]:
        """Measured (x, y, gamma) of both movers of one MagBot, m and rad."""
        movers = self._mover_poses(magbot)
        return [[float(movers[i, 0]), float(movers[i, 1]), float(movers[i, 5])] for i in range(2)]

    @property
    def time(self) -> float:
        """Simulated time since the reset, s."""
        return float(self._data.time)


class RenderedEnv:
    """Rendering, closing and pickling, shared by the Gymnasium and the PettingZoo environments.

    The environment sets ``adapter``, ``render_mode``, ``width``, ``height`` and ``_renderer = None``.
    """

    adapter: SimAdapter
    render_mode: str | None
    width: int
    height: int
    _renderer: Any

    def render(self) -> NDArray[np.uint8] | None:
        """An (height, width, 3) uint8 image of the whole layout in ``rgb_array`` mode (needs MUJOCO_GL=egl
        headless)."""
        if self.render_mode != "rgb_array":
            return None
        if self._renderer is None:
            from magbot6d.sim.render import FrameRenderer

            self._renderer = FrameRenderer(self.adapter.sim, self.width, self.height)
        image: NDArray[np.uint8] = self._renderer.render()
        return image

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __getstate__(self) -> dict[str, Any]:
        state = dict(self.__dict__)
        state["_renderer"] = None
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)
