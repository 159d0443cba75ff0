"""The MagBot's rigid bodies, joints and primitive parts, MuJoCo-free: what the simulation's scene is built from
and what the feed-forward's load model computes with (one description, so the two cannot drift apart).

Tree (all frames in the MagBot frame of the reference configuration, the tiles at z = 0): ``base1`` (free) ->
``rail1`` (vertical hinge ``theta1``: the mover bearing) and two parallel links ``link1a``/``link1b`` (hinges
about y, offset along x by ``parallelogram_offset``) -> ``top`` (child of ``link1a``; ``link1b`` closes with a
connect) -> ``link2a``/``link2b`` -> ``base2`` (child of ``link2a``; ``link2b`` closes with a connect) -> ``rail2``
(``theta2``). ``top`` -> ``gimbal`` (hinge about y: beta) -> ``platform`` (hinge about x: alpha): world
R = Rz(gamma) Ry(beta) Rx(alpha). ``top`` also carries the two toothed racks (vertical slides), coupled
theta1 -> rack1 -> alpha and theta2 -> rack2 -> beta with the gear ratios. Payloads are fixed children of
``platform``. Joint values follow MuJoCo's conventions (a hinge turns its body about the joint's axis through the
joint's position, both in the body frame; a slide moves it along the axis); :func:`magbot_joint_positions` gives
them for a platform pose.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from magbot6d.geometry import Plant
from magbot6d.mechanism.parts import SHAPES, PartShapes, Payload, part_masses

FloatArray = NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class Reference:
    """The MagBot's reference configuration (all its joints at 0) in the MagBot frame, m and rad."""

    z0: float
    d0: float
    phi0: float


def link_angle(plant: Plant, z: float) -> float:
    """Angle of the links above the horizontal at platform height ``z``, rad."""
    g = plant.platform
    rise = g.link_rise(z)
    run = math.sqrt(g.link_length**2 - rise**2)
    return math.atan2(rise, run)


def reference_configuration(plant: Plant) -> Reference:
    g = plant.platform
    z0 = 0.5 * (g.z_min + g.z_max)
    return Reference(z0=z0, d0=g.mover_distance(z0), phi0=link_angle(plant, z0))


def link_joint_range(plant: Plant, ref: Reference) -> list[float]:
    """Link hinge range: the workspace's z range plus 2 deg margin each way (rad, relative to the reference)."""
    g = plant.platform
    margin = math.radians(2.0)
    # Link hinge angle q = phi0 - phi(z): largest at z_min (flat links), smallest at z_max (steep links).
    low = ref.phi0 - link_angle(plant, g.z_max) - margin
    high = ref.phi0 - link_angle(plant, g.z_min) + margin
    return [low, high]


@dataclass(frozen=True, slots=True)
class Geom:
    """A primitive part of a body with its mass (MuJoCo's ``size`` convention: half lengths, radius)."""

    kind: str
    """``box``, ``capsule`` (along ``fromto``) or ``sphere``."""
    size: tuple[float, float, float]
    mass: float
    pos: tuple[float, float, float] | None = None
    """Centre in the body frame (None: the origin; a capsule is placed by ``fromto``)."""
    fromto: tuple[float, float, float, float, float, float] | None = None
    name: str | None = None
    payload: bool = False
    """A payload's box (drawn in its own colour)."""


@dataclass(frozen=True, slots=True)
class Joint:
    """A body's joint: ``free``, ``hinge`` (about ``axis`` through ``pos``) or ``slide`` (along ``axis``)."""

    name: str
    kind: str
    axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    pos: tuple[float, float, float] | None = None
    range: tuple[float, float] | None = None


@dataclass(frozen=True, slots=True)
class Site:
    name: str
    pos: tuple[float, float, float] | None = None


@dataclass(frozen=True, slots=True)
class Body:
    """One rigid body: its frame relative to its parent's (in the reference configuration), joint, parts, sites."""

    name: str
    parent: str | None
    """None: the world."""
    pos: tuple[float, float, float] | None = None
    rot: FloatArray | None = None
    """(3, 3) rotation relative to the parent (None: aligned)."""
    joint: Joint | None = None
    geoms: tuple[Geom, ...] = ()
    sites: tuple[Site, ...] = field(default=())


def _rot_y(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _relative(
    parent: tuple[FloatArray, FloatArray], child: tuple[FloatArray, FloatArray]
) -> tuple[tuple[float, float, float], FloatArray]:
    """Position and rotation of ``child`` in ``parent``'s frame, both given as (position, rotation) in one frame."""
    p_pos, p_rot = parent
    c_pos, c_rot = child
    pos = p_rot.T @ (c_pos - p_pos)
    rot: FloatArray = p_rot.T @ c_rot
    return (float(pos[0]), float(pos[1]), float(pos[2])), rot


def _vec(*values: float) -> tuple[float, float, float]:
    return (float(values[0]), float(values[1]), float(values[2]))


def magbot_bodies(plant: Plant, shapes: PartShapes = SHAPES, payloads: Sequence[Payload] = ()) -> tuple[Body, ...]:
    """The bodies of one MagBot carrying ``payloads``, parents before children (the scene's build order)."""
    g = plant.platform
    h = plant.mover.height
    fh = g.flight_height
    masses = part_masses(g.mass)
    ref = reference_configuration(plant)
    k, xb, xt, zb, zt, p = (
        g.link_length,
        g.base_offset_x,
        g.top_offset_x,
        g.base_height,
        g.top_height,
        g.parallelogram_offset,
    )
    ya, yb = shapes.link_spacing_y, -shapes.link_spacing_y
    eye = np.eye(3)
    pose_base1 = (np.array([-0.5 * ref.d0, 0.0, fh + h]), eye)
    pose_base2 = (np.array([0.5 * ref.d0, 0.0, fh + h]), eye)
    rot_up = _rot_y(-ref.phi0)  # link x axis rising from side 1 towards the centre
    rot_down = _rot_y(ref.phi0)  # link x axis falling from the centre towards side 2
    pose_l1a = (np.array([-0.5 * ref.d0 + xb, ya, fh + zb]), rot_up)
    pose_l1b = (np.array([-0.5 * ref.d0 + xb - p, yb, fh + zb]), rot_up)
    pose_top = (np.array([0.0, 0.0, ref.z0]), eye)
    pose_l2a = (np.array([xt, ya, ref.z0 - zt]), rot_down)
    pose_l2b = (np.array([xt + p, yb, ref.z0 - zt]), rot_down)
    base_height = zb - h  # hinge height above the mover's top face
    link_range = link_joint_range(plant, ref)
    tilt_range = max(g.alpha_max, g.beta_max) + math.radians(2.0)

    def housing(name: str) -> Geom:
        size = _vec(0.5 * shapes.base_size[0], 0.5 * shapes.base_size[1], 0.5 * base_height)
        return Geom("box", size, masses["base"], pos=(0.0, 0.0, 0.5 * base_height), name=f"{name}_housing")

    def rail(side: int, parent: str) -> Body:
        geom = Geom(
            "box", _vec(*(0.5 * s for s in shapes.rail_size)), masses["rail"], pos=(0, 0, 0.5 * shapes.rail_size[2])
        )
        return Body(
            f"rail{side}", parent, joint=Joint(f"theta{side}", "hinge"), geoms=(geom,), sites=(Site(f"rail{side}"),)
        )

    def link(
        name: str,
        parent: str,
        pose: tuple[FloatArray, FloatArray],
        parent_pose: tuple[FloatArray, FloatArray],
        side: int,
    ) -> Body:
        # Side 1 hinges turn by phi0 - phi(z), side 2 hinges by phi(z) - phi0.
        low, high = link_range if side == 1 else (-link_range[1], -link_range[0])
        capsule = Geom("capsule", (shapes.link_radius, 0.0, 0.0), masses["link"], fromto=(0.0, 0.0, 0.0, k, 0.0, 0.0))
        joint = Joint(name, "hinge", axis=(0.0, 1.0, 0.0), range=(low, high))
        pos, rot = _relative(parent_pose, pose)
        end = (Site(f"{name}_end", (k, 0.0, 0.0)),)
        return Body(name, parent, pos=pos, rot=rot, joint=joint, geoms=(capsule,), sites=end)

    tilt = (-tilt_range, tilt_range)
    rack_travel = shapes.rack_lever * tilt_range
    bar_half = xt + p + shapes.link_radius
    top_pos, top_rot = _relative(pose_l1a, pose_top)
    base2_pos, base2_rot = _relative(pose_l2a, pose_base2)
    bodies: list[Body] = [
        Body(
            "base1",
            None,
            pos=_vec(*pose_base1[0]),
            joint=Joint("base1", "free"),
            geoms=(housing("base1"),),
            sites=(Site("base1_origin"),),
        ),
        rail(1, "base1"),
        link("link1a", "base1", pose_l1a, pose_base1, 1),
        link("link1b", "base1", pose_l1b, pose_base1, 1),
        Body(
            "top",
            "link1a",
            joint=Joint("top", "hinge", axis=(0.0, 1.0, 0.0), pos=(-xt, ya, -zt)),
            geoms=(
                Geom(
                    "box",
                    _vec(bar_half, 0.5 * shapes.top_width, 0.5 * shapes.top_thickness),
                    masses["top"],
                    pos=(0.0, 0.0, -zt),
                ),
            ),
            sites=(Site("top_b1", (-xt - p, yb, -zt)),),
            pos=top_pos,
            rot=top_rot,
        ),
        link("link2a", "top", pose_l2a, pose_top, 2),
        link("link2b", "top", pose_l2b, pose_top, 2),
        Body(
            "base2",
            "link2a",
            joint=Joint("base2", "hinge", axis=(0.0, 1.0, 0.0), pos=(-xb, ya, base_height)),
            geoms=(housing("base2"),),
            sites=(Site("base2_origin"), Site("base2_b2", (-xb + p, yb, base_height))),
            pos=base2_pos,
            rot=base2_rot,
        ),
        rail(2, "base2"),
        Body(
            "gimbal",
            "top",
            joint=Joint("beta", "hinge", axis=(0.0, 1.0, 0.0), range=tilt),
            geoms=(Geom("sphere", (shapes.gimbal_radius, 0.0, 0.0), masses["gimbal"], pos=(0.0, 0.0, -0.02)),),
        ),
        Body(
            "platform",
            "gimbal",
            joint=Joint("alpha", "hinge", axis=(1.0, 0.0, 0.0), range=tilt),
            geoms=(
                Geom(
                    "box",
                    _vec(*(0.5 * s for s in shapes.platform_size)),
                    masses["platform"],
                    pos=(0.0, 0.0, -0.5 * shapes.platform_size[2]),
                    name="plate",
                ),
            ),
            sites=(Site("platform"),),
        ),
    ]
    for name, pos in (
        ("rack1", (0.0, shapes.rack_lever, -shapes.rack_depth)),
        ("rack2", (-shapes.rack_lever, 0.0, -shapes.rack_depth)),
    ):
        joint = Joint(name, "slide", axis=(0.0, 0.0, 1.0), range=(-rack_travel, rack_travel))
        geom = Geom("box", _vec(*(0.5 * s for s in shapes.rack_size)), masses["rack"])
        bodies.append(Body(name, "top", pos=_vec(*pos), joint=joint, geoms=(geom,)))
    for i, load in enumerate(payloads):
        box = Geom("box", _vec(*(0.5 * s for s in load.size)), load.mass, payload=True)
        pos = _vec(load.position[0], load.position[1], 0.5 * load.size[2])
        bodies.append(Body(f"payload{i}", "platform", pos=pos, geoms=(box,)))
    return tuple(bodies)


JOINT_NAMES = (
    "base1",
    "theta1",
    "link1a",
    "link1b",
    "top",
    "link2a",
    "link2b",
    "base2",
    "theta2",
    "beta",
    "alpha",
    "rack1",
    "rack2",
)
"""The MagBot's joints (``base1`` is its free joint)."""


def magbot_joint_positions(
    plant: Plant, pose: Sequence[float], mover_yaws: Sequence[float], shapes: PartShapes = SHAPES
) -> dict[str, object]:
    """Joint values of a MagBot in the configuration of ``pose`` with movers at yaws ``mover_yaws``.

    Returns qpos values by local joint name (``base1`` as 7 numbers: position and quaternion).
    """
    g = plant.platform
    x, y, z, _alpha, _beta, gamma = (float(v) for v in pose)
    ref = reference_configuration(plant)
    phi = link_angle(plant, z)
    d = g.mover_distance(z)
    c, s = math.cos(gamma), math.sin(gamma)
    theta1 = float(mover_yaws[0]) - gamma
    theta2 = float(mover_yaws[1]) - gamma
    lever = shapes.rack_lever
    return {
        "base1": [
            x - 0.5 * d * c,
            y - 0.5 * d * s,
            g.flight_height + plant.mover.height,
            math.cos(0.5 * gamma),
            0.0,
            0.0,
            math.sin(0.5 * gamma),
        ],
        "theta1": theta1,
        "theta2": theta2,
        "link1a": ref.phi0 - phi,
        "link1b": ref.phi0 - phi,
        "top": phi - ref.phi0,
        "link2a": phi - ref.phi0,
        "link2b": phi - ref.phi0,
        "base2": ref.phi0 - phi,
        "rack1": -g.gear_ratio_alpha * lever * theta1,
        "rack2": -g.gear_ratio_beta * lever * theta2,
        "alpha": -g.gear_ratio_alpha * theta1,
        "beta": -g.gear_ratio_beta * theta2,
    }


@dataclass(frozen=True, slots=True)
class Configuration:
    """Joint values of N MagBot configurations (arrays of N), the free base by its position and yaw."""

    base_position: FloatArray
    """(N, 3) ``base1``'s origin, m."""
    base_yaw: FloatArray
    """(N,) ``base1``'s yaw (its frame is level), rad."""
    joints: dict[str, FloatArray]
    """Every other joint's value by name, (N,) each."""


def joint_positions_batch(
    plant: Plant, pose: FloatArray, mover_yaws: FloatArray, shapes: PartShapes = SHAPES
) -> Configuration:
    """:func:`magbot_joint_positions` for (N, 6) platform poses and (N, 2) mover yaws at once (same formulas)."""
    g = plant.platform
    pose = np.asarray(pose, dtype=float)
    x, y, z, gamma = pose[:, 0], pose[:, 1], pose[:, 2], pose[:, 5]
    ref = reference_configuration(plant)
    rise = z - g.flight_height - g.base_height - g.top_height
    run = np.sqrt(g.link_length**2 - rise**2)
    phi = np.arctan2(rise, run)
    d = 2.0 * (g.base_offset_x + g.top_offset_x + run)
    theta1 = mover_yaws[:, 0] - gamma
    theta2 = mover_yaws[:, 1] - gamma
    lever = shapes.rack_lever
    base = np.stack(
        [
            x - 0.5 * d * np.cos(gamma),
            y - 0.5 * d * np.sin(gamma),
            np.full_like(x, g.flight_height + plant.mover.height),
        ],
        axis=1,
    )
    side1 = ref.phi0 - phi
    return Configuration(
        base_position=base,
        base_yaw=gamma,
        joints={
            "theta1": theta1,
            "theta2": theta2,
            "link1a": side1,
            "link1b": side1,
            "top": -side1,
            "link2a": -side1,
            "link2b": -side1,
            "base2": side1,
            "rack1": -g.gear_ratio_alpha * lever * theta1,
            "rack2": -g.gear_ratio_beta * lever * theta2,
            "alpha": -g.gear_ratio_alpha * theta1,
            "beta": -g.gear_ratio_beta * theta2,
        },
    )
