"""One XPlanar mover as an MjSpec: setpoint mocap body, free box, six PID actuators, derivative-filter nodes.

Attached with prefix ``magbot{b}/mover{i}/`` (or ``mover/`` for the bare-mover scene):

- ``setpoint``: a mocap body carrying the commanded pose (centre at flight height + half thickness, yaw);
  its site ``ref`` is the reference of every controller actuator, so errors are measured, and forces applied,
  in the frame that carries the setpoint (large yaws are fine).
- ``mover``: a free body, a box of MoverSpec's size and mass, site ``centre`` (the controlled point).
- Six PID actuators ``x y z alpha beta gamma`` (MuJoCo's native PID, inputs: position setpoint, velocity setpoint,
  feed-forward): site transmission ``centre`` relative to ``ref``. The position input stays 0 (the setpoint is
  the mocap pose), so the error is ``-length``.
- For each axis with a derivative filter (T1 > 0: alpha and beta), a *filter node*: a numerically massless body
  on a joint about that axis, child of the mover, with joint stiffness Kp Tv / T1 between node and mover, and a
  damper actuator of Kp Tv between node and setpoint frame. Spring in series with damper (a Maxwell element)
  puts exactly Kp Tv s / (1 + T1 s) of the error on the mover: MuJoCo's native PID has no derivative filter.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import mujoco
import numpy as np

from magbot6d.control.gains import AXES, MoverGains
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.sim.options import SceneOptions
from magbot6d.sim.primitives import BOX, HINGE, MOVER_BITS, PID_INPUTS, SPHERE, hinge_axis, set_contact


@dataclass
class MoverIndex:
    """Addresses of one mover in the compiled model."""

    body: int
    qpos: int
    """Address of the free joint's 7 qpos (x y z qw qx qy qz)."""
    dof: int
    """Address of the free joint's 6 dofs."""
    mocap: int
    actuators: np.ndarray
    """Six PID actuator ids in AXES order."""
    ctrl: np.ndarray
    """Ctrl address of each PID actuator (pos, vel, ff follow)."""
    node_dofs: dict[str, int]
    """Dof address of each filter node joint, by axis."""
    node_actuators: dict[str, int]
    """Damper actuator of each filter node, by axis."""
    node_joints: dict[str, int]
    """Joint id of each filter node, by axis."""


def mover_spec(plant: Plant, gains: MoverGains, options: SceneOptions, rgba: Sequence[float]) -> mujoco.MjSpec:
    """One mover with its setpoint body, six PID actuators and its derivative-filter nodes."""
    mover = plant.mover
    shapes = options.shapes
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # every angle in this package is in radians
    setpoint = spec.worldbody.add_body(name="setpoint", mocap=True)
    setpoint.add_site(name="ref", size=[0.004, 0.0, 0.0], rgba=[1.0, 0.2, 0.2, 0.0], group=4)
    body = spec.worldbody.add_body(name="mover")
    body.add_freejoint(name="free")
    geom = body.add_geom(
        name="box",
        type=BOX,
        size=[0.5 * mover.size_x, 0.5 * mover.size_y, 0.5 * mover.height],
        mass=mover.mass,
        rgba=list(rgba),
    )
    set_contact(geom, MOVER_BITS)
    body.add_site(name="centre", size=[0.003, 0.0, 0.0], group=4)
    body.add_site(name="top", pos=[0.0, 0.0, 0.5 * mover.height], size=[0.003, 0.0, 0.0], group=4)
    for axis, axis_gains in zip(AXES, gains.as_tuple(), strict=True):
        index = AXES.index(axis)
        gear = [0.0] * 6
        gear[index] = 1.0
        act = spec.add_actuator(name=axis, target="centre", trntype=mujoco.mjtTrn.mjTRN_SITE, refsite="ref")
        act.gear = gear
        filtered = axis_gains.t1 > 0.0
        act.set_to_pid(
            kp=axis_gains.kp,
            kv=0.0 if filtered else axis_gains.kd,
            ki=axis_gains.ki,
            imax=axis_gains.force_limit,
            ctrlspec=PID_INPUTS,
        )
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-axis_gains.force_limit, axis_gains.force_limit]
        if filtered:
            if axis not in ("alpha", "beta"):
                raise ConfigError(f"a derivative filter (T1 > 0) is modelled on alpha and beta only, not {axis}")
            node = body.add_body(name=f"node_{axis}")
            node.add_geom(type=SPHERE, size=[0.001, 0.0, 0.0], mass=shapes.node_mass, contype=0, conaffinity=0, group=4)
            node.add_site(name=f"node_{axis}")
            joint = node.add_joint(name=f"node_{axis}", type=HINGE, axis=hinge_axis(axis))
            joint.armature = shapes.node_armature
            joint.stiffness = [axis_gains.kd / axis_gains.t1, 0.0, 0.0]
            damper = spec.add_actuator(
                name=f"node_{axis}", target=f"node_{axis}", trntype=mujoco.mjtTrn.mjTRN_SITE, refsite="ref"
            )
            damper.gear = gear
            damper.gainprm[0] = 0.0
            damper.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            damper.biasprm[:3] = [0.0, 0.0, -axis_gains.kd]
    return spec


def index_mover(model: mujoco.MjModel, prefix: str) -> MoverIndex:
    """Resolve the mover attached with ``prefix`` in a compiled model."""

    def oid(kind: mujoco.mjtObj, name: str) -> int:
        i = mujoco.mj_name2id(model, kind, prefix + name)
        if i < 0:
            raise AssertionError(f"scene element {prefix + name!r} missing")  # internal invariant
        return int(i)

    body, joint, act = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR
    free = oid(joint, "free")
    acts = np.array([oid(act, axis) for axis in AXES], dtype=np.intp)
    node_dofs, node_acts, node_joints = {}, {}, {}
    for axis in ("alpha", "beta"):
        j = mujoco.mj_name2id(model, joint, prefix + f"node_{axis}")
        if j >= 0:
            node_joints[axis] = int(j)
            node_dofs[axis] = int(model.jnt_dofadr[j])
            node_acts[axis] = oid(act, f"node_{axis}")
    return MoverIndex(
        body=oid(body, "mover"),
        qpos=int(model.jnt_qposadr[free]),
        dof=int(model.jnt_dofadr[free]),
        mocap=int(model.body_mocapid[oid(body, "setpoint")]),
        actuators=acts,
        ctrl=np.array([model.actuator_ctrladr[a] for a in acts], dtype=np.intp),
        node_dofs=node_dofs,
        node_actuators=node_acts,
        node_joints=node_joints,
    )
