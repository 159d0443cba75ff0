"""MuJoCo simulation of MagBots on XPlanar movers (needs the ``sim`` extra: mujoco).

``Simulation`` is the entry point; ``build_scene`` assembles the world alone; ``magbot6d.sim.render`` draws it.
"""

from magbot6d.sim.scene import Payload, SceneIndex, SceneOptions, build_scene
from magbot6d.sim.simulation import SimState, Simulation, SimulationFailure

__all__ = ["Payload", "SceneIndex", "SceneOptions", "SimState", "Simulation", "SimulationFailure", "build_scene"]
