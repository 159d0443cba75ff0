"""Docking: the station with two forks, the dovetail rails between movers and MagBot, and the spring-pin latch.

The paper (section "Docking Mechanism") describes a two-part dovetail: a rail screwed onto each mover slides
into the MagBot's rail component, and a spring-loaded pin in the mover's part snaps into a hole of the MagBot's
part at the end of the rail. A station with two forks slides into recesses of the MagBot's docking components,
carries the MagBot and has a counter pin that pushes the spring pin back. No dimensions are published; every
number below is ours (:class:`DockGeometry`, documented in docs/docking.md).

Model (all geometry is MjSpec boxes added by :func:`docking_scene_edit`, nothing is teleported):

* **Dovetail, by contact.** Mover side (``dock_stem``, ``dock_flange``): a T-profile, the flange wider than the
  stem, 110 mm long along the rail axis (the platform's x, mover 1 -> mover 2). MagBot side, on the ``rail``
  body (the part on the mover bearing): roof, two walls, two lips under the flange and an end stop at the
  inner end; open at the outer end. With 0.3 mm side and 0.8 mm vertical clearance the contacts leave the
  mover free only along the rail axis (and outward, where the groove is open): that is the guide while the
  pin is out.
* **Latch, an equality.** The existing weld ``latch{i}`` (rail site to mover top site) is the spring pin in its
  hole. :class:`Latches` steps a state machine with the simulation: a free pin snaps in (weld on) only when the
  mover's rail sits at the end stop, aligned within :class:`LatchTolerances`, and the station's counter pin is
  not pressing it; a latched pin is pushed out (weld off) only by the counter pin, i.e. when the MagBot's
  docking component sits in the station within tolerance. The weld's target is the nominal seat: the pin's
  cone and the dovetail flanks centre the rail as the pin snaps in.
* **Station.** Per fork two steel prongs along the station's y axis, an end stop block with the counter pin at
  each prong's root, and a beam joining both forks beyond the movers' reach. The MagBot's docking components
  carry *saddles* (a roof and two cheeks) through which the prongs slide; a released MagBot rests on the
  prongs by contact (saddle roof on prong top, cheeks against the prong sides, front face against the stop).

Frames: the *rail frame* is the rail body's frame (origin on the mover's top face at the mover centre when
latched, x along the platform's x when theta = 0). The *station frame* has its origin at the hold position of
the platform centre on the tile plane, x along the held platform's x, y the approach direction (the MagBot is
driven along +y into the forks), yaw ``Station.yaw``.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np
from numpy.typing import NDArray

from magbot6d.cell.station import DEFAULT_STATION, DOCK, DockGeometry, Station, rail_offsets, seat_height
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.sim.simulation import Simulation

__all__ = [
    "DEFAULT_STATION",
    "DOCK",
    "DockGeometry",
    "LatchEvent",
    "LatchTolerances",
    "Latches",
    "PinState",
    "Station",
    "add_dock_parts",
    "add_mover_rail",
    "add_station",
    "docking_scene_edit",
    "rail_offsets",
    "seat_height",
    "station_contact_force",
    "station_geom_ids",
]

FloatArray = NDArray[np.float64]

_BOX = mujoco.mjtGeom.mjGEOM_BOX
_CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER

# Contact bits (the scene's: 1 movers, 2 MagBot parts; ours: 4 mover dovetail rails).
MALE_BITS = (4, 0)
"""Mover dovetail rail: touches the MagBot's docking component (affinity 4) and the station."""
FEMALE_BITS = (2, 5)
"""MagBot docking component: touches tiles and station (as a part), mover rails (4) and mover bodies (1)."""
SADDLE_BITS = (2, 0)
"""Saddles on the docking component: like the MagBot's parts (tiles, station)."""
STATION_BITS = (0, 7)
"""Station geoms (static): touched by movers, MagBot parts and mover rails."""


def _box(
    body: mujoco.MjsBody,
    name: str,
    lo: Sequence[float],
    hi: Sequence[float],
    bits: tuple[int, int],
    rgba: Sequence[float],
    geometry: DockGeometry,
    friction: float,
    *,
    mass: float | None = None,
    quat: Sequence[float] | None = None,
    centre: Sequence[float] | None = None,
) -> mujoco.MjsGeom:
    """A box from its corners ``lo``/``hi`` in the body frame (optionally turned by ``quat`` about ``centre``)."""
    lo_a, hi_a = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    if np.any(hi_a <= lo_a):
        raise AssertionError(f"box {name}: empty extent {lo} .. {hi}")  # internal invariant
    kwargs: dict[str, object] = {
        "name": name,
        "type": _BOX,
        "size": list(0.5 * (hi_a - lo_a)),
        "pos": list(0.5 * (hi_a + lo_a)) if centre is None else list(centre),
        "rgba": list(rgba),
        "friction": [friction, 0.005, 0.0001],
        "solref": [geometry.contact_timeconst, 1.0],
        "condim": 3,
    }
    if quat is not None:
        kwargs["quat"] = list(quat)
    if mass is not None:
        kwargs["mass"] = mass
    geom = body.add_geom(**kwargs)
    geom.contype, geom.conaffinity = bits
    return geom


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw)]


def add_dock_parts(spec: mujoco.MjSpec, plant: Plant, geometry: DockGeometry = DOCK, magbot: int = 0) -> None:
    """Add the dovetail rails (movers) and docking components with saddles (MagBot ``magbot``) to ``spec``."""
    g = geometry
    green = (0.25, 0.62, 0.35, 1.0)
    for side, inward in ((1, 1.0), (2, -1.0)):
        mover = spec.body(f"magbot{magbot}/mover{side}/mover")
        rail = spec.body(f"magbot{magbot}/rail{side}")
        if mover is None or rail is None:
            raise ConfigError(f"the scene has no MagBot {magbot} (mover{side} / rail{side} bodies missing)")
        add_mover_rail(mover, f"magbot{magbot}/mover{side}", plant, g)
        # The scene's plain rail box is replaced (for contact and looks) by the docking component below.
        for geom in rail.geoms:
            geom.contype, geom.conaffinity = 0, 0
            geom.rgba = [0.0, 0.0, 0.0, 0.0]
            geom.group = 4

        def span(a: float, b: float, sign: float = inward) -> tuple[float, float]:
            """Rail-frame x interval of the inward-axis interval [a, b]."""
            return (min(sign * a, sign * b), max(sign * a, sign * b))

        x0, x1 = span(g.groove_outer, g.groove_inner)
        w = 0.5 * g.component_width
        lip_top = g.stem_height - g.vertical_clearance
        wall_top = g.flange_top + g.vertical_clearance
        sy, fy = 0.5 * g.stem_width + g.side_clearance, 0.5 * g.flange_width + g.side_clearance
        parts = [
            ("dock_roof", (x0, -w, wall_top), (x1, w, g.component_top)),
            ("dock_wall_l", (x0, fy, lip_top), (x1, w, wall_top)),
            ("dock_wall_r", (x0, -w, lip_top), (x1, -fy, wall_top)),
            ("dock_lip_l", (x0, sy, g.lip_bottom), (x1, w, lip_top)),
            ("dock_lip_r", (x0, -w, g.lip_bottom), (x1, -sy, lip_top)),
        ]
        s0, s1 = span(g.groove_inner, g.groove_inner + g.stop_length)
        parts.append(("dock_end_stop", (s0, -w, g.lip_bottom), (s1, w, g.component_top)))
        for name, lo, hi in parts:
            _box(
                rail, f"magbot{magbot}/rail{side}_{name}", lo, hi, FEMALE_BITS, green, g, g.dovetail_friction, mass=1e-3
            )
        # Lead-in at the open end: walls and lips flare outward by mouth_angle over mouth_length.
        for sgn in (1.0, -1.0):
            for tag, half_gap, z0, z1 in (("wall", fy, lip_top, wall_top), ("lip", sy, g.lip_bottom, lip_top)):
                p0 = np.array([inward * g.groove_outer, sgn * half_gap])
                p1 = np.array(
                    [
                        inward * (g.groove_outer - g.mouth_length),
                        sgn * (half_gap + g.mouth_length * math.tan(g.mouth_angle)),
                    ]
                )
                length = float(np.linalg.norm(p1 - p0))
                u = (p1 - p0) / length
                n = np.array([-u[1], u[0]])
                if sgn * n[1] < 0.0:
                    n = -n
                t = 0.5 * g.component_width - half_gap
                centre = 0.5 * (p0 + p1) + 0.5 * t * n
                _box(
                    rail,
                    f"magbot{magbot}/rail{side}_dock_mouth_{tag}_{'l' if sgn > 0 else 'r'}",
                    (-0.5 * length, -0.5 * t, z0),
                    (0.5 * length, 0.5 * t, z1),
                    FEMALE_BITS,
                    green,
                    g,
                    g.dovetail_friction,
                    mass=1e-4,
                    quat=_yaw_quat(math.atan2(u[1], u[0])),
                    centre=(centre[0], centre[1], 0.5 * (z0 + z1)),
                )
        # Saddles: roof over each prong, cheeks on both sides of it.
        hs = 0.5 * g.saddle_length
        inner = 0.5 * g.prong_width + g.saddle_side_clearance
        outer = inner + g.cheek_thickness
        for k, centre in enumerate((-g.prong_offset, g.prong_offset)):
            _box(
                rail,
                f"magbot{magbot}/rail{side}_saddle{k}_roof",
                (centre - outer, -hs, g.saddle_roof_bottom),
                (centre + outer, hs, g.saddle_roof_bottom + g.saddle_roof_thickness),
                SADDLE_BITS,
                green,
                g,
                g.prong_friction,
                mass=1e-3,
            )
            for tag, c0, c1 in (("a", centre - outer, centre - inner), ("b", centre + inner, centre + outer)):
                _box(
                    rail,
                    f"magbot{magbot}/rail{side}_saddle{k}_cheek_{tag}",
                    (c0, -hs, g.component_top),
                    (c1, hs, g.saddle_roof_bottom),
                    SADDLE_BITS,
                    green,
                    g,
                    g.prong_friction,
                    mass=1e-3,
                )


def add_mover_rail(mover: mujoco.MjsBody, prefix: str, plant: Plant, geometry: DockGeometry = DOCK) -> None:
    """The dovetail rail screwed onto a mover (T-profile along the mover's x, in its frame: the stem on its top
    face, the flange on the stem), geoms ``{prefix}/dock_stem`` and ``{prefix}/dock_flange``. Symmetric along the
    rail, so one rail seats in either of a MagBot's two docking components."""
    g = geometry
    half_h = 0.5 * plant.mover.height
    steel = (0.55, 0.58, 0.62, 1.0)
    hl = 0.5 * g.rail_length
    _box(
        mover,
        f"{prefix}/dock_stem",
        (-hl, -0.5 * g.stem_width, half_h),
        (hl, 0.5 * g.stem_width, half_h + g.stem_height),
        MALE_BITS,
        steel,
        g,
        g.dovetail_friction,
        mass=1e-3,
    )
    _box(
        mover,
        f"{prefix}/dock_flange",
        (-hl, -0.5 * g.flange_width, half_h + g.stem_height),
        (hl, 0.5 * g.flange_width, half_h + g.flange_top),
        MALE_BITS,
        steel,
        g,
        g.dovetail_friction,
        mass=1e-3,
    )


def add_station(
    spec: mujoco.MjSpec, plant: Plant, station: Station, geometry: DockGeometry = DOCK, name: str = "station"
) -> None:
    """Add a station's static geometry (prongs, stops with counter pins, beam, posts) to the world body."""
    g = geometry
    z0 = seat_height(plant)
    body = spec.worldbody.add_body(name=name, pos=[station.x, station.y, 0.0], quat=_yaw_quat(station.yaw))
    steel = (0.60, 0.62, 0.66, 1.0)
    dark = (0.10, 0.35, 0.20, 1.0)
    xs = rail_offsets(plant, station)
    zb, zt = z0 + g.prong_bottom, z0 + g.prong_top
    for side, x_rail in enumerate(xs, start=1):
        for k, dx in enumerate((-g.prong_offset, g.prong_offset)):
            xc = x_rail + dx
            w = 0.5 * g.prong_width
            _box(
                body,
                f"{name}/prong{side}{k}",
                (xc - w, -g.prong_tip + w, zb),
                (xc + w, g.prong_root, zt),
                STATION_BITS,
                steel,
                g,
                g.prong_friction,
            )
            # Pointed tip: a square turned 45 deg, chamfering both sides by 45 deg (lead-in of w each side).
            a = w / math.sqrt(2.0)
            _box(
                body,
                f"{name}/prong{side}{k}_tip",
                (-a, -a, zb),
                (a, a, zt),
                STATION_BITS,
                steel,
                g,
                g.prong_friction,
                quat=_yaw_quat(math.pi / 4),
                centre=(xc, -g.prong_tip + w, 0.5 * (zb + zt)),
            )
            # End stop: its front face meets the saddle's front face at the hold position.
            half = 0.5 * g.prong_width + g.saddle_side_clearance + g.cheek_thickness + 0.002
            y_stop = 0.5 * g.saddle_length
            _box(
                body,
                f"{name}/stop{side}{k}",
                (xc - half, y_stop, zt),
                (xc + half, y_stop + g.stop_depth, z0 + g.saddle_roof_bottom + g.saddle_roof_thickness + 0.004),
                STATION_BITS,
                dark,
                g,
                g.prong_friction,
            )
        pin = body.add_geom(
            name=f"{name}/counter_pin{side}",
            type=_CYLINDER,
            size=[0.002, 0.004, 0.0],
            pos=[x_rail, 0.5 * g.saddle_length - 0.002, z0 + g.prong_top + 0.003],
            quat=[math.cos(math.pi / 4), math.sin(math.pi / 4), 0.0, 0.0],
            rgba=[0.9, 0.8, 0.1, 1.0],
        )
        pin.contype, pin.conaffinity = 0, 0
    span = 0.5 * (xs[1] - xs[0]) + g.prong_offset + 0.5 * g.prong_width + 0.02
    _box(
        body,
        f"{name}/beam",
        (-span, g.prong_root, zb),
        (span, g.prong_root + g.beam_depth, zt + 0.01),
        STATION_BITS,
        dark,
        g,
        g.prong_friction,
    )
    for k, x in enumerate((-span + 0.01, span - 0.01)):
        post = body.add_geom(
            name=f"{name}/post{k}",
            type=_BOX,
            size=[0.01, 0.5 * g.beam_depth, 0.5 * zb],
            pos=[x, g.prong_root + 0.5 * g.beam_depth, 0.5 * zb],
            rgba=list(dark),
        )
        post.contype, post.conaffinity = 0, 0


def docking_scene_edit(
    plant: Plant = LAB_PLANT,
    stations: Sequence[Station] = (DEFAULT_STATION,),
    geometry: DockGeometry = DOCK,
    extra: Callable[[mujoco.MjSpec], None] | None = None,
    magbots: Sequence[int] = (0,),
) -> Callable[[mujoco.MjSpec], None]:
    """A ``scene_edit`` for :class:`~magbot6d.sim.Simulation`: dock parts on each of ``magbots`` and the stations.

    ``extra`` runs afterwards (e.g. :func:`magbot6d.sim.application.add_application`).
    """
    carrying = tuple(int(b) for b in magbots)

    def edit(spec: mujoco.MjSpec) -> None:
        for b in carrying:
            add_dock_parts(spec, plant, geometry, b)
        for k, station in enumerate(stations):
            add_station(spec, plant, station, geometry, name=f"station{k}" if k else "station")
        if extra is not None:
            extra(spec)

    return edit


# ---------------------------------------------------------------------------------------------- the latch


class PinState(enum.Enum):
    """State of one spring pin (one dovetail)."""

    LATCHED = "latched"
    """Pin in its hole: the weld holds the rail seated."""
    GUIDED = "guided"
    """Pin out, rail still in the groove: the dovetail contacts guide the mover along the rail axis."""
    FREE = "free"
    """Rail out of the groove."""


@dataclass(frozen=True, slots=True)
class LatchTolerances:
    """When the pin snaps in and when the counter pin pushes it out (m, rad)."""

    seat_axial: float = 0.0006
    """|rail position along its axis - seat| for the pin to meet its hole (hole chamfer)."""
    seat_lateral: float = 0.0006
    """|offset across the rail| (dovetail play plus contact compliance)."""
    seat_vertical: float = 0.0008
    """|vertical offset| (a MagBot resting on the forks sits ~0.2 mm low; the pin's cone lifts it)."""
    seat_yaw: float = math.radians(0.5)
    station_depth: float = 0.001
    """How close the docking component must come to the station's stop for the counter pin to press (its
    travel: the counter pin reaches the spring pin's tip 1 mm before the stop)."""
    station_lateral: float = 0.0015
    """|offset across the approach| for the counter pin to meet the spring pin."""
    station_yaw: float = math.radians(1.0)
    station_vertical: float = 0.002


@dataclass
class LatchEvent:
    time: float
    side: int
    event: str
    """``"released"`` (counter pin), ``"latched"`` (pin snapped in), ``"disengaged"``, ``"engaged"``."""


@dataclass
class Latches:
    """The two spring pins of MagBot 0 as a state machine; call :meth:`update` after every ``sim.step()``.

    Reads the rail and mover-top sites (world frames of the last step), decides each pin's state and switches
    the weld equalities ``latch1``/``latch2`` (``data.eq_active``). Nothing else is changed: the MagBot moves
    only through contacts and the welds.
    """

    sim: Simulation
    """The :class:`~magbot6d.sim.Simulation` whose MagBot 0 carries the dock parts."""
    stations: Sequence[Station]
    tolerances: LatchTolerances = field(default_factory=LatchTolerances)
    geometry: DockGeometry = DOCK
    magbot: int = 0
    events: list[LatchEvent] = field(default_factory=list)
    carriers: tuple[str, ...] = ()
    """Scene prefixes of two other movers whose pins are these (the welds of
    :func:`magbot6d.sim.carriage.add_carriage`, named by ``welds``); empty: the MagBot's own movers and latches."""
    welds: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        from magbot6d.sim import Simulation

        if not isinstance(self.sim, Simulation):
            raise ConfigError("Latches needs a magbot6d.sim.Simulation")
        m = self.sim.model
        site = mujoco.mjtObj.mjOBJ_SITE
        b = self.magbot
        self._rail = [mujoco.mj_name2id(m, site, f"magbot{b}/rail{i}") for i in (1, 2)]
        if self.carriers:
            self._top = [mujoco.mj_name2id(m, site, f"{prefix}top") for prefix in self.carriers]
            eq = mujoco.mjtObj.mjOBJ_EQUALITY
            ids = [mujoco.mj_name2id(m, eq, name) for name in self.welds]
            if len(ids) != 2 or len(self._top) != 2 or min(ids + self._top) < 0:
                raise ConfigError(f"the scene has no carriage {self.carriers} / {self.welds} of MagBot {b}")
            self._welds = (ids[0], ids[1])
        else:
            self._top = [mujoco.mj_name2id(m, site, f"magbot{b}/mover{i}/top") for i in (1, 2)]
            self._welds = self.sim.index.magbots[b].welds
        self._z0 = seat_height(self.sim.plant)
        self._offsets = [rail_offsets(self.sim.plant, s) for s in self.stations]
        self.states = [self._initial(i) for i in range(2)]

    def _initial(self, i: int) -> PinState:
        if self.sim.data.eq_active[self._welds[i]]:
            return PinState.LATCHED
        return PinState.GUIDED if self._in_groove(self.seat_offset(i)) else PinState.FREE

    @property
    def weld_ids(self) -> tuple[int, int]:
        """The equality ids of the two pins' welds (``data.eq_active``)."""
        return (int(self._welds[0]), int(self._welds[1]))

    def rail_xy(self, i: int) -> FloatArray:
        """(2,) world x, y of side ``i``'s rail origin (the frames of the last step)."""
        return np.array(self.sim.data.site_xpos[self._rail[i], :2])

    def reset_states(self) -> None:
        """Re-read the states after ``sim.reset`` (which latches both pins) or ``set_state``."""
        self.events.clear()
        self.states = [self._initial(i) for i in range(2)]

    @property
    def latched(self) -> tuple[bool, bool]:
        return (self.states[0] is PinState.LATCHED, self.states[1] is PinState.LATCHED)

    # ----------------------------------------------------------------- measurements
    def seat_offset(self, i: int) -> FloatArray:
        """Mover top frame in the rail frame of side ``i`` (0, 1): (inward axial, lateral, vertical, yaw), m, rad.

        Zero when seated. The inward axis points from the mover's side towards the platform centre.
        """
        d = self.sim.data
        r, t = self._rail[i], self._top[i]
        rot = d.site_xmat[r].reshape(3, 3)
        rel = rot.T @ (d.site_xpos[t] - d.site_xpos[r])
        rel_rot = rot.T @ d.site_xmat[t].reshape(3, 3)
        yaw = math.atan2(rel_rot[1, 0], rel_rot[0, 0])
        inward = 1.0 if i == 0 else -1.0
        return np.array([inward * rel[0], rel[1], rel[2], yaw])

    def station_offset(self, i: int, k: int = 0) -> FloatArray:
        """Rail ``i``'s origin relative to its hold position in station ``k``: (x, y, z, yaw), m and rad."""
        d = self.sim.data
        station = self.stations[k]
        r = self._rail[i]
        local = station.to_local(d.site_xpos[r])
        rot = d.site_xmat[r].reshape(3, 3)
        yaw = math.atan2(rot[1, 0], rot[0, 0]) - station.yaw
        yaw = (yaw + math.pi) % (2.0 * math.pi) - math.pi
        return np.array([local[0] - self._offsets[k][i], local[1], local[2] - self._z0, yaw])

    def pressed(self, i: int) -> bool:
        """Whether a station's counter pin pushes side ``i``'s spring pin back."""
        tol = self.tolerances
        for k in range(len(self.stations)):
            off = self.station_offset(i, k)
            if (
                off[1] >= -tol.station_depth
                and abs(off[0]) <= tol.station_lateral
                and abs(off[2]) <= tol.station_vertical
                and abs(off[3]) <= tol.station_yaw
            ):
                return True
        return False

    def _seated(self, off: FloatArray) -> bool:
        tol = self.tolerances
        return (
            abs(off[0]) <= tol.seat_axial
            and abs(off[1]) <= tol.seat_lateral
            and abs(off[2]) <= tol.seat_vertical
            and abs(off[3]) <= tol.seat_yaw
        )

    def _in_groove(self, off: FloatArray) -> bool:
        g = self.geometry
        axial_out = g.groove_outer - 0.5 * g.rail_length  # rail's inner end at the groove's open end
        return off[0] > axial_out and abs(off[1]) < 0.5 * g.component_width and abs(off[2]) < g.component_top

    # ----------------------------------------------------------------- the state machine
    def update(self) -> None:
        """Advance both pins by one step (call after ``sim.step()``)."""
        d = self.sim.data
        time = float(d.time)
        for i in range(2):
            state = self.states[i]
            if state is PinState.LATCHED:
                if self.pressed(i):
                    d.eq_active[self._welds[i]] = 0
                    self.states[i] = PinState.GUIDED
                    self.events.append(LatchEvent(time, i + 1, "released"))
                continue
            off = self.seat_offset(i)
            if self._in_groove(off):
                if state is PinState.FREE:
                    self.events.append(LatchEvent(time, i + 1, "engaged"))
                    self.states[i] = PinState.GUIDED
                if self._seated(off) and not self.pressed(i):
                    d.eq_active[self._welds[i]] = 1
                    self.states[i] = PinState.LATCHED
                    self.events.append(LatchEvent(time, i + 1, "latched"))
            elif state is PinState.GUIDED:
                self.states[i] = PinState.FREE
                self.events.append(LatchEvent(time, i + 1, "disengaged"))


# ---------------------------------------------------------------------------------------------- contact forces


def station_geom_ids(sim: Simulation) -> NDArray[np.intp]:
    """Ids of every geom of every station (named ``station*``) in ``sim``'s model."""
    m = sim.model
    ids = [g for g in range(m.ngeom) if (mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g) or "").startswith("station")]
    return np.array(ids, dtype=np.intp)


def station_contact_force(sim: Simulation, station_geoms: NDArray[np.intp]) -> float:
    """Total normal force of all contacts that involve one of ``station_geoms``, N."""
    m, d = sim.model, sim.data
    ncon = int(d.ncon)
    if ncon == 0:
        return 0.0
    g1 = d.contact.geom1[:ncon]
    g2 = d.contact.geom2[:ncon]
    hits = np.nonzero(np.isin(g1, station_geoms) | np.isin(g2, station_geoms))[0]
    total = 0.0
    wrench = np.zeros(6)
    for k in hits:
        mujoco.mj_contactForce(m, d, int(k), wrench)
        total += abs(float(wrench[0]))
    return total
