"""The MuJoCo world assembled with MjSpec: tiles, XPlanar movers with their controllers, MagBots, payloads.

Everything is built from the plant dataclasses and :mod:`magbot6d.sim.parts`; no XML is written. Frames:
the world z = 0 is the tile surface (the kinematics' frame); an optional table only adds a floor below.
Movers: :mod:`magbot6d.sim.mover`; MagBots: :mod:`magbot6d.sim.magbot`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import mujoco

from magbot6d.control.gains import STANDARD_GRAVITY, AxisGains, MoverGains, mover_gains, parameter_set
from magbot6d.errors import ConfigError
from magbot6d.geometry import Plant
from magbot6d.mechanism.bodies import JOINT_NAMES
from magbot6d.mechanism.parts import carried_load
from magbot6d.sim.free_movers import FreeMover, FreeMoverIndex, add_free_movers, index_free_movers
from magbot6d.sim.magbot import link_angle, magbot_joint_positions, magbot_spec
from magbot6d.sim.mover import MoverIndex, index_mover, mover_spec
from magbot6d.sim.options import TIMESTEP_MAX, TIMESTEP_MIN, Payload, SceneOptions
from magbot6d.sim.primitives import BOX, SITE, TILE_BITS, set_contact

__all__ = [
    "MagBotIndex",
    "MoverIndex",
    "Payload",
    "SceneIndex",
    "SceneOptions",
    "build_mover_scene",
    "build_scene",
    "link_angle",
    "magbot_joint_positions",
]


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
    free_movers: list[FreeMoverIndex] = field(default_factory=list)
    """Movers without a MagBot (a cell's; :mod:`magbot6d.sim.free_movers`), after the MagBots' in the model."""


_COLOURS = [
    (0.20, 0.45, 0.80, 1.0),
    (0.80, 0.30, 0.25, 1.0),
    (0.25, 0.65, 0.35, 1.0),
    (0.60, 0.40, 0.75, 1.0),
]


def check_filter_resolved(t1: float, timestep: float, param_set: int) -> None:
    """The derivative filter (a node integrated explicitly) needs T1 >= timestep, or it goes unstable."""
    if t1 > 0.0 and timestep > t1 * (1.0 + 1e-9):
        raise ConfigError(
            f"parameter set {param_set} has a derivative filter T1 = {t1 * 1e3:.3g} ms, shorter than the "
            f"timestep {timestep * 1e3:.3g} ms; use a timestep <= T1 (the driver runs 0.25 ms)"
        )


def _check_inputs(
    plant: Plant, magbots: int, payloads: Sequence[Payload], options: SceneOptions, free_movers: int = 0
) -> None:
    if not isinstance(plant, Plant):
        raise ConfigError(f"plant must be a magbot6d.Plant, got {type(plant).__name__}")
    fewest = 0 if free_movers > 0 else 1  # a scene of free movers alone needs no MagBot
    if isinstance(magbots, bool) or not isinstance(magbots, int) or magbots < fewest:
        raise ConfigError(f"magbots must be an integer >= {fewest}, got {magbots!r}")
    if not (TIMESTEP_MIN <= options.timestep <= TIMESTEP_MAX):
        raise ConfigError(
            f"timestep {options.timestep!r} s is outside {TIMESTEP_MIN}-{TIMESTEP_MAX} s; the controllers "
            "model the driver's 250 us to 1 ms period"
        )
    check_filter_resolved(parameter_set(options.param_set).t1, options.timestep, options.param_set)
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
    free_movers: tuple[FreeMover, ...] = ()
    free_gains: list[MoverGains] = field(default_factory=list)


def _assemble(
    plant: Plant,
    magbots: int,
    payloads: Sequence[Payload],
    options: SceneOptions,
    free_movers: Sequence[FreeMover] = (),
) -> tuple[mujoco.MjSpec, _Pending]:
    _check_inputs(plant, magbots, payloads, options, len(free_movers))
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
        spec.attach(magbot_spec(plant, options, own, colour), prefix=f"magbot{b}/", frame=frame)
        pair = (
            mover_gains(plant, options.param_set, mass, yaw),
            mover_gains(plant, options.param_set, mass, yaw),
        )
        gains_all.append(pair)
        for i, gains in enumerate(pair, start=1):
            frame = spec.worldbody.add_frame()
            spec.attach(
                mover_spec(plant, gains, options, (0.25, 0.25, 0.28, 1.0)), prefix=f"magbot{b}/mover{i}/", frame=frame
            )
            weld = spec.add_equality(
                name=f"magbot{b}/latch{i}",
                type=mujoco.mjtEq.mjEQ_WELD,
                objtype=SITE,
                name1=f"magbot{b}/rail{i}",
                name2=f"magbot{b}/mover{i}/top",
            )
            weld.solref = [options.equality_timeconst_steps * options.timestep, 1.0]
            weld.solimp = list(options.equality_solimp)
    free_movers = tuple(free_movers)
    free_gains = add_free_movers(spec, plant, options, free_movers)
    pending = _Pending(
        magbots=magbots,
        gains=gains_all,
        mover_weight_ff=plant.mover.mass * STANDARD_GRAVITY,
        plant=plant,
        options=options,
        payloads=payloads,
        free_movers=free_movers,
        free_gains=free_gains,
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
            type=BOX,
            size=[half - 0.0005, half - 0.0005, 0.5 * shapes.tile_thickness],
            pos=[cx, cy, -0.5 * shapes.tile_thickness],
            rgba=[shade, shade, shade + 0.03, 1.0],
        )
        set_contact(geom, TILE_BITS)
    floor_z = -shapes.tile_thickness - options.table_height
    if options.table_height > 0.0:
        margin = 0.1
        world.add_geom(
            name="table",
            type=BOX,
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
    set_contact(floor, TILE_BITS)
    world.add_light(name="key", pos=[0.5 * tiles.width, -0.5, 1.5], dir=[0.0, 0.6, -1.0])
    world.add_light(name="fill", pos=[0.5 * tiles.width, 0.5 * tiles.depth, 2.0], dir=[0.0, 0.0, -1.0])


def build_scene(
    plant: Plant,
    magbots: int = 1,
    payloads: Sequence[Payload] = (),
    options: SceneOptions | None = None,
    edit: Callable[[mujoco.MjSpec], None] | None = None,
    free_movers: Sequence[FreeMover] = (),
) -> tuple[mujoco.MjModel, SceneIndex]:
    """Build and compile the world; returns the model and the index of everything in it.

    ``free_movers``: movers without a MagBot (a cell's), each optionally carrying a product
    (:mod:`magbot6d.sim.free_movers`); none by default, which leaves the model exactly as without them.

    ``edit`` may change the spec before it is compiled (add a docking station, a camera, ...); the index is
    resolved by name afterwards, so added elements do not disturb it. The spec stays available as
    ``index.spec``.
    """
    spec, pending = _assemble(plant, magbots, payloads, options or SceneOptions(), free_movers)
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

    body, joint, eq = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_EQUALITY
    magbots: list[MagBotIndex] = []
    for b in range(pending.magbots):
        prefix = f"magbot{b}/"
        movers = [index_mover(model, f"{prefix}mover{i}/") for i in (1, 2)]
        qpos = {n: int(model.jnt_qposadr[oid(joint, prefix + n)]) for n in JOINT_NAMES}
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
        free_movers=index_free_movers(model, pending.free_movers, pending.free_gains),
    )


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
    spec.attach(mover_spec(plant, gains, options, (0.25, 0.25, 0.28, 1.0)), prefix="mover/", frame=frame)
    model = spec.compile()
    index = index_mover(model, "mover/")
    return model, index, gains
