"""Free movers of a cell's simulation: movers without a MagBot, optionally carrying a product (a loose box).

A whole cell has movers that carry products alongside the pairs that carry MagBots. Each free mover is built
exactly like a MagBot's mover (:func:`magbot6d.sim.mover.mover_spec`: its setpoint mocap body, six PID actuators,
the derivative-filter nodes), attached with prefix ``free{j}/``; its controller is designed for the bare mover
(the product is a disturbance its integrators take up, as a MagBot's payload is for the MagBot's movers). The
driver knows its mover: the z feed-forward input carries the mover's own weight, nothing more (no gravity
compensation of the product).

A product is a free rigid box resting on its mover's top, held there by friction only (MuJoCo's contacts):
it can slide or tip when the mover accelerates too hard, as a real product would. Products collide with the
tiles, every mover and each other; the MagBots' parts collide with the tiles only (as today).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco

from magbot6d.control.gains import MoverGains, mover_gains, mover_yaw_inertia
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.sim.mover import MoverIndex, index_mover, mover_spec
from magbot6d.sim.options import SceneOptions
from magbot6d.sim.primitives import BOX

__all__ = ["FreeMover", "FreeMoverIndex", "Product", "add_free_movers", "index_free_movers"]

PRODUCT_BITS = (1, 1)
"""Contact bits of a product: it touches the tiles, every mover and other products (not the MagBots' parts)."""


@dataclass(frozen=True, slots=True)
class Product:
    """A loose box carried on a free mover's top (centred on it)."""

    mass: float = 0.3
    """Mass, kg."""
    size: tuple[float, float, float] = (0.08, 0.08, 0.06)
    """Edge lengths, m."""
    friction: float = 1.0
    """Sliding friction coefficient against the mover (MuJoCo's default; the contact takes the larger one)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.mass, int | float) and math.isfinite(self.mass) and self.mass > 0.0):
            raise ConfigError(f"Product.mass must be a positive number of kg, got {self.mass!r}")
        if len(self.size) != 3 or not all(math.isfinite(v) and v > 0.0 for v in self.size):
            raise ConfigError(f"Product.size is three positive lengths in m, got {self.size!r}")
        if not (math.isfinite(self.friction) and self.friction > 0.0):
            raise ConfigError(f"Product.friction must be > 0, got {self.friction!r}")


@dataclass(frozen=True, slots=True)
class FreeMover:
    """A mover without a MagBot: its start pose (x, y, gamma; m, rad) and the product it carries, if any."""

    pose: tuple[float, float, float]
    product: Product | None = None

    def __post_init__(self) -> None:
        if len(self.pose) != 3 or not all(math.isfinite(float(v)) for v in self.pose):
            raise ConfigError(f"FreeMover.pose is (x, y, gamma) in m and rad, got {self.pose!r}")
        object.__setattr__(self, "pose", tuple(float(v) for v in self.pose))


@dataclass
class FreeMoverIndex:
    """Addresses of one free mover and its product in the compiled model."""

    mover: MoverIndex
    gains: MoverGains
    product_body: int = -1
    """Body id of the product, -1 without one."""
    product_qpos: int = -1
    """qpos address of the product's free joint (7 values), -1 without one."""
    product_dof: int = -1
    product_mass: float = 0.0
    product_height: float = 0.0


def add_free_movers(
    spec: mujoco.MjSpec, plant: Plant, options: SceneOptions, movers: Sequence[FreeMover]
) -> list[MoverGains]:
    """Attach ``movers`` (``free{j}/``) and their products (``free{j}/product``) to ``spec``; their gains."""
    gains_all: list[MoverGains] = []
    for j, free in enumerate(movers):
        if not isinstance(free, FreeMover):
            raise ConfigError(f"free movers must be magbot6d.sim.free_movers.FreeMover, got {type(free).__name__}")
        gains = mover_gains(plant, options.param_set, plant.mover.mass, mover_yaw_inertia(plant.mover))
        gains_all.append(gains)
        frame = spec.worldbody.add_frame()
        spec.attach(mover_spec(plant, gains, options, (0.35, 0.35, 0.40, 1.0)), prefix=f"free{j}/", frame=frame)
        if free.product is not None:
            load = free.product
            body = spec.worldbody.add_body(name=f"free{j}/product")
            body.add_freejoint(name=f"free{j}/product")
            geom = body.add_geom(
                name=f"free{j}/product",
                type=BOX,
                size=[0.5 * v for v in load.size],
                mass=load.mass,
                rgba=[0.85, 0.65, 0.25, 1.0],
                friction=[load.friction, 0.005, 0.0001],
            )
            geom.contype, geom.conaffinity = PRODUCT_BITS
    return gains_all


def index_free_movers(
    model: mujoco.MjModel, movers: Sequence[FreeMover], gains: Sequence[MoverGains]
) -> list[FreeMoverIndex]:
    """Resolve the free movers attached by :func:`add_free_movers` in a compiled model."""
    out: list[FreeMoverIndex] = []
    for j, free in enumerate(movers):
        index = FreeMoverIndex(index_mover(model, f"free{j}/"), gains[j])
        if free.product is not None:
            body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"free{j}/product")
            joint = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"free{j}/product")
            if body < 0 or joint < 0:
                raise AssertionError(f"scene element free{j}/product missing")  # internal invariant
            index.product_body = int(body)
            index.product_qpos = int(model.jnt_qposadr[joint])
            index.product_dof = int(model.jnt_dofadr[joint])
            index.product_mass = float(free.product.mass)
            index.product_height = float(free.product.size[2])
        out.append(index)
    return out
