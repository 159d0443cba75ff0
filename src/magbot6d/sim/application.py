"""The application example's world: a supply rack with a product, a container, and a fork tool on the platform.

Paper (section "Application Example"): the MagBot collects a product from a supply rack and delivers it into a
container, with no other feeding technology. Its figure is the only description, so the layout and every
dimension here are ours (:class:`ApplicationLayout`, docs/docking.md):

* **Fork tool** on the platform (two tines along the platform's +y, sitting on the plate, reaching 240 mm
  beyond the platform centre): the tines slide under the product between the rack's ledges and lift it by
  contact and friction. The rack and the container stand beyond the far (+y) edge of the tile area, reached
  over the edge by the tines (the MagBot's own footprint stays on the tiles).
* **Rack**: two ledges (along y) carrying the product by its sides, a back wall, a stand.
* **Product**: a free box (140 x 100 x 30 mm, 0.2 kg) resting on the ledges.
* **Container**: floor strips and four walls; the near wall and the floor have slots where the tines pass, so
  the tines can lower the product onto the floor and withdraw (a comb transfer): the product stays inside.

Contact bits: bit 8 marks application objects (tines, product, rack, container); the product also touches tiles
and floor (1) and the MagBot's parts (2), so a dropped product falls and lands; rack and container are touched
by movers (1) and MagBot parts (2) too, so a collision would show.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.errors import ConfigError

FloatArray = NDArray[np.float64]

_BOX = mujoco.mjtGeom.mjGEOM_BOX
TINE_BITS = (8, 0)
PRODUCT_BITS = (8, 11)
FIXTURE_BITS = (0, 11)


@dataclass(frozen=True, slots=True)
class ApplicationLayout:
    """Where the rack, product and container stand, and their sizes (m, kg; assumed, see module docstring)."""

    rack_x: float = 0.34
    """x of the rack's centre line (product centre)."""
    container_x: float = 0.62
    """x of the container's centre line."""
    product_y: float = 0.80
    """y of the product's centre on the rack, and of its target in the container (beyond the 720 mm tile edge)."""
    product_size: tuple[float, float, float] = (0.14, 0.10, 0.03)
    product_mass: float = 0.2
    product_friction: float = 0.6
    """Product on the tines (rubber pads on the tines, assumed)."""
    fixture_friction: float = 0.3
    """Product on rack ledges and container floor."""
    rack_top: float = 0.23
    """Height of the rack ledges' top face (the product's bottom), m above the tiles."""
    ledge_x: tuple[float, float] = (0.055, 0.085)
    """|x| range of each rack ledge from the rack centre line."""
    ledge_thickness: float = 0.008
    ledge_y: tuple[float, float] = (0.74, 0.875)
    """y range of the rack ledges (their front edge 20 mm beyond the tile edge)."""
    floor_top: float = 0.235
    """Height of the container floor's top face."""
    wall_top: float = 0.265
    """Height of the container walls' top edge."""
    container_x_half: float = 0.095
    """Half width of the container's interior along x."""
    container_y: tuple[float, float] = (0.745, 0.88)
    """y range of the container's interior."""
    wall_thickness: float = 0.008
    slot_x: tuple[float, float] = (0.0275, 0.0525)
    """|x| range of each slot (tine path) in the near wall and floor, from the container centre line."""
    tine_x: tuple[float, float] = (0.0325, 0.0475)
    """|x| range of each tine from the platform centre."""
    tine_thickness: float = 0.008
    tine_y: tuple[float, float] = (-0.06, 0.24)
    """y range of the tines in the platform frame (from over the plate to 240 mm in front of its centre)."""
    tine_mass: float = 0.03
    """Per tine (carbon or aluminium strip, assumed); part of what the movers carry."""

    def __post_init__(self) -> None:
        if not (
            self.tine_x[1] < self.ledge_x[0] and self.slot_x[0] < self.tine_x[0] and self.tine_x[1] < self.slot_x[1]
        ):
            raise ConfigError("the tines must pass between the rack ledges and through the container slots")
        if not self.floor_top < self.wall_top:
            raise ConfigError("the container walls must stand above its floor")
        if self.product_size[0] / 2 <= self.ledge_x[0] or self.product_size[0] / 2 >= self.container_x_half:
            raise ConfigError("the product must rest on the ledges and fit the container")

    @property
    def product_home(self) -> FloatArray:
        """World position of the product's centre on the rack."""
        return np.array([self.rack_x, self.product_y, self.rack_top + 0.5 * self.product_size[2]])

    def inside_container(self, position: FloatArray) -> bool:
        """Whether a product centre lies within the container's interior (between the walls, below their top)."""
        hx, hy, hz = (0.5 * s for s in self.product_size)
        x, y, z = (float(v) for v in position[:3])
        return (
            abs(x - self.container_x) <= self.container_x_half
            and self.container_y[0] <= y <= self.container_y[1]
            and self.floor_top - 0.01 <= z - hz <= self.wall_top
            and hx > 0.0
            and hy > 0.0
        )


LAYOUT = ApplicationLayout()


def _box(
    body: mujoco.MjsBody,
    name: str,
    lo: tuple[float, float, float],
    hi: tuple[float, float, float],
    bits: tuple[int, int],
    rgba: tuple[float, float, float, float],
    friction: float,
    mass: float | None = None,
) -> mujoco.MjsGeom:
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    kwargs: dict[str, Any] = {
        "name": name,
        "type": _BOX,
        "size": list(0.5 * (hi_a - lo_a)),
        "pos": list(0.5 * (hi_a + lo_a)),
        "rgba": list(rgba),
        "friction": [friction, 0.005, 0.0001],
        "solref": [0.004, 1.0],
        "condim": 3,
    }
    if mass is not None:
        kwargs["mass"] = mass
    geom = body.add_geom(**kwargs)
    geom.contype, geom.conaffinity = bits
    return geom


def add_application(spec: mujoco.MjSpec, layout: ApplicationLayout = LAYOUT, magbot: int = 0) -> None:
    """Add the fork tool to MagBot ``magbot``'s platform and the rack, product and container to the world."""
    L = layout
    platform = spec.body(f"magbot{magbot}/platform")
    if platform is None:
        raise ConfigError(f"the scene has no MagBot {magbot}")
    tool = (0.15, 0.15, 0.17, 1.0)
    for k, sign in enumerate((-1.0, 1.0)):
        x0, x1 = sorted((sign * L.tine_x[0], sign * L.tine_x[1]))
        _box(
            platform,
            f"magbot{magbot}/tine{k}",
            (x0, L.tine_y[0], 0.0),
            (x1, L.tine_y[1], L.tine_thickness),
            TINE_BITS,
            tool,
            L.product_friction,
            mass=L.tine_mass,
        )
    world = spec.worldbody
    wood = (0.62, 0.48, 0.30, 1.0)
    blue = (0.35, 0.58, 0.48, 0.85)
    rack = world.add_body(name="rack", pos=[L.rack_x, 0.0, 0.0])
    for k, sign in enumerate((-1.0, 1.0)):
        x0, x1 = sorted((sign * L.ledge_x[0], sign * L.ledge_x[1]))
        _box(
            rack,
            f"rack/ledge{k}",
            (x0, L.ledge_y[0], L.rack_top - L.ledge_thickness),
            (x1, L.ledge_y[1], L.rack_top),
            FIXTURE_BITS,
            wood,
            L.fixture_friction,
        )
    _box(
        rack,
        "rack/back",
        (-L.ledge_x[1], L.ledge_y[1], L.rack_top - 0.03),
        (L.ledge_x[1], L.ledge_y[1] + 0.01, L.rack_top + 0.03),
        FIXTURE_BITS,
        wood,
        L.fixture_friction,
    )
    stand = rack.add_geom(
        name="rack/stand",
        type=_BOX,
        size=[0.01, 0.005, 0.5 * (L.rack_top - 0.03)],
        pos=[0.0, L.ledge_y[1] + 0.005, 0.5 * (L.rack_top - 0.03)],
        rgba=list(wood),
    )
    stand.contype, stand.conaffinity = 0, 0
    product = world.add_body(name="product", pos=list(L.product_home))
    product.add_freejoint(name="product")
    hx, hy, hz = (0.5 * s for s in L.product_size)
    _box(
        product,
        "product/box",
        (-hx, -hy, -hz),
        (hx, hy, hz),
        PRODUCT_BITS,
        (0.90, 0.55, 0.10, 1.0),
        L.product_friction,
        mass=L.product_mass,
    )
    box = world.add_body(name="container", pos=[L.container_x, 0.0, 0.0])
    y0, y1 = L.container_y
    w, h = L.wall_thickness, L.container_x_half
    s0, s1 = L.slot_x
    bottom = L.floor_top - 0.01
    # Floor strips: centre and both sides, leaving the tine slots open.
    for name, a, b in (("floor_c", -s0, s0), ("floor_l", -h, -s1), ("floor_r", s1, h)):
        _box(box, f"container/{name}", (a, y0, bottom), (b, y1, L.floor_top), FIXTURE_BITS, blue, L.fixture_friction)
    # Near wall (facing the tiles) in three pieces around the slots; far and side walls whole.
    for name, a, b in (("near_c", -s0, s0), ("near_l", -h - w, -s1), ("near_r", s1, h + w)):
        _box(box, f"container/{name}", (a, y0 - w, bottom), (b, y0, L.wall_top), FIXTURE_BITS, blue, L.fixture_friction)
    _box(
        box, "container/far", (-h - w, y1, bottom), (h + w, y1 + w, L.wall_top), FIXTURE_BITS, blue, L.fixture_friction
    )
    for name, a, b in (("side_l", -h - w, -h), ("side_r", h, h + w)):
        _box(box, f"container/{name}", (a, y0, bottom), (b, y1, L.wall_top), FIXTURE_BITS, blue, L.fixture_friction)
    leg = box.add_geom(
        name="container/stand",
        type=_BOX,
        size=[0.01, 0.005, 0.5 * bottom],
        pos=[0.0, y1 + 0.005, 0.5 * bottom],
        rgba=list(blue),
    )
    leg.contype, leg.conaffinity = 0, 0


def application_scene_edit(layout: ApplicationLayout = LAYOUT) -> Any:
    """A ``scene_edit`` for :class:`~magbot6d.sim.Simulation` that adds the application's world."""

    def edit(spec: mujoco.MjSpec) -> None:
        add_application(spec, layout)

    return edit


@dataclass
class ProductHandle:
    """Addresses of the product's free joint in a compiled model."""

    qpos: int
    dof: int
    body: int

    @classmethod
    def of(cls, model: mujoco.MjModel) -> ProductHandle:
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "product")
        if j < 0:
            raise ConfigError("the scene has no product (build it with application_scene_edit)")
        return cls(int(model.jnt_qposadr[j]), int(model.jnt_dofadr[j]), int(model.jnt_bodyid[j]))

    def position(self, data: mujoco.MjData) -> FloatArray:
        return np.array(data.qpos[self.qpos : self.qpos + 3])

    def yaw(self, data: mujoco.MjData) -> float:
        w, x, y, z = (float(v) for v in data.qpos[self.qpos + 3 : self.qpos + 7])
        return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))

    def speed(self, data: mujoco.MjData) -> float:
        return float(np.linalg.norm(data.qvel[self.dof : self.dof + 3]))

    def place(self, data: mujoco.MjData, position: FloatArray, yaw: float) -> None:
        data.qpos[self.qpos : self.qpos + 3] = position
        data.qpos[self.qpos + 3 : self.qpos + 7] = (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))
        data.qvel[self.dof : self.dof + 6] = 0.0
