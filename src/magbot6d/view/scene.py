"""The viewer's scene: the simulation's own MuJoCo model of a cell, posed from mover and platform poses.

The viewer draws nothing of its own making. It compiles the cell with the simulation's scene builder
(:func:`magbot6d.sim.scene.build_scene`: tiles, the MagBots' links and platform, their movers), adds the free
movers with the same :func:`magbot6d.sim.mover.mover_spec` and the stations with
:func:`magbot6d.sim.docking.add_station`, and reads each geom's type, size, colour and place in its body from the
compiled ``MjModel``. To show a state it writes the joint values the simulation's reset writes
(:func:`magbot6d.sim.scene.magbot_joint_positions`, the movers' free joints) and runs ``mj_kinematics``: what the
browser shows is where the simulation's bodies are, so the two cannot drift apart.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.cell import Cell
from magbot6d.rotations import euler_to_quat

FloatArray = NDArray[np.float64]

_HIDDEN_GROUP = 3
"""Geoms in group 3 and above are helpers (derivative-filter nodes); MuJoCo's viewer hides them too."""


@dataclass(frozen=True)
class Geom:
    """One drawable geom: its MuJoCo type, size and colour, and its pose in its body's frame."""

    geom_id: int
    kind: int
    """``mujoco.mjtGeom`` value."""
    size: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    position: tuple[float, float, float]
    wxyz: tuple[float, float, float, float]
    mesh: tuple[FloatArray, NDArray[np.int32]] | None = None
    """(vertices, faces) of a mesh geom."""


@dataclass(frozen=True)
class Body:
    """A body with drawable geoms; ``owner`` says what it belongs to (``"magbot0"``, ``"mover3"``, ``"world"``)."""

    body_id: int
    name: str
    owner: str
    geoms: tuple[Geom, ...]
    moving: bool


class CellScene:
    """The cell's compiled model and a data to pose it; ``pose`` gives every body's world pose.

    Movers are the cell's ``0 .. K-1``; MagBot ``m`` rides on ``cell.magbots[m]``. A cell without MagBots is
    compiled with one (the scene builder needs one) whose bodies are not listed for drawing.
    """

    def __init__(self, cell: Cell) -> None:
        from magbot6d.sim.scene import build_scene

        self.cell = cell
        plant = cell.plant
        magbots = max(1, cell.magbot_count)
        free = [k for k in range(cell.movers) if cell.magbot_of(k) is None]
        self.model, self.index = build_scene(plant, magbots=magbots, edit=lambda spec: _add_extras(spec, cell, free))
        self.data = mujoco.MjData(self.model)
        self._half_height = 0.5 * plant.mover.height
        # qpos address of each cell mover's free joint
        self._mover_qpos: list[int] = [0] * cell.movers
        for m, (a, b) in enumerate(cell.magbots):
            self._mover_qpos[a] = self.index.magbots[m].movers[0].qpos
            self._mover_qpos[b] = self.index.magbots[m].movers[1].qpos
        joint = mujoco.mjtObj.mjOBJ_JOINT
        for k in free:
            jid = mujoco.mj_name2id(self.model, joint, f"mover{k}/free")
            self._mover_qpos[k] = int(self.model.jnt_qposadr[jid])
        self.bodies = self._drawable_bodies()
        self.platform_bodies = [self.index.magbots[m].platform_body for m in range(cell.magbot_count)]

    def geoms_of(self, body_id: int) -> list[int]:
        """Ids of the drawn geoms of a body."""
        return [g.geom_id for b in self.bodies if b.body_id == body_id for g in b.geoms]

    def _owner(self, name: str) -> str:
        if name.startswith("magbot"):
            head, _, rest = name.partition("/")
            m = int(head.removeprefix("magbot"))
            if rest.startswith("mover"):
                side = int(rest[len("mover")])
                return f"mover{self.cell.magbots[m][side - 1]}" if m < self.cell.magbot_count else "unused"
            return head if m < self.cell.magbot_count else "unused"
        if name.startswith("mover"):
            return name.partition("/")[0]
        return "world"

    def _drawable_bodies(self) -> list[Body]:
        model = self.model
        found: dict[int, list[Geom]] = {}
        for g in range(model.ngeom):
            if model.geom_group[g] >= _HIDDEN_GROUP or model.geom_rgba[g, 3] <= 0.0:
                continue
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_PLANE:
                continue  # the infinite floor under the table: the page's background stands in for it
            mesh = None
            if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
                mid = int(model.geom_dataid[g])
                v0, nv = int(model.mesh_vertadr[mid]), int(model.mesh_vertnum[mid])
                f0, nf = int(model.mesh_faceadr[mid]), int(model.mesh_facenum[mid])
                mesh = (
                    np.array(model.mesh_vert[v0 : v0 + nv], dtype=float),
                    np.array(model.mesh_face[f0 : f0 + nf], dtype=np.int32),
                )
            found.setdefault(int(model.geom_bodyid[g]), []).append(
                Geom(
                    geom_id=g,
                    kind=int(model.geom_type[g]),
                    size=_tuple3(model.geom_size[g]),
                    rgba=_tuple4(model.geom_rgba[g]),
                    position=_tuple3(model.geom_pos[g]),
                    wxyz=_tuple4(model.geom_quat[g]),
                    mesh=mesh,
                )
            )
        bodies: list[Body] = []
        for body_id, geoms in sorted(found.items()):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body_id) or "world"
            owner = self._owner(name)
            if owner == "unused":
                continue
            moving = owner != "world"
            bodies.append(Body(body_id, name, owner, tuple(geoms), moving))
        return bodies

    def pose(self, movers: FloatArray, platforms: FloatArray) -> tuple[FloatArray, FloatArray]:
        """World positions (nbody, 3) and quaternions (nbody, 4, w x y z) of every body.

        ``movers``: (K, 6) mover poses (x, y, z = bottom face above the tiles, alpha, beta, gamma), m and rad;
        ``platforms``: (M, 6) platform poses. The MagBot's joints take the values the simulation's reset gives
        them for that platform pose and its movers' yaws.
        """
        from magbot6d.sim.scene import magbot_joint_positions

        q = self.data.qpos
        movers = np.asarray(movers, dtype=float).reshape(self.cell.movers, 6)
        platforms = np.asarray(platforms, dtype=float).reshape(self.cell.magbot_count, 6)
        for k, adr in enumerate(self._mover_qpos):
            x, y, z, alpha, beta, gamma = movers[k]
            q[adr : adr + 3] = (x, y, z + self._half_height)
            q[adr + 3 : adr + 7] = euler_to_quat(alpha, beta, gamma)
        shapes = self.index.options.shapes
        for m, (a, b) in enumerate(self.cell.magbots):
            joints = magbot_joint_positions(self.cell.plant, platforms[m], (movers[a, 5], movers[b, 5]), shapes)
            for name, adr in self.index.magbots[m].qpos.items():
                value = joints[name]
                if isinstance(value, list):
                    q[adr : adr + len(value)] = value
                else:
                    q[adr] = float(value)  # type: ignore[arg-type]
        mujoco.mj_kinematics(self.model, self.data)
        return np.array(self.data.xpos), np.array(self.data.xquat)


def _add_extras(spec: mujoco.MjSpec, cell: Cell, free: list[int]) -> None:
    """Free movers (as the simulation builds a mover) and the cell's stations."""
    from magbot6d.control.gains import mover_gains, mover_yaw_inertia
    from magbot6d.sim.docking import add_station
    from magbot6d.sim.mover import mover_spec
    from magbot6d.sim.options import SceneOptions

    plant = cell.plant
    options = SceneOptions()
    gains = mover_gains(plant, options.param_set, plant.mover.mass, mover_yaw_inertia(plant.mover))
    for k in free:
        frame = spec.worldbody.add_frame()
        spec.attach(mover_spec(plant, gains, options, (0.12, 0.12, 0.15, 1.0)), prefix=f"mover{k}/", frame=frame)
    for i, station in enumerate(cell.stations):
        add_station(spec, plant, station, name=f"station{i}")


def _tuple3(values: NDArray[np.float64]) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def _tuple4(values: NDArray[np.float64]) -> tuple[float, float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]), float(values[3]))


def parked_movers(cell: Cell) -> FloatArray:
    """(K, 6) a start pose for every mover: free movers in a row along the tiles' front edge, m and rad."""
    plant = cell.plant
    tiles = plant.tiles
    poses = np.zeros((cell.movers, 6))
    step = max(plant.mover.size_x, plant.mover.size_y) + plant.mover_clearance + 0.01
    per_row = max(1, math.floor(tiles.width / step))
    for k in range(cell.movers):
        poses[k, 0] = 0.5 * step + (k % per_row) * step
        poses[k, 1] = 0.5 * step + (k // per_row) * step
        poses[k, 2] = plant.platform.flight_height
    return poses
