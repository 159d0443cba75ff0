"""The MuJoCo world assembled with MjSpec: tiles, XPlanar movers with their controllers, MagBots, payloads.

Everything is built from the plant dataclasses and :mod:`magbot6d.sim.parts`; no XML is written. Frames:
the world z = 0 is the tile surface (the kinematics' frame); an optional table only adds a floor below.

Per mover (spec attached with prefix ``magbot{b}/mover{i}/``):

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

Per MagBot (spec attached with prefix ``magbot{b}/``): see :func:`_magbot_spec`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import mujoco
import numpy as np

from magbot6d.control.gains import AXES, STANDARD_GRAVITY, AxisGains, MoverGains, mover_gains, parameter_set
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.sim.parts import SHAPES, PartShapes, part_masses

_BOX = mujoco.mjtGeom.mjGEOM_BOX
_CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
_SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
_CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER
_HINGE = mujoco.mjtJoint.mjJNT_HINGE
_SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
_SITE = mujoco.mjtObj.mjOBJ_SITE
_PID_INPUTS = int(mujoco.mjtCtrlInput.mjINPUT_POS | mujoco.mjtCtrlInput.mjINPUT_VEL | mujoco.mjtCtrlInput.mjINPUT_FF)

# Contact bits: tiles collide with movers and MagBot parts; movers with tiles and each other; MagBot parts
# (and payloads) with tiles only, so the mechanism never fights its own geometry or the mover it sits on.
_TILE_BITS = (1, 3)
_MOVER_BITS = (1, 1)
_PART_BITS = (2, 0)

ROTATION_AXES = {"alpha": 0, "beta": 1, "gamma": 2}
TIMESTEP_MIN = 1e-5
"""Smallest accepted physics timestep, s."""
TIMESTEP_MAX = 0.002
"""Largest accepted physics timestep, s (the controllers are designed for the driver's 250 us - 1 ms)."""


@dataclass(frozen=True, slots=True)
class Payload:
    """A rigid box fixed on a platform."""

    mass: float
    """Mass, kg."""
    position: tuple[float, float] = (0.0, 0.0)
    """Centre of its footprint in the platform frame (x along mover 1 -> mover 2), m."""
    magbot: int = 0
    """Index of the MagBot that carries it."""
    size: tuple[float, float, float] = (0.05, 0.05, 0.05)
    """Edge lengths, m; it sits on the platform's top surface."""

    def __post_init__(self) -> None:
        if not (isinstance(self.mass, int | float) and math.isfinite(self.mass) and self.mass > 0.0):
            raise ConfigError(f"Payload.mass must be a positive number of kg, got {self.mass!r}")
        if len(self.position) != 2 or not all(math.isfinite(v) for v in self.position):
            raise ConfigError(f"Payload.position is (x, y) in m on the platform, got {self.position!r}")
        if len(self.size) != 3 or not all(math.isfinite(v) and v > 0.0 for v in self.size):
            raise ConfigError(f"Payload.size is three positive lengths in m, got {self.size!r}")
        if isinstance(self.magbot, bool) or not isinstance(self.magbot, int) or self.magbot < 0:
            raise ConfigError(f"Payload.magbot must be a MagBot index >= 0, got {self.magbot!r}")


@dataclass(frozen=True, slots=True)
class SceneOptions:
    """Numerical choices of the scene (SPEC.md section 6 explains the equality softness)."""

    timestep: float = 0.001
    """Physics timestep = controller period, s (250 us to 2 ms)."""
    param_set: int = 1
    """Alpha/beta parameter set (0, 1, 2; SPEC.md section 3)."""
    table_height: float = 0.0
    """Height of the table under the tiles, m (0: no table; the tile surface stays at z = 0)."""
    equality_timeconst_steps: float = 2.0
    """Equality solref time constant in timesteps (2 is MuJoCo's smallest safe value)."""
    equality_solimp: tuple[float, float, float, float, float] = (0.9999, 0.9999, 0.001, 0.5, 2.0)
    """Equality impedance: stiff enough that the mechanism sags ~0.001 mm (SPEC.md section 6)."""
    shapes: PartShapes = field(default_factory=PartShapes)
    """Part shapes (assumed sizes)."""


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


@dataclass
class MagBotIndex:
    """Addresses of one MagBot and its two movers."""

    movers: tuple[MoverIndex, MoverIndex]
    platform_body: int
    bodies: list[int]
    """All MagBot bodies (not the movers), payloads included."""
    qpos: dict[str, int]
    """qpos address of each MagBot joint by local name (base1 free joint: 'base1', 7 values)."""
    welds: tuple[int, int]
    """Equality ids of the rail-mover latches (toggle with ``data.eq_active``)."""
    equalities: list[int]
    mass: float
    """MagBot mass with its payloads, kg."""
    payload_mass: float


@dataclass
class SceneIndex:
    """Where everything is in the compiled model, and the gains the controllers were built with."""

    magbots: list[MagBotIndex]
    gains: list[tuple[MoverGains, MoverGains]]
    """Gains of (mover1, mover2) of each MagBot."""
    mover_weight_ff: float
    """Constant z feed-forward of each mover: its own weight, N (the driver knows its mover)."""
    plant: Plant
    options: SceneOptions
    payloads: tuple[Payload, ...]
    spec: mujoco.MjSpec
    """The spec the model was compiled from."""


def _rot_y(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _mat_to_quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).ravel())
    return quat


def _relative(parent: tuple[np.ndarray, np.ndarray], child: tuple[np.ndarray, np.ndarray]) -> dict[str, list[float]]:
    """Body pos/quat of ``child`` in ``parent``'s frame, both given as (position, rotation) in one frame."""
    p_pos, p_rot = parent
    c_pos, c_rot = child
    return {
        "pos": list(p_rot.T @ (c_pos - p_pos)),
        "quat": list(_mat_to_quat(p_rot.T @ c_rot)),
    }


def _contact(geom: mujoco.MjsGeom, bits: tuple[int, int]) -> None:
    geom.contype, geom.conaffinity = bits


def _hinge_for(axis: str) -> list[float]:
    return [1.0 if i == ROTATION_AXES[axis] else 0.0 for i in range(3)]


def _mover_spec(plant: Plant, gains: MoverGains, options: SceneOptions, rgba: Sequence[float]) -> mujoco.MjSpec:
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
        type=_BOX,
        size=[0.5 * mover.size_x, 0.5 * mover.size_y, 0.5 * mover.height],
        mass=mover.mass,
        rgba=list(rgba),
    )
    _contact(geom, _MOVER_BITS)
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
            ctrlspec=_PID_INPUTS,
        )
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-axis_gains.force_limit, axis_gains.force_limit]
        if filtered:
            if axis not in ("alpha", "beta"):
                raise ConfigError(f"a derivative filter (T1 > 0) is modelled on alpha and beta only, not {axis}")
            node = body.add_body(name=f"node_{axis}")
            node.add_geom(
                type=_SPHERE, size=[0.001, 0.0, 0.0], mass=shapes.node_mass, contype=0, conaffinity=0, group=4
            )
            node.add_site(name=f"node_{axis}")
            joint = node.add_joint(name=f"node_{axis}", type=_HINGE, axis=_hinge_for(axis))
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


@dataclass(frozen=True, slots=True)
class _Reference:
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


def _reference(plant: Plant) -> _Reference:
    g = plant.platform
    z0 = 0.5 * (g.z_min + g.z_max)
    return _Reference(z0=z0, d0=g.mover_distance(z0), phi0=link_angle(plant, z0))


def _magbot_spec(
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
    ref = _reference(plant)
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
        _contact(geom, _PART_BITS)

    # Poses in the MagBot frame (platform frame at the reference height, tiles at z = 0).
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
    link_range = _link_range(plant, ref)
    tilt_range = max(g.alpha_max, g.beta_max) + math.radians(2.0)

    def add_base(parent: mujoco.MjsBody, name: str, side: int, **kwargs: object) -> mujoco.MjsBody:
        base = parent.add_body(name=name, **kwargs)
        add_geom(
            base,
            name=f"{name}_housing",
            type=_BOX,
            size=[0.5 * shapes.base_size[0], 0.5 * shapes.base_size[1], 0.5 * base_height],
            pos=[0.0, 0.0, 0.5 * base_height],
            mass=masses["base"],
        )
        base.add_site(name=f"{name}_origin")
        rail = base.add_body(name=f"rail{side_index(side)}")
        rail.add_joint(name=f"theta{side_index(side)}", type=_HINGE, axis=[0.0, 0.0, 1.0])
        add_geom(
            rail,
            type=_BOX,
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
        link = parent.add_body(name=name, **_relative(parent_pose, pose))
        # Side 1 hinges turn by phi0 - phi(z), side 2 hinges by phi(z) - phi0.
        joint_range = link_range if side == 1 else [-link_range[1], -link_range[0]]
        link.add_joint(
            name=name, type=_HINGE, axis=[0.0, 1.0, 0.0], range=joint_range, limited=mujoco.mjtLimited.mjLIMITED_TRUE
        )
        add_geom(
            link,
            type=_CAPSULE,
            fromto=[0.0, 0.0, 0.0, k, 0.0, 0.0],
            size=[shapes.link_radius, 0.0, 0.0],
            mass=masses["link"],
        )
        link.add_site(name=f"{name}_end", pos=[k, 0.0, 0.0])
        return link

    world = spec.worldbody
    base1 = add_base(world, "base1", -1, pos=list(pose_base1[0]))
    base1.add_freejoint(name="base1")
    link1a = add_link(base1, "link1a", pose_l1a, pose_base1, 1)
    link1b = add_link(base1, "link1b", pose_l1b, pose_base1, 1)
    del link1b
    top = link1a.add_body(name="top", **_relative(pose_l1a, pose_top))
    top.add_joint(name="top", type=_HINGE, axis=[0.0, 1.0, 0.0], pos=[-xt, ya, -zt])
    bar_half = xt + p + shapes.link_radius
    add_geom(
        top,
        type=_BOX,
        size=[bar_half, 0.5 * shapes.top_width, 0.5 * shapes.top_thickness],
        pos=[0.0, 0.0, -zt],
        mass=masses["top"],
    )
    top.add_site(name="top_b1", pos=[-xt - p, yb, -zt])
    link2a = add_link(top, "link2a", pose_l2a, pose_top, 2)
    link2b = add_link(top, "link2b", pose_l2b, pose_top, 2)
    del link2b
    base2 = add_base(link2a, "base2", 1, **_relative(pose_l2a, pose_base2))
    base2.add_joint(name="base2", type=_HINGE, axis=[0.0, 1.0, 0.0], pos=[-xb, ya, base_height])
    base2.add_site(name="base2_b2", pos=[-xb + p, yb, base_height])
    gimbal = top.add_body(name="gimbal")
    gimbal.add_joint(
        name="beta",
        type=_HINGE,
        axis=[0.0, 1.0, 0.0],
        range=[-tilt_range, tilt_range],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )
    add_geom(gimbal, type=_SPHERE, size=[shapes.gimbal_radius, 0.0, 0.0], pos=[0.0, 0.0, -0.02], mass=masses["gimbal"])
    platform = gimbal.add_body(name="platform")
    platform.add_joint(
        name="alpha",
        type=_HINGE,
        axis=[1.0, 0.0, 0.0],
        range=[-tilt_range, tilt_range],
        limited=mujoco.mjtLimited.mjLIMITED_TRUE,
    )
    add_geom(
        platform,
        name="plate",
        type=_BOX,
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
            type=_SLIDE,
            axis=[0.0, 0.0, 1.0],
            range=[-rack_travel, rack_travel],
            limited=mujoco.mjtLimited.mjLIMITED_TRUE,
        )
        add_geom(rack, type=_BOX, size=[0.5 * s for s in shapes.rack_size], mass=masses["rack"])
    for i, load in enumerate(payloads):
        body = platform.add_body(name=f"payload{i}", pos=[load.position[0], load.position[1], 0.5 * load.size[2]])
        add_geom(body, type=_BOX, size=[0.5 * s for s in load.size], mass=load.mass, rgba=[0.9, 0.6, 0.1, 1.0])

    solref = [options.equality_timeconst_steps * options.timestep, 1.0]
    solimp = list(options.equality_solimp)

    def equality(**kwargs: object) -> None:
        eq = spec.add_equality(**kwargs)
        eq.solref = solref
        eq.solimp = solimp

    equality(name="close1", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=_SITE, name1="link1b_end", name2="top_b1")
    equality(name="close2", type=mujoco.mjtEq.mjEQ_CONNECT, objtype=_SITE, name1="link2b_end", name2="base2_b2")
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


def _link_range(plant: Plant, ref: _Reference) -> list[float]:
    """Link hinge range: the workspace's z range plus 2 deg margin each way (rad, relative to the reference)."""
    g = plant.platform
    margin = math.radians(2.0)
    # Link hinge angle q = phi0 - phi(z): largest at z_min (flat links), smallest at z_max (steep links).
    low = ref.phi0 - link_angle(plant, g.z_max) - margin
    high = ref.phi0 - link_angle(plant, g.z_min) + margin
    return [low, high]


_COLOURS = [
    (0.20, 0.45, 0.80, 1.0),
    (0.80, 0.30, 0.25, 1.0),
    (0.25, 0.65, 0.35, 1.0),
    (0.60, 0.40, 0.75, 1.0),
]


def carried_load(plant: Plant, payloads: Sequence[Payload]) -> tuple[float, float]:
    """Design mass (kg) and yaw inertia (kg m^2) each mover's controller is built for: mover + half the MagBot."""
    del payloads  # the default controller is designed for the empty MagBot; payloads are a disturbance
    from magbot6d.control.gains import box_inertia, mover_yaw_inertia

    rail = part_masses(plant.platform.mass)["rail"]
    mass = plant.mover.mass + 0.5 * plant.platform.mass
    yaw = mover_yaw_inertia(plant.mover) + box_inertia(rail, SHAPES.rail_size[0], SHAPES.rail_size[1])
    return mass, yaw


def _check_inputs(plant: Plant, magbots: int, payloads: Sequence[Payload], options: SceneOptions) -> None:
    if not isinstance(plant, Plant):
        raise ConfigError(f"plant must be a magbot6d.Plant, got {type(plant).__name__}")
    if isinstance(magbots, bool) or not isinstance(magbots, int) or magbots < 1:
        raise ConfigError(f"magbots must be an integer >= 1, got {magbots!r}")
    if not (TIMESTEP_MIN <= options.timestep <= TIMESTEP_MAX):
        raise ConfigError(
            f"timestep {options.timestep!r} s is outside {TIMESTEP_MIN}-{TIMESTEP_MAX} s; the controllers "
            "model the driver's 250 us to 1 ms period"
        )
    parameter_set(options.param_set)
    if not (math.isfinite(options.table_height) and options.table_height >= 0.0):
        raise ConfigError(f"table_height must be >= 0 m, got {options.table_height!r}")
    for load in payloads:
        if not isinstance(load, Payload):
            raise ConfigError(f"payloads must be magbot6d.sim.Payload objects, got {type(load).__name__}")
        if load.magbot >= magbots:
            raise ConfigError(f"a payload is on MagBot {load.magbot}, but the scene has only {magbots} MagBot(s)")


@dataclass
class _Pending:
    """Names to resolve once the spec is compiled."""

    magbots: int
    gains: list[tuple[MoverGains, MoverGains]]
    mover_weight_ff: float
    plant: Plant
    options: SceneOptions
    payloads: tuple[Payload, ...]


def _assemble(
    plant: Plant, magbots: int, payloads: Sequence[Payload], options: SceneOptions
) -> tuple[mujoco.MjSpec, _Pending]:
    _check_inputs(plant, magbots, payloads, options)
    payloads = tuple(payloads)
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # every angle in this package is in radians
    spec.modelname = f"magbot6d_{plant.name}"
    spec.compiler.degree = False  # every angle in this package is in radians
    spec.option.timestep = options.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -STANDARD_GRAVITY]
    # Keep MuJoCo from silently resetting an unstable state: the Simulation's guard raises instead.
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    spec.visual.global_.offwidth = 1920
    spec.visual.global_.offheight = 1080
    spec.stat.center = [0.5 * plant.tiles.width, 0.5 * plant.tiles.depth, 0.15]
    spec.stat.extent = max(plant.tiles.width, plant.tiles.depth)
    _add_world(spec, plant, options)
    mass, yaw = carried_load(plant, payloads)
    gains_all: list[tuple[MoverGains, MoverGains]] = []
    for b in range(magbots):
        colour = _COLOURS[b % len(_COLOURS)]
        own = [load for load in payloads if load.magbot == b]
        frame = spec.worldbody.add_frame()
        spec.attach(_magbot_spec(plant, options, own, colour), prefix=f"magbot{b}/", frame=frame)
        pair = (
            mover_gains(plant, options.param_set, mass, yaw),
            mover_gains(plant, options.param_set, mass, yaw),
        )
        gains_all.append(pair)
        for i, gains in enumerate(pair, start=1):
            frame = spec.worldbody.add_frame()
            spec.attach(
                _mover_spec(plant, gains, options, (0.25, 0.25, 0.28, 1.0)), prefix=f"magbot{b}/mover{i}/", frame=frame
            )
            weld = spec.add_equality(
                name=f"magbot{b}/latch{i}",
                type=mujoco.mjtEq.mjEQ_WELD,
                objtype=_SITE,
                name1=f"magbot{b}/rail{i}",
                name2=f"magbot{b}/mover{i}/top",
            )
            weld.solref = [options.equality_timeconst_steps * options.timestep, 1.0]
            weld.solimp = list(options.equality_solimp)
    pending = _Pending(
        magbots=magbots,
        gains=gains_all,
        mover_weight_ff=plant.mover.mass * STANDARD_GRAVITY,
        plant=plant,
        options=options,
        payloads=payloads,
    )
    return spec, pending


def _add_world(spec: mujoco.MjSpec, plant: Plant, options: SceneOptions) -> None:
    world = spec.worldbody
    tiles = plant.tiles
    shapes = options.shapes
    half = 0.5 * tiles.tile_size
    for column, row in tiles.tiles():
        cx, cy = tiles.tile_centre(column, row)
        shade = 0.55 if (column + row) % 2 == 0 else 0.62
        geom = world.add_geom(
            name=f"tile_{column}_{row}",
            type=_BOX,
            size=[half - 0.0005, half - 0.0005, 0.5 * shapes.tile_thickness],
            pos=[cx, cy, -0.5 * shapes.tile_thickness],
            rgba=[shade, shade, shade + 0.03, 1.0],
        )
        _contact(geom, _TILE_BITS)
    floor_z = -shapes.tile_thickness - options.table_height
    if options.table_height > 0.0:
        margin = 0.1
        world.add_geom(
            name="table",
            type=_BOX,
            size=[0.5 * tiles.width + margin, 0.5 * tiles.depth + margin, 0.5 * options.table_height],
            pos=[0.5 * tiles.width, 0.5 * tiles.depth, -shapes.tile_thickness - 0.5 * options.table_height],
            rgba=[0.45, 0.35, 0.25, 1.0],
            contype=0,
            conaffinity=0,
        )
    floor = world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[0.0, 0.0, 0.05],
        pos=[0.5 * tiles.width, 0.5 * tiles.depth, floor_z],
        rgba=[0.85, 0.85, 0.85, 1.0],
    )
    _contact(floor, _TILE_BITS)
    world.add_light(name="key", pos=[0.5 * tiles.width, -0.5, 1.5], dir=[0.0, 0.6, -1.0])
    world.add_light(name="fill", pos=[0.5 * tiles.width, 0.5 * tiles.depth, 2.0], dir=[0.0, 0.0, -1.0])


def build_scene(
    plant: Plant,
    magbots: int = 1,
    payloads: Sequence[Payload] = (),
    options: SceneOptions | None = None,
    edit: Callable[[mujoco.MjSpec], None] | None = None,
) -> tuple[mujoco.MjModel, SceneIndex]:
    """Build and compile the world; returns the model and the index of everything in it.

    ``edit`` may change the spec before it is compiled (add a docking station, a camera, ...); the index is
    resolved by name afterwards, so added elements do not disturb it. The spec stays available as
    ``index.spec``.
    """
    spec, pending = _assemble(plant, magbots, payloads, options or SceneOptions())
    if edit is not None:
        edit(spec)
    model = spec.compile()
    return model, _index(model, pending, spec)


def _index(model: mujoco.MjModel, pending: _Pending, spec: mujoco.MjSpec) -> SceneIndex:
    def oid(kind: mujoco.mjtObj, name: str) -> int:
        i = mujoco.mj_name2id(model, kind, name)
        if i < 0:
            raise AssertionError(f"scene element {name!r} missing")  # internal invariant
        return int(i)

    body, joint, act, eq = (
        mujoco.mjtObj.mjOBJ_BODY,
        mujoco.mjtObj.mjOBJ_JOINT,
        mujoco.mjtObj.mjOBJ_ACTUATOR,
        mujoco.mjtObj.mjOBJ_EQUALITY,
    )
    magbots: list[MagBotIndex] = []
    for b in range(pending.magbots):
        prefix = f"magbot{b}/"
        movers = []
        for i in (1, 2):
            mp = f"{prefix}mover{i}/"
            mbody = oid(body, mp + "mover")
            free = oid(joint, mp + "free")
            acts = np.array([oid(act, mp + axis) for axis in AXES], dtype=np.intp)
            node_dofs, node_acts, node_joints = {}, {}, {}
            for axis in ("alpha", "beta"):
                j = mujoco.mj_name2id(model, joint, mp + f"node_{axis}")
                if j >= 0:
                    node_joints[axis] = int(j)
                    node_dofs[axis] = int(model.jnt_dofadr[j])
                    node_acts[axis] = oid(act, mp + f"node_{axis}")
            movers.append(
                MoverIndex(
                    body=mbody,
                    qpos=int(model.jnt_qposadr[free]),
                    dof=int(model.jnt_dofadr[free]),
                    mocap=int(model.body_mocapid[oid(body, mp + "setpoint")]),
                    actuators=acts,
                    ctrl=np.array([model.actuator_ctrladr[a] for a in acts], dtype=np.intp),
                    node_dofs=node_dofs,
                    node_actuators=node_acts,
                    node_joints=node_joints,
                )
            )
        names = [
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
        ]
        qpos = {n: int(model.jnt_qposadr[oid(joint, prefix + n)]) for n in names}
        bodies = [
            i
            for i in range(model.nbody)
            if mujoco.mj_id2name(model, body, i).startswith(prefix)
            and "/mover" not in mujoco.mj_id2name(model, body, i)
        ]
        eqs = [i for i in range(model.neq) if (mujoco.mj_id2name(model, eq, i) or "").startswith(prefix)]
        own = [load for load in pending.payloads if load.magbot == b]
        payload_mass = sum(load.mass for load in own)
        magbots.append(
            MagBotIndex(
                movers=(movers[0], movers[1]),
                platform_body=oid(body, prefix + "platform"),
                bodies=bodies,
                qpos=qpos,
                welds=(oid(eq, prefix + "latch1"), oid(eq, prefix + "latch2")),
                equalities=eqs,
                mass=float(sum(model.body_mass[i] for i in bodies)),
                payload_mass=payload_mass,
            )
        )
    return SceneIndex(
        magbots=magbots,
        gains=pending.gains,
        mover_weight_ff=pending.mover_weight_ff,
        plant=pending.plant,
        options=pending.options,
        payloads=pending.payloads,
        spec=spec,
    )


def magbot_joint_positions(
    plant: Plant, pose: Sequence[float], mover_yaws: Sequence[float], shapes: PartShapes = SHAPES
) -> dict[str, object]:
    """Joint values of a MagBot in the configuration of ``pose`` with movers at yaws ``mover_yaws``.

    Returns qpos values by local joint name (``base1`` as 7 numbers: position and quaternion).
    """
    g = plant.platform
    x, y, z, _alpha, _beta, gamma = (float(v) for v in pose)
    ref = _reference(plant)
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


def axis_gains_of(index: SceneIndex, magbot: int, mover: int, axis: str) -> AxisGains:
    """Gains the controller of one mover axis was built with."""
    return index.gains[magbot][mover].axis(axis)


def build_mover_scene(
    plant: Plant,
    param_set: int = 0,
    options: SceneOptions | None = None,
) -> tuple[mujoco.MjModel, MoverIndex, MoverGains]:
    """One bare mover over the tiles, its controller designed for the bare mover (for step responses).

    The z feed-forward input must carry the mover's weight (``ctrl[index.ctrl[2] + 2] = m g``), as
    :class:`~magbot6d.sim.Simulation` does.
    """
    from magbot6d.control.gains import mover_yaw_inertia

    options = replace(options or SceneOptions(), param_set=param_set)
    _check_inputs(plant, 1, (), options)
    spec = mujoco.MjSpec()
    spec.compiler.degree = False  # every angle in this package is in radians
    spec.option.timestep = options.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.gravity = [0.0, 0.0, -STANDARD_GRAVITY]
    spec.option.disableflags |= int(mujoco.mjtDisableBit.mjDSBL_AUTORESET)
    _add_world(spec, plant, options)
    gains = mover_gains(plant, param_set, plant.mover.mass, mover_yaw_inertia(plant.mover))
    frame = spec.worldbody.add_frame()
    spec.attach(_mover_spec(plant, gains, options, (0.25, 0.25, 0.28, 1.0)), prefix="mover/", frame=frame)
    model = spec.compile()
    joint, act = mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_ACTUATOR
    free = mujoco.mj_name2id(model, joint, "mover/free")
    acts = np.array([mujoco.mj_name2id(model, act, f"mover/{axis}") for axis in AXES], dtype=np.intp)
    node_dofs, node_acts, node_joints = {}, {}, {}
    for axis in ("alpha", "beta"):
        j = mujoco.mj_name2id(model, joint, f"mover/node_{axis}")
        if j >= 0:
            node_joints[axis] = int(j)
            node_dofs[axis] = int(model.jnt_dofadr[j])
            node_acts[axis] = int(mujoco.mj_name2id(model, act, f"mover/node_{axis}"))
    index = MoverIndex(
        body=int(mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "mover/mover")),
        qpos=int(model.jnt_qposadr[free]),
        dof=int(model.jnt_dofadr[free]),
        mocap=int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "mover/setpoint")]),
        actuators=acts,
        ctrl=np.array([model.actuator_ctrladr[a] for a in acts], dtype=np.intp),
        node_dofs=node_dofs,
        node_actuators=node_acts,
        node_joints=node_joints,
    )
    return model, index, gains
