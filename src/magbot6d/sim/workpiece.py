"""A workpiece (a small box) lying on a mover's top: what the movers carry alone in the reconfiguration story.

The box is held by friction only (assumed 0.8 on the mover's top); its size, mass and where it lies are ours
(:class:`Workpiece`, docs/docking.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.sim.simulation import Simulation

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Workpiece:
    """The box mover 2 carries in the transport task (m, kg)."""

    size: tuple[float, float, float] = (0.05, 0.03, 0.01)
    mass: float = 0.1
    friction: float = 0.8
    """On the mover's top (assumed)."""
    offset: tuple[float, float] = (0.0, -0.052)
    """Where it lies on mover 2's top, mover frame (clear of the dovetail rail and the MagBot's parts)."""


WORKPIECE = Workpiece()


def add_workpiece(spec: mujoco.MjSpec, piece: Workpiece = WORKPIECE) -> None:
    """Add the workpiece as a free body to ``spec`` (a ``scene_edit``'s ``extra``)."""
    body = spec.worldbody.add_body(name="workpiece", pos=[0.0, 0.0, 0.05])
    body.add_freejoint(name="workpiece")
    geom = body.add_geom(
        name="workpiece/box",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.5 * s for s in piece.size],
        mass=piece.mass,
        rgba=[0.85, 0.2, 0.2, 1.0],
        friction=[piece.friction, 0.005, 0.0001],
        solref=[0.004, 1.0],
    )
    geom.contype, geom.conaffinity = 1, 1  # like a mover: touches movers, tiles, station


def _workpiece_adr(sim: Simulation) -> tuple[int, int]:
    j = mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, "workpiece")
    return int(sim.model.jnt_qposadr[j]), int(sim.model.jnt_dofadr[j])


def place_workpiece(sim: Simulation, piece: Workpiece = WORKPIECE) -> None:
    """Lay the workpiece on mover 2's top (an operator loading it before the shift)."""
    q, v = _workpiece_adr(sim)
    m2 = sim.mover_poses(0)[1]
    c, s = math.cos(m2[5]), math.sin(m2[5])
    dx, dy = piece.offset
    top = sim.plant.platform.flight_height + sim.plant.mover.height
    sim.data.qpos[q : q + 3] = (m2[0] + c * dx - s * dy, m2[1] + s * dx + c * dy, top + 0.5 * piece.size[2] + 1e-4)
    sim.data.qpos[q + 3 : q + 7] = (math.cos(0.5 * m2[5]), 0.0, 0.0, math.sin(0.5 * m2[5]))
    sim.data.qvel[v : v + 6] = 0.0
    mujoco.mj_forward(sim.model, sim.data)


def workpiece_on_mover(sim: Simulation, piece: Workpiece = WORKPIECE) -> FloatArray:
    """Workpiece position in mover 2's frame minus where it was laid (x, y, z), m."""
    q, _ = _workpiece_adr(sim)
    m2 = sim.mover_poses(0)[1]
    c, s = math.cos(m2[5]), math.sin(m2[5])
    d = np.array(sim.data.qpos[q : q + 3]) - np.array([m2[0], m2[1], 0.0])
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], d[2]])
    top = sim.plant.platform.flight_height + sim.plant.mover.height
    return np.asarray(local - np.array([piece.offset[0], piece.offset[1], top + 0.5 * piece.size[2]]), dtype=float)
