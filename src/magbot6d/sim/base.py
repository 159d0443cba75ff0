"""The state every part of a :class:`~magbot6d.sim.Simulation` shares, declared in one place.

:class:`SimulationBase` names the attributes that :class:`~magbot6d.sim.Simulation` sets up at construction
(the compiled model and its data, the scene index, the addresses cached from it, the mover setpoints) and the
few readings and checks that every part needs. The parts (:mod:`magbot6d.sim.stepping`,
:mod:`magbot6d.sim.setpoints`, :mod:`magbot6d.sim.readouts`) build on it; it builds nothing itself.
"""

from __future__ import annotations

from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.kinematics import Kinematics
from magbot6d.sim.scene import SceneIndex

FloatArray = NDArray[np.float64]
IndexArray = NDArray[np.intp]

__all__ = ["SimulationBase"]


class SimulationBase:
    """Attributes of a simulation (set in ``Simulation.__init__``) and what every part of it reads."""

    model: mujoco.MjModel
    data: mujoco.MjData
    index: SceneIndex
    plant: Plant
    magbots: int
    seed: int
    perturbation: float
    settle_time: float
    _rng: np.random.Generator
    _kin: Kinematics
    _param_set: int
    _half_height: float
    _z_centre: float
    _setpoints: FloatArray
    """Mover setpoints (magbots, 2, 3): x, y, gamma (gamma unwrapped), m and rad."""
    _set_velocity: FloatArray
    """Commanded mover velocities (magbots, 2, 3), world frame, m/s and rad/s."""
    _gamma_set: list[list[float]]
    _d_min: float
    _d_max: float
    _yaw_offset_max: tuple[float, float]
    _width: float
    _depth: float
    _warnings: Any
    """MuJoCo's warning counters (``data.warning.number``)."""
    # Addresses cached from the scene index (Simulation._prepare_indices).
    _mocap: list[list[int]]
    _ctrl_x: list[list[int]]
    _ctrl_y: list[list[int]]
    _ctrl_z: list[list[int]]
    _ctrl_g: list[list[int]]
    _ctrl_a: list[list[int]]
    _ctrl_b: list[list[int]]
    _kff: list[list[tuple[float, float, float, float, float, float]]]
    _kff_zab: list[list[tuple[float, float, float]]]
    _mover_qpos: list[list[int]]
    _mover_dof: list[list[int]]
    _guard_qpos: IndexArray
    _guard_quat: IndexArray
    _guard_scale: FloatArray
    _guard_buffer: FloatArray
    _guard_mocap: IndexArray
    _guard_bodies: list[int]
    _node_dofs: list[list[list[int]]]
    _pid_actuators: list[NDArray[Any]]
    _pid_all: list[int]
    _platform_body: list[int]
    _body_names: list[str]
    _free_setpoints: FloatArray
    """Free movers' setpoints (F, 3): x, y, gamma (gamma unwrapped), m and rad (:mod:`magbot6d.sim.free_commands`)."""

    @property
    def time(self) -> float:
        """Simulated time, s."""
        return float(self.data.time)

    @property
    def timestep(self) -> float:
        """Physics timestep = controller period, s."""
        return float(self.model.opt.timestep)

    def _check_magbot(self, magbot: int) -> None:
        if isinstance(magbot, bool) or not isinstance(magbot, int) or not 0 <= magbot < self.magbots:
            raise ConfigError(f"magbot must be an index 0..{self.magbots - 1}, got {magbot!r}")
