"""A ``hardware-like`` plant profile: the imperfections the paper names, added to the ideal simulation.

The nominal simulation is an ideal MagBot: rigid parts, a backlash-free transmission and movers that follow
their setpoints within micrometres (velocity and acceleration feed-forward). The paper explains its hardware
errors with four imperfections; this module models each one physically and leaves the rest of the simulation
untouched (everything goes through :class:`~magbot6d.sim.Simulation`'s ``scene_edit`` hook and a backend
wrapper):

* **Play in the tilt transmissions** (paper: "the platform's alpha-rotation has more play than the
  beta-rotation, resulting in a slightly delayed response"; two toothed belts drive alpha, one drives beta).
  Modelled as a dead-band: an extra hinge about the tilt axis between the gear chain's output and the
  platform (``alpha_play`` on the platform body, ``beta_play`` on the gimbal), free within +-half the play
  and stopped by MuJoCo joint limits at its ends, with Coulomb friction (``frictionloss``) so the platform
  stays where the chain last pushed it, as a printed bearing does. The play is given *per belt stage*
  (``belt_play``, platform radians); the alpha chain has ``alpha_belts`` = 2 stages in series, beta has
  ``beta_belts`` = 1, so alpha's dead-band is twice beta's by construction (not by fitting).
* **Compliance of the printed parts**: the same play hinges carry a torsional stiffness per belt stage
  (``belt_stiffness``, Nm/rad; stages in series add compliances) *outside* the dead-band, i.e. the chain's
  end stops are soft (``solref`` of the joint limit from the stiffness). This is the simplest physical
  compliance of a belt drive; it is fixed, not fitted (the single-axis table cannot tell it from play).
* **Mover lag** (paper: "position lag errors of the movers"): a transport delay ``mover_lag`` between the
  PLC's setpoint and the setpoint the movers execute. The recorded set pose is the PLC's (undelayed), as in
  the paper's TwinCAT log, so a moving axis shows an error of about ``lag * speed``.
* **Mover position noise**: a random, band-limited (first-order, correlation time ``noise_correlation``)
  disturbance of each mover's x, y (std ``mover_noise``, m) and gamma (std ``mover_noise / noise_lever``)
  added to the executed setpoint, i.e. the position feedback noise the mover's controller acts on. The
  mover physically jitters by about ``mover_noise`` (the loop passes the slow noise).

Not modelled: the rack's sine law, friction in the trapezoid hinges, the motion-capture noise of the paper's
VICON system (it is part of what the identified parameters absorb), thermal drift.

The identified values (:data:`IDENTIFIED`) come from :func:`magbot6d.experiments.accuracy.identify_profile`
fitted to the paper's *single-axis* table only (Sec. VII-A); docs/experiments.md has the fit and the
command that repeats it.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, TypedDict

import numpy as np
from numpy.typing import NDArray

from magbot6d.backends.base import BackendState, SetpointBlock
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    import mujoco

    from magbot6d.backends.sim import SimBackend
    from magbot6d.motion.run import ProgressCallback, RunRecord
    from magbot6d.motion.trajectory import PlatformTrajectory
    from magbot6d.sim import Payload, Simulation

FloatArray = NDArray[np.float64]

FIT_PARAMETERS = ("mover_lag", "mover_noise", "mover_z_noise", "belt_play")
"""The profile fields identified from the paper's single-axis table (the others are fixed assumptions)."""


class ReadableProfile(TypedDict):
    """A profile's imperfections in readable units (ms, mm, deg)."""

    mover_lag_ms: float
    mover_noise_mm: float
    mover_z_noise_mm: float
    belt_play_deg: float
    alpha_play_deg: float
    beta_play_deg: float


class HardwareLikeJson(TypedDict):
    """:meth:`HardwareLikeProfile.to_dict`: every field in SI, then ``readable``."""

    mover_lag: float
    mover_noise: float
    mover_z_noise: float
    belt_play: float
    alpha_belts: int
    beta_belts: int
    belt_stiffness: float
    play_friction: float
    noise_correlation: float
    noise_lever: float
    readable: ReadableProfile


@dataclass(frozen=True)
class HardwareLikeProfile:
    """Imperfections of a real MagBot on real movers (SI units). All zero: the ideal simulation."""

    mover_lag: float = 0.0
    """Transport delay between the PLC setpoint and the executed mover setpoint, s (fitted)."""
    mover_noise: float = 0.0
    """Standard deviation of each mover's x-y position noise, m (fitted)."""
    mover_z_noise: float = 0.0
    """Standard deviation of each mover's flight-height noise, m (fitted)."""
    belt_play: float = 0.0
    """Play of one belt stage, as platform tilt, rad (full width of the dead-band; fitted)."""
    alpha_belts: int = 2
    """Belt stages in the alpha chain (paper: two toothed belts)."""
    beta_belts: int = 1
    """Belt stages in the beta chain (paper: one toothed belt)."""
    belt_stiffness: float = 200.0
    """Torsional stiffness of one belt stage at the platform, Nm/rad (assumed: printed pulleys, 6 mm belt)."""
    play_friction: float = 0.02
    """Coulomb friction torque inside the dead-band, Nm (assumed: holds the platform where it was pushed)."""
    noise_correlation: float = 0.02
    """Correlation time of the mover position noise, s (assumed: slower than the mover loop, so it passes)."""
    noise_lever: float = 0.0775
    """Lever that turns position noise into yaw noise (half the mover's edge), m."""

    def __post_init__(self) -> None:
        for name in ("mover_lag", "mover_noise", "mover_z_noise", "belt_play", "play_friction"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value >= 0.0):
                raise ConfigError(f"HardwareLikeProfile.{name} must be a finite number >= 0, got {value!r}")
        for name in ("belt_stiffness", "noise_correlation", "noise_lever"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigError(f"HardwareLikeProfile.{name} must be a finite number > 0, got {value!r}")
        for name in ("alpha_belts", "beta_belts"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(f"HardwareLikeProfile.{name} must be an integer >= 1, got {value!r}")
        if self.mover_lag > 0.05:
            raise ConfigError(f"mover_lag {self.mover_lag * 1e3:.1f} ms is implausible (limit 50 ms)")

    @property
    def alpha_play(self) -> float:
        """Full dead-band width of the alpha chain, rad."""
        return self.alpha_belts * self.belt_play

    @property
    def beta_play(self) -> float:
        """Full dead-band width of the beta chain, rad."""
        return self.beta_belts * self.belt_play

    @property
    def is_ideal(self) -> bool:
        """No imperfection at all (the nominal simulation)."""
        return all(v == 0.0 for v in self.parameters())

    def with_parameters(self, values: Sequence[float]) -> HardwareLikeProfile:
        """A copy with the :data:`FIT_PARAMETERS` set to ``values`` (SI)."""
        if len(values) != len(FIT_PARAMETERS):
            raise ConfigError(
                f"with_parameters needs {len(FIT_PARAMETERS)} values ({FIT_PARAMETERS}), got {len(values)}"
            )
        lag, noise, z_noise, play = (float(v) for v in values)
        return replace(self, mover_lag=lag, mover_noise=noise, mover_z_noise=z_noise, belt_play=play)

    def parameters(self) -> tuple[float, ...]:
        """The :data:`FIT_PARAMETERS` values (SI)."""
        return tuple(float(getattr(self, name)) for name in FIT_PARAMETERS)

    def to_dict(self) -> HardwareLikeJson:
        """JSON-ready view, SI plus readable units (ms, mm, deg)."""
        return {
            "mover_lag": self.mover_lag,
            "mover_noise": self.mover_noise,
            "mover_z_noise": self.mover_z_noise,
            "belt_play": self.belt_play,
            "alpha_belts": self.alpha_belts,
            "beta_belts": self.beta_belts,
            "belt_stiffness": self.belt_stiffness,
            "play_friction": self.play_friction,
            "noise_correlation": self.noise_correlation,
            "noise_lever": self.noise_lever,
            "readable": {
                "mover_lag_ms": self.mover_lag * 1e3,
                "mover_noise_mm": self.mover_noise * 1e3,
                "mover_z_noise_mm": self.mover_z_noise * 1e3,
                "belt_play_deg": math.degrees(self.belt_play),
                "alpha_play_deg": math.degrees(self.alpha_play),
                "beta_play_deg": math.degrees(self.beta_play),
            },
        }


IDENTIFIED = HardwareLikeProfile(
    mover_lag=1.0268e-3, mover_noise=0.1388e-3, mover_z_noise=0.4535e-3, belt_play=math.radians(0.7787)
)
"""The profile identified from the paper's single-axis table (``magbot6d experiment accuracy --identify``,
seed 0, 36 simulations, 5 min): lag 1.027 ms, x-y noise 0.139 mm, flight-height noise 0.453 mm, play
0.779 deg per belt stage (alpha 1.557 deg, beta 0.779 deg). docs/experiments.md has the fit table."""

IDEAL = HardwareLikeProfile()

TILT_INERTIA = 1.5e-3
"""Tilt inertia of the empty platform about its ball joint, kg m^2 (about the simulated plate and racks)."""
"""No imperfections: the nominal simulation."""


def play_scene_edit(profile: HardwareLikeProfile, magbots: int = 1) -> Callable[[mujoco.MjSpec], None]:
    """A ``scene_edit`` that adds the tilt dead-bands (with their end-stop compliance) to every MagBot."""
    import mujoco

    hinge = mujoco.mjtJoint.mjJNT_HINGE

    def edit(spec: mujoco.MjSpec) -> None:
        if profile.belt_play <= 0.0:
            return
        timestep = float(spec.option.timestep)
        for b in range(magbots):
            for body_name, joint_name, axis, belts in (
                (f"magbot{b}/platform", f"magbot{b}/alpha_play", [1.0, 0.0, 0.0], profile.alpha_belts),
                (f"magbot{b}/gimbal", f"magbot{b}/beta_play", [0.0, 1.0, 0.0], profile.beta_belts),
            ):
                body = spec.body(body_name)
                if body is None:
                    raise ConfigError(f"scene has no body {body_name!r}; play_scene_edit needs a MagBot scene")
                half = 0.5 * belts * profile.belt_play
                joint = body.add_joint(name=joint_name, type=hinge, axis=axis)
                joint.range = [-half, half]
                joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                joint.frictionloss = profile.play_friction
                joint.damping = [1e-4, 0.0, 0.0]
                joint.armature = 1e-6
                stiffness = profile.belt_stiffness / belts  # stages in series add compliances
                # Soft end stop: MuJoCo's limit solref (time constant, damping ratio) of that stiffness on
                # the platform's tilt inertia (about TILT_INERTIA), never below two timesteps.
                timeconst = max(2.0 * timestep, math.sqrt(TILT_INERTIA / stiffness))
                joint.solref_limit = [timeconst, 1.0]
                joint.solimp_limit = [0.9, 0.95, 0.001, 0.5, 2.0]

    return edit


def hardware_like_simulation(
    profile: HardwareLikeProfile,
    plant: Plant = LAB_PLANT,
    *,
    param_set: int = 1,
    timestep: float = 0.001,
    payloads: Sequence[Payload] = (),
    seed: int = 0,
) -> Simulation:
    """A :class:`~magbot6d.sim.Simulation` with the profile's mechanical imperfections (the play hinges)."""
    from magbot6d.sim import Simulation

    return Simulation(
        plant,
        param_set=param_set,
        timestep=timestep,
        payloads=payloads,
        seed=seed,
        scene_edit=play_scene_edit(profile),
    )


class HardwareLikeBackend:
    """A :class:`~magbot6d.backends.sim.SimBackend` whose movers lag and jitter like real ones.

    Every setpoint the PLC sends is executed ``mover_lag`` later (linear interpolation between cycles), with
    band-limited position noise added to x, y, gamma and to the flight height; the states report the PLC's
    setpoint, not the executed one. Cycles run one at a time through the wrapped backend.
    """

    def __init__(self, inner: SimBackend, profile: HardwareLikeProfile, seed: int = 0) -> None:
        self._inner = inner
        self._profile = profile
        self._rng = np.random.default_rng(seed)
        period = float(inner.cycle_period)
        self._delay_cycles = profile.mover_lag / period
        depth = math.floor(self._delay_cycles) + 2
        self._history: deque[tuple[FloatArray, FloatArray, FloatArray]] = deque(maxlen=depth)
        self._queue: deque[tuple[SetpointBlock, int]] = deque()
        self._phi = math.exp(-period / profile.noise_correlation)
        sigma = profile.mover_noise
        self._noise_std = np.array([sigma, sigma, sigma / profile.noise_lever, profile.mover_z_noise])
        self._noise_step = self._noise_std * math.sqrt(1.0 - self._phi**2)
        self._noisy = bool((self._noise_std > 0.0).any())
        self._noise = self._rng.normal(0.0, 1.0, (2, 4)) * self._noise_std
        sim = inner.simulation
        magbot = int(getattr(inner, "_magbot", 0))
        self._z_ctrl = [int(mv.ctrl[2]) for mv in sim.index.magbots[magbot].movers]

    # ------------------------------------------------------------------ protocol
    @property
    def cycle_period(self) -> float:
        return float(self._inner.cycle_period)

    @property
    def measures_platform(self) -> bool:
        return bool(self._inner.measures_platform)

    @property
    def simulation(self) -> Simulation:
        return self._inner.simulation

    def current_state(self) -> BackendState:
        return self._inner.current_state()

    def pending(self) -> int:
        return sum(len(block) - start for block, start in self._queue)

    def stop(self) -> None:
        self._queue.clear()
        self._inner.stop()

    def close(self) -> None:
        self._queue.clear()
        self._inner.close()

    def write_setpoints(self, block: SetpointBlock) -> None:
        if len(block):
            self._queue.append((block, 0))

    def read_states(self) -> list[BackendState]:
        out: list[BackendState] = []
        try:
            while self._queue:
                block, start = self._queue.popleft()
                for i in range(start, len(block)):
                    out.append(self._cycle(block, i))
        except BaseException:
            self.stop()
            raise
        return out

    # ------------------------------------------------------------------ helpers
    def _cycle(self, block: SetpointBlock, i: int) -> BackendState:
        row = (np.array(block.position[i]), np.array(block.velocity[i]), np.array(block.acceleration[i]))
        self._history.append(row)
        whole = math.floor(self._delay_cycles)
        frac = self._delay_cycles - whole
        newer, older = self._delayed(whole), self._delayed(whole + 1)
        pos, vel, acc = ((1.0 - frac) * newer[k] + frac * older[k] for k in range(3))
        if self._noisy:
            self._noise = self._phi * self._noise + self._rng.normal(0.0, 1.0, (2, 4)) * self._noise_step
            pos[:, [0, 1, 5]] += self._noise[:, :3]
            ctrl = self._inner.simulation.data.ctrl
            for m in range(2):
                ctrl[self._z_ctrl[m]] = self._noise[m, 3]  # the z PID's position input: a flight-height offset
        executed = SetpointBlock(block.time[i : i + 1], pos[None], vel[None], acc[None])
        self._inner.write_setpoints(executed)
        (state,) = self._inner.read_states()
        return BackendState(state.time, state.mover_pose, row[0].copy(), state.mover_wrench, state.platform_pose)

    def _delayed(self, cycles: int) -> tuple[FloatArray, FloatArray, FloatArray]:
        """The row sent ``cycles`` cycles ago (before the first one: the first, at rest)."""
        index = len(self._history) - 1 - cycles
        if index >= 0:
            return self._history[index]
        first = self._history[0]
        return first[0], np.zeros_like(first[1]), np.zeros_like(first[2])


def hardware_like_backend(
    profile: HardwareLikeProfile,
    plant: Plant = LAB_PLANT,
    *,
    start_pose: Sequence[float],
    period: float = 0.001,
    seed: int = 0,
    param_set: int = 1,
    wrench_feedforward: bool = False,
) -> HardwareLikeBackend:
    """A fresh hardware-like (or, with the ideal profile, nominal) simulation at rest at ``start_pose``, behind the
    Backend protocol (1 physics step a cycle of ``period`` s); the caller closes it.

    ``wrench_feedforward`` (default False, the paper's setup: the PLC sends position, velocity and acceleration
    setpoints only) switches on the library's MagBot inverse-dynamics feed-forward in the movers' controllers.
    """
    from magbot6d.backends.sim import SimBackend

    simulation = hardware_like_simulation(profile, plant, param_set=param_set, timestep=period, seed=seed)
    simulation.reset(tuple(start_pose))
    inner = SimBackend(simulation, cycle_period=period, wrench_feedforward=wrench_feedforward)
    return HardwareLikeBackend(inner, profile, seed=seed)


def run_hardware_like(
    trajectory: PlatformTrajectory,
    profile: HardwareLikeProfile,
    *,
    plant: Plant = LAB_PLANT,
    seed: int = 0,
    param_set: int = 1,
    progress: ProgressCallback | None = None,
    wrench_feedforward: bool = False,
) -> RunRecord:
    """Run ``trajectory`` on a fresh hardware-like simulation reset to its start pose (1 physics step a cycle).

    ``wrench_feedforward`` (default False, the paper's setup: the PLC sends position, velocity and acceleration
    setpoints only) switches on the library's MagBot inverse-dynamics feed-forward in the movers' controllers.
    """
    from magbot6d.motion.run import run

    backend = hardware_like_backend(
        profile,
        plant,
        start_pose=tuple(float(v) for v in trajectory.start_pose),
        period=trajectory.period,
        seed=seed,
        param_set=param_set,
        wrench_feedforward=wrench_feedforward,
    )
    try:
        record = run(trajectory, backend, plant=plant, progress=progress)
    finally:
        backend.close()
    record.metadata["profile"] = "hardware-like" if not profile.is_ideal else "ideal"
    record.metadata["wrench_feedforward"] = str(wrench_feedforward)
    return record
