"""PayloadTransport: carry a free payload on the platform to a goal without dropping it.

The payload is a box on its own free joint, added to the scene with ``Simulation(scene_edit=...)``: it is
held only by contact and friction with the platform's top plate (it is *not* a
:class:`~magbot6d.sim.Payload`, which is fixed to the platform). Accelerate or tilt too hard and it slides
off; the episode then ends with ``info["termination"] == "payload_dropped"``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.envs.base import COMMON_OBS, CONTROL_PERIOD, PHYSICS_TIMESTEP, Failure, RateLimits, SimAdapter
from magbot6d.envs.reach import ReachReward, ReachTask, TargetRange
from magbot6d.envs.single import MagBotEnv
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant
from magbot6d.sim.simulation import DEFAULT_Z

FloatArray = NDArray[np.float64]

TRANSPORT_OBS = 19
"""Length of the transport block (see :class:`PayloadTransportEnv`)."""
PAYLOAD_NAME = "transport/payload"
"""Name of the payload's body, joint and geom in the compiled model."""


@dataclass(frozen=True, slots=True)
class FreePayload:
    """A box on a free joint, resting on the platform by contact and friction; a picklable ``scene_edit``."""

    mass: float = 0.5
    """kg (the paper's placement experiment uses 0.5 kg)."""
    size: tuple[float, float, float] = (0.05, 0.05, 0.05)
    """Edge lengths, m."""
    friction: float = 0.6
    """Sliding friction coefficient against the plate (the payload's value wins: geom priority 1)."""
    position: tuple[float, float, float] = (0.48, 0.36, DEFAULT_Z + 0.025)
    """Centre at build time, m (set by the environment: on the platform at the home pose)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mass) and self.mass > 0.0):
            raise ConfigError(f"FreePayload.mass must be > 0 kg, got {self.mass!r}")
        if len(self.size) != 3 or not all(math.isfinite(v) and v > 0.0 for v in self.size):
            raise ConfigError(f"FreePayload.size is three lengths > 0 m, got {self.size!r}")
        if not (math.isfinite(self.friction) and self.friction > 0.0):
            raise ConfigError(f"FreePayload.friction must be > 0, got {self.friction!r}")

    def __call__(self, spec: mujoco.MjSpec) -> None:
        body = spec.worldbody.add_body(name=PAYLOAD_NAME, pos=list(self.position))
        body.add_freejoint(name=PAYLOAD_NAME)
        geom = body.add_geom(
            name=PAYLOAD_NAME,
            type=mujoco.mjtGeom.mjGEOM_BOX,
            size=[0.5 * s for s in self.size],
            mass=self.mass,
            friction=[self.friction, 0.005, 0.0001],
            rgba=[0.95, 0.6, 0.1, 1.0],
        )
        geom.priority = 1
        # contype 1 meets tiles, floor and movers; conaffinity 2 meets the MagBot's parts (the top plate).
        geom.contype, geom.conaffinity = 1, 2


@dataclass(frozen=True, slots=True)
class TransportReward:
    """Weights and scales of the transport reward (terms in ``info["reward_terms"]``).

    reward = goal + slip + action + success + workspace + failure, with goal = w_g (1 - tanh(d / s_g)),
    d the payload's distance to the goal; slip = -w_s min(1, v_slip / s_s), v_slip the payload's speed over
    the plate; action = -w_a mean(a^2); success = bonus while d <= goal_tolerance; workspace = -clip_penalty
    on a clipped request; failure = -failure_penalty on the step that ends the episode early (drop, ...).
    """

    goal_weight: float = 1.0
    goal_scale: float = 0.15
    """m."""
    slip_weight: float = 0.5
    slip_scale: float = 0.05
    """m/s."""
    action_weight: float = 0.05
    success_bonus: float = 0.5
    goal_tolerance: float = 0.01
    """m."""
    clip_penalty: float = 0.1
    failure_penalty: float = 10.0


class PayloadTransportEnv(MagBotEnv):
    """Carry a free payload (default 0.5 kg, 50 mm cube, friction 0.6) to a goal position.

    Action: as :class:`~magbot6d.envs.reach.PlatformReachEnv` (platform-pose increments, Box(-1, 1, (6,))).

    Observation: Box of 61 float64: the common block (0:42, as PlatformReach, see ``observation_layout``),
    payload position (42:45, world), payload velocity (45:48, world), payload offset in the platform frame
    (48:51, from the plate centre at its top surface), payload orientation (51:55, quaternion w x y z,
    world), goal (55:58), goal - payload (58:61).

    Reward: :class:`TransportReward`. Termination: workspace, simulation failure, or the payload dropped
    (its centre off the plate's footprint, below the plate's top, or thrown clear of it). Truncation at
    ``time_limit``. ``info["is_success"]`` while the payload is within ``goal_tolerance`` of the goal.

    Reset options: ``{"goal": (x, y, z)}`` fixes the goal (payload centre, m).
    """

    def __init__(
        self,
        render_mode: str | None = None,
        *,
        plant: Plant = LAB_PLANT,
        home: Sequence[float] | None = None,
        param_set: int = 2,
        control_period: float = CONTROL_PERIOD,
        timestep: float = PHYSICS_TIMESTEP,
        time_limit: float = 6.0,
        rate_limits: RateLimits | None = None,
        workspace_mode: str = "terminate",
        payload: FreePayload | None = None,
        goals: TargetRange | None = None,
        reward: TransportReward | None = None,
        payload_offset_noise: float = 0.01,
        reset_noise: float = 0.002,
        terminate_on_success: bool = False,
        width: int = 480,
        height: int = 360,
    ) -> None:
        home_pose = tuple(home) if home is not None else (0.5 * plant.tiles.width, 0.5 * plant.tiles.depth, DEFAULT_Z,
                                                          0.0, 0.0, 0.0)  # fmt: skip
        if len(home_pose) != 6 or any(abs(v) > 1e-12 for v in home_pose[3:5]):
            raise ConfigError(f"the transport home pose is a level platform pose (alpha = beta = 0), got {home_pose}")
        base = payload or FreePayload()
        if not isinstance(base, FreePayload):
            raise ConfigError(f"payload must be a FreePayload, got {type(base).__name__}")
        self.payload = FreePayload(base.mass, base.size, base.friction,
                                   (home_pose[0], home_pose[1], home_pose[2] + 0.5 * base.size[2]))  # fmt: skip
        self.weights = reward or TransportReward()
        if not isinstance(self.weights, TransportReward):
            raise ConfigError(f"reward must be a TransportReward, got {type(self.weights).__name__}")
        if not (math.isfinite(payload_offset_noise) and payload_offset_noise >= 0.0):
            raise ConfigError(f"payload_offset_noise must be >= 0 m, got {payload_offset_noise!r}")
        self.payload_offset_noise = float(payload_offset_noise)
        adapter = SimAdapter(
            plant,
            1,
            [home_pose],
            param_set,
            control_period,
            timestep,
            rate_limits,
            workspace_mode,
            scene_edit=self.payload,
        )
        goal_range = goals or TargetRange(tilt=0.0, gamma=0.0, min_distance=0.10)
        self.goals = ReachTask(plant, goal_range, ReachReward())
        super().__init__(
            adapter,
            TRANSPORT_OBS,
            *_transport_bounds(plant),
            time_limit=time_limit,
            reset_noise=reset_noise,
            terminate_on_success=terminate_on_success,
            render_mode=render_mode,
            width=width,
            height=height,
        )
        self.observation_layout.update(
            {
                "payload_position": slice(42, 45),
                "payload_velocity": slice(45, 48),
                "payload_offset": slice(48, 51),
                "payload_quat": slice(51, 55),
                "goal": slice(55, 58),
                "goal_error": slice(58, 61),
            }
        )
        self.goal = [0.0, 0.0, 0.0]
        shapes = adapter.sim.index.options.shapes
        self._plate_half = (0.5 * shapes.platform_size[0], 0.5 * shapes.platform_size[1])
        self._offset = np.zeros(3)
        self._previous_offset = np.zeros(3)
        self._slip_speed = 0.0
        self._resolve()

    def _resolve(self) -> None:
        model = self.adapter.sim.model
        joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, PAYLOAD_NAME)
        self._qadr = int(model.jnt_qposadr[joint])
        self._dadr = int(model.jnt_dofadr[joint])
        self._platform_body = self.adapter.sim.index.magbots[0].platform_body

    def __setstate__(self, state: dict[str, Any]) -> None:
        super().__setstate__(state)
        self._resolve()

    # ------------------------------------------------------------------ task hooks
    def _start_pose(self, options: dict[str, Any]) -> list[float] | None:
        if options.get("start") is not None:
            raise ConfigError("PayloadTransport starts at its home pose (the payload settles there); use home=...")
        return None

    def _sample_task(self, options: dict[str, Any]) -> None:
        sim = self.adapter.sim
        d = sim.data
        if self.payload_offset_noise > 0.0:
            dx, dy = self.np_random.uniform(-self.payload_offset_noise, self.payload_offset_noise, 2)
            gamma = self.adapter.home[0][5]
            c, s = math.cos(gamma), math.sin(gamma)
            d.qpos[self._qadr] += c * dx - s * dy
            d.qpos[self._qadr + 1] += s * dx + c * dy
            mujoco.mj_forward(sim.model, d)
        hz = 0.5 * self.payload.size[2]
        if options.get("goal") is not None:
            goal = [float(v) for v in options["goal"]]
            if len(goal) != 3 or not all(math.isfinite(v) for v in goal):
                raise ConfigError(f"a goal is a payload position (x, y, z) in m, got {options['goal']!r}")
            self.goals.set_target([goal[0], goal[1], goal[2] - hz, 0.0, 0.0, 0.0])
        else:
            self.goals.sample(self.np_random, self.adapter.home[0], self.adapter.command[0])
        target = self.goals.target
        self.goal = [target[0], target[1], target[2] + hz]
        self._previous_offset[:] = self._payload_offset()
        self._slip_speed = 0.0

    def _payload_offset(self) -> FloatArray:
        """Payload centre in the platform frame (the platform pose has just been read: frames are current)."""
        d = self.adapter.sim.data
        body = self._platform_body
        rotation = d.xmat[body].reshape(3, 3)
        offset: FloatArray = rotation.T @ (d.qpos[self._qadr : self._qadr + 3] - d.xpos[body])
        return offset

    def _task_observation(self, out: FloatArray) -> None:
        d = self.adapter.sim.data
        q, v = self._qadr, self._dadr
        c = COMMON_OBS
        out[c : c + 3] = d.qpos[q : q + 3]
        out[c + 3 : c + 6] = d.qvel[v : v + 3]
        offset = self._payload_offset()
        self._offset[:] = offset
        out[c + 6 : c + 9] = offset
        out[c + 9 : c + 13] = d.qpos[q + 3 : q + 7]
        out[c + 13 : c + 16] = self.goal
        out[c + 16 : c + 19] = [self.goal[k] - out[c + k] for k in range(3)]

    def _task_failure(self) -> Failure | None:
        ox, oy, oz = (float(v) for v in self._offset)
        hx, hy = self._plate_half
        hz = 0.5 * self.payload.size[2]
        if abs(ox) > hx or abs(oy) > hy or oz < 0.5 * hz or oz > hz + 0.05:
            return Failure(
                "payload_dropped",
                f"payload centre at ({ox * 1e3:.1f}, {oy * 1e3:.1f}, {oz * 1e3:.1f}) mm in the platform frame "
                f"left the {2e3 * hx:.0f} x {2e3 * hy:.0f} mm plate",
                0,
            )
        return None

    def _reward(
        self, action: FloatArray, failure: Failure | None, clipped: bool
    ) -> tuple[float, dict[str, float], bool, dict[str, float]]:
        w = self.weights
        d = self.adapter.sim.data
        position = d.qpos[self._qadr : self._qadr + 3]
        distance = math.dist(self.goal, (float(position[0]), float(position[1]), float(position[2])))
        slip = float(np.hypot(*(self._offset[:2] - self._previous_offset[:2]))) / self.adapter.control_period
        self._previous_offset[:] = self._offset
        success = failure is None and distance <= w.goal_tolerance
        terms = {
            "goal": w.goal_weight * (1.0 - math.tanh(distance / w.goal_scale)),
            "slip": -w.slip_weight * min(1.0, slip / w.slip_scale),
            "action": -w.action_weight * float(np.mean(np.square(action))),
            "success": w.success_bonus if success else 0.0,
            "workspace": -w.clip_penalty if clipped else 0.0,
            "failure": -w.failure_penalty if failure is not None else 0.0,
        }
        return sum(terms.values()), terms, success, {"goal_distance": distance, "slip_speed": slip}


def _transport_bounds(plant: Plant) -> tuple[FloatArray, FloatArray]:
    w, d = plant.tiles.width, plant.tiles.depth
    span = max(w, d) + 1.0
    low = [-0.5, -0.5, -0.5] + [-20.0] * 3 + [-span] * 3 + [-1.0] * 4 + [-0.5, -0.5, -0.5] + [-span] * 3
    high = [w + 0.5, d + 0.5, 1.0] + [20.0] * 3 + [span] * 3 + [1.0] * 4 + [w + 0.5, d + 0.5, 1.0] + [span] * 3
    return np.array(low, dtype=np.float64), np.array(high, dtype=np.float64)
