"""magbot6d: kinematics, motion, simulation and experiments for the 6D-Platform MagBot.

The top level re-exports the kinematics and the plant description; the simulation (``magbot6d.sim``), motion
(``magbot6d.motion``), backends and experiments are imported from their subpackages so that importing
``magbot6d`` stays light (no MuJoCo, no plotting).
"""

from magbot6d.errors import (
    BackendError,
    ConfigError,
    GuardViolation,
    Magbot6dError,
    OutOfWorkspace,
    SimulationError,
)
from magbot6d.geometry import LAB_PLANT, MoverSpec, Plant, PlatformGeometry, TileLayout
from magbot6d.kinematics import (
    Kinematics,
    MoverPose,
    PlatformPose,
    forward_kinematics,
    forward_kinematics_batch,
    inverse_kinematics,
    inverse_kinematics_batch,
    jacobian,
)

__version__ = "0.1.0"

__all__ = [
    "LAB_PLANT",
    "BackendError",
    "ConfigError",
    "GuardViolation",
    "Kinematics",
    "Magbot6dError",
    "MoverPose",
    "MoverSpec",
    "OutOfWorkspace",
    "Plant",
    "PlatformGeometry",
    "PlatformPose",
    "SimulationError",
    "TileLayout",
    "__version__",
    "forward_kinematics",
    "forward_kinematics_batch",
    "inverse_kinematics",
    "inverse_kinematics_batch",
    "jacobian",
]
