"""The 6D-Platform MagBot as an MjSpec: trapezoid with parallelograms, gimbal, racks, transmission."""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from magbot6d.geometry import Plant
from magbot6d.sim.options import Payload, SceneOptions
from magbot6d.sim.parts import SHAPES, PartShapes, part_masses
from magbot6d.sim.primitives import (
    BOX,
    CAPSULE,
    HINGE,
    PART_BITS,
    SITE,
    SLIDE,
    SPHERE,
    relative_pose,
    rot_y,
    set_contact,
)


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


def magbot_spec(
    plant: Plant, options: SceneOptions, payloads: Sequence[Payload], rgba: Sequence[float]
) -> mujoco.MjSpec:
    """One MagBot as its own kinematic tree, built in its reference configuration.

    Tree: ``base1`` (free) -> ``rail1`` (vertical hinge ``theta1``: the mover bearing) and two parallel links
    ``link1a``/``link1b`` (hinges about y, offset along x by ``parallelogram_offset``) -> ``top`` (child of
    ``link1a``; ``link1b`` closes with a connect equality) -> ``link2a``/``link2b`` -> ``base2`` (child of
    ``link2a``; ``link2b`` closes with a connect) -> ``rail2`` (``theta2``). ``top`` -> ``gimbal`` (hinge about y:
    beta) -> ``platform`` (hinge about x: alpha): world R = Rz(gamma) Ry(beta) Rx(alpha). ``top`` also carries
    the two toothed racks (vertical slides), coupled by joint equalities theta1 -> rack1 -> alpha and
    theta2 -> rack2 -> beta with the gear ratios. Payloads are fixed children of ``platform``.
    """
    g = plant.platform
    h = plant.mover.height
    fh = g.flight_height
    shapes = options.shapes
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
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # every angle in this package is in radians
    part = {"rgba": list(rgba)}

    def add_geom(body: mujoco.MjsBody, **kwargs: object) -> None:
        geom = body.add_geom(**{**part, **kwargs})
        set_contact(geom, PART_BITS)

    # Poses in the MagBot frame (platform frame at the reference height, tiles at z = 0).
    pose_base1 = (np.array([-0.5 * ref.d0, 0.0, fh + h]), eye)
    pose_base2 = (np.array([0.5 * ref.d0, 0.0, fh + h]), eye)
    rot_up = rot_y(-ref.phi0)  # link x axis rising from side 1 towards the centre
    rot_down = rot_y(ref.phi0)  # link x axis falling from the centre towards side 2
    pose_l1a = (np.array([-0.5 * ref.d0 + xb, ya, fh + zb]), rot_up)
    pose_l1b = (np.array([-0.5 * ref.d0 + xb - p, yb, fh + zb]), rot_up)
    pose_top = (np.array([0.0, 0.0, ref.z0]), eye)
    pose_l2a = (np.array([xt, ya, ref.z0 - zt]), rot_down)
    pose_l2b = (np.array([xt + p, yb, ref.z0 - zt]), rot_down)
    base_height = zb - h  # hinge height above the mover's top face
    link_range = link_joint_range(plant, ref)
    tilt_range = max(g.alpha_max, g.beta_max) + math.radians(2.0)

    def add_base(parent: mujoco.MjsBody, name: str, side: int, **kwargs: object) -> mujoco.MjsBody:
        base = parent.add_body(name=name, **kwargs)
        add_geom(
            base,
            name=f"{name}_housing",
            type=BOX,
            size=[0.5 * shapes.base_size[0], 0.5 * shapes.base_size[1], 0.5 * base_height],
            pos=[0.0, 0.0, 0.5 * base_height],
            mass=masses["base"],
        )
        base.add_site(name=f"{name}_origin")
        rail = base.add_body(name=f"rail{side_index(side)}")
        rail.add_joint(name=f"theta{side_index(side)}", type=HINGE, axis=[0.0, 0.0, 1.0])
        add_geom(
            rail,
            type=BOX,
            size=[0.5 * s for s in shapes.rail_size],
            pos=[0.0, 0.0, 0.5 * shapes.rail_size[2]],
            mass=masses["rail"],
        )
        rail.add_site(name=f"rail{side_index(side)}")
        return base

    def side_index(side: int) -> int:
        return 1 if side < 0 else 2

    def add_link(
        parent: mujoco.MjsBody,
        name: str,
        pose: tuple[np.ndarray, np.ndarray],
        parent_pose: tuple[np.ndarray, np.ndarray],
        side: int,
    ) -> mujoco.MjsBody:
        link = parent.add_body(name=name, **relative_pose(parent_pose, pose))
        # Side 1 hinges turn by phi0 - phi(z), side 2 hinges by phi(z) - phi0.
        joint_range = link_range if side == 1 else [-link_range[1], -link_range[0]]
        link.add_joint(
            name=name, type=HINGE, axis=[0.0, 1.0, 0.0], range=joint_range, limited=mujoco.mjtLimited.mjLIMITED_TRUE
        )
        add_geom(
            link,
            type=CAPSULE,
            fromto=[0.0, 0.0, 0.0, k, 0.0, 0.0],
            size=[shapes.link_radius, 0.0, 0.0],
            mass=masses["link"],
        )
        link.add_site(name=f"{name}_end", pos=[k, 0.0, 0.0])
        return link

    def add_tilt(body: mujoco.MjsBody, name: str, axis: list[float]) -> None:
        body.add_joint(
            name=name, type=HINGE, axis=axis, range=[-tilt_range, tilt_range], limited=mujoco.mjtLimited.mjLIMITED_TRUE
        )

    world = spec.worldbody
    base1 = add_base(world, "base1", -1, pos=list(pose_base1[0]))
    base1.add_freejoint(name="base1")
    link1a = add_link(base1, "link1a", pose_l1a, pose_base1, 1)
    link1b = add_link(base1, "link1b", pose_l1b, pose_base1, 1)
    del link1b
    top = link1a.add_body(name="top", **relative_pose(pose_l1a, pose_top))
    top.add_joint(name="top", type=HINGE, axis=[0.0, 1.0, 0.0], pos=[-xt, ya, -zt])
    bar_half = xt + p + shapes.link_radius
    add_geom(
        top,
        type=BOX,
        size=[bar_half, 0.5 * shapes.top_width, 0.5 * shapes.top_thickness],
        pos=[0.0, 0.0, -zt],
        mass=masses["top"],
    )
    top.add_site(name="top_b1", pos=[-xt - p, yb, -zt])
    link2a = add_link(top, "link2a", pose_l2a, pose_top, 2)
    link2b = add_link(top, "link2b", pose_l2b, pose_top, 2)
    del link2b
    base2 = add_base(link2a, "base2", 1, **relative_pose(pose_l2a, pose_base2))
    base2.add_joint(name="base2", type=HINGE, axis=[0.0, 1.0, 0.0], pos=[-xb, ya, base_height])
    base2.add_site(name="base2_b2", pos=[-xb + p, yb, base_height])
    gimbal = top.add_body(name="gimbal")
    add_tilt(gimbal, "beta", [0.0, 1.0, 0.0])
    add_geom(gimbal, type=SPHERE, size=[shapes.gimbal_radius, 0.0, 0.0], pos=[0.0, 0.0, -0.02], mass=masses["gimbal"])
    platform = gimbal.add_body(name="platform")
    add_tilt(platform, "alpha", [1.0, 0.0, 0.0])
    add_geom(
        platform,
        name="plate",
        type=BOX,
        size=[0.5 * s for s in shapes.platform_size],
        pos=[0.0, 0.0, -0.5 * shapes.platform_size[2]],
        mass=masses["platform"],
    )
    platform.add_site(name="platform", size=[0.004, 0.0, 0.0], group=4)
    rack_travel = shapes.rack_lever * tilt_range
    for name, pos in (
        ("rack1", [0.0, shapes.rack_lever, -shapes.rack_depth]),
        ("rack2", [-shapes.rack_lever, 0.0, -shapes.rack_depth]),
    ):
        rack = top.add_body(name=name, pos=pos)
        rack.add_joint(
            name=name,
            type=SLIDE,
            axis=[0.0, 0.0, 1.0],
            range=[-rack_travel, rack_travel],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
        add_geom(rack, type=BOX, size=[0.5 * s for s in shapes.rack_size], mass=masses["rack"])
    for i, load in enumerate(payloads):
        body = platform.add_body(name=f"payload{i}", pos=[load.position[0], load.position[1], 0.5 * load.size[2]])
        add_geom(body, type=BOX, size=[0.5 * s for s in load.size], mass=load.mass, rgba=[0.9, 0.6, 0.1, 1.0])

    solref = [options.equality_timeconst_steps * options.timestep, 1.0]
    solimp = list(options.equality_solimp)

    def equality(**kwargs: object) -> None:
        eq = spec.add_equality(**kwargs)
        eq.solref = solref
        eq.solimp = solimp

    equality(name="close1", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=SITE, name1="link1b_end", name2="top_b1")
    equality(name="close2", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=SITE, name1="link2b_end", name2="base2_b2")
    lever = shapes.rack_lever
    for rack, theta, tilt, ratio in (
        ("rack1", "theta1", "alpha", g.gear_ratio_alpha),
        ("rack2", "theta2", "beta", g.gear_ratio_beta),
    ):
        # tilt = -s * theta (kinematics: gamma_mover = gamma_platform - tilt / s), through the rack height.
        equality(
            name=f"{rack}_drive",
            type=mujoco.mjtEq.mjEQ_JOINT,
            name1=rack,
            name2=theta,
            data=[0.0, -ratio * lever] + [0.0] * 10,
        )
        equality(
            name=f"{tilt}_drive",
            type=mujoco.mjtEq.mjEQ_JOINT,
            name1=tilt,
            name2=rack,
            data=[0.0, 1.0 / lever] + [0.0] * 10,
        )
    return spec


def link_joint_range(plant: Plant, ref: Reference) -> list[float]:
    """Link hinge range: the workspace's z range plus 2 deg margin each way (rad, relative to the reference)."""
    g = plant.platform
    margin = math.radians(2.0)
    # Link hinge angle q = phi0 - phi(z): largest at z_min (flat links), smallest at z_max (steep links).
    low = ref.phi0 - link_angle(plant, g.z_max) - margin
    high = ref.phi0 - link_angle(plant, g.z_min) + margin
    return [low, high]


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
