"""The 6D-Platform MagBot as an MjSpec: trapezoid with parallelograms, gimbal, racks, transmission."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco

from magbot6d.geometry import Plant
from magbot6d.mechanism.bodies import (
    Reference,
    link_angle,
    link_joint_range,
    magbot_bodies,
    magbot_joint_positions,
    reference_configuration,
)
from magbot6d.sim.options import Payload, SceneOptions
from magbot6d.sim.primitives import BOX, CAPSULE, HINGE, PART_BITS, SITE, SLIDE, SPHERE, mat_to_quat, set_contact

__all__ = [
    "Reference",
    "link_angle",
    "link_joint_range",
    "magbot_joint_positions",
    "magbot_spec",
    "reference_configuration",
]

_GEOM_TYPES = {"box": BOX, "capsule": CAPSULE, "sphere": SPHERE}
_SITE_LOOKS: dict[str, dict[str, object]] = {"platform": {"size": [0.004, 0.0, 0.0], "group": 4}}
"""Drawing attributes of sites (the mechanism's description has none)."""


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
    shapes = options.shapes
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # every angle in this package is in radians
    part = {"rgba": list(rgba)}
    built: dict[str | None, mujoco.MjsBody] = {None: spec.worldbody}
    for body in magbot_bodies(plant, shapes, payloads):
        frame: dict[str, object] = {}
        if body.pos is not None:
            frame["pos"] = list(body.pos)
        if body.rot is not None:
            frame["quat"] = list(mat_to_quat(body.rot))
        mj_body = built[body.parent].add_body(name=body.name, **frame)
        built[body.name] = mj_body
        for geom in body.geoms:
            kwargs: dict[str, object] = {
                **part,
                "type": _GEOM_TYPES[geom.kind],
                "size": list(geom.size),
                "mass": geom.mass,
            }
            if geom.name is not None:
                kwargs["name"] = geom.name
            if geom.pos is not None:
                kwargs["pos"] = list(geom.pos)
            if geom.fromto is not None:
                kwargs["fromto"] = list(geom.fromto)
            if geom.payload:
                kwargs["rgba"] = [0.9, 0.6, 0.1, 1.0]
            set_contact(mj_body.add_geom(**kwargs), PART_BITS)
        for site in body.sites:
            mj_body.add_site(
                name=site.name,
                **({} if site.pos is None else {"pos": list(site.pos)}),
                **_SITE_LOOKS.get(site.name, {}),
            )
        joint = body.joint
        if joint is None:
            continue
        if joint.kind == "free":
            mj_body.add_freejoint(name=joint.name)
            continue
        jkw: dict[str, object] = {
            "name": joint.name,
            "type": HINGE if joint.kind == "hinge" else SLIDE,
            "axis": list(joint.axis),
        }
        if joint.pos is not None:
            jkw["pos"] = list(joint.pos)
        if joint.range is not None:
            jkw["range"] = list(joint.range)
            jkw["limited"] = mujoco.mjtLimited.mjLIMITED_TRUE
        mj_body.add_joint(**jkw)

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
